//! Tests of the traffic estimator: the posterior's arithmetic, convergence to the traffic
//! driven in, no re-plan in the planned traffic, a re-plan after a shift, totality.

use super::*;
use crate::highway::{Action, Lane, STATES};
use crate::simulator::Simulator;
use proptest::prelude::*;

fn dense() -> TrafficModel {
    let lanes = [(0.4, 0.39), (0.6, 0.65), (0.8, 0.91)]
        .map(|(arrival, closing)| LaneTraffic { arrival, closing });
    TrafficModel::new(lanes).unwrap()
}

/// Drive `steps` steps in the off-road lane 0 (no collisions, every lane observed) of
/// `traffic`, feeding the estimator; returns the first step at which the estimate left
/// the band around `planned`, if any.
fn drive(
    e: &mut TrafficEstimator,
    traffic: TrafficModel,
    planned: &TrafficModel,
    seed: u64,
    steps: u32,
) -> Option<u32> {
    let mut sim = Simulator::new(traffic, seed);
    let mut first = None;
    for step in 0..steps {
        e.observe(sim.state());
        if first.is_none() && e.leaves_band(planned) {
            first = Some(step);
        }
        sim.step(Action::steer_to(Lane::OffRoadLeft));
    }
    first
}

#[test]
fn the_estimate_is_the_beta_posterior_mean() {
    let mut e = TrafficEstimator::new(TrafficModel::DEFAULT, EstimatorConfig::default()).unwrap();
    // Lane 3: 9 -> 9 -> 8 (two arrival trials, one arrival), 8 -> 8 -> 7 (two closing
    // trials, one closing); lanes 1 and 2 stay at 9 (four arrival trials, none).
    for d3 in [9, 9, 8, 8, 7] {
        e.observe(State::new(Lane::Middle, [9, 9, d3]).unwrap());
    }
    let c = e.counts();
    assert_eq!(
        c[0],
        LaneCounts {
            arrival_trials: 4,
            arrivals: 0,
            closing_trials: 0,
            closings: 0
        }
    );
    assert_eq!(
        c[2],
        LaneCounts {
            arrival_trials: 2,
            arrivals: 1,
            closing_trials: 2,
            closings: 1
        }
    );
    let [a, v] = e.posterior()[2];
    // (20 * 0.4 + 1) / 22 and (20 * 0.7 + 1) / 22.
    assert!((a.0 - 9.0 / 22.0).abs() < 1e-12);
    assert!((v.0 - 15.0 / 22.0).abs() < 1e-12);
    assert!((v.1 - v.0 * (1.0 - v.0) / 23.0).abs() < 1e-12);
    let [a1, _] = e.posterior()[0];
    assert!((a1.0 - 4.0 / 24.0).abs() < 1e-12);
    assert_eq!(e.estimate_ppm()[2], [409_091, 681_818]);
    // A jump the model cannot make (7 -> 3) counts for nothing; so does the first
    // state after an interruption.
    e.observe(State::new(Lane::Middle, [9, 9, 3]).unwrap());
    e.interrupt();
    e.observe(State::new(Lane::Middle, [9, 9, 2]).unwrap());
    assert_eq!(e.counts()[2].closing_trials, 2);
    assert_eq!(e.counts()[0].arrival_trials, 5);
}

#[test]
fn the_estimate_converges_to_the_traffic_driven_in() {
    let mut e = TrafficEstimator::new(TrafficModel::DEFAULT, EstimatorConfig::default()).unwrap();
    drive(&mut e, dense(), &TrafficModel::DEFAULT, 11, 20_000);
    for (k, (got, want)) in e.estimate().lanes().iter().zip(dense().lanes()).enumerate() {
        // Halving at 2,000 trials leaves 1,000 to 2,000 of them: sd <= 0.016.
        assert!(
            (got.arrival - want.arrival).abs() < 0.06,
            "lane {k}: {got:?} vs {want:?}"
        );
        assert!(
            (got.closing - want.closing).abs() < 0.06,
            "lane {k}: {got:?} vs {want:?}"
        );
    }
}

#[test]
fn a_drive_in_the_planned_traffic_never_leaves_the_band() {
    for seed in 0..8 {
        let mut e =
            TrafficEstimator::new(TrafficModel::DEFAULT, EstimatorConfig::default()).unwrap();
        let left = drive(
            &mut e,
            TrafficModel::DEFAULT,
            &TrafficModel::DEFAULT,
            seed,
            12_000,
        );
        assert_eq!(left, None, "seed {seed}: {:?}", e.estimate());
    }
}

