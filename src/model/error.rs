//! Inputs the model cannot evaluate.

use super::*;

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
