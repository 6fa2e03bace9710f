//! `hwirl reproduce`: the paper's experiment over one or more seeds, its Table 2 beside
//! the paper's, and every file needed to check it.
//!
//! Two similarity measures are reported, and named everywhere:
//!
//! * `similarity_all`: the fraction of all 5000 states where the learned policy takes the
//!   style's action (the paper's measure);
//! * `similarity_visited`: the same agreement weighted by the style's own discounted
//!   state-visit frequency (exact, from the style's rule), which is what matters on the
//!   road: states the style never reaches weigh nothing.
//!
//! "Modified beats original" is tested two ways: an exact one-sided sign test over all
//! (style, seed) pairs, and, with two or more seeds, a one-sided paired t-test over the
//! per-seed mean similarities.

use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};
use std::time::Instant;

use hwirl_core::style::Style;
use serde::Serialize;
use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, StudentsT};

use crate::drive::{DriveConfig, drive};
use crate::experiment::{DriveStats, ExperimentConfig, ExperimentError, SeedResult, run_seed};
use crate::figures::{BarChart, Reference, Series};
use crate::files::write_bytes_atomically;
use crate::policy::TabularPolicy;
use crate::render::{RenderError, Strip, render_strip};

/// The paper's reported mean similarities (Table 2): without and with importance rating.
pub const PAPER_MEAN: Variants<f64> = Variants {
    original: 0.7595,
    modified: 0.8398,
};

/// The paper's number of abstract features (99.9% of the eigenvalue sum).
pub const PAPER_D: usize = 11;

/// A value for each of the two variants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variants<T> {
    /// Without importance rating.
    pub original: T,
    /// With importance rating (rewards scaled by `sqrt(ev)`).
    pub modified: T,
}

/// What `hwirl reproduce` runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct ReproduceConfig {
    /// Seeds `seed, seed + 1, ..., seed + seeds - 1` are run.
    pub seeds: usize,
    /// The experiment (its `seed` is the first seed).
    pub experiment: ExperimentConfig,
    /// Output folder.
    pub out: PathBuf,
    /// Whether to draw one time-space strip per style beside its learned policy.
    pub strips: bool,
    /// Whether to export a signed image of every learned policy (first seed).
    pub images: bool,
    /// The secret key that signs them; `None`: `<out>/keys/hwirl.key`, generated if missing.
    pub key: Option<PathBuf>,
}

/// Why `hwirl reproduce` failed.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// The experiment failed.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// No seeds were asked for.
    #[error("--seeds must be at least 1")]
    NoSeeds,
    /// Writing an output failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// A figure or strip could not be drawn.
    #[error("{0}")]
    Draw(String),
    /// A strip could not be written.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The signing key could not be made or read.
    #[error(transparent)]
    Key(#[from] crate::keys::KeyError),
    /// The signing key file is bad.
    #[error(transparent)]
    KeyFile(#[from] crate::files::InputError),
    /// An image could not be exported.
    #[error("image of {style}: {error}")]
    Export {
        /// Which image.
        style: String,
        /// The error.
        error: crate::export::ExportError,
    },
}

/// Mean and standard deviation (sample, `n - 1`; 0 for one value).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
}

impl MeanSd {
    /// Of `values` (NaN mean for none).
    pub fn of(values: &[f64]) -> MeanSd {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let sd = if values.len() > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        MeanSd { mean, sd }
    }
}

/// The two similarities of one learned policy (or their means).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Similarity {
    /// Over all 5000 states (the paper's measure), a fraction in [0, 1].
    pub similarity_all: f64,
    /// Weighted by the style's own state-visit frequency, a fraction in [0, 1].
    pub similarity_visited: f64,
}

/// One variant of one style over all seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantReport {
    /// Mean over seeds, fraction in [0, 1].
    pub similarity_all: f64,
    /// Mean over seeds, fraction in [0, 1].
    pub similarity_visited: f64,
    /// Standard deviation over seeds.
    pub similarity_all_sd: f64,
    /// Standard deviation over seeds.
    pub similarity_visited_sd: f64,
    /// Per seed.
    pub per_seed: Vec<Similarity>,
    /// Mean collision rate of the learned policy over the evaluation drives.
    pub collision_rate: f64,
    /// Mean time per lane 0..=4 of the learned policy.
    pub lane_fraction: [f64; 5],
    /// Mean off-road share of the learned policy.
    pub off_road_fraction: f64,
    /// IRL iterations per seed.
    pub iterations: Vec<usize>,
    /// The output iteration per seed (closest to the expert in feature space).
    pub best_iteration: Vec<usize>,
    /// `|mu_E - mu|` of the output policy per seed.
    pub distance: Vec<f64>,
    /// Whether IRL reached its tolerance, per seed.
    pub converged: Vec<bool>,
}

