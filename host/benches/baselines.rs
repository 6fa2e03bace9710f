//! Benchmarks of the baselines on the highway (issue 8): one soft value iteration, one
//! soft sweep (factored against generic), one maximum causal entropy run, and one seed of
//! `hwirl compare` beside one seed of the paper's experiment (`experiment::run_seed`, what
//! `hwirl reproduce` runs per seed).
//!
//! `cargo bench -p hwirl --bench baselines -- soft_vi` (or `soft_backup`, `maxent`,
//! `one_seed`; the last takes several minutes: ten samples of each whole seed).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hwirl::core::highway::{ACTIONS, PAIRS, STATES};
use hwirl::core::style::Style;
use hwirl::experiment::compare_seed;
use hwirl::experiment::{ExperimentConfig, basis, demonstrations, run_seed};
use hwirl::features::FeatureMap;
use hwirl::learn::{
    MaxEntConfig, Problem, SoftBackup, SoftReward, SoftViConfig, maxent, soft_value_iteration,
};
use hwirl::mdp::{HighwayMdp, SparseMdp};

/// The LM3 demonstration's `mu_E` on the importance-rated features of seed 1.
fn lm3_problem() -> (HighwayMdp, FeatureMap, Vec<f64>) {
    let config = ExperimentConfig::default();
    let demos = demonstrations(&config);
    let pca = basis(&demos, &config.pca, config.test_styles).expect("PCA of the 17 styles");
    let features = FeatureMap::from_pca(&pca, true);
    let i = Style::ALL
        .iter()
        .position(|&s| s == Style::LM3)
        .expect("LM3");
    let mu_e = features.expectation(&demos[i].zeta);
    (config.mdp(), features, mu_e)
}

fn soft_vi(c: &mut Criterion) {
    let (mdp, features, mu_e) = lm3_problem();
    // The reward of the MaxEnt output for LM3: the scale at which the solver works.
    let problem = Problem::new(&mdp, &features, &mu_e, 0.999);
    let out = maxent(&problem, &MaxEntConfig::default()).expect("maxent");
    let r = features.reward(&out.w);
    let config = SoftViConfig::new(0.999, MaxEntConfig::default().soft_vi_tolerance, 1_000_000);
    let sweeps = soft_value_iteration(&mdp, &r, &config, None)
        .expect("soft value iteration")
        .sweeps;
    eprintln!("soft value iteration, cold start: {sweeps} sweeps");
    c.bench_function("soft_vi/highway cold start, LM3 MaxEnt reward", |b| {
        b.iter(|| soft_value_iteration(&mdp, black_box(&r), &config, None))
    });
}

fn soft_backup(c: &mut Criterion) {
    let (highway, features, mu_e) = lm3_problem();
    let sparse = SparseMdp::from_highway_with_start(highway.traffic(), highway.start_model());
    let problem = Problem::new(&highway, &features, &mu_e, 0.999);
    let out = maxent(&problem, &MaxEntConfig::default()).expect("maxent");
    let r = SoftReward::new(features.reward(&out.w), ACTIONS).expect("one reward per pair");
    let v = vec![0.0; STATES];
    let (mut q, mut v_out) = (vec![0.0; PAIRS], vec![0.0; STATES]);
    let mut group = c.benchmark_group("soft_backup");
    group.bench_function("highway factored", |b| {
        b.iter(|| highway.soft_backup(black_box(&v), &r, 0.999, &mut q, &mut v_out))
    });
    group.bench_function("generic on the exported highway (SparseMdp)", |b| {
        b.iter(|| sparse.soft_backup(black_box(&v), &r, 0.999, &mut q, &mut v_out))
    });
    group.finish();
}

fn maxent_run(c: &mut Criterion) {
    let (mdp, features, mu_e) = lm3_problem();
    let mut group = c.benchmark_group("maxent");
    group.sample_size(10);
    group.bench_function("highway LM3 modified", |b| {
        b.iter(|| {
            let problem = Problem::new(&mdp, &features, black_box(&mu_e), 0.999);
            maxent(&problem, &MaxEntConfig::default())
        })
    });
    group.finish();
}

fn one_seed(c: &mut Criterion) {
    let mut group = c.benchmark_group("one_seed");
    group.sample_size(10);
    group.bench_function("experiment::run_seed (reproduce, one seed)", |b| {
        b.iter(|| run_seed(black_box(&ExperimentConfig::default()), &|| {}))
    });
    group.bench_function("compare_seed (compare, one seed)", |b| {
        b.iter(|| compare_seed(black_box(&ExperimentConfig::default()), &|| {}))
    });
    group.finish();
}

criterion_group!(benches, soft_vi, soft_backup, maxent_run, one_seed);
criterion_main!(benches);
