use super::*;
use crate::highway::{LaneTraffic, PAIRS, STATES, State};
use proptest::prelude::*;
use std::vec;
use std::vec::Vec;

/// Reward-section bytes (little-endian i16 codes) from codes.
fn table_bytes(codes: &[i16]) -> Vec<u8> {
    codes.iter().flat_map(|c| c.to_le_bytes()).collect()
}

/// Deterministic pseudo-random codes in `-limit..=limit` (a 64-bit LCG).
fn codes(seed: u64, limit: i32) -> Vec<i16> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..PAIRS)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let span = 2 * i64::from(limit) + 1;
            ((x >> 33) as i64 % span - i64::from(limit)) as i16
        })
        .collect()
}

fn traffic(p: [f64; 3], v: [f64; 3]) -> TrafficModel {
    TrafficModel::new([0, 1, 2].map(|k| LaneTraffic {
        arrival: p[k],
        closing: v[k],
    }))
    .unwrap()
}

/// Run a plan to its end in slices of `budget`.
fn run(
    planner: &mut Planner,
    reward: &PlanReward<'_>,
    buffers: &mut PlanBuffers,
    budget: u32,
) -> PlanReport {
    for _ in 0..100_000_000u64 {
        if let PlanStatus::Done(r) = planner.step(reward, buffers, budget).unwrap() {
            return r;
        }
    }
    panic!("the plan did not finish");
}

/// One Jacobi sweep with two arrays: the reference the in-place sweep must equal.
fn reference_sweep(
    planner: &Planner,
    reward: &PlanReward<'_>,
    old: &[[i32; LANES]; TRAFFIC_CONFIGS],
) -> Vec<[i32; LANES]> {
    let mut new = vec![[0i32; LANES]; TRAFFIC_CONFIGS];
    for (t, row) in new.iter_mut().enumerate() {
        let g = planner.discounted(&planner.expected(t, |u| old.get(u)));
        for (lane, v) in row.iter_mut().enumerate() {
            *v = i32::try_from(planner.best(&reward.raw_state(index(lane, t)), &g).0).unwrap();
        }
    }
    new
}

#[test]
fn the_visiting_order_visits_every_configuration_once_and_the_saved_ones_are_those_with_a_zero() {
    let mut seen = [false; TRAFFIC_CONFIGS];
    for k in 0..TRAFFIC_CONFIGS {
        let t = visit(k);
        assert!(!seen[t], "configuration {t} visited twice");
        seen[t] = true;
    }
    let zeros = (0..TRAFFIC_CONFIGS).filter(|&t| has_zero(t)).count();
    assert_eq!(zeros, SAVED_CONFIGS);
    for (r, &t) in SAVED_CONFIG.iter().enumerate() {
        assert_eq!(usize::from(SAVED_RANK[usize::from(t)]), r);
    }
}

#[test]
fn every_backup_reads_the_previous_sweep_the_in_place_sweep_is_jacobi() {
    // Each sweep of the planner, bit for bit, against a sweep with two arrays.
    let codes = codes(7, 32767);
    let bytes = table_bytes(&codes);
    let reward = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
    let model = traffic([0.2, 0.6, 0.9], [0.3, 1.0, 0.05]);
    let config = PlanConfig::default().with_tolerance(0.0).with_max_sweeps(6);
    let mut planner = Planner::new(&reward, 0.95, &model, config).unwrap();
    let mut buffers = PlanBuffers::new();
    let mut old = buffers.values;
    let mut checked = 0;
    while planner.report().is_none() {
        let before = planner.sweeps();
        planner.step(&reward, &mut buffers, 1).unwrap();
        if planner.sweeps() != before {
            let expected = reference_sweep(&planner, &reward, &old);
            assert_eq!(
                &buffers.values[..],
                &expected[..],
                "sweep {}",
                planner.sweeps()
            );
            old = buffers.values;
            checked += 1;
        }
    }
    assert_eq!(checked, 6);
}

