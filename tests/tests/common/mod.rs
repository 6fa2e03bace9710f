//! What several end-to-end tests share: where the binaries are.

use std::path::PathBuf;

/// The binary `name`: from `HWIRL_BIN_DIR`, or the build folder this test runs from.
pub fn bin(name: &str) -> PathBuf {
    let dir = std::env::var_os("HWIRL_BIN_DIR").map_or_else(
        || {
            let exe = std::env::current_exe().unwrap();
            exe.parent().unwrap().parent().unwrap().to_path_buf()
        },
        PathBuf::from,
    );
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: `cargo build -p hwirl -p hwirl-fw` (or `cargo test --workspace`) builds it",
        path.display()
    );
    path
}
