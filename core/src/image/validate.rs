//! The checking constructor: [`ValidImage::validate`] turns untrusted bytes into a
//! [`ValidImage`] whose accessors cannot fail (after [`Header::read`]: SHA-256, key hash,
//! signature, then the payload's header and contents).

use sha2::Digest;

use super::layout::{self, f32_at};
use super::{
    FINGERPRINT_LEN, HASH_LEN, Header, ImageError, ImageVersion, PayloadHeader, ProjectionLayout,
    PublicKey, SIGNATURE_LEN, STYLE_NAME_LEN, Section, SectionKind, key_hash,
};
use crate::highway::{Action, LaneTraffic, PAIRS, ROAD_LANES, State, TrafficError, TrafficModel};
use crate::projection::{
    Projection, RewardForm, RewardOrigin, RewardTable, Storage, is_valid_discount, is_valid_scale,
};
use crate::style::Policy;
use crate::table::{POLICY_LEN, PolicyError, PolicyTable};

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The CRC-32 (ISO-HDLC, as zlib and PNG) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// The SHA-256 of `bytes`.
pub fn sha256(bytes: &[u8]) -> [u8; HASH_LEN] {
    sha2::Sha256::digest(bytes).into()
}

/// A validated image: every check passed, every accessor is infallible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidImage<'a> {
    bytes: &'a [u8],
    header: Header,
    payload: PayloadHeader,
    style: &'a str,
    policy: PolicyTable<'a>,
    traffic: Option<TrafficModel>,
    projection: Option<Projection<'a>>,
    reward: Option<RewardTable<'a>>,
}

/// A validated image whose key hash and signature were not checked: for inspection tools
/// only, never for driving (see [`ValidImage::validate_unauthenticated`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unauthenticated<'a>(ValidImage<'a>);

impl<'a> Unauthenticated<'a> {
    /// The image's contents, every check but the key hash and signature passed.
    pub const fn contents(&self) -> &ValidImage<'a> {
        &self.0
    }
}

impl<'a> ValidImage<'a> {
    /// Check `bytes` as an image signed with `key`'s secret key, in this order, and return
    /// the first failure: the MCUboot container ([`Header::read`]: length, magic, header
    /// fields, TLV areas and TLVs), the SHA-256 over header, body and protected TLVs, the
    /// key hash (`key`'s), the Ed25519 signature of the SHA-256 (`verify_strict`), then the
    /// payload: magic, version, shape, section table and bounds ([`PayloadHeader::read`]),
    /// contents (style name, actions `< 5`, finite positive scales, parameters in range,
    /// sorted unique pair indices, no excluded codes, the reward's discount, form and
    /// reserved bytes).
    pub fn validate(bytes: &'a [u8], key: &PublicKey) -> Result<ValidImage<'a>, ImageError> {
        check(bytes, Some(key))
    }

    /// Every check of [`ValidImage::validate`] except the key hash and the signature. For
    /// tools that show what an image holds without its public key (`hwirl inspect`
    /// without `--pubkey`); a vehicle must never use an image checked only this way.
    pub fn validate_unauthenticated(bytes: &'a [u8]) -> Result<Unauthenticated<'a>, ImageError> {
        check(bytes, None).map(Unauthenticated)
    }

    /// The checked MCUboot container.
    pub const fn header(&self) -> &Header {
        &self.header
    }

    /// The checked payload header (section table).
    pub const fn payload_header(&self) -> &PayloadHeader {
        &self.payload
    }

    /// The sections in payload order.
    pub fn sections(&self) -> impl Iterator<Item = Section> + '_ {
        self.payload.sections()
    }

    /// The security counter as the boot sequence number (the firmware boots the valid
    /// image with the highest): [`Header::security_counter`], widened.
    pub const fn sequence(&self) -> u64 {
        self.header.sequence()
    }

    /// The security counter (the protected SEC_CNT TLV, at most
    /// [`MAX_SECURITY_COUNTER`](super::MAX_SECURITY_COUNTER)).
    pub const fn security_counter(&self) -> u32 {
        self.header.security_counter()
    }

    /// The image version from the MCUboot header.
    pub const fn version(&self) -> ImageVersion {
        self.header.version()
    }

    /// The image's SHA-256 (its SHA256 TLV, checked): MCUboot's image hash, what SMP's
    /// image state read reports and state write's test by hash names.
    pub const fn hash(&self) -> &[u8; HASH_LEN] {
        self.header.hash()
    }

    /// The style name (1..=16 printable ASCII characters).
    pub const fn style_name(&self) -> &'a str {
        self.style
    }