/// Exact value iteration in f64 on the exact (unquantized) traffic: Q-values per pair.
fn f64_q(codes: &[i16], gamma: f64, model: &TrafficModel) -> Vec<f64> {
    let mut v = vec![0.0f64; STATES];
    let mut q = vec![0.0f64; PAIRS];
    loop {
        let mut delta: f64 = 0.0;
        for s in State::all() {
            let mut best = f64::NEG_INFINITY;
            for a in Action::ALL {
                let pair = crate::highway::pair_index(s, a);
                let next: f64 = model
                    .transitions(s, a)
                    .iter()
                    .map(|&(n, p)| p * v[usize::from(n.index())])
                    .sum();
                q[pair] = f64::from(codes[pair]) + gamma * next;
                best = best.max(q[pair]);
            }
            let i = usize::from(s.index());
            delta = delta.max((best - v[i]).abs());
            v[i] = best;
        }
        if delta < 1e-9 {
            return q;
        }
    }
}

#[test]
fn the_fixed_point_policy_is_the_f64_policy_except_where_two_actions_tie_within_the_resolution() {
    let gamma = 0.95;
    for (seed, model) in [
        (1, TrafficModel::DEFAULT),
        (2, traffic([0.05, 0.05, 0.05], [0.1, 0.1, 0.1])),
        (3, traffic([0.9, 0.8, 0.95], [0.9, 0.7, 1.0])),
    ] {
        // Smooth rewards with ties (a lane preference and collisions), as learned ones are.
        let noise = codes(seed, 300);
        let codes: Vec<i16> = (0..PAIRS)
            .map(|pair| {
                let (s, a) = crate::highway::pair_from_index(pair).unwrap();
                let lane = i32::from(a.target().index());
                let crash = if s.with_lane(a.target()).is_collision() {
                    -20_000
                } else {
                    0
                };
                (crash - 1000 * (lane - 2).abs() + i32::from(noise[pair])) as i16
            })
            .collect();
        let bytes = table_bytes(&codes);
        let reward = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
        let mut planner =
            Planner::new(&reward, gamma as f32, &model, PlanConfig::default()).unwrap();
        let mut buffers = PlanBuffers::new();
        let report = run(&mut planner, &reward, &mut buffers, 1000);
        assert!(report.converged(), "{report:?}");
        let plan = buffers.policy().unwrap();
        let q = f64_q(&codes, gamma, &model);
        // Resolution: the planner's own error bound on both actions' values, plus the
        // quantized traffic (Q16: 2^-17 per probability, on values up to max|r|/(1-gamma)).
        let scale = 21_300.0 / (1.0 - gamma);
        let resolution = 2.0 * f64::from(report.relative_error()) + 6.0 * scale / 131_072.0;
        let mut differ = 0;
        for s in State::all() {
            let row = &q[usize::from(s.index()) * ACTIONS..][..ACTIONS];
            let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let chosen = row[usize::from(plan.action(s).index())];
            if chosen < max - 1e-9 * (1.0 + max.abs()) {
                differ += 1;
                assert!(
                    max - chosen <= resolution,
                    "state {s}: gap {} above the resolution {resolution}",
                    max - chosen
                );
            }
        }
        assert!(
            differ * 1000 <= STATES,
            "{differ} states differ (seed {seed})"
        );
    }
}

#[test]
fn slices_of_any_size_give_the_same_plan() {
    let codes = codes(11, 20_000);
    let bytes = table_bytes(&codes);
    let reward = PlanReward::Table(RewardTable::from_checked(0.5, &bytes));
    let mut results = Vec::new();
    for budget in [1, 7, 333, 1000, u32::MAX] {
        let mut planner =
            Planner::new(&reward, 0.9, &TrafficModel::DEFAULT, PlanConfig::default()).unwrap();
        let mut buffers = PlanBuffers::new();
        let report = run(&mut planner, &reward, &mut buffers, budget);
        let policy = buffers.policy().unwrap().as_bytes().to_vec();
        results.push((report, buffers.values, policy));
    }
    for r in &results[1..] {
        assert_eq!(r, &results[0]);
    }
}

