//! Maximum causal entropy IRL (Ziebart, Bagnell and Dey, 2010; Ziebart's thesis, 2010,
//! Ch. 6), discounted and infinite-horizon, over any [`Mdp`] and [`FeatureMap`].
//!
//! The inner solver, soft value iteration, is in [`soft`] (with its factored form on the
//! highway); its vectorized logarithm and exponential in [`fastmath`].
//!
//! # The optimization
//!
//! With `mu` normalized as everywhere in hwirl (`zeta` sums to 1, `mu = phi^T zeta - offset`),
//! the Lagrangian dual of the maximum causal entropy problem is the convex function
//!
//! `f(w) = (1 - gamma) rho . V_w - w . (mu_E + offset)`, with gradient `mu(w) - mu_E`,
//!
//! where `V_w` are the soft values of the reward `phi w` and `mu(w)` is the feature
//! expectation of its soft policy, computed exactly by [`occupancy`] with
//! [`PolicyRef::Stochastic`].
//!
//! **A prior is needed.** `f` is bounded below only if some policy reaches `mu_E`. On the
//! highway it is not: the PCA basis is built from the demonstrations themselves, and one
//! 1200-step demonstration's `mu_E` lies outside the set of feature expectations any
//! policy reaches from the start distribution (measured on seed 1: without a prior, LN's
//! `|mu_E - mu(w)|` levelled off at 58% of its start while `|w|` grew by 4x per line-search
//! step, to 3e5 after 13 evaluations, where one soft value iteration took 32000 sweeps
//! instead of 300; with the prior, all 17 basis styles end at 50-65% of their starting
//! distance, the two held-out styles LM3 and RM3 at 3-5%). So
//! hwirl minimizes the dual with a Gaussian prior on the weights (Ziebart's thesis uses
//! one too), in a scaled variable that makes the problem dimensionless:
//!
//! `F(u) = f(w) + (l2 / 2) |u|^2` with `w = u / |g0|`, `g0 = mu(0) - mu_E`,
//!
//! `grad F(u) = (mu(w) - mu_E) / |g0| + l2 u`, which has norm 1 at `u = 0` (the uniform
//! policy). In `w` this is the prior `(lambda / 2) |w|^2` with `lambda = l2 |g0|^2`, and its
//! optimum satisfies `mu_E - mu(w) = lambda w`. Because the prior is isotropic in the
//! variant's own features, the importance rating (feature `i` scaled by `sqrt(ev_i)`) now
//! changes the optimum: it is the same as a prior on the unscaled weights with variance
//! proportional to `ev_i`, so components that explain more of the demonstrations are
//! penalized less. (With `l2 = 0` and a reachable `mu_E`, the rating would change only
//! the optimizer's path, not its limit.)
//!
//! `F` and its gradient are exact up to the solver tolerances, so instead of a fixed-step
//! method this uses L-BFGS with a More-Thuente line search from the `argmin` crate: the
//! line search needs no step size, and L-BFGS reaches the tolerance in 6 to 12
//! evaluations per style on the highway (a fixed-step Adam needs a step size tuned to the
//! curvature and typically hundreds of steps, each a soft value iteration).
//!
//! It stops when `|grad F(u)| <= gradient_tolerance` (default 0.01, i.e. 1% of the
//! uniform policy's gradient), when the line search can make no more progress, after
//! `max_iterations` L-BFGS iterations or after `max_evaluations` evaluations. The output is
//! the evaluated point with the smallest `F`; the learned deterministic policy is the
//! greedy policy of its soft `Q`.

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use serde::Serialize;

use crate::features::map::FeatureMap;
use crate::learn::settings::{
    LearnerConfig, SettingError, require, require_at_least_one, require_positive,
};
use crate::learn::{
    Diagnostics, LearnError, Learned, Learner, LearnerConfigs, LearnerError, Problem, Trace,
};
use crate::solve::SolveError;
use crate::solve::{OccupancyConfig, PolicyRef, occupancy_from};

mod fastmath;
mod soft;

pub use soft::{
    SoftBackup, SoftReward, SoftViConfig, SoftViReport, soft_policy, soft_value_iteration,
};

