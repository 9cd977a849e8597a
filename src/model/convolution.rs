//! The recursion's convolutions: FFT (std) and direct sums, and the
//! projection of curves onto non-decreasing functions in [0, 1].

#[cfg(feature = "std")]
use realfft::RealFftPlanner;
#[cfg(feature = "std")]
use realfft::num_complex::Complex;
#[cfg(feature = "std")]
#[cfg(feature = "std")]
pub(super) fn convolve_fft_into(
    planner: &mut RealFftPlanner<f32>,
    fft: &mut FftBuffers,
    prev: &[f64],
    f: &[f64],
    out: &mut [f64],
) {
    let n = prev.len();
    let size = (2 * n).next_power_of_two();
    let forward = planner.plan_fft_forward(size);
    let inverse = planner.plan_fft_inverse(size);
    // Every element is written: the data, then zeros to the end.
    fft.a.resize(size, 0.0);
    fft.b.resize(size, 0.0);
    fft.a[0] = 0.0;
    for (a, w) in fft.a[1..n].iter_mut().zip(prev.windows(2)) {
        *a = (w[1] - w[0]) as f32;
    }
    fft.a[n..].fill(0.0);
    for (b, w) in fft.b[..n - 1].iter_mut().zip(f.windows(2)) {
        *b = (0.5 * (w[0] + w[1])) as f32;
    }
    fft.b[n - 1..].fill(0.0);
    let bins = size / 2 + 1;
    fft.fa.resize(bins, Complex::default());
    fft.fb.resize(bins, Complex::default());
    fft.scratch.resize(
        forward.get_scratch_len().max(inverse.get_scratch_len()),
        Complex::default(),
    );
    forward
        .process_with_scratch(&mut fft.a, &mut fft.fa, &mut fft.scratch)
        .expect("fft sizes match");
    forward
        .process_with_scratch(&mut fft.b, &mut fft.fb, &mut fft.scratch)
        .expect("fft sizes match");
    let scale = 1.0 / size as f32;
    for (x, y) in fft.fa.iter_mut().zip(&fft.fb) {
        *x = *x * *y * scale;
    }
    // The imaginary parts of the first and last bins must be zero for c2r.
    fft.fa[0].im = 0.0;
    fft.fa[bins - 1].im = 0.0;
    // `a` is free again: it receives the convolution.
    inverse
        .process_with_scratch(&mut fft.fa, &mut fft.a, &mut fft.scratch)
        .expect("fft sizes match");
    for (k, o) in out.iter_mut().enumerate().take(n) {
        *o = prev[0] * f[k] + f64::from(fft.a[k]);
    }
}

/// Buffers of the FFT convolution, kept between calls.
#[cfg(feature = "std")]
#[derive(Default)]
pub(super) struct FftBuffers {
    a: Vec<f32>,
    b: Vec<f32>,
    fa: Vec<Complex<f32>>,
    fb: Vec<Complex<f32>>,
    scratch: Vec<Complex<f32>>,
}

/// Clamps to [0, 1] and makes the curve non-decreasing: the exact sums are,
/// and FFT round-off (about 1e-16) must not make them otherwise.
///
/// A running maximum is a chain of dependent steps; the curves are almost
/// always non-decreasing already, so blocks that are (checked without a
/// chain, in SIMD) are left as they are: the same result, several times
/// faster.
pub(super) fn monotone_unit(curve: &mut [f64]) {
    let mut run = 0.0f64;
    for block in curve.chunks_mut(64) {
        let last = block[block.len() - 1];
        // Sorted, starting at or above the running maximum (>= 0) and
        // ending at or below 1: every value is in [0, 1] and is its own
        // running maximum. NaN fails every comparison.
        let sorted = block[1..]
            .iter()
            .zip(block.iter())
            .fold(true, |ok, (b, a)| ok & (a <= b));
        if sorted && block[0] >= run && last <= 1.0 {
            run = last;
            continue;
        }
        for v in block.iter_mut() {
            run = run.max(v.clamp(0.0, 1.0));
            *v = run;
        }
    }
}

/// The direct O(n²) sum of [`Evaluator::convolve`](crate::model::Evaluator::convolve): the reference for the
/// FFT path and the method for short curves.
#[cfg(feature = "std")]
pub fn convolve_direct(prev: &[f64], f: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; prev.len()];
    convolve_direct_into(prev, f, &mut out);
    out
}

/// [`convolve_direct`] into `out` (as long as `prev` and `f`).
pub fn convolve_direct_into(prev: &[f64], f: &[f64], out: &mut [f64]) {
    for (k, o) in out.iter_mut().enumerate().take(prev.len()) {
        let mut s = prev[0] * f[k];
        for i in 1..=k {
            s += (prev[i] - prev[i - 1]) * 0.5 * (f[k - i] + f[k - i + 1]);
        }
        *o = s;
    }
}
