//! `hwirl transfer`: does the learned reward transfer when the traffic changes?
//!
//! Every chosen style is learned in the training traffic A (the configuration's
//! `traffic`), exactly as `hwirl reproduce` learns it ([`run_styles`], the same seeds),
//! and then evaluated in each target traffic B ([`Target`]) against the style's own rule,
//! whose visit weights and evaluation drive are now those of B:
//!
//! * (i) `table`: the policy learned in A, unchanged;
//! * (ii) the reward learned in A, planned again in B: `replan_f64`, with the host's f64
//!   value iteration ([`best_response`], the learner's own planning step), and
//!   `replan_fixed`, with the core's fixed-point planner on the reward as an image holds
//!   it ([`RewardImage`], [`plan_fixed`]);
//! * (iii) `bc`: behaviour cloning ([`crate::learn::BehaviourCloning`]) of the
//!   demonstration in A, used in B (it reads no features: the same policy in both
//!   variants);
//! * (iv) `learned_in_target`: the whole experiment run in B (demonstrations, PCA and
//!   IRL in B), the reference.
//!
//! Each is scored as Table 2 scores ([`score`]: similarity over all states and weighted by
//! the rule's visits in B) and by collisions per 1,000 steps of its evaluation drive in B
//! ([`evaluate`]), for both variants (original and modified, the importance rating) and
//! every seed `seed..seed + seeds` (as `reproduce --seeds`).
//!
//! ```no_run
//! use hwirl::experiment::transfer::{Target, TransferConfig, transfer};
//!
//! let config = TransferConfig::new(hwirl::ExperimentConfig::default(), vec![Target::Dense]);
//! let report = transfer(&config, &|| {})?;
//! for row in &report.summary {
//!     println!("{} {} {}: {:.1}%", row.target, row.variant, row.method,
//!         100.0 * row.similarity_all.mean);
//! }
//! # Ok::<(), hwirl::experiment::transfer::TransferError>(())
//! ```

mod target;

pub use target::{Target, UnknownTarget};

use hwirl_core::planner::PlanBuffers;
use hwirl_core::style::Style;
use rayon::prelude::*;
use serde::Serialize;

use super::{ExperimentConfig, ExperimentError, LearnedStyle, evaluation_drive, learn_style};
use super::{SeedReport, run_styles};
use crate::eval::score::{Similarity, evaluate, score, visit_weights};
use crate::eval::stats::Stat;
use crate::image::{ReplanError, RewardImage, plan_fixed};
use crate::learn::{IrlConfig, LearnError, best_response};
use crate::names::StyleSet;
use crate::policy::TabularPolicy;
use crate::solve::SolveError;

/// What `hwirl transfer` runs with.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct TransferConfig {
    /// The experiment in A: its `traffic`, seeds, learner and every other setting.
    pub experiment: ExperimentConfig,
    /// The target traffics B.
    pub targets: Vec<Target>,
    /// The styles learned and evaluated (default all 19).
    pub styles: StyleSet,
}

impl TransferConfig {
    /// All 19 styles of `experiment`, evaluated in `targets`.
    pub fn new(experiment: ExperimentConfig, targets: Vec<Target>) -> TransferConfig {
        TransferConfig {
            experiment,
            targets,
            styles: StyleSet::all(),
        }
    }

    /// How often [`transfer`] calls its `progress`: per seed and style, two policies
    /// learned in A, one cloned, and per target two learned in B and two re-planned.
    pub fn jobs(&self) -> u64 {
        let per_style = 3 + 4 * self.targets.len() as u64;
        self.experiment.seeds as u64 * self.styles.len() as u64 * per_style
    }
}

/// Why `hwirl transfer` failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TransferError {
    /// No seeds, styles or targets.
    #[error("nothing to run: give at least one seed, one style and one target")]
    Empty,
    /// The experiment in A or in a target failed.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// The learner learns no reward: nothing to plan again.
    #[error("learner {0} learns no reward: there is nothing to plan again in the target traffic")]
    NoReward(&'static str),
    /// Behaviour cloning failed.
    #[error("behaviour cloning of {style}: {error}")]
    Clone {
        /// The style.
        style: Style,
        /// The error.
        error: LearnError,
    },
    /// Planning a learned reward in a target failed.
    #[error("{style} ({variant}) in {target}: {error}")]
    Plan {
        /// The style.
        style: Style,
        /// "original" or "modified".
        variant: &'static str,
        /// The target's name.
        target: &'static str,
        /// What failed.
        error: PlanFailure,
    },
}

/// What failed when a reward was planned again.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanFailure {
    /// The host's value iteration.
    #[error("f64 value iteration: {0}")]
    Solve(#[from] SolveError),
    /// The f64 plan is not one action per highway state.
    #[error("the f64 plan is not a highway policy")]
    NotHighway,
    /// The image or the fixed-point planner.
    #[error(transparent)]
    Fixed(#[from] ReplanError),
}

/// How one policy does in B.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measure {
    /// Its similarities to the style's rule (visit weights of the rule in B).
    #[serde(flatten)]
    pub similarity: Similarity,
    /// Collisions per 1,000 steps of its evaluation drive in B.
    pub collisions_per_1000: f64,
}

