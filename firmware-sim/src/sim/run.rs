//! `hwirl-fw serve` (SMP over UDP or a pseudo-terminal) and `hwirl-fw drive` as library
//! functions: the binary only parses arguments and calls these (`drive` lives in
//! `sim::drive` and is re-exported here).

use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::string::{String, ToString};
use std::time::Instant;
use std::vec::Vec;
#[allow(unused_imports)]
use std::{format, vec};

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::image::{MAX_IMAGE_LEN, PublicKey};
use hwirl_core::wire::{Slot, SlotState};

use crate::boot::Platform;
use crate::firmware::{Firmware, SerialEndpoint};
use crate::layout::FLASH_LEN;
use crate::serial::SerialError;
use crate::sim::flash::{FlashError, OpenError, SimFlash};
use crate::sim::link::{FaultCounts, FaultyLink, LinkFaults};
use crate::sim::pty::{Pty, StdClock};
use crate::sim::udp::{Served, UdpEndpoint};
use crate::update::Refusal;

pub use crate::sim::drive::{
    DriveConfig, DriveRun, ReplanTelemetry, Telemetry, drive, drive_firmware,
};

/// The flash model's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FlashModel {
    /// Write size in bytes: 1, 4 or 8.
    pub write_size: usize,
    /// Erased value: 0xFF or 0x00.
    pub erased: u8,
    /// Seed of the pattern torn words and sectors are filled with.
    pub seed: u64,
}

impl Default for FlashModel {
    fn default() -> Self {
        FlashModel {
            write_size: 4,
            erased: 0xff,
            seed: 1,
        }
    }
}

/// What can go wrong in the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The flash file cannot be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// A flash operation failed.
    #[error("flash: {0}")]
    Flash(#[from] FlashError),
    /// The listen address is not a loopback address.
    #[error("{0}: the simulator only listens on loopback addresses (127.0.0.0/8, ::1)")]
    NotLoopback(SocketAddr),
    /// A socket operation failed.
    // The I/O error is part of the message, so it is not also a `source` (a report that
    // prints the chain would print it twice).
    #[error("{what}: {error}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        error: std::io::Error,
    },
    /// A write size the model does not offer.
    #[error("write size {0}: expected 1, 4 or 8")]
    WriteSize(usize),
    /// A bad public key file.
    #[error("{path}: {problem}")]
    Key {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// No key was given and only the development key is built in.
    #[error(
        "no public key: give --pubkey KEY.pub (or --dev-key to accept images signed with the \
         development key, whose secret is public)"
    )]
    NoKey,
    /// The serial port closed.
    #[error("the serial port closed")]
    Closed,
    /// Re-planning settings the estimator refuses.
    #[error("re-planning: {0}")]
    Replan(hwirl_core::estimator::EstimatorError),
    /// The built-in key is not a valid Ed25519 key.
    #[error("the built-in public key is not a valid Ed25519 key (rebuild with HWIRL_FW_PUBKEY)")]
    BuiltInKey,
}

pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> SimError {
    let what = what.into();
    move |error| SimError::Io { what, error }
}

/// Read a public key file: SubjectPublicKeyInfo PEM, as `hwirl keygen` writes
/// `hwirl.pub` and `imgtool getpub --encoding pem` prints (parsed by the core,
/// [`hwirl_core::image::parse_public_key_pem`], which the host uses too). Weak
/// (small-order) keys are refused: against them no image signature verifies, so the
/// firmware would boot the fallback and refuse every image.
///
/// # Errors
/// The file cannot be read or is not an Ed25519 public key.
pub fn read_public_key(path: &Path) -> Result<PublicKey, SimError> {
    let bad = |problem: String| SimError::Key {
        path: path.to_path_buf(),
        problem,
    };
    // At most 4 KiB of a regular file: a PEM key is three lines, and `/dev/zero` never ends.
    let text = match std::fs::metadata(path) {
        Ok(meta) if !meta.is_file() => {
            return Err(bad("cannot read: not a regular file".to_owned()));
        }
        _ => {
            use std::io::Read;
            let mut text = Vec::new();
            std::fs::File::open(path)
                .and_then(|f| f.take(4096).read_to_end(&mut text))
                .map_err(|e| bad(format!("cannot read: {e}")))?;
            text
        }
    };
    hwirl_core::image::parse_public_key_pem(&text).map_err(|e| bad(e.to_string()))
}

