//! Behaviour cloning, the paper's "direct policy learning": copy the demonstrated action.
//!
//! In every state the demonstration visited, the cloned policy takes the action the
//! demonstrator took there most often (ties to the lowest action index). Every state the
//! demonstration never visited takes the action of the nearest visited state under a
//! distance given by the problem (ties to the lowest state index). On the highway that
//! distance is [`highway_distance`]:
//!
//! `28 |lane - lane'| + |d1 - d1'| + |d2 - d2'| + |d3 - d3'|`,
//!
//! an L1 distance over `(lane, d1, d2, d3)` in which one lane step outweighs the largest
//! possible traffic difference (3 x 9 = 27 grids): an unvisited state copies the visited
//! state of its own lane with the most similar traffic whenever its lane was visited at
//! all (the action is a target lane, so the lane the ego is in matters most), and
//! otherwise one of the nearest visited lane.
//!
//! ```
//! use hwirl::learn::clone_highway;
//! use hwirl::core::style::{Policy, Style};
//! use hwirl::demo::{drive, DriveConfig};
//!
//! let demo = drive(&Style::MN, &DriveConfig::new(1200, 3));
//! let cloned = clone_highway(&demo.trajectory).unwrap();
//! // On every state the demonstration visited, the clone does what MN did.
//! assert!(demo.trajectory.iter().all(|s| cloned.policy().action(s.state) == Style::MN.action(s.state)));
//! ```

use hwirl_core::highway::{ACTIONS, Action, STATES, State};

use crate::demo::drive::Step;
use crate::learn::{Diagnostics, LearnError, Learned, Learner, LearnerConfigs, Problem, Trace};
use crate::mdp::MAX_ACTIONS;
use crate::policy::TabularPolicy;

/// Most distances the nearest-visited-state search of [`clone_policy`] computes:
/// unvisited states x visited states, checked before the search (2^32, about half a
/// minute at a few nanoseconds a distance). The highway needs at most 2500 x 2500.
pub const MAX_CLONE_DISTANCES: u64 = 1 << 32;

/// Why a policy could not be cloned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CloneError {
    /// The MDP has no state, no action, more than [`MAX_ACTIONS`] actions, or more pairs
    /// than `usize` counts.
    #[error(
        "cannot clone on {states} states x {actions} actions (1 to {MAX_ACTIONS} actions, at least 1 state)"
    )]
    Shape {
        /// Number of states.
        states: usize,
        /// Number of actions.
        actions: usize,
    },
    /// Filling the unvisited states would compute more than [`MAX_CLONE_DISTANCES`]
    /// distances.
    #[error(
        "behaviour cloning would compare {unvisited} unvisited x {visited} visited states = {distances} distances, more than the limit of {MAX_CLONE_DISTANCES}"
    )]
    Search {
        /// States the demonstrations never visited.
        unvisited: usize,
        /// States they visited.
        visited: usize,
        /// Their product.
        distances: u64,
    },
    /// The demonstrations hold no step at all.
    #[error("no demonstrated steps to clone")]
    Empty,
    /// A demonstrated state or action is out of range.
    #[error(
        "demonstrated pair (state {state}, action {action}) is out of range ({states} states, {actions} actions)"
    )]
    OutOfRange {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// Number of states.
        states: usize,
        /// Number of actions.
        actions: usize,
    },
}

/// A cloned policy over a finite MDP.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cloned {
    /// One action per state.
    pub policy: Vec<u8>,
    /// Whether each state was visited by the demonstrations.
    pub visited: Vec<bool>,
}

impl Cloned {
    /// Number of visited states.
    pub fn visited_count(&self) -> usize {
        self.visited.iter().filter(|&&v| v).count()
    }
}

