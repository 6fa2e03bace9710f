//! Fuzz target `smp_packet`: a thin wrapper around `hwirl_tests::targets::smp_packet` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::smp_packet(data));
