//! `--backend` and `--adapter`: where a table is computed, shared by
//! `generate` and `bench`.

#[cfg(feature = "gpu")]
use crate::generator::gpu::GpuGenerator;
use crate::generator::{Backend, Control, Counts, CpuBackend, GenerateError, Workload};
use crate::provenance::Provenance;
use anyhow::anyhow;
use std::sync::Mutex;

/// Which backend to use.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// The GPU when a hardware adapter opens, else the CPU (with a notice).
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
}

#[derive(Default)]
struct Used {
    gpu: bool,
    cpu: bool,
    #[cfg_attr(not(feature = "gpu"), allow(dead_code))]
    gpu_failure: Option<String>,
}

impl Selected {
    /// Opens the backend for `choice`.
    pub fn open(
        choice: Choice,
        adapter: Option<&str>,
        threads: usize,
        quiet: bool,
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
            match GpuGenerator::new(adapter) {
                // A software rasteriser (lavapipe, SwiftShader) is slower
                // than the CPU backend: `auto` takes it only when named.
                Ok(g)
                    if choice == Choice::Auto
                        && adapter.is_none()
                        && g.gpu().description().device_type == "Cpu" =>
                {
                    if !quiet {
                        eprintln!(
                            "note: the only GPU adapter is a software one ({}); using the faster CPU backend (--backend gpu forces it)",
                            g.gpu().description().name
                        );
                    }
                    Ok(cpu_only(true))
                }
                Ok(g) => Ok(Selected {
                    gpu: Some(g),
                    cpu,
                    fallback: choice == Choice::Auto,
                    quiet,
                    used: Mutex::default(),
                }),
                Err(e) if choice == Choice::Auto => {
                    if !quiet {
                        eprintln!(
                            "note: {e}; using the CPU backend",
                            e = crate::error::Chain(&e)
                        );
                    }
                    Ok(cpu_only(true))
                }
                Err(e) => Err(anyhow!(
                    "--backend gpu: {e} (--backend cpu runs without a GPU)",
                    e = crate::error::Chain(&e)
                )),
            }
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

    /// Records in `prov` which backend computed the counts, and the adapter.
    pub fn describe(&self, prov: &mut Provenance) {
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
