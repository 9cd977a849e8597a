//! The axes of the normalised table: μ and σ of the lognormal headway, and
//! the normalised critical gap d.
//!
//! An [`Axis`] is `count` values `start + i·step`. A [`Grid`] is three axes;
//! the presets are [`Grid::reference`] (the axes of the authors' table),
//! [`Grid::default_grid`] and [`Grid::high`]. Custom grids come from a spec
//! string or file, see [`Grid::parse_spec`].

use core::fmt;
#[cfg(feature = "std")]
use serde::{Deserialize, Serialize};

/// Most values on one axis.
pub const MAX_AXIS_COUNT: u32 = 1 << 16;
/// Largest number of entries (μ × σ × d) of a grid, and so of a table:
/// the table format refuses more, and the generator checks a workload
/// against it before any work.
pub const MAX_ENTRIES: u64 = 1 << 31;

/// One table axis: `count` equally spaced values `start + i·step`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(Serialize, Deserialize))]
pub struct Axis {
    /// First value.
    pub start: f64,
    /// Spacing between values (positive; ignored when `count` is 1).
    pub step: f64,
    /// Number of values (at least 1).
    pub count: u32,
}

/// A grid that cannot be used, and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GridError {
    /// The spec text could not be parsed.
    #[cfg(feature = "std")]
    Syntax(String),
    /// An axis is empty, not finite, or its step is not positive.
    BadAxis {
        /// Which axis (`mu`, `sigma` or `d`).
        name: &'static str,
        /// What is wrong with it.
        why: AxisProblem,
    },
}

/// What is wrong with an axis (no allocation, so that the no_std reader
/// can say it too).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum AxisProblem {
    /// `start:stop:step` with a value that is not finite.
    RangeNotFinite {
        /// Start.
        start: f64,
        /// Stop.
        stop: f64,
        /// Step.
        step: f64,
    },
    /// Stop below start.
    StopBelowStart {
        /// Start.
        start: f64,
        /// Stop.
        stop: f64,
    },
    /// A step that is not positive.
    StepNotPositive(f64),
    /// Stop is not start plus whole steps.
    NotWholeSteps {
        /// Start.
        start: f64,
        /// Stop.
        stop: f64,
        /// Step.
        step: f64,
    },
    /// More values than [`MAX_AXIS_COUNT`].
    TooManyValues(f64),
    /// A count of 0 or above [`MAX_AXIS_COUNT`].
    Count(u32),
    /// Start not finite or step not finite and positive.
    StartOrStep {
        /// Start.
        start: f64,
        /// Step.
        step: f64,
    },
    /// The last value overflows.
    LastNotFinite,
    /// Values outside the physical range of the axis.
    OutOfRange {
        /// First value.
        lo: f64,
        /// Last value.
        hi: f64,
        /// The range allowed, in words.
        allowed: &'static str,
    },
}

impl fmt::Display for AxisProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            AxisProblem::RangeNotFinite { start, stop, step } => write!(
                f,
                "start {start}, stop {stop} and step {step} must be finite"
            ),
            AxisProblem::StopBelowStart { start, stop } => {
                write!(f, "stop {stop} is below start {start}")
            }
            AxisProblem::StepNotPositive(step) => write!(f, "step {step} must be positive"),
            AxisProblem::NotWholeSteps { start, stop, step } => write!(
                f,
                "stop {stop} is not start {start} plus a whole number of steps {step}; adjust stop or step"
            ),
            AxisProblem::TooManyValues(n) => {
                write!(f, "{n} values is more than the limit {MAX_AXIS_COUNT}")
            }
            AxisProblem::Count(c) => {
                write!(f, "count {c} must be between 1 and {MAX_AXIS_COUNT}")
            }
            AxisProblem::StartOrStep { start, step } => write!(
                f,
                "start {start} must be finite and step {step} finite and positive"
            ),
            AxisProblem::LastNotFinite => write!(f, "last value is not finite"),
            AxisProblem::OutOfRange { lo, hi, allowed } => {
                write!(f, "values {lo}..{hi} leave {allowed}")
            }
        }
    }
}

