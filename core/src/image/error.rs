//! The errors of the image format: [`ImageError`] (why bytes are not a valid image, in
//! validation order) and [`BuildError`] (why an image could not be built). Both are small
//! `Copy` enums with `Display`.

use core::fmt;

use super::{
    MAX_IMAGE_LEN, MAX_PAYLOAD_LEN, MIN_PAYLOAD_LEN, POLICY_IMAGE_LEN, SectionKind, TLV_ED25519,
    TLV_KEYHASH, TLV_SEC_CNT, TLV_SHA256, VERSION,
};
use crate::highway::{ACTIONS, GRIDS, LANES, PAIRS, ROAD_LANES, STATES};
use crate::projection::MAX_FEATURES;

/// Why bytes are not a valid image: the first check that failed, in validation order.
///
/// It crosses the flashing protocol (`wire::Refusal::Image`), hence the serde and
/// `MaxSize` derives; `core::wire::SCHEMA` lists its variants.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    postcard::experimental::max_size::MaxSize,
)]
#[non_exhaustive]
pub enum ImageError {
    /// Fewer bytes than the smallest image ([`POLICY_IMAGE_LEN`]).
    TooShort,
    /// More bytes than the largest image ([`MAX_IMAGE_LEN`]).
    TooLong,
    /// The first four bytes are not MCUboot's image magic: not an MCUboot image.
    Magic,
    /// The MCUboot header size is below the header's 32 bytes.
    HeaderSize {
        /// The size found.
        found: u16,
    },
    /// The image has a load address (a RAM-load image): hwirl images are not loaded.
    LoadAddress,
    /// The MCUboot header has flags set (encrypted, compressed, RAM-load, non-bootable,
    /// ...): hwirl images have none.
    Flags {
        /// The flags found.
        flags: u32,
    },
    /// The body size is outside what a hwirl payload can be.
    BodySize {
        /// The size found.
        found: u32,
    },
    /// A TLV area is malformed: wrong magic, a total size that does not match the
    /// header's protected size, or an entry that runs past its area.
    TlvArea,
    /// The TLV area ends elsewhere than the bytes do (a truncated file or trailing bytes).
    Length {
        /// Where the image's TLV area says it ends.
        declared: u32,
    },
    /// A TLV of an unknown kind, in the wrong area, of the wrong length, or repeated.
    Tlv {
        /// The TLV's kind.
        kind: u16,
    },
    /// A required TLV is missing (SHA256, KEYHASH, ED25519; SEC_CNT: sign with
    /// `imgtool sign --security-counter N`).
    MissingTlv {
        /// The missing TLV's kind.
        kind: u16,
    },
    /// The SHA-256 of header, body and protected TLVs differs from the SHA256 TLV: the
    /// image is damaged.
    Hash,
    /// The key hash names another key: the image was signed for another firmware.
    KeyHash,
    /// The Ed25519 signature does not verify against the public key (the image was
    /// changed after signing, or signed by another key with a forged key hash).
    Signature,
    /// The MCUboot image's body is not a hwirl payload (wrong payload magic).
    PayloadMagic,
    /// A payload format version this code does not read.
    Version {
        /// The version found.
        found: u16,
    },
    /// The image was made for another MDP (lanes, road lanes, grids, actions, states or
    /// pairs differ from this crate's highway).
    Shape,
    /// The section table is malformed: a section count outside `1..=3`, an unknown kind
    /// or encoding, kinds not strictly increasing from the required policy section, or a
    /// non-zero reserved byte or unused entry.
    SectionTable,
    /// A section is not where it must be (sections follow the payload header back to back
    /// and end where the payload ends) or its length is not the one its kind and contents require.
    SectionBounds {
        /// The section's kind byte.
        kind: u8,
    },
    /// The projection's number of features is not in `1..=16`.
    FeatureCount {
        /// The number found.
        d: u8,
    },
    /// The projection's fixed part is inconsistent: unknown flags, non-zero reserved
    /// bytes, a dense count other than 25000, or sparse storage that is not smaller than
    /// dense.
    ProjectionLayout,
    /// The style name is not 1..=16 printable ASCII characters padded with NULs.
    StyleName,
    /// A policy group encodes an action outside `0..5`.
    PolicyAction {
        /// The group (states `10 * group .. 10 * group + 9`).
        group: u16,
    },
    /// A projection parameter is out of range: gamma not in `(0, 1 - 2^-20]`, or a
    /// non-finite mu_E, centre or w, or a negative or non-finite sqrt(ev).
    ProjectionParameter,
    /// A feature's quantization scale is not finite and positive.
    ProjectionScale {
        /// The feature (0-based).
        feature: u8,
    },
    /// A sparse projection's pair indices are not strictly increasing below 25000.
    PairIndex {
        /// Position of the offending index in the list.
        position: u16,
    },
    /// A quantized code is the excluded minimum (-128 in the projection, -32768 in the
    /// reward): symmetric quantization never produces it.
    QuantizedValue {
        /// The kind byte of the section holding it.
        kind: u8,
    },
    /// The reward's quantization scale is not finite and positive.
    RewardScale,
    /// The policy section's training traffic has a probability outside `(0, 1]` (what
    /// [`TrafficModel::new`](crate::highway::TrafficModel::new) refuses).
    TrainingTraffic {
        /// The road lane (1..=3) whose arrival or closing probability is out of range.
        lane: u8,
    },
    /// The discount a reward section of encoding 1 records is not in `(0, 1 - 2^-20]`
    /// (the projection's rule for its gamma).
    RewardDiscount,
    /// The form byte of a reward section of encoding 1 is no known form (0 linear, 1
    /// non-linear).
    RewardForm {
        /// The byte found.
        found: u8,
    },
    /// A reserved byte after the form of a reward section of encoding 1 is not 0.
    RewardReserved,
}

