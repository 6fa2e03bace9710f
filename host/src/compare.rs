//! Baselines on the paper's table: every learner on the same demonstrations, the same
//! basis and the same metrics (`hwirl compare`).
//!
//! For each seed the experiment of [`crate::experiment`] is set up exactly as
//! `hwirl reproduce` does it: the 19 demonstrations of that seed, the PCA basis of the
//! 17 non-test styles (LM3 and RM3 held out), each style's exact visit weights, the IRL
//! seed `derived_seed(seed, 1000 + i)` and the evaluation drive seed
//! `derived_seed(seed, 2000 + i)` of style `i`. Then seven learners learn every style:
//!
//! | learner | what |
//! | --- | --- |
//! | `projection-original` / `-modified` | Abbeel and Ng's projection method without / with the importance rating ([`crate::irl`]) |
//! | `max-margin-original` / `-modified` | their max-margin method, likewise |
//! | `maxent-original` / `-modified` | maximum causal entropy IRL ([`crate::maxent`]) on the same features; its policy is the greedy policy of the final soft Q |
//! | `bc` | behaviour cloning of the demonstration ([`crate::bc`]) |
//!
//! and each learned policy is scored against the style's own rule: similarity over all
//! 5000 states (the paper's measure), similarity weighted by the style's discounted visit
//! frequency, and the collision rate and off-road share of a long drive
//! ([`ExperimentConfig::eval_steps`] steps) of the learned policy; plus the training time
//! (wall time of the learning call alone, measured inside its parallel job).
//! Over seeds every figure is reported as mean and sample standard deviation (`n - 1`).
//! A learning call that fails (the max-margin step's cone solver can stop without a
//! solution) does not stop the comparison: it is listed in the report's `failures` and
//! left out of the statistics, so that style's figures for that learner are over fewer
//! seeds and that seed's mean over styles is over the 18 styles it learned.

use std::io;
use std::path::Path;
use std::time::Instant;

use hwirl_core::highway::Action;
use hwirl_core::style::Style;
use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;

use crate::bc::{CloneError, clone_highway};
use crate::experiment::{
    DriveStats, ExperimentConfig, basis, demonstrations, derived_seed, evaluate, visit_weights,
};
use crate::features::FeatureMap;
use crate::files::write_atomically;
use crate::irl::{Algorithm, IrlConfig, IrlError, irl};
use crate::maxent::{MaxEntConfig, MaxEntError, maxent};
use crate::mdp::HighwayMdp;
use crate::pca::PcaError;
use crate::policy::TabularPolicy;

/// The seven learners, in report order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Learner {
    /// Projection method, no importance rating.
    ProjectionOriginal,
    /// Projection method with importance rating.
    ProjectionModified,
    /// Max-margin method, no importance rating.
    MaxMarginOriginal,
    /// Max-margin method with importance rating.
    MaxMarginModified,
    /// Maximum causal entropy IRL, no importance rating.
    MaxEntOriginal,
    /// Maximum causal entropy IRL with importance rating.
    MaxEntModified,
    /// Behaviour cloning.
    Bc,
}

impl Learner {
    /// Every learner in report order.
    pub const ALL: [Learner; 7] = [
        Learner::ProjectionOriginal,
        Learner::ProjectionModified,
        Learner::MaxMarginOriginal,
        Learner::MaxMarginModified,
        Learner::MaxEntOriginal,
        Learner::MaxEntModified,
        Learner::Bc,
    ];

    /// The name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Learner::ProjectionOriginal => "projection-original",
            Learner::ProjectionModified => "projection-modified",
            Learner::MaxMarginOriginal => "max-margin-original",
            Learner::MaxMarginModified => "max-margin-modified",
            Learner::MaxEntOriginal => "maxent-original",
            Learner::MaxEntModified => "maxent-modified",
            Learner::Bc => "bc",
        }
    }

    /// Whether the learner uses the importance-rated features.
    fn importance(self) -> bool {
        matches!(
            self,
            Learner::ProjectionModified | Learner::MaxMarginModified | Learner::MaxEntModified
        )
    }
}

