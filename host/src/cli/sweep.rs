//! The experiment over a grid of settings (`hwirl sweep`).

use crate::sweep::{Axis as SweepAxis, SWEEP_TABLE, SweepConfig, sweep};

use super::prelude::*;
use super::settings::{SettingsArgs, flag};

#[derive(Debug, Args)]
pub(crate) struct SweepArgs {
    #[command(flatten)]
    settings: SettingsArgs,
    /// A setting to sweep and its values (once or twice): `gamma=0.9,0.99`; a list value
    /// in brackets: `traffic.p=[0.1,0.15,0.2],[0.2,0.3,0.4]`. Without it, the axes of
    /// the --config file's `[sweep]` table (a sweep's own config.toml records them).
    #[arg(long = "vary", value_name = "KEY=V1,V2,...", required_unless_present = "config", value_parser = SweepAxis::parse)]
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
    let (base, table) = args.settings.load_beside(
        [
            flag("--seed", "seed", args.seed),
            flag("--seeds", "seeds", args.seeds),
        ],
        Some(SWEEP_TABLE),
    )?;
    // --vary replaces the file's axes; without it, the file's run again.
    let axes = match (args.axes.is_empty(), table) {
        (true, Some(table)) => SweepConfig::axes_of(table)?,
        _ => args.axes,
    };
    let config = SweepConfig::new(base, axes);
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
