//! The GPU backend: the kernel of [`super::kernel`] as WGSL compute shaders
//! (`shaders/*.wgsl`) run through wgpu.
//!
//! The shaders are twins of the CPU code — the same Philox stream, the same
//! portable math kernels, the same walk and bins — so a GPU table is
//! byte-identical to a CPU table of the same workload. The tests check that
//! on Mesa's software Vulkan (lavapipe), and [`selftest`] lets anyone check
//! the kernels on their own device.
//!
//! * [`Gpu`] opens an adapter and a device, and turns every wgpu failure
//!   (no adapter, device lost, out of memory, shader errors, mapping
//!   failures) into a [`GpuError`] instead of a panic.
//! * [`GpuGenerator`] runs a [`super::Workload`] in short submissions that
//!   respect the adapter's limits.

mod generate;
pub mod selftest;

pub use generate::{GpuGenerator, RESERVED_WORDS};

use std::fmt;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// WGSL sources, in the order they are concatenated (WGSL has no includes).
pub(crate) const MATH_WGSL: &str = include_str!("../../../shaders/math.wgsl");
pub(crate) const PHILOX_WGSL: &str = include_str!("../../../shaders/philox.wgsl");
pub(crate) const MULHI_EMULATED_WGSL: &str = include_str!("../../../shaders/mulhi_emulated.wgsl");
pub(crate) const MULHI_INT64_WGSL: &str = include_str!("../../../shaders/mulhi_int64.wgsl");
pub(crate) const GENERATE_WGSL: &str = include_str!("../../../shaders/generate.wgsl");
pub(crate) const SELFTEST_WGSL: &str = include_str!("../../../shaders/selftest.wgsl");

/// Why the GPU backend cannot run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GpuError {
    /// No adapter at all (no GPU driver, no software Vulkan).
    NoAdapter(String),
    /// `--adapter NAME` matched none of the adapters.
    AdapterNotFound {
        /// The name asked for.
        wanted: String,
        /// The adapters there are.
        available: Vec<String>,
    },
    /// The adapter refused to open a device.
    Device(String),
    /// The shaders did not compile or the pipeline was rejected.
    Shader(String),
    /// A buffer could not be allocated.
    OutOfMemory(String),
    /// The device was lost (driver reset, watchdog, unplugged).
    DeviceLost(String),
    /// Reading results back failed.
    Map(String),
    /// The workload does not fit the adapter's limits.
    Limits(String),
    /// Any other error the device reported.
    Other(String),
}

impl fmt::Display for GpuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GpuError::NoAdapter(why) => write!(
                f,
                "no GPU adapter found ({why}); install a Vulkan driver (for a software one: apt-get install mesa-vulkan-drivers libvulkan1) or use the CPU backend"
            ),
            GpuError::AdapterNotFound { wanted, available } => write!(
                f,
                "no adapter matches `{wanted}`; available: {}",
                if available.is_empty() {
                    "none".to_string()
                } else {
                    available.join("; ")
                }
            ),
            GpuError::Device(s) => write!(f, "the adapter did not open a device: {s}"),
            GpuError::Shader(s) => write!(
                f,
                "the GPU shaders were rejected (a driver or wgpu bug; please report it): {s}"
            ),
            GpuError::OutOfMemory(s) => write!(
                f,
                "the GPU ran out of memory: {s}; use a smaller grid or the CPU backend"
            ),
            GpuError::DeviceLost(s) => write!(
                f,
                "the GPU device was lost: {s}; nothing was written, run again or use the CPU backend"
            ),
            GpuError::Map(s) => write!(f, "reading results back from the GPU failed: {s}"),
            GpuError::Limits(s) => write!(f, "{s}"),
            GpuError::Other(s) => write!(f, "GPU error: {s}"),
        }
    }
}

impl From<GpuError> for super::GenerateError {
    fn from(e: GpuError) -> Self {
        super::GenerateError::Backend {
            backend: "gpu",
            source: Box::new(e),
        }
    }
}

