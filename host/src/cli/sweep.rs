//! The experiment over a grid of settings (`hwirl sweep`).

use crate::sweep::{Axis as SweepAxis, SweepConfig, sweep};

use super::prelude::*;
use super::settings::{SettingsArgs, flag};

#[derive(Debug, Args)]
pub(crate) struct SweepArgs {
    #[command(flatten)]
    settings: SettingsArgs,
    /// A setting to sweep and its values (once or twice): `gamma=0.9,0.99`; a list value
    /// in brackets: `traffic.p=[0.1,0.15,0.2],[0.2,0.3,0.4]`.
    #[arg(long = "vary", value_name = "KEY=V1,V2,...", required = true, value_parser = SweepAxis::parse)]
    axes: Vec<SweepAxis>,
    /// Seeds per cell (seed, seed + 1, ...): the same as `--set seeds=K`.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=crate::io::MAX_SEEDS as u64))]
    seeds: Option<u64>,
    /// The first seed: the same as `--set seed=N`.
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder for sweep.csv, sweep.json, sweep.svg and config.toml.
    #[arg(long, value_name = "DIR", default_value = "out/sweep")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: SweepArgs, out: &mut dyn Write) -> Result<()> {
    let base = args
        .settings
        .load([flag("seed", args.seed), flag("seeds", args.seeds)])?;
    let config = SweepConfig {
        base,
        axes: args.axes,
    };
    let bar = progress_bar(config.progress_total(), "sweep");
    let report = sweep(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write_report(
        out,
        &args.out,
        "sweep.csv, sweep.json, sweep.svg, config.toml",
        &report.text(),
        |dir| report.write(dir),
    )
}
