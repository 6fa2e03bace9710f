//! The policy image: a signed, self-checking file that carries a learned policy (and
//! optionally its feature projection and reward) from the workstation to a vehicle.
//!
//! The format is specified byte by byte in `core/IMAGE.md`; this module is its one
//! implementation, used by the host to write images and by the firmware to check them.
//!
//! ```text
//! +-----------------+---------------------------------+--------+-----------------+
//! | header (112 B)  | sections: policy, [projection], | CRC-32 | Ed25519         |
//! | magic, version, | [reward], contiguous, in kind   | (4 B)  | signature (64 B)|
//! | shape, sections | order                           |        |                 |
//! +-----------------+---------------------------------+--------+-----------------+
//!  <------------------ covered by the CRC ----------->
//!  <------------------ signed ------------------------------->
//! ```
//!
//! # Parse, don't validate
//!
//! [`ValidImage::validate`] is the one checking constructor. It runs the checks in a fixed
//! order and returns the first that failed as a small [`ImageError`]: length and magic,
//! version, MDP shape, section table and bounds, CRC, signature, section contents. After
//! it succeeds every accessor is infallible: [`ValidImage::policy`] gives a
//! [`PolicyTable`] whose lookups cannot fail, [`ValidImage::projection`] a
//! [`Projection`] whose arrays are checked.
//!
//! Sizes are constants ([`MAX_IMAGE_LEN`], [`POLICY_IMAGE_LEN`], ...), so a firmware can
//! keep an image in a fixed buffer. [`ImageBuilder`] writes an image into a caller's
//! buffer without allocating and signs it with a caller's key or closure; key
//! generation (which needs randomness) is the host's job.
//!
//! ```
//! use hwirl_core::image::{ImageBuilder, POLICY_IMAGE_LEN, SigningKey, ValidImage};
//! use hwirl_core::style::{Policy, Style};
//! use hwirl_core::table::PackedPolicy;
//!
//! let key = SigningKey::from_bytes(&[7; 32]); // a real key comes from `hwirl keygen`
//! let policy = PackedPolicy::from_policy(&Style::LM3);
//! let mut buf = [0u8; POLICY_IMAGE_LEN];
//! let n = ImageBuilder::new(&policy)
//!     .style("LM3")
//!     .sequence(42)
//!     .write_signed(&mut buf, &key)
//!     .unwrap();
//! assert_eq!(n, POLICY_IMAGE_LEN);
//!
//! let image = ValidImage::validate(&buf, &key.verifying_key()).unwrap();
//! assert_eq!(image.sequence(), 42);
//! assert_eq!(image.style_name(), "LM3");
//! let s = hwirl_core::highway::State::from_index(1234).unwrap();
//! assert_eq!(image.policy().action(s), Style::LM3.action(s));
//!
//! buf[200] ^= 1; // one flipped bit
//! assert!(ValidImage::validate(&buf, &key.verifying_key()).is_err());
//! ```

use core::fmt;

use ed25519_dalek::Signer;

use crate::highway::{ACTIONS, Action, GRIDS, LANES, PAIRS, ROAD_LANES, STATES, State};
use crate::projection::{
    MAX_FEATURES, Projection, RewardTable, Storage, is_valid_discount, is_valid_scale,
};
use crate::style::Policy;
use crate::table::{POLICY_LEN, PackedPolicy, PolicyError, PolicyTable};

pub use ed25519_dalek;
pub use ed25519_dalek::SigningKey;

/// The Ed25519 public key images are checked against (the firmware is built with one).
pub type PublicKey = ed25519_dalek::VerifyingKey;

/// The first four bytes of every image.
pub const MAGIC: [u8; 4] = *b"HWIR";
/// The format version this code writes and reads.
pub const VERSION: u16 = 1;
/// Size of the fixed header.
pub const HEADER_LEN: usize = 112;
/// Most sections an image has: policy, projection, reward.
pub const MAX_SECTIONS: usize = 3;
/// Size of the style name field (ASCII, NUL-padded).
pub const STYLE_NAME_LEN: usize = 16;
/// Size of the training fingerprint (a SHA-256 of the training configuration).
pub const FINGERPRINT_LEN: usize = 32;
/// Size of the CRC-32 after the sections.
pub const CRC_LEN: usize = 4;
/// Size of the Ed25519 signature at the end.
pub const SIGNATURE_LEN: usize = 64;
/// CRC and signature.
pub const TRAILER_LEN: usize = CRC_LEN + SIGNATURE_LEN;
/// Size of the reward section: an f32 scale and 25000 int16 codes.
pub const REWARD_LEN: usize = 4 + 2 * PAIRS;
/// Size of a projection section's fixed part (d, flags, count, gamma).
pub const PROJECTION_FIXED_LEN: usize = 12;
/// Size of the largest projection section: dense, 16 features, importance rating.
pub const MAX_PROJECTION_LEN: usize = projection_len(MAX_FEATURES, true, false, PAIRS);
/// Size of a policy-only image (the smallest image): 1,680 bytes.
pub const POLICY_IMAGE_LEN: usize = HEADER_LEN + POLICY_LEN + TRAILER_LEN;
/// Size of the largest image: every section at its largest.
pub const MAX_IMAGE_LEN: usize =
    HEADER_LEN + POLICY_LEN + MAX_PROJECTION_LEN + REWARD_LEN + TRAILER_LEN;

const _: () = {
    assert!(POLICY_IMAGE_LEN <= 1_700);
    assert!(MAX_IMAGE_LEN <= u32::MAX as usize);
    assert!(PAIRS <= u16::MAX as usize);
};

/// The secret key of RFC 8032's first Ed25519 test vector. It is public knowledge: it
/// signs the example image of `core/IMAGE.md` and test images, never a real one.
pub const EXAMPLE_SECRET_KEY: [u8; 32] = [
    0x9d, 0x61, 0xb1, 0x9d, 0xef, 0xfd, 0x5a, 0x60, 0xba, 0x84, 0x4a, 0xf4, 0x92, 0xec, 0x2c, 0xc4,
    0x44, 0x49, 0xc5, 0x69, 0x7b, 0x32, 0x69, 0x19, 0x70, 0x3b, 0xac, 0x03, 0x1c, 0xae, 0x7f, 0x60,
];

