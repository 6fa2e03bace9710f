//! The results of `hwirl reproduce` over its seeds: the paper's Table 2 beside hwirl's,
//! per style and variant, and the tests of "modified beats original" ([`Report`], made by
//! [`summarize`]). `crate::report::table2` writes it as `report.json`, `table2.csv` and the
//! text table.
//!
//! Two similarity measures are reported, and named everywhere:
//!
//! * `similarity_all`: the fraction of all 5000 states where the learned policy takes the
//!   style's action (the paper's measure);
//! * `similarity_visited`: the same agreement weighted by the style's own discounted
//!   state-visit frequency (exact, from the style's rule), which is what matters on the
//!   road: states the style never reaches weigh nothing.
//!
//! The means over the 19 styles and the tests of "modified beats original" (an exact
//! one-sided sign test over all (style, seed) pairs, and, with two or more seeds, a
//! one-sided paired t-test over the per-seed mean similarities) are
//! [`crate::experiment::paired_summary`], which every cell of `hwirl sweep` uses too.

use hwirl_core::highway::STATES;
use hwirl_core::simulator::DriveSummary;
use hwirl_core::style::Style;
use serde::Serialize;

use crate::eval::score::{Similarity, pooled};
use crate::eval::stats::{PairedTest, Stat};
use std::time::Instant;

use crate::experiment::{
    ExperimentConfig, ExperimentError, PAPER_D, PAPER_MEAN, PairedSummary, SeedReport,
    SimilarityStats, Variants, paired_summary, run_seed,
};
use crate::learn::Diagnostics;

/// One variant of one style over all seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantReport {
    /// Over seeds, fractions in [0, 1].
    pub similarity_all: Stat,
    /// Over seeds, fractions in [0, 1].
    pub similarity_visited: Stat,
    /// Per seed.
    pub per_seed: Vec<Similarity>,
    /// The learned policy's evaluation drives of every seed, pooled (collision rate, time
    /// per lane and off-road share over all of their steps: the means over seeds).
    pub drive: DriveSummary,
    /// The learner's iterations per seed.
    pub iterations: Vec<usize>,
    /// The output iteration per seed (closest to the expert in feature space).
    pub best_iteration: Vec<usize>,
    /// `|mu_E - mu|` of the output policy per seed (`null` where the learner does not
    /// compute it).
    pub distance: Vec<Option<f64>>,
    /// Whether the learner reached its tolerance, per seed.
    pub converged: Vec<bool>,
}

/// One style's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StyleRow {
    /// Short name.
    pub style: String,
    /// Held out of the PCA (LM3, RM3).
    pub test_style: bool,
    /// Without importance rating.
    pub original: VariantReport,
    /// With importance rating.
    pub modified: VariantReport,
    /// The style's own evaluation drives, pooled over seeds.
    pub style_drive: DriveSummary,
}

/// Everything `report.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The configuration used.
    pub config: ExperimentConfig,
    /// Seeds run.
    pub seeds: Vec<u64>,
    /// Number of abstract features of the first seed (the paper: 11).
    pub d: usize,
    /// Per seed.
    pub d_per_seed: Vec<usize>,
    /// All eigenvalues of the first seed's PCA, descending.
    pub eigenvalues: Vec<f64>,
    /// Per seed.
    pub eigenvalues_per_seed: Vec<Vec<f64>>,
    /// The measures, explained.
    pub measures: Similarity2Doc,
    /// Per style, in Table 1 order.
    pub styles: Vec<StyleRow>,
    /// Means over the 19 styles: statistics over seeds of the per-seed means.
    pub mean: Variants<SimilarityStats>,
    /// The paper's means (Table 2): similarity over all states.
    pub paper_mean: Variants<f64>,
    /// The paper's d.
    pub paper_d: usize,
    /// Tests of "modified beats original".
    pub tests: Vec<PairedTest>,
    /// Wall time of each seed, seconds.
    pub seconds_per_seed: Vec<f64>,
    /// The exported images and their quantization quality (first seed), when exported.
    pub images: Vec<ImageReport>,
}

/// One exported image and how well its quantized reward keeps the policy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImageReport {
    /// The file, relative to the output folder.
    pub file: String,
    /// Style.
    pub style: String,
    /// "original" or "modified".
    pub variant: &'static str,
    /// Image size in bytes.
    pub bytes: usize,
    /// Largest |dequantized - float| over the reward's 25000 pairs.
    pub reward_max_error: f64,
    /// Fraction of states where value iteration on the image's dequantized reward picks
    /// the same action as on the float reward.
    pub policy_agreement: f64,
}

