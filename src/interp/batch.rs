//! Four point lookups at once: [`Interpolator::point_x4`].
//!
//! The cubic scheme's work per point is fixed by its bits: 32 node reads,
//! 8 limited cubics along σ, 2 along μ, one logarithm, three locates. Four
//! points share it here, each lane doing the very operations of
//! [`Interpolator::point`] in the same order, so every value and flag is
//! bit for bit the one-point one:
//!
//! * with AVX2 and a unorm16 table (`avx2`): the whole lookup in 256-bit
//!   vectors, fdlibm's logarithm and the locates included. Element-wise
//!   IEEE additions, multiplications, divisions, comparisons and selects
//!   give the same bits in a vector as one at a time, and nothing is
//!   fused (no FMA) or reordered;
//! * elsewhere (`kernel_with`): the locating in scalar code and the
//!   arithmetic written lane by lane over `[f64; 4]`, which the compiler
//!   may put in vectors (SSE2 on x86_64, NEON on aarch64).
//!
//! With a [`SigmaMajor`] copy of the table the AVX2 path reads a column's
//! four σ nodes in one 8-byte load instead of four 2-byte ones.
//! [`Interpolator::points`] runs a whole slice of points through it, each
//! quad located eight quads before it is computed and its cache
//! lines asked for in between (`_mm_prefetch`).
//!
//! A point next to an edge of the table (the first or last cell of μ on
//! its rows, the first or last σ cell, σ past the axis, d = 0 or
//! subnormal) takes [`Interpolator::point`] itself: 3 % of uniform random
//! points on the shipped table. The AVX2 path also computes the edge
//! cells' points itself (the last σ cell with the ghost node above it,
//! the first by `point`'s σ = 0 rule, `avx2::sigma_zero`; the first and
//! last μ cells with `row_cubic`'s ghost columns), which leaves 0.4 %
//! (rows whose μ leaves the axis, σ or d at or past an end). Measured on
//! this project's 2-vCPU AMD EPYC (Zen 3) VM
//! (`examples/batch_lookup.rs`, `point` → `point_x4`, and with a
//! [`SigmaMajor`] copy): 142 → 54 (50) ns a point on points sorted by
//! cell, 125 → 48 (39) with the nodes all in cache, 265 → 101 (93) in
//! random order, where `points` with the copy takes 91 (docs/BENCHMARKS.md).

use super::{Basis, Interpolator, LnD, Lookup, Scheme};
use crate::format::Encoding;
use crate::math::ln64;

/// Lanes of [`Interpolator::point_x4`].
pub const LANES: usize = 4;

type X4 = [f64; LANES];

/// A unorm16 table's entries again, with σ innermost (entry
/// `(μ·n_d + d)·n_σ + σ` instead of the file's `(μ·n_σ + σ)·n_d + d`), for
/// the AVX2 path of [`Interpolator::point_x4`] ([`Interpolator::with_sigma_major`]): the
/// four σ nodes of a column are one 8-byte read, and a point touches about
/// half the cache lines. The values are the table's, so every lookup has
/// the same bits with and without it. It costs the payload's size again
/// and one pass over it to build.
#[cfg(feature = "std")]
#[derive(Clone, Debug)]
pub struct SigmaMajor {
    entries: Vec<u16>,
    grid: crate::grid::Grid,
    payload_crc32: u32,
    payload_len: u64,
}

#[cfg(feature = "std")]
impl SigmaMajor {
    /// The copy of `table`, or `None` for a table that is not unorm16.
    pub fn new(table: &crate::format::TableView<'_>) -> Option<SigmaMajor> {
        let h = table.header();
        if h.encoding != Encoding::Unorm16 {
            return None;
        }
        let g = h.grid;
        let (n_mu, n_s, n_d) = (
            g.mu.count as usize,
            g.sigma.count as usize,
            g.d.count as usize,
        );
        let payload = table.payload();
        let mut entries = vec![0u16; n_mu * n_s * n_d];
        for m in 0..n_mu {
            for s in 0..n_s {
                let from = (m * n_s + s) * n_d;
                for j in 0..n_d {
                    let at = 2 * (from + j);
                    let code = payload
                        .get(at..at + 2)
                        .map_or(0, |b| u16::from_le_bytes([b[0], b[1]]));
                    entries[(m * n_d + j) * n_s + s] = code;
                }
            }
        }
        Some(SigmaMajor {
            entries,
            grid: g,
            payload_crc32: h.payload_crc32,
            payload_len: h.payload_len,
        })
    }

    /// Whether this is the copy of the table with `header`.
    fn is_of(&self, header: &crate::format::Header) -> bool {
        self.grid == header.grid
            && self.payload_crc32 == header.payload_crc32
            && self.payload_len == header.payload_len
            && header.encoding == Encoding::Unorm16
    }
}

#[cfg(feature = "std")]
impl<'a, L: LnD> Interpolator<'a, L> {
    /// The same interpolator reading through `copy`, the σ-major copy of
    /// `table` (the view this interpolator was made from), where its AVX2
    /// path runs: the same bits, faster. A copy of another table (other
    /// grid, payload CRC or length), or a view other than this
    /// interpolator's, leaves it as it is.
    pub fn with_sigma_major(
        mut self,
        copy: &'a SigmaMajor,
        table: &crate::format::TableView<'_>,
    ) -> Interpolator<'a, L> {
        let same_view = core::ptr::eq(table.payload(), self.payload);
        if same_view && copy.is_of(table.header()) {
            self.by_sigma = Some(&copy.entries);
        }
        self
    }
}

/// Whether the AVX2 path reads a table of `encoding` on `grid` with a
/// payload of `payload_len` bytes: unorm16, at least four μ and σ values
/// and two d values, and entry indices that fit an i32.
pub(super) fn avx2_reads(encoding: Encoding, grid: &crate::grid::Grid, payload_len: usize) -> bool {
    encoding == Encoding::Unorm16
        && grid.mu.count >= 4
        && grid.sigma.count >= 4
        && grid.d.count >= 2
        && payload_len / 2 < i32::MAX as usize / 2
}

/// Where one interior point reads the table: per d row, the entry at
/// (μ index − 1, σ index − 1, row) and the weight along μ; the σ and d
/// weights; the clamp flags.
#[derive(Clone, Copy, Debug)]
struct Prep {
    base: [usize; 2],
    w_mu: [f64; 2],
    w_sigma: f64,
    w_d: f64,
    clamped_mu: bool,
    clamped_sigma: bool,
    clamped_d: bool,
}

#[inline(always)]
fn lanes(f: impl Fn(usize) -> f64) -> X4 {
    let mut x = [0.0; LANES];
    for (l, v) in x.iter_mut().enumerate() {
        *v = f(l);
    }
    x
}

/// Four [`Basis`] values, one per lane.
#[derive(Clone, Copy)]
struct Basis4 {
    h00: X4,
    h01: X4,
    h10: X4,
    h11: X4,
}

impl Basis4 {
    #[inline(always)]
    fn at(t: X4) -> Basis4 {
        let b = [
            Basis::at(t[0]),
            Basis::at(t[1]),
            Basis::at(t[2]),
            Basis::at(t[3]),
        ];
        Basis4 {
            h00: lanes(|l| b[l].h00),
            h01: lanes(|l| b[l].h01),
            h10: lanes(|l| b[l].h10),
            h11: lanes(|l| b[l].h11),
        }
    }

    /// [`Basis::apply`] lane by lane.
    #[inline(always)]
    fn apply(&self, y0: X4, y1: X4, y2: X4, y3: X4) -> X4 {
        lanes(|l| {
            Basis {
                h00: self.h00[l],
                h01: self.h01[l],
                h10: self.h10[l],
                h11: self.h11[l],
            }
            .apply(y0[l], y1[l], y2[l], y3[l])
        })
    }
}

