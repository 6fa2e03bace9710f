//! Solvers on any [`Mdp`]: value iteration, and the exact discounted occupancy of a policy.
//!
//! # Value iteration
//!
//! Standard synchronous sweeps `v <- max_a q(v)`, stopped with the bounds of MacQueen
//! (Puterman, *Markov Decision Processes*, Thm. 6.6.3): with `delta = v_{k+1} - v_k`,
//! `m = min delta` and `M = max delta`, the optimal value lies between
//! `v_{k+1} + gamma m / (1 - gamma)` and `v_{k+1} + gamma M / (1 - gamma)`. The solver
//! returns the midpoint and stops as soon as the half-width
//! `gamma (M - m) / (2 (1 - gamma))` is at most the sup-norm tolerance: the returned values
//! are then within `tolerance` of `v*` in the sup norm. A run stopped by its sweep cap
//! returns the midpoint of its last sweep's bounds too, so its reported `error_bound`
//! bounds the values it returns. The span `M - m` shrinks with the
//! mixing of the chain rather than with `gamma` alone, which is what makes a far-sighted
//! discount (0.999) affordable.
//!
//! # Policy iteration
//!
//! [`policy_iteration`] (module `pi`) evaluates each policy with a Krylov solve of
//! `(I - gamma P_pi) V = r_pi` (BiCGSTAB, module `krylov`) and reports the same bound;
//! [`solve_mdp`] runs either method by its [`SolveMethod`], so a caller can take the method
//! as a setting.
//!
//! # Occupancy (feature expectations)
//!
//! The normalized discounted state-action occupancy of a policy from the start
//! distribution `rho`:
//!
//! `zeta(s, a) = (1 - gamma) sum_t gamma^t P(s_t = s, a_t = a)`, which sums to 1.
//!
//! It is computed exactly (not by sampling) by pushing the state distribution forward,
//! `p_(t+1) = push(p_t x pi)`, and accumulating. Once the distribution has stopped moving
//! (`|p_(t+1) - p_t|_1` below a threshold), the remaining tail `gamma^(t+1) p` is added in
//! one piece; the result is accurate to [`OccupancyConfig::tolerance`] in the L1 norm.
//! The expert's zeta from a trajectory uses the same normalization over its finite length
//! (see [`empirical_zeta`]).
//!
//! ```
//! use hwirl::core::highway::{ACTIONS, PAIRS, TrafficModel};
//! use hwirl::mdp::{HighwayMdp, Reward};
//! use hwirl::solve::{SolveMethod, ViConfig, solve_mdp};
//!
//! // A reward of 1 for being in lane 2: the optimal values are 1 / (1 - gamma) there.
//! let mdp = HighwayMdp::new(TrafficModel::DEFAULT);
//! let r: Vec<f64> = (0..PAIRS).map(|p| f64::from(u8::from(p % ACTIONS == 2))).collect();
//! let config = ViConfig::new(0.9, 1e-6, 10_000);
//! let reward = Reward::new(r, ACTIONS).unwrap();
//! let solution = solve_mdp(&mdp, &reward, SolveMethod::Vi, &config, None)?;
//! assert!(solution.converged);
//! assert!(solution.policy.iter().all(|&a| a == 2));
//! assert!((solution.values[2000] - 10.0).abs() <= solution.error_bound + 1e-12);
//! # Ok::<(), hwirl::solve::SolveError>(())
//! ```

use crate::mdp::{MAX_ACTIONS, Mdp, Reward, SparseMdp};

mod empirical;
mod krylov;
mod method;
mod multilevel;
mod pi;

pub use empirical::{empirical_start, empirical_zeta};
pub(crate) use method::not_converged_note;
pub use method::{SolveMethod, UnknownMethod};
pub use pi::{PI_FORCING, PiConfig, PiReport, PiStats, SolveError};

