//! Inputs the model cannot evaluate.

use super::MAX_CURVE_POINTS;
/// Inputs the model cannot evaluate.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A speed, distance, headway parameter, gap or time is not physical.
    /// (Transparent: the message and the source are the input error's.)
    #[error(transparent)]
    BadInput(#[from] InputError),
}

/// What is wrong with an input (no allocation, except [`InputError::NoSuchLane`]
/// which needs std).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// A speed that is not positive and finite.
    #[error(
        "{what} {value} m/s must be a positive finite number (a stopped lane has no headway model)"
    )]
    Speed {
        /// Which speed.
        what: &'static str,
        /// Its value (m/s).
        value: f64,
    },
    /// μ_t not finite.
    #[error("mu_t {0} must be finite")]
    MuT(f64),
    /// σ negative or not finite.
    #[error("sigma {0} must be finite and >= 0")]
    Sigma(f64),
    /// A critical gap that is not positive.
    #[error("critical gap {0} m must be positive")]
    CriticalGap(f64),
    /// A negative or non-finite lane-change time.
    #[error("lane-change time {0} s must be >= 0")]
    LaneChangeTime(f64),
    /// A negative or non-finite distance.
    #[error("distance {0} m must be finite and >= 0")]
    Distance(f64),
    /// No target lane.
    #[error("give at least one target lane")]
    NoLanes,
    /// A curve step that is not positive.
    #[error("step {0} m must be positive")]
    Step(f64),
    /// More grid points than [`MAX_CURVE_POINTS`] (the count, as a float:
    /// it may be far beyond any integer type).
    #[error("{} grid points exceed the limit {max}: the distance spans too many steps", Count(*.0), max = MAX_CURVE_POINTS)]
    TooManyPoints(f64),
    /// Caller-provided scratch shorter than the curve needs.
    #[error(
        "the scratch buffer holds {got} values but this curve needs {need}; give a longer one or a larger step"
    )]
    Scratch {
        /// Values needed.
        need: usize,
        /// Values given.
        got: usize,
    },
    /// A vehicle whose speed is not positive or whose position or time is
    /// not finite.
    #[error("{}", VehicleProblem { speed: *.speed, position: *.position, time: *.time })]
    Vehicle {
        /// Speed (m/s).
        speed: f64,
        /// Position (m).
        position: f64,
        /// Time (s).
        time: f64,
    },
    /// A position outside the road.
    #[error("position {position} m is not on the road (0 to {length:.1} m)")]
    OffRoad {
        /// The position (m).
        position: f64,
        /// The road's length (m).
        length: f64,
    },
    /// A lane the road does not have at a position.
    #[cfg(feature = "std")]
    #[error("lane {lane} does not exist at {position} m: link {link} has lanes 0 (rightmost) to {}", .lanes - 1)]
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

/// A count that may be beyond any integer: whole digits up to 10^15, then
/// `1.23e20` (never hundreds of digits).
struct Count(f64);

impl core::fmt::Display for Count {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.0 < 1e15 {
            write!(f, "{:.0}", self.0)
        } else {
            write!(f, "{:.3e}", self.0)
        }
    }
}

/// What is wrong with a vehicle's state: each bad value named, and no
/// others.
struct VehicleProblem {
    speed: f64,
    position: f64,
    time: f64,
}

impl core::fmt::Display for VehicleProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut sep = "vehicle";
        if !(self.speed.is_finite() && self.speed > 0.0) {
            write!(
                f,
                "{sep} speed {:?} m/s must be a positive finite number",
                self.speed
            )?;
            sep = ";";
        }
        if !self.position.is_finite() {
            write!(f, "{sep} position {:?} m must be finite", self.position)?;
            sep = ";";
        }
        if !self.time.is_finite() {
            write!(f, "{sep} time {:?} s must be finite", self.time)?;
            sep = ";";
        }
        if sep == "vehicle" {
            write!(f, "vehicle state is not valid")?;
        }
        Ok(())
    }
}
