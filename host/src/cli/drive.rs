//! One simulated drive and its summary (`hwirl drive`).

use crate::demo::{DriveConfig, SummaryJson, drive_steps, drive_to_csv, read_image_policy};

use super::prelude::*;

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).args(["style", "policy", "image"]))]
pub(crate) struct DriveArgs {
    /// A style by its short name (case-insensitive), e.g. LM3.
    #[arg(long, value_parser = parse_style)]
    style: Option<Style>,
    /// A learned policy: `state,action` CSV with every state of the highway.
    #[arg(long, value_name = "FILE.csv")]
    policy: Option<PathBuf>,
    /// A policy image (`hwirl export`): drives exactly what `hwirl-fw drive` drives after
    /// flashing it (same seed, same trajectory).
    #[arg(long, value_name = "FILE.hwi")]
    image: Option<PathBuf>,
    /// Public key to check the image's signature with (without it every other check runs
    /// and a note says the signature was not checked).
    #[arg(long, value_name = "KEY.pub", requires = "image")]
    pubkey: Option<PathBuf>,
    /// Number of control steps (10 per simulated second), at most 5,000,000.
    #[arg(long, default_value_t = 1200, value_parser = hwirl_cli::parse_drive_steps)]
    steps: u32,
    /// Seed of the traffic simulator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Probability of a uniformly random action per step (human imperfection).
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    noise: f64,
    /// Also write the trajectory as `t,lane,d1,d2,d3,action` CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Print the summary as one JSON object instead of a line of text.
    #[arg(long)]
    json: bool,
}

/// Run the command.
pub(crate) fn run(args: DriveArgs, out: &mut dyn Write) -> Result<()> {
    let (name, policy): (String, Box<dyn Policy>) = match (args.style, &args.policy, &args.image) {
        (Some(style), _, _) => (style.name().to_owned(), Box::new(style)),
        (None, Some(path), _) => (
            path.display().to_string(),
            Box::new(TabularPolicy::read_csv(path)?),
        ),
        (None, None, Some(path)) => {
            let key = args
                .pubkey
                .as_deref()
                .map(crate::image::read_public_key)
                .transpose()?;
            let image = read_image_policy(path, key.as_ref())?;
            if !image.signature_checked {
                eprintln!(
                    "note: {}: signature not checked (no --pubkey)",
                    hwirl_cli::escape(&path.display().to_string())
                );
            }
            (path.display().to_string(), Box::new(image.policy))
        }
        (None, None, None) => {
            unreachable!("clap requires --style, --policy or --image")
        }
    };
    let config = DriveConfig {
        steps: args.steps,
        seed: args.seed,
        noise: args.noise,
        ..DriveConfig::default()
    };
    // Summarised as it runs: the trajectory is streamed to --csv, or not kept at all.
    let summary = match &args.csv {
        Some(path) => {
            let inputs: Vec<&std::path::Path> = [&args.policy, &args.image, &args.pubkey]
                .into_iter()
                .flatten()
                .map(PathBuf::as_path)
                .collect();
            crate::io::output_set::refuse_input(path, &inputs)?;
            drive_to_csv(policy.as_ref(), &config, path).map_err(|error| crate::io::WriteError {
                path: path.clone(),
                error,
            })?
        }
        None => {
            let Ok(summary) = drive_steps(policy.as_ref(), &config, |_| {
                Ok::<(), std::convert::Infallible>(())
            });
            summary
        }
    };
    let summary = SummaryJson::new(&name, args.seed, &summary);
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&summary)?)?;
    } else {
        writeln!(out, "{}", summary.line())?;
    }
    Ok(())
}
