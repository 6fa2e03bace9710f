//! Soft value iteration, the inner solver of maximum causal entropy IRL.
//!
//! For a state-action reward `r` (in nats), the soft values solve
//!
//! `Q(s, a) = r(s, a) + gamma E[V(s') | s, a]`, `V(s) = log sum_a exp Q(s, a)`,
//!
//! and the maximum causal entropy policy is `pi(a | s) = exp(Q(s, a) - V(s))`. The backup
//! goes through [`Mdp::q_values`] and a log-sum-exp per state shifted by the row's maximum
//! (so it never overflows, and the largest term is exactly 1). The soft backup is monotone
//! and shifts by `gamma c` when `V` shifts by `c`, which is all MacQueen's bounds need
//! (see [`crate::solve`]): the solver stops when the half-width
//! `gamma (M - m) / (2 (1 - gamma))` of the bounds is at most the tolerance and returns
//! the midpoint. The span shrinks at the mixing rate of the soft policy's chain, not at
//! `gamma`, so the far-sighted discount 0.999 stays cheap, and a warm start from the
//! previous reward's values saves most sweeps during the optimization.
//!

use hwirl_core::highway::{ACTIONS, LANES, STATES};

use super::fastmath::{exp_nonpositive, ln_positive};
use crate::mdp::{HighwayMdp, Mdp, Reward, RewardError, SparseMdp};
use crate::solve::SolveError;
use crate::solve::greedy;

/// Settings of [`soft_value_iteration`]: the discount, the sup-norm bound on the error of
/// the returned soft values (in nats) and the sweep cap, the one record of the plain and
/// the soft solvers.
pub type SoftViConfig = crate::solve::ViConfig;

/// The result of [`soft_value_iteration`].
#[derive(Debug, Clone, PartialEq)]
pub struct SoftViReport {
    /// Soft values, one per state, within `error_bound` of the fixed point (sup norm).
    pub values: Vec<f64>,
    /// Soft Q-values of `values`, one per pair.
    pub q: Vec<f64>,
    /// Sweeps done.
    pub sweeps: usize,
    /// MacQueen's bound on `|values - V*|_inf` at the stop.
    pub error_bound: f64,
    /// Whether the tolerance was reached within `max_sweeps`.
    pub converged: bool,
}

impl SoftViReport {
    /// The maximum causal entropy policy `pi(a | s)`, one row of `actions` per state (the
    /// softmax of each row of `q`, so every row sums to 1 exactly up to rounding).
    pub fn policy(&self, actions: usize) -> Vec<f64> {
        soft_policy(&self.q, actions)
    }

    /// The greedy policy of the soft Q-values (lowest action index among ties).
    pub fn greedy_policy(&self, actions: usize) -> Vec<u8> {
        let mut policy = vec![0; self.q.len() / actions];
        greedy(&self.q, actions, &mut policy);
        policy
    }
}

/// `log sum exp` of a row, shifted by its maximum.
pub(super) fn log_sum_exp(row: &[f64]) -> f64 {
    let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max.is_infinite() {
        return max;
    }
    let sum: f64 = row.iter().map(|&x| (x - max).exp()).sum();
    max + sum.ln()
}

/// The softmax of every row of `q` (`actions` per row).
pub fn soft_policy(q: &[f64], actions: usize) -> Vec<f64> {
    let mut pi = vec![0.0; q.len()];
    for (row, out) in q.chunks_exact(actions).zip(pi.chunks_exact_mut(actions)) {
        let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut sum = 0.0;
        for (o, &x) in out.iter_mut().zip(row) {
            *o = (x - max).exp();
            sum += *o;
        }
        out.iter_mut().for_each(|o| *o /= sum);
    }
    pi
}

/// A state-action reward prepared for soft backups: per state, the largest reward and
/// `exp(r(s, a) - max_a r(s, a))` (in `(0, 1]`), computed once per reward rather than once
/// per sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SoftReward {
    values: Vec<f64>,
    row_max: Vec<f64>,
    exp_shifted: Vec<f64>,
    /// States with a non-zero reward for some action (ascending).
    active: Vec<u32>,
}

