//! One scoring function for a learned highway policy: its similarity to a style over all
//! states (the paper's measure) and weighted by the style's own visit frequency, and the
//! statistics of a long evaluation drive.
//!
//! ```
//! use hwirl::core::highway::TrafficModel;
//! use hwirl::core::style::Style;
//! use hwirl::mdp::HighwayMdp;
//! use hwirl::policy::TabularPolicy;
//! use hwirl::eval::{score, visit_weights};
//!
//! let mdp = HighwayMdp::new(TrafficModel::DEFAULT);
//! let weights = visit_weights(&mdp, Style::LN, 0.99);
//! let own = TabularPolicy::from_policy(&Style::LN);
//! let s = score(&own, Style::LN, &weights);
//! assert_eq!((s.similarity_all, s.similarity_visited), (1.0, 1.0));
//! ```

use hwirl_core::highway::{ACTIONS, PAIRS, STATES, TrafficModel};
use hwirl_core::simulator::DriveSummary;
use hwirl_core::start::StartModel;
use hwirl_core::style::{Policy, Style};
use serde::Serialize;

use std::path::{Path, PathBuf};

use crate::demo::drive::episode_of;
use crate::demo::drive::{DriveConfig, drive_steps, parse_trajectory};
use crate::folder::read_demonstrations;
use crate::io::files::{CsvFile, InputError};
use crate::mdp::HighwayMdp;
use crate::policy::TabularPolicy;
use crate::solve::{OccupancyConfig, PolicyRef, empirical_zeta, occupancy};

/// The two similarities of one learned policy to a style (or their means).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Similarity {
    /// Over all 5000 states (the paper's measure), a fraction in [0, 1].
    pub similarity_all: f64,
    /// Weighted by the style's own discounted state-visit frequency, a fraction in [0, 1].
    pub similarity_visited: f64,
}

/// The similarities of `policy` to `style`'s rule; `weights` are the style's visit
/// frequencies ([`visit_weights`]).
pub fn score(policy: &TabularPolicy, style: Style, weights: &[f64]) -> Similarity {
    agreement(policy, &TabularPolicy::from_policy(&style), weights)
}

/// The similarities of `policy` to any `reference` policy: the share of all states where
/// both choose the same action, and the same weighted by `weights` (one per state).
pub fn agreement(policy: &TabularPolicy, reference: &TabularPolicy, weights: &[f64]) -> Similarity {
    Similarity {
        similarity_all: policy.similarity(reference),
        similarity_visited: policy.weighted_similarity(reference, weights),
    }
}

/// The pooled record of several drives (counts summed, so the rates are over all their
/// steps): the mean of drives of equal length.
pub fn pooled<'a>(drives: impl IntoIterator<Item = &'a DriveSummary>) -> DriveSummary {
    let mut out = DriveSummary::new();
    for d in drives {
        out.merge(d);
    }
    out
}

/// Drive `policy` as `drive` says (an experiment's evaluation drive:
/// [`crate::ExperimentConfig::drive_config`]): the drive's record (collisions, time per
/// lane, off-road share), summarised as it runs.
pub fn evaluate<P: Policy + ?Sized>(policy: &P, drive: &DriveConfig) -> DriveSummary {
    let Ok(summary) = drive_steps(policy, drive, |_| Ok::<(), std::convert::Infallible>(()));
    summary
}

/// The discounted state-visit frequency of a style's rule policy (exact).
pub fn visit_weights(mdp: &HighwayMdp, style: Style, gamma: f64) -> Vec<f64> {
    policy_visit_weights(mdp, &TabularPolicy::from_policy(&style), gamma)
}

/// The discounted state-visit frequency of any highway policy from the start
/// distribution (exact), summing to 1.
pub fn policy_visit_weights(mdp: &HighwayMdp, policy: &TabularPolicy, gamma: f64) -> Vec<f64> {
    let policy = policy.indices();
    let occ = occupancy(
        mdp,
        PolicyRef::Deterministic(&policy),
        &OccupancyConfig {
            gamma,
            tolerance: 1e-12,
            max_steps: 1_000_000,
        },
    );
    occ.zeta
        .chunks_exact(ACTIONS)
        .map(|row| row.iter().sum())
        .collect()
}

/// What `hwirl score` compares a policy with.
#[derive(Debug, Clone, PartialEq)]
pub enum ScoreReference {
    /// A style's rule.
    Style(Style),
    /// Another policy file (`state,action`, every highway state).
    Policy(PathBuf),
}

