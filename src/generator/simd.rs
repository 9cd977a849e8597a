//! The walk of [`super::kernel`] for 32 paths at once (AVX2, x86-64).
//!
//! [`super::kernel::walk_paths`] is the definition of the table; this module
//! computes the same counts, bit for bit, faster. The eight lanes of a
//! vector are eight paths at the same σ, and four vectors step together so
//! that their gathers overlap; each lane follows exactly the
//! scalar sequence of operations (the same `f32` additions and
//! multiplications, never fused), so every lane's largest gaps are the
//! scalar ones. What differs is how the work is organised:
//!
//! * **Lanes in step.** One iteration lets every lane do what its scalar
//!   walk would do next: emit its current window (the next vehicle lies
//!   beyond it) or draw its next headway. Lanes that are done idle.
//! * **Headways in batches.** `exp(σ·z)` is computed eight indices × 32
//!   lanes at a time, ahead of the walk, from normals that are generated once
//!   per path and shared by every σ (as in the scalar walk).
//! * **The bin from the d step.** The bin of largest gap `g` in window `k`
//!   is `floor((g/L_k − d₀)/Δd) + 1`, clamped to the bins, whenever that
//!   quotient is further than [`Windows::bin_eps`] from an integer: its
//!   rounding error is far below that margin, so the exact comparisons of
//!   [`Windows::bin`] would give the same bin. Lanes closer to a bin edge
//!   (about one emission in a hundred on the default grid) take
//!   [`Windows::bin`] itself.
//! * **Empty windows in bulk.** Windows shorter than the first vehicle
//!   contain no vehicle: their largest gap is exactly `L_k`, a bin fixed per
//!   window ([`Windows::empty_bin`]). Each lane records only how many such
//!   windows it had; a suffix sum adds them to the histogram once per σ.
//! * **Histogram increments out of the walk.** The walk writes each
//!   window's bin into a log (one plain store per lane, no branch on which
//!   lanes emitted); after every σ the log is added into the histogram row
//!   by row, through four copies of the row so that increments of one bin
//!   do not wait on each other.
//!
//! Paths left over when a chunk is not a multiple of 32 take the scalar
//! walk.

use super::kernel::{self, Windows};
use crate::rng::PathStream;
use std::ops::Range;

/// Which implementation of the per-path walk the CPU backend runs. Every
/// kernel gives the same counts; they differ only in speed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum WalkKernel {
    /// The fastest one this CPU supports, detected at run time; the
    /// environment variable `LANECAST_CPU_KERNEL=scalar` forces the scalar
    /// walk (for comparisons).
    #[default]
    Auto,
    /// [`super::kernel::walk_paths`], the definition.
    Scalar,
    /// Eight paths at a time with AVX2 (x86-64 only).
    Avx2,
}

impl WalkKernel {
    /// The kernel `self` stands for on this CPU: [`WalkKernel::Auto`]
    /// resolved, and a kernel the CPU lacks replaced by the scalar one.
    pub fn resolve(self) -> WalkKernel {
        match self {
            WalkKernel::Auto => {
                if std::env::var("LANECAST_CPU_KERNEL").is_ok_and(|v| v == "scalar") {
                    WalkKernel::Scalar
                } else if WalkKernel::Avx2.is_supported() {
                    WalkKernel::Avx2
                } else {
                    WalkKernel::Scalar
                }
            }
            k if k.is_supported() => k,
            _ => WalkKernel::Scalar,
        }
    }

    /// Whether this CPU can run the kernel.
    pub fn is_supported(self) -> bool {
        match self {
            WalkKernel::Auto | WalkKernel::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            WalkKernel::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            WalkKernel::Avx2 => false,
        }
    }

    /// Short name: `scalar` or `avx2` (`auto` before [`WalkKernel::resolve`]).
    pub fn name(self) -> &'static str {
        match self {
            WalkKernel::Auto => "auto",
            WalkKernel::Scalar => "scalar",
            WalkKernel::Avx2 => "avx2",
        }
    }
}

