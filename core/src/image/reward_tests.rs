//! Tests of the reward section's encoding 1 (the discount and form the reward was learned
//! with): its bytes, the validator's checks of each field, images of encoding 0, and the
//! planner's discount.

use super::test_support::{key, reseal, validate};
use super::*;
use crate::highway::{Action, Lane, State, TrafficModel};
use crate::planner::{DEFAULT_DISCOUNT, PlanBuffers, PlanConfig, PlanReward, PlanStatus, Planner};
use crate::projection::{MAX_DISCOUNT, RewardForm, RewardOrigin};
use crate::style::Style;
use crate::table::PackedPolicy;
use std::vec;
use std::vec::Vec;

/// Codes `0, 1, ..., 999, 0, 1, ...` over the pairs.
fn ramp() -> Vec<i16> {
    (0..PAIRS).map(|p| (p % 1000) as i16).collect()
}

/// A policy-and-reward image of `codes` (scale 1/4), with `origin` when given.
fn image_of(codes: &[i16], origin: Option<RewardOrigin>) -> Vec<u8> {
    let policy = PackedPolicy::from_policy(&Style::MN);
    let mut builder = ImageBuilder::new(&policy)
        .style("MN")
        .reward(QuantizedReward {
            scale: 0.25,
            values: codes,
        });
    if let Some(o) = origin {
        builder = builder.reward_origin(o);
    }
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let n = builder.write_signed(&mut buf, &key()).unwrap();
    buf.truncate(n);
    buf
}

fn learned(discount: f32, form: RewardForm) -> Option<RewardOrigin> {
    Some(RewardOrigin { discount, form })
}

/// Where the reward section starts in an image of [`image_of`] (policy of encoding 0).
const REWARD_AT: usize = HEADER_LEN + PAYLOAD_HEADER_LEN + 1_500;
/// The reward's entry in the section table (the second entry).
const ENTRY_AT: usize = HEADER_LEN + 64 + 12;

#[test]
fn the_reward_origin_is_a_discount_a_form_and_three_zero_bytes_after_the_scale() {
    let codes = ramp();
    let bytes = image_of(&codes, learned(0.99, RewardForm::NonLinear));
    assert_eq!(bytes.len(), POLICY_IMAGE_LEN + REWARD_LEN + 8);
    assert_eq!(REWARD_ORIGIN_SECTION_LEN, 50_012);
    // Kind 3, encoding 1, length 50,012.
    assert_eq!(&bytes[ENTRY_AT..ENTRY_AT + 2], &[3, 1]);
    let len = u32::from_le_bytes(bytes[ENTRY_AT + 8..ENTRY_AT + 12].try_into().unwrap());
    assert_eq!(len, 50_012);
    let s = &bytes[REWARD_AT..];
    assert_eq!(f32::from_le_bytes(s[0..4].try_into().unwrap()), 0.25);
    assert_eq!(f32::from_le_bytes(s[4..8].try_into().unwrap()), 0.99);
    assert_eq!(&s[8..12], &[1, 0, 0, 0]);
    assert_eq!(i16::from_le_bytes([s[12 + 2 * 999], s[13 + 2 * 999]]), 999);
    // Read back: the origin, and the codes where encoding 1 puts them.
    let image = validate(&bytes).unwrap();
    let table = image.reward().unwrap();
    assert_eq!(table.origin(), learned(0.99, RewardForm::NonLinear));
    for p in [0, 1, 999, 1000, 24_999] {
        assert_eq!(table.quantized_pair(p), codes[p], "pair {p}");
    }
    assert_eq!(PlanReward::discount_of(&image), 0.99);
    // The linear form is byte 0.
    let bytes = image_of(&codes, learned(0.5, RewardForm::Linear));
    assert_eq!(bytes[REWARD_AT + 8], 0);
    let image = validate(&bytes).unwrap();
    assert_eq!(
        image.reward().unwrap().origin(),
        learned(0.5, RewardForm::Linear)
    );
}

