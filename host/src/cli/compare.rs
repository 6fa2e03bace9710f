//! Every learner on the experiment (`hwirl compare`).

use super::prelude::*;
use super::settings::{SettingsArgs, flag};

#[derive(Debug, Args)]
pub(crate) struct CompareArgs {
    #[command(flatten)]
    settings: SettingsArgs,
    /// Number of seeds (seed, seed + 1, ...): the same as `--set seeds=K` (default 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=crate::io::MAX_SEEDS as u64))]
    seeds: Option<u64>,
    /// The first seed: the same as `--set seed=N` (default 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Only these learners (repeat the flag): the same as `--set compare.learners=A,B`
    /// (default: every learner of `hwirl learners`).
    #[arg(long = "learner", value_name = "NAME", value_parser = parse_learner, action = ArgAction::Append)]
    learners: Vec<LearnerRef>,
    /// Output folder for compare.json, compare.csv, compare-paired.csv and compare.svg.
    #[arg(long, value_name = "DIR", default_value = "out/compare")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: CompareArgs, out: &mut dyn Write) -> Result<()> {
    let names: Vec<&str> = args.learners.iter().map(|l| l.name()).collect();
    let learners = (!names.is_empty()).then(|| names.join(","));
    let config = args.settings.load([
        flag("--seed", "seed", args.seed),
        flag("--seeds", "seeds", args.seeds),
        flag("--learner", "compare.learners", learners),
    ])?;
    let bar = progress_bar(
        crate::experiment::compare::progress_total(&config),
        "compare",
    );
    let report = crate::experiment::compare::compare(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write_report(
        out,
        &args.out,
        "compare.json, compare.csv, compare-paired.csv, compare.svg, config.toml",
        &report.text(),
        |dir| {
            report.write(dir)?;
            crate::config::write_config(dir, &config)
        },
    )
}
