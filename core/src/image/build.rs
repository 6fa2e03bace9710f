//! The writer: [`ImageBuilder`] checks its inputs ([`QuantizedProjection`],
//! [`QuantizedReward`]) and writes a signed image into a caller's buffer, without
//! allocating.

use ed25519_dalek::Signer;

use super::layout::{self, encoding, tlv};
use super::validate::style_name;
use super::{
    BuildError, CONTAINER_LEN, FINGERPRINT_LEN, HASH_LEN, HEADER_LEN, IMAGE_MAGIC, ImageVersion,
    MAGIC, MAX_SECTIONS, PAYLOAD_HEADER_LEN, POLICY_TRAFFIC_LEN, PROTECTED_TLV_LEN, REWARD_LEN,
    REWARD_ORIGIN_SECTION_LEN, SIGNATURE_LEN, STYLE_NAME_LEN, SectionKind, SigningKey, TLV_ED25519,
    TLV_KEYHASH, TLV_LEN, TLV_SEC_CNT, TLV_SHA256, VERSION, key_hash, projection_len, sha256,
    sparse_is_smaller,
};
use crate::highway::{ACTIONS, GRIDS, LANES, LaneTraffic, PAIRS, ROAD_LANES, STATES, TrafficModel};
use crate::projection::{MAX_FEATURES, RewardOrigin, is_valid_discount, is_valid_scale};
use crate::table::{POLICY_LEN, PackedPolicy};

/// The int8 codes of `E` given to the builder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Codes<'a> {
    /// `PAIRS * d` codes, pair-major (`values[p * d + i]` is feature `i` of pair `p`).
    Dense(&'a [i8]),
    /// Codes of some pairs only, all others zero: `pairs` strictly increasing below
    /// 25000, `values[k * d + i]` feature `i` of `pairs[k]`.
    Sparse {
        /// The pairs with codes.
        pairs: &'a [u16],
        /// Their codes, `pairs.len() * d`.
        values: &'a [i8],
    },
}

/// A quantized projection to write: int8 codes of `E` plus the per-feature parameters,
/// `d` entries each (`d = scales.len()`, 1..=16).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuantizedProjection<'a> {
    /// The discount `gamma` of the feature expectations, in `(0, 1 - 2^-20]`.
    pub gamma: f32,
    /// Quantization scale per feature (finite, positive).
    pub scales: &'a [f32],
    /// The expert's abstract feature expectation `mu_E = E^T (zeta_E - mean zeta)`.
    pub mu_e: &'a [f32],
    /// The centring term `E^T mean zeta`.
    pub centre: &'a [f32],
    /// The reward weights `w`.
    pub w: &'a [f32],
    /// `sqrt(ev_i)` when importance rating was used (non-negative).
    pub sqrt_ev: Option<&'a [f32]>,
    /// The codes, in `-127..=127`.
    pub codes: Codes<'a>,
}

/// A quantized reward to write: one scale and 25000 int16 codes in `-32767..=32767`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuantizedReward<'a> {
    /// The quantization scale (finite, positive).
    pub scale: f32,
    /// The codes of the 25000 pairs in pair-index order.
    pub values: &'a [i16],
}

/// Writes an image into a caller's buffer, without allocating.
#[derive(Clone, Copy, Debug)]
pub struct ImageBuilder<'a> {
    policy: &'a PackedPolicy,
    style: &'a str,
    sequence: u32,
    version: ImageVersion,
    fingerprint: [u8; FINGERPRINT_LEN],
    traffic: Option<TrafficModel>,
    projection: Option<QuantizedProjection<'a>>,
    reward: Option<QuantizedReward<'a>>,
    reward_origin: Option<RewardOrigin>,
}

/// What the builder will write: checked inputs and section sizes.
struct Plan {
    projection: Option<ProjectionPlan>,
    /// The payload's size (the MCUboot body).
    payload_len: usize,
    /// The image's size.
    len: usize,
}

#[derive(Clone, Copy)]
struct ProjectionPlan {
    d: usize,
    sparse: bool,
    count: usize,
    len: usize,
}

