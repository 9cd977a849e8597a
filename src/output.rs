//! One output policy for every file lanecast writes.
//!
//! Tables, checkpoints, exported headers, fitted traffic parameters, plots
//! and case-study records all go through [`Output`]:
//!
//! * **A regular file** (or a new name) is written atomically: to a
//!   temporary file in the same folder, synced, renamed over the name, and
//!   the folder synced. An interrupted write never leaves a partial file
//!   under the final name.
//! * **The temporary file** is created with `O_CREAT | O_EXCL` under a
//!   name with random bytes in it (`.NAME.tmp-PID-RANDOM.EXT`, through the
//!   `tempfile` crate), so a link planted at a predictable name is never
//!   followed, and it is written through the handle that created it, never
//!   opened again by name. Temporary files of this kind for the same output
//!   left by a process that no longer exists (killed mid-write) are removed
//!   on the next write, where that is safe (see [`stale_temp_files`]).
//! * **A symbolic link** is written through: the file it points to is
//!   replaced, the link stays. A link that points nowhere is refused.
//! * **Anything else that exists** (a device such as `/dev/null`, a FIFO, a
//!   socket, a folder) is refused, never replaced.
//! * **One of the command's own inputs** — the same file by identity
//!   (device and inode), whatever name reaches it — is refused.
//! * The folder must exist and be writable: [`Output::prepare`] creates and
//!   removes a probe file there, so that a command can refuse impossible
//!   work before doing any.

use std::fmt;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Why a file cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The path ends in `..`, `/` or nothing.
    NoFileName(PathBuf),
    /// The file name is longer than file systems allow (255 bytes).
    NameTooLong {
        /// The path given.
        path: PathBuf,
        /// The length of its file name in bytes.
        bytes: usize,
    },
    /// The path is a folder.
    IsFolder(PathBuf),
    /// The path exists and is not a regular file (a device, FIFO, socket).
    NotRegular {
        /// The path given.
        path: PathBuf,
        /// What it is, in words.
        kind: &'static str,
    },
    /// A symbolic link whose target does not exist.
    DanglingLink(PathBuf),
    /// The folder of the output does not exist.
    NoFolder(PathBuf),
    /// The folder cannot be written (the probe file could not be created).
    FolderNotWritable {
        /// The folder.
        folder: PathBuf,
        /// The error creating the probe.
        source: io::Error,
    },
    /// The output is the same file as one of the command's inputs.
    SameAsInput {
        /// The output path given.
        output: PathBuf,
        /// The input path given.
        input: PathBuf,
    },
    /// Inspecting or writing the file failed.
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The error.
        source: io::Error,
    },
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputError::NoFileName(p) => {
                write!(f, "{} names no file; give a file name", p.display())
            }
            OutputError::NameTooLong { path, bytes } => write!(
                f,
                "the file name of {} is {bytes} bytes long, more than the {MAX_NAME_BYTES} a file system allows; give a shorter name",
                path.display()
            ),
            OutputError::IsFolder(p) => {
                write!(f, "{} is a folder; give a file name inside it", p.display())
            }
            OutputError::NotRegular { path, kind } => write!(
                f,
                "{} is {kind}, not a regular file; lanecast writes only regular files and never replaces anything else: give a file name",
                path.display()
            ),
            OutputError::DanglingLink(p) => write!(
                f,
                "{} is a symbolic link to a file that does not exist; remove the link or give another name",
                p.display()
            ),
            OutputError::NoFolder(p) => write!(
                f,
                "the folder {} does not exist; create it first",
                p.display()
            ),
            OutputError::FolderNotWritable { folder, .. } => write!(
                f,
                "cannot write into the folder {} (choose a writable folder)",
                folder.display()
            ),
            OutputError::SameAsInput { output, input } => write!(
                f,
                "the output {} is the same file as the input {}; writing it would destroy the input: choose another output name",
                output.display(),
                input.display()
            ),
            // The cause is the source, not repeated here.
            OutputError::Io { path, action, .. } => write!(f, "cannot {action} {}", path.display()),
        }
    }
}

/// A checked place to write one file (see the module docs for the policy).
#[derive(Clone, Debug)]
pub struct Output {
    requested: PathBuf,
    target: PathBuf,
}

