//! Learners: from an expert on an MDP with features to a policy, and a reward where the
//! method has one.
//!
//! Every learning method of hwirl is one [`Learner`] (in the spirit of linfa's params ->
//! fit): it takes a [`Problem`] (the MDP, the feature map, the expert's feature
//! expectation `mu_E` and its demonstrations, the discount and a seed) and the
//! [`LearnerConfigs`] of every method, and returns what it [`Learned`]: the policy, the reward
//! weights `w` where it learns a reward, and [`Diagnostics`] (iterations, convergence,
//! the output's distance to the expert). Errors are one [`LearnError`] that names the
//! learner.
//!
//! The registry ([`registry::LEARNERS`]) lists them all; every command that learns takes
//! `--learner NAME` from it, and `hwirl learners` prints it. The paper's importance rating
//! is not a learner: it is a property of the feature map (`FeatureMap::from_pca(&pca,
//! true)` scales each abstract feature by `sqrt(ev)`), so every learner that uses features
//! runs with or without it.
//!
//! | module | learner(s) |
//! | --- | --- |
//! | `abbeel_ng` | `projection`, `max-margin`: Abbeel and Ng (2004) |
//! | [`maxent`] | `maxent`: maximum causal entropy IRL (Ziebart et al., 2010) |
//! | [`mwal`] | `mwal`: multiplicative weights apprenticeship learning (Syed and Schapire, 2007) |
//! | `bc` | `bc`: behaviour cloning, the paper's "direct policy learning" |
//! | `registry` | the list of learners, looked up by name |
//!
//! Adding a learner is one new file with a type that implements [`Learner`] (its own
//! config, error and records; the error goes into [`LearnError`], the records into
//! [`Trace`]) and one line in [`registry::LEARNERS`]; a learner with settings gives them a
//! type of its own that implements [`LearnerConfig`] (defaults and a `check`, as linfa's
//! parameters), names it as [`Learner::settings_section`] and adds it to the registry's
//! list of sections: [`LearnerConfigs`] then holds it and configurations set it as
//! `[learn.SECTION]`, with no shared record to edit. The discount and the seed live in the
//! [`Problem`] only.
//!
//! ```
//! use hwirl::core::highway::{ACTIONS, PAIRS, STATES, State, TrafficModel};
//! use hwirl::features::FeatureMap;
//! use hwirl::mdp::HighwayMdp;
//! use hwirl::learn::{Problem, LearnerConfigs, learner};
//!
//! let mdp = HighwayMdp::new(TrafficModel::DEFAULT);
//! // One feature: "the ego is in lane 1".
//! let phi: Vec<f64> = (0..PAIRS)
//!     .map(|p| {
//!         let state = State::from_index((p / ACTIONS) as u16).unwrap();
//!         f64::from(u8::from(state.lane().index() == 1))
//!     })
//!     .collect();
//! let features = FeatureMap::dense(PAIRS, 1, phi).unwrap();
//! let mu_e = [0.9];
//! let problem = Problem::new(&mdp, &features, &mu_e, 0.9);
//! let learned = learner("projection").unwrap().learn(&problem, &LearnerConfigs::default()).unwrap();
//! assert_eq!(learned.policy.len(), STATES);
//! assert!(learned.w.is_some());
//! ```

pub(crate) mod abbeel_ng;
pub(crate) mod bc;
pub mod deep_maxent;
pub(crate) mod maxent;
pub(crate) mod mwal;
pub(crate) mod registry;
pub(crate) mod settings;

pub use abbeel_ng::{
    Algorithm, BEST_RESPONSE_MAX_SWEEPS, IrlConfig, IrlError, IrlIteration, IrlReport, MaxMargin,
    MaxMarginError, OCCUPANCY_MAX_STEPS, Projection, best_response, feature_expectation, irl,
    max_margin_step,
};
pub use bc::{
    BehaviourCloning, CloneError, Cloned, ClonedHighway, LANE_WEIGHT, MAX_CLONE_DISTANCES,
    clone_highway, clone_policy, highway_distance, highway_index_distance,
};
pub use deep_maxent::{
    DeepMaxEnt, DeepMaxEntConfig, DeepMaxEntEpoch, DeepMaxEntError, DeepMaxEntFailure,
    DeepMaxEntReport, deep_maxent,
};
pub use maxent::{
    MaxEnt, MaxEntConfig, MaxEntError, MaxEntEvaluation, MaxEntReport, OptimizerError, SoftBackup,
    SoftReward, SoftViConfig, SoftViReport, maxent, soft_policy, soft_value_iteration,
};
pub use mwal::{
    Mwal, MwalConfig, MwalError, MwalIteration, MwalRefusal, MwalReport, mwal, paper_beta,
    regret_per_round,
};
pub use registry::{LEARNERS, LearnerRef, LearnerSet, learner, learner_names, parse_learner};
pub use settings::{LearnerConfig, LearnerConfigs, Registered, SetConfigError, SettingError};

