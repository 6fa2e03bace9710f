//! Solving and IRL on any MDP in the folder format (`hwirl solve`, `hwirl irl`), so other
//! tools can check hwirl's solvers on the same problem.

use std::io;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::io::files::{CsvFile, InputError, write_bytes_atomically};
use crate::io::mdp_folder::{
    read_demonstrations, read_folder, read_reward, write_policy, write_reward, write_values,
};
use crate::io::output_set::{OutputSet, WriteError};
use crate::learn::registry::LearnerRef;
use crate::learn::{LearnError, Problem, Settings, Trace};
use crate::mdp::{HighwayMdp, Mdp, Reward};
use crate::solve::{
    PiConfig, PiStats, SolveError, SolveMethod, ViConfig, empirical_zeta, policy_iteration,
    solve_mdp,
};

/// Why a generic command failed.
#[derive(Debug, thiserror::Error)]
pub enum GenericError {
    /// A bad input file.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The learner failed.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// The MDP folder has no features.csv, which IRL needs.
    #[error("{}: no features.csv (IRL needs the features the reward is linear in)", .0.display())]
    NoFeatures(PathBuf),
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
    /// The solver refused its settings.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// Writing an output failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
}

impl From<WriteError> for GenericError {
    fn from(e: WriteError) -> GenericError {
        GenericError::Write {
            path: e.path,
            source: e.error,
        }
    }
}

/// The input files of a command on `source`, which its outputs must not replace.
fn inputs_of(source: &MdpSource) -> Vec<PathBuf> {
    match source {
        MdpSource::Highway => Vec::new(),
        MdpSource::Folder(dir) => ["transitions.csv", "start.csv", "features.csv"]
            .map(|f| dir.join(f))
            .to_vec(),
    }
}

fn write_err(path: &Path) -> impl FnOnce(io::Error) -> GenericError + '_ {
    move |source| GenericError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Which MDP to solve.
#[derive(Debug, Clone)]
pub enum MdpSource {
    /// A folder in the generic format.
    Folder(PathBuf),
    /// The built-in highway, through its factored solver.
    Highway,
}

/// `report.json` of `hwirl solve`.
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// Which solver: "factored highway" or "generic sparse".
    pub solver: &'static str,
    /// The method: "vi" (value iteration) or "pi" (policy iteration).
    pub method: SolveMethod,
    /// States and actions.
    pub states: usize,
    /// Actions.
    pub actions: usize,
    /// Discount.
    pub gamma: f64,
    /// Sup-norm tolerance on the values.
    pub tolerance: f64,
    /// Bellman sweeps (for policy iteration, Bellman-operator-equivalent applications:
    /// each Krylov operator application, fallback sweep and improvement backup).
    pub sweeps: usize,
    /// The MacQueen bound on the values' error at the stop.
    pub error_bound: f64,
    /// Whether the tolerance was reached.
    pub converged: bool,
    /// Time in the solver alone, seconds.
    pub solve_seconds: f64,
    /// What policy iteration did (evaluations, improvements, Krylov iterations,
    /// fallbacks); absent for value iteration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_iteration: Option<PiStats>,
}

/// Default sup-norm tolerance of `hwirl solve` (absolute, in reward units).
pub const SOLVE_TOLERANCE: f64 = 1e-9;

fn check_gamma(gamma: f64) -> Result<(), GenericError> {
    if (0.0..1.0).contains(&gamma) {
        Ok(())
    } else {
        Err(GenericError::Config(format!(
            "--gamma must be in [0, 1), got {gamma}"
        )))
    }
}

