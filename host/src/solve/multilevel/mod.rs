//! Multilevel policy iteration on large sparse MDPs.
//!
//! Two uses of one hierarchy of aggregations ([`aggregate`]: about five states to one on a
//! gridworld, until at most [`amg::COARSEST_MAX`] states are left):
//!
//! * **A coarse-to-fine start** (a cascade, as in the aggregation methods of Bertsekas and
//!   Castañon, 1989, *IEEE TAC* 34). Each level's MDP is the one below averaged over its
//!   aggregates, per action: `P_c(X' | X, a)` is the mean over `s` in `X` of
//!   `P(X' | s, a)` and `r_c(X, a)` the mean of `r(s, a)`. Policy iteration solves the
//!   coarsest, and each finer level starts from the values of the level above, copied to
//!   every member of an aggregate. On a gridworld the coarse values already say which way
//!   the reward lies, so the finest level starts close to the optimal policy and needs few
//!   improvements (25 instead of 77 at 512 x 512, gamma 0.999). Each copied start gets
//!   [`START_BACKUPS`] Bellman backups first (copied values are flat over an aggregate,
//!   which would make its members' greedy actions ties), and the coarse levels are solved
//!   only to [`COARSE_TOLERANCE`] times the tolerance. The start only affects speed: the
//!   finest level is solved with the same stopping rule as without levels.
//! * **A preconditioner for each evaluation** ([`amg`]): the policy's own operator
//!   `I - gamma P_pi` averaged over the same aggregates, level by level, in a V-cycle.
//!
//! An MDP whose aggregation stops shrinking (a level keeps more than 90% of the states)
//! is solved without levels.

use super::pi::{PiConfig, PiReport, Preconditioner, Tuning, iterate};
use crate::mdp::{Mdp, Reward, SparseMdp};

mod aggregate;
mod amg;

use aggregate::{Aggregation, aggregate};
pub(super) use amg::Amg;
use amg::{COARSEST_MAX, RowSum};

/// Each preconditioned evaluation stops when its residual span is this fraction of the last
/// backup's (or at policy iteration's absolute target).
pub(super) const FORCING: f64 = 0.03;

/// A preconditioned improvement step keeps a state's action unless another beats it by
/// more than this fraction of the last backup's residual span. Measured at gamma 0.999 on
/// the macrocell gridworld, fine applications against the plain greedy step: 68 against
/// 103 at 65,536 states, 91 against 155 at 262,144, 184 against 241 at 1,048,576 (0.01:
/// 186 there; 0.1: 592, the policy then changes too slowly); about the same on the dense
/// reward (288 and 288 at 262,144).
pub(super) const KEEP: f64 = 0.001;

/// The coarse levels of the cascade are solved to this many times the tolerance: their
/// values only start the level below.
const COARSE_TOLERANCE: f64 = 100.0;

/// Bellman backups of a start copied from the level above, before policy iteration.
const START_BACKUPS: usize = 3;

/// A level that keeps more than this share of the states below it ends the hierarchy.
const MAX_SHRINK: f64 = 0.9;

/// The aggregations and coarse MDPs of an MDP (see the module docs).
pub(super) struct Hierarchy {
    /// `aggregations[k]` maps level `k`'s states onto level `k + 1`'s; level 0 is the MDP.
    aggregations: Vec<Aggregation>,
    /// The MDPs and rewards of levels `1..=aggregations.len()`.
    coarse: Vec<(SparseMdp, Reward)>,
}

impl Hierarchy {
    /// The hierarchy of `mdp` with reward `r`, or `None` when its aggregation does not
    /// shrink the states to at most [`COARSEST_MAX`] or `mdp` has no more than that.
    pub(super) fn build(mdp: &SparseMdp, r: &Reward) -> Option<Hierarchy> {
        let mut aggregations = Vec::new();
        let mut coarse: Vec<(SparseMdp, Reward)> = Vec::new();
        loop {
            let (fine, fine_r) = coarse.last().map_or((mdp, r), |(m, r)| (m, r));
            let n = fine.num_states();
            if n <= COARSEST_MAX {
                break;
            }
            let agg = aggregate(fine);
            if agg.coarse() as f64 > MAX_SHRINK * n as f64 {
                return None;
            }
            let level = average(fine, fine_r, &agg)?;
            aggregations.push(agg);
            coarse.push(level);
        }
        // An MDP small enough to be its own coarsest level gains nothing from levels.
        (!aggregations.is_empty()).then_some(Hierarchy {
            aggregations,
            coarse,
        })
    }
}