impl<L: LnD> Interpolator<'_, L> {
    /// [`Interpolator::point`] at four points: the same four [`Lookup`]s,
    /// bit for bit, at about a third of the cost on a CPU with AVX2
    /// (module `interp::batch`). Inputs as for `point` (finite μ, σ ≥ 0,
    /// d in [0, 1]; [`Interpolator::checked_point`] says what is wrong
    /// with one that is not). Feed it points sorted by (μ, σ) cell and the
    /// table's nodes are read from cache.
    #[inline]
    pub fn point_x4(&self, mu: X4, sigma: X4, d: X4) -> [Lookup; LANES] {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        if self.avx2 && self.scheme == Scheme::Cubic {
            // SAFETY: `avx2` is set only where the CPU reports AVX2 and
            // the table is unorm16 of a shape `avx2::point_x4` reads.
            let (mut out, edge) = unsafe { avx2::point_x4(self, mu, sigma, d) };
            if edge != 0 {
                self.edge_lanes(&mut out, edge, (mu, sigma, d));
            }
            return out;
        }
        self.point_x4_portable(mu, sigma, d)
    }

    /// [`Interpolator::point`] at every point of `mu`, `sigma` and `d`
    /// into `out`: the same [`Lookup`]s, bit for bit, four at a time with
    /// [`Interpolator::point_x4`]. On the AVX2 path the table's cache lines
    /// for the next points are asked for while the present ones are
    /// computed, so points in any order cost about what points sorted by
    /// cell do. Inputs as for `point`.
    ///
    /// # Panics
    /// If the four slices are not of one length.
    pub fn points(&self, mu: &[f64], sigma: &[f64], d: &[f64], out: &mut [Lookup]) {
        let n = out.len();
        assert!(
            mu.len() == n && sigma.len() == n && d.len() == n,
            "Interpolator::points: mu, sigma, d and out must have one length ({}, {}, {}, {n})",
            mu.len(),
            sigma.len(),
            d.len()
        );
        let quads = n / LANES;
        let at = |q: usize| {
            let x = |v: &[f64]| {
                [
                    v[LANES * q],
                    v[LANES * q + 1],
                    v[LANES * q + 2],
                    v[LANES * q + 3],
                ]
            };
            (x(mu), x(sigma), x(d))
        };
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        if self.avx2 && self.scheme == Scheme::Cubic {
            // SAFETY: as in `point_x4`; `out` holds `quads` quads.
            unsafe { avx2::points(self, quads, at, out) };
            return self.tail(mu, sigma, d, out, LANES * quads);
        }
        for q in 0..quads {
            let (m, s, x) = at(q);
            out[LANES * q..LANES * (q + 1)].copy_from_slice(&self.point_x4(m, s, x));
        }
        self.tail(mu, sigma, d, out, LANES * quads);
    }

    /// `points` past the last quad: one at a time from `from`.
    fn tail(&self, mu: &[f64], sigma: &[f64], d: &[f64], out: &mut [Lookup], from: usize) {
        for (i, o) in out.iter_mut().enumerate().skip(from) {
            *o = self.point(mu[i], sigma[i], d[i]);
        }
    }

    /// The lanes in the bit mask `edge` one at a time (AVX2 path).
    #[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), allow(dead_code))]
    #[cold]
    #[inline(never)]
    fn edge_lanes(&self, out: &mut [Lookup; LANES], edge: u32, (mu, sigma, d): (X4, X4, X4)) {
        for (l, o) in out.iter_mut().enumerate() {
            if edge & (1 << l) != 0 {
                *o = self.point(mu[l], sigma[l], d[l]);
            }
        }
    }

    /// [`Interpolator::point_x4`] without AVX2: the lane-by-lane kernel.
    #[inline(never)]
    fn point_x4_portable(&self, mu: X4, sigma: X4, d: X4) -> [Lookup; LANES] {
        let one = |l: usize| self.point(mu[l], sigma[l], d[l]);
        if self.scheme != Scheme::Cubic {
            return [one(0), one(1), one(2), one(3)];
        }
        let preps = [
            self.prep(mu[0], sigma[0], d[0]),
            self.prep(mu[1], sigma[1], d[1]),
            self.prep(mu[2], sigma[2], d[2]),
            self.prep(mu[3], sigma[3], d[3]),
        ];
        // An edge lane borrows an interior lane's reading (and is replaced
        // by its own one-point value afterwards).
        let Some(any) = preps.iter().flatten().next().copied() else {
            return [one(0), one(1), one(2), one(3)];
        };
        let p = preps.map(|p| p.unwrap_or(any));
        let probability = self.kernel_body(&p);
        let mut out = [0, 1, 2, 3].map(|l| Lookup {
            probability: probability[l],
            clamped_mu: p[l].clamped_mu,
            clamped_sigma: p[l].clamped_sigma,
            clamped_d: p[l].clamped_d,
        });
        for l in 0..LANES {
            if preps[l].is_none() {
                out[l] = one(l);
            }
        }
        out
    }

    /// The reading of an interior point (see the module documentation), or
    /// `None` where the point must take [`Interpolator::point`]. Each value
    /// is computed as `point_unchecked` and `lookup_along` compute it.
    #[inline(always)]
    fn prep(&self, mu: f64, sigma: f64, d: f64) -> Option<Prep> {
        let s = self.slice(sigma);
        // σ below the first σ node (and the σ = 0 rule there), the last σ
        // cell, a one-value σ axis: the column reads an edge.
        if s.is == 0 || s.is1 == s.is || s.is1 + 1 >= self.sigma.count || self.d.count == 1 {
            return None;
        }
        let (lo, hi) = (self.d.start, self.d.start + self.d.last / self.d.inv_step);
        let dc = if d < lo {
            lo
        } else if d > hi {
            hi
        } else {
            d
        };
        if dc <= 0.0 {
            return None;
        }
        let u = mu - ln64(dc);
        let (id, w_d, _) = self.d.locate(dc);
        let mut base = [0usize; 2];
        let mut w_mu = [0.0f64; 2];
        for (r, j) in [id, id + 1].into_iter().enumerate() {
            let (im, w, _) = self.mu.locate(u + self.row_ln_d(j));
            // The first or last μ cell (or an axis of fewer than 4 values).
            if im == 0 || im + 2 >= self.mu.count {
                return None;
            }
            base[r] = (im as usize - 1) * self.stride_mu
                + (s.is as usize - 1) * self.stride_sigma
                + j as usize;
            w_mu[r] = w;
        }
        Some(Prep {
            base,
            w_mu,
            w_sigma: s.ws,
            w_d,
            clamped_mu: self.mu.locate(mu).2,
            clamped_sigma: s.clamped_sigma,
            clamped_d: dc != d,
        })
    }

    #[inline(always)]
    fn kernel_body(&self, p: &[Prep; LANES]) -> X4 {
        match self.encoding {
            Encoding::Unorm16 => self.kernel_with(
                p,
                #[inline(always)]
                |i| self.unorm16_at(i),
            ),
            _ => self.kernel_with(
                p,
                #[inline(always)]
                |i| self.entry(i),
            ),
        }
    }

    #[inline(always)]
    fn kernel_with(&self, p: &[Prep; LANES], at: impl Fn(usize) -> f64 + Copy) -> X4 {
        let (sm, ss) = (self.stride_mu, self.stride_sigma);
        let sigma_basis = Basis4::at(lanes(|l| p[l].w_sigma));
        let mut rows = [[0.0; LANES]; 2];
        for (r, row) in rows.iter_mut().enumerate() {
            let mut c = [[0.0; LANES]; 4];
            for (k, ck) in c.iter_mut().enumerate() {
                let mut y = [[0.0; LANES]; 4];
                for (q, yq) in y.iter_mut().enumerate() {
                    for (l, v) in yq.iter_mut().enumerate() {
                        *v = at(p[l].base[r] + k * sm + q * ss);
                    }
                }
                *ck = sigma_basis.apply(y[0], y[1], y[2], y[3]);
            }
            let mu_basis = Basis4::at([p[0].w_mu[r], p[1].w_mu[r], p[2].w_mu[r], p[3].w_mu[r]]);
            *row = mu_basis.apply(c[0], c[1], c[2], c[3]);
        }
        let mut out = [0.0; LANES];
        for (l, o) in out.iter_mut().enumerate() {
            let v = rows[0][l] + (rows[1][l] - rows[0][l]) * p[l].w_d;
            *o = v.clamp(0.0, 1.0);
        }
        out
    }
}

