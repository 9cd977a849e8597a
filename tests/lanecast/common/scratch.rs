//! Scratch folders for tests that write files: one per test, removed when
//! the test passes, kept (and named on stderr) when it fails, so that a
//! run of the suite leaves nothing behind in the temp folder.

use std::path::{Path, PathBuf};

/// A fresh folder `lanecast-{name}-{pid}-{n}` in the temp folder, `n`
/// counting the folders of this process.
pub struct Scratch(PathBuf);

impl Scratch {
    /// Creates the folder, removing what an earlier run with the same
    /// process id left there.
    pub fn new(name: &str) -> Scratch {
        // A number per folder as well: the tests of a crate share one
        // binary (one process id), and two of them may pick one name.
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let d = std::env::temp_dir().join(format!("lanecast-{name}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Scratch(d)
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test files kept in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
