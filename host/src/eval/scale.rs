//! How the generic solvers' cost grows with the problem (`hwirl bench-scale`).
//!
//! Slippery gridworlds ([`crate::eval::ground_truth::slippery_gridworld`]: 4 actions, a
//! move goes in a uniformly random direction with probability `slip`, Abbeel and Ng's
//! sparse macrocell reward), from 32 x 32 up to 1024 x 1024 cells (1,048,576 states), are
//! solved by value iteration and by policy iteration at each discount: the slowly mixing
//! case where value iteration's sweep count grows like `1 / (1 - gamma)`.
//!
//! Every run records the states, actions and stored transitions, the sweeps (Bellman
//! operator applications, as the solver reports them), the wall time of the solve alone,
//! the time per sweep and the peak memory of the run: the high-water mark of the process's
//! resident set (`VmHWM` in `/proc/self/status`) above what was resident before the
//! problem was built, with the mark reset (`/proc/self/clear_refs`) before each run. On a
//! system without `/proc` the peak is reported as 0.

use std::time::Instant;

use serde::Serialize;

use crate::eval::ground_truth::{GenerateError, SlipperyReward, slippery_gridworld_with};
use crate::mdp::Mdp;
use crate::solve::{
    PiConfig, PiStats, SolveError, SolveMethod, ViConfig, policy_iteration, solve_mdp,
};

/// Everything `hwirl bench-scale` runs with.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub struct ScaleConfig {
    /// Grid sides, each run as a `side x side` gridworld. Default 32, 64, ..., 1024.
    pub sides: Vec<usize>,
    /// Discount factors. Default 0.99 and 0.999.
    pub gammas: Vec<f64>,
    /// Solvers. Default value iteration and policy iteration.
    pub methods: Vec<SolveMethod>,
    /// Probability that a move goes in a random direction. Default 0.3.
    pub slip: f64,
    /// The gridworlds' reward. Default Abbeel and Ng's sparse macrocells.
    pub reward: SlipperyReward,
    /// Seed of the gridworlds' rewards.
    pub seed: u64,
    /// Sup-norm tolerance on the values, relative to the value scale `1 / (1 - gamma)` of
    /// a reward of at most 1 (Abbeel and Ng's weights are in `[0, 1]`). Default 1e-6.
    pub tolerance: f64,
}

impl Default for ScaleConfig {
    fn default() -> Self {
        ScaleConfig {
            sides: vec![32, 64, 128, 256, 512, 1024],
            gammas: vec![0.99, 0.999],
            methods: vec![SolveMethod::Vi, SolveMethod::Pi],
            slip: 0.3,
            reward: SlipperyReward::Macrocell,
            seed: 1,
            tolerance: 1e-6,
        }
    }
}

impl ScaleConfig {
    /// Keep only the sides whose gridworld has at most `max_states` states.
    pub fn with_max_states(mut self, max_states: usize) -> ScaleConfig {
        self.sides.retain(|&s| s.saturating_mul(s) <= max_states);
        self
    }

    /// Number of runs, one progress tick each.
    pub fn runs(&self) -> u64 {
        (self.sides.len() * self.gammas.len() * self.methods.len()) as u64
    }
}

/// Why the benchmark could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScaleError {
    /// No grid side, or a side of 0.
    #[error("invalid setting: at least one grid side, each at least 1")]
    Sides,
    /// A discount outside `[0, 1)`.
    #[error("invalid setting: gamma must be in [0, 1), got {0}")]
    Gamma(f64),
    /// A slip probability outside `[0, 1]`.
    #[error("invalid setting: slip must be in [0, 1], got {0}")]
    Slip(f64),
    /// A tolerance that is not positive and finite.
    #[error("invalid setting: tolerance must be positive, got {0}")]
    Tolerance(f64),
    /// A gridworld could not be generated.
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// A solver refused its input.
    #[error("{side} x {side} gridworld, {method}, gamma {gamma}: {error}")]
    Solve {
        /// The grid side.
        side: usize,
        /// The method.
        method: &'static str,
        /// The discount.
        gamma: f64,
        /// The solver's error.
        error: SolveError,
    },
}

