//! The lane-change success probability, from physical inputs (Mehr &
//! Eskandarian, IEEE T-ITS 2021).
//!
//! * [`normalise`] maps one lane change onto the normalised table.
//! * [`Evaluator::probability`] gives P of reaching the last of a list of
//!   lanes within a distance; [`Evaluator::curve`] gives the whole curve
//!   P(x), x ∈ [0, d], for every number of lanes.
//!
//! # Several lane changes
//!
//! With lanes 1 (the ego's) to n, Eq. 1 of the seed paper is the law of
//! total probability over the distance x at which the ego arrives in lane
//! n − 1; from there it travels at v_{n−1} and searches lane n:
//!
//! f_n(d) = ∫₀^d f₂(d − x; lane n−1 → n) · d/dx f_{n−1}(x) dx.
//!
//! On a uniform grid of step Δ the arrival mass of each interval
//! (x_{i−1}, x_i] meets the average of f₂ at the two ends of the remaining
//! distance (a Riemann–Stieltjes sum, exact for the atoms that lane changes
//! finishing on a grid point produce). The sums are a discrete convolution,
//! evaluated by FFT (realfft) for long curves and directly for short ones.
//!
//! The table is read along lines of constant headway/gap ratio
//! ([`crate::interp::Interpolator::lookup_along`]), which is what a longer
//! search distance leaves unchanged; this keeps the near-step of the table
//! at small σ where it belongs.
//!
//! Curves are exactly non-decreasing in distance: each two-lane curve is
//! projected onto non-decreasing functions (a running maximum) before it
//! enters the recursion, which removes dips of the order of the table's
//! interpolation error (~1e-4). Point queries of one lane change
//! ([`Evaluator::two_lane`]) interpolate the table directly.

pub mod normalise;

use crate::format::TableView;
use crate::interp::{Interpolator, Profile, SigmaSlice};
use normalise::LaneChangeGeometry;
use realfft::RealFftPlanner;
use realfft::num_complex::Complex;
use std::fmt;

/// Seed paper default: critical gap g = δ·v + s₀ with δ = 1.6 s …
pub const DEFAULT_DELTA: f64 = 1.6;
/// … and s₀ = 1 m.
pub const DEFAULT_S0: f64 = 1.0;
/// Seed paper default lane-change time t = 3 s.
pub const DEFAULT_LANE_CHANGE_TIME: f64 = 3.0;
/// Default grid step of curves and of the several-lane recursion (m).
pub const DEFAULT_STEP: f64 = 1.0;
/// Most grid points of one curve.
pub const MAX_CURVE_POINTS: usize = 1 << 22;

/// A target lane: its traffic and the lane change into it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lane {
    /// Mean speed of the lane v (m/s).
    pub speed: f64,
    /// μ_t of ln(time headway in s).
    pub mu_t: f64,
    /// σ of ln(time headway).
    pub sigma: f64,
    /// Critical gap g (m) for entering this lane.
    pub critical_gap: f64,
    /// Lane-change time t (s) for entering this lane.
    pub lane_change_time: f64,
}

/// How the critical gap follows from the lane speed: g = δ·v + s₀ + extra.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GapRule {
    /// δ (s).
    pub delta: f64,
    /// s₀ (m).
    pub s0: f64,
    /// A further constant (m), e.g. a vehicle length.
    pub extra: f64,
}

impl Default for GapRule {
    fn default() -> GapRule {
        GapRule {
            delta: DEFAULT_DELTA,
            s0: DEFAULT_S0,
            extra: 0.0,
        }
    }
}

impl GapRule {
    /// The critical gap at lane speed `v`.
    pub fn gap(&self, v: f64) -> f64 {
        self.delta * v + self.s0 + self.extra
    }
}

impl Lane {
    /// A lane with the critical gap from `rule` and lane-change time `t`.
    pub fn new(speed: f64, mu_t: f64, sigma: f64, rule: GapRule, lane_change_time: f64) -> Lane {
        Lane {
            speed,
            mu_t,
            sigma,
            critical_gap: rule.gap(speed),
            lane_change_time,
        }
    }

    /// A lane with the seed paper's defaults: g = 1.6 s · v + 1 m, t = 3 s.
    pub fn with_defaults(speed: f64, mu_t: f64, sigma: f64) -> Lane {
        Lane::new(
            speed,
            mu_t,
            sigma,
            GapRule::default(),
            DEFAULT_LANE_CHANGE_TIME,
        )
    }

