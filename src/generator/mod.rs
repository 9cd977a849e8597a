//! Monte Carlo generation of the normalised two-lane table.
//!
//! The table entry `P(μ, σ, d)` is the probability that a unit window laid at
//! a stationary point of a stream with i.i.d. lognormal(μ, σ) headways
//! contains a vehicle-free stretch at least `d` long. [`kernel`] defines the
//! per-path computation; [`cpu`] runs it on threads. Every backend produces
//! the same [`Counts`]: integer numbers of successful paths, so the result
//! does not depend on how the paths were split.

pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod kernel;
pub mod simd;

use crate::grid::Grid;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Most paths per cell: counts are `u32`.
pub const MAX_PATHS: u64 = u32::MAX as u64;

/// What to compute: a grid, a seed and a range of path indices.
#[derive(Clone, Debug, PartialEq)]
pub struct Workload {
    /// The table axes.
    pub grid: Grid,
    /// The RNG seed.
    pub seed: u64,
    /// Path indices to simulate (the same paths serve every cell).
    pub paths: Range<u64>,
}

impl Workload {
    /// Checks the grid and the path range.
    pub fn validate(&self) -> Result<(), GenerateError> {
        self.grid.validate().map_err(GenerateError::Grid)?;
        if self.paths.start >= self.paths.end {
            return Err(GenerateError::BadInput(format!(
                "path range {}..{} is empty; ask for at least one sample",
                self.paths.start, self.paths.end
            )));
        }
        let entries = self.grid.entries();
        if entries > crate::grid::MAX_ENTRIES {
            return Err(GenerateError::BadInput(format!(
                "the grid has {entries} entries (μ {} × σ {} × d {}), beyond the table format's limit of {}; use coarser axis steps or split the grid",
                self.grid.mu.count,
                self.grid.sigma.count,
                self.grid.d.count,
                crate::grid::MAX_ENTRIES
            )));
        }
        if self.paths.end > MAX_PATHS {
            return Err(GenerateError::BadInput(format!(
                "at most {MAX_PATHS} paths are supported (counts are 32-bit); got {}",
                self.paths.end
            )));
        }
        Ok(())
    }

    /// Number of paths.
    pub fn path_count(&self) -> u64 {
        self.paths.end - self.paths.start
    }
}

/// The result of a generation: for every (μ, σ, d) entry, the number of
/// paths of `paths` whose largest gap is at least d.
#[derive(Clone, Debug, PartialEq)]
pub struct Counts {
    /// The table axes.
    pub grid: Grid,
    /// The RNG seed.
    pub seed: u64,
    /// The path indices counted.
    pub paths: Range<u64>,
    /// Row-major (μ, σ, d), d fastest.
    pub data: Vec<u32>,
}

impl Counts {
    /// Number of paths counted.
    pub fn path_count(&self) -> u64 {
        self.paths.end - self.paths.start
    }

    /// The probability at an entry: count / paths.
    pub fn probability(&self, i_mu: u32, i_sigma: u32, i_d: u32) -> f64 {
        f64::from(self.data[self.grid.index(i_mu, i_sigma, i_d)]) / self.path_count() as f64
    }

    /// Converts a histogram (σ × window × bin, windows in ascending length)
    /// into counts of success per (μ, σ, d) by suffix sums over the bins.
    pub fn from_histogram(work: &Workload, hist: &[u32]) -> Counts {
        let g = &work.grid;
        let (nm, ns, nd) = (
            g.mu.count as usize,
            g.sigma.count as usize,
            g.d.count as usize,
        );
        let bins = nd + 1;
        assert_eq!(
            hist.len(),
            ns * nm * bins,
            "histogram does not match the grid"
        );
        let mut data = vec![0u32; nm * ns * nd];
        for s in 0..ns {
            for k in 0..nm {
                let h = &hist[(s * nm + k) * bins..(s * nm + k + 1) * bins];
                let i_mu = nm - 1 - k; // windows ascend as μ descends
                let row = &mut data[(i_mu * ns + s) * nd..(i_mu * ns + s + 1) * nd];
                let mut acc = 0u32;
                for j in (0..nd).rev() {
                    acc += h[j + 1];
                    row[j] = acc;
                }
            }
        }
        Counts {
            grid: *g,
            seed: work.seed,
            paths: work.paths.clone(),
            data,
        }
    }
}

impl Counts {
    /// Adds the counts of `next`, which must continue this one: same grid
    /// and seed, and `next.paths` starting where `self.paths` ends.
    pub fn extend(&mut self, next: &Counts) -> Result<(), GenerateError> {
        if next.grid != self.grid || next.seed != self.seed {
            return Err(GenerateError::BadInput(
                "counts of different grids or seeds cannot be added".into(),
            ));
        }
        if next.paths.start != self.paths.end {
            return Err(GenerateError::BadInput(format!(
                "paths {}..{} do not continue {}..{}",
                next.paths.start, next.paths.end, self.paths.start, self.paths.end
            )));
        }
        for (a, b) in self.data.iter_mut().zip(&next.data) {
            *a += b;
        }
        self.paths.end = next.paths.end;
        Ok(())
    }
}

/// Something that turns a [`Workload`] into [`Counts`]: the CPU threads or
/// a GPU. Every backend gives the same counts for the same workload.
pub trait Backend: Sync {
    /// Computes the counts of `work`, watching `control`.
    fn generate(&self, work: &Workload, control: &Control) -> Result<Counts, GenerateError>;
    /// Short name recorded in provenance: `cpu` or `gpu`.
    fn name(&self) -> &'static str;
}