/// Settings of [`maxent`] (section `learn.maxent`). The defaults are the documented ones
/// of hwirl; the discount comes from the [`Problem`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct MaxEntConfig {
    /// Stop when `|grad F(u)| <= gradient_tolerance`, where `|grad F(0)| = 1`. Default 0.01,
    /// the same relative 1% as the projection method's `epsilon`.
    pub gradient_tolerance: f64,
    /// L-BFGS iteration cap (each iteration is a line search of one or more evaluations).
    /// Default 50.
    pub max_iterations: usize,
    /// Cap on evaluations of `f` and its gradient (one soft value iteration and one
    /// occupancy each), over all line searches. Default 200.
    pub max_evaluations: usize,
    /// L-BFGS memory (correction pairs kept). Default 7.
    pub memory: usize,
    /// Strength `l2` of the Gaussian prior on the scaled weights `u = |g0| w` (see the
    /// module docs; `lambda = l2 |g0|^2` in `w`). Default 0.01: the prior's pull `l2 |u|`
    /// balances a feature gap of 1% of the uniform policy's at `|u| = 1`; on the highway
    /// the optima (`|u| = remaining gap / l2`) lie at `|u|` of about 4 (held-out styles)
    /// to 65 (basis styles).
    pub l2: f64,
    /// Sup-norm tolerance of every soft value iteration, in nats. Default 1e-4: `f` is
    /// then accurate to `1e-7` (times `1 - gamma` from the values), below the decreases the
    /// line search compares near the end, and the soft policy to a relative `1e-4`, which
    /// moves `mu` by far less than the gradient tolerance.
    pub soft_vi_tolerance: f64,
    /// L1 accuracy of every exact occupancy. Default 1e-10.
    pub occupancy_tolerance: f64,
    /// Compute the soft policy's `mu(w)` (and the dual's start value) from the
    /// demonstrations' own first states ([`crate::solve::empirical_start`]) instead of the
    /// MDP's start distribution, so that `mu_E - mu(w)` compares the expert with the soft
    /// policy from the states the demonstrations began in. With few demonstrations the
    /// MDP's start distribution weighs states near no demonstration's start, and the
    /// gradient then lowers the reward of whatever features they have only because no
    /// demonstration passed there (Ziebart et al., 2008, start the forward pass from the
    /// demonstrations' initial states). Needs the problem's demonstrations. Default false.
    pub empirical_start: bool,
}

impl Default for MaxEntConfig {
    fn default() -> Self {
        MaxEntConfig {
            gradient_tolerance: 0.01,
            max_iterations: 50,
            max_evaluations: 200,
            memory: 7,
            l2: 0.01,
            soft_vi_tolerance: 1e-4,
            occupancy_tolerance: 1e-10,
            empirical_start: false,
        }
    }
}

impl LearnerConfig for MaxEntConfig {
    const SECTION: &'static str = "maxent";

    fn check(&self) -> Result<(), SettingError> {
        require_positive::<Self>(&[("gradient_tolerance", self.gradient_tolerance)])?;
        require_at_least_one::<Self>(&[
            ("max_iterations", self.max_iterations),
            ("max_evaluations", self.max_evaluations),
            ("memory", self.memory),
        ])?;
        require::<Self>(
            self.l2.is_finite() && self.l2 >= 0.0,
            "l2",
            "finite and at least 0",
            self.l2,
        )?;
        require_positive::<Self>(&[
            ("soft_vi_tolerance", self.soft_vi_tolerance),
            ("occupancy_tolerance", self.occupancy_tolerance),
        ])
    }
}

/// Why a maximum causal entropy run failed: the reasons every learner shares, or the
/// optimizer's own ([`LearnerError::Method`]).
pub type MaxEntError = LearnerError<OptimizerError>;

/// The L-BFGS optimizer's (argmin's) own error, kept whole: it failed for a reason other
/// than stopping.
#[derive(Debug, Clone)]
pub struct OptimizerError(std::sync::Arc<argmin::core::Error>);

impl std::fmt::Display for OptimizerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "L-BFGS failed: {}", self.0)
    }
}

impl std::error::Error for OptimizerError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl PartialEq for OptimizerError {
    /// The same message.
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

impl From<argmin::core::Error> for MaxEntError {
    fn from(e: argmin::core::Error) -> MaxEntError {
        LearnerError::Method(OptimizerError(std::sync::Arc::new(e)))
    }
}

/// One evaluation of the dual and its gradient.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MaxEntEvaluation {
    /// The weights `w`.
    pub w: Vec<f64>,
    /// The scaled, regularized dual `F(u)` (minimized; see the module docs).
    pub objective: f64,
    /// `|grad F(u)|`, which is 1 at `w = 0`.
    pub gradient_norm: f64,
    /// `|mu_E - mu(w)|`, the distance in feature space.
    pub distance: f64,
    /// Soft value iteration sweeps spent.
    pub sweeps: usize,
}

