//! Probability → advice: the onboard lane-drop advance warning of the lane-drop
//! paper (Mehr & Eskandarian, IJTST 2020, Section 2.2.3).
//!
//! A vehicle on a lane that ends estimates P, the probability of reaching
//! the adjacent continuing lane before the lane end, from its distance to
//! the lane end, its speed, and the traffic parameters of the adjacent lane
//! at that place and time. It is advised to start changing lanes when
//! P < p_l. Before a lane change is executed, a safety check (Toledo's
//! critical lead and lag gaps) must pass.
//!
//! * [`road`] — links, lane drops and where a lane ends.
//! * [`traffic`] — per-link, per-lane, per-interval traffic parameters and
//!   their fit from detector records.
//! * [`Advisor`] — the decisions.

pub mod road;
pub mod traffic;

use crate::format::TableView;
use crate::model::{DEFAULT_LANE_CHANGE_TIME, Evaluator, GapRule, InputError, Lane, ModelError};
use crate::rng::PathStream;
use road::Road;
use std::fmt;
use traffic::TrafficParams;

/// Default advice threshold p_l.
pub const DEFAULT_THRESHOLD: f64 = 0.9;
/// Default speed guard v_l (m/s).
pub const DEFAULT_SPEED_GUARD: f64 = 4.0;

/// Settings of the advisor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdvisorConfig {
    /// Advise a lane change when P < threshold.
    pub threshold: f64,
    /// When the adjacent lane's speed lies within own speed ± this, use own
    /// speed + this for it (the lane-drop paper's guard against the unrealistic
    /// drop of P when speeds are close).
    pub speed_guard: f64,
    /// Critical gap rule g = δ·v + s₀ + extra.
    pub gap: GapRule,
    /// Lane-change time (s).
    pub lane_change_time: f64,
}

impl Default for AdvisorConfig {
    fn default() -> AdvisorConfig {
        AdvisorConfig {
            threshold: DEFAULT_THRESHOLD,
            speed_guard: DEFAULT_SPEED_GUARD,
            gap: GapRule::default(),
            lane_change_time: DEFAULT_LANE_CHANGE_TIME,
        }
    }
}

/// The ego vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    /// Lane, 0 = rightmost.
    pub lane: u32,
    /// Position along the road (m).
    pub position: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Time of day or simulation time (s), for the traffic parameters.
    pub time: f64,
}

/// What the vehicle should do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    /// Start changing lanes now.
    ChangeLanes,
    /// Stay in the lane for now.
    Stay,
}

/// Why.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Reason {
    /// P fell below the threshold.
    ThresholdCrossed,
    /// P is still at or above the threshold.
    AboveThreshold,
    /// P is below the threshold but the gap in the adjacent lane is unsafe.
    UnsafeGap {
        /// The lead gap is too short.
        lead: bool,
        /// The lag gap is too short.
        lag: bool,
    },
    /// The lane does not end ahead.
    NotOnEndingLane,
    /// No traffic parameters for a lane that matters (link, lane, time).
    ParametersMissing(String),
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reason::ThresholdCrossed => write!(f, "probability below the threshold"),
            Reason::AboveThreshold => write!(f, "probability at or above the threshold"),
            Reason::UnsafeGap { lead, lag } => write!(
                f,
                "unsafe gap in the adjacent lane ({})",
                match (lead, lag) {
                    (true, true) => "lead and lag",
                    (true, false) => "lead",
                    _ => "lag",
                }
            ),
            Reason::NotOnEndingLane => write!(f, "not on an ending lane"),
            Reason::ParametersMissing(s) => write!(f, "traffic parameters missing: {s}"),
        }
    }
}

impl Reason {
    /// A short machine-readable name.
    pub fn code(&self) -> &'static str {
        match self {
            Reason::ThresholdCrossed => "threshold_crossed",
            Reason::AboveThreshold => "above_threshold",
            Reason::UnsafeGap { .. } => "unsafe_gap",
            Reason::NotOnEndingLane => "not_on_ending_lane",
            Reason::ParametersMissing(_) => "parameters_missing",
        }
    }
}

