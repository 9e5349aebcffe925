//! `cargo xtask`: the gridnav command line ([`xtask::Cli`]); one line on stderr and a
//! non-zero exit on any error.

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    match xtask::run(xtask::Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
