//! The files of `hwirl transfer`: what [`crate::experiment::transfer::transfer`] returns
//! (a [`TransferReport`]) as a markdown table (`transfer.md`, also what the command
//! prints), `transfer.csv`, `report.json`, the figure `transfer.svg` (with `plots`) and
//! the `config.toml` of the experiment in A, each written atomically.

use std::fmt::Write as _;
use std::path::Path;

use crate::config::write_config;
use crate::eval::stats::Stat;
use crate::experiment::transfer::{METHODS, SummaryRow, TransferReport};
use crate::io::files::{write_bytes_atomically, write_json_atomically};
use crate::report::sweep::{pct, sd_cell};

/// Three probabilities as `[0.4, 0.6, 0.91]` (rounded to 6 decimals).
fn lanes(x: [f64; 3]) -> String {
    let x = x.map(|v| ((v * 1e6).round() / 1e6).to_string());
    format!("[{}]", x.join(", "))
}

/// A count per 1,000 steps as `mean ± sd`.
fn per_1000(s: Stat) -> String {
    match s.sd {
        Some(sd) => format!("{:.1} ± {:.1}", s.mean, sd),
        None => format!("{:.1}", s.mean),
    }
}

impl TransferReport {
    fn row(&self, target: &str, variant: &str, method: &str) -> Option<&SummaryRow> {
        self.summary
            .iter()
            .find(|r| (r.target, r.variant, r.method) == (target, variant, method))
    }

    /// The markdown table `hwirl transfer` prints and writes as `transfer.md`: per target
    /// and method, the similarity over all states and visit-weighted (original /
    /// modified) and the collisions per 1,000 steps in B, then the agreement of the two
    /// re-plans.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "Learned in A (p = {}, v = {}), evaluated in B; {} styles, seeds {:?}; % and \
             collisions per 1,000 steps, mean ± sd over seeds of the mean over styles.\n",
            lanes(self.config.traffic.lanes().map(|l| l.arrival)),
            lanes(self.config.traffic.lanes().map(|l| l.closing)),
            self.styles.len(),
            self.seeds,
        );
        out.push_str(
            "| B | method | all states, original | all states, modified | visited, original | \
             visited, modified | collisions /1000, original | collisions /1000, modified |\n\
             | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        );
        for t in &self.targets {
            for (method, label) in METHODS {
                let (Some(o), Some(m)) = (
                    self.row(t.name, "original", method),
                    self.row(t.name, "modified", method),
                ) else {
                    continue;
                };
                let _ = writeln!(
                    out,
                    "| {} | {label} | {} | {} | {} | {} | {} | {} |",
                    t.name,
                    pct(o.similarity_all),
                    pct(m.similarity_all),
                    pct(o.similarity_visited),
                    pct(m.similarity_visited),
                    per_1000(o.collisions_per_1000),
                    per_1000(m.collisions_per_1000),
                );
            }
        }
        out.push_str("\n| B | p | v | style's rule, collisions /1000 | states where the fixed-point and f64 re-plans agree, mean over plans |\n| --- | --- | --- | --- | --- |\n");
        for t in &self.targets {
            let of: Vec<_> = self
                .rows
                .iter()
                .filter(|r| r.target.name() == t.name)
                .collect();
            let n = of.len().max(1) as f64;
            let rule = of.iter().map(|r| r.rule_collisions_per_1000).sum::<f64>() / n;
            let least = of.iter().map(|r| r.fixed_agrees_f64).fold(1.0, f64::min);
            let mean = of.iter().map(|r| r.fixed_agrees_f64).sum::<f64>() / n;
            let _ = writeln!(
                out,
                "| {} | {} | {} | {rule:.1} | {:.3}% (the least {:.2}%) |",
                t.name,
                lanes(t.p),
                lanes(t.v),
                100.0 * mean,
                100.0 * least,
            );
        }
        out
    }

    /// `transfer.csv`: one row per target, variant and method; similarities as fractions.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "target,variant,method,seeds,similarity_all_mean,similarity_all_sd,\
             similarity_visited_mean,similarity_visited_sd,collisions_per_1000_mean,\
             collisions_per_1000_sd\n",
        );
        let stat = |s: Stat| format!("{:.6},{}", s.mean, sd_cell(s, 1.0));
        for r in &self.summary {
            let cells = [
                format!("{},{},{}", r.target, r.variant, r.method),
                self.seeds.len().to_string(),
                stat(r.similarity_all),
                stat(r.similarity_visited),
                stat(r.collisions_per_1000),
            ];
            let _ = writeln!(out, "{}", cells.join(","));
        }
        out
    }

    /// Write `transfer.md`, `transfer.csv`, `report.json`, `transfer.svg` (with `plots`)
    /// and `config.toml` into `dir`, each atomically.
    ///
    /// # Errors
    /// The first write error.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        write_bytes_atomically(&dir.join("transfer.md"), self.markdown().as_bytes())?;
        write_bytes_atomically(&dir.join("transfer.csv"), self.csv().as_bytes())?;
        #[cfg(feature = "plots")]
        {
            let svg = transfer_figure(self).map_err(std::io::Error::other)?;
            write_bytes_atomically(&dir.join("transfer.svg"), svg.as_bytes())?;
        }
        write_config(dir, &self.config)?;
        write_json_atomically(&dir.join("report.json"), self)
    }
}

/// `transfer.svg`: per target B, the similarity over all states of the modified variant
/// (importance rating) of each method (i)-(iv), mean ± sd over seeds.
#[cfg(feature = "plots")]
pub fn transfer_figure(report: &TransferReport) -> Result<String, crate::report::chart::DrawError> {
    use crate::report::chart::{BarChart, Series};
    use plotters::style::RGBColor;

    // Grey for the table, blues for the re-plans, orange for cloning, green for (iv).
    let colours = [
        (150, 150, 150),
        (40, 120, 200),
        (20, 60, 120),
        (220, 140, 40),
        (60, 160, 80),
    ]
    .map(|(r, g, b)| RGBColor(r, g, b));
    let series = METHODS
        .iter()
        .zip(colours)
        .map(|(&(method, label), colour)| {
            let stats: Vec<Stat> = report
                .targets
                .iter()
                .map(|t| {
                    report
                        .row(t.name, "modified", method)
                        .map_or(Stat::of(&[0.0]), |r| r.similarity_all)
                })
                .collect();
            Series {
                name: label.into(),
                colour,
                values: stats.iter().map(|s| s.mean).collect(),
                errors: (report.seeds.len() > 1)
                    .then(|| stats.iter().map(|s| s.sd.unwrap_or(0.0)).collect()),
            }
        })
        .collect();
    BarChart {
        title: format!(
            "Learned in A, evaluated in B: policy similarity to the style's rule (all states, modified, {} styles, {} seeds)",
            report.styles.len(),
            report.seeds.len()
        ),
        y_label: "policy similarity".into(),
        x_label: "target traffic B".into(),
        categories: report.targets.iter().map(|t| t.name.to_owned()).collect(),
        series,
        lines: Vec::new(),
        references: Vec::new(),
        share: None,
        cut: None,
        marked: None,
        y_range: (0.0, 1.0),
        percent: true,
    }
    .to_svg()
}
