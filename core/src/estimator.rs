//! The traffic a vehicle sees: per road lane, an estimate of the arrival and closing
//! probabilities (`p_k`, `v_k` of [`TrafficModel`]) from consecutive observed states, and
//! the test that tells the controller to plan again.
//!
//! The model ([`highway`](crate::highway)) makes each lane's distance a Markov chain with
//! two kinds of step, so two consecutive states `(d, d')` of lane `k` are one Bernoulli
//! trial of one of its two parameters:
//!
//! - `d` in `{0, 9}` (no car ahead, or the car just fell behind): an *arrival
//!   opportunity*; an *arrival* when `d' = 8`, none when `d' = 9`;
//! - `d` in `1..=8`: a *closing opportunity*; a *closing* when `d' = d - 1`, none when
//!   `d' = d`.
//!
//! Any other pair cannot come from the model (a reset, a jump of the simulated world) and
//! counts for nothing. With `n` trials and `k` successes and the image's training traffic
//! `q` as a Beta prior of strength `s` (`s q` successes and `s (1 - q)` failures seen
//! before driving), the posterior is Beta(`s q + k`, `s (1 - q) + n - k`): its mean
//! `m = (s q + k) / (s + n)` is the estimate (always in `(0, 1]`, so always a valid
//! [`TrafficModel`]) and its variance `m (1 - m) / (s + n + 1)`.
//!
//! # When to plan again ([`TrafficEstimator::leaves_band`])
//!
//! The current policy was planned for some traffic `t` (the image's table: its training
//! traffic). The estimate leaves the band around `t` when, for some lane and parameter
//! with at least `min_count` trials, `|m - t| > max(band_sd * sd, min_shift)`.
//!
//! - `band_sd = 4` (default): in traffic that really is `t`, `(m - t) / sd` after `n`
//!   trials is close to a standard normal, but the test looks at it after every trial.
//!   For a random walk watched from `n0` to `n1` trials, the chance of ever crossing `c`
//!   standard deviations is about `2 (1 - Phi(c)) (1 + c^2 ln(n1 / n0) / 2)`: from 30 to
//!   2,000 trials about 5% per parameter at `c = 3` (six parameters: a false re-plan in
//!   a quarter of the drives), about 0.2% at `c = 4`. A shift of `delta` is then
//!   detected once `sd < delta / 4`, about `16 m (1 - m) / delta^2` trials (dense
//!   traffic's closing of lane 3, 0.7 to 0.91: about 30 trials, a few seconds).
//! - `min_count = 30` (default): below it the normal approximation of a Beta is poor.
//! - `min_shift = 0.05` (default): a shift smaller than this changes few greedy actions
//!   (the transfer experiment's targets shift probabilities by 0.1 to 0.5), and without a
//!   floor the band would shrink to nothing and re-plan for every refinement.
//! - `max_trials = 2000` (default): when a parameter's trials reach it, its counts are
//!   halved, so old traffic weighs less and a shift hours into a drive is still found.
//! - `prior_strength = 20` (default): the training traffic counts as 20 trials, so the
//!   first few observations do not swing the estimate.
//!
//! ```
//! use hwirl_core::estimator::{EstimatorConfig, TrafficEstimator};
//! use hwirl_core::highway::{Lane, State, TrafficModel};
//!
//! let mut e = TrafficEstimator::new(TrafficModel::DEFAULT, EstimatorConfig::default()).unwrap();
//! // Lane 1 closes in every step: 9 -> 8 (an arrival), then 8 -> 7 -> ... -> 1.
//! e.observe(State::new(Lane::Middle, [9, 9, 9]).unwrap());
//! for d in (1..=8).rev() {
//!     e.observe(State::new(Lane::Middle, [d, 9, 9]).unwrap());
//! }
//! let lane1 = e.counts()[0];
//! assert_eq!((lane1.arrival_trials, lane1.arrivals), (1, 1));
//! assert_eq!((lane1.closing_trials, lane1.closings), (7, 7));
//! // The estimate moved up from the prior (v_1 = 0.3) but 7 trials are too few to act on.
//! assert!(e.estimate().lanes()[0].closing > 0.3);
//! assert!(!e.leaves_band(&TrafficModel::DEFAULT));
//! ```