/// The public key of [`EXAMPLE_SECRET_KEY`].
pub fn example_public_key() -> PublicKey {
    SigningKey::from_bytes(&EXAMPLE_SECRET_KEY).verifying_key()
}

/// Byte offsets of the format: the one place they live (see `core/IMAGE.md`).
mod layout {
    pub const MAGIC: usize = 0;
    pub const VERSION: usize = 4;
    pub const SECTION_COUNT: usize = 6;
    pub const RESERVED: usize = 7;
    pub const IMAGE_LEN: usize = 8;
    pub const LANES: usize = 12;
    pub const ROAD_LANES: usize = 13;
    pub const GRIDS: usize = 14;
    pub const ACTIONS: usize = 15;
    pub const STATES: usize = 16;
    pub const PAIRS: usize = 18;
    pub const SEQUENCE: usize = 20;
    pub const STYLE: usize = 28;
    pub const FINGERPRINT: usize = 44;
    pub const SECTION_TABLE: usize = 76;
    pub const ENTRY_LEN: usize = 12;
    // Within a section table entry.
    pub const ENTRY_KIND: usize = 0;
    pub const ENTRY_ENCODING: usize = 1;
    pub const ENTRY_RESERVED: usize = 2;
    pub const ENTRY_OFFSET: usize = 4;
    pub const ENTRY_LENGTH: usize = 8;
    // Within a projection section.
    pub const PROJ_D: usize = 0;
    pub const PROJ_FLAGS: usize = 1;
    pub const PROJ_RESERVED: usize = 2;
    pub const PROJ_COUNT: usize = 4;
    pub const PROJ_GAMMA: usize = 8;
    pub const PROJ_PARAMS: usize = 12;
    /// Projection flag: importance rating, sqrt(ev) follows w.
    pub const FLAG_IMPORTANCE: u8 = 1;
    // Within a reward section.
    pub const REWARD_SCALE: usize = 0;
    pub const REWARD_VALUES: usize = 4;

    const _: () = assert!(SECTION_TABLE + super::MAX_SECTIONS * ENTRY_LEN == super::HEADER_LEN);
}

/// Section encodings (the entry's encoding byte).
mod encoding {
    /// Policy: base-5 groups of ten actions in three bytes.
    pub const POLICY_BASE5: u8 = 0;
    /// Projection: every pair's codes, pair-major.
    pub const PROJECTION_DENSE: u8 = 0;
    /// Projection: sorted u16 pair indices, then the codes of those pairs.
    pub const PROJECTION_SPARSE: u8 = 1;
    /// Reward: an f32 scale and int16 codes.
    pub const REWARD_INT16: u8 = 0;
}

/// Size of a projection section with `d` features and `count` stored pairs.
pub const fn projection_len(d: usize, importance: bool, sparse: bool, count: usize) -> usize {
    let arrays: usize = if importance { 5 } else { 4 };
    let params = arrays.saturating_mul(4).saturating_mul(d);
    let codes = if sparse {
        count.saturating_mul(d.saturating_add(2))
    } else {
        PAIRS.saturating_mul(d)
    };
    // Callers pass d <= 16 and count <= 25000, far from overflow; the saturating forms
    // keep the function panic-free for any input.
    PROJECTION_FIXED_LEN
        .saturating_add(params)
        .saturating_add(codes)
}

/// Whether sparse storage of `count` pairs is smaller than dense storage (the only case
/// in which an image may store a projection sparsely).
pub const fn sparse_is_smaller(d: usize, count: usize) -> bool {
    count.saturating_mul(d.saturating_add(2)) < PAIRS.saturating_mul(d)
}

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
    /// The first four bytes are not [`MAGIC`]: not an image.
    Magic,
    /// A format version this code does not read.
    Version {
        /// The version found.
        found: u16,
    },
    /// The image was made for another MDP (lanes, road lanes, grids, actions, states or
    /// pairs differ from this crate's highway).
    Shape,
    /// The image length in the header differs from the number of bytes (a truncated file
    /// or trailing bytes).
    Length {
        /// The length the header declares.
        declared: u32,
    },
    /// The section table is malformed: a section count outside `1..=3`, an unknown kind
    /// or encoding, kinds not strictly increasing from the required policy section, or a
    /// non-zero reserved byte or unused entry.
    SectionTable,
    /// A section is not where it must be (sections follow the header back to back and end
    /// at the CRC) or its length is not the one its kind and contents require.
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
    /// The CRC-32 does not match: the image is damaged.
    Crc,
    /// The Ed25519 signature does not verify against the public key (wrong key, or the
    /// image was changed after signing).
    Signature,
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
            ImageError::Magic => write!(f, "not a hwirl image (wrong magic bytes)"),
            ImageError::Version { found } => write!(
                f,
                "unsupported image format version {found} (this build reads version {VERSION})"
            ),
            ImageError::Shape => write!(
                f,
                "image is for another MDP shape (expected {LANES} lanes, {ROAD_LANES} road \
                 lanes, {GRIDS} grids, {ACTIONS} actions, {STATES} states, {PAIRS} pairs)"
            ),
            ImageError::Length { declared } => {
                write!(
                    f,
                    "header declares {declared} bytes but the image has a different length \
                     (truncated or trailing bytes)"
                )
            }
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
            ImageError::Crc => write!(f, "CRC mismatch: the image is damaged"),
            ImageError::Signature => write!(
                f,
                "signature does not verify with this public key (wrong key or modified image)"
            ),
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
        }
    }
}

fn kind_name(kind: u8) -> &'static str {
    match SectionKind::from_byte(kind) {
        Some(k) => k.name(),
        None => "unknown",
    }
}

/// What a section holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum SectionKind {
    /// The packed policy (required, first).
    Policy = 1,
    /// The quantized feature projection (optional).
    Projection = 2,
    /// The quantized reward (optional, last).
    Reward = 3,
}

