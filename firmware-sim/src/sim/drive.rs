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
use hwirl_core::image::{MAX_IMAGE_LEN, PublicKey, sha256};
use hwirl_core::planner::{PLAN_BUFFERS_LEN, PlanBuffers};
use hwirl_core::simulator::DriveSummary;
use hwirl_core::style::{Policy, Style};
use hwirl_core::wire::Boot;
use serde::Serialize;

use crate::control::{Controller, Pilot, SELF_TEST_STEPS, timed_replanning_step, timed_step};
use crate::firmware::Firmware;
use crate::replan::{ReplanConfig, Replanner};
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
    /// The traffic the simulated highway runs (`--traffic`; default
    /// [`TrafficModel::DEFAULT`]).
    pub traffic: TrafficModel,
    /// Re-plan on board (`--replan`) with these settings; `None`: the image's table
    /// drives the whole drive.
    pub replan: Option<ReplanConfig>,
}

/// What re-planning did in a drive (`hwirl-fw drive --replan`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplanTelemetry {
    /// Plans finished and switched to.
    pub replans: u32,
    /// Plans started.
    pub started: u32,
    /// Sweeps of the last finished plan.
    pub last_sweeps: u32,
    /// The step at which the first plan started (the estimate left the band).
    pub first_start_step: Option<u32>,
    /// The step after which the first finished plan's policy drove.
    pub first_switch_step: Option<u32>,
    /// The step after which the last finished plan's policy drove.
    pub last_switch_step: Option<u32>,
    /// The estimate at the end, per road lane `[arrival, closing]` in parts per million.
    pub estimate_ppm: [[u32; 2]; 3],
    /// The traffic the driving policy was planned for at the end, in ppm.
    pub planned_ppm: [[u32; 2]; 3],
    /// The traffic the first finished plan was planned for, per road lane `[arrival,
    /// closing]`, exactly (the estimate when it started): `hwirl replan --traffic` with
    /// these numbers plans what the firmware planned then, from the same cold start.
    pub first_plan_traffic: Option<[[f64; 2]; 3]>,
    /// SHA-256 of the first finished plan's packed policy, hex.
    pub first_plan_sha256: Option<String>,
    /// Sweeps of the first finished plan.
    pub first_plan_sweeps: Option<u32>,
    /// SHA-256 of the driving plan's packed policy (1,500 bytes, the image format's
    /// policy groups) at the end, hex; `None` while the image's table drives.
    pub policy_sha256: Option<String>,
    /// Agreement of the actions with the image's style rule (when its name is one of the
    /// 19 styles) over the steps the image's table drove.
    pub table_agreement: Option<f64>,
    /// The same over the steps a re-planned policy drove.
    pub replanned_agreement: Option<f64>,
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
    /// Re-planning, when the drive re-planned on board (`--replan`, an image with a
    /// reward).
    pub replan: Option<ReplanTelemetry>,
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
        if let Some(r) = &self.replan {
            let lanes = |t: &[[u32; 2]; 3]| {
                t.iter()
                    .map(|[p, v]| {
                        std::format!("{:.3}/{:.3}", f64::from(*p) / 1e6, f64::from(*v) / 1e6)
                    })
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            let when = |s: Option<u32>| s.map_or("never".to_string(), |s| std::format!("step {s}"));
            s += &std::format!(
                "re-planning: {} plans finished ({} started; first started {}, first switched \
                 {}, last switched {}), last plan {} sweeps\ntraffic estimate (p/v per lane): {}; \
                 planned for {}\n",
                r.replans,
                r.started,
                when(r.first_start_step),
                when(r.first_switch_step),
                when(r.last_switch_step),
                r.last_sweeps,
                lanes(&r.estimate_ppm),
                lanes(&r.planned_ppm)
            );
        }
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
    drive_firmware(fw, &mut buf, config)
}

/// Agreement counts of a drive with a style rule, split by who drove.
#[derive(Default)]
struct Agreement {
    table: (u32, u32),
    replanned: (u32, u32),
}

impl Agreement {
    fn record(&mut self, rule: Option<Style>, (state, action): (State, Action), replanned: bool) {
        if let Some(style) = rule {
            let slot = if replanned {
                &mut self.replanned
            } else {
                &mut self.table
            };
            slot.0 += u32::from(style.action(state) == action);
            slot.1 += 1;
        }
    }

    fn fraction((agree, steps): (u32, u32)) -> Option<f64> {
        (steps > 0).then(|| f64::from(agree) / f64::from(steps))
    }
}

/// What re-planning's telemetry is gathered from, step by step, in `drive` and in `run`:
/// the first finished plan and the agreement with the image's style rule.
#[derive(Default)]
pub(crate) struct ReplanRecord {
    agreement: Agreement,
    /// The traffic, policy digest and sweeps of the first finished plan.
    first_plan: Option<([[f64; 2]; 3], String, u32)>,
}

