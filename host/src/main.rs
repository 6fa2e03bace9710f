//! The `hwirl` command line: parses arguments and calls library functions, nothing more.

use std::io::{self, IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{ArgAction, Args, Parser, Subcommand};
use hwirl::core::highway::TrafficModel;
use hwirl::core::style::{Policy, Style};
use hwirl::drive::{DriveConfig, SummaryJson, drive, write_trajectory_csv};
use hwirl::play::{Pace, PlayConfig};
use hwirl::policy::TabularPolicy;
use hwirl::render::{Strip, render_strip};
use hwirl::source::PolicySource;
use hwirl::watch::{Track, Watch, drive_through};

/// hwirl: learn driving styles from demonstrations (IRL on abstract features) and put
/// them on vehicles.
#[derive(Debug, Parser)]
#[command(name = "hwirl", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the 19 driving styles of the paper's Table 1 with their rules.
    #[command(after_help = "Example:\n  hwirl styles")]
    Styles,
    /// Run one simulated drive and print a summary.
    #[command(
        after_help = "Examples:\n  hwirl drive --style LM3 --steps 1200 --seed 7\n  \
        hwirl drive --style LM3 --csv lm3.csv --json\n  \
        hwirl drive --policy out/policies/LM3-modified.csv --seed 7"
    )]
    Drive(DriveArgs),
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
    Play(PlayArgs),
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
    Watch(WatchArgs),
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
    Render(RenderArgs),
    /// Compare projection, max-margin, maximum causal entropy IRL and behaviour cloning on
    /// the paper's experiment.
    #[command(
        long_about = "Compare every learner on the paper's experiment (19 styles, the 17-style \
        PCA basis, LM3 and RM3 held out): projection and max-margin with and without the \
        importance rating, maximum causal entropy IRL with and without it, and behaviour \
        cloning. Prints similarity per style and learner and every metric's mean, and writes \
        compare.json, compare.csv and compare.svg into --out.",
        after_help = "Examples:\n  hwirl compare --out out/compare\n  \
        hwirl compare --seeds 5 --seed 1 --out out/compare"
    )]
    Compare(CompareArgs),
    /// Score every learner on problems with a known reward (gridworld, objectworld) by
    /// expected value difference.
    #[command(
        long_about = "Score every learner (projection, max-margin, maximum causal entropy, \
        behaviour cloning) on generated problems with a known reward: Abbeel and Ng's \
        gridworld and Levine et al.'s objectworld, with expert demonstrations from the \
        optimal policy. Reports the expected value difference (optimal value minus the true \
        value of the learned policy, from the start distribution) and the same normalized by \
        optimal minus uniformly random. Writes bench-irl.json and bench-irl.csv into --out.",
        after_help = "Examples:\n  hwirl bench-irl --out out/bench-irl\n  \
        hwirl bench-irl --seeds 5 --out out/bench-irl"
    )]
    BenchIrl(BenchIrlArgs),
}

#[derive(Debug, Args)]
struct BenchIrlArgs {
    /// Number of seeds (problem instances per generator).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Expert demonstrations per problem.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    demos: u64,
    /// Output folder for bench-irl.json and bench-irl.csv.
    #[arg(long, value_name = "DIR", default_value = "out/bench-irl")]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct CompareArgs {
    /// Number of seeds (seed, seed + 1, ...).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder for compare.json, compare.csv and compare.svg.
    #[arg(long, value_name = "DIR", default_value = "out/compare")]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct PlayArgs {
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

/// The drivers of `watch` and `render`. Each flag may be repeated; with --vs, the two
/// drivers are taken in the order demos, styles, policies (demonstration left or on top,
/// learned policy right or below).
#[derive(Debug, Args)]
struct SourceArgs {
    /// A style by its short name (case-insensitive), e.g. LM3.
    #[arg(long, value_parser = parse_style, action = ArgAction::Append)]
    style: Vec<Style>,
    /// A learned policy: `state,action` CSV with all 5000 states.
    #[arg(long, value_name = "FILE.csv", action = ArgAction::Append)]
    policy: Vec<PathBuf>,
    /// A recorded drive (`hwirl play --record`, `hwirl drive --csv`), replayed on its own
    /// traffic; --seed is then ignored and every driver drives that traffic.
    #[arg(long, value_name = "FILE.csv", action = ArgAction::Append)]
    demo: Vec<PathBuf>,
    /// Two drivers side by side on the same traffic (give exactly two of --demo, --style,
    /// --policy).
    #[arg(long)]
    vs: bool,
    /// Seed of the traffic simulator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of steps (at most the length of a --demo).
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(1..))]
    steps: u32,
}

