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
//!     if let PlanStatus::Done(report) = planner.step(&reward, &mut buffers, 200) {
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
//! product) is clamped to a bound `B` known before planning (`2^15`, or `128 sum |c_i|`),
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
    ACTIONS, ARRIVAL, Action, GRIDS, LANE_STRIDE, LANES, NO_CAR, PAIRS, ROAD_LANES, RoadLane,
    STATES, TrafficModel,
};
use crate::image::ValidImage;
use crate::projection::{MAX_DISCOUNT, Projection, RewardTable, is_valid_discount};
use crate::table::{ACTIONS_PER_GROUP, PackedPolicy, PolicyTable};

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

/// The visiting order of one distance within a sweep (see the [module docs](self)).
const ORDER: [u8; GRIDS] = [0, 9, 8, 7, 6, 5, 4, 3, 2, 1];

/// Probability one in Q16.
const PROB_ONE: u64 = 1 << 16;

/// The discount one in Q32.
const GAMMA_ONE: u64 = 1 << 32;

/// Work units of one backup of a traffic configuration (its 5 states), and of copying or
/// clearing one configuration's 5 values.
const BACKUP_COST: u32 = 8;
const COPY_COST: u32 = 1;

/// Marks a configuration without a distance 0 in [`SAVED_RANK`].
const NOT_SAVED: u16 = u16::MAX;

/// Whether configuration `t` has a distance 0.
const fn has_zero(t: usize) -> bool {
    t.is_multiple_of(GRIDS) || (t / GRIDS).is_multiple_of(GRIDS) || t / (GRIDS * GRIDS) == 0
}

// Compile time: an index out of bounds is a build error, not a run-time panic.
#[allow(clippy::indexing_slicing, clippy::arithmetic_side_effects)]
const fn saved_tables() -> ([u16; TRAFFIC_CONFIGS], [u16; SAVED_CONFIGS]) {
    let mut rank = [NOT_SAVED; TRAFFIC_CONFIGS];
    let mut config = [0u16; SAVED_CONFIGS];
    let mut t = 0;
    let mut r = 0;
    while t < TRAFFIC_CONFIGS {
        if has_zero(t) {
            rank[t] = r as u16;
            config[r] = t as u16;
            r += 1;
        }
        t += 1;
    }
    assert!(r == SAVED_CONFIGS);
    (rank, config)
}

const SAVED: ([u16; TRAFFIC_CONFIGS], [u16; SAVED_CONFIGS]) = saved_tables();
/// The position of configuration `t` among the saved ones, or [`NOT_SAVED`].
static SAVED_RANK: [u16; TRAFFIC_CONFIGS] = SAVED.0;
/// The saved configurations in increasing order.
static SAVED_CONFIG: [u16; SAVED_CONFIGS] = SAVED.1;

