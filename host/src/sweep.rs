//! `hwirl sweep`: the paper's experiment over a grid of one or two settings, to see which
//! of them drive the importance rating's gain.
//!
//! Every cell of the grid is the base configuration with the swept keys set (as
//! `--set KEY=VALUE` would, through [`crate::config::set_value`], so every value is
//! checked and an error names the key); every cell runs over the same seeds
//! `seed..seed + seeds`. All (cell, seed) runs go in parallel (each is deterministic in
//! its seed, so the result does not depend on the order). Per cell [`sweep`] returns its
//! configuration, d, the Table 2 means (original and modified, over all states and
//! visit-weighted) as mean ± sd over seeds, the gain (modified minus original, per seed)
//! and the tests of "modified beats original", all from
//! [`crate::experiment::paired_summary`], the code of Table 2. The `report` layer writes
//! what it returns: the text, `sweep.csv`, `sweep.json` and `sweep.svg`
//! ([`SweepReport::write`]).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, parse_values, set_value};
use crate::eval::stats::{PairedTest, Stat};
use crate::experiment::{
    ExperimentConfig, ExperimentError, PAPER_D, PAPER_MEAN, SeedReport, SimilarityStats, Variants,
    paired_summary, run_seed,
};

/// One swept setting: a dotted key and its values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// The dotted key (`gamma`, `traffic.p`, ...).
    pub key: String,
    /// Its values, as TOML values (what [`crate::config::set_value`] takes).
    #[serde(skip)]
    values: Vec<toml::Value>,
    /// The values as written in reports (TOML syntax: `0.99`, `[0.1, 0.2, 0.3]`).
    pub labels: Vec<String>,
}

/// Why `--vary KEY=V1,V2,...` is not an axis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AxisError {
    /// Not `KEY=VALUES` ([`crate::config::split_set`]).
    #[error(transparent)]
    Set(#[from] crate::config::NotKeyValue),
    /// The `[sweep]` table of a configuration file is not `vary = [{ key = "...", values
    /// = [...] }, ...]`: the parser's message.
    #[error("[{table}] of the configuration file: {0}", table = SWEEP_TABLE)]
    Table(String),
    /// No value, or an empty one.
    #[error("{key}: no value to sweep in {vary:?}")]
    NoValue {
        /// The key.
        key: String,
        /// The whole `KEY=V1,V2,...` as given.
        vary: String,
    },
}

impl Axis {
    /// An axis from `KEY=V1,V2,...` (`traffic.p=[0.1,0.2,0.3],[0.2,0.3,0.4]` for list
    /// values).
    ///
    /// # Errors
    /// [`AxisError`] when there is no `=`, no key or no value.
    pub fn parse(vary: &str) -> Result<Axis, AxisError> {
        let (key, values) = crate::config::split_set(vary)?;
        Axis::of(key, parse_values(values)).map_err(|e| match e {
            AxisError::NoValue { key, .. } => AxisError::NoValue {
                key,
                vary: vary.to_owned(),
            },
            other => other,
        })
    }
}

/// An axis in `config.toml`'s `[sweep]` table: `vary = [{ key = "gamma", values = [0.9,
/// 0.99] }, ...]`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisForm {
    key: String,
    values: Vec<toml::Value>,
}

/// `config.toml`'s `[sweep]` table: the axes.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepTable {
    vary: Vec<AxisForm>,
}

impl Axis {
    /// An axis of `key` and its `values`.
    ///
    /// # Errors
    /// [`AxisError::NoValue`] when there is no value, or an empty one.
    fn of(key: &str, values: Vec<toml::Value>) -> Result<Axis, AxisError> {
        if values.is_empty() || values.iter().any(|v| v.as_str() == Some("")) {
            let labels: Vec<String> = values.iter().map(label).collect();
            return Err(AxisError::NoValue {
                key: key.to_owned(),
                vary: format!("{key}={}", labels.join(",")),
            });
        }
        let labels = values.iter().map(label).collect();
        Ok(Axis {
            key: key.to_owned(),
            values,
            labels,
        })
    }
}

/// A TOML value as one short label.
fn label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Array(a) => {
            format!("[{}]", a.iter().map(label).collect::<Vec<_>>().join(", "))
        }
        other => other.to_string(),
    }
}

/// What `hwirl sweep` runs with.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct SweepConfig {
    /// The base configuration (its `seed` and `seeds` are every cell's).
    pub base: ExperimentConfig,
    /// One or two swept settings.
    pub axes: Vec<Axis>,
}

