//! `hwirl train`: learn one driving style, from its built-in rule or from a recorded drive,
//! on the paper's abstract features, and hand the result to export.
//!
//! The abstract features are always those of the paper's experiment: the PCA basis of the
//! 17 non-test styles' demonstrations of the master seed. The expert is either a style
//! (demonstrated by its rule for 1200 steps, exactly as in `hwirl reproduce`) or one or
//! more recorded trajectories of one style (`hwirl play --record`, `hwirl drive --csv`).
//! A recording's zeta is its discounted, normalized visit frequency; with several, the
//! expert's zeta is the mean of theirs (each demonstration counts equally, whatever its
//! length) and every recording is one episode for the learners that read episodes.
//!
//! The learner is the configuration's (`--learner`, default projection); a learner that
//! learns no reward (behaviour cloning) trains a policy only, and `reward.csv` is then not
//! written.
//!
//! ```no_run
//! use hwirl::core::style::Style;
//! use hwirl::experiment::{ExperimentConfig, Expert, train};
//!
//! let trained = train(&ExperimentConfig::default(), &Expert::Style(Style::LM3), true).unwrap();
//! println!("similarity {:.1}%", 100.0 * trained.similarity.unwrap().similarity_all);
//! ```

use std::io;
use std::path::{Path, PathBuf};

use hwirl_core::style::Style;
use serde::Serialize;

use crate::demo::drive::{Step, episode_of};
use crate::eval::score::{Similarity, score, visit_weights};
use crate::experiment::{ExperimentConfig, basis, demonstrate, demonstrations, zeta_of};
use crate::features::map::FeatureMap;
use crate::features::pca::{Pca, PcaError};
use crate::image::export::{
    ExportError, ExportInput, Exported, FeatureMatrix, ProjectionData, RewardData, export_image,
    fingerprint_of,
};
use crate::image::{RewardQuantizationReport, check_reward_quantization, dequantized_reward};
use crate::learn::bc::highway_index_distance;
use crate::learn::{IrlConfig, LearnError, Learned, Problem, Trace};
use crate::policy::TabularPolicy;
use crate::seeds;
use crate::solve::SolveError;
use hwirl_core::image::{ImageError, SigningKey, ValidImage};
use hwirl_core::projection::{RewardForm, RewardOrigin};