/// One solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaleRow {
    /// States.
    pub states: usize,
    /// Actions.
    pub actions: usize,
    /// Stored transitions (non-zero entries of `P`).
    pub transitions: usize,
    /// `vi` or `pi`.
    pub method: String,
    /// The discount.
    pub gamma: f64,
    /// Bellman operator applications.
    pub sweeps: usize,
    /// Wall time of the solve, in seconds.
    pub seconds: f64,
    /// `seconds / sweeps`.
    pub seconds_per_sweep: f64,
    /// Peak resident memory of the run above what was resident before it, in bytes.
    pub peak_bytes: u64,
    /// Whether the solver reached its tolerance.
    pub converged: bool,
    /// The solver's bound on the values' error (sup norm).
    pub error_bound: f64,
    /// What policy iteration did (evaluations, improvements, Krylov iterations,
    /// fallbacks); `None` for value iteration.
    pub pi: Option<PiStats>,
}

/// The whole benchmark, as `scale.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaleReport {
    /// The configuration.
    pub config: ScaleConfig,
    /// Every run, by side, then gamma, then method.
    pub rows: Vec<ScaleRow>,
}

/// A `kB` field of `/proc/self/status`, in bytes.
fn status_bytes(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Reset the resident-set high-water mark (Linux: `5` into `/proc/self/clear_refs`).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Run every (side, gamma, method); `progress` is called with each run's row as it
/// finishes.
///
/// # Errors
/// [`ScaleError::Sides`] for no sides or a side of 0, [`ScaleError::Gamma`] for a gamma
/// outside `[0, 1)`, [`ScaleError::Slip`] for a slip outside `[0, 1]`,
/// [`ScaleError::Tolerance`] for a tolerance that is not positive.
pub fn bench_scale(
    config: &ScaleConfig,
    progress: &(dyn Fn(&ScaleRow) + Sync),
) -> Result<ScaleReport, ScaleError> {
    if config.sides.is_empty() || config.sides.contains(&0) {
        return Err(ScaleError::Sides);
    }
    if let Some(&g) = config.gammas.iter().find(|g| !(0.0..1.0).contains(*g)) {
        return Err(ScaleError::Gamma(g));
    }
    if !(0.0..=1.0).contains(&config.slip) {
        return Err(ScaleError::Slip(config.slip));
    }
    if !(config.tolerance > 0.0 && config.tolerance.is_finite()) {
        return Err(ScaleError::Tolerance(config.tolerance));
    }
    let mut rows = Vec::new();
    for &side in &config.sides {
        for &gamma in &config.gammas {
            for &method in &config.methods {
                let before = status_bytes("VmRSS:").unwrap_or(0);
                reset_peak();
                let world = slippery_gridworld_with(side, config.slip, config.reward, config.seed)?;
                let (mdp, reward) = (&world.mdp, &world.reward);
                let vi = ViConfig {
                    gamma,
                    tolerance: config.tolerance / (1.0 - gamma),
                    max_sweeps: 10_000_000,
                };
                let started = Instant::now();
                let solved = match method {
                    SolveMethod::Vi => solve_mdp(mdp, reward, method, &vi, None).map(|s| (s, None)),
                    SolveMethod::Pi => policy_iteration(mdp, reward, &PiConfig::new(&vi), None)
                        .map(|p| (p.solution, Some(p.stats))),
                };
                let (sol, pi) = solved.map_err(|error| ScaleError::Solve {
                    side,
                    method: method.name(),
                    gamma,
                    error,
                })?;
                let seconds = started.elapsed().as_secs_f64();
                let peak = status_bytes("VmHWM:").unwrap_or(0);
                rows.push(ScaleRow {
                    states: mdp.num_states(),
                    actions: mdp.num_actions(),
                    transitions: mdp.num_entries(),
                    method: method.name().to_owned(),
                    gamma,
                    sweeps: sol.sweeps,
                    seconds,
                    seconds_per_sweep: seconds / sol.sweeps.max(1) as f64,
                    peak_bytes: peak.saturating_sub(before),
                    converged: sol.converged,
                    error_bound: sol.error_bound,
                    pi,
                });
                progress(&rows[rows.len() - 1]);
            }
        }
    }
    Ok(ScaleReport {
        config: config.clone(),
        rows,
    })
}

/// The columns of `scale.csv`.
pub const SCALE_CSV_HEADER: &str =
    "states,actions,transitions,method,gamma,sweeps,seconds,seconds_per_sweep,peak_bytes";

impl ScaleRow {
    /// The header of [`ScaleRow::line`]'s columns.
    pub fn header() -> String {
        format!(
            "{:>9} {:>7} {:>11} {:>6} {:>7} {:>9} {:>10} {:>12} {:>10} {:>9}",
            "states",
            "actions",
            "transitions",
            "method",
            "gamma",
            "sweeps",
            "seconds",
            "s/sweep",
            "peak MB",
            "B/trans"
        )
    }

    /// The run as one line under [`ScaleRow::header`].
    pub fn line(&self) -> String {
        format!(
            "{:>9} {:>7} {:>11} {:>6} {:>7} {:>9} {:>10.3} {:>12.3e} {:>10.1} {:>9.1}{}",
            self.states,
            self.actions,
            self.transitions,
            self.method,
            self.gamma,
            self.sweeps,
            self.seconds,
            self.seconds_per_sweep,
            self.peak_bytes as f64 / 1e6,
            self.peak_bytes as f64 / self.transitions.max(1) as f64,
            if self.converged {
                String::new()
            } else {
                crate::solve::not_converged_note("sweep cap")
            }
        )
    }
}

impl ScaleReport {
    /// One line per run.
    pub fn text(&self) -> String {
        let mut out = ScaleRow::header() + "\n";
        for r in &self.rows {
            out.push_str(&r.line());
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_grids_are_solved_by_both_methods_and_written() {
        let config = ScaleConfig {
            sides: vec![8, 16],
            ..ScaleConfig::default()
        };
        let seen = std::sync::Mutex::new(Vec::new());
        let report = bench_scale(&config, &|row| seen.lock().unwrap().push(row.clone())).unwrap();
        assert_eq!(report.rows.len(), 8);
        assert_eq!(
            seen.into_inner().unwrap(),
            report.rows,
            "each run reported as it ends, in order"
        );
        for r in &report.rows {
            assert!(r.converged, "{r:?}");
            assert_eq!(r.pi.is_some(), r.method == "pi", "{r:?}");
            assert_eq!(r.line().split_whitespace().count(), 10, "{}", r.line());
            assert!(r.sweeps > 0 && r.seconds >= 0.0);
            assert!([64, 256].contains(&r.states), "{r:?}");
            assert!(r.transitions >= r.states * r.actions);
        }
        let dir = tempfile::tempdir().unwrap();
        report.write(dir.path()).unwrap();
        let csv = std::fs::read_to_string(dir.path().join("scale.csv")).unwrap();
        assert_eq!(csv.lines().next(), Some(SCALE_CSV_HEADER));
        assert_eq!(csv.lines().count(), 9);
    }

    #[test]
    fn bad_settings_are_refused() {
        let d = ScaleConfig::default;
        let cases = [
            (
                ScaleConfig {
                    sides: vec![],
                    ..d()
                },
                ScaleError::Sides,
                "at least one grid side, each at least 1",
            ),
            (
                ScaleConfig {
                    sides: vec![8, 0],
                    ..d()
                },
                ScaleError::Sides,
                "at least one grid side, each at least 1",
            ),
            (
                ScaleConfig {
                    gammas: vec![0.9, 1.0],
                    ..d()
                },
                ScaleError::Gamma(1.0),
                "gamma must be in [0, 1), got 1",
            ),
            (
                ScaleConfig { slip: 1.5, ..d() },
                ScaleError::Slip(1.5),
                "slip must be in [0, 1], got 1.5",
            ),
            (
                ScaleConfig {
                    tolerance: 0.0,
                    ..d()
                },
                ScaleError::Tolerance(0.0),
                "tolerance must be positive, got 0",
            ),
        ];
        for (config, want, message) in cases {
            let e = bench_scale(&config, &|_| {}).unwrap_err();
            assert_eq!(e, want);
            assert_eq!(e.to_string(), format!("invalid setting: {message}"));
        }
        let nan = ScaleConfig {
            tolerance: f64::NAN,
            ..d()
        };
        let e = bench_scale(&nan, &|_| {}).unwrap_err();
        assert!(matches!(e, ScaleError::Tolerance(t) if t.is_nan()), "{e:?}");
        assert_eq!(
            ScaleConfig::default().with_max_states(4096).sides,
            vec![32, 64]
        );
    }
}