#[test]
fn a_warm_start_after_a_traffic_change_needs_fewer_sweeps_and_gives_the_cold_plan() {
    let codes = codes(5, 10_000);
    let bytes = table_bytes(&codes);
    let reward = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
    let dense = traffic([0.6, 0.7, 0.8], [0.6, 0.7, 0.8]);
    let cfg = PlanConfig::default();
    let mut buffers = PlanBuffers::new();
    let mut first = Planner::new(&reward, 0.99, &TrafficModel::DEFAULT, cfg).unwrap();
    run(&mut first, &reward, &mut buffers, u32::MAX);
    let first_policy = buffers.policy().unwrap().as_bytes().to_vec();
    // Re-plan for dense traffic from the values of the first plan.
    let mut warm = Planner::new(&reward, 0.99, &dense, cfg).unwrap();
    let warm_report = run(&mut warm, &reward, &mut buffers, 50);
    let warm_policy = buffers.policy().unwrap().as_bytes().to_vec();
    let mut cold_buffers = PlanBuffers::new();
    let mut cold = Planner::new(&reward, 0.99, &dense, cfg).unwrap();
    let cold_report = run(&mut cold, &reward, &mut cold_buffers, u32::MAX);
    assert!(
        warm_report.sweeps() < cold_report.sweeps(),
        "warm {warm_report:?} cold {cold_report:?}"
    );
    let cold_policy = cold_buffers.policy().unwrap().as_bytes().to_vec();
    let same = State::all()
        .filter(|&s| {
            PolicyTable::new(&warm_policy).unwrap().action(s)
                == PolicyTable::new(&cold_policy).unwrap().action(s)
        })
        .count();
    assert!(
        same * 1000 >= STATES * 999,
        "{same} of {STATES} states agree"
    );
    assert_ne!(
        first_policy, cold_policy,
        "the traffic change should change the plan"
    );
}

#[test]
fn the_published_policy_stays_until_the_next_plan_finishes() {
    let codes = codes(3, 1000);
    let bytes = table_bytes(&codes);
    let reward = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
    let mut buffers = PlanBuffers::new();
    assert!(buffers.policy().is_none());
    let mut a = Planner::new(&reward, 0.9, &TrafficModel::DEFAULT, PlanConfig::default()).unwrap();
    run(&mut a, &reward, &mut buffers, u32::MAX);
    let planned = buffers.policy().unwrap().as_bytes().to_vec();
    let other = traffic([1.0, 1.0, 1.0], [1.0, 1.0, 1.0]);
    let mut b = Planner::new(&reward, 0.9, &other, PlanConfig::default()).unwrap();
    // Part way through the next plan (its policy pass included), the first plan is intact.
    for _ in 0..1100 {
        assert_eq!(b.step(&reward, &mut buffers, 1), Ok(PlanStatus::Working));
        assert_eq!(buffers.policy().unwrap().as_bytes(), &planned[..]);
    }
    run(&mut b, &reward, &mut buffers, u32::MAX);
    assert_ne!(buffers.policy().unwrap().as_bytes(), &planned[..]);
    buffers.forget();
    assert!(buffers.policy().is_none());
}

#[test]
fn bad_settings_are_refused() {
    let bytes = table_bytes(&[0; PAIRS]);
    let reward = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
    let m = TrafficModel::DEFAULT;
    for g in [0.0, -0.5, 1.0, f32::NAN, 0.999_999_9] {
        let e = Planner::new(&reward, g, &m, PlanConfig::default()).unwrap_err();
        assert!(
            matches!(e, PlanError::Discount(x) if x.to_bits() == g.to_bits()),
            "{g}: {e}"
        );
    }
    for t in [-1.0, f32::INFINITY] {
        assert_eq!(
            Planner::new(&reward, 0.9, &m, PlanConfig::default().with_tolerance(t)).unwrap_err(),
            PlanError::Tolerance(t)
        );
    }
    assert_eq!(
        Planner::new(&reward, 0.9, &m, PlanConfig::default().with_max_sweeps(0)).unwrap_err(),
        PlanError::MaxSweeps
    );
}

