//! [`PlanBuffers`]: the memory a plan writes, owned by the caller.

use super::{SAVED_CONFIGS, TRAFFIC_CONFIGS};
use crate::highway::{LANES, State};
use crate::table::{PackedPolicy, PolicyTable};

/// The memory a plan writes, owned by the caller (a `static` on a controller): values,
/// the new values of the configurations with a distance 0 held until a sweep ends, and two
/// packed policies.
#[derive(Clone, Debug)]
pub struct PlanBuffers {
    /// Configuration-major: `values[t][lane]` is the value of state `lane * 1000 + t`, so
    /// a backup reads each successor's five values with one bounds check.
    pub(super) values: [[i32; LANES]; TRAFFIC_CONFIGS],
    /// The new values of the configurations with a distance 0 (by rank, see
    /// [`SAVED_CONFIGS`]), held until the sweep ends: the backups after them in the sweep
    /// still read their previous values.
    pub(super) held: [[i32; LANES]; SAVED_CONFIGS],
    pub(super) policies: [PackedPolicy; 2],
    pub(super) published: Option<usize>,
    pub(super) range: i64,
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
            values: [[0; LANES]; TRAFFIC_CONFIGS],
            held: [[0; LANES]; SAVED_CONFIGS],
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

    /// The value of `state` in the units of the plan that wrote it
    /// ([`Planner::value_unit`](super::Planner::value_unit)).
    pub fn value(&self, state: State) -> i32 {
        let i = usize::from(state.index());
        self.values
            .get(i % TRAFFIC_CONFIGS)
            .and_then(|row| row.get(i / TRAFFIC_CONFIGS))
            .copied()
            .unwrap_or(0)
    }

    /// Forget the finished plan and the values (as at a reset: the image's table is the
    /// policy again).
    pub fn forget(&mut self) {
        self.published = None;
        self.values = [[0; LANES]; TRAFFIC_CONFIGS];
        self.range = 0;
    }

    /// The policy buffer a plan writes: the one not published.
    pub(super) fn draft_index(&self) -> usize {
        match self.published {
            Some(0) => 1,
            _ => 0,
        }
    }
}