/// Clone the demonstrated `(state, action)` pairs on an MDP of `states` x `actions`,
/// filling unvisited states from the nearest visited one under `distance` (see the module
/// docs for the tie rules).
pub fn clone_policy<I, D>(
    states: usize,
    actions: usize,
    pairs: I,
    distance: D,
) -> Result<Cloned, CloneError>
where
    I: IntoIterator<Item = (usize, usize)>,
    D: Fn(usize, usize) -> u32,
{
    let shape = CloneError::Shape { states, actions };
    if states == 0 || actions == 0 || actions > MAX_ACTIONS {
        return Err(shape);
    }
    let mut counts = vec![0u32; states.checked_mul(actions).ok_or(shape)?];
    let mut any = false;
    for (state, action) in pairs {
        if state >= states || action >= actions {
            return Err(CloneError::OutOfRange {
                state,
                action,
                states,
                actions,
            });
        }
        counts[state * actions + action] += 1;
        any = true;
    }
    if !any {
        return Err(CloneError::Empty);
    }
    let mut policy = vec![0u8; states];
    let mut visited = vec![false; states];
    for (s, row) in counts.chunks_exact(actions).enumerate() {
        let max = row.iter().copied().max().unwrap_or(0);
        if max > 0 {
            visited[s] = true;
            // `position` finds the first maximum: ties go to the lowest action index.
            policy[s] = row.iter().position(|&c| c == max).unwrap_or(0) as u8;
        }
    }
    let sources: Vec<usize> = (0..states).filter(|&s| visited[s]).collect();
    let unvisited = states - sources.len();
    let distances = (unvisited as u64).saturating_mul(sources.len() as u64);
    if distances > MAX_CLONE_DISTANCES {
        return Err(CloneError::Search {
            unvisited,
            visited: sources.len(),
            distances,
        });
    }
    for s in 0..states {
        if visited[s] {
            continue;
        }
        // `min_by_key` keeps the first minimum: ties go to the lowest visited state index.
        let nearest = sources
            .iter()
            .copied()
            .min_by_key(|&t| distance(s, t))
            .expect("at least one visited state");
        policy[s] = policy[nearest];
    }
    Ok(Cloned { policy, visited })
}

/// Weight of one lane step in [`highway_distance`]: more than the largest traffic
/// difference, 27.
pub const LANE_WEIGHT: u32 = 28;

/// The distance between two highway states used to fill unvisited states:
/// `28 |lane - lane'| + sum_k |d_k - d_k'|` (see the module docs).
pub fn highway_distance(a: State, b: State) -> u32 {
    let lane = u32::from(a.lane().distance_to(b.lane()));
    let grids: u32 = a
        .distances()
        .iter()
        .zip(b.distances())
        .map(|(&x, y)| u32::from(x.abs_diff(y)))
        .sum();
    LANE_WEIGHT * lane + grids
}

/// A cloned highway policy with the states it learned from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClonedHighway {
    policy: TabularPolicy,
    visited: Vec<bool>,
}

impl ClonedHighway {
    /// The policy over all 5000 states.
    pub fn policy(&self) -> &TabularPolicy {
        &self.policy
    }

    /// Whether each state (by index) was visited by the demonstration.
    pub fn visited(&self) -> &[bool] {
        &self.visited
    }
}

/// Behaviour cloning of highway demonstrations (one or more trajectories concatenated).
pub fn clone_highway(trajectory: &[Step]) -> Result<ClonedHighway, CloneError> {
    let cloned = clone_policy(
        STATES,
        ACTIONS,
        trajectory
            .iter()
            .map(|s| (usize::from(s.state.index()), usize::from(s.action.index()))),
        highway_index_distance,
    )?;
    let actions = cloned
        .policy
        .iter()
        .map(|&a| Action::from_index(a).expect("actions below 5"))
        .collect();
    Ok(ClonedHighway {
        policy: TabularPolicy::from_actions(actions).expect("one action per state"),
        visited: cloned.visited,
    })
}

/// Behaviour cloning as a [`Learner`]: the demonstrations' most frequent action per
/// visited state, the nearest visited state's (by the problem's state distance) elsewhere.
/// It learns no reward and ignores the features.
#[derive(Debug, Clone, Copy)]
pub struct BehaviourCloning;

impl Learner for BehaviourCloning {
    fn name(&self) -> &'static str {
        "bc"
    }
    fn summary(&self) -> &'static str {
        "behaviour cloning, the paper's direct policy learning: copy the demonstrated action, nearest visited state elsewhere"
    }
    fn learns_reward(&self) -> bool {
        false
    }
    fn learn(
        &self,
        problem: &Problem<'_>,
        _settings: &LearnerConfigs,
    ) -> Result<Learned, LearnError> {
        let cloned = clone_policy(
            problem.mdp.num_states(),
            problem.mdp.num_actions(),
            problem.demos.iter().flatten().copied(),
            problem.state_distance,
        )
        .map_err(|e| LearnError::new(self.name(), e))?;
        Ok(Learned {
            table: None,
            policy: cloned.policy,
            w: None,
            diagnostics: Diagnostics {
                iterations: 0,
                best_iteration: 0,
                converged: true,
                distance: None,
                final_t: None,
                sweeps: 0,
                capped: 0,
            },
            trace: Trace::none(),
        })
    }
}

