//! The `hwirl` command line: one file per command, each with its arguments and a `run`
//! that only parses what clap gave it and calls library functions.
//!
//! Adding a command: one file here with its `Args` struct and `run`, one `mod` line and
//! one variant of [`Command`] (with its help and an example) below, one arm in [`run`].

mod bench_irl;
mod bench_scale;
mod compare;
mod drive;
mod export;
mod export_mdp;
mod flash;
mod inspect;
mod irl;
mod keygen;
mod learners;
mod play;
mod render;
mod reproduce;
mod solve;
mod sources;
mod styles;
mod train;
mod watch;

use std::io::{self, IsTerminal, Write};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// What every command file uses.
mod prelude {
    pub(crate) use std::io::Write;
    pub(crate) use std::path::PathBuf;

    pub(crate) use anyhow::{Context, Result, bail};
    pub(crate) use clap::{ArgAction, Args};
    pub(crate) use hwirl::core::highway::TrafficModel;
    pub(crate) use hwirl::core::style::{Policy, Style};
    pub(crate) use hwirl::{LearnerRef, TabularPolicy};

    pub(crate) use hwirl_cli::{parse_probability, parse_rate, parse_style};

    pub(crate) use super::{parse_learner, progress_bar, write_report};
}

/// hwirl: learn driving styles from demonstrations (IRL on abstract features) and put
/// them on vehicles.
#[derive(Debug, Parser)]
#[command(name = "hwirl", version, about, long_about = None)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// List the 19 driving styles of the paper's Table 1 with their rules.
    #[command(after_help = "Example:\n  hwirl styles")]
    Styles,
    /// List the learners of the registry: name, method, whether it learns a reward.
    #[command(after_help = "Example:\n  hwirl learners")]
    Learners,
    /// Run one simulated drive and print a summary.
    #[command(
        after_help = "Examples:\n  hwirl drive --style LM3 --steps 1200 --seed 7\n  \
        hwirl drive --style LM3 --csv lm3.csv --json\n  \
        hwirl drive --policy out/policies/LM3-modified.csv --seed 7\n  \
        hwirl drive --image lm3.hwi --pubkey keys/hwirl.pub --steps 12000 --seed 7 --json"
    )]
    Drive(drive::DriveArgs),
    /// Drive the highway yourself in the terminal and record the drive as a demonstration.
    #[command(
        long_about = "Drive the highway yourself in the terminal and record the drive as a \
        demonstration.\n\nKeys: left/right arrow one lane, 0-4 straight to a lane (0 and 4 are \
        the off-road shoulders), space keep the lane, p pause, q quit. The simulator runs at \
        --hz (10 steps a second, as in the paper); keys pressed between two steps choose the \
        lane for the next one. With --step-on-key every steering key is one step. The \
        recording (same CSV as `hwirl drive --csv`) is written when the drive ends, also when \
        you quit early.",
        after_help = "Examples:\n  hwirl play --steps 1200 --seed 3 --record me.csv\n  \
        hwirl play --step-on-key --record careful.csv\n  \
        hwirl watch --demo me.csv                      # watch it again"
    )]
    Play(play::PlayArgs),
    /// Watch a style, a learned policy or a recorded drive in the terminal (read-only).
    #[command(
        long_about = "Watch a style, a learned policy or a recorded drive in the terminal \
        (read-only), at --hz frames a second. With --vs and two drivers, both drive the same \
        traffic side by side, with each one's collisions and their running similarity (the \
        fraction of steps where they chose the same action). Keys: p pause, left/right one \
        frame while paused, q quit.",
        after_help = "Examples:\n  hwirl watch --style LM3 --seed 7\n  \
        hwirl watch --vs --style LM3 --policy out/policies/LM3-modified.csv --seed 7\n  \
        hwirl watch --vs --demo me.csv --policy me-learned.csv"
    )]
    Watch(watch::WatchArgs),
    /// Draw a drive as a time-space strip (SVG, or GIF without text).
    #[command(
        long_about = "Draw a drive as a time-space strip: time runs left to right (wrapped \
        into rows of 30 s), the five lanes across with the off-road shoulders shaded, the \
        closest car ahead in each road lane in grey (darker when closer, black when level), \
        the ego's path as a line and collisions as red dots. With --vs the second drive is \
        drawn under the first, on the same traffic. The format follows the --out extension: \
        .svg (with labels) or .gif (the same picture without text: no fonts are linked).",
        after_help = "Examples:\n  hwirl render --style LM3 --seed 7 --out lm3.svg\n  \
        hwirl render --vs --style LM3 --policy out/policies/LM3-modified.csv --out lm3-vs.svg\n  \
        hwirl render --demo me.csv --out me.gif"
    )]
    Render(render::RenderArgs),
    /// Reproduce the paper's experiment: 19 styles, PCA over 17, IRL with and without the
    /// importance rating; print Table 2 beside the paper's and write every figure and file.
    #[command(
        long_about = "Reproduce the paper's experiment (Chen et al., 2010): record one         1200-step demonstration of each of the 19 styles, build the PCA basis of abstract         features from the 17 non-test styles (LM3 and RM3 held out), learn a policy for every         style with and without the importance rating, and compare each with the style's own         rule. Prints Table 2 beside the paper's means and writes into --out: table2.csv,         report.json, fig2-eigenvalues.svg, fig3-similarity.svg, policies/<STYLE>-{original,        modified,style}.csv (from the first seed) and strips/<STYLE>.svg.",
        after_help = "Examples:\n  hwirl reproduce\n  \
        hwirl reproduce --seeds 5 --out out/five-seeds\n  \
        hwirl reproduce --learner max-margin --seed 3"
    )]
    Reproduce(reproduce::ReproduceArgs),
    /// Learn one style, from its built-in rule or a recorded drive, and write the policy,
    /// the learned reward and a report.
    #[command(after_help = "Examples:\n  hwirl train --style LM3 --out out/lm3\n  \
        hwirl train --demo me.csv --out out/me                 # learn from your own drive\n  \
        hwirl train --demo me.csv --style LN --out out/me-ln   # ... and score it against LN\n  \
        hwirl train --style MB --no-importance --learner max-margin --out out/mb")]
    Train(train::TrainArgs),
    /// Write the highway MDP in the generic folder format (transitions, start, features;
    /// optionally one style's demonstration).
    #[command(after_help = "Examples:\n  hwirl export-mdp --out highway\n  \
        hwirl export-mdp --out highway --demo-style LM3   # also highway/demonstrations.csv")]
    ExportMdp(export_mdp::ExportMdpArgs),
    /// Solve an MDP for a given reward by value or policy iteration: policy.csv,
    /// values.csv, report.json.
    #[command(
        after_help = "Examples:\n  hwirl solve --mdp highway --reward out/lm3/reward.csv --out solved\n  \
        hwirl solve --highway --reward out/lm3/reward.csv --out solved-factored\n  \
        hwirl solve --mdp grid --reward grid/reward.csv --gamma 0.999 --method pi --out solved-pi"
    )]
    Solve(solve::SolveArgs),
    /// Inverse RL on an MDP folder with its features and demonstrations: policy.csv,
    /// reward.csv, report.json.
    #[command(
        after_help = "Example:\n  hwirl export-mdp --out highway --demo-style LM3\n  \
        hwirl irl --mdp highway --demos highway/demonstrations.csv --out irl-lm3"
    )]
    Irl(irl::IrlArgs),
    /// Write a new Ed25519 key pair for signing images, as PEM files that imgtool reads
    /// (the secret key file gets mode 0600; an existing secret key is never overwritten).
    #[command(after_help = "Examples:\n  hwirl keygen --out keys\n  \
        imgtool getpub -k keys/hwirl.key --encoding pem   # the same public key as keys/hwirl.pub")]
    Keygen(keygen::KeygenArgs),
    /// Write a signed policy image for the vehicle (atomically): an MCUboot image that
    /// `imgtool verify` and `imgtool dumpinfo` read.
    #[command(
        after_help = "Examples:\n  hwirl export --policy lm3.csv --key keys/hwirl.key --seq 1 --style LM3 --out lm3.hwi\n  \
        hwirl export --rules LM3 --key imgtool-key.pem --seq 3 --version 1.2.3+4 --out lm3.hwi\n  \
        hwirl export --rules LM3 --key keys/hwirl.key --seq 1 --out lm3.hwi\n  \
        hwirl export --train-style LM3 --with-projection --with-reward --key keys/hwirl.key --seq 2 --out lm3.hwi"
    )]
    Export(export::ExportArgs),
    /// Send an image to a vehicle's firmware (the simulator, `hwirl-fw serve`) and report
    /// what it booted.
    #[command(
        long_about = "Send an image to a vehicle's firmware over the flashing protocol \
        (COBS frames with a CRC-32, protocol version and schema hash checked in the hello) and \
        report what it booted. The firmware writes the image into its inactive slot, checks its \
        digest and signature, commits it, boots it in the test state, self-tests it and \
        confirms it before it answers. An interrupted flash resumes where it stopped when run \
        again; damaged or lost frames are sent again with a backoff. The simulator listens on \
        loopback TCP, so --port is a loopback address.",
        after_help = "Example:\n  hwirl flash lm3.hwi --port 127.0.0.1:7878"
    )]
    Flash(flash::FlashArgs),
    /// Show what an image holds and check it; exits non-zero when a check fails.
    #[command(
        after_help = "Examples:\n  hwirl inspect lm3.hwi --pubkey keys/hwirl.pub\n  \
        hwirl inspect lm3.hwi --json"
    )]
    Inspect(inspect::InspectArgs),
    /// Compare every learner of `hwirl learners` on the paper's experiment.
    #[command(
        long_about = "Compare every learner of `hwirl learners` (or those given with \
        --learner) on the paper's experiment (19 styles, the 17-style PCA basis, LM3 and RM3 \
        held out): each learner that uses features (projection, max-margin, maxent, mwal) \
        with and without the importance rating, behaviour cloning once. Prints similarity per style and learner and every metric's mean, and writes \
        compare.json, compare.csv and compare.svg into --out.",
        after_help = "Examples:\n  hwirl compare --out out/compare\n  \
        hwirl compare --seeds 5 --seed 1 --out out/compare\n  \
        hwirl compare --learner projection --learner mwal --out out/compare-two"
    )]
    Compare(compare::CompareArgs),
    /// Score every learner on problems with a known reward (gridworld, objectworld) by
    /// expected value difference.
    #[command(
        long_about = "Score every learner of `hwirl learners` (or those given with \
        --learner) on generated problems with a known reward: Abbeel and Ng's \
        gridworld and Levine et al.'s objectworld, with expert demonstrations from the \
        optimal policy. Reports the expected value difference (optimal value minus the true \
        value of the learned policy, from the start distribution) and the same normalized by \
        optimal minus uniformly random. Writes bench-irl.json and bench-irl.csv into --out.",
        after_help = "Examples:\n  hwirl bench-irl --out out/bench-irl\n  \
        hwirl bench-irl --seeds 5 --out out/bench-irl"
    )]
    BenchIrl(bench_irl::BenchIrlArgs),
    /// Measure how the generic solvers' cost grows: gridworlds from 32 x 32 to 1024 x 1024,
    /// value and policy iteration, gamma 0.99 and 0.999.
    #[command(
        long_about = "Measure how the generic solvers' cost grows with the problem: slippery \
        gridworlds (4 actions, 30% random moves, Abbeel and Ng's sparse macrocell reward) from \
        32 x 32 up to \
        1024 x 1024 (1,048,576 states) or --max-states, each solved by value iteration and by \
        policy iteration at gamma 0.99 and 0.999. Writes scale.csv (states, actions, \
        transitions, method, gamma, sweeps, seconds, seconds_per_sweep, peak_bytes), \
        scale.json and scale.svg (log-log against the number of states) into --out.",
        after_help = "Examples:\n  hwirl bench-scale --max-states 65536 --out out/bench-scale\n  \
        hwirl bench-scale --max-states 1048576 --gamma 0.999 --method pi --out out/pi-1m\n  \
        hwirl bench-scale --out out/bench-scale          # everything, up to a million states"
    )]
    BenchScale(bench_scale::BenchScaleArgs),
}

