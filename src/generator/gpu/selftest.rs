//! Runs the WGSL Philox and math kernels on a device and compares them bit
//! for bit with their CPU twins in [`crate::rng`] and [`crate::math`].
//!
//! A table is only as portable as these kernels: if a driver rounds one
//! operation differently (or fuses a multiply-add the fence should have
//! stopped), this check says which kernel and which input.

use super::{Gpu, GpuError, GpuGenerator, assemble};
use crate::generator::{Backend, Control, CpuBackend, GenerateError, Workload};
use crate::grid::{Axis, Grid};
use crate::{math, rng};

/// One kernel of `shaders/math.wgsl` or `shaders/philox.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// [`math::exp`] of f32 bits.
    Exp,
    /// [`math::ln`] of f32 bits.
    Ln,
    /// [`math::sqrt`] of f32 bits.
    Sqrt,
    /// [`math::floor`] of f32 bits.
    Floor,
    /// [`math::sin_cos_turns`] of f32 bits: two words out per word in.
    SinCos,
    /// [`rng::uniform_open01`] of a word.
    Uniform,
    /// [`rng::philox4x32_10`]: six words (counter, key) in, four out.
    Philox,
    /// [`rng::normals_from_block`]: four words in, four normals out.
    Normals,
}

impl Kernel {
    /// Every kernel.
    pub const ALL: [Kernel; 8] = [
        Kernel::Exp,
        Kernel::Ln,
        Kernel::Sqrt,
        Kernel::Floor,
        Kernel::SinCos,
        Kernel::Uniform,
        Kernel::Philox,
        Kernel::Normals,
    ];

    /// The kernel's name, as `LANECAST_GPU_FAULT` and messages spell it.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Exp => "exp",
            Kernel::Ln => "ln",
            Kernel::Sqrt => "sqrt",
            Kernel::Floor => "floor",
            Kernel::SinCos => "sin_cos",
            Kernel::Uniform => "uniform",
            Kernel::Philox => "philox",
            Kernel::Normals => "normals",
        }
    }

    fn entry(self) -> &'static str {
        match self {
            Kernel::Exp => "exp_kernel",
            Kernel::Ln => "ln_kernel",
            Kernel::Sqrt => "sqrt_kernel",
            Kernel::Floor => "floor_kernel",
            Kernel::SinCos => "sin_cos_kernel",
            Kernel::Uniform => "uniform_kernel",
            Kernel::Philox => "philox_kernel",
            Kernel::Normals => "normals_kernel",
        }
    }

    /// (input words, output words) per item.
    pub fn shape(self) -> (usize, usize) {
        match self {
            Kernel::SinCos => (1, 2),
            Kernel::Philox => (6, 4),
            Kernel::Normals => (4, 4),
            _ => (1, 1),
        }
    }

    /// The CPU twin applied to `input`.
    pub fn cpu(self, input: &[u32]) -> Vec<u32> {
        let (n_in, _) = self.shape();
        let f = f32::from_bits;
        input
            .chunks_exact(n_in)
            .flat_map(|w| -> Vec<u32> {
                match self {
                    Kernel::Exp => vec![math::exp(f(w[0])).to_bits()],
                    Kernel::Ln => vec![math::ln(f(w[0])).to_bits()],
                    Kernel::Sqrt => vec![math::sqrt(f(w[0])).to_bits()],
                    Kernel::Floor => vec![math::floor(f(w[0])).to_bits()],
                    Kernel::SinCos => {
                        let (s, c) = math::sin_cos_turns(f(w[0]));
                        vec![s.to_bits(), c.to_bits()]
                    }
                    Kernel::Uniform => vec![rng::uniform_open01(w[0]).to_bits()],
                    Kernel::Philox => {
                        rng::philox4x32_10([w[0], w[1], w[2], w[3]], [w[4], w[5]]).to_vec()
                    }
                    Kernel::Normals => rng::normals_from_block([w[0], w[1], w[2], w[3]])
                        .iter()
                        .map(|z| z.to_bits())
                        .collect(),
                }
            })
            .collect()
    }

    /// The WGSL kernel applied to `input` on `gpu`.
    pub fn gpu(self, gpu: &Gpu, input: &[u32]) -> Result<Vec<u32>, GpuError> {
        let (n_in, n_out) = self.shape();
        let items = input.len() / n_in;
        if items == 0 {
            return Ok(Vec::new());
        }
        let source = assemble(
            &[
                super::MATH_WGSL,
                gpu.philox_sources()[0],
                gpu.philox_sources()[1],
                super::SELFTEST_WGSL,
            ],
            &[],
        );
        let (pipeline, layout) = gpu.pipeline(
            "selftest.wgsl",
            &source,
            self.entry(),
            &[Some(true), Some(false)],
        )?;
        let fence = gpu.fence_buffer()?;
        let max_items = gpu.limits.max_compute_workgroups_per_dimension as usize * 64;
        let mut out = Vec::with_capacity(items * n_out);
        for chunk in input[..items * n_in].chunks(max_items * n_in) {
            let chunk_items = chunk.len() / n_in;
            let out_bytes = (chunk_items * n_out * 4) as u64;
            let in_buf = gpu.storage_with("input", chunk)?;
            let out_buf = gpu.buffer(
                "output",
                out_bytes,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            )?;
            let staging = gpu.buffer(
                "read back",
                out_bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            )?;
            let bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("selftest"),
                layout: &layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: fence.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: in_buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: out_buf.as_entire_binding(),
                    },
                ],
            });
            let mut encoder = gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("selftest"),
                });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("selftest"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(chunk_items.div_ceil(64) as u32, 1, 1);
            }
            gpu.submit_and_wait(encoder)?;
            out.extend(gpu.read_u32(&out_buf, &staging, out_bytes)?);
        }
        if fault_injected(self.name()) {
            corrupt(&mut out);
        }
        Ok(out)
    }
}

