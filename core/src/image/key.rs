//! Ed25519 keys as the embedded ecosystem stores them: PEM (RFC 7468) around PKCS#8
//! (secret keys, `-----BEGIN PRIVATE KEY-----`) and SubjectPublicKeyInfo (public keys,
//! `-----BEGIN PUBLIC KEY-----`), as `imgtool keygen -t ed25519` and `imgtool getpub`
//! write them; and [`key_hash`], MCUboot's KEYHASH of a public key.
//!
//! Parsing is here, in the core, without allocation, so that the host (`hwirl export`,
//! `inspect`) and the simulated firmware (`hwirl-fw --pubkey`) share it. The DER is
//! handled by the RustCrypto `pkcs8`/`spki` crates (through `ed25519-dalek`), the armour
//! by `pem-rfc7468`.
//!
//! ```
//! use hwirl_core::image::{example_public_key, parse_public_key_pem};
//!
//! // RFC 8032's first test key, as `imgtool getpub --encoding pem` prints it.
//! let pem = "-----BEGIN PUBLIC KEY-----\n\
//!            MCowBQYDK2VwAyEA11qYAYKxCrfVS/7TyWQHOg7hcvPapiMlrwIaaPcHURo=\n\
//!            -----END PUBLIC KEY-----\n";
//! assert_eq!(parse_public_key_pem(pem.as_bytes()), Ok(example_public_key()));
//! ```

use core::fmt;

use ed25519_dalek::ed25519::pkcs8::ALGORITHM_ID;
use ed25519_dalek::pkcs8::spki::SubjectPublicKeyInfoRef;
use ed25519_dalek::pkcs8::spki::der::Encode;
use ed25519_dalek::pkcs8::spki::der::asn1::BitStringRef;
use ed25519_dalek::pkcs8::{DecodePrivateKey, DecodePublicKey};

use super::{HASH_LEN, PublicKey, SigningKey, sha256};

/// Size of an Ed25519 public key's SubjectPublicKeyInfo DER (RFC 8410): 44 bytes.
pub const PUBLIC_KEY_DER_LEN: usize = 44;
/// The longest PEM key text read (a PKCS#8 v2 secret key with its public key is ~170
/// bytes; this leaves room for comments and line endings).
pub const MAX_PEM_LEN: usize = 1024;

/// The PEM label of a PKCS#8 secret key.
const SECRET_LABEL: &str = "PRIVATE KEY";
/// The PEM label of a SubjectPublicKeyInfo public key.
const PUBLIC_LABEL: &str = "PUBLIC KEY";

/// Why a text is not the Ed25519 key expected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum KeyError {
    /// Longer than [`MAX_PEM_LEN`] bytes.
    TooLong,
    /// Not PEM (no `-----BEGIN ...-----` armour, or damaged base64).
    NotPem,
    /// A secret key where a public key was expected.
    SecretKey,
    /// A public key where a secret key was expected.
    PublicKey,
    /// A password-protected secret key (`ENCRYPTED PRIVATE KEY`): not supported.
    Encrypted,
    /// PEM with another label (a certificate, an RSA or EC key, ...).
    Label,
    /// The DER inside is not an Ed25519 key of the expected kind.
    NotEd25519,
    /// A weak (small-order) public key, against which no signature verifies strictly.
    Weak,
}

impl core::error::Error for KeyError {}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            KeyError::TooLong => "too long to be a PEM key file",
            KeyError::NotPem => {
                "not a PEM key file (expected `-----BEGIN PUBLIC KEY-----` or \
                                 `-----BEGIN PRIVATE KEY-----`, as `hwirl keygen` and \
                                 `imgtool keygen -t ed25519` write)"
            }
            KeyError::SecretKey => {
                "this is a secret key; give the public key (`hwirl.pub`, \
                                    or `imgtool getpub --encoding pem -k KEY`)"
            }
            KeyError::PublicKey => "this is a public key; give the secret key",
            KeyError::Encrypted => {
                "a password-protected secret key is not supported \
                                    (`imgtool keygen` without `-p`)"
            }
            KeyError::Label => "PEM, but not an Ed25519 PUBLIC KEY or PRIVATE KEY",
            KeyError::NotEd25519 => "not an Ed25519 key (`imgtool keygen -t ed25519` makes one)",
            KeyError::Weak => {
                "a weak (small-order) Ed25519 key, against which no image \
                               signature verifies"
            }
        })
    }
}

/// Decode PEM `text` with the expected label into `buf`, naming what else it was.
fn decode<'b>(text: &[u8], buf: &'b mut [u8], want: &str) -> Result<&'b [u8], KeyError> {
    if text.len() > MAX_PEM_LEN {
        return Err(KeyError::TooLong);
    }
    let text = text.trim_ascii();
    let (label, der) = pem_rfc7468::decode(text, buf).map_err(|_| KeyError::NotPem)?;
    if label == want {
        return Ok(der);
    }
    Err(match label {
        SECRET_LABEL => KeyError::SecretKey,
        PUBLIC_LABEL => KeyError::PublicKey,
        "ENCRYPTED PRIVATE KEY" => KeyError::Encrypted,
        _ => KeyError::Label,
    })
}

/// Parse an Ed25519 public key from SubjectPublicKeyInfo PEM (`-----BEGIN PUBLIC
/// KEY-----`). Refuses weak (small-order) keys.
pub fn parse_public_key_pem(text: &[u8]) -> Result<PublicKey, KeyError> {
    let mut buf = [0u8; MAX_PEM_LEN];
    let der = decode(text, &mut buf, PUBLIC_LABEL)?;
    let key = PublicKey::from_public_key_der(der).map_err(|_| KeyError::NotEd25519)?;
    if key.is_weak() {
        return Err(KeyError::Weak);
    }
    Ok(key)
}

/// Parse an Ed25519 secret key from PKCS#8 PEM (`-----BEGIN PRIVATE KEY-----`, v1 or
/// v2), as `imgtool keygen -t ed25519` and `hwirl keygen` write it.
pub fn parse_secret_key_pem(text: &[u8]) -> Result<SigningKey, KeyError> {
    let mut buf = [0u8; MAX_PEM_LEN];
    let der = decode(text, &mut buf, SECRET_LABEL)?;
    SigningKey::from_pkcs8_der(der).map_err(|_| KeyError::NotEd25519)
}

/// The SubjectPublicKeyInfo DER of `key` (what `imgtool getpub --encoding der`
/// prints, and what MCUboot's KEYHASH hashes).
pub fn public_key_der(key: &PublicKey) -> [u8; PUBLIC_KEY_DER_LEN] {
    let mut der = [0u8; PUBLIC_KEY_DER_LEN];
    let encoded = BitStringRef::new(0, key.as_bytes()).and_then(|bits| {
        SubjectPublicKeyInfoRef {
            algorithm: ALGORITHM_ID,
            subject_public_key: bits,
        }
        .encode_to_slice(&mut der)
        .map(|d| d.len())
    });
    // A 32-byte key always encodes to 44 bytes; on the impossible failure the zeroed
    // array hashes to a KEYHASH no image carries, so nothing verifies.
    if encoded != Ok(PUBLIC_KEY_DER_LEN) {
        der = [0; PUBLIC_KEY_DER_LEN];
    }
    der
}

/// MCUboot's KEYHASH of `key`: the SHA-256 of its SubjectPublicKeyInfo DER (imgtool's
/// `get_public_bytes()` for Ed25519).
pub fn key_hash(key: &PublicKey) -> [u8; HASH_LEN] {
    sha256(&public_key_der(key))
}
