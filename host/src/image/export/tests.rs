//! Tests of the image export.

use super::*;
use hwirl_core::highway::{TrafficModel, pair_from_index, pair_index};
use hwirl_core::image::{EXAMPLE_SECRET_KEY, ValidImage, example_public_key};
use hwirl_core::projection::StyleTracker;
use hwirl_core::simulator::{Rng, Simulator};
use hwirl_core::style::{Policy, Style};

fn key() -> SigningKey {
    SigningKey::from_bytes(&EXAMPLE_SECRET_KEY)
}

/// A synthetic projection like PCA's: d = 11 unit-norm columns, non-zero on a few
/// thousand random pairs (those "visited by some demonstration"), eigenvalues
/// decreasing.
fn synthetic(seed: u64, importance: bool) -> ProjectionData {
    let d = 11;
    let mut rng = Rng::new(seed);
    let mut pairs: Vec<usize> = (0..PAIRS).filter(|_| rng.below(100) < 12).collect();
    pairs.dedup();
    let mut values: Vec<f64> = (0..pairs.len() * d)
        .map(|_| rng.next_f64() * 2.0 - 1.0)
        .collect();
    for i in 0..d {
        let norm: f64 = (0..pairs.len())
            .map(|k| values[k * d + i].powi(2))
            .sum::<f64>()
            .sqrt();
        for k in 0..pairs.len() {
            values[k * d + i] /= norm;
        }
    }
    let ev: Vec<f64> = (0..d).map(|i| 0.5f64.powi(i as i32)).collect();
    let vec_d = |rng: &mut Rng, s: f64| {
        (0..d)
            .map(|_| (rng.next_f64() - 0.5) * s)
            .collect::<Vec<_>>()
    };
    ProjectionData {
        d,
        mu_e: vec_d(&mut rng, 0.02),
        centre: vec_d(&mut rng, 0.02),
        w: vec_d(&mut rng, 2.0),
        e: FeatureMatrix::Sparse { pairs, values },
        ev,
        importance,
        gamma: 0.99,
    }
}

fn dense_phi(p: &ProjectionData) -> Vec<f64> {
    let mut dense = vec![0.0; PAIRS * p.d];
    for (pair, row) in p.rows() {
        dense[pair * p.d..(pair + 1) * p.d].copy_from_slice(row);
    }
    dense
}

#[test]
fn synthetic_projection_exports_validates_and_stays_within_the_quantization_bound() {
    for importance in [false, true] {
        let data = synthetic(17, importance);
        let policy = TabularPolicy::from_policy(&Style::LM3);
        let reward: Vec<f64> = {
            let phi = dense_phi(&data);
            (0..PAIRS)
                .map(|p| {
                    (0..data.d)
                        .map(|i| {
                            let s = if importance { data.ev[i].sqrt() } else { 1.0 };
                            data.w[i] * s * phi[p * data.d + i]
                        })
                        .sum()
                })
                .collect()
        };
        let origin = RewardOrigin {
            discount: 0.99,
            form: hwirl_core::projection::RewardForm::Linear,
        };
        let input = ExportInput {
            projection: Some(&data),
            // With the importance rating the reward goes with its discount and form.
            reward: Some(RewardData {
                values: &reward,
                origin: importance.then_some(origin),
            }),
            fingerprint: fingerprint(b"synthetic"),
            traffic: Some(TrafficModel::DEFAULT),
            ..ExportInput::policy_only(&policy, "LM3-synthetic", 9)
        };
        let exported = build_image(&input, &key()).unwrap();
        let image = ValidImage::validate(&exported.bytes, &example_public_key()).unwrap();
        assert_eq!(image.style_name(), "LM3-synthetic");
        let stored = image.training_traffic().unwrap().lanes();
        for (s, t) in stored.iter().zip(TrafficModel::DEFAULT.lanes()) {
            assert_eq!(s.arrival, f64::from(t.arrival as f32));
            assert_eq!(s.closing, f64::from(t.closing as f32));
        }
        assert_eq!(image.fingerprint(), &fingerprint(b"synthetic"));
        assert!(State::all().all(|s| image.action(s) == Style::LM3.action(s)));
        let p = image.projection().unwrap();
        assert_eq!(p.features(), 11);
        assert!(p.is_sparse(), "12% of pairs: sparse is smaller");
        assert_eq!(p.importance(), importance);
        // Per element |phi_q - phi| <= scale / 2, over every pair.
        let phi = dense_phi(&data);
        let scales = p.scales();
        for pair in 0..PAIRS {
            let (s, a) = pair_from_index(pair).unwrap();
            let q = p.phi(s, a);
            for i in 0..11 {
                let err = (f64::from(q[i]) - phi[pair * 11 + i]).abs();
                let half = f64::from(scales[i]) / 2.0;
                assert!(
                    err <= half * (1.0 + 1e-6),
                    "pair {pair} feature {i}: {err} > {half}"
                );
            }
        }
        for f in &exported.quantization.features {
            assert!(f.max_error <= f.bound * (1.0 + 1e-12));
            assert!(f.max_error > 0.0);
        }
        // The reward section within its bound, and the projection's fixed-point reward
        // within the bound its quantization allows.
        let r = image.reward().unwrap();
        assert_eq!(r.origin(), importance.then_some(origin));
        let rq = exported.quantization.reward.unwrap();
        assert!(rq.max_error <= rq.bound * (1.0 + 1e-12));
        let sw = p.feature_weights();
        let bound_from_phi: f64 = (0..11)
            .map(|i| (f64::from(p.w()[i]) * f64::from(sw[i])).abs() * f64::from(scales[i]) / 2.0)
            .sum();
        for pair in (0..PAIRS).step_by(3) {
            let (s, a) = pair_from_index(pair).unwrap();
            assert!((f64::from(r.reward(s, a)) - reward[pair]).abs() <= rq.bound * 1.001);
            let from_phi = f64::from(p.reward(s, a));
            assert!((from_phi - reward[pair]).abs() <= bound_from_phi * 1.001 + 1e-6);
        }
    }
}