/// The environment variable of fault injection, a testing aid:
/// `LANECAST_GPU_FAULT=KERNEL` corrupts the read-back of that kernel (a
/// [`Kernel::name`], or `walk` for the generation kernel's histograms), so
/// that tests can show what a faulty device does to a run: `--backend gpu`
/// stops, `--backend auto` hands the job to the CPU. Never set it for real
/// work: with `walk` the GPU's counts are wrong on purpose.
pub const FAULT_VAR: &str = "LANECAST_GPU_FAULT";

/// The names [`FAULT_VAR`] takes.
pub fn fault_names() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = Kernel::ALL.iter().map(|k| k.name()).collect();
    v.push("walk");
    v
}

/// [`FAULT_VAR`] names no kernel.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "{FAULT_VAR}={value:?} names no GPU kernel; it takes one of {names} (a testing aid: unset it for real work)",
    names = fault_names().join(", ")
)]
pub struct UnknownFault {
    /// The value found.
    pub value: String,
}

/// Checks [`FAULT_VAR`]: `Ok(None)` when unset, the kernel it names, or an
/// error that lists the names it takes.
pub fn fault_from_env() -> Result<Option<String>, UnknownFault> {
    match std::env::var(FAULT_VAR) {
        Err(_) => Ok(None),
        Ok(v) if fault_names().contains(&v.as_str()) => Ok(Some(v)),
        Ok(value) => Err(UnknownFault { value }),
    }
}

/// Whether [`FAULT_VAR`] names `kernel`.
pub(crate) fn fault_injected(kernel: &str) -> bool {
    std::env::var(FAULT_VAR).is_ok_and(|v| v == kernel)
}

/// The injected fault: one bit of the first word flipped.
pub(crate) fn corrupt(words: &mut [u32]) {
    if let Some(w) = words.first_mut() {
        *w ^= 1;
    }
}

/// What the self-check of a GPU run compared, and what it found.
#[derive(Clone, Debug, PartialEq)]
pub struct SelfCheck {
    /// The kernels compared with their CPU twins.
    pub kernels: Vec<&'static str>,
    /// Output words compared over all kernels.
    pub kernel_words: usize,
    /// (μ, σ) cells of the spot check (the corners of the job's grid).
    pub spot_cells: u64,
    /// Paths per cell of the spot check (the job's first ones).
    pub spot_paths: u64,
    /// Seconds the check took.
    pub seconds: f64,
    /// The first difference: which kernel or cell, with the input, the
    /// CPU's and the GPU's values. `None`: everything was equal.
    pub failure: Option<String>,
}

impl SelfCheck {
    /// Whether every kernel and every spot-check count was equal.
    pub fn passed(&self) -> bool {
        self.failure.is_none()
    }
}

/// Inputs per kernel in the self-check of every run (fast next to a
/// table; [`check`] with more in the tests).
pub const RUN_CHECK_POINTS: usize = 1024;
/// Paths per cell in the spot check of every run.
pub const SPOT_PATHS: u64 = 256;

