//! Inputs the model cannot evaluate.

use super::*;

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
    /// More grid points than [`MAX_CURVE_POINTS`].
    #[error("{0} grid points exceed the limit {max}: the distance spans too many steps", max = MAX_CURVE_POINTS)]
    TooManyPoints(usize),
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
    #[error(
        "vehicle speed {speed} m/s must be positive, position {position} m and time {time} s finite"
    )]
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
