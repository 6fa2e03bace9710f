//! `hwirl-fw`: the simulated vehicle computer. Parses arguments and calls
//! `hwirl_fw::sim::run`, nothing more.

use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use hwirl_cli::parse_probability;
use hwirl_core::highway::TrafficModel;
use hwirl_fw::replan::{DEFAULT_BUDGET, ReplanConfig};
use hwirl_fw::sim::link::LinkFaults;
use hwirl_fw::sim::main_loop::{RunConfig, run as run_vehicle};
use hwirl_fw::sim::run::{
    DEV_KEY_WARNING, DriveConfig, FlashModel, ServeConfig, SimError, Transport, drive,
    firmware_key, serve,
};

/// hwirl-fw: a simulated vehicle computer with two image slots in NOR flash, an SMP
/// (MCUmgr) management endpoint and a 10 Hz control loop driving the simulated highway.
#[derive(Debug, Parser)]
#[command(name = "hwirl-fw", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Boot, then serve SMP (MCUmgr: smpmgr, smpclient, `hwirl flash`) over loopback UDP
    /// or a pseudo-terminal.
    #[command(
        after_help = "Examples:\n  hwirl-fw serve --flash flash.bin --udp 127.0.0.1:1337 --pubkey keys/hwirl.pub\n  \
        smpmgr --ip 127.0.0.1 upgrade lm3.hwi\n  \
        hwirl-fw serve --flash flash.bin --serial-pty --pubkey keys/hwirl.pub --link-drop 0.01\n  \
        smpmgr --port /dev/pts/N image state-read\n  \
        hwirl flash lm3.hwi --serial /dev/pts/N --timeout-ms 200"
    )]
    Serve(ServeArgs),
    /// Boot, then drive the simulated highway with the booted image and print telemetry.
    #[command(
        after_help = "Examples:\n  hwirl-fw drive --flash flash.bin --ticks 12000 --seed 7 --pubkey keys/hwirl.pub\n  \
        hwirl-fw drive --flash flash.bin --ticks 12000 --seed 7 --json --pubkey keys/hwirl.pub\n  \
        hwirl-fw drive --flash flash.bin --ticks 6000 --traffic 0.4,0.6,0.8,0.39,0.65,0.91 --replan --pubkey keys/hwirl.pub"
    )]
    Drive(DriveArgs),
    /// Boot, then drive at the 10 Hz control period while serving SMP over loopback UDP and
    /// a pseudo-terminal at once, in one cooperative main loop: upload, test and confirm
    /// while the car drives; the new image drives after the reset. With --replan, an image
    /// with a reward re-plans in the loop's background slice when its traffic estimate
    /// leaves the band. Logs the worst control step (from its scheduled start to its end)
    /// and the overruns at exit.
    #[command(
        after_help = "Examples:\n  hwirl-fw run --flash flash.bin --udp 127.0.0.1:1337 --serial-pty --pubkey keys/hwirl.pub\n  \
        smpmgr --ip 127.0.0.1 upgrade lm3.hwi\n  \
        smpmgr --ip 127.0.0.1 statistics get drive\n  \
        hwirl-fw run --flash flash.bin --udp 127.0.0.1:1337 --traffic 0.4,0.6,0.8,0.39,0.65,0.91 --replan --pubkey keys/hwirl.pub\n  \
        smpmgr --ip 127.0.0.1 statistics get replan\n  \
        hwirl-fw run --flash flash.bin --udp 127.0.0.1:1337 --replan --resets 1 --json --pubkey keys/hwirl.pub\n  \
        smpmgr --ip 127.0.0.1 os reset\n\n\
        With --json the last line is one JSON object: the drive's record as `drive --json` prints it \
        (steps, collisions, ...), overruns, worst_step_us, worst_late_us, worst_run_us, sequence, \
        resets, and replan as `drive --json` prints it (replans, first_plan_sweeps, estimate_ppm, ...; \
        since the last boot)."
    )]
    Run(RunArgs),
}