/// The MDP and reward of `mdp` averaged over `agg` per action (see the module docs), or
/// `None` if the result is not a valid MDP (it always is, up to rounding).
fn average(mdp: &SparseMdp, r: &Reward, agg: &Aggregation) -> Option<(SparseMdp, Reward)> {
    let na = mdp.num_actions();
    let nc = agg.coarse();
    let mut sum = RowSum::new(nc);
    let mut row_start = Vec::with_capacity(nc * na + 1);
    row_start.push(0);
    let (mut next, mut prob) = (Vec::new(), Vec::new());
    let mut reward = Vec::with_capacity(nc * na);
    let mut row: Vec<(u32, f64)> = Vec::new();
    for x in 0..nc {
        let members = agg.members(x);
        for a in 0..na {
            let mut r_sum = 0.0;
            for &s in members {
                let pair = s as usize * na + a;
                r_sum += r.values()[pair];
                for (t, p) in mdp.successors(pair) {
                    sum.add(agg.of[t], p);
                }
            }
            row.clear();
            row.extend(sum.drain());
            row.sort_unstable_by_key(|&(c, _)| c);
            let total: f64 = row.iter().map(|&(_, p)| p).sum();
            for &(c, p) in &row {
                next.push(c);
                prob.push(p / total);
            }
            row_start.push(next.len());
            reward.push(r_sum / members.len() as f64);
        }
    }
    let mut start = vec![0.0; nc];
    for (&x, &p) in agg.of.iter().zip(mdp.start()) {
        start[x as usize] += p;
    }
    let total: f64 = start.iter().sum();
    start.iter_mut().for_each(|p| *p /= total);
    let coarse = SparseMdp::new(nc, na, row_start, next, prob, start).ok()?;
    Some((coarse, Reward::new(reward, na).ok()?))
}

/// Policy iteration on `mdp` through `hierarchy` (see the module docs): the cascade from
/// the coarsest level unless `warm` values are given, and every evaluation of a level with
/// levels below it preconditioned.
pub(super) fn solve(
    mdp: &SparseMdp,
    r: &Reward,
    config: &PiConfig,
    warm: Option<&[f64]>,
    hierarchy: Hierarchy,
) -> PiReport {
    let Hierarchy {
        aggregations,
        mut coarse,
    } = hierarchy;
    let mut coarse_applications = 0;
    let coarse_config = PiConfig {
        tolerance: config.tolerance * COARSE_TOLERANCE,
        ..*config
    };
    // The start's backups count against the sweep cap (skipped if it leaves no room).
    let backups = if warm.is_none() && config.max_sweeps >= START_BACKUPS + 3 {
        START_BACKUPS
    } else {
        0
    };
    let start = match warm {
        Some(w) => w.to_vec(),
        None => {
            // Level `coarse.len()` first; each level's MDP is dropped once solved.
            let mut values: Option<Vec<f64>> = None;
            while let Some((level_mdp, level_r)) = coarse.pop() {
                let k = coarse.len() + 1;
                let level_warm = values.map(|v| {
                    let agg = &aggregations[k];
                    smoothed(&level_mdp, &level_r, config.gamma, agg, &v, START_BACKUPS)
                });
                let level_warm_used = level_warm.is_some();
                let below = &aggregations[k..];
                let mut amg =
                    (!below.is_empty()).then(|| Amg::new(&level_mdp, below, config.gamma));
                let sol = iterate(
                    &level_mdp,
                    &level_r,
                    &coarse_config,
                    level_warm.as_deref(),
                    amg.as_mut().map(|a| a as &mut dyn Preconditioner),
                );
                coarse_applications += sol.solution.sweeps + sol.stats.coarse_applications;
                coarse_applications += if level_warm_used { START_BACKUPS } else { 0 };
                values = Some(sol.solution.values);
            }
            let level_one = values.expect("a hierarchy has at least one coarse level");
            smoothed(mdp, r, config.gamma, &aggregations[0], &level_one, backups)
        }
    };
    drop(coarse);
    let mut amg = Amg::new(mdp, &aggregations, config.gamma);
    let fine_config = PiConfig {
        max_sweeps: config.max_sweeps - backups,
        ..*config
    };
    let mut sol = iterate(mdp, r, &fine_config, Some(&start), Some(&mut amg));
    sol.solution.sweeps += backups;
    sol.stats.levels = aggregations.len();
    sol.stats.coarse_applications = coarse_applications;
    sol
}