impl SourceArgs {
    /// The drivers, checked for their number.
    fn sources(&self) -> Result<Vec<PolicySource>> {
        let sources: Vec<PolicySource> = (self.demo.iter().cloned().map(PolicySource::Recording))
            .chain(self.style.iter().copied().map(PolicySource::Style))
            .chain(self.policy.iter().cloned().map(PolicySource::Table))
            .collect();
        let wanted = if self.vs { 2 } else { 1 };
        if sources.len() != wanted {
            let what = if self.vs {
                "--vs needs exactly two drivers"
            } else {
                "give exactly one driver (or two with --vs)"
            };
            bail!(
                "{what} from --style, --policy, --demo; found {}",
                sources.len()
            );
        }
        Ok(sources)
    }

    /// Load the drivers and drive them through their shared traffic.
    fn tracks(&self) -> Result<(hwirl::watch::Traffic, Vec<Track>)> {
        let drivers = self
            .sources()?
            .iter()
            .map(PolicySource::load)
            .collect::<Result<Vec<_>, _>>()?;
        Ok(drive_through(
            &drivers,
            &TrafficModel::DEFAULT,
            self.seed,
            self.steps,
        )?)
    }
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).multiple(true).args(["style", "policy", "demo"]))]
struct WatchArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// Frames per second.
    #[arg(long, default_value_t = 10.0, value_parser = parse_rate)]
    hz: f64,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).multiple(true).args(["style", "policy", "demo"]))]
struct RenderArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// The picture to write: `.svg`, or `.gif` (no text).
    #[arg(long, value_name = "FILE.svg|FILE.gif")]
    out: PathBuf,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).args(["style", "policy"]))]
struct DriveArgs {
    /// A style by its short name (case-insensitive), e.g. LM3.
    #[arg(long, value_parser = parse_style)]
    style: Option<Style>,
    /// A learned policy: `state,action` CSV with all 5000 states.
    #[arg(long, value_name = "FILE.csv")]
    policy: Option<PathBuf>,
    /// Number of control steps (10 per simulated second).
    #[arg(long, default_value_t = 1200)]
    steps: u32,
    /// Seed of the traffic simulator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Probability of a uniformly random action per step (human imperfection).
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    noise: f64,
    /// Also write the trajectory as `t,lane,d1,d2,d3,action` CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Print the summary as one JSON object instead of a line of text.
    #[arg(long)]
    json: bool,
}

fn parse_style(s: &str) -> Result<Style, String> {
    s.parse::<Style>().map_err(|e| e.to_string())
}

fn parse_probability(s: &str) -> Result<f64, String> {
    let p: f64 = s
        .parse()
        .map_err(|_| format!("expected a number in [0, 1], found `{s}`"))?;
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(format!("expected a number in [0, 1], found {p}"))
    }
}

fn parse_rate(s: &str) -> Result<f64, String> {
    let hz: f64 = s
        .parse()
        .map_err(|_| format!("expected a rate in Hz, found `{s}`"))?;
    if hz.is_finite() && hz > 0.0 && hz <= 1000.0 {
        Ok(hz)
    } else {
        Err(format!("expected a rate in (0, 1000] Hz, found {hz}"))
    }
}

