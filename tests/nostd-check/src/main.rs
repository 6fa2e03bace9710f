//! The no_std link check.
//!
//! This program is `#![no_std]` and `#![no_main]` and brings its own `#[panic_handler]`.
//! If any crate it links (hwirl-core, the no_std part of hwirl-fw, or any of their
//! dependencies) pulled in `std`, the build fails with "duplicate lang item `panic_impl`",
//! because std defines that item too. It is built with `cargo build -p hwirl-nostd-check
//! --profile nostd` (only this package, so host features cannot unify into its
//! dependencies; `panic = "abort"`, so no unwinding runtime is asked for), then run: it
//! exercises the core and exits through a raw `exit` system call with status 0 when every
//! check passed. Linux x86_64 only, which is all CI has.
//!
//! Besides the MDP it checks the image path a vehicle runs: Ed25519 signature
//! verification, CRC, the packed policy lookup and the fixed-point style deviation, on the
//! committed example image of `core/IMAGE.md` and on an image built here without an
//! allocator. Then the firmware logic of `hwirl-fw` on an in-RAM NOR flash: boot of an
//! empty flash (the fallback), a whole update through SMP serial frames (image upload
//! chunks: commit; os reset: test boot, self-test, confirm), a reboot into the new image,
//! a drive with it, and a tampered image refused.
#![no_std]
#![no_main]

use embedded_storage::nor_flash::{
    ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash,
};
use hwirl_core::gap::GapGrid;
use hwirl_core::highway::{Action, Lane, LaneTraffic, STATES, State, TrafficModel};
use hwirl_core::image::EXAMPLE_SECRET_KEY;
use hwirl_core::image::{
    ImageBuilder, ImageError, POLICY_IMAGE_LEN, SigningKey, ValidImage, example_public_key,
};
use hwirl_core::planner::{PlanBuffers, PlanConfig, PlanReward, PlanStatus, Planner};
use hwirl_core::projection::StyleTracker;
use hwirl_core::simulator::{DriveSummary, Simulator};
use hwirl_core::style::{Policy, Style};
use hwirl_core::table::PackedPolicy;
use hwirl_core::wire::serial::{SerialDecoder, encode_frame};
use hwirl_core::wire::smp::{Request, Response, Upload, rc};
use hwirl_core::wire::{Boot, Slot, image_digest};
use hwirl_fw::boot::Platform;
use hwirl_fw::control::{Controller, Pilot};
use hwirl_fw::firmware::{Firmware, SerialEndpoint};
use hwirl_fw::layout::FLASH_LEN;
use hwirl_fw::serial::{Clock, Serial, SerialError};

/// The example image of core/IMAGE.md, as committed.
static EXAMPLE: &[u8] = include_bytes!("../../../core/testdata/example.hwi");
/// The example public key as SubjectPublicKeyInfo PEM (`imgtool getpub --encoding pem`).
static EXAMPLE_PUBLIC_PEM: &[u8] = include_bytes!("../../../core/testdata/example.pub.pem");

/// Exercise the core; return the process exit status (0: all checks passed).
fn checks() -> i32 {
    let traffic = TrafficModel::DEFAULT;
    // Every state index round-trips and every transition distribution sums to 1.
    for i in 0..STATES as u16 {
        let Some(s) = State::from_index(i) else {
            return 1;
        };
        if s.index() != i {
            return 2;
        }
        for a in Action::ALL {
            let total: f64 = traffic.transitions(s, a).iter().map(|&(_, p)| p).sum();
            if (total - 1.0).abs() > 1e-12 {
                return 3;
            }
        }
    }
    // A nice style never collides; an always style does over a long drive.
    let mut nice = DriveSummary::new();
    let mut always = DriveSummary::new();
    let mut sim_nice = Simulator::new(traffic, 7);
    let mut sim_always = Simulator::new(traffic, 7);
    for _ in 0..20_000 {
        hwirl_fw::control_step(&mut sim_nice, &Style::LN, &mut nice);
        let a = Style::LA.action(sim_always.state());
        always.record(sim_always.step(a));
    }
    if nice.collisions() != 0 || always.collisions() == 0 {
        return 4;
    }
    // Gaps in metres become the grid's distances (f32 arithmetic without std).
    let grid = GapGrid::DEFAULT;
    let s = grid.state(Lane::Middle, [Some(35.0), None, Some(-2.0)]);
    if State::new(Lane::Middle, [4, 9, 0]) != Some(s) || GapGrid::new(0.0, 1.0).is_ok() {
        return 5;
    }
    image_checks()
}