/// The reward a [`Planner`] plans for, from a validated image.
// The projection variant is larger (its per-feature arrays, about 440 bytes), but a
// reward is made once per plan and passed by reference: boxing is not an option without
// an allocator.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanReward<'a> {
    /// The image's reward section: int16 codes with one scale.
    Table(RewardTable<'a>),
    /// The image's projection: `R(s,a) = sum_i w_i s_i phi_i(s,a)` in fixed point.
    Projection(Projection<'a>),
}

impl<'a> PlanReward<'a> {
    /// The reward an image carries: its reward section if it has one, else its
    /// projection; `None` for an image with neither (it can only replay its table).
    pub fn of(image: &ValidImage<'a>) -> Option<PlanReward<'a>> {
        image
            .reward()
            .map(PlanReward::Table)
            .or_else(|| image.projection().map(PlanReward::Projection))
    }

    /// The raw integer reward of a dense pair index.
    fn raw(&self, pair: usize) -> i64 {
        match self {
            PlanReward::Table(t) => i64::from(t.quantized_pair(pair)),
            PlanReward::Projection(p) => p.reward_fixed_pair(pair),
        }
    }

    /// A bound on `|raw|` for any bytes the image format accepts.
    fn raw_bound(&self) -> i64 {
        match self {
            PlanReward::Table(_) => 1 << 15,
            PlanReward::Projection(p) => p.reward_fixed_bound(),
        }
    }

    /// The reward of one raw unit.
    fn raw_unit(&self) -> f32 {
        match self {
            PlanReward::Table(t) => t.scale(),
            PlanReward::Projection(p) => p.reward_unit(),
        }
    }
}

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
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PlanError::Discount(g) => {
                write!(f, "discount {g} is not in (0, {MAX_DISCOUNT}]")
            }
            PlanError::Tolerance(t) => write!(f, "tolerance {t} is not a finite number >= 0"),
            PlanError::MaxSweeps => f.write_str("the sweep cap must be at least 1"),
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

/// The memory a plan writes, owned by the caller (a `static` on a controller): values,
/// the saved configurations, and two packed policies.
#[derive(Clone, Debug)]
pub struct PlanBuffers {
    values: [i32; STATES],
    saved: [i32; SAVED_CONFIGS * LANES],
    policies: [PackedPolicy; 2],
    published: Option<usize>,
    range: i64,
}

impl Default for PlanBuffers {
    fn default() -> Self {
        PlanBuffers::new()
    }
}

impl PlanBuffers {
    /// Empty buffers: values 0, no policy.
    pub const fn new() -> PlanBuffers {
        PlanBuffers {
            values: [0; STATES],
            saved: [0; SAVED_CONFIGS * LANES],
            policies: [PackedPolicy::ZERO, PackedPolicy::ZERO],
            published: None,
            range: 0,
        }
    }

    /// The policy of the last finished plan, or `None` before one finished (or after
    /// [`PlanBuffers::forget`]).
    pub fn policy(&self) -> Option<PolicyTable<'_>> {
        self.published
            .and_then(|i| self.policies.get(i))
            .map(PackedPolicy::table)
    }

    /// The values, state-index order, in the units of the plan that wrote them.
    pub const fn values(&self) -> &[i32; STATES] {
        &self.values
    }

    /// Forget the finished plan and the values (as at a reset: the image's table is the
    /// policy again).
    pub fn forget(&mut self) {
        self.published = None;
        self.values = [0; STATES];
        self.range = 0;
    }

    /// The policy buffer a plan writes: the one not published.
    fn draft_index(&self) -> usize {
        match self.published {
            Some(0) => 1,
            _ => 0,
        }
    }
}

/// The two outcomes of one lane's distance with their Q16 probabilities (summing to
/// `2^16`).
type Outcomes = [(usize, u64); 2];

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
    /// Per road lane: the Q16 arrival and closing probabilities.
    traffic: [[u64; 2]; ROAD_LANES],
    /// The discount in Q32, below `2^32`.
    gamma: u64,
    /// `2^32 - gamma`.
    one_minus_gamma: u64,
    /// Rewards are clamped to `±raw_bound` and scaled by `2^shift`.
    raw_bound: i64,
    shift: i32,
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
        let traffic = RoadLane::ALL.map(|k| {
            let t = traffic.lane(k);
            [q16(t.arrival), q16(t.closing)]
        });
        // The value scale max|r| / (1 - gamma) is cap, up to the rounding terms.
        let tolerance = (f64::from(config.tolerance) * cap as f64) as i64;
        let unit = libm::ldexpf(reward.raw_unit(), shift.saturating_neg());
        Ok(Planner {
            traffic,
            gamma: gamma_q,
            one_minus_gamma,
            raw_bound,
            shift,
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

    /// Reward units per value unit of [`PlanBuffers::values`].
    pub const fn value_unit(&self) -> f32 {
        self.unit
    }

    /// Run at most about `budget` backups of a traffic configuration (5 states each; a
    /// sweep is 1,000 of them, and the copies before each sweep cost about 34 more),
    /// always making progress. `reward` must be the reward the plan was set up with (a
    /// different one is clamped to the same range: never an overflow, but a meaningless
    /// plan). When the plan finishes, its policy replaces the published one in `buffers`.
    pub fn step(
        &mut self,
        reward: &PlanReward<'_>,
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
        for lane in 0..LANES {
            if let Some(v) = buffers.values.get_mut(index(lane, t)) {
                *v = 0;
            }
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
        for lane in 0..LANES {
            let v = buffers.values.get(index(lane, t)).copied().unwrap_or(0);
            if let Some(s) = buffers.saved.get_mut(saved_index(r, lane)) {
                *s = v;
            }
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

    fn sweep(
        &mut self,
        reward: &PlanReward<'_>,
        buffers: &mut PlanBuffers,
        k: usize,
    ) -> (Phase, u32) {
        let t = visit(k);
        let w = {
            let values = &buffers.values;
            let saved = &buffers.saved;
            self.expected(t, |lane, u| {
                let at = match SAVED_RANK.get(u) {
                    Some(&r) if r != NOT_SAVED => saved.get(saved_index(usize::from(r), lane)),
                    _ => values.get(index(lane, u)),
                };
                i64::from(at.copied().unwrap_or(0))
            })
        };
        for lane in 0..LANES {
            let (best, _) = self.best(reward, lane, t, &w);
            if let Some(v) = buffers.values.get_mut(index(lane, t)) {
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

    fn policy(&self, reward: &PlanReward<'_>, buffers: &mut PlanBuffers, g: usize) -> (Phase, u32) {
        // Ten configurations (d1, d2, 0..9): the same ten-state group in every lane.
        let mut actions = [[Action::ALL[0]; ACTIONS_PER_GROUP]; LANES];
        for d3 in 0..GRIDS {
            let t = g.saturating_mul(GRIDS).saturating_add(d3);
            let values = &buffers.values;
            let w = self.expected(t, |lane, u| {
                i64::from(values.get(index(lane, u)).copied().unwrap_or(0))
            });
            for (lane, group) in actions.iter_mut().enumerate() {
                let (_, a) = self.best(reward, lane, t, &w);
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

    /// The two outcomes of road lane `k` from distance `d`, with Q16 probabilities.
    fn outcomes(&self, k: usize, d: usize) -> Outcomes {
        let [arrival, closing] = self.traffic.get(k).copied().unwrap_or([PROB_ONE, PROB_ONE]);
        let (a, p, b) = if d == 0 || d == usize::from(NO_CAR) {
            (usize::from(ARRIVAL), arrival, usize::from(NO_CAR))
        } else {
            (d.saturating_sub(1), closing, d)
        };
        [(a, p), (b, PROB_ONE.saturating_sub(p))]
    }

    /// `W(a, t)` for every target lane `a`: the expected next value, `read(a, t')` giving
    /// the previous sweep's value of state `(a, t')`.
    // The ranges of the module docs: |value| < 2^31 and the weights of a sum add up to
    // 2^32 (or 2^16), so every product and partial sum is below 2^63.
    #[allow(clippy::arithmetic_side_effects)]
    fn expected(&self, t: usize, read: impl Fn(usize, usize) -> i64) -> [i64; LANES] {
        let d = [t / (GRIDS * GRIDS), (t / GRIDS) % GRIDS, t % GRIDS];
        let [o1, o2, o3] = [0, 1, 2].map(|k| self.outcomes(k, d.get(k).copied().unwrap_or(0)));
        let mut q23 = [(0usize, 0u64); 4];
        for (slot, (&(n2, p2), &(n3, p3))) in q23.iter_mut().zip(
            o2.iter()
                .flat_map(|x| core::iter::repeat_n(x, 2))
                .zip(o3.iter().cycle()),
        ) {
            *slot = (n2 * GRIDS + n3, p2 * p3);
        }
        let mut w = [0i64; LANES];
        for (lane, out) in w.iter_mut().enumerate() {
            let mut sum = 0i64;
            for &(n1, p1) in &o1 {
                let base = n1 * GRIDS * GRIDS;
                let mut x = 0i64;
                for &(n23, q) in &q23 {
                    x += q as i64 * read(lane, base + n23);
                }
                sum += p1 as i64 * round_shift(x, 32);
            }
            *out = round_shift(sum, 16);
        }
        w
    }

    /// The best backed-up value of state `(lane, t)` and its action (ties to the lowest).
    #[allow(clippy::arithmetic_side_effects)]
    fn best(
        &self,
        reward: &PlanReward<'_>,
        lane: usize,
        t: usize,
        w: &[i64; LANES],
    ) -> (i64, Action) {
        let pair = (lane * TRAFFIC_CONFIGS + t) * ACTIONS;
        let mut best = (i64::MIN, Action::ALL[0]);
        for (a, (&action, &wa)) in Action::ALL.iter().zip(w).enumerate() {
            let raw = if pair + a < PAIRS {
                reward.raw(pair + a)
            } else {
                0
            };
            let raw = raw.clamp(-self.raw_bound, self.raw_bound);
            let r = if self.shift >= 0 {
                raw << self.shift
            } else {
                round_shift(raw, self.shift.unsigned_abs())
            };
            // |wa| <= cap < 2^31 and gamma < 2^32: the product is below 2^63.
            let q = r + round_shift(self.gamma as i64 * wa, 32);
            if q > best.0 {
                best = (q, action);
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
fn q16(p: f64) -> u64 {
    ((p * PROB_ONE as f64 + 0.5) as u64).min(PROB_ONE)
}

/// `x / 2^n` rounded to the nearest integer, halves up (`1 <= n <= 62`, `|x| < 2^63 -
/// 2^(n-1)`).
#[allow(clippy::arithmetic_side_effects)]
const fn round_shift(x: i64, n: u32) -> i64 {
    (x + (1 << (n - 1))) >> n
}

/// The traffic configuration at position `k` of the visiting order.
fn visit(k: usize) -> usize {
    let digit = |i: usize| usize::from(ORDER.get(i % GRIDS).copied().unwrap_or(0));
    let (o1, o2, o3) = (k / (GRIDS * GRIDS), k / GRIDS, k);
    digit(o1)
        .saturating_mul(GRIDS * GRIDS)
        .saturating_add(digit(o2).saturating_mul(GRIDS))
        .saturating_add(digit(o3))
}

/// The dense index of state `(lane, t)`.
const fn index(lane: usize, t: usize) -> usize {
    lane.saturating_mul(TRAFFIC_CONFIGS).saturating_add(t)
}

/// The slot of `(rank, lane)` among the saved values.
const fn saved_index(rank: usize, lane: usize) -> usize {
    rank.saturating_mul(LANES).saturating_add(lane)
}

#[cfg(test)]
mod tests;
