//! Tests of `hwirl compare`'s runs and summaries (and the fixtures other tests use).

use super::*;

/// One seed of every default entry on every style: entry `j` scores
/// `0.5 + 0.01 j + offset` over all states, style `i` collides at `0.001 i`; the even
/// entries converge.
pub(crate) fn seed_of(seed: u64, offset: f64) -> SeedComparison {
    let runs = Style::ALL
        .iter()
        .enumerate()
        .flat_map(|(i, &style)| {
            ExperimentConfig::default()
                .compare
                .entries()
                .into_iter()
                .enumerate()
                .map(move |(j, learner)| Run {
                    seed,
                    style,
                    learner,
                    score: Score {
                        similarity_all: 0.5 + 0.01 * j as f64 + offset,
                        similarity_visited: 0.6,
                        collision_rate: 0.001 * i as f64,
                        off_road_fraction: 0.25,
                        train_seconds: 1.0 + offset,
                    },
                    converged: j % 2 == 0,
                })
        })
        .collect();
    SeedComparison {
        seed,
        d: 16,
        runs,
        failures: Vec::new(),
        own_drives: Vec::new(),
    }
}

/// The report of seeds 1 and 2 of [`seed_of`] (offsets 0 and 0.1), with `seeds = 2`.
pub(crate) fn two_seeds() -> CompareReport {
    let config = ExperimentConfig {
        seeds: 2,
        ..ExperimentConfig::default()
    };
    summarize(&config, &[seed_of(1, 0.0), seed_of(2, 0.1)])
}

/// Seed 1 of [`seed_of`] with MM2's `max-margin-original` run failed, and seed 2.
pub(crate) fn with_a_failure() -> [SeedComparison; 2] {
    let mut one = seed_of(1, 0.0);
    let lost = one
        .runs
        .iter()
        .position(|r| r.style == Style::MM2 && r.learner.name() == "max-margin-original")
        .unwrap();
    let run = one.runs.remove(lost);
    one.failures.push(Failure {
        seed: 1,
        style: run.style,
        learner: run.learner,
        error: "max-margin step 16: the cone solver stopped".into(),
    });
    [one, seed_of(2, 0.1)]
}

#[test]
fn summaries_are_means_and_sample_sds_over_seeds() {
    let report = two_seeds();
    assert_eq!(report.seeds, vec![1, 2]);
    let lm3 = &report.styles[10];
    assert_eq!(lm3.style, Style::LM3);
    assert!(lm3.test_style);
    let last = lm3.learners.len() - 1;
    let bc = lm3.learners[last];
    assert_eq!(bc.learner.name(), "bc");
    let expected = 0.5 + 0.01 * last as f64 + 0.05;
    assert!((bc.stats.similarity_all.mean - expected).abs() < 1e-12);
    // Two values 0.1 apart: sample sd 0.1 / sqrt(2).
    let sd = bc.stats.similarity_all.sd.unwrap();
    assert!((sd - 0.1 / 2f64.sqrt()).abs() < 1e-12, "{sd}");
    // The mean over styles of collision_rate 0.001 * i, i = 0..19, is 0.009.
    assert!((report.mean[0].stats.collision_rate.mean - 0.009).abs() < 1e-12);
    assert_eq!(report.mean[0].stats.collision_rate.sd, Some(0.0));
    assert_eq!(Stat::of(&[3.0]).sd, None);
    assert_eq!(report.runs.len(), 2 * 19 * report.learners.len());
}

#[test]
fn failed_runs_are_left_out_of_the_statistics() {
    let report = summarize(&ExperimentConfig::default(), &with_a_failure());
    let mm2 = &report.styles[12];
    assert_eq!(mm2.style, Style::MM2);
    assert_eq!(mm2.learners[2].stats.similarity_all.n, 1);
    assert!((mm2.learners[2].stats.similarity_all.mean - 0.62).abs() < 1e-12);
    assert_eq!(report.mean[2].stats.similarity_all.n, 2);
    assert_eq!(report.failures.len(), 1);
}

