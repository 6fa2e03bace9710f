//! `hwirl-fw run`: the vehicle drives while it is managed. One cooperative main loop (see
//! [`crate::schedule`] for its order and timing rule) runs the control step at its period
//! and serves SMP over UDP and the pseudo-terminal at once; this harness feeds it the wall
//! clock and what arrives on the ports, and waits on both ports at once (`poll`) until the
//! next arrival or the next step's time.
//!
//! An upload, a test and a confirm happen while the car drives; the swap happens at the
//! reset: the firmware reboots (a pending image runs its self-test and is confirmed or
//! reverted), and the car drives on with what booted, on the same highway, its drive
//! summary continued.
//!
//! With re-planning on ([`RunConfig::replan`]), an image with a reward estimates its
//! traffic at every step and, when the estimate leaves the band, plans in the loop's
//! background slice ([`Schedule::slice`]); a finished plan drives from the next step on
//! and is logged. Every boot starts from the image's table again (a new re-planner on
//! forgotten plan buffers). The SMP statistics' `replan` group, [`RunReport::replan`]
//! and [`RunReport::replan_telemetry`] (`hwirl-fw run --json`) report it.
//!
//! Two image buffers: the running image, which the control loop borrows for as long as it
//! runs, and the firmware's working buffer, which the last chunk of an upload reads the
//! new image into (and then the running image back). On a direct-XIP vehicle (the mode the
//! firmware reports) the first is the memory-mapped slot itself, read in place; the
//! simulator's flash is a file, so it is a copy.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::time::{Duration, Instant};
#[allow(unused_imports)]
use std::{format, vec};

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::highway::TrafficModel;
use hwirl_core::image::{MAX_IMAGE_LEN, PublicKey};
use hwirl_core::planner::PlanBuffers;
use hwirl_core::simulator::{DriveSummary, Simulator};
use rustix::event::{PollFd, PollFlags, Timespec, poll};
use serde::Serialize;

use crate::control::{CONTROL_PERIOD_US, Controller, Pilot};
use crate::firmware::{Firmware, SerialEndpoint};
use crate::replan::{ReplanConfig, ReplanStatus, Replanner};
use crate::schedule::{Schedule, Worst};
use crate::serial::{Clock, SerialError};
use crate::sim::drive::{ReplanRecord, ReplanTelemetry, style_rule};
use crate::sim::link::{FaultyLink, LinkFaults};
use crate::sim::pty::{Pty, StdClock};
use crate::sim::run::{
    FlashModel, LINGER, SimError, bind_loopback, boot_file, io, log_boot, log_events, log_served,
    logw, with_write_size,
};
use crate::sim::udp::UdpEndpoint;

/// How long an answer on the serial port may wait for its client to read (then it is
/// dropped, and the port's partial frame forgotten): a client that writes but never reads
/// delays the loop by at most this per pass, not the `serve` harness's
/// [`WRITE_TIMEOUT`](crate::sim::pty::WRITE_TIMEOUT).
pub const SERIAL_WRITE_WAIT: Duration = Duration::from_millis(10);

/// What `hwirl-fw run` runs with.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// The flash file.
    pub flash: PathBuf,
    /// The key images are checked with.
    pub key: PublicKey,
    /// Whether it is the development key (a warning at every boot).
    pub dev_key: bool,
    /// The flash model.
    pub model: FlashModel,
    /// Faults injected into both links.
    pub faults: LinkFaults,
    /// Serve SMP over UDP on this loopback address.
    pub udp: Option<SocketAddr>,
    /// Serve SMP serial framing on a new pseudo-terminal.
    pub serial_pty: bool,
    /// Traffic seed of the drive.
    pub seed: u64,
    /// Stop after this many resets and [`LINGER`] of quiet (`None`: run until killed).
    pub resets: Option<u32>,
    /// The traffic the simulated highway runs (`--traffic`).
    pub traffic: TrafficModel,
    /// Re-plan on board (`--replan`) with these settings; `None`: the image's table
    /// drives.
    pub replan: Option<ReplanConfig>,
}

/// How a run drove.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    /// The whole drive, through every reset.
    pub drive: DriveSummary,
    /// Steps that ended after their period.
    pub overruns: u64,
    /// The worst step timings (see [`crate::schedule`]).
    pub worst: Worst,
    /// The sequence number of the image driving at the end (`None`: the fallback).
    pub sequence: Option<u64>,
    /// Resets done on the clients' request.
    pub resets: u32,
    /// Re-planning since the last boot, when the image driving at the end re-plans.
    pub replan: Option<ReplanStatus>,
    /// The same with the estimate, the first plan and the agreement with the style's
    /// rule since the last boot: the record `hwirl-fw drive --json` prints as `replan`.
    pub replan_telemetry: Option<ReplanTelemetry>,
}

/// What `hwirl-fw run --json` prints: the drive's record as `hwirl-fw drive --json` and
/// `hwirl drive --json` print it (flattened), the timing rule's figures, and re-planning
/// as `drive --json` prints it.
#[derive(Serialize)]
struct RunJson<'a> {
    #[serde(flatten)]
    drive: &'a DriveSummary,
    overruns: u64,
    worst_step_us: u64,
    worst_late_us: u64,
    worst_run_us: u64,
    sequence: Option<u64>,
    resets: u32,
    replan: Option<&'a ReplanTelemetry>,
}

