//! The paper's experiment (Chen et al., 2010, Sec. 4): 19 demonstrated styles, a PCA
//! basis from the 17 non-test styles, IRL for every style with and without the importance
//! rating, and policy similarity against each style's own rule.
//!
//! For a seed `s`, style `i` (in Table 1 order) is demonstrated by one 1200-step drive of
//! its rule policy with traffic seed [`crate::seeds::demonstration`]`(s, i)`; its zeta is the discounted, normalized
//! visit frequency of that drive ([`crate::solve::empirical_zeta`]). LM3 and RM3 are held
//! out of the PCA, as in the paper, but are learned and scored like the others, with
//! their `mu_E` projected onto the 17-style basis.
//!
//! ```no_run
//! use hwirl::experiment::ExperimentConfig;
//! use hwirl::experiment::{basis, demonstrations};
//!
//! // The 19 demonstrations of seed 1 and the PCA basis of the 17 training styles.
//! let config = ExperimentConfig::default();
//! let demos = demonstrations(&config);
//! let pca = basis(&demos, &config.pca, config.test_styles)?;
//! assert_eq!(demos.len(), 19);
//! println!("d = {}", pca.d());
//! # Ok::<(), hwirl::features::PcaError>(())
//! ```

//!
//! | module | what it holds |
//! | --- | --- |
//! | this one | the experiment's configuration, its demonstrations and basis, one seed run |
//! | [`compare`] | `hwirl compare`: every learner on the same seeds, and the statistics over seeds |
//! | `paired` | Table 2's means over seeds, the gain and the tests of "modified beats original" ([`paired_summary`]), for `reproduce` and `sweep` |
//! | [`transfer`] | `hwirl transfer`: learned in one traffic, evaluated in others (table, re-planned reward, cloning, learned there) |
//! | [`train`] | `hwirl train`: one style (or a recording), on the experiment's basis |
//! | `generic` | `hwirl solve` and `hwirl irl` on MDP folders |

pub mod compare;
mod forms;
mod generic;
pub(crate) mod paired;
pub mod table2;
mod train;
pub mod transfer;

pub use compare::{CompareConfig, CompareError, SeedComparison, compare_seed};
pub use forms::OutputConfig;
pub use generic::{
    FeatureReport, FolderFeatures, GenericError, IrlFolderConfig, IrlFolderInput, IrlFolderReport,
    MdpSource, SOLVE_MAX_SWEEPS, SOLVE_TOLERANCE, SolveReport, SolveTolerance, export_highway,
    irl_folder, solve,
};
pub use paired::{PAPER_D, PAPER_MEAN, PairedSummary, SimilarityStats, Variants, paired_summary};
pub use train::{
    Expert, ExportConfig, TrainError, TrainReport, Trained, demonstration_of, export_line,
    mean_zeta, projection_data, train,
};

use hwirl_core::highway::{ACTIONS, PAIRS, TrafficModel};
use hwirl_core::style::Style;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::demo::drive::{DriveConfig, Step, drive, episode_of};
use crate::eval::score::{Similarity, evaluate, score, visit_weights};
use crate::names::StyleSet;
use crate::seeds;

use crate::features::map::FeatureMap;
use crate::features::pca::{Pca, PcaConfig, PcaError};
use crate::learn::bc::highway_index_distance;
use crate::learn::registry::LearnerRef;
use crate::learn::{
    IrlConfig, LearnError, Learned, Learner, LearnerConfig, LearnerConfigs, Problem,
};
use crate::mdp::HighwayMdp;
use crate::policy::TabularPolicy;
use crate::solve::empirical_zeta;
use hwirl_core::simulator::DriveSummary;
use hwirl_core::start::StartModel;

