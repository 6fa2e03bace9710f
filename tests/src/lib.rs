//! End-to-end tests of hwirl: the host, the core and the firmware meet here in one process.
//!
//! The tests live in `tests/tests/`, among them `tests/tests/firmware.rs`: export an image,
//! flash it over SMP into the simulated firmware on loopback UDP or a pseudo-terminal (also
//! through dropped datagrams, lost, duplicated and corrupted bytes, and an interrupted
//! upload), boot, drive, and compare the firmware's telemetry and trajectory with the
//! host's drive of the same policy; `tests/tests/flash_client.rs` holds the client against
//! fake firmwares (silent, stuck, busy). The library holds
//! what both the tests and the fuzz targets in `fuzz/` call: [`targets`], the bodies of the
//! fuzz targets.

pub mod targets;
