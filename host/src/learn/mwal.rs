//! Multiplicative weights apprenticeship learning (MWAL; Syed and Schapire, "A
//! Game-Theoretic Approach to Apprenticeship Learning", NIPS 2007), over any feature map.
//!
//! # The game
//!
//! MWAL assumes the true reward is a convex combination `w . phi` of features whose signs
//! are known (`w` in the simplex), and plays the zero-sum game
//!
//! `v* = max_psi min_w w . (mu(psi) - mu_E)`:
//!
//! the reward player updates its weights `W` by multiplicative weights (Freund and
//! Schapire, "Adaptive game playing using multiplicative weights", 1999), and the policy
//! player best-responds to each `W` by solving the MDP for the reward `phi w` (value
//! iteration, [`best_response`]). After `T` rounds the uniform mixture of the `T` policies
//! is within `O(sqrt(ln k / T))` of `v*` (Syed and Schapire, Thm. 2).
//!
//! **Signed features.** hwirl's features (PCA components) have arbitrary signs, so the game
//! is played over the `2k` features `[phi, -phi]`. A point `W = (W+, W-)` of the `2k`
//! simplex gives the weights `w_j = W+_j - W-_j` on the `k` features, and these cover the
//! whole L1 ball `|w|_1 <= 1` (any `w` in it is reached with
//! `W+_j = max(w_j, 0) + s`, `W-_j = max(-w_j, 0) + s`, `s = (1 - |w|_1) / (2k)`). The
//! margin of a policy over the `2k` features is
//! `min_i (+-(mu - mu_E))_i = -|mu - mu_E|_inf <= 0`: with unknown signs MWAL cannot beat
//! the expert on every feature, and it matches the expert in the L-infinity norm, the dual
//! of the L1 ball: for every reward `phi w` with `|w|_1 <= 1`,
//! `|w . (mu - mu_E)| <= |mu - mu_E|_inf`.
//!
//! **Normalisation.** Multiplicative weights needs losses in `[0, 1]`. The paper assumes
//! `phi` in `[-1, 1]^k` and unnormalised feature expectations, and uses
//! `G(i, mu) = ((1 - gamma)(mu_i - mu_E,i) + 2) / 4`. In hwirl `mu = phi^T zeta - offset`
//! with `zeta` summing to 1 (the `1 - gamma` is already in `zeta`), so the difference
//! `d = mu - mu_E = phi^T (zeta - zeta_E)` does not depend on the offset. With
//! `c = max |phi_i(s, a)|` over every pair and feature, `|(phi^T zeta)_i| <= c` for every
//! occupancy, and `|(phi^T zeta_E)_i| = |mu_E,i + offset_i|`, which is at most `c` when
//! `zeta_E` is a distribution (as [`crate::solve::empirical_zeta`] makes it). So
//!
//! `|d_i| <= B = c + max_i |mu_E,i + offset_i|` (`<= 2c`), and
//! `G(i, mu) = (1 + s_i d_i / B) / 2` in `[0, 1]`,
//!
//! with `s_i = +1` on `phi` and `-1` on `-phi`. For `c = 1` and a distribution `zeta_E`
//! at the bound, `B = 2` and this is the paper's `G`. `B` holds for any `mu_E`, not only
//! one from a distribution; `G` is clamped to `[0, 1]` against rounding. One scale serves
//! every feature: a scale per feature would change the reward class (it would undo the
//! importance rating's `sqrt(ev_i)`).
//!
//! **The update** (the paper's Algorithm 1): `W^1` uniform; in round `t`, `w^t` from
//! `W^t`, `pi^t` the best response to `phi w^t` (warm-started from the previous values),
//! `mu^t` its exact feature expectation, and `W_i^(t+1) ~ W_i^t beta^G(i, mu^t)` with
//! `beta = 1 / (1 + sqrt(2 ln(2k) / T))` ([`paper_beta`]; the paper's `ln k` with `2k`
//! features). The first policy is the best response to `w = 0`, i.e. any policy (value
//! iteration's ties give action 0 everywhere).
//!
//! **The guarantee, checked on every run.** With `Delta_T = sqrt(2 ln(2k) / T) + ln(2k) / T`
//! (Freund and Schapire, Cor. 4), the mixture's margin satisfies
//!
//! `margin(mu_bar) >= (1 / T) sum_t w^t . (mu^t - mu_E) - 2 B Delta_T`
//!
//! ([`MwalReport::mixture_margin`], [`MwalReport::mean_response`],
//! [`MwalReport::regret`]), and every best response's `w^t . (mu^t - mu_E)` is at least
//! `v*` (up to the value-iteration tolerance), so `v*` lies between the mixture's margin
//! and [`MwalReport::upper_bound`].
//!
//! # The output
//!
//! MWAL's guarantee is for the mixed policy (draw one of the `T` policies at the start and
//! follow it), whose feature expectation is the average [`MwalReport::mixture_mu`]. hwirl
//! stores one deterministic table per style, so the output policy ([`MwalReport::best`])
//! is the iterate with the best margin over the `2k` features, i.e. the smallest
//! `|mu^t - mu_E|_inf`: that is the game's own objective restricted to the deterministic
//! policies found, so the output's margin bounds its value loss against the expert for
//! every reward in the L1 ball, as the mixture's margin does for the mixture. (Abbeel and
//! Ng's closest-in-Euclidean-distance output, [`crate::learn::abbeel_ng`], is the same choice for the
//! L2 ball their weights live in; each iteration also records that distance.) Ties go to
//! the earliest iterate. Everything is deterministic: no randomness is used.