/// The kernel in AVX2 intrinsics for unorm16 tables: [`Basis::at`],
/// [`Basis::apply`] and the d blend of `lookup_along`, each operation of
/// the scalar code as one element-wise vector operation in the same order
/// (no FMA). The selects are compare + blend with the scalar comparison's
/// NaN behaviour; `min`/`max` are applied only where the scalar `f64::min`
/// and `f64::max` see two ordered, distinct-or-equal operands of which at
/// most one is zero, where every implementation agrees.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
mod avx2 {
    use super::{LANES, X4};
    use crate::interp::{FastAxis, Interpolator, LnD, Lookup};
    use core::arch::x86_64::*;

    /// Where four points read a unorm16 table ([`read`]): per d row the
    /// entry indices of the four μ columns and the μ weight; the σ and d
    /// weights; the edge cells' masks; bit masks of the lanes that fall
    /// back and of the flags.
    #[derive(Clone, Copy)]
    pub(super) struct Reading {
        /// Per d row, the entry index where each of the four μ columns
        /// starts (μ index − 1 … + 2, at σ index − 1); in the first μ cell
        /// column 0, in the last column 3, reads a neighbour instead, and
        /// `mu_first`/`mu_last` put the ghost node in its place.
        cols: [[__m128i; 4]; 2],
        /// Per d row, all ones in the lanes in the first / last μ cell.
        mu_first: [__m256d; 2],
        mu_last: [__m256d; 2],
        /// Whether any lane is in either.
        any_mu_edge: bool,
        w_mu: [__m256d; 2],
        w_sigma: __m256d,
        w_d: __m256d,
        /// All ones in the lanes in the last σ cell (read with the ghost
        /// node 2·y2 − y1 above it, as `Interpolator::column` does).
        sigma_last: __m256d,
        /// Whether any lane is in the last σ cell.
        any_sigma_last: bool,
        /// All ones in the lanes between σ = 0 and the next σ node, which
        /// take `point`'s σ = 0 rule ([`sigma_zero`]); their `cols` are at
        /// σ index 0 (the σ = 1 slice's columns).
        sigma_first: __m256d,
        /// Whether any lane is there.
        any_sigma_first: bool,
        /// Per d row, the σ = 0 entry at μ's own lower μ index (the rule's
        /// bilinear reading), and that μ weight.
        base_zero: [__m128i; 2],
        w_mu_zero: __m256d,
        pub(super) edge: u32,
        clamped_mu: u32,
        clamped_d: u32,
    }

