//! Ed25519 signing keys for images: generation, files, parsing.
//!
//! `hwirl keygen --out DIR` writes two PEM files, as MCUboot's `imgtool` does: `DIR/hwirl.key`,
//! the secret key as PKCS#8 (`-----BEGIN PRIVATE KEY-----`), created with mode 0600 and
//! never overwritten; and `DIR/hwirl.pub` (mode 0644), the public key as
//! SubjectPublicKeyInfo (`-----BEGIN PUBLIC KEY-----`), which the firmware takes
//! (`hwirl-fw --pubkey`), `hwirl inspect --pubkey` reads and `imgtool verify -k` /
//! `imgtool getpub -k` read. A key made by `imgtool keygen -t ed25519` works wherever a
//! hwirl key does. Keys come from the operating system's random number generator. The
//! PEM parsing is the core's ([`hwirl_core::image::parse_secret_key_pem`]), shared with
//! the firmware; the encoding is `ed25519-dalek`'s (`pkcs8`/`spki`).
//!
//! ```
//! use hwirl::image::{parse_public_key, public_key_hex, public_key_pem};
//! use hwirl::core::image::example_public_key;
//!
//! let pem = public_key_pem(&example_public_key());
//! assert!(pem.starts_with("-----BEGIN PUBLIC KEY-----\n"));
//! assert_eq!(parse_public_key(&pem), Ok(example_public_key()));
//! assert_eq!(
//!     public_key_hex(&example_public_key()),
//!     "d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a"
//! );
//! ```

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use hwirl_core::image::ed25519_dalek::ed25519::KeypairBytes;
use hwirl_core::image::ed25519_dalek::pkcs8::spki::der::pem::LineEnding;
use hwirl_core::image::ed25519_dalek::pkcs8::{self, EncodePrivateKey, EncodePublicKey};
use hwirl_core::image::{
    KeyError as PemKeyError, PublicKey, SigningKey, parse_public_key_pem, parse_secret_key_pem,
};

use crate::io::files::{InputError, read_to_string, write_bytes_atomically};

/// File name of the secret key in a key directory.
pub const SECRET_KEY_FILE: &str = "hwirl.key";
/// File name of the public key in a key directory.
pub const PUBLIC_KEY_FILE: &str = "hwirl.pub";

/// Why a key pair could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KeyError {
    /// A secret key is already there; it is never overwritten.
    #[error("{0}: a secret key already exists; refusing to overwrite it (move it away first)")]
    Exists(PathBuf),
    /// The operating system's random number generator failed.
    #[error("cannot get random bytes from the operating system: {0}")]
    Random(#[source] getrandom::Error),
    /// Encoding a key as PEM failed. The `pkcs8` error is held as it is but is not a
    /// [`source`](std::error::Error::source): `pkcs8` implements `std::error::Error` only
    /// with its `std` feature, which hwirl does not ask for.
    #[error("cannot encode the key as PEM: {0}")]
    Encode(pkcs8::Error),
    /// Writing a key file failed.
    #[error("{path}: cannot write: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
}

/// The files `hwirl keygen` wrote and the public key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyPair {
    /// The secret key file (mode 0600).
    pub secret_path: PathBuf,
    /// The public key file.
    pub public_path: PathBuf,
    /// The public key.
    pub public_key: PublicKey,
}

/// A new signing key from the operating system's random number generator.
pub fn generate_signing_key() -> Result<SigningKey, KeyError> {
    let mut seed = [0u8; 32];
    getrandom::fill(&mut seed).map_err(KeyError::Random)?;
    Ok(SigningKey::from_bytes(&seed))
}

/// Generate a key pair and write it into `dir` (created if missing).
pub fn keygen(dir: &Path) -> Result<KeyPair, KeyError> {
    let secret = dir.join(SECRET_KEY_FILE);
    if secret.exists() {
        return Err(KeyError::Exists(secret));
    }
    write_key_pair(dir, &generate_signing_key()?)
}