impl fmt::Display for GridError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            #[cfg(feature = "std")]
            GridError::Syntax(s) => write!(f, "bad grid spec: {s}"),
            GridError::BadAxis { name, why } => write!(f, "bad {name} axis: {why}"),
        }
    }
}

impl Axis {
    /// The axis from `start` to `stop` inclusive in steps of `step`.
    ///
    /// `stop` must lie on the axis (within 1e-9 of a step).
    #[cfg(feature = "std")]
    pub fn from_range(
        name: &'static str,
        start: f64,
        stop: f64,
        step: f64,
    ) -> Result<Axis, GridError> {
        let bad = |why: AxisProblem| GridError::BadAxis { name, why };
        if !(start.is_finite() && stop.is_finite() && step.is_finite()) {
            return Err(bad(AxisProblem::RangeNotFinite { start, stop, step }));
        }
        if stop < start {
            return Err(bad(AxisProblem::StopBelowStart { start, stop }));
        }
        if stop == start {
            return Axis::new(name, start, if step > 0.0 { step } else { 1.0 }, 1);
        }
        if step <= 0.0 {
            return Err(bad(AxisProblem::StepNotPositive(step)));
        }
        let n = (stop - start) / step;
        let rounded = n.round();
        if (n - rounded).abs() > 1e-9 * n.max(1.0) {
            return Err(bad(AxisProblem::NotWholeSteps { start, stop, step }));
        }
        if rounded + 1.0 > f64::from(MAX_AXIS_COUNT) {
            return Err(bad(AxisProblem::TooManyValues(rounded + 1.0)));
        }
        Axis::new(name, start, step, rounded as u32 + 1)
    }

    /// Parses `start:stop:step` or a single value for the axis `name`.
    #[cfg(feature = "std")]
    pub fn parse(name: &'static str, text: &str) -> Result<Axis, GridError> {
        let nums: Result<Vec<f64>, _> = text.split(':').map(|s| s.trim().parse::<f64>()).collect();
        let nums = nums.map_err(|_| {
            GridError::Syntax(format!("`{}` is not numbers separated by `:`", text.trim()))
        })?;
        match nums[..] {
            [v] => Axis::new(name, v, 1.0, 1),
            [a, b, s] => Axis::from_range(name, a, b, s),
            _ => Err(GridError::Syntax(format!(
                "`{}` must be `start:stop:step` or one value",
                text.trim()
            ))),
        }
    }

    /// An axis from its stored fields, validated for the axis `name`.
    pub fn new(name: &'static str, start: f64, step: f64, count: u32) -> Result<Axis, GridError> {
        let axis = Axis { start, step, count };
        axis.validate(name)?;
        Ok(axis)
    }

    /// Checks the axis fields (finite, positive step, count in range, and the
    /// physical range of σ and d).
    pub fn validate(&self, name: &'static str) -> Result<(), GridError> {
        let bad = |why: AxisProblem| GridError::BadAxis { name, why };
        if self.count == 0 || self.count > MAX_AXIS_COUNT {
            return Err(bad(AxisProblem::Count(self.count)));
        }
        if !self.start.is_finite() || !self.step.is_finite() || self.step <= 0.0 {
            return Err(bad(AxisProblem::StartOrStep {
                start: self.start,
                step: self.step,
            }));
        }
        let (lo, hi) = (self.start, self.last());
        if !hi.is_finite() {
            return Err(bad(AxisProblem::LastNotFinite));
        }
        let out = |allowed| Err(bad(AxisProblem::OutOfRange { lo, hi, allowed }));
        match name {
            "mu" if lo < -30.0 || hi > 30.0 => out("the supported range -30..30"),
            "sigma" if lo < 0.0 || hi > 5.0 => out("the supported range 0..5"),
            "d" if lo < 0.0 || hi > 1.0 + 1e-12 => out("the range 0..1 of a normalised gap"),
            _ => Ok(()),
        }
    }

