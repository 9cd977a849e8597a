//! Single-precision evaluation, for microcontrollers whose FPU has no
//! double precision (Cortex-M4F, M33, ESP32-S3): the default (cubic) point
//! lookup and the one-lane-change evaluation in `f32`, operation for
//! operation the f64 path's ([`crate::interp`], [`crate::model`]), over the
//! same table view. Feature `f32-eval` (on by default; no_std).
//!
//! On a Cortex-M4F the f64 path runs in software floating point: about
//! 36,000 instructions per evaluation against about 2,000 here (measured by
//! scripts/embedded-qemu.sh; docs/EMBEDDED.md). Every operation is an
//! IEEE-754 single-precision one, with [`crate::math::ln32`] for the
//! logarithm, so this path gives the same bits on any host and on the
//! target, and so does the C reader compiled with `-DLCT_EVAL_F32`.
//!
//! It differs from the f64 path by rounding only: within 2e-5 of it over
//! the shipped table (and far inside the table's Monte Carlo standard
//! error); tests/lanecast/interp_accuracy.rs measures it against the
//! off-grid references. Pick it where the FPU is single-precision; keep
//! f64 where it is free (hosts, Cortex-M7 with FPv5-D16).
//!
//! Inputs are `f32`; a caller holding `f64` values converts them with
//! `as f32` (round to nearest), as the firmware in embedded/qemu/ does.

use crate::format::{Encoding, TableView};
use crate::grid::Axis;
use crate::interp::LookupError;
use crate::math::ln32;
use crate::model::{InputError, ModelError};

/// A lookup result in single precision and what was clamped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lookup32 {
    /// The interpolated probability.
    pub probability: f32,
    /// μ was outside the table and was moved to its nearest edge.
    pub clamped_mu: bool,
    /// σ was outside the table and was moved to its nearest edge.
    pub clamped_sigma: bool,
    /// d was outside the table's d axis (but inside [0, 1]).
    pub clamped_d: bool,
}

/// A target lane in single precision (see [`crate::model::Lane`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lane32 {
    /// Mean speed v₂ (m/s).
    pub speed: f32,
    /// μ_t of ln(time headway in s).
    pub mu_t: f32,
    /// σ of ln(time headway).
    pub sigma: f32,
    /// Critical gap g (m).
    pub critical_gap: f32,
    /// Lane-change time t (s).
    pub lane_change_time: f32,
}

/// One axis prepared for location in f32: start, 1/step, count − 1.
#[derive(Clone, Copy, Debug)]
struct Axis32 {
    start: f32,
    step: f32,
    inv_step: f32,
    last: f32,
    count: u32,
}

impl Axis32 {
    fn new(a: &Axis) -> Axis32 {
        let step = a.step as f32;
        Axis32 {
            start: a.start as f32,
            step,
            inv_step: 1.0 / step,
            last: (a.count - 1) as f32,
            count: a.count,
        }
    }

    /// Lower index, weight of the upper neighbour, whether clamped.
    fn locate(&self, x: f32) -> (u32, f32, bool) {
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
        (i, t - i as f32, false)
    }

    fn upper(&self, i: u32) -> u32 {
        if self.count > 1 { i + 1 } else { i }
    }

    /// The axis's last value, start + last / (1/step).
    fn end(&self) -> f32 {
        self.start + self.last / self.inv_step
    }
}

/// The σ position of a lookup.
#[derive(Clone, Copy, Debug)]
struct Slice32 {
    is: u32,
    is1: u32,
    ws: f32,
    clamped_sigma: bool,
}

