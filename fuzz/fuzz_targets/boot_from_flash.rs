//! Fuzz target `boot_from_flash`: a thin wrapper around `hwirl_tests::targets::boot_from_flash` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::boot_from_flash(data));