impl SectionKind {
    /// The kind with byte `b`, or `None`.
    pub const fn from_byte(b: u8) -> Option<SectionKind> {
        match b {
            1 => Some(SectionKind::Policy),
            2 => Some(SectionKind::Projection),
            3 => Some(SectionKind::Reward),
            _ => None,
        }
    }

    /// The kind's byte in the section table.
    pub const fn byte(self) -> u8 {
        self as u8
    }

    /// Lower-case name: "policy", "projection", "reward".
    pub const fn name(self) -> &'static str {
        match self {
            SectionKind::Policy => "policy",
            SectionKind::Projection => "projection",
            SectionKind::Reward => "reward",
        }
    }
}

/// One entry of the section table, checked to lie within the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Section {
    kind: SectionKind,
    encoding: u8,
    offset: u32,
    len: u32,
}

impl Section {
    /// What the section holds.
    pub const fn kind(&self) -> SectionKind {
        self.kind
    }

    /// The encoding byte (for a projection: 0 dense, 1 sparse).
    pub const fn encoding(&self) -> u8 {
        self.encoding
    }

    /// Offset of the section's first byte from the start of the image.
    pub const fn offset(&self) -> u32 {
        self.offset
    }

    /// The section's length in bytes.
    pub const fn len(&self) -> u32 {
        self.len
    }

    /// Whether the section is empty (never, in a valid image).
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn bytes<'a>(&self, image: &'a [u8]) -> &'a [u8] {
        let start = self.offset as usize;
        image
            .get(start..start.saturating_add(self.len as usize))
            .unwrap_or(&[])
    }
}

/// The fixed part of a projection section, as read by [`Header::read`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProjectionLayout {
    /// Number of abstract features, `1..=16`.
    pub d: u8,
    /// Whether importance rating was used (sqrt(ev) is stored).
    pub importance: bool,
    /// Whether `E` is stored sparsely.
    pub sparse: bool,
    /// Number of pairs with stored codes (25000 when dense).
    pub stored_pairs: u32,
}

/// The checked header of an image: the first validation stages (length and magic,
/// version, shape, section table and bounds), without CRC, signature or contents.
///
/// [`ValidImage::validate`] starts with [`Header::read`]; tools use it alone to show the
/// header of an image that fails a later check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    version: u16,
    image_len: u32,
    sequence: u64,
    style: [u8; STYLE_NAME_LEN],
    fingerprint: [u8; FINGERPRINT_LEN],
    sections: [Option<Section>; MAX_SECTIONS],
    projection: Option<ProjectionLayout>,
}

/// `N` bytes of `bytes` from `offset` (zeros past the end: callers check lengths first).
fn array<const N: usize>(bytes: &[u8], offset: usize) -> [u8; N] {
    bytes
        .get(offset..offset.saturating_add(N))
        .and_then(|s| <[u8; N]>::try_from(s).ok())
        .unwrap_or([0; N])
}

fn u8_at(bytes: &[u8], offset: usize) -> u8 {
    bytes.get(offset).copied().unwrap_or(0)
}

fn u16_at(bytes: &[u8], offset: usize) -> u16 {
    u16::from_le_bytes(array(bytes, offset))
}

fn u32_at(bytes: &[u8], offset: usize) -> u32 {
    u32::from_le_bytes(array(bytes, offset))
}

fn f32_at(bytes: &[u8], offset: usize) -> f32 {
    f32::from_le_bytes(array(bytes, offset))
}

impl Header {
    /// Read and check the header of `bytes`: length and magic, version, shape, then the
    /// declared length, the section table and the section bounds (stopping at the first
    /// failure).
    pub fn read(bytes: &[u8]) -> Result<Header, ImageError> {
        // 1. Length and magic.
        if bytes.len() < POLICY_IMAGE_LEN {
            return Err(ImageError::TooShort);
        }
        if bytes.len() > MAX_IMAGE_LEN {
            return Err(ImageError::TooLong);
        }
        if array::<4>(bytes, layout::MAGIC) != MAGIC {
            return Err(ImageError::Magic);
        }
        // 2. Version: it fixes the layout of everything after it.
        let version = u16_at(bytes, layout::VERSION);
        if version != VERSION {
            return Err(ImageError::Version { found: version });
        }
        // 3. Shape.
        let shape_ok = usize::from(u8_at(bytes, layout::LANES)) == LANES
            && usize::from(u8_at(bytes, layout::ROAD_LANES)) == ROAD_LANES
            && usize::from(u8_at(bytes, layout::GRIDS)) == GRIDS
            && usize::from(u8_at(bytes, layout::ACTIONS)) == ACTIONS
            && usize::from(u16_at(bytes, layout::STATES)) == STATES
            && usize::from(u16_at(bytes, layout::PAIRS)) == PAIRS;
        if !shape_ok {
            return Err(ImageError::Shape);
        }
        // 4. Declared length, section table, bounds.
        let image_len = u32_at(bytes, layout::IMAGE_LEN);
        if usize::try_from(image_len).ok() != Some(bytes.len()) {
            return Err(ImageError::Length {
                declared: image_len,
            });
        }
        let (sections, projection) = read_sections(bytes)?;
        Ok(Header {
            version,
            image_len,
            sequence: u64::from_le_bytes(array(bytes, layout::SEQUENCE)),
            style: array(bytes, layout::STYLE),
            fingerprint: array(bytes, layout::FINGERPRINT),
            sections,
            projection,
        })
    }

    /// The format version.
    pub const fn version(&self) -> u16 {
        self.version
    }

    /// The image length in bytes, trailer included.
    pub const fn image_len(&self) -> u32 {
        self.image_len
    }

    /// The sequence number: the firmware boots the valid image with the highest.
    pub const fn sequence(&self) -> u64 {
        self.sequence
    }

    /// The raw style name field (not yet checked to be ASCII).
    pub const fn style_bytes(&self) -> &[u8; STYLE_NAME_LEN] {
        &self.style
    }

    /// The training fingerprint.
    pub const fn fingerprint(&self) -> &[u8; FINGERPRINT_LEN] {
        &self.fingerprint
    }

