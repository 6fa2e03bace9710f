//! The paper's experiment (Chen et al., 2010, Sec. 4): 19 demonstrated styles, a PCA
//! basis from the 17 non-test styles, IRL for every style with and without the importance
//! rating, and policy similarity against each style's own rule.
//!
//! For a seed `s`, style `i` (in Table 1 order) is demonstrated by one 1200-step drive of
//! its rule policy with traffic seed `fork(s, i)`; its zeta is the discounted, normalized
//! visit frequency of that drive ([`crate::solve::empirical_zeta`]). LM3 and RM3 are held
//! out of the PCA, as in the paper, but are learned and scored like the others, with
//! their `mu_E` projected onto the 17-style basis.

use hwirl_core::highway::{ACTIONS, PAIRS, State, TrafficModel};
use hwirl_core::simulator::Rng;
use hwirl_core::style::{Policy, Style};
use rayon::prelude::*;
use serde::Serialize;

use crate::drive::{DriveConfig, Step, drive};
use crate::features::FeatureMap;
use crate::irl::{IrlConfig, IrlError, IrlResult, irl};
use crate::mdp::HighwayMdp;
use crate::pca::{Pca, PcaError, PcaParams};
use crate::policy::TabularPolicy;
use crate::solve::{OccupancyConfig, PolicyRef, empirical_zeta, occupancy};

/// Everything the experiment runs with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExperimentConfig {
    /// Master seed: demonstrations, initial policies and evaluation drives derive from it.
    pub seed: u64,
    /// Length of each demonstration (the paper: 1200 steps, 2 minutes at 10 Hz).
    pub demo_steps: u32,
    /// Length of the evaluation drive of every learned policy and style.
    pub eval_steps: u32,
    /// Probability of a random action in the demonstrations (0: the rules exactly).
    pub demo_noise: f64,
    /// PCA parameters.
    pub pca: PcaParams,
    /// IRL parameters (the seed field is replaced per style).
    pub irl: IrlConfig,
    /// The traffic model.
    pub traffic: TrafficModel,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            seed: 1,
            demo_steps: 1200,
            eval_steps: 12_000,
            demo_noise: 0.0,
            pca: PcaParams::default(),
            irl: IrlConfig::default(),
            traffic: TrafficModel::DEFAULT,
        }
    }
}

/// Why the experiment failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExperimentError {
    /// The PCA failed.
    #[error("PCA: {0}")]
    Pca(#[from] PcaError),
    /// An IRL run failed.
    #[error("IRL for {style} ({variant}): {error}")]
    Irl {
        /// The style.
        style: Style,
        /// "original" or "modified".
        variant: &'static str,
        /// The error.
        error: IrlError,
    },
}

/// One demonstration: a style's drive and its zeta.
#[derive(Debug, Clone)]
pub struct Demonstration {
    /// The style.
    pub style: Style,
    /// The drive.
    pub trajectory: Vec<Step>,
    /// Its discounted, normalized state-action visit frequency.
    pub zeta: Vec<f64>,
}

/// The derived seed of stream `i` of master seed `seed`.
pub fn derived_seed(seed: u64, stream: u64) -> u64 {
    Rng::fork(seed, stream).next_u64()
}

/// Record one demonstration of `style` and its zeta.
pub fn demonstrate(style: Style, config: &ExperimentConfig, traffic_seed: u64) -> Demonstration {
    let run = drive(
        &style,
        &DriveConfig {
            steps: config.demo_steps,
            seed: traffic_seed,
            noise: config.demo_noise,
            traffic: config.traffic,
        },
    );
    let zeta = zeta_of(&run.trajectory, config.irl.gamma);
    Demonstration {
        style,
        trajectory: run.trajectory,
        zeta,
    }
}

/// The expert zeta of a highway trajectory.
pub fn zeta_of(trajectory: &[Step], gamma: f64) -> Vec<f64> {
    empirical_zeta(
        [trajectory
            .iter()
            .map(|s| (usize::from(s.state.index()), usize::from(s.action.index())))],
        ACTIONS,
        PAIRS,
        gamma,
    )
}

