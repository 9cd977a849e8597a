//! Host side of `shaders/generate.wgsl`: buffers, dispatch sizing and
//! read-back for one [`Workload`].

use super::{Gpu, GpuError, assemble};
use crate::generator::kernel::Windows;
use crate::generator::{Control, Counts, GenerateError, Workload};
use std::time::Duration;

/// Workgroup memory the shader is allowed (bytes): the portable 32 KiB, or
/// less where the adapter offers less.
const WORKGROUP_MEMORY: u32 = 32 * 1024;

/// Words of workgroup memory not given to the histogram blocks: one for
/// the draw counter, and four left to the backend (wgpu's GL backend adds a
/// workgroup word of its own: llvmpipe refused 32,772 bytes of 32,768 when
/// only the counter was kept).
pub const RESERVED_WORDS: u32 = 5;
/// Invocations per workgroup, or fewer where the adapter allows fewer.
const WORKGROUP_SIZE: u32 = 256;
/// Paths each invocation walks per dispatch (amortises the flushes of the
/// workgroup histogram: one per block of windows).
const PATHS_PER_INVOCATION: u32 = 8;
/// How long one submission should take: short enough that no driver
/// watchdog fires and Ctrl-C is prompt, long enough to keep the device busy.
pub const SUBMISSION_TARGET: Duration = Duration::from_millis(100);
/// Largest normal cache (bytes), or the adapter's largest storage binding
/// where that is smaller.
const NORMAL_CACHE_BYTES: u64 = 256 << 20;
/// The normal cache holds at most this many blocks of four normals per
/// path, so that a batch keeps at least [`MIN_CACHED_PATHS`] paths.
const MIN_CACHED_PATHS: u64 = 1 << 15;

/// `Params` of generate.wgsl, written into its uniform buffer. The two
/// are pinned to each other by `params_have_the_wgsl_layout` (naga lays out
/// the WGSL struct): same fields, order, types, offsets and size.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    seed_lo: u32,
    seed_hi: u32,
    path_base_lo: u32,
    path_base_hi: u32,
    path_count: u32,
    paths_per_group: u32,
    n_windows: u32,
    window_block: u32,
    n_blocks: u32,
    n_d: u32,
    sigma_first: u32,
    hist_sigma_first: u32,
    d_start: f32,
    d_inv_step: f32,
    cache_blocks: u32,
    cache_stride: u32,
    bin_eps: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

/// The table generator on a GPU.
#[derive(Debug)]
pub struct GpuGenerator {
    gpu: Gpu,
    pipeline: wgpu::ComputePipeline,
    bind_layout: wgpu::BindGroupLayout,
    fill_pipeline: wgpu::ComputePipeline,
    fill_layout: wgpu::BindGroupLayout,
    cache_blocks: Option<u32>,
    fence: wgpu::Buffer,
    local_words: u32,
    workgroup_size: u32,
    submission_target: Duration,
}

/// How one workload is cut into dispatches (see [`GpuGenerator::layout`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DispatchLayout {
    /// Windows (μ values) per workgroup.
    pub window_block: u32,
    /// Blocks of windows.
    pub n_blocks: u32,
    /// σ values per histogram buffer.
    pub sigma_per_buffer: u32,
    /// Paths per workgroup.
    pub paths_per_group: u32,
}

impl GpuGenerator {
    /// Opens the adapter (see [`Gpu::open`]) and compiles the shaders.
    pub fn new(adapter: Option<&str>) -> Result<GpuGenerator, GpuError> {
        GpuGenerator::with_gpu(Gpu::open(adapter)?, WORKGROUP_MEMORY)
    }

