//! Time-space strips of drives, drawn with plotters as SVG (or GIF, without text).
//!
//! A strip lays a drive out with time running left to right and the five lanes across,
//! lane 0 (left shoulder) at the top and lane 4 (right shoulder) at the bottom, as seen
//! from above by someone driving to the right. The shoulders are shaded green; in each
//! road lane the closest car ahead is a grey band that darkens as the ego closes in and
//! is black where the car is level with the ego; the ego's path is a line through the
//! lane it is in at every step, and a red dot marks every collision after the start. Long drives wrap into
//! rows of [`ROW_STEPS`] steps (30 s); with a second drive, each row shows both, one under
//! the other, on the same time axis.
//!
//! ```
//! use hwirl::core::style::Style;
//! use hwirl::demo::{drive, DriveConfig};
//! use hwirl::report::strip::{strip_svg, Strip};
//!
//! let run = drive(&Style::LM3, &DriveConfig::new(600, 7));
//! let svg = strip_svg(Strip::new("LM3", &run.trajectory), None).unwrap();
//! assert!(svg.starts_with("<svg") && svg.contains("LM3"));
//! ```
//!
//! Plotters is built without font support, so nothing here needs system fonts: SVG text
//! is written as `<text>` for the viewer to lay out, and GIFs carry no text at all.

use std::path::{Path, PathBuf};

use hwirl_core::highway::{ARRIVAL, Lane, RoadLane};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::demo::drive::Step;
use crate::demo::side_by_side::Agreement;
use crate::io::files::{temp_file_beside, write_atomically};
use crate::report::chart::DrawError;

/// Steps per row of a strip: 300 steps, 30 simulated seconds at 10 Hz.
pub const ROW_STEPS: usize = 300;
/// Width of one step, in pixels.
const STEP_PX: i32 = 4;
/// Height of one lane band, in pixels.
const LANE_PX: i32 = 12;
/// Left margin (driver names and lane numbers).
const LEFT: i32 = 120;
const RIGHT: i32 = 16;
/// Gap between the two drives of a row, and the time axis under a row.
const DRIVE_GAP: i32 = 4;
const AXIS: i32 = 22;

/// Colour of the primary and secondary ego paths.
const EGO_COLOURS: [RGBColor; 2] = [RGBColor(0x1f, 0x5f, 0xbf), RGBColor(0x8e, 0x24, 0xaa)];
const COLLISION: RGBColor = RGBColor(0xe0, 0x10, 0x10);
const SHOULDER: RGBColor = RGBColor(0xd4, 0xe4, 0xc0);
const ROAD: RGBColor = RGBColor(0xf6, 0xf6, 0xf6);

/// One drive to draw: a name for the labels and its trajectory.
#[derive(Debug, Clone, Copy)]
pub struct Strip<'a> {
    /// The driver's name (a style, a file name, "me", ...).
    pub name: &'a str,
    /// The drive, `t = 0, 1, ...`.
    pub trajectory: &'a [Step],
}

impl<'a> Strip<'a> {
    /// A strip of `trajectory` labelled `name`.
    pub fn new(name: &'a str, trajectory: &'a [Step]) -> Strip<'a> {
        Strip { name, trajectory }
    }

    /// Collisions after the start, as [`DriveSummary`](hwirl_core::simulator::DriveSummary)
    /// counts them (the ego did not choose its start state).
    fn collisions(&self) -> usize {
        self.trajectory.iter().filter(|s| is_marked(s)).count()
    }

    fn off_road(&self) -> f64 {
        let off = self
            .trajectory
            .iter()
            .filter(|s| s.state.is_off_road())
            .count();
        off as f64 / self.trajectory.len().max(1) as f64
    }
}

/// The picture formats `render_strip` writes, chosen by the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.svg`, with labels.
    Svg,
    /// `.gif`, a single frame without text (no fonts are linked).
    Gif,
}

impl Format {
    /// The format for `path`'s extension (case-insensitive), or `None`.
    pub fn for_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "svg" => Some(Format::Svg),
            "gif" => Some(Format::Gif),
            _ => None,
        }
    }
}

