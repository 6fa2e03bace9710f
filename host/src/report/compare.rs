//! The report of `hwirl compare`: what [`crate::experiment::compare::compare`] returns (a
//! [`CompareReport`], statistics per style and learner over seeds) as the text table,
//! `compare.csv`, `compare.json`, `compare-paired.csv` (every learner against the paper's
//! method, paired over the (style, seed) pairs) and the grouped bar chart `compare.svg`
//! (with the `plots` feature).

use std::io;
use std::path::Path;

use hwirl_core::highway::STATES;
#[cfg(feature = "plots")]
use plotters::prelude::*;
#[cfg(feature = "plots")]
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::eval::stats::PairedTest;
use crate::eval::stats::Stat;
use crate::experiment::compare::paired::REFERENCE;
use crate::experiment::compare::{CompareReport, Run, Score, ScoreStats, StyleStats};
use crate::io::files::{write_atomically, write_json_atomically};

fn fmt_stat(s: Stat, percent: bool) -> String {
    if s.n == 0 {
        return "failed".to_owned();
    }
    let k = if percent { 100.0 } else { 1.0 };
    match s.sd {
        Some(sd) if percent => format!("{:.2} ± {:.2}", k * s.mean, k * sd),
        Some(sd) => format!("{:.3} ± {:.3}", s.mean, sd),
        None if percent => format!("{:.2}", k * s.mean),
        None => format!("{:.3}", s.mean),
    }
}

/// A p-value in a table: three decimals, or two significant digits below 0.001.
fn fmt_p(p: f64) -> String {
    if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.3}")
    }
}

/// A t-test's statistic and p-value, `-` without one.
fn fmt_t(t: Option<&PairedTest>) -> (String, String) {
    match t {
        Some(t) => (
            t.statistic.map_or("-".to_owned(), |s| format!("{s:.2}")),
            fmt_p(t.p_value),
        ),
        None => ("-".to_owned(), "-".to_owned()),
    }
}

impl CompareReport {
    /// The paired comparisons as text: per learner the pairs, wins/losses/ties, the mean
    /// difference (points of similarity) and the one-sided p-values; empty without any.
    pub fn paired_text(&self) -> String {
        if self.paired.is_empty() {
            return String::new();
        }
        let mut out = format!(
            "Against the paper's method ({REFERENCE}), similarity over all {STATES} states, \
             paired over the (style, seed) pairs: learner minus {REFERENCE} in points \
             (mean ± sd over the pairs); one-sided p of the exact sign test that the learner \
             is better (>) and worse (<), and of the paired t-test that it is better, over \
             the pairs and over the per-seed means:\n"
        );
        out.push_str(&format!(
            "{:<22} {:>5} {:>10} {:>14} {:>9} {:>9} {:>7} {:>9} {:>7} {:>9}\n",
            "learner",
            "pairs",
            "W/L/T",
            "diff. (pts)",
            "sign p >",
            "sign p <",
            "t",
            "t p >",
            "t seeds",
            "p >"
        ));
        for p in &self.paired {
            let s = &p.sign_test;
            let (t, tp) = fmt_t(p.t_test.as_ref());
            let (st, stp) = fmt_t(p.seed_t_test.as_ref());
            let diff = match p.difference.sd {
                Some(sd) => format!("{:+.2} ± {:.2}", 100.0 * p.difference.mean, 100.0 * sd),
                None => format!("{:+.2}", 100.0 * p.difference.mean),
            };
            out.push_str(&format!(
                "{:<22} {:>5} {:>10} {:>14} {:>9} {:>9} {:>7} {:>9} {:>7} {:>9}\n",
                p.learner.name(),
                p.pairs,
                format!("{}/{}/{}", s.better, s.worse, s.ties),
                diff,
                fmt_p(s.p_value),
                fmt_p(p.sign_test_reverse.p_value),
                t,
                tp,
                st,
                stp
            ));
        }
        out
    }