/// The advice for one vehicle at one moment.
#[derive(Clone, Debug, PartialEq)]
pub struct Advice {
    /// What to do.
    pub decision: Decision,
    /// Why.
    pub reason: Reason,
    /// P of reaching a continuing lane before the lane end, when evaluated.
    pub probability: Option<f64>,
    /// Distance to the lane end (m), when the lane ends ahead.
    pub distance_to_lane_end: Option<f64>,
    /// Lane changes needed to reach a continuing lane.
    pub lane_changes: u32,
    /// Whether the speed guard replaced an adjacent lane's speed.
    pub speed_guard_applied: bool,
}

/// The vehicles around the ego in the target lane, for the safety check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbours {
    /// Gap from the lead vehicle's rear bumper to the ego's front bumper (m);
    /// `None` when there is no lead vehicle.
    pub lead: Option<(f64, f64)>,
    /// Gap from the ego's rear bumper to the lag vehicle's front bumper (m),
    /// with the lag vehicle's speed; `None` when there is none.
    pub lag: Option<(f64, f64)>,
}

/// Toledo's critical lead gap (m) for Δv = v_lead − v_ego (m/s) and the
/// random term ε_lead ~ N(0, 1.112²).
pub fn critical_lead_gap(dv_lead: f64, eps: f64) -> f64 {
    (1.353 - 2.700 * dv_lead.max(0.0) - 0.231 * dv_lead.min(0.0) + eps).exp()
}

/// Toledo's critical lag gap (m) for Δv = v_lag − v_ego (m/s) and the random
/// term ε_lag ~ N(0, 0.742²).
pub fn critical_lag_gap(dv_lag: f64, eps: f64) -> f64 {
    (1.429 + 0.471 * dv_lag.max(0.0) + eps).exp()
}

/// Standard deviation of ε_lead.
pub const LEAD_EPS_SD: f64 = 1.112;
/// Standard deviation of ε_lag.
pub const LAG_EPS_SD: f64 = 0.742;

/// The seeded random terms of the safety check: draw `k` of a seed gives the
/// same (ε_lead, ε_lag) on every machine (Philox, as the table generator).
#[derive(Clone, Debug)]
pub struct SafetyRng {
    seed: u64,
    next: u64,
}

impl SafetyRng {
    /// A stream of random terms.
    pub fn new(seed: u64) -> SafetyRng {
        SafetyRng { seed, next: 0 }
    }

    /// The next (ε_lead, ε_lag).
    pub fn draw(&mut self) -> (f64, f64) {
        let z = PathStream::new(self.seed ^ 0x5afe_7c4e_c4ec_0000, self.next).normals(0);
        self.next += 1;
        (LEAD_EPS_SD * f64::from(z[0]), LAG_EPS_SD * f64::from(z[1]))
    }
}

/// Whether a lane change into the gap between `n.lead` and `n.lag` is safe
/// for the ego at `ego_speed`: both actual gaps must exceed their critical
/// gaps. Returns (lead ok, lag ok).
pub fn gaps_are_safe(ego_speed: f64, n: &Neighbours, eps: (f64, f64)) -> (bool, bool) {
    let lead = n
        .lead
        .is_none_or(|(gap, v)| gap > critical_lead_gap(v - ego_speed, eps.0));
    let lag = n
        .lag
        .is_none_or(|(gap, v)| gap > critical_lag_gap(v - ego_speed, eps.1));
    (lead, lag)
}

/// Answers per-vehicle queries against one table, road and set of traffic
/// parameters.
pub struct Advisor<'a> {
    evaluator: Evaluator<'a>,
    road: Road,
    params: TrafficParams,
    config: AdvisorConfig,
    lanes: Vec<Lane>,
}

