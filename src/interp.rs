//! Table → probability: interpolation in a normalised table.
//!
//! Two schemes ([`Scheme`]), both exact at the table's nodes, continuous and
//! within [0, 1]:
//!
//! * [`Scheme::Cubic`] (the default) follows the table's shape. It reads the
//!   (μ, d) plane along lines of constant u = μ − ln d, the log-ratio of the
//!   median headway to the gap, on which P changes slowly (across them it is
//!   nearly a step at small σ); along μ and along σ it uses cubic Hermite
//!   pieces with Catmull–Rom slopes limited to the Fritsch–Carlson box
//!   (0 ≤ slope ≤ 3 × secant, zero at a local extremum of the data), so each
//!   piece is monotone where the nodes are and never overshoots them; along
//!   d it is linear between the two bracketing d rows. 16 entries per d row,
//!   32 per point.
//! * [`Scheme::Trilinear`]: plain trilinear interpolation at fixed μ, 8
//!   entries per point: cheaper, and up to 0.13 off at small σ where P is a
//!   near-step (docs/VALIDATION.md has the figures).
//!
//! (μ, σ) outside the table are clamped to its edge and the result says so;
//! d outside the table's d axis is clamped likewise. A d outside [0, 1], a
//! negative σ or a NaN is an error: those are not probabilities the table
//! can answer.

use crate::format::{Encoding, TableView};
use crate::grid::Axis;
use crate::math::ln64;
use core::fmt;

mod batch;
pub use batch::LANES;
#[cfg(feature = "std")]
pub use batch::SigmaMajor;

/// An interpolated probability and whether any coordinate was clamped.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lookup {
    /// The interpolated probability.
    pub probability: f64,
    /// μ was outside the table and was moved to its nearest edge.
    pub clamped_mu: bool,
    /// σ was outside the table and was moved to its nearest edge.
    pub clamped_sigma: bool,
    /// d was outside the table's d axis (but inside [0, 1]).
    pub clamped_d: bool,
}

impl Lookup {
    /// Whether any coordinate was clamped.
    pub fn clamped(&self) -> bool {
        self.clamped_mu || self.clamped_sigma || self.clamped_d
    }
}

/// A query the table cannot answer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LookupError {
    /// A coordinate is NaN or infinite.
    NotFinite(&'static str, f64),
    /// σ < 0.
    NegativeSigma(f64),
    /// d outside [0, 1].
    DOutOfRange(f64),
}

impl fmt::Display for LookupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LookupError::NotFinite(name, v) => write!(f, "{name} = {v} is not a finite number"),
            LookupError::NegativeSigma(v) => {
                write!(
                    f,
                    "sigma = {v} is negative; sigma is a standard deviation and must be >= 0"
                )
            }
            LookupError::DOutOfRange(v) => write!(
                f,
                "d = {v} is outside [0, 1]; d is the critical gap divided by the search distance"
            ),
        }
    }
}

/// How an [`Interpolator`] reads between the table's nodes (see the module
/// documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Scheme {
    /// Along constant u = μ − ln d, limited cubic in μ and σ, linear in d.
    #[default]
    Cubic,
    /// Trilinear at fixed μ (for comparison and the smallest devices).
    Trilinear,
}

impl Scheme {
    /// The scheme named `cubic` or `trilinear`.
    pub fn from_name(name: &str) -> Option<Scheme> {
        match name {
            "cubic" => Some(Scheme::Cubic),
            "trilinear" => Some(Scheme::Trilinear),
            _ => None,
        }
    }

    /// The scheme's name, as [`Scheme::from_name`] reads it.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Cubic => "cubic",
            Scheme::Trilinear => "trilinear",
        }
    }
}

/// The cubic Hermite piece from `y1` (t = 0) to `y2` (t = 1) with neighbours
/// `y0` and `y3` (pass `2·y1 − y2` or `2·y2 − y1` at an edge, which gives the
/// secant slope there): Catmull–Rom slopes, zero at a local extremum of the
/// data, at most 3 × the secant. Those slopes keep the piece monotone
/// (Fritsch & Carlson 1980) and inside [min(y1, y2), max(y1, y2)]; it is
/// exactly `y1` at t = 0 and `y2` at t = 1. The C reader computes the same
/// operations in the same order.
#[cfg_attr(feature = "std", inline(always))]
pub fn limited_cubic(y0: f64, y1: f64, y2: f64, y3: f64, t: f64) -> f64 {
    Basis::at(t).apply(y0, y1, y2, y3)
}

/// The cubic Hermite basis at one t, shared by every piece read there.
#[derive(Clone, Copy, Debug)]
struct Basis {
    h00: f64,
    h01: f64,
    h10: f64,
    h11: f64,
}

