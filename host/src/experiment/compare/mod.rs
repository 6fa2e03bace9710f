//! Baselines on the paper's table: every learner on the same demonstrations, the same
//! basis and the same metrics (`hwirl compare`).
//!
//! For each seed the experiment of [`crate::experiment`] is set up exactly as
//! `hwirl reproduce` does it: the 19 demonstrations of that seed, the PCA basis of the
//! 17 non-test styles (LM3 and RM3 held out), each style's exact visit weights and the
//! named seed streams of [`crate::seeds`]. Then every chosen learner of the registry
//! (`crate::learn::registry`) learns every style; a learner that uses the features runs
//! twice, without and with the importance rating (`projection-original`,
//! `projection-modified`, ...), behaviour cloning once (`bc`).
//!
//! Each learned policy is scored against the style's own rule by
//! [`crate::eval::score`]: similarity over all 5000 states (the paper's measure),
//! similarity weighted by the style's discounted visit frequency, and the collision rate
//! and off-road share of a long drive ([`ExperimentConfig::eval_steps`] steps) of the
//! learned policy; plus the training time (wall time of the learning call alone, measured
//! inside its parallel job). Over seeds every figure is reported as mean and sample
//! standard deviation (`n - 1`, [`crate::eval::stats::Stat`]). A learning call that fails
//! (the max-margin step's cone solver can stop without a solution) does not stop the
//! comparison: it is listed in the report's `failures` and left out of the statistics, so
//! that style's figures for that learner are over fewer seeds and that seed's mean over
//! styles is over the 18 styles it learned.
//!
//! [`compare`] runs the whole comparison over seeds ([`compare_seed`] for each) and
//! [`summarize`] turns the seeds into a [`CompareReport`]: statistics per style and
//! learner over seeds, and every learner against the paper's method paired over the
//! (style, seed) pairs with a sign test and a paired t-test ([`paired`]). The `report`
//! layer writes it (`CompareReport::text`, `write`,
//! `svg`, in `crate::report::compare`).

use hwirl_core::style::Style;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::eval::score::visit_weights;
use crate::eval::stats::Stat;
use crate::experiment::{
    ExperimentConfig, basis, demonstrations, feature_maps, learn_style, own_drive,
};
use crate::features::pca::PcaError;
use crate::learn::registry::{LearnerRef, LearnerSet};
use hwirl_core::simulator::DriveSummary;

pub mod paired;
pub use paired::PairedComparison;

/// One column of the comparison: a learner, and for a learner that uses features,
/// whether with the importance rating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// The learner.
    pub learner: LearnerRef,
    /// `Some(false)` original features, `Some(true)` importance-rated, `None` for a
    /// learner that ignores the features.
    pub importance: Option<bool>,
}

impl Entry {
    /// The entries of `learners`, in registry order: two per learner that uses features.
    pub fn of(learners: LearnerSet) -> Vec<Entry> {
        learners
            .members()
            .flat_map(|learner| {
                let variants: &[Option<bool>] = if learner.get().uses_features() {
                    &[Some(false), Some(true)]
                } else {
                    &[None]
                };
                variants.iter().map(move |&importance| Entry {
                    learner,
                    importance,
                })
            })
            .collect()
    }

    /// The full name in figures: the learner's method (its summary up to the colon) and
    /// the variant's features, e.g. `Abbeel and Ng (2004), projection method; original
    /// features`.
    pub fn title(&self) -> String {
        let summary = self.learner.get().summary();
        let method = summary.split(':').next().unwrap_or(summary);
        match self.importance {
            Some(false) => format!("{method}; original features"),
            Some(true) => format!("{method}; importance-rated features"),
            None => method.to_owned(),
        }
    }

    /// The name in reports: `projection-original`, `projection-modified`, `bc`, ...
    pub fn name(&self) -> String {
        match self.importance {
            Some(false) => format!("{}-original", self.learner.name()),
            Some(true) => format!("{}-modified", self.learner.name()),
            None => self.learner.name().to_owned(),
        }
    }
}

impl Serialize for Entry {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.name())
    }
}

