//! The MCUboot container: the first validation stages ([`Header::read`]), which check
//! the length, MCUboot's header fields and both TLV areas, but not the hash, the key,
//! the signature or the hwirl payload inside.

use super::layout::{array, mcuboot, tlv, u8_at, u16_at, u32_at};
use super::{
    HASH_LEN, HEADER_LEN, IMAGE_MAGIC, ImageError, ImageVersion, MAX_IMAGE_LEN, MAX_PAYLOAD_LEN,
    MIN_PAYLOAD_LEN, POLICY_IMAGE_LEN, SIGNATURE_LEN, TLV_ED25519, TLV_KEYHASH, TLV_SEC_CNT,
    TLV_SHA256,
};

/// The checked MCUboot container of an image: header fields and TLVs, read but not yet
/// checked against each other (hash, key hash, signature) or the payload.
///
/// [`ValidImage::validate`](super::ValidImage::validate) starts with [`Header::read`];
/// tools use it alone to show what an image that fails a later check declares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    header_len: u16,
    body_len: u32,
    protected_tlv_len: u16,
    image_len: u32,
    version: ImageVersion,
    security_counter: u32,
    hash: [u8; HASH_LEN],
    key_hash: [u8; HASH_LEN],
    signature: [u8; SIGNATURE_LEN],
}

/// The TLVs found in both areas (each at most once).
#[derive(Default)]
struct Tlvs {
    security_counter: Option<u32>,
    hash: Option<[u8; HASH_LEN]>,
    key_hash: Option<[u8; HASH_LEN]>,
    signature: Option<[u8; SIGNATURE_LEN]>,
}

/// The version field of an MCUboot header at the start of `bytes`.
fn version_at(bytes: &[u8]) -> ImageVersion {
    ImageVersion {
        major: u8_at(bytes, mcuboot::VERSION_MAJOR),
        minor: u8_at(bytes, mcuboot::VERSION_MINOR),
        revision: u16_at(bytes, mcuboot::VERSION_REVISION),
        build: u32_at(bytes, mcuboot::VERSION_BUILD),
    }
}

impl Header {
    /// The version the MCUboot header at the start of `bytes` declares, from the header's
    /// fields alone (what the first chunk of an upload carries, before the image is
    /// whole): `None` when `bytes` is shorter than the header or lacks MCUboot's magic.
    /// Nothing else is checked; [`Header::read`] checks the whole image.
    pub fn declared_version(bytes: &[u8]) -> Option<ImageVersion> {
        (bytes.len() >= mcuboot::LEN && u32_at(bytes, mcuboot::MAGIC) == IMAGE_MAGIC)
            .then(|| version_at(bytes))
    }

    /// Read and check the container of `bytes`, stopping at the first failure: length
    /// and magic, header size, load address and flags, the body's size, both TLV areas
    /// (magic and total size; the last ends where the bytes end), each TLV (known kind,
    /// its length, in its area, once), and that the required TLVs are there.
    pub fn read(bytes: &[u8]) -> Result<Header, ImageError> {
        // 1. Length and magic.
        if bytes.len() < POLICY_IMAGE_LEN {
            return Err(ImageError::TooShort);
        }
        if bytes.len() > MAX_IMAGE_LEN {
            return Err(ImageError::TooLong);
        }
        if u32_at(bytes, mcuboot::MAGIC) != IMAGE_MAGIC {
            return Err(ImageError::Magic);
        }
        // 2. Header fields: what MCUboot would do with the image that hwirl cannot.
        let header_len = u16_at(bytes, mcuboot::HDR_SIZE);
        if usize::from(header_len) < HEADER_LEN {
            return Err(ImageError::HeaderSize { found: header_len });
        }
        if u32_at(bytes, mcuboot::LOAD_ADDR) != 0 {
            return Err(ImageError::LoadAddress);
        }
        let flags = u32_at(bytes, mcuboot::FLAGS);
        if flags != 0 {
            return Err(ImageError::Flags { flags });
        }
        let body_len = u32_at(bytes, mcuboot::IMG_SIZE);
        let body = body_len as usize;
        if !(MIN_PAYLOAD_LEN..=MAX_PAYLOAD_LEN).contains(&body) {
            return Err(ImageError::BodySize { found: body_len });
        }
        // 3. TLV areas: the protected one (if its size is not 0), then the other, which
        // ends where the image ends.
        let protected_tlv_len = u16_at(bytes, mcuboot::PROTECT_TLV_SIZE);
        let protected_at = usize::from(header_len).saturating_add(body);
        let mut tlvs = Tlvs::default();
        if protected_tlv_len != 0 {
            let area = area(bytes, protected_at, tlv::MAGIC_PROTECTED)?;
            if area.len() != usize::from(protected_tlv_len) {
                return Err(ImageError::TlvArea);
            }
            read_tlvs(area, true, &mut tlvs)?;
        }
        let tlv_at = protected_at.saturating_add(usize::from(protected_tlv_len));
        let unprotected = area(bytes, tlv_at, tlv::MAGIC_UNPROTECTED)?;
        let end = tlv_at.saturating_add(unprotected.len());
        if end != bytes.len() {
            return Err(ImageError::Length {
                declared: u32::try_from(end).unwrap_or(u32::MAX),
            });
        }
        read_tlvs(unprotected, false, &mut tlvs)?;
        let missing = |kind: u16| ImageError::MissingTlv { kind };
        Ok(Header {
            header_len,
            body_len,
            protected_tlv_len,
            image_len: u32::try_from(bytes.len()).unwrap_or(u32::MAX),
            version: version_at(bytes),
            hash: tlvs.hash.ok_or(missing(TLV_SHA256))?,
            key_hash: tlvs.key_hash.ok_or(missing(TLV_KEYHASH))?,
            signature: tlvs.signature.ok_or(missing(TLV_ED25519))?,
            security_counter: tlvs.security_counter.ok_or(missing(TLV_SEC_CNT))?,
        })
    }