impl Basis {
    #[cfg_attr(feature = "std", inline(always))]
    fn at(t: f64) -> Basis {
        let s = 1.0 - t;
        Basis {
            h00: (1.0 + 2.0 * t) * s * s,
            h01: t * t * (3.0 - 2.0 * t),
            h10: t * s * s,
            h11: t * t * (t - 1.0),
        }
    }

    /// [`limited_cubic`] at this basis's t (selects, no branches).
    #[cfg_attr(feature = "std", inline(always))]
    fn apply(&self, y0: f64, y1: f64, y2: f64, y3: f64) -> f64 {
        let secant = y2 - y1;
        let m1 = 0.5 * (y2 - y0);
        let m2 = 0.5 * (y3 - y1);
        let m1 = if (y1 - y0) * secant <= 0.0 { 0.0 } else { m1 };
        let m2 = if (y3 - y2) * secant <= 0.0 { 0.0 } else { m2 };
        let limit = 3.0 * secant;
        let (m1, m2) = if secant > 0.0 {
            (m1.min(limit), m2.min(limit))
        } else {
            (m1.max(limit), m2.max(limit))
        };
        self.h00 * y1 + self.h01 * y2 + self.h10 * m1 + self.h11 * m2
    }
}

/// Whether [`Interpolator::point_x4`] may run its AVX2 build.
fn cpu_has_avx2() -> bool {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    {
        false
    }
}

/// Where an [`Interpolator`] finds ln d_j, the logarithm of each d value
/// (−∞ for d = 0), which [`Interpolator::lookup_along`] needs twice per
/// query.
pub trait LnD {
    /// ln of the j-th value of the d axis.
    fn ln_d(&self, j: u32) -> f64;
}

/// ln d_j computed at each use: no storage at all (the default without
/// std), two logarithms more per point query.
#[derive(Clone, Copy, Debug)]
pub struct LnDComputed {
    start: f64,
    step: f64,
}

impl LnDComputed {
    /// For the d axis `d`.
    pub fn new(d: &Axis) -> LnDComputed {
        LnDComputed {
            start: d.start,
            step: d.step,
        }
    }
}

impl LnD for LnDComputed {
    #[cfg_attr(feature = "std", inline(always))]
    fn ln_d(&self, j: u32) -> f64 {
        ln64(self.start + f64::from(j) * self.step)
    }
}

/// ln d_j kept in a slice with one value per d value: caller-provided
/// storage (a static or stack array) in no_std, a `Vec` with std.
impl<T: AsRef<[f64]>> LnD for LnDTable<T> {
    #[cfg_attr(feature = "std", inline(always))]
    fn ln_d(&self, j: u32) -> f64 {
        self.0.as_ref()[j as usize]
    }
}

/// A table of ln d_j over storage `T` (see [`LnD`]).
#[derive(Clone, Debug)]
pub struct LnDTable<T>(T);

impl<T: AsRef<[f64]> + AsMut<[f64]>> LnDTable<T> {
    /// Fills `storage` (at least one value per d value) with ln d_j, or
    /// returns it back when it is too short.
    pub fn fill(d: &Axis, mut storage: T) -> Result<LnDTable<T>, T> {
        let n = d.count as usize;
        if storage.as_ref().len() < n {
            return Err(storage);
        }
        let c = LnDComputed::new(d);
        for (j, v) in storage.as_mut()[..n].iter_mut().enumerate() {
            *v = c.ln_d(j as u32);
        }
        Ok(LnDTable(storage))
    }
}

/// The ln d storage of [`Interpolator::new`]: a table in a `Vec` with std,
/// computed on the fly without.
#[cfg(feature = "std")]
pub type DefaultLnD = LnDTable<Vec<f64>>;
/// The ln d storage of [`Interpolator::new`]: a table in a `Vec` with std,
/// computed on the fly without.
#[cfg(not(feature = "std"))]
pub type DefaultLnD = LnDComputed;

/// One axis prepared for fast location: no division per lookup.
#[derive(Clone, Copy, Debug)]
struct FastAxis {
    start: f64,
    inv_step: f64,
    last: f64,
    count: u32,
}

impl FastAxis {
    fn new(a: &Axis) -> FastAxis {
        FastAxis {
            start: a.start,
            inv_step: 1.0 / a.step,
            last: f64::from(a.count - 1),
            count: a.count,
        }
    }