/// The result of [`maxent`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MaxEntReport {
    /// Every evaluation in order (the first is `w = 0`, the uniform policy).
    pub evaluations: Vec<MaxEntEvaluation>,
    /// Index into `evaluations` of the output: the smallest objective.
    pub best: usize,
    /// L-BFGS iterations run.
    pub iterations: usize,
    /// Whether the gradient tolerance was reached.
    pub converged: bool,
    /// Why the optimizer stopped, in its words.
    pub stop_reason: String,
    /// The prior's strength in `w` units, `lambda = l2 |mu_E - mu(0)|^2`.
    pub lambda: f64,
    /// The output weights.
    pub w: Vec<f64>,
    /// The output's soft policy `pi(a | s)`, one row per state.
    #[serde(skip)]
    pub soft_policy: Vec<f64>,
    /// The greedy policy of the output's soft Q-values: the learned deterministic policy.
    #[serde(skip)]
    pub policy: Vec<u8>,
    /// The output's feature expectation `mu(w)`.
    pub mu: Vec<f64>,
}

impl MaxEntReport {
    /// The output's evaluation.
    pub fn best_evaluation(&self) -> &MaxEntEvaluation {
        &self.evaluations[self.best]
    }

    /// Total soft value iteration sweeps.
    pub fn sweeps(&self) -> usize {
        self.evaluations.iter().map(|e| e.sweeps).sum()
    }
}

/// The state of one evaluation kept for the output and for the next warm start.
#[derive(Clone)]
struct Evaluated {
    u: Vec<f64>,
    objective: f64,
    gradient: Vec<f64>,
    soft: SoftViReport,
    mu: Vec<f64>,
}

/// The dual as argmin sees it, in the scaled variable `u = |g0| w`: evaluations are
/// cached (argmin asks for the cost and the gradient of a point separately) and
/// warm-start each other.
struct Dual<'a, M: ?Sized> {
    mdp: &'a M,
    features: &'a FeatureMap,
    mu_e: &'a [f64],
    /// The start distribution of `mu(w)` and of the dual's start value.
    start: Vec<f64>,
    /// `mu_E + offset`, the linear term of `f`.
    linear: Vec<f64>,
    /// `1 / |g0|`: `w = scale u`.
    scale: f64,
    gamma: f64,
    config: MaxEntConfig,
    last: RefCell<Option<Evaluated>>,
    best: RefCell<Option<Evaluated>>,
    log: RefCell<Vec<MaxEntEvaluation>>,
}

/// Raised inside the optimizer to stop it: the evaluation cap is hit, or a soft value
/// iteration refused its inputs.
#[derive(Debug, thiserror::Error)]
enum Stop {
    /// The evaluation cap.
    #[error("evaluation cap reached")]
    Cap,
    /// A soft value iteration refused its inputs.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<M: SoftBackup + ?Sized> Dual<'_, M> {
    /// Evaluate `F` and its gradient at `u` (cached for the last point).
    fn evaluate(&self, u: &[f64]) -> Result<(f64, Vec<f64>), Stop> {
        if let Some(e) = self.last.borrow().as_ref()
            && e.u == u
        {
            return Ok((e.objective, e.gradient.clone()));
        }
        if self.log.borrow().len() >= self.config.max_evaluations {
            return Err(Stop::Cap);
        }
        let warm = self.last.borrow_mut().take().map(|e| e.soft.values);
        let e = self.compute(u, warm)?;
        self.log.borrow_mut().push(MaxEntEvaluation {
            w: u.iter().map(|x| x * self.scale).collect(),
            objective: e.objective,
            gradient_norm: norm(&e.gradient),
            distance: self
                .mu_e
                .iter()
                .zip(&e.mu)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt(),
            sweeps: e.soft.sweeps,
        });
        let out = (e.objective, e.gradient.clone());
        let better = self
            .best
            .borrow()
            .as_ref()
            .is_none_or(|b| e.objective < b.objective);
        if better {
            *self.best.borrow_mut() = Some(e.clone());
        }
        *self.last.borrow_mut() = Some(e);
        Ok(out)
    }

