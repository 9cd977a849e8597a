//! The lane-drop paper's (IJTST 2020) I-81 lane-drop experiment, rerun in
//! Eclipse SUMO on lanecast's advisory. The `lanecast-case-study` binary
//! (`lanecast case-study …`) is glue over these modules; the report of
//! what it found is docs/CASE_STUDY.md.
//!
//! From the road to the report:
//!
//! * [`error`]: every failure of these modules, with its cause as source.
//! * [`sumo`] finds the `sumo` and `netconvert` binaries.
//! * [`network`] builds the SUMO network of a [`lanecast::advisor::road::Road`]:
//!   plain XML with explicit lane connections so that the LEFTmost lanes end
//!   at each drop, converted by netconvert.
//! * [`traci`] is a small TraCI client (the binary protocol over TCP).
//! * [`demand`] generates the vehicles (seeded) and the route file.
//! * [`pairs`] parses the `KEY=NUMBER,...` lists of `--behaviour` and
//!   `--adaptive-rule`.
//! * [`controller`] is the advisory's controller without the simulator:
//!   positions in, lane-change commands out.
//! * [`run`] runs SUMO, baseline or controlled (a thin TraCI loop around
//!   the controller).
//! * [`xml`] reads SUMO's XML outputs (trip and detector files, networks).
//! * [`timespace`] records density, speed and lane departures per lane on
//!   a space × time grid (the paper's Figures 4–6).
//! * [`sweep`] names the presets (sets of runs), keys each run by its full
//!   specification, and caches results ([`sweep::Cache`]); [`pack`] stores
//!   many cached results in one compressed file read in place.
//! * [`report`] pools the cached runs into the paper's Table 3 with paired
//!   bootstrap intervals, and writes the result folders.

#![warn(missing_docs)]

pub mod controller;
pub mod demand;
pub mod error;
pub mod network;
pub mod pack;
pub mod pairs;
pub mod report;
pub mod run;
pub mod sumo;
pub mod sweep;
pub mod timespace;
pub mod traci;
pub mod xml;

pub use error::CaseStudyError;
