//! Policy iteration with a Krylov evaluation step, and modified policy iteration as its
//! fallback.
//!
//! # The loop (Puterman, *Markov Decision Processes*, Sec. 6.4 and 6.5)
//!
//! 1. One Bellman backup of the start values (`warm`, or zero) gives the first policy,
//!    greedy with [`greedy`] (ties to the lowest action within [`TIE_TOLERANCE`](super::TIE_TOLERANCE)).
//! 2. **Evaluation**: solve `(I - gamma P_pi) V = r_pi` for the current policy with
//!    BiCGSTAB ([`super::krylov`]), matrix-free, warm-started from the last values. The
//!    operator `gamma P_pi y` is [`Mdp::expect_policy`], which reads only each state's
//!    chosen row (a sparse MDP's costs `1 / actions` of a sweep).
//! 3. **Improvement**: one Bellman backup `T V` of the evaluated values, its greedy policy,
//!    and MacQueen's bounds from `T V - V`, exactly as [`value_iteration`](super::value_iteration)
//!    computes them. Stop when the policy is stable and the bound is within the
//!    tolerance; the returned values are the midpoint of the bounds, as value iteration's
//!    (also when the loop stops at the sweep cap: the bound is about the midpoint).
//!
//! # Values modulo constants
//!
//! `P_pi 1 = 1`, so the constant vector is an eigenvector of `I - gamma P_pi` with the
//! smallest eigenvalue, `1 - gamma`: the mode a Krylov method finds last. Neither the
//! greedy step nor MacQueen's bounds see a constant shift of `V` (the midpoint of the
//! bounds puts the constant back), so the evaluation solves the system projected onto
//! zero-mean vectors, `Pi (I - gamma P_pi) x = Pi r_pi` with `Pi y = y - mean(y)`, where
//! that eigenvalue is gone. Its residual is then measured by its span `max - min`, the
//! seminorm MacQueen's bounds are made of.
//!
//! # How accurately each policy is evaluated
//!
//! An evaluation stops when the residual's span is at most
//! `max(tolerance (1 - gamma) / gamma, PI_FORCING * initial span)`: early policies are
//! evaluated only as far as the improvement step needs (inexact policy iteration), and the
//! absolute floor makes a stable policy's bound `gamma span / (2 (1 - gamma))` at most half
//! the tolerance. A policy the last improvement step left unchanged is likely the last one
//! and is evaluated to the absolute target at once.
//!
//! # Fallback: modified policy iteration
//!
//! BiCGSTAB **stalls** when over [`PiConfig::stall_window`] iterations (twice as many
//! operator applications, `2w`) the smallest residual span seen shrank by less than
//! `gamma^(2w)`: the factor by which `2w` fixed-policy sweeps `V <- r_pi + gamma P_pi V`
//! are guaranteed to shrink it (`T_pi` contracts the span of the residual by `gamma`), so
//! past that point plain sweeps are at least as good. It **breaks down** when a
//! denominator of its recurrences vanishes. On a stall, a breakdown or its iteration cap
//! ([`PiConfig::krylov_iterations`]) the evaluation continues from the best Krylov iterate
//! with up to [`PiConfig::mpi_sweeps`] fixed-policy sweeps (modified policy iteration),
//! stopping early at the same residual target. The next evaluation tries BiCGSTAB again.
//!
//! # When policy iteration stalls: value iteration
//!
//! An improvement step is *settled* when its policy is stable or its bound is within
//! [`SETTLED`] times the tolerance. After [`STUCK_LIMIT`] settled steps without a new
//! smallest bound, policy iteration has stopped making progress: its evaluations are at
//! their precision floor, or (seen on an 80 x 80 gridworld with a constant step cost at
//! gamma 0.99 and a tolerance of 1e-9) its policy flips between actions tied within the
//! evaluations' rounding at every step, each new policy evaluated only to [`PI_FORCING`].
//! It then hands the values over to value iteration for the rest of the sweep cap, which
//! converges wherever value iteration from zero does; [`PiStats::value_iteration_sweeps`]
//! counts its sweeps.
//!
//! # Large sparse MDPs: the multilevel method
//!
//! A [`SparseMdp`](crate::SparseMdp) with at least [`PiConfig::multilevel_states`] states
//! (default [`PiConfig::MULTILEVEL_STATES`]) is solved through a hierarchy of aggregated
//! MDPs (module `multilevel`): policy iteration on the coarsest, each finer level started
//! from the values of the one above, and every evaluation right-preconditioned by an
//! aggregation-multigrid V-cycle of `I - gamma P_pi`. A preconditioned evaluation starts
//! from the last values and stops when the residual span is at most
//! `max(tolerance (1 - gamma) / gamma, 0.03 * s)` with `s` the span of the last backup's
//! `T V - V` (a stable policy: at the absolute target), since each iteration costs about
//! eight passes over `P_pi`. Its improvement steps keep a state's action unless another
//! beats it by more than the preconditioner's `keep` ([`Tuning`]) times that span: evaluated that loosely, a
//! fifth to a quarter of a gridworld's states (those with equally good moves) would
//! otherwise change action at every step on rounding alone. The stopping rule, the bound
//! and the returned solution are the same as without levels; only the way there differs.
//! At 1024 x 1024, gamma 0.999, this is what makes policy iteration faster than value
//! iteration (BENCHMARKS.md).
//!
//! # Counting
//!
//! `sweeps` counts operator applications: every [`Mdp::q_values`] over all pairs (each
//! improvement backup, the first backup) and every fixed-policy expectation (each
//! operator application of BiCGSTAB, each fallback sweep) is one. A fixed-policy
//! application reads one row in `actions`, so `sweeps` overstates policy iteration's cost
//! against value iteration's; compare times. With levels, an application of the
//! preconditioned operator (a V-cycle and `I - gamma P_pi`) counts as one as well, and the
//! coarse levels' own solves are counted apart ([`PiStats::coarse_applications`]). As in
//! value iteration, the final `q` of the returned values is not counted.

