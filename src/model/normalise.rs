//! Physical → normalised: one lane change as a point (μ', σ, d') of the
//! normalised table (Mehr & Eskandarian 2021).
//!
//! * Distance headways in the target lane are lognormal(μ, σ) with
//!   μ = μ_t + ln v₂ (time headways lognormal(μ_t, σ), vehicles at v₂).
//! * Of the distance `d` to the goal, `d_max = d − t·v₁` is left once the
//!   lane-change time is set aside; P = 0 when it is negative.
//! * While the ego covers `d_max` at v₁, the target lane slides past by the
//!   relative distance `d_R = d_max·|1 − v₂/v₁|`.
//! * A gap of at least `g` must open somewhere in the search distance
//!   `d_SR = d_R + g`; scaled to a unit window this is
//!   μ' = μ − ln d_SR and d' = g / d_SR.

use super::{InputError, Lane, ModelError};
use crate::math::ln64;

/// A lane change as a point of the normalised table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalised {
    /// μ' = μ − ln d_SR.
    pub mu: f64,
    /// σ of the headway.
    pub sigma: f64,
    /// d' = g / d_SR, in (0, 1].
    pub d: f64,
    /// The search distance d_SR in metres.
    pub search_distance: f64,
}

/// The constants of one lane change (ego at `ego_speed` into `lane`) that do
/// not depend on the distance, so that a curve evaluates cheaply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneChangeGeometry {
    /// μ_t of the target lane's time headway.
    pub mu_t: f64,
    /// Target lane speed v₂ (m/s); μ = μ_t + ln v₂.
    pub speed: f64,
    /// σ of the headway.
    pub sigma: f64,
    /// Critical gap g (m).
    pub critical_gap: f64,
    /// Distance spent changing lanes, t·v₁ (m).
    pub change_distance: f64,
    /// |1 − v₂/v₁|: relative distance per metre travelled.
    pub relative_rate: f64,
    /// u = μ' − ln d' = μ_t + ln v₂ − ln g: the log-ratio of the median
    /// headway to the critical gap, the same at every distance.
    pub log_headway_to_gap: f64,
}

impl LaneChangeGeometry {
    /// Validates the inputs and precomputes the constants.
    pub fn new(ego_speed: f64, lane: &Lane) -> Result<LaneChangeGeometry, ModelError> {
        check_speed("ego speed", ego_speed)?;
        lane.validate()?;
        Ok(LaneChangeGeometry {
            mu_t: lane.mu_t,
            speed: lane.speed,
            sigma: lane.sigma,
            critical_gap: lane.critical_gap,
            change_distance: lane.lane_change_time * ego_speed,
            relative_rate: (1.0 - lane.speed / ego_speed).abs(),
            log_headway_to_gap: lane.mu_t + ln64(lane.speed / lane.critical_gap),
        })
    }

    /// d' = g / d_SR for a goal `distance` metres ahead, or `None` when the
    /// lane change cannot finish in time. With [`Self::log_headway_to_gap`]
    /// this fixes the normalised point (μ' = u + ln d').
    #[inline]
    pub fn normalised_gap(&self, distance: f64) -> Option<f64> {
        let d_max = distance - self.change_distance;
        if d_max < 0.0 {
            return None;
        }
        Some((self.critical_gap / (d_max * self.relative_rate + self.critical_gap)).min(1.0))
    }

    /// The normalised point for a goal `distance` metres ahead, or `None`
    /// when the lane change cannot finish in time (`d_max < 0`, P = 0).
    #[inline]
    pub fn normalise(&self, distance: f64) -> Option<Normalised> {
        let d_max = distance - self.change_distance;
        if d_max < 0.0 {
            return None;
        }
        let d_r = d_max * self.relative_rate;
        let d_sr = d_r + self.critical_gap;
        let inv = 1.0 / d_sr;
        Some(Normalised {
            // μ_t + ln v₂ − ln d_SR with one logarithm and one division.
            mu: self.mu_t + ln64(self.speed * inv),
            sigma: self.sigma,
            d: (self.critical_gap * inv).min(1.0),
            search_distance: d_sr,
        })
    }
}

pub(crate) fn check_speed(name: &'static str, v: f64) -> Result<(), ModelError> {
    if !v.is_finite() || v <= 0.0 {
        return Err(ModelError::BadInput(InputError::Speed {
            what: name,
            value: v,
        }));
    }
    Ok(())
}