/// Why a strip was not written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// The output's extension is neither `.svg` nor `.gif`.
    #[error("{}: unknown picture format (expected a .svg or .gif file name)", .0.display())]
    Format(PathBuf),
    /// A drive to draw has no steps.
    #[error("drive `{0}` has no steps to draw")]
    Empty(String),
    /// The picture would be too large for the format.
    #[error("{}: a {height} px high picture is too large for GIF (at most 65535 px): use .svg or fewer steps", path.display())]
    TooLarge {
        /// The output.
        path: PathBuf,
        /// The height it would have.
        height: u32,
    },
    /// Drawing failed.
    #[error("{}: cannot draw: {source}", path.display())]
    Draw {
        /// The output.
        path: PathBuf,
        /// What plotters reported.
        source: DrawError,
    },
    /// Writing the file failed.
    #[error("cannot write {}: {error}", path.display())]
    Io {
        /// The output.
        path: PathBuf,
        /// The I/O error (part of the message, so not also a `source`).
        error: std::io::Error,
    },
}

/// Pixel geometry of a picture of `drives` drives over `steps` steps.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    drives: usize,
    steps: usize,
    header: i32,
}

impl Geometry {
    fn rows(&self) -> usize {
        self.steps.div_ceil(ROW_STEPS).max(1)
    }
    fn strip_height() -> i32 {
        5 * LANE_PX
    }
    fn row_height(&self) -> i32 {
        self.drives as i32 * (Self::strip_height() + DRIVE_GAP) + AXIS
    }
    fn size(&self) -> (u32, u32) {
        let w = LEFT + self.steps.min(ROW_STEPS) as i32 * STEP_PX + RIGHT;
        let h = self.header + self.rows() as i32 * self.row_height() + 8;
        (w.max(640) as u32, h as u32)
    }
    /// Top of drive `drive`'s strip in row `row`.
    fn strip_top(&self, row: usize, drive: usize) -> i32 {
        self.header
            + row as i32 * self.row_height()
            + drive as i32 * (Self::strip_height() + DRIVE_GAP)
    }
    /// Left edge of step `t` (within its row).
    fn x(t: usize) -> i32 {
        LEFT + (t % ROW_STEPS) as i32 * STEP_PX
    }
    fn lane_top(top: i32, lane: Lane) -> i32 {
        top + i32::from(lane.index()) * LANE_PX
    }
}

/// Whether step `s` gets a collision mark: a collision after the start.
fn is_marked(s: &Step) -> bool {
    s.t > 0 && s.state.is_collision()
}

/// Grey of a car at distance `d` (1..=8): lighter far away, darker close; black level.
fn car_colour(d: u8) -> RGBColor {
    if d == 0 {
        return RGBColor(0x10, 0x10, 0x10);
    }
    let g = 75 + 20 * (d.saturating_sub(1));
    RGBColor(g, g, g)
}

/// Draw the picture on any plotters backend; `labels` adds the text (SVG only).
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    geometry: Geometry,
    strips: &[Strip<'_>],
    labels: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let font = |size: f64| ("sans-serif", size).into_font().color(&BLACK);
    if labels {
        let names: Vec<&str> = strips.iter().map(|s| s.name).collect();
        let title = format!(
            "hwirl · {} · {} steps ({:.1} s)",
            names.join(" vs "),
            geometry.steps,
            geometry.steps as f64 / 10.0
        );
        root.draw(&Text::new(title, (8, 16), font(15.0)))?;
        let mut facts: Vec<String> = strips
            .iter()
            .map(|s| {
                format!(
                    "{}: {} collisions, off-road {:.1}%",
                    s.name,
                    s.collisions(),
                    100.0 * s.off_road()
                )
            })
            .collect();
        if let [a, b] = strips {
            let mut agreement = Agreement::default();
            for (x, y) in a.trajectory.iter().zip(b.trajectory) {
                agreement.record(x.action, y.action);
            }
            facts.push(format!("same action {agreement}"));
        }
        root.draw(&Text::new(facts.join("   |   "), (8, 34), font(12.0)))?;
        let key = "time runs right, lanes 0-4 top to bottom; green: off-road; grey: car ahead \
                   (darker = closer, black = level); line: ego path; red dot: collision";
        root.draw(&Text::new(key, (8, 50), font(11.0)))?;
    }
    for row in 0..geometry.rows() {
        let first = row * ROW_STEPS;
        let last = ((row + 1) * ROW_STEPS).min(geometry.steps);
        for (i, strip) in strips.iter().enumerate() {
            let top = geometry.strip_top(row, i);
            draw_strip(root, top, strip, first, last, EGO_COLOURS[i % 2])?;
            if labels {
                let y = top + Geometry::strip_height() / 2 - 6;
                let name: String = strip.name.chars().take(16).collect();
                root.draw(&Text::new(name, (4, y), font(11.0)))?;
                for lane in Lane::ALL {
                    let y = Geometry::lane_top(top, lane) + 1;
                    root.draw(&Text::new(lane.to_string(), (LEFT - 12, y), font(9.0)))?;
                }
            }
        }
        // Time axis: a tick every 5 s, labelled every 10 s.
        let axis_y = geometry.strip_top(row, strips.len()) - DRIVE_GAP + 2;
        for t in (first..=last).filter(|t| t % 50 == 0) {
            let x = if t == last && t % ROW_STEPS == 0 && t > first {
                LEFT + ROW_STEPS as i32 * STEP_PX
            } else {
                Geometry::x(t)
            };
            root.draw(&PathElement::new(vec![(x, axis_y), (x, axis_y + 4)], BLACK))?;
            if labels && t % 100 == 0 {
                let label = format!("{} s", t / 10);
                root.draw(&Text::new(label, (x - 8, axis_y + 6), font(10.0)))?;
            }
        }
    }
    Ok(())
}

