//! The reward section of a validated image ([`RewardTable`]): `r(s,a)` for every pair as
//! int16 codes with one scale, for a vehicle that uses the reward without the projection.

use crate::highway::{ACTIONS, Action, State, pair_index};

/// The reward section of a validated image: `r(s,a)` as int16 codes with one scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardTable<'a> {
    scale: f32,
    values: &'a [u8],
}

impl<'a> RewardTable<'a> {
    /// A reward table over checked bytes: `values` holds 25000 little-endian i16 codes.
    pub(crate) const fn from_checked(scale: f32, values: &'a [u8]) -> RewardTable<'a> {
        RewardTable { scale, values }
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
