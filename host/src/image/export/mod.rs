//! Export of policy images: quantize what training produced, pack it, sign it, write it.
//!
//! The input is plain values ([`ExportInput`]): a tabular policy, the header fields, and
//! optionally the training's projection ([`ProjectionData`]: `E`, eigenvalues, `mu_E`, the
//! centring term, `w`, gamma) and its reward over the 25000 pairs ([`RewardData`], with the
//! discount and form it was learned with when known). Each abstract feature is
//! quantized to int8 with its own scale, the reward to int16
//! ([`hwirl_core::projection::SymmetricQuantizer`]); the image itself is written by the
//! core's [`ImageBuilder`], so host and firmware share one definition of the format.
//!
//! ```
//! use hwirl::core::image::{SigningKey, ValidImage};
//! use hwirl::core::style::Style;
//! use hwirl::image::{ExportInput, build_image};
//! use hwirl::policy::TabularPolicy;
//!
//! let policy = TabularPolicy::from_policy(&Style::LM3);
//! let key = SigningKey::from_bytes(&[9; 32]);
//! let exported = build_image(&ExportInput::policy_only(&policy, "LM3", 3), &key).unwrap();
//! let image = ValidImage::validate(&exported.bytes, &key.verifying_key()).unwrap();
//! assert_eq!((image.sequence(), image.style_name()), (3, "LM3"));
//! ```

use std::path::Path;

use hwirl_core::highway::{Action, PAIRS, STATES, TrafficModel};
use hwirl_core::image::{
    Codes, FINGERPRINT_LEN, ImageBuilder, ImageVersion, QuantizedProjection, QuantizedReward,
    SigningKey,
};
use hwirl_core::projection::{MAX_DISCOUNT, MAX_FEATURES, RewardOrigin, SymmetricQuantizer};
use hwirl_core::table::PackedPolicy;
use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::io::files::write_bytes_atomically;

mod error;
use crate::policy::TabularPolicy;
pub use error::{ExportError, ProjectionError};

/// The projection matrix `E` (pair -> d values), as training produces it.
#[derive(Debug, Clone, PartialEq)]
pub enum FeatureMatrix {
    /// All 25000 rows, pair-major: `values[p * d + i]` is `phi_i` of pair `p`
    /// (`p = state * 5 + action`), i.e. the `p`-th component of eigenvector `e_i`.
    Dense(Vec<f64>),
    /// Only the listed pairs (strictly increasing, below 25000); all others are zero.
    /// `values[k * d + i]` is `phi_i` of `pairs[k]`.
    Sparse {
        /// The pairs with non-zero rows.
        pairs: Vec<usize>,
        /// Their rows, `pairs.len() * d` values.
        values: Vec<f64>,
    },
}

/// What training produced for the projection section (paper, sections 3 and 4).
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectionData {
    /// Number of abstract features, `1..=16`.
    pub d: usize,
    /// The projection `E`.
    pub e: FeatureMatrix,
    /// The eigenvalues `ev_1..ev_d` (non-negative).
    pub ev: Vec<f64>,
    /// The expert's abstract feature expectation `mu_E = E^T (zeta_E - mean zeta)`.
    pub mu_e: Vec<f64>,
    /// The centring term `E^T mean zeta` (so a policy's `mu` is `E^T zeta - centre`).
    pub centre: Vec<f64>,
    /// The reward weights `w` found by IRL.
    pub w: Vec<f64>,
    /// Whether importance rating was used: the reward is `sum_i w_i sqrt(ev_i) phi_i`.
    pub importance: bool,
    /// The discount of the feature expectations.
    pub gamma: f64,
}

impl ProjectionData {
    /// Build the dense `E` from `d` eigenvectors of 25000 components each (the form PCA
    /// returns them in).
    pub fn dense_from_eigenvectors(
        eigenvectors: &[Vec<f64>],
    ) -> Result<FeatureMatrix, ExportError> {
        let d = eigenvectors.len();
        if let Some(i) = eigenvectors.iter().position(|e| e.len() != PAIRS) {
            return Err(ProjectionError::Components {
                eigenvector: i,
                found: eigenvectors[i].len(),
            }
            .into());
        }
        let mut values = vec![0.0; PAIRS * d];
        for (i, e) in eigenvectors.iter().enumerate() {
            for (p, &x) in e.iter().enumerate() {
                values[p * d + i] = x;
            }
        }
        Ok(FeatureMatrix::Dense(values))
    }

