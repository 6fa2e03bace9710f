//! `hwirl reproduce`: the paper's experiment over one or more seeds, and every file needed
//! to check it: `config.toml` (the configuration it ran with; `--config` reads it back),
//! `report.json` and `table2.csv` (computed by [`crate::experiment::table2`], written by
//! [`crate::report::table2`]), the
//! figures, the learned policies, one time-space strip per style and signed images of
//! every learned policy.

use std::io;
use std::path::{Path, PathBuf};

use crate::experiment::table2::{ImageReport, Report, run_seeds};
use crate::experiment::{ExperimentConfig, ExperimentError, SeedReport};
use crate::io::files::write_bytes_atomically;
use crate::policy::TabularPolicy;
#[cfg(feature = "plots")]
use crate::report::figures::{eigenvalue_figure, similarity_figure};
#[cfg(feature = "plots")]
use crate::report::strip::{RenderError, Strip, render_strip};
use crate::report::table2::table_csv;

/// What `hwirl reproduce` runs with.
///
/// The record may grow (it is `#[non_exhaustive]`): outside this crate, make one with
/// [`ReproduceConfig::new`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ReproduceConfig {
    /// The experiment: seeds `seed, seed + 1, ..., seed + seeds - 1` are run; its
    /// `output` says whether strips and images are written.
    pub experiment: ExperimentConfig,
    /// Output folder.
    pub out: PathBuf,
    /// The secret key that signs them; `None`: `<out>/keys/hwirl.key`, generated if missing.
    pub key: Option<PathBuf>,
}

impl ReproduceConfig {
    /// Run `experiment` and write its outputs into `out`, signing images with
    /// `<out>/keys/hwirl.key` (generated if missing).
    pub fn new(experiment: ExperimentConfig, out: impl Into<PathBuf>) -> ReproduceConfig {
        ReproduceConfig {
            experiment,
            out: out.into(),
            key: None,
        }
    }

    /// The same run, signing with the secret key at `key` instead.
    pub fn with_key(self, key: impl Into<PathBuf>) -> ReproduceConfig {
        ReproduceConfig {
            key: Some(key.into()),
            ..self
        }
    }
}