/// A bounds-checked cursor over the output buffer. The builder sizes the buffer first,
/// so every put fits; a put that would not is dropped instead of panicking.
struct Writer<'b> {
    buf: &'b mut [u8],
    pos: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) {
        let end = self.pos.saturating_add(bytes.len());
        if let Some(dst) = self.buf.get_mut(self.pos..end) {
            dst.copy_from_slice(bytes);
        }
        self.pos = end;
    }

    fn put_at(&mut self, pos: usize, bytes: &[u8]) {
        self.pos = pos;
        self.put(bytes);
    }

    fn put_f32s(&mut self, xs: &[f32]) {
        for x in xs {
            self.put(&x.to_le_bytes());
        }
    }

    fn put_codes(&mut self, codes: &[i8]) {
        for &c in codes {
            self.put(&[c as u8]);
        }
    }
}

impl<'a> ImageBuilder<'a> {
    /// A builder for an image of `policy` (style name "policy", security counter 0,
    /// version 0.0.0+0, fingerprint zero, no projection, no reward).
    pub const fn new(policy: &'a PackedPolicy) -> ImageBuilder<'a> {
        ImageBuilder {
            policy,
            style: "policy",
            sequence: 0,
            version: ImageVersion::new(0, 0, 0, 0),
            fingerprint: [0; FINGERPRINT_LEN],
            traffic: None,
            projection: None,
            reward: None,
            reward_origin: None,
        }
    }

    /// Set the style name (1..=16 printable ASCII characters).
    pub const fn style(mut self, name: &'a str) -> ImageBuilder<'a> {
        self.style = name;
        self
    }

    /// Set the sequence number: the security counter (MCUboot's SEC_CNT TLV, protected
    /// by the signature), which orders images for boot and anti-rollback.
    pub const fn sequence(mut self, sequence: u32) -> ImageBuilder<'a> {
        self.sequence = sequence;
        self
    }

    /// Set the image version of the MCUboot header (shown by `imgtool dumpinfo` and SMP).
    pub const fn version(mut self, version: ImageVersion) -> ImageBuilder<'a> {
        self.version = version;
        self
    }