use serde::Serialize;

use std::sync::Arc;

use crate::features::map::FeatureMap;

/// Why a [`Problem`] does not fit a learner that reads features (projection, max-margin,
/// maxent, MWAL): the one check of its shapes and discount ([`Problem::check`]), whose
/// errors each learner's error holds as its `Problem` variant.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    /// The expert's feature expectation has the wrong length.
    #[error("mu_E has {found} entries, the feature map has {expected} features")]
    Dimension {
        /// Entries found.
        found: usize,
        /// Features.
        expected: usize,
    },
    /// The feature map does not match the MDP.
    #[error("feature map covers {found} pairs, the MDP has {expected}")]
    Pairs {
        /// Pairs in the map.
        found: usize,
        /// Pairs in the MDP.
        expected: usize,
    },
    /// The discount is not in `[0, 1)`.
    #[error("gamma must be in [0, 1), got {0}")]
    Gamma(f64),
}

/// Why a run of a learner that reads features failed: the three reasons every such
/// learner shares, and the learner's own reasons `E` in [`LearnerError::Method`]
/// ([`IrlError`], [`MwalError`], [`MaxEntError`] and [`DeepMaxEntError`] are this type
/// with their own `E`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LearnerError<E> {
    /// The problem's shapes or discount are out of range ([`Problem::check`]).
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// A setting is out of range.
    #[error("invalid setting: {0}")]
    Setting(#[from] SettingError),
    /// The MDP cannot be solved for a reward (more actions than a policy holds, a reward
    /// out of range), or a demonstration leaves it.
    #[error(transparent)]
    Solve(#[from] crate::solve::SolveError),
    /// The learner's own reason.
    #[error(transparent)]
    Method(E),
}

impl<E> LearnerError<E> {
    /// The same error with the learner's own reason mapped by `f` (the shared reasons kept),
    /// for a learner that runs another as one of its steps.
    pub fn map_method<F>(self, f: impl FnOnce(E) -> F) -> LearnerError<F> {
        match self {
            LearnerError::Problem(e) => LearnerError::Problem(e),
            LearnerError::Setting(e) => LearnerError::Setting(e),
            LearnerError::Solve(e) => LearnerError::Solve(e),
            LearnerError::Method(e) => LearnerError::Method(f(e)),
        }
    }
}

impl Problem<'_> {
    /// The start distribution a learner compares its policies with the expert from: the
    /// demonstrations' own first states ([`crate::solve::empirical_start`]) when `empirical`
    /// (the `empirical_start` setting of section `C`), else the MDP's.
    ///
    /// # Errors
    /// A [`SettingError`] naming `C`'s `empirical_start` when it is set and the problem has
    /// no demonstrations; [`crate::solve::SolveError::Visit`] when a demonstration's first
    /// pair is outside the MDP.
    pub(crate) fn start<C: LearnerConfig, E>(
        &self,
        empirical: bool,
    ) -> Result<Vec<f64>, LearnerError<E>> {
        if !empirical {
            return Ok(self.mdp.start().to_vec());
        }
        settings::require::<C>(
            self.demos.iter().any(|d| !d.is_empty()),
            "empirical_start",
            "false when the problem has no demonstrations",
            1.0,
        )?;
        Ok(crate::solve::empirical_start(
            self.demos,
            self.mdp.num_states(),
            self.mdp.num_actions(),
        )?)
    }
}

/// What a learner learns from. Not every learner uses every part: behaviour cloning reads
/// only the demonstrations and the state distance, the IRL methods only the MDP, the
/// features and `mu_E`.
#[derive(Clone, Copy)]
pub struct Problem<'a> {
    /// The MDP (every MDP of hwirl has a soft backup, which maximum entropy IRL needs).
    pub mdp: &'a (dyn SoftBackup + Sync),
    /// The features the reward is linear in.
    pub features: &'a FeatureMap,
    /// The expert's feature expectation in the feature map's units.
    pub mu_e: &'a [f64],
    /// The expert's demonstrations: episodes of `(state, action)`.
    pub demos: &'a [Vec<(usize, usize)>],
    /// The distance between two states by which behaviour cloning fills states the
    /// demonstrations never visited (default: `|s - s'|`, nearest index).
    pub state_distance: &'a (dyn Fn(usize, usize) -> u32 + Sync),
    /// The discount factor.
    pub gamma: f64,
    /// The seed of whatever the learner draws at random (the projection method's initial
    /// policy).
    pub seed: u64,
}

