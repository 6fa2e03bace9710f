//! `hwirl inspect`: what an image holds and whether it passes every check.
//!
//! [`inspect`] runs the core's validation (with the public key when given, else every
//! check but the key hash and the signature) and reports the MCUboot header and TLVs (as
//! `imgtool dumpinfo` shows them), the payload header and its sections, the first failed
//! check,
//! and a summary: the policy's lane histogram, the projection's `d` and storage, and the
//! quantization figures that can be read off the image itself (each feature's step and
//! worst-case error `scale/2`; with both a projection and a reward section, the largest
//! difference between the stored reward and the reward recomputed from the projection),
//! and the reward's discount and form (as its section records them) with the discount a
//! vehicle plans it with.
//!
//! ```
//! use hwirl::core::image::{EXAMPLE_IMAGE_LEN, example_public_key, write_example_image};
//! use hwirl::image::inspect;
//!
//! let mut buf = vec![0u8; EXAMPLE_IMAGE_LEN];
//! write_example_image(&mut buf).unwrap();
//! let report = inspect(&buf, Some(&example_public_key()));
//! assert!(report.valid);
//! assert_eq!(report.summary.unwrap().features, Some(2));
//! buf[300] ^= 1;
//! assert_eq!(inspect(&buf, None).error.as_deref(), Some("SHA-256 mismatch: the image is damaged"));
//! ```

use std::fmt::Write as _;

use hwirl_core::highway::{LANES, PAIRS, TrafficModel, pair_from_index};
use hwirl_core::image::{Header, ImageError, PayloadHeader, PublicKey, SectionKind, ValidImage};
use hwirl_core::planner::PlanReward;
use serde::Serialize;

use crate::image::keys::hex;

/// The report of `hwirl inspect`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inspection {
    /// Size of the file in bytes.
    pub length: usize,
    /// The MCUboot header and TLVs, when the container's checks (length, magic, header
    /// fields, TLV areas) pass.
    pub header: Option<HeaderReport>,
    /// The payload header, when its checks (magic, version, shape, section table and
    /// bounds) pass; read without authentication when no key is given or the key fails.
    pub payload: Option<PayloadReport>,
    /// Whether the signature was checked against a public key.
    pub signature_checked: bool,
    /// Whether every check passed (the signature only if it was checked).
    pub valid: bool,
    /// The first check that failed, in words.
    pub error: Option<String>,
    /// The first check that failed, by its `ImageError` name (for scripts).
    pub error_kind: Option<String>,
    /// What the image holds, when it is valid.
    pub summary: Option<Summary>,
}

/// The MCUboot container: header fields and TLVs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeaderReport {
    /// Image version, `major.minor.revision+build`.
    pub version: String,
    /// Image length (to the end of the TLV area).
    pub image_len: u32,
    /// MCUboot header size (where the payload starts).
    pub header_size: u16,
    /// Size of the body (the hwirl payload).
    pub body_size: u32,
    /// Size of the protected TLV area.
    pub protected_tlv_size: u16,
    /// Sequence number: the security counter (SEC_CNT TLV).
    pub sequence: u32,
    /// The SHA256 TLV (the image hash SMP reports), hex.
    pub hash: String,
    /// The KEYHASH TLV: SHA-256 of the signer's public key DER, hex.
    pub key_hash: String,
}

/// The hwirl payload's header.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PayloadReport {
    /// Payload format version.
    pub format_version: u16,
    /// Style name as stored (non-ASCII bytes replaced).
    pub style: String,
    /// Training fingerprint, hex.
    pub fingerprint: String,
    /// The sections in image order.
    pub sections: Vec<SectionReport>,
}

/// One section table entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SectionReport {
    /// "policy", "projection" or "reward".
    pub kind: String,
    /// Encoding: "base5", "base5+traffic" (with the training traffic), "dense", "sparse",
    /// "int16" or "int16+origin" (with the discount and form the reward was learned with).
    pub encoding: String,
    /// Offset from the start of the payload.
    pub offset: u32,
    /// Length in bytes.
    pub length: u32,
}

