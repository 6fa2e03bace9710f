//! The rewards a plan reads: an image's reward section or its projection.

use crate::highway::ACTIONS;
use crate::image::ValidImage;
use crate::projection::{Projection, RewardTable};

/// The discount of an image whose reward records none (a reward section of encoding 0)
/// and that has no projection: 0.999, the host's default `gamma` (a horizon of 1,000
/// steps).
pub const DEFAULT_DISCOUNT: f32 = 0.999;

/// The reward a [`Planner`](super::Planner) plans for, from a validated image.
// The projection variant is larger (its per-feature arrays, about 440 bytes), but a
// reward is made once per plan and passed by reference: boxing is not an option without
// an allocator.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanReward<'a> {
    /// The image's reward section: int16 codes with one scale.
    Table(RewardTable<'a>),
    /// The image's projection: `R(s,a) = sum_i w_i s_i phi_i(s,a)` in fixed point.
    Projection(Projection<'a>),
}

impl<'a> PlanReward<'a> {
    /// The reward an image carries: its reward section if it has one, else its
    /// projection; `None` for an image with neither (it can only replay its table).
    pub fn of(image: &ValidImage<'a>) -> Option<PlanReward<'a>> {
        image
            .reward()
            .map(PlanReward::Table)
            .or_else(|| image.projection().map(PlanReward::Projection))
    }

    /// The discount a vehicle plans an image's reward with, the one it was learned with
    /// as far as the image records it: its reward section's discount (encoding 1), else
    /// its projection's `gamma`, else (an older image: a reward section of encoding 0
    /// without a projection) [`DEFAULT_DISCOUNT`].
    pub fn discount_of(image: &ValidImage<'_>) -> f32 {
        image
            .reward()
            .and_then(|r| r.origin())
            .map(|o| o.discount)
            .or_else(|| image.projection().map(|p| p.gamma()))
            .unwrap_or(DEFAULT_DISCOUNT)
    }

    /// A bound on `|raw|` for any bytes the image format accepts.
    pub(super) fn raw_bound(&self) -> i64 {
        match self {
            PlanReward::Table(_) => 1 << 15,
            PlanReward::Projection(p) => p.reward_fixed_bound(),
        }
    }

    /// The reward of one raw unit.
    pub(super) fn raw_unit(&self) -> f32 {
        match self {
            PlanReward::Table(t) => t.scale(),
            PlanReward::Projection(p) => p.reward_unit(),
        }
    }
}

/// The raw integer rewards of a state's five actions, as each kind of reward stores them.
pub(super) trait RawReward {
    /// The raw rewards of the actions of state `s` (a dense index; 0 out of range).
    fn raw_state(&self, s: usize) -> [i64; ACTIONS];
}

impl RawReward for RewardTable<'_> {
    #[inline]
    fn raw_state(&self, s: usize) -> [i64; ACTIONS] {
        self.quantized_state(s).map(i64::from)
    }
}

impl RawReward for Projection<'_> {
    #[inline]
    fn raw_state(&self, s: usize) -> [i64; ACTIONS] {
        let first = s.saturating_mul(ACTIONS);
        let mut out = [0i64; ACTIONS];
        for (a, x) in out.iter_mut().enumerate() {
            *x = self.reward_fixed_pair(first.saturating_add(a));
        }
        out
    }
}

// The tests' reference sweep reads any reward through one type.
#[cfg(test)]
impl RawReward for PlanReward<'_> {
    fn raw_state(&self, s: usize) -> [i64; ACTIONS] {
        match self {
            PlanReward::Table(t) => t.raw_state(s),
            PlanReward::Projection(p) => p.raw_state(s),
        }
    }
}
