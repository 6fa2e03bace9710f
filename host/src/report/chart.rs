//! A grouped bar chart as SVG, drawn with plotters' primitives: bars with error bars,
//! lines with dots (and error bars) across the categories, reference lines (solid or dashed), a share line on its own 0-100% axis, a vertical cut
//! between categories, marked categories, axis titles and a legend that wraps.
//!
//! Plotters is built without font support (no system fonts needed, see
//! [`crate::report::strip`]), so the chart is laid out here by hand and its text is
//! written as SVG `<text>` for the viewer to render, instead of going through plotters'
//! chart builder, which measures text with a font.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The GIF backend's error (plotters-bitmap's `BitMapBackendError`, which plotters does
/// not re-export by name).
type BitMapError = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

/// Why a figure or a time-space strip could not be drawn: plotters' error, by the backend
/// it came from.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DrawError {
    /// The SVG backend failed (it draws into a string).
    #[error(transparent)]
    Svg(#[from] DrawingAreaErrorKind<std::io::Error>),
    /// The GIF backend failed while drawing or finishing the file.
    #[error(transparent)]
    Gif(DrawingAreaErrorKind<BitMapError>),
    /// The GIF backend could not create its file.
    #[error(transparent)]
    GifFile(BitMapError),
    /// A sweep report without a swept setting: no figure to draw.
    #[error("a sweep has at least one axis")]
    NoAxis,
}

/// One series of a grouped bar chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// Bar colour.
    pub colour: RGBColor,
    /// One value per category.
    pub values: Vec<f64>,
    /// Optional error bar (one standard deviation) per category.
    pub errors: Option<Vec<f64>>,
}

/// A horizontal reference line across the chart.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Legend text.
    pub label: String,
    /// Its value.
    pub value: f64,
    /// Its colour.
    pub colour: RGBColor,
    /// Drawn dashed (to tell measured lines from the paper's solid ones).
    pub dashed: bool,
}

impl Reference {
    /// Draw the line across the plot area at height `y`.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        y: i32,
        right: i32,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let style = self.colour.stroke_width(2);
        line(root, (LEFT, y), (right, y), style, self.dashed)
    }
}

/// A share in [0, 1] per category, drawn as a line with dots on its own 0-100% axis on
/// the right (Fig. 2's cumulative share of the eigenvalue sum).
#[derive(Debug, Clone)]
pub struct ShareLine {
    /// Legend name, also the right axis' title.
    pub name: String,
    /// Its colour.
    pub colour: RGBColor,
    /// One share per category, in [0, 1].
    pub values: Vec<f64>,
    /// Horizontal lines on the share axis (Fig. 2's 99.9%).
    pub references: Vec<Reference>,
}

/// A vertical dashed line after the first `after` categories (Fig. 2's cut-off d).
#[derive(Debug, Clone)]
pub struct Cut {
    /// Categories before the line.
    pub after: usize,
    /// Legend text.
    pub label: String,
}

/// A grouped bar chart.
#[derive(Debug, Clone)]
pub struct BarChart {
    /// Title on top.
    pub title: String,
    /// The y axis' title (drawn along the axis).
    pub y_label: String,
    /// The x axis' title (empty: none).
    pub x_label: String,
    /// Category names along the x axis.
    pub categories: Vec<String>,
    /// The series, drawn side by side in each category.
    pub series: Vec<Series>,
    /// Series drawn as lines on the same axis: a dot at each category's centre (with its
    /// error bar), joined (`bench-irl`'s error against the number of demonstrations).
    pub lines: Vec<Series>,
    /// Reference lines.
    pub references: Vec<Reference>,
    /// A share line on its own right-hand 0-100% axis.
    pub share: Option<ShareLine>,
    /// A vertical cut between categories.
    pub cut: Option<Cut>,
    /// Categories drawn on a tinted background, with this legend text (e.g. the styles
    /// held out of the PCA).
    pub marked: Option<(Vec<usize>, String)>,
    /// The y axis range.
    pub y_range: (f64, f64),
    /// Format of the y tick labels.
    pub percent: bool,
}

const LEFT: i32 = 80;
const RIGHT: i32 = 20;
const RIGHT_AXIS: i32 = 70;
const BOTTOM: i32 = 64;
const HEIGHT: i32 = 360;
const MARK: RGBColor = RGBColor(255, 236, 200);

