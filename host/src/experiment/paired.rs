//! Table 2's figures over seeds, from the seeds' results: the means over the 19 styles
//! without and with the importance rating (over all states and visit-weighted) as
//! statistics over seeds, the gain (modified minus original) and the tests of "modified
//! beats original" ([`paired_summary`]). `hwirl reproduce`'s Table 2
//! (`crate::report::table2`) and every cell of `hwirl sweep` ([`crate::sweep`]) are this
//! one computation.
//!
//! "Modified beats original" is tested two ways: an exact one-sided sign test over all
//! (style, seed) pairs, and, with two or more seeds, a one-sided paired t-test over the
//! per-seed mean similarities ([`crate::eval::PairedTest`]).

use serde::Serialize;

use crate::eval::score::Similarity;
use crate::eval::stats::{PairedTest, Stat, paired_t, sign_test};
use crate::experiment::{LearnedStyle, SeedReport, StyleReport};

/// The paper's reported mean similarities (Table 2): without and with importance rating.
pub const PAPER_MEAN: Variants<f64> = Variants {
    original: 0.7595,
    modified: 0.8398,
};

/// The paper's number of abstract features (99.9% of the eigenvalue sum).
pub const PAPER_D: usize = 11;

/// A value for each of the two variants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variants<T> {
    /// Without importance rating.
    pub original: T,
    /// With importance rating (rewards scaled by `sqrt(ev)`).
    pub modified: T,
}

/// Statistics over seeds of the two similarities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimilarityStats {
    /// Over all 5000 states.
    pub similarity_all: Stat,
    /// Weighted by the style's visits.
    pub similarity_visited: Stat,
}

/// What [`paired_summary`] computes from the seeds' results.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedSummary {
    /// Means over the 19 styles: statistics over seeds of the per-seed means.
    pub mean: Variants<SimilarityStats>,
    /// Modified minus original: per seed the mean over the styles of the (style, seed)
    /// differences, then statistics over seeds.
    pub gain: SimilarityStats,
    /// Tests of "modified beats original": the sign test over (style, seed) pairs of each
    /// measure, then, with two or more seeds, the paired t-test over per-seed means of
    /// each.
    pub tests: Vec<PairedTest>,
}

/// One measure of a similarity: visit-weighted or over all states.
fn measure(s: &Similarity, visited: bool) -> f64 {
    if visited {
        s.similarity_visited
    } else {
        s.similarity_all
    }
}

/// One variant of a style's results.
fn variant(s: &StyleReport, modified: bool) -> &LearnedStyle {
    if modified { &s.modified } else { &s.original }
}

/// Modified minus original of every style of one seed, in Table 1 order.
fn differences(r: &SeedReport, visited: bool) -> impl Iterator<Item = f64> + '_ {
    r.styles.iter().map(move |s| {
        measure(&s.modified.similarity, visited) - measure(&s.original.similarity, visited)
    })
}

