//! What the int16 reward section does to a learned reward: the largest error of the
//! dequantized table against the f64 reward, relative to the reward's largest magnitude,
//! and the share of states where the optimal policies of the two agree (each from the
//! host's f64 value iteration, [`crate::solve::value_iteration`], at the same tolerance).
//!
//! `hwirl reproduce` reports it for every image it writes, `hwirl export --with-reward`
//! for the one it writes; the reward may be linear in the features (`phi . w`) or a
//! non-linear table (deep-maxent's), the image holds both the same way.
//!
//! ```
//! use hwirl::core::highway::{ACTIONS, STATES};
//! use hwirl::image::check_reward_quantization;
//! use hwirl::mdp::HighwayMdp;
//!
//! let mdp = HighwayMdp::default();
//! let reward: Vec<f64> = (0..STATES * ACTIONS).map(|p| -((p % 7) as f64)).collect();
//! // A table off by a quarter of a unit on every pair changes no decision.
//! let shifted: Vec<f64> = reward.iter().map(|r| r + 0.25).collect();
//! let check = check_reward_quantization(&mdp, &reward, &shifted, 0.9, 1e-6).unwrap();
//! assert_eq!(check.policy_agreement, 1.0);
//! assert!((check.relative_error - 0.25 / 6.0).abs() < 1e-12);
//! ```

use hwirl_core::highway::{Action, State};
use hwirl_core::projection::RewardTable;
use serde::Serialize;

use crate::mdp::{Mdp, Reward};
use crate::solve::{SolveError, ViConfig, value_iteration};

/// How far a dequantized reward table is from the reward it was quantized from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RewardQuantizationReport {
    /// `max |r|` of the f64 reward.
    pub max_abs: f64,
    /// `max |r_dequantized - r|` over every pair.
    pub max_error: f64,
    /// `max_error / max_abs` (0 for a reward that is 0 everywhere).
    pub relative_error: f64,
    /// Share of states where the optimal policy of the dequantized table takes the f64
    /// reward's optimal policy's action, in `[0, 1]`.
    pub policy_agreement: f64,
}

/// The reward section of an image as f64 values in pair-index order, each the f32 value
/// the vehicle reads ([`RewardTable::reward`]).
pub fn dequantized_reward(table: &RewardTable<'_>) -> Vec<f64> {
    State::all()
        .flat_map(|s| Action::ALL.map(|a| f64::from(table.reward(s, a))))
        .collect()
}

/// Compare `dequantized` (the reward section read back) with `reward` (what was
/// quantized) on `mdp` at discount `gamma`: both are solved by value iteration to the
/// tolerance `vi_tolerance * max|r| / (1 - gamma)` (the best responses' rule,
/// [`crate::learn::IrlConfig::vi_tolerance`]).
///
/// # Errors
/// [`SolveError`] when a reward does not have one value per pair of `mdp`, or the
/// discount or tolerance is out of range.
pub fn check_reward_quantization<M: Mdp + ?Sized>(
    mdp: &M,
    reward: &[f64],
    dequantized: &[f64],
    gamma: f64,
    vi_tolerance: f64,
) -> Result<RewardQuantizationReport, SolveError> {
    let max_abs = reward.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let max_error = dequantized
        .iter()
        .zip(reward)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let solve = |r: &[f64]| -> Result<Vec<u8>, SolveError> {
        let r = Reward::new(r.to_vec(), mdp.num_actions())?;
        let vi = ViConfig {
            gamma,
            tolerance: (vi_tolerance * r.max_abs() / (1.0 - gamma)).max(f64::MIN_POSITIVE),
            max_sweeps: 1_000_000,
        };
        Ok(value_iteration(mdp, &r, &vi, None)?.policy)
    };
    let (float, quantized) = (solve(reward)?, solve(dequantized)?);
    let same = float.iter().zip(&quantized).filter(|(a, b)| a == b).count();
    Ok(RewardQuantizationReport {
        max_abs,
        max_error,
        relative_error: if max_abs > 0.0 {
            max_error / max_abs
        } else {
            0.0
        },
        policy_agreement: same as f64 / float.len().max(1) as f64,
    })
}
