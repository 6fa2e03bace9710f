//! `hwirl bench-irl`'s files ([`crate::eval::BenchReport`]): the text table, `bench-irl.json`,
//! `bench-irl.csv` and, with `plots`, one figure per problem: normalized EVD against the
//! number of demonstrations, one line per learner (`bench-irl-gridworld.svg`,
//! `bench-irl-objectworld.svg`).

use std::io;
use std::path::Path;

use crate::eval::BenchReport;
use crate::eval::stats::Stat;
use crate::io::files::{write_atomically, write_json_atomically};

impl BenchReport {
    /// The text table: per problem, number of demonstrations and learner.
    pub fn text(&self) -> String {
        let seeds = self.config.seeds;
        let pm = |s: Stat, k: f64, digits: usize| s.display(k, digits);
        let mut out = format!(
            "hwirl bench-irl: {seeds} seed(s) from {}, expert demonstrations of {} steps; \
             mean{} over seeds\n\n{:<12} {:>6} {:<11} {:>18} {:>20} {:>14} {:>16}\n",
            self.config.seed,
            self.config.steps,
            if seeds >= 2 { " ± sd" } else { "" },
            "problem",
            "demos",
            "learner",
            "EVD",
            "normalized EVD (%)",
            "train (s)",
            "s / iteration"
        );
        for s in &self.stats {
            out.push_str(&format!(
                "{:<12} {:>6} {:<11} {:>18} {:>20} {:>14} {:>16}\n",
                s.problem,
                s.episodes,
                s.learner.name(),
                pm(s.evd, 1.0, 4),
                pm(s.normalized_evd, 100.0, 2),
                pm(s.train_seconds, 1.0, 3),
                pm(s.seconds_per_iteration, 1.0, 5)
            ));
        }
        for problem in self.config.problems.iter().map(|g| g.name()) {
            if let Some(s) = self.stats.iter().find(|s| s.problem == problem) {
                out.push_str(&format!(
                    "\n{problem}: solving its true reward once (value iteration) takes {} s",
                    pm(s.solve_seconds, 1.0, 4)
                ));
            }
        }
        out.push('\n');
        out
    }

    /// Write `bench-irl.json`, `bench-irl.csv` and (with `plots`) one figure per problem
    /// into `dir`, each atomically.
    pub fn write(&self, dir: &Path) -> io::Result<()> {
        write_json_atomically(&dir.join("bench-irl.json"), self)?;
        write_atomically(&dir.join("bench-irl.csv"), |w| {
            writeln!(
                w,
                "problem,seed,episodes,learner,evd,normalized_evd,train_seconds,iterations,solve_seconds"
            )?;
            for r in &self.runs {
                writeln!(
                    w,
                    "{},{},{},{},{},{},{},{},{}",
                    r.problem,
                    r.seed,
                    r.episodes,
                    r.learner.name(),
                    r.evd,
                    r.normalized_evd,
                    r.train_seconds,
                    r.iterations,
                    r.solve_seconds
                )?;
            }
            Ok(())
        })?;
        #[cfg(feature = "plots")]
        for problem in self.config.problems.iter().map(|g| g.name()) {
            let svg = self.svg(problem).map_err(io::Error::other)?;
            let path = dir.join(format!("bench-irl-{problem}.svg"));
            crate::io::files::write_bytes_atomically(&path, svg.as_bytes())?;
        }
        Ok(())
    }

    /// The figure of `problem`: normalized EVD (mean over seeds, whiskers one sd with two
    /// or more seeds) against the number of demonstrations, one line per learner.
    ///
    /// # Errors
    /// [`crate::report::DrawError`]: the SVG backend's error.
    #[cfg(feature = "plots")]
    pub fn svg(&self, problem: &str) -> Result<String, crate::report::DrawError> {
        use crate::report::chart::{BarChart, Series};
        use plotters::style::RGBColor;

        const COLOURS: [RGBColor; 8] = [
            RGBColor(0x1f, 0x77, 0xb4),
            RGBColor(0xff, 0x7f, 0x0e),
            RGBColor(0x2c, 0xa0, 0x2c),
            RGBColor(0xd6, 0x27, 0x28),
            RGBColor(0x94, 0x67, 0xbd),
            RGBColor(0x8c, 0x56, 0x4b),
            RGBColor(0xe3, 0x77, 0xc2),
            RGBColor(0x7f, 0x7f, 0x7f),
        ];
        let seeds = self.config.seeds;
        let lines: Vec<Series> = self
            .config
            .learners
            .iter()
            .enumerate()
            .map(|(k, &learner)| {
                let stats: Vec<Stat> = self
                    .config
                    .episodes
                    .iter()
                    .map(|&n| {
                        self.stats
                            .iter()
                            .find(|s| {
                                s.problem == problem && s.episodes == n && s.learner == learner
                            })
                            .map_or(Stat::of(&[]), |s| s.normalized_evd)
                    })
                    .collect();
                Series {
                    name: learner.name().to_owned(),
                    colour: COLOURS[k % COLOURS.len()],
                    values: stats.iter().map(|s| s.mean).collect(),
                    errors: (seeds >= 2)
                        .then(|| stats.iter().map(|s| s.sd.unwrap_or(0.0)).collect()),
                }
            })
            .collect();
        let top = lines
            .iter()
            .flat_map(|l| {
                let errors = l.errors.clone().unwrap_or_default();
                l.values
                    .iter()
                    .enumerate()
                    .map(move |(g, v)| v + errors.get(g).copied().unwrap_or(0.0))
            })
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        BarChart {
            title: format!(
                "hwirl bench-irl, {problem}: normalized EVD against demonstrations, mean over {seeds} seed(s){}",
                if seeds >= 2 { " (whiskers: ± sd)" } else { "" }
            ),
            y_label: "normalized EVD".into(),
            x_label: format!(
                "expert demonstrations of {} steps",
                self.config.steps
            ),
            categories: self.config.episodes.iter().map(|n| n.to_string()).collect(),
            series: Vec::new(),
            lines,
            references: Vec::new(),
            share: None,
            cut: None,
            marked: None,
            y_range: (0.0, if top > 0.0 { 1.1 * top } else { 0.01 }),
            percent: true,
        }
        .to_svg()
    }
}
