//! Checkpoints of a long generation: the counts so far, written now and
//! then beside the output as a table of raw counts (`OUTPUT.checkpoint`),
//! so that a run stopped by a signal, a crash or a full disk continues
//! where it was ([`Checkpoint::open`] with `resume`) and gives the same
//! table bit for bit as an uninterrupted one.
//!
//! A checkpoint is an ordinary `.lct` table (encoding `counts`) whose
//! provenance says which paths it holds, so `lanecast inspect` reads it. The
//! generator calls back with its counts after each block
//! ([`crate::generator::generate_in_blocks`]); [`Checkpoint::save`] writes
//! them atomically, [`Checkpoint::remove`] removes the file once the output
//! is written.

use crate::format::{Encoding, LoadError, Table};
use crate::generator::{Counts, GenerateError};
use std::path::{Path, PathBuf};

/// Why a checkpoint cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// A checkpoint of this output exists, and the run is not a resumption:
    /// a fresh run would overwrite the work it holds.
    #[error("{} exists from an earlier run of this output", .0.display())]
    Exists(PathBuf),
    /// The checkpoint cannot be read as a table.
    #[error("cannot read the checkpoint {}", .path.display())]
    Load {
        /// The checkpoint file.
        path: PathBuf,
        /// Why.
        #[source]
        source: LoadError,
    },
    /// The checkpoint counts paths of another number of samples per cell.
    #[error(
        "the checkpoint {} was made with {found} samples per cell, not {wanted}",
        .path.display()
    )]
    Samples {
        /// The checkpoint file.
        path: PathBuf,
        /// Its samples per cell.
        found: u64,
        /// This run's.
        wanted: u64,
    },
    /// The table is not one of raw counts (so it is no checkpoint).
    #[error("{} does not hold raw counts, so it is no checkpoint", .0.display())]
    NotCounts(PathBuf),
}

/// The checkpoint of one output file.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    path: PathBuf,
    samples: u64,
}

impl Checkpoint {
    /// The checkpoint file of `output`: `OUTPUT.checkpoint` beside it.
    pub fn path_for(output: &Path) -> PathBuf {
        let mut name = output.file_name().unwrap_or_default().to_os_string();
        name.push(".checkpoint");
        output.with_file_name(name)
    }

    /// The checkpoint of `output` for a run of `samples` paths per cell.
    /// With `resume`, the counts it holds (the run continues from them);
    /// without, a checkpoint that exists is refused
    /// ([`CheckpointError::Exists`]).
    pub fn open(
        output: &Path,
        samples: u64,
        resume: bool,
    ) -> Result<(Checkpoint, Option<Counts>), CheckpointError> {
        let c = Checkpoint {
            path: Checkpoint::path_for(output),
            samples,
        };
        if !resume {
            if c.path.exists() {
                return Err(CheckpointError::Exists(c.path));
            }
            return Ok((c, None));
        }
        let t = Table::load(&c.path).map_err(|source| CheckpointError::Load {
            path: c.path.clone(),
            source,
        })?;
        let found = t.header().samples_per_cell;
        if found != samples {
            return Err(CheckpointError::Samples {
                path: c.path,
                found,
                wanted: samples,
            });
        }
        let counts = t
            .view()
            .counts()
            .ok_or_else(|| CheckpointError::NotCounts(c.path.clone()))?;
        Ok((c, Some(counts)))
    }

    /// The checkpoint file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the file is there (a run stopped after its first save).
    pub fn exists(&self) -> bool {
        self.path.exists()
    }

    /// Writes `counts` so far with `provenance` (JSON), atomically; a
    /// failure is [`GenerateError::Checkpoint`], which stops the run
    /// rather than let it go on without one.
    pub fn save(&self, counts: &Counts, provenance: &str) -> Result<(), GenerateError> {
        let failed = |e: Box<dyn std::error::Error + Send + Sync>| GenerateError::Checkpoint {
            path: self.path.clone(),
            source: e,
        };
        Table::from_counts(counts, self.samples, Encoding::Counts, provenance)
            .map_err(|e| failed(Box::new(e)))?
            .write_atomic(&self.path)
            .map_err(|e| failed(Box::new(e)))
    }

    /// Removes the file (once the output is written); none is fine.
    pub fn remove(&self) -> std::io::Result<()> {
        match std::fs::remove_file(&self.path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            r => r,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{Control, Workload, cpu};
    use crate::grid::Grid;

    #[test]
    fn a_checkpoint_resumes_with_its_counts_and_refuses_a_fresh_run() {
        let dir = std::env::temp_dir().join(format!("lanecast-checkpoint-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("t.lct");
        assert_eq!(Checkpoint::path_for(&out), dir.join("t.lct.checkpoint"));
        let grid = Grid::parse_spec("mu=-1:0:0.5; sigma=0.5; d=0:1:0.25").unwrap();
        let work = Workload {
            grid,
            seed: 3,
            paths: 0..500,
        };
        let counts = cpu::generate(&work, 1, &Control::new()).unwrap();
        // Nothing yet: a fresh run and a resumption with nothing to resume.
        let (c, none) = Checkpoint::open(&out, 1000, false).unwrap();
        assert!(none.is_none() && !c.exists());
        assert!(matches!(
            Checkpoint::open(&out, 1000, true),
            Err(CheckpointError::Load { .. })
        ));
        c.save(&counts, "{}").unwrap();
        assert!(c.exists());
        let e = Checkpoint::open(&out, 1000, false).unwrap_err();
        assert!(matches!(e, CheckpointError::Exists(_)), "{e}");
        let (_, resumed) = Checkpoint::open(&out, 1000, true).unwrap();
        assert_eq!(resumed, Some(counts));
        let e = Checkpoint::open(&out, 2000, true).unwrap_err();
        assert!(
            e.to_string().contains("1000 samples per cell, not 2000"),
            "{e}"
        );
        c.remove().unwrap();
        c.remove().unwrap();
        assert!(!c.exists());
        // A finished table is no checkpoint.
        let t = Table::from_counts(
            &cpu::generate(&work, 1, &Control::new()).unwrap(),
            500,
            Encoding::Unorm16,
            "{}",
        )
        .unwrap();
        t.write_atomic(c.path()).unwrap();
        let e = Checkpoint::open(&out, 500, true).unwrap_err();
        assert!(matches!(e, CheckpointError::NotCounts(_)), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