/// The key to check images with: `--pubkey` if given; else the key built in with
/// `HWIRL_FW_PUBKEY`; else the development key, only with `dev_key` (its secret is
/// public: any image signed with it would boot). Returns the key and whether it is the
/// development key.
///
/// # Errors
/// A bad key file, no key without `dev_key`, or an invalid built-in key.
pub fn firmware_key(pubkey: Option<&Path>, dev_key: bool) -> Result<(PublicKey, bool), SimError> {
    if let Some(p) = pubkey {
        return Ok((read_public_key(p)?, false));
    }
    let key = crate::built_in_key().ok_or(SimError::BuiltInKey)?;
    let is_dev = crate::BUILT_IN_KEY == *hwirl_core::image::example_public_key().as_bytes();
    if is_dev && !dev_key {
        return Err(SimError::NoKey);
    }
    Ok((key, is_dev))
}

/// The warning every boot with the development key prints.
pub const DEV_KEY_WARNING: &str = "hwirl-fw: WARNING: images are checked against the development key, \
whose secret is public: any image signed with it boots (give --pubkey KEY.pub)";

/// Call `$f::<W>` with the model's write size as the const parameter.
macro_rules! with_write_size {
    ($model:expr, $f:ident ( $($arg:expr),* )) => {
        match $model.write_size {
            1 => $f::<1>($($arg),*),
            4 => $f::<4>($($arg),*),
            8 => $f::<8>($($arg),*),
            w => Err(SimError::WriteSize(w)),
        }
    };
}
pub(crate) use with_write_size;

/// Where `hwirl-fw serve` listens.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Transport {
    /// SMP over UDP on a loopback address.
    Udp(SocketAddr),
    /// SMP serial framing on a new pseudo-terminal (its path is logged).
    SerialPty,
}

/// What `hwirl-fw serve` runs with.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// The flash file.
    pub flash: PathBuf,
    /// The key images are checked with.
    pub key: PublicKey,
    /// Whether it is the development key (a warning at every boot).
    pub dev_key: bool,
    /// The flash model.
    pub model: FlashModel,
    /// Faults injected into the link.
    pub faults: LinkFaults,
    /// Where to listen.
    pub transport: Transport,
    /// Stop after this many resets and [`LINGER`] of quiet (`None`: serve until killed).
    pub resets: Option<u32>,
}

/// How long `serve` goes on answering after its last reset, until its clients are quiet.
pub const LINGER: std::time::Duration = std::time::Duration::from_millis(500);

/// Bind a UDP socket on `addr`, refusing anything but a loopback address.
///
/// # Errors
/// A non-loopback address, or the bind failed.
pub fn bind_loopback(addr: SocketAddr) -> Result<UdpSocket, SimError> {
    if !addr.ip().is_loopback() {
        return Err(SimError::NotLoopback(addr));
    }
    UdpSocket::bind(addr).map_err(io(format!("cannot listen on udp {addr}")))
}

/// Serve SMP as `config` says, logging each boot, the pty path and each reset to `log`.
/// The flash file stays locked while this runs.
///
/// # Errors
/// The flash file cannot be opened (or is locked), the address cannot be bound, a
/// socket, pty or log write fails.
pub fn serve(config: &ServeConfig, log: &mut dyn Write) -> Result<(), SimError> {
    with_write_size!(config.model, serve_with(config, log))
}

