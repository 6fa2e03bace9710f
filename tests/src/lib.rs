//! End-to-end tests of hwirl: the host, the core and the firmware meet here in one process.
//! The tests live in `tests/tests/`; this library is intentionally empty of logic.
//!
//! `tests/tests/firmware.rs`: export an image, flash it over loopback TCP into the
//! simulated firmware (also through 1% byte drops and corruption, and across a cut
//! connection), boot, drive, and compare the firmware's telemetry and trajectory with the
//! host's drive of the same policy.
