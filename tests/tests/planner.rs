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

use hwirl::core::highway::{ACTIONS, LaneTraffic, STATES, State, TrafficModel};
use hwirl::core::image::{EXAMPLE_SECRET_KEY, SigningKey, ValidImage};
use hwirl::core::planner::{PlanBuffers, PlanConfig, PlanReport, PlanReward, PlanStatus, Planner};
use hwirl::core::style::Style;
use hwirl::experiment::{ExperimentConfig, Expert, train};
use hwirl::image::{ExportInput, build_image};
use hwirl::mdp::{HighwayMdp, Reward};
use hwirl::solve::{ViConfig, value_iteration};

fn traffic(p: [f64; 3], v: [f64; 3]) -> TrafficModel {
    TrafficModel::new([0, 1, 2].map(|k| LaneTraffic {
        arrival: p[k],
        closing: v[k],
    }))
    .unwrap()
}

/// The traffic models of the issue: the default, sparse, dense, and lanes 1 and 3 swapped.
fn models() -> [(&'static str, TrafficModel); 4] {
    let d = TrafficModel::DEFAULT.lanes();
    let (p, v) = (d.map(|l| l.arrival), d.map(|l| l.closing));
    [
        ("default", TrafficModel::DEFAULT),
        ("sparse", traffic(p.map(|x| x / 4.0), v)),
        (
            "dense",
            traffic(p.map(|x| (x * 2.0).min(1.0)), v.map(|x| (x * 1.3).min(1.0))),
        ),
        ("swapped", traffic([p[2], p[1], p[0]], [v[2], v[1], v[0]])),
    ]
}

/// What one comparison found.
#[derive(Debug, Default)]
struct Agreement {
    states: usize,
    differ: usize,
    largest_gap: f64,
}

fn plan(
    reward: &PlanReward<'_>,
    gamma: f32,
    model: &TrafficModel,
    buffers: &mut PlanBuffers,
) -> PlanReport {
    let mut planner = Planner::new(reward, gamma, model, PlanConfig::default()).unwrap();
    loop {
        if let PlanStatus::Done(r) = planner.step(reward, buffers, 1000).unwrap() {
            return r;
        }
    }
}

fn compare(style: Style, importance: bool, config: &ExperimentConfig) -> Vec<Agreement> {
    let trained = train(config, &Expert::Style(style), importance).unwrap();
    let w = trained
        .learned
        .w
        .as_deref()
        .expect("projection learns a reward");
    let r = trained.features.reward(w);
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let input = ExportInput {
        reward: Some(&r),
        ..ExportInput::policy_only(&trained.policy, style.name(), 1)
    };
    let exported = build_image(&input, &key).unwrap();
    let image = ValidImage::validate(&exported.bytes, &key.verifying_key()).unwrap();
    let table = image.reward().unwrap();
    let reward = PlanReward::of(&image).unwrap();
    // Both plan the dequantized reward at the discount the vehicle has (an f32).
    let gamma = config.gamma as f32;
    let quantized: Vec<f64> = (0..STATES * ACTIONS)
        .map(|pair| f64::from(table.quantized_pair(pair)) * f64::from(table.scale()))
        .collect();
    let max_r = quantized.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let host_reward = Reward::new(quantized, ACTIONS).unwrap();
    let mut buffers = PlanBuffers::new();
    let mut out = Vec::new();
    for (name, model) in models() {
        let report = plan(&reward, gamma, &model, &mut buffers);
        assert!(report.converged(), "{} {name}: {report:?}", style.name());
        let plan = buffers.policy().unwrap();
        let vi = value_iteration(
            &HighwayMdp::new(model),
            &host_reward,
            &ViConfig {
                gamma: f64::from(gamma),
                tolerance: 1e-9 * max_r / (1.0 - f64::from(gamma)),
                max_sweeps: 1_000_000,
            },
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
            let chosen = plan.action(s).index();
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