    /// Set the training fingerprint.
    pub const fn fingerprint(mut self, fingerprint: [u8; FINGERPRINT_LEN]) -> ImageBuilder<'a> {
        self.fingerprint = fingerprint;
        self
    }

    /// Record the traffic the policy was trained in (the policy section's encoding 1;
    /// without it, encoding 0 and a vehicle assumes [`TrafficModel::DEFAULT`]). Written
    /// as f32, so each probability is rounded to the nearest f32.
    pub const fn traffic(mut self, traffic: TrafficModel) -> ImageBuilder<'a> {
        self.traffic = Some(traffic);
        self
    }

    /// Add a projection section.
    pub const fn projection(mut self, projection: QuantizedProjection<'a>) -> ImageBuilder<'a> {
        self.projection = Some(projection);
        self
    }

    /// Add a reward section.
    pub const fn reward(mut self, reward: QuantizedReward<'a>) -> ImageBuilder<'a> {
        self.reward = Some(reward);
        self
    }

    /// Record the discount and form the reward was learned with (the reward section's
    /// encoding 1; without it, encoding 0, and a vehicle plans the reward with the
    /// projection's gamma or [`DEFAULT_DISCOUNT`](crate::planner::DEFAULT_DISCOUNT)).
    /// Refused ([`BuildError::RewardOrigin`]) without a [`ImageBuilder::reward`].
    pub const fn reward_origin(mut self, origin: RewardOrigin) -> ImageBuilder<'a> {
        self.reward_origin = Some(origin);
        self
    }

    /// The size of the image, after checking every input.
    pub fn encoded_len(&self) -> Result<usize, BuildError> {
        self.plan().map(|p| p.len)
    }

    fn plan(&self) -> Result<Plan, BuildError> {
        let mut name = [0u8; STYLE_NAME_LEN];
        let n = self.style.len();
        name.get_mut(..n)
            .ok_or(BuildError::StyleName)?
            .copy_from_slice(self.style.as_bytes());
        if style_name(&name) != Some(self.style) {
            return Err(BuildError::StyleName);
        }
        let projection = self.projection.as_ref().map(plan_projection).transpose()?;
        if let Some(r) = &self.reward {
            if !is_valid_scale(r.scale) {
                return Err(BuildError::RewardScale);
            }
            if r.values.len() != PAIRS {
                return Err(BuildError::Length);
            }
            if r.values.contains(&i16::MIN) {
                return Err(BuildError::QuantizedValue);
            }
        }
        match (&self.reward, &self.reward_origin) {
            (None, Some(_)) => return Err(BuildError::RewardOrigin),
            (Some(_), Some(o)) if !is_valid_discount(o.discount) => {
                return Err(BuildError::RewardDiscount);
            }
            _ => {}
        }
        if let Some(t) = &self.traffic {
            // A model is valid in f64; its f32 rounding must be too (a probability below
            // f32's smallest subnormal rounds to 0, which the validator would refuse).
            let rounded = t.lanes().map(|l| LaneTraffic {
                arrival: f64::from(l.arrival as f32),
                closing: f64::from(l.closing as f32),
            });
            if TrafficModel::new(rounded).is_err() {
                return Err(BuildError::TrainingTraffic);
            }
        }
        let payload_len = PAYLOAD_HEADER_LEN
            .saturating_add(self.policy_len())
            .saturating_add(projection.map_or(0, |p| p.len))
            .saturating_add(self.reward_len());
        Ok(Plan {
            projection,
            payload_len,
            len: payload_len.saturating_add(CONTAINER_LEN),
        })
    }

    /// Write the image into `out`: the MCUboot header, the payload, the protected TLV
    /// area (the security counter), and the TLV area with the SHA-256, `key_hash` (the
    /// signer's [`key_hash`]) and the signature that `sign` returns for the SHA-256 (as
    /// imgtool signs: Ed25519 of the digest). Returns the image's length; `out[..len]` is
    /// the image.
    pub fn write(
        &self,
        out: &mut [u8],
        key_hash: &[u8; HASH_LEN],
        sign: impl FnOnce(&[u8; HASH_LEN]) -> [u8; SIGNATURE_LEN],
    ) -> Result<usize, BuildError> {
        let plan = self.plan()?;
        let len = plan.len;
        let buf = out
            .get_mut(..len)
            .ok_or(BuildError::BufferTooSmall { needed: len })?;
        buf.fill(0);
        let mut w = Writer { buf, pos: 0 };
        // MCUboot header: no load address, no flags, the padding word 0.
        w.put(&IMAGE_MAGIC.to_le_bytes());
        w.put(&0u32.to_le_bytes());
        w.put(&(HEADER_LEN as u16).to_le_bytes());
        w.put(&(PROTECTED_TLV_LEN as u16).to_le_bytes());
        w.put(&(plan.payload_len as u32).to_le_bytes());
        w.put(&0u32.to_le_bytes());
        w.put(&[self.version.major, self.version.minor]);
        w.put(&self.version.revision.to_le_bytes());
        w.put(&self.version.build.to_le_bytes());
        // The payload: from here on offsets are the payload's.
        let base = HEADER_LEN;
        let count = 1usize
            .saturating_add(usize::from(plan.projection.is_some()))
            .saturating_add(usize::from(self.reward.is_some()));
        w.put_at(base, &MAGIC);
        w.put(&VERSION.to_le_bytes());
        w.put(&[count as u8, 0]);
        w.put(&[LANES as u8, ROAD_LANES as u8, GRIDS as u8, ACTIONS as u8]);
        w.put(&(STATES as u16).to_le_bytes());
        w.put(&(PAIRS as u16).to_le_bytes());
        w.put_at(base.saturating_add(layout::STYLE), self.style.as_bytes());
        w.put_at(base.saturating_add(layout::FINGERPRINT), &self.fingerprint);
        let mut entries = [(0u8, 0u8, 0usize); MAX_SECTIONS];
        let mut n = 0;
        let mut add = |kind: SectionKind, encoding: u8, len: usize| {
            if let Some(e) = entries.get_mut(n) {
                *e = (kind.byte(), encoding, len);
            }
            n = n.saturating_add(1);
        };
        let policy_encoding = match self.traffic {
            Some(_) => encoding::POLICY_BASE5_TRAFFIC,
            None => encoding::POLICY_BASE5,
        };
        add(SectionKind::Policy, policy_encoding, self.policy_len());
        if let Some(p) = plan.projection {
            let enc = if p.sparse {
                encoding::PROJECTION_SPARSE
            } else {
                encoding::PROJECTION_DENSE
            };
            add(SectionKind::Projection, enc, p.len);
        }
        if self.reward.is_some() {
            let enc = match self.reward_origin {
                Some(_) => encoding::REWARD_INT16_ORIGIN,
                None => encoding::REWARD_INT16,
            };
            add(SectionKind::Reward, enc, self.reward_len());
        }
        let mut offset = PAYLOAD_HEADER_LEN;
        for (i, &(kind, enc, section_len)) in entries.iter().enumerate().take(count) {
            let at = base
                .saturating_add(layout::SECTION_TABLE)
                .saturating_add(i.saturating_mul(layout::ENTRY_LEN));
            w.put_at(at, &[kind, enc, 0, 0]);
            w.put(&(offset as u32).to_le_bytes());
            w.put(&(section_len as u32).to_le_bytes());
            offset = offset.saturating_add(section_len);
        }
        // Sections.
        w.put_at(
            base.saturating_add(PAYLOAD_HEADER_LEN),
            self.policy.as_bytes(),
        );
        if let Some(t) = &self.traffic {
            for lane in t.lanes() {
                w.put_f32s(&[lane.arrival as f32, lane.closing as f32]);
            }
        }
        if let (Some(p), Some(q)) = (plan.projection, &self.projection) {
            write_projection(&mut w, p, q);
        }
        if let Some(r) = &self.reward {
            w.put(&r.scale.to_le_bytes());
            if let Some(o) = &self.reward_origin {
                w.put(&o.discount.to_le_bytes());
                w.put(&[o.form.byte(), 0, 0, 0]);
            }
            for v in r.values {
                w.put(&v.to_le_bytes());
            }
        }
        // Protected TLV area: the security counter.
        let protected_at = base.saturating_add(plan.payload_len);
        w.put_at(protected_at, &tlv::MAGIC_PROTECTED.to_le_bytes());
        w.put(&(PROTECTED_TLV_LEN as u16).to_le_bytes());
        put_tlv(&mut w, TLV_SEC_CNT, &self.sequence.to_le_bytes());
        // Hash what MCUboot hashes: header, body and protected TLVs.
        let hashed_len = protected_at.saturating_add(PROTECTED_TLV_LEN);
        let hash = sha256(w.buf.get(..hashed_len).unwrap_or(&[]));
        let signature = sign(&hash);
        // TLV area, in imgtool's order.
        w.put_at(hashed_len, &tlv::MAGIC_UNPROTECTED.to_le_bytes());
        w.put(&(TLV_LEN as u16).to_le_bytes());
        put_tlv(&mut w, TLV_SHA256, &hash);
        put_tlv(&mut w, TLV_KEYHASH, key_hash);
        put_tlv(&mut w, TLV_ED25519, &signature);
        Ok(len)
    }

    /// The policy section's length: with or without the training traffic.
    const fn policy_len(&self) -> usize {
        match self.traffic {
            Some(_) => POLICY_TRAFFIC_LEN,
            None => POLICY_LEN,
        }
    }

    /// The reward section's length: none, with or without its origin.
    const fn reward_len(&self) -> usize {
        match (&self.reward, &self.reward_origin) {
            (None, _) => 0,
            (Some(_), Some(_)) => REWARD_ORIGIN_SECTION_LEN,
            (Some(_), None) => REWARD_LEN,
        }
    }

    /// Write the image into `out`, signed with `key`. Returns the image's length.
    pub fn write_signed(&self, out: &mut [u8], key: &SigningKey) -> Result<usize, BuildError> {
        let hash = key_hash(&key.verifying_key());
        self.write(out, &hash, |digest| key.sign(digest).to_bytes())
    }
}

