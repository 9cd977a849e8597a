//! Table → probability: trilinear interpolation in a normalised table.
//!
//! (μ, σ) outside the table are clamped to its edge and the result says so;
//! d outside the table's d axis is clamped likewise. A d outside [0, 1], a
//! negative σ or a NaN is an error: those are not probabilities the table
//! can answer.

use crate::format::TableView;
use crate::grid::Axis;
use std::fmt;

/// An interpolated probability and whether any coordinate was clamped.
#[derive(Clone, Copy, Debug, PartialEq)]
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
#[derive(Clone, Debug, PartialEq)]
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

impl std::error::Error for LookupError {}

/// Position on an axis: lower index, weight of the upper neighbour, clamped.
#[inline]
fn locate(axis: &Axis, x: f64) -> (u32, f64, bool) {
    if axis.count == 1 {
        return (0, 0.0, x != axis.start);
    }
    let t = (x - axis.start) / axis.step;
    let last = f64::from(axis.count - 1);
    if t <= 0.0 {
        return (0, 0.0, t < 0.0);
    }
    if t >= last {
        return (axis.count - 2, 1.0, t > last);
    }
    let i = t.floor();
    (i as u32, t - i, false)
}

/// Trilinear interpolation of the table at (μ, σ, d).
pub fn lookup(table: &TableView<'_>, mu: f64, sigma: f64, d: f64) -> Result<Lookup, LookupError> {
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
    Ok(SigmaSlice::new(table, sigma).lookup(mu, d))
}

/// The table at one σ, for many lookups along μ and d (a curve): the σ
/// position is found once.
#[derive(Clone, Debug)]
pub struct SigmaSlice<'t, 'a> {
    table: &'t TableView<'a>,
    is: u32,
    is1: u32,
    ws: f64,
    clamped_sigma: bool,
}

impl<'t, 'a> SigmaSlice<'t, 'a> {
    /// The slice at `sigma` (finite and non-negative; clamped to the axis).
    pub fn new(table: &'t TableView<'a>, sigma: f64) -> SigmaSlice<'t, 'a> {
        let g = table.grid();
        let (is, ws, clamped_sigma) = locate(&g.sigma, sigma);
        let is1 = if g.sigma.count > 1 { is + 1 } else { is };
        SigmaSlice {
            table,
            is,
            is1,
            ws,
            clamped_sigma,
        }
    }

    /// Bilinear interpolation in (μ, d) on this slice, for finite μ and d in [0, 1].
    #[inline]
    pub fn lookup(&self, mu: f64, d: f64) -> Lookup {
        let g = self.table.grid();
        let (im, wm, cm) = locate(&g.mu, mu);
        let (id, wd, cd) = locate(&g.d, d);
        let im1 = if g.mu.count > 1 { im + 1 } else { im };
        let id1 = if g.d.count > 1 { id + 1 } else { id };
        let t = self.table;
        let lerp = |a: f64, b: f64, w: f64| a + (b - a) * w;
        let along_d = |m: u32, s: u32| lerp(t.get(m, s, id), t.get(m, s, id1), wd);
        let p = lerp(
            lerp(along_d(im, self.is), along_d(im, self.is1), self.ws),
            lerp(along_d(im1, self.is), along_d(im1, self.is1), self.ws),
            wm,
        );
        Lookup {
            probability: p.clamp(0.0, 1.0),
            clamped_mu: cm,
            clamped_sigma: self.clamped_sigma,
            clamped_d: cd,
        }
    }
}
