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
    /// Numbers of expert demonstrations per problem, comma-separated (e.g. 8,16,32,64):
    /// every problem is learned from each, and the figures plot the error against them.
    #[arg(long, value_name = "N,...", default_value = "100", value_delimiter = ',', value_parser = clap::value_parser!(u64).range(1..))]
    demos: Vec<u64>,
    /// Cells per side of the objectworld (default 16): Levine's objectworld scaled at the
    /// same density of objects (48 objects at 32, 192 at 64).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    size: Option<u64>,
    /// Only this problem (`gridworld` or `objectworld`; repeat the flag; default both).
    #[arg(long = "problem", value_name = "NAME", value_parser = parse_problem, action = ArgAction::Append)]
    problems: Vec<crate::eval::Generator>,
    /// `--config`, `--set`: the learners' settings (`learn.*`) apply; each generated
    /// problem has its own discount, so `gamma` does not.
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
    /// Output folder for bench-irl.json, bench-irl.csv, the figures
    /// (bench-irl-gridworld.svg, bench-irl-objectworld.svg) and config.toml.
    #[arg(long, value_name = "DIR", default_value = "out/bench-irl")]
    out: PathBuf,
}

/// Parse a generator's name.
fn parse_problem(name: &str) -> Result<crate::eval::Generator, String> {
    crate::eval::Generator::from_name(name)
        .ok_or_else(|| format!("expected gridworld or objectworld, found `{name}`"))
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
        episodes: args
            .demos
            .iter()
            .map(|&n| usize::try_from(n).context("--demos is too large"))
            .collect::<Result<_>>()?,
        ..Default::default()
    };
    if !args.learners.is_empty() {
        config.learners = args.learners;
    }
    if !args.problems.is_empty() {
        config.problems = args.problems;
    }
    if let Some(size) = args.size {
        config.objectworld = crate::eval::ObjectworldConfig::scaled(
            usize::try_from(size).context("--size is too large")?,
        );
    }
    let bar = progress_bar(config.progress_total(), "bench-irl");
    let report = crate::eval::bench(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write_report(
        out,
        &args.out,
        "bench-irl.json, bench-irl.csv, bench-irl-*.svg, config.toml",
        &report.text(),
        |dir| {
            report.write(dir)?;
            crate::config::write_config(dir, &settings)
        },
    )
}