    /// Lower index, weight of the upper neighbour, whether clamped. The upper
    /// index is `lower + 1`, or `lower` on a one-value axis.
    #[cfg_attr(feature = "std", inline(always))]
    fn locate(&self, x: f64) -> (u32, f64, bool) {
        if self.count == 1 {
            return (0, 0.0, x != self.start);
        }
        let t = (x - self.start) * self.inv_step;
        if t <= 0.0 {
            return (0, 0.0, t < 0.0);
        }
        if t >= self.last {
            return (self.count - 2, 1.0, t > self.last);
        }
        let i = t as u32; // t > 0: truncation is floor
        (i, t - f64::from(i), false)
    }

    /// Whether u + ln d (d > 0) lies outside the axis.
    fn outside_log(&self, u: f64, d: f64) -> bool {
        let x = u + ln64(d);
        d > 0.0 && (x < self.start || x > self.start + self.last / self.inv_step)
    }

    #[cfg_attr(feature = "std", inline(always))]
    fn upper(&self, i: u32) -> u32 {
        if self.count > 1 { i + 1 } else { i }
    }
}

/// Fast repeated interpolation in one table: axes prepared once, entries
/// decoded without going through the encoding's header each time.
#[derive(Clone, Debug)]
pub struct Interpolator<'a, L: LnD = DefaultLnD> {
    payload: &'a [u8],
    encoding: Encoding,
    scale: f64,
    mu: FastAxis,
    sigma: FastAxis,
    d: FastAxis,
    stride_mu: usize,
    stride_sigma: usize,
    /// ln of each d value (−∞ for d = 0), for [`Interpolator::lookup_along`].
    ln_d: L,
    scheme: Scheme,
    /// Whether [`Interpolator::point_x4`] may take its AVX2 path: the CPU
    /// has AVX2 and the table is one that path reads.
    #[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), allow(dead_code))]
    avx2: bool,
    /// The table's entries with σ innermost, for the AVX2 path
    /// ([`Interpolator::with_sigma_major`]).
    #[cfg_attr(not(all(feature = "std", target_arch = "x86_64")), allow(dead_code))]
    by_sigma: Option<&'a [u16]>,
}

/// The table at one σ: the σ position found once, for many lookups along μ
/// and d (a curve).
#[derive(Clone, Copy, Debug)]
pub struct SigmaSlice {
    is: u32,
    is1: u32,
    ws: f64,
    clamped_sigma: bool,
    basis: Basis,
}

/// The rows of [`Interpolator::lookup_along`] for one σ slice and one u.
#[cfg(feature = "std")]
#[derive(Clone, Debug)]
pub struct Profile {
    rows: Vec<(f64, bool)>,
    d: FastAxis,
    u: f64,
    clamped_sigma: bool,
    mu_axis: FastAxis,
}

#[cfg(feature = "std")]
impl Profile {
    /// The same value as [`Interpolator::lookup_along`] at `d` (bit for
    /// bit), with the d clamp flag; μ flags come from [`Profile::clamped_mu`].
    #[cfg_attr(feature = "std", inline(always))]
    pub fn at(&self, d: f64) -> (f64, bool) {
        let (id, wd, cd) = self.d.locate(d);
        let (lo, _) = self.rows[id as usize];
        let (hi, _) = self.rows[self.d.upper(id) as usize];
        ((lo + (hi - lo) * wd).clamp(0.0, 1.0), cd)
    }

    /// `x ← at(x).0` for every x (bit for bit the same values), fast for
    /// monotone input such as a curve's normalised gaps: runs of points in
    /// one table interval are found by a cheap scan, then interpolated in
    /// a loop without branches or gathers, which vectorises.
    pub fn at_each(&self, xs: &mut [f64]) {
        let a = &self.d;
        let n = xs.len();
        let mut k = 0;
        while k < n {
            let t = (xs[k] - a.start) * a.inv_step;
            // Clamped points, one-value axes and NaN: one at a time.
            if a.count == 1 || t.is_nan() || t <= 0.0 || t >= a.last {
                xs[k] = self.at(xs[k]).0;
                k += 1;
                continue;
            }
            let i = t as u32; // t > 0: truncation is floor
            let (lo_t, hi_t) = (f64::from(i), f64::from(i) + 1.0);
            // The run: points with i <= t < i + 1. (As i + 1 <= last, none
            // of them clamps at the top; t = 0 at i = 0 gives the clamped
            // value anyway.) Eight at a time, then one at a time.
            let inside = |x: f64| {
                let t = (x - a.start) * a.inv_step;
                (t >= lo_t) & (t < hi_t)
            };
            let mut e = k + 1;
            while e + 8 <= n && xs[e..e + 8].iter().fold(true, |ok, &x| ok & inside(x)) {
                e += 8;
            }
            while e < n && inside(xs[e]) {
                e += 1;
            }
            let (lo, _) = self.rows[i as usize];
            let (hi, _) = self.rows[a.upper(i) as usize];
            for x in &mut xs[k..e] {
                let wd = (*x - a.start) * a.inv_step - lo_t;
                *x = (lo + (hi - lo) * wd).clamp(0.0, 1.0);
            }
            k = e;
        }
    }