/// The firmware's fixed-point style deviation against the host's float computation
/// with the unquantized E, along a drive. Tolerance: the quantization error of the
/// mean feature vector is at most scale_i / 2 per feature, so the distance differs by at
/// most || s (.) scale / 2 || (plus f32 rounding).
#[test]
fn style_deviation_agrees_with_the_float_computation() {
    for importance in [false, true] {
        let data = synthetic(23, importance);
        let policy = TabularPolicy::from_policy(&Style::MM1);
        let input = ExportInput {
            projection: Some(&data),
            ..ExportInput::policy_only(&policy, "MM1", 1)
        };
        let exported = build_image(&input, &key()).unwrap();
        let image = ValidImage::validate(&exported.bytes, &example_public_key()).unwrap();
        let p = image.projection().unwrap();
        let phi = dense_phi(&data);
        let d = data.d;
        let mut tracker = StyleTracker::new(&p);
        let mut sim = Simulator::new(TrafficModel::DEFAULT, 5);
        let g = f64::from(p.gamma());
        let (mut m, mut norm) = (vec![0.0f64; d], 0.0f64);
        let mut noise = Rng::new(2);
        for _ in 0..3_000 {
            let s = sim.state();
            // A mixed drive so the features vary.
            let a = if noise.below(4) == 0 {
                Action::from_index(noise.below(5) as u8).unwrap()
            } else {
                image.action(s)
            };
            tracker.record(&p, s, a);
            let pair = pair_index(s, a);
            for i in 0..d {
                m[i] = g * m[i] + phi[pair * d + i];
            }
            norm = g * norm + 1.0;
            sim.step(a);
        }
        let weights: Vec<f64> = (0..d)
            .map(|i| if importance { data.ev[i].sqrt() } else { 1.0 })
            .collect();
        let host: f64 = (0..d)
            .map(|i| (weights[i] * (m[i] / norm - data.centre[i] - data.mu_e[i])).powi(2))
            .sum::<f64>()
            .sqrt();
        let firmware = f64::from(tracker.deviation(&p).unwrap());
        let tolerance: f64 = (0..d)
            .map(|i| (weights[i] * f64::from(p.scales()[i]) / 2.0).powi(2))
            .sum::<f64>()
            .sqrt()
            + 1e-5 * (1.0 + host);
        assert!(
            (firmware - host).abs() <= tolerance,
            "firmware {firmware} host {host} tolerance {tolerance}"
        );
        assert!(host > 0.0);
    }
}

#[test]
fn dense_input_and_eigenvector_columns_give_the_same_image() {
    let data = synthetic(3, true);
    let phi = dense_phi(&data);
    let columns: Vec<Vec<f64>> = (0..data.d)
        .map(|i| (0..PAIRS).map(|p| phi[p * data.d + i]).collect())
        .collect();
    let dense = ProjectionData {
        e: ProjectionData::dense_from_eigenvectors(&columns).unwrap(),
        ..data.clone()
    };
    assert_eq!(dense.e, FeatureMatrix::Dense(phi));
    let policy = TabularPolicy::from_policy(&Style::RN);
    let a = build_image(
        &ExportInput {
            projection: Some(&data),
            ..ExportInput::policy_only(&policy, "RN", 1)
        },
        &key(),
    )
    .unwrap();
    let b = build_image(
        &ExportInput {
            projection: Some(&dense),
            ..ExportInput::policy_only(&policy, "RN", 1)
        },
        &key(),
    )
    .unwrap();
    assert_eq!(a, b);
}

