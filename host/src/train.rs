//! `hwirl train`: learn one driving style, from its built-in rule or from a recorded drive,
//! on the paper's abstract features, and hand the result to export.
//!
//! The abstract features are always those of the paper's experiment: the PCA basis of the
//! 17 non-test styles' demonstrations of the master seed. The expert is either a style
//! (demonstrated by its rule for 1200 steps, exactly as in `hwirl reproduce`) or a
//! recorded trajectory (`hwirl play --record`, `hwirl drive --csv`), whose zeta is its
//! discounted, normalized visit frequency.
//!
//! ```no_run
//! use hwirl::experiment::ExperimentConfig;
//! use hwirl::train::{Expert, train};
//! use hwirl::core::style::Style;
//!
//! let trained = train(&ExperimentConfig::default(), &Expert::Style(Style::LM3), true).unwrap();
//! println!("similarity {:.1}%", 100.0 * trained.similarity.unwrap().similarity_all);
//! ```

use std::io;
use std::path::{Path, PathBuf};

use hwirl_core::highway::{ACTIONS, Action};
use hwirl_core::style::Style;
use serde::Serialize;

use crate::drive::Step;
use crate::experiment::{
    ExperimentConfig, basis, demonstrate, demonstrations, derived_seed, visit_weights, zeta_of,
};
use crate::export::{
    ExportError, ExportInput, Exported, FeatureMatrix, ProjectionData, export_image, fingerprint,
};
use crate::features::FeatureMap;
use crate::files::write_bytes_atomically;
use crate::irl::{IrlConfig, IrlError, IrlIteration, IrlResult, irl};
use crate::mdp::HighwayMdp;
use crate::mdp_folder::{write_policy, write_reward};
use crate::pca::{Pca, PcaError};
use crate::policy::TabularPolicy;
use crate::reproduce::Similarity;
use hwirl_core::image::SigningKey;

/// Whom to learn from.
#[derive(Debug, Clone, PartialEq)]
pub enum Expert {
    /// A style, demonstrated by its rule (1200 steps, the experiment's traffic seed).
    Style(Style),
    /// A recorded trajectory; `style`, if given, is what the learned policy is scored
    /// against.
    Recording {
        /// The drive.
        trajectory: Vec<Step>,
        /// The style it is meant to show, if any.
        style: Option<Style>,
    },
}

impl Expert {
    /// The style to score against, if any.
    pub fn style(&self) -> Option<Style> {
        match self {
            Expert::Style(s) => Some(*s),
            Expert::Recording { style, .. } => *style,
        }
    }
}