    /// The sections in image order.
    pub fn sections(&self) -> impl Iterator<Item = Section> + '_ {
        self.sections.iter().flatten().copied()
    }

    /// The section of `kind`, if the image has one.
    pub fn section(&self, kind: SectionKind) -> Option<Section> {
        self.sections().find(|s| s.kind == kind)
    }

    /// The projection's fixed part, if the image has a projection.
    pub const fn projection(&self) -> Option<ProjectionLayout> {
        self.projection
    }
}

type SectionTable = ([Option<Section>; MAX_SECTIONS], Option<ProjectionLayout>);

/// Parse the section table and check that the sections tile the image between header and
/// trailer, each with the length its kind requires.
fn read_sections(bytes: &[u8]) -> Result<SectionTable, ImageError> {
    let count = usize::from(u8_at(bytes, layout::SECTION_COUNT));
    if !(1..=MAX_SECTIONS).contains(&count) || u8_at(bytes, layout::RESERVED) != 0 {
        return Err(ImageError::SectionTable);
    }
    let entry = |i: usize| -> [u8; layout::ENTRY_LEN] {
        array(
            bytes,
            layout::SECTION_TABLE.saturating_add(i.saturating_mul(layout::ENTRY_LEN)),
        )
    };
    // Table structure first, then bounds, so a bad table is reported as such.
    let mut previous = 0u8;
    for i in 0..MAX_SECTIONS {
        let e = entry(i);
        if i >= count {
            if e != [0; layout::ENTRY_LEN] {
                return Err(ImageError::SectionTable);
            }
            continue;
        }
        let kind_byte = u8_at(&e, layout::ENTRY_KIND);
        let Some(kind) = SectionKind::from_byte(kind_byte) else {
            return Err(ImageError::SectionTable);
        };
        let first_is_policy = i != 0 || kind == SectionKind::Policy;
        let encoding_known = match kind {
            SectionKind::Policy => u8_at(&e, layout::ENTRY_ENCODING) == encoding::POLICY_BASE5,
            SectionKind::Projection => matches!(
                u8_at(&e, layout::ENTRY_ENCODING),
                encoding::PROJECTION_DENSE | encoding::PROJECTION_SPARSE
            ),
            SectionKind::Reward => u8_at(&e, layout::ENTRY_ENCODING) == encoding::REWARD_INT16,
        };
        if kind_byte <= previous
            || !first_is_policy
            || !encoding_known
            || u16_at(&e, layout::ENTRY_RESERVED) != 0
        {
            return Err(ImageError::SectionTable);
        }
        previous = kind_byte;
    }
    let body_end = bytes.len().saturating_sub(TRAILER_LEN);
    let mut sections = [None; MAX_SECTIONS];
    let mut projection = None;
    let mut expected = HEADER_LEN;
    for (i, slot) in sections.iter_mut().enumerate().take(count) {
        let e = entry(i);
        let kind_byte = u8_at(&e, layout::ENTRY_KIND);
        let kind = SectionKind::from_byte(kind_byte).unwrap_or(SectionKind::Policy);
        let encoding = u8_at(&e, layout::ENTRY_ENCODING);
        let offset = u32_at(&e, layout::ENTRY_OFFSET);
        let len = u32_at(&e, layout::ENTRY_LENGTH);
        let out_of_bounds = ImageError::SectionBounds { kind: kind_byte };
        let start = offset as usize;
        let end = start.saturating_add(len as usize);
        if start != expected || end > body_end {
            return Err(out_of_bounds);
        }
        let required = match kind {
            SectionKind::Policy => POLICY_LEN,
            SectionKind::Reward => REWARD_LEN,
            SectionKind::Projection => {
                let body = bytes.get(start..end).unwrap_or(&[]);
                if body.len() < PROJECTION_FIXED_LEN {
                    return Err(out_of_bounds);
                }
                let p = read_projection_layout(body, encoding)?;
                projection = Some(p);
                projection_len(
                    usize::from(p.d),
                    p.importance,
                    p.sparse,
                    p.stored_pairs as usize,
                )
            }
        };
        if len as usize != required {
            return Err(out_of_bounds);
        }
        *slot = Some(Section {
            kind,
            encoding,
            offset,
            len,
        });
        expected = end;
    }
    if expected != body_end {
        let last = sections
            .iter()
            .flatten()
            .last()
            .map_or(0, |s| s.kind.byte());
        return Err(ImageError::SectionBounds { kind: last });
    }
    Ok((sections, projection))
}

fn read_projection_layout(body: &[u8], encoding: u8) -> Result<ProjectionLayout, ImageError> {
    let d = u8_at(body, layout::PROJ_D);
    if d == 0 || usize::from(d) > MAX_FEATURES {
        return Err(ImageError::FeatureCount { d });
    }
    let flags = u8_at(body, layout::PROJ_FLAGS);
    let sparse = encoding == encoding::PROJECTION_SPARSE;
    let stored_pairs = u32_at(body, layout::PROJ_COUNT);
    let count_ok = if sparse {
        sparse_is_smaller(usize::from(d), stored_pairs as usize)
    } else {
        stored_pairs as usize == PAIRS
    };
    if flags & !layout::FLAG_IMPORTANCE != 0
        || u16_at(body, layout::PROJ_RESERVED) != 0
        || !count_ok
    {
        return Err(ImageError::ProjectionLayout);
    }
    Ok(ProjectionLayout {
        d,
        importance: flags & layout::FLAG_IMPORTANCE != 0,
        sparse,
        stored_pairs,
    })
}

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The CRC-32 (ISO-HDLC, as zlib and PNG) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// A validated image: every check passed, every accessor is infallible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidImage<'a> {
    bytes: &'a [u8],
    header: Header,
    style: &'a str,
    policy: PolicyTable<'a>,
    projection: Option<Projection<'a>>,
    reward: Option<RewardTable<'a>>,
}

/// A validated image whose signature was not checked: for inspection tools only, never
/// for driving (see [`ValidImage::validate_unauthenticated`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unauthenticated<'a>(ValidImage<'a>);