/// What a legend entry shows before its text.
enum Swatch {
    Box(RGBColor),
    Line(RGBColor, bool),
    Dots(RGBColor),
}

/// Draw a horizontal or vertical line, dashed or solid.
fn line<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    from: (i32, i32),
    to: (i32, i32),
    style: ShapeStyle,
    dashed: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    if !dashed {
        return root.draw(&PathElement::new(vec![from, to], style));
    }
    let len = (to.0 - from.0).abs().max((to.1 - from.1).abs()).max(1);
    let mut t = 0;
    while t < len {
        let u = (t + 6).min(len);
        let at = |k: i32| {
            (
                from.0 + (to.0 - from.0) * k / len,
                from.1 + (to.1 - from.1) * k / len,
            )
        };
        root.draw(&PathElement::new(vec![at(t), at(u)], style))?;
        t += 10;
    }
    Ok(())
}

/// A y axis title, written along the axis (rotated) with its centre at `(x, y)`.
/// A share `v` as a percentage for an axis whose ticks are `step` apart: whole percents
/// when the ticks are at least one percent apart, else as many decimals as make
/// neighbouring ticks read differently (a 3.3% axis in five steps: 0.0%, 0.7%, 1.3%, ...).
fn percent_label(v: f64, step: f64) -> String {
    let step = (100.0 * step).abs();
    let decimals = if step >= 1.0 || step == 0.0 || !step.is_finite() {
        0
    } else {
        // At most 6: a finer axis than a millionth of a percent is not drawn here.
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    };
    format!("{:.*}%", decimals, 100.0 * v)
}

fn axis_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    (x, y): (i32, i32),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = ("sans-serif", 12.0)
        .into_font()
        .transform(FontTransform::Rotate270)
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    root.draw(&Text::new(text.to_owned(), (x, y), style))
}

impl BarChart {
    fn right(&self) -> i32 {
        if self.share.is_some() {
            RIGHT_AXIS
        } else {
            RIGHT
        }
    }

    fn legend(&self) -> Vec<(Swatch, String)> {
        let mut items: Vec<(Swatch, String)> = self
            .series
            .iter()
            .map(|s| (Swatch::Box(s.colour), s.name.clone()))
            .chain(
                self.lines
                    .iter()
                    .map(|s| (Swatch::Dots(s.colour), s.name.clone())),
            )
            .collect();
        if let Some(share) = &self.share {
            items.push((Swatch::Dots(share.colour), share.name.clone()));
        }
        let share_refs = self.share.iter().flat_map(|s| &s.references);
        for r in self.references.iter().chain(share_refs) {
            items.push((Swatch::Line(r.colour, r.dashed), r.label.clone()));
        }
        if let Some(cut) = &self.cut {
            items.push((Swatch::Line(BLACK, true), cut.label.clone()));
        }
        if let Some((_, label)) = &self.marked {
            items.push((Swatch::Box(MARK), label.clone()));
        }
        items
    }

    /// The legend's entries placed in rows that fit `width`: `(x, row)` per entry.
    fn legend_layout(&self, width: i32) -> Vec<(i32, i32)> {
        let mut out = Vec::new();
        let (mut x, mut row) = (LEFT, 0);
        for (_, text) in self.legend() {
            let w = 26 + 7 * text.chars().count() as i32;
            if x > LEFT && x + w > width - RIGHT {
                x = LEFT;
                row += 1;
            }
            out.push((x, row));
            x += w;
        }
        out
    }

    fn top(&self, width: i32) -> i32 {
        let rows = self.legend_layout(width).last().map_or(0, |&(_, r)| r + 1);
        46 + 16 * rows
    }

    /// The width of one category: room for its bars (at least 30 px), widened so that the chart is as
    /// wide as its title (16 px text, about 8.5 px a character).
    fn per_group(&self) -> i32 {
        let groups = self.categories.len().max(1) as i32;
        let bars = (self.series.len() as i32 * 14 + 10).max(30);
        let title = 17 * self.title.chars().count() as i32 / 2 + RIGHT;
        bars.max((title - self.right()) / groups)
    }