    /// Checks that every field is physical.
    pub fn validate(&self) -> Result<(), ModelError> {
        normalise::check_speed("lane speed", self.speed)?;
        let bad = |s: String| Err(ModelError::BadInput(s));
        if !self.mu_t.is_finite() {
            return bad(format!("mu_t {} must be finite", self.mu_t));
        }
        if !self.sigma.is_finite() || self.sigma < 0.0 {
            return bad(format!("sigma {} must be finite and >= 0", self.sigma));
        }
        if !self.critical_gap.is_finite() || self.critical_gap <= 0.0 {
            return bad(format!(
                "critical gap {} m must be positive",
                self.critical_gap
            ));
        }
        if !self.lane_change_time.is_finite() || self.lane_change_time < 0.0 {
            return bad(format!(
                "lane-change time {} s must be >= 0",
                self.lane_change_time
            ));
        }
        Ok(())
    }
}

/// Inputs the model cannot evaluate.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// A speed, distance, headway parameter, gap or time is not physical.
    BadInput(String),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::BadInput(s) => write!(f, "{s}"),
        }
    }
}

impl std::error::Error for ModelError {}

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

/// P(x) on the grid x_k = k·step, k = 0..len, for 2, 3, …, n lanes.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// Grid step (m).
    pub step: f64,
    /// `by_lanes[j][k]`: P of reaching lane j + 2 within x_k.
    pub by_lanes: Vec<Vec<f64>>,
    /// Table coordinates that were clamped anywhere on the curve.
    pub clamped: Clamped,
}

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
pub struct Evaluator<'a> {
    interp: Interpolator<'a>,
    planner: RealFftPlanner<f32>,
    fft: FftBuffers,
}

impl fmt::Debug for Evaluator<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Evaluator").finish_non_exhaustive()
    }
}

/// Below this many grid points the convolution is summed directly.
const DIRECT_MAX_POINTS: usize = 96;