/// Steps `first..last` of one drive as one strip whose top is at `top`.
fn draw_strip<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    top: i32,
    strip: &Strip<'_>,
    first: usize,
    last: usize,
    ego: RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let steps = strip
        .trajectory
        .get(first..last.min(strip.trajectory.len()));
    let steps = steps.unwrap_or_default();
    let Some(end) = steps.last().map(|s| s.t as usize + 1) else {
        return Ok(());
    };
    let x_end = Geometry::x(end - 1) + STEP_PX;
    for lane in Lane::ALL {
        let y = Geometry::lane_top(top, lane);
        let fill = if lane.is_off_road() { SHOULDER } else { ROAD };
        root.draw(&Rectangle::new(
            [(LEFT, y), (x_end, y + LANE_PX)],
            fill.filled(),
        ))?;
    }
    // Cars: one rectangle per run of equal distance, so a strip stays small.
    for k in RoadLane::ALL {
        let y = Geometry::lane_top(top, k.lane());
        let mut run_start = 0;
        for i in 1..=steps.len() {
            let d = |j: usize| steps.get(j).map(|s| s.state.distance(k));
            if i < steps.len() && d(i) == d(run_start) {
                continue;
            }
            if let Some(dist) = d(run_start).filter(|&dist| dist <= ARRIVAL) {
                let x0 = Geometry::x(first + run_start);
                let x1 = Geometry::x(first + i - 1) + STEP_PX;
                root.draw(&Rectangle::new(
                    [(x0, y + 2), (x1, y + LANE_PX - 2)],
                    car_colour(dist).filled(),
                ))?;
            }
            run_start = i;
        }
    }
    // Lane boundaries: the road edges darker than the lane markings.
    for b in 1..5 {
        let y = top + b * LANE_PX;
        let colour = if b == 1 || b == 4 {
            RGBColor(0x80, 0x80, 0x80)
        } else {
            RGBColor(0xc8, 0xc8, 0xc8)
        };
        root.draw(&PathElement::new(vec![(LEFT, y), (x_end, y)], colour))?;
    }
    let centre = |s: &Step| {
        let x = Geometry::x(s.t as usize) + STEP_PX / 2;
        (x, Geometry::lane_top(top, s.state.lane()) + LANE_PX / 2)
    };
    let path: Vec<(i32, i32)> = steps.iter().map(centre).collect();
    root.draw(&PathElement::new(path, ego.stroke_width(2)))?;
    for s in steps.iter().filter(|s| is_marked(s)) {
        root.draw(&Circle::new(centre(s), 4, COLLISION.filled()))?;
    }
    Ok(())
}

fn strips_of<'a>(primary: Strip<'a>, secondary: Option<Strip<'a>>) -> Vec<Strip<'a>> {
    let mut strips = vec![primary];
    strips.extend(secondary);
    strips
}

