//! Deep maximum entropy IRL on Levine's objectworld, through the public API.

use hwirl::Mdp;
use hwirl::eval::{ObjectworldConfig, objectworld};
use hwirl::learn::{
    DeepMaxEnt, DeepMaxEntConfig, Learner, LearnerConfigs, MaxEntConfig, Problem, deep_maxent,
    maxent,
};
use hwirl::solve::{PolicyRef, empirical_zeta};

/// One objectworld (seed 1), whose true reward is an AND of two distance indicators that no
/// linear reward on those indicators expresses: from the same 32 short demonstrations the
/// network's policy loses less value than linear maximum entropy IRL's. One instance, as a
/// regression pin; `hwirl bench-irl` measures the learners over seeds (README).
#[test]
fn on_one_objectworld_the_network_beats_the_linear_reward() {
    let world = objectworld(&ObjectworldConfig::default(), 1).unwrap();
    let (expert, optimal) = world.optimal().unwrap();
    let na = world.mdp.num_actions();
    let demos = world.demonstrate(&expert, 32, 40, 9);
    let zeta_e = empirical_zeta(
        demos.iter().cloned(),
        na,
        world.mdp.num_pairs(),
        world.gamma,
    )
    .unwrap();
    let mu_e = world.features.expectation(&zeta_e);
    let problem = Problem::new(&world.mdp, &world.features, &mu_e, world.gamma).with_demos(&demos);
    let evd = |policy: &[u8]| optimal - world.value(PolicyRef::Deterministic(policy));
    let deep = deep_maxent(&problem, &DeepMaxEntConfig::default()).unwrap();
    let linear = maxent(&problem, &MaxEntConfig::default()).unwrap();
    let (d, l) = (evd(&deep.policy), evd(&linear.policy));
    eprintln!("objectworld EVD: deep-maxent {d:.4}, maxent {l:.4}, optimal {optimal:.4}");
    assert!(
        d < 0.5 * l,
        "deep-maxent EVD {d} is not below half maxent's {l}"
    );
    // Through the registry too, with its settings section: the reward is its table.
    let learned = DeepMaxEnt
        .learn(&problem, &LearnerConfigs::default())
        .unwrap();
    assert_eq!(learned.policy, deep.policy);
    assert!(learned.w.is_none());
    assert_eq!(learned.reward(&world.features), Some(deep.reward));
}
