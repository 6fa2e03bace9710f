//! Why an export failed: [`ProjectionError`] (the projection's values) and
//! [`ExportError`] (the whole export: inputs, the core's builder, the file).

use std::path::PathBuf;

use hwirl_core::highway::PAIRS;
use hwirl_core::image::BuildError;
use hwirl_core::projection::{MAX_FEATURES, QuantizeError};

/// Why projection data cannot go into an image: the values that are wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProjectionError {
    /// An eigenvector without one component per pair.
    #[error("eigenvector {eigenvector} has {found} components, expected {}", PAIRS)]
    Components {
        /// Which eigenvector.
        eigenvector: usize,
        /// Its number of components.
        found: usize,
    },
    /// No abstract feature, or more than an image holds.
    #[error("d = {0} abstract features, expected 1..={max}", max = MAX_FEATURES)]
    Features(usize),
    /// A vector (`ev`, `mu_e`, `centre`, `w`) without one value per abstract feature.
    #[error("{name} has {found} values, expected d = {d}")]
    Length {
        /// The vector.
        name: &'static str,
        /// Its length.
        found: usize,
        /// The number of abstract features.
        d: usize,
    },
    /// A value that is NaN or infinite.
    #[error("{name}[{index}] = {value} is not finite")]
    NotFinite {
        /// The vector.
        name: &'static str,
        /// The index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A negative eigenvalue.
    #[error("eigenvalue ev[{index}] = {value} is negative")]
    NegativeEigenvalue {
        /// The index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A discount outside `(0, 1)`.
    #[error("gamma = {0} is not in (0, 1)")]
    Gamma(f64),
    /// A discount whose `f32` is above [`MAX_DISCOUNT`](hwirl_core::projection::MAX_DISCOUNT).
    #[error("gamma = {0} is too close to 1 for an image (at most 1 - 2^-20)")]
    GammaNearOne(f64),
    /// A dense `E` without `PAIRS x d` values.
    #[error("dense E has {found} values, expected {} x {d}", PAIRS)]
    Dense {
        /// Its number of values.
        found: usize,
        /// The number of abstract features.
        d: usize,
    },
    /// A sparse `E` without `d` values per stored pair.
    #[error("sparse E has {found} values for {pairs} pairs, expected {pairs} x {d}")]
    Sparse {
        /// Its number of values.
        found: usize,
        /// Its number of pairs.
        pairs: usize,
        /// The number of abstract features.
        d: usize,
    },
    /// A sparse `E` whose pairs are not increasing, or not all below `PAIRS`.
    #[error(
        "sparse E: pair {pair} at position {position} is not increasing below {}",
        PAIRS
    )]
    PairOrder {
        /// The pair.
        pair: usize,
        /// Its position in the list.
        position: usize,
    },
    /// A value that does not fit an `f32` (finite as an `f64`, infinite as an `f32`).
    #[error("{name}[{index}] = {value} does not fit an f32")]
    F32 {
        /// The vector (`sqrt(ev)` for the importance weights).
        name: &'static str,
        /// The index.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// Why an image could not be exported.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The projection data is inconsistent.
    #[error("projection data: {0}")]
    Projection(#[from] ProjectionError),
    /// The reward does not have one value per pair: its length.
    #[error("reward: {0} values, expected one per pair ({pairs})", pairs = PAIRS)]
    Reward(usize),
    /// Values could not be quantized.
    #[error("cannot quantize {what}: {source}")]
    Quantize {
        /// Which values.
        what: String,
        /// Why.
        source: QuantizeError,
    },
    /// The core's builder refused the input.
    #[error("cannot build the image: {0}")]
    Build(#[from] BuildError),
    /// A reward or projection section was asked for a learner that learns no reward.
    #[error("learner {0} learns no reward: the image can hold its policy only")]
    NoReward(String),
    /// A projection section was asked for a learner whose reward is not linear in the
    /// features: it has no weights `w` for the vehicle to recompute the reward from.
    #[error(
        "learner {0} learns a non-linear reward, which has no weights w for a projection section: export its reward table (--with-reward) without --with-projection"
    )]
    NotLinear(String),
    /// The training fingerprint's record did not serialize as JSON (the serializer's
    /// message): no image is made with the hash of an empty record.
    #[error("the training fingerprint's record does not serialize: {0}")]
    Fingerprint(String),
    /// Writing the image failed.
    #[error("{path}: cannot write: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}