    /// The text report: similarity over all states per style and learner (percent), then
    /// every metric's mean over styles per learner, then the paired comparisons with the
    /// paper's method ([`CompareReport::paired_text`]).
    pub fn text(&self) -> String {
        let mut out = String::new();
        let seeds = self.seeds.len();
        out.push_str(&format!(
            "hwirl compare: {seeds} seed(s) from {}, d = {:?} abstract features; values are \
             mean{} over seeds\n\n",
            self.seeds.first().copied().unwrap_or(0),
            self.d,
            if seeds >= 2 { " ± sd" } else { "" }
        ));
        out.push_str(&format!(
            "Similarity over all {STATES} states (%), per style:\n"
        ));
        out.push_str(&format!("{:<5}", "style"));
        for l in &self.learners {
            out.push_str(&format!(" {l:>20}"));
        }
        out.push('\n');
        for s in &self.styles {
            out.push_str(&format!("{:<5}", s.style.name()));
            for l in &s.learners {
                out.push_str(&format!(" {:>20}", fmt_stat(l.stats.similarity_all, true)));
            }
            out.push('\n');
        }
        if !self.failures.is_empty() {
            out.push_str(&format!(
                "\n{} run(s) failed and are left out of the statistics:\n",
                self.failures.len()
            ));
            for f in &self.failures {
                out.push_str(&format!(
                    "  seed {}, {}, {}: {}\n",
                    f.seed,
                    f.style,
                    f.learner.name(),
                    f.error
                ));
            }
        }
        out.push('\n');
        for entry in self.config.compare.entries() {
            let runs: Vec<&Run> = self.runs.iter().filter(|r| r.learner == entry).collect();
            let capped = runs.iter().filter(|r| !r.converged).count();
            if let Some(line) = super::not_converged(&entry.name(), capped, runs.len()) {
                out.push_str(&line);
                out.push('\n');
            }
        }
        out.push_str("\nMeans over the 19 styles:\n");
        out.push_str(&format!(
            "{:<20} {:>16} {:>16} {:>16} {:>16} {:>16}\n",
            "learner",
            "sim. all (%)",
            "sim. visited (%)",
            "collisions (%)",
            "off-road (%)",
            "train (s)"
        ));
        for m in &self.mean {
            let [a, v, c, o, t] = m.stats.stats();
            out.push_str(&format!(
                "{:<20} {:>16} {:>16} {:>16} {:>16} {:>16}\n",
                m.learner.name(),
                fmt_stat(a, true),
                fmt_stat(v, true),
                fmt_stat(c, true),
                fmt_stat(o, true),
                fmt_stat(t, false)
            ));
        }
        let n = self.styles.len().max(1) as f64;
        let own = |f: fn(&StyleStats) -> f64| self.styles.iter().map(f).sum::<f64>() / n;
        out.push_str(&format!(
            "{:<20} {:>16} {:>16} {:>16.2} {:>16.2} {:>16}\n",
            "(the styles' rules)",
            "100",
            "100",
            100.0 * own(|s| s.own_collision_rate.mean),
            100.0 * own(|s| s.own_off_road_fraction.mean),
            "-"
        ));
        let paired = self.paired_text();
        if !paired.is_empty() {
            out.push('\n');
            out.push_str(&paired);
        }
        out
    }

    /// Write `compare.json`, `compare.csv`, `compare-paired.csv` and `compare.svg` into
    /// `dir`, each atomically.
    pub fn write(&self, dir: &Path) -> io::Result<()> {
        write_json_atomically(&dir.join("compare.json"), self)?;
        write_atomically(&dir.join("compare-paired.csv"), |w| {
            writeln!(
                w,
                "learner,reference,pairs,wins,losses,ties,difference_mean,difference_sd,\
                 sign_p_better,sign_p_worse,t,t_p_better,seed_difference_mean,\
                 seed_difference_sd,seed_t,seed_t_p_better"
            )?;
            let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
            for p in &self.paired {
                let s = &p.sign_test;
                writeln!(
                    w,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    p.learner.name(),
                    p.reference.name(),
                    p.pairs,
                    s.better,
                    s.worse,
                    s.ties,
                    p.difference.mean,
                    opt(p.difference.sd),
                    s.p_value,
                    p.sign_test_reverse.p_value,
                    opt(p.t_test.as_ref().and_then(|t| t.statistic)),
                    opt(p.t_test.as_ref().map(|t| t.p_value)),
                    p.seed_difference.mean,
                    opt(p.seed_difference.sd),
                    opt(p.seed_t_test.as_ref().and_then(|t| t.statistic)),
                    opt(p.seed_t_test.as_ref().map(|t| t.p_value)),
                )?;
            }
            Ok(())
        })?;
        write_atomically(&dir.join("compare.csv"), |w| {
            write!(w, "learner,style")?;
            for m in Score::METRICS {
                write!(w, ",{m}_mean,{m}_sd")?;
            }
            writeln!(w)?;
            let row = |w: &mut dyn io::Write, learner: &str, style: &str, s: &ScoreStats| {
                write!(w, "{learner},{style}")?;
                for st in s.stats() {
                    write!(w, ",{},", st.mean)?;
                    if let Some(sd) = st.sd {
                        write!(w, "{sd}")?;
                    }
                }
                writeln!(w)
            };
            for s in &self.styles {
                for l in &s.learners {
                    row(w, &l.learner.name(), s.style.name(), &l.stats)?;
                }
            }
            for m in &self.mean {
                row(w, &m.learner.name(), "mean", &m.stats)?;
            }
            Ok(())
        })?;
        #[cfg(feature = "plots")]
        {
            let svg = self.svg().map_err(io::Error::other)?;
            write_atomically(&dir.join("compare.svg"), |w| w.write_all(svg.as_bytes()))?;
        }
        Ok(())
    }

