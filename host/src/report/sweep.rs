//! The files of `hwirl sweep`: what [`crate::sweep::sweep`] returns (a [`SweepReport`])
//! as the text printed (one line per cell), `sweep.csv`, `sweep.json`, `sweep.svg`
//! (`crate::report::sweep_figure`, with `plots`) and `config.toml` (the base configuration
//! and the axes, [`crate::sweep::SweepConfig::config_toml`]), each written atomically.

use std::fmt::Write as _;
use std::path::Path;

use crate::config::CONFIG_FILE;
use crate::eval::stats::{PairedTest, Stat};
use crate::io::files::{write_bytes_atomically, write_json_atomically};
use crate::sweep::{Cell, SweepConfig, SweepReport};

/// A statistic as `mean ± sd` in percent.
pub(super) fn pct(s: Stat) -> String {
    match s.sd {
        Some(sd) => format!("{:.2} ± {:.2}", 100.0 * s.mean, 100.0 * sd),
        None => format!("{:.2}", 100.0 * s.mean),
    }
}

/// A CSV cell of a standard deviation (empty without one).
pub(super) fn sd_cell(s: Stat, k: f64) -> String {
    s.sd.map_or_else(String::new, |sd| format!("{:.6}", k * sd))
}

impl SweepReport {
    /// The sign test over (style, seed) pairs of similarity over all states.
    fn sign(cell: &Cell) -> Option<&PairedTest> {
        cell.tests.first()
    }

    /// The text printed by `hwirl sweep`: one line per cell.
    pub fn text(&self) -> String {
        let mut out = String::new();
        let keys: Vec<&str> = self.axes.iter().map(|a| a.key.as_str()).collect();
        let _ = writeln!(
            out,
            "hwirl sweep over {} ({} cells x {} seeds from {}, {:.1} s); similarity over all states, % (mean ± sd over seeds); paper: {:.2} / {:.2}, gain +{:.2}, d = {}",
            keys.join(" x "),
            self.cells.len(),
            self.base.seeds,
            self.base.seed,
            self.seconds,
            100.0 * self.paper_mean.original,
            100.0 * self.paper_mean.modified,
            100.0 * (self.paper_mean.modified - self.paper_mean.original),
            self.paper_d
        );
        let _ = writeln!(
            out,
            "{} | original | modified | gain (points) | d | sign test better/worse/ties, p",
            keys.join(" | ")
        );
        for c in &self.cells {
            let sign = Self::sign(c).map_or_else(String::new, |t| {
                format!("{}/{}/{}, p = {:.1e}", t.better, t.worse, t.ties, t.p_value)
            });
            let _ = writeln!(
                out,
                "{} | {} | {} | {} | {:.1} | {sign}",
                c.values.join(" | "),
                pct(c.mean.original.similarity_all),
                pct(c.mean.modified.similarity_all),
                pct(c.gain),
                c.d.mean
            );
        }
        out
    }

    /// `sweep.csv`: one row per cell; similarities and gains as fractions.
    pub fn csv(&self) -> String {
        let mut out = String::new();
        for a in &self.axes {
            let _ = write!(out, "{},", a.key);
        }
        out.push_str(
            "seeds,d_mean,d_sd,original_mean,original_sd,modified_mean,modified_sd,gain_mean,gain_sd,\
             visited_original_mean,visited_original_sd,visited_modified_mean,visited_modified_sd,\
             gain_visited_mean,gain_visited_sd,sign_better,sign_worse,sign_ties,sign_p\n",
        );
        let quote = |s: &str| {
            if s.contains([',', '"']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_owned()
            }
        };
        for c in &self.cells {
            for v in &c.values {
                let _ = write!(out, "{},", quote(v));
            }
            let m = &c.mean;
            let stat = |s: Stat| format!("{:.6},{}", s.mean, sd_cell(s, 1.0));
            let sign = Self::sign(c).map_or_else(
                || ",,,".to_owned(),
                |t| format!("{},{},{},{:.6e}", t.better, t.worse, t.ties, t.p_value),
            );
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{sign}",
                c.seeds.len(),
                stat(c.d),
                stat(m.original.similarity_all),
                stat(m.modified.similarity_all),
                stat(c.gain),
                stat(m.original.similarity_visited),
                stat(m.modified.similarity_visited),
                stat(c.gain_visited),
            );
        }
        out
    }

    /// Write `sweep.csv`, `sweep.json`, `sweep.svg` (with `plots`) and `config.toml` (the
    /// base configuration and the axes: `hwirl sweep --config` of it runs the sweep again)
    /// into `dir`, each atomically.
    ///
    /// # Errors
    /// The first write error.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        write_bytes_atomically(&dir.join("sweep.csv"), self.csv().as_bytes())?;
        write_json_atomically(&dir.join("sweep.json"), self)?;
        #[cfg(feature = "plots")]
        {
            let svg =
                crate::report::sweep_figure::sweep_figure(self).map_err(std::io::Error::other)?;
            write_bytes_atomically(&dir.join("sweep.svg"), svg.as_bytes())?;
        }
        let config = SweepConfig {
            base: self.base.clone(),
            axes: self.axes.clone(),
        }
        .config_toml()
        .map_err(std::io::Error::other)?;
        write_bytes_atomically(&dir.join(CONFIG_FILE), config.as_bytes())
    }
}
