//! A learned reward as a vehicle holds it, planned again for other traffic: the int16
//! reward section of a validated image ([`RewardImage`]), planned by the core's
//! fixed-point planner ([`plan_fixed`]), and the same quantized reward as the host's f64
//! value iteration reads it ([`RewardImage::dequantized`]).
//!
//! `hwirl transfer` and the planner's agreement test (`tests/tests/planner.rs`) both go
//! this one way: learned reward -> image (the reward quantized exactly as `hwirl export
//! --with-reward` quantizes it) -> [`PlanReward`] -> [`Planner`], run to the end.
//!
//! ```
//! use hwirl::core::highway::{ACTIONS, STATES, TrafficModel};
//! use hwirl::core::planner::PlanBuffers;
//! use hwirl::core::style::Style;
//! use hwirl::image::{RewardImage, plan_fixed};
//! use hwirl::policy::TabularPolicy;
//!
//! // -1 for every pair but those of the middle lane's states.
//! let reward: Vec<f64> = (0..STATES * ACTIONS)
//!     .map(|pair| if (pair / ACTIONS) / 1000 == 2 { 0.0 } else { -1.0 })
//!     .collect();
//! let table = TabularPolicy::from_policy(&Style::LN);
//! let image = RewardImage::new(&table, &reward, "LN").unwrap();
//! let plan = plan_fixed(&image.plan_reward().unwrap(), 0.9, &TrafficModel::DEFAULT,
//!     &mut PlanBuffers::new()).unwrap();
//! assert!(plan.report.converged());
//! assert_eq!(plan.policy.actions()[0].index(), 2); // from lane 0, steer to the middle
//! ```

use hwirl_core::highway::{Action, PAIRS, State, TrafficModel};
use hwirl_core::image::{EXAMPLE_SECRET_KEY, ImageError, SigningKey, ValidImage};
use hwirl_core::planner::{PlanBuffers, PlanConfig, PlanError, PlanReport, PlanReward};
use hwirl_core::planner::{PlanStatus, Planner};

use super::export::{ExportError, ExportInput, RewardData, build_image};
use crate::policy::TabularPolicy;
use hwirl_core::table::PackedPolicy;

/// Backups a [`plan_fixed`] hands the planner per call (it runs to the end: the slice
/// size changes nothing but the number of calls).
const SLICE: u32 = 1000;

/// Why a learned reward could not be planned as the vehicle plans it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplanError {
    /// The reward could not be put into an image (wrong length, not finite).
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The image just built does not validate.
    #[error("the image of the reward does not validate: {0}")]
    Image(ImageError),
    /// The image has no reward section.
    #[error("the image has no reward to plan")]
    NoReward,
    /// The planner refused its settings.
    #[error("fixed-point planner: {0}")]
    Plan(PlanError),
}

/// A signed image holding a learned reward's int16 reward section (and the table it was
/// learned with), built in memory with the example key: it never leaves the process, so
/// the key only makes it an image the validator accepts.
#[derive(Debug, Clone)]
pub struct RewardImage {
    bytes: Vec<u8>,
}

impl RewardImage {
    /// The image of `table` with `reward` (25000 values in pair-index order) as its
    /// reward section, for style name `style`.
    ///
    /// # Errors
    /// [`ReplanError`] when the reward cannot be quantized or the image does not validate.
    pub fn new(table: &TabularPolicy, reward: &[f64], style: &str) -> Result<Self, ReplanError> {
        let input = ExportInput {
            reward: Some(RewardData::values(reward)),
            ..ExportInput::policy_only(table, style, 1)
        };
        let bytes = build_image(&input, &Self::key())?.bytes;
        let image = RewardImage { bytes };
        image.image()?;
        Ok(image)
    }

    fn key() -> SigningKey {
        SigningKey::from_bytes(&EXAMPLE_SECRET_KEY)
    }

