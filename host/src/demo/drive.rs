//! Simulated drives: run a policy on the highway simulator, record the trajectory,
//! summarise it.
//!
//! A trajectory is the list of `(t, state, action)` for `t = 0..steps`: the state the ego
//! was in and the action it took. Its CSV form (`t,lane,d1,d2,d3,action`, with a header)
//! is what `hwirl drive --csv` writes and what training reads as a demonstration.
//!
//! ```
//! use hwirl::demo::{drive, DriveConfig};
//! use hwirl::core::style::Style;
//!
//! let run = drive(&Style::MN, &DriveConfig::new(1200, 7));
//! assert_eq!(run.trajectory.len(), 1200);
//! assert_eq!(run.summary.collisions(), 0);
//! ```

use std::io;
use std::path::Path;

use hwirl_core::highway::{Action, Lane, State, TrafficModel};
use hwirl_core::simulator::{DriveSummary, MAX_DRIVE_STEPS, Simulator};
use hwirl_core::start::StartModel;
use hwirl_core::style::{Noisy, Policy};
use hwirl_core::trajectory;
use serde::Serialize;

use crate::io::files::{CsvFile, InputError, write_atomically};

/// One step of a trajectory: the state at time `t` and the action taken in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// Time step, from 0.
    pub t: u32,
    /// The state the ego was in.
    pub state: State,
    /// The action it took.
    pub action: Action,
}

/// What a drive runs with.
///
/// The record may grow (it is `#[non_exhaustive]`): outside this crate, start from
/// [`DriveConfig::new`] (or `default()`) and change what differs.
///
/// ```
/// use hwirl::core::highway::TrafficModel;
/// use hwirl::demo::DriveConfig;
///
/// let c = DriveConfig::new(600, 7).with_noise(0.1).with_traffic(TrafficModel::DEFAULT);
/// assert_eq!((c.steps, c.seed, c.noise), (600, 7, 0.1));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct DriveConfig {
    /// Number of control steps (the paper's demonstrations are 1200 steps, 2 minutes at 10 Hz).
    pub steps: u32,
    /// Seed of the traffic simulator.
    pub seed: u64,
    /// Probability of a uniformly random action at each step (0: the policy exactly).
    pub noise: f64,
    /// The traffic model.
    pub traffic: TrafficModel,
    /// Where the drive starts (the MDP's start distribution).
    pub start: StartModel,
}

impl Default for DriveConfig {
    fn default() -> Self {
        DriveConfig {
            steps: 1200,
            seed: 0,
            noise: 0.0,
            traffic: TrafficModel::DEFAULT,
            start: StartModel::DEFAULT,
        }
    }
}

impl DriveConfig {
    /// A drive of `steps` steps with traffic seed `seed`; no noise, the default traffic and
    /// start distribution.
    pub fn new(steps: u32, seed: u64) -> DriveConfig {
        DriveConfig {
            steps,
            seed,
            ..DriveConfig::default()
        }
    }

    /// The same drive with probability `noise` of a uniformly random action at each step.
    pub fn with_noise(self, noise: f64) -> DriveConfig {
        DriveConfig { noise, ..self }
    }

    /// The same drive in `traffic`.
    pub fn with_traffic(self, traffic: TrafficModel) -> DriveConfig {
        DriveConfig { traffic, ..self }
    }

    /// The same drive from the start distribution `start`.
    pub fn with_start(self, start: StartModel) -> DriveConfig {
        DriveConfig { start, ..self }
    }
}

/// The result of a drive.
#[derive(Debug, Clone)]
pub struct Drive {
    /// Every `(t, state, action)`.
    pub trajectory: Vec<Step>,
    /// Steps, collisions and time per lane over the states the actions led to.
    pub summary: DriveSummary,
}

/// Drive `policy` for `config.steps` steps from a start state drawn from `config.start`.
pub fn drive<P: Policy + ?Sized>(policy: &P, config: &DriveConfig) -> Drive {
    let capacity = config.steps.min(MAX_DRIVE_STEPS) as usize;
    let mut trajectory = Vec::with_capacity(capacity);
    let summary = drive_steps(policy, config, |step| {
        trajectory.push(step);
        Ok::<(), std::convert::Infallible>(())
    });
    let Ok(summary) = summary;
    Drive {
        trajectory,
        summary,
    }
}