use serde::Serialize;

use crate::features::map::FeatureMap;
use crate::learn::abbeel_ng::{IrlConfig, best_response, feature_expectation_capped};
use crate::learn::settings::{
    LearnerConfig, SettingError, require, require_at_least_one, require_positive,
};
use crate::learn::{
    Diagnostics, LearnError, Learned, Learner, LearnerConfigs, LearnerError, Problem, Trace,
};

/// Settings of an MWAL run (section `learn.mwal`). The defaults are the documented ones
/// of hwirl; the discount comes from the [`Problem`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct MwalConfig {
    /// Rounds `T` (policies computed, the first one for `w = 0` included). Default 40: on
    /// the highway one run then costs about what a 40-iteration projection run costs (the
    /// best responses dominate both), and the run's own certificate
    /// ([`MwalReport::upper_bound`] minus [`MwalReport::mixture_margin`]) is reported.
    pub iterations: usize,
    /// The multiplicative factor `beta` in `(0, 1)`; `None` (the default) is the paper's
    /// `1 / (1 + sqrt(2 ln(2k) / T))` ([`paper_beta`]), for which the regret bound holds.
    pub beta: Option<f64>,
    /// Value iteration's sup-norm tolerance relative to the value scale, as
    /// [`IrlConfig::vi_tolerance`]. Default 1e-5.
    pub vi_tolerance: f64,
    /// L1 accuracy of every exact occupancy. Default 1e-10.
    pub occupancy_tolerance: f64,
    /// Compute every policy's `mu` from the demonstrations' own first states, as
    /// [`IrlConfig::empirical_start`]. Default false.
    pub empirical_start: bool,
}

impl Default for MwalConfig {
    fn default() -> Self {
        let irl = IrlConfig::default();
        MwalConfig {
            iterations: 40,
            beta: None,
            vi_tolerance: irl.vi_tolerance,
            occupancy_tolerance: irl.occupancy_tolerance,
            empirical_start: false,
        }
    }
}

impl LearnerConfig for MwalConfig {
    const SECTION: &'static str = "mwal";

    fn check(&self) -> Result<(), SettingError> {
        require_at_least_one::<Self>(&[("iterations", self.iterations)])?;
        if let Some(beta) = self.beta {
            require::<Self>(beta > 0.0 && beta < 1.0, "beta", "in (0, 1)", beta)?;
        }
        require_positive::<Self>(&[
            ("vi_tolerance", self.vi_tolerance),
            ("occupancy_tolerance", self.occupancy_tolerance),
        ])
    }
}

/// The paper's `beta = 1 / (1 + sqrt(2 ln n / T))` for `n` experts (here `2k` signed
/// features) and `T` rounds.
pub fn paper_beta(n: usize, rounds: usize) -> f64 {
    1.0 / (1.0 + (2.0 * (n as f64).ln() / rounds as f64).sqrt())
}

/// Freund and Schapire's regret per round `sqrt(2 ln n / T) + ln n / T`, in units of the
/// loss (which lies in `[0, 1]`), for the paper's `beta`.
pub fn regret_per_round(n: usize, rounds: usize) -> f64 {
    let ln_n = (n as f64).ln();
    let t = rounds as f64;
    (2.0 * ln_n / t).sqrt() + ln_n / t
}

/// Why an MWAL run was refused: the reasons every learner shares, or MWAL's own.
pub type MwalError = LearnerError<MwalRefusal>;

