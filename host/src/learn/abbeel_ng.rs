//! Apprenticeship learning by inverse reinforcement learning (Abbeel and Ng, 2004):
//! the projection method and the max-margin method, over any feature map.
//!
//! Both repeat: solve the MDP for the reward `r = phi w` (value iteration), compute the new
//! policy's feature expectation `mu^(i)` exactly, and choose the next `w`:
//!
//! * **projection** (Abbeel and Ng, Sec. 3.1): `mu_bar` is the orthogonal projection of
//!   `mu_E` onto the line through `mu_bar` and the newest `mu^(i)`; `w = mu_E - mu_bar`
//!   and `t = |mu_E - mu_bar|` (non-increasing);
//! * **max-margin** (Sec. 3): `max t` subject to `w . mu_E >= w . mu^(j) + t` for every
//!   policy found so far and `|w|_2 <= 1`, a second-order cone program solved with
//!   clarabel.
//!
//! They stop when `t <= epsilon * t^(1)` (`epsilon` is relative to the first distance, so
//! that it means the same with and without the importance rating, which rescales the
//! features) or after `max_iterations`, and output the policy found whose feature
//! expectation is closest to `mu_E` (reported as [`IrlReport::best`]).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT,
    SolverStatus,
};
use hwirl_core::simulator::Rng;
use serde::Serialize;

use crate::features::map::FeatureMap;
use crate::learn::settings::{LearnerConfig, SettingError, require_at_least_one, require_positive};
use crate::learn::{
    Diagnostics, LearnError, Learned, Learner, LearnerConfigs, LearnerError, Problem, Trace,
};
use crate::mdp::{Mdp, Reward};
use crate::solve::{
    OccupancyConfig, PolicyRef, SolveError, ViConfig, occupancy_from, value_iteration,
};

/// Which IRL algorithm of Abbeel and Ng.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// The projection method.
    Projection,
    /// The max-margin method (a second-order cone program per iteration).
    MaxMargin,
}

impl Algorithm {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Projection => "projection",
            Algorithm::MaxMargin => "max-margin",
        }
    }
}

/// Settings of the projection and max-margin methods (section `learn.irl`). The defaults
/// are the documented ones of hwirl; the discount and the seed of the initial policy come
/// from the [`Problem`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct IrlConfig {
    /// Stop when `t <= epsilon * t^(1)`. Default 0.01.
    pub epsilon: f64,
    /// Iteration cap (policies computed after the initial one). Default 40.
    pub max_iterations: usize,
    /// Value iteration's sup-norm tolerance on the values, relative to the value scale
    /// `max |r| / (1 - gamma)` of the reward being solved; the greedy policy then loses at
    /// most twice that. Default 1e-5 (results were identical at 1e-7 on the paper's
    /// experiment; see BENCHMARKS.md).
    pub vi_tolerance: f64,
    /// L1 accuracy of every exact occupancy. Default 1e-10.
    pub occupancy_tolerance: f64,
    /// Compute every policy's `mu` from the demonstrations' own first states instead of the
    /// MDP's start distribution, as [`crate::learn::MaxEntConfig::empirical_start`] does
    /// for maxent (needs the problem's demonstrations). Default false.
    pub empirical_start: bool,
}

impl Default for IrlConfig {
    fn default() -> Self {
        IrlConfig {
            epsilon: 0.01,
            max_iterations: 40,
            vi_tolerance: 1e-5,
            occupancy_tolerance: 1e-10,
            empirical_start: false,
        }
    }
}

impl LearnerConfig for IrlConfig {
    const SECTION: &'static str = "irl";

    fn check(&self) -> Result<(), SettingError> {
        require_positive::<Self>(&[
            ("epsilon", self.epsilon),
            ("vi_tolerance", self.vi_tolerance),
            ("occupancy_tolerance", self.occupancy_tolerance),
        ])?;
        require_at_least_one::<Self>(&[("max_iterations", self.max_iterations)])
    }
}