/// What a valid image holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// How many of the 5000 states steer to each lane 0..=4.
    pub lane_histogram: [u32; LANES],
    /// Number of abstract features `d`, if the image has a projection.
    pub features: Option<usize>,
    /// The projection, if any.
    pub projection: Option<ProjectionSummary>,
    /// The reward section, if any.
    pub reward: Option<RewardSummary>,
    /// The traffic the policy was trained in, if the image carries it.
    pub training_traffic: Option<TrafficSummary>,
}

/// A traffic model: each road lane's arrival and closing probability.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrafficSummary {
    /// Arrival probabilities `p_k` of road lanes 1, 2, 3.
    pub p: [f64; 3],
    /// Closing probabilities `v_k` of road lanes 1, 2, 3.
    pub v: [f64; 3],
}

impl TrafficSummary {
    /// The probabilities of `traffic`.
    pub fn of(traffic: &TrafficModel) -> TrafficSummary {
        let lanes = traffic.lanes();
        TrafficSummary {
            p: lanes.map(|l| l.arrival),
            v: lanes.map(|l| l.closing),
        }
    }

    /// `p = .., .., ..; v = .., .., ..`, each to the f32 precision an image stores.
    pub fn text(&self) -> String {
        let list = |xs: &[f64; 3]| xs.map(|x| (x as f32).to_string()).join(", ");
        format!("p = {}; v = {}", list(&self.p), list(&self.v))
    }
}

/// The projection section's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProjectionSummary {
    /// Whether `E` is stored sparsely.
    pub sparse: bool,
    /// Pairs with stored codes.
    pub stored_pairs: usize,
    /// Whether importance rating was used.
    pub importance: bool,
    /// Discount of the feature expectations.
    pub gamma: f32,
    /// Quantization step per feature.
    pub scales: Vec<f32>,
    /// Worst-case quantization error per feature, `scale / 2`.
    pub max_error: Vec<f32>,
    /// Worst-case error relative to the feature's largest stored magnitude.
    pub relative_max_error: Vec<f32>,
}

/// The reward section's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RewardSummary {
    /// Size of the section in bytes (an f32 scale, the discount and form of encoding 1,
    /// and 25000 int16 codes).
    pub bytes: usize,
    /// The discount the reward was learned with, if the section records it (encoding 1).
    pub discount: Option<f32>,
    /// The reward's form, if the section records it (encoding 1): "linear" or
    /// "non-linear".
    pub form: Option<&'static str>,
    /// The discount a vehicle plans the reward with (`PlanReward::discount_of`): the
    /// section's, else the projection's gamma, else the default 0.999.
    pub planned_discount: f32,
    /// Quantization step.
    pub scale: f32,
    /// Worst-case quantization error, `scale / 2`.
    pub max_error: f32,
    /// Worst-case error relative to the largest stored magnitude, `0.5 / max |code|`
    /// (0 for a reward that is 0 everywhere).
    pub relative_max_error: f32,
    /// Whether the image also holds the weights `w` it is linear in (a projection
    /// section). Without them the section is a table only: the form a non-linear reward
    /// (deep-maxent's) is exported in, and a linear one exported without its projection.
    pub has_weights: bool,
    /// With a projection too: the largest `|r_section - r_projection|` over the 25000
    /// pairs (the two quantizations measured against each other).
    pub max_difference_to_projection: Option<f32>,
}

/// The text's line on the reward's form: the section's (encoding 1), else what the
/// image's sections say of it.
fn reward_form_line(form: Option<&str>, has_weights: bool) -> &'static str {
    match (form, has_weights) {
        (Some("non-linear"), _) => {
            "reward form: non-linear, a learned table (e.g. deep-maxent's; no weights w)"
        }
        (_, true) => "reward form: linear, phi . w (w in the projection)",
        (Some(_), false) => {
            "reward form: linear, phi . w (exported without --with-projection: the table only)"
        }
        (None, false) => {
            "reward form: not stored; a table, no weights w beside it (a non-linear reward, \
             e.g. deep-maxent's, or a linear one exported without --with-projection)"
        }
    }
}

