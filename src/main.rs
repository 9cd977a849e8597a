//! The `lanecast` command line. Glue only: parsing, printing and exit codes;
//! the work is done by the library.
//!
//! Exit codes: 0 ok, 2 bad input or usage, 1 internal failure, 128 + the
//! signal's number when stopped by one (130 Ctrl-C, 143 SIGTERM, 129
//! SIGHUP).

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(cli::Failure::BrokenPipe) => ExitCode::SUCCESS,
        Err(f) => {
            // Not eprintln!: it panics when stderr cannot be written
            // (`2>/dev/full`), and the exit code must still say what failed.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "lanecast: {f}");
            ExitCode::from(f.exit_code())
        }
    }
}