use super::krylov::{self, Bicgstab, Stop, bicgstab};
use super::{ViConfig, ViReport, greedy, greedy_keeping, span_of_difference};
use crate::mdp::{MAX_ACTIONS, Mdp, Reward, RewardError};

/// Evaluations stop at this fraction of their initial residual span (or at the absolute
/// target, whichever is larger).
pub const PI_FORCING: f64 = 0.1;

/// Consecutive settled improvement steps without a new smallest bound after which policy
/// iteration hands over to value iteration: its evaluations are at their precision floor,
/// or its policy flips between actions tied within the evaluations' rounding.
const STUCK_LIMIT: usize = 3;

/// An improvement step is settled when its policy is stable or its bound is within this
/// many times the tolerance (where a changing policy only flips between near-ties).
const SETTLED: f64 = 10.0;

/// Settings of [`policy_iteration`](super::policy_iteration).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct PiConfig {
    /// Discount factor in `[0, 1)`.
    pub gamma: f64,
    /// Sup-norm bound on the error of the returned values (positive).
    pub tolerance: f64,
    /// Cap on Bellman-operator-equivalent applications (see the module docs); with levels,
    /// on the finest level's, and each coarse level of the cascade has a cap of its own.
    pub max_sweeps: usize,
    /// BiCGSTAB iteration cap per evaluation (at least 1).
    pub krylov_iterations: usize,
    /// BiCGSTAB iterations over which the residual must shrink (at least 1).
    pub stall_window: usize,
    /// Fixed-policy sweeps of the fallback per evaluation (at least 1).
    pub mpi_sweeps: usize,
    /// A sparse MDP ([`Mdp::sparse`]) with at least this many states is solved by the
    /// multilevel method (module docs); `usize::MAX` turns it off.
    pub multilevel_states: usize,
}

impl PiConfig {
    /// Default BiCGSTAB iteration cap per evaluation.
    pub const KRYLOV_ITERATIONS: usize = 1_000;
    /// Default stall window, in BiCGSTAB iterations.
    pub const STALL_WINDOW: usize = 100;
    /// Default fallback sweeps per evaluation.
    pub const MPI_SWEEPS: usize = 50;
    /// Default size from which the multilevel method is used.
    pub const MULTILEVEL_STATES: usize = 16_384;

    /// Value iteration's settings, with the default Krylov and fallback settings.
    pub fn new(vi: &ViConfig) -> PiConfig {
        PiConfig {
            gamma: vi.gamma,
            tolerance: vi.tolerance,
            max_sweeps: vi.max_sweeps,
            krylov_iterations: Self::KRYLOV_ITERATIONS,
            stall_window: Self::STALL_WINDOW,
            mpi_sweeps: Self::MPI_SWEEPS,
            multilevel_states: Self::MULTILEVEL_STATES,
        }
    }
}

impl From<&ViConfig> for PiConfig {
    fn from(vi: &ViConfig) -> Self {
        PiConfig::new(vi)
    }
}