    /// A generator on an open device, with at most `workgroup_memory` bytes
    /// of workgroup memory per workgroup (the adapter's limit applies too).
    /// Smaller values make more, smaller blocks of windows: the tests use
    /// that to exercise the block boundaries.
    pub fn with_gpu(gpu: Gpu, workgroup_memory: u32) -> Result<GpuGenerator, GpuError> {
        let l = &gpu.limits;
        let memory = workgroup_memory.min(l.max_compute_workgroup_storage_size);
        // The table does not depend on the block size.
        let local_words = (memory / 4).saturating_sub(RESERVED_WORDS);
        if local_words < 2 {
            return Err(GpuError::Limits(format!(
                "the adapter offers {} bytes of workgroup memory; the generator needs at least {}",
                l.max_compute_workgroup_storage_size,
                4 * (RESERVED_WORDS + 2)
            )));
        }
        let workgroup_size = WORKGROUP_SIZE
            .min(l.max_compute_invocations_per_workgroup)
            .min(l.max_compute_workgroup_size_x);
        let source = assemble(
            &[
                super::MATH_WGSL,
                gpu.philox_sources()[0],
                gpu.philox_sources()[1],
                super::GENERATE_WGSL,
            ],
            &[
                ("WORKGROUP_SIZE", workgroup_size),
                ("LOCAL_WORDS", local_words),
                ("PATHS_PER_INVOCATION", PATHS_PER_INVOCATION),
            ],
        );
        // Bindings 1..=8 of generate.wgsl: params, window_len,
        // window_inv_len, sigma_values, d_values, histogram, draws,
        // normal_cache. Both entry points take the same layout.
        let bindings = [
            None,
            Some(true),
            Some(true),
            Some(true),
            Some(true),
            Some(false),
            Some(false),
            Some(false),
        ];
        let (pipeline, bind_layout) =
            gpu.pipeline("generate.wgsl", &source, "generate", &bindings)?;
        let (fill_pipeline, fill_layout) =
            gpu.pipeline("generate.wgsl", &source, "fill_normals", &bindings)?;
        let fence = gpu.fence_buffer()?;
        Ok(GpuGenerator {
            gpu,
            pipeline,
            bind_layout,
            fill_pipeline,
            fill_layout,
            cache_blocks: None,
            fence,
            local_words,
            workgroup_size,
            submission_target: SUBMISSION_TARGET,
        })
    }

    /// Sets how long one submission should take (default
    /// 100 ms). Any value gives the same table.
    pub fn set_submission_target(&mut self, target: Duration) {
        self.submission_target = target.max(Duration::from_micros(1));
    }

    /// Sets the blocks of four normals per path that are computed once per
    /// batch and shared by every σ; walks beyond them compute their own. The
    /// default is enough for the longest window (within a 256 MiB cache) on
    /// hardware GPUs and none on software adapters, where it measured
    /// slower; the environment variable `LANECAST_GPU_NORMAL_CACHE=BLOCKS`
    /// overrides the default. Any value, 0 included, gives the same table.
    pub fn set_normal_cache_blocks(&mut self, blocks: u32) {
        self.cache_blocks = Some(blocks);
    }

    /// Blocks of normals per path cached for `work`, and the most paths one
    /// batch may hold.
    fn normal_cache(&self, w: &Windows) -> (u32, u64) {
        let limits = &self.gpu.limits;
        let budget = NORMAL_CACHE_BYTES
            .min(limits.max_storage_buffer_binding_size)
            .min(limits.max_buffer_size);
        // At σ = 0 a path draws ⌈L_max⌉ + 1 headways; a margin covers the
        // small-σ fluctuations. Walks that need more compute the rest.
        let longest = f64::from(w.len.last().copied().unwrap_or(1.0));
        let want = ((longest + 16.0) / 4.0).ceil().min(f64::from(u32::MAX)) as u64;
        let cap = (budget / (MIN_CACHED_PATHS * 16)).max(1);
        // On a software adapter (lavapipe) reading the cache measured slower
        // than recomputing (docs/BENCHMARKS.md), so it is off there.
        let default = if self.gpu.description().device_type == "Cpu" {
            0
        } else {
            want
        };
        let blocks = self
            .cache_blocks
            .or_else(|| {
                std::env::var("LANECAST_GPU_NORMAL_CACHE")
                    .ok()
                    .and_then(|v| v.parse().ok())
            })
            .map_or(default.min(cap), |b| u64::from(b).min(cap)) as u32;
        let paths = if blocks == 0 {
            u64::MAX
        } else {
            budget / (u64::from(blocks) * 16)
        };
        (blocks, paths)
    }

