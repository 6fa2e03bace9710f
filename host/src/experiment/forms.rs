//! The TOML forms of the settings that are not plain numbers, strings or tables of them:
//! the seed, the traffic model and the start distribution (`with` modules for
//! [`ExperimentConfig`](crate::ExperimentConfig)'s fields), and the output options.

use std::fmt;

use hwirl_core::highway::{Lane, LaneTraffic, PerLane, TrafficModel};
use hwirl_core::start::{StartDistances, StartError, StartModel};
use serde::de::value::SeqAccessDeserializer;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// What a run writes besides its report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct OutputConfig {
    /// Draw one time-space strip per style beside its learned policy (`reproduce`).
    pub strips: bool,
    /// Export a signed image of every learned policy of the first seed (`reproduce`).
    pub images: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            strips: true,
            images: true,
        }
    }
}

/// The traffic model in a configuration: `p` (arrival) and `v` (closing) per road lane
/// 1, 2, 3, each in `(0, 1]` ([`TrafficModel::new`] checks them).
pub(crate) mod traffic {
    use super::*;

    /// A missing `p` or `v` keeps the default model's.
    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Lanes {
        #[serde(deserialize_with = "per_road_lane")]
        p: [f64; 3],
        #[serde(deserialize_with = "per_road_lane")]
        v: [f64; 3],
    }

    /// Exactly three values, one per road lane (serde's arrays read the first three of a
    /// longer TOML array and drop the rest).
    fn per_road_lane<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        let values = Vec::<f64>::deserialize(d)?;
        <[f64; 3]>::try_from(values.as_slice()).map_err(|_| {
            serde::de::Error::invalid_length(values.len(), &"3 values, one per road lane 1, 2, 3")
        })
    }

    impl From<&TrafficModel> for Lanes {
        fn from(t: &TrafficModel) -> Lanes {
            let lanes = t.lanes();
            Lanes {
                p: lanes.map(|l| l.arrival),
                v: lanes.map(|l| l.closing),
            }
        }
    }

    impl Default for Lanes {
        fn default() -> Lanes {
            Lanes::from(&TrafficModel::DEFAULT)
        }
    }

    pub(crate) fn serialize<S: Serializer>(t: &TrafficModel, s: S) -> Result<S::Ok, S::Error> {
        Lanes::from(t).serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<TrafficModel, D::Error> {
        let Lanes { p, v } = Lanes::deserialize(d)?;
        let lanes = [0, 1, 2].map(|k| LaneTraffic {
            arrival: p[k],
            closing: v[k],
        });
        TrafficModel::new(lanes).map_err(|e| {
            serde::de::Error::custom(format!("{e} (p and v per road lane must be in (0, 1])"))
        })
    }
}

/// The start distribution in a configuration (`[start]`): `lane`, one lane `0..=4` or five
/// weights of lanes 0..=4 summing to 1, and `distances`, `"stationary"` or fixed
/// `[d1, d2, d3]` in `0..=9` (checked by [`StartModel`]'s checks). Each key is checked as it
/// is read, so that an error names its own key and line. A missing key keeps the default's.
pub(crate) mod start {
    use super::*;

    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Table {
        lane: Lanes,
        distances: Distances,
    }

    /// `lane`: one lane, or weights of the five.
    enum Lanes {
        One(Lane),
        Weights(PerLane<f64>),
    }

    /// `distances`.
    struct Distances(StartDistances);

    impl From<&StartModel> for Table {
        fn from(s: &StartModel) -> Table {
            Table {
                lane: s.lane().map_or(Lanes::Weights(s.lanes()), Lanes::One),
                distances: Distances(s.distances()),
            }
        }
    }

    impl Default for Table {
        fn default() -> Table {
            Table::from(&StartModel::DEFAULT)
        }
    }