/// The 19 demonstrations of seed `config.seed`, in Table 1 order.
pub fn demonstrations(config: &ExperimentConfig) -> Vec<Demonstration> {
    Style::ALL
        .par_iter()
        .enumerate()
        .map(|(i, &style)| demonstrate(style, config, derived_seed(config.seed, i as u64)))
        .collect()
}

/// The PCA basis from the demonstrations of the non-test styles.
pub fn basis(demos: &[Demonstration], params: &PcaParams) -> Result<Pca, PcaError> {
    let samples: Vec<Vec<f64>> = demos
        .iter()
        .filter(|d| !d.style.is_test_style())
        .map(|d| d.zeta.clone())
        .collect();
    params.fit(&samples)
}

/// The result of learning one style with one variant.
#[derive(Debug, Clone, Serialize)]
pub struct Learned {
    /// Similarity over all 5000 states (the paper's measure).
    pub similarity_all: f64,
    /// Similarity weighted by the style's own discounted state-visit frequency.
    pub similarity_visited: f64,
    /// IRL iterations run (policies after the initial one).
    pub iterations: usize,
    /// The iteration whose policy was output.
    pub best_iteration: usize,
    /// `|mu_E - mu|` of the output policy.
    pub distance: f64,
    /// The final `t`.
    pub final_t: f64,
    /// Whether IRL reached its tolerance.
    pub converged: bool,
    /// Evaluation drive of the learned policy.
    pub drive: DriveStats,
    /// The learned policy.
    #[serde(skip)]
    pub policy: TabularPolicy,
    /// The learned reward weights of the output policy (in the variant's feature scale).
    pub w: Vec<f64>,
    /// The expert's feature expectation (in the variant's feature scale).
    #[serde(skip)]
    pub mu_e: Vec<f64>,
    /// The IRL run.
    #[serde(skip)]
    pub run: IrlResult,
}

/// Collision rate and time per lane over an evaluation drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DriveStats {
    /// Collisions per step.
    pub collision_rate: f64,
    /// Fraction of steps in each lane 0..=4.
    pub lane_fraction: [f64; 5],
    /// Fraction of steps off-road.
    pub off_road_fraction: f64,
}

/// Drive `policy` for the evaluation length on the evaluation seed of the style.
pub fn evaluate<P: Policy + ?Sized>(
    policy: &P,
    config: &ExperimentConfig,
    seed: u64,
) -> DriveStats {
    let run = drive(
        policy,
        &DriveConfig {
            steps: config.eval_steps,
            seed,
            noise: 0.0,
            traffic: config.traffic,
        },
    );
    DriveStats {
        collision_rate: run.summary.collision_rate(),
        lane_fraction: run.summary.lane_fraction(),
        off_road_fraction: run.summary.off_road_fraction(),
    }
}

/// The discounted state-visit frequency of a style's rule policy (exact).
pub fn visit_weights(mdp: &HighwayMdp, style: Style, gamma: f64) -> Vec<f64> {
    let policy: Vec<u8> = State::all().map(|s| style.action(s).index()).collect();
    let occ = occupancy(
        mdp,
        PolicyRef::Deterministic(&policy),
        &OccupancyConfig {
            gamma,
            tolerance: 1e-12,
            max_steps: 1_000_000,
        },
    );
    occ.zeta
        .chunks_exact(ACTIONS)
        .map(|row| row.iter().sum())
        .collect()
}