/// Everything `hwirl compare` runs with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CompareConfig {
    /// The experiment (its `seed` is the first seed; seeds `seed..seed + seeds` run).
    pub experiment: ExperimentConfig,
    /// Number of seeds.
    pub seeds: u64,
    /// Maximum causal entropy settings.
    pub maxent: MaxEntConfig,
}

impl Default for CompareConfig {
    fn default() -> Self {
        CompareConfig {
            experiment: ExperimentConfig::default(),
            seeds: 1,
            maxent: MaxEntConfig::default(),
        }
    }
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
    /// Projection or max-margin failed.
    #[error("seed {seed}, {style}, {learner}: {error}")]
    Irl {
        /// The seed.
        seed: u64,
        /// The style.
        style: Style,
        /// The learner's name.
        learner: &'static str,
        /// The error.
        error: IrlError,
    },
    /// Maximum causal entropy failed.
    #[error("seed {seed}, {style}, {learner}: {error}")]
    MaxEnt {
        /// The seed.
        seed: u64,
        /// The style.
        style: Style,
        /// The learner's name.
        learner: &'static str,
        /// The error.
        error: MaxEntError,
    },
    /// Behaviour cloning failed.
    #[error("seed {seed}, {style}, bc: {error}")]
    Clone {
        /// The seed.
        seed: u64,
        /// The style.
        style: Style,
        /// The error.
        error: CloneError,
    },
    /// The configuration is unusable.
    #[error("invalid setting: {0}")]
    Config(String),
}

impl CompareError {
    /// What went wrong, without the seed, style and learner it happened to.
    fn cause(&self) -> String {
        match self {
            CompareError::Irl { error, .. } => error.to_string(),
            CompareError::MaxEnt { error, .. } => error.to_string(),
            CompareError::Clone { error, .. } => error.to_string(),
            CompareError::Pca { error, .. } => error.to_string(),
            CompareError::Config(e) => e.clone(),
        }
    }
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
    const METRICS: [&'static str; 5] = [
        "similarity_all",
        "similarity_visited",
        "collision_rate",
        "off_road_fraction",
        "train_seconds",
    ];

    fn metrics(&self) -> [f64; 5] {
        [
            self.similarity_all,
            self.similarity_visited,
            self.collision_rate,
            self.off_road_fraction,
            self.train_seconds,
        ]
    }
}

/// One (seed, style, learner) result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Run {
    /// The seed.
    pub seed: u64,
    /// The style.
    pub style: Style,
    /// The learner.
    pub learner: Learner,
    /// Its scores.
    pub score: Score,
}

/// A (seed, style, learner) whose learning call failed (for example the cone solver of a
/// max-margin step stopping without a solution). It is left out of the statistics and
/// listed in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    /// The seed.
    pub seed: u64,
    /// The style.
    pub style: Style,
    /// The learner.
    pub learner: Learner,
    /// What went wrong.
    pub error: String,
}

/// The results of one seed: 19 styles x 7 learners, style-major in Table 1 order, plus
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
    pub own_drives: Vec<DriveStats>,
}

/// Train one learner on one style and return its policy.
fn train(learner: Learner, ctx: &SeedContext<'_>, i: usize) -> Result<Vec<Action>, CompareError> {
    let style = Style::ALL[i];
    let seed = ctx.config.experiment.seed;
    let to_actions = |p: &[u8]| -> Vec<Action> {
        p.iter()
            .map(|&a| Action::from_index(a).expect("highway actions are below 5"))
            .collect()
    };
    if learner == Learner::Bc {
        let cloned = clone_highway(&ctx.demos[i].trajectory)
            .map_err(|error| CompareError::Clone { seed, style, error })?;
        return Ok(cloned.policy().actions().to_vec());
    }
    let features = &ctx.maps[usize::from(learner.importance())];
    let mu_e = features.expectation(&ctx.demos[i].zeta);
    match learner {
        Learner::MaxEntOriginal | Learner::MaxEntModified => {
            let config = MaxEntConfig {
                gamma: ctx.config.experiment.irl.gamma,
                ..ctx.config.maxent
            };
            let out = maxent(ctx.mdp, features, &mu_e, &config).map_err(|error| {
                CompareError::MaxEnt {
                    seed,
                    style,
                    learner: learner.name(),
                    error,
                }
            })?;
            Ok(to_actions(&out.policy))
        }
        _ => {
            let algorithm = match learner {
                Learner::ProjectionOriginal | Learner::ProjectionModified => Algorithm::Projection,
                _ => Algorithm::MaxMargin,
            };
            let config = IrlConfig {
                algorithm,
                seed: derived_seed(seed, 1000 + i as u64),
                ..ctx.config.experiment.irl
            };
            let out =
                irl(ctx.mdp, features, &mu_e, &config).map_err(|error| CompareError::Irl {
                    seed,
                    style,
                    learner: learner.name(),
                    error,
                })?;
            Ok(to_actions(out.policy()))
        }
    }
}