    /// Whether any lookup with d in [lo, hi] clamps μ.
    pub fn clamped_mu(&self, lo: f64, hi: f64) -> bool {
        let (a, _, _) = self.d.locate(lo);
        let (b, _, _) = self.d.locate(hi);
        let rows_clamped = (a..=self.d.upper(b)).any(|j| self.rows[j as usize].1);
        rows_clamped || self.mu_axis.outside_log(self.u, lo) || self.mu_axis.outside_log(self.u, hi)
    }

    /// Whether σ was clamped.
    pub fn clamped_sigma(&self) -> bool {
        self.clamped_sigma
    }
}

#[cfg(feature = "std")]
impl<'a> Interpolator<'a> {
    /// Prepares `table` for lookups.
    pub fn new(table: &TableView<'a>) -> Interpolator<'a> {
        let storage = vec![0.0; table.grid().d.count as usize];
        let ln_d = LnDTable::fill(&table.grid().d, storage).expect("storage is long enough");
        Interpolator::with_ln_d(table, ln_d)
    }
}

#[cfg(not(feature = "std"))]
impl<'a> Interpolator<'a> {
    /// Prepares `table` for lookups (ln d computed at each use; see
    /// [`Interpolator::with_ln_d`] for a faster table in your own storage).
    pub fn new(table: &TableView<'a>) -> Interpolator<'a> {
        Interpolator::with_ln_d(table, LnDComputed::new(&table.grid().d))
    }
}

impl<'a, L: LnD> Interpolator<'a, L> {
    /// Prepares `table` for lookups with ln d from `ln_d`, e.g. an
    /// [`LnDTable`] over a caller's array.
    pub fn with_ln_d(table: &TableView<'a>, ln_d: L) -> Interpolator<'a, L> {
        let h = table.header();
        let g = h.grid;
        let scale = match h.encoding {
            Encoding::Counts => 1.0 / h.path_count() as f64,
            _ => 1.0,
        };
        Interpolator {
            payload: table.payload(),
            encoding: h.encoding,
            scale,
            mu: FastAxis::new(&g.mu),
            sigma: FastAxis::new(&g.sigma),
            d: FastAxis::new(&g.d),
            stride_mu: g.sigma.count as usize * g.d.count as usize,
            stride_sigma: g.d.count as usize,
            ln_d,
            scheme: Scheme::default(),
            avx2: cpu_has_avx2() && batch::avx2_reads(h.encoding, &g, table.payload().len()),
            by_sigma: None,
        }
    }

    /// The same interpolator with the scheme `scheme`.
    pub fn with_scheme(mut self, scheme: Scheme) -> Interpolator<'a, L> {
        self.scheme = scheme;
        self
    }

    /// The scheme in use.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }

    /// The probability at (μ, σ, d) by the interpolator's scheme, for finite
    /// μ, σ ≥ 0 and d in [0, 1] ([`lookup`] checks them). μ and σ outside
    /// the table are read at its edge, d outside the d axis at its nearest
    /// value, and the result says so. With [`Scheme::Cubic`] the reading
    /// follows u = μ − ln d from the (clamped) d to the two bracketing d
    /// rows; where that line leaves the μ axis (only next to its ends, at
    /// most ln(d_(j+1)/d_j) away) it is read at the edge.
    #[inline]
    pub fn point(&self, mu: f64, sigma: f64, d: f64) -> Lookup {
        self.point_unchecked(mu, sigma, d)
    }

    /// [`Interpolator::point`] after the checks of [`lookup_with`]: μ, σ
    /// and d finite, σ >= 0, d in [0, 1]. For many points, one
    /// interpolator and this beat [`lookup_with`] per point (which builds
    /// the interpolator each time), with the same bits.
    pub fn checked_point(&self, mu: f64, sigma: f64, d: f64) -> Result<Lookup, LookupError> {
        check_point(mu, sigma, d)?;
        Ok(self.point_unchecked(mu, sigma, d))
    }

