//! The on-board planner's cost: one sweep (1,000 backups of a traffic configuration, 5,000
//! states) of the fixed-point value iteration, for a reward section and for a projection.
//!
//! `cargo bench -p hwirl-core --bench planner`; beside it, the host's f64 factored sweep:
//! `cargo bench -p hwirl --bench training -- bellman_sweep/factored_highway`. Figures in
//! BENCHMARKS.md.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use hwirl_core::highway::TrafficModel;
use hwirl_core::image::{
    MAX_IMAGE_LEN, ValidImage, example_public_key, write_example_image, write_example_reward_image,
};
use hwirl_core::planner::{PlanBuffers, PlanConfig, PlanReward, Planner};

/// Budget of one call: a sweep's 1,000 backups and the 271 copies before it (1/8 each).
const SWEEP_BUDGET: u32 = 1_034;

fn sweep(c: &mut Criterion) {
    let mut table_image = vec![0u8; MAX_IMAGE_LEN];
    let n = write_example_reward_image(&mut table_image).unwrap();
    table_image.truncate(n);
    let mut projection_image = vec![0u8; MAX_IMAGE_LEN];
    let n = write_example_image(&mut projection_image).unwrap();
    projection_image.truncate(n);
    let mut g = c.benchmark_group("planner");
    g.throughput(Throughput::Elements(1));
    for (name, bytes) in [
        ("sweep_table", &table_image),
        ("sweep_projection", &projection_image),
    ] {
        let image = ValidImage::validate(bytes, &example_public_key()).unwrap();
        let reward = PlanReward::of(&image).unwrap();
        // Each iteration: a fresh plan on zeroed buffers (set-up, not timed), then one call
        // that copies the saved configurations and runs the first sweep.
        let config = PlanConfig::default().with_tolerance(0.0);
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || {
                    let planner =
                        Planner::new(&reward, 0.999, &TrafficModel::DEFAULT, config).unwrap();
                    (planner, Box::new(PlanBuffers::new()))
                },
                |(planner, buffers)| black_box(planner.step(&reward, buffers, SWEEP_BUDGET)),
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