use core::fmt;

use crate::highway::{
    ARRIVAL, LaneTraffic, NO_CAR, PerRoadLane, ROAD_LANES, RoadLane, State, TrafficModel,
};

/// Settings of a [`TrafficEstimator`] (defaults argued in the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Trials the prior (the image's training traffic) counts as: finite, `> 0`.
    pub prior_strength: f32,
    /// Half-width of the band in posterior standard deviations: finite, `>= 0`.
    pub band_sd: f32,
    /// The smallest shift of a probability that leaves the band: finite, `>= 0`.
    pub min_shift: f32,
    /// Trials a parameter needs before it can leave the band.
    pub min_count: u32,
    /// Trials at which a parameter's counts are halved (at least 2).
    pub max_trials: u32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            prior_strength: 20.0,
            band_sd: 4.0,
            min_shift: 0.05,
            min_count: 30,
            max_trials: 2000,
        }
    }
}

/// Why an [`EstimatorConfig`] was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EstimatorError {
    /// The prior strength is not a finite number `> 0`.
    PriorStrength,
    /// `band_sd` or `min_shift` is not a finite number `>= 0`.
    Band,
    /// `max_trials` is below 2.
    MaxTrials,
}

impl fmt::Display for EstimatorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EstimatorError::PriorStrength => {
                write!(f, "the prior strength must be a finite number > 0")
            }
            EstimatorError::Band => write!(
                f,
                "the band (standard deviations and minimum shift) must be finite numbers >= 0"
            ),
            EstimatorError::MaxTrials => write!(f, "the trial cap must be at least 2"),
        }
    }
}

impl core::error::Error for EstimatorError {}

/// What one road lane was seen to do: trials and successes of its two parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LaneCounts {
    /// Steps from distance 0 or 9 (a car could have come into sight).
    pub arrival_trials: u32,
    /// Of those, steps to distance 8 (a car came into sight).
    pub arrivals: u32,
    /// Steps from a distance in `1..=8` (the ego could have closed in).
    pub closing_trials: u32,
    /// Of those, steps one grid closer.
    pub closings: u32,
}

/// A Beta posterior's mean and variance for `k` successes in `n` trials after a prior
/// of mean `q` and strength `s`.
fn posterior(q: f64, s: f64, k: u32, n: u32) -> (f64, f64) {
    let total = s + f64::from(n);
    let mean = (s * q + f64::from(k)) / total;
    // In (0, 1] for q in (0, 1], s > 0, k <= n; the clamp only guards rounding.
    let mean = mean.clamp(f64::MIN_POSITIVE, 1.0);
    (mean, mean * (1.0 - mean) / (total + 1.0))
}

/// Per-lane arrival and closing estimates from observed states (see the
/// [module docs](self)). A few dozen bytes, no allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrafficEstimator {
    prior: TrafficModel,
    config: EstimatorConfig,
    counts: PerRoadLane<LaneCounts>,
    previous: Option<State>,
}

impl TrafficEstimator {
    /// An estimator starting from `prior` (the image's training traffic), no observations.
    ///
    /// # Errors
    /// [`EstimatorError`] for a prior strength that is not finite and positive, a band
    /// that is not finite and non-negative, or a trial cap below 2.
    pub fn new(
        prior: TrafficModel,
        config: EstimatorConfig,
    ) -> Result<TrafficEstimator, EstimatorError> {
        if !(config.prior_strength.is_finite() && config.prior_strength > 0.0) {
            return Err(EstimatorError::PriorStrength);
        }
        let non_negative = |x: f32| x.is_finite() && x >= 0.0;
        if !(non_negative(config.band_sd) && non_negative(config.min_shift)) {
            return Err(EstimatorError::Band);
        }
        if config.max_trials < 2 {
            return Err(EstimatorError::MaxTrials);
        }
        Ok(TrafficEstimator {
            prior,
            config,
            counts: [LaneCounts::default(); ROAD_LANES],
            previous: None,
        })
    }

