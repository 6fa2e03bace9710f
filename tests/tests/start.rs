//! The simulator (hwirl-core) starts where the MDP (hwirl) says it starts: for start
//! settings other than the default, the empirical frequencies of the simulator's first
//! states match the start vector of the experiment's MDP, from which every zeta the
//! learners compute starts.

use hwirl::config::apply_set;
use hwirl::core::highway::{GRIDS, LANES, RoadLane, State};
use hwirl::core::simulator::Simulator;
use hwirl::experiment::ExperimentConfig;
use hwirl::mdp::Mdp;

/// Pearson's chi-square of `counts` (over `n` draws) against the probabilities `p`; a
/// count in a cell of probability zero makes it infinite.
fn chi_square(counts: &[u32], p: &[f64], n: u32) -> f64 {
    counts
        .iter()
        .zip(p)
        .map(|(&c, &p)| {
            let e = p * f64::from(n);
            if e > 0.0 {
                (f64::from(c) - e).powi(2) / e
            } else if c == 0 {
                0.0
            } else {
                f64::INFINITY
            }
        })
        .sum()
}

/// The cell of `(lane, distance in road lane k)`.
fn cell(s: State, k: RoadLane) -> usize {
    usize::from(s.lane().index()) * GRIDS + usize::from(s.distance(k))
}

#[test]
fn the_simulator_starts_as_the_mdp_start_vector_says() {
    let config = |sets: &[&str]| {
        sets.iter().fold(ExperimentConfig::default(), |c, set| {
            apply_set(&c, set).unwrap_or_else(|e| panic!("{e}"))
        })
    };
    let dense = "traffic.p=0.6,0.9,0.15";
    for config in [
        config(&[dense, "start.lane=0.1,0.2,0.3,0.4,0"]),
        config(&[dense, "start.lane=0,0.5,0,0.5,0", "start.distances=9,2,0"]),
        config(&["start.lane=4"]),
    ] {
        let mdp = config.mdp();
        let start = mdp.start();
        let n = 30_000u32;
        let mut counts = [[0u32; LANES * GRIDS]; 3];
        for seed in 0..u64::from(n) {
            let s = Simulator::with_start(config.traffic, config.start, seed).state();
            assert!(start[usize::from(s.index())] > 0.0, "{s} cannot start");
            for k in RoadLane::ALL {
                counts[k.position()][cell(s, k)] += 1;
            }
        }
        for k in RoadLane::ALL {
            let mut p = [0.0; LANES * GRIDS];
            for s in State::all() {
                p[cell(s, k)] += start[usize::from(s.index())];
            }
            // At most 39 degrees of freedom (four lanes of positive weight, ten
            // distances): P(chi2 > 80) < 1e-4.
            let c = chi_square(&counts[k.position()], &p, n);
            assert!(c < 80.0, "{:?}, lane {k:?}: chi2 {c}", config.start);
        }
    }
}