impl Serialize for RunReport {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        RunJson {
            drive: &self.drive,
            overruns: self.overruns,
            worst_step_us: self.worst.step_us,
            worst_late_us: self.worst.late_us,
            worst_run_us: self.worst.run_us,
            sequence: self.sequence,
            resets: self.resets,
            replan: self.replan_telemetry.as_ref(),
        }
        .serialize(serializer)
    }
}

impl RunReport {
    /// The run's last log line.
    pub fn text(&self) -> String {
        format!(
            "hwirl-fw: drove {} steps ({} collisions); worst step {} us of the {CONTROL_PERIOD_US} \
             us period (started up to {} us late, ran up to {} us); {} overruns",
            self.drive.steps(),
            self.drive.collisions(),
            self.worst.step_us,
            self.worst.late_us,
            self.worst.run_us,
            self.overruns
        ) + &self.replan.map_or(String::new(), |r| {
            format!(
                "; {} plans finished since the last boot ({} started), last plan {} sweeps",
                r.replans, r.started, r.last_sweeps
            )
        })
    }
}

/// Boot, then drive at the control period while serving SMP on the ports `config`
/// names, logging as `serve` does; the last line is [`RunReport::text`].
///
/// # Errors
/// As `serve`: the flash file, an address, a socket, the pty or the log.
pub fn run(config: &RunConfig, log: &mut dyn Write) -> Result<RunReport, SimError> {
    with_write_size!(config.model, run_with(config, log))
}

/// The sequence number and slot of what runs (what a re-pilot is needed after).
fn running<F: NorFlash>(fw: &Firmware<F>) -> (Option<u64>, Option<hwirl_core::wire::Slot>) {
    (fw.booted().sequence(), fw.booted().slot())
}

/// Wait until a port has something or `wait` passes.
fn wait_for_ports(udp: Option<&UdpEndpoint>, pty: Option<&FaultyLink<Pty>>, wait: Duration) {
    if pty.is_some_and(FaultyLink::has_pending) {
        return;
    }
    let mut fds = Vec::with_capacity(2);
    if let Some(u) = udp {
        fds.push(PollFd::new(u.socket(), PollFlags::IN));
    }
    if let Some(p) = pty {
        fds.push(PollFd::new(p.inner(), PollFlags::IN));
    }
    let t = Timespec {
        tv_sec: wait.as_secs() as _,
        tv_nsec: wait.subsec_nanos() as _,
    };
    // An interrupted wait is a shorter one.
    let _ = poll(&mut fds, Some(&t));
}