/// `interp::limited_cubic` in f32: the same operations in the same order.
fn limited_cubic(y0: f32, y1: f32, y2: f32, y3: f32, t: f32) -> f32 {
    let s = 1.0 - t;
    let h00 = (1.0 + 2.0 * t) * s * s;
    let h01 = t * t * (3.0 - 2.0 * t);
    let h10 = t * s * s;
    let h11 = t * t * (t - 1.0);
    let secant = y2 - y1;
    let m1 = 0.5 * (y2 - y0);
    let m2 = 0.5 * (y3 - y1);
    let m1 = if (y1 - y0) * secant <= 0.0 { 0.0 } else { m1 };
    let m2 = if (y3 - y2) * secant <= 0.0 { 0.0 } else { m2 };
    let limit = 3.0 * secant;
    let (m1, m2) = if secant > 0.0 {
        (
            if limit < m1 { limit } else { m1 },
            if limit < m2 { limit } else { m2 },
        )
    } else {
        (
            if limit > m1 { limit } else { m1 },
            if limit > m2 { limit } else { m2 },
        )
    };
    h00 * y1 + h01 * y2 + h10 * m1 + h11 * m2
}

/// Single-precision lookups in one table (the twin of
/// [`crate::interp::Interpolator`] with the cubic scheme and ln d computed
/// at each use: no storage beyond the struct).
#[derive(Clone, Debug)]
pub struct Interp32<'a> {
    payload: &'a [u8],
    encoding: Encoding,
    /// 1 / paths, for the counts encoding.
    scale: f32,
    mu: Axis32,
    sigma: Axis32,
    d: Axis32,
    stride_mu: usize,
    stride_sigma: usize,
}

