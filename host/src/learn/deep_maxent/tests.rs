use super::*;
use crate::learn::testing::{random_features, random_mdp};

/// A random MDP with random features and demonstrations of one fixed policy.
fn small() -> (
    crate::mdp::SparseMdp,
    crate::features::map::FeatureMap,
    Vec<Vec<(usize, usize)>>,
) {
    let mdp = random_mdp(12, 3, 5);
    let features = random_features(36, 4, true, 6);
    let demos = vec![(0..30).map(|t| (t % 12, t % 3)).collect()];
    (mdp, features, demos)
}

#[test]
fn settings_out_of_range_are_refused_naming_the_key() {
    let bad = |f: fn(&mut DeepMaxEntConfig)| {
        let mut c = DeepMaxEntConfig::default();
        f(&mut c);
        c.check().unwrap_err().to_string()
    };
    assert_eq!(
        bad(|c| c.epochs = 0),
        "learn.deep_maxent.epochs: must be at least 1, got 0"
    );
    assert!(
        bad(|c| c.hidden_layers = 9)
            .starts_with("learn.deep_maxent.hidden_layers: must be at most 8")
    );
    assert!(bad(|c| c.hidden_units = 0).starts_with("learn.deep_maxent.hidden_units"));
    assert!(
        bad(|c| c.learning_rate = f64::NAN)
            .starts_with("learn.deep_maxent.learning_rate: must be positive")
    );
    assert!(bad(|c| c.l2 = f64::INFINITY).starts_with("learn.deep_maxent.l2"));
    assert!(
        bad(|c| c.seed = u64::MAX).starts_with("learn.deep_maxent.seed: must be at most 2^63 - 1")
    );
    assert!(
        bad(|c| c.epochs = MAX_EPOCHS + 1).starts_with("learn.deep_maxent.epochs: must be at most")
    );
    assert!(DeepMaxEntConfig::default().check().is_ok());
}

#[test]
fn it_needs_demonstrations() {
    let (mdp, features, _) = small();
    let mu_e = vec![0.0; 4];
    let problem = Problem::new(&mdp, &features, &mu_e, 0.9);
    assert_eq!(
        deep_maxent(&problem, &DeepMaxEntConfig::default()).unwrap_err(),
        DeepMaxEntError::Method(DeepMaxEntFailure::NoDemonstrations)
    );
}

/// The same seed gives the same run bit for bit; another seed another network; the gap
/// falls from the first epoch's, and the training curve has one record per epoch.
#[test]
fn runs_are_deterministic_and_the_gap_falls() {
    let (mdp, features, demos) = small();
    let mu_e = vec![0.0; 4];
    let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&demos);
    // The plain network (a weak prior, from the zero-output start), so the gap can fall
    // far on this small problem.
    let mut config = DeepMaxEntConfig {
        epochs: 60,
        ..DeepMaxEntConfig::plain()
    };
    let a = deep_maxent(&problem, &config).unwrap();
    let b = deep_maxent(&problem, &config).unwrap();
    assert_eq!(a, b);
    config.seed = 2;
    let c = deep_maxent(&problem, &config).unwrap();
    assert_ne!(a.network, c.network);
    assert_eq!(a.epochs.len(), 60);
    assert!(!a.converged);
    let first = a.epochs[0].gap;
    let best = a.epochs[a.best].gap;
    assert!(best < 0.8 * first, "gap {first} -> {best}");
    assert_eq!(a.reward.len(), 36);
    assert_eq!(a.policy.len(), 12);
    // The output reward is the output network's.
    assert_eq!(a.reward[7], a.network.value(&features.phi(7)));
}

/// A gap tolerance the first epoch meets stops it there, converged.
#[test]
fn it_stops_at_the_gap_tolerance() {
    let (mdp, features, demos) = small();
    let mu_e = vec![0.0; 4];
    let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&demos);
    let config = DeepMaxEntConfig {
        gap_tolerance: 2.0,
        ..DeepMaxEntConfig::default()
    };
    let out = deep_maxent(&problem, &config).unwrap();
    assert!(out.converged);
    assert_eq!(out.epochs.len(), 1);
}

