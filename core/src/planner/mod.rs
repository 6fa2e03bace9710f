//! On-board re-planning: value iteration of the factored highway in fixed point, in slices.
//!
//! An image carries the learned reward (its reward section, or the projection and the
//! weights `w`). When the traffic changes, a vehicle can plan again for the new
//! [`TrafficModel`] with that reward instead of replaying a table planned for other
//! traffic. [`Planner`] does that without an allocator, without floats in the sweep, and
//! in slices of bounded work, so a control loop can spend a fixed amount of each period.
//!
//! ```
//! use hwirl_core::highway::{Lane, PAIRS, State, TrafficModel};
//! use hwirl_core::image::{
//!     EXAMPLE_SECRET_KEY, ImageBuilder, MAX_IMAGE_LEN, QuantizedReward, SigningKey, ValidImage,
//!     example_public_key,
//! };
//! use hwirl_core::planner::{PlanBuffers, PlanConfig, PlanReward, PlanStatus, Planner};
//! use hwirl_core::style::Style;
//! use hwirl_core::table::PackedPolicy;
//!
//! // An image whose reward is -1 in a collision, -1/2 off the road and 0 otherwise.
//! let codes: Vec<i16> = (0..PAIRS)
//!     .map(|pair| {
//!         let s = State::from_index((pair / 5) as u16).unwrap();
//!         if s.is_collision() { -32767 } else if s.is_off_road() { -16384 } else { 0 }
//!     })
//!     .collect();
//! let table = PackedPolicy::from_policy(&Style::LM3);
//! let mut bytes = vec![0u8; MAX_IMAGE_LEN];
//! let reward = QuantizedReward { scale: 1.0 / 32767.0, values: &codes };
//! let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
//! let n = ImageBuilder::new(&table).reward(reward).write_signed(&mut bytes, &key).unwrap();
//! let image = ValidImage::validate(&bytes[..n], &example_public_key()).unwrap();
//!
//! let reward = PlanReward::of(&image).unwrap();
//! let mut planner =
//!     Planner::new(&reward, 0.9, &TrafficModel::DEFAULT, PlanConfig::default()).unwrap();
//! let mut buffers = PlanBuffers::new();
//! // 200 backups of a traffic configuration per call, as a control loop would spend them.
//! let report = loop {
//!     if let PlanStatus::Done(report) = planner.step(&reward, &mut buffers, 200).unwrap() {
//!         break report;
//!     }
//! };
//! assert!(report.converged());
//! let plan = buffers.policy().unwrap();
//! // A car one grid ahead in the middle lane, free lanes beside it: the plan moves over.
//! let s = State::new(Lane::Middle, [9, 1, 9]).unwrap();
//! let to = plan.action(s).target();
//! assert!(to == Lane::Left || to == Lane::Right);
//! ```
//!
//! # The sweep
//!
//! The traffic factors over lanes and an action only sets the next lane, so one Bellman
//! backup of the 5 states that share a traffic configuration `t = (d1, d2, d3)` needs the
//! expected next value `W(a, t) = E[V(a, t')]` of each target lane `a` once; each has at
//! most 8 successors `t'`. Values are `i32` in units of `2^-shift` reward units; the
//! probabilities of each lane's two outcomes are Q16 integers that sum to exactly `2^16`
//! (so each expectation is a convex combination), the discount is Q32, products are
//! `i64`, and every rounding is to the nearest integer, halves up.
//!
//! The sweep is Jacobi (every backup reads the values of the previous sweep, as the host's
//! value iteration does and as MacQueen's bounds need) in one value array: traffic
//! configurations are visited in the order `0, 9, 8, ..., 1` of each distance. Distance
//! 0 moves to 8 or 9, 9 to 9 or 8, and `d` in `1..=8` to `d - 1` or `d`, all of them later
//! in that order, except `1 -> 0`. So a backup would read an already overwritten value
//! only of a configuration with a distance 0; the new values of the 271 such
//! configurations (`1000 - 9^3`, [`SAVED_CONFIGS`]) are held aside and copied into the
//! value array when the sweep's last backup is done. The successors, the classes of the
//! distances (0 and 9, or `1..=8`) and where each backup writes are tables made at compile
//! time, and the products of the lanes' probabilities are made once per plan, so a backup
//! does only its 40 multiply-adds, 25 reward comparisons and the roundings (see the
//! `kernel` module).
//!
//! # Stopping
//!
//! After each sweep, with `m` and `M` the smallest and largest change of a value,
//! MacQueen's bounds put the fixed point within `[V + g m, V + g M]`, `g = gamma / (1 -
//! gamma)`, plus the rounding of the arithmetic: one backup errs by at most
//! [`BACKUP_ERROR`] units, which the fixed point can amplify by `1 / (1 - gamma)`. The
//! planner stops when `g (M - m) / 2` is at most the tolerance (relative to the value
//! scale `max|r| / (1 - gamma)`, as the host's tolerance), when the span `M - m` is at the
//! floor the rounding leaves ([`FLOOR_SPAN`]), or at the sweep cap; then one more pass
//! writes the greedy policy (ties to the lowest action, as the host's solver breaks them).
//!
//! # Ranges (why nothing overflows)
//!
//! A raw reward (an int16 code of the reward section, or the projection's fixed-point dot
//! product) is within a bound `B` known before planning (`2^15`, or `128 sum |c_i|`),
//! and scaled by `2^shift` with the largest `shift` for which the value range
//! `cap = ceil((B 2^shift + 1) / (1 - gamma))` fits an `i32`. If every value is within
//! `±cap`, every expectation is too (a rounded convex combination of integers), and so is
//! every backup: `|r| + gamma cap + 1 <= cap`. Values start at 0 (or warm, from a plan
//! whose range was no larger), so they stay within `±cap` for any reward the image format
//! allows, any traffic and any discount up to [`MAX_DISCOUNT`]; every intermediate product
//! is below `2^63`, and a backed-up value and its change from the last sweep fit the
//! `i32` and `i64` they are stored in. The tests check this at the extremes with overflow
//! checks on.
//!
//! # Memory
//!
//! [`PlanBuffers`] holds everything the plan writes: 5,000 values (20,000 bytes), the
//! held new values of the 271 configurations with a distance 0 (5,420 bytes) and two
//! packed policies (the finished plan a controller drives with while the next one is
//! written; 3,000 bytes): [`PLAN_BUFFERS_LEN`] bytes in all. [`Planner`] itself is 280
//! bytes on x86-64 (the traffic's weights and the bookkeeping). The compile-time tables
//! (the sweep's 1,000 backups, 22 bytes each, and the ranks of the saved configurations)
//! are read-only data, in flash on a controller.

