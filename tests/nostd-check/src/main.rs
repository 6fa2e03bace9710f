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
//! allocator.
#![no_std]
#![no_main]

use hwirl_core::highway::{Action, STATES, State, TrafficModel};
use hwirl_core::image::{
    ImageBuilder, ImageError, POLICY_IMAGE_LEN, SigningKey, ValidImage, example_public_key,
};
use hwirl_core::projection::StyleTracker;
use hwirl_core::simulator::{DriveSummary, Simulator};
use hwirl_core::style::{Policy, Style};
use hwirl_core::table::PackedPolicy;

/// The example image of core/IMAGE.md, as committed.
static EXAMPLE: &[u8] = include_bytes!("../../../core/testdata/example.hwi");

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
    if ValidImage::validate(&buf, &key) != Err(ImageError::Signature) {
        return 17;
    }
    buf[500] ^= 0x04;
    if ValidImage::validate(&buf, &signing.verifying_key()) != Err(ImageError::Crc) {
        return 18;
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
