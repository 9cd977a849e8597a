//! `lanecast generate`: Monte Carlo table generation with a progress bar.

use super::backend::Selected;
use super::{Failure, InternalContext, UsageContext};
use crate::checkpoint::{Checkpoint, CheckpointError};
use crate::format::{Encoding, Table};
use crate::generator::{Control, GenerateError, Workload, cpu, generate_in_blocks};
use crate::grid::{Axis, Grid};
use crate::provenance::Provenance;
use anyhow::{anyhow, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Arguments of `lanecast generate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Grid: `reference`, `default`, `high`, a spec such as
    /// `mu=-6:2:0.025;sigma=0:2:0.025;d=0:1:0.005`, or a file holding one.
    #[arg(long, default_value = "default")]
    grid: String,
    /// Replace the grid's μ axis: `START:STOP:STEP` or one value.
    #[arg(long, allow_hyphen_values = true)]
    mu: Option<String>,
    /// Replace the grid's σ axis: `START:STOP:STEP` or one value.
    #[arg(long)]
    sigma: Option<String>,
    /// Replace the grid's d axis: `START:STOP:STEP` or one value.
    #[arg(long)]
    d: Option<String>,
    /// Monte Carlo paths per (μ, σ) cell.
    #[arg(long, default_value_t = 1_000_000)]
    samples: u64,
    /// RNG seed.
    #[arg(long, default_value_t = 2021)]
    seed: u64,
    /// Where to compute: `auto` (a hardware GPU when one opens, else the CPU
    /// with a notice), `gpu` or `cpu`. The table does not depend on it.
    #[arg(long, value_enum, default_value = "auto")]
    backend: super::backend::Choice,
    /// GPU adapter to use: the first whose name contains NAME
    /// (case-insensitive), e.g. `llvmpipe` or `H100`.
    #[arg(long, value_name = "NAME")]
    adapter: Option<String>,
    /// CPU worker threads (0 = all cores). The table does not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Payload encoding: unorm16, unorm8, f16, f32 or counts.
    #[arg(long, default_value = "unorm16")]
    encoding: String,
    /// Output table file (written atomically).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Compute only paths A..B (a shard) and write a partial table of raw
    /// counts; `lanecast merge` sums shards.
    #[arg(long, value_name = "A..B")]
    paths: Option<String>,
    /// Write the counts so far to OUTPUT.checkpoint every SECS seconds
    /// (atomically; 0 = never). Removed when the table is written.
    #[arg(long = "checkpoint-every", value_name = "SECS", default_value_t = 300)]
    checkpoint_every: u64,
    /// Continue from OUTPUT.checkpoint, left by an interrupted run with the
    /// same grid, samples, seed and paths.
    #[arg(long)]
    resume: bool,
    /// No progress bar.
    #[arg(long, short = 'q')]
    quiet: bool,
}

/// Parses `A..B` into a path range.
pub fn parse_paths(text: &str) -> anyhow::Result<std::ops::Range<u64>> {
    let (a, b) = text
        .split_once("..")
        .ok_or_else(|| anyhow!("--paths `{text}` must be A..B, e.g. 0..250000"))?;
    let num = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|_| anyhow!("--paths `{text}`: `{s}` is not a path index"))
    };
    let (a, b) = (num(a)?, num(b)?);
    if a >= b {
        bail!("--paths {a}..{b} is empty; A must be below B");
    }
    Ok(a..b)
}

/// Resolves a `--grid` value: preset, spec string, or spec file.
pub fn resolve_grid(text: &str) -> anyhow::Result<Grid> {
    if let Some(g) = Grid::preset(text) {
        return Ok(g);
    }
    if text.contains('=') {
        return Grid::parse_spec(text).map_err(|e| anyhow!("{e}", e = crate::error::Chain(&e)));
    }
    let path = Path::new(text);
    if path.is_file() {
        let spec = super::read_text(path).map_err(|e| anyhow!("grid spec: {e:#}"))?;
        return Grid::parse_spec(&spec)
            .map_err(|e| anyhow!("{text}: {e}", e = crate::error::Chain(&e)));
    }
    bail!(
        "unknown grid `{text}`: use reference, default, high, a spec like `mu=-6:2:0.025;sigma=0:2:0.025;d=0:1:0.005`, or a file holding one"
    )
}

/// The grid of `--grid` with the axes of `--mu`, `--sigma`, `--d` replaced.
fn grid_with_axes(a: &Args) -> anyhow::Result<Grid> {
    let mut grid = resolve_grid(&a.grid)?;
    for (flag, name, axis) in [
        (&a.mu, "mu", &mut grid.mu),
        (&a.sigma, "sigma", &mut grid.sigma),
        (&a.d, "d", &mut grid.d),
    ] {
        if let Some(text) = flag {
            *axis = Axis::parse(name, text)
                .map_err(|e| anyhow!("--{name}: {e}", e = crate::error::Chain(&e)))?;
        }
    }
    Ok(grid)
}

/// What a `generate` run computes and where it keeps its checkpoint, from
/// the checked arguments.
struct Job {
    grid: Grid,
    encoding: Encoding,
    work: Workload,
    threads: usize,
    checkpoint: Checkpoint,
    checkpoint_file: PathBuf,
    resume: Option<crate::generator::Counts>,
}

/// Checks the arguments (grid, encoding, paths, threads, memory, output and
/// checkpoint paths) and opens the checkpoint: everything before the
/// backend starts.
fn job(a: &Args) -> Result<Job, Failure> {
    let grid = grid_with_axes(a).usage()?;
    let encoding = super::parse_encoding(&a.encoding).usage()?;
    // A grid spec read from a file is an input too.
    let grid_file = Path::new(&a.grid);
    let inputs: Vec<&Path> = if grid_file.is_file() {
        vec![grid_file]
    } else {
        Vec::new()
    };
    super::check_output_path(&a.output, "output", &inputs).usage()?;
    let paths = match &a.paths {
        Some(p) => parse_paths(p).usage()?,
        None => 0..a.samples,
    };
    if paths.end > a.samples {
        return Err(Failure::Usage(anyhow!(
            "--paths {}..{} reaches beyond --samples {}",
            paths.start,
            paths.end,
            a.samples
        )));
    }
    let partial = paths != (0..a.samples);
    // A partial table holds raw counts, so that shards merge exactly.
    let encoding = match (partial, a.encoding.as_str(), encoding) {
        (true, _, Encoding::Counts) | (true, "unorm16", _) => Encoding::Counts,
        (true, name, _) => {
            return Err(Failure::Usage(anyhow!(
                "a shard (--paths) is written as raw counts; drop --encoding {name} or use --encoding counts, and choose the encoding at `lanecast merge`"
            )));
        }
        (false, _, e) => e,
    };
    let work = Workload {
        grid,
        seed: a.seed,
        paths,
    };
    work.validate().usage()?;
    let threads = cpu::check_threads(a.threads)
        .map_err(|e| anyhow!("--threads: {e}"))
        .usage()?;
    crate::resources::check_memory(
        "generating this grid",
        crate::resources::generation_memory(&grid, threads),
    )
    .map_err(|e| {
        anyhow!(
            "{e}; use coarser axis steps (--mu, --sigma, --d), fewer --threads, or split the grid"
        )
    })
    .usage()?;
    let checkpoint_file = Checkpoint::path_for(&a.output);
    super::check_output_path(&checkpoint_file, "checkpoint", &inputs).usage()?;
    let (checkpoint, resume) = Checkpoint::open(&a.output, a.samples, a.resume)
        .map_err(|e| match e {
            CheckpointError::Exists(_) => anyhow!(
                "{e}; continue that run with --resume, or delete the checkpoint to start afresh"
            ),
            CheckpointError::Samples { found, .. } => {
                anyhow!("{e}: resume it with --samples {found}")
            }
            _ => anyhow!(
                "cannot resume: {e}; delete {c} to start afresh (a fresh run refuses while the checkpoint exists)",
                c = checkpoint_file.display(),
                e = crate::error::Chain(&e)
            ),
        })
        .usage()?;
    Ok(Job {
        grid,
        encoding,
        work,
        threads,
        checkpoint,
        checkpoint_file,
        resume,
    })
}

/// Runs the job's blocks on `backend` in a worker thread, saving the
/// checkpoint every `--checkpoint-every` seconds, while this thread draws
/// the progress bar (or, without a terminal, logs a line every 30 s).
fn compute(
    a: &Args,
    job: &mut Job,
    backend: &Selected,
    control: &Control,
    provenance: &(dyn Fn(std::ops::Range<u64>, f64) -> String + Sync),
    started: Instant,
) -> anyhow::Result<Result<crate::generator::Counts, GenerateError>> {
    let bar = progress_bar(&job.work, a.quiet);
    let (work, checkpoint) = (&job.work, &job.checkpoint);
    let resume = job.resume.take();
    let block = crate::generator::default_block(work);
    let result = std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let mut last = Instant::now();
            generate_in_blocks(work, backend, control, block, resume, |counts| {
                if a.checkpoint_every == 0
                    || last.elapsed() < Duration::from_secs(a.checkpoint_every)
                {
                    return Ok(());
                }
                last = Instant::now();
                let json = provenance(counts.paths.clone(), started.elapsed().as_secs_f64());
                checkpoint.save(counts, &json)
            })
        });
        let log_lines = !a.quiet && !std::io::stderr().is_terminal();
        let mut last_log = Instant::now();
        while !worker.is_finished() {
            std::thread::sleep(Duration::from_millis(200));
            update_bar(&bar, work, control, started);
            if log_lines && last_log.elapsed() >= Duration::from_secs(30) {
                last_log = Instant::now();
                eprintln!("{}", progress_line(work, control, started));
            }
        }
        worker
            .join()
            .map_err(|_| anyhow!("generator thread panicked"))
    });
    bar.finish_and_clear();
    result
}

/// Runs `lanecast generate`.
pub fn run(a: Args) -> Result<(), Failure> {
    // First, so that a Ctrl-C during the checks or while a backend opens
    // (seconds with a Vulkan driver on a busy machine) is not lost: a shell
    // that starts a command in the background leaves SIGINT ignored until a
    // handler is set, and the generation then stops before its first block.
    let control = Arc::new(Control::new());
    let stop = {
        let c = Arc::clone(&control);
        super::signals::Stop::install(move || c.cancel()).internal()?
    };
    let mut job = job(&a)?;
    let backend = Selected::open(
        a.backend,
        a.adapter.as_deref(),
        a.threads,
        a.quiet,
        &job.work,
    )
    .usage()?;
    let started = Instant::now();
    let command_line: Vec<String> = std::env::args().collect();
    // The provenance of the counts of `paths` after `wall` seconds.
    let (grid, threads) = (job.grid, job.threads);
    let provenance = |paths: std::ops::Range<u64>, wall: f64| {
        let mut p = Provenance::new(
            "cpu",
            threads,
            wall,
            grid,
            a.samples,
            paths,
            a.seed,
            command_line.clone(),
        );
        backend.describe(&mut p);
        p.to_json()
    };
    let counts = match compute(&a, &mut job, &backend, &control, &provenance, started).internal()? {
        Ok(c) => c,
        Err(GenerateError::Cancelled) => {
            let kept = if job.checkpoint.exists() {
                format!("; {} is kept for --resume", job.checkpoint_file.display())
            } else {
                String::new()
            };
            return Err(stop.failure(format_args!(
                "no table written ({} not created or left unchanged){kept}",
                a.output.display()
            )));
        }
        Err(e @ (GenerateError::BadInput(_) | GenerateError::Grid(_))) => {
            return Err(Failure::Usage(e.into()));
        }
        Err(e) => return Err(Failure::Internal(e.into())),
    };
    let wall = started.elapsed().as_secs_f64();
    let work = &job.work;
    let table = Table::from_counts(
        &counts,
        a.samples,
        job.encoding,
        &provenance(work.paths.clone(), wall),
    )
    .internal()?;
    table
        .write_atomic(&a.output)
        .map_err(super::cannot_write)
        .internal()?;
    job.checkpoint
        .remove()
        .map_err(|e| {
            anyhow!(
                "wrote {} but cannot remove {}: {e}",
                a.output.display(),
                job.checkpoint_file.display()
            )
        })
        .internal()?;
    if !a.quiet {
        let cell_paths = grid.cells() as f64 * work.path_count() as f64;
        eprintln!(
            "wrote {} ({} x {} x {} entries, paths {}..{} of {}) in {wall:.1} s: {:.3e} cell-paths/s, {:.3e} draws/s, {}",
            a.output.display(),
            grid.mu.count,
            grid.sigma.count,
            grid.d.count,
            work.paths.start,
            work.paths.end,
            a.samples,
            cell_paths / wall,
            control.draws() as f64 / wall,
            backend.summary(),
        );
    }
    Ok(())
}

fn progress_bar(work: &Workload, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::new(work.path_count());
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} paths  {msg}  ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

fn progress_line(work: &Workload, control: &Control, started: Instant) -> String {
    let done = control.paths_done();
    let secs = started.elapsed().as_secs_f64();
    let left = work.path_count().saturating_sub(done) as f64;
    let eta = if done > 0 {
        left * secs / done as f64
    } else {
        f64::NAN
    };
    format!(
        "{done}/{} paths ({} cells each) after {secs:.0} s, {:.3e} draws/s, ETA {eta:.0} s",
        work.path_count(),
        work.grid.cells(),
        control.draws() as f64 / secs.max(1e-9)
    )
}

fn update_bar(bar: &ProgressBar, work: &Workload, control: &Control, started: Instant) {
    let done = control.paths_done();
    let secs = started.elapsed().as_secs_f64().max(1e-9);
    bar.set_position(done);
    bar.set_message(format!(
        "{} cells x {done} paths, {:.2e} draws/s",
        work.grid.cells(),
        control.draws() as f64 / secs
    ));
}
