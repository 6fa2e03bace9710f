//! The range checks of a configuration that its types do not make: every error names its
//! dotted key.

use std::fmt;

use hwirl_core::style::Style;

use crate::experiment::ExperimentConfig;

/// Check every range of a configuration: `Err((key, problem))` for the first value out of
/// range.
///
/// # Errors
/// The dotted key and what is wrong with its value.
pub fn validate(c: &ExperimentConfig) -> Result<(), (String, String)> {
    fn check(
        ok: bool,
        key: &'static str,
        rule: &str,
        got: impl fmt::Display,
    ) -> Result<(), (String, String)> {
        if ok {
            Ok(())
        } else {
            Err((key.to_owned(), format!("must be {rule}, got {got}")))
        }
    }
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
    check(
        !c.compare.learners.is_empty(),
        "compare.learners",
        "at least one learner (`hwirl learners` lists them)",
        "none",
    )?;
    let share = c.pca.variance_share;
    check(
        share > 0.0 && share <= 1.0,
        "pca.variance_share",
        "in (0, 1]",
        share,
    )?;
    // Each learner's settings are checked by their own type (one check for every entry
    // point: configurations, `--set`, Python, the library).
    c.learn.check().map_err(|e| (e.dotted_key(), e.problem()))?;
    Ok(())
}