/// Why `hwirl reproduce` failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReproduceError {
    /// The experiment failed.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// Writing an output failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// A figure could not be drawn.
    #[cfg(feature = "plots")]
    #[error(transparent)]
    Draw(#[from] crate::report::chart::DrawError),
    /// The configuration did not serialize as `config.toml`.
    #[error(transparent)]
    ConfigToml(#[from] crate::config::ConfigTomlError),
    /// The report did not serialize as `report.json`.
    #[error("{0}")]
    Json(#[source] serde_json::Error),
    /// An image just exported does not validate against its own key.
    #[error("{file}: the exported image does not validate: {error}")]
    Validate {
        /// The image file, relative to the output folder.
        file: String,
        /// The core's error.
        error: hwirl_core::image::ImageError,
    },
    /// An image just exported has no reward section.
    #[error("{file}: no reward section")]
    NoRewardSection {
        /// The image file, relative to the output folder.
        file: String,
    },
    /// Solving an image's reward (the learned one, or its dequantized table) failed.
    #[error("{file}: solving its reward: {error}")]
    SolveReward {
        /// The image file, relative to the output folder.
        file: String,
        /// The solver's error.
        error: crate::solve::SolveError,
    },
    /// A strip could not be written.
    #[cfg(feature = "plots")]
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The signing key could not be made or read.
    #[error(transparent)]
    Key(#[from] crate::image::keys::KeyError),
    /// The signing key file is bad.
    #[error(transparent)]
    KeyFile(#[from] crate::io::files::InputError),
    /// An image could not be exported.
    #[error("image of {style}: {error}")]
    Export {
        /// Which image.
        style: String,
        /// The error.
        error: crate::image::export::ExportError,
    },
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), ReproduceError> {
    write_bytes_atomically(path, bytes).map_err(|source| ReproduceError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Run the experiment and write every output into `config.out`; `progress` is called
/// once per learned (style, variant, seed). Returns the report.
///
/// # Errors
/// [`ReproduceError`] when a seed fails, an image cannot be exported or an output cannot
/// be written.
pub fn reproduce(
    config: &ReproduceConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Report, ReproduceError> {
    let (mut report, results) = run_seeds(&config.experiment, progress)?;
    // A learner without a linear reward has no weights for a reward or projection section
    // to export; its policies are in policies/ (and `hwirl export --policy` packs one).
    if config.experiment.output.images && config.experiment.learner.get().linear_reward() {
        report.images = export_images(config, &results[0])?;
    }
    write_outputs(config, &report, &results[0])?;
    Ok(report)
}

/// Export a signed image (policy, projection, reward) of both variants of every style,
/// and measure, per image, how many states keep their action when value iteration runs
/// on the image's dequantized reward instead of the float one.
fn export_images(
    config: &ReproduceConfig,
    first: &SeedReport,
) -> Result<Vec<ImageReport>, ReproduceError> {
    use hwirl_core::image::ValidImage;
    use rayon::prelude::*;

    let key_path = match &config.key {
        Some(path) => path.clone(),
        None => {
            let dir = config.out.join("keys");
            let path = dir.join(crate::image::keys::SECRET_KEY_FILE);
            if !path.exists() {
                crate::image::keys::keygen(&dir)?;
            }
            path
        }
    };
    let key = crate::image::keys::read_signing_key(&key_path)?;
    let mdp = first.config.mdp();
    let gamma = first.config.gamma;
    let vi_tolerance = first
        .config
        .learn
        .get::<crate::learn::IrlConfig>()
        .vi_tolerance;
    let jobs: Vec<(usize, usize)> = (0..first.styles.len())
        .flat_map(|i| [(i, 0), (i, 1)])
        .collect();
    jobs.par_iter()
        .map(|&(i, v)| {
            let s = &first.styles[i];
            let learned = if v == 0 { &s.original } else { &s.modified };
            let variant = if v == 0 { "original" } else { "modified" };
            let features = &first.features[v];
            let name = s.style.name();
            let w = learned
                .learned
                .w
                .as_deref()
                .ok_or_else(|| ReproduceError::Export {
                    style: format!("{name} {variant}"),
                    error: crate::image::export::ExportError::NoReward(
                        first.config.learner.name().to_owned(),
                    ),
                })?;
            let reward = features.reward(w);
            let projection = crate::experiment::projection_data(
                &first.pca,
                features,
                &learned.mu_e,
                w,
                v == 1,
                gamma,
            );
            let file = format!("images/{name}-{variant}.hwi");
            let tag = serde_json::to_string(&(first.config.fingerprint_record(), variant, name))
                .unwrap_or_default();
            let input = crate::image::export::ExportInput {
                policy: &learned.policy,
                style: name,
                sequence: 1,
                version: hwirl_core::image::ImageVersion::default(),
                fingerprint: crate::image::export::fingerprint(tag.as_bytes()),
                projection: Some(&projection),
                // The reward is `phi . w` (only a linear learner's images are
                // exported), learned at the run's discount.
                reward: Some(crate::image::RewardData::learned(
                    &reward,
                    hwirl_core::projection::RewardOrigin {
                        discount: gamma as f32,
                        form: hwirl_core::projection::RewardForm::Linear,
                    },
                )),
                traffic: Some(first.config.traffic),
            };
            let err = |error| ReproduceError::Export {
                style: format!("{name} {variant}"),
                error,
            };
            let exported =
                crate::image::export::export_image(&config.out.join(&file), &input, &key)
                    .map_err(err)?;
            let image =
                ValidImage::validate(&exported.bytes, &key.verifying_key()).map_err(|error| {
                    ReproduceError::Validate {
                        file: file.clone(),
                        error,
                    }
                })?;
            let table = image
                .reward()
                .ok_or_else(|| ReproduceError::NoRewardSection { file: file.clone() })?;
            let check = crate::image::check_reward_quantization(
                &mdp,
                &reward,
                &crate::image::dequantized_reward(&table),
                gamma,
                vi_tolerance,
            )
            .map_err(|error| ReproduceError::SolveReward {
                file: file.clone(),
                error,
            })?;
            Ok(ImageReport {
                file,
                style: name.to_owned(),
                variant,
                bytes: exported.bytes.len(),
                reward_max_error: check.max_error,
                policy_agreement: check.policy_agreement,
            })
        })
        .collect()
}

/// Write config.toml, table2.csv, report.json, the figures, the policies and the strips.
fn write_outputs(
    config: &ReproduceConfig,
    report: &Report,
    first: &SeedReport,
) -> Result<(), ReproduceError> {
    let out = &config.out;
    write(
        &out.join(crate::config::CONFIG_FILE),
        crate::config::config_toml(&config.experiment)?.as_bytes(),
    )?;
    write(&out.join("table2.csv"), table_csv(report).as_bytes())?;
    let json = serde_json::to_string_pretty(report).map_err(ReproduceError::Json)?;
    write(&out.join("report.json"), json.as_bytes())?;
    #[cfg(feature = "plots")]
    {
        write(
            &out.join("fig2-eigenvalues.svg"),
            eigenvalue_figure(report)?.as_bytes(),
        )?;
        write(
            &out.join("fig3-similarity.svg"),
            similarity_figure(report)?.as_bytes(),
        )?;
    }
    let policies = out.join("policies");
    for s in &first.styles {
        let name = s.style.name();
        let save = |suffix: &str, p: &TabularPolicy| {
            let path = policies.join(format!("{name}-{suffix}.csv"));
            p.write_csv(&path)
                .map_err(|source| ReproduceError::Write { path, source })
        };
        save("original", &s.original.policy)?;
        save("modified", &s.modified.policy)?;
        save("style", &TabularPolicy::from_policy(&s.style))?;
    }
    #[cfg(feature = "plots")]
    if config.experiment.output.strips {
        write_strips(&out.join("strips"), first)?;
    }
    Ok(())
}

/// One time-space strip per style: its demonstration above the learned (modified) policy
/// on the demonstration's own traffic.
#[cfg(feature = "plots")]
fn write_strips(dir: &Path, first: &SeedReport) -> Result<(), ReproduceError> {
    use crate::demo::drive::drive;
    use crate::seeds;

    for (i, (s, demo)) in first.styles.iter().zip(&first.demos).enumerate() {
        let name = s.style.name();
        let learned = drive(
            &s.modified.policy,
            &first.config.drive_config(
                first.config.demo_steps,
                seeds::demonstration(first.config.seed, i),
            ),
        );
        let label = format!("{name} learned (modified)");
        render_strip(
            Strip::new(name, &demo.trajectory),
            Some(Strip::new(&label, &learned.trajectory)),
            &dir.join(format!("{name}.svg")),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The checks of the exported images are typed, naming the file, with the messages
    /// `hwirl reproduce` prints.
    #[test]
    fn image_check_errors_name_the_file() {
        let file = "images/LN-original.hwi".to_owned();
        let e = ReproduceError::Validate {
            file: file.clone(),
            error: hwirl_core::image::ImageError::Hash,
        };
        assert_eq!(
            e.to_string(),
            "images/LN-original.hwi: the exported image does not validate: SHA-256 mismatch: \
             the image is damaged"
        );
        let e = ReproduceError::NoRewardSection { file: file.clone() };
        assert_eq!(e.to_string(), "images/LN-original.hwi: no reward section");
        let e = ReproduceError::SolveReward {
            file,
            error: crate::solve::SolveError::Gamma(1.0),
        };
        assert!(
            e.to_string()
                .starts_with("images/LN-original.hwi: solving its reward: "),
            "{e}"
        );
    }
}
