//! The known-reward benchmark (`hwirl bench-irl`): every learner of the registry on
//! gridworld and objectworld instances, scored by expected value difference.

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::{
    BenchProblem, GenerateError, GridworldConfig, ObjectworldConfig, gridworld, objectworld,
};
use crate::eval::stats::Stat;
use crate::learn::registry::{LEARNERS, LearnerRef};
use crate::learn::{LearnError, LearnerConfigs, Problem};
use crate::mdp::Mdp;
use crate::seeds;
use crate::solve::{PolicyRef, SolveError, empirical_zeta};

/// Why a benchmark run failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// A generator refused its parameters.
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// A learner failed.
    #[error("{problem}, seed {seed}: {error}")]
    Learn {
        /// The problem.
        problem: &'static str,
        /// The seed.
        seed: u64,
        /// The error (it names the learner).
        error: LearnError,
    },
    /// The problem's reward or its demonstrations do not fit its MDP.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// No seeds.
    #[error("at least one seed")]
    NoSeeds,
    /// No learners.
    #[error("at least one learner")]
    NoLearners,
    /// No problem or no number of demonstrations.
    #[error("at least one problem and one number of demonstrations")]
    NoProblems,
}

/// Everything `hwirl bench-irl` runs with.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub struct BenchConfig {
    /// The first seed (seeds `seed..seed + seeds` run).
    pub seed: u64,
    /// Number of seeds.
    pub seeds: u64,
    /// Numbers of expert demonstrations: every problem is learned once from each (the
    /// first `n` demonstrations of the same sampled stream, so a run with `[n]` alone
    /// gives the same figures).
    pub episodes: Vec<usize>,
    /// Steps per demonstration.
    pub steps: usize,
    /// The gridworld.
    pub gridworld: GridworldConfig,
    /// The objectworld.
    pub objectworld: ObjectworldConfig,
    /// Every learner's settings (`gamma` and `seed` are set per problem).
    pub learn: LearnerConfigs,
    /// The learners (default: the whole registry).
    pub learners: Vec<LearnerRef>,
    /// The generators run, in this order (default both).
    pub problems: Vec<Generator>,
}

/// A generator of [`BenchConfig::problems`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Generator {
    /// [`gridworld`] with [`BenchConfig::gridworld`].
    Gridworld,
    /// [`objectworld`] with [`BenchConfig::objectworld`].
    Objectworld,
}

impl Generator {
    /// Both, in report order.
    pub const ALL: [Generator; 2] = [Generator::Gridworld, Generator::Objectworld];

    /// Its name, as [`BenchProblem::name`] and the reports give it.
    pub fn name(self) -> &'static str {
        match self {
            Generator::Gridworld => "gridworld",
            Generator::Objectworld => "objectworld",
        }
    }

    /// The generator named `name` (`gridworld`, `objectworld`), if any.
    pub fn from_name(name: &str) -> Option<Generator> {
        Generator::ALL.into_iter().find(|g| g.name() == name)
    }
}

impl BenchConfig {
    /// Number of progress ticks of [`bench()`]: one per (seed, problem, number of
    /// demonstrations).
    pub fn progress_total(&self) -> u64 {
        self.seeds * (self.problems.len() * self.episodes.len()) as u64
    }
}

impl Default for BenchConfig {
    /// 100 demonstrations of 500 steps (`0.99^500 < 0.007`: the discounted tail beyond
    /// them is negligible).
    fn default() -> Self {
        BenchConfig {
            seed: 1,
            seeds: 1,
            episodes: vec![100],
            steps: 500,
            gridworld: GridworldConfig::default(),
            objectworld: ObjectworldConfig::default(),
            learn: LearnerConfigs::default(),
            learners: LEARNERS.iter().map(|&l| LearnerRef(l)).collect(),
            problems: Generator::ALL.to_vec(),
        }
    }
}

/// One learner on one problem instance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BenchRun {
    /// The problem.
    pub problem: &'static str,
    /// The seed.
    pub seed: u64,
    /// Number of expert demonstrations learned from.
    pub episodes: usize,
    /// The learner.
    pub learner: LearnerRef,
    /// `rho . V*` minus the learned policy's true value.
    pub evd: f64,
    /// `evd` over `rho . V*` minus the uniform policy's true value.
    pub normalized_evd: f64,
    /// Wall time of the learning call, in seconds.
    pub train_seconds: f64,
    /// The learner's iterations (deep-maxent's epochs, each one gradient step;
    /// `Diagnostics::iterations`).
    pub iterations: usize,
    /// Wall time of solving the problem's true reward once (value iteration to the
    /// optimal policy), in seconds: the yardstick a learner's cost is measured against.
    pub solve_seconds: f64,
}