/// Why a solver refused its settings or inputs.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The discount is not in `[0, 1)`.
    #[error("gamma must be in [0, 1), got {0}")]
    Gamma(f64),
    /// The tolerance is not positive and finite.
    #[error("the tolerance must be positive and finite, got {0}")]
    Tolerance(f64),
    /// A count setting is zero.
    #[error("{0} must be at least 1")]
    Zero(&'static str),
    /// The reward does not have one value per pair.
    #[error("the reward has {got} values for {pairs} state-action pairs")]
    Reward {
        /// Values given.
        got: usize,
        /// Pairs of the MDP.
        pairs: usize,
    },
    /// The MDP has no action or more than [`MAX_ACTIONS`] (policies store an action as a
    /// `u8`): possible for an [`Mdp`] implemented outside hwirl.
    #[error("the MDP has {0} actions: 1 to {MAX_ACTIONS} are supported (actions are stored as u8)")]
    Actions(usize),
    /// The reward values do not make a reward ([`Reward::new`]).
    #[error(transparent)]
    RewardValues(#[from] RewardError),
    /// The reward was built for another number of actions than the MDP has.
    #[error("the reward has {got} actions per state, the MDP {actions}")]
    RewardActions {
        /// Actions per state of the reward.
        got: usize,
        /// Actions of the MDP.
        actions: usize,
    },
    /// A reward value is NaN or infinite.
    #[error("the reward of pair {pair} is {value}: rewards must be finite")]
    RewardNotFinite {
        /// The pair's index.
        pair: usize,
        /// Its value.
        value: f64,
    },
    /// The reward's value scale `max|r| / (1 - gamma)` overflows or is above
    /// [`MAX_VALUE_SCALE`](super::MAX_VALUE_SCALE).
    #[error(
        "the reward's value scale max|r|/(1 - gamma) = {max_abs:e}/(1 - {gamma}) = {scale:e} is above {max:e}: rescale the reward",
        max = super::MAX_VALUE_SCALE
    )]
    ValueScale {
        /// `max|r|`.
        max_abs: f64,
        /// The discount.
        gamma: f64,
        /// `max|r| / (1 - gamma)` (infinite when it overflows).
        scale: f64,
    },
    /// A demonstrated pair is outside the MDP.
    #[error(
        "demonstrated pair (state {state}, action {action}) is outside the MDP ({actions} actions, {pairs} pairs)"
    )]
    Visit {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// Actions per state.
        actions: usize,
        /// Pairs of the MDP.
        pairs: usize,
    },
    /// The warm start does not have one value per state.
    #[error("the warm start has {got} values for {states} states")]
    Warm {
        /// Values given.
        got: usize,
        /// States of the MDP.
        states: usize,
    },
}

/// What policy iteration did, beside its solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct PiStats {
    /// Policy evaluations.
    pub evaluations: usize,
    /// Improvement steps that changed the policy.
    pub improvements: usize,
    /// BiCGSTAB iterations over all evaluations (two operator applications each).
    pub krylov_iterations: usize,
    /// Evaluations that fell back to fixed-policy sweeps (a stall, breakdown or cap).
    pub fallbacks: usize,
    /// Fixed-policy sweeps of the fallbacks.
    pub fallback_sweeps: usize,
    /// Coarse levels of the multilevel method (0: not used).
    pub levels: usize,
    /// Operator applications of the coarse levels' own solves (the cascade), not counted
    /// in the solution's `sweeps`.
    pub coarse_applications: usize,
    /// Bellman sweeps of value iteration after policy iteration stopped making progress
    /// (module docs; 0: not needed), counted in the solution's `sweeps`.
    pub value_iteration_sweeps: usize,
}

/// The result of [`policy_iteration`](super::policy_iteration).
#[derive(Debug, Clone, PartialEq)]
pub struct PiReport {
    /// The same solution and report as value iteration's.
    pub solution: ViReport,
    /// How policy iteration got there.
    pub stats: PiStats,
}

/// The best action's entry of each state's row: `out[s] = q[s * actions + policy[s]]`.
fn pick(q: &[f64], actions: usize, policy: &[u8], out: &mut [f64]) {
    for ((o, row), &a) in out.iter_mut().zip(q.chunks_exact(actions)).zip(policy) {
        *o = row[usize::from(a)];
    }
}

fn max_rows(q: &[f64], actions: usize, out: &mut [f64]) {
    for (o, row) in out.iter_mut().zip(q.chunks_exact(actions)) {
        *o = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    }
}

/// `max - min`.
fn span(x: &[f64]) -> f64 {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if x.is_empty() { 0.0 } else { hi - lo }
}

fn center(x: &mut [f64]) {
    let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
    x.iter_mut().for_each(|v| *v -= mean);
}

/// Scratch of the evaluation step, allocated once per solve: an evaluation allocates
/// nothing.
struct Scratch {
    /// `r_pi`, then centered as the right-hand side.
    b: Vec<f64>,
    /// `r_pi` as it is, for the fallback sweeps.
    r_pi: Vec<f64>,
    next: Vec<f64>,
    /// The preconditioned system's unknown (multilevel evaluations).
    y: Vec<f64>,
    /// BiCGSTAB's vectors.
    krylov: krylov::Scratch,
}