/// `coarse` copied to every member of its aggregate, then `backups` Bellman backups on
/// `mdp`, which smooth the steps between aggregates.
fn smoothed(
    mdp: &SparseMdp,
    r: &Reward,
    gamma: f64,
    agg: &Aggregation,
    coarse: &[f64],
    backups: usize,
) -> Vec<f64> {
    let mut fine = vec![0.0; agg.of.len()];
    agg.prolong(coarse, &mut fine);
    let mut next = vec![0.0; fine.len()];
    for _ in 0..backups {
        mdp.backup_max(&fine, r, gamma, &mut next);
        std::mem::swap(&mut fine, &mut next);
    }
    fine
}

/// The V-cycle as policy iteration's preconditioner, with this module's tuning
/// ([`FORCING`], [`KEEP`]).
impl Preconditioner for Amg<'_> {
    fn set_policy(&mut self, policy: &[u8]) {
        Amg::set_policy(self, policy);
    }

    fn apply(&self, y: &[f64], out: &mut [f64]) {
        Amg::apply(self, y, out);
    }

    fn precondition(&mut self, y: &[f64], out: &mut [f64]) {
        Amg::precondition(self, y, out);
    }

    fn tuning(&self) -> Tuning {
        Tuning {
            forcing: FORCING,
            keep: KEEP,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::ground_truth::{SlipperyReward, slippery_gridworld_with};
    use crate::learn::testing::random_mdp;
    use crate::mdp::HighwayMdp;
    use crate::solve::pi::tests::{assert_agree, learned_like_reward, random_reward, vi_config};
    use crate::solve::policy_iteration;
    use crate::solve::value_iteration;

    fn forced(gamma: f64, tolerance: f64) -> PiConfig {
        PiConfig {
            multilevel_states: 0,
            ..PiConfig::new(&vi_config(gamma, tolerance))
        }
    }

    #[test]
    fn the_aggregation_puts_every_state_in_one_aggregate() {
        let grid = slippery_gridworld_with(20, 0.3, SlipperyReward::Macrocell, 1).unwrap();
        let agg = aggregate(&grid.mdp);
        let n = grid.mdp.num_states();
        let mut seen = vec![0; n];
        for x in 0..agg.coarse() {
            assert!(!agg.members(x).is_empty());
            for &s in agg.members(x) {
                assert_eq!(agg.of[s as usize] as usize, x);
                seen[s as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
        // Plus shapes of five cells, with smaller ones along the edges.
        let largest = (0..agg.coarse()).map(|x| agg.members(x).len()).max();
        assert!(largest <= Some(9), "{largest:?}");
        assert!((n / 7..=n / 3).contains(&agg.coarse()), "{}", agg.coarse());
    }

    #[test]
    fn each_level_averages_the_level_below_per_action() {
        let grid = slippery_gridworld_with(12, 0.3, SlipperyReward::Dense, 2).unwrap();
        let (mdp, r) = (&grid.mdp, &grid.reward);
        let agg = aggregate(mdp);
        let (coarse, rc) = average(mdp, r, &agg).unwrap();
        let na = mdp.num_actions();
        for x in 0..agg.coarse() {
            let members = agg.members(x);
            let w = 1.0 / members.len() as f64;
            for a in 0..na {
                let mut expected = vec![0.0; agg.coarse()];
                let mut reward = 0.0;
                for &s in members {
                    reward += w * r.values()[s as usize * na + a];
                    for (t, p) in mdp.successors(s as usize * na + a) {
                        expected[agg.of[t] as usize] += w * p;
                    }
                }
                let mut got = vec![0.0; agg.coarse()];
                for (t, p) in coarse.successors(x * na + a) {
                    got[t] += p;
                }
                for (g, e) in got.iter().zip(&expected) {
                    assert!((g - e).abs() < 1e-12, "{g} vs {e}");
                }
                assert!((rc.values()[x * na + a] - reward).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn multilevel_and_value_iteration_agree_on_gridworlds() {
        for reward in [SlipperyReward::Macrocell, SlipperyReward::Dense] {
            for gamma in [0.99, 0.999] {
                let grid = slippery_gridworld_with(48, 0.3, reward, 3).unwrap();
                let tolerance = 1e-6 / (1.0 - gamma);
                let vi =
                    value_iteration(&grid.mdp, &grid.reward, &vi_config(gamma, tolerance), None)
                        .unwrap();
                let pi = policy_iteration(&grid.mdp, &grid.reward, &forced(gamma, tolerance), None)
                    .unwrap();
                assert!(pi.stats.levels >= 2, "{:?}", pi.stats);
                assert!(pi.stats.coarse_applications > 0, "{:?}", pi.stats);
                // Gridworlds have near-ties (two ways round to the same cell).
                assert_agree(&vi, &pi.solution, 4, tolerance, true);
            }
        }
    }

    #[test]
    fn multilevel_and_value_iteration_agree_on_random_mdps_and_the_highway() {
        for seed in 0..3 {
            let m = random_mdp(600, 4, 300 + seed);
            let r = random_reward(m.num_pairs(), 4, 400 + seed);
            let tolerance = 1e-8;
            let vi = value_iteration(&m, &r, &vi_config(0.99, tolerance), None).unwrap();
            let pi = policy_iteration(&m, &r, &forced(0.99, tolerance), None).unwrap();
            assert!(pi.stats.levels >= 1, "{:?}", pi.stats);
            assert_agree(&vi, &pi.solution, 4, tolerance, false);
        }
        let highway = SparseMdp::from_highway(HighwayMdp::default().traffic());
        let r = learned_like_reward(1);
        let tolerance = 1e-9;
        let vi = value_iteration(&highway, &r, &vi_config(0.999, tolerance), None).unwrap();
        let pi = policy_iteration(&highway, &r, &forced(0.999, tolerance), None).unwrap();
        assert!(pi.stats.levels >= 1, "{:?}", pi.stats);
        assert_agree(&vi, &pi.solution, 5, tolerance, false);
    }

    #[test]
    fn the_sweep_cap_is_respected_and_reported() {
        let grid = slippery_gridworld_with(40, 0.3, SlipperyReward::Macrocell, 6).unwrap();
        for max_sweeps in [1, 2, 5, 6, 17] {
            let cfg = PiConfig {
                max_sweeps,
                ..forced(0.999, 1e-9)
            };
            let pi = policy_iteration(&grid.mdp, &grid.reward, &cfg, None).unwrap();
            assert!(pi.stats.levels >= 1);
            let sol = pi.solution;
            assert!(sol.sweeps <= max_sweeps, "{} > {max_sweeps}", sol.sweeps);
            assert!(!sol.converged);
        }
    }

    #[test]
    fn the_preconditioner_cuts_the_krylov_iterations() {
        let grid = slippery_gridworld_with(64, 0.3, SlipperyReward::Dense, 4).unwrap();
        let gamma = 0.999;
        let tolerance = 1e-6 / (1.0 - gamma);
        let plain = PiConfig {
            multilevel_states: usize::MAX,
            ..forced(gamma, tolerance)
        };
        let without = policy_iteration(&grid.mdp, &grid.reward, &plain, None).unwrap();
        let with =
            policy_iteration(&grid.mdp, &grid.reward, &forced(gamma, tolerance), None).unwrap();
        assert_eq!(without.stats.levels, 0);
        assert!(
            with.stats.krylov_iterations * 4 < without.stats.krylov_iterations,
            "{:?} vs {:?}",
            with.stats,
            without.stats
        );
        let vi =
            value_iteration(&grid.mdp, &grid.reward, &vi_config(gamma, tolerance), None).unwrap();
        assert_agree(&vi, &with.solution, 4, tolerance, true);
    }

    #[test]
    fn multilevel_results_do_not_depend_on_the_thread_count() {
        // Two blocks of the parallel kernels at the finest level.
        let grid = slippery_gridworld_with(130, 0.3, SlipperyReward::Dense, 5).unwrap();
        let cfg = forced(0.99, 1e-4);
        let run = || {
            let pi = policy_iteration(&grid.mdp, &grid.reward, &cfg, None).unwrap();
            let bits: Vec<u64> = pi.solution.values.iter().map(|v| v.to_bits()).collect();
            (bits, pi.solution.policy, pi.stats)
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let single = one.install(run);
        assert!(single.2.levels >= 2);
        assert_eq!(two.install(run), single);
    }
}
