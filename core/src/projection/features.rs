//! The projection section of a validated image ([`Projection`]): the abstract feature
//! vector `phi(s,a)` of a pair (int8 codes and dequantized) and the learned reward
//! `R(s,a) = sum_i w_i s_i phi_i(s,a)` as a fixed-point dot product.

use super::MAX_FEATURES;
use crate::highway::{Action, PAIRS, State, pair_index};

/// Read the `i`-th little-endian f32 of `bytes` (0.0 past the end).
fn f32_at(bytes: &[u8], i: usize) -> f32 {
    let (chunks, _) = bytes.as_chunks::<4>();
    chunks.get(i).map_or(0.0, |&c| f32::from_le_bytes(c))
}

/// Up to [`MAX_FEATURES`] little-endian f32s of `bytes` into an array, zero past `d`.
fn f32_array(bytes: &[u8], d: usize) -> [f32; MAX_FEATURES] {
    let mut out = [0.0f32; MAX_FEATURES];
    for (i, slot) in out.iter_mut().enumerate().take(d) {
        *slot = f32_at(bytes, i);
    }
    out
}

/// Where a projection's int8 codes are, as the image stores them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Storage<'a> {
    /// `PAIRS * d` codes, pair-major: the codes of pair `p` are `values[p*d .. p*d + d]`.
    Dense { values: &'a [u8] },
    /// `pairs` is `n` strictly increasing little-endian u16 pair indices; the codes of the
    /// `k`-th stored pair are `values[k*d .. k*d + d]`; pairs not stored have all codes 0.
    Sparse { pairs: &'a [u8], values: &'a [u8] },
}

/// The projection section of a validated image: int8 codes of `E`, their scales, the
/// expert's `mu_E`, the centring term, the weights `w` and, under importance rating,
/// `sqrt(ev)`.
///
/// Every accessor is total: per-feature arrays have [`MAX_FEATURES`] entries, those past
/// [`Projection::features`] are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection<'a> {
    d: usize,
    gamma: f32,
    scales: [f32; MAX_FEATURES],
    mu_e: [f32; MAX_FEATURES],
    centre: [f32; MAX_FEATURES],
    w: [f32; MAX_FEATURES],
    sqrt_ev: Option<[f32; MAX_FEATURES]>,
    storage: Storage<'a>,
    /// Fixed-point reward coefficients: `c_i = round(w_i s_i scale_i / unit)`.
    coef: [i32; MAX_FEATURES],
    unit: f32,
}

/// Largest magnitude of a fixed-point reward coefficient: 2^24, an f32's precision.
const COEF_LIMIT: f32 = 16_777_216.0;

