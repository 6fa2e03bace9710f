//! End-to-end tests of hwirl: the host, the core and the firmware meet here in one process.
//!
//! The tests live in `tests/tests/`, among them `tests/tests/firmware.rs`: export an image,
//! flash it over loopback TCP into the simulated firmware (also through 1% byte drops and
//! corruption, and across a cut connection), boot, drive, and compare the firmware's
//! telemetry and trajectory with the host's drive of the same policy. The library holds
//! what both the tests and the fuzz targets in `fuzz/` call: [`targets`], the bodies of the
//! fuzz targets.

pub mod targets;