/// Learn `problem` with every learner from `episodes` expert demonstrations of
/// `config.steps` steps.
pub fn bench_problem(
    problem: &BenchProblem,
    config: &BenchConfig,
    seed: u64,
    episodes: usize,
) -> Result<Vec<BenchRun>, BenchError> {
    let started = Instant::now();
    let (expert, optimal) = problem.optimal()?;
    let solve_seconds = started.elapsed().as_secs_f64();
    let na = problem.mdp.num_actions();
    let uniform = vec![1.0 / na as f64; problem.mdp.num_pairs()];
    let random = problem.value(PolicyRef::Stochastic(&uniform));
    let demos = problem.demonstrate(
        &expert,
        episodes,
        config.steps,
        seeds::bench_demonstrations(seed),
    );
    let zeta_e = empirical_zeta(
        demos.iter().cloned(),
        na,
        problem.mdp.num_pairs(),
        problem.gamma,
    )?;
    let mu_e = problem.features.expectation(&zeta_e);
    let name = problem.name;
    let distance = |a: usize, b: usize| problem.cell_distance(a, b);
    let learn_problem = Problem::new(&problem.mdp, &problem.features, &mu_e, problem.gamma)
        .with_demos(&demos)
        .with_state_distance(&distance)
        .with_seed(seed);
    config
        .learners
        .par_iter()
        .map(|&learner| {
            let started = Instant::now();
            let learned = learner
                .get()
                .learn(&learn_problem, &config.learn)
                .map_err(|error| BenchError::Learn {
                    problem: name,
                    seed,
                    error,
                })?;
            let train_seconds = started.elapsed().as_secs_f64();
            let evd = optimal - problem.value(PolicyRef::Deterministic(&learned.policy));
            Ok(BenchRun {
                problem: name,
                seed,
                episodes,
                learner,
                evd,
                normalized_evd: evd / (optimal - random),
                train_seconds,
                iterations: learned.diagnostics.iterations,
                solve_seconds,
            })
        })
        .collect()
}

/// Statistics of one learner on one problem over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BenchStats {
    /// The problem.
    pub problem: &'static str,
    /// Number of expert demonstrations.
    pub episodes: usize,
    /// The learner.
    pub learner: LearnerRef,
    /// EVD.
    pub evd: Stat,
    /// Normalized EVD.
    pub normalized_evd: Stat,
    /// Training time in seconds.
    pub train_seconds: Stat,
    /// Training time per iteration (per gradient step for deep-maxent), in seconds.
    pub seconds_per_iteration: Stat,
    /// Time to solve the true reward once, in seconds (the same for every learner).
    pub solve_seconds: Stat,
}

/// The whole benchmark, as `bench-irl.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// The configuration.
    pub config: BenchConfig,
    /// Per problem and learner.
    pub stats: Vec<BenchStats>,
    /// Every run.
    pub runs: Vec<BenchRun>,
}