    #[cfg(feature = "plots")]
    /// The grouped bar chart: for each style and the mean, one bar per learner; top panel
    /// similarity over all states, bottom panel visit-weighted similarity.
    pub fn svg(&self) -> Result<String, crate::report::DrawError> {
        let groups: Vec<(&str, Vec<(Stat, Stat)>)> = self
            .styles
            .iter()
            .map(|s| {
                (
                    s.style.name(),
                    s.learners
                        .iter()
                        .map(|l| (l.stats.similarity_all, l.stats.similarity_visited))
                        .collect(),
                )
            })
            .chain(std::iter::once((
                "mean",
                self.mean
                    .iter()
                    .map(|l| (l.stats.similarity_all, l.stats.similarity_visited))
                    .collect(),
            )))
            .collect();
        let mut svg = String::new();
        {
            let bar = 5i32;
            let group_w = bar * self.learners.len() as i32 + 8;
            let entries = self.config.compare.entries();
            // The legend: every learner's full name, in two columns.
            let legend_rows = entries.len().div_ceil(2) as i32;
            let (left, panel_h, gap) = (70i32, 200i32, 50i32);
            let top = 44 + 15 * legend_rows + 20;
            let width = left + group_w * groups.len() as i32 + 16;
            let height = top + 2 * panel_h + gap + 40;
            let root = SVGBackend::with_string(&mut svg, (width as u32, height as u32))
                .into_drawing_area();
            let err = crate::report::DrawError::Svg;
            root.fill(&WHITE).map_err(err)?;
            let font = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
            let seeds = self.seeds.len();
            let title = format!(
                "hwirl compare: policy similarity to each style, mean over {seeds} seed(s){}",
                if seeds >= 2 { " (whiskers: ± sd)" } else { "" }
            );
            root.draw(&Text::new(title, (8, 16), font(14.0)))
                .map_err(err)?;
            let colours = [
                RGBColor(0x1f, 0x77, 0xb4),
                RGBColor(0xae, 0xc7, 0xe8),
                RGBColor(0xff, 0x7f, 0x0e),
                RGBColor(0xff, 0xbb, 0x78),
                RGBColor(0x2c, 0xa0, 0x2c),
                RGBColor(0x98, 0xdf, 0x8a),
                RGBColor(0x94, 0x67, 0xbd),
                RGBColor(0xc5, 0xb0, 0xd5),
                RGBColor(0xd6, 0x27, 0x28),
                RGBColor(0xff, 0x98, 0x96),
                RGBColor(0x7f, 0x7f, 0x7f),
            ];
            let column = (width - 16) / 2;
            for (i, (entry, c)) in entries
                .iter()
                .zip(colours.iter().copied().cycle())
                .enumerate()
            {
                let (x, y) = (8 + column * (i as i32 % 2), 28 + 15 * (i as i32 / 2));
                root.draw(&Rectangle::new([(x, y), (x + 10, y + 10)], c.filled()))
                    .map_err(err)?;
                let text = format!("{}: {}", entry.name(), entry.title());
                root.draw(&Text::new(text, (x + 14, y), font(11.0)))
                    .map_err(err)?;
            }
            for panel in 0..2 {
                let y0 = top + panel * (panel_h + gap);
                let label = if panel == 0 {
                    format!("over all {STATES} states")
                } else {
                    "weighted by the style's visits".to_owned()
                };
                root.draw(&Text::new(label, (left, y0 - 14), font(12.0)))
                    .map_err(err)?;
                let title = ("sans-serif", 12.0)
                    .into_font()
                    .transform(FontTransform::Rotate270)
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                root.draw(&Text::new(
                    "policy similarity",
                    (12, y0 + panel_h / 2),
                    title,
                ))
                .map_err(err)?;
                let y_of = |v: f64| y0 + panel_h - (v.clamp(0.0, 1.0) * f64::from(panel_h)) as i32;
                for tick in [0.0, 0.25, 0.5, 0.75, 1.0] {
                    let y = y_of(tick);
                    root.draw(&PathElement::new(
                        vec![(left - 4, y), (width - 16, y)],
                        RGBColor(0xdd, 0xdd, 0xdd),
                    ))
                    .map_err(err)?;
                    root.draw(&Text::new(
                        format!("{:.0}%", 100.0 * tick),
                        (30, y - 6),
                        font(10.0),
                    ))
                    .map_err(err)?;
                }
                for (g, (name, stats)) in groups.iter().enumerate() {
                    let gx = left + g as i32 * group_w + 4;
                    for (j, ((all, visited), c)) in stats
                        .iter()
                        .zip(colours.iter().copied().cycle())
                        .enumerate()
                    {
                        let s = if panel == 0 { all } else { visited };
                        if s.n == 0 {
                            continue; // every seed failed: no bar
                        }
                        let bx = gx + j as i32 * bar;
                        root.draw(&Rectangle::new(
                            [(bx, y_of(s.mean)), (bx + bar - 1, y0 + panel_h)],
                            c.filled(),
                        ))
                        .map_err(err)?;
                        if let Some(sd) = s.sd {
                            let mid = bx + bar / 2;
                            root.draw(&PathElement::new(
                                vec![(mid, y_of(s.mean - sd)), (mid, y_of(s.mean + sd))],
                                BLACK,
                            ))
                            .map_err(err)?;
                        }
                    }
                    root.draw(&Text::new(*name, (gx, y0 + panel_h + 4), font(10.0)))
                        .map_err(err)?;
                }
            }
            root.present().map_err(err)?;
        }
        Ok(svg)
    }
}

