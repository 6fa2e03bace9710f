//! Solving and IRL on any MDP in the folder format (`hwirl solve`, `hwirl irl`), so other
//! tools can check hwirl's solvers on the same problem, and the highway with the
//! experiment's demonstrations written as such a folder (`hwirl export-mdp`). `irl` learns
//! on the folder's own features or on the paper's abstract features of the basis
//! episodes (PCA, optionally importance-rated), built by the same functions as on the
//! highway.

use std::io;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::experiment::{ExperimentConfig, demonstrate};
use crate::features::map::FeatureMap;
use crate::features::pca::{PcaConfig, PcaError};
use crate::folder::{
    read_demonstrations, read_folder, read_reward, write_demonstrations, write_episode_names,
    write_highway, write_policy, write_reward, write_values,
};
use crate::io::files::{CsvFile, InputError, write_json_atomically};
use crate::io::output_set::{OutputSet, WriteError};
use crate::learn::registry::LearnerRef;
use crate::learn::{LearnError, LearnerConfigs, Problem, Trace};
use crate::mdp::{HighwayMdp, Mdp, Reward};
use crate::seeds;
use crate::solve::{
    PiConfig, PiStats, SolveError, SolveMethod, ViConfig, empirical_zeta, policy_iteration,
    solve_mdp,
};
use hwirl_core::style::Style;

/// Why a generic command failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GenericError {
    /// A bad input file.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The learner failed.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// The PCA of the basis episodes failed.
    #[error(
        "PCA of the {episodes} basis episode(s): {error} (--features pca needs at least two different episodes: give --basis with one episode per style)"
    )]
    Pca {
        /// Episodes in the basis.
        episodes: usize,
        /// The error.
        error: PcaError,
    },
    /// The MDP folder has no features.csv, which IRL on the folder's features needs.
    #[error("{}: no features.csv (IRL needs the features the reward is linear in; or learn on --features pca)", .0.display())]
    NoFeatures(PathBuf),
    /// A solver tolerance (`--tolerance` or `--absolute-tolerance`) that is NaN,
    /// infinite, zero or negative.
    #[error("{flag} must be a positive finite number, got {value}")]
    Tolerance {
        /// The flag that set it.
        flag: &'static str,
        /// The tolerance.
        value: f64,
    },
    /// A discount (`--gamma`) outside `[0, 1)`.
    #[error("--gamma must be in [0, 1), got {0}")]
    Gamma(f64),
    /// `--importance` on the folder's own features, which have no eigenvalues.
    #[error("--importance needs --features pca (the folder's own features have no eigenvalues)")]
    ImportanceNeedsPca,
    /// `--basis` on the folder's own features.
    #[error("--basis needs --features pca")]
    BasisNeedsPca,
    /// No demonstration file.
    #[error("give at least one --demos file")]
    NoDemos,
    /// A style given twice to `--demo-style`: the style and its two 1-based positions.
    #[error("--demo-style names {style} twice (at {first} and {second})")]
    StyleTwice {
        /// The style.
        style: Style,
        /// Where it is first given.
        first: usize,
        /// Where it is given again.
        second: usize,
    },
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
    /// The tolerance as asked for (relative to `value_scale` by default, or absolute).
    pub tolerance_asked: SolveTolerance,
    /// The reward's value scale `max|r| / (1 - gamma)`.
    pub value_scale: f64,
    /// Sup-norm tolerance on the values in reward units, as the solver ran with it.
    pub tolerance: f64,
    /// The sweep cap: a run that reaches it without meeting `tolerance` reports
    /// `converged: false`.
    pub max_sweeps: usize,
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

impl SolveReport {
    /// The one-line summary `hwirl solve` prints: sweeps, time, the error bound against
    /// the tolerance, and, for a run that stopped at its cap, that it did not converge.
    pub fn line(&self) -> String {
        let mut line = format!(
            "{} solver, {}: {} sweeps in {:.3} s (values within {:.1e} of the optimal, tolerance {:.1e})",
            self.solver,
            self.method,
            self.sweeps,
            self.solve_seconds,
            self.error_bound,
            self.tolerance
        );
        if !self.converged {
            line.push_str(&format!(
                "; NOT CONVERGED: stopped at its cap of {} sweeps with the bound above the tolerance",
                self.max_sweeps
            ));
        }
        line
    }
}

