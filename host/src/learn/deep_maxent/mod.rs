//! Deep maximum entropy IRL (Wulfmeier, Ondruska and Posner, 2015): a non-linear reward
//! `r(s, a) = f_theta(phi(s, a))`, a small multilayer perceptron ([`mlp::Mlp`]) over the
//! problem's features, trained by the maximum causal entropy gradient.
//!
//! # The gradient
//!
//! The demonstrations' log-likelihood under the soft policy of a reward `r` has the
//! gradient `zeta_E - zeta_r` with respect to `r(s, a)`: the expert's discounted
//! state-action occupancy ([`crate::solve::empirical_zeta`] of the demonstrations) minus the
//! soft policy's own ([`crate::solve::occupancy_from`], exact; from the demonstrations'
//! first states with `empirical_start`, the default), both normalized to sum 1 as
//! everywhere in hwirl. Back-propagating it through the network gives the gradient in
//! `theta`: `sum_(s,a) (zeta_r - zeta_E)(s, a) d f_theta(phi(s, a)) / d theta` (of the
//! negative log-likelihood, which is minimized), plus `l2 theta` on the weights. Each
//! epoch is one soft value iteration ([`crate::learn::soft_value_iteration`], warm-started
//! from the previous epoch's values), one occupancy and one Adam step. A linear network
//! (no hidden layer) is linear maximum entropy IRL with a first-order optimizer.
//!
//! The network is evaluated once per distinct feature vector (pairs without a stored row
//! have `phi = 0`), and back-propagated once per distinct vector with the summed occupancy
//! gap of its pairs: the same gradient as one back-propagation per pair, in a fraction of
//! the time where the features repeat (state features, one row per action).
//!
//! The reward is `phi . w + g_theta(phi)` with the linear skip connection (`skip`, the
//! default): the linear part starts at linear maximum entropy IRL's solution
//! (`maxent_start`) and keeps its scaled prior (`linear_l2`), the non-linear part has an
//! L2 (`l2`, by default divided by the number of demonstrations). By default the soft
//! policy's occupancy is computed from the demonstrations' own first states
//! (`empirical_start`). [`DeepMaxEntConfig::plain`] is the network without any of these.
//!
//! It runs `epochs` epochs, or stops earlier when the occupancy gap
//! `|zeta_E - zeta_r|_1` (in `[0, 2]`) reaches `gap_tolerance` or the gradient norm falls to
//! `gradient_tolerance` times its first; the output is the epoch with the smallest gap (or
//! the last, with `last_epoch`), and its policy the greedy policy of that reward's soft
//! `Q`-values. Deterministic: the network's initial weights come from `seed`, and every
//! sum runs in a fixed order.

use serde::Serialize;

use crate::learn::settings::{
    LearnerConfig, SettingError, require, require_at_least_one, require_positive,
};
use crate::learn::{
    Diagnostics, LearnError, Learned, Learner, LearnerConfigs, LearnerError, Problem, SoftViConfig,
    Trace, soft_value_iteration,
};
use crate::solve::{OccupancyConfig, PolicyRef, empirical_zeta, occupancy_from};
use hwirl_core::simulator::Rng;

pub mod mlp;

use mlp::{Adam, Mlp, Scratch};