    impl Serialize for Lanes {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            match self {
                Lanes::One(lane) => s.serialize_u8(lane.index()),
                Lanes::Weights(w) => w.serialize(s),
            }
        }
    }

    impl<'de> Deserialize<'de> for Lanes {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct Visit;
            impl<'de> serde::de::Visitor<'de> for Visit {
                type Value = Lanes;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str("a lane 0..=4 or five lane weights summing to 1")
                }
                fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Lanes, E> {
                    u8::try_from(v)
                        .ok()
                        .and_then(Lane::from_index)
                        .map(Lanes::One)
                        .ok_or_else(|| {
                            E::custom(format!(
                                "must be a lane 0..=4 or five lane weights summing to 1, got {v}"
                            ))
                        })
                }
                fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Lanes, E> {
                    self.visit_i64(i64::try_from(v).unwrap_or(i64::MAX))
                }
                fn visit_seq<A: serde::de::SeqAccess<'de>>(
                    self,
                    seq: A,
                ) -> Result<Lanes, A::Error> {
                    let w = Vec::<f64>::deserialize(SeqAccessDeserializer::new(seq))?;
                    let n = w.len();
                    let w: PerLane<f64> = w.try_into().map_err(|_| {
                        serde::de::Error::custom(format!(
                            "must be five lane weights (lanes 0..=4), got {n}"
                        ))
                    })?;
                    StartModel::check_lanes(&w).map_err(serde::de::Error::custom)?;
                    Ok(Lanes::Weights(w))
                }
            }
            d.deserialize_any(Visit)
        }
    }

    impl Serialize for Distances {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            match self.0 {
                StartDistances::Stationary => s.serialize_str("stationary"),
                StartDistances::Fixed(d) => d.serialize(s),
            }
        }
    }

    impl<'de> Deserialize<'de> for Distances {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct Visit;
            const EXPECTED: &str = "\"stationary\" or three distances [d1, d2, d3] in 0..=9";
            impl<'de> serde::de::Visitor<'de> for Visit {
                type Value = Distances;
                fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    f.write_str(EXPECTED)
                }
                fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Distances, E> {
                    if v.eq_ignore_ascii_case("stationary") {
                        Ok(Distances(StartDistances::Stationary))
                    } else {
                        Err(E::custom(format!("must be {EXPECTED}, got {v:?}")))
                    }
                }
                fn visit_seq<A: serde::de::SeqAccess<'de>>(
                    self,
                    seq: A,
                ) -> Result<Distances, A::Error> {
                    // Out of u8's range is out of 0..=9: the check below says so.
                    let d: Vec<u8> = Vec::<i64>::deserialize(SeqAccessDeserializer::new(seq))?
                        .into_iter()
                        .map(|x| u8::try_from(x).unwrap_or(u8::MAX))
                        .collect();
                    let n = d.len();
                    let d: [u8; 3] = d.try_into().map_err(|_| {
                        serde::de::Error::custom(format!("must be {EXPECTED}, got {n} values"))
                    })?;
                    let d = StartDistances::Fixed(d);
                    StartModel::check_distances(d).map_err(serde::de::Error::custom)?;
                    Ok(Distances(d))
                }
            }
            d.deserialize_any(Visit)
        }
    }

    pub(crate) fn serialize<S: Serializer>(t: &StartModel, s: S) -> Result<S::Ok, S::Error> {
        Table::from(t).serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<StartModel, D::Error> {
        let Table { lane, distances } = Table::deserialize(d)?;
        let start = match lane {
            Lanes::One(lane) => StartModel::in_lane(lane, distances.0),
            Lanes::Weights(w) => StartModel::new(w, distances.0),
        };
        // Both keys were checked as they were read: cannot fail.
        start.map_err(|e: StartError| serde::de::Error::custom(e))
    }
}

/// A seed in a configuration: a TOML integer, or above `i64::MAX` its decimal digits in a
/// string (`seed = "14105554300172396554"`); both forms read back, and `--set seed=N`
/// takes any `u64`.
///
/// Why not refuse seeds above `i64::MAX`: seeds are `u64` everywhere else (every
/// command's `--seed`, and the streams of [`crate::seeds`], which use the whole range), so
/// half of the seeds a run derives, such as the initial-policy seed `train` uses and
/// `irl --seed` takes to learn what `train` learns, could not be recorded. TOML integers
/// are signed 64-bit (the format's range), so the larger half is written as a string:
/// lossless, and still one key.
pub(crate) mod seed {
    use super::*;

    /// What a seed must be, in errors.
    const EXPECTED: &str = "an integer in 0..=18446744073709551615";

    pub(crate) fn serialize<S: Serializer>(seed: &u64, s: S) -> Result<S::Ok, S::Error> {
        if i64::try_from(*seed).is_ok() {
            s.serialize_u64(*seed)
        } else {
            s.collect_str(seed)
        }
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        struct Visit;
        impl serde::de::Visitor<'_> for Visit {
            type Value = u64;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(EXPECTED)
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
                Ok(v)
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
                u64::try_from(v).map_err(|_| E::custom(format!("must be {EXPECTED}, got {v}")))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<u64, E> {
                v.trim()
                    .parse()
                    .map_err(|_| E::custom(format!("must be {EXPECTED}, got {v:?}")))
            }
        }
        d.deserialize_any(Visit)
    }
}
