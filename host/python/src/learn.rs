//! Every learner of the registry on any MDP, with array or PCA features.

use super::*;

/// A count setting: an integer in `0..=usize::MAX` (the learner's check sets the range).
fn count(key: &str, value: &Bound<'_, PyAny>) -> PyResult<usize> {
    Ok(integer(key, value, 0, usize::MAX as u64)? as usize)
}

/// Apply `key=value` settings to the section of the learner that reads them.
pub(crate) fn apply_settings(
    learner: &str,
    settings: Option<&Bound<'_, PyDict>>,
    out: &mut LearnerConfigs,
) -> PyResult<()> {
    let Some(settings) = settings else {
        return Ok(());
    };
    for (key, value) in settings.iter() {
        let key: String = key.extract()?;
        let known = match learner {
            "maxent" => {
                let mut m = out.get::<MaxEntConfig>();
                match key.as_str() {
                    "gradient_tolerance" => m.gradient_tolerance = real(&key, &value)?,
                    "max_iterations" => m.max_iterations = count(&key, &value)?,
                    "max_evaluations" => m.max_evaluations = count(&key, &value)?,
                    "memory" => m.memory = count(&key, &value)?,
                    "l2" => m.l2 = real(&key, &value)?,
                    "soft_vi_tolerance" => m.soft_vi_tolerance = real(&key, &value)?,
                    "occupancy_tolerance" => m.occupancy_tolerance = real(&key, &value)?,
                    "empirical_start" => m.empirical_start = boolean(&key, &value)?,
                    _ => {}
                }
                out.set(m).map_err(value_error)?;
                [
                    "gradient_tolerance",
                    "max_iterations",
                    "max_evaluations",
                    "memory",
                    "l2",
                    "soft_vi_tolerance",
                    "occupancy_tolerance",
                    "empirical_start",
                ]
                .as_slice()
            }
            "mwal" => {
                let mut m = out.get::<MwalConfig>();
                match key.as_str() {
                    "iterations" => m.iterations = count(&key, &value)?,
                    "beta" => {
                        m.beta = (!value.is_none()).then(|| real(&key, &value)).transpose()?
                    }
                    "vi_tolerance" => m.vi_tolerance = real(&key, &value)?,
                    "occupancy_tolerance" => m.occupancy_tolerance = real(&key, &value)?,
                    "empirical_start" => m.empirical_start = boolean(&key, &value)?,
                    _ => {}
                }
                out.set(m).map_err(value_error)?;
                [
                    "iterations",
                    "beta",
                    "vi_tolerance",
                    "occupancy_tolerance",
                    "empirical_start",
                ]
                .as_slice()
            }
            "deep-maxent" => {
                let mut m = out.get::<DeepMaxEntConfig>();
                match key.as_str() {
                    "hidden_layers" => m.hidden_layers = count(&key, &value)?,
                    "hidden_units" => m.hidden_units = count(&key, &value)?,
                    "learning_rate" => m.learning_rate = real(&key, &value)?,
                    "epochs" => m.epochs = count(&key, &value)?,
                    "skip" => m.skip = boolean(&key, &value)?,
                    "output_scale" => m.output_scale = real(&key, &value)?,
                    "l2" => m.l2 = real(&key, &value)?,
                    "l2_per_demonstration" => m.l2_per_demonstration = boolean(&key, &value)?,
                    "linear_l2" => m.linear_l2 = real(&key, &value)?,
                    "maxent_start" => m.maxent_start = boolean(&key, &value)?,
                    "empirical_start" => m.empirical_start = boolean(&key, &value)?,
                    "gap_tolerance" => m.gap_tolerance = real(&key, &value)?,
                    "gradient_tolerance" => m.gradient_tolerance = real(&key, &value)?,
                    "last_epoch" => m.last_epoch = boolean(&key, &value)?,
                    "seed" => m.seed = integer(&key, &value, 0, i64::MAX as u64)?,
                    "soft_vi_tolerance" => m.soft_vi_tolerance = real(&key, &value)?,
                    "occupancy_tolerance" => m.occupancy_tolerance = real(&key, &value)?,
                    _ => {}
                }
                out.set(m).map_err(value_error)?;
                [
                    "hidden_layers",
                    "hidden_units",
                    "learning_rate",
                    "epochs",
                    "skip",
                    "output_scale",
                    "l2",
                    "l2_per_demonstration",
                    "linear_l2",
                    "maxent_start",
                    "empirical_start",
                    "gap_tolerance",
                    "gradient_tolerance",
                    "last_epoch",
                    "seed",
                    "soft_vi_tolerance",
                    "occupancy_tolerance",
                ]
                .as_slice()
            }
            _ => {
                let mut m = out.get::<IrlConfig>();
                match key.as_str() {
                    "epsilon" => m.epsilon = real(&key, &value)?,
                    "max_iterations" => m.max_iterations = count(&key, &value)?,
                    "vi_tolerance" => m.vi_tolerance = real(&key, &value)?,
                    "occupancy_tolerance" => m.occupancy_tolerance = real(&key, &value)?,
                    "empirical_start" => m.empirical_start = boolean(&key, &value)?,
                    _ => {}
                }
                out.set(m).map_err(value_error)?;
                [
                    "epsilon",
                    "max_iterations",
                    "vi_tolerance",
                    "occupancy_tolerance",
                    "empirical_start",
                ]
                .as_slice()
            }
        };
        if !known.contains(&key.as_str()) {
            return Err(value_error(format!(
                "unknown setting `{key}` for learner {learner} (settings: {})",
                known.join(", ")
            )));
        }
    }
    Ok(())
}

