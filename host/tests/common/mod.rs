//! What the `hwirl` binary tests share: running the binary.
//!
//! Each test file is its own crate and uses only some of these.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// Run hwirl in `dir`; return (success, stdout, stderr).
pub fn hwirl_in(dir: &Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hwirl"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run hwirl");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Run hwirl in the test's own folder; return (success, stdout, stderr).
pub fn hwirl(args: &[&str]) -> (bool, String, String) {
    hwirl_in(Path::new("."), args)
}
