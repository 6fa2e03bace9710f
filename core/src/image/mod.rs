//! The policy image: an MCUboot image whose body carries a learned policy (and
//! optionally its feature projection and reward) from the workstation to a vehicle.
//!
//! The format is specified byte by byte in `core/IMAGE.md`; this module is its one
//! implementation, used by the host to write images and by the firmware to check them.
//! MCUboot's `imgtool` signs, verifies and dumps the same bytes (`.ci/mcuboot.sh` tests it).
//!
//! ```text
//! +--------------+------------------------------------+-------------+----------------------+
//! | MCUboot      | body: the hwirl payload            | protected   | TLV area: SHA-256,   |
//! | header (32 B)| (payload header, policy,           | TLV area:   | key hash, Ed25519    |
//! | magic, sizes,| [projection], [reward])            | security    | signature of the     |
//! | version      |                                    | counter     | SHA-256              |
//! +--------------+------------------------------------+-------------+----------------------+
//!  <------------------------- hashed (SHA-256) ------------------------>
//! ```
//!
//! # Parse, don't validate
//!
//! [`ValidImage::validate`] is the one checking constructor. It runs the checks in a fixed
//! order and returns the first that failed as a small [`ImageError`]: the MCUboot
//! container ([`Header::read`]: length, magic, header fields, TLV areas), the SHA-256, the
//! key hash, the Ed25519 signature, then the hwirl payload (magic, version, MDP shape,
//! section table and bounds, section contents). After it succeeds every accessor is
//! infallible: [`ValidImage::policy`] gives a [`PolicyTable`](crate::table::PolicyTable)
//! whose lookups cannot fail, [`ValidImage::projection`] a
//! [`Projection`](crate::projection::Projection) whose arrays are checked.
//!
//! Sizes are constants ([`MAX_IMAGE_LEN`], [`POLICY_IMAGE_LEN`], ...), so a firmware can
//! keep an image in a fixed buffer. [`ImageBuilder`] writes an image into a caller's
//! buffer without allocating and signs it with a caller's key or closure; key
//! generation (which needs randomness) is the host's job.
//!
//! ```
//! use hwirl_core::image::{ImageBuilder, ImageVersion, POLICY_IMAGE_LEN, SigningKey, ValidImage};
//! use hwirl_core::style::{Policy, Style};
//! use hwirl_core::table::PackedPolicy;
//!
//! let key = SigningKey::from_bytes(&[7; 32]); // a real key comes from `hwirl keygen`
//! let policy = PackedPolicy::from_policy(&Style::LM3);
//! let mut buf = [0u8; POLICY_IMAGE_LEN];
//! let n = ImageBuilder::new(&policy)
//!     .style("LM3")
//!     .sequence(42)
//!     .version(ImageVersion::new(1, 2, 3, 4))
//!     .write_signed(&mut buf, &key)
//!     .unwrap();
//! assert_eq!(n, POLICY_IMAGE_LEN);
//!
//! let image = ValidImage::validate(&buf, &key.verifying_key()).unwrap();
//! assert_eq!(image.sequence(), 42);
//! assert_eq!(image.version().to_string(), "1.2.3+4");
//! assert_eq!(image.style_name(), "LM3");
//! let s = hwirl_core::highway::State::from_index(1234).unwrap();
//! assert_eq!(image.policy().action(s), Style::LM3.action(s));
//!
//! buf[200] ^= 1; // one flipped bit
//! assert!(ValidImage::validate(&buf, &key.verifying_key()).is_err());
//! ```
//!
//! # Where things are
//!
//! | file | what it holds |
//! | --- | --- |
//! | `mod.rs` | these docs, the format's sizes ([`HEADER_LEN`], [`MAX_IMAGE_LEN`], [`projection_len`], ...), TLV kinds and key types |
//! | `layout.rs` | byte offsets, section encodings and field readers: the one place offsets live (private) |
//! | `error.rs` | [`ImageError`] (validation) and [`BuildError`] (writing) |
//! | `version.rs` | [`ImageVersion`], MCUboot's `major.minor.revision+build` |
//! | `header.rs` | [`Header::read`]: the MCUboot container (header fields, TLV areas) |
//! | `section.rs` | the section table's entries: [`SectionKind`], [`Section`], [`ProjectionLayout`] |
//! | `payload.rs` | [`PayloadHeader::read`]: the hwirl payload's header, section table and bounds |
//! | `validate.rs` | [`ValidImage::validate`], the checking constructor (hash, key, signature, contents) |
//! | `build.rs` | [`ImageBuilder`] and its inputs [`QuantizedProjection`], [`Codes`], [`QuantizedReward`] |
//! | `key.rs` | PEM keys (PKCS#8 secret, SubjectPublicKeyInfo public) and [`key_hash`] |
//! | `example.rs` | the example image of `core/IMAGE.md` and its public test key; the format's largest image |
//!
//! Every public item is re-exported here: its path is `hwirl_core::image::Item`.

