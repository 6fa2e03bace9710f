//! Vehicle logs: continuous drives in, highway demonstrations and a fitted traffic model out.
//!
//! A vehicle log records, per vehicle and recording step, the vehicle's road lane and speed
//! and, for each road lane, the gap to the closest vehicle ahead: what a drone dataset of
//! real traffic or a simulator such as highway-env gives. [`read_log`] checks one;
//! [`import`] turns each vehicle's track into demonstrations in the generic format
//! ([`crate::folder`]) with the highway's state numbering, quantizing the gaps with the one
//! quantizer, [`hwirl_core::gap::GapGrid`]; [`fit`] estimates hwirl's traffic model from
//! the same quantized tracks.
//!
//! # The format
//!
//! One CSV file with the header `track,t,lane,speed,gap1,rel1,gap2,rel2,gap3,rel3`, and
//! optionally a last column `driver`:
//!
//! | column | meaning |
//! | --- | --- |
//! | `track` | a non-negative integer, one per vehicle; a track's rows are together and in increasing `t` |
//! | `t` | seconds (a number, at least 0) since the recording began |
//! | `lane` | the vehicle's road lane: 1, 2 or 3 in hwirl's numbering (1 = the leftmost road lane; highway-env's lane index 0 is hwirl's 1) |
//! | `speed` | m/s |
//! | `gapK` | metres from this vehicle's front bumper to the rear bumper of the closest vehicle in road lane K whose front is ahead of this vehicle's rear (alongside: `<= 0`); empty: none within the recorder's range (the gap of [`hwirl_core::gap`]) |
//! | `relK` | this vehicle's speed minus that vehicle's, m/s (positive: closing in); empty exactly when `gapK` is |
//! | `driver` | the driver type's name (e.g. `IDMVehicle`), the same on every row of a track |
//!
//! Within a track consecutive rows are one recording step apart. The step is the same for
//! the whole log: the reader infers it (the smallest time difference between two rows of
//! a track) and refuses a row whose time is off the grid of steps (from the first row's
//! time) by more than [`STEP_TOLERANCE`] of a step. A gap of missing steps within a track
//! splits it into two episodes; a track's rows that are not together, a time that does
//! not go forward within a track and a driver that changes within one are refused.
//!
//! hwirl's off-road lanes 0 and 4 have no counterpart on a road without shoulders: no log
//! row is ever in them, so a policy learned from logs never has its off-road actions
//! demonstrated (they are only ever learned as what the demonstrators did not do).
//!
//! # From a log to demonstrations
//!
//! Each episode's row `t` is the state `GapGrid::state(lane, [gap1, gap2, gap3])` and the
//! action the lane the vehicle is in at the next row (hwirl's action: the lane at the
//! next step); an episode's last row has no next row, so it gives no demonstration step,
//! and an episode of one row gives none at all. [`write_imported`] writes
//! `demonstrations.csv` (`episode,t,state,action`), `tracks.csv` (`episode,track,t_start`:
//! the track each episode came from and the time of its first row), `episodes.csv`
//! (`episode,style`: the driver's name) when the log names drivers, and `import.json`.
//!
//! ```
//! use hwirl::core::gap::GapGrid;
//! use hwirl::vehicle_log::{import, parse_log};
//! use hwirl::folder::CsvFile;
//!
//! let text = "track,t,lane,speed,gap1,rel1,gap2,rel2,gap3,rel3,driver\n\
//!             7,0.0,2,30,,,35,5,,,IDMVehicle\n\
//!             7,0.2,1,30,,,25,5,,,IDMVehicle\n\
//!             7,0.4,1,30,75,3,15,5,,,IDMVehicle\n";
//! let csv = CsvFile::parse("log.csv".as_ref(), text).unwrap();
//! let log = parse_log(&csv, &|_, _| {}).unwrap();
//! let imported = import(&log, GapGrid::DEFAULT);
//! // Lane 2 with a car 35 m ahead in lane 2 (distance 4): state 2000 + 9*100 + 4*10 + 9.
//! assert_eq!(imported.demonstrations, vec![vec![(2949, 1), (1939, 1)]]);
//! assert_eq!(imported.sources[0].track, 7);
//! assert_eq!(imported.styles.as_deref(), Some(&["IDMVehicle".to_owned()][..]));
//! ```

pub mod fit;
mod read;
pub mod simulate;

use std::io;
use std::path::Path;

use hwirl_core::gap::GapGrid;
use hwirl_core::highway::{Action, State};
use serde::Serialize;

