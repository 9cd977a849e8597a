//! `--backend` and `--adapter`: where a table is computed, shared by
//! `generate` and `bench`.

#[cfg(feature = "gpu")]
use crate::generator::gpu::GpuGenerator;
use crate::generator::{Backend, Control, Counts, CpuBackend, GenerateError, Workload};
#[cfg(feature = "gpu")]
use crate::provenance::ProbeRate;
use crate::provenance::{AutoProbe, GpuSelftest, Provenance};
use anyhow::anyhow;
use std::sync::Mutex;
#[cfg(feature = "gpu")]
use std::time::{Duration, Instant};

/// Time `--backend auto` may spend measuring each candidate (0.3 s in all
/// for the CPU and one GPU).
#[cfg(feature = "gpu")]
const PROBE_BUDGET: Duration = Duration::from_millis(150);

/// Which backend to use.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// The faster of the CPU and a GPU that opens and passes its self-check,
    /// measured on the job's grid (a software GPU only when named with
    /// --adapter).
    Auto,
    /// The GPU; fail when there is none.
    Gpu,
    /// The CPU threads.
    Cpu,
}

/// The backend a run uses. With `auto`, a GPU failure during the run hands
/// the failed block and all later ones to the CPU (the counts are the same).
pub struct Selected {
    #[cfg(feature = "gpu")]
    gpu: Option<GpuGenerator>,
    cpu: CpuBackend,
    // Read only by the GPU fallback.
    #[cfg_attr(not(feature = "gpu"), allow(dead_code))]
    fallback: bool,
    #[cfg_attr(not(feature = "gpu"), allow(dead_code))]
    quiet: bool,
    used: Mutex<Used>,
    /// The GPU's self-check, when a GPU was opened.
    selftest: Option<GpuSelftest>,
    /// What `auto` measured, when it measured.
    probe: Option<AutoProbe>,
}

#[derive(Default)]
struct Used {
    gpu: bool,
    cpu: bool,
    #[cfg_attr(not(feature = "gpu"), allow(dead_code))]
    gpu_failure: Option<String>,
}