/// Opens the flash file (created erased when missing) and boots the firmware from it, with
/// `buf` as its image buffer: what `serve` and `drive` both start with.
pub(crate) fn boot_file<const W: usize>(
    path: &Path,
    model: FlashModel,
    key: PublicKey,
    buf: &mut [u8],
) -> Result<Firmware<SimFlash<W>>, SimError> {
    let flash = SimFlash::<W>::open(path, FLASH_LEN, model.erased, model.seed)?;
    let platform = Platform {
        key,
        erased: model.erased,
    };
    Ok(Firmware::start(flash, platform, buf)?)
}

pub(crate) fn logw(log: &mut dyn Write, line: &str) -> Result<(), SimError> {
    writeln!(log, "{line}")
        .and_then(|()| log.flush())
        .map_err(io("log"))
}

pub(crate) fn log_boot<F: NorFlash>(
    log: &mut dyn Write,
    dev_key: bool,
    fw: &Firmware<F>,
) -> Result<(), SimError> {
    if dev_key {
        logw(log, DEV_KEY_WARNING)?;
    }
    logw(log, &format!("hwirl-fw: booted {}", fw.booted().boot))?;
    // Each slot that holds something the firmware does not boot, and why.
    for (slot, state) in Slot::ALL.into_iter().zip(fw.booted().slots) {
        if matches!(
            state,
            SlotState::Incomplete
                | SlotState::Invalid { .. }
                | SlotState::Revoked { .. }
                | SlotState::Attempted { .. }
        ) {
            logw(
                log,
                &format!("hwirl-fw: slot {slot}: {}", slot_text(&state)),
            )?;
        }
    }
    Ok(())
}

/// Log what a request or a reset changed: a refused upload and its reason, a self-test's
/// outcome, a raised security counter (`counter` is the one before).
pub(crate) fn log_events<F: NorFlash>(
    log: &mut dyn Write,
    fw: &mut Firmware<F>,
    refused: Option<(Refusal, &str)>,
    counter: u64,
) -> Result<(), SimError> {
    if let Some((r, from)) = refused {
        logw(log, &format!("hwirl-fw: upload from {from} refused: {r}"))?;
    }
    if let Some(t) = fw.take_self_test() {
        let outcome = if t.passed {
            "passed: confirmed"
        } else {
            "failed: reverted"
        };
        logw(
            log,
            &format!("hwirl-fw: self-test of sequence {} {outcome}", t.sequence),
        )?;
    }
    if fw.booted().counter > counter {
        logw(
            log,
            &format!(
                "hwirl-fw: security counter raised from {counter} to {}",
                fw.booted().counter
            ),
        )?;
    }
    Ok(())
}

/// Log what serving one datagram led to (a reset and the boot after it, the events, as
/// [`log_events`]; `counter` is the security counter before); returns whether it reset.
pub(crate) fn log_served<F: NorFlash>(
    log: &mut dyn Write,
    dev_key: bool,
    fw: &mut Firmware<F>,
    served: &Served,
    counter: u64,
) -> Result<bool, SimError> {
    if served.answered.reset {
        logw(log, &format!("hwirl-fw: reset by {}", served.peer))?;
        log_boot(log, dev_key, fw)?;
    }
    let peer = served.peer.to_string();
    let refused = served.answered.refused.map(|r| (r, peer.as_str()));
    log_events(log, fw, refused, counter)?;
    Ok(served.answered.reset)
}

