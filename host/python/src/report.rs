//! The paper's experiment and the vehicle images.

use super::*;

/// `hwirl reproduce`: the report dict `report.json` holds. `config` is the text of a
/// configuration file (TOML, as `config.toml`), `sets` are `KEY=VALUE` overrides applied
/// after it, as `--config` and `--set` do.
#[pyfunction]
#[pyo3(signature = (out, config=None, sets=Vec::new(), key=None))]
pub(crate) fn reproduce(
    py: Python<'_>,
    out: PathBuf,
    config: Option<&str>,
    sets: Vec<String>,
    key: Option<PathBuf>,
) -> PyResult<Py<PyAny>> {
    let mut experiment = match config {
        Some(text) => parse_config(text, None).map_err(value_error)?,
        None => ExperimentConfig::default(),
    };
    for set in &sets {
        experiment = apply_set(&experiment, set).map_err(value_error)?;
    }
    let config = ReproduceConfig {
        experiment,
        out,
        key,
    };
    let report = py
        .detach(|| reproduce_report(&config, &|| {}))
        .map_err(value_error)?;
    to_python(py, &report)
}

/// A signed policy image (optionally with a reward section) as bytes.
#[pyfunction]
#[pyo3(signature = (policy, key_file, style, sequence, version, reward=None))]
pub(crate) fn export_image<'py>(
    py: Python<'py>,
    policy: PyReadonlyArray1<'py, i64>,
    key_file: PathBuf,
    style: &str,
    sequence: u32,
    version: &str,
    reward: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, PyBytes>> {
    let table = highway_policy(&policy)?;
    let key = read_signing_key(&key_file).map_err(value_error)?;
    let reward = reward.map(|r| r.as_array().to_vec());
    if let Some(r) = &reward {
        if r.len() != PAIRS {
            return Err(value_error(format!(
                "reward has {} entries, expected {PAIRS} (highway pairs)",
                r.len()
            )));
        }
        finite("reward", r)?;
    }
    let version = ImageVersion::parse(version).ok_or_else(|| {
        value_error(format!(
            "version `{version}` is not MAJOR[.MINOR[.REVISION]][+BUILD] in decimal"
        ))
    })?;
    let input = ExportInput {
        reward: reward.as_deref(),
        version,
        ..ExportInput::policy_only(&table, style, sequence)
    };
    let exported = build_image(&input, &key).map_err(value_error)?;
    Ok(PyBytes::new(py, &exported.bytes))
}

/// What an image holds, and whether it is valid (signed by `public_key_file` if given).
#[pyfunction]
#[pyo3(signature = (bytes, public_key_file=None))]
pub(crate) fn inspect(
    py: Python<'_>,
    bytes: &[u8],
    public_key_file: Option<PathBuf>,
) -> PyResult<Py<PyAny>> {
    let key = public_key_file
        .map(|p| read_public_key(&p))
        .transpose()
        .map_err(value_error)?;
    to_python(py, &inspect_image(bytes, key.as_ref()))
}