/// `hwirl compare`'s own settings, the `[compare]` table of a configuration (the rest of
/// the comparison is the experiment's: its seeds, demonstrations, basis and every
/// learner's `learn` settings; its `learner` is not used).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct CompareConfig {
    /// The learners compared, in registry order (default: every learner of
    /// `hwirl learners`); `hwirl compare --learner NAME`, repeated, sets them.
    pub learners: LearnerSet,
}

impl CompareConfig {
    /// The columns of the comparison.
    pub fn entries(&self) -> Vec<Entry> {
        Entry::of(self.learners)
    }
}

/// Number of progress ticks of [`compare`] with `config`: one per (seed, style, entry).
pub fn progress_total(config: &ExperimentConfig) -> u64 {
    config.seeds as u64 * (Style::ALL.len() * config.compare.entries().len()) as u64
}

/// Why a comparison failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CompareError {
    /// The PCA failed.
    #[error("seed {seed}: PCA: {error}")]
    Pca {
        /// The seed.
        seed: u64,
        /// The error.
        error: PcaError,
    },
    /// No seeds to run (`seeds = 0`).
    #[error("invalid setting: at least one seed")]
    NoSeeds,
    /// No learner to compare (`compare.learners` empty).
    #[error("invalid setting: at least one learner")]
    NoLearners,
}

/// The scores of one learned policy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    /// Similarity over all 5000 states.
    pub similarity_all: f64,
    /// Similarity weighted by the style's discounted state-visit frequency.
    pub similarity_visited: f64,
    /// Collisions per step over the evaluation drive.
    pub collision_rate: f64,
    /// Share of steps off-road over the evaluation drive.
    pub off_road_fraction: f64,
    /// Wall time of the learning call, in seconds.
    pub train_seconds: f64,
}

impl Score {
    /// The metrics' names, in the order of [`Score::metrics`].
    pub const METRICS: [&'static str; 5] = [
        "similarity_all",
        "similarity_visited",
        "collision_rate",
        "off_road_fraction",
        "train_seconds",
    ];

    /// The metrics as an array.
    pub fn metrics(&self) -> [f64; 5] {
        [
            self.similarity_all,
            self.similarity_visited,
            self.collision_rate,
            self.off_road_fraction,
            self.train_seconds,
        ]
    }
}

/// One (seed, style, entry) result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Run {
    /// The seed.
    pub seed: u64,
    /// The style.
    pub style: Style,
    /// The learner and variant.
    pub learner: Entry,
    /// Its scores.
    pub score: Score,
    /// Whether the learner reached its tolerance (else it stopped at its iteration cap).
    pub converged: bool,
}

/// A (seed, style, entry) whose learning call failed (for example the cone solver of a
/// max-margin step stopping without a solution). It is left out of the statistics and
/// listed in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    /// The seed.
    pub seed: u64,
    /// The style.
    pub style: Style,
    /// The learner and variant.
    pub learner: Entry,
    /// What went wrong.
    pub error: String,
}

/// The results of one seed: 19 styles x every entry, style-major in Table 1 order, plus
/// the styles' own evaluation drives.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedComparison {
    /// The seed.
    pub seed: u64,
    /// Number of abstract features of this seed's basis.
    pub d: usize,
    /// Every successful run.
    pub runs: Vec<Run>,
    /// Every failed one.
    pub failures: Vec<Failure>,
    /// Each style's own evaluation drive, in Table 1 order.
    pub own_drives: Vec<DriveSummary>,
}