#[cfg(test)]
use crate::highway::ACTIONS;
use crate::highway::{Action, GRIDS, LANE_STRIDE, LANES, TrafficModel};
#[cfg(any(test, doc))]
use crate::projection::MAX_DISCOUNT;
#[cfg(test)]
use crate::projection::RewardTable;
use crate::projection::is_valid_discount;
use crate::table::ACTIONS_PER_GROUP;
#[cfg(test)]
use crate::table::PolicyTable;

/// Number of traffic configurations `(d1, d2, d3)`: 1,000.
pub const TRAFFIC_CONFIGS: usize = LANE_STRIDE;

/// Traffic configurations with at least one distance 0 (`1000 - 9^3` = 271): the ones
/// whose new values a sweep holds aside until it ends (see the [module docs](self)).
pub const SAVED_CONFIGS: usize = TRAFFIC_CONFIGS - (GRIDS - 1) * (GRIDS - 1) * (GRIDS - 1);

/// The largest error, in value units, that one fixed-point backup adds to the exact one
/// (the two roundings of the expectation, at most 1 together, and the rounding of the
/// discounted term, 1/2).
pub const BACKUP_ERROR: i64 = 2;

/// The span of a sweep's value changes at or below which the planner stops: the noise the
/// rounding of [`BACKUP_ERROR`] leaves on both sides.
pub const FLOOR_SPAN: i64 = 2 * BACKUP_ERROR;

