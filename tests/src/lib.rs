//! End-to-end tests of hwirl: the host, the core and the firmware meet here in one process.
//! The tests live in `tests/tests/`; this library is intentionally empty of logic.
