//! Fuzz target `state_index`: a thin wrapper around `hwirl_tests::targets::state_index` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::state_index(data));