impl<'a> Unauthenticated<'a> {
    /// The image's contents, every check but the signature passed.
    pub const fn contents(&self) -> &ValidImage<'a> {
        &self.0
    }
}

impl<'a> ValidImage<'a> {
    /// Check `bytes` as an image signed with `key`'s secret key, in this order, and return
    /// the first failure: length and magic, version, shape, declared length and section
    /// table and bounds ([`Header::read`]), CRC, signature (`verify_strict`), contents
    /// (style name, actions `< 5`, finite positive scales, parameters in range, sorted
    /// unique pair indices, no excluded codes).
    pub fn validate(bytes: &'a [u8], key: &PublicKey) -> Result<ValidImage<'a>, ImageError> {
        check(bytes, Some(key))
    }

    /// Every check of [`ValidImage::validate`] except the signature. For tools that show
    /// what an image holds without its public key (`hwirl inspect` without `--pubkey`);
    /// a vehicle must never use an image checked only this way.
    pub fn validate_unauthenticated(bytes: &'a [u8]) -> Result<Unauthenticated<'a>, ImageError> {
        check(bytes, None).map(Unauthenticated)
    }

    /// The checked header.
    pub const fn header(&self) -> &Header {
        &self.header
    }

    /// The sequence number (the firmware boots the valid image with the highest).
    pub const fn sequence(&self) -> u64 {
        self.header.sequence
    }

    /// The style name (1..=16 printable ASCII characters).
    pub const fn style_name(&self) -> &'a str {
        self.style
    }

    /// The training fingerprint.
    pub const fn fingerprint(&self) -> &[u8; FINGERPRINT_LEN] {
        &self.header.fingerprint
    }

    /// The policy: `policy().action(state)` is the lookup of every control step.
    pub const fn policy(&self) -> PolicyTable<'a> {
        self.policy
    }

    /// The feature projection, if the image carries one.
    pub const fn projection(&self) -> Option<Projection<'a>> {
        self.projection
    }

    /// The quantized reward, if the image carries one.
    pub const fn reward(&self) -> Option<RewardTable<'a>> {
        self.reward
    }

    /// The whole image.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The image's CRC-32.
    pub fn crc(&self) -> u32 {
        u32_at(self.bytes, self.bytes.len().saturating_sub(TRAILER_LEN))
    }

    /// The image's Ed25519 signature.
    pub fn signature(&self) -> [u8; SIGNATURE_LEN] {
        array(self.bytes, self.bytes.len().saturating_sub(SIGNATURE_LEN))
    }
}

impl Policy for ValidImage<'_> {
    fn action(&self, state: State) -> Action {
        self.policy.action(state)
    }
}

fn check<'a>(bytes: &'a [u8], key: Option<&PublicKey>) -> Result<ValidImage<'a>, ImageError> {
    let header = Header::read(bytes)?;
    // Header::read checked bytes.len() >= POLICY_IMAGE_LEN > TRAILER_LEN.
    let crc_at = bytes.len().saturating_sub(TRAILER_LEN);
    let sig_at = bytes.len().saturating_sub(SIGNATURE_LEN);
    let covered = bytes.get(..crc_at).unwrap_or(&[]);
    let signed = bytes.get(..sig_at).unwrap_or(&[]);
    // 5. CRC.
    if crc32(covered) != u32_at(bytes, crc_at) {
        return Err(ImageError::Crc);
    }
    // 6. Signature.
    if let Some(key) = key {
        let signature = ed25519_dalek::Signature::from_bytes(&array(bytes, sig_at));
        key.verify_strict(signed, &signature)
            .map_err(|_| ImageError::Signature)?;
    }
    // 7. Contents.
    let field = bytes
        .get(layout::STYLE..layout::STYLE.saturating_add(STYLE_NAME_LEN))
        .unwrap_or(&[]);
    let style = style_name(field).ok_or(ImageError::StyleName)?;
    let policy_bytes = header
        .section(SectionKind::Policy)
        .map_or(&[][..], |s| s.bytes(bytes));
    let policy = PolicyTable::new(policy_bytes).map_err(|e| match e {
        PolicyError::Group { group } => ImageError::PolicyAction { group },
        // The bounds check fixed the length; kept total without a panic.
        _ => ImageError::SectionBounds {
            kind: SectionKind::Policy.byte(),
        },
    })?;
    let projection = match (header.section(SectionKind::Projection), header.projection) {
        (Some(s), Some(p)) => Some(check_projection(s.bytes(bytes), p)?),
        _ => None,
    };
    let reward = match header.section(SectionKind::Reward) {
        Some(s) => Some(check_reward(s.bytes(bytes))?),
        None => None,
    };
    Ok(ValidImage {
        bytes,
        header,
        style,
        policy,
        projection,
        reward,
    })
}

/// The style name of a name field: 1..=16 printable ASCII characters, then only NULs.
fn style_name(field: &[u8]) -> Option<&str> {
    if field.len() != STYLE_NAME_LEN {
        return None;
    }
    let len = field.iter().position(|&b| b == 0).unwrap_or(STYLE_NAME_LEN);
    let (name, padding) = field.split_at_checked(len)?;
    let printable = name.iter().all(|b| (0x20..=0x7e).contains(b));
    if name.is_empty() || !printable || padding.iter().any(|&b| b != 0) {
        return None;
    }
    core::str::from_utf8(name).ok()
}