/// The signed image: verify, look up, track the style; refuse a damaged copy.
fn image_checks() -> i32 {
    let key = example_public_key();
    let Ok(image) = ValidImage::validate(EXAMPLE, &key) else {
        return 10;
    };
    if image.sequence() != 1 || image.style_name() != "LM3" {
        return 11;
    }
    if !State::all().all(|s| image.policy().action(s) == Style::LM3.action(s)) {
        return 12;
    }
    let Some(projection) = image.projection() else {
        return 13;
    };
    let mut tracker = StyleTracker::new(&projection);
    let mut sim = Simulator::new(TrafficModel::DEFAULT, 11);
    let mut summary = DriveSummary::new();
    for _ in 0..1_200 {
        let s = sim.state();
        let a = image.policy().action(s);
        tracker.record(&projection, s, a);
        summary.record(sim.step(a));
    }
    match tracker.deviation(&projection) {
        Some(d) if d.is_finite() && d >= 0.0 => {}
        _ => return 14,
    }
    // Build, sign and verify without an allocator, in a stack buffer.
    let signing = SigningKey::from_bytes(&[42; 32]);
    let policy = PackedPolicy::from_policy(&Style::MN);
    let mut buf = [0u8; POLICY_IMAGE_LEN];
    let built = ImageBuilder::new(&policy)
        .style("MN")
        .sequence(2)
        .write_signed(&mut buf, &signing);
    if built != Ok(POLICY_IMAGE_LEN) {
        return 15;
    }
    match ValidImage::validate(&buf, &signing.verifying_key()) {
        Ok(i) if State::all().all(|s| i.action(s) == Style::MN.action(s)) => {}
        _ => return 16,
    }
    if ValidImage::validate(&buf, &key) != Err(ImageError::KeyHash) {
        return 17;
    }
    // The PEM key parser, without an allocator: the example key as imgtool writes it.
    if hwirl_core::image::parse_public_key_pem(EXAMPLE_PUBLIC_PEM) != Ok(key) {
        return 19;
    }
    buf[500] ^= 0x04;
    if ValidImage::validate(&buf, &signing.verifying_key()) != Err(ImageError::Hash) {
        return 18;
    }
    planner_checks(&image)
}

/// On-board re-planning with the example image's projection reward, in slices, in
/// buffers on the stack (no allocator).
fn planner_checks(image: &ValidImage<'_>) -> i32 {
    let Some(reward) = PlanReward::of(image) else {
        return 30;
    };
    let dense = TrafficModel::new(
        [LaneTraffic {
            arrival: 0.8,
            closing: 0.9,
        }; 3],
    );
    let (Ok(dense), Some(projection)) = (dense, image.projection()) else {
        return 31;
    };
    let Ok(mut planner) = Planner::new(&reward, projection.gamma(), &dense, PlanConfig::default())
    else {
        return 32;
    };
    let mut buffers = PlanBuffers::new();
    let mut report = None;
    for _ in 0..100_000 {
        if let Ok(PlanStatus::Done(r)) = planner.step(&reward, &mut buffers, 250) {
            report = Some(r);
            break;
        }
    }
    match (report, buffers.policy()) {
        (Some(r), Some(_)) if r.converged() => firmware_checks(),
        _ => 33,
    }
}

/// A NOR flash in RAM that refuses what a chip refuses (misaligned, out of range, a write
/// to a word that is not erased).
struct RamFlash {
    data: [u8; FLASH_LEN],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RamFlashError(NorFlashErrorKind);

impl NorFlashError for RamFlashError {
    fn kind(&self) -> NorFlashErrorKind {
        self.0
    }
}

impl ErrorType for RamFlash {
    type Error = RamFlashError;
}

impl RamFlash {
    fn range(&self, offset: u32, len: usize) -> Result<core::ops::Range<usize>, RamFlashError> {
        let start = offset as usize;
        match start.checked_add(len) {
            Some(end) if end <= self.data.len() => Ok(start..end),
            _ => Err(RamFlashError(NorFlashErrorKind::OutOfBounds)),
        }
    }
}

impl ReadNorFlash for RamFlash {
    const READ_SIZE: usize = 1;
    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), RamFlashError> {
        let r = self.range(offset, bytes.len())?;
        bytes.copy_from_slice(&self.data[r]);
        Ok(())
    }
    fn capacity(&self) -> usize {
        self.data.len()
    }
}