/// The methods (i)-(iv), in the order reports list them, with their labels.
pub const METHODS: [(&str, &str); 5] = [
    ("table", "(i) table learned in A"),
    ("replan_f64", "(ii) reward re-planned, f64"),
    ("replan_fixed", "(ii) reward re-planned, fixed point"),
    ("bc", "(iii) behaviour cloning in A"),
    ("learned_in_target", "(iv) learned in B"),
];

/// One style, variant, seed and target.
#[derive(Debug, Clone, Serialize)]
pub struct TransferRow {
    /// The seed.
    pub seed: u64,
    /// The target.
    pub target: Target,
    /// The style.
    pub style: Style,
    /// "original" or "modified".
    pub variant: &'static str,
    /// (i), (ii) f64, (ii) fixed point, (iii), (iv), as [`METHODS`] lists them.
    pub measures: [Measure; 5],
    /// The share of states where the fixed-point and the f64 re-plans agree.
    pub fixed_agrees_f64: f64,
    /// Sweeps of the fixed-point plan.
    pub fixed_sweeps: u32,
    /// Collisions per 1,000 steps of the style's own rule on the same drive in B.
    pub rule_collisions_per_1000: f64,
    /// The policies of [`TransferRow::measures`] (not in `report.json`).
    #[serde(skip)]
    pub policies: Vec<TabularPolicy>,
}

/// One target, variant and method over styles and seeds: per seed the mean over the
/// styles, then mean ± sd over seeds (as Table 2's means).
#[derive(Debug, Clone, Serialize)]
pub struct SummaryRow {
    /// The target's name.
    pub target: &'static str,
    /// "original" or "modified".
    pub variant: &'static str,
    /// The method's key in [`METHODS`].
    pub method: &'static str,
    /// Similarity over all states.
    pub similarity_all: Stat,
    /// Visit-weighted similarity.
    pub similarity_visited: Stat,
    /// Collisions per 1,000 steps.
    pub collisions_per_1000: Stat,
}

/// A target as run: its name and parameters.
#[derive(Debug, Clone, Serialize)]
pub struct TargetTraffic {
    /// The target.
    pub name: &'static str,
    /// Arrival probability per road lane.
    pub p: [f64; 3],
    /// Closing probability per road lane.
    pub v: [f64; 3],
}

/// Everything `report.json` of `hwirl transfer` holds.
#[derive(Debug, Clone, Serialize)]
pub struct TransferReport {
    /// The experiment in A.
    pub config: ExperimentConfig,
    /// The targets.
    pub targets: Vec<TargetTraffic>,
    /// The styles.
    pub styles: Vec<Style>,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// Means over styles and seeds.
    pub summary: Vec<SummaryRow>,
    /// Every (seed, target, style, variant).
    pub rows: Vec<TransferRow>,
}

const VARIANTS: [&str; 2] = ["original", "modified"];

fn variant(s: &super::StyleReport, v: usize) -> &LearnedStyle {
    if v == 0 { &s.original } else { &s.modified }
}