/// Policy iteration for the state-action reward `r`, optionally warm-started from `warm`
/// values (one per state); see the module docs.
///
/// # Errors
/// [`SolveError`] when a setting is out of range or `r` or `warm` has the wrong length.
pub fn policy_iteration<M: Mdp + ?Sized>(
    mdp: &M,
    r: &Reward,
    config: &PiConfig,
    warm: Option<&[f64]>,
) -> Result<PiReport, SolveError> {
    check_inputs(
        mdp,
        r,
        config.gamma,
        config.tolerance,
        config.max_sweeps,
        warm,
    )?;
    for (name, value) in [
        ("krylov_iterations", config.krylov_iterations),
        ("stall_window", config.stall_window),
        ("mpi_sweeps", config.mpi_sweeps),
    ] {
        if value == 0 {
            return Err(SolveError::Zero(name));
        }
    }
    if let Some(sparse) = mdp.sparse()
        && sparse.num_states() >= config.multilevel_states
        && let Some(hierarchy) = multilevel::Hierarchy::build(sparse, r)
    {
        return Ok(multilevel::solve(sparse, r, config, warm, hierarchy));
    }
    Ok(pi::iterate(mdp, r, config, warm, None))
}

/// Check that `mdp` has 1 to [`MAX_ACTIONS`] actions (policies store an action as a
/// `u8`): the one check of every solver and of the learners that draw or store actions
/// before they solve.
///
/// # Errors
/// [`SolveError::Actions`] otherwise.
pub fn check_actions<M: Mdp + ?Sized>(mdp: &M) -> Result<(), SolveError> {
    if (1..=MAX_ACTIONS).contains(&mdp.num_actions()) {
        Ok(())
    } else {
        Err(SolveError::Actions(mdp.num_actions()))
    }
}

/// Largest value scale `max|r| / (1 - gamma)` a solver accepts. Values of that size and
/// the squares of value differences in the Krylov solver's dot products (over up to
/// `u32::MAX` states) stay far from overflow; a larger scale would end in infinite or NaN
/// values. Rescale such a reward: the optimal policy does not depend on its unit.
pub const MAX_VALUE_SCALE: f64 = 1e100;

/// Check that every reward value is finite and the value scale `max|r| / (1 - gamma)` is
/// at most [`MAX_VALUE_SCALE`], for a `gamma` in `[0, 1)`.
fn check_value_scale(r: &Reward, gamma: f64) -> Result<(), SolveError> {
    if let Some((pair, &value)) = r.values().iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(SolveError::RewardNotFinite { pair, value });
    }
    let max_abs = r.max_abs();
    let scale = max_abs / (1.0 - gamma);
    // The values are finite and 1 - gamma > 0: the scale is a number (or infinite).
    if scale > MAX_VALUE_SCALE {
        return Err(SolveError::ValueScale {
            max_abs,
            gamma,
            scale,
        });
    }
    Ok(())
}

/// Check the settings and inputs every solver shares (soft value iteration too): the
/// discount, the reward's values and value scale, the tolerance, the sweep cap, the
/// actions and the lengths of the reward and the warm start.
pub(crate) fn check_inputs<M: Mdp + ?Sized>(
    mdp: &M,
    r: &Reward,
    gamma: f64,
    tolerance: f64,
    max_sweeps: usize,
    warm: Option<&[f64]>,
) -> Result<(), SolveError> {
    if !(0.0..1.0).contains(&gamma) {
        return Err(SolveError::Gamma(gamma));
    }
    check_value_scale(r, gamma)?;
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(SolveError::Tolerance(tolerance));
    }
    if max_sweeps == 0 {
        return Err(SolveError::Zero("max_sweeps"));
    }
    check_actions(mdp)?;
    if r.values().len() != mdp.num_pairs() {
        return Err(SolveError::Reward {
            got: r.values().len(),
            pairs: mdp.num_pairs(),
        });
    }
    if r.actions() != mdp.num_actions() {
        return Err(SolveError::RewardActions {
            got: r.actions(),
            actions: mdp.num_actions(),
        });
    }
    if let Some(w) = warm
        && w.len() != mdp.num_states()
    {
        return Err(SolveError::Warm {
            got: w.len(),
            states: mdp.num_states(),
        });
    }
    Ok(())
}

