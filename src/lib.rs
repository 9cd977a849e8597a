//! # lanecast
//!
//! Lane-change success probabilities after Mehr & Eskandarian (IEEE T-ITS
//! 2021), and the onboard lane-drop advisory built on them.
//!
//! A vehicle that wants to enter a target lane needs a gap of at least the
//! critical gap before it runs out of road. The traffic in the target lane is
//! a stream of points whose headways are i.i.d. lognormal. Everything
//! physical (distance, speeds, critical gap, lane-change time) reduces to one
//! normalised question, answered once and for all by a table:
//!
//! > For lognormal(μ, σ) headways and a window of length 1 laid at a
//! > stationary point of the stream, what is P(μ, σ, d), the probability that
//! > some vehicle-free stretch inside the window is at least d long?
//!
//! The path from physics to advice is the module layout:
//!
//! * [`grid`] — the table axes (μ, σ, d) and their presets.
//! * [`rng`], [`math`] — counter-based random numbers (Philox4x32-10) and
//!   portable `f32` kernels, so that every backend gives the same bits.
//! * [`generator`] — the Monte Carlo that fills the table: one walk along
//!   the standard stream answers every μ at once ([`generator::kernel`]).
//! * [`format`](mod@format) — the versioned table artifact (`.lct`), its validating
//!   zero-copy reader and atomic writer; [`provenance`] is its JSON block.
//! * [`interp`] — table → probability by trilinear interpolation.
//! * [`model`] — physical → normalised ([`model::normalise`]) and the
//!   several-lane recursion: P of reaching a lane within a distance.
//! * [`advisor`] — probability → advice: the lane-drop advance warning with
//!   its road description, fitted traffic parameters and safety check.
//! * [`merge`] — exact merging of tables computed in shards over path ranges;
//!   [`checkpoint`] — the counts of a long run so far, to resume it.
//! * [`output`] — the one policy for every file lanecast writes: atomic,
//!   never over a device, a symbolic link or one of the command's inputs.
//! * [`csv_input`], [`error`], [`export`], [`resources`] — CSV reading
//!   with line numbers, error chains, tables cut for devices, and what the
//!   machine can give a command (memory, before it starts).
//! * [`cli`] (feature `cli`) — the `lanecast` command line; the binary is
//!   one call to [`cli::main`].
//!
//! The SUMO case study of the lane-drop paper is its own crate,
//! `lanecast-case-study` (`case-study/` in the repository), built on this
//! one; `lanecast case-study …` runs its binary.
//!
//! # Example
//!
//! Generate a small table, store it, read it back and look up a probability:
//!
//! ```
//! use lanecast::format::{Encoding, Table};
//! use lanecast::generator::{cpu, Control, Workload};
//! use lanecast::grid::Grid;
//!
//! let grid = Grid::parse_spec("mu=-1:0:0.5; sigma=0.5; d=0:1:0.25")?;
//! let work = Workload { grid, seed: 7, paths: 0..2000 };
//! let counts = cpu::generate(&work, 1, &Control::new())?;
//! let table = Table::from_counts(&counts, 2000, Encoding::Unorm16, "{}")?;
//!
//! let view = lanecast::format::TableView::parse(table.bytes())?;
//! let hit = lanecast::interp::lookup(&view, -0.5, 0.5, 0.5)?;
//! assert!(hit.probability > 0.0 && hit.probability < 1.0);
//! assert!(!hit.clamped());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The shipped table `tables/default.lct` (μ −6..2, σ 0..2, d 0..1) is loaded
//! with [`format::Table::load`]. docs/FORMAT.md specifies its bytes.
//!
//! # Without std
//!
//! With `default-features = false` the crate is `#![no_std]` and needs no
//! allocator: [`format::TableView`] reads a table in place (from flash, say),
//! [`interp::Interpolator`] interpolates it, and [`model::two_lane`] and
//! [`model::several_lanes`] evaluate lane changes with caller-provided
//! scratch. The std build runs the same code. docs/EMBEDDED.md shows the
//! whole path to a device.

#![warn(missing_docs)]
#![cfg_attr(not(feature = "std"), no_std)]

#[cfg(feature = "std")]
pub mod advisor;
#[cfg(feature = "std")]
pub mod checkpoint;
#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "std")]
pub mod csv_input;
#[cfg(feature = "std")]
pub mod error;
#[cfg(feature = "f32-eval")]
pub mod eval32;
#[cfg(feature = "std")]
pub mod export;
pub mod format;
#[cfg(feature = "std")]
pub mod generator;
pub mod grid;
pub mod interp;
pub mod math;
#[cfg(feature = "std")]
pub mod merge;
pub mod model;
#[cfg(feature = "std")]
pub mod output;
#[cfg(feature = "std")]
pub mod provenance;
#[cfg(feature = "std")]
pub mod resources;
pub mod rng;
