//! Finding SUMO's binaries: `$SUMO_HOME/bin`, then `PATH`.

use std::path::{Path, PathBuf};

/// How to get SUMO, for error messages.
pub const INSTALL_HINT: &str = "install SUMO 1.28 with `pip install eclipse-sumo==1.28.0` (it brings sumo and netconvert) or Debian's `apt-get install sumo`, or set SUMO_HOME to an installation";

/// Why a SUMO binary was not found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct NotFound {
    /// The binary (`sumo`, `netconvert`).
    pub binary: String,
    /// Where it was looked for.
    pub looked_in: Vec<PathBuf>,
}

impl std::fmt::Display for NotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "cannot find the SUMO program `{}` (looked in $SUMO_HOME/bin and PATH); {INSTALL_HINT}",
            self.binary
        )
    }
}

fn executable(p: &Path) -> bool {
    p.is_file()
}

/// The path of SUMO binary `name` (e.g. `sumo`, `netconvert`).
pub fn find(name: &str) -> Result<PathBuf, NotFound> {
    let mut looked = Vec::new();
    if let Some(home) = std::env::var_os("SUMO_HOME") {
        let p = Path::new(&home).join("bin").join(name);
        if executable(&p) {
            return Ok(p);
        }
        looked.push(p);
    }
    if let Some(path) = std::env::var_os("PATH") {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if executable(&p) {
                return Ok(p);
            }
            looked.push(p);
        }
    }
    Err(NotFound {
        binary: name.to_string(),
        looked_in: looked,
    })
}

/// Makes `command` start SUMO in a process group of its own (Unix), so
/// that [`kill_tree`] can stop it together with whatever it starts: the
/// `sumo` of the eclipse-sumo wheel is a Python wrapper that runs the real
/// binary as its child, which killing the wrapper alone leaves running
/// (and holding the run's pipes open).
pub fn own_group(command: &mut std::process::Command) -> &mut std::process::Command {
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        command.process_group(0);
    }
    command
}

/// Kills `child` and every process of its group (see [`own_group`]), then
/// reaps it.
pub fn kill_tree(child: &mut std::process::Child) {
    #[cfg(unix)]
    if let Ok(pid) = i32::try_from(child.id()) {
        // SAFETY: kill(2) with a negative pid signals that process group;
        // it has no memory effects. The group is the child's own (made by
        // `own_group`), so nothing else is signalled; the child is not yet
        // reaped, so its id cannot have been reused.
        unsafe {
            libc::kill(-pid, libc::SIGKILL);
        }
    }
    let _ = child.kill();
    let _ = child.wait();
}
