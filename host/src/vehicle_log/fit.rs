//! Maximum-likelihood estimates of hwirl's traffic model from quantized vehicle logs.
//!
//! hwirl's traffic (core `highway` docs) moves each road lane's distance `d` alone: from 9
//! (no car in sight) or 0 (level: the car falls behind) a car comes into sight at 8 with
//! probability `p_k`, else the lane is 9; from 1..=8 the ego closes one cell with
//! probability `v_k`, else the distance stays. Every observed transition `d -> d'` of a
//! lane between two consecutive rows of an episode is one of:
//!
//! | from | to | counts as |
//! | --- | --- | --- |
//! | 0 or 9 | 8 | an arrival: a success of a `p_k` trial |
//! | 0 or 9 | 9 | no arrival: a failure of a `p_k` trial |
//! | 1..=8 | `d - 1` | a closing: a success of a `v_k` trial |
//! | 1..=8 | `d` | no closing: a failure of a `v_k` trial |
//! | anything else | | a transition the model cannot express |
//!
//! Real traffic makes the last kind (a gap that grows, a car skipping cells, a car cutting
//! in nearer than 8, a car staying level), which has probability zero under the model, so
//! the full likelihood has no maximum. The fit is the likelihood of the expressible
//! transitions given that they are expressible (the others are censored: left out), and
//! each lane's share of the others is reported beside it. Each parameter is then a
//! binomial proportion, `p_k = arrivals / trials`, with standard error
//! `sqrt(p (1 - p) / trials)`. Leaving out skips biases `v_k` down (a closing by two
//! cells in one step is not counted as a closing), and leaving out a car that stays level
//! biases nothing counted; a finer time step or coarser cells make fewer of them.
//!
//! ```
//! use hwirl::core::highway::{Lane, State};
//! use hwirl::vehicle_log::fit::{TransitionCounts, TrafficFit};
//!
//! let s = |d| State::new(Lane::Middle, d).unwrap();
//! let mut counts = TransitionCounts::default();
//! counts.add_episode(&[s([9, 5, 1]), s([8, 4, 1]), s([8, 3, 0])]);
//! let fit = TrafficFit::from_counts(counts);
//! assert_eq!(fit.lanes[0].arrival.value, 1.0); // 9 -> 8: one arrival in one trial
//! assert_eq!(fit.lanes[0].closing.value, 0.0); // 8 -> 8: no closing in one trial
//! assert_eq!(fit.lanes[1].closing.value, 1.0); // 5 -> 4 -> 3
//! assert_eq!(fit.lanes[2].inexpressible, 0);   // 1 -> 1, 1 -> 0: both expressible
//! ```

use hwirl_core::highway::{
    ARRIVAL, GRIDS, LaneTraffic, NO_CAR, PerRoadLane, RoadLane, State, TrafficError, TrafficModel,
};
use serde::Serialize;

/// How many times each lane went from each distance to each distance.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct TransitionCounts {
    /// `counts[k][from][to]`: transitions of road lane `k + 1` from `from` to `to`.
    pub counts: PerRoadLane<[[u64; GRIDS]; GRIDS]>,
}

impl TransitionCounts {
    /// Count the transitions between consecutive states of one episode.
    pub fn add_episode(&mut self, states: &[State]) {
        for w in states.windows(2) {
            for k in RoadLane::ALL {
                let (a, b) = (w[0].distance(k), w[1].distance(k));
                // Distances are at most 9 (a `State` holds no other): the indices exist.
                if let Some(c) = self.counts[k.position()]
                    .get_mut(usize::from(a))
                    .and_then(|row| row.get_mut(usize::from(b)))
                {
                    *c += 1;
                }
            }
        }
    }

    /// The transitions of road lane `k` from `from` (all destinations).
    pub fn from_total(&self, k: RoadLane, from: u8) -> u64 {
        self.counts[k.position()]
            .get(usize::from(from))
            .map_or(0, |row| row.iter().sum())
    }
}

/// What an observed transition counts as (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// From 0 or 9 to 8.
    Arrival,
    /// From 0 or 9 to 9.
    NoArrival,
    /// From `d` in 1..=8 to `d - 1`.
    Closing,
    /// From `d` in 1..=8 to `d`.
    NoClosing,
    /// Anything else: probability zero under the model.
    Inexpressible,
}

impl Transition {
    /// What `from -> to` counts as.
    pub fn of(from: u8, to: u8) -> Transition {
        match from {
            0 | NO_CAR => match to {
                ARRIVAL => Transition::Arrival,
                NO_CAR => Transition::NoArrival,
                _ => Transition::Inexpressible,
            },
            d if d < NO_CAR && to == d - 1 => Transition::Closing,
            d if to == d => Transition::NoClosing,
            _ => Transition::Inexpressible,
        }
    }
}

