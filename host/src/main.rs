//! The `hwirl` command line: parses arguments and calls library functions, nothing more.

use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use hwirl::core::style::{Policy, Style};
use hwirl::drive::{DriveConfig, SummaryJson, drive, write_trajectory_csv};
use hwirl::policy::TabularPolicy;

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
    /// Write a new Ed25519 key pair for signing images (the secret key file gets mode
    /// 0600; an existing secret key is never overwritten).
    #[command(after_help = "Example:\n  hwirl keygen --out keys")]
    Keygen(KeygenArgs),
    /// Write a signed policy image for the vehicle (atomically).
    #[command(
        after_help = "Examples:\n  hwirl export --policy lm3.csv --key keys/hwirl.key --seq 1 --style LM3 --out lm3.hwi\n  \
        hwirl export --rules LM3 --key keys/hwirl.key --seq 1 --out lm3.hwi"
    )]
    Export(ExportArgs),
    /// Show what an image holds and check it; exits non-zero when a check fails.
    #[command(
        after_help = "Examples:\n  hwirl inspect lm3.hwi --pubkey keys/hwirl.pub\n  \
        hwirl inspect lm3.hwi --json"
    )]
    Inspect(InspectArgs),
}

#[derive(Debug, Args)]
struct KeygenArgs {
    /// Directory for `hwirl.key` (secret) and `hwirl.pub` (public); created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["policy", "rules"]))]
struct ExportArgs {
    /// The policy: `state,action` CSV with all 5000 states.
    #[arg(long, value_name = "FILE.csv")]
    policy: Option<PathBuf>,
    /// Instead of a policy file: a style's own rule policy (the demonstrator), e.g. LM3.
    #[arg(long, value_name = "STYLE", value_parser = parse_style)]
    rules: Option<Style>,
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
    }
    Ok(())
}

fn export(args: &ExportArgs, out: &mut dyn Write) -> Result<()> {
    let (policy, default_style) = match (&args.policy, args.rules) {
        (Some(path), _) => (
            TabularPolicy::read_csv(path)?,
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ),
        (None, Some(style)) => (TabularPolicy::from_policy(&style), style.name().to_owned()),
        (None, None) => unreachable!("clap requires --policy or --rules"),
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