/// Why an IRL run failed: the reasons every learner shares, or the max-margin step's own.
pub type IrlError = LearnerError<MaxMarginError>;

/// The max-margin step's own reason to fail.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MaxMarginError {
    /// The cone solver of the max-margin step did not solve.
    #[error("max-margin step {iteration}: the cone solver stopped with status {status}")]
    Solver {
        /// The iteration.
        iteration: usize,
        /// Clarabel's status.
        status: String,
    },
}

impl From<MaxMarginError> for IrlError {
    fn from(e: MaxMarginError) -> IrlError {
        LearnerError::Method(e)
    }
}

/// One iteration's record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IrlIteration {
    /// Iteration number; 0 is the random initial policy.
    pub iteration: usize,
    /// The weights the policy was optimal for (empty for iteration 0).
    pub w: Vec<f64>,
    /// `t` after this iteration: `|mu_E - mu_bar|` (projection) or the margin (max-margin).
    pub t: f64,
    /// `|mu_E - mu^(i)|`, this policy's own distance to the expert.
    pub distance: f64,
    /// The policy's feature expectation `mu^(i)`.
    pub mu: Vec<f64>,
    /// Value-iteration sweeps spent on this policy.
    pub sweeps: usize,
    /// Whether this policy's best response stopped at [`BEST_RESPONSE_MAX_SWEEPS`] or its
    /// occupancy at [`OCCUPANCY_MAX_STEPS`] before their tolerance (written only when
    /// true).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub capped: bool,
    /// The policy, one action per state.
    #[serde(skip)]
    pub policy: Vec<u8>,
}

/// The result of an IRL run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IrlReport {
    /// Every iteration in order.
    pub iterations: Vec<IrlIteration>,
    /// Index into `iterations` of the output policy: the closest to the expert in
    /// feature space.
    pub best: usize,
    /// Whether `t <= epsilon * t^(1)` was reached.
    pub converged: bool,
}

impl IrlReport {
    /// The output policy.
    pub fn policy(&self) -> &[u8] {
        &self.iterations[self.best].policy
    }

    /// The output policy's record.
    pub fn best_iteration(&self) -> &IrlIteration {
        &self.iterations[self.best]
    }