    /// The `i`-th value, `start + i·step`.
    #[inline]
    pub fn value(&self, i: u32) -> f64 {
        self.start + f64::from(i) * self.step
    }

    /// The last value.
    #[inline]
    pub fn last(&self) -> f64 {
        self.value(self.count - 1)
    }

    /// All values.
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.count).map(|i| self.value(i))
    }

    /// Whether `x` is (within 1e-9 of a step) one of the axis values, and which.
    #[cfg(feature = "std")]
    pub fn index_of(&self, x: f64) -> Option<u32> {
        let t = (x - self.start) / self.step;
        let r = t.round();
        if (t - r).abs() <= 1e-9 && r >= 0.0 && r < f64::from(self.count) {
            Some(r as u32)
        } else {
            None
        }
    }
}

/// The three axes of a normalised table.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(Serialize, Deserialize))]
pub struct Grid {
    /// μ of ln(headway) in units of the window length.
    pub mu: Axis,
    /// σ of ln(headway).
    pub sigma: Axis,
    /// Normalised critical gap (critical gap / window length), in [0, 1].
    pub d: Axis,
}

impl Grid {
    /// The axes of the authors' published table: μ −5..1 step 0.05, σ 0..2
    /// step 0.05, d 0..1 step 0.01.
    pub fn reference() -> Grid {
        Grid {
            mu: Axis {
                start: -5.0,
                step: 0.05,
                count: 121,
            },
            sigma: Axis {
                start: 0.0,
                step: 0.05,
                count: 41,
            },
            d: Axis {
                start: 0.0,
                step: 0.01,
                count: 101,
            },
        }
    }

    /// The shipped grid: μ −6..2 step 0.025, σ 0..2 step 0.025, d 0..1 step 0.005.
    pub fn default_grid() -> Grid {
        Grid {
            mu: Axis {
                start: -6.0,
                step: 0.025,
                count: 321,
            },
            sigma: Axis {
                start: 0.0,
                step: 0.025,
                count: 81,
            },
            d: Axis {
                start: 0.0,
                step: 0.005,
                count: 201,
            },
        }
    }

    /// Twice as dense as the default grid on every axis.
    pub fn high() -> Grid {
        Grid {
            mu: Axis {
                start: -6.0,
                step: 0.0125,
                count: 641,
            },
            sigma: Axis {
                start: 0.0,
                step: 0.0125,
                count: 161,
            },
            d: Axis {
                start: 0.0,
                step: 0.0025,
                count: 401,
            },
        }
    }

    /// A preset by name (`reference`, `default`, `high`).
    pub fn preset(name: &str) -> Option<Grid> {
        match name {
            "reference" => Some(Grid::reference()),
            "default" => Some(Grid::default_grid()),
            "high" => Some(Grid::high()),
            _ => None,
        }
    }

    /// Parses a grid spec: three `name = start:stop:step` entries for `mu`,
    /// `sigma` and `d`, separated by `;`, `,` or new lines (`#` starts a
    /// comment). A single value is written `name = value`. Example:
    /// `mu=-6:2:0.025; sigma=0:2:0.025; d=0:1:0.005`.
    #[cfg(feature = "std")]
    pub fn parse_spec(text: &str) -> Result<Grid, GridError> {
        let mut axes: [Option<Axis>; 3] = [None, None, None];
        let names = ["mu", "sigma", "d"];
        for raw in text.split(['\n', ';', ',']) {
            let item = raw.split('#').next().unwrap_or("").trim();
            if item.is_empty() {
                continue;
            }
            let (name, range) = item.split_once('=').ok_or_else(|| {
                GridError::Syntax(format!("`{item}` is not `name = start:stop:step`"))
            })?;
            let name = name.trim();
            let slot = names.iter().position(|n| *n == name).ok_or_else(|| {
                GridError::Syntax(format!(
                    "unknown axis `{name}`; the axes are mu, sigma and d"
                ))
            })?;
            let axis = Axis::parse(names[slot], range)?;
            if axes[slot].replace(axis).is_some() {
                return Err(GridError::Syntax(format!("axis `{name}` given twice")));
            }
        }
        match axes {
            [Some(mu), Some(sigma), Some(d)] => {
                let g = Grid { mu, sigma, d };
                g.validate()?;
                Ok(g)
            }
            _ => Err(GridError::Syntax(
                "a grid spec needs all three axes: mu, sigma and d".into(),
            )),
        }
    }

