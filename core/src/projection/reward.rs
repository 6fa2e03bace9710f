//! The reward section of a validated image ([`RewardTable`]): `r(s,a)` for every pair as
//! int16 codes with one scale, for a vehicle that uses the reward without the projection,
//! and how the reward was learned ([`RewardOrigin`]: its discount and [`RewardForm`]).

use crate::highway::{ACTIONS, Action, State, pair_index};

/// The form of a learned reward, as a reward section of encoding 1 records it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum RewardForm {
    /// Linear in the features, `r = phi . w` (projection, max-margin, maxent, MWAL).
    Linear = 0,
    /// Not linear in the features: a learned table (deep-maxent's network).
    NonLinear = 1,
}

impl RewardForm {
    /// The form with byte `b`, or `None` for a byte no form has.
    pub const fn from_byte(b: u8) -> Option<RewardForm> {
        match b {
            0 => Some(RewardForm::Linear),
            1 => Some(RewardForm::NonLinear),
            _ => None,
        }
    }

    /// The form's byte in the reward section.
    pub const fn byte(self) -> u8 {
        self as u8
    }

    /// Lower-case name: "linear", "non-linear".
    pub const fn name(self) -> &'static str {
        match self {
            RewardForm::Linear => "linear",
            RewardForm::NonLinear => "non-linear",
        }
    }
}

/// How a reward was learned: what a reward section of encoding 1 carries besides the
/// codes, so that a vehicle plans the reward with the discount it was learned with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardOrigin {
    /// The discount `gamma` the reward was learned with, in `(0, 1 - 2^-20]`
    /// ([`is_valid_discount`](super::is_valid_discount), as the projection's gamma).
    pub discount: f32,
    /// Whether the reward is linear in the features.
    pub form: RewardForm,
}

/// The reward section of a validated image: `r(s,a)` as int16 codes with one scale, and
/// (encoding 1) the discount and form it was learned with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardTable<'a> {
    scale: f32,
    values: &'a [u8],
    origin: Option<RewardOrigin>,
}

impl<'a> RewardTable<'a> {
    /// A reward table over checked bytes: `values` holds 25000 little-endian i16 codes.
    pub(crate) const fn from_checked(scale: f32, values: &'a [u8]) -> RewardTable<'a> {
        RewardTable {
            scale,
            values,
            origin: None,
        }
    }

    /// The same table with the checked `origin` of its section (encoding 1).
    pub(crate) const fn with_origin(mut self, origin: RewardOrigin) -> RewardTable<'a> {
        self.origin = Some(origin);
        self
    }

    /// How the reward was learned, if its section records it (encoding 1; `None` for an
    /// image of encoding 0, which a vehicle plans with the projection's gamma or
    /// [`DEFAULT_DISCOUNT`](crate::planner::DEFAULT_DISCOUNT)).
    pub const fn origin(&self) -> Option<RewardOrigin> {
        self.origin
    }

    /// The quantization scale.
    pub const fn scale(&self) -> f32 {
        self.scale
    }

    /// The int16 code of `r(pair)` for a dense pair index (0 out of range).
    pub fn quantized_pair(&self, pair: usize) -> i16 {
        let (codes, _) = self.values.as_chunks::<2>();
        codes.get(pair).map_or(0, |&c| i16::from_le_bytes(c))
    }

    /// The int16 codes of the five actions of a dense state index (0 out of range).
    #[inline]
    pub(crate) fn quantized_state(&self, state: usize) -> [i16; ACTIONS] {
        let (states, _) = self.values.as_chunks::<{ 2 * ACTIONS }>();
        let Some(row) = states.get(state) else {
            return [0; ACTIONS];
        };
        let (codes, _) = row.as_chunks::<2>();
        let mut out = [0i16; ACTIONS];
        for (o, &c) in out.iter_mut().zip(codes) {
            *o = i16::from_le_bytes(c);
        }
        out
    }

    /// The reward `r(state, action)`, dequantized.
    pub fn reward(&self, state: State, action: Action) -> f32 {
        f32::from(self.quantized_pair(pair_index(state, action))) * self.scale
    }
}