    /// The rows of `E` as `(pair, row)`, every pair once, in increasing order (rows not
    /// stored by a sparse matrix are absent, i.e. zero).
    fn rows(&self) -> Box<dyn Iterator<Item = (usize, &[f64])> + '_> {
        let d = self.d.max(1);
        match &self.e {
            FeatureMatrix::Dense(values) => Box::new(values.chunks_exact(d).enumerate()),
            FeatureMatrix::Sparse { pairs, values } => {
                Box::new(pairs.iter().copied().zip(values.chunks_exact(d)))
            }
        }
    }

    fn check(&self) -> Result<(), ExportError> {
        let d = self.d;
        let bad = |e: ProjectionError| Err(ExportError::Projection(e));
        if d == 0 || d > MAX_FEATURES {
            return bad(ProjectionError::Features(d));
        }
        for (name, v) in [
            ("ev", &self.ev),
            ("mu_e", &self.mu_e),
            ("centre", &self.centre),
            ("w", &self.w),
        ] {
            if v.len() != d {
                return bad(ProjectionError::Length {
                    name,
                    found: v.len(),
                    d,
                });
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return bad(ProjectionError::NotFinite {
                    name,
                    index: i,
                    value: v[i],
                });
            }
        }
        if let Some(i) = self.ev.iter().position(|&x| x < 0.0) {
            return bad(ProjectionError::NegativeEigenvalue {
                index: i,
                value: self.ev[i],
            });
        }
        if !(self.gamma > 0.0 && self.gamma < 1.0) {
            return bad(ProjectionError::Gamma(self.gamma));
        }
        if self.gamma as f32 > MAX_DISCOUNT {
            return bad(ProjectionError::GammaNearOne(self.gamma));
        }
        match &self.e {
            FeatureMatrix::Dense(values) => {
                if values.len() != PAIRS * d {
                    return bad(ProjectionError::Dense {
                        found: values.len(),
                        d,
                    });
                }
            }
            FeatureMatrix::Sparse { pairs, values } => {
                if values.len() != pairs.len() * d {
                    return bad(ProjectionError::Sparse {
                        found: values.len(),
                        pairs: pairs.len(),
                        d,
                    });
                }
                if let Some(k) = (0..pairs.len())
                    .find(|&k| pairs[k] >= PAIRS || (k > 0 && pairs[k] <= pairs[k - 1]))
                {
                    return bad(ProjectionError::PairOrder {
                        pair: pairs[k],
                        position: k,
                    });
                }
            }
        }
        Ok(())
    }
}

/// A reward for the reward section: its values and, when known, how it was learned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardData<'a> {
    /// `r(s,a)` over the 25000 pairs in pair-index order.
    pub values: &'a [f64],
    /// The discount and form it was learned with: written as the section's encoding 1,
    /// so a vehicle plans it with that discount. `None` writes encoding 0 (a vehicle then
    /// plans with the projection's gamma or the default 0.999).
    pub origin: Option<RewardOrigin>,
}

impl<'a> RewardData<'a> {
    /// A reward whose discount and form are not known (encoding 0).
    pub const fn values(values: &'a [f64]) -> Self {
        RewardData {
            values,
            origin: None,
        }
    }

    /// A reward learned with `origin`'s discount and form (encoding 1).
    pub const fn learned(values: &'a [f64], origin: RewardOrigin) -> Self {
        RewardData {
            values,
            origin: Some(origin),
        }
    }
}