/// Settings of [`deep_maxent`] (section `learn.deep_maxent`). The discount comes from the
/// [`Problem`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct DeepMaxEntConfig {
    /// Hidden layers (0: a linear reward). Default 2, as Wulfmeier et al.'s objectworld
    /// network.
    pub hidden_layers: usize,
    /// Units per hidden layer. Default 32.
    pub hidden_units: usize,
    /// Whether the reward adds a linear skip connection, `r = phi . w + g_theta(phi)`
    /// ([`mlp::Mlp::skip`]), so the network can express linear maximum entropy IRL's
    /// reward exactly. Default true.
    pub skip: bool,
    /// Scale of the output layer's initial weights against Glorot's (0: the network starts
    /// as the zero reward, the uniform soft policy). Default 1 (on the objectworld tuning
    /// seeds 101-103 at 64 demonstrations, 0 gave a normalized EVD of 3.4% against 2.2%).
    pub output_scale: f64,
    /// Adam's step size. Default 0.01.
    pub learning_rate: f64,
    /// Epochs (one soft value iteration, one occupancy and one Adam step each): the cap.
    /// Default 200.
    pub epochs: usize,
    /// L2 penalty on the weights of the network's non-linear part (not its biases, not the
    /// skip connection's linear weights); divided by the number of demonstrations when
    /// `l2_per_demonstration`. Default 0.8 (per demonstration; README, "A non-linear
    /// reward", has the settings tried).
    pub l2: f64,
    /// Divide `l2` by the number of demonstrations: the gradient is of the demonstrations'
    /// mean log-likelihood, so this is a fixed prior against their summed log-likelihood
    /// (maximum a posteriori), which weighs less the more demonstrations there are.
    /// Default true.
    pub l2_per_demonstration: bool,
    /// L2 penalty on the skip connection's linear weights `w`, in linear maximum entropy
    /// IRL's scaled units ([`crate::learn::MaxEntConfig::l2`]): the penalty is
    /// `(linear_l2 |g0|^2 / 2) |w|^2`, with `g0 = mu_0 - mu_E` the feature gap of the first
    /// epoch's reward (the zero reward when `output_scale` is 0), so with the non-linear
    /// part at 0 the objective is maximum entropy IRL's with `l2 = linear_l2`. Default
    /// 0.01, as maximum entropy IRL's.
    pub linear_l2: f64,
    /// Start the skip connection's weights at linear maximum entropy IRL's solution
    /// ([`crate::learn::maxent`] with `l2 = linear_l2`, this `empirical_start` and its other
    /// settings at their defaults), so with `output_scale` 0 the first epoch's reward is
    /// maxent's and the network learns what that linear reward misses. The linear part's
    /// prior is then maxent's own `lambda = linear_l2 |mu_0 - mu_E|^2`, from the uniform
    /// policy's gap. Without the skip connection (`skip` false, or no hidden layer) this
    /// changes nothing.
    /// Default true.
    pub maxent_start: bool,
    /// Compute the soft policy's occupancy `zeta_r` from the demonstrations' own first
    /// states ([`crate::solve::empirical_start`]) instead of the MDP's start distribution,
    /// as [`crate::learn::MaxEntConfig::empirical_start`] does for maxent. Default true.
    pub empirical_start: bool,
    /// Stop when the occupancy gap `|zeta_E - zeta_r|_1` is at most this. Default 0.01.
    pub gap_tolerance: f64,
    /// Stop when the gradient's norm in `theta` is at most this fraction of the first
    /// epoch's (0: never). Default 0.
    pub gradient_tolerance: f64,
    /// Output the last epoch's reward (true) instead of the epoch with the smallest
    /// occupancy gap (false). Default false.
    pub last_epoch: bool,
    /// Seed of the network's initial weights. Default 1.
    pub seed: u64,
    /// Sup-norm tolerance of every soft value iteration, in nats. Default 1e-4 (as
    /// maximum entropy IRL's).
    pub soft_vi_tolerance: f64,
    /// L1 accuracy of every exact occupancy. Default 1e-6: far below the occupancy gaps
    /// an Adam step follows (0.1 to 1 on the benchmarks), and the occupancy was 42% of a
    /// run's time at maximum entropy IRL's 1e-10, which its line search needs (on
    /// `hwirl bench-irl --demos 8`, 1e-6 gave the same EVD within its seed-to-seed spread
    /// and ran 25% faster).
    pub occupancy_tolerance: f64,
}