/// Default tolerance of `hwirl solve`, relative to the reward's value scale
/// `max|r| / (1 - gamma)` (as the IRL learners' value iteration's is): the values are
/// within `1e-9 max|r| / (1 - gamma)` of the optimal values in the sup norm, whatever the
/// reward's units (learned rewards are often ~1e-9 in size, where an absolute 1e-9 would
/// mean nothing). Well above the rounding floor, about `1.1e-16 / (1 - gamma)` of the
/// scale.
pub const SOLVE_TOLERANCE: f64 = 1e-9;

/// The sweep cap of `hwirl solve`.
pub const SOLVE_MAX_SWEEPS: usize = 10_000_000;

/// How `hwirl solve` bounds the values' sup-norm error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SolveTolerance {
    /// A fraction of the reward's value scale `max|r| / (1 - gamma)` (`--tolerance`, the
    /// default, [`SOLVE_TOLERANCE`]).
    Relative(f64),
    /// In the reward's units (`--absolute-tolerance`).
    Absolute(f64),
}

impl Default for SolveTolerance {
    fn default() -> Self {
        SolveTolerance::Relative(SOLVE_TOLERANCE)
    }
}

impl SolveTolerance {
    /// The tolerance in reward units for a reward of largest magnitude `max_abs` at
    /// discount `gamma` (never below the smallest positive float, so that an all-zero
    /// reward converges in one sweep).
    ///
    /// # Errors
    /// [`GenericError::Tolerance`] (naming the flag) when the number is NaN, infinite, zero
    /// or negative.
    pub fn absolute(self, max_abs: f64, gamma: f64) -> Result<f64, GenericError> {
        let (flag, t) = match self {
            SolveTolerance::Relative(t) => ("--tolerance", t),
            SolveTolerance::Absolute(t) => ("--absolute-tolerance", t),
        };
        if !(t.is_finite() && t > 0.0) {
            return Err(GenericError::Tolerance { flag, value: t });
        }
        Ok(match self {
            SolveTolerance::Relative(t) => (t * max_abs / (1.0 - gamma)).max(f64::MIN_POSITIVE),
            SolveTolerance::Absolute(t) => t,
        })
    }
}