    /// The settings.
    pub const fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// The prior (the image's training traffic).
    pub const fn prior(&self) -> &TrafficModel {
        &self.prior
    }

    /// The counts so far, road lanes 1, 2, 3.
    pub const fn counts(&self) -> &PerRoadLane<LaneCounts> {
        &self.counts
    }

    /// Record the state of this control step: with the previous one, a trial of each
    /// lane's arrival or closing (pairs the model cannot produce count for nothing).
    pub fn observe(&mut self, state: State) {
        if let Some(previous) = self.previous {
            let cap = self.config.max_trials;
            for (k, counts) in RoadLane::ALL.iter().zip(self.counts.iter_mut()) {
                let (d, next) = (previous.distance(*k), state.distance(*k));
                if d == 0 || d == NO_CAR {
                    if next == ARRIVAL || next == NO_CAR {
                        count(
                            &mut counts.arrival_trials,
                            &mut counts.arrivals,
                            next == ARRIVAL,
                            cap,
                        );
                    }
                } else if next == d.saturating_sub(1) || next == d {
                    count(
                        &mut counts.closing_trials,
                        &mut counts.closings,
                        next != d,
                        cap,
                    );
                }
            }
        }
        self.previous = Some(state);
    }

    /// Forget the previous state (the next observation starts a new pair), keeping the
    /// counts: for a break in what the controller saw.
    pub fn interrupt(&mut self) {
        self.previous = None;
    }

    /// Each lane's posterior mean and variance of `(arrival, closing)`.
    pub fn posterior(&self) -> PerRoadLane<[(f64, f64); 2]> {
        let s = f64::from(self.config.prior_strength);
        let prior = self.prior.lanes();
        let mut out = [[(0.0, 0.0); 2]; ROAD_LANES];
        for ((o, q), c) in out.iter_mut().zip(prior).zip(self.counts) {
            *o = [
                posterior(q.arrival, s, c.arrivals, c.arrival_trials),
                posterior(q.closing, s, c.closings, c.closing_trials),
            ];
        }
        out
    }

    /// The estimate: each probability's posterior mean.
    pub fn estimate(&self) -> TrafficModel {
        let lanes = self.posterior().map(|[a, c]| LaneTraffic {
            arrival: a.0,
            closing: c.0,
        });
        // Every mean is in (0, 1]; the prior is the total fallback.
        TrafficModel::new(lanes).unwrap_or(self.prior)
    }

    /// The estimate in parts per million, `[arrival, closing]` per road lane (for
    /// statistics and telemetry).
    pub fn estimate_ppm(&self) -> PerRoadLane<[u32; 2]> {
        let ppm = |x: f64| libm::round(x * 1e6) as u32;
        self.estimate()
            .lanes()
            .map(|l| [ppm(l.arrival), ppm(l.closing)])
    }

    /// Whether the estimate has left the band around `planned` (the traffic the current
    /// policy was planned for): some parameter with at least `min_count` trials whose
    /// posterior mean is more than `max(band_sd * sd, min_shift)` from it.
    pub fn leaves_band(&self, planned: &TrafficModel) -> bool {
        let band_sd = f64::from(self.config.band_sd);
        let min_shift = f64::from(self.config.min_shift);
        let outside = |(mean, var): (f64, f64), t: f64, n: u32| {
            n >= self.config.min_count
                && libm::fabs(mean - t) > (band_sd * libm::sqrt(var)).max(min_shift)
        };
        self.posterior()
            .iter()
            .zip(planned.lanes())
            .zip(self.counts)
            .any(|(([a, c], t), n)| {
                outside(*a, t.arrival, n.arrival_trials) || outside(*c, t.closing, n.closing_trials)
            })
    }
}

/// One Bernoulli trial; at `cap` trials both counts are halved first.
fn count(trials: &mut u32, successes: &mut u32, success: bool, cap: u32) {
    if *trials >= cap {
        *trials /= 2;
        *successes /= 2;
    }
    *trials = trials.saturating_add(1);
    if success {
        *successes = successes.saturating_add(1);
    }
}

#[cfg(test)]
mod tests;
