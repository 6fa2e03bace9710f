//! The start distribution of the highway MDP: the lane the ego starts in and the traffic
//! around it.
//!
//! The paper does not say where its drives start. hwirl's default,
//! [`StartModel::DEFAULT`], puts the ego in lane 2 (the middle road lane) and draws each
//! road lane's distance from its stationary distribution under the traffic model
//! ([`TrafficModel::stationary`]), so that a drive starts in traffic like the rest of it.
//! A [`StartModel`] changes either half: the ego lane as weights over the five lanes (one
//! lane is a weight of 1 on it) and the distances as stationary or fixed (`[9, 9, 9]`: an
//! empty road ahead). The lane and the distances are independent: the probability of a
//! start state is its lane's weight times the probabilities of its three distances.
//!
//! This is the one definition of where a drive starts: the host's MDPs take their start
//! vector from [`StartModel::probability`] and the simulator draws its first state from
//! the same model ([`Simulator::with_start`](crate::simulator::Simulator::with_start)), so
//! an MDP's feature expectations and a simulated drive start alike.
//!
//! ```
//! use hwirl_core::highway::{Lane, State, TrafficModel};
//! use hwirl_core::start::{StartDistances, StartModel};
//!
//! let traffic = TrafficModel::DEFAULT;
//! let empty = State::new(Lane::Middle, [9, 9, 9]).unwrap();
//! let p = StartModel::DEFAULT.probability(&traffic, empty);
//! assert!(p > 0.0 && p < 1.0); // one of many stationary traffic configurations
//!
//! // Half the drives in lane 1, half in lane 3, always on an empty road.
//! let start = StartModel::new([0.0, 0.5, 0.0, 0.5, 0.0], StartDistances::Fixed([9, 9, 9])).unwrap();
//! assert_eq!(start.probability(&traffic, empty.with_lane(Lane::Left)), 0.5);
//! assert_eq!(start.probability(&traffic, empty), 0.0);
//! assert!(StartModel::new([0.0, 0.5, 0.0, 0.0, 0.0], StartDistances::Stationary).is_err());
//! ```

use core::fmt;

use serde::Serialize;

use crate::highway::{GRIDS, LANES, Lane, MAX_DISTANCE, PerGrid, PerLane, PerRoadLane, RoadLane};
use crate::highway::{State, TrafficModel};

/// How far the lane weights of a [`StartModel`] may sum from 1 (rounding of weights
/// written in decimal, as `[0.1, 0.2, 0.3, 0.4, 0]`).
pub const LANE_SUM_TOLERANCE: f64 = 1e-9;

/// How the road lanes' distances of a start state are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum StartDistances {
    /// Each road lane's distance from its stationary distribution under the traffic model
    /// ([`TrafficModel::stationary`]): the default.
    Stationary,
    /// Always these distances `d1, d2, d3`, each in `0..=9` (`[9, 9, 9]`: no car in sight).
    Fixed(PerRoadLane<u8>),
}

/// Why a [`StartModel`] was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum StartError {
    /// The weight of lane `lane` (`0..=4`) is negative or not finite.
    LaneWeight {
        /// The lane's index.
        lane: usize,
    },
    /// The lane weights do not sum to 1 (within [`LANE_SUM_TOLERANCE`]).
    LaneSum {
        /// Their sum.
        sum: f64,
    },
    /// The fixed distance of road lane `lane` (0-based position) is above 9.
    Distance {
        /// Position of the road lane (0 for lane 1).
        lane: usize,
    },
}

impl fmt::Display for StartError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            StartError::LaneWeight { lane } => {
                write!(f, "the weight of lane {lane} must be finite and at least 0")
            }
            StartError::LaneSum { sum } => {
                write!(f, "the lane weights must sum to 1, got {sum}")
            }
            StartError::Distance { lane } => write!(
                f,
                "the distance in road lane {} must be in 0..={MAX_DISTANCE}",
                lane.saturating_add(1)
            ),
        }
    }
}

