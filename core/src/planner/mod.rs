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
//! in that order, except `1 -> 0`. So a backup reads an already overwritten value only for
//! a configuration with a distance 0; the 271 such configurations (`1000 - 9^3`) are
//! copied aside at the start of each sweep ([`SAVED_CONFIGS`]).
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
//! is below `2^63`. The tests check this at the extremes with overflow checks on.
//!
//! # Memory
//!
//! [`PlanBuffers`] holds everything the plan writes: 5,000 values (20,000 bytes), the
//! 271 saved configurations (5,420 bytes) and two packed policies (the finished plan a
//! controller drives with while the next one is written; 3,000 bytes):
//! [`PLAN_BUFFERS_LEN`] bytes in all. [`Planner`] itself is a few dozen bytes.

use core::fmt;

use crate::highway::{
    ACTIONS, ARRIVAL, Action, GRIDS, LANE_STRIDE, LANES, NO_CAR, ROAD_LANES, RoadLane, TrafficModel,
};
#[cfg(test)]
use crate::projection::RewardTable;
use crate::projection::{MAX_DISCOUNT, is_valid_discount};
use crate::table::ACTIONS_PER_GROUP;
#[cfg(test)]
use crate::table::PolicyTable;

/// Number of traffic configurations `(d1, d2, d3)`: 1,000.
pub const TRAFFIC_CONFIGS: usize = LANE_STRIDE;

/// Traffic configurations with at least one distance 0 (`1000 - 9^3` = 271): the ones a
/// sweep copies aside (see the [module docs](self)).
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

/// Probability one in Q16.
const PROB_ONE: u64 = 1 << 16;

/// The discount one in Q32.
const GAMMA_ONE: u64 = 1 << 32;

/// Work units of one backup of a traffic configuration (its 5 states), and of copying or
/// clearing one configuration's 5 values.
const BACKUP_COST: u32 = 8;
const COPY_COST: u32 = 1;

/// Settings of a plan.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct PlanConfig {
    /// Stop when MacQueen's half-width is at most this fraction of the value scale
    /// `max|r| / (1 - gamma)` (default `1e-6`; the arithmetic's floor, [`FLOOR_SPAN`],
    /// stops a plan that cannot get there).
    pub tolerance: f32,
    /// The sweep cap (default 10,000).
    pub max_sweeps: u32,
}

impl Default for PlanConfig {
    fn default() -> Self {
        PlanConfig {
            tolerance: 1e-6,
            max_sweeps: 10_000,
        }
    }
}

impl PlanConfig {
    /// The defaults with another relative tolerance.
    pub const fn with_tolerance(mut self, tolerance: f32) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// The defaults with another sweep cap.
    pub const fn with_max_sweeps(mut self, max_sweeps: u32) -> Self {
        self.max_sweeps = max_sweeps;
        self
    }
}

/// Why a [`Planner`] could not be set up.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PlanError {
    /// The discount is not in `(0, MAX_DISCOUNT]`.
    Discount(f32),
    /// The tolerance is not a finite number `>= 0`.
    Tolerance(f32),
    /// The sweep cap is 0.
    MaxSweeps,
    /// [`Planner::step`] got a reward whose values may exceed the range the plan was set
    /// up for (another reward than [`Planner::new`] got).
    RewardChanged,
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PlanError::Discount(g) => {
                write!(f, "discount {g} is not in (0, {MAX_DISCOUNT}]")
            }
            PlanError::Tolerance(t) => write!(f, "tolerance {t} is not a finite number >= 0"),
            PlanError::MaxSweeps => f.write_str("the sweep cap must be at least 1"),
            PlanError::RewardChanged => {
                f.write_str("the reward is not the one the plan was set up for")
            }
        }
    }
}

impl core::error::Error for PlanError {}

/// How a finished plan ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanReport {
    sweeps: u32,
    converged: bool,
    at_floor: bool,
    value_error: f32,
    relative_error: f32,
}

impl PlanReport {
    /// Sweeps run.
    pub const fn sweeps(&self) -> u32 {
        self.sweeps
    }

    /// Whether the tolerance or the arithmetic's floor was reached (false: the cap).
    pub const fn converged(&self) -> bool {
        self.converged
    }

