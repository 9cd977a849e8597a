//! External subcommands: `lanecast NAME ARGS…` runs the binary
//! `lanecast-NAME ARGS…`, as git and cargo do. `lanecast case-study` is
//! one: the case study is its own crate (`case-study/`, package
//! `lanecast-case-study`), which the core crate does not depend on.
//!
//! The binary is looked for next to the running `lanecast` first (so that
//! `cargo build` in the workspace pairs the two of one build), then on
//! `PATH`. On Unix it replaces this process (`exec`), so that signals,
//! stdio and the exit code are its own; elsewhere it runs as a child and
//! its exit code is passed on.

use super::Failure;
use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};

/// Everything after the subcommand's name, passed on unchanged (its own
/// `--help` included).
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Arguments for the subcommand's binary.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
    pub args: Vec<OsString>,
}

/// The file name of the binary of the subcommand `name`.
pub fn binary_name(name: &str) -> String {
    format!("lanecast-{name}{}", std::env::consts::EXE_SUFFIX)
}

/// Where the binary of the subcommand `name` is: next to `exe` (the
/// running binary), else the first on `path` (a `PATH` value).
pub fn find(name: &str, exe: Option<&Path>, path: Option<&OsStr>) -> Option<PathBuf> {
    let file = binary_name(name);
    let beside = exe.and_then(Path::parent).map(|d| d.join(&file));
    let on_path = path
        .into_iter()
        .flat_map(std::env::split_paths)
        .map(|d| d.join(&file));
    beside.into_iter().chain(on_path).find(|p| p.is_file())
}

/// Runs the subcommand `name` with `a`'s arguments.
pub fn run(name: &str, a: Args) -> Result<(), Failure> {
    let exe = std::env::current_exe().ok();
    let Some(binary) = find(name, exe.as_deref(), std::env::var_os("PATH").as_deref()) else {
        let beside = exe
            .as_deref()
            .and_then(Path::parent)
            .map_or_else(String::new, |d| {
                format!(" next to lanecast in {} or", d.display())
            });
        return Err(Failure::Usage(anyhow::anyhow!(
            "`lanecast {name}` runs the separate binary {file}, which is not{beside} on PATH; in the lanecast repository build it with `cargo build --release -p lanecast-{name}` (it lands beside lanecast in target/release), or install it with `cargo install --path {name}`",
            file = binary_name(name),
        )));
    };
    let mut command = std::process::Command::new(&binary);
    command.args(&a.args);
    let cannot = |e: std::io::Error| {
        Failure::Internal(anyhow::anyhow!("cannot run {}: {e}", binary.display()))
    };
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // Returns only when exec failed.
        Err(cannot(command.exec()))
    }
    #[cfg(not(unix))]
    {
        let status = command.status().map_err(cannot)?;
        match status.code() {
            Some(0) => Ok(()),
            Some(c) => Err(Failure::External {
                code: u8::try_from(c).unwrap_or(1),
            }),
            None => Err(Failure::External { code: 1 }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{binary_name, find};
    use std::path::Path;

    #[test]
    fn the_binary_beside_lanecast_comes_before_path() {
        let root = std::env::temp_dir().join(format!("lanecast-external-{}", std::process::id()));
        let (beside, on_path) = (root.join("build"), root.join("bin"));
        std::fs::create_dir_all(&beside).unwrap();
        std::fs::create_dir_all(&on_path).unwrap();
        let exe = beside.join("lanecast");
        let path = std::env::join_paths([root.join("none"), on_path.clone()]).unwrap();
        assert_eq!(find("case-study", Some(&exe), Some(&path)), None);
        std::fs::write(on_path.join(binary_name("case-study")), "").unwrap();
        assert_eq!(
            find("case-study", Some(&exe), Some(&path)),
            Some(on_path.join(binary_name("case-study")))
        );
        std::fs::write(beside.join(binary_name("case-study")), "").unwrap();
        assert_eq!(
            find("case-study", Some(&exe), Some(&path)),
            Some(beside.join(binary_name("case-study")))
        );
        assert_eq!(find("case-study", None, None), None);
        assert_eq!(find("other", Some(&exe), Some(&path)), None);
        // A folder of that name is not a binary.
        std::fs::create_dir_all(root.join("d").join(binary_name("x"))).unwrap();
        assert_eq!(
            find("x", Some(&root.join("d").join("lanecast")), None),
            None
        );
        let _ = std::fs::remove_dir_all(&root);
        assert!(!Path::new(&root).exists());
    }
}
