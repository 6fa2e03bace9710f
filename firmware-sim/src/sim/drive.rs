//! `hwirl-fw drive` as a library function: boot from the flash file, drive the simulated
//! highway with the booted image (its self-test first when it is new), report telemetry.

use std::path::PathBuf;
#[allow(unused_imports)]
use std::prelude::rust_2024::*;
use std::string::ToString;
use std::time::Instant;
use std::vec::Vec;

use embedded_storage::nor_flash::NorFlash;
use hwirl_core::highway::{Action, State, TrafficModel};
use hwirl_core::image::{MAX_IMAGE_LEN, PublicKey};
use hwirl_core::simulator::DriveSummary;
use hwirl_core::style::Policy;
use hwirl_core::wire::Boot;
use serde::Serialize;

use crate::control::{Controller, SELF_TEST_STEPS, timed_step};
use crate::firmware::Firmware;
use crate::sim::pty::StdClock;
use crate::sim::run::{FlashModel, SimError, boot_file, with_write_size};
/// What `hwirl-fw drive` runs with.
#[derive(Clone, Debug)]
pub struct DriveConfig {
    /// The flash file.
    pub flash: PathBuf,
    /// The key images are checked with.
    pub key: PublicKey,
    /// The flash model.
    pub model: FlashModel,
    /// Control steps to drive.
    pub ticks: u32,
    /// Traffic seed.
    pub seed: u64,
    /// Keep every step's state and action in [`DriveRun::trajectory`] (tests compare it
    /// with the host's drive); without it the drive is summarised as it runs and holds no
    /// trajectory, whatever its length.
    pub record_trajectory: bool,
}

/// The telemetry `hwirl-fw drive` prints. `seed` and the fields of [`DriveSummary`]'s
/// record (`steps`, `collisions`, `collision_rate`, `off_road_fraction`,
/// `lane_fraction`, flattened in after `seed`) mean what they mean in
/// `hwirl drive --json`: both print the one record declared in `hwirl_core::simulator`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Telemetry {
    /// `image` or `fallback`.
    pub boot: &'static str,
    /// The booted slot (`A` or `B`).
    pub slot: Option<String>,
    /// The booted image's sequence number.
    pub sequence: Option<u64>,
    /// The booted image's style name.
    pub style: Option<String>,
    /// The self-test of a new image during this drive: `passed` (and confirmed),
    /// `failed` (reverted), or absent for a confirmed image or the fallback.
    pub self_test: Option<&'static str>,
    /// The traffic seed.
    pub seed: u64,
    /// Steps, collisions and time per lane of the drive (serialized as its fields).
    #[serde(flatten)]
    pub drive: DriveSummary,
    /// The style deviation at the end of the drive, when the image has a projection.
    pub style_deviation: Option<f32>,
    /// Policy lookups per second (the lookup alone, over all 5000 states).
    pub lookups_per_second: f64,
    /// Control steps per second (lookup, style tracking, simulator step).
    pub steps_per_second: f64,
    /// RAM of the firmware state and the control loop (`core::mem::size_of`), no heap.
    pub firmware_state_bytes: usize,
    /// RAM of the image buffer (holds the largest image).
    pub image_buffer_bytes: usize,
}

impl Telemetry {
    /// The human-readable report.
    pub fn text(&self) -> String {
        let booted = match (&self.slot, self.sequence, &self.style) {
            (Some(slot), Some(seq), Some(style)) => {
                format!("slot {slot}, sequence {seq}, style {style}")
            }
            _ => "no valid image: fallback policy (stay in lane, evade imminent collisions)"
                .to_string(),
        };
        let mut s = format!("booted: {booted}\n");
        if let Some(t) = self.self_test {
            s += &format!("self-test: {t}\n");
        }
        s += &format!("drive: seed {}, {}\n", self.seed, self.drive);
        s += &match self.style_deviation {
            Some(d) => format!("style deviation: {d:.5}\n"),
            None => "style deviation: n/a (no projection in the image)\n".to_string(),
        };
        s += &format!(
            "speed: {:.0} lookups/s, {:.0} control steps/s\nRAM: {} bytes of firmware state, \
             {} bytes of image buffer\n",
            self.lookups_per_second,
            self.steps_per_second,
            self.firmware_state_bytes,
            self.image_buffer_bytes
        );
        s
    }
}

