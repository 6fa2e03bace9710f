//! What the image tests of one section share: the example key, re-sealing an edited
//! image, and validating with the example's public key.

use super::*;
use ed25519_dalek::Signer;

/// The example image's secret key (RFC 8032's first test vector).
pub(super) fn key() -> SigningKey {
    SigningKey::from_bytes(&EXAMPLE_SECRET_KEY)
}

/// Recompute the SHA-256 and the signature of an image hwirl wrote (a 32-byte header).
pub(super) fn reseal(bytes: &mut [u8]) {
    let img_size = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let at = HEADER_LEN + img_size + PROTECTED_TLV_LEN;
    let hash = sha256(&bytes[..at]);
    bytes[at + 8..at + 40].copy_from_slice(&hash);
    let sig = key().sign(&hash).to_bytes();
    bytes[at + 80..at + 144].copy_from_slice(&sig);
}

/// Validate against the example's public key.
pub(super) fn validate(bytes: &[u8]) -> Result<ValidImage<'_>, ImageError> {
    ValidImage::validate(bytes, &example_public_key())
}
