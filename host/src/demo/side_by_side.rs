//! Several drivers through one traffic, the tracks they drive and how often they agree.
//!
//! The highway's traffic does not depend on what the ego does: each road lane's distance
//! evolves from its own random number, whatever lane the ego is in. So one [`Traffic`]
//! (the distances at every frame, from a seed or from a recording) can be driven by
//! several drivers at once, and their drives differ only in the lanes they choose. A
//! [`Track`] is one driver's drive through it; [`Agreement`] counts the steps where two
//! drivers chose the same action. `hwirl watch` plays tracks in the terminal and
//! `hwirl render` draws them; both get them from [`drive_through`].
//!
//! ```
//! use hwirl::core::highway::TrafficModel;
//! use hwirl::core::style::Style;
//! use hwirl::demo::{PolicySource, drive_through};
//!
//! let drivers = [Style::LM3, Style::LN].map(|s| PolicySource::Style(s).load().unwrap());
//! let (traffic, tracks) = drive_through(&drivers, &TrafficModel::DEFAULT, 7, 1200).unwrap();
//! assert_eq!(traffic.frames.len(), 1201);
//! let agreement = tracks[0].agreement(&tracks[1], 1200);
//! assert!(agreement.fraction().unwrap() > 0.5); // both mostly keep to lane 1
//! ```

use std::fmt;

use hwirl_core::highway::{Action, Lane, ROAD_LANES, State, TrafficModel};
use hwirl_core::simulator::{DriveSummary, Simulator};

use crate::demo::drive::Step;
use crate::demo::source::Driver;

/// Where a traffic came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TrafficOrigin {
    /// The simulator with this seed.
    Seed(u64),
    /// The recorded drive with this name.
    Recording(String),
}

impl fmt::Display for TrafficOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrafficOrigin::Seed(s) => write!(f, "seed {s}"),
            TrafficOrigin::Recording(name) => write!(f, "traffic of {name}"),
        }
    }
}

/// The traffic all drivers share: the distances in lanes 1, 2, 3 at every frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Traffic {
    /// The lane a policy starts in (lane 2 for simulated traffic, as in every drive).
    pub start_lane: Lane,
    /// Distances at frames `0..=steps`; frame `t + 1` follows the actions taken at `t`.
    pub frames: Vec<[u8; ROAD_LANES]>,
    /// Where it came from.
    pub origin: TrafficOrigin,
}

impl Traffic {
    /// The simulator's traffic for `steps` steps with `seed`: exactly the traffic that
    /// [`crate::demo::drive::drive`] sees with the same seed, whatever the driver does.
    pub fn simulated(model: &TrafficModel, seed: u64, steps: u32) -> Traffic {
        let mut sim = Simulator::new(*model, seed);
        let start_lane = sim.state().lane();
        let mut frames = Vec::with_capacity(steps as usize + 1);
        frames.push(sim.state().distances());
        for _ in 0..steps {
            // Any action: the traffic's random numbers do not depend on it.
            frames.push(sim.step(Action::steer_to(start_lane)).distances());
        }
        Traffic {
            start_lane,
            frames,
            origin: TrafficOrigin::Seed(seed),
        }
    }

    /// Number of steps: one less than the number of frames.
    pub fn steps(&self) -> usize {
        self.frames.len().saturating_sub(1)
    }
}

/// Two recordings that were not driven in the same traffic cannot share a view.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{first} and {second} were driven in different traffic (first difference at t = {t})")]
pub struct TrafficMismatch {
    /// The recording whose traffic was taken.
    pub first: String,
    /// The recording that differs from it.
    pub second: String,
    /// The first step where their distances differ.
    pub t: usize,
}