fn serve_with<const W: usize>(config: &ServeConfig, log: &mut dyn Write) -> Result<(), SimError> {
    // The port first: a bad or busy address must not create a flash file.
    let (mut socket, mut pty) = (None, None);
    match &config.transport {
        Transport::Udp(addr) => socket = Some(bind_loopback(*addr)?),
        Transport::SerialPty => {
            pty = Some(Pty::open().map_err(io("cannot open a pseudo-terminal"))?);
        }
    }
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let mut fw = boot_file::<W>(&config.flash, config.model, config.key, &mut buf)?;
    let mut clock = StdClock::new();
    log_boot(log, config.dev_key, &fw)?;
    let mut resets = 0u32;
    let done = |resets: u32| config.resets.is_some_and(|n| resets >= n);
    if let Some(socket) = socket {
        {
            let mut udp = UdpEndpoint::new(socket, config.faults).map_err(io("socket options"))?;
            let at = udp.local_addr().map_err(io("socket address"))?;
            logw(log, &format!("hwirl-fw: SMP over UDP on {at}"))?;
            let mut quiet = None;
            // After the last reset, go on answering until the clients are quiet for
            // `LINGER` (a client reads the state after its reset).
            while quiet.is_none_or(|q: Instant| q.elapsed() < LINGER) {
                if quiet.is_none() && done(resets) {
                    quiet = Some(Instant::now());
                }
                let counter = fw.booted().counter;
                let Some(served) = udp
                    .poll(&mut fw, &mut buf, &mut clock)
                    .map_err(io(format!("udp {at}")))?
                else {
                    continue;
                };
                if quiet.is_some() {
                    quiet = Some(Instant::now());
                }
                resets += u32::from(log_served(log, config.dev_key, &mut fw, &served, counter)?);
            }
            if udp.dropped() > 0 {
                logw(
                    log,
                    &format!("hwirl-fw: link faults dropped {} datagrams", udp.dropped()),
                )?;
            }
        }
    }
    if let Some(pty) = pty {
        {
            logw(
                log,
                &format!("hwirl-fw: SMP serial on {}", pty.path().display()),
            )?;
            let mut link = FaultyLink::new(pty, config.faults);
            let mut endpoint = SerialEndpoint::new();
            let mut quiet = None;
            while quiet.is_none_or(|q: Instant| q.elapsed() < LINGER) {
                if quiet.is_none() && done(resets) {
                    quiet = Some(Instant::now());
                }
                let counter = fw.booted().counter;
                match endpoint.poll(&mut fw, &mut link, &mut buf, &mut clock) {
                    Ok(n) if n > 0 && quiet.is_some() => quiet = Some(Instant::now()),
                    Ok(_) => {}
                    // A client that stopped reading: its answer is dropped, the port stays.
                    Err(SerialError::Io) => endpoint.link_reset(),
                    Err(_) => return Err(SimError::Closed),
                }
                if endpoint.resets() > resets {
                    resets = endpoint.resets();
                    logw(log, "hwirl-fw: reset over the serial port")?;
                    log_boot(log, config.dev_key, &fw)?;
                }
                let refused = endpoint.take_refused().map(|r| (r, "the serial port"));
                log_events(log, &mut fw, refused, counter)?;
            }
            let c = link.counts();
            if c != FaultCounts::default() {
                logw(
                    log,
                    &format!(
                        "hwirl-fw: link faults dropped {}, duplicated {}, corrupted {} bytes",
                        c.dropped, c.duplicated, c.corrupted
                    ),
                )?;
            }
        }
    }
    Ok(())
}

/// Slot states as words, for reports.
pub fn slot_text(state: &SlotState) -> String {
    match state {
        SlotState::Empty => "empty".to_string(),
        SlotState::Incomplete => "incomplete (an update that did not finish)".to_string(),
        SlotState::Invalid { error } => format!("invalid: {error}"),
        SlotState::Staged { sequence } => {
            format!("sequence {sequence}, staged (not marked for a test: never boots)")
        }
        SlotState::Revoked { sequence, counter } => {
            format!("sequence {sequence}, below the security counter {counter} (never boots)")
        }
        SlotState::Pending { sequence } => format!("sequence {sequence}, pending its test boot"),
        SlotState::Attempted { sequence } => {
            format!("sequence {sequence}, tested but not confirmed (reverted)")
        }
        SlotState::Confirmed { sequence } => format!("sequence {sequence}, confirmed"),
    }
}
