//! Learners on known-reward problems (`hwirl bench-irl`).

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct BenchIrlArgs {
    /// Number of seeds (problem instances per generator).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Only these learners (repeat the flag; default: every learner of `hwirl learners`).
    #[arg(long = "learner", value_name = "NAME", value_parser = parse_learner, action = ArgAction::Append)]
    learners: Vec<LearnerRef>,
    /// Expert demonstrations per problem.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    demos: u64,
    /// `--config`, `--set`: the learners' settings (`learn.*`) apply; each generated
    /// problem has its own discount, so `gamma` does not.
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
    /// Output folder for bench-irl.json, bench-irl.csv and config.toml.
    #[arg(long, value_name = "DIR", default_value = "out/bench-irl")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: BenchIrlArgs, out: &mut dyn Write) -> Result<()> {
    let settings = args.settings.load([])?;
    if settings.gamma != crate::experiment::ExperimentConfig::default().gamma {
        bail!("gamma does not apply to bench-irl: every generated problem has its own discount");
    }
    let mut config = crate::eval::BenchConfig {
        learn: settings.learn.clone(),
        seed: args.seed,
        seeds: args.seeds,
        episodes: usize::try_from(args.demos).context("--demos is too large")?,
        ..Default::default()
    };
    if !args.learners.is_empty() {
        config.learners = args.learners;
    }
    let bar = progress_bar(config.progress_total(), "bench-irl");
    let report = crate::eval::bench(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write_report(
        out,
        &args.out,
        "bench-irl.json, bench-irl.csv, config.toml",
        &report.text(),
        |dir| {
            report.write(dir)?;
            crate::config::write_config(dir, &settings)
        },
    )
}
