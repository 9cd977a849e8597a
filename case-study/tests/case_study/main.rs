//! The case study's integration tests, in one binary: the
//! `lanecast case-study` command end to end (`cli`), the demand
//! generator (`demand`), SUMO and TraCI (`sumo`) and error chains
//! (`errors`).
//!
//! The SUMO tests need SUMO (`pip install eclipse-sumo==1.28.0`); without
//! it they print why and pass, unless `LANECAST_REQUIRE_SUMO=1`.

mod cli;
mod common;
mod demand;
mod errors;
mod sumo;