/// Everything an image is made of, as plain values.
#[derive(Debug, Clone, Copy)]
pub struct ExportInput<'a> {
    /// The policy.
    pub policy: &'a TabularPolicy,
    /// The style name (1..=16 printable ASCII characters).
    pub style: &'a str,
    /// The sequence number: the image's MCUboot security counter (the firmware boots the
    /// valid image with the highest and refuses older updates).
    pub sequence: u32,
    /// The image version in the MCUboot header.
    pub version: ImageVersion,
    /// The training fingerprint ([`fingerprint`] of the training configuration; zero when
    /// the policy did not come from training).
    pub fingerprint: [u8; FINGERPRINT_LEN],
    /// The projection section, if wanted.
    pub projection: Option<&'a ProjectionData>,
    /// The reward section, if wanted.
    pub reward: Option<RewardData<'a>>,
    /// The traffic the policy was trained in (the training configuration's `traffic`),
    /// written after the policy groups; `None` for a policy not from training (a vehicle
    /// then assumes the default traffic).
    pub traffic: Option<TrafficModel>,
}

impl<'a> ExportInput<'a> {
    /// A policy-only image with a zero fingerprint and version 0.0.0+0.
    pub fn policy_only(policy: &'a TabularPolicy, style: &'a str, sequence: u32) -> Self {
        ExportInput {
            policy,
            style,
            sequence,
            version: ImageVersion::default(),
            fingerprint: [0; FINGERPRINT_LEN],
            projection: None,
            reward: None,
            traffic: None,
        }
    }
}

/// The SHA-256 of a training configuration's canonical bytes: the image's fingerprint.
pub fn fingerprint(config: &[u8]) -> [u8; FINGERPRINT_LEN] {
    Sha256::digest(config).into()
}

/// The fingerprint of `record` as JSON (a training's settings, its variant and its expert):
/// [`fingerprint`] of its bytes.
///
/// # Errors
/// [`ExportError::Fingerprint`] when the record does not serialize.
pub fn fingerprint_of(record: &impl Serialize) -> Result<[u8; FINGERPRINT_LEN], ExportError> {
    let text = serde_json::to_vec(record).map_err(|e| ExportError::Fingerprint(e.to_string()))?;
    Ok(fingerprint(&text))
}

/// How well one quantized quantity matches its float values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QuantizationFigures {
    /// The quantization scale (one code step).
    pub scale: f32,
    /// The largest magnitude of the float values.
    pub max_abs: f64,
    /// The largest `|code * scale - value|` measured over all values.
    pub max_error: f64,
    /// The bound `scale / 2` that `max_error` never exceeds.
    pub bound: f64,
}

/// Quantization figures of an export.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QuantizationReport {
    /// One entry per abstract feature.
    pub features: Vec<QuantizationFigures>,
    /// The reward section's, if exported.
    pub reward: Option<QuantizationFigures>,
}

/// An exported image and how its quantization went.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    /// The signed image.
    pub bytes: Vec<u8>,
    /// Quantization figures (empty without projection and reward).
    pub quantization: QuantizationReport,
}

/// The measured quantization figures of `values` under `q`.
fn figures(q: &SymmetricQuantizer, values: impl Iterator<Item = f64>) -> QuantizationFigures {
    let mut max_abs = 0.0f64;
    let mut max_error = 0.0f64;
    for x in values {
        max_abs = max_abs.max(x.abs());
        max_error = max_error.max((q.dequantize(q.quantize(x)) - x).abs());
    }
    QuantizationFigures {
        scale: q.scale(),
        max_abs,
        max_error,
        bound: f64::from(q.scale()) / 2.0,
    }
}

fn to_f32s(name: &'static str, xs: &[f64]) -> Result<Vec<f32>, ExportError> {
    xs.iter()
        .enumerate()
        .map(|(i, &x)| {
            let y = x as f32;
            if y.is_finite() {
                Ok(y)
            } else {
                Err(ProjectionError::F32 {
                    name,
                    index: i,
                    value: x,
                }
                .into())
            }
        })
        .collect()
}

/// The quantized projection, owned, ready to be borrowed by the builder.
struct Quantized {
    gamma: f32,
    scales: Vec<f32>,
    mu_e: Vec<f32>,
    centre: Vec<f32>,
    w: Vec<f32>,
    sqrt_ev: Option<Vec<f32>>,
    pairs: Vec<u16>,
    codes: Vec<i8>,
    figures: Vec<QuantizationFigures>,
}

