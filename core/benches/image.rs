//! What a vehicle pays per control step and at boot: policy lookup, style tracking and
//! image validation (SHA-256, key hash, Ed25519 `verify_strict` of the hash, contents).
//!
//! `cargo bench -p hwirl-core --bench image`; the figures are recorded in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hwirl_core::highway::{Action, PAIRS, STATES, State};
use hwirl_core::image::{
    Codes, EXAMPLE_IMAGE_LEN, ImageBuilder, MAX_IMAGE_LEN, QuantizedProjection, QuantizedReward,
    SigningKey, ValidImage, example_public_key, write_example_image,
};
use hwirl_core::projection::{RewardForm, RewardOrigin, StyleTracker};
use hwirl_core::simulator::Rng;
use hwirl_core::style::Style;
use hwirl_core::table::PackedPolicy;

/// 4096 random states, so lookups do not always hit the same cache line.
fn states() -> Vec<State> {
    let mut rng = Rng::new(1);
    (0..4096)
        .map(|_| State::from_index(rng.below(STATES as u32) as u16).unwrap())
        .collect()
}

fn lookup(c: &mut Criterion) {
    let policy = PackedPolicy::from_policy(&Style::LM3);
    let key = SigningKey::from_bytes(&[7; 32]);
    let mut buf = vec![0u8; hwirl_core::image::POLICY_IMAGE_LEN];
    ImageBuilder::new(&policy)
        .write_signed(&mut buf, &key)
        .unwrap();
    let image = ValidImage::validate(&buf, &key.verifying_key()).unwrap();
    let table = image.policy();
    let states = states();
    let mut g = c.benchmark_group("lookup");
    g.throughput(Throughput::Elements(1));
    let mut i = 0usize;
    g.bench_function("policy_action", |b| {
        b.iter(|| {
            i = (i + 1) & 4095;
            black_box(table.action(black_box(states[i])))
        })
    });
    let mut example = vec![0u8; EXAMPLE_IMAGE_LEN];
    write_example_image(&mut example).unwrap();
    let image = ValidImage::validate(&example, &example_public_key()).unwrap();
    let projection = image.projection().unwrap();
    let mut tracker = StyleTracker::new(&projection);
    let a = Action::ALL[1];
    g.bench_function("style_tracker_record_sparse_d2", |b| {
        b.iter(|| {
            i = (i + 1) & 4095;
            tracker.record(&projection, black_box(states[i]), a);
        })
    });
    g.finish();
}

fn validation(c: &mut Criterion) {
    let key = SigningKey::from_bytes(&[7; 32]);
    let public = key.verifying_key();
    let policy = PackedPolicy::from_policy(&Style::LM3);
    let mut small = vec![0u8; hwirl_core::image::POLICY_IMAGE_LEN];
    ImageBuilder::new(&policy)
        .style("LM3")
        .write_signed(&mut small, &key)
        .unwrap();
    // The largest image: the training traffic, a dense projection with d = 16 and
    // importance rating, and a reward with its discount and form.
    let codes: Vec<i8> = (0..PAIRS * 16).map(|i| (i % 255) as i8 / 2).collect();
    let ones = [1.0f32; 16];
    let reward = vec![5i16; PAIRS];
    let mut large = vec![0u8; MAX_IMAGE_LEN];
    let n = ImageBuilder::new(&policy)
        .traffic(hwirl_core::highway::TrafficModel::DEFAULT)
        .projection(QuantizedProjection {
            gamma: 0.99,
            scales: &ones,
            mu_e: &ones,
            centre: &ones,
            w: &ones,
            sqrt_ev: Some(&ones),
            codes: Codes::Dense(&codes),
        })
        .reward(QuantizedReward {
            scale: 1.0,
            values: &reward,
        })
        .reward_origin(RewardOrigin {
            discount: 0.99,
            form: RewardForm::Linear,
        })
        .write_signed(&mut large, &key)
        .unwrap();
    assert_eq!(n, MAX_IMAGE_LEN);
    let mut g = c.benchmark_group("validate");
    g.bench_function("policy_only_1788_bytes", |b| {
        b.iter(|| ValidImage::validate(black_box(&small), &public).is_ok())
    });
    g.bench_function("largest_452156_bytes", |b| {
        b.iter(|| ValidImage::validate(black_box(&large), &public).is_ok())
    });
    g.finish();
}

criterion_group!(benches, lookup, validation);
criterion_main!(benches);