/// What one call of [`walk_paths`] did: headways drawn (covering gaps
/// included; the same for every kernel) and normals generated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WalkWork {
    /// Headways drawn, summed over paths and σ values.
    pub headways: u64,
    /// Standard normals generated (each serves every σ).
    pub normals: u64,
}

/// Reusable per-thread buffers for [`walk_paths`].
#[derive(Debug, Default)]
pub struct Scratch {
    scalar: kernel::Scratch,
    /// Per group of eight paths: normals, index-major (`z[i·8 + lane]`).
    normals: Vec<Vec<f32>>,
    /// Headways of the current group and σ, index-major.
    headways: Vec<f32>,
    /// Per window count k: lanes whose first vehicle lies beyond exactly
    /// the first k windows.
    empty: Vec<u32>,
    /// The bin log of the current σ: `log[k·lanes + lane]` is the bin of
    /// window k in that lane, or the sentinel `bins` where the window was
    /// empty (counted in `empty`). Added into the histogram row by row.
    log: Vec<u16>,
    /// [`ROW_COPIES`] copies of one histogram row with a sentinel column.
    rows: Vec<u32>,
}

/// Walks the paths `paths` for every σ with `kernel`, adding one count per
/// (path, σ, window) to `hist` (layout of [`Windows::hist_len`]): the same
/// counts as [`kernel::walk_paths`] for every kernel.
pub fn walk_paths(
    kernel: WalkKernel,
    w: &Windows,
    seed: u64,
    paths: Range<u64>,
    hist: &mut [u32],
    scratch: &mut Scratch,
) -> WalkWork {
    match kernel.resolve() {
        #[cfg(target_arch = "x86_64")]
        WalkKernel::Avx2 if w.bins() < usize::from(u16::MAX) => {
            // SAFETY: resolve() returns Avx2 only where the CPU has AVX2.
            unsafe { avx2::walk_paths(w, seed, paths, hist, scratch) }
        }
        _ => scalar(w, seed, paths, hist, &mut scratch.scalar),
    }
}

fn scalar(
    w: &Windows,
    seed: u64,
    paths: Range<u64>,
    hist: &mut [u32],
    scratch: &mut kernel::Scratch,
) -> WalkWork {
    let headways = kernel::walk_paths(w, seed, paths, hist, scratch);
    WalkWork {
        headways,
        normals: scratch.normals_generated(),
    }
}

/// Paths walked together (four vectors of eight lanes: on one core, with
/// no second thread to fill the gaps, four hid the gathers' latency about
/// 10 % better than two; with two threads on a core they were equal).
const LANES: usize = 32;
/// Normals are generated per lane in steps of this many (8 Philox blocks).
const NORMAL_STEP: usize = 32;
/// Headways are computed this many indices ahead (× 8 lanes).
const HEADWAY_STEP: usize = 8;

/// Extends the index-major normals `z` of the lanes `streams` to at least
/// `upto` indices per lane.
fn grow_normals(z: &mut Vec<f32>, streams: &[PathStream], upto: usize) {
    while z.len() / LANES < upto {
        let first_block = (z.len() / LANES / 4) as u32;
        let mut blocks = [[[0f32; 4]; NORMAL_STEP / 4]; LANES];
        for (lane, stream) in streams.iter().enumerate() {
            for (b, out) in blocks[lane].iter_mut().enumerate() {
                *out = stream.normals(first_block + b as u32);
            }
        }
        for b in 0..NORMAL_STEP / 4 {
            for i in 0..4 {
                for lane_blocks in &blocks {
                    z.push(lane_blocks[b][i]);
                }
            }
        }
    }
}

