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