#[test]
fn a_reward_section_of_encoding_0_still_validates_without_an_origin() {
    let codes = ramp();
    let bytes = image_of(&codes, None);
    assert_eq!(bytes.len(), POLICY_IMAGE_LEN + REWARD_LEN);
    assert_eq!(&bytes[ENTRY_AT..ENTRY_AT + 2], &[3, 0]);
    let image = validate(&bytes).unwrap();
    let table = image.reward().unwrap();
    assert_eq!(table.origin(), None);
    assert_eq!(table.quantized_pair(999), 999);
    // No origin, no projection: the default discount.
    assert_eq!(PlanReward::discount_of(&image), DEFAULT_DISCOUNT);
    // The example reward image (written before encoding 1) reads as before.
    let mut buf = vec![0u8; MAX_IMAGE_LEN];
    let n = write_example_reward_image(&mut buf).unwrap();
    let image = validate(&buf[..n]).unwrap();
    assert_eq!(image.reward().unwrap().origin(), None);
}

#[test]
fn a_reward_discount_outside_0_to_1_minus_2_to_the_minus_20_is_refused() {
    let good = image_of(&ramp(), learned(0.99, RewardForm::Linear));
    let above = f32::from_bits(MAX_DISCOUNT.to_bits() + 1);
    for bad in [0.0f32, -0.5, 1.0, above, f32::NAN, f32::INFINITY] {
        let mut b = good.clone();
        b[REWARD_AT + 4..REWARD_AT + 8].copy_from_slice(&bad.to_le_bytes());
        reseal(&mut b);
        assert_eq!(
            validate(&b).unwrap_err(),
            ImageError::RewardDiscount,
            "{bad}"
        );
    }
    // The bounds themselves: the smallest positive f32 and 1 - 2^-20 are accepted.
    for ok in [f32::from_bits(1), MAX_DISCOUNT] {
        let mut b = good.clone();
        b[REWARD_AT + 4..REWARD_AT + 8].copy_from_slice(&ok.to_le_bytes());
        reseal(&mut b);
        let image = validate(&b).unwrap();
        assert_eq!(image.reward().unwrap().origin().unwrap().discount, ok);
    }
}

#[test]
fn a_reward_form_other_than_linear_or_non_linear_is_refused_with_its_byte() {
    let good = image_of(&ramp(), learned(0.99, RewardForm::Linear));
    for found in [2u8, 7, 0x80, 0xff] {
        let mut b = good.clone();
        b[REWARD_AT + 8] = found;
        reseal(&mut b);
        assert_eq!(validate(&b).unwrap_err(), ImageError::RewardForm { found });
    }
}

#[test]
fn a_non_zero_reserved_byte_after_the_reward_form_is_refused() {
    let good = image_of(&ramp(), learned(0.99, RewardForm::NonLinear));
    for at in 9..12 {
        let mut b = good.clone();
        b[REWARD_AT + at] = 1;
        reseal(&mut b);
        assert_eq!(
            validate(&b).unwrap_err(),
            ImageError::RewardReserved,
            "byte {at}"
        );
    }
}

#[test]
fn the_reward_fields_are_checked_in_order_and_each_encoding_has_its_length() {
    // Scale before discount before form before reserved bytes.
    let good = image_of(&ramp(), learned(0.99, RewardForm::Linear));
    let mut b = good.clone();
    b[REWARD_AT..REWARD_AT + 4].copy_from_slice(&0.0f32.to_le_bytes());
    b[REWARD_AT + 4..REWARD_AT + 8].copy_from_slice(&2.0f32.to_le_bytes());
    b[REWARD_AT + 8] = 9;
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::RewardScale);
    b[REWARD_AT..REWARD_AT + 4].copy_from_slice(&0.25f32.to_le_bytes());
    b[REWARD_AT + 9] = 1;
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::RewardDiscount);
    b[REWARD_AT + 4..REWARD_AT + 8].copy_from_slice(&0.5f32.to_le_bytes());
    reseal(&mut b);
    assert_eq!(
        validate(&b).unwrap_err(),
        ImageError::RewardForm { found: 9 }
    );
    // Encoding 1 with the length of encoding 0, and the reverse: out of bounds.
    let mut b = image_of(&ramp(), None);
    b[ENTRY_AT + 1] = 1;
    reseal(&mut b);
    let bounds = ImageError::SectionBounds { kind: 3 };
    assert_eq!(validate(&b).unwrap_err(), bounds);
    let mut b = good.clone();
    b[ENTRY_AT + 1] = 0;
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), bounds);
    // An unknown reward encoding is a bad table.
    let mut b = good;
    b[ENTRY_AT + 1] = 2;
    reseal(&mut b);
    assert_eq!(validate(&b).unwrap_err(), ImageError::SectionTable);
}