/// The default state distance: how far apart the state indices are.
fn index_distance(a: usize, b: usize) -> u32 {
    u32::try_from(a.abs_diff(b)).unwrap_or(u32::MAX)
}

impl<'a> Problem<'a> {
    /// A problem without demonstrations (enough for every IRL learner), seed 0.
    pub fn new(
        mdp: &'a (dyn SoftBackup + Sync),
        features: &'a FeatureMap,
        mu_e: &'a [f64],
        gamma: f64,
    ) -> Problem<'a> {
        Problem {
            mdp,
            features,
            mu_e,
            demos: &[],
            state_distance: &index_distance,
            gamma,
            seed: 0,
        }
    }

    /// The same problem with these demonstrations.
    pub fn with_demos(self, demos: &'a [Vec<(usize, usize)>]) -> Problem<'a> {
        Problem { demos, ..self }
    }

    /// The same problem with this state distance for behaviour cloning.
    pub fn with_state_distance(
        self,
        state_distance: &'a (dyn Fn(usize, usize) -> u32 + Sync),
    ) -> Problem<'a> {
        Problem {
            state_distance,
            ..self
        }
    }

    /// The same problem with this seed.
    pub fn with_seed(self, seed: u64) -> Problem<'a> {
        Problem { seed, ..self }
    }

    /// The MDP, the features, `mu_E` and the discount.
    pub(crate) fn parts(&self) -> (&'a (dyn SoftBackup + Sync), &'a FeatureMap, &'a [f64], f64) {
        (self.mdp, self.features, self.mu_e, self.gamma)
    }

    /// Check that `mu_E` has one entry per feature, that the feature map covers the MDP's
    /// state-action pairs, and that the discount is in `[0, 1)`.
    ///
    /// # Errors
    /// The first [`ProblemError`] that applies.
    pub fn check(&self) -> Result<(), ProblemError> {
        let (features, mu_e) = (self.features, self.mu_e);
        if mu_e.len() != features.k() {
            return Err(ProblemError::Dimension {
                found: mu_e.len(),
                expected: features.k(),
            });
        }
        if features.pairs() != self.mdp.num_pairs() {
            return Err(ProblemError::Pairs {
                found: features.pairs(),
                expected: self.mdp.num_pairs(),
            });
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(ProblemError::Gamma(self.gamma));
        }
        Ok(())
    }
}

/// How a learning run went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostics {
    /// Iterations run: policies computed after the initial one (projection, max-margin),
    /// L-BFGS iterations (maxent), rounds of the game (MWAL); 0 for behaviour cloning.
    pub iterations: usize,
    /// The iteration whose policy was output (0 where there is only one).
    pub best_iteration: usize,
    /// Whether the learner reached its tolerance (always true for behaviour cloning).
    pub converged: bool,
    /// `|mu_E - mu|` of the output policy, where the learner computes it.
    pub distance: Option<f64>,
    /// The learner's own final convergence measure: `t` (projection, max-margin), the
    /// gradient norm (maxent), the game's margin (MWAL).
    pub final_t: Option<f64>,
    /// Value-iteration sweeps spent (soft sweeps for maxent).
    pub sweeps: usize,
    /// Iterations whose best response or occupancy stopped at its cap before its
    /// tolerance ([`crate::learn::abbeel_ng::BEST_RESPONSE_MAX_SWEEPS`],
    /// [`crate::learn::abbeel_ng::OCCUPANCY_MAX_STEPS`]; projection, max-margin, MWAL):
    /// their policies or feature expectations are less accurate than the settings ask.
    /// Written only when not 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub capped: usize,
}

/// `serde`'s `skip_serializing_if` for counts written only when not 0 (here and in the
/// reports that copy them).
pub(crate) fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// What a learner learned.
#[derive(Debug, Clone, PartialEq)]
pub struct Learned {
    /// The learned policy: one action per state.
    pub policy: Vec<u8>,
    /// The reward weights on the problem's features, for a learner that learns a linear
    /// reward.
    pub w: Option<Vec<f64>>,
    /// The learned reward on every pair, for a learner whose reward is not linear in the
    /// features (deep-maxent); `None` for the others (their reward is `phi w`).
    pub table: Option<Vec<f64>>,
    /// How the run went.
    pub diagnostics: Diagnostics,
    /// The learner's own record of the run, for reports.
    pub trace: Trace,
}

