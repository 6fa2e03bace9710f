//! Time-space strips of drives (`hwirl render`).

use crate::demo::Track;
use crate::report::strip::{Strip, render_strip};

use super::sources::SourceArgs;

use super::prelude::*;

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).multiple(true).args(["style", "policy", "image", "demo"]))]
pub(crate) struct RenderArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// The picture to write: `.svg`, or `.gif` (no text).
    #[arg(long, value_name = "FILE.svg|FILE.gif")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: RenderArgs, out: &mut dyn Write) -> Result<()> {
    let (_, tracks) = args.sources.tracks()?;
    let trajectories: Vec<_> = tracks.iter().map(Track::trajectory).collect();
    let strips: Vec<Strip<'_>> = tracks
        .iter()
        .zip(&trajectories)
        .map(|(t, steps)| Strip::new(&t.name, steps))
        .collect();
    let mut strips_iter = strips.iter().copied();
    let primary = strips_iter.next().context("no driver to render")?;
    let secondary = strips_iter.next();
    render_strip(primary, secondary, &args.out)?;
    let names: Vec<&str> = strips.iter().map(|s| s.name).collect();
    writeln!(
        out,
        "wrote {} ({}, {} steps)",
        args.out.display(),
        names.join(" vs "),
        primary.trajectory.len()
    )?;
    Ok(())
}