/// Why a sweep failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// Not one or two axes.
    #[error("give one or two --vary KEY=V1,V2,... (got {0})")]
    Axes(usize),
    /// A key is swept twice.
    #[error("--vary {0} is given twice")]
    Twice(String),
    /// More runs (cells x seeds) than [`crate::io::MAX_SWEEP_RUNS`], refused before any
    /// cell is built.
    #[error(
        "a grid of {cells} cells x {seeds} seeds is {runs} runs, more than the limit of {} runs of a sweep",
        crate::io::MAX_SWEEP_RUNS
    )]
    TooManyRuns {
        /// Cells of the grid (the product of the axes' lengths).
        cells: usize,
        /// Seeds per cell.
        seeds: usize,
        /// Their product (saturating).
        runs: usize,
    },
    /// A swept value is not a valid setting.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A run failed.
    #[error("cell {cell}, seed {seed}: {error}")]
    Run {
        /// The cell, as `key=value`.
        cell: String,
        /// The seed.
        seed: u64,
        /// The error.
        error: ExperimentError,
    },
}

/// One cell of the grid over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// The swept values (one per axis, as labels).
    pub values: Vec<String>,
    /// The cell's whole configuration.
    pub config: ExperimentConfig,
    /// Seeds run.
    pub seeds: Vec<u64>,
    /// Number of abstract features, over seeds.
    pub d: Stat,
    /// Means over the 19 styles, over seeds (Table 2).
    pub mean: Variants<SimilarityStats>,
    /// Modified minus original similarity over all states, per-seed means, over seeds.
    pub gain: Stat,
    /// The same over visit-weighted similarity.
    pub gain_visited: Stat,
    /// Tests of "modified beats original" (sign test over (style, seed) pairs; with two
    /// or more seeds the paired t-test over per-seed means).
    pub tests: Vec<PairedTest>,
}

/// Everything `sweep.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    /// The swept settings.
    pub axes: Vec<Axis>,
    /// The base configuration.
    pub base: ExperimentConfig,
    /// The cells, the last axis varying fastest.
    pub cells: Vec<Cell>,
    /// The paper's means (Table 2).
    pub paper_mean: Variants<f64>,
    /// The paper's d.
    pub paper_d: usize,
    /// Wall time of the whole sweep, seconds.
    pub seconds: f64,
}

/// The table of a sweep's `config.toml` that holds its axes (`[sweep]`), beside the base
/// configuration, so that `hwirl sweep --config OUT/config.toml` runs the whole sweep again.
pub const SWEEP_TABLE: &str = "sweep";

impl SweepConfig {
    /// A sweep of `axes` over `base`.
    pub fn new(base: ExperimentConfig, axes: Vec<Axis>) -> SweepConfig {
        SweepConfig { base, axes }
    }

    /// The axes of a configuration file's [`SWEEP_TABLE`] (its value, as
    /// [`crate::config::read_config_beside`] returns it).
    ///
    /// # Errors
    /// [`AxisError`] when the table is not one of axes, or an axis has no value.
    pub fn axes_of(table: toml::Value) -> Result<Vec<Axis>, AxisError> {
        let table: SweepTable = table
            .try_into()
            .map_err(|e: toml::de::Error| AxisError::Table(e.message().trim().to_owned()))?;
        table
            .vary
            .into_iter()
            .map(|a| Axis::of(&a.key, a.values))
            .collect()
    }

    /// `config.toml` of this sweep: the base configuration and the [`SWEEP_TABLE`] of
    /// its axes.
    ///
    /// # Errors
    /// [`crate::config::ConfigTomlError`] when a setting does not serialize as TOML.
    pub fn config_toml(&self) -> Result<String, crate::config::ConfigTomlError> {
        let table = SweepTable {
            vary: self
                .axes
                .iter()
                .map(|a| AxisForm {
                    key: a.key.clone(),
                    values: a.values.clone(),
                })
                .collect(),
        };
        crate::config::config_toml_beside(&self.base, SWEEP_TABLE, &table)
    }