impl Learned {
    /// The learned policy as a highway table, or the error that `learner` returned
    /// something else.
    ///
    /// # Errors
    /// [`ProblemMismatch`] when the policy is not one action per highway state.
    pub fn highway_policy(
        &self,
        learner: &dyn Learner,
    ) -> Result<crate::policy::TabularPolicy, LearnError> {
        crate::policy::TabularPolicy::from_indices(&self.policy).ok_or_else(|| {
            LearnError::new(
                learner.name(),
                ProblemMismatch("returned no highway policy".into()),
            )
        })
    }

    /// The learned reward, one value per pair, for a learner that learns one:
    /// `r(s, a) = phi(s, a) . w` for a linear reward, else its [`Learned::table`].
    pub fn reward(&self, features: &FeatureMap) -> Option<Vec<f64>> {
        match &self.w {
            Some(w) => Some(features.reward(w)),
            None => self.table.clone(),
        }
    }
}

/// A learner's own record of a run (every iteration, evaluation or round, as the learner
/// records it), for reports: it serializes as the learner's records (`null` for a learner
/// that keeps none), and [`Trace::to_json`] gives their JSON text.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Trace(serde_json::Value);

/// A learner's records that do not serialize as JSON (a map with keys that are not
/// strings, a `Serialize` implementation that fails).
#[derive(Debug, thiserror::Error)]
#[error("the learner's record does not serialize as JSON: {0}")]
pub struct TraceError(#[from] serde_json::Error);

impl Trace {
    /// The record of `records`.
    ///
    /// # Errors
    /// [`TraceError`] when `records` does not serialize as JSON.
    pub fn of<T: Serialize + ?Sized>(records: &T) -> Result<Trace, TraceError> {
        Ok(Trace(serde_json::to_value(records)?))
    }

    /// No record.
    pub fn none() -> Trace {
        Trace(serde_json::Value::Null)
    }

    /// Whether the learner kept no record.
    pub fn is_none(&self) -> bool {
        self.0.is_null()
    }

    /// The records as JSON text.
    pub fn to_json(&self) -> String {
        self.0.to_string()
    }
}

/// A failed learning run: which learner, and why (the learner's own typed error, or a
/// problem that does not fit it). One type for every learner, so a new learner brings its
/// error type and nothing else changes.
#[derive(Debug, Clone)]
pub struct LearnError {
    /// The learner's registry name.
    pub learner: &'static str,
    /// What went wrong, as the learner's own error.
    pub source: Arc<dyn std::error::Error + Send + Sync>,
}

/// A problem that does not fit a learner (for example a policy of the wrong length).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ProblemMismatch(pub String);

impl LearnError {
    /// An error of `learner`.
    pub fn new(
        learner: &'static str,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> LearnError {
        LearnError {
            learner,
            source: Arc::new(source),
        }
    }

    /// What went wrong, without the learner's name.
    pub fn cause(&self) -> String {
        self.source.to_string()
    }
}

impl std::fmt::Display for LearnError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.learner, self.source)
    }
}

impl std::error::Error for LearnError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(self.source.as_ref())
    }
}

impl PartialEq for LearnError {
    /// The same learner with the same message.
    fn eq(&self, other: &Self) -> bool {
        self.learner == other.learner && self.cause() == other.cause()
    }
}

/// A learning method. Implementations are unit types listed in [`registry::LEARNERS`].
pub trait Learner: Sync {
    /// The registry name (`--learner NAME`), lower case, e.g. `projection`.
    fn name(&self) -> &'static str;
    /// One line on the method and its source.
    fn summary(&self) -> &'static str;
    /// Whether it learns a reward (and so has reward weights `w` on the features).
    fn learns_reward(&self) -> bool;
    /// Whether it uses the features (and so runs with and without the importance rating).
    /// Default: the same as [`Learner::learns_reward`].
    fn uses_features(&self) -> bool {
        self.learns_reward()
    }
    /// Whether its reward is linear in the features, with weights [`Learned::w`] (which an
    /// image carries as its projection and weights). Default: the same as
    /// [`Learner::learns_reward`]; false for a non-linear reward (deep-maxent).
    fn linear_reward(&self) -> bool {
        self.learns_reward()
    }
    /// The section of [`LearnerConfigs`] this learner reads ([`LearnerConfig::SECTION`]), if it
    /// has settings (default: none). Training fingerprints record it, so that two runs with
    /// different settings never share a fingerprint.
    fn settings_section(&self) -> Option<&'static str> {
        None
    }
    /// Learn from `problem`.
    ///
    /// # Errors
    /// [`LearnError`] naming this learner when its settings are out of range, the problem
    /// does not fit it, or its optimizer fails.
    fn learn(
        &self,
        problem: &Problem<'_>,
        settings: &LearnerConfigs,
    ) -> Result<Learned, LearnError>;
}