fn quantize_projection(p: &ProjectionData) -> Result<Quantized, ExportError> {
    p.check()?;
    let d = p.d;
    let mut quantizers = Vec::with_capacity(d);
    let mut figs = Vec::with_capacity(d);
    for i in 0..d {
        let column = || p.rows().map(move |(_, row)| row[i]);
        let q = SymmetricQuantizer::int8_for(column()).map_err(|source| ExportError::Quantize {
            what: format!("abstract feature {i}"),
            source,
        })?;
        figs.push(figures(&q, column()));
        quantizers.push(q);
    }
    let mut pairs = Vec::new();
    let mut codes = Vec::new();
    for (pair, row) in p.rows() {
        let start = codes.len();
        codes.extend(row.iter().zip(&quantizers).map(|(&x, q)| q.quantize_i8(x)));
        if codes[start..].iter().all(|&c| c == 0) {
            codes.truncate(start);
        } else {
            pairs.push(pair as u16);
        }
    }
    Ok(Quantized {
        gamma: p.gamma as f32,
        scales: quantizers.iter().map(SymmetricQuantizer::scale).collect(),
        mu_e: to_f32s("mu_e", &p.mu_e)?,
        centre: to_f32s("centre", &p.centre)?,
        w: to_f32s("w", &p.w)?,
        sqrt_ev: if p.importance {
            let s: Vec<f64> = p.ev.iter().map(|e| e.sqrt()).collect();
            Some(to_f32s("sqrt(ev)", &s)?)
        } else {
            None
        },
        pairs,
        codes,
        figures: figs,
    })
}

/// Build and sign the image of `input` with `key`.
pub fn build_image(input: &ExportInput<'_>, key: &SigningKey) -> Result<Exported, ExportError> {
    let mut actions = [Action::ALL[0]; STATES];
    actions.copy_from_slice(input.policy.actions());
    let policy = PackedPolicy::pack(&actions);
    let projection = input.projection.map(quantize_projection).transpose()?;
    let reward = match input.reward {
        Some(RewardData { values: r, .. }) => {
            if r.len() != PAIRS {
                return Err(ExportError::Reward(r.len()));
            }
            let q = SymmetricQuantizer::int16_for(r.iter().copied()).map_err(|source| {
                ExportError::Quantize {
                    what: "the reward".into(),
                    source,
                }
            })?;
            let codes: Vec<i16> = r.iter().map(|&x| q.quantize_i16(x)).collect();
            Some((q, codes, figures(&q, r.iter().copied())))
        }
        None => None,
    };
    let mut builder = ImageBuilder::new(&policy)
        .style(input.style)
        .sequence(input.sequence)
        .version(input.version)
        .fingerprint(input.fingerprint);
    if let Some(t) = input.traffic {
        builder = builder.traffic(t);
    }
    if let Some(q) = &projection {
        builder = builder.projection(QuantizedProjection {
            gamma: q.gamma,
            scales: &q.scales,
            mu_e: &q.mu_e,
            centre: &q.centre,
            w: &q.w,
            sqrt_ev: q.sqrt_ev.as_deref(),
            codes: Codes::Sparse {
                pairs: &q.pairs,
                values: &q.codes,
            },
        });
    }
    if let Some((q, codes, _)) = &reward {
        builder = builder.reward(QuantizedReward {
            scale: q.scale(),
            values: codes,
        });
    }
    if let Some(origin) = input.reward.and_then(|r| r.origin) {
        builder = builder.reward_origin(origin);
    }
    let mut bytes = vec![0u8; builder.encoded_len()?];
    let n = builder.write_signed(&mut bytes, key)?;
    bytes.truncate(n);
    Ok(Exported {
        bytes,
        quantization: QuantizationReport {
            features: projection.map(|q| q.figures).unwrap_or_default(),
            reward: reward.map(|(_, _, f)| f),
        },
    })
}

/// Build the image of `input`, sign it with `key` and write it to `path` atomically
/// (temporary file in the same directory, fsync, rename).
pub fn export_image(
    path: &Path,
    input: &ExportInput<'_>,
    key: &SigningKey,
) -> Result<Exported, ExportError> {
    let exported = build_image(input, key)?;
    write_bytes_atomically(path, &exported.bytes).map_err(|source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(exported)
}

#[cfg(test)]
mod tests;