/// Everything the experiment runs with: the one source of its settings. Its TOML form
/// ([`crate::config`]) is what `--config` files hold and `config.toml` records; the keys
/// are the field names below (tables for `traffic`, `target_traffic`, `start`, `pca`,
/// `learn`, `compare`, `output`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct ExperimentConfig {
    /// Master seed: demonstrations, initial policies and evaluation drives derive from it
    /// ([`crate::seeds`]). A run over several seeds starts at this one. (Above `i64::MAX`
    /// its TOML form is a string of its digits: TOML integers are signed.)
    #[serde(with = "forms::seed")]
    pub seed: u64,
    /// Number of seeds a command runs: `seed, seed + 1, ..., seed + seeds - 1` (one run of
    /// [`run_seed`] is always the one seed `seed`). Default 1.
    pub seeds: usize,
    /// Discount factor of the MDP, of every zeta and of the learners, in `[0, 1)`.
    /// Default 0.999: a horizon of 1000 steps, about the length of one 1200-step
    /// demonstration, so that every step of it counts.
    pub gamma: f64,
    /// Length of each demonstration (the paper: 1200 steps, 2 minutes at 10 Hz).
    pub demo_steps: u32,
    /// Demonstrations per style (default 1, as in the paper); with more, the style's zeta
    /// is the visit frequency over all of them (each weighs the same) and learners that
    /// read demonstrations get all of them.
    pub demos_per_style: u32,
    /// Probability of a random action in the demonstrations (0: the rules exactly).
    pub demo_noise: f64,
    /// Length of the evaluation drive of every learned policy and style.
    pub eval_steps: u32,
    /// The styles held out of the PCA basis (default the paper's LM3 and RM3); they are
    /// learned and scored like the others.
    pub test_styles: StyleSet,
    /// The learner (default: the projection method, the paper's).
    pub learner: LearnerRef,
    /// The traffic model: `p` (arrival) and `v` (closing) per road lane 1, 2, 3.
    #[serde(with = "forms::traffic")]
    pub traffic: TrafficModel,
    /// The target traffic B of `hwirl transfer --target configured` (keys
    /// `target_traffic.p`, `target_traffic.v`, as for `traffic`; default: the training
    /// traffic): where what was learned in `traffic` is evaluated. No other command
    /// reads it.
    #[serde(with = "forms::traffic")]
    pub target_traffic: TrafficModel,
    /// Where the MDP and every drive (demonstrations, evaluation drives) start: `lane`, one
    /// lane 0..=4 or five lane weights, and `distances`, `"stationary"` or fixed `[d1, d2,
    /// d3]`. Default: lane 2, stationary traffic ([`StartModel::DEFAULT`]).
    #[serde(with = "forms::start")]
    pub start: StartModel,
    /// PCA parameters.
    pub pca: PcaConfig,
    /// Every learner's settings (gamma and seed come from this configuration).
    pub learn: LearnerConfigs,
    /// What `hwirl compare` runs: its `learners`.
    pub compare: CompareConfig,
    /// What a run writes besides its report.
    pub output: OutputConfig,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            seed: 1,
            seeds: 1,
            gamma: 0.999,
            demo_steps: 1200,
            demos_per_style: 1,
            demo_noise: 0.0,
            eval_steps: 12_000,
            test_styles: StyleSet::paper(),
            learner: LearnerRef::default(),
            traffic: TrafficModel::DEFAULT,
            target_traffic: TrafficModel::DEFAULT,
            start: StartModel::DEFAULT,
            pca: PcaConfig::default(),
            learn: LearnerConfigs::default(),
            compare: CompareConfig::default(),
            output: OutputConfig::default(),
        }
    }
}

