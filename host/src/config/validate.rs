//! The range checks of a configuration that its types do not make: every error names its
//! dotted key.

use hwirl_core::projection::MAX_FEATURES;
use hwirl_core::simulator::MAX_DRIVE_STEPS;
use hwirl_core::style::Style;

use super::Problem;
use crate::experiment::ExperimentConfig;
use crate::io::{MAX_DEMO_STEPS, MAX_DEMOS_PER_STYLE, MAX_SEEDS};

/// A setting's value as the [`Problem`] of being out of `rule`: a number as
/// [`Problem::Range`], a count as [`Problem::Count`].
trait OutOfRange {
    /// The problem of this value, out of `rule`.
    fn out_of(self, rule: &'static str) -> Problem;
}

impl OutOfRange for f64 {
    fn out_of(self, rule: &'static str) -> Problem {
        Problem::Range { rule, got: self }
    }
}

impl OutOfRange for usize {
    fn out_of(self, rule: &'static str) -> Problem {
        Problem::Count { rule, got: self }
    }
}

impl OutOfRange for u32 {
    fn out_of(self, rule: &'static str) -> Problem {
        Problem::Count {
            rule,
            got: self as usize,
        }
    }
}

/// Check every range of a configuration: `Err((key, problem))` for the first value out of
/// range.
///
/// # Errors
/// The dotted key and what is wrong with its value ([`Problem::Range`],
/// [`Problem::Count`] or [`Problem::NoLearner`]).
pub fn validate(c: &ExperimentConfig) -> Result<(), (String, Problem)> {
    fn check(
        ok: bool,
        key: &'static str,
        rule: &'static str,
        got: impl OutOfRange,
    ) -> Result<(), (String, Problem)> {
        if ok {
            Ok(())
        } else {
            Err((key.to_owned(), got.out_of(rule)))
        }
    }
    /// A count in `1..=max` (the limits of the budget, [`crate::io`]).
    fn count(key: &'static str, got: u64, max: u64) -> Result<(), (String, Problem)> {
        if (1..=max).contains(&got) {
            Ok(())
        } else {
            Err((key.to_owned(), Problem::Bounds { min: 1, max, got }))
        }
    }
    check((0.0..1.0).contains(&c.gamma), "gamma", "in [0, 1)", c.gamma)?;
    count("seeds", c.seeds as u64, MAX_SEEDS as u64)?;
    let drive = u64::from(MAX_DRIVE_STEPS);
    count("demo_steps", c.demo_steps.into(), MAX_DEMO_STEPS)?;
    count(
        "demos_per_style",
        c.demos_per_style.into(),
        MAX_DEMOS_PER_STYLE.into(),
    )?;
    let per_style = u64::from(c.demo_steps) * u64::from(c.demos_per_style);
    if per_style > MAX_DEMO_STEPS {
        return Err((
            "demo_steps".to_owned(),
            Problem::DemoSteps { product: per_style },
        ));
    }
    check(
        (0.0..=1.0).contains(&c.demo_noise),
        "demo_noise",
        "in [0, 1]",
        c.demo_noise,
    )?;
    count("eval_steps", c.eval_steps.into(), drive)?;
    let basis = Style::ALL.len() - c.test_styles.len();
    check(
        basis >= 2,
        "test_styles",
        "at most 17 styles (the PCA needs two)",
        c.test_styles.len(),
    )?;
    // A vehicle image's projection holds at most MAX_FEATURES abstract features, and the
    // PCA of a basis of n styles can keep n - 1: with fewer than two test styles the run
    // would fail at its images, after all the work (the rule's text says 2 and 16).
    const MIN_TEST_STYLES: usize = Style::ALL.len() - 1 - MAX_FEATURES;
    const _: () = assert!(MIN_TEST_STYLES == 2 && MAX_FEATURES == 16);
    check(
        !c.output.images || c.test_styles.len() >= MIN_TEST_STYLES,
        "test_styles",
        "at least 2 styles while output.images is on (a vehicle image holds at most 16 \
         abstract features, and the PCA of 18 or 19 basis styles can keep 17 or 18)",
        c.test_styles.len(),
    )?;
    if c.compare.learners.is_empty() {
        return Err(("compare.learners".to_owned(), Problem::NoLearner));
    }
    let share = c.pca.variance_share;
    check(
        share > 0.0 && share <= 1.0,
        "pca.variance_share",
        "in (0, 1]",
        share,
    )?;
    // Each learner's settings are checked by their own type (one check for every entry
    // point: configurations, `--set`, Python, the library).
    c.learn.check().map_err(|e| {
        let problem = Problem::Range {
            rule: e.rule,
            got: e.got,
        };
        (e.dotted_key(), problem)
    })?;
    Ok(())
}