    /// `F(u) = f(scale u) + l2/2 |u|^2` and `grad F = scale (mu(w) - mu_E) + l2 u`.
    fn compute(&self, u: &[f64], warm: Option<Vec<f64>>) -> Result<Evaluated, SolveError> {
        let config = &self.config;
        let na = self.mdp.num_actions();
        let w: Vec<f64> = u.iter().map(|x| x * self.scale).collect();
        let r = self.features.reward(&w);
        let soft = soft_value_iteration(
            self.mdp,
            &r,
            &SoftViConfig {
                gamma: self.gamma,
                tolerance: config.soft_vi_tolerance,
                max_sweeps: 1_000_000,
            },
            warm.as_deref(),
        )?;
        let pi = soft.policy(na);
        let zeta = occupancy_from(
            self.mdp,
            &self.start,
            PolicyRef::Stochastic(&pi),
            &OccupancyConfig {
                gamma: self.gamma,
                tolerance: config.occupancy_tolerance,
                max_steps: 1_000_000,
            },
        )
        .zeta;
        let mu = self.features.expectation(&zeta);
        let start_value = dot(&self.start, &soft.values);
        let objective =
            (1.0 - self.gamma) * start_value - dot(&w, &self.linear) + config.l2 / 2.0 * dot(u, u);
        let gradient = mu
            .iter()
            .zip(self.mu_e)
            .zip(u)
            .map(|((m, e), x)| self.scale * (m - e) + config.l2 * x)
            .collect();
        Ok(Evaluated {
            u: u.to_vec(),
            objective,
            gradient,
            soft,
            mu,
        })
    }
}

impl<M: SoftBackup + ?Sized> CostFunction for &Dual<'_, M> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.evaluate(u)?.0)
    }
}

impl<M: SoftBackup + ?Sized> Gradient for &Dual<'_, M> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, u: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        Ok(self.evaluate(u)?.1)
    }
}

/// Run maximum causal entropy IRL on `problem` (its MDP, features, `mu_E` and discount;
/// see the module docs), from `w = 0`.
///
/// # Errors
/// [`MaxEntError`] when the problem's shapes or discount or a setting are out of range
/// (checked before any work), or the optimizer fails.
pub fn maxent(problem: &Problem<'_>, config: &MaxEntConfig) -> Result<MaxEntReport, MaxEntError> {
    let (mdp, features, mu_e, gamma) = problem.parts();
    let k = features.k();
    problem.check()?;
    crate::solve::check_actions(mdp)?;
    config.check()?;
    let start = problem.start::<MaxEntConfig, _>(config.empirical_start)?;
    // mu = phi^T zeta - offset, so the expectation of the zero vector is -offset.
    let offset = features.expectation(&vec![0.0; features.pairs()]);
    let linear: Vec<f64> = mu_e.iter().zip(&offset).map(|(e, o)| e - o).collect();
    let mut dual = Dual {
        mdp,
        features,
        mu_e,
        start,
        linear,
        scale: 1.0,
        gamma,
        config: *config,
        last: RefCell::new(None),
        best: RefCell::new(None),
        log: RefCell::new(Vec::new()),
    };
    // w = 0 is the uniform policy; its distance sets the scale of the problem.
    let zero = dual.compute(&vec![0.0; k], None)?;
    let g0 = norm(&zero.gradient);
    let mut iterations = 0;
    let stop_reason = if g0 == 0.0 {
        dual.best = RefCell::new(Some(zero));
        dual.log.borrow_mut().push(MaxEntEvaluation {
            w: vec![0.0; k],
            objective: 0.0,
            gradient_norm: 0.0,
            distance: 0.0,
            sweeps: 0,
        });
        "the uniform policy matches mu_E".to_owned()
    } else {
        dual.scale = 1.0 / g0;
        // Log w = 0 in the scaled form, where its gradient norm is 1.
        match dual.evaluate(&vec![0.0; k]) {
            Err(Stop::Solve(e)) => return Err(e.into()),
            Err(e) => return Err(argmin::core::Error::new(e).into()),
            Ok(_) => {}
        }
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), config.memory)
            .with_tolerance_grad(config.gradient_tolerance)?
            .with_tolerance_cost(0.0)?;
        let result = Executor::new(&dual, solver)
            .configure(|s| {
                s.param(vec![0.0; k])
                    .max_iters(config.max_iterations as u64)
            })
            .run();
        match result {
            Ok(res) => {
                iterations = res.state().get_iter() as usize;
                res.state()
                    .get_termination_reason()
                    .map_or_else(|| "stopped".to_owned(), |r| r.text().to_owned())
            }
            Err(e) => match e.downcast::<Stop>() {
                Ok(Stop::Cap) => format!("evaluation cap of {} reached", config.max_evaluations),
                Ok(Stop::Solve(e)) => return Err(e.into()),
                Err(e) => return Err(e.into()),
            },
        }
    };
    let scale = dual.scale;
    let evaluations = dual.log.into_inner();
    let best_eval = dual.best.into_inner().expect("w = 0 was evaluated");
    let best = evaluations
        .iter()
        .position(|e| e.objective == best_eval.objective)
        .unwrap_or(0);
    let na = mdp.num_actions();
    Ok(MaxEntReport {
        best,
        iterations,
        converged: norm(&best_eval.gradient) <= config.gradient_tolerance,
        stop_reason,
        lambda: config.l2 * g0 * g0,
        soft_policy: best_eval.soft.policy(na),
        policy: best_eval.soft.greedy_policy(na),
        mu: best_eval.mu,
        w: best_eval.u.iter().map(|x| x * scale).collect(),
        evaluations,
    })
}