impl DeepMaxEntConfig {
    /// The plain network, the first defaults (2026-12-21): no skip connection (so no
    /// maxent start), an L2 of 1e-4 on every weight whatever the number of demonstrations,
    /// and the occupancy from the MDP's start distribution; the rest as the defaults. The
    /// `--set` flags that give it are `learn.deep_maxent.skip=false`,
    /// `learn.deep_maxent.l2=0.0001`, `learn.deep_maxent.l2_per_demonstration=false`,
    /// `learn.deep_maxent.linear_l2=0`, `learn.deep_maxent.maxent_start=false` and
    /// `learn.deep_maxent.empirical_start=false` (README, "On the highway", measured with it).
    pub fn plain() -> Self {
        DeepMaxEntConfig {
            skip: false,
            l2: 1e-4,
            l2_per_demonstration: false,
            linear_l2: 0.0,
            maxent_start: false,
            empirical_start: false,
            ..DeepMaxEntConfig::default()
        }
    }
}

impl Default for DeepMaxEntConfig {
    fn default() -> Self {
        DeepMaxEntConfig {
            hidden_layers: 2,
            hidden_units: 32,
            skip: true,
            output_scale: 1.0,
            learning_rate: 0.01,
            epochs: 200,
            l2: 0.8,
            l2_per_demonstration: true,
            linear_l2: 0.01,
            maxent_start: true,
            empirical_start: true,
            gap_tolerance: 0.01,
            gradient_tolerance: 0.0,
            last_epoch: false,
            seed: 1,
            soft_vi_tolerance: 1e-4,
            occupancy_tolerance: 1e-6,
        }
    }
}

/// The largest network: hidden layers and units per layer.
pub const MAX_HIDDEN_LAYERS: usize = 8;
/// The widest hidden layer.
pub const MAX_HIDDEN_UNITS: usize = 1024;
/// The most epochs of one run.
pub const MAX_EPOCHS: usize = 100_000;

impl LearnerConfig for DeepMaxEntConfig {
    const SECTION: &'static str = "deep_maxent";

    fn check(&self) -> Result<(), SettingError> {
        require::<Self>(
            self.hidden_layers <= MAX_HIDDEN_LAYERS,
            "hidden_layers",
            "at most 8",
            self.hidden_layers as f64,
        )?;
        require_at_least_one::<Self>(&[
            ("hidden_units", self.hidden_units),
            ("epochs", self.epochs),
        ])?;
        require::<Self>(
            self.hidden_units <= MAX_HIDDEN_UNITS,
            "hidden_units",
            "at most 1024",
            self.hidden_units as f64,
        )?;
        require::<Self>(
            self.epochs <= MAX_EPOCHS,
            "epochs",
            "at most 100000",
            self.epochs as f64,
        )?;
        require::<Self>(
            self.l2.is_finite() && self.l2 >= 0.0,
            "l2",
            "finite and at least 0",
            self.l2,
        )?;
        for (key, v) in [
            ("output_scale", self.output_scale),
            ("linear_l2", self.linear_l2),
            ("gradient_tolerance", self.gradient_tolerance),
        ] {
            require::<Self>(v.is_finite() && v >= 0.0, key, "finite and at least 0", v)?;
        }
        // A configuration file records the seed as a TOML integer, which is an i64.
        require::<Self>(
            i64::try_from(self.seed).is_ok(),
            "seed",
            "at most 2^63 - 1",
            self.seed as f64,
        )?;
        require_positive::<Self>(&[
            ("learning_rate", self.learning_rate),
            ("gap_tolerance", self.gap_tolerance),
            ("soft_vi_tolerance", self.soft_vi_tolerance),
            ("occupancy_tolerance", self.occupancy_tolerance),
        ])
    }
}

/// Why a deep maximum entropy run failed: the reasons every learner shares, or its own.
pub type DeepMaxEntError = LearnerError<DeepMaxEntFailure>;

