//! The example image of `core/IMAGE.md` and the public test key that signs it.

use super::{
    BuildError, CONTAINER_LEN, Codes, FINGERPRINT_LEN, ImageBuilder, ImageVersion,
    PAYLOAD_HEADER_LEN, PublicKey, QuantizedProjection, QuantizedReward, SigningKey,
    projection_len,
};
use crate::highway::{PAIRS, TrafficModel};
use crate::projection::{MAX_FEATURES, RewardForm, RewardOrigin};
use crate::table::{POLICY_LEN, PackedPolicy};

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
/// The example image of `core/IMAGE.md`: the LM3 policy, style "LM3", version 1.2.3+4,
/// security counter 1, a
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
        .version(ImageVersion::new(1, 2, 3, 4))
        .fingerprint(fingerprint)
        .projection(projection)
        .write_signed(out, &SigningKey::from_bytes(&EXAMPLE_SECRET_KEY))
}

/// Size of the example image of `core/IMAGE.md`.
pub const EXAMPLE_IMAGE_LEN: usize =
    CONTAINER_LEN + PAYLOAD_HEADER_LEN + POLICY_LEN + projection_len(2, true, true, 3);

/// An image with the LM3 policy and a reward section of 25000 pseudo-random int16 codes
/// (a fixed 64-bit linear congruential sequence, scale 1/32767), signed with
/// [`EXAMPLE_SECRET_KEY`]: the reward the planner's benchmark and example plan. Returns
/// its length.
pub fn write_example_reward_image(out: &mut [u8]) -> Result<usize, BuildError> {
    let mut codes = [0i16; PAIRS];
    let mut x = 1u64;
    for c in codes.iter_mut() {
        x = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        // The top 16 bits of the state, as a signed code.
        *c = i16::from_be_bytes([(x >> 56) as u8, (x >> 48) as u8]);
    }
    let policy = PackedPolicy::from_policy(&crate::style::Style::LM3);
    ImageBuilder::new(&policy)
        .style("random-reward")
        .reward(QuantizedReward {
            scale: 1.0 / 32_767.0,
            values: &codes,
        })
        .write_signed(out, &SigningKey::from_bytes(&EXAMPLE_SECRET_KEY))
}

/// Codes a [`write_largest_image`] needs room for: a dense projection of
/// [`MAX_FEATURES`] per pair.
pub const LARGEST_IMAGE_CODES: usize = PAIRS * MAX_FEATURES;

/// The reward codes of [`write_largest_image`]'s image (a constant, read-only).
static LARGEST_IMAGE_REWARD: [i16; PAIRS] = [-3; PAIRS];

/// The format's largest image, [`MAX_IMAGE_LEN`](super::MAX_IMAGE_LEN) bytes, for
/// measuring and testing the worst case: the LM3 policy with the default training
/// traffic, a dense projection of [`MAX_FEATURES`] features with importance rating
/// (gamma 0.9), and a reward section with its discount (0.9) and form; style "LM3",
/// sequence and version build `sequence`, signed with `key`. No training makes one
/// (learned projections are stored sparsely), so the codes are a fixed pattern in
/// -3..=3 with no pair all zero (the dense encoding is then the smaller), written into
/// `codes`, the caller's scratch of [`LARGEST_IMAGE_CODES`] values. Returns its length.
///
/// # Errors
/// [`BuildError`] when `out` is too small or `codes` is not [`LARGEST_IMAGE_CODES`] long.
pub fn write_largest_image(
    out: &mut [u8],
    codes: &mut [i8],
    key: &SigningKey,
    sequence: u32,
) -> Result<usize, BuildError> {
    // Repeating -3, -2, -1, 1, 2, 3: never 0.
    const PATTERN: [i8; 6] = [-3, -2, -1, 1, 2, 3];
    for (c, p) in codes.iter_mut().zip(PATTERN.iter().cycle()) {
        *c = *p;
    }
    let unit = [0.5f32; MAX_FEATURES];
    ImageBuilder::new(&PackedPolicy::from_policy(&crate::style::Style::LM3))
        .style("LM3")
        .sequence(sequence)
        .version(ImageVersion::new(0, 0, 0, sequence))
        .traffic(TrafficModel::DEFAULT)
        .projection(QuantizedProjection {
            gamma: 0.9,
            scales: &unit,
            mu_e: &unit,
            centre: &unit,
            w: &unit,
            sqrt_ev: Some(&unit),
            codes: Codes::Dense(codes),
        })
        .reward(QuantizedReward {
            scale: 0.5,
            values: &LARGEST_IMAGE_REWARD,
        })
        .reward_origin(RewardOrigin {
            discount: 0.9,
            form: RewardForm::Linear,
        })
        .write_signed(out, key)
}
