//! Running the `lanecast` binary under test: one helper for every test of
//! the command line.

use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::{Command, Output};

/// The binary under test: this checkout's, or the one `LANECAST_BIN` names
/// (a release build, an installed copy).
pub fn bin() -> PathBuf {
    std::env::var_os("LANECAST_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_lanecast")),
        PathBuf::from,
    )
}

/// `lanecast ARGS` in the repository root, not yet started.
pub fn command<S: AsRef<OsStr>>(args: &[S]) -> Command {
    let mut c = Command::new(bin());
    c.current_dir(env!("CARGO_MANIFEST_DIR")).args(args);
    c
}

/// Runs `lanecast ARGS` in the repository root and waits for it.
pub fn lanecast<S: AsRef<OsStr>>(args: &[S]) -> Output {
    command(args).output().expect("run lanecast")
}
