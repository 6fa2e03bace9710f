//! Tests of the image format: round trips, damage, every error, and the spec's example.

use super::*;
use crate::highway::pair_from_index;
use crate::highway::{Action, STATES, State};
use crate::projection::{RewardForm, RewardOrigin};
use crate::style::Policy;
use crate::style::Style;
use crate::table::PackedPolicy;
use ed25519_dalek::Signer;
use proptest::prelude::*;
use std::string::ToString;
use std::vec;
use std::vec::Vec;

fn key() -> SigningKey {
    SigningKey::from_bytes(&EXAMPLE_SECRET_KEY)
}

fn build(builder: &ImageBuilder<'_>) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let n = builder.write_signed(&mut buf, &key()).unwrap();
    assert_eq!(n, builder.encoded_len().unwrap());
    buf.truncate(n);
    buf
}

fn policy_only(style: Style) -> Vec<u8> {
    let policy = PackedPolicy::from_policy(&style);
    build(&ImageBuilder::new(&policy).style(style.name()).sequence(7))
}

fn example() -> Vec<u8> {
    let mut buf = vec![0u8; EXAMPLE_IMAGE_LEN];
    let n = write_example_image(&mut buf).unwrap();
    assert_eq!(n, EXAMPLE_IMAGE_LEN);
    buf
}

fn validate(bytes: &[u8]) -> Result<ValidImage<'_>, ImageError> {
    ValidImage::validate(bytes, &example_public_key())
}

/// Where the hash ends (the unprotected TLV area starts) in a well-formed container.
fn hashed_len(bytes: &[u8]) -> usize {
    let u16_at = |at: usize| usize::from(u16::from_le_bytes([bytes[at], bytes[at + 1]]));
    let img_size = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    u16_at(8) + img_size + u16_at(10)
}

/// Recompute the SHA-256 and the signature after an edit (of a container hwirl wrote:
/// the TLVs in its order), so that checks after them are reached.
fn reseal(bytes: &mut [u8]) {
    let at = hashed_len(bytes);
    let hash = sha256(&bytes[..at]);
    bytes[at + 8..at + 40].copy_from_slice(&hash);
    let sig = key().sign(&hash).to_bytes();
    bytes[at + 80..at + 144].copy_from_slice(&sig);
}

/// Wrap `payload` in a container hwirl would write (header, security counter 7, TLVs),
/// signed with the test key: written here by hand, as `core/IMAGE.md` describes it.
fn seal(payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&IMAGE_MAGIC.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.extend_from_slice(&32u16.to_le_bytes());
    b.extend_from_slice(&12u16.to_le_bytes());
    b.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    b.extend_from_slice(&[0; 16]);
    b.extend_from_slice(payload);
    b.extend_from_slice(&[0x08, 0x69, 12, 0, 0x50, 0, 4, 0, 7, 0, 0, 0]);
    b.extend_from_slice(&[0x07, 0x69, 144, 0, 0x10, 0, 32, 0]);
    b.extend_from_slice(&[0; 32]);
    b.extend_from_slice(&[0x01, 0, 32, 0]);
    b.extend_from_slice(&key_hash(&key().verifying_key()));
    b.extend_from_slice(&[0x24, 0, 64, 0]);
    b.extend_from_slice(&[0; 64]);
    reseal(&mut b);
    b
}

/// Everything a test image is made of, owned, so proptest can generate it.
#[derive(Debug, Clone)]
struct Content {
    actions: Vec<u8>,
    style: std::string::String,
    sequence: u32,
    fingerprint: [u8; 32],
    projection: Option<ProjectionContent>,
    /// The reward's scale, codes and (encoding 1) origin.
    reward: Option<(f32, Vec<i16>, Option<RewardOrigin>)>,
    /// The training traffic, as (arrival, closing) of the three road lanes.
    traffic: Option<[(f32, f32); 3]>,
}

fn traffic_model(lanes: [(f32, f32); 3]) -> crate::highway::TrafficModel {
    crate::highway::TrafficModel::new(lanes.map(|(p, v)| crate::highway::LaneTraffic {
        arrival: f64::from(p),
        closing: f64::from(v),
    }))
    .unwrap()
}

#[derive(Debug, Clone)]
struct ProjectionContent {
    gamma: f32,
    scales: Vec<f32>,
    mu_e: Vec<f32>,
    centre: Vec<f32>,
    w: Vec<f32>,
    sqrt_ev: Option<Vec<f32>>,
    /// Dense codes, PAIRS * d.
    codes: Vec<i8>,
    /// Give the builder sparse input instead of dense.
    sparse_input: bool,
}

impl ProjectionContent {
    fn d(&self) -> usize {
        self.scales.len()
    }

    fn sparse_parts(&self) -> (Vec<u16>, Vec<i8>) {
        let d = self.d();
        let mut pairs = Vec::new();
        let mut values = Vec::new();
        for (p, row) in self.codes.chunks_exact(d).enumerate() {
            if row.iter().any(|&c| c != 0) {
                pairs.push(p as u16);
                values.extend_from_slice(row);
            }
        }
        (pairs, values)
    }
}