/// Settings of [`value_iteration`] and of every other fixed-point iteration with a
/// discount, a sup-norm tolerance and a sweep cap (the soft value iteration of maximum
/// entropy IRL takes the same record).
///
/// The record may grow (it is `#[non_exhaustive]`): outside this crate, make one with
/// [`ViConfig::new`].
///
/// ```
/// use hwirl::solve::ViConfig;
///
/// let vi = ViConfig::new(0.99, 1e-9, 10_000);
/// assert_eq!((vi.gamma, vi.tolerance, vi.max_sweeps), (0.99, 1e-9, 10_000));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub struct ViConfig {
    /// Discount factor in `[0, 1)`.
    pub gamma: f64,
    /// Sup-norm bound on the error of the returned values.
    pub tolerance: f64,
    /// Sweep cap; the solution reports whether it converged before it.
    pub max_sweeps: usize,
}

impl ViConfig {
    /// Discount `gamma`, sup-norm `tolerance` and a cap of `max_sweeps` sweeps (checked
    /// where the record is used: [`value_iteration`] refuses a discount outside `[0, 1)`
    /// and a tolerance that is not a positive finite number).
    pub const fn new(gamma: f64, tolerance: f64, max_sweeps: usize) -> ViConfig {
        ViConfig {
            gamma,
            tolerance,
            max_sweeps,
        }
    }
}

/// The result of [`value_iteration`].
#[derive(Debug, Clone, PartialEq)]
pub struct ViReport {
    /// Values, one per state, within `error_bound` of the optimal values (sup norm).
    pub values: Vec<f64>,
    /// Q-values of `values`, one per pair.
    pub q: Vec<f64>,
    /// A greedy policy of `q` (lowest action index among ties).
    pub policy: Vec<u8>,
    /// Number of Bellman sweeps done.
    pub sweeps: usize,
    /// The MacQueen bound on `|values - v*|_inf` at the stop.
    pub error_bound: f64,
    /// Whether the tolerance was reached within `max_sweeps`.
    pub converged: bool,
}

/// Relative tolerance under which two Q-values count as tied, so that solvers that sum
/// in a different order pick the same (lowest-index) action.
pub const TIE_TOLERANCE: f64 = 1e-12;

/// Greedy actions of `q` (one row of `actions` per state), ties to the lowest index.
pub fn greedy(q: &[f64], actions: usize, policy: &mut [u8]) {
    for (row, pi) in q.chunks_exact(actions).zip(policy.iter_mut()) {
        *pi = greedy_action(row, None, 0.0);
    }
}

/// Greedy actions of `q` as [`greedy`] finds them, except that each state keeps its
/// `current` action when that is within `keep` (or [`TIE_TOLERANCE`]) of the best.
pub(crate) fn greedy_keeping(
    q: &[f64],
    actions: usize,
    current: &[u8],
    keep: f64,
    policy: &mut [u8],
) {
    for ((row, &a), pi) in q.chunks_exact(actions).zip(current).zip(policy.iter_mut()) {
        *pi = greedy_action(row, Some(a), keep);
    }
}

/// The action of one state's q-values `row`: `current` if it is within the larger of
/// `keep` and [`TIE_TOLERANCE`] of the best, else the lowest such action.
fn greedy_action(row: &[f64], current: Option<u8>, keep: f64) -> u8 {
    let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let tie = (TIE_TOLERANCE * (1.0 + max.abs())).max(keep);
    match current {
        Some(a) if row[usize::from(a)] >= max - tie => a,
        _ => row.iter().position(|&x| x >= max - tie).unwrap_or(0) as u8,
    }
}

