//! Counter-based random numbers: Philox4x32-10 and lanecast's stream layout.
//!
//! Every random number the generator uses is a pure function of
//! `(seed, path index, draw index)`. There is no generator state to carry
//! between paths, so any path — and therefore any single table cell — can be
//! recomputed alone, and the work can be split over any number of threads,
//! machines or GPU invocations without changing a single bit of the result.
//!
//! # Algorithm
//!
//! [`philox4x32_10`] is the Philox4x32 block function with 10 rounds from
//! Salmon, Moraes, Dror & Shaw, *Parallel random numbers: as easy as 1, 2, 3*
//! (SC 2011), checked against the Random123 known-answer vectors in the tests.
//!
//! # Stream layout (RNG id 1, see [`RNG_ID_PHILOX4X32_10_V1`])
//!
//! * key = `(seed as u32, (seed >> 32) as u32)`
//! * counter = `(block, path as u32, (path >> 32) as u32, stream)`
//! * stream [`STREAM_NORMALS`]: block `b` yields the standard normals
//!   `z[4b..4b+4]` by two Box–Muller transforms ([`normals_from_block`]).
//! * stream [`STREAM_START`]: block 0, word 0 yields the uniform that places
//!   the window start inside the gap that covers it.

use crate::math;

/// Identifier of the RNG and stream layout written into table headers.
pub const RNG_ID_PHILOX4X32_10_V1: u32 = 1;

/// Counter word 3 for the stream of standard normals.
pub const STREAM_NORMALS: u32 = 0;
/// Counter word 3 for the uniform that places the window start.
pub const STREAM_START: u32 = 1;

const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

#[inline(always)]
fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = u64::from(a) * u64::from(b);
    ((p >> 32) as u32, p as u32)
}

/// The Philox4x32 block function with 10 rounds: maps a 128-bit counter and a
/// 64-bit key to 128 pseudo-random bits.
#[inline]
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(PHILOX_W0);
            k[1] = k[1].wrapping_add(PHILOX_W1);
        }
        let (hi0, lo0) = mulhilo(PHILOX_M0, c[0]);
        let (hi1, lo1) = mulhilo(PHILOX_M1, c[2]);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// Maps a 32-bit word to a uniform in (0, 1].
///
/// The result is `(x >> 8) · 2⁻²⁴ + 2⁻²⁵` rounded to `f32`: below 1/2 that
/// sum is exact (2²³ equally spaced midpoints); from 1/2 up it is a tie that
/// rounds to even, which puts the values on the grid of multiples of 2⁻²³
/// with equal weights, and the top word gives exactly 1 (probability 2⁻²⁴).
/// It is never 0, so `ln` is always finite; u = 1 gives the normal 0 in
/// Box–Muller and a window start at the beginning of its gap, both harmless.
#[inline(always)]
pub fn uniform_open01(x: u32) -> f32 {
    ((x >> 8) as f32) * (1.0 / 16_777_216.0) + (1.0 / 33_554_432.0)
}

/// Four standard normals from one Philox block, by two Box–Muller transforms
/// using lanecast's portable math kernels.
///
/// Words 0 and 1 give `z[0]`, `z[1]`; words 2 and 3 give `z[2]`, `z[3]`.
#[inline]
pub fn normals_from_block(w: [u32; 4]) -> [f32; 4] {
    let (a0, a1) = box_muller(w[0], w[1]);
    let (b0, b1) = box_muller(w[2], w[3]);
    [a0, a1, b0, b1]
}

#[inline(always)]
fn box_muller(x_radius: u32, x_angle: u32) -> (f32, f32) {
    let u1 = uniform_open01(x_radius);
    let u2 = uniform_open01(x_angle);
    let r = math::sqrt(-2.0 * math::ln(u1));
    let (s, c) = math::sin_cos_turns(u2);
    (r * c, r * s)
}

/// The random streams of one Monte Carlo path.
///
/// Cheap to construct (it only stores the key and the counter words); the
/// draws are computed on demand.
#[derive(Clone)]
pub struct PathStream {
    key: [u32; 2],
    path: [u32; 2],
}

impl core::fmt::Debug for PathStream {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        // The key is the seed: do not print it.
        f.debug_struct("PathStream").finish_non_exhaustive()
    }
}