/// Size in bytes of [`PlanBuffers`], the memory a plan writes.
pub const PLAN_BUFFERS_LEN: usize = core::mem::size_of::<PlanBuffers>();

// The goal for a controller: the plan's memory within 32 KB.
const _: () = assert!(PLAN_BUFFERS_LEN <= 32 * 1024);

/// Work units of one backup of a traffic configuration (its 5 states), and of copying or
/// clearing one configuration's 5 values.
const BACKUP_COST: u32 = 8;
const COPY_COST: u32 = 1;

/// Where a plan is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Clearing values out of range (a cold start), next traffic configuration.
    Clear(usize),
    /// Copying the held new values of the configurations with a distance 0 into the
    /// values at the end of a sweep, next rank.
    Commit(usize),
    /// Backing up, next position in the visiting order.
    Sweep(usize),
    /// Writing the greedy policy, next `(d1, d2)` pair (`d1 * 10 + d2`).
    Policy(usize),
    /// Finished.
    Done(PlanReport),
}

/// Value iteration of the highway for one reward, discount and traffic, in fixed point and
/// in slices (see the [module docs](self)).
#[derive(Clone, Debug)]
pub struct Planner {
    /// The traffic as the weights of a backup.
    weights: Weights,
    /// The discount in Q32, below `2^32`.
    gamma: u64,
    /// `2^32 - gamma`.
    one_minus_gamma: u64,
    /// The bound on the raw rewards the range is made for.
    raw_bound: i64,
    /// A raw reward `x` is `(x * multiplier + half) >> right_shift` value units: `x 2^shift`
    /// rounded.
    multiplier: i64,
    half: i64,
    right_shift: u32,
    /// Every value stays within `±cap`.
    cap: i64,
    /// The tolerance on MacQueen's half-width, in value units.
    tolerance: i64,
    max_sweeps: u32,
    /// Reward units per value unit.
    unit: f32,
    phase: Phase,
    sweeps: u32,
    /// The smallest and largest value change of the sweep under way.
    low: i64,
    high: i64,
    /// The last finished sweep's changes (for the report).
    last: (i64, i64),
}

impl Planner {
    /// A plan for `reward` at discount `gamma` in `traffic`. It starts warm from the
    /// values in the buffers the first [`Planner::step`] gets, when those are in this
    /// plan's range (a plan of the same reward and discount), else from 0.
    ///
    /// # Errors
    /// [`PlanError`] for a discount outside `(0, MAX_DISCOUNT]`, a negative or non-finite
    /// tolerance, or a sweep cap of 0.
    pub fn new(
        reward: &PlanReward<'_>,
        gamma: f32,
        traffic: &TrafficModel,
        config: PlanConfig,
    ) -> Result<Planner, PlanError> {
        if !is_valid_discount(gamma) {
            return Err(PlanError::Discount(gamma));
        }
        if !(config.tolerance.is_finite() && config.tolerance >= 0.0) {
            return Err(PlanError::Tolerance(config.tolerance));
        }
        if config.max_sweeps == 0 {
            return Err(PlanError::MaxSweeps);
        }
        // gamma <= 1 - 2^-20, so its Q32 form is at most 2^32 - 2^12: 1 - gamma >= 2^12.
        let gamma_q = ((f64::from(gamma) * GAMMA_ONE as f64 + 0.5) as u64).min(GAMMA_ONE - 4096);
        let one_minus_gamma = GAMMA_ONE.saturating_sub(gamma_q);
        let raw_bound = reward.raw_bound().max(1);
        let (shift, cap) = scale_for(raw_bound, one_minus_gamma);
        // The value scale max|r| / (1 - gamma) is cap, up to the rounding terms.
        let tolerance = (f64::from(config.tolerance) * cap as f64) as i64;
        let unit = libm::ldexpf(reward.raw_unit(), shift.saturating_neg());
        Ok(Planner {
            weights: Weights::new(traffic),
            gamma: gamma_q,
            one_minus_gamma,
            raw_bound,
            multiplier: 1i64 << shift.max(0).unsigned_abs(),
            half: match shift {
                0.. => 0,
                _ => 1i64 << shift.unsigned_abs().saturating_sub(1),
            },
            right_shift: shift.min(0).unsigned_abs(),
            cap,
            tolerance,
            max_sweeps: config.max_sweeps,
            unit,
            phase: Phase::Clear(0),
            sweeps: 0,
            low: i64::MAX,
            high: i64::MIN,
            last: (0, 0),
        })
    }

