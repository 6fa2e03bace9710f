//! Fuzz target `image_roundtrip`: a thin wrapper around `hwirl_tests::targets::image_roundtrip` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::image_roundtrip(data));