fn run(cli: Cli, out: &mut dyn Write) -> Result<()> {
    match cli.command {
        Command::Styles => {
            for s in Style::ALL {
                let test = if s.is_test_style() {
                    " (test style)"
                } else {
                    ""
                };
                writeln!(out, "{:<4} {}{test}", s.name(), s.description())?;
            }
        }
        Command::Drive(args) => {
            let (name, policy): (String, Box<dyn Policy>) = match (args.style, &args.policy) {
                (Some(style), _) => (style.name().to_owned(), Box::new(style)),
                (None, Some(path)) => (
                    path.display().to_string(),
                    Box::new(TabularPolicy::read_csv(path)?),
                ),
                (None, None) => unreachable!("clap requires --style or --policy"),
            };
            let config = DriveConfig {
                steps: args.steps,
                seed: args.seed,
                noise: args.noise,
                ..DriveConfig::default()
            };
            let result = drive(policy.as_ref(), &config);
            if let Some(path) = &args.csv {
                write_trajectory_csv(path, &result.trajectory)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            let summary = SummaryJson::new(&name, args.seed, &result.summary);
            if args.json {
                writeln!(out, "{}", serde_json::to_string(&summary)?)?;
            } else {
                writeln!(out, "{}", summary.line())?;
            }
        }
        Command::Play(args) => {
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
            let game = hwirl::terminal::play(config, args.record.as_deref())?;
            let summary = SummaryJson::new("you", args.seed, game.summary());
            writeln!(out, "{}", summary.line())?;
            match &args.record {
                Some(path) if game.trajectory().is_empty() => {
                    writeln!(out, "nothing driven: {} not written", path.display())?;
                }
                Some(path) => writeln!(out, "recorded to {}", path.display())?,
                None => {}
            }
        }
        Command::Watch(args) => {
            let (traffic, tracks) = args.sources.tracks()?;
            let watch = hwirl::terminal::watch(Watch::new(tracks, traffic.origin), args.hz)?;
            writeln!(out, "{}", watch.summary_line())?;
        }
        Command::Render(args) => {
            let (_, tracks) = args.sources.tracks()?;
            let trajectories: Vec<_> = tracks.iter().map(Track::trajectory).collect();
            let strips: Vec<Strip<'_>> = tracks
                .iter()
                .zip(&trajectories)
                .map(|(t, steps)| Strip::new(&t.name, steps))
                .collect();
            let mut strips_iter = strips.iter().copied();
            let primary = strips_iter.next().context("no driver to render")?;
            let secondary = strips_iter.next();
            render_strip(primary, secondary, &args.out)?;
            let names: Vec<&str> = strips.iter().map(|s| s.name).collect();
            writeln!(
                out,
                "wrote {} ({}, {} steps)",
                args.out.display(),
                names.join(" vs "),
                primary.trajectory.len()
            )?;
        }
        Command::Compare(args) => {
            let mut config = hwirl::compare::CompareConfig {
                seeds: args.seeds,
                ..Default::default()
            };
            config.experiment.seed = args.seed;
            let bar = progress_bar(hwirl::compare::progress_total(&config), "compare");
            let report = hwirl::compare::compare(&config, &|| bar.inc(1))?;
            bar.finish_and_clear();
            report
                .write(&args.out)
                .with_context(|| format!("cannot write into {}", args.out.display()))?;
            write!(out, "{}", report.text())?;
            writeln!(
                out,
                "\nwrote compare.json, compare.csv, compare.svg into {}",
                args.out.display()
            )?;
        }
        Command::BenchIrl(args) => {
            let config = hwirl::ground_truth::BenchConfig {
                seed: args.seed,
                seeds: args.seeds,
                episodes: usize::try_from(args.demos).context("--demos is too large")?,
                ..Default::default()
            };
            let bar = progress_bar(hwirl::ground_truth::progress_total(&config), "bench-irl");
            let report = hwirl::ground_truth::bench(&config, &|| bar.inc(1))?;
            bar.finish_and_clear();
            report
                .write(&args.out)
                .with_context(|| format!("cannot write into {}", args.out.display()))?;
            write!(out, "{}", report.text())?;
            writeln!(
                out,
                "\nwrote bench-irl.json, bench-irl.csv into {}",
                args.out.display()
            )?;
        }
    }
    Ok(())
}

/// A progress bar on standard error when it is a terminal, else a hidden one.
fn progress_bar(total: u64, what: &str) -> indicatif::ProgressBar {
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let stdout = io::stdout();
    let mut out = stdout.lock();
    match run(cli, &mut out).and_then(|()| out.flush().map_err(Into::into)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A closed pipe (`hwirl styles | head -1`) is not an error.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<io::Error>()
            .is_some_and(|e| e.kind() == io::ErrorKind::BrokenPipe)
    })
}