/// Solve `source` for the `state,action,reward` file `reward` by `method` (value or
/// policy iteration) and write `policy.csv`, `values.csv` and `report.json` into `out`.
///
/// # Errors
/// [`GenericError`] for a bad input file, a setting out of range or an output that
/// cannot be written.
pub fn solve(
    source: &MdpSource,
    reward: &Path,
    gamma: f64,
    tolerance: f64,
    method: SolveMethod,
    out: &Path,
) -> Result<SolveReport, GenericError> {
    check_gamma(gamma)?;
    let mut inputs = inputs_of(source);
    inputs.push(reward.to_path_buf());
    let set = OutputSet::begin(
        out,
        &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let highway;
    let folder;
    let (mdp, solver): (&dyn Mdp, &'static str) = match source {
        MdpSource::Highway => {
            highway = HighwayMdp::default();
            (&highway, "factored highway")
        }
        MdpSource::Folder(dir) => {
            folder = read_folder(dir)?;
            (&folder.mdp, "generic sparse")
        }
    };
    let r = read_reward(&CsvFile::read(reward)?, mdp.num_states(), mdp.num_actions())?;
    let r = Reward::new(r, mdp.num_actions());
    let config = ViConfig {
        gamma,
        tolerance,
        max_sweeps: 10_000_000,
    };
    let start = Instant::now();
    let (sol, stats) = match method {
        SolveMethod::Vi => (solve_mdp(mdp, &r, method, &config, None)?, None),
        SolveMethod::Pi => {
            let pi = policy_iteration(mdp, &r, &PiConfig::new(&config), None)?;
            (pi.solution, Some(pi.stats))
        }
    };
    let solve_seconds = start.elapsed().as_secs_f64();
    let report = SolveReport {
        solver,
        method,
        states: mdp.num_states(),
        actions: mdp.num_actions(),
        gamma,
        tolerance,
        sweeps: sol.sweeps,
        error_bound: sol.error_bound,
        converged: sol.converged,
        solve_seconds,
        policy_iteration: stats,
    };
    let out = set.dir();
    let p = out.join("policy.csv");
    write_policy(&p, &sol.policy).map_err(write_err(&p))?;
    let v = out.join("values.csv");
    write_values(&v, &sol.values).map_err(write_err(&v))?;
    write_json(&out.join("report.json"), &report)?;
    set.commit(&["report.json"])?;
    Ok(report)
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), GenericError> {
    let json = serde_json::to_string_pretty(value).unwrap_or_default();
    write_bytes_atomically(path, json.as_bytes()).map_err(write_err(path))
}

/// What `hwirl irl` runs with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IrlFolderConfig {
    /// The learner (default: projection).
    pub learner: LearnerRef,
    /// Discount factor in [0, 1). Default 0.999.
    pub gamma: f64,
    /// Seed of the learner's random draws (the projection method's initial policy).
    pub seed: u64,
    /// Every learner's settings.
    pub learn: Settings,
}

impl Default for IrlFolderConfig {
    fn default() -> Self {
        IrlFolderConfig {
            learner: LearnerRef::default(),
            gamma: 0.999,
            seed: 0,
            learn: Settings::default(),
        }
    }
}

/// `report.json` of `hwirl irl`.
#[derive(Debug, Clone, Serialize)]
pub struct IrlReport {
    /// The settings.
    pub config: IrlFolderConfig,
    /// Episodes and steps of the demonstrations.
    pub episodes: usize,
    /// Total steps.
    pub steps: usize,
    /// The expert's feature expectation.
    pub mu_e: Vec<f64>,
    /// Iterations run (after the initial policy).
    pub iterations: usize,
    /// The learner's final convergence measure (`t` for projection and max-margin).
    pub final_t: Option<f64>,
    /// The output iteration (closest to the expert in feature space).
    pub best_iteration: usize,
    /// Whether the learner reached its tolerance.
    pub converged: bool,
    /// The learned reward weights, where the learner learns a reward.
    pub w: Option<Vec<f64>>,
    /// The learner's record of every iteration.
    pub history: Trace,
}