impl ExperimentConfig {
    /// The configurations of a run over [`seeds`](Self::seeds) seeds: this one with seed
    /// `seed`, `seed + 1`, ..., `seed + seeds - 1` (wrapping), in that order. Every command
    /// that runs over seeds (`reproduce`, `compare`, `transfer`, each cell of `sweep`)
    /// takes its seeds from here.
    ///
    /// ```
    /// use hwirl::experiment::ExperimentConfig;
    ///
    /// let mut c = ExperimentConfig::default();
    /// (c.seed, c.seeds) = (u64::MAX, 3);
    /// let seeds: Vec<u64> = c.each_seed().map(|c| c.seed).collect();
    /// assert_eq!(seeds, [u64::MAX, 0, 1]);
    /// ```
    pub fn each_seed(&self) -> impl ExactSizeIterator<Item = ExperimentConfig> + '_ {
        (0..self.seeds).map(|k| ExperimentConfig {
            seed: self.seed.wrapping_add(k as u64),
            ..self.clone()
        })
    }

    /// The highway MDP of this configuration: its traffic and its start distribution
    /// (every zeta computed from the MDP starts where the drives start).
    pub fn mdp(&self) -> HighwayMdp {
        HighwayMdp::with_start(self.traffic, self.start)
    }

    /// A drive of `steps` steps with traffic seed `seed` on this configuration's traffic,
    /// from its start distribution, without noise.
    pub fn drive_config(&self, steps: u32, seed: u64) -> DriveConfig {
        DriveConfig {
            steps,
            seed,
            noise: 0.0,
            traffic: self.traffic,
            start: self.start,
        }
    }

    /// The record a training fingerprint hashes (as JSON): every setting that decides a
    /// learned policy, in a layout fixed on purpose, so that a fingerprint (and an image's
    /// bytes) depends on what was trained, not on how this struct is laid out: `seed`,
    /// `demo_steps`, `eval_steps`, `demo_noise`, `pca`, `irl` (the learner's name as
    /// `algorithm`, `gamma`, then the projection and max-margin settings), `traffic`; for
    /// a learner with settings of its own beyond those, its section of [`LearnerConfigs`]
    /// (`settings`, [`Learner::settings_section`]); and `demos_per_style`, `test_styles` and `start`
    /// where they are not the defaults. (`seeds`, `compare` and `output` decide no
    /// policy.)
    pub fn fingerprint_record(&self) -> impl Serialize + '_ {
        #[derive(Serialize)]
        struct Irl<'a> {
            algorithm: &'a str,
            gamma: f64,
            epsilon: f64,
            max_iterations: usize,
            vi_tolerance: f64,
            occupancy_tolerance: f64,
            // The projection's seed as the settings once held it: always 0 (the seed comes
            // from the problem), kept so that fingerprints stay what they were.
            seed: u64,
        }
        #[derive(Serialize)]
        struct Record<'a> {
            seed: u64,
            demo_steps: u32,
            eval_steps: u32,
            demo_noise: f64,
            pca: &'a PcaConfig,
            irl: Irl<'a>,
            traffic: &'a TrafficModel,
            #[serde(skip_serializing_if = "Option::is_none")]
            settings: Option<crate::learn::settings::SectionRef<'a>>,
            // Settings added later, recorded only when not the default, so that
            // fingerprints of default runs stay what they were.
            #[serde(skip_serializing_if = "Option::is_none")]
            demos_per_style: Option<u32>,
            #[serde(skip_serializing_if = "Option::is_none")]
            test_styles: Option<StyleSet>,
            #[serde(skip_serializing_if = "Option::is_none")]
            start: Option<&'a StartModel>,
        }
        let irl = self.learn.get::<IrlConfig>();
        Record {
            seed: self.seed,
            demo_steps: self.demo_steps,
            eval_steps: self.eval_steps,
            demo_noise: self.demo_noise,
            pca: &self.pca,
            irl: Irl {
                algorithm: self.learner.name(),
                gamma: self.gamma,
                epsilon: irl.epsilon,
                max_iterations: irl.max_iterations,
                vi_tolerance: irl.vi_tolerance,
                occupancy_tolerance: irl.occupancy_tolerance,
                seed: 0,
            },
            traffic: &self.traffic,
            settings: self
                .learner
                .get()
                .settings_section()
                .filter(|&section| section != IrlConfig::SECTION)
                .and_then(|section| self.learn.section(section)),
            demos_per_style: (self.demos_per_style != 1).then_some(self.demos_per_style),
            test_styles: (self.test_styles != StyleSet::paper()).then_some(self.test_styles),
            start: (self.start != StartModel::DEFAULT).then_some(&self.start),
        }
    }
}

/// Why the experiment failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// No seeds were asked for.
    #[error("--seeds must be at least 1")]
    NoSeeds,
    /// The PCA failed.
    #[error("PCA: {0}")]
    Pca(#[from] PcaError),
    /// A learning run failed.
    #[error("{style} ({variant}): {error}")]
    Learn {
        /// The style.
        style: Style,
        /// "original" or "modified".
        variant: &'static str,
        /// The error.
        error: LearnError,
    },
}

