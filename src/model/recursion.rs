//! The two-lane point and the several-lane recursion (module docs), with
//! direct sums: no allocation, no std.

use super::normalise::LaneChangeGeometry;
use super::{InputError, Lane, MAX_CURVE_POINTS, ModelError, convolve_direct_into, monotone_unit};
use crate::interp::{Interpolator, LnD, SigmaSlice};
/// Which table coordinates had to be clamped during an evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clamped {
    /// μ' left the table (search distance very long or very short).
    pub mu: bool,
    /// σ left the table.
    pub sigma: bool,
    /// d' left the table's d axis.
    pub d: bool,
}

impl Clamped {
    /// Whether anything was clamped.
    pub fn any(&self) -> bool {
        self.mu || self.sigma || self.d
    }

    fn merge(&mut self, l: &crate::interp::Lookup) {
        self.mu |= l.clamped_mu;
        self.sigma |= l.clamped_sigma;
        self.d |= l.clamped_d;
    }
}

/// A probability and what was clamped to get it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// Probability of reaching the last lane within the distance.
    pub probability: f64,
    /// Table coordinates that were clamped.
    pub clamped: Clamped,
}

/// One lane change: P that the ego at `ego_speed` gets into `lane` within
/// `distance` metres. No allocation; works without std.
pub fn two_lane<L: LnD>(
    interp: &Interpolator<'_, L>,
    ego_speed: f64,
    lane: &Lane,
    distance: f64,
) -> Result<Evaluation, ModelError> {
    check_distance(distance)?;
    let geom = LaneChangeGeometry::new(ego_speed, lane)?;
    let slice = interp.slice(lane.sigma);
    let mut clamped = Clamped::default();
    let probability = pair_point(interp, &slice, &geom, distance, &mut clamped);
    Ok(Evaluation {
        probability,
        clamped,
    })
}

/// Scratch values [`several_lanes`] needs for `distance` at grid `step`.
/// [`InputError::TooManyPoints`] when the curve would exceed
/// [`MAX_CURVE_POINTS`].
pub fn scratch_len(distance: f64, step: f64) -> Result<usize, InputError> {
    Ok(4 * grid_points(distance, step)?)
}

/// The number of grid points 0, step, …, up to `max_distance`, or
/// [`InputError::TooManyPoints`] when it exceeds [`MAX_CURVE_POINTS`]. The
/// ratio is compared as a float before it becomes an integer: `as usize`
/// saturates, and the `+ 1` would then wrap to 0 and pass the check.
pub(super) fn grid_points(max_distance: f64, step: f64) -> Result<usize, InputError> {
    let intervals = max_distance / step * (1.0 + 1e-12);
    if intervals.is_nan() || intervals >= MAX_CURVE_POINTS as f64 {
        return Err(InputError::TooManyPoints(intervals + 1.0));
    }
    // Truncation is floor here: the ratio is positive and in range.
    Ok(intervals as usize + 1)
}

/// P that the ego reaches the last of `lanes` within `distance` metres, by
/// the several-lane recursion on a grid of `step` metres with direct
/// summation, in caller-provided `scratch` (at least
/// [`scratch_len`]`(distance, step)` values). No allocation; works without
/// std. With std, [`Evaluator::probability`](crate::model::Evaluator::probability) runs the same recursion with
/// FFT convolutions.
pub fn several_lanes<L: LnD>(
    interp: &Interpolator<'_, L>,
    ego_speed: f64,
    lanes: &[Lane],
    distance: f64,
    step: f64,
    scratch: &mut [f64],
) -> Result<Evaluation, ModelError> {
    check_lanes(lanes)?;
    check_distance(distance)?;
    check_step(step)?;
    let n = grid_points(distance, step)?;
    if scratch.len() < 4 * n {
        return Err(ModelError::BadInput(InputError::Scratch {
            need: 4 * n,
            got: scratch.len(),
        }));
    }
    let (pair, rest) = scratch[..4 * n].split_at_mut(n);
    let (continuous, rest) = rest.split_at_mut(n);
    let (next, prev) = rest.split_at_mut(n);
    let mut level = DirectLevel { interp };
    let buffers = Buffers {
        pair,
        continuous,
        next,
        prev,
    };
    let mut last = 0.0;
    let clamped = recursion(&mut level, ego_speed, lanes, step, buffers, |f| {
        last = f[f.len() - 1]
    })?;
    Ok(Evaluation {
        probability: last,
        clamped,
    })
}