    /// Whether the plan stopped at the arithmetic's floor ([`FLOOR_SPAN`]) before the
    /// tolerance.
    pub const fn at_floor(&self) -> bool {
        self.at_floor
    }

    /// A bound, in reward units, on the sup-norm distance of the planned values from the
    /// exact values of the quantized traffic model (MacQueen's bound of the last sweep plus
    /// the rounding).
    pub const fn value_error(&self) -> f32 {
        self.value_error
    }

    /// The same bound up to one constant shared by every state (MacQueen's half-width
    /// plus the rounding): what decides the policy, since a constant added to every value
    /// changes no action. Two actions of one state whose exact Q-values differ by more than
    /// twice this are ordered alike by the plan and by an exact solve.
    pub const fn relative_error(&self) -> f32 {
        self.relative_error
    }
}

/// What one [`Planner::step`] left.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanStatus {
    /// The plan goes on: call `step` again.
    Working,
    /// The plan is finished and its policy published ([`PlanBuffers::policy`]).
    Done(PlanReport),
}

/// The two outcomes of one lane's distance with their Q16 probabilities (summing to
/// `2^16`).
type Outcomes = [(u16, u32); 2];

/// Where a plan is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Clearing values out of range (a cold start), next traffic configuration.
    Clear(usize),
    /// Copying the configurations with a distance 0, next rank.
    Save(usize),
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
    /// Per road lane and distance: the two next distances and their Q16 probabilities.
    outcomes: [[Outcomes; GRIDS]; ROAD_LANES],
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
        let outcomes = RoadLane::ALL.map(|k| {
            let t = traffic.lane(k);
            let (arrival, closing) = (q16(t.arrival), q16(t.closing));
            let mut row = [[(0u16, 0u32); 2]; GRIDS];
            for (d, slot) in (0u16..).zip(row.iter_mut()) {
                let (a, p, b) = if d == 0 || d == u16::from(NO_CAR) {
                    (u16::from(ARRIVAL), arrival, u16::from(NO_CAR))
                } else {
                    (d.saturating_sub(1), closing, d)
                };
                *slot = [(a, p), (b, (PROB_ONE as u32).saturating_sub(p))];
            }
            row
        });
        // The value scale max|r| / (1 - gamma) is cap, up to the rounding terms.
        let tolerance = (f64::from(config.tolerance) * cap as f64) as i64;
        let unit = libm::ldexpf(reward.raw_unit(), shift.saturating_neg());
        Ok(Planner {
            outcomes,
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
    /// sweep is 1,000 of them, and the copies before each sweep cost about 34 more),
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
            let (next, cost) = match self.phase {
                Phase::Done(report) => return PlanStatus::Done(report),
                Phase::Clear(t) => self.clear(buffers, t),
                Phase::Save(r) => self.save(buffers, r),
                Phase::Sweep(k) => self.sweep(reward, buffers, k),
                Phase::Policy(g) => self.policy(reward, buffers, g),
            };
            self.phase = next;
            if let Phase::Done(report) = next {
                return PlanStatus::Done(report);
            }
            left = left.saturating_sub(cost);
            if left == 0 {
                return PlanStatus::Working;
            }
        }
    }

    fn clear(&self, buffers: &mut PlanBuffers, t: usize) -> (Phase, u32) {
        if t == 0 && buffers.range <= self.cap {
            // Warm: the values are within this plan's range.
            return (Phase::Save(0), COPY_COST);
        }
        if let Some(row) = buffers.values.get_mut(t) {
            *row = [0; LANES];
        }
        let next = t.saturating_add(1);
        if next < TRAFFIC_CONFIGS {
            (Phase::Clear(next), COPY_COST)
        } else {
            buffers.range = 0;
            (Phase::Save(0), COPY_COST)
        }
    }

    fn save(&self, buffers: &mut PlanBuffers, r: usize) -> (Phase, u32) {
        let t = usize::from(SAVED_CONFIG.get(r).copied().unwrap_or(0));
        let row = buffers.values.get(t).copied().unwrap_or([0; LANES]);
        if let Some(saved) = buffers.saved.get_mut(r) {
            *saved = row;
        }
        let next = r.saturating_add(1);
        if next < SAVED_CONFIGS {
            (Phase::Save(next), COPY_COST)
        } else {
            // The values are this plan's from now on.
            buffers.range = self.cap;
            (Phase::Sweep(0), COPY_COST)
        }
    }

    fn sweep<R: RawReward>(
        &mut self,
        reward: &R,
        buffers: &mut PlanBuffers,
        k: usize,
    ) -> (Phase, u32) {
        let t = visit(k);
        let g = {
            let values = &buffers.values;
            let saved = &buffers.saved;
            self.discounted(&self.expected(t, |u| match SAVED_RANK.get(u) {
                Some(&r) if r != NOT_SAVED => saved.get(usize::from(r)),
                _ => values.get(u),
            }))
        };
        if let Some(row) = buffers.values.get_mut(t) {
            for (lane, v) in row.iter_mut().enumerate() {
                let (best, _) = self.best(&reward.raw_state(index(lane, t)), &g);
                let change = best.saturating_sub(i64::from(*v));
                self.low = self.low.min(change);
                self.high = self.high.max(change);
                // |best| <= cap <= i32::MAX (module docs): the conversion is exact.
                *v = i32::try_from(best).unwrap_or(0);
            }
        }
        let next = k.saturating_add(1);
        if next < TRAFFIC_CONFIGS {
            return (Phase::Sweep(next), BACKUP_COST);
        }
        self.sweeps = self.sweeps.saturating_add(1);
        let span = self.high.saturating_sub(self.low);
        self.last = (self.low, self.high);
        self.low = i64::MAX;
        self.high = i64::MIN;
        if self.within_tolerance(span) || span <= FLOOR_SPAN || self.sweeps >= self.max_sweeps {
            (Phase::Policy(0), BACKUP_COST)
        } else {
            (Phase::Save(0), BACKUP_COST)
        }
    }

    fn policy<R: RawReward>(
        &self,
        reward: &R,
        buffers: &mut PlanBuffers,
        g: usize,
    ) -> (Phase, u32) {
        // Ten configurations (d1, d2, 0..9): the same ten-state group in every lane.
        let mut actions = [[Action::ALL[0]; ACTIONS_PER_GROUP]; LANES];
        for d3 in 0..GRIDS {
            let t = g.saturating_mul(GRIDS).saturating_add(d3);
            let values = &buffers.values;
            let g = self.discounted(&self.expected(t, |u| values.get(u)));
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
        let cost = BACKUP_COST.saturating_mul(GRIDS as u32);
        let next = g.saturating_add(1);
        if next < TRAFFIC_CONFIGS / GRIDS {
            return (Phase::Policy(next), cost);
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
        (Phase::Done(report), cost)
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

    /// `W(a, t)` for every target lane `a`: the expected next value. `source(t')` gives
    /// the previous sweep's values of configuration `t'` (one per lane).
    // The ranges of the module docs: |value| < 2^31 and the weights of a sum add up to
    // 2^32 (or 2^16), so every product and partial sum is below 2^63.
    #[allow(clippy::arithmetic_side_effects)]
    fn expected<'s>(
        &self,
        t: usize,
        source: impl Fn(usize) -> Option<&'s [i32; LANES]>,
    ) -> [i64; LANES] {
        let d = DIGITS.get(t).copied().unwrap_or([0; ROAD_LANES]);
        let none = [(0u16, 0u32); 2];
        let [o1, o2, o3] = [0, 1, 2].map(|k| {
            let digit = usize::from(d.get(k).copied().unwrap_or(0));
            self.outcomes
                .get(k)
                .and_then(|lane| lane.get(digit))
                .copied()
                .unwrap_or(none)
        });
        // The (d2, d3) outcomes with their Q32 weights, and where each of the eight
        // successors' values are (d1 outcome major), resolved once for the five lanes.
        let mut q23 = [(0usize, 0u64); 4];
        for (slot, (&(n2, p2), &(n3, p3))) in q23.iter_mut().zip(
            o2.iter()
                .flat_map(|x| core::iter::repeat_n(x, 2))
                .zip(o3.iter().cycle()),
        ) {
            *slot = (
                usize::from(n2) * GRIDS + usize::from(n3),
                u64::from(p2) * u64::from(p3),
            );
        }
        let mut sum = [0i64; LANES];
        for &(n1, p1) in &o1 {
            let base = usize::from(n1) * GRIDS * GRIDS;
            let mut x = [0i64; LANES];
            for &(n23, q) in &q23 {
                let values = source(base + n23).copied().unwrap_or([0; LANES]);
                for (xl, v) in x.iter_mut().zip(values) {
                    *xl += q as i64 * i64::from(v);
                }
            }
            for (sl, xl) in sum.iter_mut().zip(x) {
                *sl += i64::from(p1) * round_shift(xl, 32);
            }
        }
        sum.map(|x| round_shift(x, 16))
    }

    /// `round(gamma W(a, t))` for every target lane `a`.
    // |w| <= cap < 2^31 and gamma < 2^32: each product is below 2^63.
    #[allow(clippy::arithmetic_side_effects)]
    fn discounted(&self, w: &[i64; LANES]) -> [i64; LANES] {
        w.map(|x| round_shift(self.gamma as i64 * x, 32))
    }

    /// The best backed-up value of a state whose raw rewards are `raw` (one per action),
    /// with `g` from [`Planner::discounted`], and its action (ties to the lowest).
    // |raw| <= raw_bound, so |r| <= cap - gamma cap - 1 (module docs): no sum overflows.
    #[allow(clippy::arithmetic_side_effects)]
    fn best(&self, raw: &[i64; ACTIONS], g: &[i64; LANES]) -> (i64, Action) {
        let mut best = (i64::MIN, Action::ALL[0]);
        if self.right_shift == 0 {
            // Rewards scaled up (the reward sections): no rounding.
            for ((&action, &raw), &ga) in Action::ALL.iter().zip(raw).zip(g) {
                let q = raw * self.multiplier + ga;
                if q > best.0 {
                    best = (q, action);
                }
            }
        } else {
            for ((&action, &raw), &ga) in Action::ALL.iter().zip(raw).zip(g) {
                let q = ((raw + self.half) >> self.right_shift) + ga;
                if q > best.0 {
                    best = (q, action);
                }
            }
        }
        best
    }
}

/// The largest `shift` in `-48..=24` for which `cap = ceil((B 2^shift + 1) 2^32 / (2^32 -
/// gamma))` fits an `i32` (with `B` the raw bound, rounded up after a right shift), and
/// that cap.
fn scale_for(raw_bound: i64, one_minus_gamma: u64) -> (i32, i64) {
    let limit = u128::from(i32::MAX.unsigned_abs());
    let cap_of = |shift: i32| -> u128 {
        let b = u128::from(raw_bound.unsigned_abs());
        let r = if shift >= 0 {
            b << shift.unsigned_abs()
        } else {
            (b >> shift.unsigned_abs()).saturating_add(1)
        };
        let num = r.saturating_add(1).saturating_mul(u128::from(GAMMA_ONE));
        num.div_ceil(u128::from(one_minus_gamma.max(1)))
    };
    let mut shift = 24;
    while shift > -48 && cap_of(shift) > limit {
        shift = shift.saturating_sub(1);
    }
    let cap = i64::try_from(cap_of(shift).min(limit)).unwrap_or(i64::from(i32::MAX));
    (shift, cap)
}

/// A probability in `(0, 1]` as Q16, `0..=2^16`.
fn q16(p: f64) -> u32 {
    ((p * PROB_ONE as f64 + 0.5) as u32).min(PROB_ONE as u32)
}

/// `x / 2^n` rounded to the nearest integer, halves up (`1 <= n <= 62`, `|x| < 2^63 -
/// 2^(n-1)`).
#[allow(clippy::arithmetic_side_effects)]
const fn round_shift(x: i64, n: u32) -> i64 {
    (x + (1 << (n - 1))) >> n
}

/// The traffic configuration at position `k` of the visiting order.
fn visit(k: usize) -> usize {
    usize::from(VISIT.get(k).copied().unwrap_or(0))
}

/// The dense index of state `(lane, t)`.
const fn index(lane: usize, t: usize) -> usize {
    lane.saturating_mul(TRAFFIC_CONFIGS).saturating_add(t)
}

mod buffers;
mod order;
mod reward;

pub use buffers::PlanBuffers;
#[cfg(test)]
use order::has_zero;
use order::{DIGITS, NOT_SAVED, SAVED_CONFIG, SAVED_RANK, VISIT};
use reward::RawReward;
pub use reward::{DEFAULT_DISCOUNT, PlanReward};

#[cfg(test)]
mod tests;