/// [`highway_distance`] between two highway states given by their dense indices (the
/// state distance of behaviour cloning on the highway).
pub fn highway_index_distance(a: usize, b: usize) -> u32 {
    let state = |i: usize| u16::try_from(i).ok().and_then(State::from_index);
    match (state(a), state(b)) {
        (Some(a), Some(b)) => highway_distance(a, b),
        _ => u32::MAX,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::drive::{DriveConfig, drive};
    use hwirl_core::highway::Lane;
    use hwirl_core::style::{Policy, Style};

    #[test]
    fn cloning_reproduces_a_deterministic_expert_on_every_visited_state() {
        for (i, style) in Style::ALL.into_iter().enumerate() {
            let demo = drive(
                &style,
                &DriveConfig {
                    steps: 1200,
                    seed: 40 + i as u64,
                    ..DriveConfig::default()
                },
            );
            let cloned = clone_highway(&demo.trajectory).unwrap();
            let mut visited = 0;
            for s in State::all() {
                if cloned.visited()[usize::from(s.index())] {
                    visited += 1;
                    assert_eq!(
                        cloned.policy().action(s),
                        style.action(s),
                        "{style} at {s:?}"
                    );
                }
            }
            let distinct: std::collections::BTreeSet<u16> =
                demo.trajectory.iter().map(|s| s.state.index()).collect();
            assert_eq!(visited, distinct.len(), "{style}");
        }
    }

    #[test]
    fn most_frequent_action_wins_and_ties_go_low() {
        // State 0: actions 1, 2, 2 -> 2. State 1: actions 3, 0 -> tie -> 0.
        let c = clone_policy(3, 4, [(0, 1), (0, 2), (0, 2), (1, 3), (1, 0)], |a, b| {
            a.abs_diff(b) as u32
        })
        .unwrap();
        assert_eq!(&c.policy[..2], &[2, 0]);
        // State 2 is unvisited; its nearest visited state is 1.
        assert_eq!(c.policy[2], 0);
        assert_eq!(c.visited, vec![true, true, false]);
        // Equidistant sources: the lower state index wins.
        let c = clone_policy(3, 2, [(0, 1), (2, 0)], |a, b| a.abs_diff(b) as u32).unwrap();
        assert_eq!(c.policy, vec![1, 1, 0]);
        assert_eq!(clone_policy(2, 2, [], |_, _| 0), Err(CloneError::Empty));
        assert!(matches!(
            clone_policy(2, 2, [(0, 2)], |_, _| 0),
            Err(CloneError::OutOfRange { action: 2, .. })
        ));
    }

    #[test]
    fn highway_distance_puts_the_lane_first() {
        let a = State::new(Lane::Middle, [0, 0, 0]).unwrap();
        let same_lane_far = State::new(Lane::Middle, [9, 9, 9]).unwrap();
        let next_lane_near = State::new(Lane::Left, [0, 0, 0]).unwrap();
        assert_eq!(highway_distance(a, same_lane_far), 27);
        assert_eq!(highway_distance(a, next_lane_near), 28);
        assert_eq!(highway_distance(a, a), 0);
        let b = State::new(Lane::OffRoadRight, [1, 2, 3]).unwrap();
        assert_eq!(highway_distance(a, b), 2 * 28 + 6);
        assert_eq!(highway_distance(b, a), highway_distance(a, b));
    }

    /// Regression: the nearest-visited-state search ran `unvisited x visited` distances
    /// with no budget (`irl --learner bc` on a large folder could run for hours).
    #[test]
    fn a_nearest_state_search_over_its_budget_is_refused_up_front() {
        // Refused before the search: not one distance is computed.
        let computed = std::sync::atomic::AtomicUsize::new(0);
        let e = clone_policy(
            200_000,
            1,
            (0..30_000).map(|s| (s * 6, 0)),
            |a: usize, b: usize| {
                computed.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                a.abs_diff(b) as u32
            },
        )
        .unwrap_err();
        assert_eq!(
            e,
            CloneError::Search {
                unvisited: 170_000,
                visited: 30_000,
                distances: 5_100_000_000
            }
        );
        let text = e.to_string();
        assert!(
            text.contains("170000 unvisited x 30000 visited states")
                && text.contains("more than the limit of 4294967296"),
            "{text}"
        );
        assert_eq!(
            computed.into_inner(),
            0,
            "refused after (part of) the search"
        );
    }

    /// Regression: actions are stored as `u8`; a 257th action was cloned as action 0.
    #[test]
    fn more_than_256_actions_cannot_be_cloned() {
        let near = |a: usize, b: usize| a.abs_diff(b) as u32;
        assert_eq!(
            clone_policy(1, 257, [(0, 256)], near),
            Err(CloneError::Shape {
                states: 1,
                actions: 257
            })
        );
        assert!(matches!(
            clone_policy(2, 0, [], near),
            Err(CloneError::Shape { .. })
        ));
        assert_eq!(
            clone_policy(2, 256, [(1, 255)], near).unwrap().policy,
            [255, 255]
        );
    }
}
