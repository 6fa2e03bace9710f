//! `hwirl-fw`: the simulated vehicle computer. Parses arguments and calls
//! `hwirl_fw::sim::run`, nothing more.

use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use hwirl_cli::parse_probability;
use hwirl_fw::sim::link::LinkFaults;
use hwirl_fw::sim::run::{
    DriveConfig, FlashModel, ServeConfig, SimError, bind_loopback, drive, firmware_key, serve,
};

/// hwirl-fw: a simulated vehicle computer with two image slots in NOR flash, a serial
/// flashing endpoint and a 10 Hz control loop driving the simulated highway.
#[derive(Debug, Parser)]
#[command(name = "hwirl-fw", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Boot, then serve the flashing protocol on a loopback TCP port (what `hwirl flash`
    /// talks to).
    #[command(
        after_help = "Examples:\n  hwirl-fw serve --flash flash.bin --listen 127.0.0.1:7878 --pubkey keys/hwirl.pub\n  \
        hwirl-fw serve --flash flash.bin --listen 127.0.0.1:7878 --link-drop 0.01 --link-corrupt 0.01"
    )]
    Serve(ServeArgs),
    /// Boot, then drive the simulated highway with the booted image and print telemetry.
    #[command(
        after_help = "Examples:\n  hwirl-fw drive --flash flash.bin --ticks 12000 --seed 7\n  \
        hwirl-fw drive --flash flash.bin --ticks 12000 --seed 7 --json --pubkey keys/hwirl.pub"
    )]
    Drive(DriveArgs),
}

#[derive(Debug, Args)]
struct FlashArgs {
    /// The flash file (created erased if missing; 917,504 bytes).
    #[arg(long, value_name = "FILE")]
    flash: PathBuf,
    /// Public key file images must be signed for (default: the key built into the
    /// firmware, from HWIRL_FW_PUBKEY at build time or the RFC 8032 development key).
    #[arg(long, value_name = "KEY.pub")]
    pubkey: Option<PathBuf>,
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
    /// Loopback address to listen on (127.0.0.0/8 or ::1 only).
    #[arg(long, value_name = "ADDR:PORT")]
    listen: SocketAddr,
    /// Probability that the link drops a byte (each direction).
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
    /// Exit after this many connections (default: serve until killed).
    #[arg(long, value_name = "N")]
    connections: Option<u32>,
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
            let config = ServeConfig {
                flash: args.flash.flash.clone(),
                key: firmware_key(args.flash.pubkey.as_deref())?,
                model: args.flash.model(),
                faults: LinkFaults {
                    drop: args.link_drop,
                    duplicate: args.link_dup,
                    corrupt: args.link_corrupt,
                    seed: args.link_seed,
                },
                connections: args.connections,
            };
            let listener = bind_loopback(args.listen)?;
            serve(&config, &listener, out).map_err(|e| name_the_file(e, &config.flash))?;
        }
        Command::Drive(args) => {
            let config = DriveConfig {
                flash: args.flash.flash.clone(),
                key: firmware_key(args.flash.pubkey.as_deref())?,
                model: args.flash.model(),
                ticks: args.ticks,
                seed: args.seed,
                record_trajectory: false,
            };
            let run = drive(&config).map_err(|e| name_the_file(e, &config.flash))?;
            if args.json {
                writeln!(out, "{}", serde_json::to_string(&run.telemetry)?)?;
            } else {
                write!(out, "{}", run.telemetry.text())?;
            }
        }
    }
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
        assert_eq!(seen, 2);
    }
}