impl<'a> Evaluator<'a> {
    /// An evaluator over `table`.
    pub fn new(table: &TableView<'a>) -> Evaluator<'a> {
        Evaluator {
            interp: Interpolator::new(table),
            planner: RealFftPlanner::new(),
            fft: FftBuffers::default(),
        }
    }

    /// One lane change: P that the ego at `ego_speed` gets into `lane`
    /// within `distance` metres.
    pub fn two_lane(
        &self,
        ego_speed: f64,
        lane: &Lane,
        distance: f64,
    ) -> Result<Evaluation, ModelError> {
        check_distance(distance)?;
        let geom = LaneChangeGeometry::new(ego_speed, lane)?;
        let slice = self.interp.slice(lane.sigma);
        let mut clamped = Clamped::default();
        let probability = pair_point(&self.interp, &slice, &geom, distance, &mut clamped);
        Ok(Evaluation {
            probability,
            clamped,
        })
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
        let n = ((distance / DEFAULT_STEP).ceil() as usize).max(1);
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
        if !step.is_finite() || step <= 0.0 {
            return Err(ModelError::BadInput(format!(
                "step {step} m must be positive"
            )));
        }
        let points = (max_distance / step * (1.0 + 1e-12)).floor() as usize + 1;
        if points > MAX_CURVE_POINTS {
            return Err(ModelError::BadInput(format!(
                "{points} grid points exceed the limit {MAX_CURVE_POINTS}; use a larger step"
            )));
        }
        let mut clamped = Clamped::default();
        let mut by_lanes: Vec<Vec<f64>> = Vec::with_capacity(lanes.len());
        let mut speed = ego_speed;
        let mut pair = vec![0.0; points];
        // F_n = atom_mass · 1[x >= atom_at] + a continuous part: the atom is
        // the chance that every lane change so far found its gap at once.
        let (mut atom_at, mut atom_mass) = (0.0f64, 0.0f64);
        let mut continuous = vec![0.0; points];
        for lane in lanes {
            let geom = LaneChangeGeometry::new(speed, lane)?;
            let slice = self.interp.slice(lane.sigma);
            let profile = pair_curve(&self.interp, &slice, &geom, step, &mut pair, &mut clamped);
            // The true f is non-decreasing in distance; interpolating the
            // table between its grid points can dip by ~1e-4 where the curve
            // is flat. Project onto non-decreasing curves (a running max).
            monotone_unit(&mut pair);
            // f jumps at the lane-change distance c by the chance that the
            // current gap is already long enough.
            let c = geom.change_distance;
            let jump = pair_point(&self.interp, &slice, &geom, c, &mut clamped);
            let next = match by_lanes.last() {
                None => {
                    (atom_at, atom_mass) = (c, jump);
                    pair.clone()
                }
                Some(prev) => {
                    let mut f = self.convolve(&continuous, &pair);
                    // The atom of F_{n-1} meets f at the exact remaining distance.
                    let shift = atom_at / step;
                    let whole = shift.round();
                    for (k, v) in f.iter_mut().enumerate() {
                        let remaining = k as f64 - shift;
                        if remaining < -1e-9 {
                            continue;
                        }
                        let fk = if (shift - whole).abs() < 1e-9 {
                            pair[k - whole as usize]
                        } else {
                            geom.normalised_gap(remaining * step)
                                .map_or(0.0, |d| profile.at(d).0)
                        };
                        *v += atom_mass * fk;
                    }
                    (atom_at, atom_mass) = (atom_at + c, atom_mass * jump);
                    monotone_unit(&mut f);
                    // Reaching one more lane is never likelier (F_n <= F_{n-1}
                    // exactly); keep the f32 round-off of the FFT from saying so.
                    for (v, &p) in f.iter_mut().zip(prev) {
                        *v = v.min(p);
                    }
                    f
                }
            };
            for (k, (g, &v)) in continuous.iter_mut().zip(&next).enumerate() {
                let atom = if k as f64 * step >= atom_at - 1e-9 * step {
                    atom_mass
                } else {
                    0.0
                };
                *g = (v - atom).max(0.0);
            }
            by_lanes.push(next);
            speed = lane.speed;
        }
        Ok(Curve {
            step,
            by_lanes,
            clamped,
        })
    }

    /// F_n[k] = prev[0]·f[k] + Σ_{i=1..k} (prev[i] − prev[i−1]) · (f[k−i] + f[k−i+1]) / 2
    /// for the continuous part `prev` of F_{n−1} and the two-lane curve `f`
    /// (equally long): by FFT for long curves, directly for short ones.
    pub fn convolve(&mut self, prev: &[f64], f: &[f64]) -> Vec<f64> {
        if prev.len() <= DIRECT_MAX_POINTS {
            convolve_direct(prev, f)
        } else {
            self.convolve_fft(prev, f)
        }
    }

    /// [`Evaluator::convolve`] by FFT (any length; `prev` and `f` equally
    /// long), in `f32`: its round-off (about 1e-6 on curves of thousands of
    /// points) is far below the table's Monte Carlo error (2.5e-4).
    pub fn convolve_fft(&mut self, prev: &[f64], f: &[f64]) -> Vec<f64> {
        let n = prev.len();
        let size = (2 * n).next_power_of_two();
        let forward = self.planner.plan_fft_forward(size);
        let inverse = self.planner.plan_fft_inverse(size);
        let fft = &mut self.fft;
        fft.a.clear();
        fft.a.resize(size, 0.0);
        fft.b.clear();
        fft.b.resize(size, 0.0);
        for i in 1..n {
            fft.a[i] = (prev[i] - prev[i - 1]) as f32;
        }
        for m in 0..n - 1 {
            fft.b[m] = (0.5 * (f[m] + f[m + 1])) as f32;
        }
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
        (0..n)
            .map(|k| prev[0] * f[k] + f64::from(fft.a[k]))
            .collect()
    }
}

/// Buffers of the FFT convolution, kept between calls.
#[derive(Default)]
struct FftBuffers {
    a: Vec<f32>,
    b: Vec<f32>,
    fa: Vec<Complex<f32>>,
    fb: Vec<Complex<f32>>,
    scratch: Vec<Complex<f32>>,
}

/// Clamps to [0, 1] and makes the curve non-decreasing: the exact sums are,
/// and FFT round-off (about 1e-16) must not make them otherwise.
fn monotone_unit(curve: &mut [f64]) {
    let mut run = 0.0f64;
    for v in curve.iter_mut() {
        run = run.max(v.clamp(0.0, 1.0));
        *v = run;
    }
}

/// The direct O(n²) sum of [`Evaluator::convolve`]: the reference for the
/// FFT path and the method for short curves.
pub fn convolve_direct(prev: &[f64], f: &[f64]) -> Vec<f64> {
    let n = prev.len();
    (0..n)
        .map(|k| {
            let mut s = prev[0] * f[k];
            for i in 1..=k {
                s += (prev[i] - prev[i - 1]) * 0.5 * (f[k - i] + f[k - i + 1]);
            }
            s
        })
        .collect()
}

#[inline]
fn pair_point(
    interp: &Interpolator<'_>,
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

/// The two-lane curve f(k·step), k = 0..out.len(), from the lane's d profile:
/// the same values as [`pair_point`] at every k.
fn pair_curve(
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
    for o in out[first..].iter_mut() {
        *o = profile.at(*o).0;
    }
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

fn check_distance(d: f64) -> Result<(), ModelError> {
    if !d.is_finite() || d < 0.0 {
        return Err(ModelError::BadInput(format!(
            "distance {d} m must be finite and >= 0"
        )));
    }
    Ok(())
}

fn check_lanes(lanes: &[Lane]) -> Result<(), ModelError> {
    if lanes.is_empty() {
        return Err(ModelError::BadInput("give at least one target lane".into()));
    }
    lanes.iter().try_for_each(Lane::validate)
}
