//! The reader of vehicle logs: one CSV file checked row by row into tracks and episodes
//! (the format is in the module docs of [`crate::vehicle_log`]).

use std::collections::HashSet;
use std::path::Path;

use hwirl_core::highway::{PerRoadLane, RoadLane};

use crate::io::budget::MAX_EPISODES;
use crate::io::files::{CsvFile, InputError, Row};

/// The columns of a log, in order; `driver` may follow as the last one.
pub const LOG_COLUMNS: [&str; 10] = [
    "track", "t", "lane", "speed", "gap1", "rel1", "gap2", "rel2", "gap3", "rel3",
];

/// The optional last column: the driver type's name.
pub const DRIVER_COLUMN: &str = "driver";

/// How far (relative to the step) a time may be off the recording's grid of steps.
pub const STEP_TOLERANCE: f64 = 1e-6;

/// How many rows are checked between two calls of the progress callback.
const PROGRESS_EVERY: usize = 1 << 16;

/// One row of a log as the quantizer needs it: when, in which road lane, which gaps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogRow {
    /// Seconds since the recording began.
    pub t: f64,
    /// The vehicle's road lane.
    pub lane: RoadLane,
    /// The gap in metres to the closest vehicle ahead in road lanes 1, 2, 3 (`None`: none
    /// within the recorder's range).
    pub gaps: PerRoadLane<Option<f32>>,
}

/// A run of one track's rows one recording step apart: what becomes one episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EpisodeSpan {
    /// The track (vehicle) it is part of.
    pub track: u64,
    /// Its first row's index in [`VehicleLog::rows`].
    pub first: usize,
    /// Its number of rows (at least 1).
    pub len: usize,
    /// The index of its driver's name in [`VehicleLog::drivers`], if the log names drivers.
    pub driver: Option<usize>,
}

/// A vehicle log, read and checked: its rows in file order and the episodes they form.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleLog {
    /// Every data row, in the file's order.
    pub rows: Vec<LogRow>,
    /// The episodes: each track's runs of rows one step apart, in the file's order.
    pub episodes: Vec<EpisodeSpan>,
    /// The number of distinct tracks.
    pub tracks: usize,
    /// The recording step in seconds (inferred: the smallest time difference between two
    /// rows of one track); `None` when no track has two rows.
    pub step_s: Option<f64>,
    /// The driver names the log's `driver` column holds, in order of first appearance;
    /// `None` without the column.
    pub drivers: Option<Vec<String>>,
}

impl VehicleLog {
    /// The rows of episode `e`.
    pub fn episode_rows(&self, e: &EpisodeSpan) -> &[LogRow] {
        self.rows.get(e.first..e.first + e.len).unwrap_or(&[])
    }
}

/// One row's fields before the tracks are cut into episodes.
struct Parsed {
    track: u64,
    row: LogRow,
    driver: Option<usize>,
}

/// Read and check the vehicle log at `path` (module docs of [`crate::vehicle_log`]).
/// `progress(done, total)` is called as rows are checked.
///
/// # Errors
/// The file is missing, too large, or breaks a rule of the format: the error names the
/// file, the line and what is wrong.
pub fn read_log(path: &Path, progress: &dyn Fn(u64, u64)) -> Result<VehicleLog, InputError> {
    let csv = CsvFile::read(path)?;
    parse_log(&csv, progress)
}

/// [`read_log`] of a CSV file already read.
///
/// # Errors
/// As [`read_log`].
pub fn parse_log(csv: &CsvFile, progress: &dyn Fn(u64, u64)) -> Result<VehicleLog, InputError> {
    let has_driver = check_header(csv)?;
    let total = csv.len() as u64;
    let mut parsed = Vec::with_capacity(csv.len());
    let mut names: Vec<String> = Vec::new();
    let mut name_index = std::collections::HashMap::new();
    for (i, row) in csv.rows().enumerate() {
        if i % PROGRESS_EVERY == 0 {
            progress(i as u64, total);
        }
        let driver = if has_driver {
            let name = row.text(10);
            if name.is_empty() {
                return Err(row.error("field `driver`: empty (name the driver type, e.g. IDMVehicle, or leave the column out)"));
            }
            let next = names.len();
            let index = *name_index.entry(name.to_owned()).or_insert(next);
            if index == next {
                names.push(name.to_owned());
            }
            Some(index)
        } else {
            None
        };
        parsed.push(Parsed {
            track: row.integer(0)?,
            row: parse_row(&row)?,
            driver,
        });
    }
    progress(total, total);
    if parsed.is_empty() {
        return Err(InputError::whole(csv.path(), "no rows (only a header)"));
    }
    let step_s = infer_step(&parsed);
    let episodes = cut_episodes(csv, &parsed, step_s, &names)?;
    let tracks = episodes
        .iter()
        .map(|e| e.track)
        .collect::<HashSet<_>>()
        .len();
    Ok(VehicleLog {
        rows: parsed.into_iter().map(|p| p.row).collect(),
        episodes,
        tracks,
        step_s,
        drivers: has_driver.then_some(names),
    })
}

/// Whether the header is the log's, with (`true`) or without the `driver` column.
fn check_header(csv: &CsvFile) -> Result<bool, InputError> {
    let header: Vec<&str> = csv.header().iter().map(String::as_str).collect();
    if header == LOG_COLUMNS {
        return Ok(false);
    }
    if header.len() == LOG_COLUMNS.len() + 1
        && header[..LOG_COLUMNS.len()] == LOG_COLUMNS
        && header[LOG_COLUMNS.len()] == DRIVER_COLUMN
    {
        return Ok(true);
    }
    Err(InputError::at(
        csv.path(),
        1,
        format!(
            "wrong header: expected `{}` (optionally `,{DRIVER_COLUMN}` last), found `{}`",
            LOG_COLUMNS.join(","),
            header.join(",")
        ),
    ))
}

