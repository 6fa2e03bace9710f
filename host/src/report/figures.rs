//! Report figures as SVG: the paper's Fig. 2 and Fig. 3 of `hwirl reproduce` (bar charts
//! of [`crate::report::chart`]) and `scale.svg` of `hwirl bench-scale`.

use hwirl_core::highway::STATES;

use crate::eval::stats::Stat;
use crate::experiment::table2::{Report, StyleRow};
use crate::report::chart::{BarChart, Cut, DrawError, Reference, Series, ShareLine};
use crate::report::table2::pct;
use plotters::prelude::*;

// The paper's figures of `hwirl reproduce`.

/// Fig. 2 as SVG: the PCA's eigenvalues (bars) and their cumulative share of the sum (a
/// line on its own 0-100% axis), with the kept share (99.9%) and the cut-off after the
/// `d` kept components marked.
pub fn eigenvalue_figure(report: &Report) -> Result<String, DrawError> {
    let ev = &report.eigenvalues;
    let total: f64 = ev.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    let top = ev.first().copied().unwrap_or(1.0).max(f64::MIN_POSITIVE);
    let cumulative: Vec<f64> = ev
        .iter()
        .scan(0.0, |acc, e| {
            *acc += e;
            Some(*acc / total)
        })
        .collect();
    let share = report.config.pca.variance_share;
    BarChart {
        title: format!(
            "Fig. 2: eigenvalues of the PCA over 17 demonstrations (d = {} kept for {:.1}%; paper: d = {})",
            report.d,
            100.0 * share,
            report.paper_d
        ),
        y_label: "eigenvalue".into(),
        x_label: "principal component, largest eigenvalue first".into(),
        categories: (1..=ev.len()).map(|i| i.to_string()).collect(),
        series: vec![Series {
            name: "eigenvalue".into(),
            colour: RGBColor(70, 110, 180),
            values: ev.clone(),
            errors: None,
        }],
        lines: Vec::new(),
        references: Vec::new(),
        share: Some(ShareLine {
            name: "cumulative share of the eigenvalue sum".into(),
            colour: RGBColor(200, 90, 40),
            values: cumulative,
            references: vec![Reference {
                label: format!("{:.1}% of the sum", 100.0 * share),
                value: share,
                colour: RGBColor(200, 90, 40),
                dashed: true,
            }],
        }),
        cut: Some(Cut {
            after: report.d,
            label: format!("cut-off: d = {} components kept", report.d),
        }),
        marked: None,
        y_range: (0.0, top * 1.05),
        percent: false,
    }
    .to_svg()
}

/// Fig. 3 as SVG: similarity per style, without and with the importance rating, with the
/// paper's means (solid) and hwirl's own (dashed) and the held-out styles marked.
pub fn similarity_figure(report: &Report) -> Result<String, DrawError> {
    let k = report.seeds.len() > 1;
    let series = |name: &str, colour, f: &dyn Fn(&StyleRow) -> Stat| Series {
        name: name.into(),
        colour,
        values: report.styles.iter().map(|s| f(s).mean).collect(),
        errors: k.then(|| {
            report
                .styles
                .iter()
                .map(|s| f(s).sd.unwrap_or(0.0))
                .collect()
        }),
    };
    let (grey, blue) = (RGBColor(120, 120, 120), RGBColor(20, 80, 160));
    let reference = |label: String, value: f64, colour, dashed| Reference {
        label,
        value,
        colour,
        dashed,
    };
    let m = &report.mean;
    BarChart {
        title: format!(
            "Fig. 3: policy similarity per style (all {STATES} states), without and with importance rating{}",
            if k {
                format!(" (mean ± sd over {} seeds)", report.seeds.len())
            } else {
                String::new()
            }
        ),
        y_label: "policy similarity".into(),
        x_label: "driving style (paper's Table 1)".into(),
        categories: report.styles.iter().map(|s| s.style.clone()).collect(),
        series: vec![
            series("original", RGBColor(150, 150, 150), &|s| {
                s.original.similarity_all
            }),
            series("modified (importance rating)", RGBColor(40, 120, 200), &|s| {
                s.modified.similarity_all
            }),
        ],
        lines: Vec::new(),
        references: vec![
            reference(
                format!("paper mean original {}", pct(report.paper_mean.original)),
                report.paper_mean.original,
                grey,
                false,
            ),
            reference(
                format!("paper mean modified {}", pct(report.paper_mean.modified)),
                report.paper_mean.modified,
                blue,
                false,
            ),
            reference(
                format!("hwirl mean original {}", pct(m.original.similarity_all.mean)),
                m.original.similarity_all.mean,
                grey,
                true,
            ),
            reference(
                format!("hwirl mean modified {}", pct(m.modified.similarity_all.mean)),
                m.modified.similarity_all.mean,
                blue,
                true,
            ),
        ],
        share: None,
        cut: None,
        marked: Some((
            (report.styles.iter().enumerate())
                .filter(|(_, s)| s.test_style)
                .map(|(i, _)| i)
                .collect(),
            "held out of the PCA (test styles)".into(),
        )),
        y_range: (0.0, 1.0),
        percent: true,
    }
    .to_svg()
}

