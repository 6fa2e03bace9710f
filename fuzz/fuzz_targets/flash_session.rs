//! Fuzz target `flash_session`: a thin wrapper around `hwirl_tests::targets::flash_session` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::flash_session(data));
