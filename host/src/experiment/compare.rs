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
//! styles is over the 18 styles it learned. The report, and the whole command over seeds,
//! is [`crate::report::compare`].

use hwirl_core::style::Style;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::eval::score::visit_weights;
use crate::experiment::{
    ExperimentConfig, basis, demonstrations, feature_maps, learn_style, own_drive,
};
use crate::features::pca::PcaError;
use crate::learn::registry::{LearnerRef, LearnerSet};
use hwirl_core::simulator::DriveSummary;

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
pub struct CompareSettings {
    /// The learners compared, in registry order (default: every learner of
    /// `hwirl learners`); `hwirl compare --learner NAME`, repeated, sets them.
    pub learners: LearnerSet,
}

impl CompareSettings {
    /// The columns of the comparison.
    pub fn entries(&self) -> Vec<Entry> {
        Entry::of(self.learners)
    }
}

/// Number of progress ticks of [`crate::report::compare`] with `config`: one per (seed, style,
/// entry).
pub fn progress_total(config: &ExperimentConfig) -> u64 {
    config.seeds as u64 * (Style::ALL.len() * config.compare.entries().len()) as u64
}

/// Why a comparison failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompareError {
    /// The PCA failed.
    #[error("seed {seed}: PCA: {error}")]
    Pca {
        /// The seed.
        seed: u64,
        /// The error.
        error: PcaError,
    },
    /// The configuration is unusable.
    #[error("invalid setting: {0}")]
    Config(String),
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
