//! `hwirl transfer` end to end on a small setting (one seed, two styles, the training
//! traffic and the dense one): learned in A exactly as `reproduce` learns, the reward
//! re-planned in B is the planner's plan of that reward in B, the two re-plans agree, and
//! the files are written (issue 26 §3).

use hwirl::core::planner::PlanBuffers;
use hwirl::core::style::Style;
use hwirl::eval::{score, visit_weights};
use hwirl::experiment::transfer::{METHODS, Target, TransferConfig, TransferReport, transfer};
use hwirl::experiment::{ExperimentConfig, run_seed};
use hwirl::image::{RewardImage, plan_fixed};
use hwirl::mdp::HighwayMdp;

const STYLES: [Style; 2] = [Style::LM3, Style::ROB];

fn small() -> TransferReport {
    let mut config = TransferConfig::new(
        ExperimentConfig::default(),
        vec![Target::Training, Target::Dense],
    );
    config.styles = STYLES.into_iter().collect();
    let jobs = std::sync::atomic::AtomicU64::new(0);
    let report = transfer(&config, &|| {
        jobs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(jobs.into_inner(), config.jobs());
    report
}

#[test]
fn the_transfer_experiment_learns_as_reproduce_and_replans_as_the_planner() {
    let report = small();
    let config = ExperimentConfig::default();
    let reproduce = run_seed(&config, &|| {}).unwrap();
    assert_eq!(report.rows.len(), 2 * 2 * STYLES.len());
    let dense = Target::Dense.traffic(&config);
    let dense_mdp = HighwayMdp::new(dense);
    for row in &report.rows {
        let i = Style::ALL.iter().position(|&s| s == row.style).unwrap();
        let s = &reproduce.styles[i];
        let (learned, v) = match row.variant {
            "original" => (&s.original, 0),
            _ => (&s.modified, 1),
        };
        let what = format!("{} {} {:?}", row.style, row.variant, row.target);
        // The two re-plans of one reward agree on at least 99.9% of the states.
        assert!(
            row.fixed_agrees_f64 >= 0.999,
            "{what}: {}",
            row.fixed_agrees_f64
        );
        match row.target {
            Target::Training => {
                // (i) in A is the figure `reproduce` reports for the style...
                assert_eq!(row.measures[0].similarity, learned.similarity, "{what}");
                let per_1000 = 1000.0 * learned.drive.collision_rate();
                assert_eq!(row.measures[0].collisions_per_1000, per_1000, "{what}");
                // ...and learning "in B" when B is A learns the same table.
                assert_eq!(row.policies[4], learned.policy, "{what}");
            }
            _ => {
                // (ii) in B is the fixed-point planner's plan of the reward learned in A,
                // in B's traffic, scored against the rule's visits in B.
                let w = learned.learned.w.as_deref().unwrap();
                let r = reproduce.features[v].reward(w);
                let image = RewardImage::new(&learned.policy, &r, row.style.name()).unwrap();
                let plan = plan_fixed(
                    &image.plan_reward().unwrap(),
                    config.gamma as f32,
                    &dense,
                    &mut PlanBuffers::new(),
                )
                .unwrap();
                assert_eq!(row.policies[2], plan.policy, "{what}");
                let weights = visit_weights(&dense_mdp, row.style, config.gamma);
                assert_eq!(
                    row.measures[2].similarity,
                    score(&plan.policy, row.style, &weights),
                    "{what}"
                );
                // (i) is still the table learned in A.
                assert_eq!(row.policies[0], learned.policy, "{what}");
            }
        }
    }
    // The files: one CSV row per target, variant and method; the JSON reads back.
    let dir = tempfile::tempdir().unwrap();
    report.write(dir.path()).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("transfer.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * METHODS.len());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), report.rows.len());
    assert!(dir.path().join("transfer.svg").exists());
    assert!(dir.path().join("config.toml").exists());
}