/// Value iteration for the state-action reward `r`, optionally warm-started from `warm`
/// values (one per state).
///
/// # Errors
/// [`SolveError`] when the settings or inputs are out of range, as for [`solve_mdp`]
/// (the same check runs for every method).
pub fn value_iteration<M: Mdp + ?Sized>(
    mdp: &M,
    r: &Reward,
    config: &ViConfig,
    warm: Option<&[f64]>,
) -> Result<ViReport, SolveError> {
    check_inputs(
        mdp,
        r,
        config.gamma,
        config.tolerance,
        config.max_sweeps,
        warm,
    )?;
    // A sparse MDP this large forks and joins on rayon's pool in every sweep. Called from
    // outside the pool, each sweep would hand its blocks to the pool's threads and put the
    // caller to sleep until they are done (two thread wake-ups a sweep); run on a thread of
    // the pool, the loop takes part in each sweep and the caller sleeps once. The same
    // blocks and the same serial code per state either way: the same bits.
    if mdp.sparse().is_some_and(SparseMdp::parallel) {
        Ok(rayon::scope(|_| iterate(mdp, r, config, warm)))
    } else {
        Ok(iterate(mdp, r, config, warm))
    }
}

/// [`value_iteration`] on checked inputs.
fn iterate<M: Mdp + ?Sized>(
    mdp: &M,
    r: &Reward,
    config: &ViConfig,
    warm: Option<&[f64]>,
) -> ViReport {
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    let gamma = config.gamma;
    let mut v = warm.map_or_else(|| vec![0.0; ns], <[f64]>::to_vec);
    let mut next = vec![0.0; ns];
    let mut sweeps = 0;
    let mut error_bound = f64::INFINITY;
    let scale = gamma / (1.0 - gamma);
    // The midpoint of the last sweep's bounds: the bound is about `v + shift`, so the
    // shift is applied however the loop ends (converged or at the cap).
    let mut shift = 0.0;
    while sweeps < config.max_sweeps {
        mdp.backup_max(&v, r, gamma, &mut next);
        sweeps += 1;
        let (lo, hi) = span_of_difference(&next, &v);
        std::mem::swap(&mut v, &mut next);
        error_bound = scale * (hi - lo) / 2.0;
        shift = scale * (hi + lo) / 2.0;
        if error_bound <= config.tolerance {
            break;
        }
    }
    v.iter_mut().for_each(|x| *x += shift);
    let mut q = vec![0.0; ns * na];
    mdp.q_values(&v, r.values(), gamma, &mut q);
    let mut policy = vec![0; ns];
    greedy(&q, na, &mut policy);
    ViReport {
        values: v,
        q,
        policy,
        sweeps,
        converged: error_bound <= config.tolerance,
        error_bound,
    }
}

/// Solve for the state-action reward `r` by `method`, optionally warm-started from `warm`
/// values (one per state). Policy iteration runs with [`PiConfig::new`]`(config)`.
///
/// # Errors
/// [`SolveError`] when `gamma` is not in `[0, 1)`, a reward value is not finite or the
/// value scale `max|r| / (1 - gamma)` is above [`MAX_VALUE_SCALE`], the tolerance is not
/// positive and finite, `max_sweeps` is 0, or `r` or `warm` does not fit the MDP (for
/// either method).
pub fn solve_mdp<M: Mdp + ?Sized>(
    mdp: &M,
    r: &Reward,
    method: SolveMethod,
    config: &ViConfig,
    warm: Option<&[f64]>,
) -> Result<ViReport, SolveError> {
    match method {
        SolveMethod::Vi => value_iteration(mdp, r, config, warm),
        SolveMethod::Pi => Ok(policy_iteration(mdp, r, &PiConfig::new(config), warm)?.solution),
    }
}

/// `(min, max)` of `a - b`, in eight independent lanes so the loop vectorizes.
fn span_of_difference(a: &[f64], b: &[f64]) -> (f64, f64) {
    let mut lo = [f64::INFINITY; 8];
    let mut hi = [f64::NEG_INFINITY; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            let d = x[k] - y[k];
            lo[k] = if d < lo[k] { d } else { lo[k] };
            hi[k] = if d > hi[k] { d } else { hi[k] };
        }
    }
    let (mut l, mut h) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..8 {
        l = l.min(lo[k]);
        h = h.max(hi[k]);
    }
    for (x, y) in ra.iter().zip(rb) {
        l = l.min(x - y);
        h = h.max(x - y);
    }
    (l, h)
}