/// Learn one style with one feature map and score it against the style's rule.
#[allow(clippy::too_many_arguments)]
pub fn learn(
    mdp: &HighwayMdp,
    features: &FeatureMap,
    mu_e: &[f64],
    style: Style,
    irl_config: &IrlConfig,
    weights: &[f64],
    config: &ExperimentConfig,
    eval_seed: u64,
) -> Result<Learned, IrlError> {
    let run = irl(mdp, features, mu_e, irl_config)?;
    let actions = run
        .policy()
        .iter()
        .filter_map(|&a| hwirl_core::highway::Action::from_index(a))
        .collect();
    let policy = TabularPolicy::from_actions(actions).expect("one action per state");
    let truth = TabularPolicy::from_policy(&style);
    let best = run.best_iteration();
    Ok(Learned {
        similarity_all: policy.similarity(&truth),
        similarity_visited: policy.weighted_similarity(&truth, weights),
        iterations: run.iterations.len() - 1,
        best_iteration: run.best,
        distance: best.distance,
        final_t: run.final_t(),
        converged: run.converged,
        drive: evaluate(&policy, config, eval_seed),
        w: best.w.clone(),
        mu_e: mu_e.to_vec(),
        policy,
        run,
    })
}

/// Both variants of one style.
#[derive(Debug, Clone, Serialize)]
pub struct StyleResult {
    /// The style.
    pub style: Style,
    /// Whether it was held out of the PCA.
    pub test_style: bool,
    /// Without importance rating.
    pub original: Learned,
    /// With importance rating.
    pub modified: Learned,
    /// The style's own evaluation drive.
    pub own_drive: DriveStats,
}

/// The result of one seed of the experiment.
#[derive(Debug, Clone)]
pub struct SeedResult {
    /// The configuration.
    pub config: ExperimentConfig,
    /// The PCA basis.
    pub pca: Pca,
    /// The feature maps without and with importance rating.
    pub features: [FeatureMap; 2],
    /// Per style, in Table 1 order.
    pub styles: Vec<StyleResult>,
    /// The demonstrations.
    pub demos: Vec<Demonstration>,
}

/// Run one seed of the experiment; `progress` is called once per finished (style,
/// variant).
pub fn run_seed(
    config: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<SeedResult, ExperimentError> {
    let mdp = HighwayMdp::new(config.traffic);
    let demos = demonstrations(config);
    let pca = basis(&demos, &config.pca)?;
    let maps = [
        FeatureMap::from_pca(&pca, false),
        FeatureMap::from_pca(&pca, true),
    ];
    let jobs: Vec<(usize, usize)> = (0..Style::ALL.len())
        .flat_map(|i| [(i, 0), (i, 1)])
        .collect();
    let weights: Vec<Vec<f64>> = Style::ALL
        .par_iter()
        .map(|&s| visit_weights(&mdp, s, config.irl.gamma))
        .collect();
    let learned: Vec<Result<Learned, ExperimentError>> = jobs
        .par_iter()
        .map(|&(i, v)| {
            let style = Style::ALL[i];
            let features = &maps[v];
            let mu_e = features.expectation(&demos[i].zeta);
            let irl_config = IrlConfig {
                seed: derived_seed(config.seed, 1000 + i as u64),
                ..config.irl
            };
            let eval_seed = derived_seed(config.seed, 2000 + i as u64);
            let out = learn(
                &mdp,
                features,
                &mu_e,
                style,
                &irl_config,
                &weights[i],
                config,
                eval_seed,
            )
            .map_err(|error| ExperimentError::Irl {
                style,
                variant: if v == 0 { "original" } else { "modified" },
                error,
            });
            progress();
            out
        })
        .collect();
    let mut learned = learned.into_iter();
    let mut styles = Vec::with_capacity(Style::ALL.len());
    for (i, &style) in Style::ALL.iter().enumerate() {
        let original = learned.next().expect("two jobs per style")?;
        let modified = learned.next().expect("two jobs per style")?;
        styles.push(StyleResult {
            style,
            test_style: style.is_test_style(),
            original,
            modified,
            own_drive: evaluate(&style, config, derived_seed(config.seed, 2000 + i as u64)),
        });
    }
    Ok(SeedResult {
        config: *config,
        pca,
        features: maps,
        styles,
        demos,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demonstrations_are_seeded_and_zetas_normalized() {
        let cfg = ExperimentConfig::default();
        let a = demonstrations(&cfg);
        let b = demonstrations(&cfg);
        assert_eq!(a.len(), 19);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.trajectory, y.trajectory);
            assert!((x.zeta.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        assert_eq!(PAIRS, a[0].zeta.len());
    }
}