/// A style's demonstration: its drive (or drives, [`ExperimentConfig::demos_per_style`])
/// and their zeta.
#[derive(Debug, Clone)]
pub struct Demonstration {
    /// The style.
    pub style: Style,
    /// The (first) drive.
    pub trajectory: Vec<Step>,
    /// The further drives when a style has more than one demonstration (empty by default).
    pub more: Vec<Vec<Step>>,
    /// The discounted, normalized state-action visit frequency of all of its drives.
    pub zeta: Vec<f64>,
}

impl Demonstration {
    /// The first drive as one episode of `(state, action)` indices, as learners take it.
    pub fn episode(&self) -> Vec<(usize, usize)> {
        episode_of(&self.trajectory)
    }

    /// Every drive as an episode of `(state, action)` indices.
    pub fn episodes(&self) -> Vec<Vec<(usize, usize)>> {
        std::iter::once(&self.trajectory)
            .chain(&self.more)
            .map(|t| episode_of(t))
            .collect()
    }
}

/// Record the demonstration of `style` and its zeta: one drive with traffic seed
/// `traffic_seed`, and with [`ExperimentConfig::demos_per_style`] `k > 1` the drives of
/// [`seeds::further_demonstration`]`(traffic_seed, 1..k)` too.
pub fn demonstrate(style: Style, config: &ExperimentConfig, traffic_seed: u64) -> Demonstration {
    let run = |seed| {
        drive(
            &style,
            &DriveConfig {
                noise: config.demo_noise,
                ..config.drive_config(config.demo_steps, seed)
            },
        )
        .trajectory
    };
    let trajectory = run(traffic_seed);
    let more: Vec<Vec<Step>> = (1..u64::from(config.demos_per_style.max(1)))
        .map(|k| run(seeds::further_demonstration(traffic_seed, k)))
        .collect();
    let zeta = if more.is_empty() {
        zeta_of(&trajectory, config.gamma)
    } else {
        empirical_zeta(
            std::iter::once(&trajectory)
                .chain(&more)
                .map(|t| episode_of(t)),
            ACTIONS,
            PAIRS,
            config.gamma,
        )
        .expect("highway steps are highway pairs")
    };
    Demonstration {
        style,
        trajectory,
        more,
        zeta,
    }
}

/// The expert zeta of a highway trajectory.
pub fn zeta_of(trajectory: &[Step], gamma: f64) -> Vec<f64> {
    empirical_zeta([episode_of(trajectory)], ACTIONS, PAIRS, gamma)
        .expect("highway steps are highway pairs")
}

/// The 19 demonstrations of seed `config.seed`, in Table 1 order.
pub fn demonstrations(config: &ExperimentConfig) -> Vec<Demonstration> {
    Style::ALL
        .par_iter()
        .enumerate()
        .map(|(i, &style)| demonstrate(style, config, seeds::demonstration(config.seed, i)))
        .collect()
}

/// The PCA basis from the demonstrations of the styles that are not test styles.
pub fn basis(
    demos: &[Demonstration],
    params: &PcaConfig,
    test_styles: StyleSet,
) -> Result<Pca, PcaError> {
    let samples: Vec<Vec<f64>> = demos
        .iter()
        .filter(|d| !test_styles.contains(d.style))
        .map(|d| d.zeta.clone())
        .collect();
    params.fit(&samples)
}

/// The feature maps of a basis: without (`[0]`) and with (`[1]`) the importance rating.
pub fn feature_maps(pca: &Pca) -> [FeatureMap; 2] {
    [
        FeatureMap::from_pca(pca, false),
        FeatureMap::from_pca(pca, true),
    ]
}

/// A learned policy of one style, scored.
#[derive(Debug, Clone, Serialize)]
pub struct LearnedStyle {
    /// Its similarities to the style.
    #[serde(flatten)]
    pub similarity: Similarity,
    /// Evaluation drive of the learned policy.
    pub drive: DriveSummary,
    /// The learned policy.
    #[serde(skip)]
    pub policy: TabularPolicy,
    /// The expert's feature expectation (in the variant's feature scale).
    #[serde(skip)]
    pub mu_e: Vec<f64>,
    /// What the learner returned: reward weights, diagnostics, its trace.
    #[serde(skip)]
    pub learned: Learned,
    /// Wall time of the learning call alone, in seconds.
    #[serde(skip)]
    pub train_seconds: f64,
}