#[derive(Debug, Args)]
struct FlashArgs {
    /// The flash file (created erased if missing; 917,504 bytes).
    #[arg(long, value_name = "FILE")]
    flash: PathBuf,
    /// Public key file images must be signed for (default: the key built into the
    /// firmware with HWIRL_FW_PUBKEY at build time).
    #[arg(long, value_name = "KEY.pub")]
    pubkey: Option<PathBuf>,
    /// Without --pubkey or a built-in key: accept images signed with the RFC 8032
    /// development key, whose secret is public (a warning at every boot).
    #[arg(long, conflicts_with = "pubkey")]
    dev_key: bool,
    /// Flash write size in bytes.
    #[arg(long, default_value_t = 4, value_parser = parse_write_size)]
    write_size: usize,
    /// Erased value of the flash: ff or 00.
    #[arg(long, default_value = "ff", value_parser = parse_erased)]
    erased: u8,
}

impl FlashArgs {
    fn model(&self) -> FlashModel {
        FlashModel {
            write_size: self.write_size,
            erased: self.erased,
            ..FlashModel::default()
        }
    }
}

#[derive(Debug, Args)]
struct ServeArgs {
    #[command(flatten)]
    flash: FlashArgs,
    /// Serve SMP over UDP on this loopback address (127.0.0.0/8 or ::1; smpmgr uses port
    /// 1337).
    #[arg(long, value_name = "ADDR:PORT", required_unless_present = "serial_pty")]
    udp: Option<SocketAddr>,
    /// Serve SMP serial framing on a new pseudo-terminal, whose path is printed.
    #[arg(long, conflicts_with = "udp")]
    serial_pty: bool,
    #[command(flatten)]
    link: LinkArgs,
    /// Exit after this many resets (`smpmgr os reset`, the end of `upgrade`; default:
    /// serve until killed).
    #[arg(long, value_name = "N")]
    resets: Option<u32>,
}

#[derive(Debug, Args)]
struct LinkArgs {
    /// Probability that the link drops a byte (serial) or a datagram (UDP), each way.
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    link_drop: f64,
    /// Probability that the link duplicates a byte.
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    link_dup: f64,
    /// Probability that the link corrupts a byte.
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    link_corrupt: f64,
    /// Seed of the link faults.
    #[arg(long, default_value_t = 1)]
    link_seed: u64,
}

impl LinkArgs {
    fn faults(&self) -> LinkFaults {
        LinkFaults {
            drop: self.link_drop,
            duplicate: self.link_dup,
            corrupt: self.link_corrupt,
            seed: self.link_seed,
        }
    }
}

#[derive(Debug, Args)]
struct RunArgs {
    #[command(flatten)]
    flash: FlashArgs,
    /// Serve SMP over UDP on this loopback address (127.0.0.0/8 or ::1; smpmgr uses port
    /// 1337).
    #[arg(long, value_name = "ADDR:PORT", required_unless_present = "serial_pty")]
    udp: Option<SocketAddr>,
    /// Also (or only) serve SMP serial framing on a new pseudo-terminal, whose path is
    /// printed.
    #[arg(long)]
    serial_pty: bool,
    #[command(flatten)]
    link: LinkArgs,
    /// Seed of the traffic simulator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Exit after this many resets and half a second of quiet (default: run until
    /// killed).
    #[arg(long, value_name = "N")]
    resets: Option<u32>,
    /// At the end, print the run's summary as one JSON object (the last line).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    replan: ReplanArgs,
}

/// The traffic of the drive and on-board re-planning (`drive` and `run`).
#[derive(Debug, Args)]
struct ReplanArgs {
    /// The highway's traffic: P,V for every road lane, or P1,P2,P3,V1,V2,V3 (arrival
    /// then closing probabilities, as `traffic.p` and `traffic.v` of `hwirl`). Default:
    /// the default traffic, 0.2,0.3,0.4,0.3,0.5,0.7.
    #[arg(long, value_name = "P,V", value_parser = hwirl_cli::parse_traffic)]
    traffic: Option<TrafficModel>,
    /// Re-plan on board with the image's reward when the traffic estimate leaves the
    /// band around the traffic the policy was planned for (an image without a reward
    /// never re-plans).
    #[arg(long)]
    replan: bool,
    /// Backups of a traffic configuration the planner may run per control step (a sweep
    /// is 1,000).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_BUDGET, requires = "replan",
          value_parser = clap::value_parser!(u32).range(1..))]
    replan_budget: u32,
}

impl ReplanArgs {
    fn traffic(&self) -> TrafficModel {
        self.traffic.unwrap_or(TrafficModel::DEFAULT)
    }

    fn config(&self) -> Option<ReplanConfig> {
        self.replan.then_some(ReplanConfig {
            budget: self.replan_budget,
            ..ReplanConfig::default()
        })
    }
}