#[test]
fn a_shift_to_dense_traffic_leaves_the_band_within_ten_simulated_seconds_and_settles() {
    for seed in 0..8 {
        let mut e =
            TrafficEstimator::new(TrafficModel::DEFAULT, EstimatorConfig::default()).unwrap();
        let left = drive(&mut e, dense(), &TrafficModel::DEFAULT, seed, 600);
        assert!(left.is_some_and(|s| s <= 100), "seed {seed}: {left:?}");
        // Re-planning for the estimate whenever it leaves the band (as the firmware
        // does) settles: a few re-plans as the estimate refines, then none, with the
        // last plan's traffic near the true one.
        let mut planned = e.estimate();
        let mut replans = 1;
        let mut last = 600;
        let mut sim = Simulator::new(dense(), seed + 100);
        for step in 600..12_000 {
            e.observe(sim.state());
            if e.leaves_band(&planned) {
                planned = e.estimate();
                replans += 1;
                last = step;
            }
            sim.step(Action::steer_to(Lane::OffRoadLeft));
        }
        std::println!(
            "seed {seed}: detected at step {left:?}, {replans} plans, the last at step {last}"
        );
        assert!(replans <= 6, "seed {seed}: {replans} re-plans");
        for (p, t) in planned.lanes().iter().zip(dense().lanes()) {
            assert!(
                (p.arrival - t.arrival).abs() < 0.1,
                "seed {seed}: {planned:?}"
            );
            assert!(
                (p.closing - t.closing).abs() < 0.1,
                "seed {seed}: {planned:?}"
            );
        }
    }
}

#[test]
fn bad_settings_are_refused() {
    let d = EstimatorConfig::default();
    let new = |c| TrafficEstimator::new(TrafficModel::DEFAULT, c).map(|_| ());
    assert_eq!(
        new(EstimatorConfig {
            prior_strength: 0.0,
            ..d
        }),
        Err(EstimatorError::PriorStrength)
    );
    assert_eq!(
        new(EstimatorConfig {
            prior_strength: f32::NAN,
            ..d
        }),
        Err(EstimatorError::PriorStrength)
    );
    assert_eq!(
        new(EstimatorConfig { band_sd: -1.0, ..d }),
        Err(EstimatorError::Band)
    );
    assert_eq!(
        new(EstimatorConfig {
            min_shift: f32::INFINITY,
            ..d
        }),
        Err(EstimatorError::Band)
    );
    assert_eq!(
        new(EstimatorConfig { max_trials: 1, ..d }),
        Err(EstimatorError::MaxTrials)
    );
    assert_eq!(new(d), Ok(()));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// For any states, any prior and any settings: the counts stay consistent and
    /// capped, the estimate is a valid model in (0, 1], and nothing panics.
    #[test]
    fn any_observations_give_a_valid_estimate(
        states in proptest::collection::vec(0u16..STATES as u16, 0..400),
        prior in proptest::array::uniform3((0.001f64..=1.0, 0.001f64..=1.0)),
        strength in 0.001f32..1e6,
        max_trials in 2u32..50,
    ) {
        let prior = TrafficModel::new(prior.map(|(arrival, closing)| LaneTraffic { arrival, closing })).unwrap();
        let config = EstimatorConfig { prior_strength: strength, max_trials, ..EstimatorConfig::default() };
        let mut e = TrafficEstimator::new(prior, config).unwrap();
        for s in states {
            e.observe(State::from_index(s).unwrap());
            for c in e.counts() {
                prop_assert!(c.arrivals <= c.arrival_trials && c.arrival_trials <= max_trials);
                prop_assert!(c.closings <= c.closing_trials && c.closing_trials <= max_trials);
            }
        }
        for l in e.estimate().lanes() {
            prop_assert!(l.arrival > 0.0 && l.arrival <= 1.0);
            prop_assert!(l.closing > 0.0 && l.closing <= 1.0);
        }
        for [a, c] in e.posterior() {
            prop_assert!(a.1 >= 0.0 && c.1 >= 0.0 && a.1 <= 0.25 && c.1 <= 0.25);
        }
        let _ = e.leaves_band(&prior);
    }
}