/// Maximum causal entropy IRL as a [`Learner`]; its policy is the greedy policy of the
/// output's soft Q-values.
#[derive(Debug, Clone, Copy)]
pub struct MaxEnt;

impl Learner for MaxEnt {
    fn name(&self) -> &'static str {
        "maxent"
    }
    fn summary(&self) -> &'static str {
        "Ziebart et al. (2010), maximum causal entropy IRL: L-BFGS on the dual with a Gaussian prior"
    }
    fn learns_reward(&self) -> bool {
        true
    }
    fn settings_section(&self) -> Option<&'static str> {
        Some(MaxEntConfig::SECTION)
    }
    fn learn(
        &self,
        problem: &Problem<'_>,
        settings: &LearnerConfigs,
    ) -> Result<Learned, LearnError> {
        let out = maxent(problem, &settings.get::<MaxEntConfig>())
            .map_err(|e| LearnError::new(self.name(), e))?;
        let best = out.best_evaluation();
        let diagnostics = Diagnostics {
            iterations: out.iterations,
            best_iteration: out.best,
            converged: out.converged,
            distance: Some(best.distance),
            final_t: Some(best.gradient_norm),
            sweeps: out.sweeps(),
            capped: 0,
        };
        Ok(Learned {
            table: None,
            w: Some(out.w),
            policy: out.policy,
            diagnostics,
            trace: Trace::of(&out.evaluations).map_err(|e| LearnError::new(self.name(), e))?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::fastmath::{exp_nonpositive, ln_positive};
    use super::*;
    use crate::learn::ProblemError;
    use crate::mdp::{HighwayMdp, SparseMdp};
    use crate::solve::occupancy;
    use hwirl_core::highway::PAIRS;
    use hwirl_core::highway::{ACTIONS, STATES};

    #[test]
    fn vectorized_ln_matches_the_standard_one() {
        let mut rng = hwirl_core::simulator::Rng::new(3);
        let xs: Vec<f64> = (0..20_000)
            .map(|i| match i % 4 {
                0 => rng.next_f64() * 5.0 + 1e-300,
                1 => 1.0 + (rng.next_f64() - 0.5) * 1e-6,
                2 => (rng.next_f64() * 1400.0 - 700.0).exp(),
                _ => 1.0 + rng.next_f64() * 4.0,
            })
            .collect();
        let mut ys = xs.clone();
        ln_positive(&mut ys);
        for (x, y) in xs.iter().zip(&ys) {
            let want = x.ln();
            assert!(
                (y - want).abs() <= 4e-16 * want.abs().max(1.0),
                "ln {x}: {y} vs {want}"
            );
        }
    }
    use crate::solve::{ViConfig, value_iteration};
    use hwirl_core::simulator::Rng;

    const TIGHT: SoftViConfig = SoftViConfig {
        gamma: 0.9,
        tolerance: 1e-12,
        max_sweeps: 100_000,
    };

    /// State 0: both actions lead to state 1, with rewards 0 and ln 3. State 1 is
    /// absorbing with reward 1 for both actions. By hand:
    /// `V(1) = log(2 e^(1 + g V(1)))`, so `V(1) = (1 + ln 2) / (1 - g)`;
    /// `V(0) = log(e^(g V(1)) + e^(ln 3 + g V(1))) = g V(1) + ln 4`; `pi(1 | 0) = 3/4`.
    #[test]
    fn soft_value_iteration_matches_a_hand_computed_soft_value() {
        let mdp = SparseMdp::new(
            2,
            2,
            vec![0, 1, 2, 3, 4],
            vec![1, 1, 1, 1],
            vec![1.0; 4],
            vec![1.0, 0.0],
        )
        .unwrap();
        let r = [0.0, 3f64.ln(), 1.0, 1.0];
        let sol = soft_value_iteration(&mdp, &r, &TIGHT, None).unwrap();
        assert!(sol.converged);
        let v1 = (1.0 + 2f64.ln()) / (1.0 - 0.9);
        let v0 = 0.9 * v1 + 4f64.ln();
        assert!((sol.values[1] - v1).abs() < 1e-9, "{:?}", sol.values);
        assert!((sol.values[0] - v0).abs() < 1e-9, "{:?}", sol.values);
        let pi = sol.policy(2);
        assert!(
            (pi[1] - 0.75).abs() < 1e-12 && (pi[0] - 0.25).abs() < 1e-12,
            "{pi:?}"
        );
        assert_eq!(sol.greedy_policy(2), vec![1, 0]);
        // A warm start from the answer stops at once.
        let warm = soft_value_iteration(&mdp, &r, &TIGHT, Some(&sol.values)).unwrap();
        assert!(warm.sweeps <= 2, "{}", warm.sweeps);
    }

    /// A random MDP: `states` x `actions`, three successors per pair, uniform start.
    fn random_mdp(states: usize, actions: usize, seed: u64) -> SparseMdp {
        let mut rng = Rng::new(seed);
        let mut row_start = vec![0];
        let (mut next, mut prob) = (Vec::new(), Vec::new());
        for _ in 0..states * actions {
            let w: Vec<f64> = (0..3).map(|_| rng.next_f64() + 0.1).collect();
            let total: f64 = w.iter().sum();
            for x in w {
                next.push(rng.below(states as u32));
                prob.push(x / total);
            }
            row_start.push(next.len());
        }
        SparseMdp::new(
            states,
            actions,
            row_start,
            next,
            prob,
            vec![1.0 / states as f64; states],
        )
        .unwrap()
    }

    #[test]
    fn soft_policy_approaches_the_hard_max_as_the_reward_scale_grows() {
        let mdp = random_mdp(8, 3, 7);
        let mut rng = Rng::new(8);
        let r: Vec<f64> = (0..24).map(|_| rng.next_f64()).collect();
        let hard = value_iteration(
            &mdp,
            &crate::mdp::Reward::new(r.clone(), 3).unwrap(),
            &ViConfig {
                gamma: 0.9,
                tolerance: 1e-12,
                max_sweeps: 100_000,
            },
            None,
        )
        .unwrap();
        let mut previous = 0.0;
        for scale in [1.0, 10.0, 100.0, 1000.0] {
            let scaled: Vec<f64> = r.iter().map(|x| x * scale).collect();
            let sol = soft_value_iteration(&mdp, &scaled, &TIGHT, None).unwrap();
            let pi = sol.policy(3);
            // The least probability any state gives the hard-max action.
            let worst = (0..8)
                .map(|s| pi[s * 3 + usize::from(hard.policy[s])])
                .fold(1.0f64, f64::min);
            assert!(worst >= previous, "scale {scale}: {worst} < {previous}");
            previous = worst;
            if scale >= 100.0 {
                // (At small scales the entropy bonus may still change the greedy action.)
                assert_eq!(sol.greedy_policy(3), hard.policy, "scale {scale}");
            }
            // Soft values over the scale approach the hard values.
            let gap = (0..8)
                .map(|s| (sol.values[s] / scale - hard.values[s]).abs())
                .fold(0.0, f64::max);
            assert!(
                gap <= 3f64.ln() / (1.0 - 0.9) / scale + 1e-9,
                "scale {scale}: {gap}"
            );
        }
        assert!(previous > 1.0 - 1e-9, "{previous}");
    }

    #[test]
    fn factored_highway_backup_agrees_with_the_generic_one() {
        let highway = HighwayMdp::default();
        let sparse = SparseMdp::from_highway(&hwirl_core::highway::TrafficModel::DEFAULT);
        let mut rng = Rng::new(3);
        // Rewards up to 800 nats apart within a row also exercise the underflow fallback.
        let r: Vec<f64> = (0..PAIRS)
            .map(|i| {
                if i % 7 == 0 {
                    -800.0 * rng.next_f64()
                } else {
                    rng.next_f64() - 0.5
                }
            })
            .collect();
        let v: Vec<f64> = (0..STATES).map(|_| 50.0 * rng.next_f64()).collect();
        let prepared = SoftReward::new(r, ACTIONS).unwrap();
        let mut q = vec![0.0; PAIRS];
        let (mut a, mut b) = (vec![0.0; STATES], vec![0.0; STATES]);
        highway.soft_backup(&v, &prepared, 0.999, &mut q, &mut a);
        sparse.soft_backup(&v, &prepared, 0.999, &mut q, &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{x} vs {y}");
        }
    }

    /// An occupancy at gamma 0.9, exact to 1e-14.
    const EXACT: OccupancyConfig = OccupancyConfig {
        gamma: 0.9,
        tolerance: 1e-14,
        max_steps: 1_000_000,
    };

    /// A random MDP of 10 states and 3 actions, 4 random features in `[0, 1)` and the expert,
    /// a fixed random stochastic policy; and the number of actions.
    fn random_expert() -> (SparseMdp, FeatureMap, Vec<f64>, usize) {
        let (states, actions, k) = (10, 3, 4);
        let mdp = random_mdp(states, actions, 11);
        let mut rng = Rng::new(12);
        let phi: Vec<f64> = (0..states * actions * k).map(|_| rng.next_f64()).collect();
        let features = FeatureMap::dense(states * actions, k, phi).unwrap();
        let mut pi: Vec<f64> = (0..states * actions)
            .map(|_| rng.next_f64() + 0.05)
            .collect();
        for row in pi.chunks_exact_mut(actions) {
            let t: f64 = row.iter().sum();
            row.iter_mut().for_each(|x| *x /= t);
        }
        (mdp, features, pi, actions)
    }

    /// With a feasible `mu_E` (the exact feature expectation of some stochastic policy) and
    /// no prior, the optimum matches it: `|mu_E - mu(w)| <= 1e-6 |mu_E - mu(0)|`.
    #[test]
    fn maxent_matches_a_feasible_expert_feature_expectation() {
        let (mdp, features, pi, actions) = random_expert();
        let config = MaxEntConfig {
            gradient_tolerance: 1e-6,
            l2: 0.0,
            soft_vi_tolerance: 1e-12,
            occupancy_tolerance: 1e-14,
            ..MaxEntConfig::default()
        };
        let occ = occupancy(&mdp, PolicyRef::Stochastic(&pi), &EXACT);
        let mu_e = features.expectation(&occ.zeta);
        let out = maxent(&Problem::new(&mdp, &features, &mu_e, 0.9), &config).unwrap();
        assert!(out.converged, "{}", out.stop_reason);
        let best = out.best_evaluation();
        let start = out.evaluations[0].distance;
        assert!(
            best.distance <= 1e-6 * start,
            "{} vs {start}",
            best.distance
        );
        let matched: f64 = out
            .mu
            .iter()
            .zip(&mu_e)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((matched - best.distance).abs() < 1e-15);
        // The soft policy is a distribution in every state.
        for row in out.soft_policy.chunks_exact(actions) {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    /// With `empirical_start`, `mu(w)` is the soft policy's from the demonstrations' first
    /// states: an expert whose `mu_E` is that of a stochastic policy from state 3 alone is
    /// matched from there; without demonstrations the setting is refused.
    #[test]
    fn the_empirical_start_matches_the_expert_from_its_own_starts() {
        let (mdp, features, pi, _) = random_expert();
        let states = 10;
        let mut from_3 = vec![0.0; states];
        from_3[3] = 1.0;
        let occ = crate::solve::occupancy_from(&mdp, &from_3, PolicyRef::Stochastic(&pi), &EXACT);
        let mu_e = features.expectation(&occ.zeta);
        // Only the first states of the demonstrations matter here (mu_E is given).
        let demos = vec![vec![(3, 0), (5, 1)], vec![(3, 2)]];
        let problem = Problem::new(&mdp, &features, &mu_e, 0.9).with_demos(&demos);
        let config = MaxEntConfig {
            gradient_tolerance: 1e-6,
            l2: 0.0,
            soft_vi_tolerance: 1e-12,
            occupancy_tolerance: 1e-14,
            empirical_start: true,
            ..MaxEntConfig::default()
        };
        let out = maxent(&problem, &config).unwrap();
        assert!(out.converged, "{}", out.stop_reason);
        let start = out.evaluations[0].distance;
        assert!(out.best_evaluation().distance <= 1e-6 * start);
        // Its mu is the soft policy's from state 3, not from the MDP's start distribution.
        let cfg = EXACT;
        let soft = PolicyRef::Stochastic(&out.soft_policy);
        let from =
            features.expectation(&crate::solve::occupancy_from(&mdp, &from_3, soft, &cfg).zeta);
        let own = features.expectation(&occupancy(&mdp, soft, &cfg).zeta);
        let gap =
            |a: &[f64], b: &[f64]| norm(&a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<_>>());
        assert!(gap(&from, &out.mu) < 1e-12, "{}", gap(&from, &out.mu));
        assert!(gap(&own, &out.mu) > 1e-3, "{}", gap(&own, &out.mu));
        assert_eq!(
            maxent(&Problem::new(&mdp, &features, &mu_e, 0.9), &config)
                .unwrap_err()
                .to_string(),
            "invalid setting: learn.maxent.empirical_start: must be false when the problem \
             has no demonstrations, got 1"
        );
    }

    /// Regression: `SoftReward::new(_, 0)` divided into chunks of 0 and panicked, and soft
    /// value iteration indexed a reward of the wrong length or ran with any discount; both
    /// now check their inputs as `value_iteration` does.
    #[test]
    fn soft_value_iteration_refuses_what_value_iteration_refuses() {
        use crate::mdp::RewardError;
        use crate::solve::SolveError;
        assert_eq!(
            SoftReward::new(vec![1.0; 4], 0).unwrap_err(),
            RewardError::NoActions
        );
        assert!(matches!(
            SoftReward::new(vec![1.0; 5], 2),
            Err(RewardError::Shape {
                values: 5,
                actions: 2
            })
        ));
        let mdp = random_mdp(4, 2, 1);
        let ok = SoftViConfig {
            gamma: 0.9,
            tolerance: 1e-6,
            max_sweeps: 1000,
        };
        assert_eq!(
            soft_value_iteration(&mdp, &[0.0; 6], &ok, None).unwrap_err(),
            SolveError::Reward { got: 6, pairs: 8 }
        );
        let discount = SoftViConfig { gamma: 1.0, ..ok };
        assert_eq!(
            soft_value_iteration(&mdp, &[0.0; 8], &discount, None).unwrap_err(),
            SolveError::Gamma(1.0)
        );
        assert!(matches!(
            soft_value_iteration(&mdp, &[0.0; 8], &ok, Some(&[0.0; 3])),
            Err(SolveError::Warm { got: 3, states: 4 })
        ));
        assert!(
            soft_value_iteration(&mdp, &[0.0; 8], &ok, None)
                .unwrap()
                .converged
        );
    }

    #[test]
    fn maxent_refuses_mismatched_inputs() {
        let mdp = random_mdp(4, 2, 1);
        let features = FeatureMap::dense(8, 2, vec![1.0; 16]).unwrap();
        let config = MaxEntConfig::default();
        let problem = |features, mu_e| Problem::new(&mdp, features, mu_e, 0.999);
        assert_eq!(
            maxent(&problem(&features, &[0.0]), &config).unwrap_err(),
            MaxEntError::Problem(ProblemError::Dimension {
                found: 1,
                expected: 2
            })
        );
        let discount = Problem::new(&mdp, &features, &[0.0, 0.0], 1.0);
        let e = maxent(&discount, &config).unwrap_err();
        assert_eq!(e, MaxEntError::Problem(ProblemError::Gamma(1.0)));
        assert_eq!(e.to_string(), "gamma must be in [0, 1), got 1");
        let bad = MaxEntConfig {
            memory: 0,
            ..config
        };
        let e = maxent(&problem(&features, &[0.0, 0.0]), &bad).unwrap_err();
        assert!(matches!(
            e,
            MaxEntError::Setting(SettingError { key: "memory", .. })
        ));
        assert_eq!(
            e.to_string(),
            "invalid setting: learn.maxent.memory: must be at least 1, got 0"
        );
        let other = FeatureMap::dense(6, 2, vec![1.0; 12]).unwrap();
        assert!(matches!(
            maxent(&problem(&other, &[0.0, 0.0]), &config),
            Err(MaxEntError::Problem(ProblemError::Pairs {
                found: 6,
                expected: 8
            }))
        ));
    }

    #[test]
    fn vectorized_exp_matches_the_standard_one() {
        let mut xs: Vec<f64> = (0..19_000).map(|i| -(i as f64) * 0.0371).collect();
        xs.extend([0.0, -1e-300, -0.5 * std::f64::consts::LN_2, -700.0, -708.0]);
        let mut ys = xs.clone();
        exp_nonpositive(&mut ys);
        for (x, y) in xs.iter().zip(&ys) {
            let want = x.exp();
            assert!(
                (y - want).abs() <= 4e-16 * want,
                "exp({x}) = {want}, got {y}"
            );
        }
        let mut tiny = [-800.0, f64::NEG_INFINITY];
        exp_nonpositive(&mut tiny);
        assert!(tiny.iter().all(|&t| t > 0.0 && t < 1e-307));
    }
}