impl NorFlash for RamFlash {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = 4096;
    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), RamFlashError> {
        if !offset.is_multiple_of(4) || !bytes.len().is_multiple_of(4) {
            return Err(RamFlashError(NorFlashErrorKind::NotAligned));
        }
        let r = self.range(offset, bytes.len())?;
        if self.data[r.clone()].iter().any(|&b| b != 0xff) {
            return Err(RamFlashError(NorFlashErrorKind::Other));
        }
        self.data[r].copy_from_slice(bytes);
        Ok(())
    }
    fn erase(&mut self, from: u32, to: u32) -> Result<(), RamFlashError> {
        if !from.is_multiple_of(4096) || !to.is_multiple_of(4096) || to < from {
            return Err(RamFlashError(NorFlashErrorKind::NotAligned));
        }
        let r = self.range(from, (to - from) as usize)?;
        self.data[r].fill(0xff);
        Ok(())
    }
}

/// The last answer the firmware sent: an upload offset, an error code, or another success.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Last {
    Off(u32),
    Err(u16),
    Ok,
}

/// A serial port fed from a buffer of frames, collecting what the firmware sends.
struct Loopback {
    input: [u8; 8192],
    len: usize,
    pos: usize,
    decoder: SerialDecoder,
    last: Option<Last>,
}

