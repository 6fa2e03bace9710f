//! `sweep.svg` of `hwirl sweep`: the mean similarity without and with the importance
//! rating (± one sd over seeds) against the swept value, with the paper's 75.95% and
//! 83.98% as reference lines, and the gain in a second panel with the paper's +8.0
//! points. A two-setting sweep is drawn as small multiples: one column per value of the
//! second setting.
//!
//! Drawn with plotters' primitives and SVG `<text>`, as [`crate::report::figures`] does
//! (plotters is built without fonts), so the figure needs no system fonts.

use plotters::prelude::*;

use crate::eval::stats::Stat;
use crate::report::chart::DrawError;
use crate::sweep::{Cell, SweepReport};

const LEFT: i32 = 64;
const GAP: i32 = 30;
const TOP: i32 = 86;
const SIM_H: i32 = 240;
const MID: i32 = 50;
const GAIN_H: i32 = 140;
const BOTTOM: i32 = 56;
const STEP: i32 = 80;
const MIN_WIDTH: i32 = 790;

const ORIGINAL: RGBColor = RGBColor(120, 120, 120);
const MODIFIED: RGBColor = RGBColor(40, 120, 200);
const GAIN: RGBColor = RGBColor(200, 90, 40);

/// A drawn series: its axis, colour, scale (1 for fractions, 100 for points), horizontal
/// offset (so that error bars do not overlap) and the statistic of a cell it plots.
type SeriesSpec<'a> = (YAxis, RGBColor, f64, i32, &'a dyn Fn(&Cell) -> Stat);

/// A y axis: a panel's top and height, its value range and the step between its ticks.
#[derive(Clone, Copy)]
struct YAxis {
    top: i32,
    height: i32,
    lo: f64,
    hi: f64,
    step: f64,
}

/// `(lo, hi)` widened to multiples of the first of `steps` that gives at most 8 ticks.
fn snap((lo, hi): (f64, f64), steps: &[f64]) -> (f64, f64, f64) {
    let mut out = (lo, hi, hi - lo);
    for &step in steps {
        let (a, b) = ((lo / step).floor() * step, (hi / step).ceil() * step);
        out = (a, b, step);
        if (b - a) / step <= 8.0 + 1e-9 {
            break;
        }
    }
    out
}

impl YAxis {
    fn y(&self, v: f64) -> i32 {
        let f = ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0);
        self.top + self.height - (f * f64::from(self.height)).round() as i32
    }
}

/// `sweep.svg` as SVG text.
///
/// # Errors
/// [`DrawError::NoAxis`] for a report without axes; [`DrawError::Svg`], the drawing
/// backend's error.
pub fn sweep_figure(report: &SweepReport) -> Result<String, DrawError> {
    let first = report.axes.first().ok_or(DrawError::NoAxis)?;
    let n = first.labels.len().max(1);
    let columns = report.axes.get(1).map_or(1, |a| a.labels.len().max(1));
    let col_w = STEP * n as i32 + 20;
    // Wide enough for the legend's two rows, whatever the grid.
    let width = (LEFT + columns as i32 * (col_w + GAP)).max(MIN_WIDTH);
    let height = TOP + SIM_H + MID + GAIN_H + BOTTOM;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (width as u32, height as u32)).into_drawing_area();
        draw(&root, report, n, columns, col_w)?;
        root.present()?;
    }
    Ok(svg)
}