/// The self-check a GPU run starts with: every kernel on its [`sweep`]
/// against its CPU twin, then the generation of the corners of `work`'s
/// (μ, σ) grid (all d values) for its first [`SPOT_PATHS`] paths on the GPU
/// and on the CPU, counts compared. A difference is reported in
/// [`SelfCheck::failure`]; `Err` only when the device itself fails.
pub fn self_check(
    g: &GpuGenerator,
    work: &Workload,
    threads: usize,
) -> Result<SelfCheck, GenerateError> {
    let started = std::time::Instant::now();
    let checks = check(g.gpu(), RUN_CHECK_POINTS)?;
    let mut failure = checks.iter().find(|c| c.mismatches > 0).map(|c| {
        let (input, want, got) = c.first.clone().unwrap_or_default();
        format!(
            "kernel {} differs from its CPU twin in {} of {} words; first at input {input:08x?}: CPU {want:08x?}, GPU {got:08x?}",
            c.kernel.name(),
            c.mismatches,
            c.words
        )
    });
    let corners = |a: &Axis| {
        if a.count > 1 {
            Axis {
                start: a.start,
                step: a.value(a.count - 1) - a.start,
                count: 2,
            }
        } else {
            *a
        }
    };
    let spot = Workload {
        grid: Grid {
            mu: corners(&work.grid.mu),
            sigma: corners(&work.grid.sigma),
            d: work.grid.d,
        },
        seed: work.seed,
        paths: work.paths.start
            ..work.paths.start + SPOT_PATHS.min(work.paths.end - work.paths.start),
    };
    if failure.is_none() {
        let cpu = CpuBackend {
            threads,
            kernel: crate::generator::simd::WalkKernel::Auto,
        };
        let want = cpu.generate(&spot, &Control::new())?;
        let got = Backend::generate(g, &spot, &Control::new())?;
        if let Some(i) = (0..want.data.len()).find(|&i| want.data.get(i) != got.data.get(i)) {
            let g_ = &spot.grid;
            let per_mu = g_.sigma.count as usize * g_.d.count as usize;
            let (im, rest) = (i / per_mu, i % per_mu);
            let (is, id) = (rest / g_.d.count as usize, rest % g_.d.count as usize);
            failure = Some(format!(
                "the walk kernel's counts differ at cell (mu {}, sigma {}), d {} (paths {}..{}, seed {}): CPU {}, GPU {}",
                g_.mu.value(im as u32),
                g_.sigma.value(is as u32),
                g_.d.value(id as u32),
                spot.paths.start,
                spot.paths.end,
                spot.seed,
                want.data[i],
                got.data.get(i).map_or("none".to_string(), u32::to_string),
            ));
        }
    }
    Ok(SelfCheck {
        kernels: Kernel::ALL.iter().map(|k| k.name()).collect(),
        kernel_words: checks.iter().map(|c| c.words).sum(),
        spot_cells: spot.grid.cells(),
        spot_paths: spot.paths.end - spot.paths.start,
        seconds: started.elapsed().as_secs_f64(),
        failure,
    })
}

/// The standard sweep of inputs for a kernel: the ranges the sampler uses,
/// densely, plus edge cases.
pub fn sweep(kernel: Kernel, n: usize) -> Vec<u32> {
    let lin = |lo: f32, hi: f32| -> Vec<u32> {
        (0..n)
            .map(|i| (lo + (hi - lo) * (i as f32 / (n - 1).max(1) as f32)).to_bits())
            .collect()
    };
    // A fixed stream of words from Philox itself.
    let words = |count: usize| -> Vec<u32> {
        (0..count.div_ceil(4))
            .flat_map(|i| rng::philox4x32_10([i as u32, 7, 0, 99], [2021, 0]))
            .take(count)
            .collect()
    };
    match kernel {
        Kernel::Exp => lin(-87.0, 88.0),
        Kernel::Ln => {
            let mut v = lin(1e-8, 1.0);
            v.extend(lin(0.5, 2.0));
            v.extend((1..=24).map(|e| 2f32.powi(-e).to_bits()));
            v
        }
        Kernel::Sqrt => {
            let mut v = lin(1e-6, 40.0);
            v.extend([0f32, 1.0, 4.0, 2.0].map(f32::to_bits));
            v
        }
        Kernel::Floor => lin(-1000.0, 1000.0),
        Kernel::SinCos => lin(2f32.powi(-25), 1.0),
        Kernel::Uniform => {
            let mut v = words(n);
            v.extend([0, 1, 255, 256, u32::MAX, u32::MAX - 255, 1 << 31]);
            v
        }
        Kernel::Philox => words(6 * n),
        Kernel::Normals => words(4 * n),
    }
}

/// One kernel's comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelCheck {
    /// The kernel.
    pub kernel: Kernel,
    /// Output words compared.
    pub words: usize,
    /// Words that differ.
    pub mismatches: usize,
    /// The first differing item: (input words, CPU words, GPU words).
    pub first: Option<(Vec<u32>, Vec<u32>, Vec<u32>)>,
}

/// Compares every kernel on its [`sweep`] of `n` points.
pub fn check(gpu: &Gpu, n: usize) -> Result<Vec<KernelCheck>, GpuError> {
    Kernel::ALL
        .iter()
        .map(|&kernel| {
            let input = sweep(kernel, n);
            let want = kernel.cpu(&input);
            let got = kernel.gpu(gpu, &input)?;
            let (n_in, n_out) = kernel.shape();
            let mut mismatches = 0;
            let mut first = None;
            for (item, (w, g)) in want.chunks(n_out).zip(got.chunks(n_out)).enumerate() {
                let bad = w.iter().zip(g).filter(|(a, b)| a != b).count();
                if bad > 0 && first.is_none() {
                    first = Some((
                        input[item * n_in..(item + 1) * n_in].to_vec(),
                        w.to_vec(),
                        g.to_vec(),
                    ));
                }
                mismatches += bad;
            }
            if got.len() != want.len() {
                mismatches += want.len().abs_diff(got.len());
            }
            Ok(KernelCheck {
                kernel,
                words: want.len(),
                mismatches,
                first,
            })
        })
        .collect()
}