impl Scratch {
    fn new(n: usize) -> Scratch {
        Scratch {
            b: vec![0.0; n],
            r_pi: vec![0.0; n],
            next: vec![0.0; n],
            y: vec![0.0; n],
            krylov: krylov::Scratch::new(n),
        }
    }
}

/// Evaluate `policy` in place from `v` (see the module docs) within `budget` operator
/// applications; returns the applications used.
#[allow(clippy::too_many_arguments)]
fn evaluate<'p, M: Mdp + ?Sized>(
    mdp: &M,
    r: &Reward,
    policy: &[u8],
    config: &PiConfig,
    target: f64,
    forcing: f64,
    budget: usize,
    v: &mut [f64],
    scratch: &mut Scratch,
    stats: &mut PiStats,
    amg: Option<&mut (dyn Preconditioner + 'p)>,
) -> usize {
    let na = mdp.num_actions();
    let gamma = config.gamma;
    let Scratch {
        b,
        r_pi,
        next,
        y,
        krylov,
    } = scratch;
    pick(r.values(), na, policy, r_pi);
    let window = config.stall_window;
    let settings = Bicgstab {
        absolute: target,
        relative: forcing,
        max_iterations: config.krylov_iterations.min(budget.saturating_sub(1) / 2),
        stall_window: window,
        stall_factor: gamma.powf(2.0 * window as f64),
    };
    let outcome = match amg {
        None => {
            b.copy_from_slice(r_pi);
            center(b);
            center(v);
            let apply = |y: &[f64], out: &mut [f64]| {
                mdp.expect_policy(y, policy, gamma, out);
                for (o, &ys) in out.iter_mut().zip(y) {
                    *o = ys - *o;
                }
                center(out);
            };
            bicgstab(apply, span, b, v, &settings, krylov)
        }
        Some(amg) => {
            // Right-preconditioned from the warm start: solve (A M^-1) y = r_pi - A v
            // from y = 0, whose residual is the true one, then v += M^-1 y.
            amg.set_policy(policy);
            amg.apply(v, b);
            for (bs, &rs) in b.iter_mut().zip(r_pi.iter()) {
                *bs = rs - *bs;
            }
            y.fill(0.0);
            let apply = |y: &[f64], out: &mut [f64]| {
                amg.precondition(y, next);
                amg.apply(next, out);
            };
            let outcome = bicgstab(apply, span, b, y, &settings, krylov);
            amg.precondition(y, next);
            v.iter_mut().zip(next.iter()).for_each(|(vs, &d)| *vs += d);
            outcome
        }
    };
    stats.evaluations += 1;
    stats.krylov_iterations += outcome.iterations;
    let mut used = outcome.applications;
    if outcome.stop == Stop::Converged {
        return used;
    }
    // Modified policy iteration from the best Krylov iterate, to the same target.
    stats.fallbacks += 1;
    let goal = target.max(forcing * outcome.residual);
    for _ in 0..config.mpi_sweeps.min(budget.saturating_sub(used)) {
        mdp.expect_policy(v, policy, gamma, next);
        for (n, &rs) in next.iter_mut().zip(r_pi.iter()) {
            *n += rs;
        }
        used += 1;
        stats.fallback_sweeps += 1;
        let (lo, hi) = span_of_difference(next, v);
        v.copy_from_slice(next);
        if hi - lo <= goal {
            break;
        }
    }
    used
}

/// An approximate inverse of `I - gamma P_pi` that right-preconditions every policy
/// evaluation of [`iterate`], with the tuning such evaluations run with. The multilevel
/// solver's aggregation V-cycle implements it; this module knows only the trait, so the
/// dependence runs one way (multilevel -> pi).
pub(super) trait Preconditioner {
    /// Take `policy` as the policy whose operator is applied and inverted.
    fn set_policy(&mut self, policy: &[u8]);
    /// `out = (I - gamma P_pi) y` for the policy last set.
    fn apply(&self, y: &[f64], out: &mut [f64]);
    /// `out`, approximately `(I - gamma P_pi)^-1 y`.
    fn precondition(&mut self, y: &[f64], out: &mut [f64]);
    /// How loosely the preconditioned evaluations stop, and how much better another action
    /// must be to replace a state's current one.
    fn tuning(&self) -> Tuning;
}

/// The tuning of preconditioned policy iteration, as fractions of the residual span of the
/// last backup `T V - V`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Tuning {
    /// A preconditioned evaluation stops at this fraction of the span (or the absolute
    /// target, whichever is larger).
    pub forcing: f64,
    /// An improvement keeps a state's action unless another beats it by more than this
    /// fraction of the span.
    pub keep: f64,
}