fn check_projection(body: &[u8], p: ProjectionLayout) -> Result<Projection<'_>, ImageError> {
    let d = usize::from(p.d);
    let gamma = f32_at(body, layout::PROJ_GAMMA);
    if !is_valid_discount(gamma) {
        return Err(ImageError::ProjectionParameter);
    }
    let arrays: usize = if p.importance { 5 } else { 4 };
    let array_len = d.saturating_mul(4);
    let params_end = layout::PROJ_PARAMS.saturating_add(array_len.saturating_mul(arrays));
    let params = body.get(layout::PROJ_PARAMS..params_end).unwrap_or(&[]);
    // Arrays in order: scales, mu_E, centre, w, sqrt(ev) (d >= 1 here).
    for (k, values) in params.chunks_exact(array_len.max(1)).enumerate() {
        let (floats, _) = values.as_chunks::<4>();
        for (feature, c) in (0u8..).zip(floats) {
            let x = f32::from_le_bytes(*c);
            match k {
                0 if !is_valid_scale(x) => return Err(ImageError::ProjectionScale { feature }),
                4 if !(x.is_finite() && x >= 0.0) => return Err(ImageError::ProjectionParameter),
                _ if !x.is_finite() => return Err(ImageError::ProjectionParameter),
                _ => {}
            }
        }
    }
    let codes = body.get(params_end..).unwrap_or(&[]);
    let kind = SectionKind::Projection.byte();
    let storage = if p.sparse {
        let index_len = (p.stored_pairs as usize).saturating_mul(2);
        let (pairs, values) = codes.split_at_checked(index_len).unwrap_or((&[], &[]));
        let (indices, _) = pairs.as_chunks::<2>();
        let mut previous: Option<u16> = None;
        for (position, c) in (0u16..).zip(indices) {
            let pair = u16::from_le_bytes(*c);
            if usize::from(pair) >= PAIRS || previous.is_some_and(|q| pair <= q) {
                return Err(ImageError::PairIndex { position });
            }
            previous = Some(pair);
        }
        Storage::Sparse { pairs, values }
    } else {
        Storage::Dense { values: codes }
    };
    let values = match storage {
        Storage::Dense { values } | Storage::Sparse { values, .. } => values,
    };
    if values.iter().any(|&b| b as i8 == i8::MIN) {
        return Err(ImageError::QuantizedValue { kind });
    }
    Ok(Projection::from_checked(
        d,
        gamma,
        p.importance,
        params,
        storage,
    ))
}

fn check_reward(body: &[u8]) -> Result<RewardTable<'_>, ImageError> {
    let scale = f32_at(body, layout::REWARD_SCALE);
    if !is_valid_scale(scale) {
        return Err(ImageError::RewardScale);
    }
    let values = body.get(layout::REWARD_VALUES..).unwrap_or(&[]);
    let (codes, _) = values.as_chunks::<2>();
    if codes.iter().any(|&c| i16::from_le_bytes(c) == i16::MIN) {
        return Err(ImageError::QuantizedValue {
            kind: SectionKind::Reward.byte(),
        });
    }
    Ok(RewardTable::from_checked(scale, values))
}

/// The int8 codes of `E` given to the builder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Codes<'a> {
    /// `PAIRS * d` codes, pair-major (`values[p * d + i]` is feature `i` of pair `p`).
    Dense(&'a [i8]),
    /// Codes of some pairs only, all others zero: `pairs` strictly increasing below
    /// 25000, `values[k * d + i]` feature `i` of `pairs[k]`.
    Sparse {
        /// The pairs with codes.
        pairs: &'a [u16],
        /// Their codes, `pairs.len() * d`.
        values: &'a [i8],
    },
}

/// A quantized projection to write: int8 codes of `E` plus the per-feature parameters,
/// `d` entries each (`d = scales.len()`, 1..=16).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuantizedProjection<'a> {
    /// The discount `gamma` of the feature expectations, in `(0, 1 - 2^-20]`.
    pub gamma: f32,
    /// Quantization scale per feature (finite, positive).
    pub scales: &'a [f32],
    /// The expert's abstract feature expectation `mu_E = E^T (zeta_E - mean zeta)`.
    pub mu_e: &'a [f32],
    /// The centring term `E^T mean zeta`.
    pub centre: &'a [f32],
    /// The reward weights `w`.
    pub w: &'a [f32],
    /// `sqrt(ev_i)` when importance rating was used (non-negative).
    pub sqrt_ev: Option<&'a [f32]>,
    /// The codes, in `-127..=127`.
    pub codes: Codes<'a>,
}

/// A quantized reward to write: one scale and 25000 int16 codes in `-32767..=32767`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuantizedReward<'a> {
    /// The quantization scale (finite, positive).
    pub scale: f32,
    /// The codes of the 25000 pairs in pair-index order.
    pub values: &'a [i16],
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
        }
    }
}

/// Writes an image into a caller's buffer, without allocating.
#[derive(Clone, Copy, Debug)]
pub struct ImageBuilder<'a> {
    policy: &'a PackedPolicy,
    style: &'a str,
    sequence: u64,
    fingerprint: [u8; FINGERPRINT_LEN],
    projection: Option<QuantizedProjection<'a>>,
    reward: Option<QuantizedReward<'a>>,
}

/// What the builder will write: checked inputs and section sizes.
struct Plan {
    projection: Option<ProjectionPlan>,
    len: usize,
}

#[derive(Clone, Copy)]
struct ProjectionPlan {
    d: usize,
    sparse: bool,
    count: usize,
    len: usize,
}

/// A bounds-checked cursor over the output buffer. The builder sizes the buffer first,
/// so every put fits; a put that would not is dropped instead of panicking.
struct Writer<'b> {
    buf: &'b mut [u8],
    pos: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) {
        let end = self.pos.saturating_add(bytes.len());
        if let Some(dst) = self.buf.get_mut(self.pos..end) {
            dst.copy_from_slice(bytes);
        }
        self.pos = end;
    }

    fn put_at(&mut self, pos: usize, bytes: &[u8]) {
        self.pos = pos;
        self.put(bytes);
    }

    fn put_f32s(&mut self, xs: &[f32]) {
        for x in xs {
            self.put(&x.to_le_bytes());
        }
    }

    fn put_codes(&mut self, codes: &[i8]) {
        for &c in codes {
            self.put(&[c as u8]);
        }
    }
}