fn check_gamma(gamma: f64) -> Result<(), GenericError> {
    if (0.0..1.0).contains(&gamma) {
        Ok(())
    } else {
        Err(GenericError::Gamma(gamma))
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
    tolerance: SolveTolerance,
    method: SolveMethod,
    out: &Path,
) -> Result<SolveReport, GenericError> {
    check_gamma(gamma)?;
    // Refuse a bad tolerance before reading any file.
    tolerance.absolute(1.0, gamma)?;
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
    let r = Reward::new(r, mdp.num_actions()).map_err(SolveError::from)?;
    let value_scale = r.max_abs() / (1.0 - gamma);
    let config = ViConfig {
        gamma,
        tolerance: tolerance.absolute(r.max_abs(), gamma)?,
        max_sweeps: SOLVE_MAX_SWEEPS,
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
        tolerance_asked: tolerance,
        value_scale,
        tolerance: config.tolerance,
        max_sweeps: config.max_sweeps,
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
    write_json_atomically(path, value).map_err(write_err(path))
}

mod irl;
pub use irl::*;

/// Write the highway MDP of `config.traffic` and `config.start` into `out` in the folder format
/// (`transitions.csv`, `start.csv`, `features.csv`) and, for `styles`, `demonstrations.csv`
/// with one episode per style, in the order given, and `episodes.csv` naming each
/// episode's style. The episodes are the very demonstrations that `reproduce`, `train` and
/// `compare` record for `config.seed` (each style demonstrated with the traffic seed of
/// its place in Table 1), so PCA features built from them on the folder are the
/// experiment's.
///
/// # Errors
/// [`GenericError::StyleTwice`] for a style given twice; [`GenericError::Write`] for a file
/// that cannot be written.
pub fn export_highway(
    config: &ExperimentConfig,
    styles: &[Style],
    out: &Path,
) -> Result<(), GenericError> {
    if let Some((i, s)) = styles
        .iter()
        .enumerate()
        .find(|(i, s)| styles[..*i].contains(s))
    {
        return Err(GenericError::StyleTwice {
            style: *s,
            first: styles.iter().position(|x| x == s).unwrap_or(0) + 1,
            second: i + 1,
        });
    }
    write_highway(out, &config.traffic, &config.start).map_err(write_err(out))?;
    if styles.is_empty() {
        return Ok(());
    }
    let episodes: Vec<Vec<(usize, usize)>> = styles
        .iter()
        .map(|&style| {
            let i = Style::ALL.iter().position(|&s| s == style).unwrap_or(0);
            demonstrate(style, config, seeds::demonstration(config.seed, i)).episode()
        })
        .collect();
    let d = out.join("demonstrations.csv");
    write_demonstrations(&d, &episodes).map_err(write_err(&d))?;
    let e = out.join("episodes.csv");
    let names: Vec<&str> = styles.iter().map(|s| s.name()).collect();
    write_episode_names(&e, &names).map_err(write_err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use hwirl_core::highway::{ACTIONS, PAIRS, TrafficModel};
    use hwirl_core::simulator::Rng;
    use hwirl_core::start::StartModel;

    /// The settings a generic command refuses are typed variants holding the values, with
    /// the messages the command line prints.
    #[test]
    fn refused_settings_are_typed() {
        let e = SolveTolerance::Absolute(-1.0)
            .absolute(1.0, 0.9)
            .unwrap_err();
        assert!(
            matches!(
                e,
                GenericError::Tolerance {
                    flag: "--absolute-tolerance",
                    value: -1.0
                }
            ),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "--absolute-tolerance must be a positive finite number, got -1"
        );
        let e = SolveTolerance::Relative(f64::NAN)
            .absolute(1.0, 0.9)
            .unwrap_err();
        assert!(
            matches!(e, GenericError::Tolerance { flag: "--tolerance", value } if value.is_nan())
        );
        let e = check_gamma(1.0).unwrap_err();
        assert!(matches!(e, GenericError::Gamma(1.0)), "{e:?}");
        assert_eq!(e.to_string(), "--gamma must be in [0, 1), got 1");
        let dir = tempfile::tempdir().unwrap();
        let styles = [Style::LN, Style::LM3, Style::LN];
        let e = export_highway(&ExperimentConfig::default(), &styles, dir.path()).unwrap_err();
        assert!(
            matches!(
                e,
                GenericError::StyleTwice {
                    style: Style::LN,
                    first: 1,
                    second: 3
                }
            ),
            "{e:?}"
        );
        assert_eq!(e.to_string(), "--demo-style names LN twice (at 1 and 3)");
        let inputs = IrlFolderInput {
            mdp: dir.path().to_path_buf(),
            demos: Vec::new(),
            basis: Vec::new(),
        };
        let with_basis = IrlFolderInput {
            basis: vec![dir.path().join("basis.csv")],
            ..inputs.clone()
        };
        let folder = IrlFolderConfig::default();
        type Is = fn(&GenericError) -> bool;
        let cases: [(&IrlFolderInput, IrlFolderConfig, Is, &str); 4] = [
            (
                &inputs,
                folder.clone(),
                |e| matches!(e, GenericError::NoDemos),
                "give at least one --demos file",
            ),
            (
                &inputs,
                IrlFolderConfig {
                    importance: true,
                    ..folder.clone()
                },
                |e| matches!(e, GenericError::ImportanceNeedsPca),
                "--importance needs --features pca (the folder's own features have no eigenvalues)",
            ),
            (
                &with_basis,
                folder.clone(),
                |e| matches!(e, GenericError::BasisNeedsPca),
                "--basis needs --features pca",
            ),
            (
                &inputs,
                IrlFolderConfig {
                    gamma: -0.5,
                    ..folder.clone()
                },
                |e| matches!(e, GenericError::Gamma(-0.5)),
                "--gamma must be in [0, 1), got -0.5",
            ),
        ];
        for (inputs, config, is, message) in cases {
            let e = irl_folder(inputs, &config, &dir.path().join("out")).unwrap_err();
            assert!(is(&e), "{e:?}");
            assert_eq!(e.to_string(), message);
        }
    }

    /// The PCA features built on the exported highway folder from its episodes are the
    /// experiment's, exactly: the same demonstrations, the same zetas, the same PCA.
    #[test]
    fn pca_features_on_the_exported_highway_are_the_experiments() {
        let dir = tempfile::tempdir().unwrap();
        let config = ExperimentConfig::default();
        export_highway(&config, &Style::ALL, dir.path()).unwrap();
        let folder = read_folder(dir.path()).unwrap();
        let episodes = read_demonstrations(
            &CsvFile::read(&dir.path().join("demonstrations.csv")).unwrap(),
            folder.mdp.num_states(),
            folder.mdp.num_actions(),
        )
        .unwrap();
        let training: Vec<Vec<(usize, usize)>> = episodes
            .into_iter()
            .zip(Style::ALL)
            .filter(|(_, s)| !s.is_test_style())
            .map(|(e, _)| e)
            .collect();
        let pca = crate::experiment::basis(
            &crate::experiment::demonstrations(&config),
            &config.pca,
            config.test_styles,
        )
        .unwrap();
        for importance in [false, true] {
            let (map, fitted) = FeatureMap::from_basis(
                &training,
                ACTIONS,
                PAIRS,
                config.gamma,
                &config.pca,
                importance,
            )
            .unwrap();
            assert_eq!(fitted.eigenvalues(), pca.eigenvalues());
            assert_eq!(map, FeatureMap::from_pca(&pca, importance));
        }
        let names = std::fs::read_to_string(dir.path().join("episodes.csv")).unwrap();
        assert_eq!(names.lines().nth(11), Some("10,LM3"));
    }

    /// `hwirl solve` by either method on the highway folder: the same policy file, and
    /// both reports within the tolerance; policy iteration's report says what it did.
    #[test]
    fn solve_by_either_method_writes_the_same_policy() {
        let dir = tempfile::tempdir().unwrap();
        let mdp = dir.path().join("highway");
        std::fs::create_dir(&mdp).unwrap();
        write_highway(&mdp, &TrafficModel::DEFAULT, &StartModel::DEFAULT).unwrap();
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
            let tolerance = SolveTolerance::Absolute(1e-9);
            let report = solve(&source, &reward, 0.99, tolerance, method, &out).unwrap();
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
        // A run that stops at its cap says so in its line, not only in report.json.
        let capped = SolveReport {
            sweeps: 3,
            max_sweeps: 3,
            error_bound: 0.5,
            converged: false,
            ..solve(
                &source,
                &reward,
                0.99,
                SolveTolerance::default(),
                SolveMethod::Vi,
                dir.path(),
            )
            .unwrap()
        };
        assert!(
            capped.line().ends_with(
                "NOT CONVERGED: stopped at its cap of 3 sweeps with the bound above the tolerance"
            ),
            "{}",
            capped.line()
        );
        for (bad, text) in [
            (
                SolveTolerance::Absolute(0.0),
                "--absolute-tolerance must be a positive finite number, got 0",
            ),
            (
                SolveTolerance::Relative(f64::NAN),
                "--tolerance must be a positive finite number, got NaN",
            ),
            (
                SolveTolerance::Relative(-1.0),
                "--tolerance must be a positive finite number, got -1",
            ),
            (
                SolveTolerance::Relative(f64::INFINITY),
                "--tolerance must be a positive finite number, got inf",
            ),
        ] {
            let err = solve(&source, &reward, 0.99, bad, SolveMethod::Pi, dir.path()).unwrap_err();
            assert_eq!(err.to_string(), text);
        }
    }
}