    #[inline]
    fn point_unchecked(&self, mu: f64, sigma: f64, d: f64) -> Lookup {
        let s = self.slice(sigma);
        match self.scheme {
            Scheme::Trilinear => self.lookup_slice(&s, mu, d),
            Scheme::Cubic => {
                let (lo, hi) = (self.d.start, self.d.start + self.d.last / self.d.inv_step);
                // f64::clamp's comparisons without its panic path (which
                // would pull float formatting into a no_std binary: 20 KB).
                let dc = if d < lo {
                    lo
                } else if d > hi {
                    hi
                } else {
                    d
                };
                if dc <= 0.0 {
                    // The d = 0 row, at μ itself.
                    return self.lookup_slice(&s, mu, d);
                }
                let mut l = Lookup {
                    probability: self.along_inside(&s, mu, dc),
                    clamped_mu: false,
                    clamped_sigma: s.clamped_sigma,
                    clamped_d: false,
                };
                if s.is == 0 && s.is1 == 1 && self.sigma.start == 0.0 {
                    // Between σ = 0 and the next σ node. The σ = 0 slice is
                    // not a function of u alone (two or three vehicles per
                    // window), and reading it along u can rise with d by
                    // up to 0.05: it is read at fixed μ, bilinearly, and
                    // blended linearly with the next slice read along u.
                    // Both are non-increasing in d, and so is the blend.
                    let zero = SigmaSlice {
                        is: 0,
                        is1: 0,
                        ws: 0.0,
                        clamped_sigma: false,
                        basis: Basis::at(0.0),
                    };
                    let next = SigmaSlice {
                        is: 1,
                        is1: 1,
                        ..zero
                    };
                    let at_zero = self.slice_by(Scheme::Trilinear, &zero, mu, dc);
                    let above = self.along_inside(&next, mu, dc);
                    l.probability = at_zero.probability + (above - at_zero.probability) * s.ws;
                }
                Lookup {
                    probability: l.probability,
                    clamped_mu: self.mu.locate(mu).2,
                    clamped_sigma: l.clamped_sigma,
                    clamped_d: dc != d,
                }
            }
        }
    }

    /// [`Interpolator::lookup_along`] at u = μ − ln d, for 0 < d inside the
    /// d axis. Where the line of constant u leaves the μ axis between the
    /// two d rows (only within ln(d_(j+1)/d_j) of its ends) the row is read
    /// at the edge: a table meant for μ down to −4 should reach ln 2 further
    /// (`lanecast export` adds that margin). Following the line only to its
    /// exit and reading the edge at fixed μ was tried: at a cut without the
    /// margin it was still 0.23 off, and it rose along d by 4.9e-3.
    #[inline]
    fn along_inside(&self, s: &SigmaSlice, mu: f64, d: f64) -> f64 {
        self.lookup_along(s, mu - ln64(d), d).probability
    }

    #[cfg_attr(feature = "std", inline(always))]
    fn entry(&self, i: usize) -> f64 {
        use crate::format::bytes_at;
        // The view was validated, so `i` is in range; `get` instead of
        // indexing keeps the panic path (about 6 KB of message formatting)
        // out of a firmware, and a read past the end would give 0.
        let p = self.payload;
        match self.encoding {
            Encoding::Unorm16 => self.unorm16_at(i),
            Encoding::F16 => {
                bytes_at(p, 2 * i).map_or(0.0, |b| half::f16::from_le_bytes(b).to_f64())
            }
            Encoding::Unorm8 => p.get(i).map_or(0.0, |&c| crate::format::decode_unorm8(c)),
            Encoding::F32 => bytes_at(p, 4 * i).map_or(0.0, |b| f64::from(f32::from_le_bytes(b))),
            Encoding::Counts => {
                bytes_at(p, 4 * i).map_or(0.0, |b| f64::from(u32::from_le_bytes(b)) * self.scale)
            }
        }
    }

    /// The unorm16 entry at `i` (see [`Interpolator::entry`]).
    #[cfg_attr(feature = "std", inline(always))]
    fn unorm16_at(&self, i: usize) -> f64 {
        crate::format::bytes_at(self.payload, 2 * i).map_or(0.0, |b| {
            crate::format::decode_unorm16(u16::from_le_bytes(b))
        })
    }

    /// The slice at `sigma` (finite and non-negative; clamped to the axis).
    #[inline]
    pub fn slice(&self, sigma: f64) -> SigmaSlice {
        let (is, ws, clamped_sigma) = self.sigma.locate(sigma);
        SigmaSlice {
            is,
            is1: self.sigma.upper(is),
            ws,
            clamped_sigma,
            basis: Basis::at(ws),
        }
    }