/// The public key as SubjectPublicKeyInfo PEM (what `imgtool getpub --encoding pem`
/// prints).
pub fn public_key_pem(key: &PublicKey) -> String {
    // Encoding 32 bytes into a fresh buffer does not fail; an empty text (refused by
    // every reader) would be the result if it did.
    key.to_public_key_pem(LineEnding::LF).unwrap_or_default()
}

/// Write `key` as a key pair into `dir`: the secret key file (PKCS#8 PEM) with mode 0600,
/// created only if no file of that name exists (atomically: a temporary file, synced,
/// then linked into place without replacing anything), then the public key file
/// (SubjectPublicKeyInfo PEM).
pub fn write_key_pair(dir: &Path, key: &SigningKey) -> Result<KeyPair, KeyError> {
    let secret_path = dir.join(SECRET_KEY_FILE);
    let public_path = dir.join(PUBLIC_KEY_FILE);
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| KeyError::Io { path, source }
    };
    // PKCS#8 v1 (the secret alone), byte for byte what imgtool's `cryptography` writes.
    let secret_pem = KeypairBytes {
        secret_key: key.to_bytes(),
        public_key: None,
    }
    .to_pkcs8_pem(LineEnding::LF)
    .map_err(KeyError::Encode)?;
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    // tempfile creates its files with mode 0600 on Unix.
    let mut tmp = tempfile::Builder::new()
        .prefix(".hwirl-key-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(io_err(dir))?;
    tmp.write_all(secret_pem.as_bytes())
        .map_err(io_err(tmp.path()))?;
    tmp.as_file().sync_all().map_err(io_err(tmp.path()))?;
    tmp.persist_noclobber(&secret_path).map_err(|e| {
        if e.error.kind() == io::ErrorKind::AlreadyExists {
            KeyError::Exists(secret_path.clone())
        } else {
            KeyError::Io {
                path: secret_path.clone(),
                source: e.error,
            }
        }
    })?;
    let public_key = key.verifying_key();
    let public_pem = public_key_pem(&public_key);
    write_bytes_atomically(&public_path, public_pem.as_bytes()).map_err(io_err(&public_path))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&public_path, std::fs::Permissions::from_mode(0o644))
            .map_err(io_err(&public_path))?;
    }
    Ok(KeyPair {
        secret_path,
        public_path,
        public_key,
    })
}

/// Read a secret key file: PKCS#8 PEM, as [`write_key_pair`] and `imgtool keygen -t
/// ed25519` write it. Refuses a file that others can read (as ssh does), since the key
/// signs what vehicles will drive with.
pub fn read_signing_key(path: &Path) -> Result<SigningKey, InputError> {
    let text = read_to_string(path)?;
    let key = parse_secret_key_pem(text.as_bytes())
        .map_err(|e| InputError::whole(path, e.to_string()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let meta = std::fs::metadata(path)
            .map_err(|e| InputError::whole(path, format!("cannot read: {e}")))?;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(InputError::whole(
                path,
                format!(
                    "secret key is accessible by others (mode {mode:04o}); \
                     run `chmod 600 {}`",
                    path.display()
                ),
            ));
        }
    }
    Ok(key)
}

/// Read a public key file (SubjectPublicKeyInfo PEM).
pub fn read_public_key(path: &Path) -> Result<PublicKey, InputError> {
    let text = read_to_string(path)?;
    parse_public_key(&text).map_err(|e| InputError::whole(path, e.to_string()))
}

/// [`read_public_key`] of `path` when one is given (a command's optional `--pubkey`).
///
/// # Errors
/// As [`read_public_key`].
pub fn read_optional_public_key(path: Option<&Path>) -> Result<Option<PublicKey>, InputError> {
    path.map(read_public_key).transpose()
}

/// Parse a public key from SubjectPublicKeyInfo PEM text.
///
/// # Errors
/// The core's [`PemKeyError`]: not PEM, not an Ed25519 public key, a weak key, ...
pub fn parse_public_key(text: &str) -> Result<PublicKey, PemKeyError> {
    parse_public_key_pem(text.as_bytes())
}

/// The public key as 64 lower-case hex digits (for display).
pub fn public_key_hex(key: &PublicKey) -> String {
    hex(key.as_bytes())
}