/// How one level of the recursion gets its two-lane curve, single values of
/// it, and the convolution: the direct way (no_std), or with a profile and
/// FFT ([`Evaluator`]).
pub(super) trait Level {
    /// ln d storage of the interpolator.
    type L: LnD;
    /// The table's interpolator.
    fn interp(&self) -> &Interpolator<'_, Self::L>;
    fn slice(&self, sigma: f64) -> SigmaSlice {
        self.interp().slice(sigma)
    }
    /// f(distance) with clamp flags.
    fn point(
        &self,
        slice: &SigmaSlice,
        geom: &LaneChangeGeometry,
        distance: f64,
        clamped: &mut Clamped,
    ) -> f64 {
        pair_point(self.interp(), slice, geom, distance, clamped)
    }
    /// out[k] = f(k·step).
    fn pair_curve(
        &mut self,
        slice: &SigmaSlice,
        geom: &LaneChangeGeometry,
        step: f64,
        out: &mut [f64],
        clamped: &mut Clamped,
    );
    /// f at normalised gap `d` (of the lane whose curve was made last).
    fn pair_at(&self, slice: &SigmaSlice, geom: &LaneChangeGeometry, d: f64) -> f64;
    /// out[k] = f((k − shift)·step) where k − shift >= −1e-9 and the lane
    /// change can finish, else 0 (the lane whose curve was made last).
    fn shifted_pair(
        &self,
        slice: &SigmaSlice,
        geom: &LaneChangeGeometry,
        shift: f64,
        step: f64,
        out: &mut [f64],
    ) {
        shifted_pair_points(self, slice, geom, shift, step, out);
    }
    /// out = the convolution of [`convolve_direct`].
    fn convolve(&mut self, prev: &[f64], f: &[f64], out: &mut [f64]);
}

/// [`Level::shifted_pair`] point by point with [`Level::pair_at`].
pub(super) fn shifted_pair_points<S: Level + ?Sized>(
    level: &S,
    slice: &SigmaSlice,
    geom: &LaneChangeGeometry,
    shift: f64,
    step: f64,
    out: &mut [f64],
) {
    for (k, o) in out.iter_mut().enumerate() {
        let remaining = k as f64 - shift;
        *o = if remaining < -1e-9 {
            0.0
        } else {
            geom.normalised_gap(remaining * step)
                .map_or(0.0, |d| level.pair_at(slice, geom, d))
        };
    }
}

struct DirectLevel<'i, 'a, L: LnD> {
    interp: &'i Interpolator<'a, L>,
}

impl<L: LnD> Level for DirectLevel<'_, '_, L> {
    type L = L;
    fn interp(&self) -> &Interpolator<'_, L> {
        self.interp
    }
    fn pair_curve(
        &mut self,
        slice: &SigmaSlice,
        geom: &LaneChangeGeometry,
        step: f64,
        out: &mut [f64],
        clamped: &mut Clamped,
    ) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = pair_point(self.interp, slice, geom, k as f64 * step, clamped);
        }
    }
    fn pair_at(&self, slice: &SigmaSlice, geom: &LaneChangeGeometry, d: f64) -> f64 {
        self.interp
            .lookup_along(slice, geom.log_headway_to_gap, d)
            .probability
    }
    fn convolve(&mut self, prev: &[f64], f: &[f64], out: &mut [f64]) {
        convolve_direct_into(prev, f, out);
    }
}

pub(super) struct Buffers<'s> {
    pub(super) pair: &'s mut [f64],
    pub(super) continuous: &'s mut [f64],
    pub(super) next: &'s mut [f64],
    pub(super) prev: &'s mut [f64],
}

/// `round(x)` for x >= 0 (half away from zero, as `f64::round`).
pub(super) fn round_nonneg(x: f64) -> f64 {
    // 2^52 and above every f64 is a whole number (and `as u64` would
    // saturate from 2^64).
    if x >= 4_503_599_627_370_496.0 {
        return x;
    }
    let t = x as u64 as f64;
    if x - t >= 0.5 { t + 1.0 } else { t }
}

