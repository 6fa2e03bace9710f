//! Reports a reader looks at, and the commands that end in them: the Table 2 report of
//! `hwirl reproduce`, the files of `hwirl compare` and `hwirl sweep`, and, with the cargo feature `plots` (on by default), figures and
//! time-space strips drawn with plotters without system fonts.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`reproduce`] | `hwirl reproduce`: the seeds, then every file (report, figures, policies, strips, images) |
//! | [`table2`] | `report.json`, `table2.csv` and the text of `hwirl reproduce` |
//! | `bench_irl` | `hwirl bench-irl`'s report ([`crate::eval::BenchReport`]): text, CSV, JSON and one figure per problem (EVD against demonstrations) |
//! | `compare` | `hwirl compare`'s report ([`crate::experiment::compare::CompareReport`]): text, CSV, JSON and the bar chart |
//! | `sweep` | `hwirl sweep`'s files ([`crate::sweep::SweepReport`]): text, CSV, JSON and the figure |
//! | `transfer` | `hwirl transfer`'s files ([`crate::experiment::transfer::TransferReport`]): markdown, CSV, JSON and the figure |
//! | [`traffic`] | `hwirl fit-traffic`'s files ([`crate::vehicle_log::fit::TrafficFit`]): the `[traffic]` configuration file, the goodness-of-fit table and figure |
//! | `sweep_figure` | `sweep.svg`: similarity and gain against the swept value (`plots`) |
//! | `chart` | the grouped bar chart as SVG (`plots`) |
//! | `figures` | report figures as SVG: the paper's Fig. 2 and 3, `scale.svg` (`plots`) |
//! | [`strip`] | time-space strips of drives as SVG or GIF (`plots`) |
//!
//! ```no_run
//! use hwirl::experiment::ExperimentConfig;
//! use hwirl::report::{ReproduceConfig, reproduce};
//!
//! // `hwirl reproduce --seeds 1 --out out`: Table 2 and every file, from the library.
//! let config = ReproduceConfig::new(ExperimentConfig::default(), "out");
//! let report = reproduce(&config, &|| {})?;
//! print!("{}", hwirl::report::table_text(&report));
//! # Ok::<(), hwirl::report::ReproduceError>(())
//! ```

mod bench_irl;
#[cfg(feature = "plots")]
pub(crate) mod chart;
pub(crate) mod compare;
#[cfg(feature = "plots")]
pub(crate) mod figures;
pub(crate) mod reproduce;
mod scale;
#[cfg(feature = "plots")]
pub mod strip;
mod sweep;
#[cfg(feature = "plots")]
pub(crate) mod sweep_figure;
pub mod table2;
pub mod traffic;
mod train;
mod transfer;

#[cfg(feature = "plots")]
pub use chart::DrawError;

pub use crate::experiment::{PAPER_D, PAPER_MEAN};
pub use reproduce::{ReproduceConfig, ReproduceError, reproduce};
pub use table2::{table_csv, table_text};

/// The one line every report prints for a learner whose runs stopped at its iteration cap
/// (`None` when every run converged): `capped` of `runs` learning runs.
pub(crate) fn not_converged(learner: &str, capped: usize, runs: usize) -> Option<String> {
    match capped {
        0 => None,
        _ if capped == runs => Some(format!(
            "{learner}: NOT CONVERGED in any of the {runs} learning runs (each stopped at the learner's iteration cap and output the best policy found so far)"
        )),
        _ => Some(format!(
            "{learner}: NOT CONVERGED in {capped} of {runs} learning runs (stopped at the learner's iteration cap; each output the best policy found so far)"
        )),
    }
}