    /// Sweeps finished so far.
    pub const fn sweeps(&self) -> u32 {
        self.sweeps
    }

    /// The report of the finished plan, or `None` while it runs.
    pub const fn report(&self) -> Option<PlanReport> {
        match self.phase {
            Phase::Done(r) => Some(r),
            _ => None,
        }
    }

    /// The largest magnitude a value of this plan can take (in value units).
    pub const fn value_range(&self) -> i64 {
        self.cap
    }

    /// Reward units per value unit of [`PlanBuffers::value`].
    pub const fn value_unit(&self) -> f32 {
        self.unit
    }

    /// Run at most about `budget` backups of a traffic configuration (5 states each; a
    /// sweep is 1,000 of them, and the copies after each sweep cost about 34 more),
    /// always making progress. `reward` is the reward the plan was set up with. When the
    /// plan finishes, its policy replaces the published one in `buffers`.
    ///
    /// # Errors
    /// [`PlanError::RewardChanged`] for a reward whose values may exceed the range this
    /// plan was set up for (nothing is written then).
    pub fn step(
        &mut self,
        reward: &PlanReward<'_>,
        buffers: &mut PlanBuffers,
        budget: u32,
    ) -> Result<PlanStatus, PlanError> {
        if reward.raw_bound().max(1) > self.raw_bound {
            return Err(PlanError::RewardChanged);
        }
        // One copy of the loop per kind of reward, so the reward's lookup inlines.
        Ok(match reward {
            PlanReward::Table(t) => self.run(t, buffers, budget),
            PlanReward::Projection(p) => self.run(p, buffers, budget),
        })
    }

    /// [`Planner::step`] for one kind of reward.
    fn run<R: RawReward>(
        &mut self,
        reward: &R,
        buffers: &mut PlanBuffers,
        budget: u32,
    ) -> PlanStatus {
        let mut left = budget.saturating_mul(BACKUP_COST).max(1);
        loop {
            // Each phase spends from `left` and stops when it is used up or the phase ends.
            let next = match self.phase {
                Phase::Done(report) => return PlanStatus::Done(report),
                Phase::Clear(t) => self.clear(buffers, t, &mut left),
                Phase::Commit(r) => self.commit(buffers, r, &mut left),
                Phase::Sweep(k) => self.sweep(reward, buffers, k, &mut left),
                Phase::Policy(g) => self.policy(reward, buffers, g, &mut left),
            };
            self.phase = next;
            if let Phase::Done(report) = next {
                return PlanStatus::Done(report);
            }
            if left == 0 {
                return PlanStatus::Working;
            }
        }
    }

    fn clear(&self, buffers: &mut PlanBuffers, t: usize, left: &mut u32) -> Phase {
        *left = left.saturating_sub(COPY_COST);
        let warm = t == 0 && buffers.range <= self.cap;
        if !warm {
            if let Some(row) = buffers.values.get_mut(t) {
                *row = [0; LANES];
            }
            let next = t.saturating_add(1);
            if next < TRAFFIC_CONFIGS {
                return Phase::Clear(next);
            }
        }
        // The values are this plan's from now on (warm: they are within its range).
        buffers.range = self.cap;
        Phase::Sweep(0)
    }