/// What an adapter is, in words: recorded in table provenance.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdapterDescription {
    /// Adapter name, e.g. `NVIDIA H100 80GB HBM3` or `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// Graphics API, e.g. `Vulkan`.
    pub backend: String,
    /// Driver name.
    pub driver: String,
    /// Driver version details.
    pub driver_info: String,
    /// Discrete, integrated, virtual, CPU or other.
    pub device_type: String,
}

impl AdapterDescription {
    fn of(info: &wgpu::AdapterInfo) -> AdapterDescription {
        AdapterDescription {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            driver: info.driver.clone(),
            driver_info: info.driver_info.clone(),
            device_type: format!("{:?}", info.device_type),
        }
    }
}

impl fmt::Display for AdapterDescription {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}, {} {}, {})",
            self.name, self.backend, self.driver, self.driver_info, self.device_type
        )
    }
}

fn instance() -> wgpu::Instance {
    // WGPU_BACKEND (e.g. `vulkan`) narrows the APIs tried.
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
    if wgpu::Backends::from_env().is_none() {
        desc.backends = wgpu::Backends::PRIMARY;
    }
    wgpu::Instance::new(desc)
}

/// The adapters wgpu finds (honouring `WGPU_BACKEND`).
pub fn adapters() -> Vec<AdapterDescription> {
    let instance = instance();
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(|a| AdapterDescription::of(&a.get_info()))
        .collect()
}

/// An open device and queue, with wgpu's error reporting turned into values.
pub struct Gpu {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    description: AdapterDescription,
    pub(crate) limits: wgpu::Limits,
    int64: bool,
    uncaptured: Arc<Mutex<Option<String>>>,
    lost: Arc<Mutex<Option<String>>>,
    /// A rewrite applied to every WGSL source before it is compiled (the
    /// contraction stress test; see [`Gpu::set_shader_rewrite`]).
    rewrite: Option<ShaderRewrite>,
}

/// A function from WGSL source to WGSL source, or why it failed.
pub type ShaderRewrite =
    Arc<dyn Fn(&str) -> Result<String, Box<dyn std::error::Error + Send + Sync>> + Send + Sync>;

impl fmt::Debug for Gpu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Gpu")
            .field("adapter", &self.description)
            .finish_non_exhaustive()
    }
}

impl Gpu {
    /// Rewrites every WGSL source compiled on this device from now on with
    /// `f`: a testing aid for what an aggressive driver might do (the
    /// contraction stress test fuses every product that feeds an addition
    /// into an `fma`, and the tables must not change).
    #[doc(hidden)]
    pub fn set_shader_rewrite(&mut self, f: ShaderRewrite) {
        self.rewrite = Some(f);
    }