/// Deep maximum entropy IRL's own reasons to fail.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DeepMaxEntFailure {
    /// The problem has no demonstrations: the gradient needs the expert's occupancy of
    /// every state-action pair, not only its feature expectation.
    #[error("deep-maxent learns from the demonstrations themselves, and the problem has none")]
    NoDemonstrations,
    /// The reward became NaN or infinite (a learning rate far too large).
    #[error("the network's reward is not finite at epoch {0} (try a smaller learning_rate)")]
    NotFinite(usize),
    /// Linear maximum entropy IRL's optimizer failed in the run that gives the skip
    /// connection its start (`maxent_start`).
    #[error("the linear start (maxent_start): {0}")]
    Start(crate::learn::maxent::OptimizerError),
}

impl From<DeepMaxEntFailure> for DeepMaxEntError {
    fn from(e: DeepMaxEntFailure) -> DeepMaxEntError {
        LearnerError::Method(e)
    }
}

/// One epoch of training.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeepMaxEntEpoch {
    /// The occupancy gap `|zeta_E - zeta_r|_1` before this epoch's step (in `[0, 2]`).
    pub gap: f64,
    /// `|mu_E - mu_r|`, the distance in the problem's feature space.
    pub distance: f64,
    /// The norm of the gradient in `theta` (with the L2 term).
    pub gradient_norm: f64,
    /// Soft value iteration sweeps spent.
    pub sweeps: usize,
}

/// The result of [`deep_maxent`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeepMaxEntReport {
    /// Every epoch in order: the training curve.
    pub epochs: Vec<DeepMaxEntEpoch>,
    /// Index into `epochs` of the output: the smallest gap.
    pub best: usize,
    /// Whether the gap reached `gap_tolerance` or the gradient norm `gradient_tolerance`
    /// (false: it stopped at its epoch cap).
    pub converged: bool,
    /// The output network.
    pub network: Mlp,
    /// The output reward `r(s, a)`, one value per pair.
    #[serde(skip)]
    pub reward: Vec<f64>,
    /// The greedy policy of the output reward's soft Q-values.
    #[serde(skip)]
    pub policy: Vec<u8>,
}

impl DeepMaxEntReport {
    /// Total soft value iteration sweeps.
    pub fn sweeps(&self) -> usize {
        self.epochs.iter().map(|e| e.sweeps).sum()
    }
}

/// The distinct feature vectors of a problem's pairs: the network is a function of
/// `phi` alone, so it is evaluated (and back-propagated) once per distinct vector, not
/// once per pair (the benchmarks' state features repeat for every action: 64 distinct
/// vectors for the gridworld's 4096 pairs).
struct Inputs {
    /// The distinct vectors, in the order of the first pair that has each.
    phi: Vec<Vec<f64>>,
    /// The index into `phi` of every pair's vector.
    of_pair: Vec<u32>,
}

impl Inputs {
    /// Group the pairs of `features` by their feature vector (`0` where no row is stored).
    fn new(features: &crate::features::map::FeatureMap, pairs: usize) -> Inputs {
        let mut index = std::collections::HashMap::<Vec<u64>, u32>::new();
        let mut phi = Vec::new();
        let of_pair = (0..pairs)
            .map(|pair| {
                let x = features.phi(pair);
                let key: Vec<u64> = x.iter().map(|v| (v + 0.0).to_bits()).collect();
                *index.entry(key).or_insert_with(|| {
                    phi.push(x);
                    (phi.len() - 1) as u32
                })
            })
            .collect();
        Inputs { phi, of_pair }
    }

    /// The network's reward on every pair.
    fn reward(&self, net: &Mlp, s: &mut Scratch) -> Vec<f64> {
        let r: Vec<f64> = self.phi.iter().map(|x| net.forward(x, s)).collect();
        self.of_pair.iter().map(|&g| r[g as usize]).collect()
    }