    /// The validated image.
    ///
    /// # Errors
    /// [`ReplanError::Image`] (not for an image [`RewardImage::new`] returned).
    pub fn image(&self) -> Result<ValidImage<'_>, ReplanError> {
        ValidImage::validate(&self.bytes, &Self::key().verifying_key()).map_err(ReplanError::Image)
    }

    /// The reward the fixed-point planner plans: the image's reward section.
    ///
    /// # Errors
    /// [`ReplanError`] (not for an image [`RewardImage::new`] returned).
    pub fn plan_reward(&self) -> Result<PlanReward<'_>, ReplanError> {
        self.image()?
            .reward()
            .map(PlanReward::Table)
            .ok_or(ReplanError::NoReward)
    }

    /// The reward section dequantized: `code * scale` for the 25000 pairs, in f64 (the
    /// reward the host plans when it must plan exactly what the vehicle plans).
    ///
    /// # Errors
    /// [`ReplanError`] (not for an image [`RewardImage::new`] returned).
    pub fn dequantized(&self) -> Result<Vec<f64>, ReplanError> {
        let image = self.image()?;
        let table = image.reward().ok_or(ReplanError::NoReward)?;
        let scale = f64::from(table.scale());
        Ok((0..PAIRS)
            .map(|pair| f64::from(table.quantized_pair(pair)) * scale)
            .collect())
    }
}

/// `hwirl replan`: plan the reward of image `bytes` (its reward section, else its
/// projection) in `traffic` with the core's fixed-point planner, as the vehicle plans it
/// (the discount [`PlanReward::discount_of`], [`PlanConfig::default`], from a cold
/// start: what `hwirl-fw drive --replan` plans first after a boot). The image is checked
/// against `key` when given, else without its signature.
///
/// # Errors
/// [`ReplanError::Image`] for an image that does not validate, [`ReplanError::NoReward`]
/// for one without a reward.
pub fn replan_image(
    bytes: &[u8],
    key: Option<&hwirl_core::image::PublicKey>,
    traffic: &TrafficModel,
) -> Result<FixedPlan, ReplanError> {
    let image = match key {
        Some(k) => ValidImage::validate(bytes, k),
        None => ValidImage::validate_unauthenticated(bytes).map(|u| *u.contents()),
    }
    .map_err(ReplanError::Image)?;
    let reward = PlanReward::of(&image).ok_or(ReplanError::NoReward)?;
    let gamma = PlanReward::discount_of(&image);
    plan_fixed(&reward, gamma, traffic, &mut PlanBuffers::new())
}

impl FixedPlan {
    /// SHA-256 of the plan's policy packed as the image format packs it (1,500 bytes):
    /// what `hwirl-fw drive --json` reports for its plans (`first_plan_sha256`).
    pub fn policy_sha256(&self) -> [u8; 32] {
        let mut actions = [Action::ALL[0]; hwirl_core::highway::STATES];
        actions.copy_from_slice(self.policy.actions());
        hwirl_core::image::sha256(PackedPolicy::pack(&actions).as_bytes())
    }
}

/// A finished fixed-point plan: how it ended and its policy.
#[derive(Debug, Clone)]
pub struct FixedPlan {
    /// Sweeps, convergence and the error bounds of the plan.
    pub report: PlanReport,
    /// The plan's greedy policy.
    pub policy: TabularPolicy,
}

/// Plan `reward` at discount `gamma` in `traffic` with the core's fixed-point planner
/// ([`PlanConfig::default`]), in slices until it finishes, into `buffers` (warm from
/// their values when those are a plan of the same reward and discount).
///
/// # Errors
/// [`ReplanError::Plan`] for a discount the planner refuses.
pub fn plan_fixed(
    reward: &PlanReward<'_>,
    gamma: f32,
    traffic: &TrafficModel,
    buffers: &mut PlanBuffers,
) -> Result<FixedPlan, ReplanError> {
    let mut planner =
        Planner::new(reward, gamma, traffic, PlanConfig::default()).map_err(ReplanError::Plan)?;
    let report = loop {
        match planner.step(reward, buffers, SLICE) {
            Ok(PlanStatus::Done(report)) => break report,
            Ok(PlanStatus::Working) => {}
            Err(e) => return Err(ReplanError::Plan(e)),
        }
    };
    let table = buffers.policy().ok_or(ReplanError::NoReward)?;
    let actions: Vec<Action> = State::all().map(|s| table.action(s)).collect();
    let policy = TabularPolicy::from_actions(actions).ok_or(ReplanError::NoReward)?;
    Ok(FixedPlan { report, policy })
}
