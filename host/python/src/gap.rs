//! The core's quantizer of gaps in metres ([`hwirl::core::gap::GapGrid`]) for Python, so
//! that a log recorded in Python (`hwirl.highway_env`) is quantized exactly as `hwirl
//! import-log` and the firmware quantize it: one quantizer, never re-implemented.

use hwirl::core::gap::GapGrid as CoreGapGrid;
use hwirl::core::highway::{Lane, ROAD_LANES};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn};

use super::*;

/// A gap as the core measures it: `None` and NaN are no car; metres are rounded to the
/// nearest `f32`, the core's (and the firmware's) precision.
fn gap_of(value: f64) -> Option<f32> {
    (!value.is_nan()).then_some(value as f32)
}

/// An array argument as float64 or int64 numpy data (`numpy.asarray`, so lists work too).
fn as_array<'py>(value: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    value
        .py()
        .import("numpy")?
        .call_method1("ascontiguousarray", (value, dtype))
}

/// A lane argument: an integer in `0..=4`.
fn lane_of(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Lane> {
    let i = integer(name, value, 0, 4)?;
    u8::try_from(i)
        .ok()
        .and_then(Lane::from_index)
        .ok_or_else(|| value_error(format!("{name} must be in 0..=4, got {i}")))
}

/// Cells of `cell` metres up to `range` metres: gaps in metres to the highway's grid
/// distances `0..=9` (`hwirl_core::gap::GapGrid`).
#[pyclass(module = "hwirl._native", name = "GapGrid", frozen)]
pub(crate) struct GapGrid {
    grid: CoreGapGrid,
}

#[pymethods]
impl GapGrid {
    /// A grid of `cell`-metre cells seeing `range` metres ahead (default 10 m and 80 m).
    #[new]
    #[pyo3(signature = (cell=None, range=None), text_signature = "(cell=10.0, range=80.0)")]
    fn new(cell: Option<&Bound<'_, PyAny>>, range: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let default = CoreGapGrid::DEFAULT;
        let cell = cell.map_or(Ok(f64::from(default.cell_m())), |c| real("cell", c))?;
        let range = range.map_or(Ok(f64::from(default.range_m())), |r| real("range", r))?;
        CoreGapGrid::new(cell as f32, range as f32)
            .map(|grid| GapGrid { grid })
            .map_err(value_error)
    }

    /// The cell length in metres.
    #[getter]
    fn cell(&self) -> f64 {
        f64::from(self.grid.cell_m())
    }

    /// The range in metres.
    #[getter]
    fn range(&self) -> f64 {
        f64::from(self.grid.range_m())
    }

    /// The grid distance of a gap: `None` or a number of metres gives an `int`; an array
    /// of gaps (NaN: no car) gives an int64 array of the same shape.
    fn distance<'py>(&self, gap: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let py = gap.py();
        if gap.is_none() {
            return Ok(self.grid.distance(None).into_pyobject(py)?.into_any());
        }
        if gap.is_instance_of::<PyString>() {
            return Err(type_error(
                "gap",
                "a number, None or an array of numbers",
                gap,
            ));
        }
        if gap.hasattr("__len__")? || gap.hasattr("__array__")? {
            let gaps = as_array(gap, "float64")?;
            let gaps: PyReadonlyArrayDyn<'_, f64> = gaps.extract()?;
            let d = gaps
                .as_array()
                .mapv(|g| i64::from(self.grid.distance(gap_of(g))));
            return Ok(d.into_pyarray(py).into_any());
        }
        let g = real("gap", gap)?;
        Ok(self.grid.distance(gap_of(g)).into_pyobject(py)?.into_any())
    }

    /// The highway state index of an ego in `lane` (`0..=4`) measuring `gaps` (three
    /// entries for road lanes 1, 2, 3; each `None` or metres).
    fn state(&self, lane: &Bound<'_, PyAny>, gaps: &Bound<'_, PyAny>) -> PyResult<u16> {
        let lane = lane_of("lane", lane)?;
        let gaps: Vec<Bound<'_, PyAny>> = gaps
            .extract()
            .map_err(|_| type_error("gaps", "a sequence of three gaps", gaps))?;
        let [g1, g2, g3] = <[Bound<'_, PyAny>; ROAD_LANES]>::try_from(gaps).map_err(|g| {
            value_error(format!(
                "gaps must have {ROAD_LANES} entries (road lanes 1, 2, 3), got {}",
                g.len()
            ))
        })?;
        let mut measured = [None; ROAD_LANES];
        for (k, g) in [g1, g2, g3].iter().enumerate() {
            if !g.is_none() {
                measured[k] = gap_of(real(&format!("gaps[{k}]"), g)?);
            }
        }
        Ok(self.grid.state(lane, measured).index())
    }

    /// The state indices (int64) of `n` egos: `lanes` of shape `(n,)` in `0..=4` and
    /// `gaps` of shape `(n, 3)` in metres (NaN: no car).
    fn states<'py>(
        &self,
        py: Python<'py>,
        lanes: &Bound<'py, PyAny>,
        gaps: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        // As floats, so that a lane of 2.5 is refused rather than truncated.
        let lanes = as_array(lanes, "float64")?;
        let lanes: PyReadonlyArray1<'_, f64> = lanes
            .extract()
            .map_err(|_| value_error("lanes must have shape (n,)"))?;
        let gaps = as_array(gaps, "float64")?;
        let gaps: PyReadonlyArray2<'_, f64> = gaps
            .extract()
            .map_err(|_| value_error("gaps must have shape (n, 3)"))?;
        let (lanes, gaps) = (lanes.as_array(), gaps.as_array());
        if gaps.ncols() != ROAD_LANES || gaps.nrows() != lanes.len() {
            return Err(value_error(format!(
                "gaps must have shape ({}, {ROAD_LANES}), got {:?}",
                lanes.len(),
                gaps.shape()
            )));
        }
        let mut out = Vec::with_capacity(lanes.len());
        for (i, (&lane, row)) in lanes.iter().zip(gaps.rows()).enumerate() {
            let lane = (lane.fract() == 0.0 && (0.0..=4.0).contains(&lane))
                .then_some(lane as u8)
                .and_then(Lane::from_index)
                .ok_or_else(|| {
                    value_error(format!(
                        "lanes[{i}] must be an integer in 0..=4, got {lane}"
                    ))
                })?;
            let measured = [0, 1, 2].map(|k| gap_of(row[k]));
            out.push(i64::from(self.grid.state(lane, measured).index()));
        }
        Ok(out.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!("GapGrid(cell={}, range={})", self.cell(), self.range())
    }
}