/// One TLV entry: kind, length, value.
fn put_tlv(w: &mut Writer<'_>, kind: u16, value: &[u8]) {
    w.put(&kind.to_le_bytes());
    w.put(&(value.len() as u16).to_le_bytes());
    w.put(value);
}

fn plan_projection(q: &QuantizedProjection<'_>) -> Result<ProjectionPlan, BuildError> {
    let d = q.scales.len();
    if d == 0 || d > MAX_FEATURES {
        return Err(BuildError::FeatureCount { d });
    }
    let same_len = q.mu_e.len() == d
        && q.centre.len() == d
        && q.w.len() == d
        && q.sqrt_ev.is_none_or(|s| s.len() == d);
    if !same_len {
        return Err(BuildError::Length);
    }
    if let Some(feature) = q.scales.iter().position(|&s| !is_valid_scale(s)) {
        return Err(BuildError::ProjectionScale { feature });
    }
    let finite = |xs: &[f32]| xs.iter().all(|x| x.is_finite());
    let params_ok = is_valid_discount(q.gamma)
        && finite(q.mu_e)
        && finite(q.centre)
        && finite(q.w)
        && q.sqrt_ev
            .is_none_or(|s| s.iter().all(|x| x.is_finite() && *x >= 0.0));
    if !params_ok {
        return Err(BuildError::ProjectionParameter);
    }
    let values = match q.codes {
        Codes::Dense(values) => {
            if values.len() != PAIRS.saturating_mul(d) {
                return Err(BuildError::Length);
            }
            values
        }
        Codes::Sparse { pairs, values } => {
            if values.len() != pairs.len().saturating_mul(d) {
                return Err(BuildError::Length);
            }
            let mut previous: Option<u16> = None;
            for (position, &p) in pairs.iter().enumerate() {
                if usize::from(p) >= PAIRS || previous.is_some_and(|q| p <= q) {
                    return Err(BuildError::PairIndex { position });
                }
                previous = Some(p);
            }
            values
        }
    };
    if values.contains(&i8::MIN) {
        return Err(BuildError::QuantizedValue);
    }
    // Only pairs with a non-zero code are stored sparsely.
    let count = values
        .chunks_exact(d)
        .filter(|row| row.iter().any(|&c| c != 0))
        .count();
    let sparse = sparse_is_smaller(d, count);
    let importance = q.sqrt_ev.is_some();
    Ok(ProjectionPlan {
        d,
        sparse,
        count,
        len: projection_len(d, importance, sparse, count),
    })
}

