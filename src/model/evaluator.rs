//! [`Evaluator`]: the std evaluator with per-lane profiles, FFT
//! convolutions and reusable buffers.

use super::normalise::LaneChangeGeometry;
use super::{
    Buffers, Clamped, DEFAULT_STEP, Evaluation, FftBuffers, InputError, Lane, Level,
    MAX_CURVE_POINTS, ModelError, check_distance, check_lanes, check_step, convolve_direct_into,
    convolve_fft_into, grid_points, recursion, two_lane,
};
use crate::format::TableView;
use crate::interp::Profile;
use crate::interp::{Interpolator, SigmaSlice};
use core::fmt;
use realfft::RealFftPlanner;
/// P(x) on the grid x_k = k·step, k = 0..len, for 2, 3, …, n lanes.
#[cfg(feature = "std")]
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// Grid step (m).
    pub step: f64,
    /// `by_lanes[j][k]`: P of reaching lane j + 2 within x_k.
    pub by_lanes: Vec<Vec<f64>>,
    /// Table coordinates that were clamped anywhere on the curve.
    pub clamped: Clamped,
}

#[cfg(feature = "std")]
impl Curve {
    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.by_lanes.first().map_or(0, Vec::len)
    }

    /// Whether the curve has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Distance of grid point k.
    pub fn distance(&self, k: usize) -> f64 {
        k as f64 * self.step
    }
}

/// Evaluates lane-change probabilities against one table. Holds FFT plans
/// and scratch buffers, so reuse one evaluator for many curves.
#[cfg(feature = "std")]
pub struct Evaluator<'a> {
    interp: Interpolator<'a>,
    planner: RealFftPlanner<f32>,
    fft: FftBuffers,
    /// The recursion's four curves, kept between calls (every element is
    /// written before it is read, so old contents do not matter).
    scratch: Vec<f64>,
}

#[cfg(feature = "std")]
impl fmt::Debug for Evaluator<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Evaluator").finish_non_exhaustive()
    }
}

/// Below this many grid points the convolution is summed directly.
#[cfg(feature = "std")]
pub(super) const DIRECT_MAX_POINTS: usize = 96;

/// The [`Evaluator`]'s level: per-lane profiles and FFT convolutions.
#[cfg(feature = "std")]
pub(super) struct FftLevel<'e, 'a> {
    pub(super) interp: &'e Interpolator<'a>,
    pub(super) planner: &'e mut RealFftPlanner<f32>,
    pub(super) fft: &'e mut FftBuffers,
    pub(super) profile: Option<Profile>,
}

#[cfg(feature = "std")]
impl Level for FftLevel<'_, '_> {
    type L = crate::interp::DefaultLnD;
    fn interp(&self) -> &Interpolator<'_> {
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
        self.profile = Some(pair_curve(self.interp, slice, geom, step, out, clamped));
    }
    fn pair_at(&self, _: &SigmaSlice, _: &LaneChangeGeometry, d: f64) -> f64 {
        self.profile.as_ref().expect("pair_curve ran first").at(d).0
    }
    /// The default's values, in two passes like [`pair_curve`]: the
    /// normalised gaps (NaN where f = 0), then f by [`Profile::at_each`].
    fn shifted_pair(
        &self,
        _: &SigmaSlice,
        geom: &LaneChangeGeometry,
        shift: f64,
        step: f64,
        out: &mut [f64],
    ) {
        let profile = self.profile.as_ref().expect("pair_curve ran first");
        let (g, c, r) = (geom.critical_gap, geom.change_distance, geom.relative_rate);
        for (k, o) in out.iter_mut().enumerate() {
            let remaining = f64::from(k as i32) - shift;
            let d_max = remaining * step - c;
            *o = if remaining < -1e-9 || d_max < 0.0 {
                f64::NAN
            } else {
                (g / (d_max * r + g)).min(1.0)
            };
        }
        // The points where f = 0 come first (d_max grows with k).
        let first = out.iter().position(|o| !o.is_nan()).unwrap_or(out.len());
        out[..first].fill(0.0);
        profile.at_each(&mut out[first..]);
    }
    fn convolve(&mut self, prev: &[f64], f: &[f64], out: &mut [f64]) {
        if prev.len() <= DIRECT_MAX_POINTS {
            convolve_direct_into(prev, f, out);
        } else {
            convolve_fft_into(self.planner, self.fft, prev, f, out);
        }
    }
}

#[cfg(feature = "std")]
impl<'a> Evaluator<'a> {
    /// An evaluator over `table`.
    pub fn new(table: &TableView<'a>) -> Evaluator<'a> {
        Evaluator {
            interp: Interpolator::new(table),
            planner: RealFftPlanner::new(),
            fft: FftBuffers::default(),
            scratch: Vec::new(),
        }
    }

    /// The same evaluator reading the table by `scheme` (the default is
    /// [`crate::interp::Scheme::Cubic`]).
    pub fn with_scheme(mut self, scheme: crate::interp::Scheme) -> Evaluator<'a> {
        self.interp = self.interp.with_scheme(scheme);
        self
    }

    /// One lane change: P that the ego at `ego_speed` gets into `lane`
    /// within `distance` metres (the same as the free [`two_lane`]).
    pub fn two_lane(
        &self,
        ego_speed: f64,
        lane: &Lane,
        distance: f64,
    ) -> Result<Evaluation, ModelError> {
        two_lane(&self.interp, ego_speed, lane, distance)
    }

