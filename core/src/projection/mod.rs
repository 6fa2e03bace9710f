//! The quantized abstract-feature projection and what a vehicle computes with it.
//!
//! Training (paper, section 3) finds `d` principal directions `e_1..e_d` of the
//! demonstrations' state-action feature expectations; the abstract feature vector of a
//! pair is `phi(s,a) = [e_1..e_d]^T Phi(s,a)`, i.e. `phi_i(s,a)` is the `(s,a)` component of
//! `e_i`, and the learned reward is `R(s,a) = sum_i w_i s_i phi_i(s,a)` with `s_i = sqrt(ev_i)`
//! under importance rating (the paper's modification) and `s_i = 1` without it.
//!
//! On the vehicle, `phi` is stored as int8 with one f32 scale per feature (symmetric, zero
//! point 0): `phi_i ~ q_i * scale_i` with `|q_i * scale_i - phi_i| <= scale_i / 2`
//! ([`SymmetricQuantizer`]). This module computes from that, without allocating:
//!
//! * the abstract feature vector of a pair, [`Projection::quantized`] (the int8 codes, the
//!   fixed-point form) and [`Projection::phi`] (dequantized);
//! * the reward of a pair, [`Projection::reward`], as an integer dot product of the codes
//!   with fixed-point coefficients `c_i ~ w_i s_i scale_i / unit` and one multiplication by
//!   `unit` at the end;
//! * a running discounted abstract-feature expectation of the vehicle's own recent driving
//!   and its distance to the expert's `mu_E`, [`StyleTracker`]: integer-only per control step,
//!   floats only when the figure is read.
//!
//! The number of abstract features is at most [`MAX_FEATURES`] = 16: PCA over the 17
//! centred training demonstrations has at most 16 non-zero components, so every
//! per-feature quantity fits a fixed array.
//!
//! ```
//! use hwirl_core::projection::SymmetricQuantizer;
//!
//! let values = [0.5, -0.25, 0.013, 0.0];
//! let q = SymmetricQuantizer::int8_for(values.iter().copied()).unwrap();
//! for x in values {
//!     let code = q.quantize_i8(x);
//!     assert!((q.dequantize(i32::from(code)) - x).abs() <= f64::from(q.scale()) / 2.0);
//! }
//! assert_eq!(q.quantize_i8(0.5), 127);
//! ```
//!
//! # Where things are
//!
//! | file | what it holds |
//! | --- | --- |
//! | `mod.rs` | these docs, the limits ([`MAX_FEATURES`], [`MAX_DISCOUNT`], ...) and the checks images use |
//! | `quantize.rs` | [`SymmetricQuantizer`], [`QuantizeError`], [`max_abs`] |
//! | `features.rs` | [`Projection`]: `phi(s,a)` and the fixed-point reward of a pair |
//! | `reward.rs` | [`RewardTable`]: the quantized reward section; [`RewardOrigin`], [`RewardForm`]: how it was learned |
//! | `deviation.rs` | [`StyleTracker`]: the style deviation a vehicle reports |
//!
//! Every public item is re-exported here: its path is `hwirl_core::projection::Item`.

mod deviation;
mod features;
mod quantize;
mod reward;

pub use deviation::StyleTracker;
pub use features::Projection;
pub(crate) use features::Storage;
pub use quantize::{QuantizeError, SymmetricQuantizer, max_abs};
pub use reward::{RewardForm, RewardOrigin, RewardTable};

/// The largest number of abstract features `d` an image may carry (see the module docs).
pub const MAX_FEATURES: usize = 16;

/// Largest int8 code: symmetric quantization uses `-127..=127` and never -128.
pub const INT8_LIMIT: i32 = 127;
/// Largest int16 code: symmetric quantization uses `-32767..=32767` and never -32768.
pub const INT16_LIMIT: i32 = 32_767;

/// The largest discount a [`StyleTracker`] (and an image's projection) accepts,
/// `1 - 2^-20` (a horizon of about a million steps); it keeps the tracker's fixed-point
/// sums inside `i64`.
pub const MAX_DISCOUNT: f32 = 1.0 - 1.0 / 1_048_576.0;

/// A quantization scale as images require it: finite and positive.
pub fn is_valid_scale(scale: f32) -> bool {
    scale.is_finite() && scale > 0.0
}

/// A discount as images and [`StyleTracker`] require it: in `(0, MAX_DISCOUNT]`.
pub fn is_valid_discount(gamma: f32) -> bool {
    gamma > 0.0 && gamma <= MAX_DISCOUNT
}

#[cfg(test)]
mod tests;