/// Table 2's means, the gain and the tests over `results` (one per seed, each with its
/// 19 styles).
pub fn paired_summary(results: &[SeedReport]) -> PairedSummary {
    // Per-seed means over the 19 styles.
    let per_seed = |modified: bool, visited: bool| -> Vec<f64> {
        results
            .iter()
            .map(|r| {
                r.styles
                    .iter()
                    .map(|s| measure(&variant(s, modified).similarity, visited))
                    .sum::<f64>()
                    / r.styles.len() as f64
            })
            .collect()
    };
    let sim = |modified: bool| SimilarityStats {
        similarity_all: Stat::of(&per_seed(modified, false)),
        similarity_visited: Stat::of(&per_seed(modified, true)),
    };
    // The (style, seed) differences, and per seed their mean over the styles.
    let diffs = |visited: bool| -> Vec<f64> {
        results
            .iter()
            .flat_map(|r| differences(r, visited))
            .collect()
    };
    let gain = |visited: bool| -> Stat {
        let per_seed: Vec<f64> = results
            .iter()
            .map(|r| differences(r, visited).sum::<f64>() / r.styles.len() as f64)
            .collect();
        Stat::of(&per_seed)
    };
    // The differences of the per-seed means (what the t-test pairs).
    let seed_diffs = |visited: bool| -> Vec<f64> {
        per_seed(true, visited)
            .iter()
            .zip(per_seed(false, visited))
            .map(|(m, o)| m - o)
            .collect()
    };
    let mut tests = vec![
        sign_test("(style, seed) pairs, similarity_all", &diffs(false)),
        sign_test("(style, seed) pairs, similarity_visited", &diffs(true)),
    ];
    tests.extend(paired_t(
        "per-seed means, similarity_all",
        &seed_diffs(false),
    ));
    tests.extend(paired_t(
        "per-seed means, similarity_visited",
        &seed_diffs(true),
    ));
    PairedSummary {
        mean: Variants {
            original: sim(false),
            modified: sim(true),
        },
        gain: SimilarityStats {
            similarity_all: gain(false),
            similarity_visited: gain(true),
        },
        tests,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    use hwirl_core::simulator::DriveSummary;
    use hwirl_core::style::Style;

    use crate::experiment::ExperimentConfig;
    use crate::features::map::FeatureMap;
    use crate::features::pca::{Pca, PcaConfig};
    use crate::learn::{Diagnostics, Learned, Trace};
    use crate::policy::TabularPolicy;

    /// A learned variant with the given similarities and convergence.
    fn variant(all: f64, visited: f64, iterations: usize, converged: bool) -> LearnedStyle {
        LearnedStyle {
            similarity: Similarity {
                similarity_all: all,
                similarity_visited: visited,
            },
            drive: DriveSummary::new(),
            policy: TabularPolicy::from_policy(&Style::LN),
            mu_e: Vec::new(),
            learned: Learned {
                table: None,
                policy: Vec::new(),
                w: None,
                diagnostics: Diagnostics {
                    iterations,
                    best_iteration: iterations / 2,
                    converged,
                    distance: Some(0.25),
                    final_t: None,
                    sweeps: 0,
                    capped: 0,
                },
                trace: Trace::none(),
            },
            train_seconds: 0.0,
        }
    }

    /// One seed whose 19 styles have the similarities `sims(i)`: (original all,
    /// modified all, original visited, modified visited).
    fn seed(seed: u64, pca: &Pca, sims: impl Fn(usize) -> [f64; 4]) -> SeedReport {
        let config = ExperimentConfig {
            seed,
            ..ExperimentConfig::default()
        };
        let styles = Style::ALL
            .iter()
            .enumerate()
            .map(|(i, &style)| {
                let [o, m, ov, mv] = sims(i);
                StyleReport {
                    style,
                    test_style: config.test_styles.contains(style),
                    // The original stops at its cap of 40, the modified converges in 7.
                    original: variant(o, ov, 40, false),
                    modified: variant(m, mv, 7, true),
                    own_drive: DriveSummary::new(),
                }
            })
            .collect();
        SeedReport {
            config,
            pca: pca.clone(),
            features: [
                FeatureMap::from_pca(pca, false),
                FeatureMap::from_pca(pca, true),
            ],
            styles,
            demos: Vec::new(),
        }
    }

    /// Two seeds of 19 styles, figures chosen so every aggregate is a short fraction (the
    /// example of `crate::report::table2`'s test too).
    /// Seed 1: original 0.60 everywhere; modified 0.70 on the first 17 styles, 0.50 on MB
    /// (worse) and 0.60 on ROB (a tie). Seed 2: original 0.80, modified 0.90 everywhere.
    /// Visited: original 0.90; modified 0.80 (seed 1) and 0.85 (seed 2), worse throughout.
    pub(crate) fn two_seeds() -> [SeedReport; 2] {
        let pca = PcaConfig::default()
            .fit(&[
                vec![1.0, 0.0, 0.0],
                vec![0.0, 1.0, 0.0],
                vec![0.0, 0.0, 1.0],
            ])
            .unwrap();
        let one = seed(1, &pca, |i| {
            let m = match i {
                17 => 0.50,
                18 => 0.60,
                _ => 0.70,
            };
            [0.60, m, 0.90, 0.80]
        });
        let two = seed(2, &pca, |_| [0.80, 0.90, 0.90, 0.85]);
        [one, two]
    }

    #[test]
    fn the_gain_is_the_mean_over_styles_of_each_seeds_differences() {
        let summary = paired_summary(&two_seeds());
        let close = |got: f64, want: f64| {
            assert!((got - want).abs() < 1e-12, "{got} != {want}");
        };
        // Seed 1: (17 x 0.10 - 0.10 + 0) / 19 = 1.6 / 19; seed 2: 0.10.
        let gain = summary.gain.similarity_all;
        assert_eq!(gain.n, 2);
        close(gain.mean, (1.6 / 19.0 + 0.10) / 2.0);
        close(gain.sd.unwrap(), (0.10 - 1.6 / 19.0) / 2f64.sqrt());
        // The difference of the means, as Table 2 shows them.
        let m = &summary.mean;
        close(
            gain.mean,
            m.modified.similarity_all.mean - m.original.similarity_all.mean,
        );
        // Visited: -0.10 and -0.05.
        close(summary.gain.similarity_visited.mean, -0.075);
        assert_eq!(summary.tests.len(), 4);
    }
}