fn run_with<const W: usize>(
    config: &RunConfig,
    log: &mut dyn Write,
) -> Result<RunReport, SimError> {
    if config.udp.is_none() && !config.serial_pty {
        return Err(SimError::Io {
            what: "run".to_owned(),
            error: std::io::Error::other("give --udp ADDR:PORT, --serial-pty or both"),
        });
    }
    // The ports first: a bad or busy address must not create a flash file.
    let mut udp = match config.udp {
        Some(addr) => {
            let u = UdpEndpoint::new(bind_loopback(addr)?, config.faults)
                .map_err(io("socket options"))?;
            u.socket()
                .set_nonblocking(true)
                .map_err(io("socket options"))?;
            Some(u)
        }
        None => None,
    };
    let mut pty = match config.serial_pty {
        true => {
            let mut p = Pty::open().map_err(io("cannot open a pseudo-terminal"))?;
            p.set_read_wait(Duration::ZERO);
            p.set_write_wait(SERIAL_WRITE_WAIT);
            Some(FaultyLink::new(p, config.faults))
        }
        false => None,
    };
    let mut work = vec![0u8; MAX_IMAGE_LEN];
    let mut image = vec![0u8; MAX_IMAGE_LEN];
    let mut fw = boot_file::<W>(&config.flash, config.model, config.key, &mut work)?;
    let mut clock = StdClock::new();
    log_boot(log, config.dev_key, &fw)?;
    // A pending image that booted at power-on runs its self-test, as after a reset.
    let counter = fw.booted().counter;
    fw.test_and_confirm(&mut work, &mut clock)?;
    log_events(log, &mut fw, None, counter)?;
    if let Some(u) = &udp {
        let at = u.local_addr().map_err(io("socket address"))?;
        logw(log, &format!("hwirl-fw: SMP over UDP on {at}"))?;
    }
    if let Some(p) = &pty {
        let path = p.inner().path().display();
        logw(log, &format!("hwirl-fw: SMP serial on {path}"))?;
    }
    let mut endpoint = SerialEndpoint::new();
    let mut schedule = Schedule::starting_at(clock.now_us());
    let mut drive = (
        Simulator::new(config.traffic, config.seed),
        DriveSummary::new(),
    );
    let (mut resets, mut serial_resets) = (0u32, 0u32);
    let mut quiet: Option<Instant> = None;
    // Static on a controller; forgotten at every boot (a new re-planner).
    let mut plan_buffers = Box::new(PlanBuffers::new());
    'boot: loop {
        let len = fw.booted().image_len;
        if let (Some(dst), Some(src)) = (image.get_mut(..len), work.get(..len)) {
            dst.copy_from_slice(src);
        }
        let booted = running(&fw);
        // A reset that boots the same image starts from its table too.
        let boot_resets = resets;
        let pilot = fw.pilot(&image);
        let mut replanner = match (config.replan, pilot) {
            (Some(rc), Pilot::Image(image)) => {
                Replanner::new(&image, &mut plan_buffers, rc).map_err(SimError::Replan)?
            }
            _ => None,
        };
        let rule = style_rule(&pilot);
        let mut record = ReplanRecord::default();
        let mut c = Controller::resume(pilot, drive);
        logw(
            log,
            &format!(
                "hwirl-fw: driving at {CONTROL_PERIOD_US} us per step while managed{}",
                match (&replanner, config.replan) {
                    (Some(_), _) => ", re-planning on board",
                    (None, Some(_)) => " (no image with a reward: it never re-plans)",
                    (None, None) => "",
                }
            ),
        )?;
        // Backups left for the background slice of this control period.
        let mut left = 0u32;
        loop {
            // 1. The control step, when due.
            let replanned = replanner.as_ref().is_some_and(|r| r.policy().is_some());
            let stepped = match &mut replanner {
                Some(r) => schedule.step_replanned_if_due(&mut c, r, &mut clock),
                None => schedule.step_if_due(&mut c, &mut clock),
            };
            if let Some((state, action)) = stepped {
                fw.report_drive(c.summary(), c.style_deviation());
                fw.record_step(state, action);
                if let Some(r) = &replanner {
                    fw.report_replan(r.stats());
                    left = r.budget();
                    record.record_step(rule, (state, action), replanned);
                }
            }
            // 2. The background slice: the plan under way, within the time left.
            if let Some(r) = &mut replanner
                && schedule.slice(r, &mut left, &mut clock)
            {
                fw.report_replan(r.stats());
                record.note_plan(r);
                logw(log, &replanned_text(r))?;
            }
            if quiet.is_none() && config.resets.is_some_and(|n| resets >= n) {
                quiet = Some(Instant::now());
            }
            if quiet.is_some_and(|q| q.elapsed() >= LINGER) {
                let report = RunReport {
                    drive: *c.summary(),
                    overruns: schedule.overruns(),
                    worst: schedule.worst(),
                    sequence: fw.booted().sequence(),
                    resets,
                    replan: replanner.as_ref().map(|r| *r.status()),
                    replan_telemetry: replanner.as_ref().map(|r| record.telemetry(r)),
                };
                logw(log, &report.text())?;
                return Ok(report);
            }
            // 3. The management endpoints: wait for an arrival or the next step.
            let wait = Duration::from_micros(schedule.wait_us(clock.now_us()));
            wait_for_ports(udp.as_ref(), pty.as_ref(), wait);
            let counter = fw.booted().counter;
            let mut heard = false;
            if let Some(u) = &mut udp
                && let Some(served) = u.poll(&mut fw, &mut work, &mut clock).map_err(io("udp"))?
            {
                heard = true;
                resets += u32::from(log_served(log, config.dev_key, &mut fw, &served, counter)?);
            }
            if let Some(link) = &mut pty {
                let counter = fw.booted().counter;
                match endpoint.poll(&mut fw, link, &mut work, &mut clock) {
                    Ok(n) => heard |= n > 0,
                    // A client that stopped reading: its answer is dropped, the port stays.
                    Err(SerialError::Io) => endpoint.link_reset(),
                    Err(_) => return Err(SimError::Closed),
                }
                if endpoint.resets() > serial_resets {
                    serial_resets = endpoint.resets();
                    resets += 1;
                    logw(log, "hwirl-fw: reset over the serial port")?;
                    log_boot(log, config.dev_key, &fw)?;
                }
                let refused = endpoint.take_refused().map(|r| (r, "the serial port"));
                log_events(log, &mut fw, refused, counter)?;
            }
            if heard && quiet.is_some() {
                quiet = Some(Instant::now());
            }
            if running(&fw) != booted || fw.booted().image_len != len || resets != boot_resets {
                drive = c.into_drive();
                continue 'boot;
            }
        }
    }
}

/// The log line of a plan that finished: what it planned for, its sweeps, and the step
/// from which it drives.
fn replanned_text(r: &Replanner<'_, '_>) -> String {
    let lanes = r
        .planned()
        .lanes()
        .map(|l| format!("{:.3}/{:.3}", l.arrival, l.closing))
        .join(" ");
    let status = r.status();
    format!(
        "hwirl-fw: re-planned for traffic (p/v per lane) {lanes} in {} sweeps (plan {} since \
         the boot); it drives after step {} of the boot",
        status.last_sweeps,
        status.replans,
        status.last_switch_step.unwrap_or(0)
    )
}
