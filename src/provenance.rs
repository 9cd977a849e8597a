//! The JSON provenance block stored in every table: how, when and by what
//! the table was made.

use crate::grid::Grid;
use serde::{Deserialize, Serialize};

/// Git commit of the source this binary was built from, when known.
pub const GIT_COMMIT: Option<&str> = option_env!("LANECAST_GIT_COMMIT");

/// How a table was made. Stored as JSON after the fixed header.
///
/// The payload of a table depends only on grid, seed and paths; this block
/// also records the run (threads, wall time), so two runs with the same seed
/// differ here and nowhere else.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `lanecast` crate version.
    pub crate_version: String,
    /// Git commit of the source, when known.
    pub git_commit: Option<String>,
    /// Backend that computed the counts: `cpu`, `gpu`, or `gpu, then cpu`
    /// when a GPU failed and the CPU finished the run.
    pub backend: String,
    /// GPU adapter name, when a GPU computed counts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adapter: Option<String>,
    /// Graphics API of the adapter (e.g. `Vulkan`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graphics_api: Option<String>,
    /// Driver name and version of the adapter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub driver: Option<String>,
    /// CPU worker threads used.
    pub threads: usize,
    /// Wall time of the generation in seconds.
    pub wall_time_s: f64,
    /// The axes.
    pub grid: Grid,
    /// Total paths per cell.
    pub samples_per_cell: u64,
    /// Paths counted (`[start, end)`).
    pub paths: [u64; 2],
    /// RNG seed.
    pub seed: u64,
    /// RNG algorithm and stream layout.
    pub rng: String,
    /// The exact command line, one argument per element.
    pub command_line: Vec<String>,
    /// The GPU's self-check before the run (every GPU run has one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gpu_selftest: Option<GpuSelftest>,
    /// What `--backend auto` measured to choose the backend.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub auto_probe: Option<AutoProbe>,
}

/// The outcome of a GPU run's self-check (`generator::gpu::selftest`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpuSelftest {
    /// The adapter checked.
    pub adapter: String,
    /// Kernels compared bit for bit with their CPU twins.
    pub kernels: Vec<String>,
    /// Output words compared over all kernels.
    pub kernel_words: u64,
    /// (μ, σ) cells generated on both backends (the grid's corners).
    pub spot_cells: u64,
    /// Paths per cell of that spot check.
    pub spot_paths: u64,
    /// Seconds the check took.
    pub seconds: f64,
    /// Whether everything was equal.
    pub passed: bool,
    /// The first difference, when there was one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// One candidate of `--backend auto` and its measured rate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeRate {
    /// `cpu` or `gpu`.
    pub backend: String,
    /// The GPU adapter (None for the CPU).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adapter: Option<String>,
    /// (μ, σ) cells × paths per second on the job's grid.
    pub cell_paths_per_s: f64,
}

/// What `--backend auto` measured and chose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutoProbe {
    /// Every candidate measured.
    pub candidates: Vec<ProbeRate>,
    /// The backend chosen (the fastest).
    pub chosen: String,
    /// Seconds all the probing took.
    pub seconds: f64,
}

impl Provenance {
    /// Provenance with this build's version and commit.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        backend: &str,
        threads: usize,
        wall_time_s: f64,
        grid: Grid,
        samples_per_cell: u64,
        paths: std::ops::Range<u64>,
        seed: u64,
        command_line: Vec<String>,
    ) -> Provenance {
        Provenance {
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: GIT_COMMIT.map(str::to_string),
            backend: backend.to_string(),
            adapter: None,
            graphics_api: None,
            driver: None,
            threads,
            wall_time_s,
            grid,
            samples_per_cell,
            paths: [paths.start, paths.end],
            seed,
            rng: "philox4x32-10, lanecast stream layout v1".to_string(),
            command_line,
            gpu_selftest: None,
            auto_probe: None,
        }
    }

    /// Pretty JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("provenance serialises")
    }

    /// Parses provenance JSON (None when it is not lanecast's).
    pub fn from_json(text: &str) -> Option<Provenance> {
        serde_json::from_str(text).ok()
    }
}
