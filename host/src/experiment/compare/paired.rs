//! Every learner against the paper's method, paired: on each (style, seed) that both
//! learned, the learner's similarity over all states (Table 2's measure) minus that of
//! the projection method with the importance rating (`projection-modified`, the paper's
//! method, [`REFERENCE`]).
//!
//! The differences are tested with the statistics `hwirl reproduce` uses for "modified
//! beats original" ([`crate::eval::PairedTest`]): the exact one-sided sign test over the
//! (style, seed) pairs, in both directions (the learner beats the reference, the reference
//! beats the learner), and the one-sided paired t-test of "the learner beats the
//! reference" over the pairs and, with two or more seeds, over the per-seed means of the
//! differences (the styles of one seed share its demonstrations' traffic and its basis,
//! so the per-seed test is the cautious one). A run that failed leaves its pair out.

use serde::Serialize;

use crate::eval::stats::{PairedTest, Stat, paired_t, sign_test};
use crate::experiment::compare::{Entry, Run};

/// The reference of the paired comparisons: the paper's method, Abbeel and Ng's projection
/// method on the importance-rated abstract features.
pub const REFERENCE: &str = "projection-modified";

/// One learner against [`REFERENCE`] over the (style, seed) pairs that both learned.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedComparison {
    /// The learner (and variant) compared.
    pub learner: Entry,
    /// The reference it is compared with ([`REFERENCE`]).
    pub reference: Entry,
    /// The (style, seed) pairs that both learned.
    pub pairs: usize,
    /// The learner's similarity over all states minus the reference's, over the pairs.
    pub difference: Stat,
    /// Per seed the mean of that seed's differences, then statistics over seeds.
    pub seed_difference: Stat,
    /// The exact one-sided sign test of "the learner beats the reference" over the pairs:
    /// its `better`, `worse` and `ties` are the learner's wins, losses and ties.
    pub sign_test: PairedTest,
    /// The exact one-sided sign test the other way: "the reference beats the learner"
    /// (its `better` are the learner's losses).
    pub sign_test_reverse: PairedTest,
    /// The one-sided paired t-test of "the learner beats the reference" over the pairs
    /// (absent for fewer than two pairs).
    pub t_test: Option<PairedTest>,
    /// The same over the per-seed mean differences (absent for fewer than two seeds).
    pub seed_t_test: Option<PairedTest>,
}

/// Every entry of `entries` other than [`REFERENCE`] against it, on `runs`; empty when
/// the reference is not among `entries`. `seeds` orders the per-seed means.
pub fn against_reference(entries: &[Entry], seeds: &[u64], runs: &[Run]) -> Vec<PairedComparison> {
    let Some(&reference) = entries.iter().find(|e| e.name() == REFERENCE) else {
        return Vec::new();
    };
    entries
        .iter()
        .filter(|&&e| e != reference)
        .map(|&learner| paired(learner, reference, seeds, runs))
        .collect()
}