    /// Opens an adapter: the first whose name contains `adapter`
    /// (case-insensitive) when given, else the one wgpu prefers
    /// (a discrete GPU over an integrated one over a software one).
    pub fn open(adapter: Option<&str>) -> Result<Gpu, GpuError> {
        let instance = instance();
        let all = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        let chosen = match adapter {
            Some(wanted) => {
                let needle = wanted.to_lowercase();
                all.into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&needle))
                    .ok_or_else(|| GpuError::AdapterNotFound {
                        wanted: wanted.to_string(),
                        available: adapters().into_iter().map(|d| d.to_string()).collect(),
                    })?
            }
            None => {
                if all.is_empty() {
                    return Err(GpuError::NoAdapter(match wgpu::Backends::from_env() {
                        Some(b) => format!("WGPU_BACKEND allows {b:?}"),
                        None => "tried Vulkan, Metal and DX12".to_string(),
                    }));
                }
                pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    force_fallback_adapter: false,
                    compatible_surface: None,
                    apply_limit_buckets: false,
                }))
                .map_err(|e| GpuError::NoAdapter(e.to_string()))?
            }
        };
        let description = AdapterDescription::of(&chosen.get_info());
        log::info!("GPU adapter: {description}");
        // Ask for everything the adapter can do: the generator sizes its
        // dispatches from these limits.
        let limits = chosen.limits();
        // Native 64-bit products for Philox where the adapter has them.
        let int64 = chosen.features().contains(wgpu::Features::SHADER_INT64);
        log::debug!("SHADER_INT64: {int64}");
        let features = if int64 {
            wgpu::Features::SHADER_INT64
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) = pollster::block_on(chosen.request_device(&wgpu::DeviceDescriptor {
            label: Some("lanecast"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let uncaptured = Arc::new(Mutex::new(None));
        let lost = Arc::new(Mutex::new(None));
        {
            let slot = Arc::clone(&uncaptured);
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                let mut s = slot.lock().unwrap_or_else(|p| p.into_inner());
                s.get_or_insert_with(|| e.to_string());
            }));
            let slot = Arc::clone(&lost);
            device.set_device_lost_callback(move |reason, msg| {
                let mut s = slot.lock().unwrap_or_else(|p| p.into_inner());
                s.get_or_insert_with(|| format!("{reason:?}: {msg}"));
            });
        }
        Ok(Gpu {
            device,
            queue,
            description,
            limits,
            int64,
            uncaptured,
            lost,
            rewrite: None,
        })
    }

    /// The adapter in use.
    pub fn description(&self) -> &AdapterDescription {
        &self.description
    }

    /// Whether shaders compiled from now on use native 64-bit products
    /// (the adapter has `SHADER_INT64`) rather than their 32-bit emulation.
    pub fn native_int64(&self) -> bool {
        self.int64
    }

    /// Makes shaders compiled from now on emulate 64-bit products even where
    /// the adapter has them (for comparisons; the results are the same).
    pub fn emulate_int64(&mut self) {
        self.int64 = false;
    }

    /// The Philox sources for this device: the 64-bit product, native or
    /// emulated, then philox.wgsl.
    pub(crate) fn philox_sources(&self) -> [&'static str; 2] {
        let mulhi = if self.int64 {
            MULHI_INT64_WGSL
        } else {
            MULHI_EMULATED_WGSL
        };
        [mulhi, PHILOX_WGSL]
    }

    /// Fails with the first error the device reported since opening.
    pub(crate) fn check(&self) -> Result<(), GpuError> {
        if let Some(msg) = self.lost.lock().unwrap_or_else(|p| p.into_inner()).clone() {
            return Err(GpuError::DeviceLost(msg));
        }
        if let Some(msg) = self
            .uncaptured
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
        {
            return Err(if msg.to_lowercase().contains("out of memory") {
                GpuError::OutOfMemory(msg)
            } else {
                GpuError::Other(msg)
            });
        }
        Ok(())
    }

    /// Compiles WGSL `source` into a compute pipeline with entry point
    /// `entry`, reporting shader errors as [`GpuError::Shader`].
    ///
    /// With a [`Gpu::set_shader_rewrite`], the source is rewritten first.
    ///
    /// The bind group layout is explicit: binding 0 is the contraction
    /// fence uniform, then one binding per entry of `bindings` (`Some(true)`:
    /// read-only storage, `Some(false)`: read-write storage, `None`: uniform).
    pub(crate) fn pipeline(
        &self,
        label: &str,
        source: &str,
        entry: &str,
        bindings: &[Option<bool>],
    ) -> Result<(wgpu::ComputePipeline, wgpu::BindGroupLayout), GpuError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let entry_of = |binding: u32, ty: Option<bool>| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match ty {
                    None => wgpu::BufferBindingType::Uniform,
                    Some(read_only) => wgpu::BufferBindingType::Storage { read_only },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let entries: Vec<wgpu::BindGroupLayoutEntry> = std::iter::once(entry_of(0, None))
            .chain(
                bindings
                    .iter()
                    .enumerate()
                    .map(|(i, &t)| entry_of(i as u32 + 1, t)),
            )
            .collect();
        let bind_layout = self
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(label),
                entries: &entries,
            });
        let pipeline_layout = self
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(&bind_layout)],
                immediate_size: 0,
            });
        let rewritten;
        let source = match &self.rewrite {
            Some(f) => {
                rewritten =
                    f(source).map_err(|e| GpuError::Shader(format!("{label}: rewrite: {e}")))?;
                rewritten.as_str()
            }
            None => source,
        };
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[],
                    // Every shader zeroes its own workgroup memory.
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader(format!("{label}: {e}")));
        }
        self.check()?;
        Ok((pipeline, bind_layout))
    }

    /// Creates a buffer, reporting allocation failure as
    /// [`GpuError::OutOfMemory`].
    pub(crate) fn buffer(
        &self,
        label: &str,
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, GpuError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(16),
            usage,
            mapped_at_creation: false,
        });
        let invalid = pollster::block_on(validation.pop());
        let oom = pollster::block_on(scope.pop());
        if let Some(e) = oom {
            return Err(GpuError::OutOfMemory(format!(
                "buffer `{label}` of {size} bytes: {e}"
            )));
        }
        if let Some(e) = invalid {
            return Err(GpuError::Other(format!(
                "buffer `{label}` of {size} bytes: {e}"
            )));
        }
        Ok(buffer)
    }

    /// A storage buffer holding `data`.
    pub(crate) fn storage_with<T: bytemuck::Pod>(
        &self,
        label: &str,
        data: &[T],
    ) -> Result<wgpu::Buffer, GpuError> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let buffer = self.buffer(
            label,
            bytes.len() as u64,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        )?;
        self.queue.write_buffer(&buffer, 0, bytes);
        Ok(buffer)
    }

    /// The `contraction_fence` uniform of math.wgsl: a zero the shader
    /// compiler cannot see.
    pub(crate) fn fence_buffer(&self) -> Result<wgpu::Buffer, GpuError> {
        let buffer = self.buffer(
            "contraction fence",
            16,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        )?;
        self.queue.write_buffer(&buffer, 0, &[0u8; 16]);
        Ok(buffer)
    }

    /// Submits `encoder` and waits for it; returns how long it took.
    pub(crate) fn submit_and_wait(
        &self,
        encoder: wgpu::CommandEncoder,
    ) -> Result<Duration, GpuError> {
        let started = std::time::Instant::now();
        let index = self.queue.submit([encoder.finish()]);
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: None,
            })
            .map_err(|e| {
                // A rejected submission surfaces here as a wait error; the
                // device's own error says why.
                self.check()
                    .err()
                    .unwrap_or_else(|| GpuError::DeviceLost(e.to_string()))
            })?;
        self.check()?;
        Ok(started.elapsed())
    }

    /// Copies `size` bytes of `source` from offset 0 into `staging`
    /// (MAP_READ | COPY_DST) and returns them as `u32` words.
    pub(crate) fn read_u32(
        &self,
        source: &wgpu::Buffer,
        staging: &wgpu::Buffer,
        size: u64,
    ) -> Result<Vec<u32>, GpuError> {
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("read back"),
            });
        encoder.copy_buffer_to_buffer(source, 0, staging, 0, size);
        self.submit_and_wait(encoder)?;
        let slice = staging.slice(0..size);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::DeviceLost(e.to_string()))?;
        rx.recv()
            .map_err(|e| GpuError::Map(e.to_string()))?
            .map_err(|e| GpuError::Map(e.to_string()))?;
        let words = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| GpuError::Map(e.to_string()))?;
            bytemuck::cast_slice::<u8, u32>(&view).to_vec()
        };
        staging.unmap();
        self.check()?;
        Ok(words)
    }
}

/// Concatenates WGSL sources and replaces `const NAME: u32 = ...; // HOST`
/// lines with the given values.
pub(crate) fn assemble(parts: &[&str], host_constants: &[(&str, u32)]) -> String {
    let mut source = parts.join("\n");
    for (name, value) in host_constants {
        let prefix = format!("const {name}: u32 = ");
        let line = source
            .lines()
            .find(|l| l.starts_with(&prefix) && l.ends_with("// HOST"))
            .unwrap_or_else(|| panic!("shader has no host constant {name}"))
            .to_string();
        source = source.replace(&line, &format!("{prefix}{value}u; // HOST"));
    }
    source
}