/// The rows of `codes` as `(pair, row)` in increasing pair order, all-zero rows left out.
fn nonzero_rows<'c>(codes: Codes<'c>, d: usize) -> impl Iterator<Item = (usize, &'c [i8])> {
    let (dense, sparse) = match codes {
        Codes::Dense(values) => (Some(values), None),
        Codes::Sparse { pairs, values } => (None, Some((pairs, values))),
    };
    let dense_rows = dense
        .into_iter()
        .flat_map(move |v| v.chunks_exact(d).enumerate());
    let sparse_rows = sparse.into_iter().flat_map(move |(pairs, values)| {
        pairs
            .iter()
            .map(|&p| usize::from(p))
            .zip(values.chunks_exact(d))
    });
    dense_rows
        .chain(sparse_rows)
        .filter(|(_, row)| row.iter().any(|&c| c != 0))
}

fn write_projection(w: &mut Writer<'_>, p: ProjectionPlan, q: &QuantizedProjection<'_>) {
    let flags = if q.sqrt_ev.is_some() {
        layout::FLAG_IMPORTANCE
    } else {
        0
    };
    let count = if p.sparse { p.count } else { PAIRS };
    let start = w.pos;
    w.put(&[p.d as u8, flags, 0, 0]);
    w.put(&(count as u32).to_le_bytes());
    w.put(&q.gamma.to_le_bytes());
    w.put_f32s(q.scales);
    w.put_f32s(q.mu_e);
    w.put_f32s(q.centre);
    w.put_f32s(q.w);
    if let Some(s) = q.sqrt_ev {
        w.put_f32s(s);
    }
    let codes_at = w.pos;
    if p.sparse {
        for (pair, _) in nonzero_rows(q.codes, p.d) {
            w.put(&(pair as u16).to_le_bytes());
        }
        for (_, row) in nonzero_rows(q.codes, p.d) {
            w.put_codes(row);
        }
    } else {
        // The buffer is zeroed: write the non-zero rows at their places.
        for (pair, row) in nonzero_rows(q.codes, p.d) {
            w.pos = codes_at.saturating_add(pair.saturating_mul(p.d));
            w.put_codes(row);
        }
    }
    w.pos = start.saturating_add(p.len);
}