    fn width(&self, per_group: i32) -> i32 {
        LEFT + self.right() + self.categories.len().max(1) as i32 * per_group
    }

    /// The chart as SVG text.
    ///
    /// # Errors
    /// [`DrawError::Svg`]: the SVG backend's error.
    pub fn to_svg(&self) -> Result<String, DrawError> {
        let per_group = self.per_group();
        let width = self.width(per_group);
        let top = self.top(width);
        let mut svg = String::new();
        {
            let root =
                SVGBackend::with_string(&mut svg, (width as u32, (top + HEIGHT + BOTTOM) as u32))
                    .into_drawing_area();
            self.draw(&root, per_group, width, top)?;
            root.present()?;
        }
        Ok(svg)
    }

    fn y(&self, value: f64, top: i32) -> i32 {
        let (lo, hi) = self.y_range;
        let f = ((value - lo) / (hi - lo)).clamp(0.0, 1.0);
        top + HEIGHT - (f * f64::from(HEIGHT)).round() as i32
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        per_group: i32,
        width: i32,
        top: i32,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let font = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
        root.fill(&WHITE)?;
        root.draw(&Text::new(self.title.clone(), (LEFT, 18), font(16.0)))?;
        let right = width - self.right();
        let bottom = top + HEIGHT;
        // Marked categories behind everything.
        if let Some((marked, _)) = &self.marked {
            for &g in marked {
                let x = LEFT + g as i32 * per_group;
                root.draw(&Rectangle::new(
                    [(x, top), (x + per_group, bottom)],
                    MARK.filled(),
                ))?;
            }
        }
        // Legend.
        for ((swatch, text), (x, row)) in self.legend().iter().zip(self.legend_layout(width)) {
            let y = 34 + 16 * row;
            match *swatch {
                Swatch::Box(c) => {
                    root.draw(&Rectangle::new([(x, y), (x + 12, y + 12)], c.filled()))?;
                }
                Swatch::Line(c, dashed) => {
                    line(root, (x, y + 6), (x + 18, y + 6), c.stroke_width(2), dashed)?;
                }
                Swatch::Dots(c) => {
                    line(root, (x, y + 6), (x + 18, y + 6), c.stroke_width(2), false)?;
                    root.draw(&Circle::new((x + 9, y + 6), 3, c.filled()))?;
                }
            }
            root.draw(&Text::new(text.clone(), (x + 22, y), font(12.0)))?;
        }
        // Axes and grid.
        let (lo, hi) = self.y_range;
        for i in 0..=5 {
            let v = lo + (hi - lo) * f64::from(i) / 5.0;
            let y = self.y(v, top);
            root.draw(&PathElement::new(
                vec![(LEFT, y), (right, y)],
                RGBColor(225, 225, 225),
            ))?;
            let label = if self.percent {
                percent_label(v, (hi - lo) / 5.0)
            } else {
                format!("{v:.2e}")
            };
            root.draw(&Text::new(label, (LEFT - 52, y - 6), font(11.0)))?;
        }
        axis_title(root, &self.y_label, (12, top + HEIGHT / 2))?;
        root.draw(&PathElement::new(
            vec![(LEFT, top), (LEFT, bottom), (right, bottom)],
            BLACK,
        ))?;
        // Bars.
        let base = self.y(lo.max(0.0).min(hi), top);
        for (g, name) in self.categories.iter().enumerate() {
            // The group's bars, centred in its width.
            let bars = self.series.len() as i32 * 14 - 2;
            let gx = LEFT + g as i32 * per_group + (per_group - bars) / 2;
            for (k, s) in self.series.iter().enumerate() {
                let Some(&v) = s.values.get(g) else { continue };
                let x0 = gx + k as i32 * 14;
                let y = self.y(v, top);
                root.draw(&Rectangle::new(
                    [(x0, y.min(base)), (x0 + 12, y.max(base))],
                    s.colour.filled(),
                ))?;
                if let Some(e) = s.errors.as_ref().and_then(|e| e.get(g)) {
                    let (a, b) = (self.y(v - e, top), self.y(v + e, top));
                    root.draw(&PathElement::new(vec![(x0 + 6, a), (x0 + 6, b)], BLACK))?;
                }
            }
            let centre = LEFT + g as i32 * per_group + per_group / 2;
            let style = font(11.0).pos(Pos::new(HPos::Center, VPos::Top));
            root.draw(&Text::new(name.clone(), (centre, bottom + 6), style))?;
        }
        if !self.x_label.is_empty() {
            let style = font(12.0).pos(Pos::new(HPos::Center, VPos::Top));
            let centre = (LEFT + right) / 2;
            root.draw(&Text::new(
                self.x_label.clone(),
                (centre, bottom + 30),
                style,
            ))?;
        }
        for s in &self.lines {
            let points: Vec<(i32, i32)> = s
                .values
                .iter()
                .enumerate()
                .map(|(g, &v)| (LEFT + g as i32 * per_group + per_group / 2, self.y(v, top)))
                .collect();
            root.draw(&PathElement::new(points.clone(), s.colour.stroke_width(2)))?;
            for (g, &p) in points.iter().enumerate() {
                root.draw(&Circle::new(p, 3, s.colour.filled()))?;
                if let Some((e, v)) = s
                    .errors
                    .as_ref()
                    .and_then(|e| e.get(g))
                    .zip(s.values.get(g))
                {
                    let (a, b) = (self.y(v - e, top), self.y(v + e, top));
                    root.draw(&PathElement::new(vec![(p.0, a), (p.0, b)], s.colour))?;
                }
            }
        }
        for r in &self.references {
            r.draw(root, self.y(r.value, top), right)?;
        }
        if let Some(cut) = &self.cut {
            let x = LEFT + cut.after as i32 * per_group;
            line(root, (x, top), (x, bottom), BLACK.stroke_width(1), true)?;
        }
        if let Some(share) = &self.share {
            self.draw_share(root, share, per_group, right, top)?;
        }
        Ok(())
    }

