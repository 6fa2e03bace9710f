//! Training benchmarks (issue 3): one Bellman sweep, factored versus generic sparse on the
//! same highway; a full value iteration; PCA of 17 x 25000; one projection-method run for
//! one style; the whole `reproduce` for one seed. See BENCHMARKS.md for the figures.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hwirl::eval::visit_weights;
use hwirl::experiment::{ExperimentConfig, basis, demonstrations, learn_style, run_seed};
use hwirl::features::{FeatureMap, PcaConfig};
use hwirl::learn::{IrlConfig, Projection};
use hwirl::mdp::{HighwayMdp, Mdp, Reward, SparseMdp};
use hwirl::solve::{ViConfig, value_iteration};
use hwirl_core::highway::{ACTIONS, STATES, TrafficModel};
use hwirl_core::style::Style;

/// The learned reward of the paper's experiment for LM3 (a realistic sparse reward).
fn lm3_reward(config: &ExperimentConfig) -> Reward {
    let demos = demonstrations(config);
    let pca = basis(&demos, &config.pca, config.test_styles).expect("pca");
    let features = FeatureMap::from_pca(&pca, true);
    let i = Style::ALL
        .iter()
        .position(|&s| s == Style::LM3)
        .expect("LM3");
    let mu_e = features.expectation(&demos[i].zeta);
    Reward::new(features.reward(&mu_e), ACTIONS).expect("a reward per pair")
}

fn bellman(c: &mut Criterion) {
    let config = ExperimentConfig::default();
    let reward = lm3_reward(&config);
    let factored = HighwayMdp::new(TrafficModel::DEFAULT);
    let sparse = SparseMdp::from_highway(&TrafficModel::DEFAULT);
    let v: Vec<f64> = (0..STATES).map(|s| (s % 97) as f64 * 1e-3).collect();
    let mut out = vec![0.0; STATES];
    let mut g = c.benchmark_group("bellman_sweep");
    g.bench_function("factored_highway", |b| {
        b.iter(|| factored.backup_max(black_box(&v), &reward, 0.999, &mut out))
    });
    g.bench_function("generic_sparse_highway", |b| {
        b.iter(|| sparse.backup_max(black_box(&v), &reward, 0.999, &mut out))
    });
    g.finish();

    let (gamma, irl) = (config.gamma, config.learn.get::<IrlConfig>());
    let vi = ViConfig::new(
        gamma,
        irl.vi_tolerance * reward.max_abs() / (1.0 - gamma),
        1_000_000,
    );
    let sweeps = value_iteration(&factored, &reward, &vi, None)
        .expect("solve")
        .sweeps;
    println!("value iteration (LM3 reward, default tolerance): {sweeps} sweeps");
    c.bench_function("value_iteration/factored_lm3_reward", |b| {
        b.iter(|| value_iteration(&factored, black_box(&reward), &vi, None).expect("solve"))
    });
}

fn pca(c: &mut Criterion) {
    let config = ExperimentConfig::default();
    let demos = demonstrations(&config);
    let samples: Vec<Vec<f64>> = demos
        .iter()
        .filter(|d| !d.style.is_test_style())
        .map(|d| d.zeta.clone())
        .collect();
    c.bench_function("pca/17x25000_gram", |b| {
        b.iter(|| PcaConfig::default().fit(black_box(&samples)).expect("pca"))
    });
}

fn projection_run(c: &mut Criterion) {
    let config = ExperimentConfig::default();
    let mdp = config.mdp();
    let demos = demonstrations(&config);
    let pca = basis(&demos, &config.pca, config.test_styles).expect("pca");
    let features = FeatureMap::from_pca(&pca, true);
    let mut g = c.benchmark_group("projection_run");
    g.sample_size(10);
    for style in [Style::LN, Style::LM3] {
        let i = Style::ALL.iter().position(|&s| s == style).expect("style");
        let weights = visit_weights(&mdp, style, config.gamma);
        g.bench_function(format!("{style}_modified_40_iterations"), |b| {
            b.iter(|| {
                learn_style(
                    &mdp,
                    &features,
                    &demos[i],
                    i,
                    &weights,
                    &config,
                    &Projection,
                )
                .expect("irl")
            })
        });
    }
    g.finish();
}

fn reproduce_seed(c: &mut Criterion) {
    let config = ExperimentConfig::default();
    let mut g = c.benchmark_group("reproduce");
    g.sample_size(10);
    g.bench_function("one_seed_19_styles_x_2_variants", |b| {
        b.iter(|| run_seed(black_box(&config), &|| {}).expect("experiment"))
    });
    g.finish();
}

criterion_group!(benches, bellman, pca, projection_run, reproduce_seed);
criterion_main!(benches);