/// What every job of one seed shares.
struct SeedContext<'a> {
    config: &'a CompareConfig,
    mdp: &'a HighwayMdp,
    demos: &'a [crate::experiment::Demonstration],
    maps: &'a [FeatureMap; 2],
}

/// Run every learner on every style for the seed `config.experiment.seed`; `progress` is
/// called once per finished (style, learner).
pub fn compare_seed(
    config: &CompareConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<SeedComparison, CompareError> {
    let experiment = &config.experiment;
    let seed = experiment.seed;
    let mdp = HighwayMdp::new(experiment.traffic);
    let demos = demonstrations(experiment);
    let pca = basis(&demos, &experiment.pca).map_err(|error| CompareError::Pca { seed, error })?;
    let maps = [
        FeatureMap::from_pca(&pca, false),
        FeatureMap::from_pca(&pca, true),
    ];
    let weights: Vec<Vec<f64>> = Style::ALL
        .par_iter()
        .map(|&s| visit_weights(&mdp, s, experiment.irl.gamma))
        .collect();
    let ctx = SeedContext {
        config,
        mdp: &mdp,
        demos: &demos,
        maps: &maps,
    };
    let jobs: Vec<(usize, Learner)> = (0..Style::ALL.len())
        .flat_map(|i| Learner::ALL.map(|l| (i, l)))
        .collect();
    let results: Vec<Result<Run, Failure>> = jobs
        .par_iter()
        .map(|&(i, learner)| {
            let style = Style::ALL[i];
            let started = Instant::now();
            let actions = train(learner, &ctx, i).map_err(|e| {
                progress();
                Failure {
                    seed,
                    style,
                    learner,
                    error: e.cause(),
                }
            })?;
            let train_seconds = started.elapsed().as_secs_f64();
            let policy = TabularPolicy::from_actions(actions).expect("one action per state");
            let truth = TabularPolicy::from_policy(&style);
            let drive = evaluate(&policy, experiment, derived_seed(seed, 2000 + i as u64));
            progress();
            Ok(Run {
                seed,
                style,
                learner,
                score: Score {
                    similarity_all: policy.similarity(&truth),
                    similarity_visited: policy.weighted_similarity(&truth, &weights[i]),
                    collision_rate: drive.collision_rate,
                    off_road_fraction: drive.off_road_fraction,
                    train_seconds,
                },
            })
        })
        .collect();
    let own_drives = Style::ALL
        .par_iter()
        .enumerate()
        .map(|(i, s)| evaluate(s, experiment, derived_seed(seed, 2000 + i as u64)))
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

/// Mean and sample standard deviation (`None` for fewer than two values; the mean is NaN,
/// `null` in JSON, for none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Number of values.
    pub n: usize,
    /// The mean.
    pub mean: f64,
    /// The sample standard deviation (`n - 1`), if `n >= 2`.
    pub sd: Option<f64>,
}

impl Stat {
    /// The statistics of `values` (at least one).
    pub fn of(values: &[f64]) -> Stat {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let sd = (values.len() >= 2)
            .then(|| (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
        Stat {
            n: values.len(),
            mean,
            sd,
        }
    }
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
    fn of(scores: &[Score]) -> ScoreStats {
        let col = |k: usize| Stat::of(&scores.iter().map(|s| s.metrics()[k]).collect::<Vec<_>>());
        ScoreStats {
            similarity_all: col(0),
            similarity_visited: col(1),
            collision_rate: col(2),
            off_road_fraction: col(3),
            train_seconds: col(4),
        }
    }

    fn stats(&self) -> [Stat; 5] {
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
    /// The learner.
    pub learner: Learner,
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
    /// The configuration.
    pub config: CompareConfig,
    /// The seeds run.
    pub seeds: Vec<u64>,
    /// Number of abstract features per seed.
    pub d: Vec<usize>,
    /// The learners in report order.
    pub learners: Vec<&'static str>,
    /// Per style, in Table 1 order.
    pub styles: Vec<StyleStats>,
    /// Per learner: the mean over the 19 styles of each seed, then mean and sd over seeds.
    pub mean: Vec<LearnerStats>,
    /// Every single successful run, so every figure can be recomputed.
    pub runs: Vec<Run>,
    /// Every failed run (left out of the statistics).
    pub failures: Vec<Failure>,
}

/// Summarize seeds into the report.
pub fn summarize(config: &CompareConfig, seeds: &[SeedComparison]) -> CompareReport {
    let all: Vec<Run> = seeds.iter().flat_map(|s| s.runs.iter().copied()).collect();
    let styles = Style::ALL
        .iter()
        .enumerate()
        .map(|(i, &style)| StyleStats {
            style,
            test_style: style.is_test_style(),
            own_collision_rate: Stat::of(
                &seeds
                    .iter()
                    .filter_map(|s| s.own_drives.get(i).map(|d| d.collision_rate))
                    .collect::<Vec<_>>(),
            ),
            own_off_road_fraction: Stat::of(
                &seeds
                    .iter()
                    .filter_map(|s| s.own_drives.get(i).map(|d| d.off_road_fraction))
                    .collect::<Vec<_>>(),
            ),
            learners: Learner::ALL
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
    let mean = Learner::ALL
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
    CompareReport {
        config: *config,
        seeds: seeds.iter().map(|s| s.seed).collect(),
        d: seeds.iter().map(|s| s.d).collect(),
        learners: Learner::ALL.iter().map(|l| l.name()).collect(),
        styles,
        mean,
        runs: all,
        failures: seeds
            .iter()
            .flat_map(|s| s.failures.iter().cloned())
            .collect(),
    }
}

/// Run the whole comparison: `config.seeds` seeds from `config.experiment.seed`;
/// `progress` is called once per finished (seed, style, learner).
pub fn compare(
    config: &CompareConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<CompareReport, CompareError> {
    if config.seeds == 0 {
        return Err(CompareError::Config("at least one seed".into()));
    }
    let first = config.experiment.seed;
    let mut seeds = Vec::new();
    for k in 0..config.seeds {
        let mut c = *config;
        c.experiment.seed = first.wrapping_add(k);
        seeds.push(compare_seed(&c, progress)?);
    }
    Ok(summarize(config, &seeds))
}

/// Number of progress ticks of [`compare`].
pub fn progress_total(config: &CompareConfig) -> u64 {
    config.seeds * (Style::ALL.len() * Learner::ALL.len()) as u64
}

fn fmt_stat(s: Stat, percent: bool) -> String {
    if s.n == 0 {
        return "failed".to_owned();
    }
    let k = if percent { 100.0 } else { 1.0 };
    match s.sd {
        Some(sd) if percent => format!("{:.2} ± {:.2}", k * s.mean, k * sd),
        Some(sd) => format!("{:.3} ± {:.3}", s.mean, sd),
        None if percent => format!("{:.2}", k * s.mean),
        None => format!("{:.3}", s.mean),
    }
}

impl CompareReport {
    /// The text report: similarity over all states per style and learner (percent), then
    /// every metric's mean over styles per learner.
    pub fn text(&self) -> String {
        let mut out = String::new();
        let seeds = self.seeds.len();
        out.push_str(&format!(
            "hwirl compare: {seeds} seed(s) from {}, d = {:?} abstract features; values are \
             mean{} over seeds\n\n",
            self.seeds.first().copied().unwrap_or(0),
            self.d,
            if seeds >= 2 { " ± sd" } else { "" }
        ));
        out.push_str("Similarity over all 5000 states (%), per style:\n");
        out.push_str(&format!("{:<5}", "style"));
        for l in &self.learners {
            out.push_str(&format!(" {l:>20}"));
        }
        out.push('\n');
        for s in &self.styles {
            out.push_str(&format!("{:<5}", s.style.name()));
            for l in &s.learners {
                out.push_str(&format!(" {:>20}", fmt_stat(l.stats.similarity_all, true)));
            }
            out.push('\n');
        }
        if !self.failures.is_empty() {
            out.push_str(&format!(
                "\n{} run(s) failed and are left out of the statistics:\n",
                self.failures.len()
            ));
            for f in &self.failures {
                out.push_str(&format!(
                    "  seed {}, {}, {}: {}\n",
                    f.seed,
                    f.style,
                    f.learner.name(),
                    f.error
                ));
            }
        }
        out.push_str("\nMeans over the 19 styles:\n");
        out.push_str(&format!(
            "{:<20} {:>16} {:>16} {:>16} {:>16} {:>16}\n",
            "learner",
            "sim. all (%)",
            "sim. visited (%)",
            "collisions (%)",
            "off-road (%)",
            "train (s)"
        ));
        for m in &self.mean {
            let [a, v, c, o, t] = m.stats.stats();
            out.push_str(&format!(
                "{:<20} {:>16} {:>16} {:>16} {:>16} {:>16}\n",
                m.learner.name(),
                fmt_stat(a, true),
                fmt_stat(v, true),
                fmt_stat(c, true),
                fmt_stat(o, true),
                fmt_stat(t, false)
            ));
        }
        let n = self.styles.len().max(1) as f64;
        let own = |f: fn(&StyleStats) -> f64| self.styles.iter().map(f).sum::<f64>() / n;
        out.push_str(&format!(
            "{:<20} {:>16} {:>16} {:>16.2} {:>16.2} {:>16}\n",
            "(the styles' rules)",
            "100",
            "100",
            100.0 * own(|s| s.own_collision_rate.mean),
            100.0 * own(|s| s.own_off_road_fraction.mean),
            "-"
        ));
        out
    }

    /// Write `compare.json`, `compare.csv` and `compare.svg` into `dir`, each atomically.
    pub fn write(&self, dir: &Path) -> io::Result<()> {
        let json = serde_json::to_string_pretty(self).map_err(io::Error::other)?;
        write_atomically(&dir.join("compare.json"), |w| w.write_all(json.as_bytes()))?;
        write_atomically(&dir.join("compare.csv"), |w| {
            write!(w, "learner,style")?;
            for m in Score::METRICS {
                write!(w, ",{m}_mean,{m}_sd")?;
            }
            writeln!(w)?;
            let row = |w: &mut dyn io::Write, learner: &str, style: &str, s: &ScoreStats| {
                write!(w, "{learner},{style}")?;
                for st in s.stats() {
                    write!(w, ",{},", st.mean)?;
                    if let Some(sd) = st.sd {
                        write!(w, "{sd}")?;
                    }
                }
                writeln!(w)
            };
            for s in &self.styles {
                for l in &s.learners {
                    row(w, l.learner.name(), s.style.name(), &l.stats)?;
                }
            }
            for m in &self.mean {
                row(w, m.learner.name(), "mean", &m.stats)?;
            }
            Ok(())
        })?;
        let svg = self.svg().map_err(io::Error::other)?;
        write_atomically(&dir.join("compare.svg"), |w| w.write_all(svg.as_bytes()))
    }

    /// The grouped bar chart: for each style and the mean, one bar per learner; top panel
    /// similarity over all states, bottom panel visit-weighted similarity.
    pub fn svg(&self) -> Result<String, String> {
        let groups: Vec<(&str, Vec<(Stat, Stat)>)> = self
            .styles
            .iter()
            .map(|s| {
                (
                    s.style.name(),
                    s.learners
                        .iter()
                        .map(|l| (l.stats.similarity_all, l.stats.similarity_visited))
                        .collect(),
                )
            })
            .chain(std::iter::once((
                "mean",
                self.mean
                    .iter()
                    .map(|l| (l.stats.similarity_all, l.stats.similarity_visited))
                    .collect(),
            )))
            .collect();
        let mut svg = String::new();
        {
            let bar = 5i32;
            let group_w = bar * Learner::ALL.len() as i32 + 8;
            let (left, top, panel_h, gap) = (48i32, 60i32, 200i32, 50i32);
            let width = left + group_w * groups.len() as i32 + 16;
            let height = top + 2 * panel_h + gap + 40;
            let root = SVGBackend::with_string(&mut svg, (width as u32, height as u32))
                .into_drawing_area();
            let err = |e: DrawingAreaErrorKind<_>| e.to_string();
            root.fill(&WHITE).map_err(err)?;
            let font = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
            let seeds = self.seeds.len();
            let title = format!(
                "hwirl compare: policy similarity to each style, mean over {seeds} seed(s){}",
                if seeds >= 2 { " (whiskers: ± sd)" } else { "" }
            );
            root.draw(&Text::new(title, (8, 16), font(14.0)))
                .map_err(err)?;
            let colours = [
                RGBColor(0x1f, 0x77, 0xb4),
                RGBColor(0xae, 0xc7, 0xe8),
                RGBColor(0xff, 0x7f, 0x0e),
                RGBColor(0xff, 0xbb, 0x78),
                RGBColor(0x2c, 0xa0, 0x2c),
                RGBColor(0x98, 0xdf, 0x8a),
                RGBColor(0x7f, 0x7f, 0x7f),
            ];
            let mut x = 8;
            for (name, c) in Learner::ALL.iter().map(|l| l.name()).zip(colours) {
                root.draw(&Rectangle::new([(x, 28), (x + 10, 38)], c.filled()))
                    .map_err(err)?;
                root.draw(&Text::new(name, (x + 14, 28), font(11.0)))
                    .map_err(err)?;
                x += 14 + 6 * name.len() as i32 + 12;
            }
            for panel in 0..2 {
                let y0 = top + panel * (panel_h + gap);
                let label = if panel == 0 {
                    "over all 5000 states"
                } else {
                    "weighted by the style's visits"
                };
                root.draw(&Text::new(label, (left, y0 - 14), font(12.0)))
                    .map_err(err)?;
                let y_of = |v: f64| y0 + panel_h - (v.clamp(0.0, 1.0) * f64::from(panel_h)) as i32;
                for tick in [0.0, 0.25, 0.5, 0.75, 1.0] {
                    let y = y_of(tick);
                    root.draw(&PathElement::new(
                        vec![(left - 4, y), (width - 16, y)],
                        RGBColor(0xdd, 0xdd, 0xdd),
                    ))
                    .map_err(err)?;
                    root.draw(&Text::new(
                        format!("{:.0}%", 100.0 * tick),
                        (8, y - 6),
                        font(10.0),
                    ))
                    .map_err(err)?;
                }
                for (g, (name, stats)) in groups.iter().enumerate() {
                    let gx = left + g as i32 * group_w + 4;
                    for (j, ((all, visited), c)) in stats.iter().zip(colours).enumerate() {
                        let s = if panel == 0 { all } else { visited };
                        if s.n == 0 {
                            continue; // every seed failed: no bar
                        }
                        let bx = gx + j as i32 * bar;
                        root.draw(&Rectangle::new(
                            [(bx, y_of(s.mean)), (bx + bar - 1, y0 + panel_h)],
                            c.filled(),
                        ))
                        .map_err(err)?;
                        if let Some(sd) = s.sd {
                            let mid = bx + bar / 2;
                            root.draw(&PathElement::new(
                                vec![(mid, y_of(s.mean - sd)), (mid, y_of(s.mean + sd))],
                                BLACK,
                            ))
                            .map_err(err)?;
                        }
                    }
                    root.draw(&Text::new(*name, (gx, y0 + panel_h + 4), font(10.0)))
                        .map_err(err)?;
                }
            }
            root.present().map_err(err)?;
        }
        Ok(svg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seed_of(seed: u64, offset: f64) -> SeedComparison {
        let runs = Style::ALL
            .iter()
            .enumerate()
            .flat_map(|(i, &style)| {
                Learner::ALL
                    .iter()
                    .enumerate()
                    .map(move |(j, &learner)| Run {
                        seed,
                        style,
                        learner,
                        score: Score {
                            similarity_all: 0.5 + 0.01 * j as f64 + offset,
                            similarity_visited: 0.6,
                            collision_rate: 0.001 * i as f64,
                            off_road_fraction: 0.25,
                            train_seconds: 1.0 + offset,
                        },
                    })
            })
            .collect();
        SeedComparison {
            seed,
            d: 16,
            runs,
            failures: Vec::new(),
            own_drives: Vec::new(),
        }
    }

    #[test]
    fn summaries_are_means_and_sample_sds_over_seeds() {
        let config = CompareConfig {
            seeds: 2,
            ..CompareConfig::default()
        };
        let report = summarize(&config, &[seed_of(1, 0.0), seed_of(2, 0.1)]);
        assert_eq!(report.seeds, vec![1, 2]);
        let lm3 = &report.styles[10];
        assert_eq!(lm3.style, Style::LM3);
        assert!(lm3.test_style);
        let bc = lm3.learners[6];
        assert_eq!(bc.learner, Learner::Bc);
        assert!((bc.stats.similarity_all.mean - 0.61).abs() < 1e-12);
        // Two values 0.1 apart: sample sd 0.1 / sqrt(2).
        let sd = bc.stats.similarity_all.sd.unwrap();
        assert!((sd - 0.1 / 2f64.sqrt()).abs() < 1e-12, "{sd}");
        // The mean over styles of collision_rate 0.001 * i, i = 0..19, is 0.009.
        assert!((report.mean[0].stats.collision_rate.mean - 0.009).abs() < 1e-12);
        assert_eq!(report.mean[0].stats.collision_rate.sd, Some(0.0));
        assert_eq!(Stat::of(&[3.0]).sd, None);
        assert_eq!(report.runs.len(), 2 * 19 * 7);
    }

    #[test]
    fn failed_runs_are_listed_and_left_out() {
        let mut one = seed_of(1, 0.0);
        let lost = one
            .runs
            .iter()
            .position(|r| r.style == Style::MM2 && r.learner == Learner::MaxMarginOriginal)
            .unwrap();
        let run = one.runs.remove(lost);
        one.failures.push(Failure {
            seed: 1,
            style: run.style,
            learner: run.learner,
            error: "max-margin step 16: the cone solver stopped".into(),
        });
        let report = summarize(&CompareConfig::default(), &[one, seed_of(2, 0.1)]);
        let mm2 = &report.styles[12];
        assert_eq!(mm2.style, Style::MM2);
        assert_eq!(mm2.learners[2].stats.similarity_all.n, 1);
        assert!((mm2.learners[2].stats.similarity_all.mean - 0.62).abs() < 1e-12);
        assert_eq!(report.mean[2].stats.similarity_all.n, 2);
        assert_eq!(report.failures.len(), 1);
        assert!(report.text().contains("1 run(s) failed"));
        assert!(report.svg().is_ok());
    }

    #[test]
    fn report_files_hold_every_style_and_learner() {
        let config = CompareConfig::default();
        let report = summarize(&config, &[seed_of(1, 0.0)]);
        let dir = tempfile::tempdir().unwrap();
        report.write(dir.path()).unwrap();
        let csv = std::fs::read_to_string(dir.path().join("compare.csv")).unwrap();
        let mut lines = csv.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("learner,style,similarity_all_mean,similarity_all_sd,"));
        assert_eq!(header.split(',').count(), 2 + 2 * 5);
        assert_eq!(lines.clone().count(), 7 * 20);
        assert!(lines.any(|l| l.starts_with("maxent-modified,mean,0.55,,")));
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("compare.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(json["styles"].as_array().unwrap().len(), 19);
        assert_eq!(json["mean"][6]["learner"], "bc");
        assert!(json["mean"][6]["similarity_all"]["sd"].is_null());
        let svg = std::fs::read_to_string(dir.path().join("compare.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("maxent-original") && svg.contains("LM3"));
        assert!(report.text().contains("maxent-modified"));
    }
}
