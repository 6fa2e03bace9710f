//! `hwirl._native`: the Python bindings' native half.
//!
//! Every function here checks its inputs (shapes, ranges, finiteness), copies them out of
//! the numpy arrays, releases the GIL (`Python::detach`) around the library call and hands
//! the results back as numpy arrays that own the library's vectors (no copy). There is no
//! algorithm here: each call is one function of the `hwirl` library. The Python package
//! (`python/hwirl/`) converts dtypes and layouts, accepts scipy matrices and documents the
//! public API; this module is private to it.

use std::path::PathBuf;

use hwirl::config::load_config;
use hwirl::core::highway::{
    ACTIONS, Action, LaneTraffic, PAIRS, RoadLane, STATES, State, TrafficModel,
};
use hwirl::core::image::ImageVersion;
use hwirl::core::simulator::{MAX_DRIVE_STEPS, Simulator as CoreSimulator};
use hwirl::core::style::Style;
use hwirl::demo::DriveConfig;
use hwirl::features::{FeatureMap, PcaConfig};
use hwirl::image::{
    ExportInput, build_image, inspect as inspect_image, read_public_key, read_signing_key,
};
use hwirl::learn::{
    DeepMaxEntConfig, IrlConfig, LearnerConfigs, MaxEntConfig, MwalConfig, Problem, SoftBackup,
    highway_index_distance, parse_learner,
};
use hwirl::mdp::{HighwayMdp, Mdp as _, Reward, SparseMdp, check_shape};
use hwirl::policy::TabularPolicy;
use hwirl::report::{ReproduceConfig, reproduce as reproduce_report};
use hwirl::solve::{
    OccupancyConfig, PolicyRef, SolveMethod, UnknownMethod, ViConfig, empirical_zeta,
    occupancy as occupancy_of, solve_mdp,
};
use hwirl::tui::RoadPane;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyString};

mod gap;
mod highway;
mod learn;
mod report;
mod solve;

use highway::*;
use learn::*;
use report::*;
use solve::*;

/// A `ValueError` with the library's one-line message.
pub(crate) fn value_error(message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(message.to_string())
}

/// A serde record as a Python object (through JSON, so it is exactly what the CLI writes).
pub(crate) fn to_python<T: serde::Serialize>(py: Python<'_>, value: &T) -> PyResult<Py<PyAny>> {
    let json = serde_json::to_string(value).map_err(value_error)?;
    let loads = py.import("json")?.getattr("loads")?;
    Ok(loads.call1((json,))?.unbind())
}

/// A `TypeError` naming the argument and the type it got.
pub(crate) fn type_error(name: &str, want: &str, value: &Bound<'_, PyAny>) -> PyErr {
    let got = value
        .get_type()
        .name()
        .map_or_else(|_| "?".to_owned(), |n| n.to_string());
    PyTypeError::new_err(format!("{name} must be {want}, got {got}"))
}

/// A value as it goes into a message: its `str`, or its size when that would be long.
fn shown(value: &Bound<'_, PyAny>) -> String {
    match value.str() {
        Ok(s) if s.to_string().len() <= 40 => s.to_string(),
        _ => "a larger integer".to_owned(),
    }
}

/// An integer argument in `min..=max`: a Python `int` or a numpy integer (not a bool, a
/// float or a string: `TypeError`, never coerced); out of range, however large, a
/// `ValueError` naming the range (never `OverflowError`).
pub(crate) fn integer(name: &str, value: &Bound<'_, PyAny>, min: u64, max: u64) -> PyResult<u64> {
    if value.is_instance_of::<PyBool>() || value.is_instance_of::<PyFloat>() {
        return Err(type_error(name, "an integer", value));
    }
    let out_of_range = || {
        value_error(format!(
            "{name} must be in {min}..={max}, got {}",
            shown(value)
        ))
    };
    match value.extract::<u64>() {
        Ok(n) if (min..=max).contains(&n) => Ok(n),
        Ok(_) => Err(out_of_range()),
        Err(e) if e.is_instance_of::<PyOverflowError>(value.py()) => Err(out_of_range()),
        Err(_) => Err(type_error(name, "an integer", value)),
    }
}