/// Parse the arguments, run the command, and turn the outcome into an exit code (usage
/// errors one line with status 2, other errors one line with status 1, a closed pipe
/// success).
pub(crate) fn main() -> ExitCode {
    hwirl_cli::run_main(Cli::try_parse, run)
}

/// Run one parsed command line, writing its output to `out`.
pub(crate) fn run(cli: Cli, out: &mut dyn Write) -> anyhow::Result<()> {
    match cli.command {
        Command::Styles => styles::run(out),
        Command::Learners => learners::run(out),
        Command::Drive(args) => drive::run(args, out),
        Command::Play(args) => play::run(args, out),
        Command::Watch(args) => watch::run(args, out),
        Command::Render(args) => render::run(args, out),
        Command::Reproduce(args) => reproduce::run(args, out),
        Command::Train(args) => train::run(args, out),
        Command::ExportMdp(args) => export_mdp::run(args, out),
        Command::Solve(args) => solve::run(args, out),
        Command::Irl(args) => irl::run(args, out),
        Command::Keygen(args) => keygen::run(args, out),
        Command::Export(args) => export::run(args, out),
        Command::Flash(args) => flash::run(args, out),
        Command::Inspect(args) => inspect::run(args, out),
        Command::Compare(args) => compare::run(args, out),
        Command::BenchIrl(args) => bench_irl::run(args, out),
        Command::BenchScale(args) => bench_scale::run(args, out),
    }
}