use crate::folder::{write_demonstrations, write_episode_names};
use crate::io::files::{write_atomically, write_json_atomically};

pub use read::{
    DRIVER_COLUMN, EpisodeSpan, LOG_COLUMNS, LogRow, STEP_TOLERANCE, VehicleLog, parse_log,
    read_log, step_text,
};

/// Where one demonstration episode came from in the log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeSource {
    /// The log's track.
    pub track: u64,
    /// The time of the episode's first row, seconds.
    pub t_start: f64,
}

/// What an import counted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImportReport {
    /// Data rows of the log.
    pub rows: usize,
    /// Distinct tracks.
    pub tracks: usize,
    /// The recording step in seconds, if any track has two rows.
    pub step_s: Option<f64>,
    /// Episodes in the log (tracks, plus one per gap of missing steps).
    pub log_episodes: usize,
    /// Episodes of one row, which give no demonstration step.
    pub single_row_episodes: usize,
    /// Demonstration episodes written.
    pub episodes: usize,
    /// Demonstration steps written (rows minus one per log episode).
    pub steps: usize,
    /// The quantizer's cell length, metres.
    pub cell_m: f32,
    /// The quantizer's range, metres.
    pub range_m: f32,
}

/// A log imported: the demonstrations, where each came from and whom it demonstrates.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// One episode of (state, action) per log episode of at least two rows.
    pub demonstrations: Vec<Vec<(usize, usize)>>,
    /// Per demonstration episode: its track and start time.
    pub sources: Vec<EpisodeSource>,
    /// Per demonstration episode: its driver's name, when the log names drivers.
    pub styles: Option<Vec<String>>,
    /// The counts.
    pub report: ImportReport,
}

/// The highway states of every episode of `log` (in [`VehicleLog::episodes`] order).
pub fn quantize(log: &VehicleLog, grid: GapGrid) -> Vec<Vec<State>> {
    log.episodes
        .iter()
        .map(|e| {
            log.episode_rows(e)
                .iter()
                .map(|r| grid.state(r.lane.lane(), r.gaps))
                .collect()
        })
        .collect()
}

/// Import `log` with `grid` (module docs).
pub fn import(log: &VehicleLog, grid: GapGrid) -> Imported {
    let states = quantize(log, grid);
    let mut demonstrations = Vec::new();
    let mut sources = Vec::new();
    let mut styles = log.drivers.as_ref().map(|_| Vec::new());
    for (span, states) in log.episodes.iter().zip(&states) {
        if states.len() < 2 {
            continue;
        }
        demonstrations.push(
            states
                .windows(2)
                .map(|w| {
                    let a = Action::steer_to(w[1].lane());
                    (usize::from(w[0].index()), usize::from(a.index()))
                })
                .collect::<Vec<_>>(),
        );
        sources.push(EpisodeSource {
            track: span.track,
            t_start: log.episode_rows(span).first().map_or(0.0, |r| r.t),
        });
        if let (Some(styles), Some(names), Some(d)) = (&mut styles, &log.drivers, span.driver) {
            styles.push(names.get(d).cloned().unwrap_or_default());
        }
    }
    let steps = demonstrations.iter().map(Vec::len).sum();
    let report = ImportReport {
        rows: log.rows.len(),
        tracks: log.tracks,
        step_s: log.step_s,
        log_episodes: log.episodes.len(),
        single_row_episodes: log.episodes.len() - demonstrations.len(),
        episodes: demonstrations.len(),
        steps,
        cell_m: grid.cell_m(),
        range_m: grid.range_m(),
    };
    Imported {
        demonstrations,
        sources,
        styles,
        report,
    }
}

/// Write an import into `dir`: `demonstrations.csv`, `tracks.csv`, `episodes.csv` (when
/// the log names drivers) and `import.json` (the report), each atomically.
pub fn write_imported(imported: &Imported, dir: &Path) -> io::Result<()> {
    write_demonstrations(&dir.join("demonstrations.csv"), &imported.demonstrations)?;
    write_atomically(&dir.join("tracks.csv"), |w| {
        writeln!(w, "episode,track,t_start")?;
        for (e, s) in imported.sources.iter().enumerate() {
            writeln!(w, "{e},{},{:?}", s.track, s.t_start)?;
        }
        Ok(())
    })?;
    if let Some(styles) = &imported.styles {
        let names: Vec<&str> = styles.iter().map(String::as_str).collect();
        write_episode_names(&dir.join("episodes.csv"), &names)?;
    }
    write_json_atomically(&dir.join("import.json"), &imported.report)
}