/// The CPU backend on `threads` threads (0 = all cores).
#[derive(Clone, Copy, Debug)]
pub struct CpuBackend {
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// The walk: [`simd::WalkKernel::Auto`] for the fastest this CPU runs.
    pub kernel: simd::WalkKernel,
}

impl Backend for CpuBackend {
    fn generate(&self, work: &Workload, control: &Control) -> Result<Counts, GenerateError> {
        cpu::generate_with(work, self.threads, self.kernel, control)
    }
    fn name(&self) -> &'static str {
        "cpu"
    }
}

#[cfg(feature = "gpu")]
impl Backend for gpu::GpuGenerator {
    fn generate(&self, work: &Workload, control: &Control) -> Result<Counts, GenerateError> {
        gpu::GpuGenerator::generate(self, work, control)
    }
    fn name(&self) -> &'static str {
        "gpu"
    }
}

/// The block length [`generate_in_blocks`] is given by `lanecast generate`
/// and the Python `generate`: short enough to checkpoint and to notice a
/// stop often, long enough to keep every thread busy (1/256 of the paths,
/// within 1,024..65,536).
pub fn default_block(work: &Workload) -> u64 {
    (work.path_count() / 256).clamp(1024, 65_536)
}

/// Runs `work` in blocks of `block` paths on `backend`, continuing from
/// `resume` (counts of `work.paths.start..k`) when given, and calls
/// `checkpoint` with the counts so far after each block. Integer counts add
/// exactly, so the result is the same as one uninterrupted run.
pub fn generate_in_blocks(
    work: &Workload,
    backend: &dyn Backend,
    control: &Control,
    block: u64,
    resume: Option<Counts>,
    mut checkpoint: impl FnMut(&Counts) -> Result<(), GenerateError>,
) -> Result<Counts, GenerateError> {
    work.validate()?;
    let mut total = match resume {
        Some(c) => {
            if c.grid != work.grid || c.seed != work.seed || c.paths.start != work.paths.start {
                return Err(GenerateError::BadInput(format!(
                    "the checkpoint (grid {}, seed {}, paths {}..{}) does not belong to this run (grid {}, seed {}, paths from {})",
                    c.grid.spec(),
                    c.seed,
                    c.paths.start,
                    c.paths.end,
                    work.grid.spec(),
                    work.seed,
                    work.paths.start
                )));
            }
            if c.paths.end > work.paths.end {
                return Err(GenerateError::BadInput(
                    "the checkpoint covers more paths than this run".into(),
                ));
            }
            control.add(c.path_count(), 0);
            c
        }
        None => Counts {
            grid: work.grid,
            seed: work.seed,
            paths: work.paths.start..work.paths.start,
            data: vec![0; work.grid.entries() as usize],
        },
    };
    let block = block.max(1);
    while total.paths.end < work.paths.end {
        let end = (total.paths.end + block).min(work.paths.end);
        let part = Workload {
            grid: work.grid,
            seed: work.seed,
            paths: total.paths.end..end,
        };
        let counts = backend.generate(&part, control)?;
        total.extend(&counts)?;
        if total.paths.end < work.paths.end {
            checkpoint(&total)?;
        }
    }
    Ok(total)
}

/// Shared between a running generation and whoever watches it: progress
/// counters and a stop flag.
#[derive(Debug, Default)]
pub struct Control {
    cancel: AtomicBool,
    paths_done: AtomicU64,
    draws: AtomicU64,
    normals: AtomicU64,
}

impl Control {
    /// A fresh control block.
    pub fn new() -> Control {
        Control::default()
    }

    /// Asks the generation to stop as soon as possible; it then returns
    /// [`GenerateError::Cancelled`].
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether [`Control::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Paths finished so far (every cell advances together).
    pub fn paths_done(&self) -> u64 {
        self.paths_done.load(Ordering::Relaxed)
    }

    /// Headways drawn so far.
    pub fn draws(&self) -> u64 {
        self.draws.load(Ordering::Relaxed)
    }

    /// Standard normals generated so far (a measure of the work done: the
    /// CPU generates each path's normals once for all σ values).
    pub fn normals(&self) -> u64 {
        self.normals.load(Ordering::Relaxed)
    }

    pub(crate) fn add_normals(&self, normals: u64) {
        self.normals.fetch_add(normals, Ordering::Relaxed);
    }

    pub(crate) fn add(&self, paths: u64, draws: u64) {
        self.paths_done.fetch_add(paths, Ordering::Relaxed);
        self.draws.fetch_add(draws, Ordering::Relaxed);
    }
}

/// Why a generation did not produce counts.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GenerateError {
    /// The workload is invalid.
    #[error("{0}")]
    BadInput(String),
    /// The workload's grid is invalid; why is the source.
    #[error("the grid cannot be generated")]
    Grid(#[source] crate::grid::GridError),
    /// [`Control::cancel`] was called.
    #[error("generation cancelled")]
    Cancelled,
    /// A backend failed; the cause (e.g. a [`gpu::GpuError`]) is the
    /// source.
    #[error("the {backend} backend failed")]
    Backend {
        /// `gpu` or `cpu`.
        backend: &'static str,
        /// What failed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A checkpoint could not be written (the run stops rather than go on
    /// without one).
    #[error("cannot write checkpoint {}", .path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}