/// A drive's telemetry and its trajectory (`(state, action)` per step).
#[derive(Clone, Debug)]
pub struct DriveRun {
    /// The telemetry.
    pub telemetry: Telemetry,
    /// The state and action of every step (empty unless
    /// [`DriveConfig::record_trajectory`]).
    pub trajectory: Vec<(State, Action)>,
}

/// Boot from the flash file and drive (see [`DriveConfig`]).
///
/// # Errors
/// The flash file cannot be opened, or a flash operation fails.
pub fn drive(config: &DriveConfig) -> Result<DriveRun, SimError> {
    with_write_size!(config.model, drive_with(config))
}

fn drive_with<const W: usize>(config: &DriveConfig) -> Result<DriveRun, SimError> {
    let mut buf = std::vec![0u8; MAX_IMAGE_LEN];
    let fw = boot_file::<W>(&config.flash, config.model, config.key, &mut buf)?;
    drive_firmware(
        fw,
        &mut buf,
        config.ticks,
        config.seed,
        config.record_trajectory,
    )
}

/// Drive with a started firmware: the first [`SELF_TEST_STEPS`] steps of a new image are
/// its self-test (timed against the control period); it is confirmed when they pass, and
/// reverted (the drive starts over with what boots then) when one overruns. The
/// trajectory is kept only when `record` is set.
///
/// # Errors
/// A flash error while confirming or rebooting.
pub fn drive_firmware<F: NorFlash>(
    mut fw: Firmware<F>,
    buf: &mut [u8],
    ticks: u32,
    seed: u64,
    record: bool,
) -> Result<DriveRun, SimError>
where
    SimError: From<F::Error>,
{
    let mut clock = StdClock::new();
    let mut self_test = None;
    loop {
        let testing = matches!(
            fw.booted().boot,
            Boot::Image {
                confirmed: false,
                ..
            }
        );
        let mut trajectory = Vec::new();
        let mut keep = |sa| {
            if record {
                trajectory.push(sa);
            }
        };
        let mut overran = false;
        let (summary, deviation, steps_per_second, lookups_per_second, controller_bytes) = {
            let pilot = fw.pilot(buf);
            let mut c = Controller::new(pilot, TrafficModel::DEFAULT, seed);
            let start = Instant::now();
            for t in 0..ticks {
                if testing && t < SELF_TEST_STEPS {
                    match timed_step(&mut c, &mut clock) {
                        Ok(sa) => keep(sa),
                        Err(_) => {
                            overran = true;
                            break;
                        }
                    }
                } else {
                    keep(c.step());
                }
            }
            let secs = start.elapsed().as_secs_f64().max(1e-9);
            let lookups = lookup_rate(&pilot);
            (
                *c.summary(),
                c.style_deviation(),
                f64::from(ticks) / secs,
                lookups,
                core::mem::size_of_val(&c),
            )
        };
        if overran {
            self_test = Some("failed");
            fw.reboot(buf)?;
            continue;
        }
        if testing && ticks >= SELF_TEST_STEPS {
            self_test = Some(if fw.confirm()? { "passed" } else { "failed" });
        }
        let booted = fw.booted();
        let (boot, slot, sequence, style) = match &booted.boot {
            Boot::Image {
                slot,
                sequence,
                style,
                ..
            } => (
                "image",
                Some(slot.to_string()),
                Some(*sequence),
                Some(style.as_str().to_string()),
            ),
            Boot::Fallback => ("fallback", None, None, None),
        };
        let telemetry = Telemetry {
            boot,
            slot,
            sequence,
            style,
            self_test,
            seed,
            drive: summary,
            style_deviation: deviation,
            lookups_per_second,
            steps_per_second,
            firmware_state_bytes: core::mem::size_of::<Firmware<F>>() + controller_bytes,
            image_buffer_bytes: buf.len(),
        };
        return Ok(DriveRun {
            telemetry,
            trajectory,
        });
    }
}

/// Policy lookups per second: 20 passes over all 5000 states.
fn lookup_rate<P: Policy>(pilot: &P) -> f64 {
    let states: Vec<State> = State::all().collect();
    let start = Instant::now();
    let mut acc = 0u64;
    for _ in 0..20 {
        for &s in &states {
            acc += u64::from(std::hint::black_box(pilot.action(std::hint::black_box(s))).index());
        }
    }
    std::hint::black_box(acc);
    (20 * states.len()) as f64 / start.elapsed().as_secs_f64().max(1e-9)
}
