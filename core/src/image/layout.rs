//! Byte offsets of the format: the one place they live (see `core/IMAGE.md`), the TLV
//! kinds, the section encodings, and the little-endian field readers used with them.
//! Private to `image`.

/// MCUboot's image header (`struct image_header` in bootutil), from the image's start.
pub mod mcuboot {
    pub const MAGIC: usize = 0;
    pub const LOAD_ADDR: usize = 4;
    pub const HDR_SIZE: usize = 8;
    pub const PROTECT_TLV_SIZE: usize = 10;
    pub const IMG_SIZE: usize = 12;
    pub const FLAGS: usize = 16;
    pub const VERSION_MAJOR: usize = 20;
    pub const VERSION_MINOR: usize = 21;
    pub const VERSION_REVISION: usize = 22;
    pub const VERSION_BUILD: usize = 24;
    pub const PAD: usize = 28;
    /// Size of the fields (what imgtool calls `IMAGE_HEADER_SIZE`).
    pub const LEN: usize = 32;
}

/// TLV areas: an info header (magic, total size including itself), then entries of a
/// 4-byte header (kind, length) and the value.
pub mod tlv {
    pub const INFO_MAGIC: usize = 0;
    pub const INFO_TOTAL: usize = 2;
    pub const INFO_LEN: usize = 4;
    pub const ENTRY_KIND: usize = 0;
    pub const ENTRY_LEN_FIELD: usize = 2;
    pub const ENTRY_HEADER_LEN: usize = 4;
    /// Magic of the unprotected TLV area (`IMAGE_TLV_INFO_MAGIC`).
    pub const MAGIC_UNPROTECTED: u16 = 0x6907;
    /// Magic of the protected TLV area (`IMAGE_TLV_PROT_INFO_MAGIC`).
    pub const MAGIC_PROTECTED: u16 = 0x6908;
}

/// The hwirl payload's header (the MCUboot image body), from the payload's start.
pub const MAGIC: usize = 0;
pub const VERSION: usize = 4;
pub const SECTION_COUNT: usize = 6;
pub const RESERVED: usize = 7;
pub const LANES: usize = 8;
pub const ROAD_LANES: usize = 9;
pub const GRIDS: usize = 10;
pub const ACTIONS: usize = 11;
pub const STATES: usize = 12;
pub const PAIRS: usize = 14;
pub const STYLE: usize = 16;
pub const FINGERPRINT: usize = 32;
pub const SECTION_TABLE: usize = 64;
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
// Within a policy section of encoding 1: the training traffic after the groups, f32
// arrival then closing of road lanes 1, 2, 3 (from the section's start).
pub const POLICY_TRAFFIC: usize = crate::table::POLICY_LEN;
// Within a reward section: encoding 0 has the codes right after the scale; encoding 1
// puts the discount, the form byte and three reserved zero bytes between them (so the
// codes start 4-aligned within the section).
pub const REWARD_SCALE: usize = 0;
pub const REWARD_VALUES: usize = 4;
pub const REWARD_DISCOUNT: usize = 4;
pub const REWARD_FORM: usize = 8;
pub const REWARD_RESERVED: usize = 9;
pub const REWARD_ORIGIN_VALUES: usize = 12;

const _: () = {
    assert!(SECTION_TABLE + super::MAX_SECTIONS * ENTRY_LEN == super::PAYLOAD_HEADER_LEN);
    assert!(mcuboot::PAD + 4 == mcuboot::LEN && mcuboot::LEN == super::HEADER_LEN);
    assert!(REWARD_ORIGIN_VALUES == REWARD_VALUES + super::REWARD_ORIGIN_LEN);
    assert!(REWARD_RESERVED + 3 == REWARD_ORIGIN_VALUES);
};

/// Section encodings (the entry's encoding byte).
pub mod encoding {
    /// Policy: base-5 groups of ten actions in three bytes.
    pub const POLICY_BASE5: u8 = 0;
    /// Policy: the base-5 groups, then the training traffic (six f32).
    pub const POLICY_BASE5_TRAFFIC: u8 = 1;
    /// Projection: every pair's codes, pair-major.
    pub const PROJECTION_DENSE: u8 = 0;
    /// Projection: sorted u16 pair indices, then the codes of those pairs.
    pub const PROJECTION_SPARSE: u8 = 1;
    /// Reward: an f32 scale and int16 codes.
    pub const REWARD_INT16: u8 = 0;
    /// Reward: an f32 scale, the discount and form it was learned with, int16 codes.
    pub const REWARD_INT16_ORIGIN: u8 = 1;
}

/// `N` bytes of `bytes` from `offset` (zeros past the end: callers check lengths first).
pub fn array<const N: usize>(bytes: &[u8], offset: usize) -> [u8; N] {
    bytes
        .get(offset..offset.saturating_add(N))
        .and_then(|s| <[u8; N]>::try_from(s).ok())
        .unwrap_or([0; N])
}

pub fn u8_at(bytes: &[u8], offset: usize) -> u8 {
    bytes.get(offset).copied().unwrap_or(0)
}

pub fn u16_at(bytes: &[u8], offset: usize) -> u16 {
    u16::from_le_bytes(array(bytes, offset))
}

pub fn u32_at(bytes: &[u8], offset: usize) -> u32 {
    u32::from_le_bytes(array(bytes, offset))
}

pub fn f32_at(bytes: &[u8], offset: usize) -> f32 {
    f32::from_le_bytes(array(bytes, offset))
}