impl<'a> Interp32<'a> {
    /// Prepares `table` for single-precision lookups.
    pub fn new(table: &TableView<'a>) -> Interp32<'a> {
        let h = table.header();
        let g = h.grid;
        Interp32 {
            payload: table.payload(),
            encoding: h.encoding,
            scale: match h.encoding {
                Encoding::Counts => (1.0 / h.path_count() as f64) as f32,
                _ => 1.0,
            },
            mu: Axis32::new(&g.mu),
            sigma: Axis32::new(&g.sigma),
            d: Axis32::new(&g.d),
            stride_mu: g.sigma.count as usize * g.d.count as usize,
            stride_sigma: g.d.count as usize,
        }
    }

    /// The entry at flat index `i` as an f32 probability. The view was
    /// validated, so `i` is in range; a read past the end would give 0
    /// rather than panic (a panic path pulls about 6 KB of message
    /// formatting into a firmware).
    fn entry(&self, i: usize) -> f32 {
        use crate::format::bytes_at;
        let p = self.payload;
        match self.encoding {
            Encoding::Unorm16 => bytes_at(p, 2 * i)
                .map_or(0.0, |b| f32::from(u16::from_le_bytes(b)) * (1.0 / 65535.0)),
            Encoding::Unorm8 => p.get(i).map_or(0.0, |&c| f32::from(c) / 255.0),
            Encoding::F16 => {
                bytes_at(p, 2 * i).map_or(0.0, |b| half::f16::from_le_bytes(b).to_f32())
            }
            Encoding::F32 => bytes_at(p, 4 * i).map_or(0.0, f32::from_le_bytes),
            Encoding::Counts => {
                bytes_at(p, 4 * i).map_or(0.0, |b| u32::from_le_bytes(b) as f32 * self.scale)
            }
        }
    }

    fn slice(&self, sigma: f32) -> Slice32 {
        let (is, ws, clamped_sigma) = self.sigma.locate(sigma);
        Slice32 {
            is,
            is1: self.sigma.upper(is),
            ws,
            clamped_sigma,
        }
    }

    fn ln_d(&self, j: u32) -> f32 {
        ln32(self.d.start + j as f32 * self.d.step)
    }

    /// The table at μ index `im`, d row `j`, limited cubic along σ.
    fn column(&self, s: &Slice32, im: u32, j: u32) -> f32 {
        let step = self.stride_sigma;
        let base = im as usize * self.stride_mu + s.is as usize * step + j as usize;
        let y1 = self.entry(base);
        if s.is1 == s.is {
            return y1;
        }
        let y2 = self.entry(base + step);
        let y0 = if s.is > 0 {
            self.entry(base - step)
        } else {
            2.0 * y1 - y2
        };
        let y3 = if s.is1 + 1 < self.sigma.count {
            self.entry(base + 2 * step)
        } else {
            2.0 * y2 - y1
        };
        limited_cubic(y0, y1, y2, y3, s.ws)
    }

    /// Limited cubic along μ over four σ columns.
    fn row_cubic(&self, s: &Slice32, im: u32, w: f32, j: u32) -> f32 {
        let im1 = self.mu.upper(im);
        let c1 = self.column(s, im, j);
        if im1 == im {
            return c1;
        }
        let c2 = self.column(s, im1, j);
        let c0 = if im > 0 {
            self.column(s, im - 1, j)
        } else {
            2.0 * c1 - c2
        };
        let c3 = if im1 + 1 < self.mu.count {
            self.column(s, im1 + 1, j)
        } else {
            2.0 * c2 - c1
        };
        limited_cubic(c0, c1, c2, c3, w)
    }

    /// Bilinear in σ and μ (the trilinear scheme's row).
    fn row_linear(&self, s: &Slice32, im: u32, w: f32, j: u32) -> f32 {
        let base = im as usize * self.stride_mu + s.is as usize * self.stride_sigma + j as usize;
        let ds = (s.is1 - s.is) as usize * self.stride_sigma;
        let dm = (self.mu.upper(im) - im) as usize * self.stride_mu;
        let (a, b) = (self.entry(base), self.entry(base + dm));
        let a0 = a + (self.entry(base + ds) - a) * s.ws;
        let a1 = b + (self.entry(base + dm + ds) - b) * s.ws;
        a0 + (a1 - a0) * w
    }

    fn row_along(&self, s: &Slice32, u: f32, j: u32) -> (f32, bool) {
        let l = self.ln_d(j);
        let mu = if l.is_finite() {
            u + l
        } else {
            u + self.ln_d(self.d.upper(j))
        };
        let (im, w, clamped) = self.mu.locate(mu);
        (self.row_cubic(s, im, w, j), clamped)
    }

    /// Along the line of constant u = μ − ln d (`Interpolator::lookup_along`).
    fn lookup_along(&self, s: &Slice32, u: f32, d: f32) -> Lookup32 {
        let (id, wd, cd) = self.d.locate(d);
        let (lo, ca) = self.row_along(s, u, id);
        let (hi, cb) = self.row_along(s, u, self.d.upper(id));
        let p = lo + (hi - lo) * wd;
        let outside = || {
            let x = u + ln32(d);
            d > 0.0 && (x < self.mu.start || x > self.mu.end())
        };
        Lookup32 {
            probability: clamp01(p),
            clamped_mu: ca || cb || (self.ln_d(id) == f32::NEG_INFINITY && outside()),
            clamped_sigma: s.clamped_sigma,
            clamped_d: cd,
        }
    }

    /// At fixed μ, rows by the cubic or the trilinear scheme.
    fn lookup_slice(&self, s: &Slice32, cubic: bool, mu: f32, d: f32) -> Lookup32 {
        let (im, wm, cm) = self.mu.locate(mu);
        let (id, wd, cd) = self.d.locate(d);
        let row = |j| {
            if cubic {
                self.row_cubic(s, im, wm, j)
            } else {
                self.row_linear(s, im, wm, j)
            }
        };
        let lo = row(id);
        let hi = row(self.d.upper(id));
        Lookup32 {
            probability: clamp01(lo + (hi - lo) * wd),
            clamped_mu: cm,
            clamped_sigma: s.clamped_sigma,
            clamped_d: cd,
        }
    }

    /// The probability at (μ, σ, d) by the cubic scheme, as
    /// `Interpolator::checked_point` computes it in f64.
    pub fn lookup(&self, mu: f32, sigma: f32, d: f32) -> Result<Lookup32, LookupError> {
        for (name, v) in [("mu", mu), ("sigma", sigma), ("d", d)] {
            if !v.is_finite() {
                return Err(LookupError::NotFinite(name, f64::from(v)));
            }
        }
        if sigma < 0.0 {
            return Err(LookupError::NegativeSigma(f64::from(sigma)));
        }
        if !(0.0..=1.0).contains(&d) {
            return Err(LookupError::DOutOfRange(f64::from(d)));
        }
        let s = self.slice(sigma);
        let (lo, hi) = (self.d.start, self.d.end());
        let dc = if d < lo {
            lo
        } else if d > hi {
            hi
        } else {
            d
        };
        if dc <= 0.0 {
            return Ok(self.lookup_slice(&s, true, mu, d));
        }
        let mut p = self.lookup_along(&s, mu - ln32(dc), dc).probability;
        if s.is == 0 && s.is1 == 1 && self.sigma.start == 0.0 {
            // The σ = 0 rule of `Interpolator::point`.
            let zero = Slice32 {
                is: 0,
                is1: 0,
                ws: 0.0,
                clamped_sigma: false,
            };
            let next = Slice32 {
                is: 1,
                is1: 1,
                ..zero
            };
            let at_zero = self.lookup_slice(&zero, false, mu, dc).probability;
            let above = self.lookup_along(&next, mu - ln32(dc), dc).probability;
            p = at_zero + (above - at_zero) * s.ws;
        }
        Ok(Lookup32 {
            probability: p,
            clamped_mu: self.mu.locate(mu).2,
            clamped_sigma: s.clamped_sigma,
            clamped_d: dc != d,
        })
    }

    /// P that the ego at `ego_speed` gets into `lane` within `distance`
    /// metres (one lane change), as `model::two_lane` computes it in f64.
    pub fn two_lane(
        &self,
        ego_speed: f32,
        lane: &Lane32,
        distance: f32,
    ) -> Result<Lookup32, ModelError> {
        let bad = |e: InputError| Err(ModelError::BadInput(e));
        if !distance.is_finite() || distance < 0.0 {
            return bad(InputError::Distance(f64::from(distance)));
        }
        for (what, v) in [("ego speed", ego_speed), ("lane speed", lane.speed)] {
            if !v.is_finite() || v <= 0.0 {
                return bad(InputError::Speed {
                    what,
                    value: f64::from(v),
                });
            }
        }
        if !lane.mu_t.is_finite() {
            return bad(InputError::MuT(f64::from(lane.mu_t)));
        }
        if !lane.sigma.is_finite() || lane.sigma < 0.0 {
            return bad(InputError::Sigma(f64::from(lane.sigma)));
        }
        if !lane.critical_gap.is_finite() || lane.critical_gap <= 0.0 {
            return bad(InputError::CriticalGap(f64::from(lane.critical_gap)));
        }
        if !lane.lane_change_time.is_finite() || lane.lane_change_time < 0.0 {
            return bad(InputError::LaneChangeTime(f64::from(lane.lane_change_time)));
        }
        // normalise::LaneChangeGeometry, then normalised_gap.
        let change = lane.lane_change_time * ego_speed;
        let rate = (1.0 - lane.speed / ego_speed).abs();
        let u = lane.mu_t + ln32(lane.speed / lane.critical_gap);
        let d_max = distance - change;
        let s = self.slice(lane.sigma);
        if d_max < 0.0 {
            return Ok(Lookup32 {
                probability: 0.0,
                clamped_mu: false,
                clamped_sigma: false,
                clamped_d: false,
            });
        }
        let d = lane.critical_gap / (d_max * rate + lane.critical_gap);
        let d = if d > 1.0 { 1.0 } else { d };
        Ok(self.lookup_along(&s, u, d))
    }
}

/// `clamp(0, 1)` (constant bounds: no panic path is compiled in).
fn clamp01(p: f32) -> f32 {
    p.clamp(0.0, 1.0)
}