#[test]
fn bad_projection_data_is_refused_with_the_reason() {
    let policy = TabularPolicy::from_policy(&Style::RN);
    let good = synthetic(1, true);
    let attempt = |p: &ProjectionData| {
        build_image(
            &ExportInput {
                projection: Some(p),
                ..ExportInput::policy_only(&policy, "RN", 1)
            },
            &key(),
        )
        .unwrap_err()
        .to_string()
    };
    let cases: Vec<(ProjectionData, &str)> = vec![
        (
            ProjectionData {
                d: 17,
                ..good.clone()
            },
            "d = 17 abstract features, expected 1..=16",
        ),
        (
            ProjectionData {
                w: vec![0.0; 3],
                ..good.clone()
            },
            "w has 3 values, expected d = 11",
        ),
        (
            ProjectionData {
                mu_e: {
                    let mut v = good.mu_e.clone();
                    v[2] = f64::NAN;
                    v
                },
                ..good.clone()
            },
            "mu_e[2] = NaN is not finite",
        ),
        (
            ProjectionData {
                ev: {
                    let mut v = good.ev.clone();
                    v[0] = -1.0;
                    v
                },
                ..good.clone()
            },
            "eigenvalue ev[0] = -1 is negative",
        ),
        (
            ProjectionData {
                gamma: 1.0,
                ..good.clone()
            },
            "gamma = 1 is not in (0, 1)",
        ),
        (
            ProjectionData {
                e: FeatureMatrix::Dense(vec![0.0; 10]),
                ..good.clone()
            },
            "dense E has 10 values, expected 25000 x 11",
        ),
        (
            ProjectionData {
                e: FeatureMatrix::Sparse {
                    pairs: vec![4, 4],
                    values: vec![0.0; 22],
                },
                ..good.clone()
            },
            "pair 4 at position 1 is not increasing",
        ),
        (
            ProjectionData {
                e: FeatureMatrix::Sparse {
                    pairs: vec![1],
                    values: vec![f64::INFINITY; 11],
                },
                ..good.clone()
            },
            "cannot quantize abstract feature 0",
        ),
    ];
    for (p, want) in cases {
        let got = attempt(&p);
        assert!(got.contains(want), "got `{got}`, want `{want}`");
    }
    let short = vec![0.0; 10];
    let err = build_image(
        &ExportInput {
            reward: Some(RewardData::values(&short)),
            ..ExportInput::policy_only(&policy, "RN", 1)
        },
        &key(),
    )
    .unwrap_err();
    assert!(matches!(err, ExportError::Reward(10)), "{err:?}");
    assert_eq!(
        err.to_string(),
        "reward: 10 values, expected one per pair (25000)"
    );
    let err = build_image(&ExportInput::policy_only(&policy, "", 1), &key()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "cannot build the image: style name must be 1..=16 printable ASCII characters"
    );
}

/// The projection errors hold the values that are wrong, and print as before.
#[test]
fn projection_errors_are_typed() {
    let policy = TabularPolicy::from_policy(&Style::RN);
    let good = synthetic(1, true);
    let attempt = |p: &ProjectionData| match build_image(
        &ExportInput {
            projection: Some(p),
            ..ExportInput::policy_only(&policy, "RN", 1)
        },
        &key(),
    ) {
        Err(ExportError::Projection(e)) => e,
        other => panic!("{other:?}"),
    };
    let e = attempt(&ProjectionData {
        w: vec![0.0; 3],
        ..good.clone()
    });
    assert_eq!(
        e,
        ProjectionError::Length {
            name: "w",
            found: 3,
            d: 11
        }
    );
    assert_eq!(e.to_string(), "w has 3 values, expected d = 11");
    let e = attempt(&ProjectionData {
        gamma: 1.0 - 1e-9,
        ..good.clone()
    });
    assert!(matches!(e, ProjectionError::GammaNearOne(_)), "{e:?}");
    let e = attempt(&ProjectionData {
        e: FeatureMatrix::Sparse {
            pairs: vec![4, 4],
            values: vec![0.0; 22],
        },
        ..good.clone()
    });
    assert_eq!(
        e,
        ProjectionError::PairOrder {
            pair: 4,
            position: 1
        }
    );
    assert_eq!(
        ExportError::from(e).to_string(),
        "projection data: sparse E: pair 4 at position 1 is not increasing below 25000"
    );
    let e = attempt(&ProjectionData {
        w: {
            let mut w = good.w.clone();
            w[1] = 1e300;
            w
        },
        ..good.clone()
    });
    assert_eq!(
        e,
        ProjectionError::F32 {
            name: "w",
            index: 1,
            value: 1e300
        }
    );
    assert_eq!(
        e.to_string(),
        format!("w[1] = {} does not fit an f32", 1e300)
    );
    let e = ProjectionData::dense_from_eigenvectors(&[vec![0.0; 3]]).unwrap_err();
    assert!(
        matches!(
            e,
            ExportError::Projection(ProjectionError::Components {
                eigenvector: 0,
                found: 3
            })
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "projection data: eigenvector 0 has 3 components, expected 25000"
    );
}

#[test]
fn export_writes_atomically_and_a_failed_export_leaves_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lm3.hwi");
    let policy = TabularPolicy::from_policy(&Style::LM3);
    let first = export_image(&path, &ExportInput::policy_only(&policy, "LM3", 1), &key()).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), first.bytes);
    assert!(
        export_image(
            &path,
            &ExportInput::policy_only(&policy, "bad\u{7f}", 2),
            &key()
        )
        .is_err()
    );
    assert_eq!(std::fs::read(&path).unwrap(), first.bytes);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

use hwirl_core::highway::State;
