//! Stopping cleanly on Ctrl-C (SIGINT), SIGTERM and SIGHUP.
//!
//! Batch schedulers and `timeout` send SIGTERM, a closed terminal sends
//! SIGHUP; `generate`, `bench` and `case-study` treat all three as Ctrl-C:
//! they stop promptly, keep their checkpoint or cache, leave no output or
//! temporary file, say so, and exit with 128 + the signal's number (130,
//! 143, 129), as a shell reports a process killed by it.

use std::sync::Arc;
use std::sync::atomic::{AtomicI32, Ordering};

/// Which stop signal arrived, if any; made by [`Stop::install`].
#[derive(Clone, Debug)]
pub struct Stop {
    signal: Arc<AtomicI32>,
}

/// SIGINT's number (the exit code of an interrupted run is 128 + it).
const SIGINT: i32 = 2;

impl Stop {
    /// Calls `on_stop` (from a handler thread, never in signal context)
    /// each time SIGINT, SIGTERM or SIGHUP arrives, and remembers the
    /// first. Install it before any slow work, so that a signal sent during
    /// the checks is not lost (a shell that starts a command in the
    /// background leaves SIGINT ignored until a handler is set).
    pub fn install(on_stop: impl Fn() + Send + 'static) -> anyhow::Result<Stop> {
        let signal = Arc::new(AtomicI32::new(0));
        #[cfg(unix)]
        {
            use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
            let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])
                .map_err(|e| anyhow::anyhow!("cannot install the signal handlers: {e}"))?;
            let seen = Arc::clone(&signal);
            std::thread::Builder::new()
                .name("lanecast-signals".into())
                .spawn(move || {
                    for s in signals.forever() {
                        let _ = seen.compare_exchange(0, s, Ordering::SeqCst, Ordering::SeqCst);
                        on_stop();
                    }
                })
                .map_err(|e| anyhow::anyhow!("cannot start the signal thread: {e}"))?;
        }
        #[cfg(not(unix))]
        {
            let seen = Arc::clone(&signal);
            // A second handler (a library caller running twice) is not an
            // error: the first one still stops the work.
            let _ = ctrlc::set_handler(move || {
                let _ = seen.compare_exchange(0, SIGINT, Ordering::SeqCst, Ordering::SeqCst);
                on_stop();
            });
        }
        Ok(Stop { signal })
    }

    /// Whether a stop signal has arrived.
    pub fn stopped(&self) -> bool {
        self.signal.load(Ordering::SeqCst) != 0
    }

    /// The signal in words, for messages: "Ctrl-C (SIGINT)", "SIGTERM" or
    /// "SIGHUP".
    pub fn name(&self) -> &'static str {
        match self.signal.load(Ordering::SeqCst) {
            1 => "SIGHUP",
            15 => "SIGTERM",
            _ => "Ctrl-C (SIGINT)",
        }
    }

    /// The conventional exit code, 128 + the signal's number.
    pub fn exit_code(&self) -> u8 {
        let s = match self.signal.load(Ordering::SeqCst) {
            0 => SIGINT,
            s => s,
        };
        u8::try_from(128 + s).unwrap_or(130)
    }

    /// The failure of a run stopped by this signal: `what` says what was
    /// kept and what to do next.
    pub fn failure(&self, what: impl std::fmt::Display) -> super::Failure {
        super::Failure::Interrupted {
            message: format!("stopped by {}; {what}", self.name()),
            code: self.exit_code(),
        }
    }
}