/// Settings of [`occupancy`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OccupancyConfig {
    /// Discount factor in `[0, 1)`.
    pub gamma: f64,
    /// L1 accuracy of the returned occupancy.
    pub tolerance: f64,
    /// Step cap.
    pub max_steps: usize,
}

/// A policy as the occupancy computation sees it.
#[derive(Debug, Clone, Copy)]
pub enum PolicyRef<'a> {
    /// One action per state.
    Deterministic(&'a [u8]),
    /// `pi(a | s)` per pair, each state's row summing to 1.
    Stochastic(&'a [f64]),
}

impl PolicyRef<'_> {
    fn spread(&self, p: &[f64], actions: usize, x: &mut [f64]) {
        match *self {
            PolicyRef::Deterministic(pi) => {
                x.fill(0.0);
                for ((row, &ps), &a) in x.chunks_exact_mut(actions).zip(p).zip(pi) {
                    row[usize::from(a)] = ps;
                }
            }
            PolicyRef::Stochastic(pi) => {
                for ((row, &ps), pr) in x
                    .chunks_exact_mut(actions)
                    .zip(p)
                    .zip(pi.chunks_exact(actions))
                {
                    for (xa, &pa) in row.iter_mut().zip(pr) {
                        *xa = ps * pa;
                    }
                }
            }
        }
    }
}

/// The result of [`occupancy`].
#[derive(Debug, Clone, PartialEq)]
pub struct Occupancy {
    /// `zeta`, one entry per pair, summing to 1.
    pub zeta: Vec<f64>,
    /// Forward steps taken.
    pub steps: usize,
}

/// The exact normalized discounted state-action occupancy of `policy` from the MDP's
/// start distribution (see the module docs).
pub fn occupancy<M: Mdp + ?Sized>(
    mdp: &M,
    policy: PolicyRef<'_>,
    config: &OccupancyConfig,
) -> Occupancy {
    occupancy_from(mdp, mdp.start(), policy, config)
}