    /// Back up the configurations from position `k` of the visiting order on while `left`
    /// lasts.
    fn sweep<R: RawReward>(
        &mut self,
        reward: &R,
        buffers: &mut PlanBuffers,
        mut k: usize,
        left: &mut u32,
    ) -> Phase {
        if self.right_shift == 0 {
            // Rewards scaled up (the reward sections): no rounding.
            let m = self.multiplier;
            self.sweep_scaled(reward, buffers, &mut k, left, |raw| raw.wrapping_mul(m));
        } else {
            let (half, shift) = (self.half, self.right_shift);
            self.sweep_scaled(reward, buffers, &mut k, left, |raw| {
                raw.wrapping_add(half) >> shift
            });
        }
        if k < TRAFFIC_CONFIGS {
            return Phase::Sweep(k);
        }
        Phase::Commit(0)
    }

    /// [`Planner::sweep`] with the rewards' scaling `scale` (one copy per scaling, so the
    /// branch leaves the loop).
    #[inline(always)]
    fn sweep_scaled<R: RawReward>(
        &mut self,
        reward: &R,
        buffers: &mut PlanBuffers,
        k: &mut usize,
        left: &mut u32,
        scale: impl Fn(i64) -> i64 + Copy,
    ) {
        let PlanBuffers { values, held, .. } = buffers;
        let (mut low, mut high) = (self.low, self.high);
        while let Some(backup) = SWEEP.get(*k) {
            // Every successor still has its previous value (module docs).
            let g = self.backup(backup, |u| values.get(usize::from(u)));
            let t = usize::from(backup.config);
            let mut new = values.get(t).copied().unwrap_or([0; LANES]);
            for (lane, v) in new.iter_mut().enumerate() {
                let (best, _) = self.best_by(&reward.raw_state(index(lane, t)), &g, scale);
                // |best|, |v| <= cap < 2^31 (module docs): the difference is exact.
                let change = best.wrapping_sub(i64::from(*v));
                low = low.min(change);
                high = high.max(change);
                // |best| <= cap <= i32::MAX: the conversion is exact.
                *v = best as i32;
            }
            let to = match backup.held {
                NOT_SAVED => values.get_mut(t),
                r => held.get_mut(usize::from(r)),
            };
            if let Some(to) = to {
                *to = new;
            }
            *left = left.saturating_sub(BACKUP_COST);
            *k = k.saturating_add(1);
            if *left == 0 {
                break;
            }
        }
        (self.low, self.high) = (low, high);
    }

    /// Copy the held values from rank `r` on into the values while `left` lasts; after
    /// the last, the sweep is over.
    fn commit(&mut self, buffers: &mut PlanBuffers, mut r: usize, left: &mut u32) -> Phase {
        let PlanBuffers { values, held, .. } = buffers;
        loop {
            let t = usize::from(SAVED_CONFIG.get(r).copied().unwrap_or(0));
            if let (Some(to), Some(row)) = (values.get_mut(t), held.get(r)) {
                *to = *row;
            }
            *left = left.saturating_sub(COPY_COST);
            r = r.saturating_add(1);
            if r >= SAVED_CONFIGS {
                break;
            }
            if *left == 0 {
                return Phase::Commit(r);
            }
        }
        self.sweeps = self.sweeps.saturating_add(1);
        let span = self.high.saturating_sub(self.low);
        self.last = (self.low, self.high);
        self.low = i64::MAX;
        self.high = i64::MIN;
        if self.within_tolerance(span) || span <= FLOOR_SPAN || self.sweeps >= self.max_sweeps {
            Phase::Policy(0)
        } else {
            Phase::Sweep(0)
        }
    }