mod build;
mod error;
mod example;
mod header;
mod key;
mod layout;
mod payload;
mod section;
mod validate;
mod version;

pub use build::{Codes, ImageBuilder, QuantizedProjection, QuantizedReward};
pub use error::{BuildError, ImageError};
pub use example::{
    EXAMPLE_IMAGE_LEN, EXAMPLE_SECRET_KEY, LARGEST_IMAGE_CODES, example_public_key,
    write_example_image, write_example_reward_image, write_largest_image,
};
pub use header::Header;
pub use key::{
    KeyError, MAX_PEM_LEN, PUBLIC_KEY_DER_LEN, key_hash, parse_public_key_pem,
    parse_secret_key_pem, public_key_der,
};
pub use payload::PayloadHeader;
pub use section::{ProjectionLayout, Section, SectionKind};
pub use validate::{Unauthenticated, ValidImage, crc32, sha256};
pub use version::ImageVersion;

use crate::highway::PAIRS;
use crate::projection::MAX_FEATURES;
use crate::table::POLICY_LEN;
#[cfg(test)]
use layout::encoding;

pub use ed25519_dalek;
pub use ed25519_dalek::SigningKey;

/// The Ed25519 public key images are checked against (the firmware is built with one).
pub type PublicKey = ed25519_dalek::VerifyingKey;