impl Serial for Loopback {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SerialError> {
        let n = (self.len - self.pos).min(buf.len()).min(7); // odd sizes: lines split
        buf[..n].copy_from_slice(&self.input[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        for &b in bytes {
            if let Some(Ok(packet)) = self.decoder.push(b) {
                self.last = match Response::decode(packet) {
                    Ok((_, Response::Upload { off, .. })) => Some(Last::Off(off)),
                    Ok((_, Response::Error { rc, .. })) => Some(Last::Err(rc)),
                    Ok(_) => Some(Last::Ok),
                    Err(_) => None,
                };
            }
        }
        Ok(())
    }
}

impl Loopback {
    fn send(&mut self, seq: u8, request: Request<'_>) {
        let mut packet = [0u8; 1024];
        let Ok(n) = request.encode(seq, &mut packet) else {
            return;
        };
        let (input, len) = (&mut self.input, &mut self.len);
        let _ = encode_frame(&packet[..n], &mut |line: &[u8]| {
            let end = *len + line.len();
            if end > input.len() {
                return Err(());
            }
            input[*len..end].copy_from_slice(line);
            *len = end;
            Ok(())
        });
    }
}

/// A clock that advances 1 us per reading.
struct Ticks(u64);

impl Clock for Ticks {
    fn now_us(&mut self) -> u64 {
        self.0 += 1;
        self.0
    }
}

/// Flash `image` through serial frames (upload, then reset); the answer to the last
/// upload chunk, and whether the reset was answered.
fn update(fw: &mut Firmware<RamFlash>, image: &[u8], buf: &mut [u8]) -> Option<(Last, bool)> {
    let mut endpoint = SerialEndpoint::new();
    let mut clock = Ticks(0);
    let mut link = Loopback {
        input: [0; 8192],
        len: 0,
        pos: 0,
        decoder: SerialDecoder::new(),
        last: None,
    };
    let sha = image_digest(image);
    for (i, c) in image.chunks(512).enumerate() {
        let first = i == 0;
        let u = Upload {
            image: 0,
            off: (i * 512) as u32,
            data: c,
            len: first.then_some(image.len() as u32),
            sha: first.then_some(sha),
            upgrade: false,
        };
        link.send(i as u8, Request::Upload(u));
    }
    while link.pos < link.len {
        endpoint.poll(fw, &mut link, buf, &mut clock).ok()?;
    }
    let uploaded = link.last?;
    link.len = 0;
    link.pos = 0;
    link.last = None;
    link.send(100, Request::Reset);
    while link.pos < link.len {
        endpoint.poll(fw, &mut link, buf, &mut clock).ok()?;
    }
    Some((uploaded, link.last == Some(Last::Ok)))
}

/// The firmware logic on an in-RAM flash.
fn firmware_checks() -> i32 {
    let mut flash = RamFlash {
        data: [0xff; FLASH_LEN],
    };
    flash.data[0] = 0xff; // touch it: the array lives on the stack
    let platform = Platform {
        key: example_public_key(),
        erased: 0xff,
    };
    let mut buf = [0u8; 2 * POLICY_IMAGE_LEN];
    let Ok(mut fw) = Firmware::start(flash, platform, &mut buf) else {
        return 20;
    };
    if fw.booted().boot != Boot::Fallback || fw.pilot(&buf) != Pilot::Fallback {
        return 21;
    }
    let signing = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let mut image = [0u8; POLICY_IMAGE_LEN];
    let policy = PackedPolicy::from_policy(&Style::LM2);
    if ImageBuilder::new(&policy)
        .style("LM2")
        .sequence(5)
        .write_signed(&mut image, &signing)
        .is_err()
    {
        return 22;
    }
    if update(&mut fw, &image, &mut buf) != Some((Last::Off(POLICY_IMAGE_LEN as u32), true)) {
        return 23;
    }
    if !matches!(
        fw.booted().boot,
        Boot::Image {
            slot: Slot::A,
            sequence: 5,
            confirmed: true,
            ..
        }
    ) {
        return 23;
    }
    if fw.reboot(&mut buf).is_err() || fw.booted().sequence() != Some(5) {
        return 24;
    }
    let Pilot::Image(booted) = fw.pilot(&buf) else {
        return 25;
    };
    let mut c = Controller::new(Pilot::Image(booted), TrafficModel::DEFAULT, 7);
    let mut reference = Simulator::new(TrafficModel::DEFAULT, 7);
    for _ in 0..1_200 {
        let (s, a) = c.step();
        if s != reference.state() || a != Style::LM2.action(s) {
            return 26;
        }
        reference.step(a);
    }
    // A tampered image (one bit, SHA-256 fixed, not re-signed) is refused and not booted.
    let mut bad = [0u8; POLICY_IMAGE_LEN];
    let policy = PackedPolicy::from_policy(&Style::MN);
    if ImageBuilder::new(&policy)
        .style("MN")
        .sequence(6)
        .write_signed(&mut bad, &signing)
        .is_err()
    {
        return 27;
    }
    bad[400] ^= 0x08;
    let Ok(header) = hwirl_core::image::Header::read(&bad) else {
        return 30;
    };
    let hashed = header.hashed_len();
    let hash = hwirl_core::image::sha256(bad.get(..hashed).unwrap_or(&[]));
    // The SHA256 TLV's value follows the TLV info and its entry header.
    if let Some(value) = bad.get_mut(hashed + 8..hashed + 40) {
        value.copy_from_slice(&hash);
    }
    match update(&mut fw, &bad, &mut buf) {
        Some((Last::Err(rc::EACCESSDENIED), true)) => {}
        _ => return 28,
    }
    if fw.booted().sequence() != Some(5) {
        return 29;
    }
    0
}

/// Terminate the process with `status` (Linux x86_64 `exit`, syscall 60).
fn exit(status: i32) -> ! {
    // SAFETY: the exit system call takes one integer argument and never returns.
    unsafe {
        core::arch::asm!("syscall", in("rax") 60usize, in("rdi") status as isize as usize,
            options(noreturn, nostack));
    }
}

extern "C" fn rust_main() -> ! {
    exit(checks())
}

/// Process entry point: the kernel jumps here with the stack pointer at `argc`. Align the
/// stack to 16 bytes as the System V ABI requires at a call, then call into Rust.
#[unsafe(no_mangle)]
#[unsafe(naked)]
pub extern "C" fn _start() -> ! {
    core::arch::naked_asm!("xor rbp, rbp", "and rsp, -16", "call {main}", "ud2", main = sym rust_main);
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    exit(101)
}

/// Referenced by libcore's precompiled code even with `panic = "abort"`; never called.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}
