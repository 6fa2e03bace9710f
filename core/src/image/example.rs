//! The example image of `core/IMAGE.md` and the public test key that signs it.

use super::{
    BuildError, CONTAINER_LEN, Codes, FINGERPRINT_LEN, ImageBuilder, ImageVersion,
    PAYLOAD_HEADER_LEN, PublicKey, QuantizedProjection, QuantizedReward, SigningKey,
    projection_len,
};
use crate::highway::PAIRS;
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