/// The drive of [`drive`], summarised as it runs: each step goes to `each` as it happens
/// and only the summary is kept, so a drive of any length costs no memory for its
/// trajectory (`hwirl drive` without `--csv`, or with it, streaming the rows to the file).
///
/// # Errors
/// The first error of `each`, which ends the drive.
pub fn drive_steps<P: Policy + ?Sized, E>(
    policy: &P,
    config: &DriveConfig,
    mut each: impl FnMut(Step) -> Result<(), E>,
) -> Result<DriveSummary, E> {
    let mut sim = Simulator::with_start(config.traffic, config.start, config.seed);
    // The driver noise has its own stream, apart from the traffic's random numbers, so a
    // noisy and an exact drive see the same traffic.
    let noise_seed = crate::seeds::driver_noise(config.seed);
    let mut noisy = Noisy::new(|s| policy.action(s), config.noise, noise_seed);
    let mut summary = DriveSummary::new();
    for t in 0..config.steps {
        let state = sim.state();
        let action = noisy.act(state);
        each(Step { t, state, action })?;
        summary.record(sim.step(action));
    }
    Ok(summary)
}

/// The machine-readable summary of a drive, as `hwirl drive --json` prints it: the driver
/// and the seed, then the core's drive record ([`DriveSummary`]: `steps`, `collisions`,
/// `collision_rate`, `off_road_fraction`, `lane_fraction`), the same fields `hwirl-fw drive`
/// prints.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SummaryJson {
    /// What drove: a style name or a policy file.
    pub driver: String,
    /// The traffic seed.
    pub seed: u64,
    /// The drive's record.
    #[serde(flatten)]
    pub summary: DriveSummary,
}

impl SummaryJson {
    /// The JSON summary of `summary`.
    pub fn new(driver: &str, seed: u64, summary: &DriveSummary) -> SummaryJson {
        SummaryJson {
            driver: driver.to_owned(),
            seed,
            summary: *summary,
        }
    }

    /// The one-line human summary.
    pub fn line(&self) -> String {
        format!("{} seed {}: {}", self.driver, self.seed, self.summary)
    }
}

/// Header of the trajectory CSV (the core's one definition of it, which the firmware's
/// recorded drive uses too).
pub const TRAJECTORY_HEADER: [&str; 6] = trajectory::COLUMNS;

/// Write a trajectory as `t,lane,d1,d2,d3,action` CSV, atomically.
pub fn write_trajectory_csv(path: &Path, steps: &[Step]) -> io::Result<()> {
    write_atomically(path, |w| {
        w.write_all(trajectory::HEADER.as_bytes())?;
        steps.iter().try_for_each(|step| write_step(w, step))
    })
}

/// Drive as [`drive_steps`] and write the trajectory CSV of [`write_trajectory_csv`] to
/// `path` as it runs (atomically: the file appears only once the drive is complete).
///
/// # Errors
/// The file cannot be written.
pub fn drive_to_csv<P: Policy + ?Sized>(
    policy: &P,
    config: &DriveConfig,
    path: &Path,
) -> io::Result<DriveSummary> {
    let mut summary = None;
    write_atomically(path, |w| {
        w.write_all(trajectory::HEADER.as_bytes())?;
        summary = Some(drive_steps(policy, config, |step| write_step(w, &step))?);
        Ok(())
    })?;
    Ok(summary.unwrap_or_default())
}

/// One row of the trajectory CSV, as the core writes it ([`trajectory::row`]).
fn write_step(w: &mut dyn io::Write, step: &Step) -> io::Result<()> {
    let mut row = [0u8; trajectory::MAX_ROW_LEN];
    let n = trajectory::row(u64::from(step.t), step.state, step.action, &mut row);
    w.write_all(&row[..n])
}

/// Read a trajectory CSV (`t,lane,d1,d2,d3,action`), checking every field's range and
/// that `t` counts up from 0 by one.
pub fn read_trajectory_csv(path: &Path) -> Result<Vec<Step>, InputError> {
    parse_trajectory(&CsvFile::read(path)?)
}