    /// The training fingerprint.
    pub const fn fingerprint(&self) -> &[u8; FINGERPRINT_LEN] {
        self.payload.fingerprint()
    }

    /// The policy: `policy().action(state)` is the lookup of every control step.
    pub const fn policy(&self) -> PolicyTable<'a> {
        self.policy
    }

    /// The traffic the image's policy was trained in, if its policy section carries it
    /// (encoding 1; an older image without it gets `None`, and a vehicle then takes
    /// [`TrafficModel::DEFAULT`] as its prior: [`ValidImage::prior_traffic`]).
    pub const fn training_traffic(&self) -> Option<TrafficModel> {
        self.traffic
    }

    /// The traffic a vehicle assumes the image's table was planned for: its training
    /// traffic, or [`TrafficModel::DEFAULT`] for an image without one.
    pub const fn prior_traffic(&self) -> TrafficModel {
        match self.traffic {
            Some(t) => t,
            None => TrafficModel::DEFAULT,
        }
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

    /// The hwirl payload: the MCUboot image body.
    pub fn payload(&self) -> &'a [u8] {
        self.header.payload(self.bytes)
    }

    /// The CRC-32 of the whole image (computed on each call: the format has none; the
    /// simulated firmware's boot record binds to it).
    pub fn crc(&self) -> u32 {
        crc32(self.bytes)
    }

    /// The image's Ed25519 signature (of [`ValidImage::hash`]).
    pub const fn signature(&self) -> &[u8; SIGNATURE_LEN] {
        self.header.signature()
    }
}

impl Policy for ValidImage<'_> {
    fn action(&self, state: State) -> Action {
        self.policy.action(state)
    }
}

fn check<'a>(bytes: &'a [u8], key: Option<&PublicKey>) -> Result<ValidImage<'a>, ImageError> {
    let header = Header::read(bytes)?;
    // Header::read checked that header, body and protected TLVs lie within the bytes.
    let hashed = bytes.get(..header.hashed_len()).unwrap_or(&[]);
    let hash = sha256(hashed);
    if &hash != header.hash() {
        return Err(ImageError::Hash);
    }
    if let Some(key) = key {
        if &key_hash(key) != header.key_hash() {
            return Err(ImageError::KeyHash);
        }
        // imgtool and MCUboot sign the SHA-256, not the image (Ed25519 of the digest).
        let signature = ed25519_dalek::Signature::from_bytes(header.signature());
        key.verify_strict(&hash, &signature)
            .map_err(|_| ImageError::Signature)?;
    }
    let payload_bytes = header.payload(bytes);
    let payload = PayloadHeader::read(payload_bytes)?;
    let field = payload_bytes
        .get(layout::STYLE..layout::STYLE.saturating_add(STYLE_NAME_LEN))
        .unwrap_or(&[]);
    let style = style_name(field).ok_or(ImageError::StyleName)?;
    let policy_section = payload
        .section(SectionKind::Policy)
        .map_or(&[][..], |s| s.bytes(payload_bytes));
    let (policy_bytes, traffic_bytes) = policy_section
        .split_at_checked(POLICY_LEN)
        .unwrap_or((policy_section, &[]));
    let policy = PolicyTable::new(policy_bytes).map_err(|e| match e {
        PolicyError::Group { group } => ImageError::PolicyAction { group },
        // The bounds check fixed the length; kept total without a panic.
        _ => ImageError::SectionBounds {
            kind: SectionKind::Policy.byte(),
        },
    })?;
    // The bounds check fixed the length: 0 bytes (encoding 0) or the six probabilities.
    let traffic = match traffic_bytes.len() {
        0 => None,
        _ => Some(check_traffic(policy_section)?),
    };
    let projection = match (
        payload.section(SectionKind::Projection),
        payload.projection(),
    ) {
        (Some(s), Some(p)) => Some(check_projection(s.bytes(payload_bytes), p)?),
        _ => None,
    };
    let reward = match payload.section(SectionKind::Reward) {
        Some(s) => Some(check_reward(s.bytes(payload_bytes), s.encoding())?),
        None => None,
    };
    Ok(ValidImage {
        bytes,
        header,
        payload,
        style,
        policy,
        traffic,
        projection,
        reward,
    })
}