impl std::fmt::Debug for dyn Learner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Small random problems for the learners' tests.
#[cfg(test)]
pub(crate) mod testing {
    use hwirl_core::simulator::Rng;

    use crate::features::map::FeatureMap;
    use crate::mdp::SparseMdp;

    /// A random MDP: `n` states, `a` actions, each pair moving to 3 random states.
    pub(crate) fn random_mdp(n: usize, a: usize, seed: u64) -> SparseMdp {
        let mut rng = Rng::new(seed);
        let mut row_start = vec![0];
        let (mut next, mut prob) = (Vec::new(), Vec::new());
        for _ in 0..n * a {
            let mut targets: Vec<u32> = (0..3).map(|_| rng.below(n as u32)).collect();
            targets.sort_unstable();
            targets.dedup();
            let w: Vec<f64> = targets.iter().map(|_| rng.next_f64() + 0.1).collect();
            let total: f64 = w.iter().sum();
            next.extend(&targets);
            prob.extend(w.iter().map(|x| x / total));
            row_start.push(next.len());
        }
        let mut start = vec![0.0; n];
        start[0] = 1.0;
        SparseMdp::new(n, a, row_start, next, prob, start).unwrap()
    }

    /// Random features in `[0, 1)`, or in `[-1, 1)` if `signed`.
    pub(crate) fn random_features(pairs: usize, k: usize, signed: bool, seed: u64) -> FeatureMap {
        let mut rng = Rng::new(seed);
        let phi = (0..pairs * k)
            .map(|_| {
                let u = rng.next_f64();
                if signed { 2.0 * u - 1.0 } else { u }
            })
            .collect();
        FeatureMap::dense(pairs, k, phi).unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: `Trace::of` turned a serialization error into `null`.
    #[test]
    fn records_that_are_not_json_are_an_error_not_null() {
        // JSON object keys must be strings.
        let bad: std::collections::BTreeMap<(u8, u8), u8> = [((1, 2), 3)].into();
        let e = Trace::of(&bad).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("the learner's record does not serialize as JSON"),
            "{e}"
        );
        assert_eq!(
            Trace::of(&[1, 2]).unwrap(),
            Trace(serde_json::json!([1, 2]))
        );
        assert_eq!(Trace::of(&[1, 2]).unwrap().to_json(), "[1,2]");
        assert!(Trace::none().is_none() && !Trace::of(&[1]).unwrap().is_none());
    }

    /// The problem of a learner's error, whichever learner it is: one match for all of
    /// them, since they share [`LearnerError`].
    fn problem_of<E>(e: LearnerError<E>) -> Option<ProblemError> {
        match e {
            LearnerError::Problem(p) => Some(p),
            _ => None,
        }
    }

    /// Every learner that reads features refuses a bad problem with the one shared
    /// variant and message (issue 23 §5: the shape variants were written three times).
    #[test]
    fn every_feature_learner_refuses_a_bad_problem_with_the_shared_error() {
        let mdp = testing::random_mdp(6, 2, 1);
        let features = testing::random_features(12, 3, true, 2);
        let short = [0.1, 0.2];
        let problem = Problem::new(&mdp, &features, &short, 0.9);
        let dimension = ProblemError::Dimension {
            found: 2,
            expected: 3,
        };
        let projection = irl(&problem, Algorithm::Projection, &IrlConfig::default());
        let max_margin = irl(&problem, Algorithm::MaxMargin, &IrlConfig::default());
        let found = [
            problem_of(projection.unwrap_err()),
            problem_of(max_margin.unwrap_err()),
            problem_of(mwal(&problem, &MwalConfig::default()).unwrap_err()),
            problem_of(maxent(&problem, &MaxEntConfig::default()).unwrap_err()),
            problem_of(deep_maxent(&problem, &DeepMaxEntConfig::default()).unwrap_err()),
        ];
        assert_eq!(found, [Some(dimension); 5]);
        let e = maxent(&problem, &MaxEntConfig::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "mu_E has 2 entries, the feature map has 3 features"
        );
    }
}