    /// [`Basis::at`](crate::interp::Basis::at) on four lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn basis(t: __m256d) -> [__m256d; 4] {
        let one = _mm256_set1_pd(1.0);
        let two = _mm256_set1_pd(2.0);
        let s = _mm256_sub_pd(one, t);
        let tt = _mm256_mul_pd(t, t);
        [
            _mm256_mul_pd(
                _mm256_mul_pd(_mm256_add_pd(one, _mm256_mul_pd(two, t)), s),
                s,
            ),
            _mm256_mul_pd(
                tt,
                _mm256_sub_pd(_mm256_set1_pd(3.0), _mm256_mul_pd(two, t)),
            ),
            _mm256_mul_pd(_mm256_mul_pd(t, s), s),
            _mm256_mul_pd(tt, _mm256_sub_pd(t, one)),
        ]
    }

    /// [`Basis::apply`](crate::interp::Basis::apply) on four lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn apply(b: &[__m256d; 4], y0: __m256d, y1: __m256d, y2: __m256d, y3: __m256d) -> __m256d {
        let zero = _mm256_setzero_pd();
        let half = _mm256_set1_pd(0.5);
        let secant = _mm256_sub_pd(y2, y1);
        let m1 = _mm256_mul_pd(half, _mm256_sub_pd(y2, y0));
        let m2 = _mm256_mul_pd(half, _mm256_sub_pd(y3, y1));
        // `if (y1 - y0) * secant <= 0.0 { 0.0 } else { m1 }`
        let e1 = _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_mul_pd(_mm256_sub_pd(y1, y0), secant), zero);
        let e2 = _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_mul_pd(_mm256_sub_pd(y3, y2), secant), zero);
        let m1 = _mm256_blendv_pd(m1, zero, e1);
        let m2 = _mm256_blendv_pd(m2, zero, e2);
        let limit = _mm256_mul_pd(_mm256_set1_pd(3.0), secant);
        let rising = _mm256_cmp_pd::<_CMP_GT_OQ>(secant, zero);
        let m1 = _mm256_blendv_pd(_mm256_max_pd(m1, limit), _mm256_min_pd(m1, limit), rising);
        let m2 = _mm256_blendv_pd(_mm256_max_pd(m2, limit), _mm256_min_pd(m2, limit), rising);
        let a = _mm256_add_pd(_mm256_mul_pd(b[0], y1), _mm256_mul_pd(b[1], y2));
        let a = _mm256_add_pd(a, _mm256_mul_pd(b[2], m1));
        _mm256_add_pd(a, _mm256_mul_pd(b[3], m2))
    }

    /// [`ln_f64`](crate::math::ln_f64) on four positive normal lanes (its
    /// special cases, zero, subnormal, NaN, infinity, are the caller's to
    /// exclude): the same operations in the same order.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn ln(x: __m256d) -> __m256d {
        let c = |b: u64| _mm256_castsi256_pd(_mm256_set1_epi64x(b as i64));
        let bits = _mm256_castpd_si256(x);
        // k = exponent − 1023, as a double via (1.5·2^52 + k) − 1.5·2^52:
        // adding k to the bits of 1.5·2^52 (spacing 1) adds k, exactly.
        let exp = _mm256_srli_epi64::<52>(bits);
        let m = _mm256_or_si256(
            _mm256_and_si256(bits, _mm256_set1_epi64x(0x000f_ffff_ffff_ffff)),
            _mm256_set1_epi64x(0x3ff0_0000_0000_0000),
        );
        let high = _mm256_cmpgt_epi64(m, _mm256_set1_epi64x(0x3ff6_a09e_667f_3bcd));
        let m = _mm256_sub_epi64(m, _mm256_and_si256(high, _mm256_set1_epi64x(1 << 52)));
        // exp − 1023 + (high ? 1 : 0); `high` is all ones (−1) where set.
        let k = _mm256_sub_epi64(_mm256_sub_epi64(exp, _mm256_set1_epi64x(1023)), high);
        let magic = _mm256_set1_epi64x(0x4338_0000_0000_0000); // 1.5·2^52
        let dk = _mm256_sub_pd(
            _mm256_castsi256_pd(_mm256_add_epi64(magic, k)),
            _mm256_castsi256_pd(magic),
        );
        let one = _mm256_set1_pd(1.0);
        let f = _mm256_sub_pd(_mm256_castsi256_pd(m), one);
        let hfsq = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(0.5), f), f);
        let s = _mm256_div_pd(f, _mm256_add_pd(_mm256_set1_pd(2.0), f));
        let z = _mm256_mul_pd(s, s);
        let w = _mm256_mul_pd(z, z);
        let (lg1, lg2, lg3, lg4) = (
            c(0x3fe5_5555_5555_5593),
            c(0x3fd9_9999_9997_fa04),
            c(0x3fd2_4924_9422_9359),
            c(0x3fcc_71c5_1d8e_78af),
        );
        let (lg5, lg6, lg7) = (
            c(0x3fc7_4664_96cb_03de),
            c(0x3fc3_9a09_d078_c69f),
            c(0x3fc2_f112_df3e_5244),
        );
        let mul = _mm256_mul_pd;
        let add = _mm256_add_pd;
        let t1 = mul(w, add(lg2, mul(w, add(lg4, mul(w, lg6)))));
        let t2 = mul(z, add(lg1, mul(w, add(lg3, mul(w, add(lg5, mul(w, lg7)))))));
        let r = add(t2, t1);
        let (ln2_hi, ln2_lo) = (c(0x3fe6_2e42_fee0_0000), c(0x3dea_39ef_3579_3c76));
        let inner = _mm256_sub_pd(hfsq, add(mul(s, add(hfsq, r)), mul(dk, ln2_lo)));
        _mm256_sub_pd(mul(dk, ln2_hi), _mm256_sub_pd(inner, f))
    }

    /// `FastAxis::locate` on four lanes inside the axis: the lower index
    /// (as i32), the weight of the upper one, `inside` where 1 ≤ index ≤
    /// count − 3 (a cubic piece with both neighbours; the scalar `locate`
    /// takes its interior branch there with the same values), and the
    /// axis coordinate t itself.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn locate_interior(a: &FastAxis, x: __m256d) -> (__m128i, __m256d, __m128i, __m256d) {
        let t = _mm256_mul_pd(
            _mm256_sub_pd(x, _mm256_set1_pd(a.start)),
            _mm256_set1_pd(a.inv_step),
        );
        // Truncation is floor for t > 0; NaN and out-of-range t give
        // i32::MIN, outside the interior.
        let i = _mm256_cvttpd_epi32(t);
        let w = _mm256_sub_pd(t, _mm256_cvtepi32_pd(i));
        let inside = _mm_and_si128(
            _mm_cmpgt_epi32(i, _mm_setzero_si128()),
            _mm_cmplt_epi32(i, _mm_set1_epi32(a.count as i32 - 2)),
        );
        (i, w, inside, t)
    }

    /// Where four points of a unorm16 table read it with the cubic scheme
    /// (the first half of [`point_x4`]): entry indices, weights, flags and
    /// the bit mask of the lanes next to an edge.
    ///
    /// # Safety
    /// The CPU has AVX2 and [`avx2_reads`](super::avx2_reads) holds for
    /// the table.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn read<L: LnD>(
        ip: &Interpolator<'_, L>,
        mu: X4,
        sigma: X4,
        d: X4,
    ) -> Reading {
        // SAFETY: four f64 each.
        let (mu, sigma, d) = unsafe {
            (
                _mm256_loadu_pd(mu.as_ptr()),
                _mm256_loadu_pd(sigma.as_ptr()),
                _mm256_loadu_pd(d.as_ptr()),
            )
        };
        let zero = _mm256_setzero_pd();
        let (is, w_sigma, inside_sigma, t_sigma) = locate_interior(&ip.sigma, sigma);
        // The last σ cell (index count − 2, t < last) takes the kernel too,
        // with a ghost node above it.
        let last_cell = _mm_cmpeq_epi32(is, _mm_set1_epi32(ip.sigma.count as i32 - 2));
        // Between σ = 0 and the next node (t > 0, index 0) on an axis from
        // 0: `point`'s σ = 0 rule, read from the σ = 1 slice's columns.
        let first_cell = if ip.sigma.start == 0.0 {
            _mm_and_si128(
                _mm_cmpeq_epi32(is, _mm_setzero_si128()),
                mask_i32(_mm256_cmp_pd::<_CMP_GT_OQ>(t_sigma, zero)),
            )
        } else {
            _mm_setzero_si128()
        };
        let is = _mm_blendv_epi8(is, _mm_set1_epi32(1), first_cell);
        let mut inside = _mm_or_si128(_mm_or_si128(inside_sigma, last_cell), first_cell);
        // The rule's bilinear reading at σ = 0 locates μ itself, inside
        // the axis (0 < t < last, `locate`'s interior branch).
        let (im_zero, w_mu_zero, _, tm) = locate_interior(&ip.mu, mu);
        let mu_inside = mask_i32(_mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(tm, zero),
            _mm256_cmp_pd::<_CMP_LT_OQ>(tm, _mm256_set1_pd(ip.mu.last)),
        ));
        inside = _mm_andnot_si128(_mm_andnot_si128(mu_inside, first_cell), inside);
        // d clamped to the d axis: `if d < lo { lo } else if d > hi { hi }`.
        let (lo, hi) = (ip.d.start, ip.d.start + ip.d.last / ip.d.inv_step);
        let (vlo, vhi) = (_mm256_set1_pd(lo), _mm256_set1_pd(hi));
        let dc = _mm256_blendv_pd(d, vhi, _mm256_cmp_pd::<_CMP_GT_OQ>(d, vhi));
        let dc = _mm256_blendv_pd(dc, vlo, _mm256_cmp_pd::<_CMP_LT_OQ>(d, vlo));
        // d = 0 (the d = 0 row at μ) and subnormal d go one at a time.
        let normal = _mm256_cmp_pd::<_CMP_GE_OQ>(dc, _mm256_set1_pd(f64::MIN_POSITIVE));
        let u = _mm256_sub_pd(mu, ln(_mm256_blendv_pd(_mm256_set1_pd(1.0), dc, normal)));
        // The d row below dc and the weight of the one above.
        let t = _mm256_mul_pd(_mm256_sub_pd(dc, vlo), _mm256_set1_pd(ip.d.inv_step));
        let top = _mm256_cmp_pd::<_CMP_GE_OQ>(t, _mm256_set1_pd(ip.d.last));
        let id = _mm256_cvttpd_epi32(t);
        let id = _mm_blendv_epi8(id, _mm_set1_epi32(ip.d.count as i32 - 2), mask_i32(top));
        let w_d = _mm256_sub_pd(t, _mm256_cvtepi32_pd(id));
        let w_d = _mm256_blendv_pd(w_d, _mm256_set1_pd(1.0), top);
        let w_d = _mm256_blendv_pd(w_d, zero, _mm256_cmp_pd::<_CMP_LE_OQ>(t, zero));
        let mut ids = [0i32; LANES];
        // SAFETY: four i32.
        unsafe { _mm_storeu_si128(ids.as_mut_ptr().cast(), id) };
        // ln d of both rows (the d = 0 row at the next row's μ).
        let ln_row = |j: i32| ip.row_ln_d(j.max(0) as u32);
        // Entry strides along σ and d: those of the payload ([μ][σ][d]),
        // or of the σ-major copy ([μ][d][σ]) where there is one.
        let sm = ip.stride_mu as i32;
        let (ss, sd, entries) = match ip.by_sigma {
            Some(t) => (1, ip.sigma.count as i32, t.len() as i32),
            None => (ip.stride_sigma as i32, 1, (ip.payload.len() / 2) as i32),
        };
        let sigma_part = _mm_mullo_epi32(_mm_sub_epi32(is, _mm_set1_epi32(1)), _mm_set1_epi32(ss));
        let mut cols = [[_mm_setzero_si128(); 4]; 2];
        let mut mu_edge = [[_mm_setzero_si128(); 2]; 2];
        let mut base_zero = [_mm_setzero_si128(); 2];
        let mut w_mu = [zero; 2];
        let vsm = _mm_set1_epi32(sm);
        for r in 0..2 {
            base_zero[r] = _mm_add_epi32(
                _mm_mullo_epi32(im_zero, vsm),
                _mm_mullo_epi32(
                    _mm_add_epi32(id, _mm_set1_epi32(r as i32)),
                    _mm_set1_epi32(sd),
                ),
            );
            let l = _mm256_set_pd(
                ln_row(ids[3] + r as i32),
                ln_row(ids[2] + r as i32),
                ln_row(ids[1] + r as i32),
                ln_row(ids[0] + r as i32),
            );
            let (im, w, ok, t) = locate_interior(&ip.mu, _mm256_add_pd(u, l));
            // The first μ cell (index 0, t > 0) and the last (index
            // count − 2, so t < last): `row_cubic`'s ghost columns.
            let first = _mm_and_si128(
                _mm_cmpeq_epi32(im, _mm_setzero_si128()),
                mask_i32(_mm256_cmp_pd::<_CMP_GT_OQ>(t, zero)),
            );
            let last = _mm_cmpeq_epi32(im, _mm_set1_epi32(ip.mu.count as i32 - 2));
            inside = _mm_and_si128(inside, _mm_or_si128(_mm_or_si128(ok, first), last));
            let base = _mm_add_epi32(
                _mm_add_epi32(
                    _mm_mullo_epi32(_mm_sub_epi32(im, _mm_set1_epi32(1)), vsm),
                    sigma_part,
                ),
                _mm_mullo_epi32(
                    _mm_add_epi32(id, _mm_set1_epi32(r as i32)),
                    _mm_set1_epi32(sd),
                ),
            );
            // Column k at base + k·stride_mu; the first cell's column 0 and
            // the last cell's column 3 (outside the axis) read their
            // neighbour, which the ghost replaces.
            cols[r] = [
                _mm_add_epi32(base, _mm_and_si128(first, vsm)),
                _mm_add_epi32(base, vsm),
                _mm_add_epi32(base, _mm_set1_epi32(2 * sm)),
                _mm_sub_epi32(
                    _mm_add_epi32(base, _mm_set1_epi32(3 * sm)),
                    _mm_and_si128(last, vsm),
                ),
            ];
            mu_edge[r] = [first, last];
            w_mu[r] = w;
        }
        // dc normal, and the highest entry read inside the payload.
        inside = _mm_and_si128(inside, mask_i32(normal));
        // The highest entry a lane reads: column 3's σ node + 3.
        for c in &cols {
            inside = _mm_and_si128(
                inside,
                _mm_cmplt_epi32(c[3], _mm_set1_epi32(entries - 3 * ss)),
            );
        }
        for b in base_zero {
            let over = _mm_cmplt_epi32(b, _mm_set1_epi32(entries - sm));
            inside = _mm_andnot_si128(_mm_andnot_si128(over, first_cell), inside);
        }
        // Edge lanes read at entry 0 (in range) and are replaced; so do
        // the σ = 0 reading's lanes outside the first σ cell.
        for c in cols.iter_mut().flatten() {
            *c = _mm_and_si128(*c, inside);
        }
        let mut any_mu_edge = 0;
        let mut mu_masks = [[zero; 2]; 2];
        for (r, e) in mu_edge.iter().enumerate() {
            for (f, m) in e.iter().enumerate() {
                let m = _mm_and_si128(*m, inside);
                any_mu_edge |= _mm_movemask_ps(_mm_castsi128_ps(m));
                mu_masks[r][f] = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(m));
            }
        }
        for b in &mut base_zero {
            *b = _mm_and_si128(*b, _mm_and_si128(first_cell, inside));
        }
        let edge = !(_mm_movemask_ps(_mm_castsi128_ps(inside)) as u32) & 0xf;
        // Flags: μ outside the axis (t < 0 or t > last), d clamped.
        let cm = _mm256_movemask_pd(_mm256_or_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(tm, zero),
            _mm256_cmp_pd::<_CMP_GT_OQ>(tm, _mm256_set1_pd(ip.mu.last)),
        ));
        let cd = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NEQ_UQ>(dc, d));
        let last_cell = _mm_and_si128(last_cell, inside);
        let first_cell = _mm_and_si128(first_cell, inside);
        Reading {
            cols,
            mu_first: [mu_masks[0][0], mu_masks[1][0]],
            mu_last: [mu_masks[0][1], mu_masks[1][1]],
            any_mu_edge: any_mu_edge != 0,
            w_mu,
            w_sigma,
            w_d,
            sigma_last: _mm256_castsi256_pd(_mm256_cvtepi32_epi64(last_cell)),
            any_sigma_last: _mm_movemask_ps(_mm_castsi128_ps(last_cell)) != 0,
            sigma_first: _mm256_castsi256_pd(_mm256_cvtepi32_epi64(first_cell)),
            any_sigma_first: _mm_movemask_ps(_mm_castsi128_ps(first_cell)) != 0,
            base_zero,
            w_mu_zero,
            edge,
            clamped_mu: cm as u32,
            clamped_d: cd as u32,
        }
    }

    /// Asks for the cache lines `r` will read (its lanes' σ-major columns,
    /// or the payload's where there is no copy), so that they arrive while
    /// other points are computed. Only a hint: it reads nothing.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn prefetch<L: LnD>(ip: &Interpolator<'_, L>, r: &Reading) {
        let (t, sigma_reads) = match ip.by_sigma {
            Some(t) => (t.as_ptr(), 1),
            None => (ip.payload.as_ptr() as *const u16, 4),
        };
        let ss = ip.stride_sigma;
        for col in r.cols.iter().flatten() {
            for start in lanes_i32(*col) {
                for q in 0..sigma_reads {
                    // `wrapping_add`: only an address, never read here
                    // (edge lanes point at entry 0, the others passed
                    // `read`'s bound).
                    let at = t.wrapping_add(start as usize + q * ss);
                    _mm_prefetch::<_MM_HINT_T0>(at.cast());
                }
            }
        }
    }

    /// The four i32 of `v`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn lanes_i32(v: __m128i) -> [i32; LANES] {
        let mut x = [0i32; LANES];
        // SAFETY: four i32.
        unsafe { _mm_storeu_si128(x.as_mut_ptr().cast(), v) };
        x
    }

    /// A 64-bit lane mask (all ones or zero) as four 32-bit lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mask_i32(m: __m256d) -> __m128i {
        _mm256_cvtpd_epi32(_mm256_and_pd(m, _mm256_set1_pd(-1.0)))
    }

    /// `a + (b − a)·w`, the scalar code's linear blend.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn lerp(a: __m256d, b: __m256d, w: __m256d) -> __m256d {
        _mm256_add_pd(a, _mm256_mul_pd(_mm256_sub_pd(b, a), w))
    }

    /// `v.clamp(0.0, 1.0)`: `if v < 0 { 0 }`, then `if v > 1 { 1 }` (NaN
    /// stays NaN).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn clamp01(v: __m256d) -> __m256d {
        let (zero, one) = (_mm256_setzero_pd(), _mm256_set1_pd(1.0));
        let v = _mm256_blendv_pd(v, zero, _mm256_cmp_pd::<_CMP_LT_OQ>(v, zero));
        _mm256_blendv_pd(v, one, _mm256_cmp_pd::<_CMP_GT_OQ>(v, one))
    }

    /// `row_cubic`'s ghost columns in the lanes of the first μ cell
    /// (`c0 = 2·c1 − c2`) and the last (`c3 = 2·c2 − c1`) of d row `row`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mu_ghosts(r: &Reading, row: usize, c: &mut [__m256d; 4]) {
        if r.any_mu_edge {
            let two = _mm256_set1_pd(2.0);
            let g0 = _mm256_sub_pd(_mm256_mul_pd(two, c[1]), c[2]);
            let g3 = _mm256_sub_pd(_mm256_mul_pd(two, c[2]), c[1]);
            c[0] = _mm256_blendv_pd(c[0], g0, r.mu_first[row]);
            c[3] = _mm256_blendv_pd(c[3], g3, r.mu_last[row]);
        }
    }

    /// The four lookups of `r` (the second half of [`point_x4`]); the
    /// lanes in `r.edge` are the caller's to replace.
    ///
    /// # Safety
    /// The CPU has AVX2, and `r` is [`read`]'s for this interpolator.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn finish<L: LnD>(ip: &Interpolator<'_, L>, r: &Reading) -> [Lookup; LANES] {
        // SAFETY: edge lanes read at 0; the others passed `read`'s bound.
        let mut p = unsafe {
            if r.any_sigma_last {
                kernel::<L, true>(ip, r)
            } else {
                kernel::<L, false>(ip, r)
            }
        };
        if r.any_sigma_first {
            // SAFETY: as the kernel's; `base_zero + stride_mu` passed
            // `read`'s bound.
            p = _mm256_blendv_pd(p, unsafe { sigma_zero(ip, r) }, r.sigma_first);
        }
        let mut probability = [0.0; LANES];
        // SAFETY: four f64.
        unsafe { _mm256_storeu_pd(probability.as_mut_ptr(), p) };
        [0, 1, 2, 3].map(|l| Lookup {
            probability: probability[l],
            clamped_mu: r.clamped_mu & (1 << l) != 0,
            clamped_sigma: false,
            clamped_d: r.clamped_d & (1 << l) != 0,
        })
    }

    /// Quads ahead whose lines [`points`] asks for.
    const AHEAD: usize = 8;

    /// [`Interpolator::points`] on the AVX2 path: quad `q` is `at(q)`;
    /// each is read [`AHEAD`] quads before it is finished, its lines asked
    /// for in between.
    ///
    /// # Safety
    /// As [`point_x4`].
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn points<L: LnD>(
        ip: &Interpolator<'_, L>,
        quads: usize,
        at: impl Fn(usize) -> (X4, X4, X4),
        out: &mut [Lookup],
    ) {
        let start = |q: usize| {
            let (m, s, d) = at(q);
            // SAFETY: the caller's.
            let r = unsafe { read(ip, m, s, d) };
            prefetch(ip, &r);
            r
        };
        let first = quads.min(AHEAD);
        let mut ring: [Reading; AHEAD] = if first > 0 {
            let r = start(0);
            [r; AHEAD]
        } else {
            return;
        };
        for (q, slot) in ring.iter_mut().enumerate().take(first).skip(1) {
            *slot = start(q);
        }
        for q in 0..quads {
            let slot = &mut ring[q % AHEAD];
            // SAFETY: the slot is `read`'s.
            let mut got = unsafe { finish(ip, slot) };
            if slot.edge != 0 {
                ip.edge_lanes(&mut got, slot.edge, at(q));
            }
            out[LANES * q..LANES * (q + 1)].copy_from_slice(&got);
            // The slot now takes the quad AHEAD on.
            if q + AHEAD < quads {
                *slot = start(q + AHEAD);
            }
        }
    }

    /// [`Interpolator::point_x4`] for a unorm16 table with the cubic
    /// scheme: the four probabilities and flags, and a bit mask of the
    /// lanes next to an edge, whose values the caller replaces.
    ///
    /// # Safety
    /// The CPU has AVX2 and [`avx2_reads`](super::avx2_reads) holds for
    /// the table.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn point_x4<L: LnD>(
        ip: &Interpolator<'_, L>,
        mu: X4,
        sigma: X4,
        d: X4,
    ) -> ([Lookup; LANES], u32) {
        // SAFETY: the caller's.
        let r = unsafe { read(ip, mu, sigma, d) };
        // SAFETY: `r` is `read`'s.
        (unsafe { finish(ip, &r) }, r.edge)
    }

    /// `Interpolator::point`'s σ = 0 rule on four lanes, for σ between 0
    /// and the next node: the σ = 1 slice read along u (one node per
    /// column, limited cubic along μ, linear in d, clamped) blended by the
    /// σ weight with the σ = 0 column read bilinearly at μ itself (the
    /// trilinear `slice_by`, clamped): `at_zero + (above − at_zero)·w_σ`.
    /// Lanes outside `r.sigma_first` give values nobody uses.
    ///
    /// # Safety
    /// The CPU has AVX2 and `r` is [`read`]'s for this interpolator.
    #[inline(never)]
    #[target_feature(enable = "avx2")]
    unsafe fn sigma_zero<L: LnD>(ip: &Interpolator<'_, L>, r: &Reading) -> __m256d {
        let sm = ip.stride_mu;
        let (t, ss) = match ip.by_sigma {
            Some(t) => (t.as_ptr(), 1),
            None => (ip.payload.as_ptr() as *const u16, ip.stride_sigma),
        };
        // `decode_unorm16` of the entry `at` (SAFETY: `read`'s bounds).
        let node = |at: usize| f64::from(unsafe { t.add(at).read_unaligned() }) * (1.0 / 65535.0);
        let four = |b: [i32; LANES], off: usize| {
            _mm256_set_pd(
                node(b[3] as usize + off),
                node(b[2] as usize + off),
                node(b[1] as usize + off),
                node(b[0] as usize + off),
            )
        };
        let mut above = [_mm256_setzero_pd(); 2];
        let mut at_zero = [_mm256_setzero_pd(); 2];
        for row in 0..2 {
            // The σ = 1 node of the four μ columns (`cols` are at σ 0).
            let mut c = r.cols[row].map(|col| four(lanes_i32(col), ss));
            mu_ghosts(r, row, &mut c);
            above[row] = apply(&basis(r.w_mu[row]), c[0], c[1], c[2], c[3]);
            let z = lanes_i32(r.base_zero[row]);
            at_zero[row] = lerp(four(z, 0), four(z, sm), r.w_mu_zero);
        }
        let above = clamp01(lerp(above[0], above[1], r.w_d));
        let at_zero = clamp01(lerp(at_zero[0], at_zero[1], r.w_d));
        lerp(at_zero, above, r.w_sigma)
    }

    /// The probabilities of four interior readings of a unorm16 table
    /// ([`Reading`]); with `GHOST`, the lanes of `r.sigma_last` take the
    /// ghost node `2·y2 − y1` for the σ node above the axis, as
    /// `Interpolator::column` does (the value read there is discarded).
    ///
    /// # Safety
    /// Every entry read, up to `base + 3·stride_mu + 3·stride_sigma` for
    /// each lane and row (σ stride 1 in the σ-major copy), lies inside the
    /// payload or the copy.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn kernel<L: LnD, const GHOST: bool>(ip: &Interpolator<'_, L>, r: &Reading) -> __m256d {
        let scale = _mm256_set1_pd(1.0 / 65535.0);
        let b = r.cols.map(|row| row.map(|c| lanes_i32(c)));
        match ip.by_sigma {
            Some(t) => {
                let t = t.as_ptr();
                let low16 = _mm256_set1_epi64x(0xffff);
                // 2^52 as bits: (2^52 + c) − 2^52 is c, exactly, for c < 2^52.
                let magic = _mm256_set1_epi64x(0x4330_0000_0000_0000);
                rows_along::<GHOST>(r, |row, k| {
                    // The four σ nodes of a column: 8 bytes, y0 lowest.
                    // SAFETY: the caller's bound (the highest entry read
                    // is column 3's + 3).
                    let q = |l: usize| unsafe {
                        t.add(b[row][k][l] as usize).cast::<i64>().read_unaligned()
                    };
                    let v = _mm256_set_epi64x(q(3), q(2), q(1), q(0));
                    let y = |codes: __m256i| {
                        let exact = _mm256_sub_pd(
                            _mm256_castsi256_pd(_mm256_or_si256(codes, magic)),
                            _mm256_castsi256_pd(magic),
                        );
                        _mm256_mul_pd(exact, scale)
                    };
                    [
                        y(_mm256_and_si256(v, low16)),
                        y(_mm256_and_si256(_mm256_srli_epi64::<16>(v), low16)),
                        y(_mm256_and_si256(_mm256_srli_epi64::<32>(v), low16)),
                        y(_mm256_srli_epi64::<48>(v)),
                    ]
                })
            }
            None => {
                let (entries, ss) = (ip.payload.as_ptr() as *const u16, ip.stride_sigma);
                rows_along::<GHOST>(r, |row, k| {
                    let y = |q: usize| {
                        // SAFETY: the caller's bound (every entry read is at
                        // most column 3's + 3·stride_sigma).
                        let e = |l: usize| {
                            i32::from(unsafe {
                                entries.add(b[row][k][l] as usize + q * ss).read_unaligned()
                            })
                        };
                        // (Four loads beat one `vpgatherdd` on Zen 3.)
                        let codes = _mm_set_epi32(e(3), e(2), e(1), e(0));
                        _mm256_mul_pd(_mm256_cvtepi32_pd(codes), scale)
                    };
                    [y(0), y(1), y(2), y(3)]
                })
            }
        }
    }

    /// The kernel after the node reads, for either layout: `nodes(row, k)`
    /// is the four σ nodes of μ column k on d row `row`; per row the
    /// σ-cubic of each column (with `GHOST`, the ghost node above the last
    /// σ cell), the μ ghosts, the μ-cubic; then the d blend, clamped.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn rows_along<const GHOST: bool>(
        r: &Reading,
        nodes: impl Fn(usize, usize) -> [__m256d; 4],
    ) -> __m256d {
        let sigma_basis = basis(r.w_sigma);
        let two = _mm256_set1_pd(2.0);
        let mut rows = [_mm256_setzero_pd(); 2];
        for (row, out) in rows.iter_mut().enumerate() {
            let mut c = [_mm256_setzero_pd(); 4];
            for (k, ck) in c.iter_mut().enumerate() {
                let [y0, y1, y2, mut y3] = nodes(row, k);
                if GHOST {
                    // The node above the last σ cell: `2.0 * y2 - y1`.
                    let g = _mm256_sub_pd(_mm256_mul_pd(two, y2), y1);
                    y3 = _mm256_blendv_pd(y3, g, r.sigma_last);
                }
                *ck = apply(&sigma_basis, y0, y1, y2, y3);
            }
            mu_ghosts(r, row, &mut c);
            *out = apply(&basis(r.w_mu[row]), c[0], c[1], c[2], c[3]);
        }
        clamp01(lerp(rows[0], rows[1], r.w_d))
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use crate::format::{Table, shipped_table};
    use crate::grid::{Axis, Grid};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Points over and beyond the table of `grid`: uniform, on nodes, at
    /// the ends (d = 0 and 1, σ = 0, d subnormal), in the edge cells.
    fn points(grid: &Grid, n: usize, seed: u64) -> Vec<(f64, f64, f64)> {
        let mut u = ChaCha8Rng::seed_from_u64(seed);
        let hi = |a: &Axis| a.start + a.step * f64::from(a.count - 1);
        let (m0, m1) = (grid.mu.start, hi(&grid.mu));
        let (s0, s1) = (grid.sigma.start, hi(&grid.sigma));
        let node = |a: &Axis, x: f64| a.start + a.step * (x * f64::from(a.count)).floor();
        (0..n)
            .map(|k| {
                let (a, b, c) = (u.random::<f64>(), u.random::<f64>(), u.random::<f64>());
                let mut mu = m0 - 1.0 + (m1 - m0 + 2.0) * a;
                let mut sigma = (s1 + 0.3) * b;
                let mut d = c;
                match k % 16 {
                    0 => d = 0.0,
                    1 => d = 1.0,
                    2 => sigma = 0.0,
                    3 => d = 1e-310,
                    4 => mu = node(&grid.mu, a),
                    5 => sigma = node(&grid.sigma, b),
                    6 => d = node(&grid.d, c).min(1.0),
                    7 => sigma = s1 - grid.sigma.step * b,
                    8 => sigma = s0 + grid.sigma.step * b,
                    9 => mu = m1 - grid.mu.step * a,
                    10 => mu = m0 + grid.mu.step * a,
                    11 => d = c * 0.02,
                    _ => {}
                }
                (mu, sigma, d)
            })
            .collect()
    }

    /// The same value bits and the same three flags.
    fn same(a: &Lookup, b: &Lookup) -> bool {
        a.probability.to_bits() == b.probability.to_bits()
            && (a.clamped_mu, a.clamped_sigma, a.clamped_d)
                == (b.clamped_mu, b.clamped_sigma, b.clamped_d)
    }

    /// Every lane of `point_x4` is `point`'s value and flags, bit for bit;
    /// returns how many groups took the kernel (no edge lane).
    fn check(interp: &Interpolator<'_>, pts: &[(f64, f64, f64)], what: &str) {
        for (g, q) in pts.chunks_exact(LANES).enumerate() {
            let got = interp.point_x4(
                [q[0].0, q[1].0, q[2].0, q[3].0],
                [q[0].1, q[1].1, q[2].1, q[3].1],
                [q[0].2, q[1].2, q[2].2, q[3].2],
            );
            for (l, (&(m, s, d), x)) in q.iter().zip(&got).enumerate() {
                let want = interp.point(m, s, d);
                assert!(
                    same(x, &want),
                    "{what}: group {g} lane {l} (mu {m:?}, sigma {s:?}, d {d:?}): \
                     point_x4 {x:?}, point {want:?}"
                );
            }
        }
    }

    /// `points` on `pts` and on its first 0, 1, 5, 33 and len − 3 points
    /// (tails, fewer quads than are read ahead): every value and flag is
    /// `point`'s, bit for bit.
    fn check_many(interp: &Interpolator<'_>, pts: &[(f64, f64, f64)], what: &str) {
        let n = pts.len();
        for len in [0, 1, 5, 33, n.saturating_sub(3), n] {
            let pts = &pts[..len.min(n)];
            let col = |f: fn(&(f64, f64, f64)) -> f64| pts.iter().map(f).collect::<Vec<f64>>();
            let (m, s, d) = (col(|p| p.0), col(|p| p.1), col(|p| p.2));
            let mut got = vec![Lookup::default(); pts.len()];
            interp.points(&m, &s, &d, &mut got);
            for (i, (&(m, s, d), x)) in pts.iter().zip(&got).enumerate() {
                let want = interp.point(m, s, d);
                assert!(
                    same(x, &want),
                    "{what}, points of {len}: point {i} (mu {m:?}, sigma {s:?}, d {d:?}): \
                     points {x:?}, point {want:?}"
                );
            }
        }
    }

    /// The shipped table (unorm16) by the AVX2 path where the CPU has it
    /// and by the portable one, both schemes.
    #[test]
    fn point_x4_is_point_bit_for_bit_on_the_shipped_table() {
        let table = shipped_table();
        let view = table.view();
        let pts = points(view.grid(), 200_000, 0x5eed_0001);
        let fast = Interpolator::new(&view);
        if std::is_x86_feature_detected!("avx2") {
            assert!(fast.avx2, "the AVX2 path is not taken on an AVX2 CPU");
        }
        check(&fast, &pts, "unorm16, avx2 where present");
        let mut portable = Interpolator::new(&view);
        portable.avx2 = false;
        check(&portable, &pts, "unorm16, portable");
        check(
            &fast.clone().with_scheme(Scheme::Trilinear),
            &pts[..40_000],
            "trilinear",
        );
        let copy = SigmaMajor::new(&view).unwrap();
        let by_sigma = Interpolator::new(&view).with_sigma_major(&copy, &view);
        assert!(
            by_sigma.by_sigma.is_some(),
            "the copy of the table itself is refused"
        );
        check(&by_sigma, &pts, "unorm16, sigma-major copy");
        check_many(&fast, &pts, "unorm16, avx2 where present");
        check_many(&portable, &pts[..40_000], "unorm16, portable");
        check_many(&by_sigma, &pts, "unorm16, sigma-major copy");
        check_many(
            &by_sigma.clone().with_scheme(Scheme::Trilinear),
            &pts[..40_000],
            "trilinear, sigma-major copy",
        );
    }

    /// A σ-major copy holds the table's entries at (μ·n_d + d)·n_σ + σ,
    /// and a copy of another table, or another view, is not used.
    #[test]
    fn a_sigma_major_copy_is_the_table_transposed_and_only_its_own() {
        let table = shipped_table();
        let view = table.view();
        let copy = SigmaMajor::new(&view).unwrap();
        let g = *view.grid();
        let (n_s, n_d) = (g.sigma.count as usize, g.d.count as usize);
        for (m, si, j) in [(0, 0, 0), (3, 7, 11), (320, 80, 200), (160, 1, 199)] {
            let at = 2 * ((m * n_s + si) * n_d + j);
            let want = u16::from_le_bytes([view.payload()[at], view.payload()[at + 1]]);
            assert_eq!(
                copy.entries[(m * n_d + j) * n_s + si],
                want,
                "({m}, {si}, {j})"
            );
        }
        // The same grid, other values (one entry changed): not used.
        let mut values: Vec<f64> = (0..g.entries() as usize)
            .map(|i| view.get_flat(i))
            .collect();
        values[12_345] = 0.5;
        let other =
            Table::from_probabilities(g, &values, 1000, 1, Encoding::Unorm16, "{}").unwrap();
        let ov = other.view();
        assert!(
            Interpolator::new(&ov)
                .with_sigma_major(&copy, &ov)
                .by_sigma
                .is_none()
        );
        // This table's copy with a view of the other table: not used either.
        assert!(
            Interpolator::new(&ov)
                .with_sigma_major(&copy, &view)
                .by_sigma
                .is_none()
        );
        let f16 = Table::from_probabilities(g, &values, 1000, 1, Encoding::F16, "{}").unwrap();
        assert!(SigmaMajor::new(&f16.view()).is_none());
    }

    /// Most random points in the table take the kernel (not the one-point
    /// fallback), so the comparison above compares the kernel.
    #[test]
    fn most_points_take_the_kernel() {
        let table = shipped_table();
        let view = table.view();
        let interp = Interpolator::new(&view);
        let mut u = ChaCha8Rng::seed_from_u64(7);
        let n = 10_000;
        let interior = (0..n)
            .filter(|_| {
                interp
                    .prep(
                        u.random::<f64>() * 8.0 - 6.0,
                        u.random::<f64>() * 2.0,
                        u.random::<f64>(),
                    )
                    .is_some()
            })
            .count();
        assert!(interior > n * 9 / 10, "{interior} of {n} interior");
        // The AVX2 path also takes the first and last σ and μ cells: 0.4 %
        // of uniform points fall back (3 % on the portable path).
        if std::is_x86_feature_detected!("avx2") {
            let quads = 10_000;
            let lanes = |f: &mut dyn FnMut() -> f64| [f(), f(), f(), f()];
            let edge_lanes: u32 = (0..quads)
                .map(|_| {
                    let mu = lanes(&mut || u.random::<f64>() * 8.0 - 6.0);
                    let sigma = lanes(&mut || u.random::<f64>() * 2.0);
                    let d = lanes(&mut || u.random::<f64>());
                    // SAFETY: AVX2 is present and the table is unorm16.
                    unsafe { avx2::read(&interp, mu, sigma, d) }
                        .edge
                        .count_ones()
                })
                .sum();
            let share = f64::from(edge_lanes) / f64::from(4 * quads);
            assert!(
                share < 0.006,
                "{edge_lanes} of {} lanes fall back",
                4 * quads
            );
            assert!(
                share > 0.0,
                "no lane fell back: the test points miss the edges"
            );
        }
    }

    /// On the AVX2 path, points in the first σ cell (the σ = 0 rule), the
    /// last (with the ghost node) and the first and last μ cells (ghost
    /// columns) take the kernel, not the one-point fallback; σ = 0 itself,
    /// σ past the axis and μ past it do not.
    #[test]
    fn the_edge_cells_take_the_avx2_kernel() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let table = shipped_table();
        let view = table.view();
        let interp = Interpolator::new(&view);
        let g = view.grid();
        let end = |a: &Axis| a.start + a.step * f64::from(a.count - 1);
        let (top, mu_end) = (end(&g.sigma), end(&g.mu));
        // SAFETY: AVX2 is present and the shipped table is unorm16.
        let edge = |mu: X4, sigma: X4, d: X4| unsafe { avx2::read(&interp, mu, sigma, d) }.edge;
        let (mu, d) = ([-2.0, -1.0, 0.0, 1.0], [0.3, 0.5, 0.7, 0.9]);
        assert_eq!(
            edge(mu, [top - 0.3 * g.sigma.step; 4], d),
            0,
            "last sigma cell"
        );
        assert_eq!(
            edge(mu, [top - 1.5 * g.sigma.step; 4], d),
            0,
            "next to last"
        );
        assert_eq!(
            edge(mu, [g.sigma.start + 0.5 * g.sigma.step; 4], d),
            0,
            "first sigma cell"
        );
        assert_eq!(edge(mu, [0.0; 4], d), 0xf, "sigma = 0");
        assert_eq!(edge(mu, [top + 0.1; 4], d), 0xf, "sigma past the axis");
        // d on a node: row 0 reads μ itself, row 1 a little above.
        let (sigma, d) = ([0.3, 0.6, 0.9, 1.2], [0.5; 4]);
        assert_eq!(
            edge([g.mu.start + 0.4 * g.mu.step; 4], sigma, d),
            0,
            "first mu cell"
        );
        assert_eq!(
            edge([mu_end - 0.6 * g.mu.step; 4], sigma, d),
            0,
            "last mu cell"
        );
        assert_eq!(
            edge([g.mu.start - 0.1; 4], sigma, d),
            0xf,
            "mu below the axis"
        );
        assert_eq!(edge([mu_end + 0.1; 4], sigma, d), 0xf, "mu above the axis");
    }

    /// Other encodings and a small, uneven grid (portable path, and the
    /// AVX2 one refuses them): unorm8, f16, f32 and a 4-value σ axis.
    #[test]
    fn point_x4_is_point_bit_for_bit_in_every_encoding() {
        let grid = Grid {
            mu: Axis {
                start: -3.0,
                step: 0.1,
                count: 41,
            },
            sigma: Axis {
                start: 0.2,
                step: 0.3,
                count: 4,
            },
            d: Axis {
                start: 0.05,
                step: 0.05,
                count: 19,
            },
        };
        let source = shipped_table();
        let sv = source.view();
        let si = Interpolator::new(&sv);
        let mut values = Vec::new();
        for i in 0..grid.mu.count {
            for j in 0..grid.sigma.count {
                for k in 0..grid.d.count {
                    let (m, s, d) = (
                        grid.mu.start + grid.mu.step * f64::from(i),
                        grid.sigma.start + grid.sigma.step * f64::from(j),
                        grid.d.start + grid.d.step * f64::from(k),
                    );
                    values.push(si.point(m, s, d).probability);
                }
            }
        }
        let pts = points(&grid, 40_000, 0x5eed_0002);
        for enc in [
            Encoding::Unorm16,
            Encoding::Unorm8,
            Encoding::F16,
            Encoding::F32,
        ] {
            let table = Table::from_probabilities(grid, &values, 1000, 1, enc, "{}").unwrap();
            let view = table.view();
            let interp = Interpolator::new(&view);
            assert_eq!(
                interp.avx2,
                enc == Encoding::Unorm16 && std::is_x86_feature_detected!("avx2")
            );
            check(&interp, &pts, &format!("{enc:?}"));
            if let Some(copy) = SigmaMajor::new(&view) {
                let interp = Interpolator::new(&view).with_sigma_major(&copy, &view);
                check(&interp, &pts, &format!("{enc:?}, sigma-major copy"));
                check_many(&interp, &pts, &format!("{enc:?}, sigma-major copy"));
            }
            check_many(&interp, &pts[..10_000], &format!("{enc:?}"));
        }
    }
}
