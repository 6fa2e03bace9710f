//! The `hwirl` command line: parses arguments and calls library functions, nothing more.

use std::io::{self, IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{ArgAction, Args, Parser, Subcommand};
use hwirl::core::highway::TrafficModel;
use hwirl::core::style::{Policy, Style};
use hwirl::drive::{DriveConfig, SummaryJson, drive, write_trajectory_csv};
use hwirl::experiment::ExperimentConfig;
use hwirl::irl::{Algorithm, IrlConfig};
use hwirl::play::{Pace, PlayConfig};
use hwirl::policy::TabularPolicy;
use hwirl::render::{Strip, render_strip};
use hwirl::reproduce::{ReproduceConfig, reproduce, table_text};
use hwirl::source::{PolicySource, read_image_policy};
use hwirl::train::{Expert, train};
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
        hwirl drive --policy out/policies/LM3-modified.csv --seed 7\n  \
        hwirl drive --image lm3.hwi --pubkey keys/hwirl.pub --steps 12000 --seed 7 --json"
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
    /// Reproduce the paper's experiment: 19 styles, PCA over 17, IRL with and without the
    /// importance rating; print Table 2 beside the paper's and write every figure and file.
    #[command(
        long_about = "Reproduce the paper's experiment (Chen et al., 2010): record one         1200-step demonstration of each of the 19 styles, build the PCA basis of abstract         features from the 17 non-test styles (LM3 and RM3 held out), learn a policy for every         style with and without the importance rating, and compare each with the style's own         rule. Prints Table 2 beside the paper's means and writes into --out: table2.csv,         report.json, fig2-eigenvalues.svg, fig3-similarity.svg, policies/<STYLE>-{original,        modified,style}.csv (from the first seed) and strips/<STYLE>.svg.",
        after_help = "Examples:\n  hwirl reproduce\n  \
        hwirl reproduce --seeds 5 --out out/five-seeds\n  \
        hwirl reproduce --algorithm max-margin --seed 3"
    )]
    Reproduce(ReproduceArgs),
    /// Learn one style, from its built-in rule or a recorded drive, and write the policy,
    /// the learned reward and a report.
    #[command(after_help = "Examples:\n  hwirl train --style LM3 --out out/lm3\n  \
        hwirl train --demo me.csv --out out/me                 # learn from your own drive\n  \
        hwirl train --demo me.csv --style LN --out out/me-ln   # ... and score it against LN\n  \
        hwirl train --style MB --no-importance --algorithm max-margin --out out/mb")]
    Train(TrainArgs),
    /// Write the highway MDP in the generic folder format (transitions, start, features;
    /// optionally one style's demonstration).
    #[command(after_help = "Examples:\n  hwirl export-mdp --out highway\n  \
        hwirl export-mdp --out highway --demo-style LM3   # also highway/demonstrations.csv")]
    ExportMdp(ExportMdpArgs),
    /// Solve an MDP for a given reward by value iteration: policy.csv, values.csv, report.json.
    #[command(
        after_help = "Examples:\n  hwirl solve --mdp highway --reward out/lm3/reward.csv --out solved\n  \
        hwirl solve --highway --reward out/lm3/reward.csv --out solved-factored"
    )]
    Solve(SolveArgs),
    /// Inverse RL on an MDP folder with its features and demonstrations: policy.csv,
    /// reward.csv, report.json.
    #[command(
        after_help = "Example:\n  hwirl export-mdp --out highway --demo-style LM3\n  \
        hwirl irl --mdp highway --demos highway/demonstrations.csv --out irl-lm3"
    )]
    Irl(IrlArgs),
    /// Write a new Ed25519 key pair for signing images (the secret key file gets mode
    /// 0600; an existing secret key is never overwritten).
    #[command(after_help = "Example:\n  hwirl keygen --out keys")]
    Keygen(KeygenArgs),
    /// Write a signed policy image for the vehicle (atomically).
    #[command(
        after_help = "Examples:\n  hwirl export --policy lm3.csv --key keys/hwirl.key --seq 1 --style LM3 --out lm3.hwi\n  \
        hwirl export --rules LM3 --key keys/hwirl.key --seq 1 --out lm3.hwi\n  \
        hwirl export --train-style LM3 --with-projection --with-reward --key keys/hwirl.key --seq 2 --out lm3.hwi"
    )]
    Export(ExportArgs),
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
    Flash(FlashArgs),
    /// Show what an image holds and check it; exits non-zero when a check fails.
    #[command(
        after_help = "Examples:\n  hwirl inspect lm3.hwi --pubkey keys/hwirl.pub\n  \
        hwirl inspect lm3.hwi --json"
    )]
    Inspect(InspectArgs),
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
struct KeygenArgs {
    /// Directory for `hwirl.key` (secret) and `hwirl.pub` (public); created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["policy", "rules", "train_style"]))]
struct ExportArgs {
    /// The policy: `state,action` CSV with all 5000 states.
    #[arg(long, value_name = "FILE.csv")]
    policy: Option<PathBuf>,
    /// Instead of a policy file: a style's own rule policy (the demonstrator), e.g. LM3.
    #[arg(long, value_name = "STYLE", value_parser = parse_style)]
    rules: Option<Style>,
    /// Instead of a policy file: train this style now (as `hwirl train --style`) and
    /// export the learned policy.
    #[arg(long, value_name = "STYLE", value_parser = parse_style)]
    train_style: Option<Style>,
    /// With --train-style: also store the quantized abstract-feature projection (E, mu_E,
    /// w, sqrt(ev)), so the vehicle can report its style deviation.
    #[arg(long, requires = "train_style")]
    with_projection: bool,
    /// With --train-style: also store the learned reward, quantized to int16.
    #[arg(long, requires = "train_style")]
    with_reward: bool,
    /// With --train-style: train without the importance rating.
    #[arg(long, requires = "train_style")]
    no_importance: bool,
    /// With --train-style: master seed of the demonstrations.
    #[arg(long, requires = "train_style", default_value_t = 1)]
    train_seed: u64,
    /// The secret key file written by `hwirl keygen`.
    #[arg(long, value_name = "KEY")]
    key: PathBuf,
    /// Sequence number: the firmware boots the valid image with the highest.
    #[arg(long, value_name = "N")]
    seq: u64,
    /// Style name stored in the image (1..=16 printable ASCII characters); default: the
    /// policy file's name without extension, or the style of --rules.
    #[arg(long, value_name = "NAME")]
    style: Option<String>,
    /// Training fingerprint as 64 hex digits (default: zero, "not from training").
    #[arg(long, value_name = "HEX")]
    fingerprint: Option<String>,
    /// The image file to write.
    #[arg(long, value_name = "FILE.hwi")]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct FlashArgs {
    /// The image file.
    #[arg(value_name = "FILE.hwi")]
    image: PathBuf,
    /// The firmware's address (loopback only).
    #[arg(long, value_name = "ADDR:PORT")]
    port: std::net::SocketAddr,
    /// How long to wait for each answer, in milliseconds.
    #[arg(long, default_value_t = 250, value_name = "MS")]
    timeout_ms: u64,
}

#[derive(Debug, Args)]
struct InspectArgs {
    /// The image file.
    #[arg(value_name = "FILE.hwi")]
    image: PathBuf,
    /// Public key file to check the signature against (without it the signature is not
    /// checked, and the report says so).
    #[arg(long, value_name = "KEY.pub")]
    pubkey: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("expert").required(true).multiple(true).args(["style", "demo"]))]