impl core::error::Error for ImageError {}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ImageError::TooShort => write!(
                f,
                "too short to be an image (an image has at least {POLICY_IMAGE_LEN} bytes)"
            ),
            ImageError::TooLong => write!(
                f,
                "too long to be an image (an image has at most {MAX_IMAGE_LEN} bytes)"
            ),
            ImageError::Magic => write!(f, "not an MCUboot image (wrong magic bytes)"),
            ImageError::HeaderSize { found } => {
                write!(f, "MCUboot header size {found} is below 32 bytes")
            }
            ImageError::LoadAddress => write!(
                f,
                "image has a load address (RAM-load images are not supported)"
            ),
            ImageError::Flags { flags } => write!(
                f,
                "unsupported MCUboot image flags {flags:#x} (encrypted, compressed, RAM-load \
                 or non-bootable images are not hwirl images)"
            ),
            ImageError::BodySize { found } => write!(
                f,
                "image body of {found} bytes cannot be a hwirl payload ({MIN_PAYLOAD_LEN}..={MAX_PAYLOAD_LEN})"
            ),
            ImageError::TlvArea => write!(f, "malformed MCUboot TLV area"),
            ImageError::Length { declared } => write!(
                f,
                "the TLV area ends at byte {declared} but the image has a different length \
                 (truncated or trailing bytes)"
            ),
            ImageError::Tlv { kind } => write!(
                f,
                "unsupported, misplaced, repeated or wrong-sized TLV {kind:#04x} ({})",
                tlv_name(kind)
            ),
            ImageError::MissingTlv { kind } => write!(
                f,
                "image has no {} TLV ({kind:#04x}){}",
                tlv_name(kind),
                if kind == TLV_SEC_CNT {
                    " (sign with imgtool sign --security-counter N)"
                } else {
                    ""
                }
            ),
            ImageError::Hash => write!(f, "SHA-256 mismatch: the image is damaged"),
            ImageError::KeyHash => write!(
                f,
                "image is signed for another key (its key hash differs from this public key's)"
            ),
            ImageError::Signature => write!(
                f,
                "signature does not verify with this public key (wrong key or modified image)"
            ),
            ImageError::PayloadMagic => {
                write!(
                    f,
                    "the MCUboot image does not carry a hwirl payload (wrong payload magic)"
                )
            }
            ImageError::Version { found } => write!(
                f,
                "unsupported payload format version {found} (this build reads version {VERSION})"
            ),
            ImageError::Shape => write!(
                f,
                "image is for another MDP shape (expected {LANES} lanes, {ROAD_LANES} road \
                 lanes, {GRIDS} grids, {ACTIONS} actions, {STATES} states, {PAIRS} pairs)"
            ),
            ImageError::SectionTable => write!(f, "malformed section table"),
            ImageError::SectionBounds { kind } => write!(
                f,
                "section of kind {kind} ({}) is out of place or has the wrong length",
                kind_name(kind)
            ),
            ImageError::FeatureCount { d } => write!(
                f,
                "projection has {d} features (expected 1..={MAX_FEATURES})"
            ),
            ImageError::ProjectionLayout => write!(f, "inconsistent projection section layout"),
            ImageError::StyleName => {
                write!(f, "style name is not 1..=16 printable ASCII characters")
            }
            ImageError::PolicyAction { group } => {
                write!(f, "policy group {group} encodes an action outside 0..5")
            }
            ImageError::ProjectionParameter => {
                write!(
                    f,
                    "projection parameter (gamma, mu_E, centre, w or sqrt(ev)) out of range"
                )
            }
            ImageError::ProjectionScale { feature } => write!(
                f,
                "projection scale of feature {feature} is not finite and positive"
            ),
            ImageError::PairIndex { position } => write!(
                f,
                "projection pair index at position {position} is not increasing below {PAIRS}"
            ),
            ImageError::QuantizedValue { kind } => write!(
                f,
                "{} section holds the excluded minimum code",
                kind_name(kind)
            ),
            ImageError::RewardScale => write!(f, "reward scale is not finite and positive"),
            ImageError::TrainingTraffic { lane } => write!(
                f,
                "training traffic of lane {lane}: a probability outside (0, 1]"
            ),
            ImageError::RewardDiscount => {
                write!(f, "reward discount is not in (0, 1 - 2^-20]")
            }
            ImageError::RewardForm { found } => {
                write!(f, "reward form {found} is unknown (0 linear, 1 non-linear)")
            }
            ImageError::RewardReserved => {
                write!(f, "reward section has a non-zero reserved byte")
            }
        }
    }
}

