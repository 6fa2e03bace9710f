//! The `hwirl` command line: one file per command, each with its arguments and a `run`
//! that only parses what clap gave it and calls library functions.
//!
//! Adding a command: one file here with its `Args` struct and `run`, one `mod` line and
//! one variant of `Command` (with its help and an example) below, one arm in `run`.

mod bench_irl;
mod bench_scale;
mod compare;
mod drive;
mod export;
mod export_mdp;
mod fit_traffic;
mod flash;
mod import_log;
mod inspect;
mod irl;
mod keygen;
mod learners;
mod play;
mod render;
mod replan;
mod reproduce;
mod score;
mod settings;
mod signals;
mod solve;
mod sources;
mod styles;
mod sweep;
mod train;
mod transfer;
mod watch;

use std::io::{self, IsTerminal, Write};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// What every command file uses.
mod prelude {
    pub(crate) use std::io::Write;
    pub(crate) use std::path::PathBuf;

    pub(crate) use crate::core::highway::TrafficModel;
    pub(crate) use crate::core::style::{Policy, Style};
    pub(crate) use crate::learn::LearnerRef;
    pub(crate) use crate::policy::TabularPolicy;
    pub(crate) use anyhow::{Context, Result, bail};
    pub(crate) use clap::{ArgAction, Args};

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
        long_about = "Reproduce the paper's experiment (Chen et al., 2010): record one \
        1200-step demonstration of each of the 19 styles, build the PCA basis of abstract \
        features from the 17 non-test styles (LM3 and RM3 held out), learn a policy for every \
        style with and without the importance rating, and compare each with the style's own \
        rule. Prints Table 2 beside the paper's means and writes into --out: config.toml (every \
        setting it ran with; --config reads it back), table2.csv, report.json, \
        fig2-eigenvalues.svg, fig3-similarity.svg, policies/<STYLE>-{original,modified,style}.csv \
        (from the first seed) and strips/<STYLE>.svg. Every setting can be changed with --config \
        FILE and --set KEY=VALUE (dotted keys of config.toml).",
        after_help = "Examples:\n  hwirl reproduce\n  \
        hwirl reproduce --seeds 5 --out out/five-seeds\n  \
        hwirl reproduce --learner max-margin --seed 3\n  \
        hwirl reproduce --gamma 0.99 --set demo_steps=4800 --out out/long\n  \
        hwirl reproduce --set start.lane=1 --set start.distances=9,9,9 --out out/empty-left   # start in lane 1, no car in sight\n  \
        hwirl reproduce --config out/config.toml --out out/again   # the same run again"
    )]
    Reproduce(reproduce::ReproduceArgs),
    /// Run the experiment over a grid of one or two settings (in parallel) and write
    /// sweep.csv, sweep.json and sweep.svg: which settings drive the importance rating's gain.
    #[command(
        long_about = "Run the paper's experiment over a grid of one or two settings: every \
        value of each --vary KEY=V1,V2,... (any key of config.toml, dotted: gamma, demo_steps, \
        demos_per_style, demo_noise, traffic.p, start.lane, pca.variance_share, \
        learn.irl.epsilon, ...) on \
        top of --config and --set, each cell over --seeds seeds, all cells in parallel. Prints \
        one line per cell (Table 2 means ± sd over seeds, the gain, d, the sign test) and writes \
        sweep.csv, sweep.json (every cell's configuration and statistics), sweep.svg (similarity \
        and gain against the swept value beside the paper's, one column per value of a second \
        --vary) and config.toml (the base settings and the axes, in a [sweep] table) into --out; \
        --config of that file without --vary runs the whole sweep again.",
        after_help = "Examples:\n  hwirl sweep --vary gamma=0.9,0.95,0.99,0.999 --seeds 5 --out out/sweep-gamma\n  \
        hwirl sweep --vary 'traffic.p=[0.1,0.15,0.2],[0.2,0.3,0.4],[0.4,0.5,0.6]' --seeds 5 --out out/sweep-traffic\n  \
        hwirl sweep --vary demo_steps=600,1200 --vary demos_per_style=1,3 --out out/sweep-demos\n  \
        hwirl sweep --config out/sweep-demos/config.toml --out out/sweep-demos-again   # the same sweep again"
    )]
    Sweep(sweep::SweepArgs),
    /// Learn one style, from its built-in rule or a recorded drive, and write the policy,
    /// the learned reward and a report.
    #[command(after_help = "Examples:\n  hwirl train --style LM3 --out out/lm3\n  \
        hwirl train --demo me.csv --out out/me                 # learn from your own drive\n  \
        hwirl train --demo me.csv --style LN --out out/me-ln   # ... and score it against LN\n  \
        hwirl train --demo a.csv --demo b.csv --out out/ab      # several drives of one style (mean zeta)\n  \
        hwirl train --style MB --no-importance --learner max-margin --out out/mb")]
    Train(train::TrainArgs),
    /// Learn every style in the training traffic A, then evaluate in target traffics B:
    /// the table learned in A, its reward re-planned in B (f64 and fixed point), behaviour
    /// cloning from A, and learning in B.
    #[command(
        after_help = "Examples:\n  hwirl transfer --seeds 5 --out out/transfer\n  \
        hwirl transfer --target dense --styles LN,MB --out out/dense\n  \
        hwirl transfer --target configured --set target_traffic.p=0.3,0.3,0.3 --out out/flat"
    )]
    Transfer(transfer::TransferArgs),
    /// Write the highway MDP in the generic folder format (transitions, start, features;
    /// optionally the styles' demonstrations, one episode each).
    #[command(after_help = "Examples:\n  hwirl export-mdp --out highway\n  \
        hwirl export-mdp --out highway --demo-style LM3   # also highway/demonstrations.csv, episodes.csv\n  \
        hwirl export-mdp --out highway-all --demo-style all   # one episode per style (19)\n  \
        hwirl export-mdp --out highway-left --set start.lane=1   # start.csv: the ego in lane 1")]
    ExportMdp(export_mdp::ExportMdpArgs),
    /// Turn a vehicle log (per vehicle and step: lane, speed, gaps ahead) into highway
    /// demonstrations, one episode per track.
    #[command(
        long_about = "Turn a vehicle log into highway demonstrations: each track (vehicle) \
        becomes an episode in the generic format (`episode,t,state,action`, the highway's state \
        numbering), its gaps quantized by --cell and --range; a gap of missing steps splits a \
        track. Writes demonstrations.csv, tracks.csv (each episode's track and start time), \
        episodes.csv (each episode's driver, when the log has a `driver` column) and \
        import.json into --out, all or none. Learn from them on the highway exported with the \
        traffic fitted to the same log (fit-traffic, then export-mdp --config).",
        after_help = "Examples:\n  hwirl import-log log.csv --out imported\n  \
        hwirl fit-traffic log.csv --out traffic.toml\n  \
        hwirl export-mdp --config traffic.toml --out highway-log\n  \
        hwirl irl --mdp highway-log --demos imported/demonstrations.csv --out irl-log"
    )]
    ImportLog(import_log::ImportLogArgs),
    /// Fit hwirl's traffic model (each lane's arrival p and closing v) to a vehicle log.
    #[command(
        long_about = "Fit hwirl's traffic model to a vehicle log: maximum-likelihood estimates \
        of each road lane's arrival probability p (a car comes into sight at 8 from 9 or 0) and \
        closing probability v (the distance shrinks by one cell from 1-8), from the log's \
        quantized distance transitions. Transitions the model cannot express (a gap growing, \
        skipping cells, a car cutting in) are left out of the likelihood and their share is \
        reported. Writes --out as a configuration file for --config ([traffic] p, v, with the \
        standard errors and counts as comments), and beside it STEM-fit.csv and STEM-fit.svg: \
        observed against fitted transition frequencies.",
        after_help = "Examples:\n  hwirl fit-traffic log.csv --out traffic.toml\n  \
        hwirl fit-traffic log.csv --cell 5 --range 40 --out traffic-5m.toml\n  \
        hwirl export-mdp --config traffic.toml --out highway-log"
    )]
    FitTraffic(fit_traffic::FitTrafficArgs),
    /// Solve an MDP for a given reward by value or policy iteration: policy.csv,
    /// values.csv, report.json.
    #[command(
        after_help = "Examples:\n  hwirl solve --mdp highway --reward out/lm3/reward.csv --out solved\n  \
        hwirl solve --highway --reward out/lm3/reward.csv --out solved-factored\n  \
        hwirl solve --mdp grid --reward grid/reward.csv --gamma 0.999 --method pi --out solved-pi\n  \
        hwirl solve --highway --reward out/lm3/reward.csv --absolute-tolerance 1e-12 --out solved-abs"
    )]
    Solve(solve::SolveArgs),
    /// Inverse RL on an MDP folder, on its own features or the paper's abstract (PCA)
    /// features: policy.csv, reward.csv, report.json.
    #[command(
        long_about = "Inverse RL on an MDP folder from demonstrations (episode,t,state,action): \
        on the folder's features.csv (--features folder, the default), or on the paper's \
        abstract features (--features pca): the zeta of every episode of the --basis files \
        (default: the --demos files) is computed on this MDP, their PCA keeps the leading \
        components that make up 99.9% of the eigenvalue sum, and with --importance each \
        feature is scaled by the square root of its eigenvalue, exactly as `hwirl reproduce` \
        does on the highway. Writes policy.csv, reward.csv (for a learner that learns a \
        reward) and report.json (features, eigenvalues, every iteration).",
        after_help = "Examples:\n  hwirl export-mdp --out highway --demo-style LM3\n  \
        hwirl irl --mdp highway --demos highway/demonstrations.csv --out irl-lm3\n  \
        hwirl export-mdp --out basis --demo-style LN,MN,RN,LA,MA,RA,LOA,ROA,LM1,LM2,MM1,MM2,RM1,RM2,LOB,MB,ROB\n  \
        hwirl irl --mdp highway --demos highway/demonstrations.csv --features pca \\\n      \
        --basis basis/demonstrations.csv --importance --out irl-lm3-pca"
    )]
    Irl(irl::IrlArgs),
    /// Score a policy file against a style's rule or another policy: the share of states
    /// where both choose the same action, over all states and weighted by visits.
    #[command(
        long_about = "Score a policy file against a style's rule (--style) or another policy \
        file (--reference): the share of the 5000 highway states where both choose the same \
        action (the paper's policy similarity), and the same share weighted by the \
        discounted (gamma 0.999) visit frequency of the style or reference policy from the \
        start distribution, or of a recorded demonstration with --visits. The same scoring \
        function as `reproduce`, `compare` and `train`.",
        after_help = "Examples:\n  hwirl score --policy out/lm3/policy.csv --style LM3\n  \
        hwirl score --policy out/me/policy.csv --reference out/lm3/policy.csv --visits me.csv\n  \
        hwirl score --policy irl/policy.csv --style LM3 --json"
    )]
    Score(score::ScoreArgs),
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
        hwirl export --train-style LM3 --with-projection --with-reward --key keys/hwirl.key --seq 2 --out lm3.hwi\n  \
        hwirl export --train-style LM3 --with-projection --with-reward --set pca.variance_share=1 --key keys/hwirl.key --seq 4 --out largest.hwi   # all 16 abstract features: the format's largest image"
    )]
    Export(export::ExportArgs),
    /// Send an image to a vehicle's firmware (the simulator, `hwirl-fw serve`) and report
    /// what it booted.
    #[command(
        long_about = "Send an image to a vehicle's firmware over SMP (Zephyr's MCUmgr \
        protocol, as smpmgr speaks it) and report what it booted: the upload (resumed from the \
        offset the firmware answers when the same image was interrupted), a reset (the firmware \
        boots the image in its test state, self-tests and confirms it) and an image state \
        read. Every exchange is retried a bounded number of times. The simulator listens on \
        loopback UDP (--udp) or a pseudo-terminal (--serial).",
        after_help = "Examples:\n  hwirl flash lm3.hwi --udp 127.0.0.1:1337\n  \
        hwirl flash lm3.hwi --serial /dev/pts/3\n  \
        hwirl flash lm3.hwi --serial /dev/pts/3 --timeout-ms 200 --retries 40\n\n\
        An upload answered busy (another client's upload session) is retried for --busy-wait \
        seconds; on a line that loses frames the upload's chunks shrink (to 32 bytes) and grow \
        again once frames get through."
    )]
    Flash(flash::FlashArgs),
    /// Show what an image holds and check it; exits non-zero when a check fails.
    #[command(
        after_help = "Examples:\n  hwirl inspect lm3.hwi --pubkey keys/hwirl.pub\n  \
        hwirl inspect lm3.hwi --json"
    )]
    Inspect(inspect::InspectArgs),
    /// Plan an image's learned reward for another traffic with the vehicle's fixed-point
    /// planner (as `hwirl-fw drive --replan` plans it) and write the policy.
    #[command(
        after_help = "Examples:\n  hwirl replan --image mn.hwi --traffic 0.4,0.6,0.8,0.39,0.65,0.91 --out mn-dense.csv\n  \
        hwirl replan --image mn.hwi --pubkey keys/hwirl.pub --traffic 0.5,0.5 --out mn-flat.csv"
    )]
    Replan(replan::ReplanArgs),
    /// Compare every learner of `hwirl learners` on the paper's experiment.
    #[command(
        long_about = "Compare every learner of `hwirl learners` (or those of the setting \
        compare.learners, or given with --learner) on the paper's experiment (19 styles, the 17-style PCA basis, LM3 and RM3 \
        held out): each learner that uses features (projection, max-margin, maxent, mwal, deep-maxent) \
        with and without the importance rating, behaviour cloning once. Prints similarity per style and learner, every metric's mean and \
        every learner against the paper's method (projection-modified) paired over the (style, seed) pairs (wins/losses/ties, sign test, paired t-test), and writes \
        compare.json, compare.csv, compare-paired.csv, compare.svg and config.toml into --out.",
        after_help = "Examples:\n  hwirl compare --out out/compare\n  \
        hwirl compare --seeds 5 --seed 1 --out out/compare\n  \
        hwirl compare --learner projection --learner mwal --out out/compare-two\n  \
        hwirl compare --set compare.learners=projection,maxent --out out/compare-two   # the same as two --learner"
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
        gridworlds (4 actions, 30% random moves, Abbeel and Ng's sparse macrocell reward or, \
        with --reward dense, a weight per cell) from \
        32 x 32 up to \
        1024 x 1024 (1,048,576 states) or --max-states, each solved by value iteration and by \
        policy iteration at gamma 0.99 and 0.999. Writes scale.csv (states, actions, \
        transitions, method, gamma, sweeps, seconds, seconds_per_sweep, peak_bytes), \
        scale.json and scale.svg (log-log against the number of states) into --out.",
        after_help = "Examples:\n  hwirl bench-scale --max-states 65536 --out out/bench-scale\n  \
        hwirl bench-scale --max-states 1048576 --gamma 0.999 --method pi --out out/pi-1m\n  \
        hwirl bench-scale --reward dense --max-states 65536 --gamma 0.999 --out out/scale-dense\n  \
        hwirl bench-scale --out out/bench-scale          # everything, up to a million states"
    )]
    BenchScale(bench_scale::BenchScaleArgs),
}