fn geometry(strips: &[Strip<'_>], labels: bool) -> Result<Geometry, RenderError> {
    if let Some(empty) = strips.iter().find(|s| s.trajectory.is_empty()) {
        return Err(RenderError::Empty(empty.name.to_owned()));
    }
    let steps = strips.iter().map(|s| s.trajectory.len()).max().unwrap_or(0);
    Ok(Geometry {
        drives: strips.len(),
        steps,
        header: if labels { 62 } else { 8 },
    })
}

/// The SVG text of the strip of `primary` (and `secondary` under it, on the same time
/// axis).
///
/// # Errors
/// [`RenderError::Empty`] when a drive has no steps.
pub fn strip_svg(primary: Strip<'_>, secondary: Option<Strip<'_>>) -> Result<String, RenderError> {
    let strips = strips_of(primary, secondary);
    let geometry = geometry(&strips, true)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, geometry.size()).into_drawing_area();
        draw(&root, geometry, &strips, true)
            .and_then(|()| root.present())
            .map_err(|e| RenderError::Draw {
                path: PathBuf::from("<svg>"),
                source: e.into(),
            })?;
    }
    Ok(svg)
}

/// Write the strip of `primary` (and `secondary` under it) to `path`, atomically, as SVG or
/// GIF by the extension. This is what `hwirl render` writes; `hwirl reproduce` calls it
/// once per style with the style's drive and its learned policy's drive.
///
/// # Errors
/// An unknown extension, an empty drive, a GIF too large, or a failure to draw or write.
pub fn render_strip(
    primary: Strip<'_>,
    secondary: Option<Strip<'_>>,
    path: &Path,
) -> Result<(), RenderError> {
    let io = |error| RenderError::Io {
        path: path.to_path_buf(),
        error,
    };
    match Format::for_path(path).ok_or_else(|| RenderError::Format(path.to_path_buf()))? {
        Format::Svg => {
            let svg = strip_svg(primary, secondary).map_err(|e| match e {
                RenderError::Draw { source, .. } => RenderError::Draw {
                    path: path.to_path_buf(),
                    source,
                },
                other => other,
            })?;
            write_atomically(path, |w| w.write_all(svg.as_bytes())).map_err(io)
        }
        Format::Gif => {
            let strips = strips_of(primary, secondary);
            let geometry = geometry(&strips, false)?;
            let (w, h) = geometry.size();
            if w > u32::from(u16::MAX) || h > u32::from(u16::MAX) {
                return Err(RenderError::TooLarge {
                    path: path.to_path_buf(),
                    height: h,
                });
            }
            write_gif(path, geometry, &strips)
        }
    }
}