/// `hwirl score`: a policy file against a style or another policy file.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreInput {
    /// The policy scored (`state,action`, every highway state).
    pub policy: PathBuf,
    /// What it is compared with.
    pub reference: ScoreReference,
    /// Weigh the states by the discounted visit frequency of this demonstration (a drive,
    /// `t,lane,d1,d2,d3,action`, or generic demonstrations, `episode,t,state,action`)
    /// instead of the reference's own exact visit frequency.
    pub visits: Option<PathBuf>,
    /// Discount of the visit frequencies.
    pub gamma: f64,
    /// Traffic model of the reference's exact visit frequencies.
    pub traffic: TrafficModel,
    /// Start distribution of the reference's exact visit frequencies.
    pub start: StartModel,
}

/// What `hwirl score` prints (`--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreReport {
    /// The policy file scored.
    pub policy: String,
    /// The reference: a style's name or a policy file.
    pub reference: String,
    /// Where the visit weights come from: `reference` (its exact discounted visits from
    /// the start distribution) or the demonstration file.
    pub weights: String,
    /// States where both policies choose the same action.
    pub agreeing_states: usize,
    /// States in all.
    pub states: usize,
    /// The two similarities.
    #[serde(flatten)]
    pub similarity: Similarity,
}

impl ScoreReport {
    /// The one-line summary.
    pub fn line(&self) -> String {
        format!(
            "{} vs {}: same action in {} of {} states ({:.1}%), {:.1}% weighted by {}",
            self.policy,
            self.reference,
            self.agreeing_states,
            self.states,
            100.0 * self.similarity.similarity_all,
            100.0 * self.similarity.similarity_visited,
            if self.weights == "reference" {
                format!("{}'s own visits", self.reference)
            } else {
                format!("the visits of {}", self.weights)
            }
        )
    }
}

/// Score a policy file with [`agreement`] (the scoring function every experiment uses).
///
/// # Errors
/// An [`InputError`] naming the file and line of a bad policy or demonstration file.
pub fn score_files(request: &ScoreInput) -> Result<ScoreReport, InputError> {
    let policy = TabularPolicy::read_csv(&request.policy)?;
    let (reference, name) = match &request.reference {
        ScoreReference::Style(style) => {
            (TabularPolicy::from_policy(style), style.name().to_owned())
        }
        ScoreReference::Policy(path) => {
            (TabularPolicy::read_csv(path)?, path.display().to_string())
        }
    };
    let (weights, source) = match &request.visits {
        Some(path) => (
            demonstration_visits(path, request.gamma)?,
            path.display().to_string(),
        ),
        None => (
            policy_visit_weights(
                &HighwayMdp::with_start(request.traffic, request.start),
                &reference,
                request.gamma,
            ),
            "reference".to_owned(),
        ),
    };
    let similarity = agreement(&policy, &reference, &weights);
    Ok(ScoreReport {
        policy: request.policy.display().to_string(),
        reference: name,
        weights: source,
        agreeing_states: (similarity.similarity_all * STATES as f64).round() as usize,
        states: STATES,
        similarity,
    })
}

/// The discounted state-visit frequency of a demonstration file: a drive
/// (`t,lane,d1,d2,d3,action`) or generic demonstrations (`episode,t,state,action`) on the
/// highway's state indices, told apart by the header.
fn demonstration_visits(path: &Path, gamma: f64) -> Result<Vec<f64>, InputError> {
    let csv = CsvFile::read(path)?;
    let episodes = if csv.header().first().is_some_and(|h| h == "episode") {
        read_demonstrations(&csv, STATES, ACTIONS)?
    } else {
        vec![episode_of(&parse_trajectory(&csv)?)]
    };
    let zeta = empirical_zeta(
        episodes.iter().map(|e| e.iter().copied()),
        ACTIONS,
        PAIRS,
        gamma,
    )
    // The episodes were read with the highway's bounds, or are highway steps.
    .expect("demonstrations within the highway");
    Ok(zeta
        .chunks_exact(ACTIONS)
        .map(|row| row.iter().sum())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooled_drives_are_the_mean_of_equal_drives() {
        let drive = |seed| DriveConfig {
            seed,
            ..DriveConfig::default()
        };
        let a = evaluate(&Style::LA, &drive(3));
        let b = evaluate(&Style::LA, &drive(4));
        let m = pooled([&a, &b]);
        assert_eq!(m.steps(), 2400);
        let mean = (a.collision_rate() + b.collision_rate()) / 2.0;
        assert!((m.collision_rate() - mean).abs() < 1e-15);
        assert!((m.lane_fraction().iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_policy_scores_one_against_itself_and_less_against_another_style() {
        let mdp = HighwayMdp::new(TrafficModel::DEFAULT);
        let w = visit_weights(&mdp, Style::MN, 0.99);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let s = score(&TabularPolicy::from_policy(&Style::MN), Style::MN, &w);
        assert_eq!(s.similarity_all, 1.0);
        let other = score(&TabularPolicy::from_policy(&Style::LA), Style::MN, &w);
        assert!(other.similarity_all < 1.0);
    }
}