/// The several-lane recursion (module docs): calls `emit` with F_n on the
/// grid for n = 2, 3, …, and returns the clamp flags.
pub(super) fn recursion<S: Level>(
    level: &mut S,
    ego_speed: f64,
    lanes: &[Lane],
    step: f64,
    b: Buffers<'_>,
    mut emit: impl FnMut(&[f64]),
) -> Result<Clamped, ModelError> {
    let mut clamped = Clamped::default();
    let mut speed = ego_speed;
    // F_n = atom_mass · 1[x >= atom_at] + a continuous part: the atom is
    // the chance that every lane change so far found its gap at once.
    let (mut atom_at, mut atom_mass) = (0.0f64, 0.0f64);
    for (n, lane) in lanes.iter().enumerate() {
        let geom = LaneChangeGeometry::new(speed, lane)?;
        let slice = level.slice(lane.sigma);
        level.pair_curve(&slice, &geom, step, b.pair, &mut clamped);
        // The true f is non-decreasing in distance; interpolating the
        // table between its grid points can dip by ~1e-4 where the curve
        // is flat. Project onto non-decreasing curves (a running max).
        monotone_unit(b.pair);
        // f jumps at the lane-change distance c by the chance that the
        // current gap is already long enough.
        let c = geom.change_distance;
        let jump = level.point(&slice, &geom, c, &mut clamped);
        if n == 0 {
            (atom_at, atom_mass) = (c, jump);
            b.next.copy_from_slice(b.pair);
        } else {
            level.convolve(b.continuous, b.pair, b.next);
            // The atom of F_{n-1} meets f at the exact remaining distance.
            let shift = atom_at / step;
            let whole = round_nonneg(shift);
            if (shift - whole).abs() < 1e-9 {
                for (v, &fk) in b.next.iter_mut().skip(whole as usize).zip(b.pair.iter()) {
                    *v += atom_mass * fk;
                }
            } else {
                // `continuous` is free until it is remade below.
                level.shifted_pair(&slice, &geom, shift, step, b.continuous);
                for (v, &fk) in b.next.iter_mut().zip(b.continuous.iter()) {
                    *v += atom_mass * fk;
                }
            }
            (atom_at, atom_mass) = (atom_at + c, atom_mass * jump);
            monotone_unit(b.next);
            // Reaching one more lane is never likelier (F_n <= F_{n-1}
            // exactly); keep the f32 round-off of the FFT from saying so.
            for (v, &p) in b.next.iter_mut().zip(b.prev.iter()) {
                *v = v.min(p);
            }
        }
        // The atom sits from the first k with k·step >= atom_at (less a
        // rounding margin) on: a prefix without it, a suffix with it.
        let from = (0..b.next.len())
            .position(|k| k as f64 * step >= atom_at - 1e-9 * step)
            .unwrap_or(b.next.len());
        for (g, &v) in b.continuous[..from].iter_mut().zip(&b.next[..from]) {
            *g = (v - 0.0).max(0.0);
        }
        for (g, &v) in b.continuous[from..].iter_mut().zip(&b.next[from..]) {
            *g = (v - atom_mass).max(0.0);
        }
        emit(b.next);
        b.prev.copy_from_slice(b.next);
        speed = lane.speed;
    }
    Ok(clamped)
}

#[inline]
pub(super) fn pair_point<L: LnD>(
    interp: &Interpolator<'_, L>,
    slice: &SigmaSlice,
    geom: &LaneChangeGeometry,
    distance: f64,
    clamped: &mut Clamped,
) -> f64 {
    match geom.normalised_gap(distance) {
        None => 0.0,
        Some(d) => {
            let l = interp.lookup_along(slice, geom.log_headway_to_gap, d);
            clamped.merge(&l);
            l.probability
        }
    }
}

pub(super) fn check_distance(d: f64) -> Result<(), ModelError> {
    if !d.is_finite() || d < 0.0 {
        return Err(ModelError::BadInput(InputError::Distance(d)));
    }
    Ok(())
}

pub(super) fn check_step(step: f64) -> Result<(), ModelError> {
    if !step.is_finite() || step <= 0.0 {
        return Err(ModelError::BadInput(InputError::Step(step)));
    }
    Ok(())
}

pub(super) fn check_lanes(lanes: &[Lane]) -> Result<(), ModelError> {
    if lanes.is_empty() {
        return Err(ModelError::BadInput(InputError::NoLanes));
    }
    lanes.iter().try_for_each(Lane::validate)
}
