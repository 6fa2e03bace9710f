//! # hwirl (host)
//!
//! The workstation side of hwirl: everything heavy, with std. It learns driving styles
//! from demonstrations with inverse reinforcement learning on abstract features (Chen et
//! al., 2010, after Abbeel and Ng, 2004) and exports what it learns as compact, signed
//! images for the vehicle, whose format is defined once in [`hwirl_core`] (re-exported as
//! [`core`]).
//!
//! ## The pipeline, one folder a stage
//!
//! Data flows one way: demonstrations -> zeta -> abstract features -> learner -> policy ->
//! score, report, image -> flash. The modules are private; the public API is re-exported
//! below, stage by stage.
//!
//! | module | stage | what it holds |
//! | --- | --- | --- |
//! | `config` | settings | the TOML form of every experiment setting: `--config` files, `--set` overrides, `config.toml`, range checks |
//! | `io` | files | the readers' resource budget, bounded reads, atomic outputs and output sets, the typed error for bad input files, the generic MDP folder format |
//! | `mdp` | the problem | tabular MDPs: the factored highway and generic sparse transitions |
//! | `solve` | planning | value iteration (MacQueen bounds), policy iteration (BiCGSTAB evaluation, modified policy iteration as fallback), exact discounted occupancies, empirical zeta |
//! | `demo` | demonstrations | simulated drives and trajectories, where a driver comes from, drivers side by side on one traffic |
//! | `policy` | policies | tabular policies (one action per state) and their CSV form |
//! | `features` | features | PCA of demonstration zetas, feature maps, the importance rating, feature expectations |
//! | `learn` | learners | the [`Learner`] trait, its registry ([`LEARNERS`]) and every learner: projection, max-margin, maxent, MWAL, behaviour cloning |
//! | `eval` | scoring | one scoring function, statistics over seeds, the named seed streams, known-reward benchmarks |
//! | `experiment` | experiments | the paper's experiment for one seed, `compare`'s runs, `train`, solve and IRL on folders |
//! | `report` | reports | `reproduce` over seeds and its files, Table 2, `compare` over seeds and its report, `sweep` over a grid of settings, figures and strips (`plots`) |
//! | `image` | images | keys, export (quantize, pack, sign), inspect |
//! | `flash` | flashing | the flashing client: SMP (MCUmgr) over loopback UDP or a serial line, bounded retries, resume |
//! | `tui` | terminal | `hwirl play` and `hwirl watch` (`tui`) |
//!
//! ## Cargo features
//!
//! * `plots` (default): figures and time-space strips (plotters). Without it, reports are
//!   written without their SVG files.
//! * `tui` (default): the terminal game and viewer (ratatui, crossterm).
//!
//! A library user can depend on `hwirl` with `default-features = false` to get the
//! solvers, learners and experiments without either. The `hwirl` binary needs both.
//!
//! ## Adding things
//!
//! * a learner: one file in `learn/` with a type that implements [`Learner`], one line in
//!   [`LEARNERS`]; every command that learns reaches it by `--learner NAME`;
//! * a command: one file in the binary's `cli/` folder and one variant in `cli/mod.rs`;
//! * an image section: in `hwirl_core::image`, then [`ExportInput`] here.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod config;
mod demo;
mod eval;
mod experiment;
mod features;
mod flash;
mod image;
mod io;
mod learn;
mod mdp;
mod policy;
mod report;
mod solve;
#[cfg(feature = "tui")]
mod tui;

pub use hwirl_core as core;
pub use hwirl_core::simulator::DriveSummary;

// Configurations.
pub use config::{
    CONFIG_FILE, ConfigError, ConfigTomlError, NameSet, Named, Origin as ConfigOrigin,
    OutputOptions, StyleSet, apply_set, config_toml, load_config, parse_config, parse_value,
    parse_values, read_config, set_value, split_set, validate as validate_config, write_config,
};

// Files.
pub use io::budget::{MAX_CSV_BYTES, MAX_EPISODES, MAX_PAIR_FEATURES, MAX_TEXT_BYTES};
pub use io::files::{
    CsvFile, InputError, Row, is_secret_key, read_bounded, write_atomically, write_bytes_atomically,
};
pub use io::mdp_folder::{
    HIGHWAY_FEATURES, MAX_STATES, MdpFolder, highway_state_features, read_demonstrations,
    read_features, read_folder, read_mdp, read_reward, write_demonstrations, write_episode_names,
    write_highway, write_mdp, write_policy, write_reward, write_values,
};
pub use io::output_set::{OutputSet, WriteError, refuse_input};

// The problem and planning.
pub use mdp::{
    HighwayMdp, MAX_ACTIONS, Mdp, Reward, RewardError, SUM_TOLERANCE, SparseMdp, SparseMdpError,
};
pub use solve::{
    Occupancy, OccupancyConfig, PI_FORCING, PiConfig, PiSolution, PiStats, PolicyRef, SolveError,
    SolveMethod, TIE_TOLERANCE, UnknownMethod, ViConfig, ViSolution, empirical_zeta, greedy,
    occupancy, policy_iteration, solve_mdp, value_iteration,
};

// Demonstrations, drives and policies.
pub use demo::drive::{
    Drive, DriveConfig, Step, SummaryJson, TRAJECTORY_HEADER, drive, drive_steps, drive_to_csv,
    parse_trajectory, read_trajectory_csv, write_trajectory_csv,
};
pub use demo::side_by_side::{
    Agreement, Track, Traffic, TrafficMismatch, TrafficOrigin, drive_through, shared_traffic,
};
pub use demo::source::{Driver, ImagePolicy, PolicySource, read_image_policy};
pub use policy::TabularPolicy;

