//! `hwirl irl` on an MDP folder: the folder's own features or the paper's abstract
//! features of the basis episodes (PCA, optionally importance-rated).

use super::*;

/// The features `hwirl irl` learns on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FolderFeatures {
    /// The folder's own `features.csv`.
    #[default]
    Folder,
    /// The paper's abstract features: the PCA of the basis episodes' zetas on this MDP
    /// ([`FeatureMap::from_basis`]), exactly as `reproduce` builds them on the highway.
    Pca,
}

impl FolderFeatures {
    /// Every choice, in the order of the names in help texts.
    pub const ALL: [FolderFeatures; 2] = [FolderFeatures::Folder, FolderFeatures::Pca];

    /// The name: `folder` or `pca`.
    pub fn name(self) -> &'static str {
        match self {
            FolderFeatures::Folder => "folder",
            FolderFeatures::Pca => "pca",
        }
    }
}

impl std::fmt::Display for FolderFeatures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FolderFeatures {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        FolderFeatures::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| format!("unknown features {s:?} (expected folder or pca)"))
    }
}

/// What `hwirl irl` runs with.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub struct IrlFolderConfig {
    /// The learner (default: projection).
    pub learner: LearnerRef,
    /// Discount factor in [0, 1). Default 0.999.
    pub gamma: f64,
    /// Seed of the learner's random draws (the projection method's initial policy).
    pub seed: u64,
    /// Which features: the folder's own (default) or the PCA of basis episodes.
    pub features: FolderFeatures,
    /// With [`FolderFeatures::Pca`]: scale each abstract feature by the square root of its
    /// eigenvalue (the paper's importance rating). Default off.
    pub importance: bool,
    /// With [`FolderFeatures::Pca`]: the PCA's parameters (the paper's 99.9% share).
    pub pca: PcaConfig,
    /// Every learner's settings.
    pub learn: LearnerConfigs,
}

impl Default for IrlFolderConfig {
    fn default() -> Self {
        IrlFolderConfig {
            learner: LearnerRef::default(),
            gamma: 0.999,
            seed: 0,
            features: FolderFeatures::Folder,
            importance: false,
            pca: PcaConfig::default(),
            learn: LearnerConfigs::default(),
        }
    }
}

/// The files `hwirl irl` learns from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IrlFolderInput {
    /// The MDP folder.
    pub mdp: PathBuf,
    /// The expert's demonstrations (`episode,t,state,action`), one or more files whose
    /// episodes are pooled.
    pub demos: Vec<PathBuf>,
    /// With [`FolderFeatures::Pca`]: the basis demonstrations, every episode one sample
    /// of the PCA (empty: the expert's episodes).
    pub basis: Vec<PathBuf>,
}

/// The features of an `hwirl irl` run, in `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureReport {
    /// `folder` or `pca`.
    pub source: FolderFeatures,
    /// Number of features (`d` for the PCA).
    pub k: usize,
    /// With the importance rating (PCA only).
    pub importance: bool,
    /// Episodes of the PCA basis (PCA only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub basis_episodes: Option<usize>,
    /// Every eigenvalue of the PCA, largest first (PCA only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eigenvalues: Option<Vec<f64>>,
}

/// `report.json` of `hwirl irl`.
#[derive(Debug, Clone, Serialize)]
pub struct IrlFolderReport {
    /// The settings.
    pub config: IrlFolderConfig,
    /// The features learned on.
    pub features: FeatureReport,
    /// Episodes and steps of the demonstrations.
    pub episodes: usize,
    /// Total steps.
    pub steps: usize,
    /// The expert's feature expectation.
    pub mu_e: Vec<f64>,
    /// Iterations run (after the initial policy).
    pub iterations: usize,
    /// The learner's final convergence measure (`t` for projection and max-margin).
    pub final_t: Option<f64>,
    /// The output iteration (closest to the expert in feature space).
    pub best_iteration: usize,
    /// Whether the learner reached its tolerance.
    pub converged: bool,
    /// Iterations whose best response or occupancy stopped at its cap
    /// ([`crate::learn::BEST_RESPONSE_MAX_SWEEPS`], [`crate::learn::OCCUPANCY_MAX_STEPS`]) before its
    /// tolerance ([`crate::learn::Diagnostics::capped`]); written only when not 0.
    #[serde(skip_serializing_if = "crate::learn::is_zero")]
    pub capped: usize,
    /// The learned reward weights, where the learner learns a linear reward.
    pub w: Option<Vec<f64>>,
    /// The learner's record of every iteration.
    pub history: Trace,
}

