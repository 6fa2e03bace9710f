//! The drivers of `hwirl watch` and `hwirl render`.

use crate::demo::{PolicySource, Track, drive_through};

use super::prelude::*;

/// The drivers of `watch` and `render`. Each flag may be repeated; with --vs, the two
/// drivers are taken in the order demos, styles, policies (demonstration left or on top,
/// learned policy right or below).
#[derive(Debug, Args)]
pub(crate) struct SourceArgs {
    /// A style by its short name (case-insensitive), e.g. LM3.
    #[arg(long, value_parser = parse_style, action = ArgAction::Append)]
    style: Vec<Style>,
    /// A learned policy: `state,action` CSV with every state of the highway.
    #[arg(long, value_name = "FILE.csv", action = ArgAction::Append)]
    policy: Vec<PathBuf>,
    /// A policy image (`hwirl export`), checked without its signature.
    #[arg(long, value_name = "FILE.hwi", action = ArgAction::Append)]
    image: Vec<PathBuf>,
    /// A recorded drive (`hwirl play --record`, `hwirl drive --csv`), replayed on its own
    /// traffic; --seed is then ignored and every driver drives that traffic.
    #[arg(long, value_name = "FILE.csv", action = ArgAction::Append)]
    demo: Vec<PathBuf>,
    /// Two drivers side by side on the same traffic (give exactly two of --demo, --style,
    /// --policy, --image).
    #[arg(long)]
    vs: bool,
    /// Seed of the traffic simulator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of steps (at most the length of a --demo).
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(1..))]
    steps: u32,
}

impl SourceArgs {
    /// The drivers, checked for their number.
    pub(crate) fn sources(&self) -> Result<Vec<PolicySource>> {
        let sources: Vec<PolicySource> = (self.demo.iter().cloned().map(PolicySource::Recording))
            .chain(self.style.iter().copied().map(PolicySource::Style))
            .chain(self.policy.iter().cloned().map(PolicySource::Table))
            .chain(self.image.iter().cloned().map(PolicySource::Image))
            .collect();
        let wanted = if self.vs { 2 } else { 1 };
        if sources.len() != wanted {
            let what = if self.vs {
                "--vs needs exactly two drivers"
            } else {
                "give exactly one driver (or two with --vs)"
            };
            bail!(
                "{what} from --style, --policy, --image, --demo; found {}",
                sources.len()
            );
        }
        Ok(sources)
    }

    /// Load the drivers and drive them through their shared traffic.
    pub(crate) fn tracks(&self) -> Result<(crate::demo::Traffic, Vec<Track>)> {
        let drivers = self
            .sources()?
            .iter()
            .map(PolicySource::load)
            .collect::<Result<Vec<_>, _>>()?;
        Ok(drive_through(
            &drivers,
            &TrafficModel::DEFAULT,
            self.seed,
            self.steps,
        )?)
    }
}