fn projection_strategy() -> impl Strategy<Value = ProjectionContent> {
    (
        1usize..=MAX_FEATURES,
        0u32..=100,
        any::<u64>(),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_flat_map(|(d, density_percent, seed, importance, sparse_input)| {
            let floats = proptest::collection::vec(-10.0f32..10.0, d);
            (
                0.01f32..=0.999,
                proptest::collection::vec(1e-6f32..1.0, d),
                floats.clone(),
                floats.clone(),
                floats,
                proptest::collection::vec(0.0f32..5.0, d),
            )
                .prop_map(move |(gamma, scales, mu_e, centre, w, sqrt_ev)| {
                    // Rows are non-zero with the drawn density (often sparse, sometimes
                    // dense), codes in -127..=127.
                    let mut rng = crate::simulator::Rng::new(seed);
                    let mut codes = vec![0i8; PAIRS * d];
                    for row in codes.chunks_exact_mut(d) {
                        if rng.below(100) < density_percent {
                            for c in row.iter_mut() {
                                *c = (rng.below(255) as i32 - 127) as i8;
                            }
                        }
                    }
                    ProjectionContent {
                        gamma,
                        scales,
                        mu_e,
                        centre,
                        w,
                        sqrt_ev: importance.then_some(sqrt_ev),
                        codes,
                        sparse_input,
                    }
                })
        })
}

fn reward_strategy() -> impl Strategy<Value = (f32, Vec<i16>, Option<RewardOrigin>)> {
    let origin = proptest::option::weighted(
        0.5,
        (1e-6f32..=MAX_DISCOUNT_F32, any::<bool>()).prop_map(|(discount, linear)| RewardOrigin {
            discount,
            form: if linear {
                RewardForm::Linear
            } else {
                RewardForm::NonLinear
            },
        }),
    );
    (1e-6f32..10.0, any::<u64>(), origin).prop_map(|(scale, seed, origin)| {
        let mut rng = crate::simulator::Rng::new(seed);
        let values = (0..PAIRS)
            .map(|_| (rng.below(65_535) as i32 - 32_767) as i16)
            .collect();
        (scale, values, origin)
    })
}

fn content_strategy() -> impl Strategy<Value = Content> {
    (
        proptest::collection::vec(0u8..5, STATES),
        "[A-Za-z0-9 _.-]{1,16}",
        any::<u32>(),
        any::<[u8; 32]>(),
        proptest::option::weighted(0.6, projection_strategy()),
        proptest::option::weighted(0.3, reward_strategy()),
        proptest::option::weighted(0.5, any::<[(u32, u32); 3]>()),
    )
        .prop_map(
            |(actions, style, sequence, fingerprint, projection, reward, traffic)| Content {
                actions,
                style,
                sequence,
                fingerprint,
                projection,
                reward,
                // Probabilities in (0, 1]: 1 - k 2^-32 for any k below 2^32.
                traffic: traffic.map(|t| {
                    t.map(|(p, v)| {
                        let q = |x: u32| (1.0 - f64::from(x) / 4_294_967_296.0) as f32;
                        (q(p), q(v))
                    })
                }),
            },
        )
}

fn packed(actions: &[u8]) -> PackedPolicy {
    let mut a = [Action::steer_to(crate::highway::Lane::Middle); STATES];
    for (slot, &r) in a.iter_mut().zip(actions) {
        *slot = Action::from_index(r).unwrap();
    }
    PackedPolicy::pack(&a)
}

fn build_content(c: &Content) -> Vec<u8> {
    let policy = packed(&c.actions);
    let sparse = c.projection.as_ref().map(ProjectionContent::sparse_parts);
    let mut builder = ImageBuilder::new(&policy)
        .style(&c.style)
        .sequence(c.sequence)
        .fingerprint(c.fingerprint);
    if let Some(t) = c.traffic {
        builder = builder.traffic(traffic_model(t));
    }
    if let Some(p) = &c.projection {
        let codes = match (&sparse, p.sparse_input) {
            (Some((pairs, values)), true) => Codes::Sparse { pairs, values },
            _ => Codes::Dense(&p.codes),
        };
        builder = builder.projection(QuantizedProjection {
            gamma: p.gamma,
            scales: &p.scales,
            mu_e: &p.mu_e,
            centre: &p.centre,
            w: &p.w,
            sqrt_ev: p.sqrt_ev.as_deref(),
            codes,
        });
    }
    if let Some((scale, values, origin)) = &c.reward {
        builder = builder.reward(QuantizedReward {
            scale: *scale,
            values,
        });
        if let Some(o) = origin {
            builder = builder.reward_origin(*o);
        }
    }
    build(&builder)
}

fn assert_content(image: &ValidImage<'_>, c: &Content) {
    assert_eq!(image.style_name(), c.style);
    assert_eq!(image.security_counter(), c.sequence);
    assert_eq!(image.fingerprint(), &c.fingerprint);
    for s in State::all() {
        assert_eq!(
            image.policy().action(s).index(),
            c.actions[usize::from(s.index())]
        );
    }
    match (&c.projection, image.projection()) {
        (None, None) => {}
        (Some(p), Some(q)) => {
            let d = p.d();
            assert_eq!(q.features(), d);
            assert_eq!(q.gamma(), p.gamma);
            assert_eq!(&q.scales()[..d], &p.scales[..]);
            assert_eq!(&q.mu_e()[..d], &p.mu_e[..]);
            assert_eq!(&q.centre()[..d], &p.centre[..]);
            assert_eq!(&q.w()[..d], &p.w[..]);
            assert_eq!(q.sqrt_ev().map(|s| s[..d].to_vec()), p.sqrt_ev);
            let nonzero = p.sparse_parts().0.len();
            assert_eq!(q.is_sparse(), sparse_is_smaller(d, nonzero));
            for pair in 0..PAIRS {
                assert_eq!(
                    &q.quantized_pair(pair)[..d],
                    &p.codes[pair * d..(pair + 1) * d]
                );
            }
        }
        (want, got) => panic!("projection: want {want:?}, got {got:?}"),
    }
    match (&c.reward, image.reward()) {
        (None, None) => {}
        (Some((scale, values, origin)), Some(r)) => {
            assert_eq!(r.scale(), *scale);
            assert_eq!(r.origin(), *origin);
            for (pair, &v) in values.iter().enumerate() {
                assert_eq!(r.quantized_pair(pair), v);
            }
        }
        (want, got) => panic!("reward: want {want:?}, got {got:?}"),
    }
    let want = c.traffic.map(traffic_model);
    assert_eq!(image.training_traffic(), want);
    assert_eq!(
        image.prior_traffic(),
        want.unwrap_or(crate::highway::TrafficModel::DEFAULT)
    );
    let policy = image.payload_header().section(SectionKind::Policy).unwrap();
    let (len, encoding) = match c.traffic {
        Some(_) => (POLICY_TRAFFIC_LEN, encoding::POLICY_BASE5_TRAFFIC),
        None => (POLICY_LEN, encoding::POLICY_BASE5),
    };
    assert_eq!((policy.len() as usize, policy.encoding()), (len, encoding));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn any_valid_image_round_trips(c in content_strategy()) {
        let bytes = build_content(&c);
        let image = validate(&bytes).unwrap();
        assert_content(&image, &c);
        prop_assert_eq!(image.as_bytes(), &bytes[..]);
        // Validation without the signature gives the same contents.
        let unsigned = ValidImage::validate_unauthenticated(&bytes).unwrap();
        prop_assert_eq!(unsigned.contents(), &image);
    }

    #[test]
    fn sampled_bit_flips_of_any_image_are_rejected(
        c in content_strategy(),
        flips in proptest::collection::vec(any::<prop::sample::Index>(), 32),
    ) {
        let mut bytes = build_content(&c);
        for f in flips {
            let bit = f.index(bytes.len() * 8);
            bytes[bit / 8] ^= 1 << (bit % 8);
            prop_assert!(validate(&bytes).is_err(), "bit {} accepted", bit);
            bytes[bit / 8] ^= 1 << (bit % 8);
        }
        prop_assert!(validate(&bytes).is_ok());
    }

}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1_024))]

    #[test]
    fn arbitrary_bytes_never_panic_the_validator(
        bytes in proptest::collection::vec(any::<u8>(), 0..4_000),
    ) {
        let _ = Header::read(&bytes);
        prop_assert!(validate(&bytes).is_err());
    }

    /// Random bytes behind a valid payload header, sealed in a valid container, reach
    /// the payload checks.
    #[test]
    fn arbitrary_bodies_behind_a_valid_header_never_panic(
        body in proptest::collection::vec(any::<u8>(), 0..3_000),
        patch in proptest::collection::vec((0usize..PAYLOAD_HEADER_LEN, any::<u8>()), 0..4),
    ) {
        let example = example();
        let mut payload = example[HEADER_LEN..HEADER_LEN + PAYLOAD_HEADER_LEN].to_vec();
        payload.extend_from_slice(&body);
        for (at, b) in patch {
            payload[at] = b;
        }
        let _ = PayloadHeader::read(&payload);
        let bytes = seal(&payload);
        let _ = Header::read(&bytes);
        let _ = ValidImage::validate_unauthenticated(&bytes);
        // Sealed with the right key: the result depends on the payload only.
        if let Ok(image) = validate(&bytes) {
            prop_assert!(image.policy().actions().all(|a| a.index() < 5));
        }
    }
}