#[cfg(test)]
mod tests {
    use crate::experiment::ExperimentConfig;
    use crate::experiment::compare::summarize;
    use crate::experiment::compare::tests::{seed_of, two_seeds, with_a_failure};

    #[test]
    fn the_text_says_which_learners_stopped_at_their_cap() {
        let report = two_seeds();
        let text = report.text();
        let entries = report.config.compare.entries();
        assert!(!text.contains(&format!("{}: NOT CONVERGED", entries[0].name())));
        assert!(text.contains(&format!(
            "{}: NOT CONVERGED in any of the 38 learning runs",
            entries[1].name()
        )));
    }

    #[test]
    fn failed_runs_are_listed() {
        let report = summarize(&ExperimentConfig::default(), &with_a_failure());
        assert!(report.text().contains("1 run(s) failed"));
        #[cfg(feature = "plots")]
        assert!(report.svg().is_ok());
    }

    #[test]
    fn report_files_hold_every_style_and_learner() {
        let config = ExperimentConfig::default();
        let report = summarize(&config, &[seed_of(1, 0.0)]);
        let dir = tempfile::tempdir().unwrap();
        report.write(dir.path()).unwrap();
        let csv = std::fs::read_to_string(dir.path().join("compare.csv")).unwrap();
        let mut lines = csv.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("learner,style,similarity_all_mean,similarity_all_sd,"));
        assert_eq!(header.split(',').count(), 2 + 2 * 5);
        let n = report.learners.len();
        assert_eq!(lines.clone().count(), n * 20);
        assert!(lines.any(|l| l.starts_with("maxent-modified,mean,0.55,,")));
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("compare.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(json["styles"].as_array().unwrap().len(), 19);
        assert_eq!(json["mean"][n - 1]["learner"], "bc");
        assert!(json["mean"][n - 1]["similarity_all"]["sd"].is_null());
        #[cfg(feature = "plots")]
        {
            let svg = std::fs::read_to_string(dir.path().join("compare.svg")).unwrap();
            assert!(
                svg.starts_with("<svg") && svg.contains("maxent-original") && svg.contains("LM3")
            );
            // Regression: the palette had 9 colours and the legend and bars stopped at the
            // 9th of the 11 entries (deep-maxent-modified and bc were not drawn).
            assert_eq!(n, 11);
            for name in &report.learners {
                assert!(
                    svg.contains(&format!("{name}: ")),
                    "{name} not in the legend"
                );
            }
        }
        assert!(report.text().contains("maxent-modified"));
    }
}
