//! The settings of a plan, why one could not be set up, and how it ended.

use core::fmt;

use crate::projection::MAX_DISCOUNT;

#[cfg(doc)]
use super::{FLOOR_SPAN, PlanBuffers, Planner};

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
    pub(super) sweeps: u32,
    pub(super) converged: bool,
    pub(super) at_floor: bool,
    pub(super) value_error: f32,
    pub(super) relative_error: f32,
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