/// Why training failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The PCA failed.
    #[error("PCA: {0}")]
    Pca(#[from] PcaError),
    /// IRL failed.
    #[error("IRL: {0}")]
    Irl(#[from] IrlError),
    /// Writing an output failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
}

/// A trained policy with everything export needs.
#[derive(Debug, Clone)]
pub struct Trained {
    /// What the run used.
    pub config: ExperimentConfig,
    /// The style scored against, if any.
    pub style: Option<Style>,
    /// With importance rating.
    pub importance: bool,
    /// The PCA basis.
    pub pca: Pca,
    /// The feature map used (scaled by `sqrt(ev)` with importance rating).
    pub features: FeatureMap,
    /// The expert's abstract feature expectation in the feature map's scale.
    pub mu_e: Vec<f64>,
    /// The IRL run.
    pub run: IrlResult,
    /// The learned policy.
    pub policy: TabularPolicy,
    /// Similarity to the style, if one was given.
    pub similarity: Option<Similarity>,
}

/// Train one policy. The PCA basis comes from `config`'s seed.
pub fn train(
    config: &ExperimentConfig,
    expert: &Expert,
    importance: bool,
) -> Result<Trained, TrainError> {
    let mdp = HighwayMdp::new(config.traffic);
    let demos = demonstrations(config);
    let pca = basis(&demos, &config.pca)?;
    let features = FeatureMap::from_pca(&pca, importance);
    let (zeta, index) = match expert {
        Expert::Style(style) => {
            let i = Style::ALL.iter().position(|s| s == style).unwrap_or(0);
            (demos[i].zeta.clone(), i)
        }
        Expert::Recording { trajectory, style } => (
            zeta_of(trajectory, config.irl.gamma),
            style
                .and_then(|s| Style::ALL.iter().position(|&x| x == s))
                .unwrap_or(0),
        ),
    };
    let mu_e = features.expectation(&zeta);
    let irl_config = IrlConfig {
        seed: derived_seed(config.seed, 1000 + index as u64),
        ..config.irl
    };
    let run = irl(&mdp, &features, &mu_e, &irl_config)?;
    let actions: Vec<Action> = run
        .policy()
        .iter()
        .filter_map(|&a| Action::from_index(a))
        .collect();
    let policy = TabularPolicy::from_actions(actions).expect("IRL returns one action per state");
    let similarity = expert.style().map(|style| {
        let truth = TabularPolicy::from_policy(&style);
        let weights = visit_weights(&mdp, style, config.irl.gamma);
        Similarity {
            similarity_all: policy.similarity(&truth),
            similarity_visited: policy.weighted_similarity(&truth, &weights),
        }
    });
    Ok(Trained {
        config: *config,
        style: expert.style(),
        importance,
        pca,
        features,
        mu_e,
        run,
        policy,
        similarity,
    })
}

/// Demonstrate `style` once with the experiment's traffic seed (what [`train`] uses for
/// [`Expert::Style`]).
pub fn demonstration_of(style: Style, config: &ExperimentConfig) -> Vec<Step> {
    let i = Style::ALL.iter().position(|&s| s == style).unwrap_or(0);
    demonstrate(style, config, derived_seed(config.seed, i as u64)).trajectory
}

/// The projection section's values: the unscaled eigenvectors (sparse), the eigenvalues,
/// `mu_E` and the centring term in unscaled units, and the weights `w` learned on
/// `features` (scaled by `sqrt(ev)` when `importance`).
pub fn projection_data(
    pca: &Pca,
    features: &FeatureMap,
    mu_e: &[f64],
    w: &[f64],
    importance: bool,
    gamma: f64,
) -> ProjectionData {
    let d = pca.d();
    let plain = FeatureMap::from_pca(pca, false);
    let pairs: Vec<usize> = plain.rows().iter().map(|&p| p as usize).collect();
    let values: Vec<f64> = pairs.iter().flat_map(|&p| plain.phi(p)).collect();
    let mu_e = mu_e
        .iter()
        .zip(features.scales())
        .map(|(x, s)| x / s)
        .collect();
    let centre = plain
        .expectation(&vec![0.0; plain.pairs()])
        .iter()
        .map(|x| -x)
        .collect();
    ProjectionData {
        d,
        e: FeatureMatrix::Sparse { pairs, values },
        ev: pca.kept_eigenvalues().to_vec(),
        mu_e,
        centre,
        w: if w.is_empty() {
            vec![0.0; d]
        } else {
            w.to_vec()
        },
        importance,
        gamma,
    }
}

/// What goes into an exported image besides the policy.
#[derive(Debug, Clone, Copy)]
pub struct ExportRequest<'a> {
    /// Style name stored in the image.
    pub name: &'a str,
    /// Sequence number.
    pub sequence: u64,
    /// Store the quantized projection.
    pub with_projection: bool,
    /// Store the quantized reward.
    pub with_reward: bool,
}

/// The one-line summary `hwirl export --train-style` prints.
pub fn export_line(trained: &Trained, exported: &Exported, path: &Path, sequence: u64) -> String {
    let q = &exported.quantization;
    let worst = q
        .features
        .iter()
        .map(|f| f.max_error / f.bound.max(f64::MIN_POSITIVE))
        .fold(0.0f64, f64::max);
    let mut line = format!(
        "wrote {}: {} bytes, sequence {sequence}, trained {} (d = {}",
        path.display(),
        exported.bytes.len(),
        trained.style.map_or("?", Style::name),
        trained.pca.d()
    );
    if let Some(sim) = trained.similarity {
        line.push_str(&format!(", similarity {:.1}%", 100.0 * sim.similarity_all));
    }
    line.push(')');
    if !q.features.is_empty() {
        line.push_str(&format!(
            "; projection: worst int8 error {:.0}% of its bound (scale/2)",
            100.0 * worst
        ));
    }
    if let Some(r) = &q.reward {
        line.push_str(&format!(
            "; reward: max error {:.2e} (bound {:.2e})",
            r.max_error, r.bound
        ));
    }
    line
}

