//! `hwirl compare` over seeds ([`compare`]) and its report: statistics per style and
//! learner over seeds, the text table, `compare.csv`, `compare.json` and the grouped bar chart `compare.svg` (with the
//! `plots` feature).

use std::io;
use std::path::Path;

use hwirl_core::highway::STATES;
use hwirl_core::style::Style;
#[cfg(feature = "plots")]
use plotters::prelude::*;
#[cfg(feature = "plots")]
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::Serialize;

use crate::eval::stats::Stat;
use crate::experiment::ExperimentConfig;
use crate::experiment::compare::{
    CompareError, Entry, Failure, Run, Score, SeedComparison, compare_seed,
};
use crate::io::files::{write_atomically, write_json_atomically};

/// Mean and sd over seeds of every metric of a [`Score`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScoreStats {
    /// Similarity over all states.
    pub similarity_all: Stat,
    /// Visit-weighted similarity.
    pub similarity_visited: Stat,
    /// Collision rate.
    pub collision_rate: Stat,
    /// Off-road share.
    pub off_road_fraction: Stat,
    /// Training time in seconds.
    pub train_seconds: Stat,
}

impl ScoreStats {
    /// The statistics over `scores`.
    pub fn of(scores: &[Score]) -> ScoreStats {
        let col = |k: usize| Stat::of(&scores.iter().map(|s| s.metrics()[k]).collect::<Vec<_>>());
        ScoreStats {
            similarity_all: col(0),
            similarity_visited: col(1),
            collision_rate: col(2),
            off_road_fraction: col(3),
            train_seconds: col(4),
        }
    }

    /// The statistics as an array, in the order of [`Score::METRICS`].
    pub fn stats(&self) -> [Stat; 5] {
        [
            self.similarity_all,
            self.similarity_visited,
            self.collision_rate,
            self.off_road_fraction,
            self.train_seconds,
        ]
    }
}

/// One learner's statistics on one style (or on the mean over styles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LearnerStats {
    /// The learner and variant.
    pub learner: Entry,
    /// Its statistics over seeds.
    #[serde(flatten)]
    pub stats: ScoreStats,
}

/// One style's row of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StyleStats {
    /// The style.
    pub style: Style,
    /// Whether it was held out of the PCA.
    pub test_style: bool,
    /// Per learner, in report order.
    pub learners: Vec<LearnerStats>,
    /// The style's own evaluation drive over seeds: collisions per step.
    pub own_collision_rate: Stat,
    /// The style's own evaluation drive over seeds: off-road share.
    pub own_off_road_fraction: Stat,
}

/// The whole comparison, as `compare.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareReport {
    /// The configuration (its `compare.learners` are the learners compared).
    pub config: ExperimentConfig,
    /// The seeds run.
    pub seeds: Vec<u64>,
    /// Number of abstract features per seed.
    pub d: Vec<usize>,
    /// The learners (and variants) in report order.
    pub learners: Vec<String>,
    /// Per style, in Table 1 order.
    pub styles: Vec<StyleStats>,
    /// Per learner: the mean over the 19 styles of each seed, then mean and sd over seeds.
    pub mean: Vec<LearnerStats>,
    /// Every single successful run, so every figure can be recomputed.
    pub runs: Vec<Run>,
    /// Every failed run (left out of the statistics).
    pub failures: Vec<Failure>,
}

/// Summarize seeds into the report.
pub fn summarize(config: &ExperimentConfig, seeds: &[SeedComparison]) -> CompareReport {
    let entries = config.compare.entries();
    let all: Vec<Run> = seeds.iter().flat_map(|s| s.runs.iter().copied()).collect();
    let styles = Style::ALL
        .iter()
        .enumerate()
        .map(|(i, &style)| StyleStats {
            style,
            test_style: config.test_styles.contains(style),
            own_collision_rate: Stat::of(
                &seeds
                    .iter()
                    .filter_map(|s| s.own_drives.get(i).map(|d| d.collision_rate()))
                    .collect::<Vec<_>>(),
            ),
            own_off_road_fraction: Stat::of(
                &seeds
                    .iter()
                    .filter_map(|s| s.own_drives.get(i).map(|d| d.off_road_fraction()))
                    .collect::<Vec<_>>(),
            ),
            learners: entries
                .iter()
                .map(|&learner| {
                    let scores: Vec<Score> = all
                        .iter()
                        .filter(|r| r.style == style && r.learner == learner)
                        .map(|r| r.score)
                        .collect();
                    LearnerStats {
                        learner,
                        stats: ScoreStats::of(&scores),
                    }
                })
                .collect(),
        })
        .collect();
    let mean = entries
        .iter()
        .map(|&learner| {
            // Per seed, the mean over the styles it learned (all 19 unless one failed); then
            // statistics over seeds.
            let per_seed: Vec<Score> = seeds
                .iter()
                .filter(|s| s.runs.iter().any(|r| r.learner == learner))
                .map(|s| {
                    let mine: Vec<&Run> = s.runs.iter().filter(|r| r.learner == learner).collect();
                    let n = mine.len() as f64;
                    let avg = |k: usize| mine.iter().map(|r| r.score.metrics()[k]).sum::<f64>() / n;
                    Score {
                        similarity_all: avg(0),
                        similarity_visited: avg(1),
                        collision_rate: avg(2),
                        off_road_fraction: avg(3),
                        train_seconds: avg(4),
                    }
                })
                .collect();
            LearnerStats {
                learner,
                stats: ScoreStats::of(&per_seed),
            }
        })
        .collect();
    CompareReport {
        config: config.clone(),
        seeds: seeds.iter().map(|s| s.seed).collect(),
        d: seeds.iter().map(|s| s.d).collect(),
        learners: entries.iter().map(Entry::name).collect(),
        styles,
        mean,
        runs: all,
        failures: seeds
            .iter()
            .flat_map(|s| s.failures.iter().cloned())
            .collect(),
    }
}