    /// Interpolation on a slice along lines of constant `u = μ − ln d`, the
    /// log-ratio of the median headway to the gap, for d in [0, 1].
    ///
    /// Along a physical lane-change curve u is constant (a longer search
    /// distance scales headways and gap alike), and for small σ the table
    /// is nearly a step across such lines (at σ = 0, P = 1[u ≥ 0] while the
    /// window holds several vehicles). Plain bilinear interpolation in
    /// (μ, d) cuts across the step and can be off by tens of percent there;
    /// this one reads each of the two bracketing d rows at μ = u + ln d_j
    /// (by the interpolator's scheme in μ and σ: limited cubic for
    /// [`Scheme::Cubic`], linear for [`Scheme::Trilinear`]), then
    /// interpolates linearly in d, so the step stays within one μ cell (2.5 %
    /// in headway/gap on the default grid). It agrees with the table at its
    /// grid points. Rows with d = 0 (P = 1) are read at the nearest μ; rows
    /// whose μ leaves the axis are read at its edge (and flagged). This is
    /// what the evaluator uses; [`Interpolator::point`] adds the σ = 0 rule.
    #[inline]
    pub fn lookup_along(&self, s: &SigmaSlice, u: f64, d: f64) -> Lookup {
        let (id, wd, cd) = self.d.locate(d);
        let (lo, ca) = self.row_along(s, u, id);
        let (hi, cb) = self.row_along(s, u, self.d.upper(id));
        let p = lo + (hi - lo) * wd;
        Lookup {
            probability: p.clamp(0.0, 1.0),
            // μ' = u + ln d lies between the two rows' μ, so their flags
            // cover it, except next to the d = 0 row (read at row 1's μ).
            clamped_mu: ca
                || cb
                || (self.ln_d.ln_d(id) == f64::NEG_INFINITY && self.mu_outside(u, d)),
            clamped_sigma: s.clamped_sigma,
            clamped_d: cd,
        }
    }

    /// Whether μ' = u + ln d lies outside the μ axis (d > 0).
    fn mu_outside(&self, u: f64, d: f64) -> bool {
        self.mu.outside_log(u, d)
    }

    /// The table on d row `j`, interpolated along σ and then along μ at
    /// μ = u + ln d_j (the d = 0 row, where P = 1, at the μ of row 1).
    /// Returns the value and whether that μ was clamped.
    #[cfg_attr(feature = "std", inline(always))]
    fn row_along(&self, s: &SigmaSlice, u: f64, j: u32) -> (f64, bool) {
        let (im, w, clamped) = self.mu.locate(u + self.row_ln_d(j));
        (self.row_at(s, im, w, j), clamped)
    }

    /// ln d_j for reading d row `j` along u: ln d_(j+1) for the d = 0 row
    /// (whose ln is −∞), which is read at the next row's μ.
    #[cfg_attr(feature = "std", inline(always))]
    fn row_ln_d(&self, j: u32) -> f64 {
        let l = self.ln_d.ln_d(j);
        if l.is_finite() {
            l
        } else {
            self.ln_d.ln_d(self.d.upper(j))
        }
    }

    /// The table on d row `j`, interpolated along σ and then between μ
    /// indices `im` and the next with weight `w`, by the scheme.
    #[cfg_attr(feature = "std", inline(always))]
    fn row_at(&self, s: &SigmaSlice, im: u32, w: f64, j: u32) -> f64 {
        self.row_by(self.scheme, s, im, w, j)
    }

    /// [`Interpolator::row_at`] by `scheme`.
    #[cfg_attr(feature = "std", inline(always))]
    fn row_by(&self, scheme: Scheme, s: &SigmaSlice, im: u32, w: f64, j: u32) -> f64 {
        match (scheme, self.encoding) {
            (Scheme::Trilinear, _) => self.row_linear(s, im, w, j),
            (Scheme::Cubic, Encoding::Unorm16) => {
                self.row_cubic(s, im, w, j, |i| self.unorm16_at(i))
            }
            (Scheme::Cubic, _) => self.row_cubic(s, im, w, j, |i| self.entry(i)),
        }
    }

    /// [`Interpolator::row_at`] for [`Scheme::Cubic`]: limited cubic along μ
    /// over four σ columns, each limited cubic along σ.
    #[cfg_attr(feature = "std", inline(always))]
    fn row_cubic(
        &self,
        s: &SigmaSlice,
        im: u32,
        w: f64,
        j: u32,
        at: impl Fn(usize) -> f64 + Copy,
    ) -> f64 {
        let im1 = self.mu.upper(im);
        let c1 = self.column(s, im, j, at);
        if im1 == im {
            return c1;
        }
        let c2 = self.column(s, im1, j, at);
        let c0 = if im > 0 {
            self.column(s, im - 1, j, at)
        } else {
            2.0 * c1 - c2
        };
        let c3 = if im1 + 1 < self.mu.count {
            self.column(s, im1 + 1, j, at)
        } else {
            2.0 * c2 - c1
        };
        Basis::at(w).apply(c0, c1, c2, c3)
    }

