//! The per-path kernel: one walk along one path of the standard traffic
//! stream gives the largest gap inside every window of the grid.
//!
//! This is the CPU twin of `shaders/generate.wgsl` and the definition of the
//! table: every backend must reproduce it bit for bit.
//!
//! # The walk
//!
//! lognormal(μ, σ) = e^μ · lognormal(0, σ), so the unit window on a stream
//! with lognormal(μ, σ) headways is the window `[0, L]`, `L = e^(−μ)`, on the
//! standard stream with lognormal(0, σ) headways. All windows start at 0, so
//! one walk along the standard stream visits them in order of length:
//!
//! 1. The gap that covers the window start is length-biased, lognormal(σ², σ):
//!    `H₀ = exp(σ² + σ·z₀)`; the start is uniform inside it, so the first
//!    vehicle is at `r = U·H₀`.
//! 2. Later headways are `hᵢ = exp(σ·zᵢ)` and vehicles are at running sums.
//! 3. When the next vehicle lies beyond a window end `L`, that window's
//!    largest gap is `max(largest gap so far, L − last vehicle)`: the
//!    truncated stretches at both window ends count as gaps. An empty window
//!    gets exactly `L`, which compares equal to `d = 1` below.
//!
//! A window succeeds for `d` when its largest gap `g ≥ fl(d·L)` (one `f32`
//! multiplication). The kernel records, per window, the bin `j + 1` of the
//! largest `j` with `d_j·L ≤ g` (bin 0 when even `d_0` fails); a suffix sum
//! over the bins then gives, for every `d_j`, the number of paths that
//! succeed.

use crate::grid::Grid;
use crate::math;
use crate::rng::PathStream;

/// The windows, σ values and d thresholds of a grid, in the `f32` form that
/// every backend uses.
#[derive(Clone, Debug)]
pub struct Windows {
    /// Window lengths on the standard stream, `exp(−μ)`, ascending (so in
    /// descending order of μ).
    pub len: Vec<f32>,
    /// `1 / len`, used only to guess the bin (the bin itself is decided by
    /// exact comparisons).
    pub inv_len: Vec<f32>,
    /// σ values.
    pub sigma: Vec<f32>,
    /// d values.
    pub d: Vec<f32>,
    /// The d values between sentinels: `[-inf, d_0, .., d_{n-1}, +inf]`.
    pub thresholds: Vec<f32>,
    /// First d value, for the bin guess.
    pub d_start: f32,
    /// 1 / d step, for the bin guess.
    pub d_inv_step: f32,
    /// `len` followed by `+inf`: a walk that has passed every window reads
    /// an end that no vehicle lies beyond (the SIMD walk).
    pub len_padded: Vec<f32>,
    /// `inv_len` followed by 0 (the SIMD walk).
    pub inv_len_padded: Vec<f32>,
    /// The bin of an empty window (largest gap = its length), per window.
    pub empty_bin: Vec<u32>,
    /// Half-width, in bins, of the band around each bin edge inside which
    /// the bin taken straight from the d step could differ from the exact
    /// comparisons of [`Windows::bin`]: `2⁻¹⁶·(1 + |d₀| + |d_last|)/Δd`,
    /// 32 times the largest rounding error of that quotient and of the
    /// thresholds `fl(d_j·L)` together (`8·2⁻²⁴·(1 + |d₀| + |d_last|)/Δd`).
    pub bin_eps: f32,
}

impl Windows {
    /// The windows of `grid`.
    pub fn new(grid: &Grid) -> Windows {
        let k = grid.mu.count;
        // Descending μ gives ascending window lengths.
        let len: Vec<f32> = (0..k)
            .map(|i| math::exp(-(grid.mu.value(k - 1 - i) as f32)))
            .collect();
        let inv_len: Vec<f32> = len.iter().map(|&l| 1.0 / l).collect();
        let d: Vec<f32> = grid.d.values().map(|d| d as f32).collect();
        let mut thresholds = Vec::with_capacity(d.len() + 2);
        thresholds.push(f32::NEG_INFINITY);
        thresholds.extend_from_slice(&d);
        thresholds.push(f32::INFINITY);
        let d_span = 1.0 + grid.d.start.abs() + grid.d.last().abs();
        let mut w = Windows {
            len_padded: len.iter().copied().chain([f32::INFINITY]).collect(),
            inv_len_padded: inv_len.iter().copied().chain([0.0]).collect(),
            len,
            thresholds,
            inv_len,
            sigma: grid.sigma.values().map(|s| s as f32).collect(),
            d,
            d_start: grid.d.start as f32,
            d_inv_step: (1.0 / grid.d.step) as f32,
            empty_bin: Vec::new(),
            bin_eps: (d_span / grid.d.step / 65_536.0) as f32,
        };
        w.empty_bin = (0..w.len.len())
            .map(|k| w.bin(k, w.len[k]) as u32)
            .collect();
        w
    }