    /// The adapter in use.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// How `work` is cut: windows per workgroup (as many as fit in
    /// workgroup memory), σ values per histogram buffer (as many as one
    /// storage binding holds) and paths per workgroup.
    pub fn layout(&self, work: &Workload) -> Result<DispatchLayout, GpuError> {
        let g = &work.grid;
        let bins = g.d.count + 1;
        let n_windows = g.mu.count;
        let limits = &self.gpu.limits;
        if bins > self.local_words {
            return Err(GpuError::Limits(format!(
                "the d axis has {} values, but one window's {bins} bins do not fit in the adapter's {} bytes of workgroup memory; use a coarser d step or the CPU backend",
                g.d.count,
                (self.local_words + RESERVED_WORDS) * 4
            )));
        }
        let window_block = (self.local_words / bins).min(n_windows);
        let n_blocks = n_windows.div_ceil(window_block);
        let row_bytes = u64::from(n_windows) * u64::from(bins) * 4;
        let binding = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        if row_bytes > binding {
            return Err(GpuError::Limits(format!(
                "one σ row of the histogram ({} μ × {bins} bins = {row_bytes} bytes) exceeds the adapter's largest storage binding ({binding} bytes); use a coarser μ or d axis or the CPU backend",
                n_windows
            )));
        }
        let per_dim = limits.max_compute_workgroups_per_dimension;
        let sigma_per_buffer = ((binding / row_bytes).min(u64::from(g.sigma.count)) as u32)
            .min(per_dim)
            .max(1);
        Ok(DispatchLayout {
            window_block,
            n_blocks,
            sigma_per_buffer,
            paths_per_group: self.workgroup_size * PATHS_PER_INVOCATION,
        })
    }

    /// Runs `work` and returns its counts, identical to
    /// [`crate::generator::cpu::generate`]'s. Checks `control` between
    /// submissions; a cancelled or failed run returns an error and no counts.
    pub fn generate(&self, work: &Workload, control: &Control) -> Result<Counts, GenerateError> {
        work.validate()?;
        Ok(self.run(work, control)?)
    }

