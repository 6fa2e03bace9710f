//! Does the learned reward transfer? (`hwirl transfer`).

use crate::experiment::transfer::{Target, TransferConfig, transfer};

use super::prelude::*;
use super::settings::{SettingsArgs, flag};

#[derive(Debug, Args)]
pub(crate) struct TransferArgs {
    #[command(flatten)]
    settings: SettingsArgs,
    /// A target traffic B (once or more): training, sparse, dense, swapped, faster or
    /// configured (`--set target_traffic.p=...,target_traffic.v=...`). Default: training,
    /// sparse, dense, swapped, faster.
    #[arg(long = "target", value_name = "NAME", value_parser = parse_target)]
    targets: Vec<Target>,
    /// The styles learned and evaluated (default all 19).
    #[arg(long, value_name = "STYLE,...", value_delimiter = ',', value_parser = parse_style)]
    styles: Vec<Style>,
    /// First master seed: the same as `--set seed=N` (default 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Number of seeds (seed, seed + 1, ...): the same as `--set seeds=K` (default 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=crate::io::MAX_SEEDS as u64))]
    seeds: Option<u64>,
    /// Output folder for report.json, transfer.md, transfer.csv, transfer.svg and
    /// config.toml.
    #[arg(long, value_name = "DIR", default_value = "out/transfer")]
    out: PathBuf,
}

fn parse_target(name: &str) -> Result<Target, String> {
    Target::parse(name).map_err(|e| e.to_string())
}

/// Run the command.
pub(crate) fn run(args: TransferArgs, out: &mut dyn Write) -> Result<()> {
    let experiment = args.settings.load([
        flag("--seed", "seed", args.seed),
        flag("--seeds", "seeds", args.seeds),
    ])?;
    let mut config = TransferConfig::new(
        experiment,
        if args.targets.is_empty() {
            Target::DEFAULTS.to_vec()
        } else {
            args.targets
        },
    );
    if !args.styles.is_empty() {
        config.styles = args.styles.into_iter().collect();
    }
    let bar = progress_bar(config.jobs(), "transfer");
    let report = transfer(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write_report(
        out,
        &args.out,
        "report.json, transfer.md, transfer.csv, transfer.svg, config.toml",
        &report.markdown(),
        |dir| report.write(dir),
    )
}