/// Run the benchmark over every seed: for seed `s`, the gridworld and objectworld are
/// generated with seed `s` and their demonstrations sampled with a seed derived from it.
pub fn bench(
    config: &BenchConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<BenchReport, BenchError> {
    if config.seeds == 0 {
        return Err(BenchError::NoSeeds);
    }
    if config.learners.is_empty() {
        return Err(BenchError::NoLearners);
    }
    if config.problems.is_empty() || config.episodes.is_empty() {
        return Err(BenchError::NoProblems);
    }
    let mut runs = Vec::new();
    for k in 0..config.seeds {
        let seed = config.seed.wrapping_add(k);
        for &generator in &config.problems {
            let problem = match generator {
                Generator::Gridworld => gridworld(&config.gridworld, seed)?,
                Generator::Objectworld => objectworld(&config.objectworld, seed)?,
            };
            for &episodes in &config.episodes {
                runs.extend(bench_problem(&problem, config, seed, episodes)?);
                progress();
            }
        }
    }
    let mut stats = Vec::new();
    for problem in config.problems.iter().map(|g| g.name()) {
        for &episodes in &config.episodes {
            for &learner in &config.learners {
                let mine: Vec<&BenchRun> = runs
                    .iter()
                    .filter(|r| {
                        r.problem == problem && r.episodes == episodes && r.learner == learner
                    })
                    .collect();
                let col = |f: fn(&BenchRun) -> f64| {
                    Stat::of(&mine.iter().map(|r| f(r)).collect::<Vec<_>>())
                };
                stats.push(BenchStats {
                    problem,
                    episodes,
                    learner,
                    evd: col(|r| r.evd),
                    normalized_evd: col(|r| r.normalized_evd),
                    train_seconds: col(|r| r.train_seconds),
                    seconds_per_iteration: col(|r| r.train_seconds / r.iterations.max(1) as f64),
                    solve_seconds: col(|r| r.solve_seconds),
                });
            }
        }
    }
    Ok(BenchReport {
        config: config.clone(),
        stats,
        runs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every IRL learner recovers a near-optimal policy on a 16 x 16 gridworld (16
    /// macrocells) from 60 expert demonstrations of 300 steps: normalized EVD below 10% on
    /// each of three seeds. Behaviour cloning is reported beside them.
    #[test]
    fn every_irl_learner_is_near_optimal_on_the_gridworld_with_enough_demonstrations() {
        let config = BenchConfig {
            episodes: vec![60],
            steps: 300,
            gridworld: GridworldConfig {
                size: 16,
                ..GridworldConfig::default()
            },
            ..BenchConfig::default()
        };
        for seed in 1..=3 {
            let problem = gridworld(&config.gridworld, seed).unwrap();
            let runs = bench_problem(&problem, &config, seed, 60).unwrap();
            for r in &runs {
                eprintln!(
                    "gridworld seed {seed} {:<10} normalized EVD {:.4}",
                    r.learner.name(),
                    r.normalized_evd
                );
                assert!(r.normalized_evd > -1e-9, "{r:?}");
                if r.learner.get().learns_reward() {
                    assert!(r.normalized_evd < 0.10, "{r:?}");
                }
            }
            assert_eq!(runs.len(), config.learners.len());
        }
    }

    /// Several numbers of demonstrations in one run give, for each, the figures of a run
    /// with that number alone (the first `n` of one sampled stream), and fewer
    /// demonstrations change them: one report row per (problem, number, learner).
    #[test]
    fn several_numbers_of_demonstrations_give_the_figures_of_each_alone() {
        let learners = ["projection", "bc"]
            .map(|n| LearnerRef(crate::learn::registry::learner(n).unwrap()))
            .to_vec();
        let mut config = BenchConfig {
            episodes: vec![2, 40],
            steps: 60,
            gridworld: GridworldConfig {
                size: 8,
                macrocell: 2,
                ..GridworldConfig::default()
            },
            objectworld: ObjectworldConfig::scaled(8),
            learners,
            ..BenchConfig::default()
        };
        let both = bench(&config, &|| {}).unwrap();
        assert_eq!(both.runs.len(), 2 * 2 * 2);
        assert_eq!(both.stats.len(), 2 * 2 * 2);
        assert_eq!(
            (both.stats[2].problem, both.stats[2].episodes),
            ("gridworld", 40)
        );
        config.episodes = vec![40];
        let alone = bench(&config, &|| {}).unwrap();
        for r in &alone.runs {
            let same = both
                .runs
                .iter()
                .find(|b| b.problem == r.problem && b.episodes == 40 && b.learner == r.learner)
                .unwrap();
            assert_eq!((same.evd, same.iterations), (r.evd, r.iterations));
        }
        let evd = |n: usize| -> Vec<f64> {
            both.runs
                .iter()
                .filter(|r| r.episodes == n)
                .map(|r| r.evd)
                .collect()
        };
        assert_ne!(evd(2), evd(40));
        assert!(both.runs.iter().all(|r| r.solve_seconds > 0.0));
    }

    /// The larger objectworlds keep the default's density of objects.
    #[test]
    fn a_scaled_objectworld_keeps_the_density_of_objects() {
        assert_eq!(ObjectworldConfig::scaled(16), ObjectworldConfig::default());
        assert_eq!(ObjectworldConfig::scaled(32).objects, 48);
        assert_eq!(ObjectworldConfig::scaled(64).objects, 192);
        assert_eq!(ObjectworldConfig::scaled(2).objects, 2);
        let world = objectworld(&ObjectworldConfig::scaled(32), 1).unwrap();
        assert_eq!(world.mdp.num_states(), 32 * 32);
    }
}