#[derive(Debug, Args)]
struct DriveArgs {
    #[command(flatten)]
    flash: FlashArgs,
    /// Control steps to drive (10 per simulated second), at most 5,000,000.
    #[arg(long, default_value_t = 12000, value_parser = hwirl_cli::parse_drive_steps)]
    ticks: u32,
    /// Seed of the traffic simulator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print the telemetry as one JSON object.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    replan: ReplanArgs,
}

fn parse_write_size(s: &str) -> Result<usize, String> {
    match s {
        "1" => Ok(1),
        "4" => Ok(4),
        "8" => Ok(8),
        _ => Err(format!("expected 1, 4 or 8, found `{s}`")),
    }
}

fn parse_erased(s: &str) -> Result<u8, String> {
    match s.to_ascii_lowercase().trim_start_matches("0x") {
        "ff" => Ok(0xff),
        "00" | "0" => Ok(0x00),
        _ => Err(format!("expected ff or 00, found `{s}`")),
    }
}

fn run(cli: Cli, out: &mut dyn Write) -> Result<()> {
    match cli.command {
        Command::Serve(args) => {
            let (key, dev_key) = firmware_key(args.flash.pubkey.as_deref(), args.flash.dev_key)?;
            let transport = match args.udp {
                Some(addr) => Transport::Udp(addr),
                None => Transport::SerialPty,
            };
            let config = ServeConfig {
                flash: args.flash.flash.clone(),
                key,
                dev_key,
                transport,
                model: args.flash.model(),
                faults: args.link.faults(),
                resets: args.resets,
            };
            serve(&config, out).map_err(|e| name_the_file(e, &config.flash))?;
        }
        Command::Run(args) => {
            let (key, dev_key) = firmware_key(args.flash.pubkey.as_deref(), args.flash.dev_key)?;
            let config = RunConfig {
                flash: args.flash.flash.clone(),
                key,
                dev_key,
                model: args.flash.model(),
                faults: args.link.faults(),
                udp: args.udp,
                serial_pty: args.serial_pty,
                seed: args.seed,
                resets: args.resets,
                traffic: args.replan.traffic(),
                replan: args.replan.config(),
            };
            let report = run_vehicle(&config, out).map_err(|e| name_the_file(e, &config.flash))?;
            if args.json {
                write_json(out, &report)?;
            }
        }
        Command::Drive(args) => {
            let (key, dev_key) = firmware_key(args.flash.pubkey.as_deref(), args.flash.dev_key)?;
            let config = DriveConfig {
                flash: args.flash.flash.clone(),
                key,
                model: args.flash.model(),
                ticks: args.ticks,
                seed: args.seed,
                record_trajectory: false,
                traffic: args.replan.traffic(),
                replan: args.replan.config(),
            };
            let run = drive(&config).map_err(|e| name_the_file(e, &config.flash))?;
            // It booted: with the development key, say so.
            if dev_key {
                eprintln!("{DEV_KEY_WARNING}");
            }
            if args.json {
                write_json(out, &run.telemetry)?;
            } else {
                write!(out, "{}", run.telemetry.text())?;
            }
        }
    }
    Ok(())
}

/// Print a summary as one JSON object on one line (`drive --json`, `run --json`).
fn write_json(out: &mut dyn Write, summary: &impl serde::Serialize) -> Result<()> {
    writeln!(out, "{}", serde_json::to_string(summary)?)?;
    Ok(())
}

/// A flash error names the flash file (an error opening it names it already).
fn name_the_file(e: SimError, flash: &Path) -> anyhow::Error {
    match e {
        SimError::Flash(_) => anyhow::Error::new(e).context(flash.display().to_string()),
        other => other.into(),
    }
}

fn main() -> ExitCode {
    hwirl_cli::run_main(Cli::try_parse, run)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn every_subcommand_has_help_with_an_example() {
        let mut cli = Cli::command();
        cli.build();
        let mut seen = 0;
        for sub in cli.get_subcommands_mut().filter(|s| s.get_name() != "help") {
            let name = sub.get_name().to_owned();
            let help = sub.render_long_help().to_string();
            assert!(
                help.contains(&format!("Examples:\n  hwirl-fw {name} --")),
                "`hwirl-fw {name} --help` shows no example:\n{help}"
            );
            seen += 1;
        }
        assert_eq!(seen, 3);
    }
}