/// MWAL's own reasons to refuse a run.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MwalRefusal {
    /// The paper's multiplicative factor for this number of features and rounds is not in
    /// `(0, 1)` (it always is for at least one feature and one round).
    #[error("beta must be in (0, 1), got {0}")]
    Beta(f64),
    /// An entry of `mu_E` is NaN or infinite.
    #[error("mu_E entry {0} is not finite")]
    NotFinite(usize),
    /// Every feature value is 0, so no policy differs from another in feature space and
    /// the losses have no scale.
    #[error("every feature value is 0")]
    ZeroFeatures,
}

impl From<MwalRefusal> for MwalError {
    fn from(e: MwalRefusal) -> MwalError {
        LearnerError::Method(e)
    }
}

/// One round's record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MwalIteration {
    /// Round number `t`, from 0.
    pub iteration: usize,
    /// The reward player's weights `W^t` on the `2k` features `[phi, -phi]` (sum 1).
    pub weights: Vec<f64>,
    /// The reward weights `w^t = W+ - W-` on the `k` features (`|w|_1 <= 1`) the policy
    /// is a best response to.
    pub w: Vec<f64>,
    /// The policy's feature expectation `mu^t`.
    pub mu: Vec<f64>,
    /// The margin `min_i` over the `2k` signed features of `+-(mu^t - mu_E)_i`, which is
    /// `-|mu^t - mu_E|_inf`.
    pub margin: f64,
    /// `|mu^t - mu_E|_2`, for comparison with `crate::learn::abbeel_ng`.
    pub distance: f64,
    /// `w^t . (mu^t - mu_E)`: the best response's payoff, at least `v*` up to the
    /// value-iteration tolerance.
    pub response: f64,
    /// Value-iteration sweeps spent on this policy.
    pub sweeps: usize,
    /// Whether this round's best response or occupancy stopped at its cap
    /// ([`crate::learn::abbeel_ng::BEST_RESPONSE_MAX_SWEEPS`],
    /// [`crate::learn::abbeel_ng::OCCUPANCY_MAX_STEPS`]) before its tolerance (written
    /// only when true).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub capped: bool,
    /// The policy, one action per state.
    #[serde(skip)]
    pub policy: Vec<u8>,
}

/// The result of an MWAL run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MwalReport {
    /// Every round in order.
    pub iterations: Vec<MwalIteration>,
    /// Index into `iterations` of the output policy: the best margin (smallest
    /// `|mu - mu_E|_inf`), earliest among ties.
    pub best: usize,
    /// The mixed policy's feature expectation: the average of every round's `mu`.
    pub mixture_mu: Vec<f64>,
    /// The mixed policy's margin `-|mixture_mu - mu_E|_inf`.
    pub mixture_margin: f64,
    /// `|mixture_mu - mu_E|_2`.
    pub mixture_distance: f64,
    /// The average over rounds of [`MwalIteration::response`].
    pub mean_response: f64,
    /// The regret bound `2 B Delta_T` in feature-expectation units: with the paper's
    /// `beta`, `mixture_margin >= mean_response - regret`.
    pub regret: f64,
    /// The smallest [`MwalIteration::response`]: `v*` is at most this (up to the
    /// value-iteration tolerance) and at least `mixture_margin`.
    pub upper_bound: f64,
    /// The loss scale `B` (see the module docs).
    pub scale: f64,
    /// The `beta` used.
    pub beta: f64,
}

impl MwalReport {
    /// The output policy.
    pub fn policy(&self) -> &[u8] {
        &self.iterations[self.best].policy
    }

    /// The output policy's record.
    pub fn best_iteration(&self) -> &MwalIteration {
        &self.iterations[self.best]
    }

    /// The learned reward weights of the output policy (`|w|_1 <= 1`; the reward is
    /// `phi w`).
    pub fn w(&self) -> &[f64] {
        &self.iterations[self.best].w
    }
}

fn sup_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn check(problem: &Problem<'_>, config: &MwalConfig) -> Result<f64, MwalError> {
    problem.check()?;
    if let Some(i) = problem.mu_e.iter().position(|x| !x.is_finite()) {
        return Err(MwalRefusal::NotFinite(i).into());
    }
    config.check()?;
    let beta = config
        .beta
        .unwrap_or_else(|| paper_beta(2 * problem.features.k(), config.iterations));
    if !(beta > 0.0 && beta < 1.0) {
        return Err(MwalRefusal::Beta(beta).into());
    }
    Ok(beta)
}