    /// The table at μ index `im`, d row `j`, limited cubic along σ.
    #[cfg_attr(feature = "std", inline(always))]
    fn column(&self, s: &SigmaSlice, im: u32, j: u32, at: impl Fn(usize) -> f64) -> f64 {
        let step = self.stride_sigma;
        let base = im as usize * self.stride_mu + s.is as usize * step + j as usize;
        let y1 = at(base);
        if s.is1 == s.is {
            return y1;
        }
        let y2 = at(base + step);
        let y0 = if s.is > 0 {
            at(base - step)
        } else {
            2.0 * y1 - y2
        };
        let y3 = if s.is1 + 1 < self.sigma.count {
            at(base + 2 * step)
        } else {
            2.0 * y2 - y1
        };
        s.basis.apply(y0, y1, y2, y3)
    }

    /// [`Interpolator::row_at`] for [`Scheme::Trilinear`]: bilinear in σ and μ.
    #[cfg_attr(feature = "std", inline(always))]
    fn row_linear(&self, s: &SigmaSlice, im: u32, w: f64, j: u32) -> f64 {
        let base = im as usize * self.stride_mu + s.is as usize * self.stride_sigma + j as usize;
        let ds = (s.is1 - s.is) as usize * self.stride_sigma;
        let dm = (self.mu.upper(im) - im) as usize * self.stride_mu;
        let [a0, a1] = match self.encoding {
            Encoding::Unorm16 => self.pair_of_corners(base, ds, dm, s.ws, |i| self.unorm16_at(i)),
            _ => self.pair_of_corners(base, ds, dm, s.ws, |i| self.entry(i)),
        };
        a0 + (a1 - a0) * w
    }

    #[cfg_attr(feature = "std", inline(always))]
    fn pair_of_corners(
        &self,
        base: usize,
        ds: usize,
        dm: usize,
        ws: f64,
        at: impl Fn(usize) -> f64,
    ) -> [f64; 2] {
        // (Written out: `array::map` does not inline here and cost 20 % of a query.)
        let (a, b) = (at(base), at(base + dm));
        [
            a + (at(base + ds) - a) * ws,
            b + (at(base + dm + ds) - b) * ws,
        ]
    }

    /// The whole d profile of [`Interpolator::lookup_along`] for one slice
    /// and one u: a curve then costs one locate and one lerp per point.
    #[cfg(feature = "std")]
    pub fn profile_along(&self, s: &SigmaSlice, u: f64) -> Profile {
        let n = self.d.count;
        let rows: Vec<(f64, bool)> = (0..n).map(|j| self.row_along(s, u, j)).collect();
        Profile {
            rows,
            d: self.d,
            u,
            clamped_sigma: s.clamped_sigma,
            mu_axis: self.mu,
        }
    }

    /// Bilinear interpolation in (μ, d) on a slice, for finite μ and d in
    /// [0, 1]: along μ on the two d rows around d, then along d.
    #[inline]
    pub fn lookup_slice(&self, s: &SigmaSlice, mu: f64, d: f64) -> Lookup {
        self.slice_by(self.scheme, s, mu, d)
    }