impl fmt::Debug for Advisor<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Advisor")
            .field("road", &self.road.name)
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl<'a> Advisor<'a> {
    /// An advisor.
    pub fn new(
        table: &TableView<'a>,
        road: Road,
        params: TrafficParams,
        config: AdvisorConfig,
    ) -> Advisor<'a> {
        Advisor {
            evaluator: Evaluator::new(table),
            road,
            params,
            config,
            lanes: Vec::with_capacity(8),
        }
    }

    /// The settings.
    pub fn config(&self) -> &AdvisorConfig {
        &self.config
    }

    /// Changes the threshold.
    pub fn set_threshold(&mut self, p: f64) {
        self.config.threshold = p;
    }

    /// The road.
    pub fn road(&self) -> &Road {
        &self.road
    }

    /// The advice for `v`. With `neighbours` (and a random stream), a lane
    /// change advised by the threshold is held back when the gap is unsafe.
    /// One lane change allocates nothing; several use the curve recursion.
    pub fn advise(
        &mut self,
        v: &Vehicle,
        neighbours: Option<(&Neighbours, &mut SafetyRng)>,
    ) -> Result<Advice, ModelError> {
        if !(v.speed.is_finite() && v.speed > 0.0 && v.position.is_finite() && v.time.is_finite()) {
            return Err(ModelError::BadInput(InputError::Vehicle {
                speed: v.speed,
                position: v.position,
                time: v.time,
            }));
        }
        let stay = |reason| Advice {
            decision: Decision::Stay,
            reason,
            probability: None,
            distance_to_lane_end: None,
            lane_changes: 0,
            speed_guard_applied: false,
        };
        let Some(link) = self.road.link_at(v.position) else {
            return Err(ModelError::BadInput(InputError::OffRoad {
                position: v.position,
                length: self.road.length(),
            }));
        };
        if v.lane >= self.road.links[link].lanes {
            return Err(ModelError::BadInput(InputError::NoSuchLane {
                lane: v.lane,
                position: v.position,
                link: self.road.links[link].id.clone(),
                lanes: self.road.links[link].lanes,
            }));
        }
        let Some(end) = self.road.lane_end(v.lane, v.position) else {
            return Ok(stay(Reason::NotOnEndingLane));
        };
        let link_id = &self.road.links[link].id;
        self.lanes.clear();
        let mut speed = v.speed;
        let mut guarded = false;
        for k in 1..=end.changes {
            let lane = v.lane - k;
            let Some((lane_speed, mu_t, sigma)) =
                self.params.at(link_id, lane, v.time).and_then(|t| t.fit)
            else {
                let mut a = stay(Reason::ParametersMissing(format!(
                    "link {link_id}, lane {lane}, time {} s",
                    v.time
                )));
                a.distance_to_lane_end = Some(end.distance);
                a.lane_changes = end.changes;
                return Ok(a);
            };
            let mut target = lane_speed;
            if (target - speed).abs() <= self.config.speed_guard {
                target = speed + self.config.speed_guard;
                guarded = true;
            }
            self.lanes.push(Lane::new(
                target,
                mu_t,
                sigma,
                self.config.gap,
                self.config.lane_change_time,
            ));
            speed = target;
        }
        let p = if self.lanes.len() == 1 {
            self.evaluator
                .two_lane(v.speed, &self.lanes[0], end.distance)?
                .probability
        } else {
            self.evaluator
                .probability(v.speed, &self.lanes, end.distance)?
                .probability
        };
        let mut advice = Advice {
            decision: Decision::Stay,
            reason: Reason::AboveThreshold,
            probability: Some(p),
            distance_to_lane_end: Some(end.distance),
            lane_changes: end.changes,
            speed_guard_applied: guarded,
        };
        if p < self.config.threshold {
            advice.decision = Decision::ChangeLanes;
            advice.reason = Reason::ThresholdCrossed;
            if let Some((n, rng)) = neighbours {
                let (lead, lag) = gaps_are_safe(v.speed, n, rng.draw());
                if !(lead && lag) {
                    advice.decision = Decision::Stay;
                    advice.reason = Reason::UnsafeGap {
                        lead: !lead,
                        lag: !lag,
                    };
                }
            }
        }
        Ok(advice)
    }
}