/// A real argument: a Python `int` or `float` or a numpy number (not a bool or a string:
/// `TypeError`, never coerced); an integer too large for a float is a `ValueError`.
pub(crate) fn real(name: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    if value.is_instance_of::<PyBool>() || value.is_instance_of::<PyString>() {
        return Err(type_error(name, "a real number", value));
    }
    match value.extract::<f64>() {
        Ok(x) => Ok(x),
        Err(e) if e.is_instance_of::<PyOverflowError>(value.py()) => Err(value_error(format!(
            "{name} must be a finite number, got {}",
            shown(value)
        ))),
        Err(_) => Err(type_error(name, "a real number", value)),
    }
}

/// A boolean argument: a Python `bool` or a numpy bool (not an integer: `TypeError`,
/// never coerced, so `skip=1` is refused as `hwirl learn` refuses `skip = 1`).
pub(crate) fn boolean(name: &str, value: &Bound<'_, PyAny>) -> PyResult<bool> {
    // numpy's bool type is `bool` (numpy 2) or `bool_` (numpy 1); Python's int is `int`.
    let numpy_bool = value
        .get_type()
        .name()
        .is_ok_and(|n| matches!(n.to_string().as_str(), "bool" | "bool_"));
    if !value.is_instance_of::<PyBool>() && !numpy_bool {
        return Err(type_error(name, "a bool", value));
    }
    value.is_truthy()
}

pub(crate) fn check_gamma(gamma: f64) -> PyResult<()> {
    if (0.0..1.0).contains(&gamma) {
        Ok(())
    } else {
        Err(value_error(format!("gamma must be in [0, 1), got {gamma}")))
    }
}

pub(crate) fn check_tolerance(name: &str, tolerance: f64) -> PyResult<()> {
    if tolerance.is_finite() && tolerance > 0.0 {
        Ok(())
    } else {
        Err(value_error(format!(
            "{name} must be a positive number, got {tolerance}"
        )))
    }
}

/// A sequence of real numbers ([`real`] each; a string is no sequence of numbers).
pub(crate) fn reals(name: &str, values: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if values.is_instance_of::<PyString>() {
        return Err(type_error(name, "a sequence of numbers", values));
    }
    values
        .try_iter()
        .map_err(|_| type_error(name, "a sequence of numbers", values))?
        .enumerate()
        .map(|(i, x)| real(&format!("{name}[{i}]"), &x?))
        .collect()
}

/// The traffic model of `(arrival, closing)` (`None`: the default), checked by
/// [`TrafficModel::new`].
pub(crate) fn traffic_of(traffic: Option<&Bound<'_, PyAny>>) -> PyResult<TrafficModel> {
    let Some(traffic) = traffic.filter(|t| !t.is_none()) else {
        return Ok(TrafficModel::DEFAULT);
    };
    let pair: (Bound<'_, PyAny>, Bound<'_, PyAny>) = traffic
        .extract()
        .map_err(|_| value_error("traffic must be (arrival, closing), three probabilities each"))?;
    let (arrival, closing) = (
        reals("traffic arrival", &pair.0)?,
        reals("traffic closing", &pair.1)?,
    );
    let lanes = RoadLane::ALL.len();
    if arrival.len() != lanes || closing.len() != lanes {
        return Err(value_error(format!(
            "traffic needs {lanes} arrival and {lanes} closing probabilities (lanes 1, 2, 3), got {} and {}",
            arrival.len(),
            closing.len()
        )));
    }
    let per_lane = RoadLane::ALL.map(|k| {
        let i = usize::from(k.lane().index()) - 1;
        LaneTraffic {
            arrival: arrival[i],
            closing: closing[i],
        }
    });
    TrafficModel::new(per_lane).map_err(value_error)
}

/// The MDP a call runs on: the factored highway or explicit sparse transitions.
enum Model {
    Highway(HighwayMdp),
    Sparse(SparseMdp),
}

/// A tabular MDP built once from checked arrays (private to the Python package).
#[pyclass(module = "hwirl._native", frozen)]
pub(crate) struct Mdp {
    model: Model,
}

impl Mdp {
    fn soft(&self) -> &(dyn SoftBackup + Sync) {
        match &self.model {
            Model::Highway(m) => m,
            Model::Sparse(m) => m,
        }
    }
}