/// One panel of [`scale_figure`]: its title, its log10 y range and the value it plots.
type Panel = (
    &'static str,
    (f64, f64),
    fn(&crate::eval::scale::ScaleRow) -> f64,
);

/// `scale.svg` of `hwirl bench-scale`: two log-log panels against the number of states,
/// seconds per solve (left) and seconds per sweep (right), one line per (method, gamma).
pub fn scale_figure(report: &crate::eval::scale::ScaleReport) -> Result<String, DrawError> {
    const W: i32 = 420;
    const H: i32 = 300;
    const PAD: i32 = 60;
    let colours = [
        RGBColor(0x1f, 0x77, 0xb4),
        RGBColor(0xff, 0x7f, 0x0e),
        RGBColor(0x2c, 0xa0, 0x2c),
        RGBColor(0xd6, 0x27, 0x28),
    ];
    let mut lines: Vec<(String, Vec<&crate::eval::scale::ScaleRow>)> = Vec::new();
    for r in &report.rows {
        let name = format!("{} gamma {}", r.method, r.gamma);
        match lines.iter_mut().find(|(n, _)| *n == name) {
            Some((_, rows)) => rows.push(r),
            None => lines.push((name, vec![r])),
        }
    }
    let log_range = |f: &dyn Fn(&crate::eval::scale::ScaleRow) -> f64| {
        let values: Vec<f64> = report.rows.iter().map(f).filter(|v| *v > 0.0).collect();
        let lo = values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .log10()
            .floor();
        let hi = values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .log10()
            .ceil();
        if lo.is_finite() && hi.is_finite() && hi > lo {
            (lo, hi)
        } else {
            (0.0, 1.0)
        }
    };
    let x_range = log_range(&|r| r.states as f64);
    let panels: [Panel; 2] = [
        ("seconds per solve", log_range(&|r| r.seconds), |r| {
            r.seconds
        }),
        (
            "seconds per sweep",
            log_range(&|r| r.seconds_per_sweep),
            |r| r.seconds_per_sweep,
        ),
    ];
    let width = 2 * (W + PAD) + PAD;
    let height = H + 2 * PAD + 20 * lines.len() as i32;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (width as u32, height as u32)).into_drawing_area();
        let err = DrawError::Svg;
        root.fill(&WHITE).map_err(err)?;
        let font = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
        root.draw(&Text::new(
            "hwirl bench-scale: slippery gridworlds, log-log against the number of states",
            (PAD, 16),
            font(14.0),
        ))
        .map_err(err)?;
        for (p, (label, y_range, value)) in panels.iter().enumerate() {
            let x0 = PAD + p as i32 * (W + PAD);
            let y0 = PAD;
            let x_of = |states: f64| {
                x0 + ((states.log10() - x_range.0) / (x_range.1 - x_range.0) * f64::from(W)) as i32
            };
            let y_of = |v: f64| {
                y0 + H - ((v.log10() - y_range.0) / (y_range.1 - y_range.0) * f64::from(H)) as i32
            };
            root.draw(&Rectangle::new([(x0, y0), (x0 + W, y0 + H)], BLACK))
                .map_err(err)?;
            root.draw(&Text::new(*label, (x0, y0 - 16), font(12.0)))
                .map_err(err)?;
            root.draw(&Text::new(
                "states",
                (x0 + W / 2 - 20, y0 + H + 24),
                font(11.0),
            ))
            .map_err(err)?;
            for e in (x_range.0 as i32)..=(x_range.1 as i32) {
                let x = x_of(10f64.powi(e));
                root.draw(&Text::new(
                    format!("1e{e}"),
                    (x - 10, y0 + H + 6),
                    font(10.0),
                ))
                .map_err(err)?;
            }
            for e in (y_range.0 as i32)..=(y_range.1 as i32) {
                let y = y_of(10f64.powi(e));
                root.draw(&PathElement::new(
                    vec![(x0, y), (x0 + W, y)],
                    RGBColor(0xdd, 0xdd, 0xdd),
                ))
                .map_err(err)?;
                root.draw(&Text::new(
                    format!("1e{e} s"),
                    (x0 - PAD + 6, y - 6),
                    font(10.0),
                ))
                .map_err(err)?;
            }
            for ((_, rows), c) in lines.iter().zip(colours.iter().cycle()) {
                let points: Vec<(i32, i32)> = rows
                    .iter()
                    .filter(|r| value(r) > 0.0)
                    .map(|r| (x_of(r.states as f64), y_of(value(r))))
                    .collect();
                root.draw(&PathElement::new(points.clone(), c.stroke_width(2)))
                    .map_err(err)?;
                for pt in points {
                    root.draw(&Circle::new(pt, 3, c.filled())).map_err(err)?;
                }
            }
        }
        for (i, ((name, _), c)) in lines.iter().zip(colours.iter().cycle()).enumerate() {
            let y = PAD + H + 40 + 20 * i as i32;
            root.draw(&Rectangle::new([(PAD, y), (PAD + 10, y + 10)], c.filled()))
                .map_err(err)?;
            root.draw(&Text::new(name.as_str(), (PAD + 16, y), font(11.0)))
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}