#[test]
fn every_single_bit_flip_and_truncation_of_valid_images_is_rejected() {
    for bytes in [policy_only(Style::LM3), example()] {
        assert!(validate(&bytes).is_ok());
        let mut flipped = bytes.clone();
        for bit in 0..bytes.len() * 8 {
            flipped[bit / 8] ^= 1 << (bit % 8);
            assert!(validate(&flipped).is_err(), "flip of bit {bit} accepted");
            flipped[bit / 8] ^= 1 << (bit % 8);
        }
        for len in 0..bytes.len() {
            assert!(validate(&bytes[..len]).is_err(), "prefix of {len} accepted");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(
            validate(&longer).unwrap_err(),
            ImageError::Length {
                declared: bytes.len() as u32
            }
        );
        // The test's hand-written container is the builder's, byte for byte (the test
        // images have security counter 7 and version 0.0.0+0).
        let payload = &bytes[HEADER_LEN..hashed_len(&bytes) - PROTECTED_TLV_LEN];
        if validate(&bytes).unwrap().sequence() == 7 {
            assert_eq!(seal(payload), bytes);
        }
    }
}

#[test]
fn policy_section_and_policy_only_image_sizes() {
    for style in Style::ALL {
        let bytes = policy_only(style);
        let image = validate(&bytes).unwrap();
        let section = image.payload_header().section(SectionKind::Policy).unwrap();
        assert_eq!(section.len(), 1_500);
        assert_eq!(section.offset() as usize, PAYLOAD_HEADER_LEN);
        assert_eq!(bytes.len(), POLICY_IMAGE_LEN);
        assert!(bytes.len() <= 1_800);
        assert!(State::all().all(|s| image.action(s) == style.action(s)));
    }
    assert_eq!(POLICY_IMAGE_LEN, 1_788);
    assert_eq!(CONTAINER_LEN, 188);
    assert_eq!(MAX_PROJECTION_LEN, 400_332);
    assert_eq!(MAX_IMAGE_LEN, 452_156);
    assert_eq!(REWARD_LEN, 50_004);
    assert_eq!(REWARD_ORIGIN_SECTION_LEN, 50_012);
    assert_eq!(POLICY_TRAFFIC_LEN, 1_524);
}

#[test]
fn largest_image_has_the_largest_size() {
    let c = Content {
        actions: vec![4; STATES],
        style: "XXXXXXXXXXXXXXXX".into(),
        sequence: u32::MAX,
        fingerprint: [0xff; 32],
        projection: Some(ProjectionContent {
            gamma: MAX_DISCOUNT_F32,
            scales: vec![1.0; 16],
            mu_e: vec![1.0; 16],
            centre: vec![1.0; 16],
            w: vec![1.0; 16],
            sqrt_ev: Some(vec![1.0; 16]),
            codes: vec![1; PAIRS * 16],
            sparse_input: false,
        }),
        reward: Some((
            1.0,
            vec![-32_767; PAIRS],
            Some(RewardOrigin {
                discount: MAX_DISCOUNT_F32,
                form: RewardForm::NonLinear,
            }),
        )),
        traffic: Some([(1.0, 1.0); 3]),
    };
    let bytes = build_content(&c);
    assert_eq!(bytes.len(), MAX_IMAGE_LEN);
    assert_content(&validate(&bytes).unwrap(), &c);
}

const MAX_DISCOUNT_F32: f32 = crate::projection::MAX_DISCOUNT;

#[test]
fn wrong_key_shape_and_version_each_have_their_own_error() {
    let bytes = policy_only(Style::MN);
    let other = SigningKey::from_bytes(&[1; 32]);
    assert_eq!(
        ValidImage::validate(&bytes, &other.verifying_key()).unwrap_err(),
        ImageError::KeyHash
    );
    // A key hash forged to name the firmware's key does not make another key's
    // signature verify.
    let mut forged = bytes.clone();
    let at = hashed_len(&forged);
    let hash = sha256(&forged[..at]);
    forged[at + 80..at + 144].copy_from_slice(&other.sign(&hash).to_bytes());
    assert_eq!(validate(&forged).unwrap_err(), ImageError::Signature);
    let p = HEADER_LEN;
    for (at, value) in [(8, 6u8), (9, 4), (10, 12), (11, 3), (12, 0x89), (15, 0)] {
        let mut b = bytes.clone();
        b[p + at] = value;
        reseal(&mut b);
        assert_eq!(validate(&b).unwrap_err(), ImageError::Shape, "byte {at}");
    }
    let mut b = bytes.clone();
    b[p + 4..p + 6].copy_from_slice(&3u16.to_le_bytes());
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::Version { found: 3 });
    assert_eq!(
        ImageError::Version { found: 3 }.to_string(),
        "unsupported payload format version 3 (this build reads version 2)"
    );
}