/// Learn style `i` of the experiment with one feature map and score it against the
/// style's rule: the learner of `config`, the style's seeds of `config.seed`.
///
/// # Errors
/// The learner's error.
pub fn learn_style(
    mdp: &HighwayMdp,
    features: &FeatureMap,
    demo: &Demonstration,
    i: usize,
    weights: &[f64],
    config: &ExperimentConfig,
    learner: &dyn Learner,
) -> Result<LearnedStyle, LearnError> {
    let mu_e = features.expectation(&demo.zeta);
    let episodes = demo.episodes();
    let problem = Problem::new(mdp, features, &mu_e, config.gamma)
        .with_demos(&episodes)
        .with_state_distance(&highway_index_distance)
        .with_seed(seeds::initial_policy(config.seed, i));
    let started = std::time::Instant::now();
    let learned = learner.learn(&problem, &config.learn)?;
    let train_seconds = started.elapsed().as_secs_f64();
    let policy = learned.highway_policy(learner)?;
    Ok(LearnedStyle {
        similarity: score(&policy, demo.style, weights),
        drive: evaluate(&policy, &evaluation_drive(config, i)),
        policy,
        mu_e,
        learned,
        train_seconds,
    })
}

/// Both variants of one style.
#[derive(Debug, Clone, Serialize)]
pub struct StyleReport {
    /// The style.
    pub style: Style,
    /// Whether it was held out of the PCA.
    pub test_style: bool,
    /// Without importance rating.
    pub original: LearnedStyle,
    /// With importance rating.
    pub modified: LearnedStyle,
    /// The style's own evaluation drive.
    pub own_drive: DriveSummary,
}

/// The result of one seed of the experiment.
#[derive(Debug, Clone)]
pub struct SeedReport {
    /// The configuration.
    pub config: ExperimentConfig,
    /// The PCA basis.
    pub pca: Pca,
    /// The feature maps without and with importance rating.
    pub features: [FeatureMap; 2],
    /// Per style, in Table 1 order.
    pub styles: Vec<StyleReport>,
    /// The demonstrations.
    pub demos: Vec<Demonstration>,
}

/// The evaluation drive of style `i` (of its rule and of its learned policies).
pub fn evaluation_drive(config: &ExperimentConfig, i: usize) -> DriveConfig {
    config.drive_config(config.eval_steps, seeds::evaluation_drive(config.seed, i))
}

/// The evaluation drive of style `i`'s own rule.
pub fn own_drive(style: Style, i: usize, config: &ExperimentConfig) -> DriveSummary {
    evaluate(&style, &evaluation_drive(config, i))
}