/// Whom to learn from.
#[derive(Debug, Clone, PartialEq)]
pub enum Expert {
    /// A style, demonstrated by its rule (1200 steps, the experiment's traffic seed).
    Style(Style),
    /// Recorded trajectories of one style (at least one): the expert's zeta is the mean
    /// of their zetas. `style`, if given, is what the learned policy is scored against.
    Recording {
        /// The drives.
        trajectories: Vec<Vec<Step>>,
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
    /// The learner failed.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// A recording expert without any drive.
    #[error("no demonstration to learn from")]
    NoDemonstration,
    /// An exported image does not read back.
    #[error("the exported image does not read back: {0}")]
    ReadBack(ImageError),
    /// The run has no reward to compare an image's reward section with.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The reward section or the learned reward could not be solved.
    #[error("solving the image's reward section against the learned reward: {0}")]
    RewardCheck(SolveError),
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
    /// Number of demonstrations of the expert (1 for a style's rule).
    pub demonstrations: usize,
    /// The PCA basis.
    pub pca: Pca,
    /// The feature map used (scaled by `sqrt(ev)` with importance rating).
    pub features: FeatureMap,
    /// The expert's abstract feature expectation in the feature map's scale.
    pub mu_e: Vec<f64>,
    /// What the learner returned.
    pub learned: Learned,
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
    let mdp = config.mdp();
    let demos = demonstrations(config);
    let pca = basis(&demos, &config.pca, config.test_styles)?;
    let features = FeatureMap::from_pca(&pca, importance);
    let (zeta, index) = match expert {
        Expert::Style(style) => {
            let i = Style::ALL.iter().position(|s| s == style).unwrap_or(0);
            (demos[i].zeta.clone(), i)
        }
        Expert::Recording {
            trajectories,
            style,
        } => (
            mean_zeta(trajectories, config.gamma).ok_or(TrainError::NoDemonstration)?,
            style
                .and_then(|s| Style::ALL.iter().position(|&x| x == s))
                .unwrap_or(0),
        ),
    };
    let mu_e = features.expectation(&zeta);
    let episodes: Vec<Vec<(usize, usize)>> = match expert {
        Expert::Style(_) => vec![demos[index].episode()],
        Expert::Recording { trajectories, .. } => {
            trajectories.iter().map(|t| episode_of(t)).collect()
        }
    };
    let problem = Problem::new(&mdp, &features, &mu_e, config.gamma)
        .with_demos(&episodes)
        .with_state_distance(&highway_index_distance)
        .with_seed(seeds::initial_policy(config.seed, index));
    let learner = config.learner.get();
    let learned = learner.learn(&problem, &config.learn)?;
    let policy = learned.highway_policy(learner)?;
    let similarity = expert.style().map(|style| {
        let weights = visit_weights(&mdp, style, config.gamma);
        score(&policy, style, &weights)
    });
    Ok(Trained {
        config: config.clone(),
        style: expert.style(),
        importance,
        demonstrations: episodes.len(),
        pca,
        features,
        mu_e,
        learned,
        policy,
        similarity,
    })
}

/// The mean of the demonstrations' zetas ([`zeta_of`] each), or `None` for none.
pub fn mean_zeta(trajectories: &[Vec<Step>], gamma: f64) -> Option<Vec<f64>> {
    let mut zetas = trajectories.iter().map(|t| zeta_of(t, gamma));
    let mut sum = zetas.next()?;
    for z in zetas {
        sum.iter_mut().zip(&z).for_each(|(a, b)| *a += b);
    }
    let n = trajectories.len() as f64;
    sum.iter_mut().for_each(|z| *z /= n);
    Some(sum)
}

/// Demonstrate `style` once with the experiment's traffic seed (what [`train`] uses for
/// [`Expert::Style`]).
pub fn demonstration_of(style: Style, config: &ExperimentConfig) -> Vec<Step> {
    let i = Style::ALL.iter().position(|&s| s == style).unwrap_or(0);
    demonstrate(style, config, seeds::demonstration(config.seed, i)).trajectory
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
pub struct ExportConfig<'a> {
    /// Style name stored in the image.
    pub name: &'a str,
    /// Sequence number (the MCUboot security counter).
    pub sequence: u32,
    /// Image version (the MCUboot header's).
    pub version: hwirl_core::image::ImageVersion,
    /// Store the quantized projection.
    pub with_projection: bool,
    /// Store the quantized reward.
    pub with_reward: bool,
}

/// The one-line summary `hwirl export --train-style` prints; `check` is
/// [`Trained::reward_quantization`] of the image, when it has a reward section.
pub fn export_line(
    trained: &Trained,
    exported: &Exported,
    path: &Path,
    sequence: u32,
    check: Option<&RewardQuantizationReport>,
) -> String {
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
        let form = match trained.learned.w {
            Some(_) => "linear, phi . w",
            None => "a non-linear reward's table",
        };
        line.push_str(&format!(
            "; reward ({form}): int16, max error {:.2e} (bound {:.2e})",
            r.max_error, r.bound
        ));
    }
    if let Some(c) = check {
        line.push_str(&format!(
            " = {:.3}% of max|r|, optimal policy as the f64 reward's on {:.2}% of states",
            100.0 * c.relative_error,
            100.0 * c.policy_agreement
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
    /// Number of demonstrations (their zetas averaged).
    pub demonstrations: usize,
    /// Number of abstract features.
    pub d: usize,
    /// Similarity to the style, if one was given.
    pub similarity: Option<Similarity>,
    /// The learner.
    pub learner: &'static str,
    /// Index of the output iteration (closest to the expert in feature space).
    pub best_iteration: usize,
    /// Whether the learner reached its tolerance.
    pub converged: bool,
    /// The learner's final convergence measure (`t` for projection and max-margin).
    pub final_t: Option<f64>,
    /// The learned reward weights, where the learner learns a reward.
    pub w: Option<&'a [f64]>,
    /// The learner's record of the run (projection, max-margin: every iteration's `t`,
    /// distance, mu, w, sweeps).
    pub iterations: &'a Trace,
    /// The configuration.
    pub config: &'a ExperimentConfig,
}

impl Trained {
    /// The learned reward `r(s, a) = phi(s, a) . w` of the output policy (for the original
    /// variant `sum_i w_i phi_i`, with importance rating `sum_i w_i sqrt(ev_i) phi_i`), for
    /// a learner that learns a reward.
    pub fn reward(&self) -> Option<Vec<f64>> {
        self.learned.reward(&self.features)
    }

    /// The learned weights, or the error that the learner learns none: a non-linear reward
    /// ([`ExportError::NotLinear`]) or no reward at all ([`ExportError::NoReward`]).
    fn w(&self) -> Result<&[f64], ExportError> {
        let name = || self.config.learner.name().to_owned();
        match (&self.learned.w, &self.learned.table) {
            (Some(w), _) => Ok(w),
            (None, Some(_)) => Err(ExportError::NotLinear(name())),
            (None, None) => Err(ExportError::NoReward(name())),
        }
    }

    /// The reward an image's reward section holds: `phi . w` for a linear reward (as
    /// [`Trained::reward`]), the learned table for a non-linear one (deep-maxent).
    fn reward_section(&self) -> Result<Vec<f64>, ExportError> {
        self.reward()
            .ok_or_else(|| ExportError::NoReward(self.config.learner.name().to_owned()))
    }

    /// What the exported image's reward section does to the learned reward
    /// ([`check_reward_quantization`] of the section as `exported` holds it, on this run's
    /// highway at its discount and the best responses' tolerance); `None` for an image
    /// without a reward section.
    ///
    /// # Errors
    /// [`TrainError::ReadBack`] when `exported` is not a valid image,
    /// [`TrainError::Export`] when this run learned no reward, [`TrainError::RewardCheck`]
    /// when a reward does not solve on the run's highway.
    pub fn reward_quantization(
        &self,
        exported: &Exported,
    ) -> Result<Option<RewardQuantizationReport>, TrainError> {
        let image =
            ValidImage::validate_unauthenticated(&exported.bytes).map_err(TrainError::ReadBack)?;
        let Some(table) = image.contents().reward() else {
            return Ok(None);
        };
        let reward = self.reward_section()?;
        let vi_tolerance = self.config.learn.get::<IrlConfig>().vi_tolerance;
        check_reward_quantization(
            &self.config.mdp(),
            &reward,
            &dequantized_reward(&table),
            self.config.gamma,
            vi_tolerance,
        )
        .map(Some)
        .map_err(TrainError::RewardCheck)
    }

    /// The report of this run.
    pub fn report(&self) -> TrainReport<'_> {
        TrainReport {
            style: self.style.map(Style::name),
            importance: self.importance,
            demonstrations: self.demonstrations,
            d: self.pca.d(),
            similarity: self.similarity,
            learner: self.config.learner.name(),
            best_iteration: self.learned.diagnostics.best_iteration,
            converged: self.learned.diagnostics.converged,
            final_t: self.learned.diagnostics.final_t,
            w: self.learned.w.as_deref(),
            iterations: &self.learned.trace,
            config: &self.config,
        }
    }

    /// The projection section's values of this run (see [`projection_data`]).
    ///
    /// # Errors
    /// [`ExportError::NotLinear`] for a non-linear reward, [`ExportError::NoReward`] for a
    /// learner without a reward.
    pub fn projection_data(&self) -> Result<ProjectionData, ExportError> {
        Ok(projection_data(
            &self.pca,
            &self.features,
            &self.mu_e,
            self.w()?,
            self.importance,
            self.config.gamma,
        ))
    }

    /// The training fingerprint: SHA-256 of the configuration, the variant and the
    /// expert's zeta source, as JSON.
    ///
    /// # Errors
    /// [`ExportError::Fingerprint`] when the record does not serialize.
    pub fn fingerprint(&self, expert_tag: &str) -> Result<[u8; 32], ExportError> {
        fingerprint_of(&(
            self.config.fingerprint_record(),
            self.importance,
            expert_tag,
        ))
    }

    /// The export input for an image of this policy, borrowing `projection` and `reward`
    /// when wanted; the reward goes with the discount it was learned with (the
    /// configuration's `gamma`) and its form (the learner's
    /// [`Learner::linear_reward`](crate::learn::Learner::linear_reward)).
    pub fn export_input<'a>(
        &'a self,
        style: &'a str,
        sequence: u32,
        fingerprint: [u8; 32],
        projection: Option<&'a ProjectionData>,
        reward: Option<&'a [f64]>,
    ) -> ExportInput<'a> {
        ExportInput {
            policy: &self.policy,
            style,
            sequence,
            version: hwirl_core::image::ImageVersion::default(),
            fingerprint,
            projection,
            reward: reward.map(|values| RewardData::learned(values, self.reward_origin())),
            traffic: Some(self.config.traffic),
        }
    }