    /// Number of histogram bins per window (one per d value, plus one for
    /// gaps below the first d value).
    #[inline]
    pub fn bins(&self) -> usize {
        self.d.len() + 1
    }

    /// Histogram size for the whole grid: σ × window × bin, bin fastest.
    pub fn hist_len(&self) -> usize {
        self.sigma.len() * self.len.len() * self.bins()
    }

    /// The bin of largest gap `g` in window `k`: `j + 1` for the largest `j`
    /// with `d_j · len_k ≤ g`, or 0 when there is none.
    ///
    /// A guess from `g / len_k` is within one bin of the answer; exact
    /// comparisons against `d_j · len_k` then settle it (the loops run at
    /// most once, and the sentinels of [`Windows::thresholds`] stop them).
    #[inline(always)]
    pub fn bin(&self, k: usize, g: f32) -> usize {
        let n = self.d.len();
        let l = self.len[k];
        let guess = math::floor((g * self.inv_len[k] - self.d_start) * self.d_inv_step) + 1.0;
        let mut b = guess.clamp(0.0, n as f32) as usize;
        let t = &self.thresholds;
        while t[b + 1] * l <= g {
            b += 1;
        }
        while t[b] * l > g {
            b -= 1;
        }
        b
    }
}

/// Reusable per-thread buffers for [`walk_paths`].
#[derive(Debug, Default)]
pub struct Scratch {
    normals: Vec<Vec<f32>>,
    starts: Vec<f32>,
    headways: Vec<f32>,
}

impl Scratch {
    /// Normals generated by the last [`walk_paths`] call, over its paths.
    pub fn normals_generated(&self) -> u64 {
        self.normals.iter().map(|z| z.len() as u64).sum()
    }
}

/// Headways computed at once before the walk uses them (vectorises).
const HEADWAY_BATCH: usize = 32;

/// Walks the paths `paths` (at most a few hundred: their normals are kept)
/// for every σ, adding one count per (path, σ, window) to `hist` (layout of
/// [`Windows::hist_len`]). Returns the number of headways drawn (covering
/// gaps included).
///
/// The loop runs σ outside and paths inside, so that the histogram of one σ
/// and the normals of the paths stay in cache; the counts do not depend on
/// the order.
pub fn walk_paths(
    w: &Windows,
    seed: u64,
    paths: std::ops::Range<u64>,
    hist: &mut [u32],
    scratch: &mut Scratch,
) -> u64 {
    let n = (paths.end - paths.start) as usize;
    let streams: Vec<PathStream> = paths.clone().map(|p| PathStream::new(seed, p)).collect();
    scratch.normals.resize_with(n, Vec::new);
    scratch.starts.clear();
    for (normals, stream) in scratch.normals.iter_mut().zip(&streams) {
        normals.clear();
        scratch.starts.push(stream.start_uniform());
    }
    let per_sigma = w.len.len() * w.bins();
    let mut draws = 0u64;
    for (s, &sigma) in w.sigma.iter().enumerate() {
        let hist_s = &mut hist[s * per_sigma..(s + 1) * per_sigma];
        for (i, stream) in streams.iter().enumerate() {
            draws += walk_one(
                w,
                sigma,
                scratch.starts[i],
                stream,
                &mut scratch.normals[i],
                &mut scratch.headways,
                hist_s,
            );
        }
    }
    draws
}

/// One path at one σ: adds one count per window to `hist_s` (window × bin).
#[inline]
fn walk_one(
    w: &Windows,
    sigma: f32,
    u: f32,
    stream: &PathStream,
    normals: &mut Vec<f32>,
    headways: &mut Vec<f32>,
    hist_s: &mut [u32],
) -> u64 {
    let n_windows = w.len.len();
    let bins = w.bins();
    ensure_normals(normals, stream, 1);
    let h0 = math::exp(sigma * sigma + sigma * normals[0]);
    let mut pos = u * h0; // first vehicle
    let mut gap_to_pos = pos;
    let mut prev = 0f32; // last point at or before the current window ends
    let mut run_max = 0f32; // largest gap between points up to `prev`
    let mut k = 0usize;
    let mut next = 1usize; // index of the next normal
    let mut draws = 1u64;
    loop {
        while k < n_windows && w.len[k] < pos {
            let g = run_max.max(w.len[k] - prev);
            hist_s[k * bins + w.bin(k, g)] += 1;
            k += 1;
        }
        if k == n_windows {
            return draws;
        }
        run_max = run_max.max(gap_to_pos);
        prev = pos;
        // Next headway, from a batch computed ahead.
        let slot = (next - 1) % HEADWAY_BATCH;
        if slot == 0 {
            ensure_normals(normals, stream, next + HEADWAY_BATCH);
            fill_headways(headways, &normals[next..next + HEADWAY_BATCH], sigma);
        }
        let h = headways[slot];
        next += 1;
        draws += 1;
        pos = prev + h;
        gap_to_pos = h;
    }
}

