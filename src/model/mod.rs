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
//! With lanes 1 (the ego's) to n, Eq. 1 of the lane-drop paper is the law of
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
//! at small σ where it belongs. By default the rows are read with limited
//! cubic pieces in μ and σ ([`crate::interp::Scheme::Cubic`]);
//! [`Evaluator::with_scheme`] selects trilinear rows.
//!
//! The module follows the computation: [`lane`](Lane) (a target lane and
//! its critical gap), [`normalise`] (physical → normalised), the recursion
//! with direct sums ([`two_lane`], [`several_lanes`]; no std), the
//! convolutions, the std [`Evaluator`], and the errors ([`ModelError`]).
//!
//! Curves are exactly non-decreasing in distance: each two-lane curve is
//! projected onto non-decreasing functions (a running maximum) before it
//! enters the recursion, which removes dips of the order of the table's
//! interpolation error (~1e-4). Point queries of one lane change
//! ([`Evaluator::two_lane`]) interpolate the table directly.

pub mod normalise;

mod convolution;
mod error;
#[cfg(feature = "std")]
mod evaluator;
mod lane;
mod recursion;

pub use convolution::*;
pub use error::*;
#[cfg(feature = "std")]
pub use evaluator::*;
pub use lane::*;
pub use recursion::*;

/// The lane-drop paper's default (IJTST 2020): critical gap g = δ·v + s₀ with δ = 1.6 s …
pub const DEFAULT_DELTA: f64 = 1.6;
/// … and s₀ = 1 m.
pub const DEFAULT_S0: f64 = 1.0;
/// The lane-drop paper's default lane-change time t = 3 s.
pub const DEFAULT_LANE_CHANGE_TIME: f64 = 3.0;
/// Default grid step of curves and of the several-lane recursion (m).
pub const DEFAULT_STEP: f64 = 1.0;
/// Most grid points of one curve.
pub const MAX_CURVE_POINTS: usize = 1 << 22;

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::normalise::LaneChangeGeometry;
    use super::*;
    use crate::interp::Interpolator;
    use realfft::RealFftPlanner;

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