/// `(c, max_i |mu_E,i + offset_i|)` of the module docs; the loss scale `B` is their sum.
fn loss_scale(features: &FeatureMap, mu_e: &[f64]) -> (f64, f64) {
    let k = features.k();
    // Column j of phi over every pair is the reward of the unit weight e_j.
    let c = (0..k)
        .map(|j| {
            let mut e = vec![0.0; k];
            e[j] = 1.0;
            features
                .reward(&e)
                .iter()
                .fold(0.0f64, |m, x| m.max(x.abs()))
        })
        .fold(0.0f64, f64::max);
    // The expectation of the zero occupancy is -offset.
    let minus_offset = features.expectation(&vec![0.0; features.pairs()]);
    let raw_e = mu_e
        .iter()
        .zip(&minus_offset)
        .fold(0.0f64, |m, (e, o)| m.max((e - o).abs()));
    (c, raw_e)
}

/// Run MWAL on `problem` (its MDP, features, `mu_E` and discount; see the module docs).
///
/// # Errors
/// [`MwalError`] when the problem's shapes or discount or a setting are out of range
/// (checked before any work), or a best response fails.
pub fn mwal(problem: &Problem<'_>, config: &MwalConfig) -> Result<MwalReport, MwalError> {
    let beta = check(problem, config)?;
    let (mdp, features, mu_e, gamma) = problem.parts();
    let k = features.k();
    let (c, raw_e) = loss_scale(features, mu_e);
    if c == 0.0 {
        return Err(MwalRefusal::ZeroFeatures.into());
    }
    let scale = c + raw_e;
    let start = problem.start::<MwalConfig, _>(config.empirical_start)?;
    let irl_config = IrlConfig {
        vi_tolerance: config.vi_tolerance,
        occupancy_tolerance: config.occupancy_tolerance,
        ..IrlConfig::default()
    };
    let ln_beta = beta.ln();
    // The weights as logarithms, so that no number of rounds underflows them.
    let mut log_weights = vec![0.0; 2 * k];
    let mut warm: Option<Vec<f64>> = None;
    let mut iterations = Vec::with_capacity(config.iterations);
    for t in 0..config.iterations {
        let top = log_weights
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let mut weights: Vec<f64> = log_weights.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|x| *x /= total);
        let w: Vec<f64> = (0..k).map(|j| weights[j] - weights[k + j]).collect();
        let (policy, values, sweeps, solved) =
            best_response(mdp, features, &w, gamma, &irl_config, warm.as_deref())?;
        warm = Some(values);
        let (mu, mu_capped) = feature_expectation_capped(
            mdp,
            &start,
            features,
            &policy,
            gamma,
            config.occupancy_tolerance,
        );
        let d: Vec<f64> = mu.iter().zip(mu_e).map(|(m, e)| m - e).collect();
        // W_i <- W_i beta^G(i, mu), G(i, mu) = (1 + s_i d_i / B) / 2 in [0, 1].
        for j in 0..k {
            let g_plus = (0.5 * (1.0 + d[j] / scale)).clamp(0.0, 1.0);
            log_weights[j] += ln_beta * g_plus;
            log_weights[k + j] += ln_beta * (1.0 - g_plus);
        }
        iterations.push(MwalIteration {
            iteration: t,
            response: w.iter().zip(&d).map(|(a, b)| a * b).sum(),
            margin: -sup_distance(&mu, mu_e),
            distance: distance(&mu, mu_e),
            weights,
            w,
            mu,
            sweeps,
            capped: !solved || mu_capped,
            policy,
        });
    }
    let rounds = iterations.len() as f64;
    let mut mixture_mu = vec![0.0; k];
    for it in &iterations {
        mixture_mu
            .iter_mut()
            .zip(&it.mu)
            .for_each(|(m, x)| *m += x / rounds);
    }
    let best = iterations.iter().enumerate().fold(0, |b, (i, it)| {
        if it.margin > iterations[b].margin {
            i
        } else {
            b
        }
    });
    let mean_response = iterations.iter().map(|it| it.response).sum::<f64>() / rounds;
    let upper_bound = iterations
        .iter()
        .map(|it| it.response)
        .fold(f64::INFINITY, f64::min);
    Ok(MwalReport {
        best,
        mixture_margin: -sup_distance(&mixture_mu, mu_e),
        mixture_distance: distance(&mixture_mu, mu_e),
        mixture_mu,
        mean_response,
        regret: 2.0 * scale * regret_per_round(2 * k, config.iterations),
        upper_bound,
        scale,
        beta,
        iterations,
    })
}

/// MWAL as a [`Learner`]: the output is the round with the best margin (see the module
/// docs), its reward weights `w` (`|w|_1 <= 1`).
#[derive(Debug, Clone, Copy)]
pub struct Mwal;