/// The value range of the similarity panel (fractions) and of the gain panel (points).
fn ranges(report: &SweepReport) -> ((f64, f64), (f64, f64)) {
    let spread = |s: Stat| {
        let sd = s.sd.unwrap_or(0.0);
        (s.mean - sd, s.mean + sd)
    };
    let mut sim = (report.paper_mean.original, report.paper_mean.modified);
    let paper_gain = 100.0 * (report.paper_mean.modified - report.paper_mean.original);
    let mut gain = (0.0_f64.min(paper_gain), paper_gain.max(0.0));
    for c in &report.cells {
        for s in [
            c.mean.original.similarity_all,
            c.mean.modified.similarity_all,
        ] {
            let (a, b) = spread(s);
            sim = (sim.0.min(a), sim.1.max(b));
        }
        let (a, b) = spread(c.gain);
        gain = (gain.0.min(100.0 * a), gain.1.max(100.0 * b));
    }
    (sim, (gain.0 - 0.5, gain.1 + 0.5))
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    report: &SweepReport,
    n: usize,
    columns: usize,
    col_w: i32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
    root.fill(&WHITE)?;
    let keys: Vec<&str> = report.axes.iter().map(|a| a.key.as_str()).collect();
    root.draw(&Text::new(
        format!(
            "Mean similarity over the 19 styles (all states) against {}, {} seed(s) each, ± 1 sd",
            keys.join(" and "),
            report.base.seeds
        ),
        (LEFT, 14),
        font(15.0),
    ))?;
    // Legend.
    let paper = report.paper_mean;
    let paper_gain = 100.0 * (paper.modified - paper.original);
    let legend = [
        (ORIGINAL, "original".to_owned(), false),
        (MODIFIED, "modified (importance rating)".to_owned(), false),
        (GAIN, "gain, modified - original (points)".to_owned(), false),
        (
            ORIGINAL,
            format!("paper original {:.2}%", 100.0 * paper.original),
            true,
        ),
        (
            MODIFIED,
            format!("paper modified {:.2}%", 100.0 * paper.modified),
            true,
        ),
        (GAIN, format!("paper gain +{paper_gain:.2}"), true),
    ];
    // The legend: hwirl's series on the first row, the paper's references on the second.
    for (i, (colour, text, dashed)) in legend.iter().enumerate() {
        let x = LEFT + 240 * (i % 3) as i32;
        let y = 36 + 14 * (i / 3) as i32;
        let style = colour.stroke_width(2);
        if *dashed {
            root.draw(&PathElement::new(vec![(x, y), (x + 5, y)], style))?;
            root.draw(&PathElement::new(vec![(x + 9, y), (x + 14, y)], style))?;
        } else {
            root.draw(&PathElement::new(vec![(x, y), (x + 14, y)], style))?;
            root.draw(&Circle::new((x + 7, y), 3, colour.filled()))?;
        }
        root.draw(&Text::new(text.clone(), (x + 18, y - 6), font(11.0)))?;
    }
    let (sim_range, gain_range) = ranges(report);
    let (lo, hi, step) = snap(sim_range, &[0.05, 0.1, 0.2]);
    let sim = YAxis {
        top: TOP,
        height: SIM_H,
        lo: lo.max(0.0),
        hi: hi.min(1.0),
        step,
    };
    let (lo, hi, step) = snap(gain_range, &[1.0, 2.0, 5.0, 10.0, 20.0]);
    let gain = YAxis {
        top: TOP + SIM_H + MID,
        height: GAIN_H,
        lo,
        hi,
        step,
    };
    root.draw(&Text::new(
        "similarity".to_owned(),
        (4, TOP - 16),
        font(11.0),
    ))?;
    root.draw(&Text::new(
        "gain (points)".to_owned(),
        (4, gain.top - 16),
        font(11.0),
    ))?;
    for col in 0..columns {
        let x0 = LEFT + col as i32 * (col_w + GAP);
        let x1 = x0 + col_w;
        let cells: Vec<&Cell> = (0..n)
            .filter_map(|i| report.cells.get(i * columns + col))
            .collect();
        if let Some(second) = report.axes.get(1) {
            let title = format!(
                "{} = {}",
                second.key,
                second.labels.get(col).map_or("", String::as_str)
            );
            root.draw(&Text::new(title, (x0 + 4, TOP - 14), font(12.0)))?;
        }
        // Grids, axes and tick labels (left column only).
        for (axis, percent) in [(sim, true), (gain, false)] {
            let ticks = ((axis.hi - axis.lo) / axis.step).round() as i32;
            for i in 0..=ticks {
                let v = axis.lo + axis.step * f64::from(i);
                let y = axis.y(v);
                root.draw(&PathElement::new(
                    vec![(x0, y), (x1, y)],
                    RGBColor(225, 225, 225),
                ))?;
                if col == 0 {
                    let label = if percent {
                        format!("{:.0}%", 100.0 * v)
                    } else {
                        format!("{v:+.0}")
                    };
                    root.draw(&Text::new(label, (8, y - 6), font(11.0)))?;
                }
            }
            root.draw(&PathElement::new(
                vec![
                    (x0, axis.top),
                    (x0, axis.top + axis.height),
                    (x1, axis.top + axis.height),
                ],
                BLACK,
            ))?;
        }
        // The paper's references, dashed.
        for (axis, value, colour) in [
            (sim, paper.original, ORIGINAL),
            (sim, paper.modified, MODIFIED),
            (gain, paper_gain, GAIN),
        ] {
            let y = axis.y(value);
            let mut x = x0;
            while x < x1 {
                root.draw(&PathElement::new(
                    vec![(x, y), ((x + 6).min(x1), y)],
                    colour.stroke_width(1),
                ))?;
                x += 10;
            }
        }
        let zero = gain.y(0.0);
        root.draw(&PathElement::new(
            vec![(x0, zero), (x1, zero)],
            BLACK.stroke_width(1),
        ))?;
        let xs: Vec<i32> = (0..cells.len())
            .map(|i| x0 + 20 + STEP * i as i32 + STEP / 2 - 10)
            .collect();
        let series: [SeriesSpec; 3] = [
            (sim, ORIGINAL, 1.0, -3, &|c: &Cell| {
                c.mean.original.similarity_all
            }),
            (sim, MODIFIED, 1.0, 3, &|c: &Cell| {
                c.mean.modified.similarity_all
            }),
            (gain, GAIN, 100.0, 0, &|c: &Cell| c.gain),
        ];
        for (axis, colour, k, dx, value) in series {
            let points: Vec<(i32, i32)> = cells
                .iter()
                .zip(&xs)
                .map(|(c, &x)| (x + dx, axis.y(k * value(c).mean)))
                .collect();
            root.draw(&PathElement::new(points.clone(), colour.stroke_width(2)))?;
            for (c, &(x, y)) in cells.iter().zip(&points) {
                let s = value(c);
                if let Some(sd) = s.sd {
                    let (a, b) = (axis.y(k * (s.mean - sd)), axis.y(k * (s.mean + sd)));
                    root.draw(&PathElement::new(
                        vec![(x, a), (x, b)],
                        colour.stroke_width(1),
                    ))?;
                    root.draw(&PathElement::new(
                        vec![(x - 3, a), (x + 3, a)],
                        colour.stroke_width(1),
                    ))?;
                    root.draw(&PathElement::new(
                        vec![(x - 3, b), (x + 3, b)],
                        colour.stroke_width(1),
                    ))?;
                }
                root.draw(&Circle::new((x, y), 3, colour.filled()))?;
            }
        }
        for (i, &x) in xs.iter().enumerate() {
            let label = first_label(report, i);
            let w = 3 * label.len() as i32;
            root.draw(&Text::new(
                label,
                (x - w, gain.top + GAIN_H + 8),
                font(11.0),
            ))?;
            if let Some(c) = cells.get(i) {
                let d = format!("d = {:.1}", c.d.mean);
                root.draw(&Text::new(d, (x - 18, TOP + SIM_H + 6), font(10.0)))?;
            }
        }
        root.draw(&Text::new(
            report.axes[0].key.clone(),
            (x0 + col_w / 2 - 20, gain.top + GAIN_H + 28),
            font(12.0),
        ))?;
    }
    Ok(())
}

