//! Fuzz target `image_validate`: a thin wrapper around `hwirl_tests::targets::image_validate` (see there).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::image_validate(data));
