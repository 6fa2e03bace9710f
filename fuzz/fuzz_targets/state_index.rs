//! Arbitrary bytes -> a state index -> `State::from_index`: total, and round-trips.
#![no_main]

use hwirl_core::highway::{STATES, State};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut raw = [0u8; 2];
    for (dst, src) in raw.iter_mut().zip(data) {
        *dst = *src;
    }
    let i = u16::from_le_bytes(raw);
    match State::from_index(i) {
        Some(s) => assert_eq!(s.index(), i),
        None => assert!(usize::from(i) >= STATES),
    }
});