impl Output {
    /// Checks that `path` can be written under the policy and is none of
    /// `inputs`; creates and removes a probe file in its folder.
    pub fn prepare(path: &Path, inputs: &[&Path]) -> Result<Output, OutputError> {
        let target = resolve(path)?;
        for input in inputs {
            if same_file(&target, input) {
                return Err(OutputError::SameAsInput {
                    output: path.to_path_buf(),
                    input: input.to_path_buf(),
                });
            }
        }
        let folder = folder_of(&target);
        if !folder.is_dir() {
            return Err(OutputError::NoFolder(folder));
        }
        // Created with O_EXCL under a random name and removed on drop.
        if let Err(source) = new_temp(&target, "probe") {
            return Err(OutputError::FolderNotWritable { folder, source });
        }
        Ok(Output {
            requested: path.to_path_buf(),
            target,
        })
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.requested
    }

    /// The file that will be replaced (the target of a symbolic link).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Writes `bytes` atomically.
    pub fn write(&self, bytes: &[u8]) -> Result<(), OutputError> {
        self.write_with(|f| f.write_all(bytes))
    }

    /// Lets `write` fill a new temporary file in the output's folder
    /// through its handle, then syncs it, renames it into place and syncs
    /// the folder. The temporary file is removed when anything fails (and,
    /// should the process be killed, by the next write of the same output).
    pub fn write_with(
        &self,
        write: impl FnOnce(&mut File) -> io::Result<()>,
    ) -> Result<(), OutputError> {
        // The policy again, in case the path changed since `prepare`.
        let target = resolve(&self.requested)?;
        let err = |action, source| OutputError::Io {
            path: self.requested.clone(),
            action,
            source,
        };
        let mut tmp =
            new_temp(&target, "tmp").map_err(|e| err("create a temporary file for", e))?;
        remove_stale(&target, tmp.as_file());
        write(tmp.as_file_mut()).map_err(|e| err("write", e))?;
        tmp.as_file().sync_all().map_err(|e| err("sync", e))?;
        // On failure the NamedTempFile inside the error removes the file.
        tmp.persist(&target)
            .map_err(|e| err("rename into place", e.error))?;
        // Make the rename durable (not every platform can sync a folder).
        if let Ok(d) = File::open(folder_of(&target)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// The prefix of every temporary file lanecast makes for `path` (any
/// process): `.NAME.WHAT-`, with NAME cut to its first 100 bytes so that
/// the temporary name fits where the output's name fits (255 bytes).
fn temp_prefix(path: &Path, what: &str) -> String {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let mut end = name.len().min(100);
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    format!(".{}.{what}-", &name[..end])
}

/// A new temporary file beside `path`, `.NAME.WHAT-PID-RANDOM.EXT`: created
/// with `O_CREAT | O_EXCL` (a planted link or file at the name makes the
/// creation fail and another random name is tried, never followed), with
/// the permissions a new file gets from the umask, removed when dropped.
fn new_temp(path: &Path, what: &str) -> io::Result<tempfile::NamedTempFile> {
    // The extension (for writers that tell a format by it), if short.
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .filter(|e| e.len() <= 16)
        .unwrap_or_default();
    let prefix = format!("{}{}-", temp_prefix(path, what), std::process::id());
    let mut b = tempfile::Builder::new();
    b.prefix(&prefix).suffix(&ext).rand_bytes(12);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(folder_of(path))
}

/// Temporary files for `path` (named as [`Output`] names them) that a
/// process which no longer runs left behind: regular files, not links,
/// with one name only, owned by the same user as `ours` (a file this
/// process just created), whose process id is not alive. Such files are
/// what a run killed mid-write (SIGKILL, power loss) leaves; nothing else
/// could be using them. Only Linux can tell here whether a process is
/// alive (`/proc/PID`); elsewhere the list is empty.
pub fn stale_temp_files(path: &Path, ours: &File) -> Vec<PathBuf> {
    let mut stale = Vec::new();
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::MetadataExt;
        let Ok(me) = ours.metadata() else {
            return stale;
        };
        let Ok(entries) = fs::read_dir(folder_of(path)) else {
            return stale;
        };
        let prefix = temp_prefix(path, "tmp");
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(&prefix)) else {
                continue;
            };
            let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
                continue;
            };
            if pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists() {
                continue;
            }
            let Ok(meta) = fs::symlink_metadata(entry.path()) else {
                continue;
            };
            if meta.file_type().is_file() && meta.uid() == me.uid() && meta.nlink() == 1 {
                stale.push(entry.path());
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (path, ours);
    stale
}

/// Removes what [`stale_temp_files`] finds; a file that cannot be removed
/// is left (the write goes on: it is not in the way).
fn remove_stale(path: &Path, ours: &File) {
    for p in stale_temp_files(path, ours) {
        match fs::remove_file(&p) {
            Ok(()) => log::info!("removed {}, left by a killed run", p.display()),
            Err(e) => log::warn!(
                "cannot remove the stale temporary file {}: {e}",
                p.display()
            ),
        }
    }
}

/// The file that writing `path` replaces under the policy: `path` itself,
/// or the target of a symbolic link; refuses folders, special files,
/// dangling links and names without a file name.
fn resolve(path: &Path) -> Result<PathBuf, OutputError> {
    let io_err = |action, source| OutputError::Io {
        path: path.to_path_buf(),
        action,
        source,
    };
    // `dir/` names a folder, even one that does not exist (Path drops the
    // trailing separator, and the rename would fail after all the work).
    let text = path.as_os_str().as_encoded_bytes();
    if text
        .last()
        .is_some_and(|&c| c == b'/' || std::path::is_separator(char::from(c)))
    {
        return Err(OutputError::NoFileName(path.to_path_buf()));
    }
    // Before any look at the file: the system would only say "File name
    // too long" while inspecting it.
    if let Some(name) = path.file_name()
        && name.len() > MAX_NAME_BYTES
    {
        return Err(OutputError::NameTooLong {
            path: path.to_path_buf(),
            bytes: name.len(),
        });
    }
    let target = match fs::symlink_metadata(path) {
        Ok(meta) => {
            let (target, meta) = if meta.file_type().is_symlink() {
                let target = fs::canonicalize(path)
                    .map_err(|_| OutputError::DanglingLink(path.to_path_buf()))?;
                let meta = fs::metadata(&target)
                    .map_err(|_| OutputError::DanglingLink(path.to_path_buf()))?;
                (target, meta)
            } else {
                (path.to_path_buf(), meta)
            };
            if meta.is_dir() {
                return Err(OutputError::IsFolder(path.to_path_buf()));
            }
            if !meta.is_file() {
                return Err(OutputError::NotRegular {
                    path: path.to_path_buf(),
                    kind: kind_of(&meta),
                });
            }
            target
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => path.to_path_buf(),
        Err(e) => return Err(io_err("inspect", e)),
    };
    let Some(name) = target.file_name() else {
        return Err(OutputError::NoFileName(path.to_path_buf()));
    };
    if name.len() > MAX_NAME_BYTES {
        return Err(OutputError::NameTooLong {
            path: path.to_path_buf(),
            bytes: name.len(),
        });
    }
    Ok(target)
}

/// The longest file name (bytes) that common file systems take (NAME_MAX).
const MAX_NAME_BYTES: usize = 255;

/// Writes `bytes` to `path` under the output policy.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    Output::prepare(path, &[])?.write(bytes)
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

#[cfg(unix)]
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (fs::metadata(a), fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(a: &Path, b: &Path) -> bool {
    match (fs::canonicalize(a), fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

#[cfg(unix)]
fn kind_of(meta: &fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

#[cfg(not(unix))]
fn kind_of(_: &fs::Metadata) -> &'static str {
    "a special file"
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("lanecast-output-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_new_file_is_written_and_leaves_no_temporary_file() {
        let d = dir("new");
        let p = d.join("a.txt");
        write_atomic(&p, b"hello").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"hello");
        write_atomic(&p, b"again").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"again");
        assert_eq!(
            fs::read_dir(&d).unwrap().count(),
            1,
            "only the output is left"
        );
        fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn devices_fifos_and_folders_are_refused_and_links_written_through() {
        let d = dir("odd");
        assert!(matches!(
            write_atomic(Path::new("/dev/null"), b"x"),
            Err(OutputError::NotRegular { .. })
        ));
        assert!(!fs::metadata("/dev/null").unwrap().file_type().is_file());
        assert!(matches!(
            write_atomic(&d, b"x"),
            Err(OutputError::IsFolder(_))
        ));
        let fifo = d.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let e = write_atomic(&fifo, b"x").unwrap_err();
            assert!(e.to_string().contains("a FIFO"), "{e}");
        }
        let target = d.join("target.txt");
        fs::write(&target, b"old").unwrap();
        let link = d.join("link.txt");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(&target).unwrap(), b"new");
        let dangling = d.join("dangling.txt");
        std::os::unix::fs::symlink(d.join("nowhere"), &dangling).unwrap();
        assert!(matches!(
            write_atomic(&dangling, b"x"),
            Err(OutputError::DanglingLink(_))
        ));
        fs::remove_dir_all(&d).unwrap();
    }

    /// Issue 33, finding 1: temporary names were `.NAME.tmp-PID-N.EXT` and
    /// opened with O_TRUNC through links, so links planted at the next
    /// names overwrote what they point to.
    #[cfg(unix)]
    #[test]
    fn links_planted_at_predictable_temporary_names_are_never_followed() {
        let d = dir("planted");
        let victim = d.join("victim.txt");
        fs::write(&victim, b"precious").unwrap();
        let pid = std::process::id();
        for n in 0..64 {
            for what in ["tmp", "probe"] {
                let name = d.join(format!(".out.lct.{what}-{pid}-{n}.lct"));
                std::os::unix::fs::symlink(&victim, &name).unwrap();
            }
        }
        let out = d.join("out.lct");
        for k in 0..8u8 {
            write_atomic(&out, &[k; 100]).unwrap();
            assert_eq!(fs::read(&out).unwrap(), vec![k; 100]);
        }
        assert_eq!(fs::read(&victim).unwrap(), b"precious");
        // The planted links are still links (and nothing else was left).
        let mut links = 0;
        for e in fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            if fs::symlink_metadata(e.path())
                .unwrap()
                .file_type()
                .is_symlink()
            {
                links += 1;
            } else {
                assert!(name == "out.lct" || name == "victim.txt", "left: {name}");
            }
        }
        assert_eq!(links, 128);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn temporary_names_are_not_predictable_and_files_get_the_umask_permissions() {
        let d = dir("names");
        let out = d.join("a.lct");
        let a = new_temp(&out, "tmp").unwrap();
        let b = new_temp(&out, "tmp").unwrap();
        let name = |t: &tempfile::NamedTempFile| {
            t.path().file_name().unwrap().to_string_lossy().into_owned()
        };
        let prefix = format!(".a.lct.tmp-{}-", std::process::id());
        for t in [&a, &b] {
            let n = name(t);
            assert!(n.starts_with(&prefix) && n.ends_with(".lct"), "{n}");
            // 12 random characters between the prefix and the extension.
            assert_eq!(n.len(), prefix.len() + 12 + 4, "{n}");
        }
        assert_ne!(name(&a), name(&b));
        drop((a, b));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            write_atomic(&out, b"x").unwrap();
            let reference = d.join("reference");
            File::create(&reference).unwrap();
            let mode = |p: &Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(
                mode(&out),
                mode(&reference),
                "as File::create under the umask"
            );
        }
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_long_name_is_written_and_a_too_long_one_refused_by_name() {
        let d = dir("long");
        let fits = d.join(format!("{}.lct", "n".repeat(251)));
        write_atomic(&fits, b"x").unwrap();
        assert_eq!(fs::read(&fits).unwrap(), b"x");
        let e = write_atomic(&d.join(format!("{}.lct", "n".repeat(252))), b"x").unwrap_err();
        assert!(
            matches!(e, OutputError::NameTooLong { bytes: 256, .. }),
            "{e}"
        );
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_name_ending_in_a_separator_is_refused_before_any_work() {
        let d = dir("slash");
        let e = Output::prepare(&d.join("missing/"), &[]).unwrap_err();
        assert!(matches!(e, OutputError::NoFileName(_)), "{e}");
        assert!(e.to_string().contains("names no file"), "{e}");
        assert_eq!(fs::read_dir(&d).unwrap().count(), 0);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_write_leaves_no_temporary_file() {
        let d = dir("failed");
        let out = d.join("a.txt");
        let e = Output::prepare(&out, &[])
            .unwrap()
            .write_with(|_| Err(io::Error::other("disk full")))
            .unwrap_err();
        assert_eq!(
            crate::error::Chain(&e).to_string(),
            format!("cannot write {}: disk full", out.display())
        );
        assert_eq!(fs::read_dir(&d).unwrap().count(), 0);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_input_is_refused_under_any_name() {
        let d = dir("input");
        let input = d.join("in.csv");
        fs::write(&input, b"data").unwrap();
        let other_name = d.join(".").join("in.csv");
        let e = Output::prepare(&other_name, &[&input]).unwrap_err();
        assert!(matches!(e, OutputError::SameAsInput { .. }), "{e}");
        #[cfg(unix)]
        {
            let hard = d.join("hard.csv");
            fs::hard_link(&input, &hard).unwrap();
            assert!(Output::prepare(&hard, &[&input]).is_err());
        }
        assert!(Output::prepare(&d.join("out.csv"), &[&input]).is_ok());
        assert_eq!(fs::read(&input).unwrap(), b"data");
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_or_unwritable_folder_is_found_before_any_work() {
        let e = Output::prepare(Path::new("/nonexistent-lanecast-folder/x.lct"), &[]).unwrap_err();
        assert!(matches!(e, OutputError::NoFolder(_)), "{e}");
        #[cfg(target_os = "linux")]
        {
            let e = Output::prepare(Path::new("/proc/x.lct"), &[]).unwrap_err();
            assert!(matches!(e, OutputError::FolderNotWritable { .. }), "{e}");
            assert!(std::error::Error::source(&e).is_some());
        }
    }
}