/// Learn from the demonstrations of `inputs` on their MDP folder, on the folder's own
/// features or (with [`FolderFeatures::Pca`]) on the abstract features of the basis
/// episodes, with or without the importance rating; writes `policy.csv`, `reward.csv`
/// (for a learner that learns a reward) and `report.json` into `out`.
///
/// # Errors
/// [`GenericError`] for a bad input file, a folder without features (for
/// [`FolderFeatures::Folder`]), a bad setting, a failed PCA or learner, or an output that
/// cannot be written.
pub fn irl_folder(
    inputs: &IrlFolderInput,
    config: &IrlFolderConfig,
    out: &Path,
) -> Result<IrlFolderReport, GenericError> {
    check_gamma(config.gamma)?;
    let folder_features = config.features == FolderFeatures::Folder;
    if folder_features && config.importance {
        return Err(GenericError::ImportanceNeedsPca);
    }
    if folder_features && !inputs.basis.is_empty() {
        return Err(GenericError::BasisNeedsPca);
    }
    if inputs.demos.is_empty() {
        return Err(GenericError::NoDemos);
    }
    let dir = &inputs.mdp;
    let mut input_paths = inputs_of(&MdpSource::Folder(dir.to_path_buf()));
    input_paths.extend(inputs.demos.iter().chain(&inputs.basis).cloned());
    let set = OutputSet::begin(
        out,
        &input_paths.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let folder = read_folder(dir)?;
    let mdp = folder.mdp;
    let read_episodes = |files: &[PathBuf]| -> Result<Vec<Vec<(usize, usize)>>, GenericError> {
        let mut all = Vec::new();
        for f in files {
            all.extend(read_demonstrations(
                &CsvFile::read(f)?,
                mdp.num_states(),
                mdp.num_actions(),
            )?);
        }
        Ok(all)
    };
    let episodes = read_episodes(&inputs.demos)?;
    let (features, feature_report) = if folder_features {
        let features = folder
            .features
            .ok_or_else(|| GenericError::NoFeatures(dir.to_path_buf()))?;
        let report = FeatureReport {
            source: FolderFeatures::Folder,
            k: features.k(),
            importance: false,
            basis_episodes: None,
            eigenvalues: None,
        };
        (features, report)
    } else {
        let basis = if inputs.basis.is_empty() {
            episodes.clone()
        } else {
            read_episodes(&inputs.basis)?
        };
        let (features, pca) = FeatureMap::from_basis(
            &basis,
            mdp.num_actions(),
            mdp.num_pairs(),
            config.gamma,
            &config.pca,
            config.importance,
        )
        .map_err(|error| GenericError::Pca {
            episodes: basis.len(),
            error,
        })?;
        let report = FeatureReport {
            source: FolderFeatures::Pca,
            k: features.k(),
            importance: config.importance,
            basis_episodes: Some(basis.len()),
            eigenvalues: Some(pca.eigenvalues().to_vec()),
        };
        (features, report)
    };
    let steps = episodes.iter().map(Vec::len).sum();
    let zeta = empirical_zeta(
        episodes.iter().map(|e| e.iter().copied()),
        mdp.num_actions(),
        mdp.num_pairs(),
        config.gamma,
    )?;
    let mu_e = features.expectation(&zeta);
    let problem = Problem::new(&mdp, &features, &mu_e, config.gamma)
        .with_demos(&episodes)
        .with_seed(config.seed);
    let learned = config.learner.get().learn(&problem, &config.learn)?;
    let out = set.dir();
    let p = out.join("policy.csv");
    write_policy(&p, &learned.policy).map_err(write_err(&p))?;
    // The random initial policy of the projection method has no weights: its reward is 0.
    // A non-linear reward (deep-maxent) is its table.
    let reward = match &learned.w {
        Some(w) if w.is_empty() => Some(vec![0.0; features.pairs()]),
        _ => learned.reward(&features),
    };
    if let Some(reward) = &reward {
        let r = out.join("reward.csv");
        write_reward(&r, reward, mdp.num_actions()).map_err(write_err(&r))?;
    }
    let d = &learned.diagnostics;
    let report = IrlFolderReport {
        config: config.clone(),
        features: feature_report,
        episodes: episodes.len(),
        steps,
        mu_e,
        iterations: d.iterations,
        final_t: d.final_t,
        best_iteration: d.best_iteration,
        converged: d.converged,
        capped: d.capped,
        w: learned.w.as_ref().map(|w| {
            if w.is_empty() {
                vec![0.0; features.k()]
            } else {
                w.clone()
            }
        }),
        history: learned.trace,
    };
    write_json(&out.join("report.json"), &report)?;
    set.commit(&["report.json"])?;
    Ok(report)
}
