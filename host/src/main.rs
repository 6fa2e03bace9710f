//! The `hwirl` binary: the command line of the library's `cli` module (cargo feature
//! `cli`), which parses arguments and calls the library's functions, nothing more.

use std::process::ExitCode;

fn main() -> ExitCode {
    hwirl::cli::main()
}
