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
use std::sync::atomic::{AtomicU64, Ordering};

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
    let threads = effective_threads(threads);
    log::debug!("CPU backend: {} walk on {threads} threads", kernel.name());
    let windows = Windows::new(&work.grid);
    let next = AtomicU64::new(work.paths.start);
    let hist_len = windows.hist_len();
    let partials: Vec<Vec<u32>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut hist = vec![0u32; hist_len];
                    let mut scratch = Scratch::default();
                    loop {
                        if control.is_cancelled() {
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
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("generator thread panicked"))
            .collect()
    });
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

/// The thread count used for a request of `threads` (0 = all cores).
pub fn effective_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}