/// Parse a trajectory CSV already read.
pub fn parse_trajectory(csv: &CsvFile) -> Result<Vec<Step>, InputError> {
    csv.expect_header(&TRAJECTORY_HEADER)?;
    let mut out = Vec::with_capacity(csv.len());
    for (expected_t, row) in (0u64..).zip(csv.rows()) {
        let t = row.integer(0)?;
        if t >= u64::from(MAX_DRIVE_STEPS) {
            return Err(row.error(format!(
                "more than the limit of {MAX_DRIVE_STEPS} steps in a recording"
            )));
        }
        if t != expected_t {
            return Err(row.error(format!("field `t`: expected {expected_t}, found {t}")));
        }
        let lane = row.index(1, 5)?;
        let d = [row.index(2, 10)?, row.index(3, 10)?, row.index(4, 10)?];
        let action = row.index(5, 5)?;
        let state = Lane::from_index(lane as u8)
            .and_then(|l| State::new(l, d.map(|x| x as u8)))
            .ok_or_else(|| row.error("invalid state"))?;
        let action = Action::from_index(action as u8).ok_or_else(|| row.error("invalid action"))?;
        let t = u32::try_from(t).map_err(|_| row.error("field `t`: too large"))?;
        out.push(Step { t, state, action });
    }
    if out.is_empty() {
        return Err(InputError::whole(csv.path(), "no steps (only a header)"));
    }
    Ok(out)
}

/// A highway trajectory as one episode of `(state, action)` indices.
pub fn episode_of(trajectory: &[Step]) -> Vec<(usize, usize)> {
    trajectory
        .iter()
        .map(|s| (usize::from(s.state.index()), usize::from(s.action.index())))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::style::Style;

    #[test]
    fn same_seed_same_drive_and_csv_round_trips() {
        let cfg = DriveConfig {
            steps: 300,
            seed: 9,
            noise: 0.1,
            ..DriveConfig::default()
        };
        let a = drive(&Style::LM2, &cfg);
        let b = drive(&Style::LM2, &cfg);
        assert_eq!(a.trajectory, b.trajectory);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        write_trajectory_csv(&p, &a.trajectory).unwrap();
        assert_eq!(read_trajectory_csv(&p).unwrap(), a.trajectory);
        // Streamed to the file as it runs: the same rows and the same summary.
        let q = dir.path().join("streamed.csv");
        let summary = drive_to_csv(&Style::LM2, &cfg, &q).unwrap();
        assert_eq!(std::fs::read(&q).unwrap(), std::fs::read(&p).unwrap());
        assert_eq!(summary, a.summary);
    }

    #[test]
    fn noise_does_not_change_the_traffic() {
        let exact = drive(&Style::LOA, &DriveConfig::default());
        let noisy = drive(
            &Style::LOA,
            &DriveConfig {
                noise: 0.5,
                ..DriveConfig::default()
            },
        );
        let traffic = |d: &Drive| -> Vec<[u8; 3]> {
            d.trajectory.iter().map(|s| s.state.distances()).collect()
        };
        assert_eq!(traffic(&exact), traffic(&noisy));
        assert_ne!(exact.trajectory, noisy.trajectory);
    }

    fn parse(text: &str) -> Result<Vec<Step>, String> {
        CsvFile::parse(Path::new("d.csv"), text)
            .and_then(|c| parse_trajectory(&c))
            .map_err(|e| e.to_string())
    }

    #[test]
    fn bad_trajectories_are_refused() {
        let h = "t,lane,d1,d2,d3,action\n";
        assert_eq!(parse(h).unwrap_err(), "d.csv: no steps (only a header)");
        assert_eq!(
            parse(&format!("{h}1,2,9,9,9,2\n")).unwrap_err(),
            "d.csv:2: field `t`: expected 0, found 1"
        );
        assert_eq!(
            parse(&format!("{h}0,2,9,10,9,2\n")).unwrap_err(),
            "d.csv:2: field `d2`: 10 is out of range (expected 0..10)"
        );
        assert_eq!(
            parse(&format!("{h}0,2,9,9,9\n")).unwrap_err(),
            "d.csv:2: expected 6 fields (t,lane,d1,d2,d3,action), found 5"
        );
        assert!(
            parse(&format!("{h}0,2,9,9,9,2\n1,2,9,9,9,-1\n"))
                .unwrap_err()
                .starts_with("d.csv:3: field `action`")
        );
    }
}