// Features.
pub use features::map::{FeatureError, FeatureMap};
pub use features::pca::{Pca, PcaError, PcaParams};

// Learners.
pub use learn::abbeel_ng::{
    Algorithm, BEST_RESPONSE_MAX_SWEEPS, IrlConfig, IrlError, IrlIteration, IrlResult, MaxMargin,
    OCCUPANCY_MAX_STEPS, Projection, best_response, feature_expectation, irl, max_margin_step,
};
pub use learn::bc::{
    BehaviourCloning, CloneError, Cloned, ClonedHighway, LANE_WEIGHT, MAX_CLONE_DISTANCES,
    clone_highway, clone_policy, highway_distance, highway_index_distance,
};
pub use learn::maxent::{
    MaxEnt, MaxEntConfig, MaxEntError, MaxEntEvaluation, MaxEntResult, SoftBackup, SoftReward,
    SoftSolution, SoftViConfig, maxent, soft_policy, soft_value_iteration,
};
pub use learn::mwal::{
    Mwal, MwalConfig, MwalError, MwalIteration, MwalResult, mwal, paper_beta, regret_per_round,
};
pub use learn::registry::{
    LEARNERS, LearnerRef, LearnerSet, learner, learner_names, parse_learner,
};
pub use learn::{
    Diagnostics, LearnError, Learned, Learner, Problem, ProblemMismatch, Settings as LearnSettings,
    Trace, TraceError,
};

// Scoring and statistics.
pub use eval::ground_truth::{
    BenchConfig, BenchError, BenchProblem, BenchReport, BenchRun, BenchStats, GenerateError,
    GridworldParams, ObjectworldParams, SlipperyGridworld, SlipperyReward, bench, bench_problem,
    gridworld, objectworld, slippery_gridworld, slippery_gridworld_with,
};
pub use eval::scale::{
    SCALE_CSV_HEADER, ScaleConfig, ScaleError, ScaleReport, ScaleRow, bench_scale,
};
pub use eval::score::{
    ScoreReference, ScoreReport, ScoreRequest, Similarity, agreement, evaluate,
    policy_visit_weights, pooled, score, score_files, visit_weights,
};
pub use eval::seeds;
pub use eval::stats::Stat;

// Experiments and their reports.
pub use experiment::compare::{
    CompareError, CompareSettings, Entry as CompareEntry, Failure as CompareFailure,
    Run as CompareRun, Score as CompareScore, SeedComparison, compare_seed,
    progress_total as compare_progress_total,
};
pub use experiment::generic::{
    FeatureReport, FolderFeatures, GenericError, IrlFolderConfig, IrlInputs, IrlReport, MdpSource,
    SOLVE_MAX_SWEEPS, SOLVE_TOLERANCE, SolveReport, SolveTolerance, export_highway, irl_folder,
    solve,
};
pub use experiment::train::{
    Expert, ExportRequest, TrainError, TrainReport, Trained, demonstration_of, export_line,
    mean_zeta, projection_data, train,
};
pub use experiment::{
    Demonstration, ExperimentConfig, ExperimentError, LearnedStyle, SeedResult, StyleResult, basis,
    demonstrate, demonstrations, episode_of, evaluation_drive, feature_maps, learn_style,
    own_drive, run_seed, zeta_of,
};
pub use report::compare::{CompareReport, LearnerStats, ScoreStats, StyleStats, compare};
pub use report::reproduce::{ReproduceConfig, ReproduceError, reproduce};
#[cfg(feature = "plots")]
pub use report::strip::{
    Format as StripFormat, ROW_STEPS, RenderError, Strip, render_strip, strip_svg,
};
pub use report::sweep::{
    Axis as SweepAxis, Cell as SweepCell, SweepConfig, SweepError, SweepReport, sweep,
};
pub use report::table2::{
    ImageReport, PAPER_D, PAPER_MEAN, PairedTest, Report as ReproduceReport, Similarity2Doc,
    SimilarityStats, StyleReport, VariantReport, Variants, table_csv, table_text,
};

// Images and flashing.
pub use flash::{FlashError, FlashOptions, FlashReport, Progress, Target, UDP_PAYLOAD, flash};
pub use image::export::{
    ExportError, ExportInput, Exported, FeatureMatrix, ProjectionData, QuantizationFigures,
    QuantizationReport, build_image, export_image, fingerprint,
};
pub use image::inspect::{
    HeaderReport, Inspection, PayloadReport, ProjectionSummary, RewardSummary, SectionReport,
    Summary as ImageSummary, inspect,
};
pub use image::keys::{
    KeyError, KeyPair, PUBLIC_KEY_FILE, SECRET_KEY_FILE, generate_signing_key, hex, keygen,
    parse_hex32, parse_public_key, public_key_hex, public_key_pem, read_public_key,
    read_signing_key, write_key_pair,
};

// The terminal UI.
#[cfg(feature = "tui")]
pub use tui::play::{Game, Input, Key, Pace, PlayConfig};
#[cfg(feature = "tui")]
pub use tui::terminal::{
    InputSource, SessionError, TerminalInput, play, play_session, watch, watch_session,
};
#[cfg(feature = "tui")]
pub use tui::view::{
    CAR, CRASH, EGO, LANE_WIDTH, OFF_ROAD, PANE_HEIGHT, PANE_WIDTH, RoadPane, draw_play, draw_watch,
};
#[cfg(feature = "tui")]
pub use tui::watch::Watch;
