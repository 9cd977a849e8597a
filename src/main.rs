//! The `lanecast` command line. Glue only: the library's [`lanecast::cli`]
//! parses, dispatches and prints; the work is done by the library.
//!
//! Exit codes: 0 ok, 2 bad input or usage, 1 internal failure, 128 + the
//! signal's number when stopped by one (130 Ctrl-C, 143 SIGTERM, 129
//! SIGHUP).

fn main() -> std::process::ExitCode {
    lanecast::cli::main()
}
