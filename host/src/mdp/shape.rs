//! The shape of a generic MDP and why one could not be built: [`check_shape`], the
//! check every reader of an MDP makes before it allocates, and [`SparseMdpError`].

use super::MAX_ACTIONS;

/// Why a [`SparseMdp`](super::SparseMdp) could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SparseMdpError {
    /// No states or no actions.
    #[error(
        "an MDP needs at least 1 state and 1 action, got {states} states and {actions} actions"
    )]
    Empty {
        /// Number of states.
        states: usize,
        /// Number of actions.
        actions: usize,
    },
    /// More actions than a policy's `u8` can name.
    #[error("{actions} actions is more than the limit of {MAX_ACTIONS} (actions are stored as u8)")]
    TooManyActions {
        /// Number of actions.
        actions: usize,
    },
    /// `states x actions` does not fit in memory's index range, or the states do not fit
    /// the `u32` successors.
    #[error(
        "{states} states x {actions} actions is too large (at most {} states, and the pairs must fit usize)",
        u32::MAX
    )]
    TooManyPairs {
        /// Number of states.
        states: usize,
        /// Number of actions.
        actions: usize,
    },
    /// More state-action pairs than the budget of an MDP ([`crate::io::MAX_STATES`]),
    /// refused before anything of that size is allocated.
    #[error(
        "{states} states x {actions} actions is more than {} pairs (the limit of an MDP)",
        crate::io::MAX_STATES
    )]
    OverBudget {
        /// Number of states.
        states: usize,
        /// Number of actions.
        actions: usize,
    },
    /// The row pointer does not describe `pairs + 1` non-decreasing offsets.
    #[error("row offsets must be {pairs} + 1 non-decreasing values ending at {entries}")]
    Rows {
        /// Number of pairs expected.
        pairs: usize,
        /// Number of transition entries.
        entries: usize,
    },
    /// A successor state is out of range.
    #[error("pair {pair}: successor state {next} is not below {states}")]
    Successor {
        /// The pair.
        pair: usize,
        /// The successor state.
        next: u32,
        /// Number of states.
        states: usize,
    },
    /// A pair's probabilities are not a distribution.
    #[error("pair {pair}: probabilities sum to {sum}, not 1 (or one is negative)")]
    NotDistribution {
        /// The pair.
        pair: usize,
        /// Their sum.
        sum: f64,
    },
    /// The start distribution does not have one entry per state.
    #[error("start distribution: {entries} entries for {states} states")]
    StartLength {
        /// Its number of entries.
        entries: usize,
        /// Number of states.
        states: usize,
    },
    /// The start distribution does not sum to 1.
    #[error("start distribution: sums to {sum}, not 1")]
    StartSum {
        /// Its sum.
        sum: f64,
    },
    /// The start distribution has a negative or NaN entry (whatever its sum).
    #[error("start distribution: entry {state} is {p}, not a probability")]
    StartEntry {
        /// The state.
        state: usize,
        /// Its entry.
        p: f64,
    },
    /// More transitions than `u32` offsets can address.
    #[error(
        "{entries} transitions is more than {} (the row offsets are u32)",
        u32::MAX
    )]
    TooLarge {
        /// Number of transition entries.
        entries: usize,
    },
}

/// Tolerance on a probability row's sum.
pub const SUM_TOLERANCE: f64 = 1e-9;

/// The number of pairs of an MDP of `states` x `actions`, or why there cannot be one:
/// no state or no action, more than [`MAX_ACTIONS`] actions, more states than `u32`
/// successors name, more pairs than `usize` counts, or more than the budget of
/// [`crate::io::MAX_STATES`] pairs. Every reader of an MDP (files, Python arrays) calls it
/// with the sizes alone, before it allocates anything of them.
///
/// ```
/// use hwirl::mdp::{SparseMdpError, check_shape};
///
/// assert_eq!(check_shape(5000, 5), Ok(25_000));
/// let e = check_shape(100_000_000, 1).unwrap_err();
/// assert!(matches!(e, SparseMdpError::OverBudget { .. }), "{e}");
/// ```
///
/// # Errors
/// [`SparseMdpError::Empty`], [`SparseMdpError::TooManyActions`],
/// [`SparseMdpError::TooManyPairs`] or [`SparseMdpError::OverBudget`].
pub fn check_shape(states: usize, actions: usize) -> Result<usize, SparseMdpError> {
    if states == 0 || actions == 0 {
        return Err(SparseMdpError::Empty { states, actions });
    }
    if actions > MAX_ACTIONS {
        return Err(SparseMdpError::TooManyActions { actions });
    }
    let too_many = SparseMdpError::TooManyPairs { states, actions };
    if u32::try_from(states).is_err() {
        return Err(too_many);
    }
    let pairs = states.checked_mul(actions).ok_or(too_many)?;
    if pairs > crate::io::MAX_STATES {
        return Err(SparseMdpError::OverBudget { states, actions });
    }
    Ok(pairs)
}