    /// The configuration of every cell, the last axis varying fastest, with its labels.
    ///
    /// # Errors
    /// [`SweepError`] for a bad grid or a value that is not a valid setting.
    pub fn cells(&self) -> Result<Vec<(Vec<String>, ExperimentConfig)>, SweepError> {
        if self.axes.is_empty() || self.axes.len() > 2 {
            return Err(SweepError::Axes(self.axes.len()));
        }
        if self.axes.len() == 2 && self.axes[0].key == self.axes[1].key {
            return Err(SweepError::Twice(self.axes[0].key.clone()));
        }
        let cells = self
            .axes
            .iter()
            .fold(1usize, |n, a| n.saturating_mul(a.values.len()));
        let seeds = self.base.seeds;
        let runs = cells.saturating_mul(seeds);
        if runs > crate::io::MAX_SWEEP_RUNS {
            return Err(SweepError::TooManyRuns { cells, seeds, runs });
        }
        let mut cells = vec![(Vec::new(), self.base.clone())];
        for axis in &self.axes {
            let mut next = Vec::with_capacity(cells.len() * axis.values.len());
            for (labels, config) in &cells {
                for (value, name) in axis.values.iter().zip(&axis.labels) {
                    let origin = crate::config::Origin::Option {
                        option: "--vary",
                        argument: format!("{}={name}", axis.key),
                    };
                    let config = set_value(config, &axis.key, value.clone(), &origin)?;
                    let mut labels = labels.clone();
                    labels.push(name.clone());
                    next.push((labels, config));
                }
            }
            cells = next;
        }
        Ok(cells)
    }

    /// Progress ticks of [`sweep`]: one per learned (style, variant, seed, cell).
    pub fn progress_total(&self) -> u64 {
        let cells = self
            .axes
            .iter()
            .fold(1u64, |n, a| n.saturating_mul(a.values.len() as u64));
        cells
            .saturating_mul(self.base.seeds as u64)
            .saturating_mul(2 * hwirl_core::style::Style::ALL.len() as u64)
    }
}

