//! On-board re-planning: the vehicle estimates its traffic and, when the estimate leaves
//! the band around the traffic its policy was planned for, plans again with the image's
//! learned reward, in slices between two control steps.
//!
//! A [`Replanner`] holds the estimator ([`hwirl_core::estimator`], the image's training
//! traffic as the prior), the plan under way ([`hwirl_core::planner::Planner`]) and the
//! caller's [`PlanBuffers`] (static on a controller: [`PLAN_BUFFERS_LEN`] bytes). Each
//! control step, in this order:
//!
//! 1. [`Replanner::action`]: the policy of the last finished plan, or `None` (then the
//!    image's table drives: the state after boot and after every reset);
//! 2. [`Replanner::observe`]: the state goes into the estimate; if no plan runs and the
//!    estimate left the band, a plan for the estimate starts;
//! 3. [`Replanner::slice`] (the background slice of [`schedule`](crate::schedule)): at
//!    most `budget` backups of the plan under way; when it finishes, its policy is
//!    published and drives from the next step on: the swap falls between two steps.
//!
//! An image without a reward (no reward section, no projection) never re-plans:
//! [`Replanner::new`] returns `None` for it.

use hwirl_core::estimator::{EstimatorConfig, EstimatorError, TrafficEstimator};
use hwirl_core::highway::{Action, State, TrafficModel};
use hwirl_core::image::ValidImage;
use hwirl_core::planner::{
    PLAN_BUFFERS_LEN, PlanBuffers, PlanConfig, PlanReward, PlanStatus, Planner,
};
use hwirl_core::wire::smp::stats::ReplanStats;

/// Backups of a traffic configuration per control step by default: 1,000, one sweep
/// (about 0.52 M x86-64 instructions for a reward section, BENCHMARKS.md: 5.2 ms at 100
/// MIPS, under a tenth of the 100 ms period), so a plan of about 170 to 360 sweeps
/// finishes in 17 to 36 simulated seconds.
pub const DEFAULT_BUDGET: u32 = 1000;

/// Settings of on-board re-planning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplanConfig {
    /// Backups of a traffic configuration per control step (at least 1 is always done).
    pub budget: u32,
    /// The estimator's prior strength and band.
    pub estimator: EstimatorConfig,
    /// The planner's tolerance and sweep cap.
    pub plan: PlanConfig,
}

impl Default for ReplanConfig {
    fn default() -> Self {
        ReplanConfig {
            budget: DEFAULT_BUDGET,
            estimator: EstimatorConfig::default(),
            plan: PlanConfig::default(),
        }
    }
}

/// What re-planning did so far (for the statistics and the telemetry).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplanStatus {
    /// Plans finished (and switched to).
    pub replans: u32,
    /// Plans started (one may be under way).
    pub started: u32,
    /// Sweeps of the last finished plan.
    pub last_sweeps: u32,
    /// The control step (counted from the re-planner's start) at which the first plan
    /// finished, if one did: its policy drives from the next step on.
    pub first_switch_step: Option<u32>,
    /// The step at which the last plan finished, if one did.
    pub last_switch_step: Option<u32>,
    /// The step at which the first plan started, if one did.
    pub first_start_step: Option<u32>,
}

/// The estimator, the plan under way and the plan buffers of one boot (see the
/// [module docs](self)).
#[derive(Debug)]
pub struct Replanner<'a, 'b> {
    reward: PlanReward<'a>,
    gamma: f32,
    config: ReplanConfig,
    estimator: TrafficEstimator,
    /// The traffic the driving policy was planned for (the image's training traffic
    /// until a plan finishes).
    planned: TrafficModel,
    /// The plan under way and the traffic it plans for.
    running: Option<(Planner, TrafficModel)>,
    buffers: &'b mut PlanBuffers,
    steps: u32,
    status: ReplanStatus,
}

// The plan's memory stays within the 32 KB goal (checked in the core too).
const _: () = assert!(PLAN_BUFFERS_LEN <= 32 * 1024);