impl SoftReward {
    /// Prepare `values` (one per pair, `actions` per state; all finite).
    ///
    /// # Errors
    /// [`RewardError`] as [`Reward::new`]: no actions, or a length that is not a whole
    /// number of states.
    pub fn new(values: Vec<f64>, actions: usize) -> Result<SoftReward, RewardError> {
        Ok(SoftReward::from_reward(Reward::new(values, actions)?))
    }

    /// Prepare a checked reward, taking its values and its active states.
    pub fn from_reward(reward: Reward) -> SoftReward {
        let (values, actions, active) = reward.into_parts();
        let row_max: Vec<f64> = values
            .chunks_exact(actions)
            .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            .collect();
        let exp_shifted = values
            .chunks_exact(actions)
            .zip(&row_max)
            .flat_map(|(row, &m)| row.iter().map(move |&x| (x - m).exp()))
            .collect();
        SoftReward {
            values,
            row_max,
            exp_shifted,
            active,
        }
    }

    /// One value per pair.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

/// The soft Bellman backup `v_out(s) = log sum_a exp(r(s, a) + gamma E[v(s') | s, a])`.
///
/// The provided method works for any [`Mdp`] through [`Mdp::q_values`] and one
/// log-sum-exp per state; [`HighwayMdp`] overrides it with its factored form.
pub trait SoftBackup: Mdp {
    /// One soft sweep; `q` is scratch space of one entry per pair.
    fn soft_backup(&self, v: &[f64], r: &SoftReward, gamma: f64, q: &mut [f64], v_out: &mut [f64]) {
        self.q_values(v, r.values(), gamma, q);
        for (o, row) in v_out.iter_mut().zip(q.chunks_exact(self.num_actions())) {
            *o = log_sum_exp(row);
        }
    }
}

impl SoftBackup for SparseMdp {}

/// A sum below this has lost precision to underflow: redo the state exactly.
const UNDERFLOW: f64 = 1e-250;

impl SoftBackup for HighwayMdp {
    /// On the highway `q(s, a) = r(s, a) + gamma W(a, d(s))`, where `d(s)` is the traffic
    /// part of `s` (see [`crate::mdp`]), so with `m(d) = max_a gamma W(a, d)`:
    ///
    /// `v(s) = max_a r(s, a) + m(d) + log sum_a exp(r(s, a) - max r) exp(gamma W(a, d) - m(d))`.
    ///
    /// The first factor is prepared once per reward, the second is 5 exponentials per
    /// traffic configuration (5000, not 25000, per sweep). Where the reward is zero the
    /// value depends on the traffic alone (1000 logarithms shared by the five lanes); the
    /// states with a reward take one more each. Exponentials and logarithms run in
    /// vectorizable loops. A state whose sum underflows (the two maxima far apart) is redone
    /// by the plain log-sum-exp.
    fn soft_backup(&self, v: &[f64], r: &SoftReward, gamma: f64, q: &mut [f64], v_out: &mut [f64]) {
        const BLOCK: usize = STATES / LANES;
        let gw = self.discounted_next(v, gamma);
        let mut top = gw[0];
        for g in &gw[1..] {
            for (t, &x) in top.iter_mut().zip(g) {
                *t = if x > *t { x } else { *t };
            }
        }
        // e[a][d] = exp(gamma W(a, d) - m(d)), in (0, 1].
        let mut e = [[0.0; BLOCK]; LANES];
        for (ea, g) in e.iter_mut().zip(&gw) {
            for ((x, &w), &t) in ea.iter_mut().zip(g).zip(&top) {
                *x = w - t;
            }
            exp_nonpositive(ea);
        }
        // States without reward: v = m(d) + log sum_a e[a][d], the same in every lane.
        let mut plain = [0.0; BLOCK];
        for ea in &e {
            plain.iter_mut().zip(ea).for_each(|(p, &x)| *p += x);
        }
        ln_positive(&mut plain);
        plain.iter_mut().zip(&top).for_each(|(p, &t)| *p += t);
        for lane in v_out.chunks_exact_mut(BLOCK) {
            lane.copy_from_slice(&plain);
        }
        // States with a reward: their sums, then their logarithms, in the scratch `q` (one
        // entry per pair, at least two per state: the sums and whether each underflowed),
        // so a sweep allocates nothing.
        let n = r.active.len();
        let mut own = Vec::new();
        let scratch = if q.len() >= 2 * n {
            &mut q[..2 * n]
        } else {
            own.resize(2 * n, 0.0);
            &mut own[..]
        };
        let (sums, underflow) = scratch.split_at_mut(n);
        for ((x, u), &s) in sums.iter_mut().zip(underflow.iter_mut()).zip(&r.active) {
            let (s, d) = (s as usize, s as usize % BLOCK);
            let er = &r.exp_shifted[s * ACTIONS..(s + 1) * ACTIONS];
            let sum: f64 = er.iter().zip(&e).map(|(&x, ea)| x * ea[d]).sum();
            // An underflowed sum is replaced by 1 (a harmless logarithm) and redone below.
            (*x, *u) = if sum <= UNDERFLOW {
                (1.0, 1.0)
            } else {
                (sum, 0.0)
            };
        }
        ln_positive(sums);
        for ((&s, &l), &u) in r.active.iter().zip(sums.iter()).zip(underflow.iter()) {
            let (s, d) = (s as usize, s as usize % BLOCK);
            v_out[s] = if u != 0.0 {
                let rs = &r.values[s * ACTIONS..(s + 1) * ACTIONS];
                let row: [f64; ACTIONS] = std::array::from_fn(|a| rs[a] + gw[a][d]);
                log_sum_exp(&row)
            } else {
                r.row_max[s] + top[d] + l
            };
        }
    }
}

/// Soft value iteration for the reward `r` (one value per pair, in nats), optionally
/// warm-started from `warm` values (one per state). See the module docs.
///
/// # Errors
/// [`SolveError`] for the inputs [`crate::solve::value_iteration`] refuses: a discount,
/// tolerance or cap out of range, a reward or warm start of the wrong length, or an MDP
/// with no actions or more than a policy holds.
pub fn soft_value_iteration<M: SoftBackup + ?Sized>(
    mdp: &M,
    r: &[f64],
    config: &SoftViConfig,
    warm: Option<&[f64]>,
) -> Result<SoftViReport, SolveError> {
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    let gamma = config.gamma;
    crate::solve::check_actions(mdp)?;
    let reward = Reward::new(r.to_vec(), na)?;
    crate::solve::check_inputs(
        mdp,
        &reward,
        gamma,
        config.tolerance,
        config.max_sweeps,
        warm,
    )?;
    let prepared = SoftReward::from_reward(reward);
    let mut v = warm.map_or_else(|| vec![0.0; ns], <[f64]>::to_vec);
    let mut next = vec![0.0; ns];
    let mut q = vec![0.0; ns * na];
    let mut sweeps = 0;
    let mut error_bound = f64::INFINITY;
    let scale = gamma / (1.0 - gamma);
    let mut shift = 0.0;
    while sweeps < config.max_sweeps {
        mdp.soft_backup(&v, &prepared, gamma, &mut q, &mut next);
        sweeps += 1;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (&n, &old) in next.iter().zip(&v) {
            let d = n - old;
            lo = lo.min(d);
            hi = hi.max(d);
        }
        std::mem::swap(&mut v, &mut next);
        error_bound = scale * (hi - lo) / 2.0;
        shift = scale * (hi + lo) / 2.0;
        if error_bound <= config.tolerance {
            break;
        }
    }
    // The bound is about the midpoint `v + shift`, however the loop ended.
    v.iter_mut().for_each(|x| *x += shift);
    mdp.q_values(&v, r, gamma, &mut q);
    Ok(SoftViReport {
        values: v,
        q,
        sweeps,
        converged: error_bound <= config.tolerance,
        error_bound,
    })
}
