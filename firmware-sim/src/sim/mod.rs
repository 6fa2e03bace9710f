//! The simulated hardware around the firmware logic (feature `std`): what the `hwirl-fw`
//! binary runs and what the tests drive.
//!
//! | module | what it simulates |
//! | --- | --- |
//! | [`flash`] | NOR flash backed by a file: 4096-byte sectors, configurable write size and erased value, refusals like a real chip, byte-granular power cuts with torn words and sectors |
//! | [`link`] | a faulty serial link: seeded drops, duplicates and corruption |
//! | [`pty`] | a serial port on a pseudo-terminal, and the wall clock |
//! | [`udp`] | SMP over a loopback UDP socket |
//! | [`run`] | `hwirl-fw serve` as a library function, the flash model and the errors |
//! | [`drive`] | `hwirl-fw drive`: boot, self-test, drive, telemetry |
//! | [`main_loop`] | `hwirl-fw run`: drive while managed, one cooperative loop over both ports |
//!
//! This is test equipment, not vehicle code: it may allocate and use std. Offsets and
//! counters here are bounded by the flash size and checked before use, so plain integer
//! arithmetic is allowed; the other lints of the firmware logic apply.
#![allow(clippy::arithmetic_side_effects)]

pub mod drive;
pub mod flash;
pub mod link;
pub mod main_loop;
pub mod pty;
pub mod run;
pub mod udp;
