//! # hwirl (host)
//!
//! The workstation side of hwirl: everything heavy, with std. It learns driving styles
//! from demonstrations with inverse reinforcement learning on abstract features (Chen et
//! al., 2010, after Abbeel and Ng, 2004) and exports what it learns as compact, signed
//! images for the vehicle, whose format is defined once in [`hwirl_core`] (re-exported as
//! [`core`]).
//!
//! ```no_run
//! // The paper's experiment for one seed: every style learned without and with the
//! // importance rating, and each policy's similarity to the style's own rule.
//! let result = hwirl::experiment::run_seed(&hwirl::experiment::ExperimentConfig::default(), &|| {})?;
//! println!("d = {}", result.pca.d());
//! for s in &result.styles {
//!     println!("{}: {:.1}% / {:.1}%", s.style.name(),
//!         100.0 * s.original.similarity.similarity_all,
//!         100.0 * s.modified.similarity.similarity_all);
//! }
//! # Ok::<(), hwirl::experiment::ExperimentError>(())
//! ```
//!
//! ## The pipeline, one public module a stage
//!
//! Data flows one way: demonstrations -> zeta -> abstract features -> learner -> policy ->
//! score, report, image -> flash. Each stage is a public module whose items are used by
//! their path (`hwirl::solve::value_iteration`, `hwirl::learn::LEARNERS`); the crate root
//! re-exports only the entry points a newcomer starts from.
//!
//! | module | stage | what it holds |
//! | --- | --- | --- |
//! | [`io`] | files | the readers' resource budget and the typed errors of bad input files and failed writes |
//! | [`names`] | names | sets of named things (styles, learners) as lists of names |
//! | [`seeds`] | randomness | the named seed streams every run derives from its one seed |
//! | [`mdp`] | the problem | tabular MDPs: the factored highway and generic sparse transitions |
//! | [`solve`] | planning | value iteration (MacQueen bounds), policy iteration, exact discounted occupancies, empirical zeta |
//! | [`policy`] | policies | tabular highway policies (one action per state) and their CSV form |
//! | [`image`] | images | keys, export (quantize, pack, sign), inspect |
//! | [`demo`] | demonstrations | simulated drives and trajectories, where a driver comes from, drivers side by side on one traffic |
//! | [`features`] | features | PCA of demonstration zetas, feature maps, the importance rating, feature expectations |
//! | [`folder`] | the MDP folder format | `transitions.csv`, `start.csv`, `features.csv`, demonstrations, rewards: read and written |
//! | [`vehicle_log`] | vehicle logs | continuous drives (per vehicle and step: lane, speed, gaps ahead) read, quantized into demonstrations, and hwirl's traffic model fitted to them |
//! | [`learn`] | learners | the [`Learner`] trait, its registry ([`LEARNERS`]) and every learner: projection, max-margin, maxent, MWAL, behaviour cloning |
//! | [`eval`] | scoring | one scoring function, statistics over seeds, known-reward benchmarks, the solvers' cost curve |
//! | [`experiment`] | experiments | the paper's experiment for one seed, Table 2's figures over seeds, `compare` over seeds and its statistics, `train`, solve and IRL on folders |
//! | [`config`] | settings | the TOML form of every experiment setting: `--config` files, `--set` overrides, `config.toml`, range checks |
//! | [`sweep`] | sweeps | the experiment over a grid of one or two settings, set as `--set` would: per cell d, Table 2's means, the gain and the tests over seeds |
//! | [`report`] | reports | `reproduce` over seeds and its files, Table 2, the files of `compare` and `sweep`, figures and strips (`plots`) |
//! | [`flash`] | flashing | the flashing client: SMP (MCUmgr) over loopback UDP or a serial line, bounded retries, resume |
//! | [`tui`] | terminal | `hwirl play` and `hwirl watch` (`tui`) |
//! | [`cli`] | the binary | the `hwirl` command line (`cli`): it parses arguments and calls the modules above |
//!
//! ## Layers
//!
//! A module uses only modules of its own row or the rows above it, never one below (a test,
//! `host/tests/layers.rs`, reads every `use crate::` of the library and fails on an import
//! that runs up the pipeline; unit tests may use any module):
//!
//! | layer | modules |
//! | --- | --- |
//! | 0 | `io`, `names`, `seeds` |
//! | 1 | `mdp`, `solve`, `policy` |
//! | 2 | `image` |
//! | 3 | `demo` |
//! | 4 | `features` |
//! | 5 | `folder`, `vehicle_log` |
//! | 6 | `learn` |
//! | 7 | `eval` |
//! | 8 | `experiment` |
//! | 9 | `config` |
//! | 10 | `sweep` |
//! | 11 | `report` |
//! | 12 | `flash`, `tui` |
//! | 13 | `cli` |
//!
//! Results are computed in one layer and written in another: the files of a report are
//! written by the `report` layer (for example `ScaleReport::write` lives in
//! `report/scale.rs`, beside the figures, while `eval` computes the report; `compare` is
//! computed in `experiment`, a sweep in `sweep`, and both are written by `report`).
//!
//! ## Names
//!
//! One rule for the records of settings and of results, in every module:
//!
//! * `XConfig` holds the settings of X that a caller chooses, with documented defaults
//!   (`Default`); a record that will grow is `#[non_exhaustive]`, so outside this crate it
//!   is built from `XConfig::default()` and its fields set ([`experiment::ExperimentConfig`],
//!   [`learn::MaxEntConfig`], [`solve::PiConfig`], ...). A learner's settings are an
//!   `XConfig` that implements [`learn::LearnerConfig`]; [`learn::LearnerConfigs`] holds
//!   one of each.
//! * `XInput` is the data one call of X borrows, when it is more than a few arguments
//!   ([`image::ExportInput`], [`eval::ScoreInput`]).
//! * `XReport` is what X returns or writes: its values and how the run went
//!   ([`solve::ViReport`], [`learn::MaxEntReport`], [`experiment::SeedReport`],
//!   [`experiment::table2::Report`]); the parts of a report are named for what they hold
//!   (`StyleRow`, `ScoreStats`).
//! * `XError` is why X failed: a `thiserror` enum or struct that holds values, not
//!   messages, `#[non_exhaustive]` where it will grow.
//!
//! ## Cargo features
//!
//! * `cli` (default): the `hwirl` binary's command line ([`cli`]), with `plots` and `tui`.
//! * `plots`: figures and time-space strips (plotters). Without it, reports are written
//!   without their SVG files.
//! * `tui`: the terminal game and viewer (ratatui, crossterm).
//!
//! A library user can depend on `hwirl` with `default-features = false` to get the
//! solvers, learners and experiments without clap, ratatui or plotters.
//!
//! ## Adding things
//!
//! * a learner: one file in `learn/` with a type that implements [`Learner`], one line in
//!   [`LEARNERS`]; every command that learns reaches it by `--learner NAME`;
//! * a command: one file in `cli/` and one variant in `cli/mod.rs`;
//! * an image section: in `hwirl_core::image`, then [`image::ExportInput`] here.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod config;
pub mod demo;
pub mod eval;
pub mod experiment;
pub mod features;
pub mod flash;
pub mod folder;
pub mod image;
pub mod io;
pub mod learn;
pub mod mdp;
pub mod names;
pub mod policy;
pub mod report;
pub mod seeds;
pub mod solve;
pub mod sweep;
#[cfg(feature = "tui")]
pub mod tui;
pub mod vehicle_log;

#[cfg(feature = "cli")]
pub mod cli;

pub use hwirl_core as core;

// The entry points: the paper's experiment, its report, the learners and the solvers.
pub use experiment::{ExperimentConfig, run_seed};
pub use learn::{LEARNERS, Learner, Problem, learner};
pub use mdp::{HighwayMdp, Mdp, SparseMdp};
pub use report::{ReproduceConfig, reproduce};
pub use solve::solve_mdp;
