//! Solving, occupancies and feature expectations of any tabular MDP.

use super::*;
use hwirl::experiment::{SOLVE_TOLERANCE, SolveTolerance};

/// Value or policy iteration (`method` "vi" or "pi"): `(policy, values, q, report)`. The
/// tolerance is in reward units; without one, `hwirl solve`'s default
/// ([`SOLVE_TOLERANCE`] of the value scale `max|r| / (1 - gamma)`).
#[pyfunction]
pub(crate) fn solve<'py>(
    py: Python<'py>,
    mdp: &Mdp,
    r: PyReadonlyArray1<'py, f64>,
    gamma: &Bound<'py, PyAny>,
    tolerance: Option<&Bound<'py, PyAny>>,
    max_sweeps: &Bound<'py, PyAny>,
    method: &str,
) -> PyResult<Solved<'py>> {
    let gamma = real("gamma", gamma)?;
    let tolerance = tolerance
        .filter(|t| !t.is_none())
        .map(|t| real("tolerance", t))
        .transpose()?;
    let max_sweeps = integer("max_sweeps", max_sweeps, 0, usize::MAX as u64)? as usize;
    let method: SolveMethod = method
        .parse()
        .map_err(|e: UnknownMethod| value_error(e.to_string()))?;
    check_gamma(gamma)?;
    if let Some(t) = tolerance {
        check_tolerance("tolerance", t)?;
    }
    let m = mdp.soft();
    let pairs = m.num_states() * m.num_actions();
    let r = r.as_array().to_vec();
    if r.len() != pairs {
        return Err(value_error(format!(
            "reward has {} entries, expected {pairs} (states x actions)",
            r.len()
        )));
    }
    finite("r", &r)?;
    let r = Reward::new(r, m.num_actions()).map_err(value_error)?;
    let tolerance = match tolerance {
        Some(t) => t,
        None => SolveTolerance::Relative(SOLVE_TOLERANCE)
            .absolute(r.max_abs(), gamma)
            .map_err(value_error)?,
    };
    let config = ViConfig::new(gamma, tolerance, max_sweeps);
    let sol = py
        .detach(|| solve_mdp(m, &r, method, &config, None))
        .map_err(|e| value_error(e.to_string()))?;
    let report = PyDict::new(py);
    report.set_item("sweeps", sol.sweeps)?;
    report.set_item("error_bound", sol.error_bound)?;
    report.set_item("converged", sol.converged)?;
    report.set_item("tolerance", tolerance)?;
    report.set_item(
        "solver",
        if mdp.is_highway() {
            "factored highway"
        } else {
            "generic sparse"
        },
    )?;
    let policy: Vec<i64> = sol.policy.iter().map(|&a| i64::from(a)).collect();
    Ok((
        policy.into_pyarray(py),
        sol.values.into_pyarray(py),
        sol.q.into_pyarray(py),
        report,
    ))
}

/// A deterministic policy (one action per state), checked.
pub(crate) fn deterministic(
    policy: &PyReadonlyArray1<'_, i64>,
    states: usize,
    actions: usize,
) -> PyResult<Vec<u8>> {
    let policy = policy.as_array();
    if policy.len() != states {
        return Err(value_error(format!(
            "policy has {} entries, expected one action per state ({states})",
            policy.len()
        )));
    }
    policy
        .iter()
        .enumerate()
        .map(|(s, &a)| {
            u8::try_from(a)
                .ok()
                .filter(|&a| usize::from(a) < actions)
                .ok_or_else(|| {
                    value_error(format!(
                        "policy[{s}] = {a} is not an action in 0..{actions}"
                    ))
                })
        })
        .collect()
}