/// Policy iteration on checked inputs, each evaluation preconditioned by `amg` if given
/// (the same MDP's).
pub(super) fn iterate<'p, M: Mdp + ?Sized>(
    mdp: &M,
    r: &Reward,
    config: &PiConfig,
    warm: Option<&[f64]>,
    mut amg: Option<&mut (dyn Preconditioner + 'p)>,
) -> PiReport {
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    let gamma = config.gamma;
    let scale = gamma / (1.0 - gamma);
    // The residual span of an evaluation whose stable policy's bound is tolerance / 2.
    let target = config.tolerance / scale;
    let mut scratch = Scratch::new(ns);
    let mut stats = PiStats::default();
    let mut v = warm.map_or_else(|| vec![0.0; ns], <[f64]>::to_vec);
    let mut q = vec![0.0; ns * na];
    let mut next = vec![0.0; ns];
    let mut policy = vec![0u8; ns];
    let mut candidate = vec![0u8; ns];
    mdp.q_values(&v, r.values(), gamma, &mut q);
    let mut sweeps = 1;
    greedy(&q, na, &mut policy);
    max_rows(&q, na, &mut next);
    let (lo, hi) = span_of_difference(&next, &v);
    // The residual span of the last backup (preconditioned evaluations aim below it).
    let mut last_span = hi - lo;
    std::mem::swap(&mut v, &mut next);
    let mut error_bound = f64::INFINITY;
    let mut converged = false;
    let (mut shift, mut stalled) = (0.0, false);
    let (mut best_bound, mut stuck, mut within_before) = (f64::INFINITY, 0, false);
    let mut forcing = PI_FORCING;
    // One application for the evaluation at least, one for the backup.
    while sweeps + 2 <= config.max_sweeps {
        let budget = config.max_sweeps - sweeps - 1;
        let (absolute, relative) = match (&amg, forcing) {
            (Some(p), f) if f > 0.0 => (target.max(p.tuning().forcing * last_span), 0.0),
            _ => (target, forcing),
        };
        sweeps += evaluate(
            mdp,
            r,
            &policy,
            config,
            absolute,
            relative,
            budget,
            &mut v,
            &mut scratch,
            &mut stats,
            amg.as_deref_mut(),
        );
        mdp.q_values(&v, r.values(), gamma, &mut q);
        sweeps += 1;
        max_rows(&q, na, &mut next);
        let (lo, hi) = span_of_difference(&next, &v);
        last_span = hi - lo;
        std::mem::swap(&mut v, &mut next);
        error_bound = scale * (hi - lo) / 2.0;
        match &amg {
            Some(p) => greedy_keeping(&q, na, &policy, p.tuning().keep * last_span, &mut candidate),
            None => greedy(&q, na, &mut candidate),
        }
        let stable = candidate == policy;
        let within = error_bound <= config.tolerance;
        // A policy that still changes between two backups both within the tolerance only
        // flips between actions tied to within it: the values are as good as value
        // iteration's, which would stop at the first.
        shift = scale * (hi + lo) / 2.0;
        if within && (stable || within_before) {
            converged = true;
            break;
        }
        within_before = within;
        // A stable policy is likely the last: evaluate it to the target at once.
        forcing = if stable { 0.0 } else { PI_FORCING };
        if stable || error_bound <= SETTLED * config.tolerance {
            if error_bound < best_bound {
                (best_bound, stuck) = (error_bound, 0);
            } else {
                stuck += 1;
                if stuck >= STUCK_LIMIT {
                    stalled = true;
                    break;
                }
            }
        }
        if !stable {
            stats.improvements += 1;
            std::mem::swap(&mut policy, &mut candidate);
        }
    }
    // The bound is about the midpoint `v + shift` of the last backup, however the loop
    // ended (converged, stalled or at the cap).
    v.iter_mut().for_each(|x| *x += shift);
    if stalled && sweeps < config.max_sweeps {
        // Value iteration from here converges wherever value iteration does.
        let vi = ViConfig {
            gamma,
            tolerance: config.tolerance,
            max_sweeps: config.max_sweeps - sweeps,
        };
        let solution = super::iterate(mdp, r, &vi, Some(&v));
        stats.value_iteration_sweeps = solution.sweeps;
        return PiReport {
            solution: ViReport {
                sweeps: sweeps + solution.sweeps,
                ..solution
            },
            stats,
        };
    }
    mdp.q_values(&v, r.values(), gamma, &mut q);
    greedy(&q, na, &mut policy);
    PiReport {
        solution: ViReport {
            values: v,
            q,
            policy,
            sweeps,
            error_bound,
            converged,
        },
        stats,
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::learn::testing::random_mdp;
    use crate::mdp::{HighwayMdp, SparseMdp};
    use crate::solve::policy_iteration;
    use crate::solve::{SolveMethod, solve_mdp, value_iteration};
    use hwirl_core::highway::{ACTIONS, PAIRS, State};
    use hwirl_core::simulator::Rng;

    pub(crate) fn vi_config(gamma: f64, tolerance: f64) -> ViConfig {
        ViConfig {
            gamma,
            tolerance,
            max_sweeps: 10_000_000,
        }
    }

    /// A reward in `[-1, 1)` on about half the pairs.
    pub(crate) fn random_reward(pairs: usize, actions: usize, seed: u64) -> Reward {
        let mut rng = Rng::new(seed);
        let r = (0..pairs)
            .map(|_| {
                let (on, x) = (rng.below(2) == 0, rng.next_f64());
                if on { 2.0 * x - 1.0 } else { 0.0 }
            })
            .collect();
        Reward::new(r, actions).unwrap()
    }

    #[test]
    fn an_improvement_keeps_an_action_within_the_window_of_the_best() {
        let q = [1.0, 2.0, 1.95, 0.0, 5.0, 5.0, -1.0, -3.0, -1.2];
        let current = [2, 2, 2];
        let mut policy = [9; 3];
        greedy_keeping(&q, 3, &current, 0.1, &mut policy);
        // Within 0.1 of the best: kept; beaten by 0.2: the best.
        assert_eq!(policy, [2, 2, 0]);
        greedy_keeping(&q, 3, &current, 0.0, &mut policy);
        // No window: the greedy actions, except for the exact tie of the second state.
        assert_eq!(policy, [1, 2, 0]);
        let mut greedy_policy = [9; 3];
        greedy(&q, 3, &mut greedy_policy);
        assert_eq!(greedy_policy, [1, 1, 0]);
    }

    fn sup_distance(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    /// Both within `tolerance` of `v*`, so within `2 tolerance` of each other; the same
    /// greedy policy except where two actions tie within the values' error (a tie is not a
    /// disagreement; unless `ties`, there must be none).
    pub(crate) fn assert_agree(
        vi: &ViReport,
        pi: &ViReport,
        actions: usize,
        tolerance: f64,
        ties: bool,
    ) {
        assert!(
            vi.converged && pi.converged,
            "vi {} pi {}",
            vi.converged,
            pi.converged
        );
        assert!(pi.error_bound <= tolerance, "{}", pi.error_bound);
        let d = sup_distance(&vi.values, &pi.values);
        assert!(d <= 2.0 * tolerance, "values differ by {d}");
        let mut differ = 0;
        for (s, (&a, &b)) in vi.policy.iter().zip(&pi.policy).enumerate() {
            if a != b {
                let row = &vi.q[s * actions..(s + 1) * actions];
                let gap = (row[usize::from(a)] - row[usize::from(b)]).abs();
                assert!(gap <= 4.0 * tolerance, "state {s}: {a} vs {b}, gap {gap}");
                differ += 1;
            }
        }
        if !ties {
            assert_eq!(differ, 0, "near-ties on a random reward");
        }
    }

    /// Two states, two actions: stay or switch; reward 1 in state 1. v = (9, 10) at 0.9.
    #[test]
    fn policy_iteration_solves_a_hand_solvable_mdp() {
        let m = SparseMdp::new(
            2,
            2,
            vec![0, 1, 2, 3, 4],
            vec![0, 1, 1, 0],
            vec![1.0; 4],
            vec![1.0, 0.0],
        )
        .unwrap();
        let r = Reward::new(vec![0.0, 0.0, 1.0, 1.0], 2).unwrap();
        let cfg = PiConfig::new(&vi_config(0.9, 1e-10));
        let sol = policy_iteration(&m, &r, &cfg, None).unwrap();
        let s = &sol.solution;
        assert!(s.converged);
        assert!((s.values[0] - 9.0).abs() < 1e-9, "{:?}", s.values);
        assert!((s.values[1] - 10.0).abs() < 1e-9, "{:?}", s.values);
        assert_eq!(s.policy, vec![1, 0]);
        assert_eq!(sol.stats.fallbacks, 0);
    }

    #[test]
    fn value_and_policy_iteration_agree_on_random_mdps() {
        for gamma in [0.9, 0.99, 0.999] {
            for seed in 0..4 {
                let m = random_mdp(300, 4, 100 + seed);
                let r = random_reward(m.num_pairs(), 4, 200 + seed);
                let tolerance = 1e-8;
                let cfg = vi_config(gamma, tolerance);
                let vi = value_iteration(&m, &r, &cfg, None).unwrap();
                let pi = policy_iteration(&m, &r, &PiConfig::new(&cfg), None).unwrap();
                assert_agree(&vi, &pi.solution, 4, tolerance, false);
                assert_eq!(pi.stats.fallbacks, 0, "gamma {gamma} seed {seed}");
                // Policy iteration's handful of improvements.
                assert!(pi.stats.improvements <= 10, "{:?}", pi.stats);
            }
        }
    }

    /// A reward like a learned one: a feature reward is non-zero on the pairs the
    /// demonstrations visited (here a random fifth, with random weights), plus the
    /// penalties every style shares (a collision, off-road).
    pub(crate) fn learned_like_reward(seed: u64) -> Reward {
        let mut rng = Rng::new(seed);
        let mut r = vec![0.0; PAIRS];
        for s in State::all() {
            let lane = usize::from(s.lane().index());
            let d = [s.index() / 100 % 10, s.index() / 10 % 10, s.index() % 10];
            let collision = (1..=3).contains(&lane) && d[lane - 1] == 0;
            let off_road = lane == 0 || lane == 4;
            let penalty = -f64::from(u8::from(collision)) - 0.5 * f64::from(u8::from(off_road));
            for a in 0..ACTIONS {
                let visited = rng.below(5) == 0;
                let w = rng.next_f64() - 0.3;
                r[usize::from(s.index()) * ACTIONS + a] = penalty + if visited { w } else { 0.0 };
            }
        }
        Reward::new(r, ACTIONS).unwrap()
    }

    #[test]
    fn value_and_policy_iteration_agree_on_the_highway() {
        let highway = HighwayMdp::default();
        let m: &dyn Mdp = &highway;
        for seed in [1, 2] {
            let r = learned_like_reward(seed);
            let tolerance = 1e-9;
            let cfg = vi_config(0.999, tolerance);
            let vi = value_iteration(m, &r, &cfg, None).unwrap();
            let pi = policy_iteration(m, &r, &PiConfig::new(&cfg), None).unwrap();
            assert_agree(&vi, &pi.solution, ACTIONS, tolerance, false);
            assert_eq!(pi.stats.fallbacks, 0, "{:?}", pi.stats);
        }
    }

    #[test]
    fn the_fallback_solves_when_the_krylov_solve_is_capped() {
        let m = random_mdp(200, 3, 7);
        let r = random_reward(m.num_pairs(), 3, 8);
        let tolerance = 1e-8;
        let cfg = vi_config(0.99, tolerance);
        let vi = value_iteration(&m, &r, &cfg, None).unwrap();
        let capped = PiConfig {
            krylov_iterations: 1,
            mpi_sweeps: 5,
            ..PiConfig::new(&cfg)
        };
        let pi = policy_iteration(&m, &r, &capped, None).unwrap();
        assert!(pi.stats.fallbacks >= 1, "{:?}", pi.stats);
        assert_eq!(pi.stats.fallbacks, pi.stats.evaluations, "{:?}", pi.stats);
        assert!(pi.stats.fallback_sweeps > 0);
        assert_agree(&vi, &pi.solution, 3, tolerance, false);
    }

    #[test]
    fn a_warm_start_from_the_answer_stops_at_once() {
        let m = random_mdp(200, 3, 9);
        let r = random_reward(m.num_pairs(), 3, 10);
        let cfg = PiConfig::new(&vi_config(0.99, 1e-9));
        let cold = policy_iteration(&m, &r, &cfg, None).unwrap().solution;
        let warm = policy_iteration(&m, &r, &cfg, Some(&cold.values))
            .unwrap()
            .solution;
        assert!(warm.converged);
        assert!(
            warm.sweeps < cold.sweeps / 2,
            "{} vs {}",
            warm.sweeps,
            cold.sweeps
        );
        assert_eq!(warm.policy, cold.policy);
    }

    #[test]
    fn the_sweep_cap_is_respected_and_reported() {
        let m = random_mdp(200, 3, 11);
        let r = random_reward(m.num_pairs(), 3, 12);
        for max_sweeps in [1, 2, 5, 17] {
            let cfg = PiConfig {
                max_sweeps,
                ..PiConfig::new(&vi_config(0.999, 1e-12))
            };
            let sol = policy_iteration(&m, &r, &cfg, None).unwrap().solution;
            assert!(sol.sweeps <= max_sweeps, "{} > {max_sweeps}", sol.sweeps);
            assert!(!sol.converged);
        }
    }

    #[test]
    fn bad_settings_are_refused() {
        let m = random_mdp(10, 2, 1);
        let r = random_reward(m.num_pairs(), 2, 2);
        let good = PiConfig::new(&vi_config(0.9, 1e-9));
        let run = |cfg: PiConfig| policy_iteration(&m, &r, &cfg, None).map(|_| ());
        for gamma in [1.0, -0.1, f64::NAN, 2.0] {
            let err = run(PiConfig { gamma, ..good }).unwrap_err();
            assert!(matches!(err, SolveError::Gamma(_)), "{err}");
        }
        for tolerance in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = run(PiConfig { tolerance, ..good }).unwrap_err();
            assert!(matches!(err, SolveError::Tolerance(_)), "{err}");
        }
        let zero = [
            PiConfig {
                max_sweeps: 0,
                ..good
            },
            PiConfig {
                krylov_iterations: 0,
                ..good
            },
            PiConfig {
                stall_window: 0,
                ..good
            },
            PiConfig {
                mpi_sweeps: 0,
                ..good
            },
        ];
        for cfg in zero {
            assert!(matches!(run(cfg), Err(SolveError::Zero(_))), "{cfg:?}");
        }
        let short = Reward::new(vec![0.0; 4], 2).unwrap();
        assert!(matches!(
            policy_iteration(&m, &short, &good, None),
            Err(SolveError::Reward { got: 4, pairs: 20 })
        ));
        assert!(matches!(
            policy_iteration(&m, &r, &good, Some(&[0.0; 3])),
            Err(SolveError::Warm { got: 3, states: 10 })
        ));
        // Value iteration through the dispatcher is checked the same way.
        let vi = vi_config(1.0, 1e-9);
        assert!(matches!(
            solve_mdp(&m, &r, SolveMethod::Vi, &vi, None),
            Err(SolveError::Gamma(_))
        ));
    }

    #[test]
    fn the_dispatcher_runs_either_method() {
        let m = random_mdp(100, 3, 13);
        let r = random_reward(m.num_pairs(), 3, 14);
        let cfg = vi_config(0.95, 1e-9);
        let vi = solve_mdp(&m, &r, SolveMethod::Vi, &cfg, None).unwrap();
        assert_eq!(vi, value_iteration(&m, &r, &cfg, None).unwrap());
        let pi = solve_mdp(&m, &r, SolveMethod::Pi, &cfg, None).unwrap();
        assert_agree(&vi, &pi, 3, 1e-9, false);
    }

    #[test]
    fn solve_methods_parse_and_print_by_name() {
        for m in SolveMethod::ALL {
            assert_eq!(m.to_string().parse::<SolveMethod>(), Ok(m));
        }
        assert_eq!(SolveMethod::default(), SolveMethod::Vi);
        let err = "newton".parse::<SolveMethod>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown solve method \"newton\" (expected vi or pi)"
        );
        assert_eq!(
            serde_json::to_string(&SolveMethod::Pi).unwrap(),
            "\"pi\"",
            "the name in reports and settings"
        );
    }

    /// The measurement of issue 17: Abbeel and Ng's gridworld (30% slip) at gamma 0.999,
    /// value iteration against policy iteration, wall time and sweeps. Run in release:
    /// `cargo test --release -p hwirl --lib measure_pi_against_vi -- --ignored --nocapture`.
    #[test]
    #[ignore = "a measurement; run in release with --nocapture"]
    fn measure_pi_against_vi_on_gridworlds() {
        use crate::eval::ground_truth::{GridworldConfig, gridworld};
        use std::time::Instant;
        let gamma = 0.999;
        let tolerance = 1e-6;
        for (size, macrocell) in [(32, 4), (64, 8), (128, 16), (256, 32)] {
            let params = GridworldConfig {
                size,
                macrocell,
                gamma,
                ..GridworldConfig::default()
            };
            let problem = gridworld(&params, 5).unwrap();
            let m = &problem.mdp;
            let r = Reward::new(problem.reward.clone(), m.num_actions()).unwrap();
            let cfg = vi_config(gamma, tolerance);
            let t = Instant::now();
            let vi = value_iteration(m, &r, &cfg, None).unwrap();
            let vi_s = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let pi = policy_iteration(m, &r, &PiConfig::new(&cfg), None).unwrap();
            let pi_s = t.elapsed().as_secs_f64();
            let p = &pi.solution;
            println!(
                "gridworld {size}x{size} ({} states, {} transitions), gamma {gamma}, \
                 tolerance {tolerance:e}: vi {} sweeps {vi_s:.3} s (bound {:.1e}); \
                 pi {} sweeps {pi_s:.3} s (bound {:.1e}, {:?}); speed-up {:.1}x time, {:.1}x sweeps",
                m.num_states(),
                m.num_entries(),
                vi.sweeps,
                vi.error_bound,
                p.sweeps,
                p.error_bound,
                pi.stats,
                vi_s / pi_s,
                vi.sweeps as f64 / p.sweeps as f64,
            );
            // A state-only reward ties the moves that end in the same cell: ties are expected.
            assert_agree(&vi, p, m.num_actions(), tolerance, true);
        }
    }
}
