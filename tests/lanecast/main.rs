//! The core crate's integration tests, in one binary (one link of the
//! library and wgpu instead of one per file): the table format and its
//! readers (`format`, `c_reader`, `reference_table`, `shipped_table`,
//! `embedded`), the generator (`determinism`, `gpu`, `shards`), the model
//! (`interp_accuracy`, `model_*`), the advisor, errors, and the `lanecast`
//! binary (`cli*`, `install`). Helpers, and independent references for
//! the normalised table, are in `common`.
//!
//! Tests that need what CI has (a GPU adapter, a C compiler, the authors'
//! table beside the checkout) print why they skip elsewhere and fail
//! under `CI=1` / `LANECAST_REQUIRE_GPU=1`.

mod advisor;
mod c_reader;
mod cli;
mod cli_advisor;
mod cli_export;
mod cli_gpu;
mod cli_model;
mod cli_safety;
mod common;
mod determinism;
mod embedded;
mod embedded_qemu;
mod errors;
mod format;
mod gpu;
mod install;
mod interp_accuracy;
mod model_accuracy;
mod model_properties;
mod model_validation;
mod reference_table;
mod shards;
mod shipped_table;
