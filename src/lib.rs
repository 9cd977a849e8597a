//! lanecast (crate docs to come).
pub mod format;
pub mod generator;
pub mod grid;
pub mod interp;
pub mod math;
pub mod provenance;
pub mod rng;