/// Run the whole comparison: every learner of `config.compare.learners` on `config.seeds`
/// seeds from `config.seed`; `progress` is called once per finished (seed, style, entry).
///
/// # Errors
/// [`CompareError`] for no seeds or no learners, or a basis that cannot be built.
pub fn compare(
    config: &ExperimentConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<CompareReport, CompareError> {
    if config.seeds == 0 {
        return Err(CompareError::Config("at least one seed".into()));
    }
    if config.compare.learners.is_empty() {
        return Err(CompareError::Config("at least one learner".into()));
    }
    let mut seeds = Vec::new();
    for k in 0..config.seeds as u64 {
        let c = ExperimentConfig {
            seed: config.seed.wrapping_add(k),
            ..config.clone()
        };
        seeds.push(compare_seed(&c, progress)?);
    }
    Ok(summarize(config, &seeds))
}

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

impl CompareReport {
    /// The text report: similarity over all states per style and learner (percent), then
    /// every metric's mean over styles per learner.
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
        out
    }

    /// Write `compare.json`, `compare.csv` and `compare.svg` into `dir`, each atomically.
    pub fn write(&self, dir: &Path) -> io::Result<()> {
        write_json_atomically(&dir.join("compare.json"), self)?;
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
                RGBColor(0x7f, 0x7f, 0x7f),
            ];
            let column = (width - 16) / 2;
            for (i, (entry, c)) in entries.iter().zip(colours).enumerate() {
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
                    for (j, ((all, visited), c)) in stats.iter().zip(colours).enumerate() {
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
    use super::*;
    use crate::experiment::compare::Failure;

    fn seed_of(seed: u64, offset: f64) -> SeedComparison {
        let runs = Style::ALL
            .iter()
            .enumerate()
            .flat_map(|(i, &style)| {
                ExperimentConfig::default()
                    .compare
                    .entries()
                    .into_iter()
                    .enumerate()
                    .map(move |(j, learner)| Run {
                        seed,
                        style,
                        learner,
                        score: Score {
                            similarity_all: 0.5 + 0.01 * j as f64 + offset,
                            similarity_visited: 0.6,
                            collision_rate: 0.001 * i as f64,
                            off_road_fraction: 0.25,
                            train_seconds: 1.0 + offset,
                        },
                        converged: j % 2 == 0,
                    })
            })
            .collect();
        SeedComparison {
            seed,
            d: 16,
            runs,
            failures: Vec::new(),
            own_drives: Vec::new(),
        }
    }

    #[test]
    fn summaries_are_means_and_sample_sds_over_seeds() {
        let config = ExperimentConfig {
            seeds: 2,
            ..ExperimentConfig::default()
        };
        let report = summarize(&config, &[seed_of(1, 0.0), seed_of(2, 0.1)]);
        assert_eq!(report.seeds, vec![1, 2]);
        let lm3 = &report.styles[10];
        assert_eq!(lm3.style, Style::LM3);
        assert!(lm3.test_style);
        let last = lm3.learners.len() - 1;
        let bc = lm3.learners[last];
        assert_eq!(bc.learner.name(), "bc");
        let expected = 0.5 + 0.01 * last as f64 + 0.05;
        assert!((bc.stats.similarity_all.mean - expected).abs() < 1e-12);
        // Two values 0.1 apart: sample sd 0.1 / sqrt(2).
        let sd = bc.stats.similarity_all.sd.unwrap();
        assert!((sd - 0.1 / 2f64.sqrt()).abs() < 1e-12, "{sd}");
        // The mean over styles of collision_rate 0.001 * i, i = 0..19, is 0.009.
        assert!((report.mean[0].stats.collision_rate.mean - 0.009).abs() < 1e-12);
        assert_eq!(report.mean[0].stats.collision_rate.sd, Some(0.0));
        assert_eq!(Stat::of(&[3.0]).sd, None);
        assert_eq!(report.runs.len(), 2 * 19 * report.learners.len());
        // Runs that stopped at their cap are said in the text, per learner.
        let text = report.text();
        let entries = config.compare.entries();
        assert!(!text.contains(&format!("{}: NOT CONVERGED", entries[0].name())));
        assert!(text.contains(&format!(
            "{}: NOT CONVERGED in any of the 38 learning runs",
            entries[1].name()
        )));
    }

    #[test]
    fn failed_runs_are_listed_and_left_out() {
        let mut one = seed_of(1, 0.0);
        let lost = one
            .runs
            .iter()
            .position(|r| r.style == Style::MM2 && r.learner.name() == "max-margin-original")
            .unwrap();
        let run = one.runs.remove(lost);
        one.failures.push(Failure {
            seed: 1,
            style: run.style,
            learner: run.learner,
            error: "max-margin step 16: the cone solver stopped".into(),
        });
        let report = summarize(&ExperimentConfig::default(), &[one, seed_of(2, 0.1)]);
        let mm2 = &report.styles[12];
        assert_eq!(mm2.style, Style::MM2);
        assert_eq!(mm2.learners[2].stats.similarity_all.n, 1);
        assert!((mm2.learners[2].stats.similarity_all.mean - 0.62).abs() < 1e-12);
        assert_eq!(report.mean[2].stats.similarity_all.n, 2);
        assert_eq!(report.failures.len(), 1);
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
        }
        assert!(report.text().contains("maxent-modified"));
    }
}