impl Selected {
    /// Opens the backend for `choice`, for the job `work`. A GPU first
    /// passes its self-check on `work` (every kernel against its CPU twin,
    /// then the corners of the grid on both backends): `gpu` fails when it
    /// does not, `auto` goes on with the CPU. `auto` then measures the CPU
    /// and the GPU on `work`'s grid and keeps the faster.
    pub fn open(
        choice: Choice,
        adapter: Option<&str>,
        threads: usize,
        quiet: bool,
        work: &Workload,
    ) -> anyhow::Result<Selected> {
        let cpu = CpuBackend {
            threads,
            kernel: crate::generator::simd::WalkKernel::Auto,
        };
        let cpu_only = |fallback| Selected {
            #[cfg(feature = "gpu")]
            gpu: None,
            cpu,
            fallback,
            quiet,
            used: Mutex::default(),
            selftest: None,
            probe: None,
        };
        if choice == Choice::Cpu {
            if adapter.is_some() {
                return Err(anyhow!(
                    "--adapter chooses a GPU adapter; drop it or use --backend gpu|auto"
                ));
            }
            return Ok(cpu_only(false));
        }
        #[cfg(feature = "gpu")]
        {
            use crate::generator::gpu::selftest;
            let auto = choice == Choice::Auto;
            selftest::fault_from_env()?;
            let g = match GpuGenerator::new(adapter) {
                // A software rasteriser (lavapipe, SwiftShader) is slower
                // than the CPU backend: `auto` takes it only when named.
                Ok(g)
                    if auto && adapter.is_none() && g.gpu().description().device_type == "Cpu" =>
                {
                    if !quiet {
                        eprintln!(
                            "note: the only GPU adapter is a software one ({}); using the faster CPU backend (--backend gpu forces it)",
                            g.gpu().description().name
                        );
                    }
                    return Ok(cpu_only(true));
                }
                Ok(g) => g,
                Err(e) if auto => {
                    if !quiet {
                        eprintln!(
                            "note: {e}; using the CPU backend",
                            e = crate::error::Chain(&e)
                        );
                    }
                    return Ok(cpu_only(true));
                }
                Err(e) => {
                    return Err(anyhow!(
                        "--backend gpu: {e} (--backend cpu runs without a GPU)",
                        e = crate::error::Chain(&e)
                    ));
                }
            };
            let name = g.gpu().description().name.clone();
            let check = match selftest::self_check(&g, work, threads) {
                Ok(c) => c,
                Err(e) if auto => {
                    if !quiet {
                        eprintln!(
                            "note: the GPU {name} failed while checking itself ({e}); using the CPU backend",
                            e = crate::error::Chain(&e)
                        );
                    }
                    return Ok(cpu_only(true));
                }
                Err(e) => {
                    return Err(anyhow!(
                        "--backend gpu: the GPU {name} failed while checking itself: {e} (--backend cpu runs without it)",
                        e = crate::error::Chain(&e)
                    ));
                }
            };
            let record = GpuSelftest {
                adapter: name.clone(),
                kernels: check.kernels.iter().map(|k| k.to_string()).collect(),
                kernel_words: check.kernel_words as u64,
                spot_cells: check.spot_cells,
                spot_paths: check.spot_paths,
                seconds: check.seconds,
                passed: check.passed(),
                failure: check.failure.clone(),
            };
            if let Some(failure) = &check.failure {
                if !auto {
                    return Err(anyhow!(
                        "--backend gpu: the GPU {name} failed its self-check: {failure}; a table made on it would differ from the CPU's. Use --backend cpu (or auto), and please report it with the output of `lanecast bench --json`"
                    ));
                }
                if !quiet {
                    eprintln!(
                        "note: the GPU {name} failed its self-check ({failure}); using the CPU backend"
                    );
                }
                return Ok(Selected {
                    selftest: Some(record),
                    ..cpu_only(true)
                });
            }
            let probe = if auto {
                let (probe, gpu_faster) = probe(&g, &cpu, work, &name)?;
                if !quiet {
                    let rate = |i: usize| probe.candidates[i].cell_paths_per_s;
                    eprintln!(
                        "note: --backend auto measured the CPU at {:.3e} and the GPU {name} at {:.3e} cell-paths/s on this grid; using the {}",
                        rate(0),
                        rate(1),
                        if gpu_faster { "GPU" } else { "CPU, the faster" }
                    );
                }
                if !gpu_faster {
                    return Ok(Selected {
                        selftest: Some(record),
                        probe: Some(probe),
                        ..cpu_only(true)
                    });
                }
                Some(probe)
            } else {
                None
            };
            Ok(Selected {
                gpu: Some(g),
                cpu,
                fallback: auto,
                quiet,
                used: Mutex::default(),
                selftest: Some(record),
                probe,
            })
        }
        #[cfg(not(feature = "gpu"))]
        {
            if choice == Choice::Gpu || adapter.is_some() {
                return Err(anyhow!(
                    "this lanecast was built without the `gpu` feature; rebuild with it or use --backend cpu"
                ));
            }
            if !quiet {
                eprintln!("note: built without GPU support; using the CPU backend");
            }
            Ok(cpu_only(true))
        }
    }

    /// The GPU generator, when one is open.
    #[cfg(feature = "gpu")]
    pub fn gpu(&self) -> Option<&GpuGenerator> {
        self.gpu.as_ref()
    }

    /// The GPU's self-check, when a GPU was opened.
    pub fn selftest(&self) -> Option<&GpuSelftest> {
        self.selftest.as_ref()
    }

    /// Records in `prov` which backend computed the counts, the adapter,
    /// the GPU's self-check and what `auto` measured.
    pub fn describe(&self, prov: &mut Provenance) {
        prov.gpu_selftest = self.selftest.clone();
        prov.auto_probe = self.probe.clone();
        let used = self.used.lock().unwrap_or_else(|p| p.into_inner());
        prov.backend = match (used.gpu, used.cpu) {
            (true, true) => "gpu, then cpu".to_string(),
            (true, false) => "gpu".to_string(),
            _ => "cpu".to_string(),
        };
        #[cfg(feature = "gpu")]
        if used.gpu {
            if let Some(g) = &self.gpu {
                let d = g.gpu().description();
                prov.adapter = Some(d.name.clone());
                prov.graphics_api = Some(d.backend.clone());
                prov.driver = Some(format!("{} {}", d.driver, d.driver_info).trim().to_string());
            }
        }
    }