/// Parse the arguments, run the command, and turn the outcome into an exit code (usage
/// errors one line with status 2, other errors one line with status 1, a closed pipe
/// success).
pub fn main() -> ExitCode {
    signals::clean_up_on_signals();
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
        Command::Sweep(args) => sweep::run(args, out),
        Command::Train(args) => train::run(args, out),
        Command::Transfer(args) => transfer::run(args, out),
        Command::ExportMdp(args) => export_mdp::run(args, out),
        Command::ImportLog(args) => import_log::run(args, out),
        Command::FitTraffic(args) => fit_traffic::run(args, out),
        Command::Solve(args) => solve::run(args, out),
        Command::Irl(args) => irl::run(args, out),
        Command::Score(args) => score::run(args, out),
        Command::Keygen(args) => keygen::run(args, out),
        Command::Export(args) => export::run(args, out),
        Command::Flash(args) => flash::run(args, out),
        Command::Inspect(args) => inspect::run(args, out),
        Command::Replan(args) => replan::run(args, out),
        Command::Compare(args) => compare::run(args, out),
        Command::BenchIrl(args) => bench_irl::run(args, out),
        Command::BenchScale(args) => bench_scale::run(args, out),
    }
}

/// Write a report's files into `dir` as a set ([`crate::io::output_set::OutputSet`]: all of them or
/// none, `last` moved in after the others), then print its text and which files went
/// where.
pub(crate) fn write_report(
    out: &mut dyn Write,
    dir: &std::path::Path,
    files: &str,
    text: &str,
    write: impl FnOnce(&std::path::Path) -> io::Result<()>,
) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let set = crate::io::output_set::OutputSet::begin(dir, &[])?;
    write(set.dir()).with_context(|| format!("cannot write into {}", dir.display()))?;
    set.commit(&[])?;
    write!(out, "{text}")?;
    writeln!(out, "\nwrote {files} into {}", dir.display())?;
    Ok(())
}

/// A learner of the registry by name (`--learner`).
pub(crate) fn parse_learner(
    s: &str,
) -> Result<crate::learn::LearnerRef, crate::names::UnknownName> {
    <crate::learn::LearnerRef as crate::names::Named>::from_name(s)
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
