//! # hwirl-fw
//!
//! A simulated vehicle computer, faithful enough that what passes here would pass on
//! hardware. Its logic is `no_std` without an allocator and generic over the
//! `embedded-storage` flash traits ([`NorFlash`](embedded_storage::nor_flash::NorFlash)) and a
//! small byte-stream [`Serial`](serial::Serial) trait, so it compiles against a real flash
//! and UART driver unchanged; `tests/nostd-check` links it into a freestanding program.
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`layout`] | where things are in flash: two record sectors, slots A and B, the security counter; the write-once boot record |
//! | [`boot`] | boot selection: the valid slot with the highest sequence not below the security counter, test -> confirm -> revert |
//! | [`update`] | the SMP image upload's state machine: resumable from the offset it answers, one client at a time |
//! | [`wear`] | flash wear: the erase budget upload starts draw from (two starts of the largest image at once, one more every 10 s) |
//! | [`counter`] | the security counter (hardware rollback protection): two copies, raised when an image is confirmed |
//! | [`control`] | the control loop: table lookup, style deviation, the simulated highway, the self-test |
//! | [`recorder`] | the recorded drive: the latest steps in a bounded ring in RAM, served as `/drive.csv` over the SMP file group, a snapshot per download |
//! | [`replan`] | on-board re-planning: the traffic estimate, the band test, the plan in slices between steps, the swap of the policy |
//! | [`schedule`] | the one cooperative main loop's order (control step, background slice, management) and its timing rule |
//! | [`fallback`] | the built-in policy when no image is valid: stay in lane, leave it when a collision is imminent |
//! | [`firmware`] | the whole: boot, the SMP server (OS and image groups), the serial endpoint, confirm |
//! | [`serial`] | the serial and clock traits |
//! | `sim` (feature `std`) | the simulated hardware: file-backed NOR flash with power cuts and a lock, a faulty link, SMP over loopback UDP and a pseudo-terminal, a clock; `serve`, `drive` and `run` |
//!
//! The management protocol (SMP) and the image format are not here: they are defined once in
//! [`hwirl_core::wire`] and [`hwirl_core::image`], which the host's `hwirl flash` uses too.
//!
//! The firmware's public key is built in: [`BUILT_IN_KEY`], 64 hex digits taken from the
//! environment variable `HWIRL_FW_PUBKEY` at build time, or else the public key of the
//! RFC 8032 test vector that signs the core's example and test images (a development key:
//! its secret is public). The simulator's `--pubkey KEY.pub` overrides it.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::arithmetic_side_effects
    )
)]

#[cfg(any(test, feature = "std"))]
extern crate std;

pub mod boot;
pub mod control;
pub mod counter;
pub mod fallback;
pub mod firmware;
pub mod layout;
pub mod recorder;
pub mod replan;
pub mod schedule;
pub mod serial;
#[cfg(feature = "std")]
pub mod sim;
pub mod update;
pub mod wear;

use hwirl_core::image::PublicKey;
use hwirl_core::simulator::{DriveSummary, Simulator};
use hwirl_core::style::Policy;

/// The public key built into the firmware, as 64 hex digits (see the crate docs).
pub const BUILT_IN_KEY_HEX: &str = match option_env!("HWIRL_FW_PUBKEY") {
    Some(k) => k,
    None => "d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a",
};

/// The built-in public key's bytes (checked when the crate compiles).
pub const BUILT_IN_KEY: [u8; 32] = parse_key(BUILT_IN_KEY_HEX);

// Like `parse_key`, only ever evaluated at compile time (for the constant
// `BUILT_IN_KEY`): the panic is a build error on a bad HWIRL_FW_PUBKEY, never a run-time
// branch.
#[allow(clippy::panic)]
const fn hex_digit(c: u8) -> u8 {
    match c {
        b'0'..=b'9' => c.wrapping_sub(b'0'),
        b'a'..=b'f' => c.wrapping_sub(b'a').wrapping_add(10),
        b'A'..=b'F' => c.wrapping_sub(b'A').wrapping_add(10),
        _ => panic!("HWIRL_FW_PUBKEY must be 64 hex digits"),
    }
}

// Evaluated at compile time only: a bad key is a build error.
#[allow(
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects,
    clippy::panic
)]
const fn parse_key(hex: &str) -> [u8; 32] {
    let b = hex.as_bytes();
    assert!(b.len() == 64, "HWIRL_FW_PUBKEY must be 64 hex digits");
    let mut out = [0u8; 32];
    let mut i = 0;
    while i < 32 {
        out[i] = hex_digit(b[2 * i]) * 16 + hex_digit(b[2 * i + 1]);
        i += 1;
    }
    out
}

/// The built-in public key, or `None` if its bytes are not a valid Ed25519 point.
pub fn built_in_key() -> Option<PublicKey> {
    PublicKey::from_bytes(&BUILT_IN_KEY).ok()
}

/// One control step: look up the action for the current state, apply it, record it.
pub fn control_step<P: Policy>(sim: &mut Simulator, policy: &P, summary: &mut DriveSummary) {
    let action = policy.action(sim.state());
    summary.record(sim.step(action));
}

#[cfg(test)]
mod tests;
