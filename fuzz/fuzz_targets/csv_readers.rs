//! Fuzz target `csv_readers`: a thin wrapper around `hwirl_tests::targets::csv_readers` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::csv_readers(data));
