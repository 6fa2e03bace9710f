//! Watching drivers in the terminal (`hwirl watch`).

use crate::tui::Watch;

use super::sources::SourceArgs;

use super::prelude::*;

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).multiple(true).args(["style", "policy", "image", "demo"]))]
pub(crate) struct WatchArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// Frames per second.
    #[arg(long, default_value_t = 10.0, value_parser = parse_rate)]
    hz: f64,
}

/// Run the command.
pub(crate) fn run(args: WatchArgs, out: &mut dyn Write) -> Result<()> {
    let (traffic, tracks) = args.sources.tracks()?;
    let watch = crate::tui::watch(Watch::new(tracks, traffic.origin), args.hz)?;
    writeln!(out, "{}", watch.summary_line())?;
    Ok(())
}
