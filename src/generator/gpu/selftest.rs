//! Runs the WGSL Philox and math kernels on a device and compares them bit
//! for bit with their CPU twins in [`crate::rng`] and [`crate::math`].
//!
//! A table is only as portable as these kernels: if a driver rounds one
//! operation differently (or fuses a multiply-add the fence should have
//! stopped), this check says which kernel and which input.

use super::{Gpu, GpuError, assemble};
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
        Ok(out)
    }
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