/// Adds the bin log of one σ into its histogram row by row, and one count
/// per window for the lanes whose first vehicle lay beyond the first k
/// windows (`empty[k]` lanes each); leaves `log` filled with the sentinel
/// and `empty` cleared for the next σ.
fn flush(w: &Windows, scratch: &mut Scratch, lanes: usize, hist_s: &mut [u32]) {
    let bins = w.bins();
    let sentinel = bins as u16;
    // Four copies of one row (and the sentinel column), taken in turn, so
    // that increments of the same bin do not wait for each other.
    let cols = bins + 1;
    let rows = &mut scratch.rows;
    rows.clear();
    rows.resize(ROW_COPIES * cols, 0);
    let mut empty_lanes = 0u32;
    for k in (0..w.len.len()).rev() {
        let log = &mut scratch.log[k * lanes..(k + 1) * lanes];
        for quad in log.chunks_exact_mut(ROW_COPIES) {
            for (copy, b) in quad.iter_mut().enumerate() {
                rows[copy * cols + usize::from(*b)] += 1;
                *b = sentinel;
            }
        }
        let (r0, rest) = rows.split_at_mut(cols);
        let (r1, rest) = rest.split_at_mut(cols);
        let (r2, r3) = rest.split_at_mut(cols);
        let row = &mut hist_s[k * bins..(k + 1) * bins];
        for (j, h) in row.iter_mut().enumerate() {
            *h += r0[j] + r1[j] + r2[j] + r3[j];
        }
        rows.fill(0);
        empty_lanes += scratch.empty[k + 1];
        row[w.empty_bin[k] as usize] += empty_lanes;
    }
    scratch.empty.fill(0);
}