    /// P that the ego, at `ego_speed` in its lane, reaches the last of
    /// `lanes` (in the order they are crossed) within `distance` metres.
    /// Several lanes use the recursion on a grid of about `DEFAULT_STEP`.
    pub fn probability(
        &mut self,
        ego_speed: f64,
        lanes: &[Lane],
        distance: f64,
    ) -> Result<Evaluation, ModelError> {
        check_lanes(lanes)?;
        check_distance(distance)?;
        if lanes.len() == 1 {
            return self.two_lane(ego_speed, &lanes[0], distance);
        }
        // Checked as a float before it becomes an integer (`as usize`
        // saturates): a distance of 1e20 m is too many points, not a wrap.
        let steps = (distance / DEFAULT_STEP).ceil();
        if steps.is_nan() || steps >= MAX_CURVE_POINTS as f64 {
            return Err(InputError::TooManyPoints(steps + 1.0).into());
        }
        let n = (steps as usize).max(1);
        let curve = self.curve(ego_speed, lanes, distance, distance / n as f64)?;
        let last = curve.by_lanes.last().expect("at least one lane");
        Ok(Evaluation {
            probability: last[last.len() - 1],
            clamped: curve.clamped,
        })
    }

    /// The curves P(x), x = 0, step, …, up to `max_distance`, for 2 to
    /// `lanes.len() + 1` lanes.
    pub fn curve(
        &mut self,
        ego_speed: f64,
        lanes: &[Lane],
        max_distance: f64,
        step: f64,
    ) -> Result<Curve, ModelError> {
        check_lanes(lanes)?;
        check_distance(max_distance)?;
        check_step(step)?;
        let points = grid_points(max_distance, step)?;
        if self.scratch.len() < 4 * points {
            self.scratch.resize(4 * points, 0.0);
        }
        let (pair, rest) = self.scratch[..4 * points].split_at_mut(points);
        let (continuous, rest) = rest.split_at_mut(points);
        let (next, prev) = rest.split_at_mut(points);
        let mut by_lanes: Vec<Vec<f64>> = Vec::with_capacity(lanes.len());
        let mut level = FftLevel {
            interp: &self.interp,
            planner: &mut self.planner,
            fft: &mut self.fft,
            profile: None,
        };
        let buffers = Buffers {
            pair,
            continuous,
            next,
            prev,
        };
        let clamped = recursion(&mut level, ego_speed, lanes, step, buffers, |f| {
            by_lanes.push(f.to_vec())
        })?;
        Ok(Curve {
            step,
            by_lanes,
            clamped,
        })
    }

    /// `F_n[k] = prev[0]·f[k] + Σ_{i=1..k} (prev[i] − prev[i−1]) · (f[k−i] + f[k−i+1]) / 2`
    /// for the continuous part `prev` of F_{n−1} and the two-lane curve `f`
    /// (equally long): by FFT for long curves, directly for short ones.
    pub fn convolve(&mut self, prev: &[f64], f: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; prev.len()];
        if prev.len() <= DIRECT_MAX_POINTS {
            convolve_direct_into(prev, f, &mut out);
        } else {
            convolve_fft_into(&mut self.planner, &mut self.fft, prev, f, &mut out);
        }
        out
    }

    /// [`Evaluator::convolve`] by FFT (any length; `prev` and `f` equally
    /// long), in `f32`: its round-off (about 1e-6 on curves of thousands of
    /// points) is far below the table's Monte Carlo error (2.5e-4).
    pub fn convolve_fft(&mut self, prev: &[f64], f: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; prev.len()];
        convolve_fft_into(&mut self.planner, &mut self.fft, prev, f, &mut out);
        out
    }
}

/// The two-lane curve f(k·step), k = 0..out.len(), from the lane's d profile:
/// the same values as [`pair_point`] at every k.
#[cfg(feature = "std")]
pub(super) fn pair_curve(
    interp: &Interpolator<'_>,
    slice: &SigmaSlice,
    geom: &LaneChangeGeometry,
    step: f64,
    out: &mut [f64],
    clamped: &mut Clamped,
) -> Profile {
    let profile = interp.profile_along(slice, geom.log_headway_to_gap);
    // d' = g / d_SR falls with distance; before the first point with
    // d_max >= 0 the lane change cannot finish and f = 0.
    let n = out.len();
    let mut first = ((geom.change_distance / step).floor().max(0.0) as usize).min(n);
    while first > 0 && geom.normalised_gap((first - 1) as f64 * step).is_some() {
        first -= 1;
    }
    while first < n && geom.normalised_gap(first as f64 * step).is_none() {
        first += 1;
    }
    out[..first].fill(0.0);
    // Two passes that pipeline (and vectorise): the gaps, then the profile.
    let (g, c, r) = (geom.critical_gap, geom.change_distance, geom.relative_rate);
    // (k as i32 as f64 is exact below 2^31 = MAX_CURVE_POINTS and converts in SIMD.)
    for (k, o) in out.iter_mut().enumerate().skip(first) {
        *o = (g / ((f64::from(k as i32) * step - c) * r + g)).min(1.0);
    }
    profile.at_each(&mut out[first..]);
    if first < n {
        let (hi, lo) = (
            geom.normalised_gap(first as f64 * step).unwrap_or(1.0),
            geom.normalised_gap((n - 1) as f64 * step).unwrap_or(1.0),
        );
        clamped.mu |= profile.clamped_mu(lo, hi);
        clamped.sigma |= profile.clamped_sigma();
        clamped.d |= profile.at(lo).1 || profile.at(hi).1;
    }
    profile
}