/// [`occupancy`] from the start distribution `start` (one probability per state, summing
/// to 1) instead of the MDP's: for example the demonstrations' own first states.
///
/// # Panics
/// When `start` does not have one entry per state.
pub fn occupancy_from<M: Mdp + ?Sized>(
    mdp: &M,
    start: &[f64],
    policy: PolicyRef<'_>,
    config: &OccupancyConfig,
) -> Occupancy {
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    assert_eq!(start.len(), ns, "one start probability per state");
    let gamma = config.gamma;
    let mut p = start.to_vec();
    let mut next = vec![0.0; ns];
    // The discounted state occupancy; zeta is the policy's split of it over actions.
    let mut sigma = vec![0.0; ns];
    let mut x = vec![0.0; ns * na];
    // weight = (1 - gamma) gamma^t; tail = gamma^(t+1) is the mass of all steps after t.
    let mut weight = 1.0 - gamma;
    let mut tail = 1.0;
    let mut steps = 0;
    loop {
        tail *= gamma;
        if steps >= config.max_steps || tail <= config.tolerance {
            // Give the remaining mass to the current distribution: error <= 2 tail.
            let w = weight + tail;
            sigma.iter_mut().zip(&p).for_each(|(z, &pi)| *z += w * pi);
            break;
        }
        sigma
            .iter_mut()
            .zip(&p)
            .for_each(|(z, &pi)| *z += weight * pi);
        match policy {
            PolicyRef::Deterministic(pi) => mdp.push_policy(&p, pi, &mut next),
            PolicyRef::Stochastic(_) => {
                policy.spread(&p, na, &mut x);
                mdp.push_pairs(&x, &mut next);
            }
        }
        steps += 1;
        let moved: f64 = next.iter().zip(&p).map(|(a, b)| (a - b).abs()).sum();
        std::mem::swap(&mut p, &mut next);
        weight *= gamma;
        // If the distribution no longer moves, every later step repeats it: the tail
        // (total weight `tail`) goes to it at once. `moved` bounds the next step's change
        // only when convergence is monotone; the threshold keeps a wide margin.
        if moved * tail <= config.tolerance * 1e-3 {
            sigma
                .iter_mut()
                .zip(&p)
                .for_each(|(z, &pi)| *z += tail * pi);
            break;
        }
    }
    policy.spread(&sigma, na, &mut x);
    Occupancy { zeta: x, steps }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::SparseMdp;

    /// Two states, two actions: action 0 stays, action 1 switches; reward 1 for being in
    /// state 1 whatever the action. Optimal: go to 1 and stay; v(1) = 1/(1-g),
    /// v(0) = g/(1-g).
    fn two_state() -> SparseMdp {
        SparseMdp::new(
            2,
            2,
            vec![0, 1, 2, 3, 4],
            vec![0, 1, 1, 0],
            vec![1.0; 4],
            vec![1.0, 0.0],
        )
        .unwrap()
    }

    #[test]
    fn value_iteration_solves_a_hand_solvable_mdp() {
        let m = two_state();
        let r = Reward::new(vec![0.0, 0.0, 1.0, 1.0], 2).unwrap();
        let cfg = ViConfig {
            gamma: 0.9,
            tolerance: 1e-10,
            max_sweeps: 10_000,
        };
        let sol = value_iteration(&m, &r, &cfg, None).unwrap();
        assert!(sol.converged);
        assert!((sol.values[1] - 10.0).abs() < 1e-9, "{:?}", sol.values);
        assert!((sol.values[0] - 9.0).abs() < 1e-9, "{:?}", sol.values);
        assert_eq!(sol.policy, vec![1, 0]);
        // A warm start from the answer stops at once.
        let warm = value_iteration(&m, &r, &cfg, Some(&sol.values)).unwrap();
        assert!(warm.sweeps <= 2, "{}", warm.sweeps);
    }

    #[test]
    fn occupancy_of_a_hand_solvable_mdp() {
        // Policy: switch in 0, stay in 1. Visits 0 at t = 0 only.
        let m = two_state();
        let cfg = OccupancyConfig {
            gamma: 0.9,
            tolerance: 1e-12,
            max_steps: 100_000,
        };
        let occ = occupancy(&m, PolicyRef::Deterministic(&[1, 0]), &cfg);
        let expect = [0.0, 0.1, 0.9, 0.0];
        for (a, b) in occ.zeta.iter().zip(expect) {
            assert!((a - b).abs() < 1e-11, "{:?}", occ.zeta);
        }
    }

    #[test]
    fn empirical_zeta_is_normalized_and_discounted() {
        let z = empirical_zeta([vec![(0, 1), (1, 0)]], 2, 4, 0.5).unwrap();
        assert!((z[1] - 1.0 / 1.5).abs() < 1e-15);
        assert!((z[2] - 0.5 / 1.5).abs() < 1e-15);
        assert!((z.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }

    /// Regression: the public `value_iteration` skipped the checks `solve_mdp` runs (it
    /// swept at gamma 1, with a reward of the wrong shape, ...). Both run one check now.
    #[test]
    fn value_iteration_checks_its_inputs_as_solve_mdp_does() {
        let m = two_state();
        let r = Reward::new(vec![0.0, 0.0, 1.0, 1.0], 2).unwrap();
        let cfg = ViConfig {
            gamma: 0.9,
            tolerance: 1e-9,
            max_sweeps: 1000,
        };
        for (bad, want) in [
            (ViConfig { gamma: 1.0, ..cfg }, SolveError::Gamma(1.0)),
            (
                ViConfig {
                    tolerance: 0.0,
                    ..cfg
                },
                SolveError::Tolerance(0.0),
            ),
            (
                ViConfig {
                    max_sweeps: 0,
                    ..cfg
                },
                SolveError::Zero("max_sweeps"),
            ),
        ] {
            assert_eq!(value_iteration(&m, &r, &bad, None), Err(want));
            assert_eq!(solve_mdp(&m, &r, SolveMethod::Vi, &bad, None), Err(want));
        }
        let short = Reward::new(vec![1.0, 1.0], 2).unwrap();
        assert_eq!(
            value_iteration(&m, &short, &cfg, None),
            Err(SolveError::Reward { got: 2, pairs: 4 })
        );
        // Four values, as many as the MDP's pairs, but for one state of four actions.
        let wide = Reward::new(vec![0.0, 1.0, 0.0, 0.0], 4).unwrap();
        for method in SolveMethod::ALL {
            assert_eq!(
                solve_mdp(&m, &wide, method, &cfg, None),
                Err(SolveError::RewardActions { got: 4, actions: 2 })
            );
        }
        assert_eq!(
            value_iteration(&m, &r, &cfg, Some(&[0.0])),
            Err(SolveError::Warm { got: 1, states: 2 })
        );
        assert!(value_iteration(&m, &r, &cfg, None).unwrap().converged);
    }

    /// Regression: `empirical_zeta` indexed `state * actions + action` unchecked: a pair
    /// past the end panicked, and an action not below `actions` counted as the next
    /// state's.
    #[test]
    fn empirical_zeta_refuses_pairs_outside_the_mdp() {
        assert_eq!(
            empirical_zeta([vec![(0, 2)]], 2, 4, 0.9),
            Err(SolveError::Visit {
                state: 0,
                action: 2,
                actions: 2,
                pairs: 4
            })
        );
        for far in [2, usize::MAX] {
            let e = empirical_zeta([vec![(0, 0), (far, 0)]], 2, 4, 0.9).unwrap_err();
            assert!(
                matches!(e, SolveError::Visit { state, .. } if state == far),
                "{e}"
            );
        }
    }

    /// The demonstrations' start distribution weighs each non-empty demonstration once and
    /// refuses a first pair outside the MDP; an occupancy from it starts there.
    #[test]
    fn empirical_start_weighs_each_demonstration_once() {
        let demos = vec![
            vec![(1, 0), (0, 1)],
            vec![],
            vec![(1, 1)],
            vec![(0, 0), (1, 0)],
        ];
        let start = empirical_start(&demos, 2, 2).unwrap();
        assert_eq!(start, vec![1.0 / 3.0, 2.0 / 3.0]);
        assert_eq!(empirical_start(&[vec![]], 2, 2).unwrap(), vec![0.0, 0.0]);
        for (state, action) in [(2, 0), (0, 2)] {
            assert_eq!(
                empirical_start(&[vec![(state, action)]], 2, 2),
                Err(SolveError::Visit {
                    state,
                    action,
                    actions: 2,
                    pairs: 4
                })
            );
        }
        // Stay in place (action 0) from state 1 only: all the occupancy is (1, 0), where
        // the MDP's own start (state 0) puts all of it in (0, 0).
        let m = two_state();
        let cfg = OccupancyConfig {
            gamma: 0.9,
            tolerance: 1e-12,
            max_steps: 10_000,
        };
        let stay = [0u8, 0];
        let from = occupancy_from(&m, &[0.0, 1.0], PolicyRef::Deterministic(&stay), &cfg);
        assert!((from.zeta[2] - 1.0).abs() < 1e-12, "{:?}", from.zeta);
        let own = occupancy(&m, PolicyRef::Deterministic(&stay), &cfg);
        assert_eq!(
            own,
            occupancy_from(&m, m.start(), PolicyRef::Deterministic(&stay), &cfg)
        );
        assert!((own.zeta[0] - 1.0).abs() < 1e-12, "{:?}", own.zeta);
    }
}

#[cfg(test)]
mod highway_tests {
    use super::*;
    use crate::mdp::{HighwayMdp, SparseMdp};
    use hwirl_core::highway::{ACTIONS, Lane, PAIRS, State, TrafficModel};
    use hwirl_core::simulator::{Rng, Simulator};
    use hwirl_core::style::{Policy, Style};

    fn reward(seed: u64) -> Reward {
        // Sparse, like a feature reward: non-zero on about a fifth of the pairs.
        let mut rng = Rng::new(seed);
        let r = (0..PAIRS)
            .map(|_| {
                if rng.below(5) == 0 {
                    rng.next_f64() - 0.3
                } else {
                    0.0
                }
            })
            .collect();
        Reward::new(r, ACTIONS).unwrap()
    }

    #[test]
    fn factored_and_sparse_value_iteration_agree_on_the_highway() {
        let factored = HighwayMdp::default();
        let sparse = SparseMdp::from_highway(&TrafficModel::DEFAULT);
        let r = reward(3);
        let cfg = ViConfig {
            gamma: 0.99,
            tolerance: 1e-10,
            max_sweeps: 100_000,
        };
        let a = value_iteration(&factored, &r, &cfg, None).unwrap();
        let b = value_iteration(&sparse, &r, &cfg, None).unwrap();
        assert!(a.converged && b.converged);
        let worst = a
            .values
            .iter()
            .zip(&b.values)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "values differ by {worst}");
        assert_eq!(a.policy, b.policy);
    }

    #[test]
    fn value_iteration_values_are_within_the_tolerance_of_the_fixed_point() {
        // Solve loosely and tightly: the loose answer must be within its own bound.
        let m = HighwayMdp::default();
        let r = reward(4);
        let tight = value_iteration(
            &m,
            &r,
            &ViConfig {
                gamma: 0.999,
                tolerance: 1e-11,
                max_sweeps: 1_000_000,
            },
            None,
        )
        .unwrap();
        let loose_cfg = ViConfig {
            gamma: 0.999,
            tolerance: 1e-4,
            max_sweeps: 1_000_000,
        };
        let loose = value_iteration(&m, &r, &loose_cfg, None).unwrap();
        let worst = tight
            .values
            .iter()
            .zip(&loose.values)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-4 + 1e-11, "{worst}");
        assert!(loose.sweeps < tight.sweeps);
        // Warm-starting from the loose answer is cheaper than starting from zero.
        let warm = value_iteration(
            &m,
            &r,
            &ViConfig {
                gamma: 0.999,
                tolerance: 1e-11,
                max_sweeps: 1_000_000,
            },
            Some(&loose.values),
        )
        .unwrap();
        assert!(
            warm.sweeps < tight.sweeps,
            "{} vs {}",
            warm.sweeps,
            tight.sweeps
        );
    }

    /// The discounted occupancy is the law of (s_T, a_T) at a random time T with
    /// P(T = t) = (1 - gamma) gamma^t, so sampling T and driving until then estimates it
    /// without bias. Lane marginals are compared within 5 standard errors.
    #[test]
    fn exact_occupancy_sums_to_one_and_matches_monte_carlo() {
        let traffic = TrafficModel::DEFAULT;
        let m = HighwayMdp::new(traffic);
        for (style, gamma) in [(Style::LM1, 0.95), (Style::MB, 0.99)] {
            let policy: Vec<u8> = State::all().map(|s| style.action(s).index()).collect();
            let occ = occupancy(
                &m,
                PolicyRef::Deterministic(&policy),
                &OccupancyConfig {
                    gamma,
                    tolerance: 1e-12,
                    max_steps: 1_000_000,
                },
            );
            assert!((occ.zeta.iter().sum::<f64>() - 1.0).abs() < 1e-10);
            let mut exact = [0.0; 5];
            for (pair, z) in occ.zeta.iter().enumerate() {
                exact[(pair / ACTIONS) / 1000] += z;
            }
            let n = 20_000;
            let mut counts = [0u32; 5];
            let mut rng = Rng::new(11);
            for episode in 0..n {
                let mut sim = Simulator::new(traffic, 1_000 + episode);
                while rng.next_f64() < gamma {
                    sim.step(style.action(sim.state()));
                }
                counts[usize::from(sim.state().lane().index())] += 1;
            }
            for lane in Lane::ALL {
                let l = usize::from(lane.index());
                let p = exact[l];
                let got = f64::from(counts[l]) / n as f64;
                let se = (p * (1.0 - p) / n as f64).sqrt().max(1e-4);
                assert!((got - p).abs() < 5.0 * se, "{style} lane {l}: {got} vs {p}");
            }
        }
    }
}