    /// How this run's reward was learned: the configuration's discount (rounded to the
    /// f32 an image stores) and whether the learner's reward is linear in the features.
    pub fn reward_origin(&self) -> RewardOrigin {
        let form = if self.config.learner.get().linear_reward() {
            RewardForm::Linear
        } else {
            RewardForm::NonLinear
        };
        RewardOrigin {
            discount: self.config.gamma as f32,
            form,
        }
    }

    /// Quantize, sign and write this policy as an image at `path` (atomically).
    pub fn export(
        &self,
        request: &ExportConfig<'_>,
        key: &SigningKey,
        path: &Path,
    ) -> Result<Exported, ExportError> {
        let projection = request
            .with_projection
            .then(|| self.projection_data())
            .transpose()?;
        let reward = request
            .with_reward
            .then(|| self.reward_section())
            .transpose()?;
        let tag = self.style.map_or("recording", Style::name);
        let input = ExportInput {
            version: request.version,
            ..self.export_input(
                request.name,
                request.sequence,
                self.fingerprint(tag)?,
                projection.as_ref(),
                reward.as_deref(),
            )
        };
        export_image(path, &input, key)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression (issue 23): the fingerprint of a record that does not serialize was the
    /// hash of an empty string (`unwrap_or_default`), so such an image would carry a
    /// fingerprint of nothing; it is an error, and a record that serializes hashes its JSON.
    #[test]
    fn a_fingerprint_record_that_does_not_serialize_is_an_error() {
        let not_json: std::collections::BTreeMap<(u8, u8), u8> = [((1, 2), 3)].into();
        let e = fingerprint_of(&not_json).unwrap_err();
        assert!(matches!(e, ExportError::Fingerprint(_)), "{e:?}");
        assert!(
            e.to_string()
                .starts_with("the training fingerprint's record does not serialize: "),
            "{e}"
        );
        let config = ExperimentConfig::default();
        let record = (config.fingerprint_record(), true, "LM3");
        let json = serde_json::to_vec(&record).unwrap();
        assert_eq!(
            fingerprint_of(&record).unwrap(),
            crate::image::fingerprint(&json)
        );
    }

    #[test]
    fn the_expert_zeta_of_several_drives_is_the_mean_of_theirs() {
        let config = ExperimentConfig::default();
        let a = demonstration_of(Style::LA, &config);
        let b = demonstration_of(Style::RA, &config);
        let mean = mean_zeta(&[a.clone(), b.clone()], config.gamma).unwrap();
        let (za, zb) = (zeta_of(&a, config.gamma), zeta_of(&b, config.gamma));
        for ((m, x), y) in mean.iter().zip(&za).zip(&zb) {
            assert!((m - (x + y) / 2.0).abs() < 1e-15);
        }
        assert!((mean.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(mean_zeta(std::slice::from_ref(&a), config.gamma), Some(za));
        assert_eq!(mean_zeta(&[], config.gamma), None);
    }
}