/// `learner` against `reference` on `runs`.
fn paired(learner: Entry, reference: Entry, seeds: &[u64], runs: &[Run]) -> PairedComparison {
    // Per seed, the (style) differences of the pairs that both learned, in run order.
    let per_seed: Vec<Vec<f64>> = seeds
        .iter()
        .map(|&seed| {
            runs.iter()
                .filter(|r| r.seed == seed && r.learner == learner)
                .filter_map(|mine| {
                    runs.iter()
                        .find(|r| r.seed == seed && r.style == mine.style && r.learner == reference)
                        .map(|theirs| mine.score.similarity_all - theirs.score.similarity_all)
                })
                .collect()
        })
        .collect();
    let diffs: Vec<f64> = per_seed.iter().flatten().copied().collect();
    let seed_means: Vec<f64> = per_seed
        .iter()
        .filter(|d| !d.is_empty())
        .map(|d| d.iter().sum::<f64>() / d.len() as f64)
        .collect();
    let what = format!(
        "(style, seed) pairs, similarity_all, {} - {}",
        learner.name(),
        reference.name()
    );
    let negated: Vec<f64> = diffs.iter().map(|d| -d).collect();
    PairedComparison {
        learner,
        reference,
        pairs: diffs.len(),
        difference: Stat::of(&diffs),
        seed_difference: Stat::of(&seed_means),
        sign_test: sign_test(&what, &diffs),
        sign_test_reverse: sign_test(
            &format!(
                "(style, seed) pairs, similarity_all, {} - {}",
                reference.name(),
                learner.name()
            ),
            &negated,
        ),
        t_test: paired_t(&what, &diffs),
        seed_t_test: paired_t(
            &format!(
                "per-seed means, similarity_all, {} - {}",
                learner.name(),
                reference.name()
            ),
            &seed_means,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use hwirl_core::style::Style;

    use crate::experiment::ExperimentConfig;
    use crate::experiment::compare::summarize;
    use crate::experiment::compare::tests::seed_of;

    /// Seeds 1 and 2 of `seed_of`, with deep-maxent-original set against
    /// projection-modified: seed 1 +0.10 on the first 17 styles, -0.10 on MB and a tie on
    /// ROB; seed 2 +0.05 on all 19.
    fn deep_against_projection() -> Vec<crate::experiment::compare::SeedComparison> {
        let mut seeds = vec![seed_of(1, 0.0), seed_of(2, 0.1)];
        for s in &mut seeds {
            let reference: Vec<(Style, f64)> = s
                .runs
                .iter()
                .filter(|r| r.learner.name() == REFERENCE)
                .map(|r| (r.style, r.score.similarity_all))
                .collect();
            let seed = s.seed;
            for r in s
                .runs
                .iter_mut()
                .filter(|r| r.learner.name() == "deep-maxent-original")
            {
                let (_, theirs) = reference.iter().find(|(st, _)| *st == r.style).unwrap();
                let i = Style::ALL.iter().position(|&st| st == r.style).unwrap();
                let d = match (seed, i) {
                    (1, 17) => -0.10,
                    (1, 18) => 0.0,
                    (1, _) => 0.10,
                    _ => 0.05,
                };
                r.score.similarity_all = theirs + d;
            }
        }
        seeds
    }

    #[test]
    fn deep_maxent_against_the_papers_method_matches_a_hand_computation() {
        let config = ExperimentConfig {
            seeds: 2,
            ..ExperimentConfig::default()
        };
        let report = summarize(&config, &deep_against_projection());
        // Every entry but the reference, in report order.
        assert_eq!(report.paired.len(), report.learners.len() - 1);
        let deep = report
            .paired
            .iter()
            .find(|p| p.learner.name() == "deep-maxent-original")
            .unwrap();
        assert_eq!(deep.reference.name(), REFERENCE);
        assert_eq!(deep.pairs, 38);
        let close = |got: f64, want: f64, tol: f64| {
            assert!((got - want).abs() < tol, "{got} != {want}");
        };
        // 36 wins, 1 loss, 1 tie: P(X >= 36 | n = 37) = (37 + 1) / 2^37; the other way
        // P(X >= 1 | n = 37) = 1 - 2^-37.
        let s = &deep.sign_test;
        assert_eq!((s.better, s.worse, s.ties), (36, 1, 1));
        close(s.p_value, 38.0 / 2f64.powi(37), 1e-20);
        let r = &deep.sign_test_reverse;
        assert_eq!((r.better, r.worse, r.ties), (1, 36, 1));
        close(r.p_value, 1.0 - 2f64.powi(-37), 1e-12);
        // Mean difference (17 x 0.10 - 0.10 + 0 + 19 x 0.05) / 38 = 2.55 / 38; sum of
        // squares 18 x 0.01 + 19 x 0.0025 = 0.2275, so the sample variance is
        // (0.2275 - 2.55^2 / 38) / 37 and t = mean / (sd / sqrt 38).
        let mean = 2.55 / 38.0;
        let sd = ((0.2275 - 2.55f64.powi(2) / 38.0) / 37.0).sqrt();
        close(deep.difference.mean, mean, 1e-12);
        close(deep.difference.sd.unwrap(), sd, 1e-12);
        let t = deep.t_test.as_ref().unwrap();
        close(t.statistic.unwrap(), mean / (sd / 38f64.sqrt()), 1e-9);
        assert!(t.p_value < 1e-9, "{}", t.p_value);
        // Per seed: 1.6 / 19 and 0.05, so t = (d1 + d2) / (d1 - d2) = 2.55 / 0.65 with one
        // degree of freedom (a Cauchy law): p = 1/2 - atan(t) / pi.
        close(deep.seed_difference.mean, (1.6 / 19.0 + 0.05) / 2.0, 1e-12);
        let st = deep.seed_t_test.as_ref().unwrap();
        close(st.statistic.unwrap(), 2.55 / 0.65, 1e-9);
        close(
            st.p_value,
            0.5 - (2.55f64 / 0.65).atan() / std::f64::consts::PI,
            1e-9,
        );
    }

    #[test]
    fn a_failed_run_leaves_its_pair_out_and_no_reference_means_no_comparison() {
        let mut seeds = deep_against_projection();
        // Seed 2's LN of deep-maxent-original failed (a win of +0.05).
        seeds[1]
            .runs
            .retain(|r| !(r.style == Style::LN && r.learner.name() == "deep-maxent-original"));
        let config = ExperimentConfig {
            seeds: 2,
            ..ExperimentConfig::default()
        };
        let report = summarize(&config, &seeds);
        let deep = report
            .paired
            .iter()
            .find(|p| p.learner.name() == "deep-maxent-original")
            .unwrap();
        assert_eq!(deep.pairs, 37);
        assert_eq!(deep.sign_test.better, 35);
        // Without projection-modified among the entries there is nothing to pair with.
        let entries: Vec<Entry> = config
            .compare
            .entries()
            .into_iter()
            .filter(|e| e.name() != REFERENCE)
            .collect();
        assert!(against_reference(&entries, &report.seeds, &report.runs).is_empty());
    }
}