/// Learn from demonstrations with a learner of the registry.
#[pyfunction]
#[pyo3(signature = (mdp, demos, gamma, learner, *, features=None, basis=None, importance=false, variance_share=None, seed=None, settings=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn learn<'py>(
    py: Python<'py>,
    mdp: &Mdp,
    demos: Vec<PyReadonlyArray2<'py, i64>>,
    gamma: &Bound<'py, PyAny>,
    learner: &str,
    features: Option<PyReadonlyArray2<'py, f64>>,
    basis: Option<Vec<PyReadonlyArray2<'py, i64>>>,
    importance: bool,
    variance_share: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let gamma = real("gamma", gamma)?;
    let variance_share = variance_share.map_or(Ok(PcaConfig::default().variance_share), |v| {
        real("variance_share", v)
    })?;
    let seed = seed.map_or(Ok(0), |s| integer("seed", s, 0, u64::MAX))?;
    check_gamma(gamma)?;
    let method = parse_learner(learner).map_err(value_error)?;
    let m = mdp.soft();
    let (ns, na) = (m.num_states(), m.num_actions());
    let pairs = ns * na;
    let demos = episodes("demos", &demos, ns, na)?;
    if demos.iter().all(Vec::is_empty) {
        return Err(value_error(
            "learn needs at least one non-empty demonstration",
        ));
    }
    let mut config = LearnerConfigs::default();
    apply_settings(method.name(), settings, &mut config)?;
    let (map, pca) = match (features, basis) {
        (Some(f), None) => {
            if importance {
                return Err(value_error(
                    "importance rates PCA features by their eigenvalues: use features=\"pca\" with basis demonstrations",
                ));
            }
            (dense_features(&f, pairs)?, None)
        }
        (None, Some(b)) => {
            let b = episodes("basis", &b, ns, na)?;
            let mut params = PcaConfig::default();
            params.variance_share = variance_share;
            let (map, pca) = py
                .detach(|| FeatureMap::from_basis(&b, na, pairs, gamma, &params, importance))
                .map_err(value_error)?;
            (map, Some(pca))
        }
        _ => {
            return Err(value_error(
                "give features as an array or features=\"pca\" with basis demonstrations",
            ));
        }
    };
    let zeta = empirical_zeta(demos.iter().map(|e| e.iter().copied()), na, pairs, gamma)
        .map_err(value_error)?;
    let mu_e = map.expectation(&zeta);
    let learned = py.detach(|| {
        let mut problem = Problem::new(m, &map, &mu_e, gamma)
            .with_demos(&demos)
            .with_seed(seed);
        if mdp.is_highway() {
            problem = problem.with_state_distance(&highway_index_distance);
        }
        method.learn(&problem, &config)
    });
    let learned = learned.map_err(value_error)?;
    let out = PyDict::new(py);
    let policy: Vec<i64> = learned.policy.iter().map(|&a| i64::from(a)).collect();
    out.set_item("policy", policy.into_pyarray(py))?;
    out.set_item("learner", method.name())?;
    out.set_item("reward", learned.reward(&map).map(|r| r.into_pyarray(py)))?;
    out.set_item("w", learned.w.clone().map(|w| w.into_pyarray(py)))?;
    out.set_item("mu_e", mu_e.into_pyarray(py))?;
    out.set_item("diagnostics", to_python(py, &learned.diagnostics)?)?;
    out.set_item("trace", to_python(py, &learned.trace)?)?;
    let k = map.k();
    let phi: Vec<f64> = (0..pairs).flat_map(|p| map.phi(p)).collect();
    let phi = numpy::ndarray::Array2::from_shape_vec((pairs, k), phi).map_err(value_error)?;
    out.set_item("features", phi.into_pyarray(py))?;
    if let Some(pca) = pca {
        out.set_item("d", pca.d())?;
        out.set_item("eigenvalues", pca.eigenvalues().to_vec().into_pyarray(py))?;
    }
    Ok(out)
}

/// The registry's learners: `(name, summary, learns_reward)`.
#[pyfunction]
pub(crate) fn learners() -> Vec<(&'static str, &'static str, bool)> {
    hwirl::learn::LEARNERS
        .iter()
        .map(|l| (l.name(), l.summary(), l.learns_reward()))
        .collect()
}
