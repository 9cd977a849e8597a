//! The lane-drop paper's I-81 lane-drop case study in Eclipse SUMO.
//!
//! * [`error`]: every failure of these modules, with its cause as source.
//! * [`sumo`] finds the `sumo` and `netconvert` binaries.
//! * [`network`] builds the SUMO network of a [`crate::advisor::road::Road`]:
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

pub mod controller;
pub mod demand;
pub mod error;
pub mod network;
pub mod pairs;
pub mod report;
pub mod run;
pub mod sumo;
pub mod sweep;
pub mod timespace;
pub mod traci;
pub mod xml;

pub use error::CaseStudyError;