    /// The image version (`imgtool sign --version`).
    pub const fn version(&self) -> ImageVersion {
        self.version
    }

    /// The security counter (the protected SEC_CNT TLV): the firmware refuses an update
    /// whose counter is not above the running image's.
    pub const fn security_counter(&self) -> u32 {
        self.security_counter
    }

    /// The security counter as the firmware's boot sequence number: the firmware boots
    /// the valid image with the highest.
    pub const fn sequence(&self) -> u64 {
        self.security_counter as u64
    }

    /// The SHA-256 the image declares (its SHA256 TLV; [`ValidImage`](super::ValidImage)
    /// has checked it).
    pub const fn hash(&self) -> &[u8; HASH_LEN] {
        &self.hash
    }

    /// The key hash the image declares: SHA-256 of the signer's public key DER.
    pub const fn key_hash(&self) -> &[u8; HASH_LEN] {
        &self.key_hash
    }

    /// The Ed25519 signature of the hash.
    pub const fn signature(&self) -> &[u8; SIGNATURE_LEN] {
        &self.signature
    }

    /// The MCUboot header's size (where the body starts).
    pub const fn header_len(&self) -> u16 {
        self.header_len
    }

    /// The body's size: the hwirl payload.
    pub const fn body_len(&self) -> u32 {
        self.body_len
    }

    /// The protected TLV area's size, its info header included.
    pub const fn protected_tlv_len(&self) -> u16 {
        self.protected_tlv_len
    }

    /// The image length in bytes, both TLV areas included.
    pub const fn image_len(&self) -> u32 {
        self.image_len
    }

    /// How many bytes from the start the SHA-256 covers: header, body, protected TLVs.
    pub const fn hashed_len(&self) -> usize {
        (self.header_len as usize)
            .saturating_add(self.body_len as usize)
            .saturating_add(self.protected_tlv_len as usize)
    }

    /// The payload's bytes within `image` (empty if `image` is not the one read).
    pub fn payload<'a>(&self, image: &'a [u8]) -> &'a [u8] {
        let start = usize::from(self.header_len);
        image
            .get(start..start.saturating_add(self.body_len as usize))
            .unwrap_or(&[])
    }
}

/// The TLV area at `at` with `magic`: its bytes, info header included.
fn area(bytes: &[u8], at: usize, magic: u16) -> Result<&[u8], ImageError> {
    let total = usize::from(u16_at(bytes, at.saturating_add(tlv::INFO_TOTAL)));
    if at.saturating_add(tlv::INFO_LEN) > bytes.len()
        || u16_at(bytes, at.saturating_add(tlv::INFO_MAGIC)) != magic
        || total < tlv::INFO_LEN
    {
        return Err(ImageError::TlvArea);
    }
    bytes
        .get(at..at.saturating_add(total))
        .ok_or(ImageError::TlvArea)
}

/// Read the entries of one TLV area into `found`.
fn read_tlvs(area: &[u8], protected: bool, found: &mut Tlvs) -> Result<(), ImageError> {
    let mut at = tlv::INFO_LEN;
    while at < area.len() {
        let kind = u16_at(area, at.saturating_add(tlv::ENTRY_KIND));
        let len = usize::from(u16_at(area, at.saturating_add(tlv::ENTRY_LEN_FIELD)));
        let value_at = at.saturating_add(tlv::ENTRY_HEADER_LEN);
        let next = value_at.saturating_add(len);
        if next > area.len() {
            return Err(ImageError::TlvArea);
        }
        let value = area.get(value_at..next).unwrap_or(&[]);
        let bad = ImageError::Tlv { kind };
        // Each known kind in its own area, with its own length, once.
        let fresh = match (kind, protected, len) {
            (TLV_SEC_CNT, true, 4) => replace(&mut found.security_counter, u32_at(value, 0)),
            (TLV_SHA256, false, HASH_LEN) => replace(&mut found.hash, array(value, 0)),
            (TLV_KEYHASH, false, HASH_LEN) => replace(&mut found.key_hash, array(value, 0)),
            (TLV_ED25519, false, SIGNATURE_LEN) => replace(&mut found.signature, array(value, 0)),
            _ => false,
        };
        if !fresh {
            return Err(bad);
        }
        at = next;
    }
    Ok(())
}

/// Set `slot` to `value` if it was empty; whether it was.
fn replace<T>(slot: &mut Option<T>, value: T) -> bool {
    if slot.is_some() {
        return false;
    }
    *slot = Some(value);
    true
}
