//! What an image holds (`hwirl inspect`).

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct InspectArgs {
    /// The image file.
    #[arg(value_name = "FILE.hwi")]
    image: PathBuf,
    /// Public key file to check the signature against (without it the signature is not
    /// checked, and the report says so).
    #[arg(long, value_name = "KEY.pub")]
    pubkey: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Run the command.
pub(crate) fn run(args: InspectArgs, out: &mut dyn Write) -> Result<()> {
    let bytes = crate::image::read_image_file(&args.image)?;
    let key = crate::image::read_optional_public_key(args.pubkey.as_deref())?;
    let report = crate::image::inspect(&bytes, key.as_ref());
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
    } else {
        write!(out, "{}", report.text())?;
    }
    if let Some(e) = &report.error {
        anyhow::bail!("{}: image check failed: {e}", args.image.display());
    }
    Ok(())
}