/// The training traffic of a policy section (encoding 1, after the groups): f32 arrival
/// and closing of each road lane, each in `(0, 1]` as [`TrafficModel::new`] requires.
fn check_traffic(section: &[u8]) -> Result<TrafficModel, ImageError> {
    let mut lanes = [LaneTraffic {
        arrival: 0.0,
        closing: 0.0,
    }; ROAD_LANES];
    for (k, lane) in lanes.iter_mut().enumerate() {
        let at = layout::POLICY_TRAFFIC.saturating_add(k.saturating_mul(8));
        lane.arrival = f64::from(f32_at(section, at));
        lane.closing = f64::from(f32_at(section, at.saturating_add(4)));
    }
    TrafficModel::new(lanes).map_err(|e| {
        let lane = match e {
            TrafficError::Arrival { lane } | TrafficError::Closing { lane } => lane,
        };
        ImageError::TrainingTraffic {
            lane: u8::try_from(lane.saturating_add(1)).unwrap_or(u8::MAX),
        }
    })
}

/// The style name of a name field: 1..=16 printable ASCII characters, then only NULs.
pub(super) fn style_name(field: &[u8]) -> Option<&str> {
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

/// The reward section: its scale, then (encoding 1) the discount, the form and the
/// reserved bytes, then the codes (none the excluded minimum).
fn check_reward(body: &[u8], encoding: u8) -> Result<RewardTable<'_>, ImageError> {
    let scale = f32_at(body, layout::REWARD_SCALE);
    if !is_valid_scale(scale) {
        return Err(ImageError::RewardScale);
    }
    let origin = if encoding == layout::encoding::REWARD_INT16_ORIGIN {
        Some(check_reward_origin(body)?)
    } else {
        None
    };
    let codes_at = match origin {
        Some(_) => layout::REWARD_ORIGIN_VALUES,
        None => layout::REWARD_VALUES,
    };
    let values = body.get(codes_at..).unwrap_or(&[]);
    let (codes, _) = values.as_chunks::<2>();
    if codes.iter().any(|&c| i16::from_le_bytes(c) == i16::MIN) {
        return Err(ImageError::QuantizedValue {
            kind: SectionKind::Reward.byte(),
        });
    }
    let table = RewardTable::from_checked(scale, values);
    Ok(match origin {
        Some(o) => table.with_origin(o),
        None => table,
    })
}

/// The discount, form and reserved bytes of a reward section of encoding 1, in that order.
fn check_reward_origin(body: &[u8]) -> Result<RewardOrigin, ImageError> {
    let discount = f32_at(body, layout::REWARD_DISCOUNT);
    if !is_valid_discount(discount) {
        return Err(ImageError::RewardDiscount);
    }
    let byte = layout::u8_at(body, layout::REWARD_FORM);
    let form = RewardForm::from_byte(byte).ok_or(ImageError::RewardForm { found: byte })?;
    let reserved = body
        .get(layout::REWARD_RESERVED..layout::REWARD_ORIGIN_VALUES)
        .unwrap_or(&[]);
    if reserved.iter().any(|&b| b != 0) {
        return Err(ImageError::RewardReserved);
    }
    Ok(RewardOrigin { discount, form })
}