/// Learn from the demonstrations `demos` on the MDP folder `dir` with its features;
/// writes `policy.csv`, `reward.csv` (for a learner that learns a reward) and
/// `report.json` into `out`.
///
/// # Errors
/// [`GenericError`] for a bad input file, a folder without features, a bad setting, a
/// failed learner or an output that cannot be written.
pub fn irl_folder(
    dir: &Path,
    demos: &Path,
    config: &IrlFolderConfig,
    out: &Path,
) -> Result<IrlReport, GenericError> {
    check_gamma(config.gamma)?;
    let mut inputs = inputs_of(&MdpSource::Folder(dir.to_path_buf()));
    inputs.push(demos.to_path_buf());
    let set = OutputSet::begin(
        out,
        &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let folder = read_folder(dir)?;
    let features = folder
        .features
        .ok_or_else(|| GenericError::NoFeatures(dir.to_path_buf()))?;
    let mdp = folder.mdp;
    let episodes =
        read_demonstrations(&CsvFile::read(demos)?, mdp.num_states(), mdp.num_actions())?;
    let steps = episodes.iter().map(Vec::len).sum();
    let zeta = empirical_zeta(
        episodes.iter().map(|e| e.iter().copied()),
        mdp.num_actions(),
        mdp.num_pairs(),
        config.gamma,
    );
    let mu_e = features.expectation(&zeta);
    let problem = Problem::new(&mdp, &features, &mu_e, config.gamma)
        .with_demos(&episodes)
        .with_seed(config.seed);
    let learned = config.learner.get().learn(&problem, &config.learn)?;
    let out = set.dir();
    let p = out.join("policy.csv");
    write_policy(&p, &learned.policy).map_err(write_err(&p))?;
    // The random initial policy of the projection method has no weights: its reward is 0.
    let w = learned.w.as_ref().map(|w| {
        if w.is_empty() {
            vec![0.0; features.k()]
        } else {
            w.clone()
        }
    });
    if let Some(w) = &w {
        let r = out.join("reward.csv");
        write_reward(&r, &features.reward(w), mdp.num_actions()).map_err(write_err(&r))?;
    }
    let d = &learned.diagnostics;
    let report = IrlReport {
        config: *config,
        episodes: episodes.len(),
        steps,
        mu_e,
        iterations: d.iterations,
        final_t: d.final_t,
        best_iteration: d.best_iteration,
        converged: d.converged,
        w,
        history: learned.trace,
    };
    write_json(&out.join("report.json"), &report)?;
    set.commit(&["report.json"])?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::mdp_folder::write_highway;
    use hwirl_core::highway::{ACTIONS, PAIRS, TrafficModel};
    use hwirl_core::simulator::Rng;

    /// `hwirl solve` by either method on the highway folder: the same policy file, and
    /// both reports within the tolerance; policy iteration's report says what it did.
    #[test]
    fn solve_by_either_method_writes_the_same_policy() {
        let dir = tempfile::tempdir().unwrap();
        let mdp = dir.path().join("highway");
        std::fs::create_dir(&mdp).unwrap();
        write_highway(&mdp, &TrafficModel::DEFAULT).unwrap();
        let mut rng = Rng::new(21);
        let r: Vec<f64> = (0..PAIRS)
            .map(|_| {
                if rng.below(5) == 0 {
                    rng.next_f64() - 0.3
                } else {
                    0.0
                }
            })
            .collect();
        let reward = dir.path().join("reward.csv");
        write_reward(&reward, &r, ACTIONS).unwrap();
        let source = MdpSource::Folder(mdp);
        let mut policies = Vec::new();
        for method in SolveMethod::ALL {
            let out = dir.path().join(method.name());
            std::fs::create_dir(&out).unwrap();
            let report = solve(&source, &reward, 0.99, 1e-9, method, &out).unwrap();
            assert_eq!(report.method, method);
            assert!(report.converged && report.error_bound <= 1e-9, "{report:?}");
            assert_eq!(report.policy_iteration.is_some(), method == SolveMethod::Pi);
            let json = std::fs::read_to_string(out.join("report.json")).unwrap();
            assert!(
                json.contains(&format!("\"method\": \"{method}\"")),
                "{json}"
            );
            policies.push(std::fs::read_to_string(out.join("policy.csv")).unwrap());
        }
        assert_eq!(policies[0], policies[1]);
        let err = solve(&source, &reward, 0.99, 0.0, SolveMethod::Pi, dir.path()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "the tolerance must be positive and finite, got 0"
        );
    }
}
