//! Driving by hand in the terminal (`hwirl play`).

use crate::demo::SummaryJson;
use crate::tui::{Pace, PlayConfig};

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct PlayArgs {
    /// Number of steps to drive (10 per simulated second; 1200 is the paper's two minutes).
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(1..))]
    steps: u32,
    /// Seed of the traffic simulator.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Simulation steps per second.
    #[arg(long, default_value_t = 10.0, value_parser = parse_rate)]
    hz: f64,
    /// One step per steering key instead of the clock (for careful demonstrations).
    #[arg(long)]
    step_on_key: bool,
    /// Write the drive as `t,lane,d1,d2,d3,action` CSV (also on an early quit).
    #[arg(long, value_name = "FILE.csv")]
    record: Option<PathBuf>,
}

/// Run the command.
pub(crate) fn run(args: PlayArgs, out: &mut dyn Write) -> Result<()> {
    let config = PlayConfig {
        steps: args.steps,
        seed: args.seed,
        pace: if args.step_on_key {
            Pace::StepOnKey
        } else {
            Pace::Clock { hz: args.hz }
        },
        traffic: TrafficModel::DEFAULT,
    };
    let game = crate::tui::play(config, args.record.as_deref())?;
    let summary = SummaryJson::new("you", args.seed, game.summary());
    writeln!(out, "{}", summary.line())?;
    match &args.record {
        Some(path) if game.trajectory().is_empty() => {
            writeln!(out, "nothing driven: {} not written", path.display())?;
        }
        Some(path) => writeln!(out, "recorded to {}", path.display())?,
        None => {}
    }
    Ok(())
}
