//! The one cooperative main loop of a vehicle that drives while it is managed, as on a
//! microcontroller: no threads, no interrupts doing work, one loop that does everything
//! in turn. Each pass of the loop, in this order:
//!
//! 1. **The control step**, when it is due ([`Schedule::step_if_due`]): one
//!    [`Controller::step`] at its period ([`CONTROL_PERIOD_US`]), timed.
//! 2. **The background slice** of on-board re-planning ([`crate::replan`]), when a plan
//!    is under way: after each step, at most the re-planner's budget of backups
//!    ([`Replanner::budget`]) until the next step, in pieces of [`SLICE_PIECE`] backups,
//!    and only while at least [`SLICE_RESERVE_US`] are left before the next step
//!    ([`Schedule::slack_us`]; [`Schedule::slice`]), so that no slice delays a control
//!    step. A plan that finishes in a slice drives from the next step on: the swap falls
//!    between two steps. The plan's result does not depend on how its work was cut.
//! 3. **The management endpoints**: every transport (UDP, the serial port) answers what
//!    arrived, one request or frame at a time ([`Firmware::handle`]), then the loop
//!    waits for the next arrival or the next step's time, whichever comes first
//!    ([`Schedule::wait_us`]).
//!
//! The timing rule: a step's work is done before its period ends, that is, the time from
//! its scheduled start to its end (its lateness, caused by whatever ran before it, plus
//! its own run) is at most the period. A request (an upload chunk: a flash write; the last
//! chunk: the whole image read back, hashed and its signature verified) runs to its end
//! before the next step, so its cost is what bounds the rule. [`Schedule`] measures the
//! worst step and counts every overrun; a step more than a period late is not made up
//! for (the highway moves at the period, a late step is one step, not several).
//!
//! The harness in `sim::main_loop` (feature `std`) runs this loop with the wall clock,
//! a UDP socket and a pseudo-terminal (`hwirl-fw run`).
//!
//! [`Controller::step`]: crate::control::Controller::step
//! [`Firmware::handle`]: crate::firmware::Firmware::handle

//! [`Replanner::budget`]: crate::replan::Replanner::budget

use hwirl_core::highway::{Action, State};

use crate::control::{CONTROL_PERIOD_US, Controller};
use crate::replan::Replanner;
use crate::serial::Clock;

/// Backups of one piece of the background slice: the loop looks at the clock between
/// pieces (100 backups are a tenth of a sweep, about 73 k x86-64 instructions for a reward
/// section: under a millisecond at 100 MIPS).
pub const SLICE_PIECE: u32 = 100;

/// The background slice stops when less than this is left before the next step: half
/// the period, so a piece that starts in time ends long before the step is due.
pub const SLICE_RESERVE_US: u64 = CONTROL_PERIOD_US / 2;

/// The worst timings of the steps run so far, in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Worst {
    /// The longest from a step's scheduled start to its end (the timing rule's measure).
    pub step_us: u64,
    /// The latest a step started after its scheduled start.
    pub late_us: u64,
    /// The longest a step itself ran.
    pub run_us: u64,
}

/// When the control steps are due, and how they kept to their period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule {
    next_us: u64,
    steps: u64,
    overruns: u64,
    worst: Worst,
}

impl Schedule {
    /// The first step is due at `now_us`.
    pub const fn starting_at(now_us: u64) -> Schedule {
        Schedule {
            next_us: now_us,
            steps: 0,
            overruns: 0,
            worst: Worst {
                step_us: 0,
                late_us: 0,
                run_us: 0,
            },
        }
    }

    /// Microseconds until the next step is due (0: it is due).
    pub const fn wait_us(&self, now_us: u64) -> u64 {
        self.next_us.saturating_sub(now_us)
    }

    /// The budget of the background slice: the time left before the next step (the same
    /// as [`Schedule::wait_us`], named for its use).
    pub const fn slack_us(&self, now_us: u64) -> u64 {
        self.wait_us(now_us)
    }

    /// Run one control step of `controller` if it is due on `clock`; time it against
    /// the period. Returns the step's state and action, or `None` when it is not due.
    pub fn step_if_due<C: Clock>(
        &mut self,
        controller: &mut Controller<'_>,
        clock: &mut C,
    ) -> Option<(State, Action)> {
        self.run_if_due(clock, || controller.step())
    }

    /// [`Schedule::step_if_due`] for a step that `replanner` drives
    /// ([`Controller::step_replanned`]: its last plan, else the table; the state into its
    /// estimate). The slice of planning is not part of the step: [`Schedule::slice`].
    pub fn step_replanned_if_due<C: Clock>(
        &mut self,
        controller: &mut Controller<'_>,
        replanner: &mut Replanner<'_, '_>,
        clock: &mut C,
    ) -> Option<(State, Action)> {
        self.run_if_due(clock, || controller.step_replanned(replanner))
    }