    /// Add `sum_pairs coef(pair) d f_theta(phi(pair)) / d theta` to `grad`.
    fn backward(&self, net: &Mlp, coef: &[f64], grad: &mut [f64], s: &mut Scratch) {
        let mut by_input = vec![0.0; self.phi.len()];
        for (&g, c) in self.of_pair.iter().zip(coef) {
            by_input[g as usize] += c;
        }
        for (x, &c) in self.phi.iter().zip(&by_input) {
            if c != 0.0 {
                net.forward(x, s);
                net.backward(c, grad, s);
            }
        }
    }
}

/// Run deep maximum entropy IRL on `problem` (its MDP, features, demonstrations and
/// discount; see the module docs).
///
/// # Errors
/// [`DeepMaxEntError`] when the problem's shapes or discount or a setting are out of range,
/// or the problem has no demonstrations (checked before any work), or a soft value
/// iteration refuses the reward.
pub fn deep_maxent(
    problem: &Problem<'_>,
    config: &DeepMaxEntConfig,
) -> Result<DeepMaxEntReport, DeepMaxEntError> {
    let (mdp, features, mu_e, gamma) = problem.parts();
    problem.check()?;
    crate::solve::check_actions(mdp)?;
    config.check()?;
    if problem.demos.iter().all(Vec::is_empty) {
        return Err(DeepMaxEntFailure::NoDemonstrations.into());
    }
    let (na, pairs, k) = (mdp.num_actions(), mdp.num_pairs(), features.k());
    let zeta_e = empirical_zeta(
        problem.demos.iter().map(|d| d.iter().copied()),
        na,
        pairs,
        gamma,
    )?;
    let start = problem.start::<DeepMaxEntConfig, _>(config.empirical_start)?;
    let inputs = Inputs::new(features, pairs);
    let mut net = Mlp::new(
        k,
        config.hidden_layers,
        config.hidden_units,
        config.skip,
        config.output_scale,
        &mut Rng::new(config.seed),
    );
    // The skip connection's L2 coefficient, `linear_l2 |g0|^2`: from maxent's run when the
    // skip connection starts at its solution, else fixed at the first epoch.
    let mut linear_lambda = None;
    if config.maxent_start && net.skip {
        let linear = crate::learn::maxent(
            problem,
            &crate::learn::MaxEntConfig {
                l2: config.linear_l2,
                empirical_start: config.empirical_start,
                ..crate::learn::MaxEntConfig::default()
            },
        )
        .map_err(|e| e.map_method(DeepMaxEntFailure::Start))?;
        let skip = net.skip_range();
        net.theta[skip].copy_from_slice(&linear.w);
        linear_lambda = Some(linear.lambda);
    }
    let mask = net.weight_mask();
    let mut adam = Adam::new(net.len(), config.learning_rate);
    let mut scratch = Scratch::default();
    let mut grad = vec![0.0; net.len()];
    let mut epochs = Vec::with_capacity(config.epochs.min(1024));
    let mut warm: Option<Vec<f64>> = None;
    let mut best: Option<(f64, Mlp, Vec<f64>, Vec<u8>)> = None;
    let skip = net.skip_range();
    let l2 = if config.l2_per_demonstration {
        config.l2 / problem.demos.iter().filter(|d| !d.is_empty()).count() as f64
    } else {
        config.l2
    };
    let mut first_norm = None;
    let mut converged = false;
    for epoch in 0..config.epochs {
        let r = inputs.reward(&net, &mut scratch);
        if r.iter().any(|x| !x.is_finite()) {
            return Err(DeepMaxEntFailure::NotFinite(epoch).into());
        }
        let soft = soft_value_iteration(
            mdp,
            &r,
            &SoftViConfig {
                gamma,
                tolerance: config.soft_vi_tolerance,
                max_sweeps: 1_000_000,
            },
            warm.as_deref(),
        )?;
        let pi = soft.policy(na);
        let zeta = occupancy_from(
            mdp,
            &start,
            PolicyRef::Stochastic(&pi),
            &OccupancyConfig {
                gamma,
                tolerance: config.occupancy_tolerance,
                max_steps: 1_000_000,
            },
        )
        .zeta;
        // d(-log-likelihood)/dr = zeta_r - zeta_E, back-propagated into theta.
        let coef: Vec<f64> = zeta.iter().zip(&zeta_e).map(|(z, e)| z - e).collect();
        let gap = coef.iter().map(|c| c.abs()).sum::<f64>();
        let mu = features.expectation(&zeta);
        let distance = mu
            .iter()
            .zip(mu_e)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        if config.last_epoch || best.as_ref().is_none_or(|b| gap < b.0) {
            best = Some((gap, net.clone(), r.clone(), soft.greedy_policy(na)));
        }
        grad.iter_mut().for_each(|g| *g = 0.0);
        inputs.backward(&net, &coef, &mut grad, &mut scratch);
        grad.iter_mut()
            .zip(&net.theta)
            .zip(&mask)
            .filter(|(_, w)| **w)
            .for_each(|((g, t), _)| *g += l2 * t);
        let lambda = *linear_lambda.get_or_insert(config.linear_l2 * distance * distance);
        grad[skip.clone()]
            .iter_mut()
            .zip(&net.theta[skip.clone()])
            .for_each(|(g, t)| *g += lambda * t);
        let gradient_norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
        let first = *first_norm.get_or_insert(gradient_norm);
        epochs.push(DeepMaxEntEpoch {
            gap,
            distance,
            gradient_norm,
            sweeps: soft.sweeps,
        });
        if gap <= config.gap_tolerance || gradient_norm <= config.gradient_tolerance * first {
            converged = true;
            break;
        }
        adam.step(&mut net.theta, &grad);
        warm = Some(soft.values);
    }
    let (best_gap, network, reward, policy) = best.expect("at least one epoch runs");
    let best = if config.last_epoch {
        epochs.len() - 1
    } else {
        epochs
            .iter()
            .position(|e| e.gap == best_gap)
            .unwrap_or_default()
    };
    Ok(DeepMaxEntReport {
        epochs,
        best,
        converged,
        network,
        reward,
        policy,
    })
}