impl PathStream {
    /// The streams of path `path` under `seed`.
    pub fn new(seed: u64, path: u64) -> PathStream {
        PathStream {
            key: [seed as u32, (seed >> 32) as u32],
            path: [path as u32, (path >> 32) as u32],
        }
    }

    /// Raw Philox output for `block` of `stream`.
    #[inline]
    pub fn block(&self, stream: u32, block: u32) -> [u32; 4] {
        philox4x32_10([block, self.path[0], self.path[1], stream], self.key)
    }

    /// Standard normals `z[4·block .. 4·block + 4]` of this path.
    #[inline]
    pub fn normals(&self, block: u32) -> [f32; 4] {
        normals_from_block(self.block(STREAM_NORMALS, block))
    }

    /// The uniform in (0, 1] that places the window start inside the gap
    /// that covers it.
    #[inline]
    pub fn start_uniform(&self) -> f32 {
        uniform_open01(self.block(STREAM_START, 0)[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known-answer vectors of Random123 (kat_vectors, philox4x32 with 10 rounds).
    #[test]
    fn philox_known_answers() {
        assert_eq!(
            philox4x32_10([0, 0, 0, 0], [0, 0]),
            [0x6627_e8d5, 0xe169_c58d, 0xbc57_ac4c, 0x9b00_dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f_276d, 0x41c8_3b0e, 0xa20b_c7c6, 0x6d54_51fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f_6a88, 0x85a3_08d3, 0x1319_8a2e, 0x0370_7344],
                [0xa409_3822, 0x299f_31d0]
            ),
            [0xd16c_fe09, 0x94fd_cceb, 0x5001_e420, 0x2412_6ea1]
        );
    }

    #[test]
    fn uniform_lies_in_the_half_open_unit_interval() {
        assert_eq!(uniform_open01(0), 2f32.powi(-25));
        assert_eq!(uniform_open01(255), 2f32.powi(-25));
        assert_eq!(uniform_open01(256), 1.5 * 2f32.powi(-24));
        // Upper half: ties round to even on the 2^-23 grid; the top word gives 1.
        assert_eq!(uniform_open01(u32::MAX), 1.0);
        assert_eq!(uniform_open01(0x8000_0000), 0.5);
        assert_eq!(uniform_open01(0x8000_0100), 0.5 + 2f32.powi(-23));
        let mut x = 0u32;
        for _ in 0..1_000_000 {
            x = x.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
            let u = uniform_open01(x);
            assert!(u > 0.0 && u <= 1.0);
            assert!(math::ln(u).is_finite());
        }
    }

    #[test]
    fn streams_are_pure_functions_of_their_coordinates() {
        let a = PathStream::new(7, 123_456_789_012);
        let b = PathStream::new(7, 123_456_789_012);
        assert_eq!(a.normals(5), b.normals(5));
        assert_ne!(a.normals(5), a.normals(6));
        assert_ne!(a.normals(5), PathStream::new(8, 123_456_789_012).normals(5));
        assert_ne!(a.normals(5), PathStream::new(7, 123_456_789_013).normals(5));
        assert_ne!(a.block(STREAM_NORMALS, 0), a.block(STREAM_START, 0));
    }

    /// Mean and variance of the Box–Muller normals, tolerances from their
    /// standard errors (n = 400,000: SE of the mean 1.6e-3, of the variance 2.2e-3).
    #[test]
    fn normals_have_unit_variance() {
        let n_blocks = 100_000u32;
        let s = PathStream::new(2021, 0);
        let (mut sum, mut sum2, mut sum4) = (0f64, 0f64, 0f64);
        for b in 0..n_blocks {
            for z in s.normals(b) {
                let z = f64::from(z);
                sum += z;
                sum2 += z * z;
                sum4 += z * z * z * z;
            }
        }
        let n = f64::from(n_blocks * 4);
        let mean = sum / n;
        let var = sum2 / n - mean * mean;
        let kurt = sum4 / n;
        assert!(mean.abs() < 4.0 / n.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 4.0 * (2.0 / n).sqrt(), "var {var}");
        assert!(
            (kurt - 3.0).abs() < 4.0 * (96.0 / n).sqrt(),
            "E[z^4] {kurt}"
        );
    }
}