#[test]
fn checks_run_in_the_documented_order() {
    let good = policy_only(Style::LN);
    let other = SigningKey::from_bytes(&[1; 32]).verifying_key();
    // A damaged image checked with a wrong key: the hash fails first.
    let mut b = good.clone();
    b[HEADER_LEN + PAYLOAD_HEADER_LEN] ^= 1;
    assert_eq!(
        ValidImage::validate(&b, &other).unwrap_err(),
        ImageError::Hash
    );
    // Wrong payload version and wrong shape behind a valid seal: the version first.
    let mut b = good.clone();
    b[HEADER_LEN + 4] = 9;
    b[HEADER_LEN + 10] = 11;
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::Version { found: 9 });
    // A bad payload with a wrong key: the key fails first (nothing unauthenticated is
    // parsed).
    assert_eq!(
        ValidImage::validate(&b, &other).unwrap_err(),
        ImageError::KeyHash
    );
    // Wrong magic and too long: the length fails first.
    let mut b = vec![0u8; MAX_IMAGE_LEN + 1];
    assert_eq!(validate(&b).unwrap_err(), ImageError::TooLong);
    b.truncate(MAX_IMAGE_LEN);
    assert_eq!(validate(&b).unwrap_err(), ImageError::Magic);
    assert_eq!(validate(&good[..100]).unwrap_err(), ImageError::TooShort);
    // A bad style name behind a valid signature: contents come last.
    let mut b = good.clone();
    b[HEADER_LEN + layout::STYLE] = 0;
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::StyleName);
    assert_eq!(
        ValidImage::validate(&b, &other).unwrap_err(),
        ImageError::KeyHash
    );
}

/// Bytes written at an offset.
type Edit = (usize, Vec<u8>);