/// Deep maximum entropy IRL as a [`Learner`]; its policy is the greedy policy of the
/// output reward's soft Q-values. The reward is non-linear, so [`Learned::w`] is `None` and
/// [`Learned::table`] holds it.
#[derive(Debug, Clone, Copy)]
pub struct DeepMaxEnt;

impl Learner for DeepMaxEnt {
    fn name(&self) -> &'static str {
        "deep-maxent"
    }
    fn summary(&self) -> &'static str {
        "Wulfmeier et al. (2015), deep maximum entropy IRL: a tanh network reward trained by the maximum causal entropy gradient with Adam"
    }
    fn learns_reward(&self) -> bool {
        true
    }
    fn linear_reward(&self) -> bool {
        false
    }
    fn settings_section(&self) -> Option<&'static str> {
        Some(DeepMaxEntConfig::SECTION)
    }
    fn learn(
        &self,
        problem: &Problem<'_>,
        settings: &LearnerConfigs,
    ) -> Result<Learned, LearnError> {
        let out = deep_maxent(problem, &settings.get::<DeepMaxEntConfig>())
            .map_err(|e| LearnError::new(self.name(), e))?;
        let best = &out.epochs[out.best];
        let diagnostics = Diagnostics {
            iterations: out.epochs.len(),
            best_iteration: out.best,
            converged: out.converged,
            distance: Some(best.distance),
            final_t: Some(best.gap),
            sweeps: out.sweeps(),
            capped: 0,
        };
        let trace = Trace::of(&out.epochs).map_err(|e| LearnError::new(self.name(), e))?;
        Ok(Learned {
            w: None,
            table: Some(out.reward),
            policy: out.policy,
            diagnostics,
            trace,
        })
    }
}

#[cfg(test)]
mod tests;