    /// The buffers and bind groups of one run of `work` laid out as `lay`.
    fn buffers(
        &self,
        work: &Workload,
        lay: &DispatchLayout,
        w: &Windows,
    ) -> Result<RunBuffers, RunError> {
        let gpu = &self.gpu;
        let n_windows = w.len.len() as u32;
        let n_sigma = w.sigma.len() as u32;
        let bins = w.bins() as u64;
        let row_bytes = u64::from(n_windows) * bins * 4;

        let len_buf = gpu.storage_with("window_len", &w.len)?;
        let inv_buf = gpu.storage_with("window_inv_len", &w.inv_len)?;
        let sigma_buf = gpu.storage_with("sigma_values", &w.sigma)?;
        let d_buf = gpu.storage_with("d_values", &w.d)?;
        let params = gpu.buffer(
            "params",
            std::mem::size_of::<Params>() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        )?;
        let draws = gpu.buffer(
            "draws",
            16,
            wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        )?;
        // Histogram buffers, each a range of σ values (new buffers are zero).
        let mut hists = Vec::new();
        let mut s0 = 0;
        while s0 < n_sigma {
            let s1 = (s0 + lay.sigma_per_buffer).min(n_sigma);
            let size = u64::from(s1 - s0) * row_bytes;
            let buf = gpu.buffer(
                &format!("histogram σ {s0}..{s1}"),
                size,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            )?;
            hists.push((s0, s1, size, buf));
            s0 = s1;
        }
        let (cache_blocks, cache_paths) = self.normal_cache(w);
        let ppg = u64::from(lay.paths_per_group);
        // A batch's paths fit the cache, and its fill fits one dispatch row.
        let fill_paths = u64::from(gpu.limits.max_compute_workgroups_per_dimension)
            * u64::from(self.workgroup_size);
        let max_groups = (cache_paths.min(fill_paths) / ppg).max(1);
        let cache_bytes = (max_groups * ppg).min(work.path_count()) * u64::from(cache_blocks) * 16;
        let cache_buf = gpu.buffer(
            "normal_cache",
            cache_bytes.max(16),
            wgpu::BufferUsages::STORAGE,
        )?;
        let largest = hists.iter().map(|h| h.2).max().unwrap_or(16);
        let staging = gpu.buffer(
            "read back",
            largest.max(16),
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        )?;
        let bind = |layout: &wgpu::BindGroupLayout, hist: &wgpu::Buffer| {
            let entries: Vec<wgpu::BindGroupEntry> = [
                &self.fence,
                &params,
                &len_buf,
                &inv_buf,
                &sigma_buf,
                &d_buf,
                hist,
                &draws,
                &cache_buf,
            ]
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
            gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("generate"),
                layout,
                entries: &entries,
            })
        };
        let bind_groups: Vec<wgpu::BindGroup> = hists
            .iter()
            .map(|(_, _, _, hist)| bind(&self.bind_layout, hist))
            .collect();
        let fill_group = bind(&self.fill_layout, &hists[0].3);
        gpu.check()?;
        Ok(RunBuffers {
            params,
            draws,
            hists,
            staging,
            bind_groups,
            fill_group,
            cache_blocks,
            max_groups,
        })
    }

    /// Clears the draw counters and fills the normal cache for a batch of
    /// `batch_paths` paths, with `params` (σ range 0) in the params buffer.
    fn fill_batch(
        &self,
        b: &RunBuffers,
        params: &Params,
        batch_paths: u64,
        control: &Control,
    ) -> Result<(), RunError> {
        let gpu = &self.gpu;
        gpu.queue
            .write_buffer(&b.params, 0, bytemuck::bytes_of(params));
        let mut encoder = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("clear draws, fill normals"),
            });
        encoder.clear_buffer(&b.draws, 0, None);
        if b.cache_blocks > 0 {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("fill_normals"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.fill_pipeline);
            pass.set_bind_group(0, &b.fill_group, &[]);
            let wgs = batch_paths.div_ceil(u64::from(self.workgroup_size));
            pass.dispatch_workgroups(wgs as u32, 1, 1);
        }
        gpu.submit_and_wait(encoder)?;
        control.add_normals(batch_paths * u64::from(b.cache_blocks) * 4);
        Ok(())
    }

    fn run(&self, work: &Workload, control: &Control) -> Result<Counts, RunError> {
        let gpu = &self.gpu;
        let lay = self.layout(work)?;
        let w = Windows::new(&work.grid);
        let n_windows = w.len.len() as u32;
        let n_sigma = w.sigma.len() as u32;
        let b = self.buffers(work, &lay, &w)?;
        let (cache_blocks, max_groups) = (b.cache_blocks, b.max_groups);
        let ppg = u64::from(lay.paths_per_group);

        let total_paths = work.path_count();
        let total_groups = total_paths.div_ceil(ppg);
        let per_dim = u64::from(gpu.limits.max_compute_workgroups_per_dimension);
        // Work units (σ values × path groups) per submission, adapted to the
        // measured speed so that each submission takes about the target.
        let mut units: u64 = 1;
        let mut group = 0u64;
        while group < total_groups {
            let groups = (units / u64::from(n_sigma))
                .clamp(1, per_dim)
                .min(max_groups)
                .min(total_groups - group);
            let first_path = work.paths.start + group * ppg;
            let batch_paths = (groups * ppg).min(work.paths.end - first_path);
            let params_for = |sigma_first: u32, hist_sigma_first: u32| Params {
                seed_lo: work.seed as u32,
                seed_hi: (work.seed >> 32) as u32,
                path_base_lo: first_path as u32,
                path_base_hi: (first_path >> 32) as u32,
                path_count: batch_paths as u32,
                paths_per_group: lay.paths_per_group,
                n_windows,
                window_block: lay.window_block,
                n_blocks: lay.n_blocks,
                n_d: w.d.len() as u32,
                sigma_first,
                hist_sigma_first,
                d_start: w.d_start,
                d_inv_step: w.d_inv_step,
                cache_blocks,
                cache_stride: batch_paths as u32,
                bin_eps: w.bin_eps,
                _pad0: 0,
                _pad1: 0,
                _pad2: 0,
            };
            // Clear the counters and fill the normal cache of this batch.
            self.fill_batch(&b, &params_for(0, 0), batch_paths, control)?;
            for ((h0, h1, _, _), bind_group) in b.hists.iter().zip(&b.bind_groups) {
                let mut s = *h0;
                while s < *h1 {
                    if control.is_cancelled() {
                        return Err(RunError::Cancelled);
                    }
                    let sigmas = ((units / groups).max(1) as u32).min(h1 - s);
                    let params = params_for(s, *h0);
                    gpu.queue
                        .write_buffer(&b.params, 0, bytemuck::bytes_of(&params));
                    let mut encoder =
                        gpu.device
                            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                                label: Some("generate"),
                            });
                    {
                        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                            label: Some("generate"),
                            timestamp_writes: None,
                        });
                        pass.set_pipeline(&self.pipeline);
                        pass.set_bind_group(0, bind_group, &[]);
                        pass.dispatch_workgroups(sigmas, groups as u32, 1);
                    }
                    let took = gpu.submit_and_wait(encoder)?;
                    let done = u64::from(sigmas) * groups;
                    units = next_units(done, took, self.submission_target);
                    s += sigmas;
                }
            }
            let d = gpu.read_u32(&b.draws, &b.staging, 16)?;
            control.add(batch_paths, u64::from(d[0]) | (u64::from(d[1]) << 32));
            control.add_normals(u64::from(d[2]) | (u64::from(d[3]) << 32));
            group += groups;
        }
        let mut hist = Vec::with_capacity(w.hist_len());
        for (_, _, size, buf) in &b.hists {
            hist.extend(gpu.read_u32(buf, &b.staging, *size)?);
        }
        if super::selftest::fault_injected("walk") {
            // Bin 1 of the first window: it counts into every d of its
            // cell (bin 0, "no gap reaches d_0", counts into none).
            if let Some(w) = hist.get_mut(1) {
                *w ^= 1;
            }
        }
        Ok(Counts::from_histogram(work, &hist))
    }
}