/// Every error the format can report, each reached by a minimal edit of a valid image.
#[test]
fn every_error_is_reachable() {
    let base = example();
    let n = base.len();
    let p = HEADER_LEN;
    let proj_at = p + PAYLOAD_HEADER_LEN + POLICY_LEN;
    let prot = hashed_len(&base) - PROTECTED_TLV_LEN;
    let tlvs = hashed_len(&base);
    assert_eq!((prot, tlvs + TLV_LEN), (proj_at + 64, n));
    let entry = |i: usize| p + layout::SECTION_TABLE + i * layout::ENTRY_LEN;
    let flip = |at: usize, mask: u8| (at, vec![base[at] ^ mask]);
    let f32s = |at: usize, x: f32| (at, x.to_le_bytes().to_vec());
    let u16s = |at: usize, x: u16| (at, x.to_le_bytes().to_vec());
    let u32s = |at: usize, x: u32| (at, x.to_le_bytes().to_vec());
    let byte = |at: usize, x: u8| (at, vec![x]);
    // (expected error, byte edits, re-seal hash and signature after editing)
    let cases: Vec<(ImageError, Vec<Edit>, bool)> = vec![
        (ImageError::Magic, vec![byte(0, 0x3c)], false),
        (
            ImageError::HeaderSize { found: 16 },
            vec![u16s(8, 16)],
            false,
        ),
        (ImageError::TlvArea, vec![u16s(8, 33)], false),
        (ImageError::LoadAddress, vec![byte(4, 1)], false),
        (
            ImageError::Flags { flags: 0x10 },
            vec![byte(16, 0x10)],
            false,
        ),
        (ImageError::BodySize { found: 5 }, vec![u32s(12, 5)], false),
        (
            ImageError::BodySize {
                found: MAX_PAYLOAD_LEN as u32 + 1,
            },
            vec![u32s(12, MAX_PAYLOAD_LEN as u32 + 1)],
            false,
        ),
        (ImageError::TlvArea, vec![u32s(12, 1_665)], false),
        (ImageError::TlvArea, vec![byte(prot, 0)], false),
        (ImageError::TlvArea, vec![u16s(10, 16)], false),
        (ImageError::TlvArea, vec![u16s(10, 0)], false),
        (ImageError::TlvArea, vec![u16s(tlvs + 2, 148)], false),
        (ImageError::TlvArea, vec![u16s(tlvs + 2, 3)], false),
        (ImageError::TlvArea, vec![u16s(prot + 6, 8)], false),
        (
            ImageError::Length {
                declared: n as u32 - 4,
            },
            vec![u16s(tlvs + 2, 140)],
            false,
        ),
        (
            ImageError::Tlv { kind: 0x51 },
            vec![byte(prot + 4, 0x51)],
            false,
        ),
        (
            ImageError::Tlv { kind: 0x10 },
            vec![byte(tlvs + 40, 0x10)],
            false,
        ),
        (
            ImageError::Tlv { kind: 0x124 },
            vec![byte(tlvs + 77, 1)],
            false,
        ),
        (ImageError::Hash, vec![flip(proj_at + 40, 0x10)], false),
        (ImageError::Hash, vec![flip(24, 0x01)], false),
        (ImageError::Hash, vec![flip(prot + 8, 0x01)], false),
        (ImageError::Hash, vec![flip(tlvs + 8, 0x80)], false),
        (ImageError::KeyHash, vec![flip(tlvs + 50, 0x04)], false),
        (ImageError::Signature, vec![flip(n - 1, 1)], false),
        (ImageError::PayloadMagic, vec![byte(p, b'h')], true),
        (ImageError::Version { found: 1 }, vec![byte(p + 4, 1)], true),
        (ImageError::Shape, vec![byte(p + 8, 4)], true),
        (
            ImageError::SectionTable,
            vec![byte(p + layout::SECTION_COUNT, 0)],
            true,
        ),
        (
            ImageError::SectionTable,
            vec![byte(p + layout::SECTION_COUNT, 4)],
            true,
        ),
        (
            ImageError::SectionTable,
            vec![byte(p + layout::RESERVED, 1)],
            true,
        ),
        (ImageError::SectionTable, vec![byte(entry(0), 2)], true),
        (ImageError::SectionTable, vec![byte(entry(1), 1)], true),
        (ImageError::SectionTable, vec![byte(entry(1) + 1, 2)], true),
        (ImageError::SectionTable, vec![byte(entry(1) + 2, 1)], true),
        (ImageError::SectionTable, vec![byte(entry(2) + 5, 1)], true),
        (
            ImageError::SectionBounds { kind: 1 },
            vec![byte(entry(0) + 4, 101)],
            true,
        ),
        (
            ImageError::SectionBounds { kind: 1 },
            vec![byte(entry(0) + 8, 0xdd)],
            true,
        ),
        (
            ImageError::SectionBounds { kind: 2 },
            vec![flip(entry(1) + 8, 1)],
            true,
        ),
        (
            ImageError::FeatureCount { d: 17 },
            vec![byte(proj_at, 17)],
            true,
        ),
        (
            ImageError::FeatureCount { d: 0 },
            vec![byte(proj_at, 0)],
            true,
        ),
        (
            ImageError::ProjectionLayout,
            vec![byte(proj_at + 1, 3)],
            true,
        ),
        (
            ImageError::ProjectionLayout,
            vec![byte(proj_at + 2, 1)],
            true,
        ),
        (
            ImageError::ProjectionLayout,
            vec![byte(entry(1) + 1, encoding::PROJECTION_DENSE)],
            true,
        ),
        (
            ImageError::StyleName,
            vec![byte(p + layout::STYLE + 1, 0x7f)],
            true,
        ),
        (
            ImageError::StyleName,
            vec![byte(p + layout::STYLE + 5, b'x')],
            true,
        ),
        (
            ImageError::PolicyAction { group: 3 },
            vec![byte(p + PAYLOAD_HEADER_LEN + 11, 0xff)],
            true,
        ),
        (
            ImageError::ProjectionParameter,
            vec![f32s(proj_at + 8, 1.0)],
            true,
        ),
        (
            ImageError::ProjectionScale { feature: 1 },
            vec![f32s(proj_at + 16, -1.0)],
            true,
        ),
        (
            ImageError::ProjectionParameter,
            vec![f32s(proj_at + 20, f32::NAN)],
            true,
        ),
        (
            ImageError::ProjectionParameter,
            vec![f32s(proj_at + 44, -2.0)],
            true,
        ),
        (
            ImageError::PairIndex { position: 1 },
            vec![u16s(proj_at + 54, 9_996)],
            true,
        ),
        (
            ImageError::PairIndex { position: 2 },
            vec![u16s(proj_at + 56, 25_000)],
            true,
        ),
        (
            ImageError::QuantizedValue { kind: 2 },
            vec![byte(proj_at + 58, 0x80)],
            true,
        ),
    ];
    for (i, (want, edits, seal)) in cases.iter().enumerate() {
        let mut b = base.clone();
        for (at, bytes) in edits {
            b[*at..*at + bytes.len()].copy_from_slice(bytes);
        }
        if *seal {
            reseal(&mut b);
        }
        assert_eq!(validate(&b).unwrap_err(), *want, "case {i}");
        assert!(!want.to_string().is_empty());
    }
    // Missing TLVs: a container without the protected area, and one without a key hash.
    let payload = &base[p..prot];
    let mut b = seal(payload);
    b.drain(prot..prot + PROTECTED_TLV_LEN);
    b[10..12].copy_from_slice(&0u16.to_le_bytes());
    reseal(&mut b);
    assert_eq!(
        validate(&b).unwrap_err(),
        ImageError::MissingTlv { kind: TLV_SEC_CNT }
    );
    assert!(
        ImageError::MissingTlv { kind: TLV_SEC_CNT }
            .to_string()
            .contains("--security-counter")
    );
    let mut b = seal(payload);
    b.drain(tlvs + 40..tlvs + 76);
    b[tlvs + 2..tlvs + 4].copy_from_slice(&(TLV_LEN as u16 - 36).to_le_bytes());
    assert_eq!(
        validate(&b).unwrap_err(),
        ImageError::MissingTlv { kind: TLV_KEYHASH }
    );
    // Reward errors need an image with a reward section.
    let policy = PackedPolicy::from_policy(&Style::RN);
    let values = vec![3i16; PAIRS];
    let reward = build(&ImageBuilder::new(&policy).reward(QuantizedReward {
        scale: 0.5,
        values: &values,
    }));
    let reward_at = p + PAYLOAD_HEADER_LEN + POLICY_LEN;
    let mut b = reward.clone();
    b[reward_at..reward_at + 4].copy_from_slice(&0.0f32.to_le_bytes());
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::RewardScale);
    let mut b = reward.clone();
    b[reward_at + 4 + 2 * 777..reward_at + 6 + 2 * 777].copy_from_slice(&i16::MIN.to_le_bytes());
    reseal(&mut b);
    assert_eq!(
        validate(&b).unwrap_err(),
        ImageError::QuantizedValue { kind: 3 }
    );
    let image = validate(&reward).unwrap();
    let (s, a) = pair_from_index(123).unwrap();
    assert_eq!(image.reward().unwrap().reward(s, a), 1.5);
}