impl<'a> ImageBuilder<'a> {
    /// A builder for an image of `policy` (style name "policy", sequence 0, fingerprint
    /// zero, no projection, no reward).
    pub const fn new(policy: &'a PackedPolicy) -> ImageBuilder<'a> {
        ImageBuilder {
            policy,
            style: "policy",
            sequence: 0,
            fingerprint: [0; FINGERPRINT_LEN],
            projection: None,
            reward: None,
        }
    }

    /// Set the style name (1..=16 printable ASCII characters).
    pub const fn style(mut self, name: &'a str) -> ImageBuilder<'a> {
        self.style = name;
        self
    }

    /// Set the sequence number.
    pub const fn sequence(mut self, sequence: u64) -> ImageBuilder<'a> {
        self.sequence = sequence;
        self
    }

    /// Set the training fingerprint.
    pub const fn fingerprint(mut self, fingerprint: [u8; FINGERPRINT_LEN]) -> ImageBuilder<'a> {
        self.fingerprint = fingerprint;
        self
    }

    /// Add a projection section.
    pub const fn projection(mut self, projection: QuantizedProjection<'a>) -> ImageBuilder<'a> {
        self.projection = Some(projection);
        self
    }

    /// Add a reward section.
    pub const fn reward(mut self, reward: QuantizedReward<'a>) -> ImageBuilder<'a> {
        self.reward = Some(reward);
        self
    }

    /// The size of the image, after checking every input.
    pub fn encoded_len(&self) -> Result<usize, BuildError> {
        self.plan().map(|p| p.len)
    }

    fn plan(&self) -> Result<Plan, BuildError> {
        let mut name = [0u8; STYLE_NAME_LEN];
        let n = self.style.len();
        name.get_mut(..n)
            .ok_or(BuildError::StyleName)?
            .copy_from_slice(self.style.as_bytes());
        if style_name(&name) != Some(self.style) {
            return Err(BuildError::StyleName);
        }
        let projection = self.projection.as_ref().map(plan_projection).transpose()?;
        if let Some(r) = &self.reward {
            if !is_valid_scale(r.scale) {
                return Err(BuildError::RewardScale);
            }
            if r.values.len() != PAIRS {
                return Err(BuildError::Length);
            }
            if r.values.contains(&i16::MIN) {
                return Err(BuildError::QuantizedValue);
            }
        }
        let len = HEADER_LEN
            .saturating_add(POLICY_LEN)
            .saturating_add(projection.map_or(0, |p| p.len))
            .saturating_add(if self.reward.is_some() { REWARD_LEN } else { 0 })
            .saturating_add(TRAILER_LEN);
        Ok(Plan { projection, len })
    }

    /// Write the image into `out` and sign it with `sign`, which is given the signed part
    /// (everything before the signature) and returns the Ed25519 signature. Returns the
    /// image's length; `out[..len]` is the image.
    pub fn write(
        &self,
        out: &mut [u8],
        sign: impl FnOnce(&[u8]) -> [u8; SIGNATURE_LEN],
    ) -> Result<usize, BuildError> {
        let plan = self.plan()?;
        let len = plan.len;
        let buf = out
            .get_mut(..len)
            .ok_or(BuildError::BufferTooSmall { needed: len })?;
        buf.fill(0);
        let mut w = Writer { buf, pos: 0 };
        // Header.
        let count = 1usize
            .saturating_add(usize::from(plan.projection.is_some()))
            .saturating_add(usize::from(self.reward.is_some()));
        w.put(&MAGIC);
        w.put(&VERSION.to_le_bytes());
        w.put(&[count as u8, 0]);
        w.put(&(len as u32).to_le_bytes());
        w.put(&[LANES as u8, ROAD_LANES as u8, GRIDS as u8, ACTIONS as u8]);
        w.put(&(STATES as u16).to_le_bytes());
        w.put(&(PAIRS as u16).to_le_bytes());
        w.put(&self.sequence.to_le_bytes());
        w.put_at(layout::STYLE, self.style.as_bytes());
        w.put_at(layout::FINGERPRINT, &self.fingerprint);
        let mut entries = [(0u8, 0u8, 0usize); MAX_SECTIONS];
        let mut n = 0;
        let mut add = |kind: SectionKind, encoding: u8, len: usize| {
            if let Some(e) = entries.get_mut(n) {
                *e = (kind.byte(), encoding, len);
            }
            n = n.saturating_add(1);
        };
        add(SectionKind::Policy, encoding::POLICY_BASE5, POLICY_LEN);
        if let Some(p) = plan.projection {
            let enc = if p.sparse {
                encoding::PROJECTION_SPARSE
            } else {
                encoding::PROJECTION_DENSE
            };
            add(SectionKind::Projection, enc, p.len);
        }
        if self.reward.is_some() {
            add(SectionKind::Reward, encoding::REWARD_INT16, REWARD_LEN);
        }
        let mut offset = HEADER_LEN;
        for (i, &(kind, enc, section_len)) in entries.iter().enumerate().take(count) {
            let at = layout::SECTION_TABLE.saturating_add(i.saturating_mul(layout::ENTRY_LEN));
            w.put_at(at, &[kind, enc, 0, 0]);
            w.put(&(offset as u32).to_le_bytes());
            w.put(&(section_len as u32).to_le_bytes());
            offset = offset.saturating_add(section_len);
        }
        // Sections.
        w.put_at(HEADER_LEN, self.policy.as_bytes());
        if let (Some(p), Some(q)) = (plan.projection, &self.projection) {
            write_projection(&mut w, p, q);
        }
        if let Some(r) = &self.reward {
            w.put(&r.scale.to_le_bytes());
            for v in r.values {
                w.put(&v.to_le_bytes());
            }
        }
        // Trailer.
        let crc_at = len.saturating_sub(TRAILER_LEN);
        let crc = crc32(w.buf.get(..crc_at).unwrap_or(&[]));
        w.put_at(crc_at, &crc.to_le_bytes());
        let sig_at = len.saturating_sub(SIGNATURE_LEN);
        let signature = sign(w.buf.get(..sig_at).unwrap_or(&[]));
        w.put_at(sig_at, &signature);
        Ok(len)
    }

    /// Write the image into `out`, signed with `key`. Returns the image's length.
    pub fn write_signed(&self, out: &mut [u8], key: &SigningKey) -> Result<usize, BuildError> {
        self.write(out, |message| key.sign(message).to_bytes())
    }
}

fn plan_projection(q: &QuantizedProjection<'_>) -> Result<ProjectionPlan, BuildError> {
    let d = q.scales.len();
    if d == 0 || d > MAX_FEATURES {
        return Err(BuildError::FeatureCount { d });
    }
    let same_len = q.mu_e.len() == d
        && q.centre.len() == d
        && q.w.len() == d
        && q.sqrt_ev.is_none_or(|s| s.len() == d);
    if !same_len {
        return Err(BuildError::Length);
    }
    if let Some(feature) = q.scales.iter().position(|&s| !is_valid_scale(s)) {
        return Err(BuildError::ProjectionScale { feature });
    }
    let finite = |xs: &[f32]| xs.iter().all(|x| x.is_finite());
    let params_ok = is_valid_discount(q.gamma)
        && finite(q.mu_e)
        && finite(q.centre)
        && finite(q.w)
        && q.sqrt_ev
            .is_none_or(|s| s.iter().all(|x| x.is_finite() && *x >= 0.0));
    if !params_ok {
        return Err(BuildError::ProjectionParameter);
    }
    let values = match q.codes {
        Codes::Dense(values) => {
            if values.len() != PAIRS.saturating_mul(d) {
                return Err(BuildError::Length);
            }
            values
        }
        Codes::Sparse { pairs, values } => {
            if values.len() != pairs.len().saturating_mul(d) {
                return Err(BuildError::Length);
            }
            let mut previous: Option<u16> = None;
            for (position, &p) in pairs.iter().enumerate() {
                if usize::from(p) >= PAIRS || previous.is_some_and(|q| p <= q) {
                    return Err(BuildError::PairIndex { position });
                }
                previous = Some(p);
            }
            values
        }
    };
    if values.contains(&i8::MIN) {
        return Err(BuildError::QuantizedValue);
    }
    // Only pairs with a non-zero code are stored sparsely.
    let count = values
        .chunks_exact(d)
        .filter(|row| row.iter().any(|&c| c != 0))
        .count();
    let sparse = sparse_is_smaller(d, count);
    let importance = q.sqrt_ev.is_some();
    Ok(ProjectionPlan {
        d,
        sparse,
        count,
        len: projection_len(d, importance, sparse, count),
    })
}

/// The rows of `codes` as `(pair, row)` in increasing pair order, all-zero rows left out.
fn nonzero_rows<'c>(codes: Codes<'c>, d: usize) -> impl Iterator<Item = (usize, &'c [i8])> {
    let (dense, sparse) = match codes {
        Codes::Dense(values) => (Some(values), None),
        Codes::Sparse { pairs, values } => (None, Some((pairs, values))),
    };
    let dense_rows = dense
        .into_iter()
        .flat_map(move |v| v.chunks_exact(d).enumerate());
    let sparse_rows = sparse.into_iter().flat_map(move |(pairs, values)| {
        pairs
            .iter()
            .map(|&p| usize::from(p))
            .zip(values.chunks_exact(d))
    });
    dense_rows
        .chain(sparse_rows)
        .filter(|(_, row)| row.iter().any(|&c| c != 0))
}

fn write_projection(w: &mut Writer<'_>, p: ProjectionPlan, q: &QuantizedProjection<'_>) {
    let flags = if q.sqrt_ev.is_some() {
        layout::FLAG_IMPORTANCE
    } else {
        0
    };
    let count = if p.sparse { p.count } else { PAIRS };
    let start = w.pos;
    w.put(&[p.d as u8, flags, 0, 0]);
    w.put(&(count as u32).to_le_bytes());
    w.put(&q.gamma.to_le_bytes());
    w.put_f32s(q.scales);
    w.put_f32s(q.mu_e);
    w.put_f32s(q.centre);
    w.put_f32s(q.w);
    if let Some(s) = q.sqrt_ev {
        w.put_f32s(s);
    }
    let codes_at = w.pos;
    if p.sparse {
        for (pair, _) in nonzero_rows(q.codes, p.d) {
            w.put(&(pair as u16).to_le_bytes());
        }
        for (_, row) in nonzero_rows(q.codes, p.d) {
            w.put_codes(row);
        }
    } else {
        // The buffer is zeroed: write the non-zero rows at their places.
        for (pair, row) in nonzero_rows(q.codes, p.d) {
            w.pos = codes_at.saturating_add(pair.saturating_mul(p.d));
            w.put_codes(row);
        }
    }
    w.pos = start.saturating_add(p.len);
}

/// The example image of `core/IMAGE.md`: the LM3 policy, style "LM3", sequence 1, a
/// fingerprint of bytes 0..32, and a sparse two-feature projection with importance rating
/// on three pairs; signed with [`EXAMPLE_SECRET_KEY`]. Returns its length
/// ([`EXAMPLE_IMAGE_LEN`]).
pub fn write_example_image(out: &mut [u8]) -> Result<usize, BuildError> {
    let policy = PackedPolicy::from_policy(&crate::style::Style::LM3);
    let mut fingerprint = [0u8; FINGERPRINT_LEN];
    for (b, i) in fingerprint.iter_mut().zip(0u8..) {
        *b = i;
    }
    let projection = QuantizedProjection {
        gamma: 0.99,
        scales: &[0.0078125, 0.00390625],
        mu_e: &[0.25, -0.125],
        centre: &[0.5, 0.0625],
        w: &[1.0, -0.5],
        sqrt_ev: Some(&[2.0, 0.5]),
        codes: Codes::Sparse {
            // (state 1999, action 1), (2999, 2), (3999, 3): each road lane, free road.
            pairs: &[9_996, 14_997, 19_998],
            values: &[127, -64, 32, 127, -127, 1],
        },
    };
    ImageBuilder::new(&policy)
        .style("LM3")
        .sequence(1)
        .fingerprint(fingerprint)
        .projection(projection)
        .write_signed(out, &SigningKey::from_bytes(&EXAMPLE_SECRET_KEY))
}

/// Size of the example image of `core/IMAGE.md`.
pub const EXAMPLE_IMAGE_LEN: usize =
    HEADER_LEN + POLICY_LEN + projection_len(2, true, true, 3) + TRAILER_LEN;

#[cfg(test)]
mod tests;