/// Run every entry of `experiment.compare` on every style for the seed `experiment.seed`;
/// `progress` is called once per finished (style, entry).
///
/// # Errors
/// [`CompareError::Pca`] when the basis cannot be built.
pub fn compare_seed(
    experiment: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<SeedComparison, CompareError> {
    let seed = experiment.seed;
    let mdp = experiment.mdp();
    let demos = demonstrations(experiment);
    let pca = basis(&demos, &experiment.pca, experiment.test_styles)
        .map_err(|error| CompareError::Pca { seed, error })?;
    let maps = feature_maps(&pca);
    let weights: Vec<Vec<f64>> = Style::ALL
        .par_iter()
        .map(|&s| visit_weights(&mdp, s, experiment.gamma))
        .collect();
    let entries = experiment.compare.entries();
    let jobs: Vec<(usize, Entry)> = (0..Style::ALL.len())
        .flat_map(|i| entries.iter().map(move |&e| (i, e)))
        .collect();
    let results: Vec<Result<Run, Failure>> = jobs
        .par_iter()
        .map(|&(i, entry)| {
            let style = Style::ALL[i];
            let features = &maps[usize::from(entry.importance == Some(true))];
            let learner = entry.learner.get();
            let out = learn_style(
                &mdp,
                features,
                &demos[i],
                i,
                &weights[i],
                experiment,
                learner,
            );
            progress();
            match out {
                Ok(l) => Ok(Run {
                    seed,
                    style,
                    learner: entry,
                    score: Score {
                        similarity_all: l.similarity.similarity_all,
                        similarity_visited: l.similarity.similarity_visited,
                        collision_rate: l.drive.collision_rate(),
                        off_road_fraction: l.drive.off_road_fraction(),
                        train_seconds: l.train_seconds,
                    },
                    converged: l.learned.diagnostics.converged,
                }),
                Err(e) => Err(Failure {
                    seed,
                    style,
                    learner: entry,
                    error: e.cause(),
                }),
            }
        })
        .collect();
    let own_drives = Style::ALL
        .par_iter()
        .enumerate()
        .map(|(i, &s)| own_drive(s, i, experiment))
        .collect();
    let (mut runs, mut failures) = (Vec::new(), Vec::new());
    for r in results {
        match r {
            Ok(run) => runs.push(run),
            Err(failure) => failures.push(failure),
        }
    }
    Ok(SeedComparison {
        seed,
        d: pca.d(),
        runs,
        failures,
        own_drives,
    })
}

/// Mean and sd over seeds of every metric of a [`Score`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScoreStats {
    /// Similarity over all states.
    pub similarity_all: Stat,
    /// Visit-weighted similarity.
    pub similarity_visited: Stat,
    /// Collision rate.
    pub collision_rate: Stat,
    /// Off-road share.
    pub off_road_fraction: Stat,
    /// Training time in seconds.
    pub train_seconds: Stat,
}

impl ScoreStats {
    /// The statistics over `scores`.
    pub fn of(scores: &[Score]) -> ScoreStats {
        let col = |k: usize| Stat::of(&scores.iter().map(|s| s.metrics()[k]).collect::<Vec<_>>());
        ScoreStats {
            similarity_all: col(0),
            similarity_visited: col(1),
            collision_rate: col(2),
            off_road_fraction: col(3),
            train_seconds: col(4),
        }
    }

    /// The statistics as an array, in the order of [`Score::METRICS`].
    pub fn stats(&self) -> [Stat; 5] {
        [
            self.similarity_all,
            self.similarity_visited,
            self.collision_rate,
            self.off_road_fraction,
            self.train_seconds,
        ]
    }
}

/// One learner's statistics on one style (or on the mean over styles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LearnerStats {
    /// The learner and variant.
    pub learner: Entry,
    /// Its statistics over seeds.
    #[serde(flatten)]
    pub stats: ScoreStats,
}

/// One style's row of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StyleStats {
    /// The style.
    pub style: Style,
    /// Whether it was held out of the PCA.
    pub test_style: bool,
    /// Per learner, in report order.
    pub learners: Vec<LearnerStats>,
    /// The style's own evaluation drive over seeds: collisions per step.
    pub own_collision_rate: Stat,
    /// The style's own evaluation drive over seeds: off-road share.
    pub own_off_road_fraction: Stat,
}