#[test]
fn the_builder_refuses_an_origin_without_a_reward_or_with_a_bad_discount() {
    let policy = PackedPolicy::from_policy(&Style::MN);
    let origin = RewardOrigin {
        discount: 0.99,
        form: RewardForm::Linear,
    };
    let alone = ImageBuilder::new(&policy).reward_origin(origin);
    assert_eq!(alone.encoded_len(), Err(BuildError::RewardOrigin));
    let codes = ramp();
    let reward = QuantizedReward {
        scale: 1.0,
        values: &codes,
    };
    for discount in [0.0, 1.0, f32::NAN] {
        let bad = ImageBuilder::new(&policy)
            .reward(reward)
            .reward_origin(RewardOrigin { discount, ..origin });
        assert_eq!(
            bad.encoded_len(),
            Err(BuildError::RewardDiscount),
            "{discount}"
        );
    }
    let good = ImageBuilder::new(&policy)
        .reward(reward)
        .reward_origin(origin);
    assert_eq!(good.encoded_len(), Ok(POLICY_IMAGE_LEN + 50_012));
}

/// A reward under which the left off-road lane's states keep their lane for 1/2 a step,
/// or pay 200 once to jump to the right off-road lane, which pays 1 a step: worth it only
/// for a discount above about 0.995 (`(gamma - 1/2) / (1 - gamma) > 200`). Every other
/// action of those lanes costs 300.
fn patience_codes() -> Vec<i16> {
    let code = |r: f64| (r * 32_767.0 / 300.0).round() as i16;
    (0..PAIRS)
        .map(|pair| {
            let lane = (pair / 5) / 1000;
            let a = pair % 5;
            match (lane, a) {
                (0, 0) => code(0.5),
                (0, 4) => code(-200.0),
                (4, 4) => code(1.0),
                (0 | 4, _) => code(-300.0),
                _ => 0,
            }
        })
        .collect()
}

/// The action the planner takes in the left off-road lane (a car-free road) for the
/// image's reward at the image's discount.
fn planned_off_road_action(bytes: &[u8]) -> Action {
    let image = validate(bytes).unwrap();
    let reward = PlanReward::of(&image).unwrap();
    let gamma = PlanReward::discount_of(&image);
    let config = PlanConfig::default();
    let mut planner = Planner::new(&reward, gamma, &TrafficModel::DEFAULT, config).unwrap();
    let mut buffers = PlanBuffers::new();
    let report = loop {
        if let PlanStatus::Done(r) = planner.step(&reward, &mut buffers, 5_000).unwrap() {
            break r;
        }
    };
    assert!(report.converged(), "{report:?}");
    let s = State::new(Lane::OffRoadLeft, [9, 9, 9]).unwrap();
    buffers.policy().unwrap().action(s)
}

#[test]
fn the_planner_plans_a_reward_at_the_discount_its_section_records() {
    let codes = patience_codes();
    let patient = image_of(&codes, learned(0.999, RewardForm::NonLinear));
    let impatient = image_of(&codes, learned(0.99, RewardForm::NonLinear));
    let older = image_of(&codes, None);
    let stay = Action::ALL[0];
    let jump = Action::ALL[4];
    assert_eq!(planned_off_road_action(&patient), jump);
    // Planned at 0.999 (the default) this image would jump: it must not.
    assert_eq!(planned_off_road_action(&impatient), stay);
    assert_eq!(planned_off_road_action(&older), jump);
}