/// Inspect `bytes`, checking the signature against `key` when given.
pub fn inspect(bytes: &[u8], key: Option<&PublicKey>) -> Inspection {
    let container = Header::read(bytes).ok();
    let header = container.as_ref().map(header_report);
    let payload = container
        .and_then(|h| PayloadHeader::read(h.payload(bytes)).ok())
        .map(|p| payload_report(&p));
    let result = match key {
        Some(k) => ValidImage::validate(bytes, k),
        None => ValidImage::validate_unauthenticated(bytes).map(|u| *u.contents()),
    };
    let (error, error_kind, summary) = match &result {
        Ok(image) => (None, None, Some(summary(image))),
        Err(e) => (Some(e.to_string()), Some(error_name(e)), None),
    };
    Inspection {
        length: bytes.len(),
        header,
        payload,
        signature_checked: key.is_some(),
        valid: result.is_ok(),
        error,
        error_kind,
        summary,
    }
}

fn error_name(e: &ImageError) -> String {
    let debug = format!("{e:?}");
    debug
        .split([' ', '{', '('])
        .next()
        .unwrap_or(&debug)
        .to_owned()
}

fn header_report(h: &Header) -> HeaderReport {
    HeaderReport {
        version: h.version().to_string(),
        image_len: h.image_len(),
        header_size: h.header_len(),
        body_size: h.body_len(),
        protected_tlv_size: h.protected_tlv_len(),
        sequence: h.security_counter(),
        hash: hex(h.hash()),
        key_hash: hex(h.key_hash()),
    }
}

fn payload_report(h: &PayloadHeader) -> PayloadReport {
    let name_len = h.style_bytes().iter().position(|&b| b == 0).unwrap_or(16);
    PayloadReport {
        format_version: h.version(),
        style: String::from_utf8_lossy(&h.style_bytes()[..name_len]).into_owned(),
        fingerprint: hex(h.fingerprint()),
        sections: h
            .sections()
            .map(|s| SectionReport {
                kind: s.kind().name().to_owned(),
                encoding: match (s.kind().name(), s.encoding()) {
                    ("policy", 1) => "base5+traffic",
                    ("policy", _) => "base5",
                    ("projection", 1) => "sparse",
                    ("projection", _) => "dense",
                    (_, 1) => "int16+origin",
                    _ => "int16",
                }
                .to_owned(),
                offset: s.offset(),
                length: s.len(),
            })
            .collect(),
    }
}

fn summary(image: &ValidImage<'_>) -> Summary {
    let projection = image.projection().map(|p| {
        let d = p.features();
        let mut largest = vec![0i32; d];
        for pair in 0..PAIRS {
            for (l, c) in largest.iter_mut().zip(p.quantized_pair(pair)) {
                *l = (*l).max(i32::from(c).abs());
            }
        }
        let scales = p.scales()[..d].to_vec();
        ProjectionSummary {
            sparse: p.is_sparse(),
            stored_pairs: p.stored_pairs(),
            importance: p.importance(),
            gamma: p.gamma(),
            max_error: scales.iter().map(|s| s / 2.0).collect(),
            // (scale / 2) / (largest code * scale).
            relative_max_error: largest
                .iter()
                .map(|&l| if l == 0 { 0.0 } else { 0.5 / l as f32 })
                .collect(),
            scales,
        }
    });
    let reward_len = image
        .payload_header()
        .section(SectionKind::Reward)
        .map_or(0, |s| s.len() as usize);
    let reward = image.reward().map(|r| RewardSummary {
        bytes: reward_len,
        discount: r.origin().map(|o| o.discount),
        form: r.origin().map(|o| o.form.name()),
        planned_discount: PlanReward::discount_of(image),
        scale: r.scale(),
        max_error: r.scale() / 2.0,
        relative_max_error: match (0..PAIRS).map(|p| r.quantized_pair(p).unsigned_abs()).max() {
            Some(l) if l > 0 => 0.5 / f32::from(l),
            _ => 0.0,
        },
        has_weights: image.projection().is_some(),
        max_difference_to_projection: image.projection().map(|p| {
            (0..PAIRS)
                .filter_map(pair_from_index)
                .map(|(s, a)| (r.reward(s, a) - p.reward(s, a)).abs())
                .fold(0.0f32, f32::max)
        }),
    });
    Summary {
        lane_histogram: image.policy().histogram(),
        features: image.projection().map(|p| p.features()),
        projection,
        reward,
        training_traffic: image.training_traffic().as_ref().map(TrafficSummary::of),
    }
}