/// MCUboot's image magic, the first four bytes (little-endian) of every image.
pub const IMAGE_MAGIC: u32 = 0x96f3_b83d;
/// The first four bytes of the hwirl payload (the MCUboot image body).
pub const MAGIC: [u8; 4] = *b"HWIR";
/// The payload format version this code writes and reads.
pub const VERSION: u16 = 2;
/// Size of the MCUboot header hwirl writes (imgtool's `--header-size 0x20`; a reader
/// accepts any header size from this up, as MCUboot does).
pub const HEADER_LEN: usize = 32;
/// Size of the hwirl payload's own header (magic, version, shape, style, fingerprint,
/// section table).
pub const PAYLOAD_HEADER_LEN: usize = 100;
/// Most sections an image has: policy, projection, reward.
pub const MAX_SECTIONS: usize = 3;
/// Size of the style name field (ASCII, NUL-padded).
pub const STYLE_NAME_LEN: usize = 16;
/// Size of the training fingerprint (a SHA-256 of the training configuration).
pub const FINGERPRINT_LEN: usize = 32;
/// Size of the image hash (SHA-256), as the SHA256 TLV holds it and SMP reports it.
pub const HASH_LEN: usize = 32;
/// Size of the Ed25519 signature TLV's value.
pub const SIGNATURE_LEN: usize = 64;
/// MCUboot TLV kind: SHA-256 of the public key's SubjectPublicKeyInfo DER.
pub const TLV_KEYHASH: u16 = 0x01;
/// MCUboot TLV kind: SHA-256 of header, body and protected TLV area.
pub const TLV_SHA256: u16 = 0x10;
/// MCUboot TLV kind: Ed25519 signature of the SHA-256.
pub const TLV_ED25519: u16 = 0x24;
/// MCUboot TLV kind: the security counter (anti-rollback), protected, 4 bytes.
pub const TLV_SEC_CNT: u16 = 0x50;
/// Size of the protected TLV area hwirl writes: info header and the security counter.
pub const PROTECTED_TLV_LEN: usize = 4 + (4 + 4);
/// Size of the (unprotected) TLV area: info header, SHA-256, key hash, signature.
pub const TLV_LEN: usize = 4 + (4 + HASH_LEN) + (4 + 32) + (4 + SIGNATURE_LEN);
/// What the MCUboot container adds to the hwirl payload: header and both TLV areas.
pub const CONTAINER_LEN: usize = HEADER_LEN + PROTECTED_TLV_LEN + TLV_LEN;
/// Size of the training traffic a policy section of encoding 1 carries after its groups:
/// arrival and closing probabilities of the three road lanes, six f32.
pub const TRAFFIC_LEN: usize = 4 * 2 * crate::highway::ROAD_LANES;
/// Size of a policy section with its training traffic (encoding 1): 1,524 bytes.
pub const POLICY_TRAFFIC_LEN: usize = POLICY_LEN + TRAFFIC_LEN;
/// Size of the reward section of encoding 0 (older images): an f32 scale and 25000 int16
/// codes, 50,004 bytes.
pub const REWARD_LEN: usize = 4 + 2 * PAIRS;
/// Size of what a reward section of encoding 1 adds after its scale: the discount (f32),
/// the form (u8) and three reserved zero bytes.
pub const REWARD_ORIGIN_LEN: usize = 4 + 1 + 3;
/// Size of a reward section with its origin (encoding 1): 50,012 bytes.
pub const REWARD_ORIGIN_SECTION_LEN: usize = REWARD_LEN + REWARD_ORIGIN_LEN;
/// Size of a projection section's fixed part (d, flags, count, gamma).
pub const PROJECTION_FIXED_LEN: usize = 12;
/// Size of the largest projection section: dense, 16 features, importance rating.
pub const MAX_PROJECTION_LEN: usize = projection_len(MAX_FEATURES, true, false, PAIRS);
/// Size of the smallest payload: header and policy.
pub const MIN_PAYLOAD_LEN: usize = PAYLOAD_HEADER_LEN + POLICY_LEN;
/// Size of the largest payload: every section at its largest.
pub const MAX_PAYLOAD_LEN: usize =
    PAYLOAD_HEADER_LEN + POLICY_TRAFFIC_LEN + MAX_PROJECTION_LEN + REWARD_ORIGIN_SECTION_LEN;
/// Size of a policy-only image (the smallest image): 1,788 bytes.
pub const POLICY_IMAGE_LEN: usize = CONTAINER_LEN + MIN_PAYLOAD_LEN;
/// Size of the largest image: every section at its largest (the policy with its training
/// traffic, the reward with its origin), a 32-byte header: 452,156 bytes.
pub const MAX_IMAGE_LEN: usize = CONTAINER_LEN + MAX_PAYLOAD_LEN;
/// The largest security counter (the SEC_CNT TLV is a u32): an image with it can never
/// be followed by a newer one.
pub const MAX_SECURITY_COUNTER: u32 = u32::MAX;

const _: () = {
    assert!(POLICY_IMAGE_LEN <= 1_800);
    assert!(MAX_IMAGE_LEN <= u32::MAX as usize);
    assert!(TLV_LEN <= u16::MAX as usize && CONTAINER_LEN < MIN_PAYLOAD_LEN);
    assert!(PAIRS <= u16::MAX as usize);
};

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

#[cfg(test)]
mod reward_tests;
#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod traffic_tests;