/// The label of value `i` of the first axis.
fn first_label(report: &SweepReport, i: usize) -> String {
    report.axes[0].labels.get(i).cloned().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::ExperimentConfig;
    use crate::experiment::{PAPER_D, PAPER_MEAN, SimilarityStats, Variants};
    use crate::names::StyleSet;
    use crate::sweep::Axis;

    fn cell(values: Vec<String>, o: f64, m: f64) -> Cell {
        let s = |x: f64| Stat::of(&[x - 0.01, x + 0.01]);
        let sim = |x| SimilarityStats {
            similarity_all: s(x),
            similarity_visited: s(x),
        };
        Cell {
            values,
            config: ExperimentConfig {
                test_styles: StyleSet::paper(),
                ..ExperimentConfig::default()
            },
            seeds: vec![1, 2],
            d: Stat::of(&[16.0, 16.0]),
            mean: Variants {
                original: sim(o),
                modified: sim(m),
            },
            gain: s(m - o),
            gain_visited: s(m - o),
            tests: Vec::new(),
        }
    }

    #[test]
    fn two_setting_sweeps_draw_one_column_per_second_value() {
        let axes = vec![
            Axis::parse("gamma=0.9,0.99").unwrap(),
            Axis::parse("demo_steps=600,1200").unwrap(),
        ];
        let cells = vec![
            cell(vec!["0.9".into(), "600".into()], 0.8, 0.85),
            cell(vec!["0.9".into(), "1200".into()], 0.82, 0.86),
            cell(vec!["0.99".into(), "600".into()], 0.78, 0.84),
            cell(vec!["0.99".into(), "1200".into()], 0.8, 0.83),
        ];
        let report = SweepReport {
            axes,
            base: ExperimentConfig::default(),
            cells,
            paper_mean: PAPER_MEAN,
            paper_d: PAPER_D,
            seconds: 0.0,
        };
        let svg = sweep_figure(&report).unwrap();
        let no_axis = SweepReport {
            axes: Vec::new(),
            cells: Vec::new(),
            ..report.clone()
        };
        let e = sweep_figure(&no_axis).unwrap_err();
        assert!(matches!(e, DrawError::NoAxis), "{e:?}");
        assert_eq!(e.to_string(), "a sweep has at least one axis");
        assert!(svg.contains("demo_steps = 600") && svg.contains("demo_steps = 1200"));
        assert!(svg.contains("paper original 75.95%"));
        assert!(svg.contains("paper gain +8.03"));
        // Four cells, three series, one marker per point.
        assert_eq!(svg.matches("<circle").count(), 4 * 3 + 3);
    }
}