impl ReplanRecord {
    /// Note the first plan that finished, once `replanner` has one.
    pub(crate) fn note_plan(&mut self, replanner: &Replanner<'_, '_>) {
        if self.first_plan.is_none()
            && let Some(p) = replanner.policy()
        {
            let t = replanner.planned().lanes().map(|l| [l.arrival, l.closing]);
            let sweeps = replanner.status().last_sweeps;
            self.first_plan = Some((t, digest(p.as_bytes()), sweeps));
        }
    }

    /// Record a step's state and action against `rule` (`replanned`: a plan, not the
    /// image's table, chose the action).
    pub(crate) fn record_step(
        &mut self,
        rule: Option<Style>,
        sa: (State, Action),
        replanned: bool,
    ) {
        self.agreement.record(rule, sa, replanned);
    }

    /// The telemetry of `replanner` and of the steps recorded.
    pub(crate) fn telemetry(&self, replanner: &Replanner<'_, '_>) -> ReplanTelemetry {
        let status = replanner.status();
        let first = self.first_plan.as_ref();
        ReplanTelemetry {
            replans: status.replans,
            started: status.started,
            last_sweeps: status.last_sweeps,
            first_start_step: status.first_start_step,
            first_switch_step: status.first_switch_step,
            last_switch_step: status.last_switch_step,
            estimate_ppm: replanner.estimator().estimate_ppm(),
            planned_ppm: ppm(replanner.planned()),
            first_plan_traffic: first.map(|f| f.0),
            first_plan_sha256: first.map(|f| f.1.clone()),
            first_plan_sweeps: first.map(|f| f.2),
            policy_sha256: replanner.policy().map(|p| digest(p.as_bytes())),
            table_agreement: Agreement::fraction(self.agreement.table),
            replanned_agreement: Agreement::fraction(self.agreement.replanned),
        }
    }
}

/// The style rule a pilot's actions are compared with: the image's style when its name
/// is one of the 19 styles.
pub(crate) fn style_rule(pilot: &Pilot<'_>) -> Option<Style> {
    match pilot {
        Pilot::Image(image) => Style::from_name(image.style_name()),
        Pilot::Fallback => None,
    }
}

/// SHA-256 of `bytes` in hex.
fn digest(bytes: &[u8]) -> std::string::String {
    sha256(bytes)
        .iter()
        .map(|b| std::format!("{b:02x}"))
        .collect()
}

fn ppm(t: &TrafficModel) -> [[u32; 2]; 3] {
    let ppm = |x: f64| (x * 1e6).round() as u32;
    t.lanes().map(|l| [ppm(l.arrival), ppm(l.closing)])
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
    config: &DriveConfig,
) -> Result<DriveRun, SimError>
where
    SimError: From<F::Error>,
{
    let (ticks, seed, record) = (config.ticks, config.seed, config.record_trajectory);
    let mut clock = StdClock::new();
    let mut self_test = None;
    // Static on a controller; one allocation here, reused (and forgotten) at each boot.
    let mut plan_buffers = std::boxed::Box::new(PlanBuffers::new());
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
        let (summary, deviation, steps_per_second, lookups_per_second, controller_bytes, replan) = {
            let pilot = fw.pilot(buf);
            let mut replanner = match (config.replan, pilot) {
                (Some(rc), Pilot::Image(image)) => {
                    Replanner::new(&image, &mut plan_buffers, rc).map_err(SimError::Replan)?
                }
                _ => None,
            };
            let rule = style_rule(&pilot);
            let mut record = ReplanRecord::default();
            let mut c = Controller::new(pilot, config.traffic, seed);
            let start = Instant::now();
            for t in 0..ticks {
                let replanned = replanner.as_ref().is_some_and(|r| r.policy().is_some());
                let timed = testing && t < SELF_TEST_STEPS;
                let step = match (&mut replanner, timed) {
                    (Some(r), true) => timed_replanning_step(&mut c, r, &mut clock),
                    (Some(r), false) => Ok(c.step_replanning(r)),
                    (None, true) => timed_step(&mut c, &mut clock),
                    (None, false) => Ok(c.step()),
                };
                if let Some(r) = &replanner {
                    record.note_plan(r);
                }
                match step {
                    Ok(sa) => {
                        record.record_step(rule, sa, replanned);
                        keep(sa);
                    }
                    Err(_) => {
                        overran = true;
                        break;
                    }
                }
            }
            let secs = start.elapsed().as_secs_f64().max(1e-9);
            let lookups = lookup_rate(&pilot);
            let replan = replanner.as_ref().map(|r| record.telemetry(r));
            (
                *c.summary(),
                c.style_deviation(),
                f64::from(ticks) / secs,
                lookups,
                core::mem::size_of_val(&c)
                    + replanner
                        .as_ref()
                        .map_or(0, |r| core::mem::size_of_val(r) + PLAN_BUFFERS_LEN),
                replan,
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
            replan,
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