#[test]
fn the_plan_memory_is_its_arrays_and_a_few_words() {
    // 5000 i32 values, 271 x 5 saved i32, two 1,500-byte policies, and a few words of
    // bookkeeping and padding.
    let arrays = 20_000 + 5_420 + 3_000;
    assert!(
        (arrays..arrays + 32).contains(&PLAN_BUFFERS_LEN),
        "{PLAN_BUFFERS_LEN}"
    );
}

#[test]
fn a_constant_reward_converges_at_once_to_a_policy_of_ties() {
    let bytes = table_bytes(&[-32768; PAIRS]);
    let reward = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
    let mut p = Planner::new(
        &reward,
        MAX_DISCOUNT,
        &TrafficModel::DEFAULT,
        PlanConfig::default(),
    )
    .unwrap();
    let mut buffers = PlanBuffers::new();
    let report = run(&mut p, &reward, &mut buffers, u32::MAX);
    assert!(report.converged());
    assert_eq!(report.sweeps(), 1);
    let plan = buffers.policy().unwrap();
    assert!(State::all().all(|s| plan.action(s) == Action::ALL[0]));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Values at the edge of the range, any reward codes, any traffic, any discount: every
    /// sweep stays inside the range (the test profile checks every operation for overflow).
    #[test]
    fn no_value_leaves_its_range(
        seed in any::<u64>(),
        extreme in any::<bool>(),
        gamma in prop_oneof![Just(MAX_DISCOUNT), 0.0001f32..=MAX_DISCOUNT],
        p in proptest::array::uniform3(prop_oneof![Just(1.0f64), Just(1e-9), 1e-9f64..=1.0]),
        v in proptest::array::uniform3(prop_oneof![Just(1.0f64), Just(1e-9), 1e-9f64..=1.0]),
        start in any::<i8>(),
    ) {
        let codes: Vec<i16> = if extreme {
            codes(seed, 32767).iter().map(|&c| if c >= 0 { i16::MAX } else { i16::MIN }).collect()
        } else {
            codes(seed, 32767)
        };
        let bytes = table_bytes(&codes);
        let reward = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
        let model = traffic(p, v);
        let cfg = PlanConfig::default().with_max_sweeps(3);
        let mut planner = Planner::new(&reward, gamma, &model, cfg).unwrap();
        let cap = planner.value_range();
        prop_assert!(cap <= i64::from(i32::MAX));
        // A warm start from values at the edge of the range, all of one sign or mixed.
        let mut buffers = PlanBuffers::new();
        for (i, x) in buffers.values.as_flattened_mut().iter_mut().enumerate() {
            let sign = match start { 0 => 1, s if s > 0 => 1, _ => if i % 2 == 0 { -1 } else { 1 } };
            *x = i32::try_from(sign * cap).unwrap();
        }
        buffers.range = cap;
        run(&mut planner, &reward, &mut buffers, u32::MAX);
        prop_assert!(buffers.values.as_flattened().iter().all(|&x| i64::from(x).abs() <= cap));
    }
}

#[test]
fn a_reward_of_a_larger_range_than_the_plan_was_set_up_for_is_refused() {
    let bytes = table_bytes(&[100; PAIRS]);
    let table = PlanReward::Table(RewardTable::from_checked(1.0, &bytes));
    let mut image = std::vec![0u8; crate::image::MAX_IMAGE_LEN];
    let n = crate::image::write_example_image(&mut image).unwrap();
    let valid =
        crate::image::ValidImage::validate(&image[..n], &crate::image::example_public_key())
            .unwrap();
    let projection = PlanReward::of(&valid).unwrap();
    assert!(matches!(projection, PlanReward::Projection(_)));
    let mut planner =
        Planner::new(&table, 0.9, &TrafficModel::DEFAULT, PlanConfig::default()).unwrap();
    let mut buffers = PlanBuffers::new();
    // The example's projection bound (128 sum |c_i|, c_i up to 2^24) exceeds a table's 2^15.
    assert_eq!(
        planner.step(&projection, &mut buffers, 10),
        Err(PlanError::RewardChanged)
    );
    assert_eq!(planner.sweeps(), 0);
    assert!(matches!(
        planner.step(&table, &mut buffers, 10),
        Ok(PlanStatus::Working)
    ));
}