#[inline]
fn ensure_normals(normals: &mut Vec<f32>, stream: &PathStream, n: usize) {
    while normals.len() < n {
        let block = (normals.len() / 4) as u32;
        normals.extend_from_slice(&stream.normals(block));
    }
}

#[inline]
fn fill_headways(out: &mut Vec<f32>, z: &[f32], sigma: f32) {
    out.clear();
    out.extend(z.iter().map(|&z| math::exp(sigma * z)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Axis;

    fn grid(mu: Axis, sigma: Axis, d: Axis) -> Grid {
        Grid { mu, sigma, d }
    }

    #[test]
    fn bin_is_the_exact_threshold_count() {
        let g = Grid::default_grid();
        let w = Windows::new(&g);
        for k in [0, 100, 320] {
            let l = w.len[k];
            assert_eq!(w.bin(k, l), w.d.len(), "an empty window passes d = 1");
            assert_eq!(w.bin(k, 0.0), 1, "g = 0 passes only d = 0");
            for j in 0..w.d.len() {
                let t = w.d[j] * l;
                assert_eq!(w.bin(k, t), j + 1, "at threshold {j}");
                if j > 0 {
                    assert_eq!(w.bin(k, t.next_down()), j, "just below threshold {j}");
                }
            }
        }
        // A d axis that starts above 0 has a bin for gaps below it.
        let g2 = grid(
            Axis {
                start: 0.0,
                step: 1.0,
                count: 1,
            },
            Axis {
                start: 0.0,
                step: 1.0,
                count: 1,
            },
            Axis {
                start: 0.5,
                step: 0.25,
                count: 3,
            },
        );
        let w2 = Windows::new(&g2);
        assert_eq!(w2.bin(0, 0.1), 0);
        assert_eq!(w2.bin(0, 0.6), 1);
        assert_eq!(w2.bin(0, 1.0), 3);
    }

    /// The walk in f32 against the same walk in f64 over the longest
    /// windows (μ = −6: about 400 vehicles): the largest gaps agree to a
    /// relative 1e-5 of the window, far below the d step of 0.005.
    #[test]
    fn f32_positions_stay_accurate_over_long_windows() {
        let l64 = 6f64.exp();
        let l32 = math::exp(6.0);
        let mut worst = 0f64;
        for path in 0..2000u64 {
            let stream = PathStream::new(99, path);
            let mut normals = Vec::new();
            ensure_normals(&mut normals, &stream, 2000);
            for sigma in [0.0f32, 0.3, 1.0, 2.0] {
                let u = stream.start_uniform();
                let h0 = math::exp(sigma * sigma + sigma * normals[0]);
                // f32 walk
                let (mut pos, mut prev, mut run, mut gap) = (u * h0, 0f32, 0f32, u * h0);
                let mut i = 1;
                while pos <= l32 {
                    run = run.max(gap);
                    prev = pos;
                    gap = math::exp(sigma * normals[i]);
                    pos = prev + gap;
                    i += 1;
                }
                let g32 = run.max(l32 - prev);
                // f64 walk from the same draws
                let h0 = f64::from(math::exp(sigma * sigma + sigma * normals[0]));
                let u = f64::from(u);
                let (mut pos, mut prev, mut run, mut gap) = (u * h0, 0f64, 0f64, u * h0);
                let mut i = 1;
                while pos <= l64 {
                    run = run.max(gap);
                    prev = pos;
                    gap = f64::from(math::exp(sigma * normals[i]));
                    pos = prev + gap;
                    i += 1;
                }
                let g64 = run.max(l64 - prev);
                worst = worst.max((f64::from(g32) - g64).abs() / l64);
            }
        }
        assert!(worst < 1e-5, "f32 walk off by {worst} of the window");
    }
}