/// The time, lane and gaps of one row, checked.
fn parse_row(row: &Row<'_>) -> Result<LogRow, InputError> {
    let t = row.number(1)?;
    if t < 0.0 {
        return Err(row.error(format!(
            "field `t`: {t} is negative (seconds since the recording began)"
        )));
    }
    let lane = match row.text(2) {
        "1" => RoadLane::Left,
        "2" => RoadLane::Middle,
        "3" => RoadLane::Right,
        other => {
            return Err(row.error(format!(
                "field `lane`: expected a road lane 1, 2 or 3 (1 = the leftmost; highway-env's lane 0 is 1), found `{other}`"
            )));
        }
    };
    row.number(3)?;
    let mut gaps = [None; 3];
    for (k, gap) in gaps.iter_mut().enumerate() {
        let (g, r) = (4 + 2 * k, 5 + 2 * k);
        match (row.text(g).is_empty(), row.text(r).is_empty()) {
            (true, true) => {}
            (false, false) => {
                *gap = Some(row.number(g)? as f32);
                row.number(r)?;
            }
            (true, false) => {
                return Err(row.error(format!(
                    "field `rel{}`: a relative speed without a gap (`gap{}` is empty: no vehicle ahead)",
                    k + 1,
                    k + 1
                )));
            }
            (false, true) => {
                return Err(row.error(format!(
                    "field `rel{}`: empty, but `gap{}` names a vehicle ahead (give its relative speed)",
                    k + 1,
                    k + 1
                )));
            }
        }
    }
    Ok(LogRow { t, lane, gaps })
}

/// The smallest positive time difference between consecutive rows of one track.
fn infer_step(parsed: &[Parsed]) -> Option<f64> {
    parsed
        .windows(2)
        .filter(|w| w[0].track == w[1].track)
        .map(|w| w[1].row.t - w[0].row.t)
        .filter(|dt| *dt > 0.0)
        .min_by(f64::total_cmp)
}

/// A step in seconds for a message: rounded to the microsecond, so that the float noise
/// of an inferred step (0.09999999999999787) reads as the step (0.1).
pub fn step_text(step_s: f64) -> String {
    format!("{}", (step_s * 1e6).round() / 1e6)
}

/// The number of steps `dt` spans, if it is within [`STEP_TOLERANCE`] of a whole number.
fn whole_steps(dt: f64, step: f64) -> Option<f64> {
    let k = (dt / step).round();
    ((dt - k * step).abs() <= STEP_TOLERANCE * step).then_some(k)
}

/// Cut the rows into episodes: a new track, or a gap of missing steps within one, starts
/// one; a track that comes back, time that does not go forward, a time off the grid and a
/// driver that changes within a track are refused.
fn cut_episodes(
    csv: &CsvFile,
    parsed: &[Parsed],
    step_s: Option<f64>,
    names: &[String],
) -> Result<Vec<EpisodeSpan>, InputError> {
    let mut episodes: Vec<EpisodeSpan> = Vec::new();
    let mut seen = HashSet::new();
    let t0 = parsed.first().map_or(0.0, |p| p.row.t);
    for (i, (p, row)) in parsed.iter().zip(csv.rows()).enumerate() {
        if let Some(step) = step_s
            && whole_steps(p.row.t - t0, step).is_none()
        {
            return Err(row.error(format!(
                "field `t`: {} s is off the recording's grid of {} s steps (more than {STEP_TOLERANCE} of a step from one)",
                p.row.t,
                step_text(step)
            )));
        }
        let new_episode = match episodes.last_mut() {
            Some(e) if e.track == p.track => {
                let before = &parsed[i - 1];
                if before.driver != p.driver {
                    let name =
                        |d: Option<usize>| d.and_then(|d| names.get(d)).map_or("", String::as_str);
                    return Err(row.error(format!(
                        "field `driver`: track {} changes driver from `{}` to `{}` (a track is one vehicle, one driver type)",
                        p.track,
                        name(before.driver),
                        name(p.driver)
                    )));
                }
                let dt = p.row.t - before.row.t;
                if dt <= 0.0 {
                    return Err(row.error(format!(
                        "field `t`: {} s is not after the track's previous row ({} s): a track's rows are in increasing t",
                        p.row.t, before.row.t
                    )));
                }
                // A step of `step_s` continues the episode; more (missing steps) starts a
                // new one. `dt` is on the grid (checked above), so it is a whole number of
                // steps, at least one (the step is the smallest difference).
                let steps = step_s.and_then(|s| whole_steps(dt, s)).unwrap_or(1.0);
                if steps <= 1.0 {
                    e.len += 1;
                    false
                } else {
                    true
                }
            }
            _ => {
                if !seen.insert(p.track) {
                    return Err(row.error(format!(
                        "track {} appears again after another track (a track's rows must be together)",
                        p.track
                    )));
                }
                true
            }
        };
        if new_episode {
            if episodes.len() == MAX_EPISODES {
                return Err(row.error(format!("more than the limit of {MAX_EPISODES} episodes")));
            }
            episodes.push(EpisodeSpan {
                track: p.track,
                first: i,
                len: 1,
                driver: p.driver,
            });
        }
    }
    Ok(episodes)
}