    /// [`Interpolator::lookup_slice`] with rows by `scheme`.
    #[cfg_attr(feature = "std", inline(always))]
    fn slice_by(&self, scheme: Scheme, s: &SigmaSlice, mu: f64, d: f64) -> Lookup {
        let (im, wm, cm) = self.mu.locate(mu);
        let (id, wd, cd) = self.d.locate(d);
        let lo = self.row_by(scheme, s, im, wm, id);
        let hi = self.row_by(scheme, s, im, wm, self.d.upper(id));
        Lookup {
            probability: (lo + (hi - lo) * wd).clamp(0.0, 1.0),
            clamped_mu: cm,
            clamped_sigma: s.clamped_sigma,
            clamped_d: cd,
        }
    }
}

/// The checks of [`lookup_with`] and [`Interpolator::checked_point`]: μ,
/// σ and d finite, σ ≥ 0, d in [0, 1]; the first one a point fails.
#[inline]
pub fn check_point(mu: f64, sigma: f64, d: f64) -> Result<(), LookupError> {
    for (name, v) in [("mu", mu), ("sigma", sigma), ("d", d)] {
        if !v.is_finite() {
            return Err(LookupError::NotFinite(name, v));
        }
    }
    if sigma < 0.0 {
        return Err(LookupError::NegativeSigma(sigma));
    }
    if !(0.0..=1.0).contains(&d) {
        return Err(LookupError::DOutOfRange(d));
    }
    Ok(())
}

/// The probability at (μ, σ, d) by the default scheme ([`Scheme::Cubic`]).
/// For many lookups, prepare an [`Interpolator`] once and call
/// [`Interpolator::point`].
pub fn lookup(table: &TableView<'_>, mu: f64, sigma: f64, d: f64) -> Result<Lookup, LookupError> {
    lookup_with(table, Scheme::default(), mu, sigma, d)
}

/// The probability at (μ, σ, d) by `scheme`: checks the coordinates, then
/// [`Interpolator::point`].
pub fn lookup_with(
    table: &TableView<'_>,
    scheme: Scheme,
    mu: f64,
    sigma: f64,
    d: f64,
) -> Result<Lookup, LookupError> {
    Interpolator::new(table)
        .with_scheme(scheme)
        .checked_point(mu, sigma, d)
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Every unorm16 and unorm8 code decodes to the same value in the table
    /// view and the interpolator (one decoder per encoding), exactly 0 and 1
    /// at the ends, increasing, within one ulp of the exact quotient.
    #[test]
    fn every_code_decodes_alike_in_every_reader() {
        use crate::format::{Encoding, Table, decode_unorm8, decode_unorm16};
        use crate::grid::{Axis, Grid};
        for (enc, codes) in [(Encoding::Unorm16, 65_536u32), (Encoding::Unorm8, 256)] {
            let per_row = 256u32;
            let grid = Grid {
                mu: Axis {
                    start: -3.0,
                    step: 0.01,
                    count: codes / per_row,
                },
                sigma: Axis {
                    start: 0.5,
                    step: 1.0,
                    count: 1,
                },
                d: Axis {
                    start: 0.0,
                    step: 1.0 / 255.0,
                    count: per_row,
                },
            };
            // Codes descend along each d row, so the table is monotone in d.
            let max = codes - 1;
            let code = |i: u32| max - i;
            let scale = if enc == Encoding::Unorm16 {
                65535.0
            } else {
                255.0
            };
            let values: Vec<f64> = (0..codes).map(|i| f64::from(code(i)) / scale).collect();
            let table = Table::from_probabilities(grid, &values, 1, 0, enc, "{}").unwrap();
            let view = table.view();
            let interp = Interpolator::new(&view);
            let mut last = -1.0;
            for i in (0..codes).rev() {
                let c = code(i);
                let want = if enc == Encoding::Unorm16 {
                    decode_unorm16(c as u16)
                } else {
                    decode_unorm8(c as u8)
                };
                assert_eq!(
                    view.get_flat(i as usize).to_bits(),
                    want.to_bits(),
                    "{enc:?} code {c}"
                );
                assert_eq!(
                    interp.entry(i as usize).to_bits(),
                    want.to_bits(),
                    "{enc:?} code {c}"
                );
                let exact = f64::from(c) / scale;
                assert!(
                    (want - exact).abs() <= f64::EPSILON * exact,
                    "{enc:?} code {c}"
                );
                assert!(want > last, "{enc:?} not increasing at {c}");
                last = want;
            }
            assert_eq!(view.get_flat((codes - 1) as usize), 0.0);
            assert_eq!(view.get_flat(0), 1.0);
        }
    }

    /// `Profile::at_each` gives `Profile::at` bit for bit: monotone curves
    /// (both directions), random order, clamped ends, NaN and repeats.
    #[test]
    fn at_each_equals_at_everywhere() {
        let table = crate::format::shipped_table();
        let view = table.view();
        let interp = Interpolator::new(&view);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x9e37_79b9_7f4a_7c15);
        let mut uniform = || rng.random::<f64>();
        for (sigma, u) in [(0.6, -0.3), (0.05, 1.2), (1.3, -5.0)] {
            let p = interp.profile_along(&interp.slice(sigma), u);
            let mut cases: Vec<Vec<f64>> = vec![
                (0..5000).map(|k| 1.0 / (1.0 + k as f64 * 0.013)).collect(),
                (0..5000).map(|k| k as f64 / 4999.0).collect(),
                (0..3000).map(|_| uniform() * 1.4 - 0.2).collect(),
                vec![
                    -1.0,
                    0.0,
                    0.0,
                    1e-12,
                    0.5,
                    0.5,
                    f64::NAN,
                    1.0,
                    2.0,
                    0.999_999,
                ],
            ];
            cases.push(cases[0].iter().map(|x| x * 1.3 - 0.1).collect());
            for xs in cases {
                let want: Vec<f64> = xs.iter().map(|&x| p.at(x).0).collect();
                let mut got = xs.clone();
                p.at_each(&mut got);
                for (k, (a, b)) in got.iter().zip(&want).enumerate() {
                    assert_eq!(a.to_bits(), b.to_bits(), "x = {}: {a} vs {b}", xs[k]);
                }
            }
        }
    }
}