    /// The final `t`.
    pub fn final_t(&self) -> f64 {
        self.iterations.last().map_or(f64::NAN, |i| i.t)
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Forward steps of the exact occupancy behind each feature expectation of the
/// projection, max-margin and MWAL learners, at most. The occupancy stops earlier once
/// the discounted tail is below its tolerance (about `ln(tolerance) / ln(gamma)` steps:
/// 23,000 at gamma 0.999 and 1e-10); a run that reaches the cap instead has a less
/// accurate `mu` and reports it (`capped` in its iterations and [`Diagnostics`]).
pub const OCCUPANCY_MAX_STEPS: usize = 1_000_000;

/// Value-iteration sweeps of one best response ([`best_response`]), at most. A best
/// response that reaches the cap before its tolerance is reported (`capped` in the run's
/// iterations and [`Diagnostics`]), never silently used as if it had converged.
pub const BEST_RESPONSE_MAX_SWEEPS: usize = 1_000_000;

/// The feature expectation of a deterministic policy (exact occupancy, then `phi^T`),
/// with at most [`OCCUPANCY_MAX_STEPS`] forward steps.
pub fn feature_expectation<M: Mdp + ?Sized>(
    mdp: &M,
    features: &FeatureMap,
    policy: &[u8],
    gamma: f64,
    tolerance: f64,
) -> Vec<f64> {
    feature_expectation_capped(mdp, mdp.start(), features, policy, gamma, tolerance).0
}

/// [`feature_expectation`] from the start distribution `start`, and whether its occupancy
/// stopped at [`OCCUPANCY_MAX_STEPS`].
pub(crate) fn feature_expectation_capped<M: Mdp + ?Sized>(
    mdp: &M,
    start: &[f64],
    features: &FeatureMap,
    policy: &[u8],
    gamma: f64,
    tolerance: f64,
) -> (Vec<f64>, bool) {
    let cfg = OccupancyConfig {
        gamma,
        tolerance,
        max_steps: OCCUPANCY_MAX_STEPS,
    };
    let occ = occupancy_from(mdp, start, PolicyRef::Deterministic(policy), &cfg);
    let capped = occ.steps >= OCCUPANCY_MAX_STEPS;
    (features.expectation(&occ.zeta), capped)
}

/// Solve the MDP for the linear reward `phi w` with at most [`BEST_RESPONSE_MAX_SWEEPS`]
/// sweeps: returns the greedy policy, the values (for warm starts), the sweeps spent and
/// whether value iteration reached its tolerance (`false`: it stopped at the cap).
///
/// # Errors
/// [`SolveError`] when the reward `phi w` does not fit the MDP or the settings are out of
/// range.
pub fn best_response<M: Mdp + ?Sized>(
    mdp: &M,
    features: &FeatureMap,
    w: &[f64],
    gamma: f64,
    config: &IrlConfig,
    warm: Option<&[f64]>,
) -> Result<(Vec<u8>, Vec<f64>, usize, bool), SolveError> {
    let r = Reward::new(features.reward(w), mdp.num_actions())?;
    let scale = r.max_abs();
    let vi = ViConfig {
        gamma,
        tolerance: (config.vi_tolerance * scale / (1.0 - gamma)).max(f64::MIN_POSITIVE),
        max_sweeps: BEST_RESPONSE_MAX_SWEEPS,
    };
    let sol = value_iteration(mdp, &r, &vi, warm)?;
    Ok((sol.policy, sol.values, sol.sweeps, sol.converged))
}

/// Run IRL on `problem`: its MDP, features and `mu_E`, its discount, and its seed for the
/// random initial policy (its demonstrations are not used).
///
/// # Errors
/// [`IrlError`] when the problem's shapes or discount or a setting are out of range
/// (checked before any work), or a best response or max-margin step fails.
pub fn irl(
    problem: &Problem<'_>,
    algorithm: Algorithm,
    config: &IrlConfig,
) -> Result<IrlReport, IrlError> {
    let (mdp, features, mu_e, gamma) = problem.parts();
    problem.check()?;
    crate::solve::check_actions(mdp)?;
    config.check()?;
    let start = problem.start::<IrlConfig, _>(config.empirical_start)?;
    let mu_of = |policy: &[u8]| {
        feature_expectation_capped(
            mdp,
            &start,
            features,
            policy,
            gamma,
            config.occupancy_tolerance,
        )
    };

    // pi^(0): a uniformly random deterministic policy, seeded.
    let mut rng = Rng::new(problem.seed);
    let actions = mdp.num_actions() as u32;
    let policy0: Vec<u8> = (0..mdp.num_states())
        .map(|_| rng.below(actions) as u8)
        .collect();
    let (mu0, capped0) = mu_of(&policy0);
    let d0 = distance(mu_e, &mu0);
    let mut iterations = vec![IrlIteration {
        iteration: 0,
        w: Vec::new(),
        t: d0,
        distance: d0,
        mu: mu0.clone(),
        sweeps: 0,
        capped: capped0,
        policy: policy0,
    }];
    let mut mu_bar = mu0;
    let mut w: Vec<f64> = mu_e.iter().zip(&mu_bar).map(|(e, b)| e - b).collect();
    let t1 = d0;
    let threshold = config.epsilon * t1;
    let mut converged = t1 <= threshold;
    let mut warm: Option<Vec<f64>> = None;

    for i in 1..=config.max_iterations {
        if converged {
            break;
        }
        if algorithm == Algorithm::MaxMargin {
            let mus: Vec<&[f64]> = iterations.iter().map(|it| it.mu.as_slice()).collect();
            let (wm, _) = max_margin_step(mu_e, &mus, i)?;
            w = wm;
        }
        let w_used = w.clone();
        let (policy, values, sweeps, solved) =
            best_response(mdp, features, &w, gamma, config, warm.as_deref())?;
        warm = Some(values);
        let (mu, mu_capped) = mu_of(&policy);
        let dist = distance(mu_e, &mu);
        let t = match algorithm {
            Algorithm::Projection => {
                // mu_bar <- projection of mu_E onto the line through mu_bar and mu.
                let step: Vec<f64> = mu.iter().zip(&mu_bar).map(|(m, b)| m - b).collect();
                let denom = dot(&step, &step);
                if denom > 0.0 {
                    let to_expert: Vec<f64> =
                        mu_e.iter().zip(&mu_bar).map(|(e, b)| e - b).collect();
                    let alpha = (dot(&step, &to_expert) / denom).clamp(0.0, 1.0);
                    mu_bar
                        .iter_mut()
                        .zip(&step)
                        .for_each(|(b, s)| *b += alpha * s);
                }
                w = mu_e.iter().zip(&mu_bar).map(|(e, b)| e - b).collect();
                distance(mu_e, &mu_bar)
            }
            Algorithm::MaxMargin => {
                // The margin against every policy so far, this one included.
                let mut mus: Vec<&[f64]> = iterations.iter().map(|it| it.mu.as_slice()).collect();
                mus.push(&mu);
                max_margin_step(mu_e, &mus, i)?.1
            }
        };
        iterations.push(IrlIteration {
            iteration: i,
            w: w_used,
            t,
            distance: dist,
            mu,
            sweeps,
            capped: !solved || mu_capped,
            policy,
        });
        converged = t <= threshold;
    }
    let best = iterations
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
        .map_or(0, |(i, _)| i);
    Ok(IrlReport {
        iterations,
        best,
        converged,
    })
}

/// The max-margin step: `max t` s.t. `w . (mu_E - mu_j) >= t` for all `j`, `|w| <= 1`.
/// Returns `(w, t)`.
pub fn max_margin_step(
    mu_e: &[f64],
    mus: &[&[f64]],
    iteration: usize,
) -> Result<(Vec<f64>, f64), IrlError> {
    let k = mu_e.len();
    let m = mus.len();
    // The differences d_j = mu_E - mu_j, scaled to a largest norm of 1: feature
    // expectations with the importance rating are ~1e-4, and the cone solver converges
    // reliably only on well-scaled data. The optimal w does not change with the scale; the
    // margin is recomputed from w in the original units below.
    let diffs: Vec<Vec<f64>> = mus
        .iter()
        .map(|mu| mu_e.iter().zip(*mu).map(|(e, x)| e - x).collect())
        .collect();
    let scale = diffs
        .iter()
        .map(|d| dot(d, d).sqrt())
        .fold(0.0f64, f64::max);
    if !(scale.is_finite() && scale > 0.0) {
        // mu_E coincides with every policy found: any unit w has margin 0.
        let mut w = vec![0.0; k];
        if let Some(first) = w.first_mut() {
            *first = 1.0;
        }
        return Ok((w, 0.0));
    }
    // Variables z = [w_1..w_k, t]; minimise -t.
    let n = k + 1;
    let p = CscMatrix::<f64>::zeros((n, n));
    let mut q = vec![0.0; n];
    q[k] = -1.0;
    // Rows 0..m: t - w . (mu_E - mu_j) + s = 0, s >= 0.
    // Rows m..m+k+1: the cone (1, w): s_0 = 1 (row of zeros, b = 1), s_i = w_i (A = -I).
    let rows = m + k + 1;
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for col in 0..k {
        for (j, d) in diffs.iter().enumerate() {
            let c = -d[col] / scale;
            if c != 0.0 {
                rowval.push(j);
                nzval.push(c);
            }
        }
        rowval.push(m + 1 + col);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    for j in 0..m {
        rowval.push(j);
        nzval.push(1.0);
    }
    colptr.push(rowval.len());
    let a = CscMatrix::new(rows, n, colptr, rowval, nzval);
    let mut b = vec![0.0; rows];
    b[m] = 1.0;
    let cones = [NonnegativeConeT(m), SecondOrderConeT(k + 1)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|e| MaxMarginError::Solver {
            iteration,
            status: format!("{e:?}"),
        })?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| {
        MaxMarginError::Solver {
            iteration,
            status: format!("{e:?}"),
        }
    })?;
    solver.solve();
    let status = solver.solution.status;
    // A solve that stopped short (insufficient progress, iteration cap) still returns a
    // feasible direction in practice; it is used if it is finite and non-zero, projected
    // onto the unit ball, with the margin it really achieves.
    let usable = matches!(
        status,
        SolverStatus::Solved
            | SolverStatus::AlmostSolved
            | SolverStatus::InsufficientProgress
            | SolverStatus::MaxIterations
            | SolverStatus::MaxTime
    );
    let mut w = solver.solution.x[..k].to_vec();
    let norm = dot(&w, &w).sqrt();
    if !usable || !norm.is_finite() || norm == 0.0 {
        return Err(MaxMarginError::Solver {
            iteration,
            status: format!("{status:?}"),
        }
        .into());
    }
    if norm > 1.0 {
        w.iter_mut().for_each(|x| *x /= norm);
    }
    let margin = diffs
        .iter()
        .map(|d| dot(&w, d))
        .fold(f64::INFINITY, f64::min);
    Ok((w, margin))
}

/// Abbeel and Ng's projection method as a [`Learner`].
#[derive(Debug, Clone, Copy)]
pub struct Projection;

/// Abbeel and Ng's max-margin method as a [`Learner`].
#[derive(Debug, Clone, Copy)]
pub struct MaxMargin;

/// Run `algorithm` on `problem` as a learner named `name`.
fn learn_abbeel_ng(
    name: &'static str,
    algorithm: Algorithm,
    problem: &Problem<'_>,
    settings: &LearnerConfigs,
) -> Result<Learned, LearnError> {
    let run = irl(problem, algorithm, &settings.get::<IrlConfig>())
        .map_err(|e| LearnError::new(name, e))?;
    let best = run.best_iteration();
    Ok(Learned {
        table: None,
        policy: best.policy.clone(),
        w: Some(best.w.clone()),
        diagnostics: Diagnostics {
            iterations: run.iterations.len() - 1,
            best_iteration: run.best,
            converged: run.converged,
            distance: Some(best.distance),
            final_t: Some(run.final_t()),
            sweeps: run.iterations.iter().map(|i| i.sweeps).sum(),
            capped: run.iterations.iter().filter(|i| i.capped).count(),
        },
        trace: Trace::of(&run.iterations).map_err(|e| LearnError::new(name, e))?,
    })
}

/// What makes Projection and MaxMargin two [`Learner`]s of one implementation.
trait AbbeelNg: Sync {
    /// The algorithm.
    const ALGORITHM: Algorithm;
    /// [`Learner::summary`].
    const SUMMARY: &'static str;
}

impl AbbeelNg for Projection {
    const ALGORITHM: Algorithm = Algorithm::Projection;
    const SUMMARY: &'static str = "Abbeel and Ng (2004), projection method: project mu_E onto the policies' feature expectations";
}

impl AbbeelNg for MaxMargin {
    const ALGORITHM: Algorithm = Algorithm::MaxMargin;
    const SUMMARY: &'static str =
        "Abbeel and Ng (2004), max-margin method: a second-order cone program per iteration";
}

impl<T: AbbeelNg> Learner for T {
    fn name(&self) -> &'static str {
        T::ALGORITHM.name()
    }
    fn summary(&self) -> &'static str {
        T::SUMMARY
    }
    fn learns_reward(&self) -> bool {
        true
    }
    fn settings_section(&self) -> Option<&'static str> {
        Some(IrlConfig::SECTION)
    }
    fn learn(
        &self,
        problem: &Problem<'_>,
        settings: &LearnerConfigs,
    ) -> Result<Learned, LearnError> {
        learn_abbeel_ng(self.name(), T::ALGORITHM, problem, settings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::ProblemError;
    use crate::learn::testing::{random_features, random_mdp};
    use crate::mdp::SparseMdp;
    use crate::solve::{OccupancyConfig, PolicyRef, occupancy};

    fn value(mdp: &SparseMdp, features: &FeatureMap, w: &[f64], policy: &[u8], gamma: f64) -> f64 {
        dot(w, &feature_expectation(mdp, features, policy, gamma, 1e-13))
    }

    /// Abbeel and Ng's setting: the expert is optimal for a reward `w* . phi` with
    /// `|w*| <= 1`. The output policy's value under `w*` is within its distance to `mu_E`
    /// of the expert's (Cauchy-Schwarz), the projection method's `t` never increases, and
    /// the value gap is small against the range from a random policy to the expert.
    #[test]
    fn projection_recovers_the_value_of_an_expert_optimal_for_a_reward_in_the_span() {
        for seed in 0..4 {
            let mdp = random_mdp(30, 3, seed);
            let features = random_features(90, 4, false, 100 + seed);
            let mut rng = Rng::new(200 + seed);
            let mut w_true: Vec<f64> = (0..4).map(|_| rng.next_f64() - 0.5).collect();
            let norm = dot(&w_true, &w_true).sqrt();
            w_true.iter_mut().for_each(|x| *x /= norm);
            let config = IrlConfig {
                epsilon: 1e-4,
                max_iterations: 60,
                ..IrlConfig::default()
            };
            let (expert, ..) = best_response(&mdp, &features, &w_true, 0.9, &config, None).unwrap();
            let mu_e = feature_expectation(&mdp, &features, &expert, 0.9, 1e-13);
            for algorithm in [Algorithm::Projection, Algorithm::MaxMargin] {
                let problem = Problem::new(&mdp, &features, &mu_e, 0.9);
                let run = irl(&problem, algorithm, &config).unwrap();
                let best = run.best_iteration();
                let v_expert = value(&mdp, &features, &w_true, &expert, 0.9);
                let v_learned = value(&mdp, &features, &w_true, run.policy(), 0.9);
                let v_random = value(&mdp, &features, &w_true, &run.iterations[0].policy, 0.9);
                let gap = v_expert - v_learned;
                assert!(
                    gap <= best.distance + 1e-12,
                    "{algorithm:?} seed {seed}: gap {gap} > {}",
                    best.distance
                );
                assert!(
                    gap <= 0.02 * (v_expert - v_random).abs().max(1e-9),
                    "{algorithm:?} seed {seed}: gap {gap}, expert {v_expert}, random {v_random}"
                );
                if algorithm == Algorithm::Projection {
                    for w in run.iterations.windows(2) {
                        assert!(
                            w[1].t <= w[0].t + 1e-15,
                            "t went up: {} -> {}",
                            w[0].t,
                            w[1].t
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn max_margin_step_finds_the_separating_direction() {
        // mu_E = (1, 0); the only other policy at (0, 0): best w = (1, 0), margin 1.
        let (w, t) = max_margin_step(&[1.0, 0.0], &[&[0.0, 0.0]], 1).unwrap();
        assert!(
            (t - 1.0).abs() < 1e-6 && (w[0] - 1.0).abs() < 1e-6 && w[1].abs() < 1e-6,
            "{w:?} {t}"
        );
        // Two policies on either side: the margin is the distance to the segment.
        let (_, t) = max_margin_step(&[0.0, 1.0], &[&[1.0, 0.0], &[-1.0, 0.0]], 1).unwrap();
        assert!((t - 1.0).abs() < 1e-6, "{t}");
    }

    /// Regression: with importance-rated features (differences ~1e-5) clarabel stopped
    /// with `InsufficientProgress` on some styles; the step now works on scaled data.
    #[test]
    fn max_margin_step_handles_tiny_feature_expectations() {
        let tiny = 1e-6;
        let mu_e = [tiny, 0.0, 0.5 * tiny];
        let others: Vec<Vec<f64>> = (0..30)
            .map(|j| {
                let a = f64::from(j) * 0.2;
                vec![tiny * a.cos() * 0.3, tiny * a.sin() * 0.3, 0.5 * tiny]
            })
            .collect();
        let refs: Vec<&[f64]> = others.iter().map(Vec::as_slice).collect();
        let (w, t) = max_margin_step(&mu_e, &refs, 3).unwrap();
        assert!(dot(&w, &w) <= 1.0 + 1e-9);
        // The best direction is (1, 0, 0) with margin 0.7e-6.
        assert!((t - 0.7 * tiny).abs() < 1e-3 * tiny, "{t}");
        assert!((w[0] - 1.0).abs() < 1e-3, "{w:?}");
    }

    #[test]
    fn bad_settings_are_refused() {
        let mdp = random_mdp(5, 2, 1);
        let f = random_features(10, 2, false, 2);
        let cfg = IrlConfig::default();
        let problem = |features, mu_e| Problem::new(&mdp, features, mu_e, 0.999);
        assert!(matches!(
            irl(&problem(&f, &[0.0]), Algorithm::Projection, &cfg),
            Err(IrlError::Problem(ProblemError::Dimension {
                found: 1,
                expected: 2
            }))
        ));
        let wrong = random_features(12, 2, false, 2);
        assert!(matches!(
            irl(&problem(&wrong, &[0.0, 0.0]), Algorithm::Projection, &cfg),
            Err(IrlError::Problem(ProblemError::Pairs { .. }))
        ));
        let discount = Problem::new(&mdp, &f, &[0.0, 0.0], 1.0);
        let e = irl(&discount, Algorithm::Projection, &cfg).unwrap_err();
        assert_eq!(e, IrlError::Problem(ProblemError::Gamma(1.0)));
        assert_eq!(e.to_string(), "gamma must be in [0, 1), got 1");
        // Settings are checked by their own check, before any work.
        let bad = IrlConfig {
            epsilon: 0.0,
            ..cfg
        };
        let e = irl(&problem(&f, &[0.0, 0.0]), Algorithm::Projection, &bad).unwrap_err();
        assert!(matches!(
            e,
            IrlError::Setting(SettingError { key: "epsilon", .. })
        ));
        assert_eq!(
            e.to_string(),
            "invalid setting: learn.irl.epsilon: must be positive, got 0"
        );
        let occ = occupancy(
            &mdp,
            PolicyRef::Deterministic(&[0; 5]),
            &OccupancyConfig {
                gamma: 0.5,
                tolerance: 1e-12,
                max_steps: 1000,
            },
        );
        assert!((occ.zeta.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    /// Regression: the best response's million sweeps and the occupancy's million steps
    /// were hard-coded, and a run that hit them looked like any other. Two states that
    /// swap every step never settle: at gamma 1 - 1e-7 value iteration's span shrinks by
    /// 1e-7 a sweep and the occupancy's tail by as little a step, so both reach their caps.
    #[test]
    fn a_best_response_stopped_at_its_cap_is_reported_not_silent() {
        let mdp = SparseMdp::new(
            2,
            1,
            vec![0, 1, 2],
            vec![1, 0],
            vec![1.0; 2],
            vec![1.0, 0.0],
        )
        .unwrap();
        let features = FeatureMap::dense(2, 1, vec![1.0, 0.0]).unwrap();
        let problem = Problem::new(&mdp, &features, &[0.3], 1.0 - 1e-7);
        let settings = LearnerConfigs::default()
            .with(IrlConfig {
                max_iterations: 1,
                ..IrlConfig::default()
            })
            .unwrap();
        let learned = Projection.learn(&problem, &settings).unwrap();
        assert_eq!(learned.diagnostics.capped, 2, "{:?}", learned.diagnostics);
        let trace = serde_json::to_string(&learned.trace).unwrap();
        assert_eq!(trace.matches("\"capped\":true").count(), 2, "{trace}");
        let (_, _, sweeps, solved) = best_response(
            &mdp,
            &features,
            &[1.0],
            1.0 - 1e-7,
            &IrlConfig::default(),
            None,
        )
        .unwrap();
        assert_eq!((sweeps, solved), (BEST_RESPONSE_MAX_SWEEPS, false));
        // At an ordinary discount nothing is capped, and nothing extra is written.
        let problem = Problem::new(&mdp, &features, &[0.3], 0.9);
        let learned = Projection.learn(&problem, &settings).unwrap();
        assert_eq!(learned.diagnostics.capped, 0);
        let trace = serde_json::to_string(&learned.trace).unwrap();
        assert!(!trace.contains("capped"), "{trace}");
    }

    /// An `Mdp` implemented outside hwirl, with 257 actions: one state that stays.
    struct Wide;

    impl Mdp for Wide {
        fn num_states(&self) -> usize {
            1
        }
        fn num_actions(&self) -> usize {
            257
        }
        fn start(&self) -> &[f64] {
            &[1.0]
        }
        fn q_values(&self, v: &[f64], r: &[f64], gamma: f64, q: &mut [f64]) {
            for (qi, ri) in q.iter_mut().zip(r) {
                *qi = ri + gamma * v[0];
            }
        }
        fn push_pairs(&self, x: &[f64], out: &mut [f64]) {
            out[0] = x.iter().sum();
        }
    }

    impl crate::learn::maxent::SoftBackup for Wide {}

    /// Regression: an `Mdp` of more than 256 actions (possible for one implemented outside
    /// hwirl) was solved, its best action 256 written as 0 (`as u8`), and IRL drew its
    /// initial policy with `rng.below(actions) as u8`. Every solver and IRL refuse it.
    #[test]
    fn an_mdp_of_more_than_256_actions_is_refused_by_the_solvers_and_irl() {
        use crate::solve::{SolveMethod, solve_mdp};
        let mut values = vec![0.0; 257];
        values[256] = 1.0;
        let r = Reward::new(values.clone(), 257).unwrap();
        let cfg = ViConfig {
            gamma: 0.9,
            tolerance: 1e-9,
            max_sweeps: 100,
        };
        assert_eq!(
            value_iteration(&Wide, &r, &cfg, None),
            Err(SolveError::Actions(257))
        );
        for method in SolveMethod::ALL {
            assert_eq!(
                solve_mdp(&Wide, &r, method, &cfg, None),
                Err(SolveError::Actions(257))
            );
        }
        let features = FeatureMap::dense(257, 1, values).unwrap();
        let problem = Problem::new(&Wide, &features, &[1.0], 0.999);
        for algorithm in [Algorithm::Projection, Algorithm::MaxMargin] {
            assert_eq!(
                irl(&problem, algorithm, &IrlConfig::default()).unwrap_err(),
                IrlError::Solve(SolveError::Actions(257))
            );
        }
        let e = crate::learn::maxent::maxent(&problem, &Default::default());
        assert!(
            e.unwrap_err()
                .to_string()
                .contains("the MDP has 257 actions"),
            "maxent"
        );
    }
}