/// The exact discounted occupancy of a deterministic (`policy`) or stochastic
/// (`stochastic`, one row of `pi(a|s)` per state) policy from the MDP's start.
#[pyfunction]
#[pyo3(signature = (mdp, gamma, tolerance, policy=None, stochastic=None))]
pub(crate) fn occupancy<'py>(
    py: Python<'py>,
    mdp: &Mdp,
    gamma: &Bound<'py, PyAny>,
    tolerance: &Bound<'py, PyAny>,
    policy: Option<PyReadonlyArray1<'py, i64>>,
    stochastic: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (gamma, tolerance) = (real("gamma", gamma)?, real("tolerance", tolerance)?);
    check_gamma(gamma)?;
    check_tolerance("tolerance", tolerance)?;
    let m = mdp.soft();
    let (ns, na) = (m.num_states(), m.num_actions());
    let config = OccupancyConfig {
        gamma,
        tolerance,
        max_steps: usize::MAX,
    };
    let zeta = match (policy, stochastic) {
        (Some(p), None) => {
            let pi = deterministic(&p, ns, na)?;
            py.detach(|| occupancy_of(m, PolicyRef::Deterministic(&pi), &config))
        }
        (None, Some(p)) => {
            let pi = p.as_array().to_vec();
            if pi.len() != ns * na {
                return Err(value_error(format!(
                    "stochastic policy has {} entries, expected {} (states x actions)",
                    pi.len(),
                    ns * na
                )));
            }
            for (s, row) in pi.chunks_exact(na).enumerate() {
                let sum: f64 = row.iter().sum();
                if row.iter().any(|&x| x.is_nan() || x < 0.0) || (sum - 1.0).abs() > 1e-9 {
                    return Err(value_error(format!(
                        "policy row {s} is not a distribution (sums to {sum})"
                    )));
                }
            }
            py.detach(|| occupancy_of(m, PolicyRef::Stochastic(&pi), &config))
        }
        _ => return Err(value_error("give exactly one of policy and stochastic")),
    };
    Ok(zeta.zeta.into_pyarray(py))
}

/// Episodes of `(state, action)` rows, checked against the MDP's sizes.
pub(crate) fn episodes(
    name: &str,
    arrays: &[PyReadonlyArray2<'_, i64>],
    states: usize,
    actions: usize,
) -> PyResult<Vec<Vec<(usize, usize)>>> {
    arrays
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let e = e.as_array();
            if e.ncols() != 2 {
                return Err(value_error(format!(
                    "{name}[{i}] must have shape (steps, 2): (state, action) rows, got {:?}",
                    e.shape()
                )));
            }
            e.rows()
                .into_iter()
                .enumerate()
                .map(|(t, row)| {
                    let (s, a) = (row[0], row[1]);
                    match (usize::try_from(s), usize::try_from(a)) {
                        (Ok(s), Ok(a)) if s < states && a < actions => Ok((s, a)),
                        _ => Err(value_error(format!(
                            "{name}[{i}] step {t}: ({s}, {a}) is not a state in 0..{states} and an action in 0..{actions}"
                        ))),
                    }
                })
                .collect()
        })
        .collect()
}

/// The empirical discounted state-action frequency of episodes.
#[pyfunction]
pub(crate) fn empirical<'py>(
    py: Python<'py>,
    states: usize,
    actions: usize,
    demos: Vec<PyReadonlyArray2<'py, i64>>,
    gamma: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let gamma = real("gamma", gamma)?;
    check_gamma(gamma)?;
    let demos = episodes("demos", &demos, states, actions)?;
    let zeta = empirical_zeta(demos, actions, states * actions, gamma).map_err(value_error)?;
    Ok(zeta.into_pyarray(py))
}

pub(crate) fn dense_features(
    features: &PyReadonlyArray2<'_, f64>,
    pairs: usize,
) -> PyResult<FeatureMap> {
    let phi = features.as_array();
    if phi.nrows() != pairs {
        return Err(value_error(format!(
            "features must have shape (states x actions, k) = ({pairs}, k), got {:?}",
            phi.shape()
        )));
    }
    let k = phi.ncols();
    FeatureMap::dense(pairs, k, phi.iter().copied().collect()).map_err(value_error)
}

/// `mu = phi^T zeta` of dense features.
#[pyfunction]
pub(crate) fn expectation<'py>(
    py: Python<'py>,
    features: PyReadonlyArray2<'py, f64>,
    zeta: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let zeta = zeta.as_array().to_vec();
    let map = dense_features(&features, zeta.len())?;
    Ok(map.expectation(&zeta).into_pyarray(py))
}