/// The whole comparison, as `compare.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareReport {
    /// The configuration (its `compare.learners` are the learners compared).
    pub config: ExperimentConfig,
    /// The seeds run.
    pub seeds: Vec<u64>,
    /// Number of abstract features per seed.
    pub d: Vec<usize>,
    /// The learners (and variants) in report order.
    pub learners: Vec<String>,
    /// Per style, in Table 1 order.
    pub styles: Vec<StyleStats>,
    /// Per learner: the mean over the 19 styles of each seed, then mean and sd over seeds.
    pub mean: Vec<LearnerStats>,
    /// Every other learner against the paper's method (`projection-modified`), paired
    /// over the (style, seed) pairs on similarity over all states; empty when it was not
    /// compared.
    pub paired: Vec<PairedComparison>,
    /// Every single successful run, so every figure can be recomputed.
    pub runs: Vec<Run>,
    /// Every failed run (left out of the statistics).
    pub failures: Vec<Failure>,
}

/// Summarize seeds into the report.
pub fn summarize(config: &ExperimentConfig, seeds: &[SeedComparison]) -> CompareReport {
    let entries = config.compare.entries();
    let all: Vec<Run> = seeds.iter().flat_map(|s| s.runs.iter().copied()).collect();
    let styles = Style::ALL
        .iter()
        .enumerate()
        .map(|(i, &style)| StyleStats {
            style,
            test_style: config.test_styles.contains(style),
            own_collision_rate: Stat::of(
                &seeds
                    .iter()
                    .filter_map(|s| s.own_drives.get(i).map(|d| d.collision_rate()))
                    .collect::<Vec<_>>(),
            ),
            own_off_road_fraction: Stat::of(
                &seeds
                    .iter()
                    .filter_map(|s| s.own_drives.get(i).map(|d| d.off_road_fraction()))
                    .collect::<Vec<_>>(),
            ),
            learners: entries
                .iter()
                .map(|&learner| {
                    let scores: Vec<Score> = all
                        .iter()
                        .filter(|r| r.style == style && r.learner == learner)
                        .map(|r| r.score)
                        .collect();
                    LearnerStats {
                        learner,
                        stats: ScoreStats::of(&scores),
                    }
                })
                .collect(),
        })
        .collect();
    let mean = entries
        .iter()
        .map(|&learner| {
            // Per seed, the mean over the styles it learned (all 19 unless one failed); then
            // statistics over seeds.
            let per_seed: Vec<Score> = seeds
                .iter()
                .filter(|s| s.runs.iter().any(|r| r.learner == learner))
                .map(|s| {
                    let mine: Vec<&Run> = s.runs.iter().filter(|r| r.learner == learner).collect();
                    let n = mine.len() as f64;
                    let avg = |k: usize| mine.iter().map(|r| r.score.metrics()[k]).sum::<f64>() / n;
                    Score {
                        similarity_all: avg(0),
                        similarity_visited: avg(1),
                        collision_rate: avg(2),
                        off_road_fraction: avg(3),
                        train_seconds: avg(4),
                    }
                })
                .collect();
            LearnerStats {
                learner,
                stats: ScoreStats::of(&per_seed),
            }
        })
        .collect();
    let seed_numbers: Vec<u64> = seeds.iter().map(|s| s.seed).collect();
    CompareReport {
        config: config.clone(),
        paired: paired::against_reference(&entries, &seed_numbers, &all),
        seeds: seed_numbers,
        d: seeds.iter().map(|s| s.d).collect(),
        learners: entries.iter().map(Entry::name).collect(),
        styles,
        mean,
        runs: all,
        failures: seeds
            .iter()
            .flat_map(|s| s.failures.iter().cloned())
            .collect(),
    }
}

/// Run the whole comparison: every learner of `config.compare.learners` on `config.seeds`
/// seeds from `config.seed`; `progress` is called once per finished (seed, style, entry).
///
/// # Errors
/// [`CompareError`] for no seeds or no learners, or a basis that cannot be built.
pub fn compare(
    config: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<CompareReport, CompareError> {
    if config.seeds == 0 {
        return Err(CompareError::NoSeeds);
    }
    if config.compare.learners.is_empty() {
        return Err(CompareError::NoLearners);
    }
    let mut seeds = Vec::new();
    for c in config.each_seed() {
        seeds.push(compare_seed(&c, progress)?);
    }
    Ok(summarize(config, &seeds))
}

#[cfg(test)]
pub(crate) mod tests;
