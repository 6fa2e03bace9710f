//! Fuzz target `frame_decode`: a thin wrapper around `hwirl_tests::targets::frame_decode` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::frame_decode(data));