/// The GIF backend writes to a path, so it writes a temporary file beside `path` that is
/// renamed over it only once complete.
fn write_gif(path: &Path, geometry: Geometry, strips: &[Strip<'_>]) -> Result<(), RenderError> {
    let io = |error| RenderError::Io {
        path: path.to_path_buf(),
        error,
    };
    // Beside `path`, with the umask's permissions like every other output.
    let tmp = temp_file_beside(path).map_err(io)?;
    let draw_error = |e: DrawError| RenderError::Draw {
        path: path.to_path_buf(),
        source: e,
    };
    {
        let backend = BitMapBackend::gif(tmp.path(), geometry.size(), 100)
            .map_err(|e| draw_error(DrawError::GifFile(e)))?;
        let root = backend.into_drawing_area();
        draw(&root, geometry, strips, false)
            .and_then(|()| root.present())
            .map_err(|e| draw_error(DrawError::Gif(e)))?;
        // Dropping the backend finishes the GIF (its trailer) before the rename.
    }
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::drive::{DriveConfig, drive};
    use hwirl_core::style::Style;

    fn run(style: Style, steps: u32, seed: u64) -> Vec<Step> {
        drive(
            &style,
            &DriveConfig {
                steps,
                seed,
                ..DriveConfig::default()
            },
        )
        .trajectory
    }

    #[test]
    fn a_draw_error_names_the_file_and_holds_plotters_error() {
        let e = RenderError::Draw {
            path: PathBuf::from("out/ln.gif"),
            source: DrawingAreaErrorKind::<std::io::Error>::LayoutError.into(),
        };
        assert_eq!(e.to_string(), "out/ln.gif: cannot draw: Bad layout");
        let source = std::error::Error::source(&e).expect("plotters' error is the source");
        assert_eq!(source.to_string(), "Bad layout");
    }

    /// The `points` of every polyline drawn in `colour`.
    fn polylines(svg: &str, colour: RGBColor) -> Vec<Vec<(f64, f64)>> {
        let stroke = format!(
            "stroke=\"#{:02X}{:02X}{:02X}\"",
            colour.0, colour.1, colour.2
        );
        svg.split("<polyline")
            .skip(1)
            .filter(|el| el.split("/>").next().is_some_and(|e| e.contains(&stroke)))
            .map(|el| {
                let pts = el
                    .split("points=\"")
                    .nth(1)
                    .unwrap()
                    .split('"')
                    .next()
                    .unwrap();
                pts.split_whitespace()
                    .map(|p| {
                        let (x, y) = p.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect()
            })
            .collect()
    }

    fn count(svg: &str, needle: &str) -> usize {
        svg.matches(needle).count()
    }

    #[test]
    fn svg_strip_has_one_ego_point_per_step_and_a_band_per_lane_and_row() {
        let steps = run(Style::LM3, 700, 7);
        let svg = strip_svg(Strip::new("LM3", &steps), None).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        let paths = polylines(&svg, EGO_COLOURS[0]);
        assert_eq!(paths.len(), 3, "700 steps wrap into 3 rows");
        assert_eq!(paths.iter().map(Vec::len).sum::<usize>(), 700);
        // The ego's height follows its lane, one band (12 px) per lane, and its x one
        // step (4 px) per step.
        let (x0, y0) = paths[0][0];
        let base = y0 - 12.0 * f64::from(steps[0].state.lane().index());
        for (i, &(x, y)) in paths[0].iter().enumerate() {
            assert_eq!(
                y,
                base + 12.0 * f64::from(steps[i].state.lane().index()),
                "step {i}"
            );
            assert_eq!(x, x0 + 4.0 * i as f64);
        }
        // 2 shoulders per strip row, filled with the shoulder colour.
        let shoulder = format!(
            "fill=\"#{:02X}{:02X}{:02X}\"",
            SHOULDER.0, SHOULDER.1, SHOULDER.2
        );
        assert_eq!(count(&svg, &shoulder), 2 * 3);
        assert!(svg.contains("LM3: 0 collisions"));
    }

    #[test]
    fn collisions_are_marked_and_a_second_drive_gets_its_own_path() {
        let la = run(Style::LA, 300, 2); // LA hits every car that comes level in lane 1
        let ln = run(Style::LN, 300, 2);
        let crashes = la
            .iter()
            .filter(|s| s.t > 0 && s.state.is_collision())
            .count();
        assert!(crashes > 0);
        let svg = strip_svg(Strip::new("LA", &la), Some(Strip::new("LN", &ln))).unwrap();
        let red = format!(
            "fill=\"#{:02X}{:02X}{:02X}\"",
            COLLISION.0, COLLISION.1, COLLISION.2
        );
        assert_eq!(count(&svg, "<circle"), crashes);
        assert_eq!(count(&svg, &red), crashes);
        let second = polylines(&svg, EGO_COLOURS[1]);
        assert_eq!(second.len(), 1);
        assert_eq!(second[0].len(), 300);
        let first = polylines(&svg, EGO_COLOURS[0]);
        assert!(
            first[0][0].1 < second[0][0].1,
            "the second drive is drawn under the first"
        );
        assert!(svg.contains("LA vs LN") && svg.contains("same action"));
    }

    #[test]
    fn render_writes_svg_and_gif_and_refuses_other_names() {
        let steps = run(Style::MM2, 120, 1);
        let dir = tempfile::tempdir().unwrap();
        let svg = dir.path().join("out/drive.svg");
        render_strip(Strip::new("MM2", &steps), None, &svg).unwrap();
        assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
        let gif = dir.path().join("drive.GIF");
        render_strip(Strip::new("MM2", &steps), None, &gif).unwrap();
        let bytes = std::fs::read(&gif).unwrap();
        assert!(bytes.starts_with(b"GIF89a"));
        assert_eq!(bytes.last(), Some(&0x3b), "a GIF ends with its trailer");
        let png = dir.path().join("drive.png");
        let err = render_strip(Strip::new("MM2", &steps), None, &png).unwrap_err();
        assert!(
            err.to_string()
                .ends_with("unknown picture format (expected a .svg or .gif file name)")
        );
        assert!(!png.exists());
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".hwirl-"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }

    #[test]
    fn an_empty_drive_is_refused() {
        let err = strip_svg(Strip::new("me", &[]), None).unwrap_err();
        assert_eq!(err.to_string(), "drive `me` has no steps to draw");
    }
}
