//! The paper's highway: transitions, styles, drives and the Gym environment's simulator.

use super::*;

/// The highway's explicit transitions `(indptr, indices, data, start)` in CSR form.
#[pyfunction]
#[pyo3(signature = (traffic=None))]
#[allow(clippy::type_complexity)]
pub(crate) fn highway_transitions<'py>(
    py: Python<'py>,
    traffic: Option<&Bound<'py, PyAny>>,
) -> PyResult<(
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
)> {
    let sparse = SparseMdp::from_highway(&traffic_of(traffic)?);
    let mut indptr = Vec::with_capacity(PAIRS + 1);
    let (mut indices, mut data) = (Vec::new(), Vec::new());
    indptr.push(0i64);
    for pair in 0..PAIRS {
        for (n, p) in sparse.successors(pair) {
            indices.push(n as i64);
            data.push(p);
        }
        indptr.push(indices.len() as i64);
    }
    let start = sparse.start().to_vec();
    Ok((
        indptr.into_pyarray(py),
        indices.into_pyarray(py),
        data.into_pyarray(py),
        start.into_pyarray(py),
    ))
}

/// The 19 styles of the paper's Table 1.
#[pyfunction]
pub(crate) fn styles(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    Style::ALL
        .iter()
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("name", s.name())?;
            d.set_item("description", s.description())?;
            d.set_item("home", s.home().index())?;
            d.set_item("test", s.is_test_style())?;
            Ok(d)
        })
        .collect()
}

pub(crate) fn style_of(name: &str) -> PyResult<Style> {
    Style::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Style::ALL.iter().map(|s| s.name()).collect();
        value_error(format!(
            "unknown style `{name}` (styles: {})",
            names.join(", ")
        ))
    })
}

/// A style's rule as a table: one action per highway state.
#[pyfunction]
pub(crate) fn rule_policy<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let table = TabularPolicy::from_policy(&style_of(name)?);
    let actions: Vec<i64> = table.indices().iter().map(|&a| i64::from(a)).collect();
    Ok(actions.into_pyarray(py))
}

pub(crate) fn highway_policy(policy: &PyReadonlyArray1<'_, i64>) -> PyResult<TabularPolicy> {
    let indices = deterministic(policy, STATES, ACTIONS)?;
    TabularPolicy::from_indices(&indices)
        .ok_or_else(|| value_error(format!("a highway policy has {STATES} actions in 0..5")))
}

/// Drive a highway policy on the seeded simulator: states, actions and the summary.
/// `steps` is in `1..=MAX_DRIVE_STEPS`, the limit of every drive (`hwirl drive --steps`).
#[pyfunction]
#[pyo3(signature = (policy, steps, seed, noise=None, traffic=None))]
pub(crate) fn drive<'py>(
    py: Python<'py>,
    policy: PyReadonlyArray1<'py, i64>,
    steps: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    noise: Option<&Bound<'py, PyAny>>,
    traffic: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let steps = integer("steps", steps, 1, MAX_DRIVE_STEPS.into())? as u32;
    let seed = integer("seed", seed, 0, u64::MAX)?;
    let noise = noise.map_or(Ok(0.0), |n| real("noise", n))?;
    let table = highway_policy(&policy)?;
    if !(0.0..=1.0).contains(&noise) {
        return Err(value_error(format!("noise must be in [0, 1], got {noise}")));
    }
    let config = DriveConfig::new(steps, seed)
        .with_noise(noise)
        .with_traffic(traffic_of(traffic)?);
    let run = py.detach(|| hwirl::demo::drive(&table, &config));
    let states: Vec<i64> = run
        .trajectory
        .iter()
        .map(|s| i64::from(s.state.index()))
        .collect();
    let actions: Vec<i64> = run
        .trajectory
        .iter()
        .map(|s| i64::from(s.action.index()))
        .collect();
    let out = PyDict::new(py);
    out.set_item("states", states.into_pyarray(py))?;
    out.set_item("actions", actions.into_pyarray(py))?;
    out.set_item("summary", to_python(py, &run.summary)?)?;
    Ok(out)
}

/// The core's seeded highway simulator, one step at a time (for the Gymnasium
/// environment).
#[pyclass(module = "hwirl._native")]
pub(crate) struct Simulator {
    sim: CoreSimulator,
}

#[pymethods]
impl Simulator {
    /// A simulator at a start state drawn from the start distribution with `seed`.
    #[new]
    #[pyo3(signature = (seed, traffic=None))]
    fn new(seed: &Bound<'_, PyAny>, traffic: Option<&Bound<'_, PyAny>>) -> PyResult<Simulator> {
        let seed = integer("seed", seed, 0, u64::MAX)?;
        Ok(Simulator {
            sim: CoreSimulator::new(traffic_of(traffic)?, seed),
        })
    }

    /// The current state's dense index.
    #[getter]
    fn state(&self) -> u16 {
        self.sim.state().index()
    }

    /// Steer to lane `action`; returns the new state's index and whether it is a collision.
    fn step(&mut self, action: &Bound<'_, PyAny>) -> PyResult<(u16, bool)> {
        let last = ACTIONS as u64 - 1;
        let action = integer("action", action, 0, last)?;
        let action = u8::try_from(action)
            .ok()
            .and_then(Action::from_index)
            .ok_or_else(|| value_error(format!("action must be in 0..={last}, got {action}")))?;
        let state = self.sim.step(action);
        Ok((state.index(), state.is_collision()))
    }
}

/// The state's `(lane, d1, d2, d3)`.
#[pyfunction]
pub(crate) fn state_components(index: &Bound<'_, PyAny>) -> PyResult<(u8, u8, u8, u8)> {
    let state = state_of(index)?;
    let [d1, d2, d3] = RoadLane::ALL.map(|k| state.distance(k));
    Ok((state.lane().index(), d1, d2, d3))
}

/// The road as `hwirl watch` draws it, as text.
#[pyfunction]
pub(crate) fn road_text(index: &Bound<'_, PyAny>, title: &str, note: String) -> PyResult<String> {
    let state = state_of(index)?;
    Ok(RoadPane { state, title, note }.text())
}

/// A highway state from its dense index, an integer in `0..STATES`.
fn state_of(index: &Bound<'_, PyAny>) -> PyResult<State> {
    let index = integer("state", index, 0, STATES as u64 - 1)?;
    u16::try_from(index)
        .ok()
        .and_then(State::from_index)
        .ok_or_else(|| value_error(format!("state must be in 0..{STATES}, got {index}")))
}
