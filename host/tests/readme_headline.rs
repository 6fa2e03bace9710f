//! The paper's headline as README.md states it for the default command (`hwirl reproduce`,
//! seed 1): d = 16 abstract features, the importance rating raises the mean all-state
//! similarity (82.9% -> 86.0%; 80.6% -> 88.9% visited), modified beats original on all 19
//! styles (18 of 19 visited), and all 38 learning runs stop at the iteration cap, which
//! the text says. The experiment runs once (7 s in a debug build); every claim
//! is checked on that one run.

use hwirl::experiment::ExperimentConfig;
use hwirl::report::table2::table_text;
use hwirl::report::{ReproduceConfig, reproduce};

/// Percent with one decimal, as README writes it.
fn pct1(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

#[test]
fn the_default_run_gives_the_readme_headline() {
    let out = tempfile::tempdir().unwrap();
    let mut experiment = ExperimentConfig::default();
    // Strips and images change no figure; they only cost time here.
    experiment.output.strips = false;
    experiment.output.images = false;
    let config = ReproduceConfig::new(experiment, out.path());
    let report = reproduce(&config, &|| {}).unwrap();
    let text = table_text(&report);
    println!("{text}");

    // "our d is 16, not 11".
    assert_eq!(report.seeds, [1]);
    assert_eq!(report.d, 16, "README: d = 16");

    // The direction: the rating raises the mean similarity over all states (and visited).
    let m = &report.mean;
    let (orig, modi) = (
        m.original.similarity_all.mean,
        m.modified.similarity_all.mean,
    );
    assert!(modi > orig, "modified {modi} is not above original {orig}");
    assert!(m.modified.similarity_visited.mean > m.original.similarity_visited.mean);
    // "The default command (seed 1 alone) prints 82.9% / 86.0%, and 80.6% / 88.9% visited."
    assert_eq!(
        [
            pct1(orig),
            pct1(modi),
            pct1(m.original.similarity_visited.mean),
            pct1(m.modified.similarity_visited.mean),
        ],
        ["82.9", "86.0", "80.6", "88.9"],
        "README's seed-1 figures moved: update README (What we measured)"
    );

    // "modified beats original on all 19 styles there (18 of 19 weighted by visits)".
    let [sign, sign_visited] = [&report.tests[0], &report.tests[1]];
    assert_eq!(sign.pairs, "(style, seed) pairs, similarity_all");
    assert_eq!(sign.better + sign.worse + sign.ties, 19);
    assert!(
        sign.better >= 19,
        "modified better on only {} of 19 styles (README: all 19)",
        sign.better
    );
    assert_eq!(
        sign_visited.pairs,
        "(style, seed) pairs, similarity_visited"
    );
    assert!(
        sign_visited.better >= 18,
        "modified better on only {} of 19 styles visited (README: 18)",
        sign_visited.better
    );

    // "all 38 learning runs of `hwirl reproduce` (seed 1) stop at the 40-iteration cap,
    // which its text says".
    let mut runs = 0;
    let mut capped = 0;
    for s in &report.styles {
        for v in [&s.original, &s.modified] {
            runs += v.converged.len();
            capped += v.converged.iter().filter(|&&c| !c).count();
            assert!(v.iterations.iter().all(|&i| i == 40), "{}", s.style);
        }
    }
    assert_eq!((runs, capped), (38, 38));
    assert!(
        text.contains("projection: NOT CONVERGED in any of the 38 learning runs"),
        "{text}"
    );
}