/// Write a report's files into `dir`, then print its text and which files went where.
pub(crate) fn write_report(
    out: &mut dyn Write,
    dir: &std::path::Path,
    files: &str,
    text: &str,
    write: impl FnOnce(&std::path::Path) -> io::Result<()>,
) -> anyhow::Result<()> {
    use anyhow::Context as _;
    write(dir).with_context(|| format!("cannot write into {}", dir.display()))?;
    write!(out, "{text}")?;
    writeln!(out, "\nwrote {files} into {}", dir.display())?;
    Ok(())
}

/// A learner of the registry by name (`--learner`).
pub(crate) fn parse_learner(s: &str) -> Result<hwirl::LearnerRef, String> {
    hwirl::parse_learner(s).map(hwirl::LearnerRef)
}

/// A progress bar on standard error when it is a terminal, else a hidden one.
pub(crate) fn progress_bar(total: u64, what: &str) -> indicatif::ProgressBar {
    if io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed_precise}}]"
            ))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    #[test]
    fn every_subcommand_has_help_with_an_example() {
        let mut cli = Cli::command();
        cli.build();
        for sub in cli.get_subcommands_mut().filter(|s| s.get_name() != "help") {
            let name = sub.get_name().to_owned();
            let help = sub.render_long_help().to_string();
            assert!(
                help.contains("Example"),
                "`hwirl {name} --help` shows no example"
            );
            assert!(
                help.contains("hwirl "),
                "`hwirl {name} --help` example shows no command"
            );
        }
    }
}