/// A binomial proportion: `events` in `trials`, its value and standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// `events / trials` (NaN without trials).
    pub value: f64,
    /// `sqrt(value (1 - value) / trials)` (NaN without trials).
    pub se: f64,
    /// Successes.
    pub events: u64,
    /// Trials.
    pub trials: u64,
}

impl Estimate {
    /// The estimate of `events` successes in `trials`.
    pub fn of(events: u64, trials: u64) -> Estimate {
        let n = trials as f64;
        let value = events as f64 / n;
        Estimate {
            value,
            se: (value * (1.0 - value) / n).sqrt(),
            events,
            trials,
        }
    }
}

/// One road lane's fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LaneFit {
    /// `p_k`: arrivals among the expressible transitions from 0 and 9.
    pub arrival: Estimate,
    /// `v_k`: closings among the expressible transitions from 1..=8.
    pub closing: Estimate,
    /// All observed transitions of the lane.
    pub transitions: u64,
    /// Those the model cannot express (left out of the likelihood).
    pub inexpressible: u64,
}

/// The fitted traffic model with the counts it came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrafficFit {
    /// Per road lane: the estimates and how many transitions were left out.
    pub lanes: PerRoadLane<LaneFit>,
    /// The observed transitions.
    pub counts: TransitionCounts,
}

/// Why a fit is not a traffic model that `--config` takes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// A lane's parameter has no trials, or an estimate of 0 (the model needs `(0, 1]`).
    #[error(
        "road lane {lane}: {name} = {events}/{trials} cannot be a traffic model's (it must be in (0, 1]; {hint})"
    )]
    Parameter {
        /// The road lane, 1..=3.
        lane: usize,
        /// `p` or `v`.
        name: &'static str,
        /// Successes.
        events: u64,
        /// Trials.
        trials: u64,
        /// What would give it data.
        hint: &'static str,
    },
    /// The traffic model refused the estimates.
    #[error("{0}")]
    Model(TrafficError),
}

impl TrafficFit {
    /// The maximum-likelihood fit of `counts` (module docs).
    pub fn from_counts(counts: TransitionCounts) -> TrafficFit {
        let lanes = RoadLane::ALL.map(|k| {
            let mut n = [0u64; 5];
            for (from, row) in (0u8..).zip(&counts.counts[k.position()]) {
                for (to, &c) in (0u8..).zip(row) {
                    let kind = Transition::of(from, to) as usize;
                    n[kind] += c;
                }
            }
            let [arr, no_arr, close, no_close, other] = n;
            LaneFit {
                arrival: Estimate::of(arr, arr + no_arr),
                closing: Estimate::of(close, close + no_close),
                transitions: n.iter().sum(),
                inexpressible: other,
            }
        });
        TrafficFit { lanes, counts }
    }

    /// The share of all observed transitions that the model cannot express.
    pub fn inexpressible_share(&self) -> f64 {
        let (bad, all) = self
            .lanes
            .iter()
            .fold((0, 0), |(b, a), l| (b + l.inexpressible, a + l.transitions));
        bad as f64 / all as f64
    }

    /// The fitted model's probability of `from -> to` in road lane `k` (from the estimates,
    /// whether or not they make a valid [`TrafficModel`]).
    pub fn predicted(&self, k: RoadLane, from: u8, to: u8) -> f64 {
        let lane = &self.lanes[k.position()];
        match Transition::of(from, to) {
            Transition::Arrival => lane.arrival.value,
            Transition::NoArrival => 1.0 - lane.arrival.value,
            Transition::Closing => lane.closing.value,
            Transition::NoClosing => 1.0 - lane.closing.value,
            Transition::Inexpressible => 0.0,
        }
    }

    /// The fit as a traffic model.
    ///
    /// # Errors
    /// A lane's parameter had no trials, or no successes (0 is outside the model's
    /// `(0, 1]`).
    pub fn model(&self) -> Result<TrafficModel, FitError> {
        let mut lanes = [LaneTraffic {
            arrival: 1.0,
            closing: 1.0,
        }; 3];
        for (i, (fit, out)) in self.lanes.iter().zip(lanes.iter_mut()).enumerate() {
            for (name, e, hint, slot) in [
                (
                    "p",
                    fit.arrival,
                    "no car came into sight at distance 8 from 9 or 0",
                    &mut out.arrival,
                ),
                (
                    "v",
                    fit.closing,
                    "no car ahead was closed in on by one cell",
                    &mut out.closing,
                ),
            ] {
                if e.trials == 0 || e.events == 0 {
                    return Err(FitError::Parameter {
                        lane: i + 1,
                        name,
                        events: e.events,
                        trials: e.trials,
                        hint,
                    });
                }
                *slot = e.value;
            }
        }
        // Every value is a share of successes above 0, so in (0, 1]: the model accepts it.
        TrafficModel::new(lanes).map_err(FitError::Model)
    }
}