    /// The share line and its 0-100% axis on the right.
    fn draw_share<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        share: &ShareLine,
        per_group: i32,
        right: i32,
        top: i32,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let font = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
        let y_of = |v: f64| top + HEIGHT - (v.clamp(0.0, 1.0) * f64::from(HEIGHT)).round() as i32;
        root.draw(&PathElement::new(
            vec![(right, top), (right, top + HEIGHT)],
            BLACK,
        ))?;
        for i in 0..=5 {
            let v = f64::from(i) / 5.0;
            let y = y_of(v);
            root.draw(&PathElement::new(vec![(right, y), (right + 4, y)], BLACK))?;
            root.draw(&Text::new(
                format!("{:.0}%", 100.0 * v),
                (right + 6, y - 6),
                font(11.0),
            ))?;
        }
        axis_title(root, &share.name, (right + 52, top + HEIGHT / 2))?;
        for r in &share.references {
            r.draw(root, y_of(r.value), right)?;
        }
        let points: Vec<(i32, i32)> = share
            .values
            .iter()
            .enumerate()
            .map(|(g, &v)| (LEFT + g as i32 * per_group + per_group / 2, y_of(v)))
            .collect();
        root.draw(&PathElement::new(
            points.clone(),
            share.colour.stroke_width(2),
        ))?;
        for p in points {
            root.draw(&Circle::new(p, 3, share.colour.filled()))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// plotters' errors are held as they are, and print as plotters prints them.
    #[test]
    fn percent_ticks_read_differently_on_a_fine_axis() {
        let labels = |hi: f64| {
            (0..=5)
                .map(|i| super::percent_label(hi * f64::from(i) / 5.0, hi / 5.0))
                .collect::<Vec<_>>()
        };
        assert_eq!(labels(0.25), ["0%", "5%", "10%", "15%", "20%", "25%"]);
        assert_eq!(
            labels(0.033),
            ["0.0%", "0.7%", "1.3%", "2.0%", "2.6%", "3.3%"]
        );
        assert_eq!(labels(0.0005)[1], "0.01%");
    }

    #[test]
    fn draw_errors_hold_plotters_error() {
        let e = DrawError::GifFile(BitMapError::InvalidBuffer);
        assert!(
            matches!(e, DrawError::GifFile(BitMapError::InvalidBuffer)),
            "{e:?}"
        );
        assert_eq!(e.to_string(), "InvalidBuffer");
        let e = DrawError::from(DrawingAreaErrorKind::<std::io::Error>::LayoutError);
        assert!(
            matches!(e, DrawError::Svg(DrawingAreaErrorKind::LayoutError)),
            "{e:?}"
        );
        assert_eq!(e.to_string(), "Bad layout");
        let e = DrawError::Gif(DrawingAreaErrorKind::SharingError);
        assert!(matches!(e, DrawError::Gif(_)), "{e:?}");
        assert_eq!(e.to_string(), "Multiple backend operation in progress");
    }

    #[test]
    fn bar_chart_draws_one_bar_per_value_and_the_labels() {
        let chart = BarChart {
            title: "t".into(),
            y_label: "similarity".into(),
            categories: vec!["LN".into(), "MN".into(), "RN".into()],
            series: vec![
                Series {
                    name: "original".into(),
                    colour: RGBColor(1, 2, 3),
                    values: vec![0.5, 0.6, 0.7],
                    errors: None,
                },
                Series {
                    name: "modified".into(),
                    colour: RGBColor(4, 5, 6),
                    values: vec![0.8, 0.9, 1.0],
                    errors: Some(vec![0.01; 3]),
                },
            ],
            lines: vec![Series {
                name: "a line".into(),
                colour: RGBColor(7, 8, 9),
                values: vec![0.2, 0.3, 0.4],
                errors: Some(vec![0.05; 3]),
            }],
            references: vec![Reference {
                label: "paper".into(),
                value: 0.76,
                colour: RED,
                dashed: false,
            }],
            x_label: "style".into(),
            share: None,
            cut: None,
            marked: None,
            y_range: (0.0, 1.0),
            percent: true,
        };
        let svg = chart.to_svg().unwrap();
        assert!(svg.starts_with("<svg"));
        // Three bars per series plus the legend swatch.
        assert_eq!(svg.matches("fill=\"#010203\"").count(), 4, "{svg}");
        assert_eq!(svg.matches("fill=\"#040506\"").count(), 4);
        // The line: a dot per category plus the legend's, the joined path, its legend
        // line and three error bars drawn in its colour.
        assert_eq!(svg.matches("fill=\"#070809\"").count(), 4, "{svg}");
        assert_eq!(svg.matches("stroke=\"#070809\"").count(), 5, "{svg}");
        for label in [
            "LN", "MN", "RN", "original", "modified", "a line", "paper", "100%",
        ] {
            assert!(svg.contains(&format!(">\n{label}\n</text>")), "{label}");
        }
    }

    #[test]
    fn share_axis_cut_marks_and_axis_titles_are_drawn() {
        let chart = BarChart {
            title: "Fig".into(),
            y_label: "eigenvalue".into(),
            x_label: "principal component".into(),
            categories: vec!["1".into(), "2".into(), "3".into()],
            series: vec![Series {
                name: "ev".into(),
                colour: RGBColor(1, 2, 3),
                values: vec![3.0, 2.0, 1.0],
                errors: None,
            }],
            lines: Vec::new(),
            references: vec![Reference {
                label: "mean".into(),
                value: 2.0,
                colour: RGBColor(7, 8, 9),
                dashed: true,
            }],
            share: Some(ShareLine {
                name: "cumulative share".into(),
                colour: RGBColor(4, 5, 6),
                values: vec![0.5, 0.83, 1.0],
                references: vec![Reference {
                    label: "99.9% of the sum".into(),
                    value: 0.999,
                    colour: RGBColor(4, 5, 6),
                    dashed: true,
                }],
            }),
            cut: Some(Cut {
                after: 2,
                label: "cut-off: d = 2".into(),
            }),
            marked: Some((vec![2], "held out".into())),
            y_range: (0.0, 3.0),
            percent: false,
        };
        let svg = chart.to_svg().unwrap();
        for label in [
            "principal component",
            "eigenvalue",
            "cumulative share",
            "99.9% of the sum",
            "cut-off: d = 2",
            "held out",
            "100%",
            "0%",
        ] {
            assert!(svg.contains(&format!(">\n{label}\n</text>")), "{label}");
        }
        // The axis titles are rotated; three share dots plus the legend's.
        assert!(svg.contains("rotate(270"), "{svg}");
        assert_eq!(svg.matches("<circle").count(), 4);
    }
}
