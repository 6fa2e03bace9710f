//! Fuzz target `planner`: a thin wrapper around `hwirl_tests::targets::planner` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::planner(data));
