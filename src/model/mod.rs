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

#[cfg(feature = "std")]
use crate::format::TableView;
#[cfg(feature = "std")]
use crate::interp::Profile;
use crate::interp::{Interpolator, LnD, SigmaSlice};
use core::fmt;
use normalise::LaneChangeGeometry;
#[cfg(feature = "std")]
use realfft::RealFftPlanner;
#[cfg(feature = "std")]
use realfft::num_complex::Complex;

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
        let bad = |e: InputError| Err(ModelError::BadInput(e));
        if !self.mu_t.is_finite() {
            return bad(InputError::MuT(self.mu_t));
        }
        if !self.sigma.is_finite() || self.sigma < 0.0 {
            return bad(InputError::Sigma(self.sigma));
        }
        if !self.critical_gap.is_finite() || self.critical_gap <= 0.0 {
            return bad(InputError::CriticalGap(self.critical_gap));
        }
        if !self.lane_change_time.is_finite() || self.lane_change_time < 0.0 {
            return bad(InputError::LaneChangeTime(self.lane_change_time));
        }
        Ok(())
    }
}

/// Inputs the model cannot evaluate.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// A speed, distance, headway parameter, gap or time is not physical.
    BadInput(InputError),
}

/// What is wrong with an input (no allocation, except [`InputError::NoSuchLane`]
/// which needs std).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum InputError {
    /// A speed that is not positive and finite.
    Speed {
        /// Which speed.
        what: &'static str,
        /// Its value (m/s).
        value: f64,
    },
    /// μ_t not finite.
    MuT(f64),
    /// σ negative or not finite.
    Sigma(f64),
    /// A critical gap that is not positive.
    CriticalGap(f64),
    /// A negative or non-finite lane-change time.
    LaneChangeTime(f64),
    /// A negative or non-finite distance.
    Distance(f64),
    /// No target lane.
    NoLanes,
    /// A curve step that is not positive.
    Step(f64),
    /// More grid points than [`MAX_CURVE_POINTS`].
    TooManyPoints(usize),
    /// Caller-provided scratch shorter than the curve needs.
    Scratch {
        /// Values needed.
        need: usize,
        /// Values given.
        got: usize,
    },
    /// A vehicle whose speed is not positive or whose position or time is
    /// not finite.
    Vehicle {
        /// Speed (m/s).
        speed: f64,
        /// Position (m).
        position: f64,
        /// Time (s).
        time: f64,
    },
    /// A position outside the road.
    OffRoad {
        /// The position (m).
        position: f64,
        /// The road's length (m).
        length: f64,
    },
    /// A lane the road does not have at a position.
    #[cfg(feature = "std")]
    NoSuchLane {
        /// The lane asked for (0 = rightmost).
        lane: u32,
        /// The position (m).
        position: f64,
        /// The link there.
        link: String,
        /// Its number of lanes.
        lanes: u32,
    },
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InputError::Speed { what, value } => write!(
                f,
                "{what} {value} m/s must be a positive finite number (a stopped lane has no headway model)"
            ),
            InputError::MuT(v) => write!(f, "mu_t {v} must be finite"),
            InputError::Sigma(v) => write!(f, "sigma {v} must be finite and >= 0"),
            InputError::CriticalGap(v) => write!(f, "critical gap {v} m must be positive"),
            InputError::LaneChangeTime(v) => write!(f, "lane-change time {v} s must be >= 0"),
            InputError::Distance(v) => write!(f, "distance {v} m must be finite and >= 0"),
            InputError::NoLanes => write!(f, "give at least one target lane"),
            InputError::Step(v) => write!(f, "step {v} m must be positive"),
            InputError::TooManyPoints(n) => write!(
                f,
                "{n} grid points exceed the limit {MAX_CURVE_POINTS}: the distance spans too many steps"
            ),
            InputError::Scratch { need, got } => write!(
                f,
                "the scratch buffer holds {got} values but this curve needs {need}; give a longer one or a larger step"
            ),
            InputError::Vehicle {
                speed,
                position,
                time,
            } => write!(
                f,
                "vehicle speed {speed} m/s must be positive, position {position} m and time {time} s finite"
            ),
            InputError::OffRoad { position, length } => write!(
                f,
                "position {position} m is not on the road (0 to {length:.1} m)"
            ),
            #[cfg(feature = "std")]
            InputError::NoSuchLane {
                lane,
                position,
                link,
                lanes,
            } => write!(
                f,
                "lane {lane} does not exist at {position} m: link {link} has lanes 0 (rightmost) to {}",
                lanes - 1
            ),
        }
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::BadInput(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for InputError {}

// No `source()`: the message already is the input error's, and a chain
// printer would repeat it.
impl core::error::Error for ModelError {}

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
pub fn scratch_len(distance: f64, step: f64) -> usize {
    4 * grid_points(distance, step)
}

fn grid_points(max_distance: f64, step: f64) -> usize {
    // Truncation is floor here: the ratio is positive.
    (max_distance / step * (1.0 + 1e-12)) as usize + 1
}

/// P that the ego reaches the last of `lanes` within `distance` metres, by
/// the several-lane recursion on a grid of `step` metres with direct
/// summation, in caller-provided `scratch` (at least
/// [`scratch_len`]`(distance, step)` values). No allocation; works without
/// std. With std, [`Evaluator::probability`] runs the same recursion with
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
    let n = grid_points(distance, step);
    if n > MAX_CURVE_POINTS {
        return Err(ModelError::BadInput(InputError::TooManyPoints(n)));
    }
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
trait Level {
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
fn shifted_pair_points<S: Level + ?Sized>(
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

struct Buffers<'s> {
    pair: &'s mut [f64],
    continuous: &'s mut [f64],
    next: &'s mut [f64],
    prev: &'s mut [f64],
}

/// `round(x)` for x >= 0 (half away from zero, as `f64::round`).
fn round_nonneg(x: f64) -> f64 {
    let t = x as u64 as f64;
    if x - t >= 0.5 { t + 1.0 } else { t }
}

/// The several-lane recursion (module docs): calls `emit` with F_n on the
/// grid for n = 2, 3, …, and returns the clamp flags.
fn recursion<S: Level>(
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
const DIRECT_MAX_POINTS: usize = 96;

/// The [`Evaluator`]'s level: per-lane profiles and FFT convolutions.
#[cfg(feature = "std")]
struct FftLevel<'e, 'a> {
    interp: &'e Interpolator<'a>,
    planner: &'e mut RealFftPlanner<f32>,
    fft: &'e mut FftBuffers,
    profile: Option<Profile>,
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
        check_step(step)?;
        let points = grid_points(max_distance, step);
        if points > MAX_CURVE_POINTS {
            return Err(ModelError::BadInput(InputError::TooManyPoints(points)));
        }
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

#[cfg(feature = "std")]
fn convolve_fft_into(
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
struct FftBuffers {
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
fn monotone_unit(curve: &mut [f64]) {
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

/// The direct O(n²) sum of [`Evaluator::convolve`]: the reference for the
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

#[inline]
fn pair_point<L: LnD>(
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

/// The two-lane curve f(k·step), k = 0..out.len(), from the lane's d profile:
/// the same values as [`pair_point`] at every k.
#[cfg(feature = "std")]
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

fn check_distance(d: f64) -> Result<(), ModelError> {
    if !d.is_finite() || d < 0.0 {
        return Err(ModelError::BadInput(InputError::Distance(d)));
    }
    Ok(())
}

fn check_step(step: f64) -> Result<(), ModelError> {
    if !step.is_finite() || step <= 0.0 {
        return Err(ModelError::BadInput(InputError::Step(step)));
    }
    Ok(())
}

fn check_lanes(lanes: &[Lane]) -> Result<(), ModelError> {
    if lanes.is_empty() {
        return Err(ModelError::BadInput(InputError::NoLanes));
    }
    lanes.iter().try_for_each(Lane::validate)
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    /// The block-wise running maximum equals the plain one: curves that
    /// dip, leave [0, 1], hold NaN, or are already monotone.
    #[test]
    fn monotone_unit_equals_the_plain_running_maximum() {
        let plain = |c: &mut [f64]| {
            let mut run = 0.0f64;
            for v in c.iter_mut() {
                run = run.max(v.clamp(0.0, 1.0));
                *v = run;
            }
        };
        let mut cases: Vec<Vec<f64>> = vec![
            (0..1000).map(|k| (k as f64 / 999.0).powf(0.7)).collect(),
            (0..1000)
                .map(|k| k as f64 / 999.0 + 1e-4 * ((k as f64) * 0.3).sin())
                .collect(),
            (0..1000).map(|k| 1.2 * k as f64 / 999.0 - 0.1).collect(),
            (0..130)
                .map(|k| if k == 70 { f64::NAN } else { k as f64 / 200.0 })
                .collect(),
            vec![0.5, 0.4, 0.6],
            vec![],
        ];
        cases.push((0..1000).map(|k| 1.0 - k as f64 / 999.0).collect());
        for c in cases {
            let (mut a, mut b) = (c.clone(), c.clone());
            monotone_unit(&mut a);
            plain(&mut b);
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{c:?}"
            );
        }
    }

    /// The vectorised shifted curve of the FFT level gives the point-by-point
    /// values bit for bit, on and off the grid, before and after the change
    /// distance.
    #[test]
    fn the_vectorised_shifted_pair_equals_the_point_by_point_one() {
        let table = crate::format::shipped_table();
        let view = table.view();
        let interp = Interpolator::new(&view);
        let mut planner = RealFftPlanner::new();
        let mut fft = FftBuffers::default();
        let mut level = FftLevel {
            interp: &interp,
            planner: &mut planner,
            fft: &mut fft,
            profile: None,
        };
        let mut clamped = Clamped::default();
        for (lane, step) in [
            (Lane::with_defaults(32.0, 1.1, 0.6), 1.0),
            (Lane::with_defaults(25.0, 0.4, 0.9), 0.37),
        ] {
            let geom = LaneChangeGeometry::new(34.0, &lane).unwrap();
            let slice = level.slice(lane.sigma);
            let mut pair = vec![0.0; 3001];
            level.pair_curve(&slice, &geom, step, &mut pair, &mut clamped);
            for shift in [0.0, 0.3, 17.5, 123.456_789, 2999.9, 4000.0] {
                let (mut fast, mut slow) = (vec![1.0; 3001], vec![2.0; 3001]);
                level.shifted_pair(&slice, &geom, shift, step, &mut fast);
                shifted_pair_points(&level, &slice, &geom, shift, step, &mut slow);
                let same = fast
                    .iter()
                    .zip(&slow)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "shift {shift}, step {step}");
                assert!(fast.iter().any(|&v| v > 0.0) || shift >= 2999.0);
            }
        }
    }
}