impl<'a, 'b> Replanner<'a, 'b> {
    /// Re-planning for `image` with `buffers` (forgotten first: a boot starts from the
    /// image's table), or `None` when the image has no reward to plan.
    ///
    /// # Errors
    /// [`EstimatorError`] for settings the estimator refuses.
    pub fn new(
        image: &ValidImage<'a>,
        buffers: &'b mut PlanBuffers,
        config: ReplanConfig,
    ) -> Result<Option<Replanner<'a, 'b>>, EstimatorError> {
        let Some(reward) = PlanReward::of(image) else {
            return Ok(None);
        };
        let prior = image.prior_traffic();
        let estimator = TrafficEstimator::new(prior, config.estimator)?;
        buffers.forget();
        Ok(Some(Replanner {
            reward,
            gamma: PlanReward::discount_of(image),
            config,
            estimator,
            planned: prior,
            running: None,
            buffers,
            steps: 0,
            status: ReplanStatus::default(),
        }))
    }

    /// The action of the last finished plan for `state`, or `None` before one finished
    /// (the image's table drives then).
    #[inline]
    pub fn action(&self, state: State) -> Option<Action> {
        self.buffers.policy().map(|p| p.action(state))
    }

    /// Record this step's state; start a plan for the estimate when none runs and the
    /// estimate left the band around the planned traffic.
    pub fn observe(&mut self, state: State) {
        self.estimator.observe(state);
        self.steps = self.steps.saturating_add(1);
        if self.running.is_none() && self.estimator.leaves_band(&self.planned) {
            let target = self.estimator.estimate();
            // The discount came from a validated image and the settings were checked
            // by the caller's first plan; a refusal leaves the table driving.
            if let Ok(p) = Planner::new(&self.reward, self.gamma, &target, self.config.plan) {
                self.running = Some((p, target));
                self.status.started = self.status.started.saturating_add(1);
                if self.status.first_start_step.is_none() {
                    self.status.first_start_step = Some(self.steps);
                }
            }
        }
    }

    /// Spend at most the budget's backups on the plan under way (nothing when none
    /// runs). Returns whether a plan finished in this slice (its policy drives from the
    /// next step on).
    pub fn slice(&mut self) -> bool {
        self.slice_of(self.config.budget)
    }

    /// [`Replanner::slice`] with another budget: at most `budget` backups (at least one
    /// piece of work is always done). The result of a plan does not depend on how its
    /// work is cut, only when it finishes does.
    pub fn slice_of(&mut self, budget: u32) -> bool {
        let Some((planner, target)) = &mut self.running else {
            return false;
        };
        match planner.step(&self.reward, self.buffers, budget) {
            Ok(PlanStatus::Working) => false,
            Ok(PlanStatus::Done(report)) => {
                self.planned = *target;
                self.status.replans = self.status.replans.saturating_add(1);
                self.status.last_sweeps = report.sweeps();
                self.status.last_switch_step = Some(self.steps);
                if self.status.first_switch_step.is_none() {
                    self.status.first_switch_step = Some(self.steps);
                }
                self.running = None;
                true
            }
            // The reward is the one the plan was made with: cannot happen; drop the plan.
            Err(_) => {
                self.running = None;
                false
            }
        }
    }

    /// Whether a plan is under way.
    pub const fn planning(&self) -> bool {
        self.running.is_some()
    }

    /// The counts so far.
    pub const fn status(&self) -> &ReplanStatus {
        &self.status
    }

    /// The backups per control step of the settings.
    pub const fn budget(&self) -> u32 {
        self.config.budget
    }

    /// The counts and the estimate as the SMP statistics' `replan` group reports them.
    pub fn stats(&self) -> ReplanStats {
        ReplanStats {
            replans: u64::from(self.status.replans),
            plans_started: u64::from(self.status.started),
            last_sweeps: u64::from(self.status.last_sweeps),
            planning: self.planning(),
            estimate_ppm: Some(self.estimator.estimate_ppm()),
        }
    }

    /// The traffic estimate.
    pub const fn estimator(&self) -> &TrafficEstimator {
        &self.estimator
    }

    /// The traffic the driving policy was planned for.
    pub const fn planned(&self) -> &TrafficModel {
        &self.planned
    }