impl Inspection {
    /// The report as text, one fact per line.
    pub fn text(&self) -> String {
        let mut out = String::new();
        // Writing into a String cannot fail.
        let mut line = |s: String| {
            let _ = writeln!(out, "{s}");
        };
        line(format!("length:      {} bytes", self.length));
        if let Some(h) = &self.header {
            line(format!("version:     {}", h.version));
            line(format!("sequence:    {} (security counter)", h.sequence));
            line(format!(
                "mcuboot:     header {} bytes, body {} bytes, protected TLVs {} bytes",
                h.header_size, h.body_size, h.protected_tlv_size
            ));
            line(format!("hash:        {} (SHA-256)", h.hash));
            line(format!("key hash:    {}", h.key_hash));
        }
        if let Some(h) = &self.payload {
            line(format!("style:       {}", h.style));
            line(format!("fingerprint: {}", h.fingerprint));
            for s in &h.sections {
                line(format!(
                    "section:     {:<10} {:<13} offset {:>6}  length {:>6}",
                    s.kind, s.encoding, s.offset, s.length
                ));
            }
        }
        let signature = if self.signature_checked {
            "checked"
        } else {
            "not checked (no --pubkey)"
        };
        line(format!("signature:   {signature}"));
        match &self.error {
            None => line("check:       valid".to_owned()),
            Some(e) => line(format!("check:       FAILED: {e}")),
        }
        if let Some(s) = &self.summary {
            let h = s.lane_histogram;
            line(format!(
                "lanes:       0: {}  1: {}  2: {}  3: {}  4: {}  (states per target lane)",
                h[0], h[1], h[2], h[3], h[4]
            ));
            match &s.projection {
                Some(p) => {
                    line(format!(
                        "projection:  d = {}, {} ({} pairs), importance rating {}, gamma {}",
                        p.scales.len(),
                        if p.sparse { "sparse" } else { "dense" },
                        p.stored_pairs,
                        if p.importance { "on" } else { "off" },
                        p.gamma
                    ));
                    let worst = p.max_error.iter().fold(0.0f32, |m, &x| m.max(x));
                    let worst_rel = p.relative_max_error.iter().fold(0.0f32, |m, &x| m.max(x));
                    line(format!(
                        "quantization: int8, worst-case error per element {worst:.3e} \
                         (scale/2; at most {:.2}% of a feature's largest value)",
                        worst_rel * 100.0
                    ));
                }
                None => line("projection:  none".to_owned()),
            }
            match &s.reward {
                Some(r) => {
                    let vs = r
                        .max_difference_to_projection
                        .map(|x| format!("; max |reward - projection reward| {x:.3e}"))
                        .unwrap_or_default();
                    line(format!(
                        "reward:      int16, {} bytes, scale {:.3e}, worst-case error {:.3e} \
                         (scale/2; at most {:.3}% of its largest value){vs}",
                        r.bytes,
                        r.scale,
                        r.max_error,
                        r.relative_max_error * 100.0
                    ));
                    line(match r.discount {
                        Some(g) => {
                            format!("discount:    {g} (learned with; the vehicle plans with it)")
                        }
                        None => format!(
                            "discount:    none stored (an older image: the vehicle plans \
                             with {}, {})",
                            r.planned_discount,
                            if r.has_weights {
                                "the projection's gamma"
                            } else {
                                "the default"
                            }
                        ),
                    });
                    line(reward_form_line(r.form, r.has_weights).to_owned());
                }
                None => line("reward:      none".to_owned()),
            }
            match &s.training_traffic {
                Some(t) => line(format!("traffic:     {} (trained in)", t.text())),
                None => line(format!(
                    "traffic:     none stored (a vehicle assumes the default, {})",
                    TrafficSummary::of(&TrafficModel::DEFAULT).text()
                )),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::image::{
        EXAMPLE_IMAGE_LEN, ImageBuilder, SigningKey, example_public_key, write_example_image,
    };
    use hwirl_core::style::Style;
    use hwirl_core::table::PackedPolicy;

    fn example() -> Vec<u8> {
        let mut buf = vec![0u8; EXAMPLE_IMAGE_LEN];
        write_example_image(&mut buf).unwrap();
        buf
    }

    #[test]
    fn a_valid_image_is_reported_with_header_sections_and_summary() {
        let r = inspect(&example(), Some(&example_public_key()));
        assert!(r.valid && r.signature_checked && r.error.is_none());
        let h = r.header.as_ref().unwrap();
        assert_eq!((h.version.as_str(), h.sequence), ("1.2.3+4", 1));
        assert_eq!(&h.hash[..8], "006e3f24", "imgtool verify's digest");
        assert_eq!(&h.key_hash[..8], "06e3fd8f");
        let p = r.payload.as_ref().unwrap();
        assert_eq!((p.format_version, p.style.as_str()), (2, "LM3"));
        assert_eq!(p.sections.len(), 2);
        assert_eq!(p.sections[1].encoding, "sparse");
        let s = r.summary.as_ref().unwrap();
        assert_eq!(s.lane_histogram.iter().sum::<u32>(), 5000);
        let lm3 = PackedPolicy::from_policy(&Style::LM3).table().histogram();
        assert_eq!(s.lane_histogram, lm3);
        let p = s.projection.as_ref().unwrap();
        assert_eq!(p.max_error, [0.00390625, 0.001953125]);
        assert_eq!(p.relative_max_error, [0.5 / 127.0, 0.5 / 127.0]);
        let text = r.text();
        assert!(text.contains("check:       valid"), "{text}");
        assert!(
            text.contains("projection:  d = 2, sparse (3 pairs)"),
            "{text}"
        );
        let json: serde_json::Value = serde_json::to_value(&r).unwrap();
        assert_eq!(json["valid"], true);
        assert_eq!(json["summary"]["features"], 2);
    }

    #[test]
    fn the_first_failed_check_is_named() {
        let other = SigningKey::from_bytes(&[1; 32]).verifying_key();
        let r = inspect(&example(), Some(&other));
        assert!(!r.valid);
        assert_eq!(r.error_kind.as_deref(), Some("KeyHash"));
        assert!(
            r.header.is_some() && r.payload.is_some(),
            "the header is shown even when a later check fails"
        );
        assert!(r.summary.is_none());
        let r = inspect(b"not an image", None);
        assert_eq!(r.error_kind.as_deref(), Some("TooShort"));
        assert!(r.header.is_none());
        assert!(r.text().contains("check:       FAILED: too short"));
        let mut b = example();
        b[4] = 1;
        assert_eq!(inspect(&b, None).error_kind.as_deref(), Some("LoadAddress"));
    }

    #[test]
    fn reward_and_projection_are_compared() {
        let policy = PackedPolicy::from_policy(&Style::LN);
        let values = vec![7i16; PAIRS];
        let mut buf = vec![0u8; 60_000];
        let key = SigningKey::from_bytes(&[5; 32]);
        let n = ImageBuilder::new(&policy)
            .reward(hwirl_core::image::QuantizedReward {
                scale: 0.25,
                values: &values,
            })
            .write_signed(&mut buf, &key)
            .unwrap();
        let r = inspect(&buf[..n], Some(&key.verifying_key()));
        let text = r.text();
        let reward = r.summary.unwrap().reward.unwrap();
        assert_eq!(reward.max_error, 0.125);
        assert_eq!(reward.max_difference_to_projection, None);
        assert_eq!((reward.bytes, reward.has_weights), (50_004, false));
        assert_eq!(reward.relative_max_error, 0.5 / 7.0);
        assert_eq!((reward.discount, reward.form), (None, None));
        assert_eq!(reward.planned_discount, 0.999);
        assert!(
            text.contains("reward:      int16, 50004 bytes, scale 2.500e-1"),
            "{text}"
        );
        assert!(
            text.contains("discount:    none stored (an older image: the vehicle plans with 0.999, the default)"),
            "{text}"
        );
        assert!(
            text.contains("reward form: not stored; a table, no weights w"),
            "{text}"
        );
    }

    #[test]
    fn the_reward_sections_discount_and_form_are_shown() {
        use hwirl_core::projection::{RewardForm, RewardOrigin};
        let policy = PackedPolicy::from_policy(&Style::LN);
        let values = vec![7i16; PAIRS];
        let mut buf = vec![0u8; 60_000];
        let key = SigningKey::from_bytes(&[5; 32]);
        for (form, said) in [
            (
                RewardForm::NonLinear,
                "reward form: non-linear, a learned table",
            ),
            (
                RewardForm::Linear,
                "reward form: linear, phi . w (exported without",
            ),
        ] {
            let n = ImageBuilder::new(&policy)
                .reward(hwirl_core::image::QuantizedReward {
                    scale: 0.25,
                    values: &values,
                })
                .reward_origin(RewardOrigin {
                    discount: 0.99,
                    form,
                })
                .write_signed(&mut buf, &key)
                .unwrap();
            let r = inspect(&buf[..n], Some(&key.verifying_key()));
            let text = r.text();
            let reward = r.summary.unwrap().reward.unwrap();
            assert_eq!(reward.bytes, 50_012);
            assert_eq!(
                (reward.discount, reward.form),
                (Some(0.99), Some(form.name()))
            );
            assert_eq!(reward.planned_discount, 0.99);
            assert!(text.contains("reward:      int16, 50012 bytes"), "{text}");
            assert!(
                text.contains("section:     reward     int16+origin  offset"),
                "{text}"
            );
            assert!(
                text.contains("discount:    0.99 (learned with; the vehicle plans with it)"),
                "{text}"
            );
            assert!(text.contains(said), "{text}");
        }
    }

    #[test]
    fn the_training_traffic_is_shown_and_its_absence_named() {
        let policy = PackedPolicy::from_policy(&Style::LN);
        let mut buf = vec![0u8; 4_000];
        let key = SigningKey::from_bytes(&[5; 32]);
        let lanes = [(0.4, 0.39), (0.6, 0.65), (0.8, 0.91)]
            .map(|(arrival, closing)| hwirl_core::highway::LaneTraffic { arrival, closing });
        let dense = TrafficModel::new(lanes).unwrap();
        let n = ImageBuilder::new(&policy)
            .traffic(dense)
            .write_signed(&mut buf, &key)
            .unwrap();
        let r = inspect(&buf[..n], Some(&key.verifying_key()));
        assert_eq!(
            r.payload.as_ref().unwrap().sections[0].encoding,
            "base5+traffic"
        );
        let text = r.text();
        assert!(
            text.contains("traffic:     p = 0.4, 0.6, 0.8; v = 0.39, 0.65, 0.91 (trained in)"),
            "{text}"
        );
        let t = r.summary.unwrap().training_traffic.unwrap();
        assert_eq!(t.p[2], f64::from(0.8f32));
        let text = inspect(&example(), None).text();
        assert!(
            text.contains("traffic:     none stored (a vehicle assumes the default, p = 0.2, 0.3, 0.4; v = 0.3, 0.5, 0.7)"),
            "{text}"
        );
    }
}