#[test]
fn no_seeds_or_no_learners_are_typed_errors_with_their_messages() {
    let none = ExperimentConfig {
        seeds: 0,
        ..ExperimentConfig::default()
    };
    let e = compare(&none, &|| {}).unwrap_err();
    assert_eq!(e, CompareError::NoSeeds);
    assert_eq!(e.to_string(), "invalid setting: at least one seed");
    let mut nobody = ExperimentConfig::default();
    nobody.compare.learners = LearnerSet::EMPTY;
    let e = compare(&nobody, &|| {}).unwrap_err();
    assert!(matches!(e, CompareError::NoLearners), "{e:?}");
    assert_eq!(e.to_string(), "invalid setting: at least one learner");
}

/// Through [`compare`] on a tiny setting (two seeds, short demonstrations, the projection
/// method and a 3-epoch deep-maxent): deep-maxent's paired comparisons with the paper's
/// method are the (style, seed) differences of the report's own runs.
#[test]
fn compare_pairs_deep_maxent_with_the_papers_method() {
    use crate::learn::DeepMaxEntConfig;
    use crate::names::Named;

    let mut config = ExperimentConfig {
        seeds: 2,
        demo_steps: 300,
        eval_steps: 200,
        ..ExperimentConfig::default()
    };
    config.compare.learners = ["projection", "deep-maxent"]
        .iter()
        .map(|n| LearnerRef::from_name(n).unwrap())
        .collect();
    // No maxent start: 76 highway maxent runs would be most of this test's time.
    let deep = DeepMaxEntConfig {
        epochs: 3,
        hidden_units: 8,
        maxent_start: false,
        ..DeepMaxEntConfig::default()
    };
    config.learn.set(deep).unwrap();
    let report = compare(&config, &|| {}).unwrap();
    let names: Vec<String> = report.paired.iter().map(|p| p.learner.name()).collect();
    assert_eq!(
        names,
        [
            "projection-original",
            "deep-maxent-original",
            "deep-maxent-modified"
        ]
    );
    let sim = |seed: u64, style: Style, learner: &str| {
        report
            .runs
            .iter()
            .find(|r| r.seed == seed && r.style == style && r.learner.name() == learner)
            .unwrap()
            .score
            .similarity_all
    };
    for p in &report.paired[1..] {
        assert_eq!(p.reference.name(), "projection-modified");
        assert_eq!(p.pairs, 2 * 19);
        let diffs: Vec<f64> = [1, 2]
            .iter()
            .flat_map(|&seed| {
                Style::ALL.iter().map(move |&style| {
                    sim(seed, style, &p.learner.name()) - sim(seed, style, "projection-modified")
                })
            })
            .collect();
        let wins = diffs.iter().filter(|&&d| d > 0.0).count();
        let losses = diffs.iter().filter(|&&d| d < 0.0).count();
        let s = &p.sign_test;
        assert_eq!(
            (s.better, s.worse, s.ties),
            (wins, losses, 38 - wins - losses)
        );
        assert_eq!(p.sign_test_reverse.better, losses);
        let mean = diffs.iter().sum::<f64>() / 38.0;
        assert!((p.difference.mean - mean).abs() < 1e-12);
        assert!(p.t_test.is_some() && p.seed_t_test.is_some());
        assert_eq!(p.seed_difference.n, 2);
    }
    // The text and the files carry them.
    assert!(report.text().contains("deep-maxent-modified"));
    assert!(
        report
            .paired_text()
            .contains("Against the paper's method (projection-modified)")
    );
    let dir = tempfile::tempdir().unwrap();
    report.write(dir.path()).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("compare-paired.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3);
    assert!(csv.lines().any(|l| l.starts_with(&format!(
        "deep-maxent-modified,projection-modified,38,{},",
        report.paired[2].sign_test.better
    ))));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("compare.json")).unwrap())
            .unwrap();
    assert_eq!(json["paired"][1]["learner"], "deep-maxent-original");
    assert_eq!(
        json["paired"][1]["sign_test"]["better"],
        report.paired[1].sign_test.better
    );
}