/// One style's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StyleReport {
    /// Short name.
    pub style: String,
    /// Held out of the PCA (LM3, RM3).
    pub test_style: bool,
    /// Without importance rating.
    pub original: VariantReport,
    /// With importance rating.
    pub modified: VariantReport,
    /// The style's own evaluation drive (mean over seeds).
    pub style_drive: DriveStats,
}

/// A one-sided test of "modified beats original".
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedTest {
    /// Which test.
    pub test: String,
    /// What was paired.
    pub pairs: String,
    /// Pairs where modified was higher / lower / equal (sign test), or the number of
    /// pairs (t-test, in `better`).
    pub better: usize,
    /// Pairs where modified was lower.
    pub worse: usize,
    /// Ties.
    pub ties: usize,
    /// The t statistic (t-test only).
    pub statistic: Option<f64>,
    /// One-sided p-value for "modified > original".
    pub p_value: f64,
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
    pub styles: Vec<StyleReport>,
    /// Means over the 19 styles (mean over seeds of the per-seed means).
    pub mean: Variants<Similarity>,
    /// Standard deviation over seeds of the per-seed means.
    pub mean_sd: Variants<Similarity>,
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
    pub similarity_all: &'static str,
    /// What `similarity_visited` is.
    pub similarity_visited: &'static str,
}

const MEASURES: Similarity2Doc = Similarity2Doc {
    similarity_all: "fraction of all 5000 states where the learned policy takes the style's action (the paper's measure)",
    similarity_visited: "agreement weighted by the style's own discounted state-visit frequency (exact, from its rule)",
};