/// What one run allocates on the device: buffers named by role, and the
/// bind groups of the walk (one per histogram buffer) and of the fill.
struct RunBuffers {
    params: wgpu::Buffer,
    draws: wgpu::Buffer,
    /// (first σ, end σ, bytes, buffer) of each histogram buffer.
    hists: Vec<(u32, u32, u64, wgpu::Buffer)>,
    staging: wgpu::Buffer,
    bind_groups: Vec<wgpu::BindGroup>,
    fill_group: wgpu::BindGroup,
    /// Normal blocks cached per path (0: no cache).
    cache_blocks: u32,
    /// Path groups per batch (the cache's capacity).
    max_groups: u64,
}

/// The work units for the next submission, from `done` units in `took`:
/// aim at `target`, and at most double or halve at a time.
fn next_units(done: u64, took: Duration, target: Duration) -> u64 {
    let secs = took.as_secs_f64().max(1e-6);
    let ideal = done as f64 * target.as_secs_f64() / secs;
    (ideal.clamp(done as f64 / 2.0, done as f64 * 2.0) as u64).max(1)
}

/// A GPU failure or a cancellation.
enum RunError {
    Gpu(GpuError),
    Cancelled,
}

impl From<GpuError> for RunError {
    fn from(e: GpuError) -> Self {
        RunError::Gpu(e)
    }
}

