//! Running a command and stopping it the way Ctrl-C, a batch scheduler
//! (SIGTERM) or a closed terminal (SIGHUP) does.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Starts `command` with its standard error captured, sends it SIGINT
/// after `after`, and returns what it printed and how it ended, and how
/// long it took to end after the signal.
pub fn interrupted(command: &mut Command, after: Duration) -> (Output, Duration) {
    signalled(command, after, "INT")
}

/// [`interrupted`] with the signal `signal` (`INT`, `TERM`, `HUP`).
pub fn signalled(command: &mut Command, after: Duration, signal: &str) -> (Output, Duration) {
    let child = command
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the command");
    std::thread::sleep(after);
    let kill = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(kill.success(), "kill -{signal} failed");
    let signalled = Instant::now();
    let output = child.wait_with_output().expect("wait for the command");
    (output, signalled.elapsed())
}