/// The common traffic of `drivers`: that of their recordings if there are any (cut to the
/// shortest and to `steps`), else the simulator's with `seed`.
///
/// # Errors
/// [`TrafficMismatch`] when two recordings have different distances at the same step.
pub fn shared_traffic(
    drivers: &[Driver],
    model: &TrafficModel,
    seed: u64,
    steps: u32,
) -> Result<Traffic, TrafficMismatch> {
    let mut recordings = drivers.iter().filter_map(|d| match d {
        Driver::Recording { name, steps } => Some((name, steps)),
        Driver::Policy { .. } => None,
    });
    let Some((first, rows)) = recordings.next() else {
        return Ok(Traffic::simulated(model, seed, steps));
    };
    let limit = (steps as usize).saturating_add(1);
    let mut frames: Vec<[u8; ROAD_LANES]> = rows
        .iter()
        .take(limit)
        .map(|s| s.state.distances())
        .collect();
    for (name, other) in recordings {
        let other: Vec<_> = other.iter().map(|s| s.state.distances()).collect();
        if let Some(t) = frames.iter().zip(&other).position(|(a, b)| a != b) {
            return Err(TrafficMismatch {
                first: first.clone(),
                second: name.clone(),
                t,
            });
        }
        frames.truncate(other.len());
    }
    Ok(Traffic {
        start_lane: rows.first().map_or(Lane::Middle, |s| s.state.lane()),
        frames,
        origin: TrafficOrigin::Recording(first.clone()),
    })
}

/// Drive every driver through their shared traffic (see [`shared_traffic`]).
///
/// # Errors
/// [`TrafficMismatch`] when two recordings have different traffic.
pub fn drive_through(
    drivers: &[Driver],
    model: &TrafficModel,
    seed: u64,
    steps: u32,
) -> Result<(Traffic, Vec<Track>), TrafficMismatch> {
    let traffic = shared_traffic(drivers, model, seed, steps)?;
    let tracks = drivers.iter().map(|d| Track::drive(d, &traffic)).collect();
    Ok((traffic, tracks))
}

/// One driver's drive through a traffic: the state at every frame and the action taken
/// at every step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Track {
    /// The driver's name.
    pub name: String,
    /// The state at frames `0..=steps`.
    pub states: Vec<State>,
    /// The action at steps `0..steps`; `actions[t]` leads from `states[t]` to `states[t + 1]`.
    pub actions: Vec<Action>,
}

impl Track {
    /// `driver` through `traffic`. A policy starts in `traffic.start_lane`; a recording
    /// starts where it started and replays its own actions.
    pub fn drive(driver: &Driver, traffic: &Traffic) -> Track {
        let mut lane = match driver {
            Driver::Recording { steps, .. } => {
                steps.first().map_or(traffic.start_lane, |s| s.state.lane())
            }
            Driver::Policy { .. } => traffic.start_lane,
        };
        let mut states = Vec::with_capacity(traffic.frames.len());
        let mut actions = Vec::with_capacity(traffic.steps());
        for (t, &d) in traffic.frames.iter().enumerate() {
            let state = State::clamped(lane, d);
            states.push(state);
            if t == traffic.steps() {
                break;
            }
            let action = match driver {
                Driver::Policy { policy, .. } => policy.action(state),
                // `shared_traffic` cuts the frames to the recording, so there is always a
                // recorded action here; keeping the lane is only a fallback.
                Driver::Recording { steps, .. } => {
                    steps.get(t).map_or(Action::steer_to(lane), |s| s.action)
                }
            };
            actions.push(action);
            lane = action.target();
        }
        Track {
            name: driver.name().to_owned(),
            states,
            actions,
        }
    }

    /// Number of steps (actions).
    pub fn steps(&self) -> usize {
        self.actions.len()
    }

    /// The drive as `(t, state, action)` steps, as `hwirl drive --csv` writes them.
    pub fn trajectory(&self) -> Vec<Step> {
        (0u32..)
            .zip(self.states.iter().zip(&self.actions))
            .map(|(t, (&state, &action))| Step { t, state, action })
            .collect()
    }

    /// The summary of the first `steps` steps (the states they arrived in).
    pub fn summary(&self, steps: usize) -> DriveSummary {
        let mut summary = DriveSummary::new();
        for &s in self.states.iter().skip(1).take(steps) {
            summary.record(s);
        }
        summary
    }