#[test]
fn the_new_settings_out_of_range_are_refused_naming_the_key() {
    let bad = |f: fn(&mut DeepMaxEntConfig)| {
        let mut c = DeepMaxEntConfig::default();
        f(&mut c);
        c.check().unwrap_err().to_string()
    };
    assert!(
        bad(|c| c.output_scale = -1.0)
            .starts_with("learn.deep_maxent.output_scale: must be finite and at least 0")
    );
    assert!(bad(|c| c.linear_l2 = f64::NAN).starts_with("learn.deep_maxent.linear_l2"));
    assert!(
        bad(|c| c.gradient_tolerance = f64::INFINITY)
            .starts_with("learn.deep_maxent.gradient_tolerance")
    );
}

/// The grouped back-propagation (once per distinct feature vector) adds the same gradient
/// as one back-propagation per pair, and the grouped reward is the network's on each pair.
#[test]
fn grouped_inputs_give_the_per_pair_gradient() {
    // 12 states x 3 actions with state features repeated per action: 12 distinct vectors
    // at most for 36 pairs.
    let state = random_features(12, 4, true, 3);
    let phi: Vec<f64> = (0..36).flat_map(|p| state.phi(p / 3)).collect();
    let features = crate::features::map::FeatureMap::dense(36, 4, phi).unwrap();
    let inputs = Inputs::new(&features, 36);
    assert!(inputs.phi.len() <= 12, "{} groups", inputs.phi.len());
    let net = Mlp::new(4, 2, 6, true, 1.0, &mut Rng::new(5));
    let coef: Vec<f64> = (0..36)
        .map(|p| ((p * 7) % 11) as f64 / 11.0 - 0.4)
        .collect();
    let mut s = Scratch::default();
    let mut grouped = vec![0.0; net.len()];
    inputs.backward(&net, &coef, &mut grouped, &mut s);
    let mut direct = vec![0.0; net.len()];
    for (p, &c) in coef.iter().enumerate() {
        net.forward(&features.phi(p), &mut s);
        net.backward(c, &mut direct, &mut s);
    }
    for (g, d) in grouped.iter().zip(&direct) {
        assert!((g - d).abs() <= 1e-12 * d.abs().max(1.0), "{g} vs {d}");
    }
    let r = inputs.reward(&net, &mut s);
    for (p, &rp) in r.iter().enumerate() {
        assert_eq!(rp, net.value(&features.phi(p)));
    }
}

/// `l2_per_demonstration` divides `l2` by the number of demonstrations: `l2 = 2` over two
/// demonstrations is the run of `l2 = 1` without the division, bit for bit.
#[test]
fn l2_per_demonstration_divides_by_the_demonstrations() {
    let (mdp, features, demos) = small();
    let two = vec![demos[0].clone(), demos[0][..20].to_vec()];
    let mu_e = vec![0.0; 4];
    let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&two);
    let per = DeepMaxEntConfig {
        epochs: 20,
        l2: 2.0,
        l2_per_demonstration: true,
        ..DeepMaxEntConfig::default()
    };
    let fixed = DeepMaxEntConfig {
        l2: 1.0,
        l2_per_demonstration: false,
        ..per
    };
    let a = deep_maxent(&problem, &per).unwrap();
    assert_eq!(a, deep_maxent(&problem, &fixed).unwrap());
    let undivided = DeepMaxEntConfig {
        l2_per_demonstration: false,
        ..per
    };
    assert_ne!(a, deep_maxent(&problem, &undivided).unwrap());
}

/// `last_epoch` outputs the last epoch; a gradient tolerance the run reaches stops it
/// before its cap, converged.
#[test]
fn last_epoch_and_the_gradient_tolerance() {
    let (mdp, features, demos) = small();
    let mu_e = vec![0.0; 4];
    let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&demos);
    let last = DeepMaxEntConfig {
        epochs: 30,
        last_epoch: true,
        ..DeepMaxEntConfig::plain()
    };
    let out = deep_maxent(&problem, &last).unwrap();
    assert_eq!(out.best, 29);
    assert!(!out.converged);
    let first = out.epochs[0].gradient_norm;
    let reached = out
        .epochs
        .iter()
        .position(|e| e.gradient_norm <= 0.9 * first)
        .expect("the gradient norm falls below 90% of its first within 30 epochs");
    let stopping = DeepMaxEntConfig {
        gradient_tolerance: 0.9,
        ..last
    };
    let stopped = deep_maxent(&problem, &stopping).unwrap();
    assert!(stopped.converged);
    assert_eq!(stopped.epochs.len(), reached + 1);
    assert_eq!(stopped.epochs[..], out.epochs[..=reached]);
}