struct TrainArgs {
    /// The style to learn (its rule demonstrates it), or to score a --demo against.
    #[arg(long, value_parser = parse_style)]
    style: Option<Style>,
    /// Learn from this recorded drive (`t,lane,d1,d2,d3,action`, as `hwirl play --record`
    /// and `hwirl drive --csv` write) instead of the style's rule.
    #[arg(long, value_name = "FILE.csv")]
    demo: Option<PathBuf>,
    /// Without the importance rating (the paper's "original" algorithm).
    #[arg(long)]
    no_importance: bool,
    /// IRL algorithm.
    #[arg(long, value_enum, default_value_t = Algorithm::Projection)]
    algorithm: Algorithm,
    /// Master seed of the demonstrations that make the PCA basis.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder: policy.csv, reward.csv, report.json.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct ExportMdpArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Also write `demonstrations.csv`: one 1200-step drive of this style (seeded).
    #[arg(long, value_parser = parse_style)]
    demo_style: Option<Style>,
    /// Seed of that demonstration's traffic.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("model").required(true).args(["mdp", "highway"]))]
struct SolveArgs {
    /// An MDP folder (transitions.csv, start.csv).
    #[arg(long, value_name = "DIR")]
    mdp: Option<PathBuf>,
    /// The built-in highway, solved through its factored transitions.
    #[arg(long)]
    highway: bool,
    /// The reward: `state,action,reward` (unlisted pairs have reward 0).
    #[arg(long, value_name = "FILE.csv")]
    reward: PathBuf,
    /// Discount factor in [0, 1).
    #[arg(long, default_value_t = 0.999)]
    gamma: f64,
    /// Sup-norm tolerance on the values.
    #[arg(long, default_value_t = hwirl::generic::SOLVE_TOLERANCE)]
    tolerance: f64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct IrlArgs {
    /// An MDP folder with features.csv.
    #[arg(long, value_name = "DIR")]
    mdp: PathBuf,
    /// Demonstrations: `episode,t,state,action`.
    #[arg(long, value_name = "FILE.csv")]
    demos: PathBuf,
    /// Discount factor in [0, 1).
    #[arg(long, default_value_t = IrlConfig::default().gamma)]
    gamma: f64,
    /// IRL algorithm.
    #[arg(long, value_enum, default_value_t = Algorithm::Projection)]
    algorithm: Algorithm,
    /// Seed of the random initial policy.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct ReproduceArgs {
    /// First master seed (demonstrations, initial policies, evaluation drives).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of seeds: seed, seed + 1, ... (means and standard deviations over them).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    seeds: u64,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// IRL algorithm of Abbeel and Ng.
    #[arg(long, value_enum, default_value_t = Algorithm::Projection)]
    algorithm: Algorithm,
    /// Probability of a random action in the demonstrations (human imperfection).
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    noise: f64,
    /// Do not draw the per-style time-space strips.
    #[arg(long)]
    no_strips: bool,
    /// Do not export signed images of the learned policies.
    #[arg(long)]
    no_images: bool,
    /// Secret key that signs the images (default: OUT/keys/hwirl.key, generated if missing).
    #[arg(long, value_name = "KEY")]
    key: Option<PathBuf>,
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
    /// A policy image (`hwirl export`), checked without its signature.
    #[arg(long, value_name = "FILE.hwi", action = ArgAction::Append)]
    image: Vec<PathBuf>,
    /// A recorded drive (`hwirl play --record`, `hwirl drive --csv`), replayed on its own
    /// traffic; --seed is then ignored and every driver drives that traffic.
    #[arg(long, value_name = "FILE.csv", action = ArgAction::Append)]
    demo: Vec<PathBuf>,
    /// Two drivers side by side on the same traffic (give exactly two of --demo, --style,
    /// --policy, --image).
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
            .chain(self.image.iter().cloned().map(PolicySource::Image))
            .collect();
        let wanted = if self.vs { 2 } else { 1 };
        if sources.len() != wanted {
            let what = if self.vs {
                "--vs needs exactly two drivers"
            } else {
                "give exactly one driver (or two with --vs)"
            };
            bail!(
                "{what} from --style, --policy, --image, --demo; found {}",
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
#[command(group = clap::ArgGroup::new("driver").required(true).multiple(true).args(["style", "policy", "image", "demo"]))]
struct WatchArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// Frames per second.
    #[arg(long, default_value_t = 10.0, value_parser = parse_rate)]
    hz: f64,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).multiple(true).args(["style", "policy", "image", "demo"]))]
struct RenderArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// The picture to write: `.svg`, or `.gif` (no text).
    #[arg(long, value_name = "FILE.svg|FILE.gif")]
    out: PathBuf,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("driver").required(true).args(["style", "policy", "image"]))]
