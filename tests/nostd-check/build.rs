// Link the check as a freestanding program: our own `_start` instead of the C runtime's
// (`-nostartfiles`), and libc only for the `memcpy`/`memset` symbols the compiler emits.
// These flags go to the bin alone: through RUSTFLAGS they would also hit build scripts.
fn main() {
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
    println!("cargo:rustc-link-arg-bins=-lc");
    println!("cargo:rerun-if-changed=build.rs");
}