#[test]
fn a_larger_mcuboot_header_is_read_as_mcuboot_reads_it() {
    // imgtool sign --header-size 0x200 --pad-header: the body moves, nothing else.
    let base = example();
    let mut image = base[..HEADER_LEN].to_vec();
    image.extend(std::iter::repeat_n(0xffu8, 0x200 - HEADER_LEN));
    image.extend_from_slice(&base[HEADER_LEN..]);
    image[8..10].copy_from_slice(&0x200u16.to_le_bytes());
    reseal(&mut image);
    let valid = validate(&image).unwrap();
    assert_eq!(valid.header().header_len(), 0x200);
    assert_eq!(valid.style_name(), "LM3");
    assert_eq!(
        valid.payload(),
        validate(&base).unwrap().payload(),
        "the same payload"
    );
}

#[test]
fn builder_refuses_bad_inputs() {
    let policy = PackedPolicy::from_policy(&Style::MA);
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let k = key();
    let try_build = |b: ImageBuilder<'_>, buf: &mut [u8]| b.write_signed(buf, &k);
    let base = ImageBuilder::new(&policy);
    assert_eq!(
        try_build(base, &mut buf[..POLICY_IMAGE_LEN - 1]),
        Err(BuildError::BufferTooSmall {
            needed: POLICY_IMAGE_LEN
        })
    );
    for name in ["", "seventeen-chars!!", "tab\there", "caf\u{e9}"] {
        assert_eq!(
            try_build(base.style(name), &mut buf),
            Err(BuildError::StyleName),
            "{name:?}"
        );
    }
    let codes = vec![0i8; PAIRS * 2];
    let good = QuantizedProjection {
        gamma: 0.9,
        scales: &[1.0, 1.0],
        mu_e: &[0.0, 0.0],
        centre: &[0.0, 0.0],
        w: &[0.0, 0.0],
        sqrt_ev: None,
        codes: Codes::Dense(&codes),
    };
    assert!(try_build(base.projection(good), &mut buf).is_ok());
    let many = [1.0f32; 17];
    let bad: Vec<(QuantizedProjection<'_>, BuildError)> = vec![
        (
            QuantizedProjection {
                scales: &many,
                ..good
            },
            BuildError::FeatureCount { d: 17 },
        ),
        (
            QuantizedProjection {
                scales: &[],
                ..good
            },
            BuildError::FeatureCount { d: 0 },
        ),
        (
            QuantizedProjection { w: &[0.0], ..good },
            BuildError::Length,
        ),
        (
            QuantizedProjection {
                codes: Codes::Dense(&codes[1..]),
                ..good
            },
            BuildError::Length,
        ),
        (
            QuantizedProjection {
                scales: &[1.0, 0.0],
                ..good
            },
            BuildError::ProjectionScale { feature: 1 },
        ),
        (
            QuantizedProjection { gamma: 1.0, ..good },
            BuildError::ProjectionParameter,
        ),
        (
            QuantizedProjection {
                mu_e: &[f32::INFINITY, 0.0],
                ..good
            },
            BuildError::ProjectionParameter,
        ),
        (
            QuantizedProjection {
                sqrt_ev: Some(&[1.0, -1.0]),
                ..good
            },
            BuildError::ProjectionParameter,
        ),
        (
            QuantizedProjection {
                codes: Codes::Sparse {
                    pairs: &[5, 5],
                    values: &[1, 1, 1, 1],
                },
                ..good
            },
            BuildError::PairIndex { position: 1 },
        ),
        (
            QuantizedProjection {
                codes: Codes::Sparse {
                    pairs: &[25_000],
                    values: &[1, 1],
                },
                ..good
            },
            BuildError::PairIndex { position: 0 },
        ),
        (
            QuantizedProjection {
                codes: Codes::Sparse {
                    pairs: &[1],
                    values: &[-128, 1],
                },
                ..good
            },
            BuildError::QuantizedValue,
        ),
    ];
    for (p, want) in bad {
        assert_eq!(try_build(base.projection(p), &mut buf), Err(want));
        assert!(!want.to_string().is_empty());
    }
    let values = vec![0i16; PAIRS];
    assert_eq!(
        try_build(
            base.reward(QuantizedReward {
                scale: f32::NAN,
                values: &values
            }),
            &mut buf
        ),
        Err(BuildError::RewardScale)
    );
    assert_eq!(
        try_build(
            base.reward(QuantizedReward {
                scale: 1.0,
                values: &values[1..]
            }),
            &mut buf
        ),
        Err(BuildError::Length)
    );
}