#[pymethods]
impl Mdp {
    /// Explicit transitions in CSR form: row `state * actions + action` holds the
    /// successors `indices[indptr[row]..indptr[row + 1]]` with probabilities `data[..]`.
    #[staticmethod]
    fn sparse(
        states: usize,
        actions: usize,
        indptr: PyReadonlyArray1<'_, i64>,
        indices: PyReadonlyArray1<'_, i64>,
        data: PyReadonlyArray1<'_, f64>,
        start: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Mdp> {
        check_shape(states, actions).map_err(value_error)?;
        let row_start = indptr
            .as_array()
            .iter()
            .map(|&x| usize::try_from(x))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| value_error("row offsets must not be negative"))?;
        let next = indices
            .as_array()
            .iter()
            .map(|&x| u32::try_from(x))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|_| value_error("successor states must be in 0..states"))?;
        let prob = data.as_array().to_vec();
        let start = start.as_array().to_vec();
        SparseMdp::new(states, actions, row_start, next, prob, start)
            .map(|m| Mdp {
                model: Model::Sparse(m),
            })
            .map_err(value_error)
    }

    /// The highway with its factored solver.
    #[staticmethod]
    #[pyo3(signature = (traffic=None))]
    fn highway(traffic: Option<&Bound<'_, PyAny>>) -> PyResult<Mdp> {
        Ok(Mdp {
            model: Model::Highway(HighwayMdp::new(traffic_of(traffic)?)),
        })
    }

    /// The number of pairs of a `rows x states` transition matrix, `(states, actions)`,
    /// checked ([`check_shape`]: at least one of each, the budget of pairs) from the
    /// shape alone, before the matrix is converted.
    #[staticmethod]
    fn shape(rows: &Bound<'_, PyAny>, states: &Bound<'_, PyAny>) -> PyResult<(usize, usize)> {
        let rows = integer("P.shape[0]", rows, 0, u64::MAX)?;
        let states = integer("P.shape[1]", states, 0, u64::MAX)? as usize;
        if states == 0 || rows == 0 || rows % states as u64 != 0 {
            return Err(value_error(format!(
                "P must have shape (S*A, S) with S, A >= 1, got ({rows}, {states})"
            )));
        }
        let actions = usize::try_from(rows / states as u64).unwrap_or(usize::MAX);
        check_shape(states, actions).map_err(value_error)?;
        Ok((states, actions))
    }

    /// Number of states.
    #[getter]
    fn states(&self) -> usize {
        self.soft().num_states()
    }

    /// Number of actions.
    #[getter]
    fn actions(&self) -> usize {
        self.soft().num_actions()
    }

    /// Whether this is the highway (and its states are the highway's).
    #[getter]
    fn is_highway(&self) -> bool {
        matches!(self.model, Model::Highway(_))
    }
}

pub(crate) fn finite(name: &str, values: &[f64]) -> PyResult<()> {
    match values.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(value_error(format!("{name}[{i}] is not finite"))),
        None => Ok(()),
    }
}

/// What [`solve`] returns: `(policy, values, q, report)`.
type Solved<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyDict>,
);

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Mdp>()?;
    m.add_class::<Simulator>()?;
    m.add_class::<gap::GapGrid>()?;
    m.add_function(wrap_pyfunction!(solve::solve, m)?)?;
    m.add("SOLVE_TOLERANCE", hwirl::experiment::SOLVE_TOLERANCE)?;
    m.add_function(wrap_pyfunction!(occupancy, m)?)?;
    m.add_function(wrap_pyfunction!(empirical, m)?)?;
    m.add_function(wrap_pyfunction!(expectation, m)?)?;
    m.add_function(wrap_pyfunction!(learn::learn, m)?)?;
    m.add_function(wrap_pyfunction!(learners, m)?)?;
    m.add_function(wrap_pyfunction!(highway_transitions, m)?)?;
    m.add_function(wrap_pyfunction!(styles, m)?)?;
    m.add_function(wrap_pyfunction!(rule_policy, m)?)?;
    m.add_function(wrap_pyfunction!(drive, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(export_image, m)?)?;
    m.add_function(wrap_pyfunction!(inspect, m)?)?;
    m.add_function(wrap_pyfunction!(state_components, m)?)?;
    m.add_function(wrap_pyfunction!(road_text, m)?)?;
    Ok(())
}
