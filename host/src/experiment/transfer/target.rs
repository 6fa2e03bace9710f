//! The target traffics B of `hwirl transfer`, each derived from the training traffic A.

use hwirl_core::highway::{LaneTraffic, TrafficModel};
use serde::Serialize;

use crate::experiment::ExperimentConfig;

/// A target traffic B, derived from the training traffic A (`traffic`) of a
/// configuration. With the default A (`p = [0.2, 0.3, 0.4]`, `v = [0.3, 0.5, 0.7]`):
///
/// | name | B | with the default A |
/// | --- | --- | --- |
/// | `training` | A itself (the control) | `p = [0.2, 0.3, 0.4]`, `v = [0.3, 0.5, 0.7]` |
/// | `sparse` | every `p_k / 4` | `p = [0.05, 0.075, 0.1]`, `v` as A |
/// | `dense` | every `p_k * 2` and `v_k * 1.3` (at most 1) | `p = [0.4, 0.6, 0.8]`, `v = [0.39, 0.65, 0.91]` |
/// | `swapped` | lanes 1 and 3 exchanged | `p = [0.4, 0.3, 0.2]`, `v = [0.7, 0.5, 0.3]` |
/// | `faster` | lane 1's closing `v_1 * 3` (at most 1): the ego closes in on lane 1's cars three times as fast | `p` as A, `v = [0.9, 0.5, 0.7]` |
/// | `configured` | the configuration's `target_traffic` (`--set target_traffic.p=...`) | |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Target {
    /// The training traffic itself.
    Training,
    /// A quarter of the arrivals.
    Sparse,
    /// Twice the arrivals, closing 1.3 times as fast.
    Dense,
    /// Lanes 1 and 3 exchanged.
    Swapped,
    /// Lane 1's closing three times as fast.
    Faster,
    /// The configuration's `target_traffic`.
    Configured,
}

/// A name that is no [`Target`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown target traffic {0:?}; expected one of {names}", names = Target::names())]
pub struct UnknownTarget(pub String);

impl Target {
    /// Every target, in the order reports list them.
    pub const ALL: [Target; 6] = [
        Target::Training,
        Target::Sparse,
        Target::Dense,
        Target::Swapped,
        Target::Faster,
        Target::Configured,
    ];

    /// What `hwirl transfer` runs without `--target`: the control and the four shifts.
    pub const DEFAULTS: [Target; 5] = [
        Target::Training,
        Target::Sparse,
        Target::Dense,
        Target::Swapped,
        Target::Faster,
    ];

    /// Its name (`--target NAME`).
    pub const fn name(self) -> &'static str {
        match self {
            Target::Training => "training",
            Target::Sparse => "sparse",
            Target::Dense => "dense",
            Target::Swapped => "swapped",
            Target::Faster => "faster",
            Target::Configured => "configured",
        }
    }

    /// Every name, comma-separated.
    pub fn names() -> String {
        Target::ALL.map(Target::name).join(", ")
    }

    /// The target of a name (case-insensitive).
    ///
    /// # Errors
    /// [`UnknownTarget`], listing the names.
    pub fn parse(name: &str) -> Result<Target, UnknownTarget> {
        Target::ALL
            .into_iter()
            .find(|t| t.name().eq_ignore_ascii_case(name.trim()))
            .ok_or_else(|| UnknownTarget(name.to_owned()))
    }

    /// The traffic B of this target for `config` (derived from its `traffic`).
    pub fn traffic(self, config: &ExperimentConfig) -> TrafficModel {
        let a = config.traffic;
        let lanes = a.lanes();
        let each = |f: &dyn Fn(usize, LaneTraffic) -> LaneTraffic| {
            let mut out = lanes;
            for (k, lane) in out.iter_mut().enumerate() {
                *lane = f(k, lanes[k]);
            }
            // Every rule keeps a probability in (0, 1] (a quotient, a product capped at 1,
            // a permutation), so the model is valid; A itself is the fallback.
            TrafficModel::new(out).unwrap_or(a)
        };
        match self {
            Target::Training => a,
            Target::Sparse => each(&|_, l| LaneTraffic {
                arrival: l.arrival / 4.0,
                ..l
            }),
            Target::Dense => each(&|_, l| LaneTraffic {
                arrival: (l.arrival * 2.0).min(1.0),
                closing: (l.closing * 1.3).min(1.0),
            }),
            Target::Swapped => each(&|k, _| lanes[2 - k]),
            Target::Faster => each(&|k, l| LaneTraffic {
                closing: if k == 0 {
                    (l.closing * 3.0).min(1.0)
                } else {
                    l.closing
                },
                ..l
            }),
            Target::Configured => config.target_traffic,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The README's table of the targets is what the code derives from the default A.
    #[test]
    fn the_targets_of_the_default_traffic_are_the_documented_ones() {
        let config = ExperimentConfig::default();
        let pv = |t: Target| {
            let l = t.traffic(&config).lanes();
            (l.map(|x| x.arrival), l.map(|x| x.closing))
        };
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12);
        let (p, v) = pv(Target::Dense);
        assert!(
            close(p, [0.4, 0.6, 0.8]) && close(v, [0.39, 0.65, 0.91]),
            "{p:?} {v:?}"
        );
        let (p, v) = pv(Target::Sparse);
        assert!(close(p, [0.05, 0.075, 0.1]) && close(v, [0.3, 0.5, 0.7]));
        let (p, v) = pv(Target::Swapped);
        assert!(close(p, [0.4, 0.3, 0.2]) && close(v, [0.7, 0.5, 0.3]));
        let (p, v) = pv(Target::Faster);
        assert!(close(p, [0.2, 0.3, 0.4]) && close(v, [0.9, 0.5, 0.7]));
        assert_eq!(Target::Training.traffic(&config), config.traffic);
        assert_eq!(Target::parse("Dense"), Ok(Target::Dense));
        assert!(
            Target::parse("busy")
                .unwrap_err()
                .to_string()
                .contains("configured")
        );
    }
}
