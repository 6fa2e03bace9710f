//! Tests of the training traffic a policy section carries (encoding 1): its bytes, its
//! checks, and images without it.

use super::test_support::{key, reseal, validate};
use super::*;
use crate::highway::{LaneTraffic, TrafficModel};
use crate::style::Style;
use crate::table::PackedPolicy;
use std::vec;
use std::vec::Vec;

fn dense() -> TrafficModel {
    let lanes = [(0.4, 0.39), (0.6, 0.65), (0.8, 0.91)]
        .map(|(arrival, closing)| LaneTraffic { arrival, closing });
    TrafficModel::new(lanes).unwrap()
}

fn image(traffic: Option<TrafficModel>) -> Vec<u8> {
    let policy = PackedPolicy::from_policy(&Style::MN);
    let mut builder = ImageBuilder::new(&policy).style("MN");
    if let Some(t) = traffic {
        builder = builder.traffic(t);
    }
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let n = builder.write_signed(&mut buf, &key()).unwrap();
    buf.truncate(n);
    buf
}

#[test]
fn the_training_traffic_is_six_f32_after_the_policy_groups() {
    let bytes = image(Some(dense()));
    assert_eq!(bytes.len(), POLICY_IMAGE_LEN + TRAFFIC_LEN);
    let entry = HEADER_LEN + 64;
    // Kind 1, encoding 1, length 1,524.
    assert_eq!(&bytes[entry..entry + 2], &[1, 1]);
    assert_eq!(
        u32::from_le_bytes(bytes[entry + 8..entry + 12].try_into().unwrap()),
        1_524
    );
    let at = HEADER_LEN + PAYLOAD_HEADER_LEN + 1_500;
    let floats: Vec<f32> = bytes[at..at + 24]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(floats, [0.4, 0.39, 0.6, 0.65, 0.8, 0.91]);
    let image = validate(&bytes).unwrap();
    let got = image.training_traffic().unwrap();
    for (g, w) in got.lanes().iter().zip(dense().lanes()) {
        assert_eq!(g.arrival, f64::from(w.arrival as f32));
        assert_eq!(g.closing, f64::from(w.closing as f32));
    }
    assert_eq!(image.prior_traffic(), got);
}

#[test]
fn an_image_without_training_traffic_validates_with_the_default_as_its_prior() {
    let bytes = image(None);
    assert_eq!(bytes.len(), POLICY_IMAGE_LEN);
    let image = validate(&bytes).unwrap();
    assert_eq!(image.training_traffic(), None);
    assert_eq!(image.prior_traffic(), TrafficModel::DEFAULT);
    // The example image of core/IMAGE.md (payload as before this encoding) still reads.
    let mut buf = vec![0u8; EXAMPLE_IMAGE_LEN];
    write_example_image(&mut buf).unwrap();
    assert_eq!(validate(&buf).unwrap().training_traffic(), None);
}

#[test]
fn a_training_probability_outside_0_1_is_refused_with_its_lane() {
    let good = image(Some(dense()));
    let at = HEADER_LEN + PAYLOAD_HEADER_LEN + 1_500;
    for (float, value, lane) in [
        (0, 0.0f32, 1),
        (1, 1.5, 1),
        (2, -0.1, 2),
        (3, f32::NAN, 2),
        (4, f32::INFINITY, 3),
    ] {
        let mut b = good.clone();
        let o = at + 4 * float;
        b[o..o + 4].copy_from_slice(&value.to_le_bytes());
        reseal(&mut b);
        let want = ImageError::TrainingTraffic { lane };
        assert_eq!(validate(&b).unwrap_err(), want, "float {float} = {value}");
    }
    // A subnormal and exactly 1 are in (0, 1]: accepted.
    let mut b = good.clone();
    b[at + 20..at + 24].copy_from_slice(&(f32::MIN_POSITIVE / 2.0).to_le_bytes());
    b[at..at + 4].copy_from_slice(&1.0f32.to_le_bytes());
    reseal(&mut b);
    assert!(validate(&b).is_ok());
    // Encoding 1 with the length of encoding 0 (and the reverse) is out of bounds.
    let mut b = image(None);
    b[HEADER_LEN + 65] = 1;
    reseal(&mut b);
    assert_eq!(
        validate(&b).unwrap_err(),
        ImageError::SectionBounds { kind: 1 }
    );
    let mut b = good.clone();
    b[HEADER_LEN + 65] = 0;
    reseal(&mut b);
    assert_eq!(
        validate(&b).unwrap_err(),
        ImageError::SectionBounds { kind: 1 }
    );
    // An unknown policy encoding is a bad table.
    let mut b = good;
    b[HEADER_LEN + 65] = 2;
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::SectionTable);
}

#[test]
fn the_builder_refuses_a_traffic_an_f32_cannot_carry() {
    let lanes = [1e-50, 0.5, 0.5].map(|arrival| LaneTraffic {
        arrival,
        closing: 0.5,
    });
    let t = TrafficModel::new(lanes).unwrap();
    let policy = PackedPolicy::from_policy(&Style::MN);
    let builder = ImageBuilder::new(&policy).traffic(t);
    assert_eq!(builder.encoded_len(), Err(BuildError::TrainingTraffic));
}
