//! Vehicle images on the host side: signing keys, quantizing, packing and signing a
//! learned policy into an image, and reading an image back. The format itself is defined
//! once, in `hwirl_core::image`.
//!
//! | module | what it holds |
//! | --- | --- |
//! | `keys` | Ed25519 signing keys: generation, key files |
//! | `export` | quantize, pack, sign and write policy images (`hwirl export`) |
//! | [`inspect`] | what an image holds and whether it passes every check (`hwirl inspect`) |
//! | `quantization` | what the int16 reward section does to a learned reward ([`check_reward_quantization`]: its error, the agreement of the policies) |
//! | `plan` | a learned reward as the vehicle holds it, planned by the core's fixed-point planner (`hwirl transfer`) |
//!
//! ```
//! use hwirl::core::image::{EXAMPLE_SECRET_KEY, SigningKey, example_public_key};
//! use hwirl::core::style::Style;
//! use hwirl::image::{ExportInput, build_image, inspect};
//! use hwirl::policy::TabularPolicy;
//!
//! // LN's rule as a signed image, and what `hwirl inspect` sees in it.
//! let policy = TabularPolicy::from_policy(&Style::LN);
//! let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
//! let image = build_image(&ExportInput::policy_only(&policy, "LN", 1), &key).unwrap();
//! let seen = inspect(&image.bytes, Some(&example_public_key()));
//! assert!(seen.signature_checked);
//! assert_eq!(seen.length, image.bytes.len());
//! ```

pub(crate) mod export;
pub(crate) mod inspect;
pub(crate) mod keys;
pub(crate) mod plan;
pub(crate) mod quantization;

/// Read an image file: at most [`MAX_IMAGE_LEN`](crate::core::image::MAX_IMAGE_LEN)
/// bytes, the largest the format takes (a longer file is refused before it is read whole).
/// Nothing is checked yet: [`inspect`], or the core's `ValidImage`, checks the bytes.
///
/// # Errors
/// An [`InputError`](crate::io::InputError) naming the file: missing, unreadable or longer.
pub fn read_image_file(path: &std::path::Path) -> Result<Vec<u8>, crate::io::InputError> {
    crate::io::files::read_bounded(path, crate::core::image::MAX_IMAGE_LEN as u64)
}

pub use export::{
    ExportError, ExportInput, Exported, FeatureMatrix, ProjectionData, ProjectionError,
    QuantizationFigures, QuantizationReport, RewardData, build_image, export_image, fingerprint,
};
pub use inspect::{
    HeaderReport, Inspection, PayloadReport, ProjectionSummary, RewardSummary, SectionReport,
    Summary, inspect,
};
pub use keys::{
    HexError, KeyError, KeyPair, PUBLIC_KEY_FILE, SECRET_KEY_FILE, generate_signing_key, hex,
    keygen, parse_hex32, parse_public_key, public_key_hex, public_key_pem,
    read_optional_public_key, read_public_key, read_signing_key, write_key_pair,
};
pub use plan::{FixedPlan, ReplanError, RewardImage, plan_fixed, replan_image};
pub use quantization::{RewardQuantizationReport, check_reward_quantization, dequantized_reward};
