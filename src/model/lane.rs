//! A target lane and its critical-gap rule.

use super::{
    DEFAULT_DELTA, DEFAULT_LANE_CHANGE_TIME, DEFAULT_S0, InputError, ModelError, normalise,
};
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

    /// A lane with the lane-drop paper's defaults: g = 1.6 s · v + 1 m, t = 3 s.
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
