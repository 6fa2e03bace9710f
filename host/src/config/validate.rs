//! The range checks of a configuration that its types do not make: every error names its
//! dotted key.

use hwirl_core::style::Style;

use super::Problem;
use crate::experiment::ExperimentConfig;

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
pub fn validate(c: &ExperimentConfig) -> Result<(), (&'static str, Problem)> {
    fn check(
        ok: bool,
        key: &'static str,
        rule: &'static str,
        got: impl OutOfRange,
    ) -> Result<(), (&'static str, Problem)> {
        if ok {
            Ok(())
        } else {
            Err((key, got.out_of(rule)))
        }
    }
    let positive = |x: f64| x.is_finite() && x > 0.0;
    check((0.0..1.0).contains(&c.gamma), "gamma", "in [0, 1)", c.gamma)?;
    check(c.seeds >= 1, "seeds", "at least 1", c.seeds)?;
    check(c.demo_steps > 0, "demo_steps", "at least 1", c.demo_steps)?;
    check(
        c.demos_per_style > 0,
        "demos_per_style",
        "at least 1",
        c.demos_per_style,
    )?;
    check(
        (0.0..=1.0).contains(&c.demo_noise),
        "demo_noise",
        "in [0, 1]",
        c.demo_noise,
    )?;
    check(c.eval_steps > 0, "eval_steps", "at least 1", c.eval_steps)?;
    let basis = Style::ALL.len() - c.test_styles.len();
    check(
        basis >= 2,
        "test_styles",
        "at most 17 styles (the PCA needs two)",
        c.test_styles.len(),
    )?;
    if c.compare.learners.is_empty() {
        return Err(("compare.learners", Problem::NoLearner));
    }
    let share = c.pca.variance_share;
    check(
        share > 0.0 && share <= 1.0,
        "pca.variance_share",
        "in (0, 1]",
        share,
    )?;
    let irl = &c.learn.irl;
    check(
        positive(irl.epsilon),
        "learn.irl.epsilon",
        "positive",
        irl.epsilon,
    )?;
    check(
        irl.max_iterations > 0,
        "learn.irl.max_iterations",
        "at least 1",
        irl.max_iterations,
    )?;
    check(
        positive(irl.vi_tolerance),
        "learn.irl.vi_tolerance",
        "positive",
        irl.vi_tolerance,
    )?;
    check(
        positive(irl.occupancy_tolerance),
        "learn.irl.occupancy_tolerance",
        "positive",
        irl.occupancy_tolerance,
    )?;
    let m = &c.learn.maxent;
    check(
        positive(m.gradient_tolerance),
        "learn.maxent.gradient_tolerance",
        "positive",
        m.gradient_tolerance,
    )?;
    check(
        m.max_iterations > 0,
        "learn.maxent.max_iterations",
        "at least 1",
        m.max_iterations,
    )?;
    check(
        m.max_evaluations > 0,
        "learn.maxent.max_evaluations",
        "at least 1",
        m.max_evaluations,
    )?;
    check(m.memory > 0, "learn.maxent.memory", "at least 1", m.memory)?;
    check(
        m.l2.is_finite() && m.l2 >= 0.0,
        "learn.maxent.l2",
        "finite and at least 0",
        m.l2,
    )?;
    check(
        positive(m.soft_vi_tolerance),
        "learn.maxent.soft_vi_tolerance",
        "positive",
        m.soft_vi_tolerance,
    )?;
    check(
        positive(m.occupancy_tolerance),
        "learn.maxent.occupancy_tolerance",
        "positive",
        m.occupancy_tolerance,
    )?;
    let w = &c.learn.mwal;
    check(
        w.iterations > 0,
        "learn.mwal.iterations",
        "at least 1",
        w.iterations,
    )?;
    if let Some(beta) = w.beta {
        check(
            beta > 0.0 && beta < 1.0,
            "learn.mwal.beta",
            "in (0, 1)",
            beta,
        )?;
    }
    check(
        positive(w.vi_tolerance),
        "learn.mwal.vi_tolerance",
        "positive",
        w.vi_tolerance,
    )?;
    check(
        positive(w.occupancy_tolerance),
        "learn.mwal.occupancy_tolerance",
        "positive",
        w.occupancy_tolerance,
    )?;
    Ok(())
}
