//! The cost curve of the generic solvers (`hwirl bench-scale`).

use crate::eval::{ScaleConfig, ScaleRow, bench_scale};

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct BenchScaleArgs {
    /// The largest gridworld, in states (sides 32, 64, ..., 1024 up to this).
    #[arg(long, value_name = "N", default_value_t = 1_048_576)]
    max_states: usize,
    /// Only these discounts (repeat the flag; default 0.99 and 0.999).
    #[arg(long = "gamma", value_name = "G", action = ArgAction::Append, allow_negative_numbers = true)]
    gammas: Vec<f64>,
    /// Only these solvers (`vi`, `pi`; repeat the flag; default both).
    #[arg(long = "method", value_name = "METHOD", action = ArgAction::Append)]
    methods: Vec<crate::solve::SolveMethod>,
    /// The gridworlds' reward: `macrocell` (Abbeel and Ng's sparse macrocells) or `dense`
    /// (every cell its own weight; many recurrent classes, value iteration's slow case).
    #[arg(long, value_name = "REWARD", default_value = "macrocell")]
    reward: crate::eval::SlipperyReward,
    /// Output folder for scale.csv, scale.json and scale.svg.
    #[arg(long, value_name = "DIR", default_value = "out/bench-scale")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: BenchScaleArgs, out: &mut dyn Write) -> Result<()> {
    let largest = ScaleConfig::default()
        .sides
        .iter()
        .map(|&s| s * s)
        .max()
        .unwrap_or(0);
    if args.max_states > largest {
        // Not capped in silence: say where the grids end.
        eprintln!(
            "note: --max-states {}: the largest gridworld has {largest} states; running the grids up to it",
            args.max_states
        );
    }
    let mut config = ScaleConfig {
        reward: args.reward,
        ..ScaleConfig::default()
    }
    .with_max_states(args.max_states);
    if !args.gammas.is_empty() {
        config.gammas = args.gammas;
    }
    if !args.methods.is_empty() {
        config.methods = args.methods;
    }
    if config.sides.is_empty() {
        bail!(
            "--max-states {}: the smallest gridworld has 1024 states",
            args.max_states
        );
    }
    // Each finished run on stderr as it ends (above the bar on a terminal), so a long or
    // stopped run shows what it measured so far.
    let bar = progress_bar(config.runs(), "bench-scale");
    bar.suspend(|| eprintln!("{}", ScaleRow::header()));
    let report = bench_scale(&config, &|row| {
        bar.suspend(|| eprintln!("{}", row.line()));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    write_report(
        out,
        &args.out,
        "scale.csv, scale.json, scale.svg",
        &report.text(),
        |dir| report.write(dir),
    )
}
