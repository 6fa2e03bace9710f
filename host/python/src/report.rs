//! The paper's experiment and the vehicle images.

use super::*;

/// `hwirl reproduce`: the report dict `report.json` holds. `config` is a configuration
/// file (TOML, as `config.toml`), read as `--config` reads it (the bounded reader: a
/// regular file of at most 64 KiB); `sets` are `KEY=VALUE` overrides applied after it, as
/// `--set` does.
#[pyfunction]
#[pyo3(signature = (out, config=None, sets=Vec::new(), key=None))]
pub(crate) fn reproduce(
    py: Python<'_>,
    out: PathBuf,
    config: Option<PathBuf>,
    sets: Vec<String>,
    key: Option<PathBuf>,
) -> PyResult<Py<PyAny>> {
    let experiment = load_config(config.as_deref(), &sets).map_err(value_error)?;
    let config = ReproduceConfig::new(experiment, out);
    let config = match key {
        Some(key) => config.with_key(key),
        None => config,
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
    sequence: &Bound<'py, PyAny>,
    version: &str,
    reward: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, PyBytes>> {
    let sequence = integer("sequence", sequence, 0, u32::MAX.into())? as u32;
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
        reward: reward.as_deref().map(hwirl::image::RewardData::values),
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