/// What `report.json` of `hwirl train` holds.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport<'a> {
    /// The style scored against, if any.
    pub style: Option<&'a str>,
    /// With importance rating.
    pub importance: bool,
    /// Number of abstract features.
    pub d: usize,
    /// Similarity to the style, if one was given.
    pub similarity: Option<Similarity>,
    /// Index of the output iteration (closest to the expert in feature space).
    pub best_iteration: usize,
    /// Whether IRL reached its tolerance.
    pub converged: bool,
    /// Final `t`.
    pub final_t: f64,
    /// Every iteration (`t`, distance, mu, w, sweeps).
    pub iterations: &'a [IrlIteration],
    /// The configuration.
    pub config: &'a ExperimentConfig,
}

impl Trained {
    /// The learned reward `r(s, a) = phi(s, a) . w` of the output policy (for the original
    /// variant `sum_i w_i phi_i`, with importance rating `sum_i w_i sqrt(ev_i) phi_i`).
    pub fn reward(&self) -> Vec<f64> {
        self.features.reward(&self.run.best_iteration().w)
    }

    /// The report of this run.
    pub fn report(&self) -> TrainReport<'_> {
        TrainReport {
            style: self.style.map(Style::name),
            importance: self.importance,
            d: self.pca.d(),
            similarity: self.similarity,
            best_iteration: self.run.best,
            converged: self.run.converged,
            final_t: self.run.final_t(),
            iterations: &self.run.iterations,
            config: &self.config,
        }
    }

    /// The projection section's values of this run (see [`projection_data`]).
    pub fn projection_data(&self) -> ProjectionData {
        projection_data(
            &self.pca,
            &self.features,
            &self.mu_e,
            &self.run.best_iteration().w,
            self.importance,
            self.config.irl.gamma,
        )
    }

    /// The training fingerprint: SHA-256 of the configuration, the variant and the
    /// expert's zeta source.
    pub fn fingerprint(&self, expert_tag: &str) -> [u8; 32] {
        let text =
            serde_json::to_string(&(&self.config, self.importance, expert_tag)).unwrap_or_default();
        fingerprint(text.as_bytes())
    }

    /// The export input for an image of this policy, borrowing `projection` and `reward`
    /// when wanted.
    pub fn export_input<'a>(
        &'a self,
        style: &'a str,
        sequence: u64,
        fingerprint: [u8; 32],
        projection: Option<&'a ProjectionData>,
        reward: Option<&'a [f64]>,
    ) -> ExportInput<'a> {
        ExportInput {
            policy: &self.policy,
            style,
            sequence,
            fingerprint,
            projection,
            reward,
        }
    }

    /// Quantize, sign and write this policy as an image at `path` (atomically).
    pub fn export(
        &self,
        request: &ExportRequest<'_>,
        key: &SigningKey,
        path: &Path,
    ) -> Result<Exported, ExportError> {
        let projection = request.with_projection.then(|| self.projection_data());
        let reward = request.with_reward.then(|| self.reward());
        let tag = self.style.map_or("recording", Style::name);
        let input = self.export_input(
            request.name,
            request.sequence,
            self.fingerprint(tag),
            projection.as_ref(),
            reward.as_deref(),
        );
        export_image(path, &input, key)
    }

    /// Write `policy.csv`, `reward.csv` and `report.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), TrainError> {
        let err = |path: PathBuf| move |source| TrainError::Write { path, source };
        let policy: Vec<u8> = self.policy.actions().iter().map(|a| a.index()).collect();
        let p = dir.join("policy.csv");
        write_policy(&p, &policy).map_err(err(p.clone()))?;
        let r = dir.join("reward.csv");
        write_reward(&r, &self.reward(), ACTIONS).map_err(err(r.clone()))?;
        let j = dir.join("report.json");
        let json = serde_json::to_string_pretty(&self.report()).unwrap_or_default();
        write_bytes_atomically(&j, json.as_bytes()).map_err(err(j.clone()))?;
        Ok(())
    }
}