/// `maxent_start` puts maxent's solution (at `l2 = linear_l2`) into the skip connection:
/// with the output layer at 0, the first epoch's reward is maxent's `phi . w`. Without a
/// skip connection it changes nothing.
#[test]
fn maxent_start_begins_at_maxents_reward() {
    let (mdp, features, demos) = small();
    let zeta_e = crate::solve::empirical_zeta(demos.iter().cloned(), 3, 36, 0.9).unwrap();
    let mu_e = features.expectation(&zeta_e);
    let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&demos);
    let config = DeepMaxEntConfig {
        skip: true,
        output_scale: 0.0,
        linear_l2: 0.05,
        maxent_start: true,
        empirical_start: false,
        epochs: 1,
        ..DeepMaxEntConfig::default()
    };
    let out = deep_maxent(&problem, &config).unwrap();
    let linear = crate::learn::maxent(
        &problem,
        &crate::learn::MaxEntConfig {
            l2: 0.05,
            ..crate::learn::MaxEntConfig::default()
        },
    )
    .unwrap();
    let r = features.reward(&linear.w);
    for (a, b) in out.reward.iter().zip(&r) {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} vs {b}");
    }
    assert!(linear.w.iter().any(|w| w.abs() > 1e-3), "{:?}", linear.w);
    let without = DeepMaxEntConfig {
        maxent_start: false,
        ..config
    };
    assert!(
        deep_maxent(&problem, &without)
            .unwrap()
            .reward
            .iter()
            .all(|&x| x == 0.0)
    );
    // Without the skip connection there is nothing to start: the same run either way.
    let no_skip = DeepMaxEntConfig {
        skip: false,
        output_scale: 1.0,
        epochs: 3,
        ..config
    };
    let plain = DeepMaxEntConfig {
        maxent_start: false,
        ..no_skip
    };
    assert_eq!(
        deep_maxent(&problem, &no_skip).unwrap(),
        deep_maxent(&problem, &plain).unwrap()
    );
}

/// `empirical_start` compares the expert with the soft policy from the demonstrations'
/// first states: the first epoch's distance (the zero reward, the uniform policy, against
/// `mu_E = 0`) is `|mu|` of the uniform policy's occupancy from state 5, where the one
/// demonstration begins, not from the MDP's start (state 0).
#[test]
fn empirical_start_measures_the_gap_from_the_demonstrations_starts() {
    let (mdp, features, _) = small();
    // One demonstration from state 5; the MDP starts in state 0.
    let demos = vec![(5..35).map(|t| (t % 12, t % 3)).collect::<Vec<_>>()];
    let mu_e = vec![0.0; 4];
    let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&demos);
    let config = DeepMaxEntConfig {
        skip: true,
        output_scale: 0.0,
        maxent_start: false,
        empirical_start: true,
        epochs: 1,
        occupancy_tolerance: 1e-12,
        ..DeepMaxEntConfig::default()
    };
    let uniform = vec![1.0 / 3.0; 36];
    let distance_from = |start: &[f64]| {
        let zeta = crate::solve::occupancy_from(
            &mdp,
            start,
            PolicyRef::Stochastic(&uniform),
            &OccupancyConfig {
                gamma: 0.9,
                tolerance: 1e-12,
                max_steps: 1_000_000,
            },
        )
        .zeta;
        let mu = features.expectation(&zeta);
        mu.iter().map(|x| x * x).sum::<f64>().sqrt()
    };
    let mut at_5 = vec![0.0; 12];
    at_5[5] = 1.0;
    let distance = deep_maxent(&problem, &config).unwrap().epochs[0].distance;
    let from = distance_from(&at_5);
    assert!((distance - from).abs() < 1e-9, "{distance} vs {from}");
    let own = distance_from(crate::mdp::Mdp::start(&mdp));
    assert!((distance - own).abs() > 1e-3, "{distance} vs {own}");
}