    /// How often `self` and `other` chose the same action in their first `steps` steps.
    pub fn agreement(&self, other: &Track, steps: usize) -> Agreement {
        let mut a = Agreement::default();
        for (x, y) in self.actions.iter().zip(&other.actions).take(steps) {
            a.record(*x, *y);
        }
        a
    }
}

/// A running similarity: of the steps counted, how many had both drivers choose the same
/// action (the paper's policy similarity, measured along a drive instead of over states).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Agreement {
    /// Steps where both chose the same action.
    pub same: u32,
    /// Steps counted.
    pub total: u32,
}

impl Agreement {
    /// Count one step where the drivers chose `a` and `b`.
    pub fn record(&mut self, a: Action, b: Action) {
        self.total = self.total.saturating_add(1);
        if a == b {
            self.same = self.same.saturating_add(1);
        }
    }

    /// `same / total`, or `None` before the first step.
    pub fn fraction(&self) -> Option<f64> {
        (self.total > 0).then(|| f64::from(self.same) / f64::from(self.total))
    }
}

impl fmt::Display for Agreement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.fraction() {
            Some(x) => write!(f, "{:.1}% ({}/{})", 100.0 * x, self.same, self.total),
            None => f.write_str("-"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::drive::{DriveConfig, drive};
    use hwirl_core::style::Style;

    #[test]
    fn simulated_traffic_is_the_traffic_of_drive() {
        let cfg = DriveConfig {
            steps: 400,
            seed: 11,
            ..DriveConfig::default()
        };
        let run = drive(&Style::MM1, &cfg);
        let (traffic, tracks) =
            drive_through(&[Driver::policy("MM1", Style::MM1)], &cfg.traffic, 11, 400).unwrap();
        assert_eq!(traffic.steps(), 400);
        assert_eq!(tracks[0].trajectory(), run.trajectory);
        assert_eq!(tracks[0].summary(400), run.summary);
    }

    #[test]
    fn agreement_of_a_constructed_pair_is_exact() {
        let mut a = Agreement::default();
        assert_eq!(a.fraction(), None);
        assert_eq!(a.to_string(), "-");
        let l = |i| Action::from_index(i).unwrap();
        for (x, y) in [(0, 0), (1, 2), (3, 3), (4, 4)] {
            a.record(l(x), l(y));
        }
        assert_eq!(a, Agreement { same: 3, total: 4 });
        assert_eq!(a.to_string(), "75.0% (3/4)");
    }

    #[test]
    fn a_recording_brings_its_traffic_and_replays_itself() {
        let run = drive(
            &Style::RM2,
            &DriveConfig {
                steps: 300,
                seed: 4,
                ..DriveConfig::default()
            },
        );
        let rec = Driver::Recording {
            name: "me.csv".into(),
            steps: run.trajectory.clone(),
        };
        let drivers = [rec, Driver::policy("RM2", Style::RM2)];
        let (traffic, tracks) = drive_through(&drivers, &TrafficModel::DEFAULT, 999, 1200).unwrap();
        assert_eq!(traffic.origin, TrafficOrigin::Recording("me.csv".into()));
        // 300 recorded rows: 300 frames, 299 steps (the last action's outcome is not recorded).
        assert_eq!(traffic.frames.len(), 300);
        assert_eq!(tracks[0].trajectory(), run.trajectory[..299]);
        assert_eq!(tracks[0].agreement(&tracks[1], 299).fraction(), Some(1.0));
    }

    #[test]
    fn recordings_in_different_traffic_are_refused() {
        let rec = |seed, name: &str| Driver::Recording {
            name: name.into(),
            steps: drive(
                &Style::LA,
                &DriveConfig {
                    steps: 50,
                    seed,
                    ..DriveConfig::default()
                },
            )
            .trajectory,
        };
        let err = shared_traffic(
            &[rec(1, "a.csv"), rec(2, "b.csv")],
            &TrafficModel::DEFAULT,
            0,
            50,
        )
        .unwrap_err();
        assert_eq!(err.first, "a.csv");
        assert!(
            err.to_string()
                .starts_with("a.csv and b.csv were driven in different traffic")
        );
    }
}