    /// Checks all three axes.
    pub fn validate(&self) -> Result<(), GridError> {
        self.mu.validate("mu")?;
        self.sigma.validate("sigma")?;
        self.d.validate("d")
    }

    /// Number of (μ, σ) cells, each holding one d curve.
    pub fn cells(&self) -> u64 {
        u64::from(self.mu.count) * u64::from(self.sigma.count)
    }

    /// Number of table entries (μ × σ × d).
    pub fn entries(&self) -> u64 {
        self.cells() * u64::from(self.d.count)
    }

    /// Row-major index of entry (μ index, σ index, d index), d fastest.
    #[inline]
    pub fn index(&self, i_mu: u32, i_sigma: u32, i_d: u32) -> usize {
        ((i_mu as usize * self.sigma.count as usize) + i_sigma as usize) * self.d.count as usize
            + i_d as usize
    }

    /// A one-line spec string that [`Grid::parse_spec`] reads back.
    #[cfg(feature = "std")]
    pub fn spec(&self) -> String {
        let ax = |n: &str, a: &Axis| {
            if a.count == 1 {
                format!("{n}={}", a.start)
            } else {
                format!("{n}={}:{}:{}", a.start, a.last(), a.step)
            }
        };
        format!(
            "{};{};{}",
            ax("mu", &self.mu),
            ax("sigma", &self.sigma),
            ax("d", &self.d)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_documented_sizes() {
        let r = Grid::reference();
        assert_eq!((r.mu.count, r.sigma.count, r.d.count), (121, 41, 101));
        let d = Grid::default_grid();
        assert_eq!((d.mu.count, d.sigma.count, d.d.count), (321, 81, 201));
        assert!((d.mu.last() - 2.0).abs() < 1e-12 && (d.d.last() - 1.0).abs() < 1e-12);
        let h = Grid::high();
        assert_eq!((h.mu.count, h.sigma.count, h.d.count), (641, 161, 401));
        for g in [r, d, h] {
            g.validate().unwrap();
            assert_eq!(Grid::parse_spec(&g.spec()).unwrap(), g);
        }
    }

    #[test]
    fn spec_parses_and_rejects() {
        let g = Grid::parse_spec("mu = -1:1:0.5 # comment\nsigma=0.5\nd=0:1:0.25").unwrap();
        assert_eq!(g.mu.count, 5);
        assert_eq!(g.sigma.count, 1);
        assert_eq!(g.d.count, 5);
        for bad in [
            "mu=-1:1:0.3;sigma=0;d=0:1:0.5",
            "mu=0;sigma=-1;d=0",
            "mu=0;sigma=0;d=0:2:1",
            "mu=0;sigma=0",
            "mu=0;mu=1;sigma=0;d=0",
            "nu=0;sigma=0;d=0",
            "mu=a:b:c;sigma=0;d=0",
            "mu=1:0:0.1;sigma=0;d=0",
            "mu=0:1:0;sigma=0;d=0",
        ] {
            assert!(Grid::parse_spec(bad).is_err(), "accepted {bad}");
        }
    }

    #[test]
    fn index_of_finds_grid_points() {
        let d = Grid::default_grid();
        assert_eq!(d.mu.index_of(-5.0), Some(40));
        assert_eq!(d.mu.index_of(-5.01), None);
        assert_eq!(d.d.index_of(1.0), Some(200));
    }
}
