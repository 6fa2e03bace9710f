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
}

/// Everything `hwirl bench-irl` runs with.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub struct BenchConfig {
    /// The first seed (seeds `seed..seed + seeds` run).
    pub seed: u64,
    /// Number of seeds.
    pub seeds: u64,
    /// Expert demonstrations per problem.
    pub episodes: usize,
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
}

impl BenchConfig {
    /// Number of progress ticks of [`bench()`]: one per (seed, problem).
    pub fn progress_total(&self) -> u64 {
        2 * self.seeds
    }
}

impl Default for BenchConfig {
    /// 100 demonstrations of 500 steps (`0.99^500 < 0.007`: the discounted tail beyond
    /// them is negligible).
    fn default() -> Self {
        BenchConfig {
            seed: 1,
            seeds: 1,
            episodes: 100,
            steps: 500,
            gridworld: GridworldConfig::default(),
            objectworld: ObjectworldConfig::default(),
            learn: LearnerConfigs::default(),
            learners: LEARNERS.iter().map(|&l| LearnerRef(l)).collect(),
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
    /// The learner.
    pub learner: LearnerRef,
    /// `rho . V*` minus the learned policy's true value.
    pub evd: f64,
    /// `evd` over `rho . V*` minus the uniform policy's true value.
    pub normalized_evd: f64,
    /// Wall time of the learning call, in seconds.
    pub train_seconds: f64,
}

/// Learn `problem` with every learner from `episodes x steps` expert demonstrations.
pub fn bench_problem(
    problem: &BenchProblem,
    config: &BenchConfig,
    seed: u64,
) -> Result<Vec<BenchRun>, BenchError> {
    let (expert, optimal) = problem.optimal()?;
    let na = problem.mdp.num_actions();
    let uniform = vec![1.0 / na as f64; problem.mdp.num_pairs()];
    let random = problem.value(PolicyRef::Stochastic(&uniform));
    let demos = problem.demonstrate(
        &expert,
        config.episodes,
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
            let policy = learner
                .get()
                .learn(&learn_problem, &config.learn)
                .map_err(|error| BenchError::Learn {
                    problem: name,
                    seed,
                    error,
                })?
                .policy;
            let train_seconds = started.elapsed().as_secs_f64();
            let evd = optimal - problem.value(PolicyRef::Deterministic(&policy));
            Ok(BenchRun {
                problem: name,
                seed,
                learner,
                evd,
                normalized_evd: evd / (optimal - random),
                train_seconds,
            })
        })
        .collect()
}

/// Statistics of one learner on one problem over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BenchStats {
    /// The problem.
    pub problem: &'static str,
    /// The learner.
    pub learner: LearnerRef,
    /// EVD.
    pub evd: Stat,
    /// Normalized EVD.
    pub normalized_evd: Stat,
    /// Training time in seconds.
    pub train_seconds: Stat,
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
    let mut runs = Vec::new();
    for k in 0..config.seeds {
        let seed = config.seed.wrapping_add(k);
        for problem in [
            gridworld(&config.gridworld, seed)?,
            objectworld(&config.objectworld, seed)?,
        ] {
            runs.extend(bench_problem(&problem, config, seed)?);
            progress();
        }
    }
    let mut stats = Vec::new();
    for problem in ["gridworld", "objectworld"] {
        for &learner in &config.learners {
            let mine: Vec<&BenchRun> = runs
                .iter()
                .filter(|r| r.problem == problem && r.learner == learner)
                .collect();
            let col =
                |f: fn(&BenchRun) -> f64| Stat::of(&mine.iter().map(|r| f(r)).collect::<Vec<_>>());
            stats.push(BenchStats {
                problem,
                learner,
                evd: col(|r| r.evd),
                normalized_evd: col(|r| r.normalized_evd),
                train_seconds: col(|r| r.train_seconds),
            });
        }
    }
    Ok(BenchReport {
        config: config.clone(),
        stats,
        runs,
    })
}

impl BenchReport {
    /// The text table.
    pub fn text(&self) -> String {
        let seeds = self.config.seeds;
        let pm = |s: Stat, k: f64, digits: usize| s.display(k, digits);
        let mut out = format!(
            "hwirl bench-irl: {seeds} seed(s) from {}, {} expert demonstrations of {} steps; \
             mean{} over seeds\n\n{:<12} {:<11} {:>18} {:>20} {:>14}\n",
            self.config.seed,
            self.config.episodes,
            self.config.steps,
            if seeds >= 2 { " ± sd" } else { "" },
            "problem",
            "learner",
            "EVD",
            "normalized EVD (%)",
            "train (s)"
        );
        for s in &self.stats {
            out.push_str(&format!(
                "{:<12} {:<11} {:>18} {:>20} {:>14}\n",
                s.problem,
                s.learner.name(),
                pm(s.evd, 1.0, 4),
                pm(s.normalized_evd, 100.0, 2),
                pm(s.train_seconds, 1.0, 3)
            ));
        }
        out
    }

    /// Write `bench-irl.json` and `bench-irl.csv` into `dir`, each atomically.
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        crate::io::files::write_json_atomically(&dir.join("bench-irl.json"), self)?;
        crate::io::files::write_atomically(&dir.join("bench-irl.csv"), |w| {
            writeln!(w, "problem,seed,learner,evd,normalized_evd,train_seconds")?;
            for r in &self.runs {
                writeln!(
                    w,
                    "{},{},{},{},{},{}",
                    r.problem,
                    r.seed,
                    r.learner.name(),
                    r.evd,
                    r.normalized_evd,
                    r.train_seconds
                )?;
            }
            Ok(())
        })
    }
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
            episodes: 60,
            steps: 300,
            gridworld: GridworldConfig {
                size: 16,
                ..GridworldConfig::default()
            },
            ..BenchConfig::default()
        };
        for seed in 1..=3 {
            let problem = gridworld(&config.gridworld, seed).unwrap();
            let runs = bench_problem(&problem, &config, seed).unwrap();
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
}