    fn policy<R: RawReward>(
        &self,
        reward: &R,
        buffers: &mut PlanBuffers,
        g: usize,
        left: &mut u32,
    ) -> Phase {
        // Ten configurations (d1, d2, 0..9): the same ten-state group in every lane.
        let mut actions = [[Action::ALL[0]; ACTIONS_PER_GROUP]; LANES];
        for d3 in 0..GRIDS {
            let t = g.saturating_mul(GRIDS).saturating_add(d3);
            let Some(backup) = SWEEP.get(position(t)) else {
                continue;
            };
            let values = &buffers.values;
            let g = self.backup(backup, |u| values.get(usize::from(u)));
            for (lane, group) in actions.iter_mut().enumerate() {
                let (_, a) = self.best(&reward.raw_state(index(lane, t)), &g);
                if let Some(slot) = group.get_mut(d3) {
                    *slot = a;
                }
            }
        }
        let draft = buffers.draft_index();
        if let Some(policy) = buffers.policies.get_mut(draft) {
            for (lane, group) in actions.iter().enumerate() {
                policy.set_group(
                    lane.saturating_mul(TRAFFIC_CONFIGS / GRIDS)
                        .saturating_add(g),
                    group,
                );
            }
        }
        *left = left.saturating_sub(BACKUP_COST.saturating_mul(GRIDS as u32));
        let next = g.saturating_add(1);
        if next < TRAFFIC_CONFIGS / GRIDS {
            return Phase::Policy(next);
        }
        buffers.published = Some(draft);
        let (low, high) = self.last;
        let span = high.saturating_sub(low);
        // |V* - V| <= (gamma max(|m|, |M|) + BACKUP_ERROR) / (1 - gamma), in value units.
        let g_ratio = self.gamma as f64 / self.one_minus_gamma as f64;
        let edge = low.unsigned_abs().max(high.unsigned_abs()) as f64;
        let rounding = BACKUP_ERROR as f64 * GAMMA_ONE as f64 / self.one_minus_gamma as f64;
        let error = g_ratio * edge + rounding;
        // Up to the constant g (m + M) / 2 shared by every state: half of g (M - m).
        let relative = g_ratio * span as f64 / 2.0 + rounding;
        let within = self.within_tolerance(span);
        let at_floor = span <= FLOOR_SPAN && !within;
        let report = PlanReport {
            sweeps: self.sweeps,
            converged: within || at_floor,
            at_floor,
            value_error: (error * f64::from(self.unit)) as f32,
            relative_error: (relative * f64::from(self.unit)) as f32,
        };
        Phase::Done(report)
    }

    /// MacQueen's half-width within the tolerance: `gamma span / (2 (1 - gamma)) <=
    /// tolerance`, in integers.
    fn within_tolerance(&self, span: i64) -> bool {
        let lhs = u128::from(span.unsigned_abs()).saturating_mul(u128::from(self.gamma));
        let rhs = u128::from(self.tolerance.unsigned_abs())
            .saturating_mul(2)
            .saturating_mul(u128::from(self.one_minus_gamma));
        lhs <= rhs
    }
}

/// The traffic configuration at position `k` of the visiting order.
#[cfg(test)]
fn visit(k: usize) -> usize {
    SWEEP.get(k).map_or(0, |b| usize::from(b.config))
}

/// The dense index of state `(lane, t)`.
const fn index(lane: usize, t: usize) -> usize {
    lane.saturating_mul(TRAFFIC_CONFIGS).saturating_add(t)
}

mod buffers;
mod kernel;
mod order;
mod reward;
mod settings;

pub use buffers::PlanBuffers;
use kernel::{GAMMA_ONE, Weights, scale_for};
#[cfg(test)]
use order::SAVED_RANK;
#[cfg(test)]
use order::has_zero;
use order::{NOT_SAVED, SAVED_CONFIG, SWEEP, position};
use reward::RawReward;
pub use reward::{DEFAULT_DISCOUNT, PlanReward};
pub use settings::{PlanConfig, PlanError, PlanReport, PlanStatus};

#[cfg(test)]
mod tests;