/// The start distribution: weights of the ego's start lane and how the distances are
/// drawn (checked: weights finite, at least 0 and summing to 1; fixed distances in `0..=9`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StartModel {
    lanes: PerLane<f64>,
    distances: StartDistances,
}

impl Default for StartModel {
    fn default() -> Self {
        StartModel::DEFAULT
    }
}

impl StartModel {
    /// The documented default, the one place it lives: the ego in lane 2, each road lane's
    /// distance from its stationary distribution.
    pub const DEFAULT: StartModel = StartModel {
        lanes: [0.0, 0.0, 1.0, 0.0, 0.0],
        distances: StartDistances::Stationary,
    };

    /// A start model with these lane weights (lanes 0..=4) and distances, checked.
    pub fn new(lanes: PerLane<f64>, distances: StartDistances) -> Result<StartModel, StartError> {
        StartModel::check_lanes(&lanes)?;
        StartModel::check_distances(distances)?;
        Ok(StartModel { lanes, distances })
    }

    /// Always start in `lane`, with `distances`, checked.
    pub fn in_lane(lane: Lane, distances: StartDistances) -> Result<StartModel, StartError> {
        StartModel::new(
            Lane::ALL.map(|l| if l == lane { 1.0 } else { 0.0 }),
            distances,
        )
    }

    /// Check lane weights: each finite and at least 0, summing to 1.
    pub fn check_lanes(lanes: &PerLane<f64>) -> Result<(), StartError> {
        if let Some(lane) = lanes.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(StartError::LaneWeight { lane });
        }
        let sum: f64 = lanes.iter().sum();
        if (sum - 1.0).abs() > LANE_SUM_TOLERANCE {
            return Err(StartError::LaneSum { sum });
        }
        Ok(())
    }

    /// Check start distances: fixed ones in `0..=9`.
    pub fn check_distances(distances: StartDistances) -> Result<(), StartError> {
        match distances {
            StartDistances::Stationary => Ok(()),
            StartDistances::Fixed(d) => match d.iter().position(|&d| d > MAX_DISTANCE) {
                Some(lane) => Err(StartError::Distance { lane }),
                None => Ok(()),
            },
        }
    }

    /// The weight of each start lane 0..=4.
    pub const fn lanes(&self) -> PerLane<f64> {
        self.lanes
    }

    /// How the distances are drawn.
    pub const fn distances(&self) -> StartDistances {
        self.distances
    }

    /// The one lane the ego always starts in (weight 1, the others 0), if there is one.
    pub fn lane(&self) -> Option<Lane> {
        let lane = self.lanes.iter().position(|&w| w == 1.0)?;
        let others_zero = self
            .lanes
            .iter()
            .enumerate()
            .all(|(l, &w)| l == lane || w == 0.0);
        Lane::ALL.get(lane).copied().filter(|_| others_zero)
    }

    /// The distribution of road lane `k`'s start distance, indexed by distance.
    pub fn distance_distribution(&self, traffic: &TrafficModel, k: RoadLane) -> PerGrid<f64> {
        match self.distances {
            StartDistances::Stationary => traffic.stationary(k),
            StartDistances::Fixed(d) => {
                let fixed = d.get(k.position()).copied().unwrap_or(MAX_DISTANCE);
                let mut p = [0.0; GRIDS];
                if let Some(x) = p.get_mut(usize::from(fixed)) {
                    *x = 1.0;
                }
                p
            }
        }
    }

    /// The probability of starting in `state` under `traffic`: its lane's weight times
    /// the probability of each road lane's distance.
    pub fn probability(&self, traffic: &TrafficModel, state: State) -> f64 {
        let weight = self
            .lanes
            .get(usize::from(state.lane().index()))
            .copied()
            .unwrap_or(0.0);
        if weight == 0.0 {
            return 0.0;
        }
        RoadLane::ALL.iter().fold(weight, |acc, &k| {
            let p = self.distance_distribution(traffic, k);
            acc * p
                .get(usize::from(state.distance(k)))
                .copied()
                .unwrap_or(0.0)
        })
    }
}

