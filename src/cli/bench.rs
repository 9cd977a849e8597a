//! `lanecast bench`: the same workload on the CPU and on the GPU, in one
//! process, with throughput figures and a check that the counts agree.

use super::backend::{Choice, Selected};
use super::{Failure, InternalContext, UsageContext};
use anyhow::anyhow;
use lanecast::generator::{Backend, Control, Counts, Workload, cpu};
use serde::Serialize;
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
    /// Which backends to run: `cpu,gpu` (default), `cpu` or `gpu`.
    #[arg(long, value_delimiter = ',', default_value = "cpu,gpu")]
    backends: Vec<Choice>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// One backend's figures.
#[derive(Serialize, Debug)]
struct Run {
    backend: &'static str,
    /// Adapter for the GPU; thread count for the CPU.
    device: String,
    seconds: f64,
    cell_paths_per_s: f64,
    draws_per_s: f64,
    draws: u64,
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
    /// Why the GPU did not run, when it was asked for and could not.
    gpu_unavailable: Option<String>,
}

/// Runs `lanecast bench`.
pub fn run(a: BenchArgs) -> Result<(), Failure> {
    let grid = super::generate::resolve_grid(&a.grid).usage()?;
    let work = Workload {
        grid,
        seed: a.seed,
        paths: 0..a.samples,
    };
    work.validate().usage()?;
    if a.backends.contains(&Choice::Auto) {
        return Err(Failure::Usage(anyhow!(
            "--backends takes cpu and/or gpu, e.g. --backends cpu,gpu"
        )));
    }
    let threads = cpu::effective_threads(a.threads);
    let cells = grid.cells();
    let timed = |backend: &dyn Backend, device: String, name: &'static str| {
        let control = Control::new();
        let started = Instant::now();
        let counts = backend.generate(&work, &control)?;
        let seconds = started.elapsed().as_secs_f64();
        Ok::<(Run, Counts), lanecast::generator::GenerateError>((
            Run {
                backend: name,
                device,
                seconds,
                cell_paths_per_s: (cells * a.samples) as f64 / seconds,
                draws_per_s: control.draws() as f64 / seconds,
                draws: control.draws(),
            },
            counts,
        ))
    };
    let mut runs = Vec::new();
    let mut results = Vec::new();
    let mut adapter = None;
    let mut gpu_unavailable = None;
    if a.backends.contains(&Choice::Cpu) {
        let backend = Selected::open(Choice::Cpu, None, threads, true).usage()?;
        let (run, counts) = timed(&backend.cpu(), format!("{threads} threads"), "cpu")
            .map_err(|e| anyhow!("{e}"))
            .internal()?;
        runs.push(run);
        results.push(counts);
    }
    if a.backends.contains(&Choice::Gpu) {
        match Selected::open(Choice::Gpu, a.adapter.as_deref(), threads, true) {
            Ok(backend) => {
                #[cfg(feature = "gpu")]
                if let Some(g) = backend.gpu() {
                    let name = g.gpu().description().to_string();
                    adapter = Some(name.clone());
                    // Warm up: the first dispatch compiles and allocates.
                    let warm = Workload {
                        paths: 0..1.min(a.samples),
                        ..work.clone()
                    };
                    Backend::generate(g, &warm, &Control::new())
                        .map_err(|e| anyhow!("{e}"))
                        .internal()?;
                    let (run, counts) = timed(g, name, "gpu")
                        .map_err(|e| anyhow!("{e}"))
                        .internal()?;
                    runs.push(run);
                    results.push(counts);
                }
                #[cfg(not(feature = "gpu"))]
                let _ = backend;
            }
            Err(e) => gpu_unavailable = Some(format!("{e:#}")),
        }
    }
    let both = runs.len() == 2;
    let report = Report {
        grid: grid.spec(),
        cells,
        samples: a.samples,
        seed: a.seed,
        threads,
        adapter,
        gpu_over_cpu: both.then(|| runs[1].cell_paths_per_s / runs[0].cell_paths_per_s),
        identical: both.then(|| results[0] == results[1]),
        runs,
        gpu_unavailable,
    };
    let text = if a.json {
        serde_json::to_string_pretty(&report).expect("report serialises") + "\n"
    } else {
        let mut t = format!(
            "grid {} ({} cells), {} paths per cell, seed {}\n",
            report.grid, report.cells, report.samples, report.seed
        );
        for r in &report.runs {
            t += &format!(
                "{:>4}: {:8.3} s  {:.3e} cell-paths/s  {:.3e} draws/s  [{}]\n",
                r.backend, r.seconds, r.cell_paths_per_s, r.draws_per_s, r.device
            );
        }
        if let Some(x) = report.gpu_over_cpu {
            t += &format!("GPU/CPU: {x:.2}x\n");
        }
        if let Some(same) = report.identical {
            t += &format!("counts: {}\n", if same { "identical" } else { "DIFFERENT" });
        }
        if let Some(why) = &report.gpu_unavailable {
            t += &format!("GPU not run: {why}\n");
        }
        t
    };
    super::out(&text)?;
    if report.identical == Some(false) {
        return Err(Failure::Internal(anyhow!(
            "the GPU and CPU counts differ: this device does not reproduce the table; please report it with `lanecast bench --json` output"
        )));
    }
    Ok(())
}
