//! Plan an image's reward for another traffic, as the vehicle does (`hwirl replan`).

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct ReplanArgs {
    /// The image (with a reward section or a projection).
    #[arg(long, value_name = "FILE.hwi")]
    image: PathBuf,
    /// Public key file to check the signature against (without it the signature is not
    /// checked).
    #[arg(long, value_name = "KEY.pub")]
    pubkey: Option<PathBuf>,
    /// The traffic to plan for: P,V for every road lane, or P1,P2,P3,V1,V2,V3 (as
    /// `hwirl-fw drive --traffic`).
    #[arg(long, value_name = "P,V", value_parser = hwirl_cli::parse_traffic)]
    traffic: crate::core::highway::TrafficModel,
    /// Where to write the plan's policy (`state,action` CSV).
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: ReplanArgs, out: &mut dyn Write) -> Result<()> {
    let bytes = crate::image::read_image_file(&args.image)?;
    let key = crate::image::read_optional_public_key(args.pubkey.as_deref())?;
    let plan = crate::image::replan_image(&bytes, key.as_ref(), &args.traffic)
        .with_context(|| args.image.display().to_string())?;
    plan.policy
        .write_csv(&args.out)
        .with_context(|| args.out.display().to_string())?;
    writeln!(
        out,
        "wrote {}: {} sweeps ({}), policy sha256 {}",
        args.out.display(),
        plan.report.sweeps(),
        if plan.report.converged() {
            "converged"
        } else {
            "at the sweep cap"
        },
        crate::image::keys::hex(&plan.policy_sha256())
    )?;
    Ok(())
}
