//! Evaluation: how a learned policy is scored, the statistics over seeds, the named seed
//! streams every experiment derives its randomness from, and problems with a known reward.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`score`] | one scoring function: similarity over all states and visit-weighted, drive statistics |
//! | `stats` | mean, sample standard deviation and count over seeds ([`stats::Stat`]), the one-sided tests of "modified beats original" ([`PairedTest`]) |
//! | `scale` | the cost curve of the generic solvers on gridworlds up to a million states (`hwirl bench-scale`) |
//! | `ground_truth` | gridworld and objectworld with known rewards, expected value difference (`hwirl bench-irl`) |
//!
//! ```
//! use hwirl::mdp::HighwayMdp;
//! use hwirl::core::highway::TrafficModel;
//! use hwirl::core::style::Style;
//! use hwirl::eval::{score, visit_weights};
//! use hwirl::policy::TabularPolicy;
//!
//! // A style's own rule is 100% similar to itself, over all states and visit-weighted.
//! let mdp = HighwayMdp::new(TrafficModel::DEFAULT);
//! let weights = visit_weights(&mdp, Style::LN, 0.99);
//! let s = score(&TabularPolicy::from_policy(&Style::LN), Style::LN, &weights);
//! assert_eq!((s.similarity_all, s.similarity_visited), (1.0, 1.0));
//! let other = score(&TabularPolicy::from_policy(&Style::RN), Style::LN, &weights);
//! assert!(other.similarity_all < 1.0);
//! ```

pub(crate) mod ground_truth;
pub(crate) mod scale;
pub(crate) mod score;
pub(crate) mod stats;

pub use ground_truth::{
    BenchConfig, BenchError, BenchProblem, BenchReport, BenchRun, BenchStats, GenerateError,
    Generator, GridworldConfig, ObjectworldConfig, SlipperyGridworld, SlipperyReward, bench,
    bench_problem, gridworld, objectworld, slippery_gridworld, slippery_gridworld_with,
};
pub use scale::{SCALE_CSV_HEADER, ScaleConfig, ScaleError, ScaleReport, ScaleRow, bench_scale};
pub use score::{
    ScoreInput, ScoreReference, ScoreReport, Similarity, agreement, evaluate, policy_visit_weights,
    pooled, score, score_files, visit_weights,
};
pub use stats::{PairedTest, Stat};