    /// One line for the user: what ran where.
    pub fn summary(&self) -> String {
        #[cfg(feature = "gpu")]
        if let Some(g) = &self.gpu {
            let used = self.used.lock().unwrap_or_else(|p| p.into_inner());
            return match &used.gpu_failure {
                Some(e) => format!(
                    "GPU {} failed ({e}), CPU finished",
                    g.gpu().description().name
                ),
                None => format!("GPU {}", g.gpu().description()),
            };
        }
        format!(
            "CPU, {} threads",
            crate::generator::cpu::effective_threads(self.cpu.threads)
        )
    }
}

/// The rate of `backend` on `work`'s grid in (μ, σ) cells × paths per
/// second, measured on its whole μ and d axes at its first and last σ (the
/// cost of a path depends on μ, the vehicles per window; on the whole grid
/// one path's fixed costs, the count array among them, would dominate):
/// one path to warm up, then growing runs of the job's first paths until
/// one takes 20 ms or [`PROBE_BUDGET`] is spent.
#[cfg(feature = "gpu")]
fn rate(backend: &dyn Backend, work: &Workload) -> Result<f64, GenerateError> {
    let started = Instant::now();
    let sigma = &work.grid.sigma;
    let grid = crate::grid::Grid {
        sigma: if sigma.count > 1 {
            crate::grid::Axis {
                start: sigma.start,
                step: sigma.value(sigma.count - 1) - sigma.start,
                count: 2,
            }
        } else {
            *sigma
        },
        ..work.grid
    };
    let cells = grid.cells() as f64;
    let available = work.paths.end - work.paths.start;
    let run = |n: u64| -> Result<f64, GenerateError> {
        let w = Workload {
            grid,
            seed: work.seed,
            paths: work.paths.start..work.paths.start + n,
        };
        let t = Instant::now();
        backend.generate(&w, &Control::new())?;
        Ok(t.elapsed().as_secs_f64().max(1e-9))
    };
    run(1)?;
    let mut n = 1u64;
    loop {
        let dt = run(n)?;
        let r = cells * n as f64 / dt;
        let left = PROBE_BUDGET.saturating_sub(started.elapsed()).as_secs_f64();
        if dt >= 0.02 || n == available {
            return Ok(r);
        }
        // The next run aimed at 25 ms, 2 to 16 times this one, if it fits.
        let next = ((n as f64 * 0.025 / dt) as u64)
            .clamp(2 * n, 16 * n)
            .min(available);
        if dt * next as f64 / n as f64 > left {
            return Ok(r);
        }
        n = next;
    }
}

/// Measures the CPU and the GPU `g` on `work`'s grid: the record and
/// whether the GPU is the faster.
#[cfg(feature = "gpu")]
fn probe(
    g: &GpuGenerator,
    cpu: &CpuBackend,
    work: &Workload,
    adapter: &str,
) -> anyhow::Result<(AutoProbe, bool)> {
    let started = Instant::now();
    let r_cpu = rate(cpu, work)?;
    let r_gpu = rate(g, work)?;
    let gpu_faster = r_gpu > r_cpu;
    Ok((
        AutoProbe {
            candidates: vec![
                ProbeRate {
                    backend: "cpu".into(),
                    adapter: None,
                    cell_paths_per_s: r_cpu,
                },
                ProbeRate {
                    backend: "gpu".into(),
                    adapter: Some(adapter.to_string()),
                    cell_paths_per_s: r_gpu,
                },
            ],
            chosen: if gpu_faster { "gpu" } else { "cpu" }.into(),
            seconds: started.elapsed().as_secs_f64(),
        },
        gpu_faster,
    ))
}

impl Backend for Selected {
    fn generate(&self, work: &Workload, control: &Control) -> Result<Counts, GenerateError> {
        #[cfg(feature = "gpu")]
        if let Some(g) = &self.gpu {
            let failed = self
                .used
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .gpu_failure
                .is_some();
            if !failed {
                match Backend::generate(g, work, control) {
                    Ok(c) => {
                        self.used.lock().unwrap_or_else(|p| p.into_inner()).gpu = true;
                        return Ok(c);
                    }
                    Err(e @ GenerateError::Backend { .. }) if self.fallback => {
                        let msg = crate::error::Chain(&e).to_string();
                        if !self.quiet {
                            eprintln!(
                                "note: {msg}; the CPU takes over from path {} (the table is the same)",
                                work.paths.start
                            );
                        }
                        self.used
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .gpu_failure = Some(msg);
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        let c = self.cpu.generate(work, control)?;
        self.used.lock().unwrap_or_else(|p| p.into_inner()).cpu = true;
        Ok(c)
    }

    fn name(&self) -> &'static str {
        "selected"
    }
}
