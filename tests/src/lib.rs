//! End-to-end tests of hwirl: the host, the core and the firmware meet here in one process.
//!
//! The tests live in `tests/tests/`. The library holds what both those tests and the fuzz
//! targets in `fuzz/` call: [`targets`], the bodies of the fuzz targets.

pub mod targets;
