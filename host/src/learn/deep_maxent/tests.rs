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
    let mut config = DeepMaxEntConfig {
        epochs: 60,
        ..DeepMaxEntConfig::default()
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