fn write(path: &Path, bytes: &[u8]) -> Result<(), ReproduceError> {
    write_bytes_atomically(path, bytes).map_err(|source| ReproduceError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Run the experiment and write every output into `config.out`; `progress` is called
/// once per learned (style, variant, seed). Returns the report.
pub fn reproduce(
    config: &ReproduceConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Report, ReproduceError> {
    if config.seeds == 0 {
        return Err(ReproduceError::NoSeeds);
    }
    let first = config.experiment.seed;
    let mut results = Vec::with_capacity(config.seeds);
    let mut seconds = Vec::with_capacity(config.seeds);
    for k in 0..config.seeds as u64 {
        let experiment = ExperimentConfig {
            seed: first.wrapping_add(k),
            ..config.experiment
        };
        let start = Instant::now();
        results.push(run_seed(&experiment, progress)?);
        seconds.push(start.elapsed().as_secs_f64());
    }
    let mut report = summarize(&config.experiment, &results, seconds);
    if config.images {
        report.images = export_images(config, &results[0])?;
    }
    write_outputs(config, &report, &results[0])?;
    Ok(report)
}

fn variant_report(results: &[SeedResult], style: usize, modified: bool) -> VariantReport {
    let learned: Vec<_> = results
        .iter()
        .map(|r| {
            let s = &r.styles[style];
            if modified { &s.modified } else { &s.original }
        })
        .collect();
    let all: Vec<f64> = learned.iter().map(|l| l.similarity_all).collect();
    let visited: Vec<f64> = learned.iter().map(|l| l.similarity_visited).collect();
    let n = learned.len() as f64;
    let mut lane_fraction = [0.0; 5];
    for l in &learned {
        lane_fraction
            .iter_mut()
            .zip(l.drive.lane_fraction)
            .for_each(|(a, b)| *a += b / n);
    }
    let (a, v) = (MeanSd::of(&all), MeanSd::of(&visited));
    VariantReport {
        similarity_all: a.mean,
        similarity_visited: v.mean,
        similarity_all_sd: a.sd,
        similarity_visited_sd: v.sd,
        per_seed: learned
            .iter()
            .map(|l| Similarity {
                similarity_all: l.similarity_all,
                similarity_visited: l.similarity_visited,
            })
            .collect(),
        collision_rate: learned.iter().map(|l| l.drive.collision_rate).sum::<f64>() / n,
        lane_fraction,
        off_road_fraction: learned
            .iter()
            .map(|l| l.drive.off_road_fraction)
            .sum::<f64>()
            / n,
        iterations: learned.iter().map(|l| l.iterations).collect(),
        best_iteration: learned.iter().map(|l| l.best_iteration).collect(),
        distance: learned.iter().map(|l| l.distance).collect(),
        converged: learned.iter().map(|l| l.converged).collect(),
    }
}

fn mean_drive(results: &[SeedResult], style: usize) -> DriveStats {
    let n = results.len() as f64;
    let mut out = DriveStats {
        collision_rate: 0.0,
        lane_fraction: [0.0; 5],
        off_road_fraction: 0.0,
    };
    for r in results {
        let d = &r.styles[style].own_drive;
        out.collision_rate += d.collision_rate / n;
        out.off_road_fraction += d.off_road_fraction / n;
        out.lane_fraction
            .iter_mut()
            .zip(d.lane_fraction)
            .for_each(|(a, b)| *a += b / n);
    }
    out
}

/// One-sided exact sign test: P(X >= better) for X ~ Binomial(better + worse, 1/2).
fn sign_test(pairs: &str, diffs: &[f64]) -> PairedTest {
    let better = diffs.iter().filter(|&&d| d > 0.0).count();
    let worse = diffs.iter().filter(|&&d| d < 0.0).count();
    let ties = diffs.len() - better - worse;
    let n = (better + worse) as u64;
    let p_value = if n == 0 || better == 0 {
        1.0
    } else {
        Binomial::new(0.5, n).map_or(f64::NAN, |b| b.sf(better as u64 - 1))
    };
    PairedTest {
        test: "exact one-sided sign test".into(),
        pairs: pairs.into(),
        better,
        worse,
        ties,
        statistic: None,
        p_value,
    }
}

/// One-sided paired t-test of mean(diffs) > 0 (needs two or more pairs).
fn paired_t(pairs: &str, diffs: &[f64]) -> Option<PairedTest> {
    if diffs.len() < 2 {
        return None;
    }
    let MeanSd { mean, sd } = MeanSd::of(diffs);
    let n = diffs.len() as f64;
    let t = mean / (sd / n.sqrt());
    let p_value = if sd == 0.0 {
        if mean > 0.0 { 0.0 } else { 1.0 }
    } else {
        StudentsT::new(0.0, 1.0, n - 1.0).map_or(f64::NAN, |d| d.sf(t))
    };
    Some(PairedTest {
        test: "one-sided paired t-test".into(),
        pairs: pairs.into(),
        better: diffs.len(),
        worse: 0,
        ties: 0,
        statistic: Some(t),
        p_value,
    })
}

/// Aggregate the seeds into the report.
pub fn summarize(config: &ExperimentConfig, results: &[SeedResult], seconds: Vec<f64>) -> Report {
    let styles: Vec<StyleReport> = Style::ALL
        .iter()
        .enumerate()
        .map(|(i, &style)| StyleReport {
            style: style.name().to_owned(),
            test_style: style.is_test_style(),
            original: variant_report(results, i, false),
            modified: variant_report(results, i, true),
            style_drive: mean_drive(results, i),
        })
        .collect();
    // Per-seed means over the 19 styles.
    let per_seed = |modified: bool, visited: bool| -> Vec<f64> {
        results
            .iter()
            .map(|r| {
                r.styles
                    .iter()
                    .map(|s| {
                        let l = if modified { &s.modified } else { &s.original };
                        if visited {
                            l.similarity_visited
                        } else {
                            l.similarity_all
                        }
                    })
                    .sum::<f64>()
                    / r.styles.len() as f64
            })
            .collect()
    };
    let stat = |modified: bool, visited: bool| MeanSd::of(&per_seed(modified, visited));
    let sim = |f: &dyn Fn(MeanSd) -> f64, modified: bool| Similarity {
        similarity_all: f(stat(modified, false)),
        similarity_visited: f(stat(modified, true)),
    };
    let diffs = |visited: bool| -> Vec<f64> {
        results
            .iter()
            .flat_map(|r| {
                r.styles.iter().map(move |s| {
                    if visited {
                        s.modified.similarity_visited - s.original.similarity_visited
                    } else {
                        s.modified.similarity_all - s.original.similarity_all
                    }
                })
            })
            .collect()
    };
    let seed_diffs = |visited: bool| -> Vec<f64> {
        per_seed(true, visited)
            .iter()
            .zip(per_seed(false, visited))
            .map(|(m, o)| m - o)
            .collect()
    };
    let mut tests = vec![
        sign_test("(style, seed) pairs, similarity_all", &diffs(false)),
        sign_test("(style, seed) pairs, similarity_visited", &diffs(true)),
    ];
    tests.extend(paired_t(
        "per-seed means, similarity_all",
        &seed_diffs(false),
    ));
    tests.extend(paired_t(
        "per-seed means, similarity_visited",
        &seed_diffs(true),
    ));
    Report {
        config: *config,
        seeds: results.iter().map(|r| r.config.seed).collect(),
        d: results[0].pca.d(),
        d_per_seed: results.iter().map(|r| r.pca.d()).collect(),
        eigenvalues: results[0].pca.eigenvalues().to_vec(),
        eigenvalues_per_seed: results
            .iter()
            .map(|r| r.pca.eigenvalues().to_vec())
            .collect(),
        measures: MEASURES,
        styles,
        mean: Variants {
            original: sim(&|m| m.mean, false),
            modified: sim(&|m| m.mean, true),
        },
        mean_sd: Variants {
            original: sim(&|m| m.sd, false),
            modified: sim(&|m| m.sd, true),
        },
        paper_mean: PAPER_MEAN,
        paper_d: PAPER_D,
        tests,
        seconds_per_seed: seconds,
        images: Vec::new(),
    }
}

/// Export a signed image (policy, projection, reward) of both variants of every style,
/// and measure, per image, how many states keep their action when value iteration runs
/// on the image's dequantized reward instead of the float one.
fn export_images(
    config: &ReproduceConfig,
    first: &SeedResult,
) -> Result<Vec<ImageReport>, ReproduceError> {
    use crate::mdp::{HighwayMdp, Reward};
    use crate::solve::{ViConfig, value_iteration};
    use hwirl_core::highway::{ACTIONS, State};
    use hwirl_core::image::ValidImage;
    use rayon::prelude::*;

    let key_path = match &config.key {
        Some(path) => path.clone(),
        None => {
            let dir = config.out.join("keys");
            let path = dir.join(crate::keys::SECRET_KEY_FILE);
            if !path.exists() {
                crate::keys::keygen(&dir)?;
            }
            path
        }
    };
    let key = crate::keys::read_signing_key(&key_path)?;
    let mdp = HighwayMdp::new(first.config.traffic);
    let irl = &first.config.irl;
    let jobs: Vec<(usize, usize)> = (0..first.styles.len())
        .flat_map(|i| [(i, 0), (i, 1)])
        .collect();
    jobs.par_iter()
        .map(|&(i, v)| {
            let s = &first.styles[i];
            let learned = if v == 0 { &s.original } else { &s.modified };
            let variant = if v == 0 { "original" } else { "modified" };
            let features = &first.features[v];
            let reward = features.reward(&learned.w);
            let projection = crate::train::projection_data(
                &first.pca,
                features,
                &learned.mu_e,
                &learned.w,
                v == 1,
                irl.gamma,
            );
            let name = s.style.name();
            let file = format!("images/{name}-{variant}.hwi");
            let tag = serde_json::to_string(&(&first.config, variant, name)).unwrap_or_default();
            let input = crate::export::ExportInput {
                policy: &learned.policy,
                style: name,
                sequence: 1,
                fingerprint: crate::export::fingerprint(tag.as_bytes()),
                projection: Some(&projection),
                reward: Some(&reward),
            };
            let err = |error| ReproduceError::Export {
                style: format!("{name} {variant}"),
                error,
            };
            let exported =
                crate::export::export_image(&config.out.join(&file), &input, &key).map_err(err)?;
            let image =
                ValidImage::validate(&exported.bytes, &key.verifying_key()).map_err(|e| {
                    ReproduceError::Draw(format!(
                        "{file}: the exported image does not validate: {e}"
                    ))
                })?;
            let table = image
                .reward()
                .ok_or_else(|| ReproduceError::Draw(format!("{file}: no reward section")))?;
            let dequantized: Vec<f64> = State::all()
                .flat_map(|st| {
                    hwirl_core::highway::Action::ALL.map(|a| f64::from(table.reward(st, a)))
                })
                .collect();
            let reward_max_error = dequantized
                .iter()
                .zip(&reward)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let solve = |r: Vec<f64>| {
                let r = Reward::new(r, ACTIONS);
                let scale = r.max_abs();
                let vi = ViConfig {
                    gamma: irl.gamma,
                    tolerance: (irl.vi_tolerance * scale / (1.0 - irl.gamma))
                        .max(f64::MIN_POSITIVE),
                    max_sweeps: 1_000_000,
                };
                value_iteration(&mdp, &r, &vi, None).policy
            };
            let (float, quantized) = (solve(reward.clone()), solve(dequantized));
            let same = float.iter().zip(&quantized).filter(|(a, b)| a == b).count();
            Ok(ImageReport {
                file,
                style: name.to_owned(),
                variant,
                bytes: exported.bytes.len(),
                reward_max_error,
                policy_agreement: same as f64 / float.len() as f64,
            })
        })
        .collect()
}

fn pct(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

fn pct_sd(mean: f64, sd: f64, seeds: usize) -> String {
    if seeds > 1 {
        format!("{:.1}±{:.1}%", 100.0 * mean, 100.0 * sd)
    } else {
        format!("{:.1}%", 100.0 * mean)
    }
}

/// The paper's Table 2 beside hwirl's, as printed by `hwirl reproduce`.
pub fn table_text(report: &Report) -> String {
    let k = report.seeds.len();
    let mut out = String::new();
    let c = &report.config;
    let _ = writeln!(
        out,
        "hwirl reproduce: {} method, seed{} {}, gamma {}, {} demonstration steps per style",
        c.irl.algorithm.name(),
        if k > 1 { "s" } else { "" },
        if k > 1 {
            format!("{}..={}", report.seeds[0], report.seeds[k - 1])
        } else {
            report.seeds[0].to_string()
        },
        c.irl.gamma,
        c.demo_steps
    );
    let ev: Vec<String> = report
        .eigenvalues
        .iter()
        .map(|e| format!("{e:.3e}"))
        .collect();
    let _ = writeln!(
        out,
        "abstract features d = {} (paper: {}; {:.1}% of the eigenvalue sum); eigenvalues: {}",
        report.d,
        report.paper_d,
        100.0 * c.pca.variance_share,
        ev.join(" ")
    );
    let _ = writeln!(
        out,
        "\nsimilarity = share of all 5000 states where the learned policy acts as the style (the paper's measure);\n\
         visited   = the same, weighted by the style's own state-visit frequency.\n\
         The paper gives only the means of its Table 2 here; per-style paper figures are not available to hwirl (shown as -).\n"
    );
    let _ = writeln!(
        out,
        "{:<5} | {:>10} {:>10} | {:>11} {:>11} | {:>11} {:>11} | {:>8} {:>8} {:>8}",
        "style",
        "paper orig",
        "paper mod",
        "hwirl orig",
        "hwirl mod",
        "visit orig",
        "visit mod",
        "coll sty",
        "coll org",
        "coll mod"
    );
    let _ = writeln!(out, "{}", "-".repeat(112));
    for s in &report.styles {
        let name = if s.test_style {
            format!("{}*", s.style)
        } else {
            s.style.clone()
        };
        let _ = writeln!(
            out,
            "{:<5} | {:>10} {:>10} | {:>11} {:>11} | {:>11} {:>11} | {:>8} {:>8} {:>8}",
            name,
            "-",
            "-",
            pct_sd(s.original.similarity_all, s.original.similarity_all_sd, k),
            pct_sd(s.modified.similarity_all, s.modified.similarity_all_sd, k),
            pct_sd(
                s.original.similarity_visited,
                s.original.similarity_visited_sd,
                k
            ),
            pct_sd(
                s.modified.similarity_visited,
                s.modified.similarity_visited_sd,
                k
            ),
            pct(s.style_drive.collision_rate),
            pct(s.original.collision_rate),
            pct(s.modified.collision_rate),
        );
    }
    let _ = writeln!(out, "{}", "-".repeat(112));
    let m = &report.mean;
    let sd = &report.mean_sd;
    let _ = writeln!(
        out,
        "{:<5} | {:>10} {:>10} | {:>11} {:>11} | {:>11} {:>11} |",
        "mean",
        pct(report.paper_mean.original),
        pct(report.paper_mean.modified),
        pct_sd(m.original.similarity_all, sd.original.similarity_all, k),
        pct_sd(m.modified.similarity_all, sd.modified.similarity_all, k),
        pct_sd(
            m.original.similarity_visited,
            sd.original.similarity_visited,
            k
        ),
        pct_sd(
            m.modified.similarity_visited,
            sd.modified.similarity_visited,
            k
        ),
    );
    let _ = writeln!(
        out,
        "\n* held out of the PCA basis (test styles). coll = collisions per step over a {}-step drive: the style's own, then the learned policies'.",
        c.eval_steps
    );
    if let Some(worst) = report
        .images
        .iter()
        .min_by(|a, b| a.policy_agreement.total_cmp(&b.policy_agreement))
    {
        let _ = writeln!(
            out,
            "images: {} signed (policy, projection, reward) in images/; value iteration on the dequantized int16 reward keeps the float policy's action on >= {:.2}% of states (worst: {} {})",
            report.images.len(),
            100.0 * worst.policy_agreement,
            worst.style,
            worst.variant
        );
    }
    for t in &report.tests {
        let detail = match t.statistic {
            Some(stat) => format!("t = {stat:.2}, {} pairs", t.better),
            None => format!("{} better, {} worse, {} tied", t.better, t.worse, t.ties),
        };
        let _ = writeln!(
            out,
            "modified > original, {} over {}: {detail}, p = {:.3e}",
            t.test, t.pairs, t.p_value
        );
    }
    out
}

/// `table2.csv`: one row per style and the mean row.
pub fn table_csv(report: &Report) -> String {
    let mut out = String::from(
        "style,test_style,paper_original,paper_modified,original_all,modified_all,original_all_sd,modified_all_sd,\
         original_visited,modified_visited,original_visited_sd,modified_visited_sd,\
         style_collision_rate,original_collision_rate,modified_collision_rate\n",
    );
    for s in &report.styles {
        let _ = writeln!(
            out,
            "{},{},,,{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            s.style,
            s.test_style,
            s.original.similarity_all,
            s.modified.similarity_all,
            s.original.similarity_all_sd,
            s.modified.similarity_all_sd,
            s.original.similarity_visited,
            s.modified.similarity_visited,
            s.original.similarity_visited_sd,
            s.modified.similarity_visited_sd,
            s.style_drive.collision_rate,
            s.original.collision_rate,
            s.modified.collision_rate
        );
    }
    let (m, sd) = (&report.mean, &report.mean_sd);
    let _ = writeln!(
        out,
        "mean,,{:.4},{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},,,",
        report.paper_mean.original,
        report.paper_mean.modified,
        m.original.similarity_all,
        m.modified.similarity_all,
        sd.original.similarity_all,
        sd.modified.similarity_all,
        m.original.similarity_visited,
        m.modified.similarity_visited,
        sd.original.similarity_visited,
        sd.modified.similarity_visited
    );
    out
}

fn eigenvalue_figure(report: &Report) -> Result<String, String> {
    let ev = &report.eigenvalues;
    let total: f64 = ev.iter().sum();
    let top = ev.first().copied().unwrap_or(1.0).max(f64::MIN_POSITIVE);
    let mut cumulative = Vec::with_capacity(ev.len());
    let mut acc = 0.0;
    for e in ev {
        acc += e;
        cumulative.push(acc / total * top);
    }
    BarChart {
        title: format!(
            "Fig. 2: eigenvalues of the PCA over 17 demonstrations (d = {} kept for {:.1}%; paper: d = {})",
            report.d,
            100.0 * report.config.pca.variance_share,
            report.paper_d
        ),
        y_label: "eigenvalue".into(),
        categories: (1..=ev.len()).map(|i| i.to_string()).collect(),
        series: vec![
            Series {
                name: "eigenvalue".into(),
                colour: RGBColor(70, 110, 180),
                values: ev.clone(),
                errors: None,
            },
            Series {
                name: "cumulative share (scaled to the first)".into(),
                colour: RGBColor(200, 200, 200),
                values: cumulative,
                errors: None,
            },
        ],
        references: Vec::new(),
        y_range: (0.0, top * 1.05),
        percent: false,
    }
    .to_svg()
}

use plotters::style::RGBColor;

fn similarity_figure(report: &Report) -> Result<String, String> {
    let k = report.seeds.len() > 1;
    let series = |name: &str, colour, f: &dyn Fn(&StyleReport) -> (f64, f64)| Series {
        name: name.into(),
        colour,
        values: report.styles.iter().map(|s| f(s).0).collect(),
        errors: k.then(|| report.styles.iter().map(|s| f(s).1).collect()),
    };
    BarChart {
        title: "Fig. 3: policy similarity per style (all 5000 states), without and with importance rating".into(),
        y_label: "similarity".into(),
        categories: report.styles.iter().map(|s| s.style.clone()).collect(),
        series: vec![
            series("original", RGBColor(150, 150, 150), &|s| {
                (s.original.similarity_all, s.original.similarity_all_sd)
            }),
            series("modified (importance rating)", RGBColor(40, 120, 200), &|s| {
                (s.modified.similarity_all, s.modified.similarity_all_sd)
            }),
        ],
        references: vec![
            Reference {
                label: format!("paper mean original {}", pct(report.paper_mean.original)),
                value: report.paper_mean.original,
                colour: RGBColor(120, 120, 120),
            },
            Reference {
                label: format!("paper mean modified {}", pct(report.paper_mean.modified)),
                value: report.paper_mean.modified,
                colour: RGBColor(20, 80, 160),
            },
        ],
        y_range: (0.0, 1.0),
        percent: true,
    }
    .to_svg()
}

/// Write table2.csv, report.json, the figures, the policies and the strips.
fn write_outputs(
    config: &ReproduceConfig,
    report: &Report,
    first: &SeedResult,
) -> Result<(), ReproduceError> {
    let out = &config.out;
    write(&out.join("table2.csv"), table_csv(report).as_bytes())?;
    let json =
        serde_json::to_string_pretty(report).map_err(|e| ReproduceError::Draw(e.to_string()))?;
    write(&out.join("report.json"), json.as_bytes())?;
    write(
        &out.join("fig2-eigenvalues.svg"),
        eigenvalue_figure(report)
            .map_err(ReproduceError::Draw)?
            .as_bytes(),
    )?;
    write(
        &out.join("fig3-similarity.svg"),
        similarity_figure(report)
            .map_err(ReproduceError::Draw)?
            .as_bytes(),
    )?;
    let policies = out.join("policies");
    for (s, demo) in first.styles.iter().zip(&first.demos) {
        let name = s.style.name();
        let save = |suffix: &str, p: &TabularPolicy| {
            let path = policies.join(format!("{name}-{suffix}.csv"));
            p.write_csv(&path)
                .map_err(|source| ReproduceError::Write { path, source })
        };
        save("original", &s.original.policy)?;
        save("modified", &s.modified.policy)?;
        save("style", &TabularPolicy::from_policy(&s.style))?;
        if config.strips {
            // The learned (modified) policy on the demonstration's own traffic.
            let traffic_seed = crate::experiment::derived_seed(
                first.config.seed,
                Style::ALL.iter().position(|&x| x == s.style).unwrap_or(0) as u64,
            );
            let learned = drive(
                &s.modified.policy,
                &DriveConfig {
                    steps: first.config.demo_steps,
                    seed: traffic_seed,
                    noise: 0.0,
                    traffic: first.config.traffic,
                },
            );
            let label = format!("{name} learned (modified)");
            render_strip(
                Strip::new(name, &demo.trajectory),
                Some(Strip::new(&label, &learned.trajectory)),
                &out.join("strips").join(format!("{name}.svg")),
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_test_matches_the_binomial_tail() {
        // 9 better, 1 worse: P(X >= 9 | n = 10) = 11 / 1024.
        let mut d = vec![0.1; 9];
        d.push(-0.1);
        d.push(0.0);
        let t = sign_test("x", &d);
        assert_eq!((t.better, t.worse, t.ties), (9, 1, 1));
        assert!((t.p_value - 11.0 / 1024.0).abs() < 1e-12, "{}", t.p_value);
        assert_eq!(sign_test("x", &[-1.0]).p_value, 1.0);
    }

    #[test]
    fn paired_t_matches_a_hand_computation() {
        // diffs 1, 2, 3: mean 2, sd 1, t = 2 / (1 / sqrt 3) = 3.464, df 2: p = 0.0371.
        let t = paired_t("x", &[1.0, 2.0, 3.0]).unwrap();
        assert!((t.statistic.unwrap() - 12f64.sqrt()).abs() < 1e-12);
        assert!((t.p_value - 0.037_086).abs() < 1e-5, "{}", t.p_value);
        assert!(paired_t("x", &[1.0]).is_none());
    }

    #[test]
    fn mean_sd_uses_the_sample_deviation() {
        let m = MeanSd::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m.mean, 2.5);
        assert!((m.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(MeanSd::of(&[7.0]).sd, 0.0);
    }
}
