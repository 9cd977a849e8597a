//! The CPU backend: the walk of [`super::kernel`] over the paths on worker
//! threads, in the fastest form this CPU runs ([`WalkKernel`]).
//!
//! Paths are handed out in fixed chunks from a shared counter; each thread
//! fills its own integer histogram and the histograms are summed at the end.
//! Integer sums do not depend on the order, so the result is bit-identical
//! for any number of threads.

use super::kernel::Windows;
use super::simd::{self, Scratch, WalkKernel};
use super::{Control, Counts, GenerateError, Workload};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Paths per unit of work handed to a thread.
const CHUNK: u64 = 256;

/// Runs `work` on `threads` threads (0 = all available cores), with the
/// fastest walk this CPU supports.
pub fn generate(
    work: &Workload,
    threads: usize,
    control: &Control,
) -> Result<Counts, GenerateError> {
    generate_with(work, threads, WalkKernel::Auto, control)
}

/// Runs `work` on `threads` threads (0 = all available cores) with the walk
/// `kernel` (every kernel gives the same counts).
pub fn generate_with(
    work: &Workload,
    threads: usize,
    kernel: WalkKernel,
    control: &Control,
) -> Result<Counts, GenerateError> {
    work.validate()?;
    let kernel = kernel.resolve();
    let threads = check_threads(threads)?;
    log::debug!("CPU backend: {} walk on {threads} threads", kernel.name());
    let windows = Windows::new(&work.grid);
    let next = AtomicU64::new(work.paths.start);
    let hist_len = windows.hist_len();
    let abort = AtomicBool::new(false);
    let partials: Result<Vec<Vec<u32>>, GenerateError> = std::thread::scope(|scope| {
        let mut handles = Vec::with_capacity(threads);
        for _ in 0..threads {
            // A thread that cannot be started (a process or memory limit)
            // is an error to report, not a panic; those started stop.
            let spawned = std::thread::Builder::new().spawn_scoped(scope, || {
                let mut hist = vec![0u32; hist_len];
                let mut scratch = Scratch::default();
                loop {
                    if control.is_cancelled() || abort.load(Ordering::Relaxed) {
                        break;
                    }
                    let a = next.fetch_add(CHUNK, Ordering::Relaxed);
                    if a >= work.paths.end {
                        break;
                    }
                    let b = (a + CHUNK).min(work.paths.end);
                    let done = simd::walk_paths(
                        kernel,
                        &windows,
                        work.seed,
                        a..b,
                        &mut hist,
                        &mut scratch,
                    );
                    control.add(b - a, done.headways);
                    control.add_normals(done.normals);
                }
                hist
            });
            match spawned {
                Ok(h) => handles.push(h),
                Err(e) => {
                    let which = handles.len() + 1;
                    abort.store(true, Ordering::Relaxed);
                    for h in handles {
                        let _ = h.join();
                    }
                    return Err(GenerateError::Backend {
                        backend: "cpu",
                        source: format!(
                            "cannot start worker thread {which} of {threads}: {e}; use fewer --threads"
                        )
                        .into(),
                    });
                }
            }
        }
        Ok(handles
            .into_iter()
            .map(|h| h.join().expect("generator thread panicked"))
            .collect())
    });
    let partials = partials?;
    if control.is_cancelled() {
        return Err(GenerateError::Cancelled);
    }
    let mut hist = vec![0u32; hist_len];
    for p in &partials {
        for (a, b) in hist.iter_mut().zip(p) {
            *a += b;
        }
    }
    Ok(Counts::from_histogram(work, &hist))
}

/// The most worker threads a run may ask for: four per available core, and
/// never more than 1024. More only adds memory (a histogram per thread) and
/// contention, and far more fails to spawn.
pub fn max_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    cores.saturating_mul(4).clamp(1, 1024)
}

/// The thread count for a request of `threads` (0 = one per core), or
/// [`GenerateError::BadInput`] when it is above [`max_threads`].
pub fn check_threads(threads: usize) -> Result<usize, GenerateError> {
    let max = max_threads();
    if threads > max {
        return Err(GenerateError::BadInput(format!(
            "{threads} worker threads asked for; this machine allows at most {max} (4 per core, at most 1024): use 0 for one per core"
        )));
    }
    Ok(effective_threads(threads))
}

/// The thread count used for a request of `threads` (0 = all cores),
/// unchecked (see [`check_threads`]).
pub fn effective_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}