/// Run the sweep; `progress` is called once per learned (style, variant) of every run.
///
/// # Errors
/// [`SweepError`] for a bad grid or a failed run.
pub fn sweep(
    config: &SweepConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<SweepReport, SweepError> {
    let started = std::time::Instant::now();
    let cells = config.cells()?;
    let jobs: Vec<(usize, ExperimentConfig)> = cells
        .iter()
        .enumerate()
        .flat_map(|(c, (_, cell))| cell.each_seed().map(move |e| (c, e)))
        .collect();
    let runs: Vec<Result<SeedReport, SweepError>> = jobs
        .par_iter()
        .map(|(c, experiment)| {
            let labels = &cells[*c].0;
            let mut result = run_seed(experiment, progress).map_err(|error| SweepError::Run {
                cell: config
                    .axes
                    .iter()
                    .zip(labels)
                    .map(|(a, l)| format!("{}={l}", a.key))
                    .collect::<Vec<_>>()
                    .join(" "),
                seed: experiment.seed,
                error,
            })?;
            // The report needs neither the drives nor their zetas: keep memory flat.
            result.demos = Vec::new();
            Ok(result)
        })
        .collect();
    let mut runs = runs.into_iter();
    let mut out = Vec::with_capacity(cells.len());
    for (values, cell) in cells {
        let results = (0..cell.seeds)
            .map(|_| runs.next().expect("one run per (cell, seed)"))
            .collect::<Result<Vec<SeedReport>, SweepError>>()?;
        let d: Vec<f64> = results.iter().map(|r| r.pca.d() as f64).collect();
        let summary = paired_summary(&results);
        out.push(Cell {
            values,
            config: cell,
            seeds: results.iter().map(|r| r.config.seed).collect(),
            d: Stat::of(&d),
            mean: summary.mean,
            gain: summary.gain.similarity_all,
            gain_visited: summary.gain.similarity_visited,
            tests: summary.tests,
        });
    }
    Ok(SweepReport {
        axes: config.axes.clone(),
        base: config.base.clone(),
        cells: out,
        paper_mean: PAPER_MEAN,
        paper_d: PAPER_D,
        seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_parse_numbers_lists_and_names() {
        let a = Axis::parse("gamma=0.9,0.99").unwrap();
        assert_eq!(a.labels, ["0.9", "0.99"]);
        assert_eq!(
            a.values,
            [toml::Value::Float(0.9), toml::Value::Float(0.99)]
        );
        let t = Axis::parse("traffic.p=[0.1,0.2,0.3],[0.2,0.3,0.4]").unwrap();
        assert_eq!(t.labels, ["[0.1, 0.2, 0.3]", "[0.2, 0.3, 0.4]"]);
    }

    /// The axes round-trip through `config.toml`'s `[sweep]` table; a table that is not
    /// one of axes is a typed error, and a reader of settings alone refuses the table.
    #[test]
    fn axes_round_trip_through_the_sweep_table_of_config_toml() {
        let config = SweepConfig::new(
            ExperimentConfig::default(),
            vec![
                Axis::parse("gamma=0.9,0.99").unwrap(),
                Axis::parse("traffic.p=[0.1,0.2,0.3],[0.2,0.3,0.4]").unwrap(),
            ],
        );
        let text = config.config_toml().unwrap();
        let (base, table) =
            crate::config::parse_config_beside(&text, None, Some(SWEEP_TABLE)).unwrap();
        assert_eq!(base, config.base);
        assert_eq!(SweepConfig::axes_of(table.unwrap()).unwrap(), config.axes);
        let e = crate::config::parse_config(&text, None).unwrap_err();
        assert!(e.to_string().contains("unknown field `sweep`"), "{e}");
        let bad: toml::Value = toml::from_str("vary = [{ key = \"gamma\" }]\n").unwrap();
        let e = SweepConfig::axes_of(bad).unwrap_err();
        assert!(matches!(e, AxisError::Table(_)), "{e:?}");
        assert!(
            e.to_string()
                .starts_with("[sweep] of the configuration file: missing field `values`"),
            "{e}"
        );
        let empty: toml::Value =
            toml::from_str("vary = [{ key = \"gamma\", values = [] }]\n").unwrap();
        assert!(matches!(
            SweepConfig::axes_of(empty),
            Err(AxisError::NoValue { .. })
        ));
    }

    #[test]
    fn bad_axes_are_typed_errors_with_their_messages() {
        let e = Axis::parse("gamma").unwrap_err();
        assert!(matches!(&e, AxisError::Set(_)), "{e:?}");
        assert_eq!(e.to_string(), "expected KEY=VALUE, got \"gamma\"");
        let e = Axis::parse("gamma=").unwrap_err();
        assert_eq!(
            e,
            AxisError::NoValue {
                key: "gamma".into(),
                vary: "gamma=".into()
            }
        );
        assert_eq!(e.to_string(), "gamma: no value to sweep in \"gamma=\"");
    }

    /// Regression (issue 24 §2): a grid of 4e6 cells x 1000 seeds was accepted and built
    /// cell by cell (40,000 cells here); over the limit of runs it is refused first, naming the product.
    #[test]
    fn a_grid_over_the_limit_of_runs_is_refused_before_any_cell_is_built() {
        let values: Vec<String> = (0..40_000).map(|i| i.to_string()).collect();
        let base = ExperimentConfig {
            seeds: 1000,
            ..ExperimentConfig::default()
        };
        let config = SweepConfig {
            base: base.clone(),
            axes: vec![Axis::parse(&format!("seed={}", values.join(","))).unwrap()],
        };
        let e = config.cells().unwrap_err();
        assert!(
            matches!(
                e,
                SweepError::TooManyRuns {
                    cells: 40_000,
                    seeds: 1000,
                    runs: 40_000_000
                }
            ),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "a grid of 40000 cells x 1000 seeds is 40000000 runs, more than the limit of 10000 \
             runs of a sweep"
        );
        let limit = SweepConfig {
            base,
            axes: vec![Axis::parse(&format!("seed={}", values[..10].join(","))).unwrap()],
        };
        assert_eq!(limit.cells().unwrap().len(), 10);
    }

    #[test]
    fn cells_vary_the_last_axis_fastest_and_check_every_value() {
        let base = ExperimentConfig::default();
        let config = SweepConfig {
            base: base.clone(),
            axes: vec![
                Axis::parse("gamma=0.9,0.99").unwrap(),
                Axis::parse("demo_steps=600,1200,4800").unwrap(),
            ],
        };
        let cells = config.cells().unwrap();
        assert_eq!(cells.len(), 6);
        assert_eq!(cells[1].0, ["0.9", "1200"]);
        assert_eq!(cells[1].1.gamma, 0.9);
        assert_eq!(cells[5].1.demo_steps, 4800);
        let bad = SweepConfig {
            base: base.clone(),
            axes: vec![Axis::parse("gamma=0.9,1.5").unwrap()],
        };
        let e = bad.cells().unwrap_err().to_string();
        assert!(e.contains("gamma: must be in [0, 1), got 1.5"), "{e}");
        let none = SweepConfig { base, axes: vec![] };
        assert!(matches!(none.cells(), Err(SweepError::Axes(0))));
    }
}
