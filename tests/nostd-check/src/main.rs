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
#![no_std]
#![no_main]

use hwirl_core::highway::{Action, STATES, State, TrafficModel};
use hwirl_core::simulator::{DriveSummary, Simulator};
use hwirl_core::style::{Policy, Style};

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
