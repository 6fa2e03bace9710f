//! # hwirl-fw
//!
//! The simulated vehicle computer. Its logic (boot selection, the flashing protocol, the
//! control loop) depends only on [`hwirl_core`] and is `no_std`; the std harness around it
//! simulates the hardware.
//!
//! For now it holds the control step every later part builds on: choose the action of a
//! policy for the current state and advance the simulated highway.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use hwirl_core::simulator::{DriveSummary, Simulator};
use hwirl_core::style::Policy;

/// One control step: look up the action for the current state, apply it, record it.
pub fn control_step<P: Policy>(sim: &mut Simulator, policy: &P, summary: &mut DriveSummary) {
    let action = policy.action(sim.state());
    summary.record(sim.step(action));
}