/// Run the transfer experiment; `progress` is called [`TransferConfig::jobs`] times.
///
/// # Errors
/// [`TransferError`] when nothing is to run, a learning run fails, the learner learns no
/// reward or a plan fails.
pub fn transfer(
    config: &TransferConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<TransferReport, TransferError> {
    let base = &config.experiment;
    if base.seeds == 0 || config.styles.is_empty() || config.targets.is_empty() {
        return Err(TransferError::Empty);
    }
    if !base.learner.get().learns_reward() {
        return Err(TransferError::NoReward(base.learner.name()));
    }
    let mut seeds = Vec::with_capacity(base.seeds);
    let mut rows = Vec::new();
    for in_a in base.each_seed() {
        seeds.push(in_a.seed);
        let a = run_styles(&in_a, config.styles, progress)?;
        let bc = clone_styles(&in_a, &a, progress)?;
        for &target in &config.targets {
            let in_b = ExperimentConfig {
                traffic: target.traffic(&in_a),
                ..in_a.clone()
            };
            let b = run_styles(&in_b, config.styles, progress)?;
            rows.extend(evaluate_in(&in_b, target, &a, &b, &bc, progress)?);
        }
    }
    Ok(TransferReport {
        config: base.clone(),
        targets: config
            .targets
            .iter()
            .map(|&t| {
                let lanes = t.traffic(base).lanes();
                TargetTraffic {
                    name: t.name(),
                    p: lanes.map(|l| l.arrival),
                    v: lanes.map(|l| l.closing),
                }
            })
            .collect(),
        styles: config.styles.members().collect(),
        summary: summarize(&config.targets, &seeds, &rows),
        seeds,
        rows,
    })
}

/// (iii): every style of `a` cloned from its demonstration in A.
fn clone_styles(
    in_a: &ExperimentConfig,
    a: &SeedReport,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<TabularPolicy>, TransferError> {
    let bc = crate::learn::BehaviourCloning;
    let mdp = in_a.mdp();
    a.styles
        .par_iter()
        .map(|s| {
            let i = style_index(s.style);
            let weights = visit_weights(&mdp, s.style, in_a.gamma);
            let cloned = learn_style(&mdp, &a.features[0], &a.demos[i], i, &weights, in_a, &bc)
                .map_err(|error| TransferError::Clone {
                    style: s.style,
                    error,
                })?;
            progress();
            Ok(cloned.policy)
        })
        .collect()
}

fn style_index(style: Style) -> usize {
    Style::ALL.iter().position(|&s| s == style).unwrap_or(0)
}

/// The rows of one seed and target: `a` learned in A, `b` in B (`in_b`), `bc` cloned in A.
fn evaluate_in(
    in_b: &ExperimentConfig,
    target: Target,
    a: &SeedReport,
    b: &SeedReport,
    bc: &[TabularPolicy],
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<TransferRow>, TransferError> {
    let mdp = in_b.mdp();
    let irl = in_b.learn.get::<IrlConfig>();
    let jobs: Vec<(usize, usize)> = (0..a.styles.len()).flat_map(|j| [(j, 0), (j, 1)]).collect();
    let weights: Vec<Vec<f64>> = a
        .styles
        .par_iter()
        .map(|s| visit_weights(&mdp, s.style, in_b.gamma))
        .collect();
    jobs.par_iter()
        .map(|&(j, v)| {
            let style = a.styles[j].style;
            let i = style_index(style);
            let learned = variant(&a.styles[j], v);
            let fail = |error: PlanFailure| TransferError::Plan {
                style,
                variant: VARIANTS[v],
                target: target.name(),
                error,
            };
            let w = learned
                .learned
                .w
                .as_deref()
                .ok_or(TransferError::NoReward(in_b.learner.name()))?;
            let features = &a.features[v];
            let (f64_plan, ..) = best_response(&mdp, features, w, in_b.gamma, &irl, None)
                .map_err(|e| fail(e.into()))?;
            let f64_plan = TabularPolicy::from_indices(&f64_plan)
                .ok_or_else(|| fail(PlanFailure::NotHighway))?;
            let image = RewardImage::new(&learned.policy, &features.reward(w), style.name())
                .map_err(|e| fail(e.into()))?;
            let fixed = plan_fixed(
                &image.plan_reward().map_err(|e| fail(e.into()))?,
                in_b.gamma as f32,
                &in_b.traffic,
                &mut PlanBuffers::new(),
            )
            .map_err(|e| fail(e.into()))?;
            let policies = vec![
                learned.policy.clone(),
                f64_plan,
                fixed.policy,
                bc[j].clone(),
                variant(&b.styles[j], v).policy.clone(),
            ];
            let drive = evaluation_drive(in_b, i);
            let per_1000 = |d: hwirl_core::simulator::DriveSummary| 1000.0 * d.collision_rate();
            let measures = [0, 1, 2, 3, 4].map(|m| Measure {
                similarity: score(&policies[m], style, &weights[j]),
                collisions_per_1000: per_1000(evaluate(&policies[m], &drive)),
            });
            progress();
            Ok(TransferRow {
                seed: in_b.seed,
                target,
                style,
                variant: VARIANTS[v],
                measures,
                fixed_agrees_f64: policies[2].similarity(&policies[1]),
                fixed_sweeps: fixed.report.sweeps(),
                rule_collisions_per_1000: per_1000(evaluate(&style, &drive)),
                policies,
            })
        })
        .collect()
}

/// Per target, variant and method: the mean over styles per seed, then over seeds.
fn summarize(targets: &[Target], seeds: &[u64], rows: &[TransferRow]) -> Vec<SummaryRow> {
    let mut out = Vec::new();
    for &target in targets {
        for variant in VARIANTS {
            for (m, (method, _)) in METHODS.iter().enumerate() {
                let per_seed = |f: &dyn Fn(&Measure) -> f64| -> Stat {
                    let means: Vec<f64> = seeds
                        .iter()
                        .map(|&seed| {
                            let of: Vec<f64> = rows
                                .iter()
                                .filter(|r| {
                                    (r.seed, r.target, r.variant) == (seed, target, variant)
                                })
                                .map(|r| f(&r.measures[m]))
                                .collect();
                            of.iter().sum::<f64>() / of.len().max(1) as f64
                        })
                        .collect();
                    Stat::of(&means)
                };
                out.push(SummaryRow {
                    target: target.name(),
                    variant,
                    method,
                    similarity_all: per_seed(&|x| x.similarity.similarity_all),
                    similarity_visited: per_seed(&|x| x.similarity.similarity_visited),
                    collisions_per_1000: per_seed(&|x| x.collisions_per_1000),
                });
            }
        }
    }
    out
}
