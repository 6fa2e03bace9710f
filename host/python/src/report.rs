//! The paper's experiment and the vehicle images.

use super::*;

/// `hwirl reproduce`: the report dict `report.json` holds.
#[pyfunction]
#[pyo3(signature = (out, seed, seeds, learner, noise, strips, images, key=None, demo_steps=None, eval_steps=None, gamma=None, variance_share=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn reproduce(
    py: Python<'_>,
    out: PathBuf,
    seed: u64,
    seeds: usize,
    learner: &str,
    noise: f64,
    strips: bool,
    images: bool,
    key: Option<PathBuf>,
    demo_steps: Option<u32>,
    eval_steps: Option<u32>,
    gamma: Option<f64>,
    variance_share: Option<f64>,
) -> PyResult<Py<PyAny>> {
    let defaults = ExperimentConfig::default();
    let gamma = gamma.unwrap_or(defaults.gamma);
    check_gamma(gamma)?;
    if !(0.0..=1.0).contains(&noise) {
        return Err(value_error(format!("noise must be in [0, 1], got {noise}")));
    }
    let config = ReproduceConfig {
        seeds,
        experiment: ExperimentConfig {
            seed,
            gamma,
            demo_steps: demo_steps.unwrap_or(defaults.demo_steps),
            eval_steps: eval_steps.unwrap_or(defaults.eval_steps),
            demo_noise: noise,
            pca: PcaParams {
                variance_share: variance_share.unwrap_or(defaults.pca.variance_share),
            },
            learner: LearnerRef(parse_learner(learner).map_err(value_error)?),
            ..defaults
        },
        out,
        strips,
        images,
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