/// Lower-case hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Why a text is not 64 hex digits ([`parse_hex32`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum HexError {
    /// Not 64 bytes long: the number of characters found.
    #[error("found {0} characters")]
    Length(usize),
    /// A character that is not a hex digit, at its 1-based byte position.
    #[error("`{digit}` at position {position} is not a hex digit")]
    Digit {
        /// The character.
        digit: char,
        /// Its 1-based byte position.
        position: usize,
    },
}

/// Parse exactly 32 bytes from 64 hex digits (`0-9`, `a-f`, `A-F` only: no sign, no
/// spaces, no `0x`).
///
/// # Errors
/// [`HexError`]: the wrong length, or the first character that is not a hex digit.
pub fn parse_hex32(text: &str) -> Result<[u8; 32], HexError> {
    if text.len() != 64 {
        return Err(HexError::Length(text.chars().count()));
    }
    if let Some((i, c)) = text.char_indices().find(|(_, c)| !c.is_ascii_hexdigit()) {
        return Err(HexError::Digit {
            digit: c,
            position: i + 1,
        });
    }
    let mut out = [0u8; 32];
    for (o, pair) in out.iter_mut().zip(text.as_bytes().chunks_exact(2)) {
        let digit = |b: u8| char::from(b).to_digit(16).unwrap_or(0) as u8;
        *o = digit(pair[0]) * 16 + digit(pair[1]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::image::{EXAMPLE_SECRET_KEY, example_public_key};

    #[test]
    fn key_pair_files_round_trip_as_pem_and_the_secret_is_private() {
        let dir = tempfile::tempdir().unwrap();
        let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
        let pair = write_key_pair(dir.path(), &key).unwrap();
        assert_eq!(pair.public_key, example_public_key());
        assert_eq!(read_signing_key(&pair.secret_path).unwrap(), key);
        assert_eq!(read_public_key(&pair.public_path).unwrap(), pair.public_key);
        // The same bytes as Python's `cryptography` (imgtool's) writes for this key.
        let public = std::fs::read(&pair.public_path).unwrap();
        assert_eq!(
            public,
            include_bytes!("../../../core/testdata/example.pub.pem")
        );
        let secret = std::fs::read(&pair.secret_path).unwrap();
        assert_eq!(secret, include_bytes!("../../../core/testdata/example.pem"));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&pair.secret_path)
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600);
            let mode = std::fs::metadata(&pair.public_path)
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o644);
        }
        // Only the two key files: no temporary file left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn an_existing_secret_key_is_never_overwritten() {
        let dir = tempfile::tempdir().unwrap();
        let first = keygen(dir.path()).unwrap();
        let before = std::fs::read(&first.secret_path).unwrap();
        let err = keygen(dir.path()).unwrap_err();
        assert!(matches!(err, KeyError::Exists(_)), "{err}");
        assert!(err.to_string().contains("refusing to overwrite"));
        // Also when the check and the write race: the link refuses.
        let err = write_key_pair(dir.path(), &SigningKey::from_bytes(&[3; 32])).unwrap_err();
        assert!(matches!(err, KeyError::Exists(_)), "{err}");
        assert_eq!(std::fs::read(&first.secret_path).unwrap(), before);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn generated_keys_differ() {
        let a = generate_signing_key().unwrap();
        let b = generate_signing_key().unwrap();
        assert_ne!(a.to_bytes(), b.to_bytes());
    }

    #[test]
    fn a_key_made_by_imgtool_keygen_signs_and_verifies() {
        let dir = tempfile::tempdir().unwrap();
        let s = dir.path().join("imgtool.pem");
        std::fs::write(&s, include_bytes!("../../../core/testdata/imgtool-key.pem")).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&s, std::fs::Permissions::from_mode(0o600)).unwrap();
        }
        let p = dir.path().join("imgtool.pub.pem");
        std::fs::write(
            &p,
            include_bytes!("../../../core/testdata/imgtool-key.pub.pem"),
        )
        .unwrap();
        assert_eq!(
            read_signing_key(&s).unwrap().verifying_key(),
            read_public_key(&p).unwrap()
        );
    }

    #[test]
    fn bad_key_files_are_refused_with_the_reason() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.pub");
        std::fs::write(&p, format!("{}\n", hex(example_public_key().as_bytes()))).unwrap();
        let e = read_public_key(&p).unwrap_err().to_string();
        assert!(e.contains("k.pub: not a PEM key file"), "{e}");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let s = dir.path().join("k.key");
            std::fs::write(&s, include_bytes!("../../../core/testdata/example.pem")).unwrap();
            std::fs::set_permissions(&s, std::fs::Permissions::from_mode(0o644)).unwrap();
            let e = read_signing_key(&s).unwrap_err().to_string();
            assert!(e.contains("accessible by others (mode 0644)"), "{e}");
            std::fs::set_permissions(&s, std::fs::Permissions::from_mode(0o600)).unwrap();
            assert_eq!(read_signing_key(&s).unwrap().to_bytes(), EXAMPLE_SECRET_KEY);
        }
        let pair =
            write_key_pair(&dir.path().join("k"), &SigningKey::from_bytes(&[2; 32])).unwrap();
        let e = read_signing_key(&pair.public_path).unwrap_err().to_string();
        assert!(e.contains("this is a public key"), "{e}");
        let e = read_public_key(&pair.secret_path).unwrap_err().to_string();
        assert!(e.contains("this is a secret key"), "{e}");
        let missing = read_public_key(&dir.path().join("none.pub")).unwrap_err();
        assert!(missing.to_string().contains("cannot read"));
    }

    /// Issue 15: `u8::from_str_radix` takes a leading `+`, so `+f+f...` passed as hex.
    #[test]
    fn hex_with_a_sign_or_other_non_digits_is_refused() {
        let good = "ab".repeat(32);
        assert_eq!(parse_hex32(&good), Ok([0xab; 32]));
        assert_eq!(parse_hex32(&good.to_uppercase()), Ok([0xab; 32]));
        for bad in [
            format!("+f{}", "f".repeat(62)),
            format!("{}+f", "0".repeat(62)),
            format!("-1{}", "0".repeat(62)),
            format!(" {} ", "0".repeat(62)),
            format!("0x{}", "0".repeat(62)),
            format!("{}g", "0".repeat(63)),
        ] {
            assert!(parse_hex32(&bad).is_err(), "{bad:?} accepted");
        }
        let e = parse_hex32(&format!("+f{}", "f".repeat(62))).unwrap_err();
        assert_eq!(
            e,
            HexError::Digit {
                digit: '+',
                position: 1
            }
        );
        assert_eq!(e.to_string(), "`+` at position 1 is not a hex digit");
        let e = parse_hex32("ab").unwrap_err();
        assert_eq!(e, HexError::Length(2));
        assert_eq!(e.to_string(), "found 2 characters");
        // The count is of characters: 31 two-byte characters (62 bytes) are 31.
        assert_eq!(parse_hex32(&"é".repeat(31)), Err(HexError::Length(31)));
    }

    #[test]
    fn public_key_text_errors_are_the_cores() {
        assert_eq!(parse_public_key("not pem"), Err(PemKeyError::NotPem));
        let secret = std::str::from_utf8(include_bytes!("../../../core/testdata/example.pem"))
            .unwrap()
            .to_owned();
        let e = parse_public_key(&secret).unwrap_err();
        assert_eq!(e, PemKeyError::SecretKey);
        assert!(e.to_string().contains("this is a secret key"), "{e}");
    }

    #[test]
    fn key_generation_errors_hold_their_source() {
        let e = KeyError::Random(getrandom::Error::UNSUPPORTED);
        assert!(std::error::Error::source(&e).is_some());
        assert!(
            e.to_string()
                .starts_with("cannot get random bytes from the operating system: "),
            "{e}"
        );
        let e = KeyError::Encode(pkcs8::Error::KeyMalformed);
        assert!(matches!(e, KeyError::Encode(pkcs8::Error::KeyMalformed)));
        assert_eq!(
            e.to_string(),
            format!(
                "cannot encode the key as PEM: {}",
                pkcs8::Error::KeyMalformed
            )
        );
    }
}