impl<'a> Projection<'a> {
    /// Assemble a projection from the checked parts of an image's projection section.
    /// `params` holds the f32 arrays scales, mu_E, centre, w and (if `importance`)
    /// sqrt(ev), `d` each; `d <= MAX_FEATURES` and every check of the image format has
    /// passed.
    pub(crate) fn from_checked(
        d: usize,
        gamma: f32,
        importance: bool,
        params: &'a [u8],
        storage: Storage<'a>,
    ) -> Projection<'a> {
        let d = d.min(MAX_FEATURES);
        let array = |k: usize| {
            f32_array(
                params
                    .get(k.saturating_mul(d.saturating_mul(4))..)
                    .unwrap_or(&[]),
                d,
            )
        };
        let (scales, mu_e, centre, w) = (array(0), array(1), array(2), array(3));
        let sqrt_ev = importance.then(|| array(4));
        let mut k = [0.0f32; MAX_FEATURES];
        for (i, ki) in k.iter_mut().enumerate().take(d) {
            let s = sqrt_ev.map_or(1.0, |e| e.get(i).copied().unwrap_or(0.0));
            *ki = w.get(i).copied().unwrap_or(0.0) * s * scales.get(i).copied().unwrap_or(0.0);
        }
        let largest = k.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        let unit = if largest > 0.0 && largest.is_finite() {
            largest / COEF_LIMIT
        } else {
            0.0
        };
        let mut coef = [0i32; MAX_FEATURES];
        if unit > 0.0 {
            for (c, ki) in coef.iter_mut().zip(k) {
                // |ki / unit| <= 2^24: the cast is exact after rounding.
                *c = libm::roundf(ki / unit) as i32;
            }
        }
        Projection {
            d,
            gamma,
            scales,
            mu_e,
            centre,
            w,
            sqrt_ev,
            storage,
            coef,
            unit,
        }
    }

    /// The number of abstract features `d` (`1..=16`).
    pub const fn features(&self) -> usize {
        self.d
    }

    /// The discount `gamma` of the feature expectations this projection was trained with.
    pub const fn gamma(&self) -> f32 {
        self.gamma
    }

    /// Whether importance rating was used (the reward scales feature `i` by
    /// `sqrt(ev_i)`).
    pub const fn importance(&self) -> bool {
        self.sqrt_ev.is_some()
    }

    /// Whether `E` is stored sparsely (sorted pair indices and their codes).
    pub const fn is_sparse(&self) -> bool {
        matches!(self.storage, Storage::Sparse { .. })
    }

    /// How many pairs have stored codes (25000 when dense).
    pub fn stored_pairs(&self) -> usize {
        match self.storage {
            Storage::Dense { .. } => PAIRS,
            Storage::Sparse { pairs, .. } => pairs.len() / 2,
        }
    }

    /// The quantization scale of each feature.
    pub const fn scales(&self) -> [f32; MAX_FEATURES] {
        self.scales
    }

    /// The expert's abstract feature expectation `mu_E = E^T (zeta_E - mean zeta)`.
    pub const fn mu_e(&self) -> [f32; MAX_FEATURES] {
        self.mu_e
    }

    /// The centring term `E^T mean zeta`: the abstract feature expectation of a policy is
    /// `E^T zeta - centre`.
    pub const fn centre(&self) -> [f32; MAX_FEATURES] {
        self.centre
    }

    /// The reward weights `w`.
    pub const fn w(&self) -> [f32; MAX_FEATURES] {
        self.w
    }

    /// The feature weights `s_i` of the reward and the style distance: `sqrt(ev_i)` under
    /// importance rating, else 1.
    pub fn feature_weights(&self) -> [f32; MAX_FEATURES] {
        match self.sqrt_ev {
            Some(s) => s,
            None => {
                let mut ones = [0.0; MAX_FEATURES];
                for x in ones.iter_mut().take(self.d) {
                    *x = 1.0;
                }
                ones
            }
        }
    }

    /// `sqrt(ev_i)` when importance rating was used.
    pub const fn sqrt_ev(&self) -> Option<[f32; MAX_FEATURES]> {
        self.sqrt_ev
    }

    /// The int8 codes of `phi(pair)` for a dense pair index (`0..25000`); zero for pairs
    /// not stored and for indices out of range.
    pub fn quantized_pair(&self, pair: usize) -> [i8; MAX_FEATURES] {
        let mut out = [0i8; MAX_FEATURES];
        let d = self.d;
        let row = match self.storage {
            Storage::Dense { values } => Some((values, pair)),
            Storage::Sparse { pairs, values } => {
                let (indices, _) = pairs.as_chunks::<2>();
                u16::try_from(pair)
                    .ok()
                    .and_then(|p| {
                        indices
                            .binary_search_by_key(&p, |&c| u16::from_le_bytes(c))
                            .ok()
                    })
                    .map(|k| (values, k))
            }
        };
        if let Some((values, k)) = row {
            let start = k.saturating_mul(d);
            if let Some(codes) = values.get(start..start.saturating_add(d)) {
                for (o, &c) in out.iter_mut().zip(codes) {
                    *o = c as i8;
                }
            }
        }
        out
    }

    /// The int8 codes of `phi(state, action)`: the abstract feature vector in fixed point
    /// (feature `i` is `code_i * scale_i`).
    pub fn quantized(&self, state: State, action: Action) -> [i8; MAX_FEATURES] {
        self.quantized_pair(pair_index(state, action))
    }

    /// The abstract feature vector `phi(state, action)`, dequantized.
    pub fn phi(&self, state: State, action: Action) -> [f32; MAX_FEATURES] {
        let q = self.quantized(state, action);
        let mut out = [0.0f32; MAX_FEATURES];
        for ((o, &c), s) in out.iter_mut().zip(&q).zip(self.scales) {
            *o = f32::from(c) * s;
        }
        out
    }

    /// The reward in fixed point: `sum_i c_i code_i`; the reward is this times
    /// [`Projection::reward_unit`].
    pub fn reward_fixed(&self, state: State, action: Action) -> i64 {
        self.reward_fixed_pair(pair_index(state, action))
    }

    /// The value of one unit of [`Projection::reward_fixed`].
    pub const fn reward_unit(&self) -> f32 {
        self.unit
    }

    /// [`Projection::reward_fixed`] of a dense pair index (0 out of range).
    pub(crate) fn reward_fixed_pair(&self, pair: usize) -> i64 {
        let q = self.quantized_pair(pair);
        q.iter().zip(self.coef).fold(0i64, |acc, (&c, k)| {
            // |k| <= 2^24 and |c| <= 128 over at most 16 terms: far inside i64.
            acc.saturating_add(i64::from(k).saturating_mul(i64::from(c)))
        })
    }

    /// A bound on `|reward_fixed|` over every pair and every code an image can hold:
    /// `128 * sum_i |c_i|` (at most `2^35`).
    pub(crate) fn reward_fixed_bound(&self) -> i64 {
        self.coef.iter().fold(0i64, |acc, &k| {
            acc.saturating_add(i64::from(k).saturating_abs().saturating_mul(128))
        })
    }

    /// The reward `R(s,a) = sum_i w_i s_i phi_i(s,a)` of the dequantized features, computed
    /// in fixed point (relative error about 2^-24 of the largest term).
    pub fn reward(&self, state: State, action: Action) -> f32 {
        self.reward_fixed(state, action) as f32 * self.unit
    }
}