impl From<RunError> for GenerateError {
    fn from(e: RunError) -> Self {
        match e {
            RunError::Gpu(e) => e.into(),
            RunError::Cancelled => GenerateError::Cancelled,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The WGSL `Params` as naga lays it out for a uniform buffer, beside
    /// the Rust struct: a field added, moved or retyped on one side only
    /// fails here, not as wrong counts on a GPU.
    #[test]
    fn params_have_the_wgsl_layout() {
        use core::mem::{offset_of, size_of};
        let source = super::super::assemble(
            &[
                super::super::MATH_WGSL,
                super::super::MULHI_EMULATED_WGSL,
                super::super::PHILOX_WGSL,
                super::super::GENERATE_WGSL,
            ],
            &[
                ("WORKGROUP_SIZE", 64),
                ("LOCAL_WORDS", 64),
                ("PATHS_PER_INVOCATION", PATHS_PER_INVOCATION),
            ],
        );
        let module = naga::front::wgsl::parse_str(&source).expect("generate.wgsl parses");
        let (members, span) = module
            .types
            .iter()
            .find_map(|(_, t)| match &t.inner {
                naga::TypeInner::Struct { members, span }
                    if t.name.as_deref() == Some("Params") =>
                {
                    Some((members.clone(), *span))
                }
                _ => None,
            })
            .expect("generate.wgsl declares struct Params");
        let wgsl: Vec<(String, u32, &str)> = members
            .iter()
            .map(|m| {
                let kind = match module.types[m.ty].inner {
                    naga::TypeInner::Scalar(naga::Scalar {
                        kind: naga::ScalarKind::Uint,
                        width: 4,
                    }) => "u32",
                    naga::TypeInner::Scalar(naga::Scalar {
                        kind: naga::ScalarKind::Float,
                        width: 4,
                    }) => "f32",
                    _ => "other",
                };
                (m.name.clone().unwrap_or_default(), m.offset, kind)
            })
            .collect();
        // Each field of the Rust struct, in order, with its WGSL type.
        macro_rules! fields {
            ($($field:ident: $kind:literal),* $(,)?) => {
                vec![$((stringify!($field).to_string(), offset_of!(Params, $field), $kind)),*]
            };
        }
        let rust: Vec<(String, usize, &str)> = fields![
            seed_lo: "u32", seed_hi: "u32", path_base_lo: "u32", path_base_hi: "u32",
            path_count: "u32", paths_per_group: "u32", n_windows: "u32", window_block: "u32",
            n_blocks: "u32", n_d: "u32", sigma_first: "u32", hist_sigma_first: "u32",
            d_start: "f32", d_inv_step: "f32", cache_blocks: "u32", cache_stride: "u32",
            bin_eps: "f32", _pad0: "u32", _pad1: "u32", _pad2: "u32",
        ];
        let rust: Vec<(String, u32, &str)> = rust
            .into_iter()
            .map(|(n, o, k)| (n, u32::try_from(o).unwrap(), k))
            .collect();
        assert_eq!(wgsl, rust);
        assert_eq!(span as usize, size_of::<Params>(), "struct sizes");
        // A uniform buffer's struct is a multiple of 16 bytes.
        assert_eq!(size_of::<Params>() % 16, 0);
    }

    #[test]
    fn submissions_adapt_towards_the_target() {
        let t = Duration::from_millis(100);
        assert_eq!(next_units(10, Duration::from_millis(100), t), 10);
        assert_eq!(
            next_units(10, Duration::from_millis(10), t),
            20,
            "at most doubles"
        );
        assert_eq!(
            next_units(10, Duration::from_secs(10), t),
            5,
            "at most halves"
        );
        assert_eq!(next_units(1, Duration::from_secs(10), t), 1, "never zero");
    }
}