/// Run one seed of the experiment; `progress` is called once per finished (style,
/// variant).
pub fn run_seed(
    config: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<SeedReport, ExperimentError> {
    run_styles(config, StyleSet::all(), progress)
}

/// [`run_seed`] for the styles of `styles` only: the same demonstrations and basis (of
/// all 19 styles), each chosen style learned and scored exactly as [`run_seed`] does
/// (style `i` keeps its seeds); [`SeedReport::styles`] holds the chosen ones, in Table 1
/// order.
pub fn run_styles(
    config: &ExperimentConfig,
    styles: StyleSet,
    progress: &(dyn Fn() + Sync),
) -> Result<SeedReport, ExperimentError> {
    let mdp = config.mdp();
    let demos = demonstrations(config);
    let pca = basis(&demos, &config.pca, config.test_styles)?;
    let maps = feature_maps(&pca);
    let chosen: Vec<usize> = (0..Style::ALL.len())
        .filter(|&i| styles.contains(Style::ALL[i]))
        .collect();
    let jobs: Vec<(usize, usize)> = chosen.iter().flat_map(|&i| [(i, 0), (i, 1)]).collect();
    let weights: Vec<Vec<f64>> = Style::ALL
        .par_iter()
        .map(|&s| {
            if styles.contains(s) {
                visit_weights(&mdp, s, config.gamma)
            } else {
                Vec::new()
            }
        })
        .collect();
    let learner = config.learner.get();
    let learned: Vec<Result<LearnedStyle, ExperimentError>> = jobs
        .par_iter()
        .map(|&(i, v)| {
            let out = learn_style(&mdp, &maps[v], &demos[i], i, &weights[i], config, learner)
                .map_err(|error| ExperimentError::Learn {
                    style: Style::ALL[i],
                    variant: if v == 0 { "original" } else { "modified" },
                    error,
                });
            progress();
            out
        })
        .collect();
    let mut learned = learned.into_iter();
    let mut reports = Vec::with_capacity(chosen.len());
    for i in chosen {
        let style = Style::ALL[i];
        let original = learned.next().expect("two jobs per style")?;
        let modified = learned.next().expect("two jobs per style")?;
        reports.push(StyleReport {
            style,
            test_style: config.test_styles.contains(style),
            original,
            modified,
            own_drive: own_drive(style, i, config),
        });
    }
    Ok(SeedReport {
        config: config.clone(),
        pca,
        features: maps,
        styles: reports,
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

    /// A configuration with denser traffic and a spread start.
    fn spread_start() -> ExperimentConfig {
        let c = crate::config::apply_set(&ExperimentConfig::default(), "traffic.p=0.5,0.1,0.3");
        let c = crate::config::apply_set(&c.unwrap(), "start.lane=0.1,0.2,0.3,0.4,0");
        c.unwrap()
    }

    /// The experiment's drives (demonstrations, evaluation drives) start from its start
    /// distribution: their first states are the simulator's of the configured start.
    #[test]
    fn the_drives_start_from_the_configured_start() {
        use hwirl_core::simulator::Simulator;
        let config = spread_start();
        let mut lanes = [false; hwirl_core::highway::LANES];
        for seed in 0..100 {
            let first = drive(&Style::LN, &config.drive_config(1, seed)).trajectory[0].state;
            lanes[usize::from(first.lane().index())] = true;
            let sim = Simulator::with_start(config.traffic, config.start, seed);
            assert_eq!(first, sim.state());
        }
        let eval = evaluation_drive(&config, 3);
        assert_eq!((eval.traffic, eval.start), (config.traffic, config.start));
        for (i, demo) in demonstrations(&config).iter().enumerate() {
            let seed = seeds::demonstration(config.seed, i);
            let sim = Simulator::with_start(config.traffic, config.start, seed);
            assert_eq!(demo.trajectory[0].state, sim.state(), "{}", demo.style);
        }
        // Weights 0.1, 0.2, 0.3, 0.4 on lanes 0..=3: 100 drives start in each of them.
        assert_eq!(lanes, [true, true, true, true, false]);
    }

    /// The MDP, its sparse export and the exported folder's start.csv hold one start vector.
    #[test]
    fn every_form_of_the_mdp_has_the_configured_start() {
        let config = spread_start();
        let mdp = config.mdp();
        let start = crate::mdp::Mdp::start(&mdp);
        assert_ne!(
            start,
            crate::mdp::Mdp::start(&ExperimentConfig::default().mdp())
        );
        let sparse = crate::mdp::SparseMdp::from_highway_with_start(&config.traffic, &config.start);
        assert_eq!(crate::mdp::Mdp::start(&sparse), start);
        let dir = tempfile::tempdir().unwrap();
        crate::experiment::generic::export_highway(&config, &[], dir.path()).unwrap();
        let folder = crate::folder::read_folder(dir.path()).unwrap();
        assert_eq!(crate::mdp::Mdp::start(&folder.mdp), start);
    }

    /// A fingerprint identifies what was trained: a start other than the default changes
    /// it, the default leaves the record as it was before the start was a setting.
    #[test]
    fn the_start_is_in_the_fingerprint_only_when_not_the_default() {
        let json = |c: &ExperimentConfig| serde_json::to_string(&c.fingerprint_record()).unwrap();
        let default = json(&ExperimentConfig::default());
        assert!(!default.contains("start"), "{default}");
        let spread = json(&spread_start());
        let lanes_only = ExperimentConfig {
            traffic: spread_start().traffic,
            ..ExperimentConfig::default()
        };
        assert_ne!(spread, json(&lanes_only));
        assert!(
            spread.contains(r#""start":{"lanes":[0.1,0.2,0.3,0.4,0.0],"distances":"Stationary"}"#)
        );
    }
}
