//! The on-board planner (`hwirl_core::planner`) against the host's f64 value iteration, on
//! the rewards hwirl learns: every style, original and modified (importance rating), in
//! four traffic models (issue 26 §1).
//!
//! Each learned reward goes through the image (`hwirl export --with-reward`'s int16 reward
//! section), so both planners plan the same quantized reward; the host plans it in f64 with
//! the exact traffic, the core in fixed point with Q16 traffic. Every state where the two
//! policies differ is explained: there, the host's two best actions differ by less than the
//! fixed-point resolution (twice the planner's own error bound on its values plus the
//! effect of the Q16 traffic), and at most 0.1% of the states differ.
//!
//! The default run takes two styles (one of each family, both forms) in the four traffic
//! models; `HWIRL_PLANNER_ALL=1` runs all 19 styles (38 rewards, 152 plans; minutes in a
//! debug build).

use hwirl::core::highway::{ACTIONS, STATES, State, TrafficModel};
use hwirl::core::planner::PlanBuffers;
use hwirl::core::style::Style;
use hwirl::experiment::transfer::Target;
use hwirl::experiment::{ExperimentConfig, Expert, train};
use hwirl::image::{RewardImage, plan_fixed};
use hwirl::mdp::{HighwayMdp, Reward};
use hwirl::solve::{ViConfig, value_iteration};

/// The traffic models of the issue: the default, sparse, dense, and lanes 1 and 3 swapped
/// (the targets of `hwirl transfer`, derived from the default traffic).
fn models() -> [(&'static str, TrafficModel); 4] {
    let config = ExperimentConfig::default();
    [
        Target::Training,
        Target::Sparse,
        Target::Dense,
        Target::Swapped,
    ]
    .map(|t| (t.name(), t.traffic(&config)))
}

/// What one comparison found.
#[derive(Debug, Default)]
struct Agreement {
    states: usize,
    differ: usize,
    largest_gap: f64,
}

fn compare(style: Style, importance: bool, config: &ExperimentConfig) -> Vec<Agreement> {
    let trained = train(config, &Expert::Style(style), importance).unwrap();
    let w = trained
        .learned
        .w
        .as_deref()
        .expect("projection learns a reward");
    let r = trained.features.reward(w);
    // The learned reward as the vehicle holds it: the int16 section of an image.
    let image = RewardImage::new(&trained.policy, &r, style.name()).unwrap();
    let reward = image.plan_reward().unwrap();
    // Both plan the dequantized reward at the discount the vehicle has (an f32).
    let gamma = config.gamma as f32;
    let quantized = image.dequantized().unwrap();
    let max_r = quantized.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let host_reward = Reward::new(quantized, ACTIONS).unwrap();
    let mut buffers = PlanBuffers::new();
    let mut out = Vec::new();
    for (name, model) in models() {
        let plan = plan_fixed(&reward, gamma, &model, &mut buffers).unwrap();
        let report = plan.report;
        assert!(report.converged(), "{} {name}: {report:?}", style.name());
        let vi = value_iteration(
            &HighwayMdp::new(model),
            &host_reward,
            &ViConfig::new(
                f64::from(gamma),
                1e-9 * max_r / (1.0 - f64::from(gamma)),
                1_000_000,
            ),
            None,
        )
        .unwrap();
        assert!(vi.converged);
        // Q16 traffic: each of the three probabilities of a successor is off by at most
        // 2^-17, on values up to max|r| / (1 - gamma).
        let traffic_term = 6.0 * 2f64.powi(-17) * max_r / (1.0 - f64::from(gamma));
        let resolution =
            2.0 * f64::from(report.relative_error()) + traffic_term + 2.0 * vi.error_bound;
        let mut a = Agreement {
            states: STATES,
            ..Agreement::default()
        };
        for s in State::all() {
            let i = usize::from(s.index());
            let row = &vi.q[i * ACTIONS..][..ACTIONS];
            let chosen = plan.policy.actions()[i].index();
            if chosen != vi.policy[i] {
                let gap = row[usize::from(vi.policy[i])] - row[usize::from(chosen)];
                a.differ += 1;
                a.largest_gap = a.largest_gap.max(gap);
                assert!(
                    gap <= resolution,
                    "{} ({}) {name}: state {s}: the host's best action is better by {gap:.3e}, \
                     more than the resolution {resolution:.3e}",
                    style.name(),
                    if importance { "modified" } else { "original" },
                );
            }
        }
        println!(
            "{:>4} {:>8} {name:>8}: {} of {} states differ (largest host gap {:.2e}, \
             resolution {resolution:.2e}); {} sweeps",
            style.name(),
            if importance { "modified" } else { "original" },
            a.differ,
            a.states,
            a.largest_gap,
            report.sweeps()
        );
        out.push(a);
    }
    out
}

#[test]
fn the_fixed_point_plan_is_the_host_plan_on_learned_rewards_in_four_traffics() {
    let config = ExperimentConfig::default();
    let all = std::env::var_os("HWIRL_PLANNER_ALL").is_some();
    let styles: Vec<Style> = if all {
        Style::ALL.to_vec()
    } else {
        vec![Style::ALL[0], Style::ALL[Style::ALL.len() - 1]]
    };
    let mut total = Agreement::default();
    for style in styles {
        for importance in [false, true] {
            for a in compare(style, importance, &config) {
                total.states += a.states;
                total.differ += a.differ;
                total.largest_gap = total.largest_gap.max(a.largest_gap);
            }
        }
    }
    println!(
        "in all: {} of {} states differ ({:.3}%), largest host gap {:.2e}",
        total.differ,
        total.states,
        100.0 * total.differ as f64 / total.states as f64,
        total.largest_gap
    );
    assert!(total.differ * 1000 <= total.states, "{total:?}");
}
