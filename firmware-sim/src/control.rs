//! The control loop: at every step, look the action up in the booted policy, track the
//! style deviation when the image carries a projection, and advance the simulated
//! highway (the core's [`Simulator`], seeded exactly as the host's `hwirl drive`).
//!
//! A new image runs its self-test here: [`self_test`] drives [`SELF_TEST_STEPS`] steps and
//! fails if any step overruns the control period ([`CONTROL_PERIOD_US`], 10 Hz) on the
//! firmware's clock. Only a passed self-test confirms an image.
//!
//! ```
//! use hwirl_core::highway::TrafficModel;
//! use hwirl_fw::control::{Controller, Pilot};
//!
//! let mut c = Controller::new(Pilot::Fallback, TrafficModel::DEFAULT, 7);
//! for _ in 0..1200 {
//!     c.step();
//! }
//! assert_eq!(c.summary().steps(), 1200);
//! assert_eq!(c.summary().collisions(), 0);
//! assert_eq!(c.style_deviation(), None); // the fallback has no projection
//! ```

use core::fmt;

use hwirl_core::highway::{Action, State, TrafficModel};
use hwirl_core::image::ValidImage;
use hwirl_core::projection::{Projection, StyleTracker};
use hwirl_core::simulator::{DriveSummary, Simulator};
use hwirl_core::style::Policy;

use crate::fallback::Fallback;
use crate::replan::Replanner;
use crate::serial::Clock;

/// The control period: 10 Hz, as the paper's simulation.
pub const CONTROL_PERIOD_US: u64 = 100_000;

/// Steps a new image drives fault-free before it is confirmed (one simulated minute).
pub const SELF_TEST_STEPS: u32 = 600;

/// Seed of the self-test's traffic when it runs outside a drive (after an update).
pub const SELF_TEST_SEED: u64 = 0x5e1f_7e57;

/// What chooses the actions.
// Boxing the image would need a heap; the enum lives once, in the control loop.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pilot<'a> {
    /// A validated image.
    Image(ValidImage<'a>),
    /// The built-in fallback policy.
    Fallback,
}

impl Policy for Pilot<'_> {
    #[inline]
    fn action(&self, state: State) -> Action {
        match self {
            Pilot::Image(image) => image.policy().action(state),
            Pilot::Fallback => Fallback.action(state),
        }
    }
}

/// The control loop's state: no heap, a fixed size (`core::mem::size_of::<Controller>()`).
#[derive(Clone, Debug)]
pub struct Controller<'a> {
    pilot: Pilot<'a>,
    style: Option<(Projection<'a>, StyleTracker)>,
    sim: Simulator,
    summary: DriveSummary,
}

impl<'a> Controller<'a> {
    /// A controller driving `pilot` on a highway with `traffic`, seeded with `seed`.
    pub fn new(pilot: Pilot<'a>, traffic: TrafficModel, seed: u64) -> Controller<'a> {
        Controller::resume(pilot, (Simulator::new(traffic, seed), DriveSummary::new()))
    }

    /// A controller driving `pilot` on, from where `drive` left off (the highway and the
    /// drive so far, as [`Controller::into_drive`] gave them): the car keeps driving
    /// through a reset, with a new pilot and a new style tracker.
    pub fn resume(pilot: Pilot<'a>, (sim, summary): (Simulator, DriveSummary)) -> Controller<'a> {
        let style = match pilot {
            Pilot::Image(image) => image.projection().map(|p| (p, StyleTracker::new(&p))),
            Pilot::Fallback => None,
        };
        Controller {
            pilot,
            style,
            sim,
            summary,
        }
    }

    /// The highway and the drive so far, without the pilot (which borrows the image).
    pub fn into_drive(self) -> (Simulator, DriveSummary) {
        (self.sim, self.summary)
    }

    /// One control step: returns the state the ego was in and the action it took.
    #[inline]
    pub fn step(&mut self) -> (State, Action) {
        let state = self.sim.state();
        let action = self.pilot.action(state);
        if let Some((projection, tracker)) = &mut self.style {
            tracker.record(projection, state, action);
        }
        self.summary.record(self.sim.step(action));
        (state, action)
    }

    /// One control step with on-board re-planning: the action of `replanner`'s last
    /// finished plan (else the pilot's: the image's table), the state into its estimate,
    /// then its slice of the plan under way (so a plan that finishes switches between
    /// this step and the next). Returns the state and the action.
    #[inline]
    pub fn step_replanning(&mut self, replanner: &mut Replanner<'_, '_>) -> (State, Action) {
        let sa = self.step_replanned(replanner);
        replanner.slice();
        sa
    }

    /// One control step driven by `replanner`'s last finished plan (else the pilot's
    /// table), the state into its estimate, without a slice of planning: the main loop
    /// of [`schedule`](crate::schedule) runs the slice after the step, within the time
    /// left before the next one.
    #[inline]
    pub fn step_replanned(&mut self, replanner: &mut Replanner<'_, '_>) -> (State, Action) {
        let state = self.sim.state();
        let action = replanner
            .action(state)
            .unwrap_or_else(|| self.pilot.action(state));
        if let Some((projection, tracker)) = &mut self.style {
            tracker.record(projection, state, action);
        }
        self.summary.record(self.sim.step(action));
        replanner.observe(state);
        (state, action)
    }

    /// The drive so far.
    pub const fn summary(&self) -> &DriveSummary {
        &self.summary
    }

    /// What chooses the actions.
    pub const fn pilot(&self) -> &Pilot<'a> {
        &self.pilot
    }

    /// The style deviation of the recent driving from the expert's (`None` without a
    /// projection or before the first step).
    pub fn style_deviation(&self) -> Option<f32> {
        self.style.as_ref().and_then(|(p, t)| t.deviation(p))
    }
}

/// Why a self-test failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SelfTestFailed {
    /// The step that overran the control period.
    pub step: u32,
    /// How long it took, in microseconds.
    pub took_us: u64,
}

impl fmt::Display for SelfTestFailed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "self-test step {} took {} us (period {CONTROL_PERIOD_US} us)",
            self.step, self.took_us
        )
    }
}

/// Time one control step against the control period.
pub fn timed_step<C: Clock>(
    controller: &mut Controller<'_>,
    clock: &mut C,
) -> Result<(State, Action), u64> {
    timed(clock, || controller.step())
}

/// Time one step with re-planning ([`Controller::step_replanning`], its slice
/// included) against the control period.
pub fn timed_replanning_step<C: Clock>(
    controller: &mut Controller<'_>,
    replanner: &mut Replanner<'_, '_>,
    clock: &mut C,
) -> Result<(State, Action), u64> {
    timed(clock, || controller.step_replanning(replanner))
}

/// Run `step` on `clock`: its result, or how long it took when over the period.
fn timed<C: Clock>(
    clock: &mut C,
    step: impl FnOnce() -> (State, Action),
) -> Result<(State, Action), u64> {
    let t0 = clock.now_us();
    let sa = step();
    let took = clock.now_us().saturating_sub(t0);
    if took > CONTROL_PERIOD_US {
        Err(took)
    } else {
        Ok(sa)
    }
}

/// Drive `steps` steps, each within the control period.
///
/// # Errors
/// The first step that overran.
pub fn self_test<C: Clock>(
    controller: &mut Controller<'_>,
    clock: &mut C,
    steps: u32,
) -> Result<(), SelfTestFailed> {
    for step in 0..steps {
        timed_step(controller, clock).map_err(|took_us| SelfTestFailed { step, took_us })?;
    }
    Ok(())
}