/// Copies of a histogram row in [`flush`] (lanes are a multiple of it).
const ROW_COPIES: usize = 4;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use crate::math::exp_consts as c;
    use core::arch::x86_64::*;

    /// The walk of `paths` in groups of [`LANES`], the rest scalar.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn walk_paths(
        w: &Windows,
        seed: u64,
        paths: Range<u64>,
        hist: &mut [u32],
        scratch: &mut Scratch,
    ) -> WalkWork {
        let n = (paths.end - paths.start) as usize;
        let groups = n / LANES;
        let split = paths.start + (groups * LANES) as u64;
        let streams: Vec<PathStream> = (paths.start..split)
            .map(|p| PathStream::new(seed, p))
            .collect();
        let starts: Vec<f32> = streams.iter().map(PathStream::start_uniform).collect();
        scratch.normals.resize_with(groups, Vec::new);
        for z in &mut scratch.normals {
            z.clear();
        }
        scratch.empty.clear();
        scratch.empty.resize(w.len.len() + 1, 0);
        let lanes = groups * LANES;
        scratch.log.clear();
        // LANES spare slots at the end, for lanes that emit nothing.
        scratch
            .log
            .resize(w.len.len() * lanes + LANES, w.bins() as u16);
        let per_sigma = w.len.len() * w.bins();
        let mut work = WalkWork::default();
        for (s, &sigma) in w.sigma.iter().enumerate() {
            let hist_s = &mut hist[s * per_sigma..(s + 1) * per_sigma];
            for g in 0..groups {
                let group = g * LANES..(g + 1) * LANES;
                let starts: &[f32; LANES] = starts[group.clone()]
                    .try_into()
                    .expect("a group of LANES lanes");
                // SAFETY: the caller guarantees AVX2.
                work.headways += unsafe {
                    walk_group(
                        w,
                        sigma,
                        starts,
                        &streams[group],
                        &mut scratch.normals[g],
                        &mut scratch.headways,
                        Log {
                            bins: &mut scratch.log,
                            stride: lanes,
                            first_lane: g * LANES,
                        },
                        &mut scratch.empty,
                    )
                };
            }
            flush(w, scratch, lanes, hist_s);
        }
        work.normals = scratch.normals.iter().map(|z| z.len() as u64).sum();
        if split < paths.end {
            let rest = super::scalar(w, seed, split..paths.end, hist, &mut scratch.scalar);
            work.headways += rest.headways;
            work.normals += rest.normals;
        }
        work
    }

    #[inline(always)]
    fn set1(x: f32) -> __m256 {
        // SAFETY: AVX is implied by the AVX2 target feature of every caller.
        unsafe { _mm256_set1_ps(x) }
    }

    /// `math::floor` on eight lanes (|x| < 2^23).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn floor8(x: __m256) -> __m256 {
        let t = _mm256_cvtepi32_ps(_mm256_cvttps_epi32(x));
        let above = _mm256_cmp_ps::<_CMP_GT_OQ>(t, x);
        _mm256_blendv_ps(t, _mm256_sub_ps(t, set1(1.0)), above)
    }

    /// `math::exp` on eight lanes: the same operations in the same order.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn exp8(x: __m256) -> __m256 {
        let x = _mm256_min_ps(_mm256_max_ps(x, set1(c::LO)), set1(c::HI));
        let k = floor8(_mm256_add_ps(_mm256_mul_ps(x, set1(c::LOG2E)), set1(0.5)));
        let r = _mm256_sub_ps(
            _mm256_sub_ps(x, _mm256_mul_ps(k, set1(c::LN2_HI))),
            _mm256_mul_ps(k, set1(c::LN2_LO)),
        );
        let mut p = _mm256_add_ps(set1(c::C6), _mm256_mul_ps(r, set1(c::C7)));
        for coeff in [c::C5, c::C4, c::C3, c::C2, 1.0, 1.0] {
            p = _mm256_add_ps(set1(coeff), _mm256_mul_ps(r, p));
        }
        let scale = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_add_epi32(
            _mm256_cvttps_epi32(k),
            _mm256_set1_epi32(127),
        )));
        _mm256_mul_ps(p, scale)
    }

    /// Headways of indices `ready..ready + HEADWAY_STEP` of every lane.
    #[target_feature(enable = "avx2")]
    fn extend_headways(
        hw: &mut Vec<f32>,
        z: &mut Vec<f32>,
        streams: &[PathStream],
        sigma: f32,
        ready: &mut i32,
    ) {
        let from = *ready as usize;
        grow_normals(z, streams, from + HEADWAY_STEP);
        let s = set1(sigma);
        let mut out = [0f32; LANES];
        for i in from..from + HEADWAY_STEP {
            let zi: &[f32; LANES] = z[i * LANES..(i + 1) * LANES]
                .try_into()
                .expect("a group of LANES lanes");
            for half in 0..LANES / 8 {
                // SAFETY: `zi` and `out` hold LANES f32 each.
                unsafe {
                    let h = exp8(_mm256_mul_ps(s, _mm256_loadu_ps(zi.as_ptr().add(half * 8))));
                    _mm256_storeu_ps(out.as_mut_ptr().add(half * 8), h);
                }
            }
            hw.extend_from_slice(&out);
        }
        *ready += HEADWAY_STEP as i32;
    }

    /// Where [`walk_group`] writes its bins: `bins[k·stride + first_lane + lane]`.
    struct Log<'a> {
        bins: &'a mut [u16],
        stride: usize,
        first_lane: usize,
    }

    /// [`LANES`] paths (`streams`, window-start uniforms `starts`, normals
    /// `z`) at one σ, as vectors of eight lanes whose steps interleave
    /// (each step waits on a gather; independent ones overlap): writes
    /// the bin of every window into `log`, except for windows before the
    /// first vehicle, which are counted in `empty`. Returns the headways
    /// drawn.
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn walk_group(
        w: &Windows,
        sigma: f32,
        starts: &[f32; LANES],
        streams: &[PathStream],
        z: &mut Vec<f32>,
        hw: &mut Vec<f32>,
        log: Log<'_>,
        empty: &mut [u32],
    ) -> u64 {
        const V: usize = 8; // lanes per vector
        const H: usize = LANES / V; // vectors
        let n = w.len.len() as i32;
        let n_d = w.d.len() as i32;
        grow_normals(z, streams, 1);
        let s = set1(sigma);
        // SAFETY (all loads, stores and gathers below): every pointer comes
        // from a slice whose length covers the lanes or indices read, as
        // noted at each one.
        unsafe {
            let zero = _mm256_setzero_ps();
            let mut pos = [zero; H];
            let mut gap = [zero; H];
            let mut prev = [zero; H];
            let mut run_max = [zero; H];
            let mut k = [_mm256_setzero_si256(); H];
            let mut next = [_mm256_set1_epi32(1); H];
            let mut lane_v = [_mm256_setzero_si256(); H];
            let mut dummy_v = [_mm256_setzero_si256(); H];
            let mut iota = [_mm256_setzero_si256(); H];
            let dummy = (w.len.len() * log.stride) as i32;
            let mut lane_f = [0f32; LANES];
            let mut lane_i = [0i32; LANES];
            for h in 0..H {
                // z[0..LANES] exists (grown above).
                let z0 = _mm256_loadu_ps(z.as_ptr().add(h * V));
                let h0 = exp8(_mm256_add_ps(_mm256_mul_ps(s, s), _mm256_mul_ps(s, z0)));
                pos[h] = _mm256_mul_ps(_mm256_loadu_ps(starts.as_ptr().add(h * V)), h0);
                gap[h] = pos[h];
                _mm256_storeu_ps(lane_f.as_mut_ptr().add(h * V), pos[h]);
                iota[h] = _mm256_add_epi32(
                    _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
                    _mm256_set1_epi32((h * V) as i32),
                );
                lane_v[h] = _mm256_add_epi32(iota[h], _mm256_set1_epi32(log.first_lane as i32));
                // Lanes that emit nothing write to LANES spare slots at the
                // end of the log.
                dummy_v[h] = _mm256_add_epi32(iota[h], _mm256_set1_epi32(dummy));
            }
            // Windows before the first vehicle, in bulk.
            for lane in 0..LANES {
                let first = w.len.partition_point(|&l| l < lane_f[lane]);
                empty[first] += 1;
                lane_i[lane] = first as i32;
            }
            for (h, kh) in k.iter_mut().enumerate() {
                *kh = _mm256_loadu_si256(lane_i.as_ptr().add(h * V).cast());
            }

            hw.clear();
            hw.extend_from_slice(&[0.0; LANES]); // index 0 is the covering gap
            let mut ready = 1i32;
            let n_v = _mm256_set1_epi32(n);
            let stride_v = _mm256_set1_epi32(log.stride as i32);
            let lanes_v = _mm256_set1_epi32(LANES as i32);
            let n_d_v = _mm256_set1_epi32(n_d);
            let d_start = set1(w.d_start);
            let d_inv_step = set1(w.d_inv_step);
            let eps = set1(w.bin_eps);
            let one_minus_eps = set1(1.0 - w.bin_eps);
            let x_limit = set1(4_194_304.0); // 2^22: floor8 is exact below
            let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
            let mut slots = [0i32; LANES];
            let mut lane_b = [0i32; LANES];
            let mut lane_g = [0f32; LANES];
            let mut active = [zero; H];
            let mut adv = [zero; H];
            loop {
                let mut any = 0;
                for h in 0..H {
                    active[h] = _mm256_castsi256_ps(_mm256_cmpgt_epi32(n_v, k[h]));
                    any |= _mm256_movemask_ps(active[h]);
                }
                if any == 0 {
                    break;
                }
                let mut slow = 0u32;
                let mut at_end = 0;
                let ready_v = _mm256_set1_epi32(ready);
                for h in 0..H {
                    // k <= n, and len_padded has n + 1 entries.
                    let len_k = _mm256_i32gather_ps::<4>(w.len_padded.as_ptr(), k[h]);
                    let emit = _mm256_cmp_ps::<_CMP_LT_OQ>(len_k, pos[h]);
                    let g = _mm256_max_ps(run_max[h], _mm256_sub_ps(len_k, prev[h]));
                    let inv = _mm256_i32gather_ps::<4>(w.inv_len_padded.as_ptr(), k[h]);
                    let x =
                        _mm256_mul_ps(_mm256_sub_ps(_mm256_mul_ps(g, inv), d_start), d_inv_step);
                    let f = floor8(x);
                    let frac = _mm256_sub_ps(x, f);
                    let ok = _mm256_and_ps(
                        _mm256_and_ps(
                            _mm256_cmp_ps::<_CMP_GE_OQ>(frac, eps),
                            _mm256_cmp_ps::<_CMP_LE_OQ>(frac, one_minus_eps),
                        ),
                        _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(x, abs_mask), x_limit),
                    );
                    let b = _mm256_min_epi32(
                        _mm256_max_epi32(
                            _mm256_add_epi32(_mm256_cvttps_epi32(f), _mm256_set1_epi32(1)),
                            _mm256_setzero_si256(),
                        ),
                        n_d_v,
                    );
                    let slot = _mm256_castps_si256(_mm256_blendv_ps(
                        _mm256_castsi256_ps(dummy_v[h]),
                        _mm256_castsi256_ps(_mm256_add_epi32(
                            _mm256_mullo_epi32(k[h], stride_v),
                            lane_v[h],
                        )),
                        emit,
                    ));
                    _mm256_storeu_si256(slots.as_mut_ptr().add(h * V).cast(), slot);
                    _mm256_storeu_si256(lane_b.as_mut_ptr().add(h * V).cast(), b);
                    let slow_h = (_mm256_movemask_ps(_mm256_andnot_ps(ok, emit)) as u32) << (h * V);
                    if slow_h != 0 {
                        _mm256_storeu_ps(lane_g.as_mut_ptr().add(h * V), g);
                        _mm256_storeu_si256(lane_i.as_mut_ptr().add(h * V).cast(), k[h]);
                        slow |= slow_h;
                    }
                    k[h] = _mm256_sub_epi32(k[h], _mm256_castps_si256(emit));
                    adv[h] = _mm256_andnot_ps(emit, active[h]);
                    let end_h = _mm256_castsi256_ps(_mm256_cmpeq_epi32(next[h], ready_v));
                    at_end |= _mm256_movemask_ps(_mm256_and_ps(end_h, adv[h]));
                }
                // Every lane writes: emitting lanes their bin, the others a
                // spare slot (no branch on which lanes emitted).
                for lane in 0..LANES {
                    *log.bins.get_unchecked_mut(slots[lane] as usize) = lane_b[lane] as u16;
                }
                while slow != 0 {
                    // Near a bin edge: the exact comparisons decide.
                    let lane = slow.trailing_zeros() as usize;
                    let b = w.bin(lane_i[lane] as usize, lane_g[lane]);
                    log.bins[slots[lane] as usize] = b as u16;
                    slow &= slow - 1;
                }
                if at_end != 0 {
                    extend_headways(hw, z, streams, sigma, &mut ready);
                }
                for h in 0..H {
                    // Advancing lanes have next < ready, and hw holds
                    // ready · LANES values; the others are masked out.
                    let idx = _mm256_add_epi32(_mm256_mullo_epi32(next[h], lanes_v), iota[h]);
                    let hv = _mm256_mask_i32gather_ps::<4>(zero, hw.as_ptr(), idx, adv[h]);
                    let a = adv[h];
                    run_max[h] = _mm256_blendv_ps(run_max[h], _mm256_max_ps(run_max[h], gap[h]), a);
                    prev[h] = _mm256_blendv_ps(prev[h], pos[h], a);
                    pos[h] = _mm256_blendv_ps(pos[h], _mm256_add_ps(prev[h], hv), a);
                    gap[h] = _mm256_blendv_ps(gap[h], hv, a);
                    next[h] = _mm256_sub_epi32(next[h], _mm256_castps_si256(a));
                }
            }
            // Each lane drew its covering gap and next − 1 headways.
            let mut drawn = 0u64;
            for (h, nh) in next.iter().enumerate() {
                _mm256_storeu_si256(lane_i.as_mut_ptr().add(h * V).cast(), *nh);
            }
            for d in lane_i {
                drawn += d as u64;
            }
            drawn
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn exp8_is_math_exp_bit_for_bit() {
            if !std::is_x86_feature_detected!("avx2") {
                eprintln!("no AVX2 here: skipped");
                return;
            }
            let mut worst = 0u32;
            let mut x = -100.0f32;
            let mut lanes = [0f32; 8];
            let mut out = [0f32; 8];
            while x < 100.0 {
                for (i, l) in lanes.iter_mut().enumerate() {
                    *l = x + i as f32 * 1.7e-4;
                }
                // SAFETY: AVX2 checked above; arrays of eight.
                unsafe {
                    let v = exp8(_mm256_loadu_ps(lanes.as_ptr()));
                    _mm256_storeu_ps(out.as_mut_ptr(), v);
                }
                for i in 0..8 {
                    let want = crate::math::exp(lanes[i]);
                    if want.to_bits() != out[i].to_bits() {
                        worst += 1;
                    }
                }
                x += 1.3e-3;
            }
            assert_eq!(worst, 0, "exp8 differs from math::exp");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Axis, Grid};

    fn counts(kernel: WalkKernel, grid: &Grid, seed: u64, paths: Range<u64>) -> (Vec<u32>, u64) {
        let w = Windows::new(grid);
        let mut hist = vec![0u32; w.hist_len()];
        let mut scratch = Scratch::default();
        let mut headways = 0;
        // Chunks of 64 (as the CPU backend) and a ragged last one.
        let mut a = paths.start;
        while a < paths.end {
            let b = (a + 64).min(paths.end);
            headways += walk_paths(kernel, &w, seed, a..b, &mut hist, &mut scratch).headways;
            a = b;
        }
        (hist, headways)
    }

    fn same_as_scalar(grid: &Grid, seed: u64, paths: Range<u64>) {
        if !WalkKernel::Avx2.is_supported() {
            eprintln!("no AVX2 on this CPU: the SIMD walk is not tested here");
            return;
        }
        let (want, want_draws) = counts(WalkKernel::Scalar, grid, seed, paths.clone());
        let (got, got_draws) = counts(WalkKernel::Avx2, grid, seed, paths);
        assert_eq!(got_draws, want_draws, "headways drawn");
        let differing = want.iter().zip(&got).filter(|(a, b)| a != b).count();
        assert_eq!(
            differing, 0,
            "histogram entries differ from the scalar walk"
        );
    }

    #[test]
    fn simd_walk_matches_scalar_on_the_default_grid() {
        // 300 paths: four full groups of eight per chunk of 64, and a ragged
        // last chunk of 44 (five groups and four scalar paths).
        same_as_scalar(&Grid::default_grid(), 2021, 0..300);
    }

    #[test]
    fn simd_walk_matches_scalar_when_d_does_not_start_at_zero() {
        let grid = Grid {
            mu: Axis {
                start: -4.0,
                step: 0.05,
                count: 101,
            },
            sigma: Axis {
                start: 0.0,
                step: 0.1,
                count: 21,
            },
            d: Axis {
                start: 0.3,
                step: 0.0125,
                count: 49,
            },
        };
        same_as_scalar(&grid, 7, 1000..1400);
    }

    #[test]
    fn simd_walk_matches_scalar_on_the_high_grid_from_an_odd_path() {
        same_as_scalar(&Grid::high(), 99, (1 << 33) + 5..(1 << 33) + 5 + 136);
    }

    #[test]
    fn forced_scalar_is_scalar() {
        assert_eq!(WalkKernel::Scalar.resolve(), WalkKernel::Scalar);
        assert!(WalkKernel::Scalar.is_supported());
        assert_ne!(WalkKernel::Auto.resolve(), WalkKernel::Auto);
    }
}