    /// Run `step` if it is due on `clock`, timed against the period.
    fn run_if_due<C: Clock>(
        &mut self,
        clock: &mut C,
        step: impl FnOnce() -> (State, Action),
    ) -> Option<(State, Action)> {
        let start = clock.now_us();
        if start < self.next_us {
            return None;
        }
        let sa = step();
        let end = clock.now_us();
        let late = start.saturating_sub(self.next_us);
        let run = end.saturating_sub(start);
        let whole = end.saturating_sub(self.next_us);
        self.worst.late_us = self.worst.late_us.max(late);
        self.worst.run_us = self.worst.run_us.max(run);
        self.worst.step_us = self.worst.step_us.max(whole);
        if whole > CONTROL_PERIOD_US {
            self.overruns = self.overruns.saturating_add(1);
        }
        self.steps = self.steps.saturating_add(1);
        // The next period that has not begun yet: periods missed are not made up for.
        let missed = whole / CONTROL_PERIOD_US;
        self.next_us = self
            .next_us
            .saturating_add(missed.saturating_add(1).saturating_mul(CONTROL_PERIOD_US));
        Some(sa)
    }

    /// The background slice: spend the backups `left` of this period (the main loop
    /// sets it to [`Replanner::budget`] after each step) on `replanner`'s plan under way,
    /// in pieces of [`SLICE_PIECE`], while at least [`SLICE_RESERVE_US`] are left before
    /// the next step; what is spent is taken from `left`. Returns whether a plan finished
    /// (it drives from the next step on). Nothing runs when no plan is under way.
    pub fn slice<C: Clock>(
        &self,
        replanner: &mut Replanner<'_, '_>,
        left: &mut u32,
        clock: &mut C,
    ) -> bool {
        while *left > 0 && replanner.planning() && self.slack_us(clock.now_us()) >= SLICE_RESERVE_US
        {
            let piece = SLICE_PIECE.min(*left);
            *left = left.saturating_sub(piece);
            if replanner.slice_of(piece) {
                return true;
            }
        }
        false
    }

    /// Steps run.
    pub const fn steps(&self) -> u64 {
        self.steps
    }

    /// Steps that ended after their period (the timing rule broken).
    pub const fn overruns(&self) -> u64 {
        self.overruns
    }

    /// The worst timings so far.
    pub const fn worst(&self) -> Worst {
        self.worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Pilot;
    use hwirl_core::highway::TrafficModel;

    /// A clock the test sets.
    struct Manual(u64);

    impl Clock for Manual {
        fn now_us(&mut self) -> u64 {
            self.0
        }
    }

    #[test]
    fn steps_run_at_their_period_and_a_late_one_is_an_overrun_not_made_up_for() {
        let mut c = Controller::new(Pilot::Fallback, TrafficModel::DEFAULT, 3);
        let mut clock = Manual(1_000);
        let mut s = Schedule::starting_at(1_000);
        assert!(s.step_if_due(&mut c, &mut clock).is_some());
        // Not due again until one period later.
        assert!(s.step_if_due(&mut c, &mut clock).is_none());
        assert_eq!(s.wait_us(clock.0), CONTROL_PERIOD_US);
        clock.0 += CONTROL_PERIOD_US - 1;
        assert!(s.step_if_due(&mut c, &mut clock).is_none());
        // On time, and then 40 ms late (a long request ran first): within the rule.
        clock.0 += 1;
        assert!(s.step_if_due(&mut c, &mut clock).is_some());
        clock.0 += CONTROL_PERIOD_US + 40_000;
        assert!(s.step_if_due(&mut c, &mut clock).is_some());
        assert_eq!(s.overruns(), 0);
        assert_eq!(s.worst().late_us, 40_000);
        // The next is due at its own period, not 100 ms after the late one.
        assert_eq!(s.wait_us(clock.0), CONTROL_PERIOD_US - 40_000);
        // 2.5 periods late: one overrun, one step, and the next period is the next that
        // has not begun.
        clock.0 += s.wait_us(clock.0) + 250_000;
        assert!(s.step_if_due(&mut c, &mut clock).is_some());
        assert_eq!(s.overruns(), 1);
        assert_eq!(s.worst().step_us, 250_000);
        assert_eq!(s.wait_us(clock.0), 50_000);
        assert!(s.step_if_due(&mut c, &mut clock).is_none());
        assert_eq!(s.steps(), 4);
        assert_eq!(c.summary().steps(), 4);
    }
}
