//! `lanecast bench`: the same workload on the CPU and on the GPU, in one
//! process, with throughput figures and a check that the counts agree.

use super::backend::{Choice, Selected};
use super::{Failure, InternalContext, UsageContext};
use crate::generator::simd::WalkKernel;
use crate::generator::{Backend, Control, Counts, CpuBackend, GenerateError, Workload, cpu};
use anyhow::anyhow;
use serde::Serialize;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Arguments of `lanecast bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Grid: `reference`, `default`, `high` or a spec (as for `generate`).
    #[arg(long, default_value = "default")]
    grid: String,
    /// Paths per cell.
    #[arg(long, default_value_t = 20_000)]
    samples: u64,
    /// RNG seed.
    #[arg(long, default_value_t = 2021)]
    seed: u64,
    /// CPU worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// GPU adapter (substring of its name).
    #[arg(long, value_name = "NAME")]
    adapter: Option<String>,
    /// Which backends to run: `cpu,gpu` (default), `cpu` or `gpu`; `scalar`
    /// adds the CPU's scalar walk (the definition) beside its SIMD walk.
    #[arg(long, value_delimiter = ',', default_value = "cpu,gpu", value_parser = ["cpu", "gpu", "scalar"])]
    backends: Vec<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// One backend's figures.
#[derive(Serialize, Debug)]
struct Run {
    backend: &'static str,
    /// Adapter for the GPU; thread count and walk kernel for the CPU.
    device: String,
    seconds: f64,
    cell_paths_per_s: f64,
    draws_per_s: f64,
    /// Headways walked (covering gaps included), summed over paths and σ.
    draws: u64,
    /// The same count under the name the work accounting uses.
    headways: u64,
    /// Standard normals generated.
    normals: u64,
}

#[derive(Serialize, Debug)]
struct Report {
    grid: String,
    cells: u64,
    samples: u64,
    seed: u64,
    threads: usize,
    adapter: Option<String>,
    runs: Vec<Run>,
    /// GPU cell-paths/s over CPU cell-paths/s, when both ran.
    gpu_over_cpu: Option<f64>,
    /// Whether both backends gave the same counts, when both ran.
    identical: Option<bool>,
    /// GPU headways walked over the CPU's, when both ran (1 = no redundant walking).
    gpu_over_cpu_headways: Option<f64>,
    /// GPU normals generated over the CPU's, when both ran.
    gpu_over_cpu_normals: Option<f64>,
    /// SIMD CPU cell-paths/s over the scalar walk's, when `scalar` ran too.
    simd_over_scalar: Option<f64>,
    /// The CPU walk kernel (`avx2` or `scalar`).
    cpu_kernel: &'static str,
    /// Whether the GPU's Philox used native 64-bit products.
    gpu_native_int64: Option<bool>,
    /// Why the GPU did not run, when it was asked for and could not.
    gpu_unavailable: Option<String>,
}

/// Runs `lanecast bench`.
pub fn run(a: BenchArgs) -> Result<(), Failure> {
    // The run in progress, which a stop signal cancels (each run has its
    // own counters, so its own Control).
    let current = Arc::new(Mutex::new(Arc::new(Control::new())));
    let stop = {
        let current = Arc::clone(&current);
        super::signals::Stop::install(move || {
            if let Ok(c) = current.lock() {
                c.cancel();
            }
        })
        .internal()?
    };
    let grid = super::generate::resolve_grid(&a.grid).usage()?;
    let work = Workload {
        grid,
        seed: a.seed,
        paths: 0..a.samples,
    };
    work.validate().usage()?;
    let wants = |b: &str| a.backends.iter().any(|x| x == b);
    let threads = cpu::check_threads(a.threads)
        .map_err(|e| anyhow!("--threads: {e}"))
        .usage()?;
    // Every backend's counts are kept for the comparison.
    let needs = crate::resources::generation_memory(&grid, threads)
        .saturating_add(grid.entries().saturating_mul(4 * a.backends.len() as u64));
    crate::resources::check_memory("benchmarking this grid", needs)
        .map_err(|e| {
            anyhow!(
                "{e}; use a smaller --grid or fewer --threads",
                e = crate::error::Chain(&e)
            )
        })
        .usage()?;
    let cells = grid.cells();
    // A fresh Control for the next run, made the one a stop cancels (and
    // cancelled already if the stop came between runs).
    let next_control = || {
        let control = Arc::new(Control::new());
        if let Ok(mut c) = current.lock() {
            *c = Arc::clone(&control);
        }
        if stop.stopped() {
            control.cancel();
        }
        control
    };
    let timed = |backend: &dyn Backend, device: String, name: &'static str| {
        let control = next_control();
        let started = Instant::now();
        let counts = backend.generate(&work, &control)?;
        let seconds = started.elapsed().as_secs_f64();
        Ok::<(Run, Counts), GenerateError>((
            Run {
                backend: name,
                device,
                seconds,
                cell_paths_per_s: (cells * a.samples) as f64 / seconds,
                draws_per_s: control.draws() as f64 / seconds,
                draws: control.draws(),
                headways: control.draws(),
                normals: control.normals(),
            },
            counts,
        ))
    };
    let failed = |e: GenerateError| match e {
        GenerateError::Cancelled => stop.failure("no figures printed"),
        e => Failure::Internal(anyhow!("{e}", e = crate::error::Chain(&e))),
    };
    let mut runs = Vec::new();
    let mut results = Vec::new();
    #[cfg_attr(not(feature = "gpu"), allow(unused_mut))]
    let mut adapter = None;
    let mut gpu_unavailable = None;
    #[cfg_attr(not(feature = "gpu"), allow(unused_mut))]
    let mut gpu_native_int64 = None;
    let cpu_kernel = WalkKernel::Auto.resolve();
    // The CPU backend with its fastest walk, and on request the scalar one.
    for (name, kernel) in [("cpu", cpu_kernel), ("scalar", WalkKernel::Scalar)] {
        if !wants(name) {
            continue;
        }
        let backend = CpuBackend { threads, kernel };
        let device = format!("{threads} threads, {} walk", kernel.name());
        let (run, counts) = timed(&backend, device, name).map_err(failed)?;
        runs.push(run);
        results.push(counts);
    }
    if wants("gpu") {
        match Selected::open(Choice::Gpu, a.adapter.as_deref(), threads, true, &work) {
            Ok(backend) => {
                #[cfg(feature = "gpu")]
                if let Some(g) = backend.gpu() {
                    let name = g.gpu().description().to_string();
                    adapter = Some(name.clone());
                    gpu_native_int64 = Some(g.gpu().native_int64());
                    // Warm up: the first dispatch compiles and allocates.
                    let warm = Workload {
                        paths: 0..1.min(a.samples),
                        ..work.clone()
                    };
                    Backend::generate(g, &warm, &next_control()).map_err(failed)?;
                    let (run, counts) = timed(g, name, "gpu").map_err(failed)?;
                    runs.push(run);
                    results.push(counts);
                }
                #[cfg(not(feature = "gpu"))]
                let _ = backend;
            }
            Err(e) => gpu_unavailable = Some(format!("{e:#}")),
        }
    }
    let find = |name: &str| runs.iter().position(|r| r.backend == name);
    let (i_cpu, i_gpu, i_scalar) = (find("cpu"), find("gpu"), find("scalar"));
    let ratio = |a: Option<usize>, b: Option<usize>, f: fn(&Run) -> f64| match (a, b) {
        (Some(a), Some(b)) => Some(f(&runs[a]) / f(&runs[b])),
        _ => None,
    };
    let report = Report {
        grid: grid.spec(),
        cells,
        samples: a.samples,
        seed: a.seed,
        threads,
        adapter,
        gpu_over_cpu: ratio(i_gpu, i_cpu, |r| r.cell_paths_per_s),
        identical: (results.len() > 1).then(|| results.iter().all(|c| *c == results[0])),
        gpu_over_cpu_headways: ratio(i_gpu, i_cpu, |r| r.headways as f64),
        gpu_over_cpu_normals: ratio(i_gpu, i_cpu, |r| r.normals as f64),
        simd_over_scalar: ratio(i_cpu, i_scalar, |r| r.cell_paths_per_s),
        cpu_kernel: cpu_kernel.name(),
        gpu_native_int64,
        runs,
        gpu_unavailable,
    };
    let text = if a.json {
        serde_json::to_string_pretty(&report).expect("report serialises") + "\n"
    } else {
        report.text()
    };
    super::out(&text)?;
    if report.identical == Some(false) {
        return Err(Failure::Internal(anyhow!(
            "the backends' counts differ: this device does not reproduce the table; please report it with `lanecast bench --json` output"
        )));
    }
    if let Some(why) = &report.gpu_unavailable {
        return Err(Failure::Internal(anyhow!(
            "the GPU backend was asked for but did not run: {why}; use --backends cpu to bench the CPU alone"
        )));
    }
    Ok(())
}

impl Report {
    /// The report as lines of text (what `bench` prints without --json).
    fn text(&self) -> String {
        let report = self;
        let mut t = format!(
            "grid {} ({} cells), {} paths per cell, seed {}\n",
            report.grid, report.cells, report.samples, report.seed
        );
        for r in &report.runs {
            t += &format!(
                "{:>6}: {:8.3} s  {:.3e} cell-paths/s  {:.3e} draws/s  {:.3e} headways  {:.3e} normals  [{}]\n",
                r.backend,
                r.seconds,
                r.cell_paths_per_s,
                r.draws_per_s,
                r.headways as f64,
                r.normals as f64,
                r.device
            );
        }
        if let Some(x) = report.gpu_over_cpu {
            t += &format!("GPU/CPU: {x:.2}x");
            if let (Some(h), Some(n)) = (report.gpu_over_cpu_headways, report.gpu_over_cpu_normals)
            {
                t += &format!(" (work: headways {h:.3}x, normals {n:.1}x)");
            }
            t += "\n";
        }
        if let Some(x) = report.simd_over_scalar {
            t += &format!("SIMD/scalar CPU: {x:.2}x\n");
        }
        if let Some(same) = report.identical {
            t += &format!("counts: {}\n", if same { "identical" } else { "DIFFERENT" });
        }
        if let Some(why) = &report.gpu_unavailable {
            t += &format!("GPU not run: {why}\n");
        }
        t
    }
}