/// imgtool's name of a TLV kind.
fn tlv_name(kind: u16) -> &'static str {
    match kind {
        TLV_KEYHASH => "KEYHASH",
        TLV_SHA256 => "SHA256",
        TLV_ED25519 => "ED25519",
        TLV_SEC_CNT => "SEC_CNT",
        _ => "unknown",
    }
}

fn kind_name(kind: u8) -> &'static str {
    match SectionKind::from_byte(kind) {
        Some(k) => k.name(),
        None => "unknown",
    }
}

/// Why an image could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BuildError {
    /// The output buffer is smaller than the image.
    BufferTooSmall {
        /// The image's size.
        needed: usize,
    },
    /// The style name is not 1..=16 printable ASCII characters.
    StyleName,
    /// The projection has `d` features, not `1..=16`.
    FeatureCount {
        /// The number of scales given.
        d: usize,
    },
    /// A projection or reward slice does not have the length `d` and the MDP require.
    Length,
    /// Gamma, mu_E, centre, w or sqrt(ev) out of range (see [`ImageError::ProjectionParameter`]).
    ProjectionParameter,
    /// A feature's scale is not finite and positive.
    ProjectionScale {
        /// The feature.
        feature: usize,
    },
    /// Sparse pair indices are not strictly increasing below 25000.
    PairIndex {
        /// Position of the offending index.
        position: usize,
    },
    /// A code is the excluded minimum (-128 or -32768).
    QuantizedValue,
    /// The reward scale is not finite and positive.
    RewardScale,
    /// The training traffic has a probability that rounds to 0 as an f32 (below about
    /// 1.4e-45): the image could not carry it.
    TrainingTraffic,
    /// The reward's discount is not in `(0, 1 - 2^-20]` (see [`ImageError::RewardDiscount`]).
    RewardDiscount,
    /// A reward origin was given without a reward section to carry it.
    RewardOrigin,
}

impl core::error::Error for BuildError {}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            BuildError::BufferTooSmall { needed } => {
                write!(f, "output buffer too small: the image needs {needed} bytes")
            }
            BuildError::StyleName => {
                write!(f, "style name must be 1..=16 printable ASCII characters")
            }
            BuildError::FeatureCount { d } => {
                write!(
                    f,
                    "projection has {d} features (expected 1..={MAX_FEATURES})"
                )
            }
            BuildError::Length => write!(
                f,
                "projection or reward data does not have the length d and the MDP require"
            ),
            BuildError::ProjectionParameter => write!(
                f,
                "projection parameter (gamma, mu_E, centre, w or sqrt(ev)) out of range"
            ),
            BuildError::ProjectionScale { feature } => {
                write!(f, "scale of feature {feature} is not finite and positive")
            }
            BuildError::PairIndex { position } => write!(
                f,
                "pair index at position {position} is not increasing below {PAIRS}"
            ),
            BuildError::QuantizedValue => write!(f, "a code is the excluded minimum"),
            BuildError::RewardScale => write!(f, "reward scale is not finite and positive"),
            BuildError::TrainingTraffic => write!(
                f,
                "training traffic has a probability too small for an f32 (it would round to 0)"
            ),
            BuildError::RewardDiscount => {
                write!(f, "reward discount is not in (0, 1 - 2^-20]")
            }
            BuildError::RewardOrigin => write!(
                f,
                "a reward's discount and form were given without a reward section"
            ),
        }
    }
}