#[test]
fn sparse_is_chosen_exactly_when_smaller() {
    let policy = PackedPolicy::from_policy(&Style::MA);
    for (d, rows) in [
        (1usize, 8_333usize),
        (1, 8_334),
        (11, 21_153),
        (11, 21_154),
        (16, 22_222),
        (16, 22_223),
    ] {
        let mut codes = vec![0i8; PAIRS * d];
        for row in codes.chunks_exact_mut(d).take(rows) {
            row[0] = 1;
        }
        let scales = vec![1.0f32; d];
        let zeros = vec![0.0f32; d];
        let bytes = build(&ImageBuilder::new(&policy).projection(QuantizedProjection {
            gamma: 0.5,
            scales: &scales,
            mu_e: &zeros,
            centre: &zeros,
            w: &zeros,
            sqrt_ev: None,
            codes: Codes::Dense(&codes),
        }));
        let p = validate(&bytes).unwrap().projection().unwrap();
        assert_eq!(
            p.is_sparse(),
            rows * (2 + d) < PAIRS * d,
            "d {d} rows {rows}"
        );
        assert_eq!(p.stored_pairs(), if p.is_sparse() { rows } else { PAIRS });
    }
}

/// The hex dump between the markers of `core/IMAGE.md`.
fn spec_example_bytes() -> Vec<u8> {
    let doc = include_str!("../../IMAGE.md");
    let start = doc
        .find("<!-- example-image:begin -->")
        .expect("begin marker");
    let end = doc.find("<!-- example-image:end -->").expect("end marker");
    let mut bytes = Vec::new();
    for line in doc[start..end].lines() {
        let mut words = line.split_whitespace();
        let Some(offset) = words.next() else { continue };
        let Ok(offset) = usize::from_str_radix(offset, 16) else {
            continue;
        };
        assert_eq!(offset, bytes.len(), "offset column of line `{line}`");
        bytes.extend(words.map(|w| u8::from_str_radix(w, 16).expect("hex byte")));
    }
    bytes
}

/// The example dump in the spec's format, to paste into IMAGE.md when the format changes.
fn hex_dump(bytes: &[u8]) -> std::string::String {
    let mut out = std::string::String::new();
    for (i, row) in bytes.chunks(16).enumerate() {
        out.push_str(&std::format!("{:04x} ", i * 16));
        for b in row {
            out.push_str(&std::format!(" {b:02x}"));
        }
        out.push('\n');
    }
    out
}

#[test]
fn the_spec_example_bytes_decode_as_documented() {
    let built = example();
    let spec = spec_example_bytes();
    assert!(
        spec == built,
        "core/IMAGE.md's example differs from write_example_image; the current bytes:\n{}",
        hex_dump(&built)
    );
    assert!(
        include_bytes!("../../testdata/example.hwi")[..] == built[..],
        "core/testdata/example.hwi differs from write_example_image"
    );
    let image = validate(&spec).unwrap();
    assert_eq!(image.payload_header().version(), 2);
    assert_eq!(image.version(), ImageVersion::new(1, 2, 3, 4));
    assert_eq!(image.header().image_len() as usize, EXAMPLE_IMAGE_LEN);
    assert_eq!(image.sequence(), 1);
    assert_eq!(image.security_counter(), 1);
    assert_eq!(image.hash(), &sha256(&spec[..hashed_len(&spec)]));
    assert_eq!(image.signature()[..], spec[spec.len() - 64..]);
    assert_eq!(image.style_name(), "LM3");
    assert_eq!(image.fingerprint()[31], 31);
    assert!(State::all().all(|s| image.action(s) == Style::LM3.action(s)));
    let p = image.projection().unwrap();
    assert_eq!(
        (p.features(), p.is_sparse(), p.stored_pairs()),
        (2, true, 3)
    );
    assert!(p.importance());
    assert_eq!(p.gamma(), 0.99);
    let (s, a) = pair_from_index(14_997).unwrap();
    assert_eq!(&p.quantized(s, a)[..2], &[32, 127]);
    assert_eq!(&p.phi(s, a)[..2], &[0.25, 0.49609375]);
    // R = w1 sqrt(ev1) phi1 + w2 sqrt(ev2) phi2 = 1*2*0.25 - 0.5*0.5*0.49609375.
    assert!((p.reward(s, a) - 0.375_976_56).abs() < 1e-6);
    assert!(image.reward().is_none());
    assert_eq!(image.crc(), crc32(&spec));
    // The spec's offsets table, spot-checked.
    assert_eq!(&spec[0..4], &[0x3d, 0xb8, 0xf3, 0x96]);
    assert_eq!(&spec[HEADER_LEN..HEADER_LEN + 4], b"HWIR");
    let style = HEADER_LEN + layout::STYLE;
    assert_eq!(&spec[style..style + 4], b"LM3\0");
    let sections: Vec<_> = image
        .sections()
        .map(|s| (s.kind(), s.encoding(), s.offset(), s.len()))
        .collect();
    assert_eq!(
        sections,
        [
            (SectionKind::Policy, 0, 100, 1_500),
            (SectionKind::Projection, 1, 1_600, 64),
        ]
    );
}

/// Images that MCUboot's `imgtool sign` (2.5.0) made from the example's payload, with the
/// example key as PKCS#8 PEM (`core/testdata/example.pem`): `imgtool sign --key
/// example.pem --header-size 0x20 --pad-header --align 4 --version 1.2.3+9
/// --security-counter 5 --slot-size 0x6f000 payload.bin imgtool-signed.hwi`, and the same
/// without `--security-counter`. `.ci/mcuboot.sh` repeats this with a fresh key.
#[test]
fn images_signed_by_imgtool_validate_and_keep_the_payload() {
    let signed = include_bytes!("../../testdata/imgtool-signed.hwi");
    let key = parse_public_key_pem(include_bytes!("../../testdata/example.pub.pem")).unwrap();
    assert_eq!(key, example_public_key());
    let image = ValidImage::validate(signed, &key).unwrap();
    assert_eq!(image.version(), ImageVersion::new(1, 2, 3, 9));
    assert_eq!((image.sequence(), image.security_counter()), (5, 5));
    // imgtool verify prints this digest for the file.
    let digest = "09a3b9b263c6157ad4dce5df7708824951655dac875dd901c6cdabdb39e1e153";
    let hex: std::string::String = image
        .hash()
        .iter()
        .map(|b| std::format!("{b:02x}"))
        .collect();
    assert_eq!(hex, digest);
    let example = example();
    assert_eq!(image.payload(), validate(&example).unwrap().payload());
    assert_eq!(image.style_name(), "LM3");
    let other = SigningKey::from_bytes(&[1; 32]).verifying_key();
    assert_eq!(
        ValidImage::validate(signed, &other).unwrap_err(),
        ImageError::KeyHash
    );
    let mut tampered = signed.to_vec();
    tampered[HEADER_LEN + PAYLOAD_HEADER_LEN + 5] ^= 1;
    assert_eq!(validate(&tampered).unwrap_err(), ImageError::Hash);
    let unprotected = include_bytes!("../../testdata/imgtool-no-security-counter.hwi");
    assert_eq!(
        validate(unprotected).unwrap_err(),
        ImageError::MissingTlv { kind: TLV_SEC_CNT }
    );
}