// The weights are indexed by lane.
const _: () = assert!(LANES == Lane::ALL.len());

#[cfg(test)]
mod tests {
    use super::*;
    use crate::highway::LaneTraffic;

    fn traffic() -> TrafficModel {
        let lane = |arrival, closing| LaneTraffic { arrival, closing };
        TrafficModel::new([lane(0.1, 0.2), lane(0.5, 0.5), lane(0.9, 1.0)]).unwrap()
    }

    #[test]
    fn start_distributions_sum_to_one_on_their_lanes() {
        let models = [
            StartModel::DEFAULT,
            StartModel::new([0.1, 0.2, 0.3, 0.4, 0.0], StartDistances::Stationary).unwrap(),
            StartModel::in_lane(Lane::OffRoadLeft, StartDistances::Fixed([0, 4, 9])).unwrap(),
        ];
        for m in models {
            for t in [TrafficModel::DEFAULT, traffic()] {
                let total: f64 = State::all().map(|s| m.probability(&t, s)).sum();
                assert!((total - 1.0).abs() < 1e-12, "{m:?}: {total}");
                for (lane, w) in Lane::ALL.iter().zip(m.lanes()) {
                    let in_lane: f64 = State::all()
                        .filter(|s| s.lane() == *lane)
                        .map(|s| m.probability(&t, s))
                        .sum();
                    assert!((in_lane - w).abs() < 1e-12, "{m:?} lane {lane}");
                }
            }
        }
        let fixed = models[2];
        let s = State::new(Lane::OffRoadLeft, [0, 4, 9]).unwrap();
        assert_eq!(fixed.probability(&traffic(), s), 1.0);
    }

    #[test]
    fn the_default_is_lane_two_in_stationary_traffic() {
        let m = StartModel::DEFAULT;
        assert_eq!(m.lane(), Some(Lane::Middle));
        assert_eq!(StartModel::default(), m);
        assert_eq!(
            StartModel::in_lane(Lane::Middle, StartDistances::Stationary),
            Ok(m)
        );
        let t = TrafficModel::DEFAULT;
        let s = State::new(Lane::Middle, [3, 0, 9]).unwrap();
        let expected = t.stationary(RoadLane::Left)[3]
            * t.stationary(RoadLane::Middle)[0]
            * t.stationary(RoadLane::Right)[9];
        assert_eq!(m.probability(&t, s), expected);
        assert_eq!(m.probability(&t, s.with_lane(Lane::Left)), 0.0);
        let spread = StartModel::new([0.0, 0.5, 0.5, 0.0, 0.0], StartDistances::Stationary);
        assert_eq!(spread.unwrap().lane(), None);
    }

    #[test]
    fn bad_start_models_are_refused() {
        let s = StartDistances::Stationary;
        assert_eq!(
            StartModel::new([0.0, -0.5, 1.5, 0.0, 0.0], s),
            Err(StartError::LaneWeight { lane: 1 })
        );
        assert_eq!(
            StartModel::new([0.0, f64::NAN, 1.0, 0.0, 0.0], s),
            Err(StartError::LaneWeight { lane: 1 })
        );
        assert_eq!(
            StartModel::new([0.0, 0.5, 0.4, 0.0, 0.0], s),
            Err(StartError::LaneSum { sum: 0.9 })
        );
        assert_eq!(
            StartModel::in_lane(Lane::Left, StartDistances::Fixed([9, 10, 9])),
            Err(StartError::Distance { lane: 1 })
        );
        // Decimal weights that sum to 1 only up to rounding are accepted.
        assert!(StartModel::new([0.1, 0.2, 0.3, 0.4, 0.0], s).is_ok());
        let msg = std::format!("{}", StartError::Distance { lane: 1 });
        assert_eq!(msg, "the distance in road lane 2 must be in 0..=9");
        let msg = std::format!("{}", StartError::LaneSum { sum: 0.9 });
        assert_eq!(msg, "the lane weights must sum to 1, got 0.9");
    }
}