    /// The policy of the last finished plan, if one finished (to compare with the host's
    /// `hwirl replan`).
    pub fn policy(&self) -> Option<hwirl_core::table::PolicyTable<'_>> {
        self.buffers.policy()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Controller, Pilot};
    use hwirl_core::highway::LaneTraffic;
    use hwirl_core::image::{
        EXAMPLE_SECRET_KEY, ImageBuilder, MAX_IMAGE_LEN, SigningKey, example_public_key,
        write_example_reward_image,
    };
    use hwirl_core::style::Style;
    use hwirl_core::table::PackedPolicy;
    use std::boxed::Box;
    use std::vec;

    fn dense() -> TrafficModel {
        let lanes = [(0.4, 0.39), (0.6, 0.65), (0.8, 0.91)]
            .map(|(arrival, closing)| LaneTraffic { arrival, closing });
        TrafficModel::new(lanes).unwrap()
    }

    #[test]
    fn an_image_without_a_reward_never_replans() {
        let policy = PackedPolicy::from_policy(&Style::MN);
        let mut buf = vec![0u8; MAX_IMAGE_LEN];
        let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
        let n = ImageBuilder::new(&policy)
            .write_signed(&mut buf, &key)
            .unwrap();
        let image = ValidImage::validate(&buf[..n], &example_public_key()).unwrap();
        let mut buffers = Box::new(PlanBuffers::new());
        let r = Replanner::new(&image, &mut buffers, ReplanConfig::default()).unwrap();
        assert!(r.is_none());
    }

    /// In dense traffic the estimate leaves the band, a plan runs in slices of the
    /// budget and switches between two steps; from then on the plan drives; the first
    /// plan is what the planner plans cold for the traffic it was started for; a reset
    /// (a new re-planner on the same buffers) drives the image's table again.
    #[test]
    fn dense_traffic_replans_switches_between_steps_and_a_reset_returns_to_the_table() {
        let mut buf = vec![0u8; MAX_IMAGE_LEN];
        let n = write_example_reward_image(&mut buf).unwrap();
        let image = ValidImage::validate(&buf[..n], &example_public_key()).unwrap();
        let mut buffers = Box::new(PlanBuffers::new());
        let mut first = None;
        {
            let mut r = Replanner::new(&image, &mut buffers, ReplanConfig::default())
                .unwrap()
                .unwrap();
            let mut c = Controller::new(Pilot::Image(image), dense(), 3);
            for step in 0..2_000u32 {
                let state = c.summary().steps(); // steps so far
                assert_eq!(state, step);
                let planned = r.policy().map(|p| PackedPolicy::from_policy(&p));
                let (s, a) = c.step_replanning(&mut r);
                match &planned {
                    Some(p) => assert_eq!(a, p.table().action(s), "step {step}"),
                    None => assert_eq!(a, image.policy().action(s), "step {step}"),
                }
                if first.is_none() && r.status().replans == 1 {
                    first = Some((
                        *r.planned(),
                        PackedPolicy::from_policy(&r.policy().unwrap()),
                    ));
                }
            }
            let status = *r.status();
            assert!(
                status.first_start_step.is_some_and(|s| s <= 100),
                "{status:?}"
            );
            // 1,000 backups a step: one sweep a step, and a plan of a few hundred.
            let switched = status.first_switch_step.unwrap();
            assert!(
                switched - status.first_start_step.unwrap() <= 600,
                "{status:?}"
            );
            assert!(status.last_sweeps > 0);
        }
        let (traffic, policy) = first.unwrap();
        let reward = PlanReward::of(&image).unwrap();
        let gamma = PlanReward::discount_of(&image);
        let mut cold = Box::new(PlanBuffers::new());
        let mut planner = Planner::new(&reward, gamma, &traffic, PlanConfig::default()).unwrap();
        while let PlanStatus::Working = planner.step(&reward, &mut cold, 5_000).unwrap() {}
        assert_eq!(cold.policy().unwrap(), policy.table());
        // A reset: the table drives again.
        let r = Replanner::new(&image, &mut buffers, ReplanConfig::default())
            .unwrap()
            .unwrap();
        assert!(r.policy().is_none() && !r.planning());
        let s = State::from_index(1234).unwrap();
        assert_eq!(r.action(s), None);
    }
}