struct DriveArgs {
    /// A style by its short name (case-insensitive), e.g. LM3.
    #[arg(long, value_parser = parse_style)]
    style: Option<Style>,
    /// A learned policy: `state,action` CSV with all 5000 states.
    #[arg(long, value_name = "FILE.csv")]
    policy: Option<PathBuf>,
    /// A policy image (`hwirl export`): drives exactly what `hwirl-fw drive` drives after
    /// flashing it (same seed, same trajectory).
    #[arg(long, value_name = "FILE.hwi")]
    image: Option<PathBuf>,
    /// Public key to check the image's signature with (without it every other check runs
    /// and a note says the signature was not checked).
    #[arg(long, value_name = "KEY.pub", requires = "image")]
    pubkey: Option<PathBuf>,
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
            let (name, policy): (String, Box<dyn Policy>) =
                match (args.style, &args.policy, &args.image) {
                    (Some(style), _, _) => (style.name().to_owned(), Box::new(style)),
                    (None, Some(path), _) => (
                        path.display().to_string(),
                        Box::new(TabularPolicy::read_csv(path)?),
                    ),
                    (None, None, Some(path)) => {
                        let key = args
                            .pubkey
                            .as_deref()
                            .map(hwirl::keys::read_public_key)
                            .transpose()?;
                        let image = read_image_policy(path, key.as_ref())?;
                        if !image.signature_checked {
                            eprintln!(
                                "note: {}: signature not checked (no --pubkey)",
                                path.display()
                            );
                        }
                        (path.display().to_string(), Box::new(image.policy))
                    }
                    (None, None, None) => {
                        unreachable!("clap requires --style, --policy or --image")
                    }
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
        Command::Reproduce(args) => {
            let defaults = ExperimentConfig::default();
            let config = ReproduceConfig {
                seeds: args.seeds as usize,
                experiment: ExperimentConfig {
                    seed: args.seed,
                    demo_noise: args.noise,
                    irl: IrlConfig {
                        algorithm: args.algorithm,
                        ..defaults.irl
                    },
                    ..defaults
                },
                out: args.out.clone(),
                strips: !args.no_strips,
                images: !args.no_images,
                key: args.key.clone(),
            };
            let jobs = args.seeds * 2 * Style::ALL.len() as u64;
            // Drawn on stderr only when it is a terminal: piped output is just the result.
            let bar = indicatif::ProgressBar::new(jobs).with_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} policies learned",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            let report = reproduce(&config, &|| bar.inc(1))?;
            bar.finish_and_clear();
            write!(out, "{}", table_text(&report))?;
            writeln!(out, "\nwrote {}", args.out.display())?;
        }
        Command::Train(args) => {
            let config = ExperimentConfig {
                seed: args.seed,
                irl: IrlConfig {
                    algorithm: args.algorithm,
                    ..IrlConfig::default()
                },
                ..ExperimentConfig::default()
            };
            let expert = match &args.demo {
                Some(path) => Expert::Recording {
                    trajectory: hwirl::drive::read_trajectory_csv(path)?,
                    style: args.style,
                },
                None => Expert::Style(args.style.context("give --style or --demo")?),
            };
            let trained = train(&config, &expert, !args.no_importance)?;
            trained.write(&args.out)?;
            let best = trained.run.best_iteration();
            writeln!(
                out,
                "trained on {} ({}, {} rating): d = {}, {} iterations, output policy from iteration {} (|mu_E - mu| = {:.3e})",
                args.demo.as_ref().map_or_else(
                    || format!("the {} rule", trained.style.map_or("?", Style::name)),
                    |p| p.display().to_string()
                ),
                args.algorithm.name(),
                if args.no_importance {
                    "without importance"
                } else {
                    "with importance"
                },
                trained.pca.d(),
                trained.run.iterations.len() - 1,
                best.iteration,
                best.distance
            )?;
            if let (Some(sim), Some(style)) = (trained.similarity, trained.style) {
                writeln!(
                    out,
                    "similarity to {style}: {:.1}% of all states, {:.1}% weighted by its visits",
                    100.0 * sim.similarity_all,
                    100.0 * sim.similarity_visited
                )?;
            }
            writeln!(
                out,
                "wrote {}/policy.csv, reward.csv, report.json",
                args.out.display()
            )?;
        }
        Command::ExportMdp(args) => {
            hwirl::mdp_folder::write_highway(&args.out, &TrafficModel::DEFAULT)
                .with_context(|| format!("cannot write {}", args.out.display()))?;
            if let Some(style) = args.demo_style {
                let run = drive(
                    &style,
                    &DriveConfig {
                        seed: args.seed,
                        ..DriveConfig::default()
                    },
                );
                let episode: Vec<(usize, usize)> = run
                    .trajectory
                    .iter()
                    .map(|s| (usize::from(s.state.index()), usize::from(s.action.index())))
                    .collect();
                let path = args.out.join("demonstrations.csv");
                hwirl::mdp_folder::write_demonstrations(&path, &[episode])
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            writeln!(
                out,
                "wrote {}: transitions.csv, start.csv, features.csv{}",
                args.out.display(),
                if args.demo_style.is_some() {
                    ", demonstrations.csv"
                } else {
                    ""
                }
            )?;
        }
        Command::Solve(args) => {
            let source = match &args.mdp {
                Some(dir) => hwirl::generic::MdpSource::Folder(dir.clone()),
                None => hwirl::generic::MdpSource::Highway,
            };
            let report = hwirl::generic::solve(
                &source,
                &args.reward,
                args.gamma,
                args.tolerance,
                &args.out,
            )?;
            writeln!(
                out,
                "{} solver: {} sweeps in {:.3} s (values within {:.1e}); wrote {}",
                report.solver,
                report.sweeps,
                report.solve_seconds,
                report.error_bound,
                args.out.display()
            )?;
        }
        Command::Irl(args) => {
            let config = IrlConfig {
                algorithm: args.algorithm,
                gamma: args.gamma,
                seed: args.seed,
                ..IrlConfig::default()
            };
            let report = hwirl::generic::irl_folder(&args.mdp, &args.demos, &config, &args.out)?;
            writeln!(
                out,
                "{}: {} iterations, final t = {:.3e}, output policy from iteration {}; wrote {}",
                args.algorithm.name(),
                report.iterations,
                report.final_t,
                report.best_iteration,
                args.out.display()
            )?;
        }
        Command::Keygen(args) => {
            let pair = hwirl::keys::keygen(&args.out)?;
            writeln!(
                out,
                "wrote {} (secret, mode 0600) and {}",
                pair.secret_path.display(),
                pair.public_path.display()
            )?;
            writeln!(
                out,
                "public key: {}",
                hwirl::keys::public_key_hex(&pair.public_key)
            )?;
        }
        Command::Export(args) => export(&args, out)?,
        Command::Flash(args) => flash(&args, out)?,
        Command::Inspect(args) => {
            let bytes = std::fs::read(&args.image)
                .with_context(|| format!("{}: cannot read", args.image.display()))?;
            let key = args
                .pubkey
                .as_deref()
                .map(hwirl::keys::read_public_key)
                .transpose()?;
            let report = hwirl::inspect::inspect(&bytes, key.as_ref());
            if args.json {
                writeln!(out, "{}", serde_json::to_string(&report)?)?;
            } else {
                write!(out, "{}", report.text())?;
            }
            if let Some(e) = &report.error {
                anyhow::bail!("{}: image check failed: {e}", args.image.display());
            }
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

fn export(args: &ExportArgs, out: &mut dyn Write) -> Result<()> {
    if let Some(style) = args.train_style {
        let key = hwirl::keys::read_signing_key(&args.key)?;
        let config = ExperimentConfig {
            seed: args.train_seed,
            ..ExperimentConfig::default()
        };
        let request = hwirl::train::ExportRequest {
            name: args.style.as_deref().unwrap_or(style.name()),
            sequence: args.seq,
            with_projection: args.with_projection,
            with_reward: args.with_reward,
        };
        let trained = train(&config, &Expert::Style(style), !args.no_importance)?;
        let exported = trained.export(&request, &key, &args.out)?;
        writeln!(
            out,
            "{}",
            hwirl::train::export_line(&trained, &exported, &args.out, args.seq)
        )?;
        return Ok(());
    }
    let (policy, default_style) = match (&args.policy, args.rules) {
        (Some(path), _) => (
            TabularPolicy::read_csv(path)?,
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ),
        (None, Some(style)) => (TabularPolicy::from_policy(&style), style.name().to_owned()),
        (None, None) => unreachable!("clap requires --policy, --rules or --train-style"),
    };
    let key = hwirl::keys::read_signing_key(&args.key)?;
    let style = args.style.clone().unwrap_or(default_style);
    let fingerprint = match &args.fingerprint {
        Some(hex) => hwirl::keys::parse_hex32(hex)
            .map_err(|e| anyhow::anyhow!("--fingerprint: expected 64 hex digits: {e}"))?,
        None => [0; 32],
    };
    let input = hwirl::export::ExportInput {
        fingerprint,
        ..hwirl::export::ExportInput::policy_only(&policy, &style, args.seq)
    };
    let exported = hwirl::export::export_image(&args.out, &input, &key).with_context(|| {
        if args.style.is_none() {
            format!("style name `{style}` from the policy file's name (give --style NAME)")
        } else {
            format!("style name `{style}`")
        }
    })?;
    writeln!(
        out,
        "wrote {}: {} bytes, style {style}, sequence {}",
        args.out.display(),
        exported.bytes.len(),
        args.seq
    )?;
    Ok(())
}

fn flash(args: &FlashArgs, out: &mut dyn Write) -> Result<()> {
    let bytes = std::fs::read(&args.image)
        .with_context(|| format!("{}: cannot read", args.image.display()))?;
    // Refuse what is not an image before talking to the vehicle (the firmware checks the
    // signature against its own key).
    let image = hwirl::core::image::ValidImage::validate_unauthenticated(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: image check failed: {e}", args.image.display()))?;
    let (style, sequence) = (
        image.contents().style_name().to_owned(),
        image.contents().sequence(),
    );
    let bar = indicatif::ProgressBar::new(bytes.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {bytes}/{total_bytes} ({bytes_per_sec})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message(format!("flashing {}", args.image.display()));
    let options = hwirl::flash::FlashOptions {
        timeout: std::time::Duration::from_millis(args.timeout_ms.max(1)),
        ..hwirl::flash::FlashOptions::default()
    };
    let report = hwirl::flash::flash(args.port, &bytes, &options, &mut |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    });
    bar.finish_and_clear();
    let report = report.with_context(|| format!("flashing {}", args.image.display()))?;
    let info = &report.info;
    writeln!(
        out,
        "firmware: {} (protocol {}, key id {})",
        info.firmware,
        info.version,
        hwirl::keys::hex(&info.key_id)
    )?;
    let resumed = if report.resumed_at > 0 {
        format!(", resumed at byte {}", report.resumed_at)
    } else {
        String::new()
    };
    writeln!(
        out,
        "sent {}: {} bytes, style {style}, sequence {sequence}{resumed}, {} retransmissions",
        args.image.display(),
        bytes.len(),
        report.retransmissions
    )?;
    writeln!(out, "booted: {}", report.booted)?;
    Ok(())
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(&e),
    };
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

/// Help and version go to stdout as clap renders them; a usage error is one line on
/// stderr (clap's message, which names the argument and the problem), exit status 2.
fn usage_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            ExitCode::SUCCESS
        }
        _ => {
            // clap's message up to its usage block, joined into one line.
            let text = e.render().to_string();
            let message: Vec<&str> = text
                .lines()
                .map(str::trim)
                .take_while(|l| !l.is_empty() && !l.starts_with("Usage:"))
                .collect();
            eprintln!("{} (see --help)", message.join(" "));
            ExitCode::from(2)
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