#[test]
fn pem_keys_of_imgtool_and_of_the_example_parse() {
    let secret = parse_secret_key_pem(include_bytes!("../../testdata/example.pem")).unwrap();
    assert_eq!(secret.to_bytes(), EXAMPLE_SECRET_KEY);
    let made = parse_secret_key_pem(include_bytes!("../../testdata/imgtool-key.pem")).unwrap();
    let public =
        parse_public_key_pem(include_bytes!("../../testdata/imgtool-key.pub.pem")).unwrap();
    assert_eq!(made.verifying_key(), public);
    // The DER imgtool hashes for KEYHASH: RFC 8410's SubjectPublicKeyInfo.
    let der = public_key_der(&example_public_key());
    assert_eq!(
        der[..12],
        [
            0x30, 0x2a, 0x30, 0x05, 0x06, 0x03, 0x2b, 0x65, 0x70, 0x03, 0x21, 0x00
        ]
    );
    assert_eq!(&der[12..], example_public_key().as_bytes());
    // imgtool dumpinfo shows this KEYHASH for the example image.
    assert_eq!(
        key_hash(&example_public_key())[..4],
        [0x06, 0xe3, 0xfd, 0x8f]
    );
}

#[test]
fn pem_key_parsing_names_each_wrong_input() {
    let public = include_bytes!("../../testdata/example.pub.pem");
    let secret = include_bytes!("../../testdata/example.pem");
    assert_eq!(parse_public_key_pem(secret), Err(KeyError::SecretKey));
    assert_eq!(
        parse_secret_key_pem(public).unwrap_err(),
        KeyError::PublicKey
    );
    let hex = b"d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a\n";
    assert_eq!(parse_public_key_pem(hex), Err(KeyError::NotPem));
    assert_eq!(parse_public_key_pem(b""), Err(KeyError::NotPem));
    let encrypted =
        b"-----BEGIN ENCRYPTED PRIVATE KEY-----\nMAA=\n-----END ENCRYPTED PRIVATE KEY-----\n";
    assert_eq!(
        parse_secret_key_pem(encrypted).unwrap_err(),
        KeyError::Encrypted
    );
    let cert = b"-----BEGIN CERTIFICATE-----\nMAA=\n-----END CERTIFICATE-----\n";
    assert_eq!(parse_public_key_pem(cert), Err(KeyError::Label));
    // A P-256 public key (from `imgtool keygen -t ecdsa-p256`): PEM, but not Ed25519.
    let p256 = b"-----BEGIN PUBLIC KEY-----\n\
        MFkwEwYHKoZIzj0CAQYIKoZIzj0DAQcDQgAE7UTtSYHXzffbs5bzCXUQXUdSVU6e\n\
        gKq5kzaLQJRvfIr1L6K4yr/PMNRq4nRK2Iq5wRn64+UHLvyKCLw0iebWmA==\n\
        -----END PUBLIC KEY-----\n";
    assert_eq!(parse_public_key_pem(p256), Err(KeyError::NotEd25519));
    let mut damaged = public.to_vec();
    damaged[30] = b'*';
    assert_eq!(parse_public_key_pem(&damaged), Err(KeyError::NotPem));
    assert_eq!(parse_public_key_pem(&[b' '; 2_000]), Err(KeyError::TooLong));
    // The identity point is a weak key: no signature verifies against it strictly.
    let mut weak = [0u8; 32];
    weak[0] = 1;
    let der = public_key_der(&PublicKey::from_bytes(&weak).unwrap());
    let b64 = "MCowBQYDK2VwAyEAAQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA=";
    let pem = std::format!("-----BEGIN PUBLIC KEY-----\n{b64}\n-----END PUBLIC KEY-----\n");
    assert_eq!(der[12], 1);
    assert_eq!(parse_public_key_pem(pem.as_bytes()), Err(KeyError::Weak));
    for e in [KeyError::NotPem, KeyError::SecretKey, KeyError::Weak] {
        assert!(!e.to_string().is_empty());
    }
}

#[test]
fn image_versions_parse_strictly() {
    assert_eq!(
        ImageVersion::parse("1.2.3+4"),
        Some(ImageVersion::new(1, 2, 3, 4))
    );
    assert_eq!(
        ImageVersion::parse("1"),
        Some(ImageVersion::new(1, 0, 0, 0))
    );
    assert_eq!(
        ImageVersion::parse("255.255.65535+4294967295"),
        Some(ImageVersion::new(255, 255, 65_535, u32::MAX))
    );
    for bad in [
        "",
        "+1",
        "1.+2",
        "1.2.3.4",
        "256.0.0",
        "1.2.65536",
        "1.2.3+",
        "1.2.3+4294967296",
        " 1",
        "-1",
        "1.2.+3",
        "a.b.c",
    ] {
        assert_eq!(ImageVersion::parse(bad), None, "{bad:?}");
    }
    assert!(ImageVersion::new(1, 2, 3, 0) < ImageVersion::new(1, 10, 0, 0));
}
