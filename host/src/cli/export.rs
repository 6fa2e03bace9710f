//! Signed policy images (`hwirl export`).

use crate::experiment::{Expert, train};

use super::prelude::*;
use crate::core::image::ImageVersion;

/// Parse an image version (imgtool's `--version` syntax).
fn parse_version(text: &str) -> Result<ImageVersion, String> {
    ImageVersion::parse(text).ok_or_else(|| {
        format!(
            "expected MAJOR[.MINOR[.REVISION]][+BUILD] in decimal, e.g. 1.2.3+4, found `{text}`"
        )
    })
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["policy", "rules", "train_style"]))]
pub(crate) struct ExportArgs {
    /// The policy: `state,action` CSV with every state of the highway.
    #[arg(long, value_name = "FILE.csv")]
    policy: Option<PathBuf>,
    /// Instead of a policy file: a style's own rule policy (the demonstrator), e.g. LM3.
    #[arg(long, value_name = "STYLE", value_parser = parse_style)]
    rules: Option<Style>,
    /// Instead of a policy file: train this style now (as `hwirl train --style`) and
    /// export the learned policy.
    #[arg(long, value_name = "STYLE", value_parser = parse_style)]
    train_style: Option<Style>,
    /// With --train-style: also store the quantized abstract-feature projection (E, mu_E,
    /// w, sqrt(ev)), so the vehicle can report its style deviation (a linear reward only:
    /// deep-maxent has no w).
    #[arg(long, requires = "train_style")]
    with_projection: bool,
    /// With --train-style: also store the learned reward, quantized to int16 (a linear
    /// reward as `phi . w`, deep-maxent's non-linear one as its table); the line printed
    /// gives its error and how often its optimal policy keeps the f64 reward's action.
    #[arg(long, requires = "train_style")]
    with_reward: bool,
    /// With --train-style: train without the importance rating.
    #[arg(long, requires = "train_style")]
    no_importance: bool,
    /// With --train-style: the learner (`hwirl learners`); --with-reward needs one that
    /// learns a reward, --with-projection one that learns a linear reward.
    /// Default: projection (or the settings' `learner`).
    #[arg(long, value_name = "NAME", requires = "train_style", value_parser = parse_learner)]
    learner: Option<LearnerRef>,
    /// With --train-style: master seed of the demonstrations (default 1, or the settings'
    /// `seed`).
    #[arg(long, requires = "train_style")]
    train_seed: Option<u64>,
    /// With --train-style: the training settings (`--config`, `--set`, `--gamma`, as
    /// `hwirl train` takes them); the image's fingerprint is the hash of the result.
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
    /// The secret key: PKCS#8 PEM, as `hwirl keygen` or `imgtool keygen -t ed25519` write it.
    #[arg(long, value_name = "KEY")]
    key: PathBuf,
    /// Sequence number, stored as the image's MCUboot security counter (0..=4294967295):
    /// the firmware boots the valid image with the highest and refuses older updates.
    #[arg(long, value_name = "N")]
    seq: u32,
    /// Image version in the MCUboot header, `MAJOR.MINOR.REVISION+BUILD` (as imgtool's
    /// `--version`).
    #[arg(long, value_name = "VERSION", default_value = "0.0.0+0", value_parser = parse_version)]
    version: ImageVersion,
    /// Style name stored in the image (1..=16 printable ASCII characters); default: the
    /// policy file's name without extension, or the style of --rules.
    #[arg(long, value_name = "NAME")]
    style: Option<String>,
    /// Training fingerprint as 64 hex digits (default: zero, "not from training").
    #[arg(long, value_name = "HEX")]
    fingerprint: Option<String>,
    /// The image file to write.
    #[arg(long, value_name = "FILE.hwi")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: ExportArgs, out: &mut dyn Write) -> Result<()> {
    // The image never replaces what the command reads (nor any secret key).
    crate::io::output_set::refuse_input(
        &args.out,
        &[Some(&args.key), args.policy.as_ref()]
            .into_iter()
            .flatten()
            .map(PathBuf::as_path)
            .collect::<Vec<_>>(),
    )?;
    if let Some(style) = args.train_style {
        use super::settings::flag;
        let key = crate::image::read_signing_key(&args.key)?;
        let config = args.settings.load([
            flag("--train-seed", "seed", args.train_seed),
            flag("--learner", "learner", args.learner.map(LearnerRef::name)),
        ])?;
        let request = crate::experiment::ExportConfig {
            name: args.style.as_deref().unwrap_or(style.name()),
            sequence: args.seq,
            version: args.version,
            with_projection: args.with_projection,
            with_reward: args.with_reward,
        };
        let trained = train(&config, &Expert::Style(style), !args.no_importance)?;
        let exported = trained.export(&request, &key, &args.out)?;
        let check = trained.reward_quantization(&exported)?;
        writeln!(
            out,
            "{}",
            crate::experiment::export_line(
                &trained,
                &exported,
                &args.out,
                args.seq,
                check.as_ref()
            )
        )?;
        return Ok(());
    }
    if let Some(option) = args.settings.first_given() {
        anyhow::bail!(
            "{option} sets how a policy is trained: it needs --train-style (--policy and --rules export a policy as it is)"
        );
    }
    let (policy, default_style) = match (&args.policy, args.rules) {
        (Some(path), _) => (
            TabularPolicy::read_csv(path)?,
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ),
        (None, Some(style)) => (TabularPolicy::from_policy(&style), style.name().to_owned()),
        (None, None) => unreachable!("clap requires --policy, --rules or --train-style"),
    };
    let key = crate::image::read_signing_key(&args.key)?;
    let style = args.style.clone().unwrap_or(default_style);
    let fingerprint = match &args.fingerprint {
        Some(hex) => crate::image::parse_hex32(hex)
            .map_err(|e| anyhow::anyhow!("--fingerprint: expected 64 hex digits: {e}"))?,
        None => [0; 32],
    };
    let input = crate::image::ExportInput {
        fingerprint,
        version: args.version,
        ..crate::image::ExportInput::policy_only(&policy, &style, args.seq)
    };
    let exported = crate::image::export_image(&args.out, &input, &key).map_err(|e| {
        // The hint about the style name only where the name is what was refused.
        let hint = match &e {
            crate::image::ExportError::Build(crate::core::image::BuildError::StyleName)
                if args.style.is_none() =>
            {
                format!("style name `{style}` from the policy file's name (give --style NAME)")
            }
            crate::image::ExportError::Build(crate::core::image::BuildError::StyleName) => {
                format!("style name `{style}`")
            }
            _ => return anyhow::Error::new(e),
        };
        anyhow::Error::new(e).context(hint)
    })?;
    writeln!(
        out,
        "wrote {}: {} bytes, style {style}, sequence {}, version {}",
        args.out.display(),
        exported.bytes.len(),
        args.seq,
        args.version
    )?;
    Ok(())
}