impl Learner for Mwal {
    fn name(&self) -> &'static str {
        "mwal"
    }
    fn summary(&self) -> &'static str {
        "Syed and Schapire (2007), multiplicative weights apprenticeship learning: a game over the signed features"
    }
    fn learns_reward(&self) -> bool {
        true
    }
    fn settings_section(&self) -> Option<&'static str> {
        Some(MwalConfig::SECTION)
    }
    fn learn(
        &self,
        problem: &Problem<'_>,
        settings: &LearnerConfigs,
    ) -> Result<Learned, LearnError> {
        let run = mwal(problem, &settings.get::<MwalConfig>())
            .map_err(|e| LearnError::new(self.name(), e))?;
        let best = run.best_iteration();
        let diagnostics = Diagnostics {
            iterations: run.iterations.len(),
            best_iteration: run.best,
            // A fixed number of rounds is the method: it always finishes.
            converged: true,
            distance: Some(best.distance),
            final_t: Some(run.mixture_margin),
            sweeps: run.iterations.iter().map(|i| i.sweeps).sum(),
            capped: run.iterations.iter().filter(|i| i.capped).count(),
        };
        Ok(Learned {
            table: None,
            policy: best.policy.clone(),
            w: Some(best.w.clone()),
            diagnostics,
            trace: Trace::of(&run.iterations).map_err(|e| LearnError::new(self.name(), e))?,
        })
    }
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use hwirl_core::simulator::Rng;

    use super::*;
    use crate::eval::ground_truth::{BenchProblem, GridworldConfig, gridworld};
    use crate::learn::ProblemError;
    use crate::learn::abbeel_ng::feature_expectation;
    use crate::learn::testing::{random_features, random_mdp};
    use crate::mdp::Mdp;
    use crate::mdp::SparseMdp;
    use crate::solve::{PolicyRef, empirical_zeta};

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// The expert optimal for `w_true` on a random MDP, and its exact `mu_E`.
    fn expert(mdp: &SparseMdp, features: &FeatureMap, w_true: &[f64], gamma: f64) -> Vec<f64> {
        let config = IrlConfig {
            vi_tolerance: 1e-10,
            ..IrlConfig::default()
        };
        let (policy, ..) = best_response(mdp, features, w_true, gamma, &config, None).unwrap();
        feature_expectation(mdp, features, &policy, gamma, 1e-13)
    }

    /// Syed and Schapire's guarantee with signed features: on random MDPs whose expert is
    /// optimal for a signed reward (so `v* = 0`: the expert's own `mu_E` is reachable),
    /// the mixture's margin meets Freund and Schapire's regret bound, `v*` is bracketed by
    /// the run's own bounds, the weights stay on the simplex and the L1 ball, and the
    /// output iterate is at least as close to `mu_E` (L-infinity) as the first one.
    #[test]
    fn the_mixture_meets_the_regret_bound_and_the_output_beats_the_first_iterate() {
        let gamma = 0.9;
        for seed in 0..4 {
            let mdp = random_mdp(30, 3, seed);
            let features = random_features(90, 4, true, 100 + seed);
            let mut rng = Rng::new(200 + seed);
            let w_true: Vec<f64> = (0..4).map(|_| rng.next_f64() - 0.5).collect();
            let mu_e = expert(&mdp, &features, &w_true, gamma);
            let config = MwalConfig {
                iterations: 100,
                ..MwalConfig::default()
            };
            let problem = Problem::new(&mdp, &features, &mu_e, gamma);
            let run = mwal(&problem, &config).unwrap();
            assert_eq!(run, mwal(&problem, &config).unwrap());
            assert_eq!(run.iterations.len(), 100);
            assert!((run.beta - paper_beta(8, 100)).abs() < 1e-15);
            // The bound itself (exact, whatever the best responses' accuracy).
            assert!(
                run.mixture_margin >= run.mean_response - run.regret - 1e-12,
                "seed {seed}: {} < {} - {}",
                run.mixture_margin,
                run.mean_response,
                run.regret
            );
            // v* = 0, so the mixture is within the regret of matching mu_E, and the
            // best responses' payoffs are at least v* up to the solver tolerance.
            assert!(run.mixture_margin >= -run.regret, "seed {seed}: {run:?}");
            assert!(run.upper_bound >= -1e-6 * run.scale, "seed {seed}");
            assert!(run.upper_bound >= run.mixture_margin - 1e-6 * run.scale);
            for it in &run.iterations {
                assert!((it.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                assert!(it.w.iter().map(|x| x.abs()).sum::<f64>() <= 1.0 + 1e-12);
                assert!(it.margin <= 0.0);
                assert!(it.margin <= run.best_iteration().margin);
            }
            let first = &run.iterations[0];
            assert!(first.w.iter().all(|&x| x == 0.0));
            assert!(run.best_iteration().margin >= first.margin);
            assert!(
                run.best_iteration().margin > 0.5 * first.margin,
                "seed {seed}"
            );
            let mean: Vec<f64> = (0..4)
                .map(|j| run.iterations.iter().map(|it| it.mu[j]).sum::<f64>() / 100.0)
                .collect();
            assert!(sup_distance(&mean, &run.mixture_mu) < 1e-12);
            assert_eq!(run.w(), run.best_iteration().w.as_slice());
            assert_eq!(run.policy(), run.best_iteration().policy.as_slice());
        }
    }

    /// MWAL's own setting: features in `[0, 1]` and an expert optimal for a convex
    /// combination of them. The output's value under the true reward is within its margin
    /// of the expert's (the L1-L-infinity duality), the mixture's within the regret bound,
    /// and the output's gap is small against the range from the first iterate to the
    /// expert.
    #[test]
    fn mwal_attains_the_value_of_an_expert_optimal_for_a_nonnegative_reward() {
        let gamma = 0.9;
        for seed in 0..4 {
            let mdp = random_mdp(30, 3, 10 + seed);
            let features = random_features(90, 4, false, 110 + seed);
            let mut rng = Rng::new(210 + seed);
            let mut w_true: Vec<f64> = (0..4).map(|_| rng.next_f64()).collect();
            let l1: f64 = w_true.iter().sum();
            w_true.iter_mut().for_each(|x| *x /= l1);
            let mu_e = expert(&mdp, &features, &w_true, gamma);
            let config = MwalConfig {
                iterations: 100,
                ..MwalConfig::default()
            };
            let run = mwal(&Problem::new(&mdp, &features, &mu_e, gamma), &config).unwrap();
            let value = |mu: &[f64]| dot(&w_true, mu);
            let v_expert = value(&mu_e);
            let v_out = value(&run.best_iteration().mu);
            let v_first = value(&run.iterations[0].mu);
            let gap = v_expert - v_out;
            eprintln!(
                "seed {seed}: expert {v_expert:.5}, output {v_out:.5}, first {v_first:.5}, \
                 mixture {:.5}, output margin {:.2e}, regret {:.2e}",
                value(&run.mixture_mu),
                run.best_iteration().margin,
                run.regret
            );
            assert!(gap <= -run.best_iteration().margin + 1e-12, "seed {seed}");
            assert!(
                v_expert - value(&run.mixture_mu) <= run.regret,
                "seed {seed}"
            );
            assert!(
                gap <= 0.05 * (v_expert - v_first).abs().max(1e-9),
                "seed {seed}: gap {gap}, expert {v_expert}, first {v_first}"
            );
        }
    }

    /// The gridworld's normalized expected value difference of MWAL's output policy,
    /// computed as [`crate::eval::ground_truth::bench_problem`] does.
    fn gridworld_evd(problem: &BenchProblem, episodes: usize, steps: usize, seed: u64) -> f64 {
        let (expert, optimal) = problem.optimal().unwrap();
        let na = problem.mdp.num_actions();
        let uniform = vec![1.0 / na as f64; problem.mdp.num_pairs()];
        let random = problem.value(PolicyRef::Stochastic(&uniform));
        let demos = problem.demonstrate(
            &expert,
            episodes,
            steps,
            crate::seeds::bench_demonstrations(seed),
        );
        let zeta_e = empirical_zeta(demos, na, problem.mdp.num_pairs(), problem.gamma).unwrap();
        let mu_e = problem.features.expectation(&zeta_e);
        let learning = Problem::new(&problem.mdp, &problem.features, &mu_e, problem.gamma);
        let run = mwal(&learning, &MwalConfig::default()).unwrap();
        let evd = optimal - problem.value(PolicyRef::Deterministic(run.policy()));
        evd / (optimal - random)
    }

    /// As every IRL learner of `ground_truth`: near-optimal on a 16 x 16 gridworld (16
    /// macrocells) from 60 expert demonstrations of 300 steps, normalized EVD below 10% on
    /// each of three seeds.
    #[test]
    fn mwal_is_near_optimal_on_the_gridworld_with_enough_demonstrations() {
        let params = GridworldConfig {
            size: 16,
            ..GridworldConfig::default()
        };
        for seed in 1..=3 {
            let problem = gridworld(&params, seed).unwrap();
            let nevd = gridworld_evd(&problem, 60, 300, seed);
            eprintln!("gridworld 16 x 16 seed {seed}: MWAL normalized EVD {nevd:.4}");
            assert!(nevd > -1e-9 && nevd < 0.10, "seed {seed}: {nevd}");
        }
    }

    /// The benchmark's setting (`hwirl bench-irl`: 32 x 32, 64 macrocells, 100
    /// demonstrations of 500 steps), seeds 1..=5; run with `--ignored --nocapture`.
    #[test]
    #[ignore = "measurement: run in release with --ignored --nocapture"]
    fn measure_gridworld_normalized_evd() {
        for seed in 1..=5 {
            let problem = gridworld(&GridworldConfig::default(), seed).unwrap();
            let started = Instant::now();
            let nevd = gridworld_evd(&problem, 100, 500, seed);
            println!(
                "gridworld 32 x 32 seed {seed}: MWAL normalized EVD {:.3}% ({:.2} s with the \
                 evaluation)",
                100.0 * nevd,
                started.elapsed().as_secs_f64()
            );
        }
    }

    /// One MWAL run against one projection run for LM3 (the paper's experiment, seed 1,
    /// both variants); run in release with `--ignored --nocapture`.
    #[test]
    #[ignore = "measurement: run in release with --ignored --nocapture"]
    fn measure_highway_lm3() {
        use crate::experiment::{ExperimentConfig, basis, demonstrations};
        use crate::learn::abbeel_ng::{Algorithm, irl};
        use crate::mdp::HighwayMdp;
        use crate::policy::TabularPolicy;
        use hwirl_core::highway::Action;
        use hwirl_core::style::Style;

        let config = ExperimentConfig::default();
        let mdp = HighwayMdp::new(config.traffic);
        let demos = demonstrations(&config);
        let pca = basis(&demos, &config.pca, config.test_styles).unwrap();
        let i = Style::ALL.iter().position(|&s| s == Style::LM3).unwrap();
        let truth = TabularPolicy::from_policy(&Style::LM3);
        let similarity = |p: &[u8]| {
            let actions = p.iter().filter_map(|&a| Action::from_index(a)).collect();
            TabularPolicy::from_actions(actions)
                .unwrap()
                .similarity(&truth)
        };
        for importance in [false, true] {
            let features = FeatureMap::from_pca(&pca, importance);
            let mu_e = features.expectation(&demos[i].zeta);
            let started = Instant::now();
            let irl_config = config.learn.get::<IrlConfig>();
            let problem = Problem::new(&mdp, &features, &mu_e, config.gamma);
            let proj = irl(&problem, Algorithm::Projection, &irl_config).unwrap();
            let t_proj = started.elapsed().as_secs_f64();
            for iterations in [MwalConfig::default().iterations, 100] {
                let started = Instant::now();
                let mwal_config = MwalConfig {
                    iterations,
                    ..MwalConfig::default()
                };
                let run = mwal(&problem, &mwal_config).unwrap();
                let t_mwal = started.elapsed().as_secs_f64();
                let best = run.best_iteration();
                println!(
                    "LM3 importance={importance} k={}: MWAL {} rounds {t_mwal:.3} s ({} sweeps), \
                 best round {} margin {:.3e} L2 {:.3e}, mixture margin {:.3e}, upper bound \
                 {:.3e}, regret {:.3e}, similarity {:.2}%; projection {} iterations \
                 {t_proj:.3} s ({} sweeps), best L2 {:.3e} Linf {:.3e}, similarity {:.2}%",
                    features.k(),
                    run.iterations.len(),
                    run.iterations.iter().map(|it| it.sweeps).sum::<usize>(),
                    run.best,
                    best.margin,
                    best.distance,
                    run.mixture_margin,
                    run.upper_bound,
                    run.regret,
                    100.0 * similarity(run.policy()),
                    proj.iterations.len() - 1,
                    proj.iterations.iter().map(|it| it.sweeps).sum::<usize>(),
                    proj.best_iteration().distance,
                    sup_distance(&proj.best_iteration().mu, &mu_e),
                    100.0 * similarity(proj.policy()),
                );
            }
        }
    }

    /// With `empirical_start`, the projection method's, max-margin's and MWAL's `mu` of a
    /// policy is its feature expectation from the demonstrations' first states (state 5
    /// here; the MDP starts in state 0); without demonstrations the setting is refused.
    #[test]
    fn the_feature_matching_learners_take_the_empirical_start() {
        use crate::learn::abbeel_ng::{Algorithm, IrlConfig, feature_expectation_capped, irl};
        let (mdp, features) = (random_mdp(12, 3, 5), random_features(36, 4, true, 6));
        let demos = vec![(5..35).map(|t| (t % 12, t % 3)).collect::<Vec<_>>()];
        let zeta_e = empirical_zeta(demos.iter().cloned(), 3, 36, 0.9).unwrap();
        let mu_e = features.expectation(&zeta_e);
        let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&demos);
        let mut at_5 = vec![0.0; 12];
        at_5[5] = 1.0;
        let mu_from = |start: &[f64], policy: &[u8]| {
            feature_expectation_capped(&mdp, start, &features, policy, 0.9, 1e-10).0
        };
        let far = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>();
        let config = IrlConfig {
            max_iterations: 3,
            empirical_start: true,
            ..IrlConfig::default()
        };
        for algorithm in [Algorithm::Projection, Algorithm::MaxMargin] {
            let out = irl(&problem, algorithm, &config).unwrap();
            for it in &out.iterations {
                assert!(far(&it.mu, &mu_from(&at_5, &it.policy)) < 1e-12);
                assert!(far(&it.mu, &mu_from(mdp.start(), &it.policy)) > 1e-3);
            }
        }
        let mw = MwalConfig {
            iterations: 3,
            empirical_start: true,
            ..MwalConfig::default()
        };
        let out = mwal(&problem, &mw).unwrap();
        let best = &out.iterations[out.best].mu;
        assert!(far(best, &mu_from(&at_5, out.policy())) < 1e-12);
        assert!(far(best, &mu_from(mdp.start(), out.policy())) > 1e-3);
        let none = Problem::new(&mdp, &features, &mu_e, 0.9);
        assert!(
            irl(&none, Algorithm::Projection, &config)
                .unwrap_err()
                .to_string()
                .starts_with("invalid setting: learn.irl.empirical_start: must be false")
        );
        assert!(
            mwal(&none, &mw)
                .unwrap_err()
                .to_string()
                .starts_with("invalid setting: learn.mwal.empirical_start: must be false")
        );
    }

    #[test]
    fn bad_inputs_are_refused() {
        let mdp = random_mdp(5, 2, 1);
        let f = random_features(10, 2, true, 2);
        let cfg = MwalConfig::default();
        let mu = [0.0, 0.0];
        let problem = |features, mu_e| Problem::new(&mdp, features, mu_e, 0.999);
        assert_eq!(
            mwal(&problem(&f, &[0.0]), &cfg),
            Err(MwalError::Problem(ProblemError::Dimension {
                found: 1,
                expected: 2
            }))
        );
        let wrong = random_features(12, 2, true, 2);
        assert_eq!(
            mwal(&problem(&wrong, &mu), &cfg),
            Err(MwalError::Problem(ProblemError::Pairs {
                found: 12,
                expected: 10
            }))
        );
        assert_eq!(
            mwal(&problem(&f, &[0.0, f64::NAN]), &cfg),
            Err(MwalError::Method(MwalRefusal::NotFinite(1)))
        );
        for gamma in [1.0, -0.1, f64::NAN] {
            let discount = Problem::new(&mdp, &f, &mu, gamma);
            assert!(matches!(
                mwal(&discount, &cfg),
                Err(MwalError::Problem(ProblemError::Gamma(_)))
            ));
        }
        let setting = |e| match e {
            Err(MwalError::Setting(SettingError { key, .. })) => key,
            other => panic!("{other:?}"),
        };
        let none = MwalConfig {
            iterations: 0,
            ..cfg
        };
        let e = mwal(&problem(&f, &mu), &none);
        assert_eq!(
            e.clone().unwrap_err().to_string(),
            "invalid setting: learn.mwal.iterations: must be at least 1, got 0"
        );
        assert_eq!(setting(e), "iterations");
        for beta in [0.0, 1.0, 1.5, f64::NAN] {
            let bad = MwalConfig {
                beta: Some(beta),
                ..cfg
            };
            assert_eq!(setting(mwal(&problem(&f, &mu), &bad)), "beta");
        }
        let bad = MwalConfig {
            vi_tolerance: 0.0,
            ..cfg
        };
        assert_eq!(setting(mwal(&problem(&f, &mu), &bad)), "vi_tolerance");
        let bad = MwalConfig {
            occupancy_tolerance: f64::INFINITY,
            ..cfg
        };
        assert_eq!(
            setting(mwal(&problem(&f, &mu), &bad)),
            "occupancy_tolerance"
        );
        let zero = FeatureMap::dense(10, 2, vec![0.0; 20]).unwrap();
        assert_eq!(
            mwal(&problem(&zero, &mu), &cfg),
            Err(MwalError::Method(MwalRefusal::ZeroFeatures))
        );
        // One round is a valid game: the best response to w = 0.
        let one = MwalConfig {
            iterations: 1,
            ..cfg
        };
        let run = mwal(&Problem::new(&mdp, &f, &mu, 0.5), &one).unwrap();
        assert_eq!((run.iterations.len(), run.best), (1, 0));
        assert_eq!(run.mixture_mu, run.iterations[0].mu);
    }
}