/// The description of the two measures carried in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Similarity2Doc {
    /// What `similarity_all` is.
    pub similarity_all: String,
    /// What `similarity_visited` is.
    pub similarity_visited: String,
}

impl Similarity2Doc {
    /// The two descriptions.
    fn new() -> Similarity2Doc {
        Similarity2Doc {
            similarity_all: format!(
                "fraction of all {STATES} states where the learned policy takes the style's action (the paper's measure)"
            ),
            similarity_visited: "agreement weighted by the style's own discounted state-visit frequency (exact, from its rule)".to_owned(),
        }
    }
}

fn variant_report(results: &[SeedReport], style: usize, modified: bool) -> VariantReport {
    let learned: Vec<_> = results
        .iter()
        .map(|r| {
            let s = &r.styles[style];
            if modified { &s.modified } else { &s.original }
        })
        .collect();
    let all: Vec<f64> = learned
        .iter()
        .map(|l| l.similarity.similarity_all)
        .collect();
    let visited: Vec<f64> = learned
        .iter()
        .map(|l| l.similarity.similarity_visited)
        .collect();

    let diagnostics: Vec<&Diagnostics> = learned.iter().map(|l| &l.learned.diagnostics).collect();
    VariantReport {
        similarity_all: Stat::of(&all),
        similarity_visited: Stat::of(&visited),
        per_seed: learned.iter().map(|l| l.similarity).collect(),
        drive: pooled(learned.iter().map(|l| &l.drive)),
        iterations: diagnostics.iter().map(|d| d.iterations).collect(),
        best_iteration: diagnostics.iter().map(|d| d.best_iteration).collect(),
        distance: diagnostics.iter().map(|d| d.distance).collect(),
        converged: diagnostics.iter().map(|d| d.converged).collect(),
    }
}

/// Aggregate the seeds into the report.
pub fn summarize(config: &ExperimentConfig, results: &[SeedReport], seconds: Vec<f64>) -> Report {
    let styles: Vec<StyleRow> = Style::ALL
        .iter()
        .enumerate()
        .map(|(i, &style)| StyleRow {
            style: style.name().to_owned(),
            test_style: config.test_styles.contains(style),
            original: variant_report(results, i, false),
            modified: variant_report(results, i, true),
            style_drive: pooled(results.iter().map(|r| &r.styles[i].own_drive)),
        })
        .collect();
    let PairedSummary { mean, tests, .. } = paired_summary(results);
    Report {
        config: config.clone(),
        seeds: results.iter().map(|r| r.config.seed).collect(),
        d: results[0].pca.d(),
        d_per_seed: results.iter().map(|r| r.pca.d()).collect(),
        eigenvalues: results[0].pca.eigenvalues().to_vec(),
        eigenvalues_per_seed: results
            .iter()
            .map(|r| r.pca.eigenvalues().to_vec())
            .collect(),
        measures: Similarity2Doc::new(),
        styles,
        mean,
        paper_mean: PAPER_MEAN,
        paper_d: PAPER_D,
        tests,
        seconds_per_seed: seconds,
        images: Vec::new(),
    }
}

/// The paper's experiment over every seed of `config` (`seed, seed + 1, ...,
/// seed + seeds - 1`), one [`run_seed`] each, timed, and summarized; `progress` is called
/// once per learned (style, variant, seed). Returns the report and every seed's own
/// results (`hwirl reproduce` writes the first seed's policies, strips and images).
///
/// # Errors
/// [`ExperimentError::NoSeeds`] when `config.seeds` is 0, or the first seed that fails.
pub fn run_seeds(
    config: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<(Report, Vec<SeedReport>), ExperimentError> {
    if config.seeds == 0 {
        return Err(ExperimentError::NoSeeds);
    }
    let mut results = Vec::with_capacity(config.seeds);
    let mut seconds = Vec::with_capacity(config.seeds);
    for experiment in config.each_seed() {
        let start = Instant::now();
        results.push(run_seed(&experiment, progress)?);
        seconds.push(start.elapsed().as_secs_f64());
    }
    Ok((summarize(config, &results, seconds), results))
}
