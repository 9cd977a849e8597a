//! The case-study sweep: presets of runs, a cache keyed by each run's full
//! configuration, and the execution of one run (baseline or controlled).
//!
//! A run is a [`RunSpec`]. Its key is a 64-bit FNV-1a hash of the spec's
//! canonical JSON; its result, a [`RunRecord`], is stored atomically as
//! `<cache>/runs/<key>.json` together with the spec, so an interrupted
//! sweep resumes where it stopped and no finished run is ever repeated.
//! Anything that changes a result is in the spec: the scenario version, the
//! SUMO version, demand, behaviour, step, duration, threshold, the table's
//! payload CRC and the lanes recorded.
//!
//! A controlled run needs the traffic parameters fitted from the baseline
//! run of the same demand ([`RunSpec::baseline`]); it runs that baseline
//! first if the cache does not have it.

use super::CaseStudyError;
use super::controller::AdviceMode;
use super::controller::{AdaptiveRule, Execution, Reaction};
use super::demand::{
    Behaviour, DemandSpec, delay_one_departure, delay_smart_departures, generate, routes_xml,
};
use super::run::{self, RunSetup};
use super::timespace::TimeSpace;
use super::{network, sumo};
use crate::pack::{self, Packs};
use lanecast::advisor::road::Road;
use lanecast::advisor::traffic::TrafficParams;
use lanecast::advisor::{Advisor, AdvisorConfig};
use lanecast::format::Table;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Changes whenever the scenario code changes results (invalidates caches).
pub const SCENARIO_VERSION: u32 = 5;

/// The scenario version of runs whose plain cars react by `reaction`:
/// [`SCENARIO_VERSION`], and one more under [`Reaction::Signs`], whose
/// baselines run the controller at the controlled runs' period since
/// version 6 (in version 5 a `signs` baseline switched lane-change modes
/// every 0.5 s step and its controlled runs every 1 s, so even a run
/// without advice was not its baseline).
pub fn scenario_version(reaction: Reaction) -> u32 {
    match reaction {
        Reaction::Lc2013 => SCENARIO_VERSION,
        Reaction::Signs => SCENARIO_VERSION + 1,
    }
}
/// The analysis period (s): vehicles that leave the measured section in it
/// count (up to the run's duration when that is shorter). As in VISSIM,
/// whose delay measurements the lane-drop paper used, a vehicle's delay belongs
/// to the interval in which it leaves the section.
pub const ANALYSIS: (f64, f64) = (1800.0, 9000.0);
/// Length of the intervals of the per-interval tables (s).
pub const INTERVAL_S: f64 = 900.0;
/// The controller's period (s): every second step of 0.5 s.
pub const DEFAULT_CONTROL_PERIOD: f64 = 1.0;
/// The lane-drop paper's thresholds p_l.
pub const PAPER_THRESHOLDS: [f64; 8] = [0.999, 0.99, 0.97, 0.95, 0.9, 0.85, 0.8, 0.75];
/// The lane-drop paper's peak flows (veh/h).
pub const PAPER_PEAK_FLOWS: [f64; 3] = [4400.0, 4600.0, 4800.0];
/// The lane-drop paper's smart-car shares.
pub const PAPER_SHARES: [f64; 3] = [0.1, 0.4, 0.7];
/// Case A (q_p, r) of the lane-drop paper's Table 4.
pub const CASE_A: (f64, f64) = (4600.0, 0.4);
/// Case B (q_p, r) of the lane-drop paper's Table 5.
pub const CASE_B: (f64, f64) = (4800.0, 0.7);
/// Lanes recorded for the time-space plots (0 = rightmost): the paper's
/// lanes 2, 3 and 4 counted from the right.
pub const RECORDED_LANES: [u32; 3] = [1, 2, 3];

/// The driving behaviour chosen by the calibration (docs/CASE_STUDY.md):
/// SUMO's strategic look-ahead (vehicles leave the ending lanes near the
/// paper's sign distances), keep-right reduced to 0.6, assertiveness 2
/// (smaller accepted gaps, like VISSIM's safety distance reduction in the
/// paper's merge links; 3 made W99 followers collide), passing on the right
/// allowed (a US freeway; VISSIM's free lane selection; it gives the
/// paper's off-peak delays of 1.5 s), and HGVs that accelerate like trucks
/// (W99 cc8/cc9, the knob that sets the queue discharge behind the drops).
pub fn calibrated_behaviour() -> Behaviour {
    Behaviour {
        lc_strategic: 1.0,
        lc_cooperative: 1.0,
        lc_speed_gain: 1.0,
        lc_assertive: 2.0,
        lc_keep_right: 0.6,
        overtake_right: true,
        lane_change_duration: 0.0,
        hgv_cc8: 1.15,
        hgv_cc9: 0.575,
    }
}

/// The base spec of a sweep: calibrated behaviour, 0.5 s step, 9000 s,
/// the given SUMO version line and table payload CRC.
pub fn base_spec(sumo_version: &str, table_crc32: u32) -> RunSpec {
    RunSpec {
        scenario_version: SCENARIO_VERSION,
        sumo_version: sumo_version.to_string(),
        peak_flow: CASE_A.0,
        smart: CASE_A.1,
        seed: 42,
        threshold: None,
        behaviour: calibrated_behaviour(),
        step: 0.5,
        duration: 9000.0,
        table_crc32: Some(table_crc32),
        record_lanes: Vec::new(),
        control_period: Some(DEFAULT_CONTROL_PERIOD),
        advice: AdviceMode::Replaces,
        execution: Execution::Sumo,
        reaction: Reaction::Lc2013,
        adaptive: None,
        road_hash: String::new(),
        training_seeds: None,
        placebo_shift: None,
        placebo_cars: PlaceboCars::One,
    }
}

/// The first line of `sumo --version` (e.g. `Eclipse SUMO sumo 1.28.0`).
pub fn sumo_version(sumo: &Path) -> Result<String, CaseStudyError> {
    let out = std::process::Command::new(sumo)
        .arg("--version")
        .output()
        .map_err(|e| CaseStudyError::Launch {
            program: sumo.to_path_buf(),
            source: e,
        })?;
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap_or("unknown")
        .trim()
        .to_string())
}

/// One run of the case study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// [`SCENARIO_VERSION`].
    pub scenario_version: u32,
    /// SUMO's version line.
    pub sumo_version: String,
    /// Peak flow q_p (veh/h).
    pub peak_flow: f64,
    /// Smart-car share r.
    pub smart: f64,
    /// Demand seed (also the safety check's seed).
    pub seed: u64,
    /// Advice threshold p_l; `None` for the baseline (no advisor).
    pub threshold: Option<f64>,
    /// Lane-change model parameters.
    pub behaviour: Behaviour,
    /// Simulation step (s).
    pub step: f64,
    /// Simulated duration (s).
    pub duration: f64,
    /// Payload CRC-32 of the probability table (controlled runs).
    pub table_crc32: Option<u32>,
    /// Lanes with time-space records (0 = rightmost).
    pub record_lanes: Vec<u32>,
    /// How often the controller acts (s; controlled runs). SUMO runs its
    /// steps in between and answers once per period.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    /// How advice combines with SUMO's own lane changing (controlled runs;
    /// left out of the JSON, and so of the key, when it is the default).
    #[serde(default, skip_serializing_if = "AdviceMode::is_replaces")]
    pub advice: AdviceMode,
    /// How commanded changes are carried out (controlled runs; left out of
    /// the JSON when it is the default, SUMO's own gap acceptance).
    #[serde(default, skip_serializing_if = "Execution::is_sumo")]
    pub execution: Execution,
    /// How plain cars react to a lane end (left out of the JSON when it is
    /// the default, SUMO's LC2013).
    #[serde(default, skip_serializing_if = "Reaction::is_lc2013")]
    pub reaction: Reaction,
    /// The adaptive threshold (controlled runs; `threshold` is then its
    /// `p_high`); `None` for a fixed p_l.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveRule>,
    /// FNV-1a 64 of the road (its links and drops), so that results of
    /// another road are never served from the cache.
    pub road_hash: String,
    /// Where a controlled run's traffic parameters come from: `None`, the
    /// baseline of its own seed; `Some(seeds)`, the average over the
    /// baselines of these (training) seeds of the same case.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_seeds: Option<Vec<u64>>,
    /// The placebo arm: no advisor, and one departure (the first at or
    /// after the analysis start with room before the next) this many
    /// seconds later ([`demand::delay_one_departure`]); `None` otherwise
    /// (left out of the JSON, so earlier keys stay as they were).
    ///
    /// [`demand::delay_one_departure`]: super::demand::delay_one_departure
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placebo_shift: Option<f64>,
    /// Which cars a placebo run delays by `placebo_shift` (left out of the
    /// JSON when it is the default, one car).
    #[serde(default, skip_serializing_if = "PlaceboCars::is_one")]
    pub placebo_cars: PlaceboCars,
}

/// Which cars a placebo run ([`RunSpec::placebo_shift`]) delays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaceboCars {
    /// One car, the first at or after the analysis start with room before
    /// the next ([`demand::delay_one_departure`]).
    ///
    /// [`demand::delay_one_departure`]: super::demand::delay_one_departure
    #[default]
    One,
    /// Each smart car from the analysis start with probability 1/2
    /// ([`demand::delay_smart_departures`]): as many cars as the advice
    /// can reach, none of them told anything.
    ///
    /// [`demand::delay_smart_departures`]: super::demand::delay_smart_departures
    Smart,
}

impl PlaceboCars {
    fn is_one(&self) -> bool {
        *self == PlaceboCars::One
    }
}

/// FNV-1a 64 of `bytes`.
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// FNV-1a 64 of `bytes`, as 16 hex digits.
fn fnv64(bytes: &[u8]) -> String {
    format!("{:016x}", fnv1a64(bytes))
}

/// The road's hash for [`RunSpec::road_hash`]: its links (id, start,
/// length, lanes) and drops, in order.
pub fn road_hash(road: &Road) -> String {
    let mut s = String::new();
    for l in &road.links {
        s += &format!("{}|{:e}|{:e}|{};", l.id, l.start, l.length, l.lanes);
    }
    for d in &road.drops {
        s += &format!("{d:?};");
    }
    fnv64(s.as_bytes())
}

impl RunSpec {
    /// The cache key: FNV-1a 64 of the canonical JSON, as 16 hex digits.
    pub fn key(&self) -> String {
        fnv64(serde_json::to_string(self).unwrap_or_default().as_bytes())
    }

    /// The baseline run whose detectors give this run's traffic parameters.
    pub fn baseline(&self) -> RunSpec {
        RunSpec {
            threshold: None,
            table_crc32: None,
            control_period: if self.reaction == Reaction::Signs {
                self.control_period
            } else {
                None
            },
            advice: AdviceMode::Replaces,
            execution: Execution::Sumo,
            training_seeds: None,
            adaptive: None,
            placebo_shift: None,
            placebo_cars: PlaceboCars::One,
            ..self.clone()
        }
    }

    /// The placebo run of this run's baseline: one car leaves one
    /// simulation step later. (SUMO inserts a car at the first step at or
    /// after its departure time, so a shift of less than a step changes
    /// nothing unless it crosses a step: of 60 runs with 0.1 s at a 0.5 s
    /// step, 59 were their baselines in every recorded figure.)
    pub fn placebo(&self) -> RunSpec {
        RunSpec {
            placebo_shift: Some(self.step),
            record_lanes: Vec::new(),
            ..self.baseline()
        }
    }

    /// The smart-car placebo run of this run's baseline: each smart car
    /// leaves one step later with probability 1/2 ([`PlaceboCars::Smart`]).
    pub fn placebo_smart(&self) -> RunSpec {
        RunSpec {
            placebo_cars: PlaceboCars::Smart,
            ..self.placebo()
        }
    }

    /// The arm's name in plot titles: `baseline`, `p_l = 0.9`, `adaptive`
    /// (whose `threshold` holds only its highest p_l), `placebo` or
    /// `placebo-smart`.
    pub fn arm_title(&self) -> String {
        match (self.threshold, &self.adaptive) {
            _ if self.placebo_shift.is_some() => match self.placebo_cars {
                PlaceboCars::One => "placebo".to_string(),
                PlaceboCars::Smart => "placebo-smart".to_string(),
            },
            (_, Some(_)) => "adaptive".to_string(),
            (Some(p), None) => format!("p_l = {p}"),
            (None, None) => "baseline".to_string(),
        }
    }

    /// A short label: `q_p=4600 r=0.4 seed=42 p_l=0.9` (the arm as in
    /// [`RunSpec::arm_title`], written without spaces).
    pub fn label(&self) -> String {
        format!(
            "q_p={} r={} seed={} {}",
            self.peak_flow,
            self.smart,
            self.seed,
            self.arm_title().replace(" = ", "=")
        )
    }
}

/// A named scenario: how plain cars react to a lane that ends, how the
/// advice combines with SUMO's own lane changing, and the driving
/// behaviour over the calibrated one ([`calibrated_behaviour`]). Flags
/// given on the command line override each part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scenario {
    /// Name (`vissim-like`, `lc2013`).
    pub name: &'static str,
    /// How plain cars react.
    pub reaction: Reaction,
    /// How advice combines with SUMO's lane changing.
    pub advice: AdviceMode,
    /// `--behaviour` pairs over the calibrated behaviour, if any.
    pub behaviour: Option<&'static str>,
}

impl Scenario {
    /// The scenario closest to the lane-drop paper's VISSIM runs, and the
    /// report's headline (docs/CASE_STUDY.md): plain cars keep an ending
    /// lane until its first sign, advice adds to SUMO's model (it can only
    /// make a departure earlier), with the recalibrated behaviour.
    pub const VISSIM_LIKE: Scenario = Scenario {
        name: "vissim-like",
        reaction: Reaction::Signs,
        advice: AdviceMode::Adds,
        behaviour: Some("lc_assertive=2.5,hgv_cc9=0.7"),
    };
    /// SUMO's own LC2013 model for plain cars throughout, and the advice
    /// replacing its strategic changes for smart cars (the first version
    /// of the study).
    pub const LC2013: Scenario = Scenario {
        name: "lc2013",
        reaction: Reaction::Lc2013,
        advice: AdviceMode::Replaces,
        behaviour: None,
    };
    /// Every named scenario.
    pub const ALL: [Scenario; 2] = [Scenario::VISSIM_LIKE, Scenario::LC2013];

    /// The scenario called `name`.
    pub fn named(name: &str) -> Result<Scenario, CaseStudyError> {
        Scenario::ALL
            .into_iter()
            .find(|s| s.name == name)
            .ok_or_else(|| {
                CaseStudyError::invalid(format!(
                    "unknown scenario `{name}`: use `vissim-like` (plain cars react at the signs, as in the paper's VISSIM runs) or `lc2013` (SUMO's own lane-change model)"
                ))
            })
    }
}

/// A named set of runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Preset {
    /// Name (`quick`, `paper`).
    pub name: &'static str,
    /// (q_p, r) cases.
    pub cases: Vec<(f64, f64)>,
    /// Thresholds p_l (besides the baseline).
    pub thresholds: Vec<f64>,
    /// An adaptive-threshold arm after the fixed ones.
    pub adaptive: Option<AdaptiveRule>,
    /// A placebo arm ([`RunSpec::placebo`]) after the others.
    pub placebo: bool,
    /// A smart-car placebo arm ([`RunSpec::placebo_smart`]) after that.
    pub placebo_smart: bool,
    /// Seeds.
    pub seeds: Vec<u64>,
}

impl Preset {
    /// The scenario the preset runs unless told otherwise: `paper` the
    /// report's headline scenario ([`Scenario::VISSIM_LIKE`]), `quick`
    /// SUMO's own model ([`Scenario::LC2013`]), a fast smoke test.
    pub fn default_scenario(&self) -> Scenario {
        if self.name == "paper" {
            Scenario::VISSIM_LIKE
        } else {
            Scenario::LC2013
        }
    }

    /// `paper`: the 9 cases × baseline and 8 thresholds × 16 seeds
    /// 42 + 5k; `quick`: 3 cases (4400/70 %, A and B) × baseline and
    /// p_l ∈ {0.99, 0.9, 0.75} × 2 seeds.
    pub fn named(name: &str) -> Result<Preset, CaseStudyError> {
        match name {
            "paper" => Ok(Preset {
                name: "paper",
                cases: PAPER_PEAK_FLOWS
                    .iter()
                    .flat_map(|&q| PAPER_SHARES.iter().map(move |&r| (q, r)))
                    .collect(),
                thresholds: PAPER_THRESHOLDS.to_vec(),
                adaptive: None,
                placebo: false,
                placebo_smart: false,
                seeds: (0..16).map(|k| 42 + 5 * k).collect(),
            }),
            "quick" => Ok(Preset {
                name: "quick",
                cases: vec![(4400.0, 0.7), CASE_A, CASE_B],
                thresholds: vec![0.99, 0.9, 0.75],
                adaptive: None,
                placebo: false,
                placebo_smart: false,
                seeds: vec![42, 47],
            }),
            _ => Err(CaseStudyError::invalid(format!(
                "unknown preset `{name}`: use `quick` (a subset, well under an hour) or `paper` (the lane-drop paper's full sweep)"
            ))),
        }
    }

    /// Keeps only the cases in `cases` (each must be one of the preset's).
    pub fn only_cases(mut self, cases: &[(f64, f64)]) -> Result<Preset, CaseStudyError> {
        for c in cases {
            if !self.cases.contains(c) {
                return Err(CaseStudyError::invalid(format!(
                    "case q_p={} r={} is not in preset `{}`; its cases are {}",
                    c.0,
                    c.1,
                    self.name,
                    self.cases
                        .iter()
                        .map(|c| format!("{}:{}", c.0, c.1))
                        .collect::<Vec<_>>()
                        .join(",")
                )));
            }
        }
        self.cases.retain(|c| cases.contains(c));
        Ok(self)
    }

    /// Columns of a report of this preset: the baseline, each threshold,
    /// then the adaptive, the placebo and the smart-car placebo arm where
    /// there are.
    pub fn columns(&self) -> usize {
        self.thresholds.len()
            + 1
            + usize::from(self.adaptive.is_some())
            + usize::from(self.placebo)
            + usize::from(self.placebo_smart)
    }

    /// The columns where the adaptive arm and the first placebo arm are
    /// (or would be): after the baseline and the thresholds, the placebo
    /// after the adaptive arm where there is one.
    fn arm_columns(&self) -> (usize, usize) {
        let adaptive = self.thresholds.len() + 1;
        (adaptive, adaptive + usize::from(self.adaptive.is_some()))
    }

    /// The column of `spec`'s arm in a report of this preset ([`Preset::columns`]),
    /// or `None` where the preset has no such arm.
    pub fn column_of(&self, spec: &RunSpec) -> Option<usize> {
        let (adaptive, placebo) = self.arm_columns();
        match spec.threshold {
            _ if spec.placebo_shift.is_some() => match spec.placebo_cars {
                PlaceboCars::One => self.placebo.then_some(placebo),
                PlaceboCars::Smart => self
                    .placebo_smart
                    .then_some(placebo + usize::from(self.placebo)),
            },
            _ if spec.adaptive.is_some() => self.adaptive.is_some().then_some(adaptive),
            None => Some(0),
            Some(p) => self.thresholds.iter().position(|&t| t == p).map(|j| j + 1),
        }
    }

    /// The name of column `j` ([`Preset::column_of`]): `baseline`, the
    /// threshold (`0.9`), `adaptive`, `placebo` or `placebo-smart`.
    pub fn column_name(&self, j: usize) -> String {
        let (adaptive, placebo) = self.arm_columns();
        match j {
            0 => "baseline".into(),
            _ if j < adaptive => format!("{}", self.thresholds[j - 1]),
            _ if j < placebo => "adaptive".into(),
            _ if j == placebo && self.placebo => "placebo".into(),
            _ => "placebo-smart".into(),
        }
    }

    /// Keeps the first `n` seeds.
    pub fn first_seeds(mut self, n: usize) -> Preset {
        self.seeds.truncate(n.max(1));
        self
    }

    /// Every run: baselines first, then controlled runs. Cases A and B
    /// record time-space data on their first seed.
    pub fn runs(&self, base: &RunSpec) -> Vec<RunSpec> {
        let mut out = Vec::new();
        let arms = std::iter::once((None, None))
            .chain(self.thresholds.iter().map(|&p| (Some(p), None)))
            .chain(self.adaptive.map(|r| (Some(r.p_high), Some(r))));
        for (threshold, adaptive) in arms {
            for &(q, r) in &self.cases {
                for (k, &seed) in self.seeds.iter().enumerate() {
                    let record = k == 0 && [CASE_A, CASE_B].contains(&(q, r));
                    let spec = RunSpec {
                        peak_flow: q,
                        smart: r,
                        seed,
                        threshold,
                        adaptive,
                        record_lanes: if record {
                            RECORDED_LANES.to_vec()
                        } else {
                            Vec::new()
                        },
                        ..base.clone()
                    };
                    // A baseline arm is exactly the baseline of its
                    // controlled runs (one rule: RunSpec::baseline).
                    out.push(if threshold.is_some() {
                        spec
                    } else {
                        spec.baseline()
                    });
                }
            }
        }
        // The baselines come first (the first arm above), one per case
        // and seed; each placebo arm perturbs them in that order.
        let baselines = self.cases.len() * self.seeds.len();
        let placebos = [
            self.placebo
                .then_some(RunSpec::placebo as fn(&RunSpec) -> RunSpec),
            self.placebo_smart.then_some(RunSpec::placebo_smart),
        ];
        for perturb in placebos.into_iter().flatten() {
            for i in 0..baselines {
                let run = perturb(&out[i]);
                out.push(run);
            }
        }
        out
    }
}

/// Sums for the mean, standard deviation and maximum of delays, so that
/// runs can be pooled exactly.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Vehicles.
    pub n: u64,
    /// Sum of delays (s).
    pub sum: f64,
    /// Sum of squared delays (s²).
    pub sum_sq: f64,
    /// Largest delay (s); 0 when empty.
    pub max: f64,
}

impl Stats {
    /// Adds one delay.
    pub fn push(&mut self, x: f64) {
        self.max = if self.n == 0 { x } else { self.max.max(x) };
        self.n += 1;
        self.sum += x;
        self.sum_sq += x * x;
    }

    /// Pools two sets.
    pub fn merge(&mut self, o: &Stats) {
        if o.n == 0 {
            return;
        }
        self.max = if self.n == 0 {
            o.max
        } else {
            self.max.max(o.max)
        };
        self.n += o.n;
        self.sum += o.sum;
        self.sum_sq += o.sum_sq;
    }

    /// Mean (s); `None` when empty.
    pub fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }

    /// Population standard deviation (s); `None` when empty.
    pub fn sd(&self) -> Option<f64> {
        let m = self.mean()?;
        Some((self.sum_sq / self.n as f64 - m * m).max(0.0).sqrt())
    }
}

/// What the advisor did in a controlled run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ControlCounts {
    /// Advisor evaluations.
    pub evaluations: u64,
    /// Lane changes commanded.
    pub commanded: u64,
    /// Evaluations held back by the safety check.
    pub held_back: u64,
    /// Smart cars released to leave their lane.
    pub advised_vehicles: u64,
    /// Times a car was re-armed for a further lane end.
    #[serde(default)]
    pub rearmed: u64,
}

/// The result of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// What was run.
    pub spec: RunSpec,
    /// Vehicles generated.
    pub vehicles: u64,
    /// Delays of vehicles that left the section in the analysis period.
    pub analysis: Stats,
    /// The same per 900 s interval of exit, from the analysis start.
    pub intervals: Vec<Stats>,
    /// Vehicles that entered the section before the end of the analysis
    /// period but had not left it at the end (in no delay statistic).
    pub unfinished: u64,
    /// Vehicles reported colliding or teleported.
    pub trouble: Vec<String>,
    /// Collisions SUMO reported.
    #[serde(default)]
    pub collisions: u64,
    /// Teleports SUMO reported.
    #[serde(default)]
    pub teleports: u64,
    /// SUMO's teleport and collision warnings.
    pub sumo_warnings: Vec<String>,
    /// Fitted traffic parameters (CSV of `fit-traffic`; baselines only).
    pub traffic_csv: Option<String>,
    /// The advisor's counts (controlled runs only).
    pub control: Option<ControlCounts>,
    /// Time-space records of the spec's lanes.
    pub time_space: Option<TimeSpace>,
    /// Wall time of the simulation (s), SUMO and controller.
    pub wall_s: f64,
}

/// The result cache: one JSON file per run key, `<dir>/runs/<key>.json`,
/// and the packs of earlier results in `<dir>/packs/` ([`crate::pack`]),
/// read in place. A loose file comes before a packed record of the same
/// key.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
    packs: std::sync::Arc<Packs>,
}

/// What [`Cache::pack`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Packed {
    /// The pack written (`None` when there was nothing to pack).
    pub file: Option<PathBuf>,
    /// Runs moved into it.
    pub runs: usize,
    /// Loose files removed because a pack already held the same record.
    pub already_packed: usize,
}

/// Whether `name` can name a file on every system without quoting: one or
/// more ASCII letters, digits, `-` and `_` (pack and network names).
pub fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl Cache {
    /// The cache in `dir` (created when a result is stored), with its
    /// packs read: a damaged pack is an error naming it.
    pub fn new(dir: &Path) -> Result<Cache, CaseStudyError> {
        Ok(Cache {
            dir: dir.to_path_buf(),
            packs: std::sync::Arc::new(Packs::open(dir)?),
        })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, spec: &RunSpec) -> PathBuf {
        self.dir.join("runs").join(format!("{}.json", spec.key()))
    }

    /// The stored result of `spec`, if any. A record that does not parse,
    /// or whose spec differs (a hash collision), is an error naming its
    /// file.
    pub fn get(&self, spec: &RunSpec) -> Result<Option<RunRecord>, CaseStudyError> {
        let p = self.path(spec);
        let loose = match std::fs::read_to_string(&p) {
            Ok(t) => Some(t),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(CaseStudyError::io("read", &p, e)),
        };
        let (text, file) = match &loose {
            Some(t) => (t.as_str(), p.as_path()),
            None => match self.packs.get(&spec.key()) {
                Some(hit) => hit,
                None => return Ok(None),
            },
        };
        let r: RunRecord =
            serde_json::from_str(text).map_err(|e| CaseStudyError::DamagedRecord {
                path: file.to_path_buf(),
                source: e,
            })?;
        if r.spec != *spec {
            return Err(CaseStudyError::invalid(format!(
                "cached result {} belongs to another run ({}); delete it",
                file.display(),
                r.spec.label()
            )));
        }
        Ok(Some(r))
    }

    /// The stored result of `spec` or of the same run with the other
    /// choice of recorded lanes (none, or [`RECORDED_LANES`]): recording
    /// lanes for the time-space plots only observes, so both have the same
    /// delays, collisions and teleports, and either serves the tables. The
    /// exact run comes first; the record returned keeps its own spec (and
    /// time-space data only if it recorded).
    pub fn get_same_run(&self, spec: &RunSpec) -> Result<Option<RunRecord>, CaseStudyError> {
        if let Some(r) = self.get(spec)? {
            return Ok(Some(r));
        }
        let other = RunSpec {
            record_lanes: if spec.record_lanes.is_empty() {
                RECORDED_LANES.to_vec()
            } else {
                Vec::new()
            },
            ..spec.clone()
        };
        self.get(&other)
    }

    /// The loose result files (`runs/*.json`), sorted.
    fn loose_files(&self) -> Result<Vec<PathBuf>, CaseStudyError> {
        let dir = self.dir.join("runs");
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(CaseStudyError::io("list", dir, e)),
        };
        let mut files = Vec::new();
        for e in entries {
            let p = e.map_err(|e| CaseStudyError::io("list", &dir, e))?.path();
            if p.extension().is_some_and(|x| x == "json") {
                files.push(p);
            }
        }
        files.sort();
        Ok(files)
    }

    /// The SUMO versions of the stored results (to collect on a machine
    /// without SUMO).
    pub fn sumo_versions(&self) -> Result<std::collections::BTreeSet<String>, CaseStudyError> {
        #[derive(Deserialize)]
        struct Head {
            spec: Version,
        }
        #[derive(Deserialize)]
        struct Version {
            sumo_version: String,
        }
        let version = |t: &str| {
            serde_json::from_str::<Head>(t)
                .ok()
                .map(|h| h.spec.sumo_version)
        };
        let mut out: std::collections::BTreeSet<String> = self
            .packs
            .records()
            .filter_map(|(_, t)| version(t))
            .collect();
        for p in self.loose_files()? {
            if let Some(v) = std::fs::read_to_string(&p)
                .ok()
                .as_deref()
                .and_then(version)
            {
                out.insert(v);
            }
        }
        Ok(out)
    }

    /// Stores a result atomically, as a loose file.
    pub fn put(&self, r: &RunRecord) -> Result<(), CaseStudyError> {
        let p = self.path(&r.spec);
        let dir = self.dir.join("runs");
        std::fs::create_dir_all(&dir).map_err(|e| CaseStudyError::io("create", &dir, e))?;
        let json = serde_json::to_vec(r)?;
        Ok(lanecast::format::write_atomic(&p, &json)?)
    }

    /// Folds the loose results into a new pack `<dir>/packs/<name>.jsonl.zst`
    /// (zstd `level`) and removes them once the pack is written and read
    /// back. Each loose file must hold a whole run record, named by its
    /// key; one that a pack already holds is removed if it is the same
    /// record and an error if it differs. An existing pack of that name is
    /// never replaced.
    pub fn pack(&self, name: &str, level: i32) -> Result<Packed, CaseStudyError> {
        if !is_plain_name(name) {
            return Err(CaseStudyError::invalid(format!(
                "pack name `{name}`: use letters, digits, `-` and `_`, e.g. block-10"
            )));
        }
        let file = self
            .dir
            .join(pack::PACKS)
            .join(format!("{name}{}", pack::EXTENSION));
        if file.exists() {
            return Err(CaseStudyError::invalid(format!(
                "{} exists; choose another pack name",
                file.display()
            )));
        }
        let mut texts = Vec::new();
        let mut already = Vec::new();
        for p in self.loose_files()? {
            let text =
                std::fs::read_to_string(&p).map_err(|e| CaseStudyError::io("read", &p, e))?;
            // A whole record, or nothing is packed.
            serde_json::from_str::<RunRecord>(&text).map_err(|e| {
                CaseStudyError::DamagedRecord {
                    path: p.clone(),
                    source: e,
                }
            })?;
            // The key is the file's name, under which `get` finds it (a
            // record's spec is checked against the one asked for there).
            let key = match p.file_stem().and_then(|s| s.to_str()) {
                Some(k) if !k.is_empty() && k.bytes().all(|b| b.is_ascii_alphanumeric()) => {
                    k.to_string()
                }
                _ => {
                    return Err(CaseStudyError::invalid(format!(
                        "{} is not named by a run key (letters and digits); rename or delete it",
                        p.display()
                    )));
                }
            };
            match self.packs.get(&key) {
                Some((packed, _)) if packed == text => already.push(p),
                Some((_, pack)) => {
                    return Err(CaseStudyError::invalid(format!(
                        "{} differs from the record of the same run in {}; delete one of them",
                        p.display(),
                        pack.display()
                    )));
                }
                None => texts.push((key, text, p)),
            }
        }
        let mut packed = Packed {
            file: None,
            runs: texts.len(),
            already_packed: already.len(),
        };
        if !texts.is_empty() {
            let bytes = pack::encode(
                texts.iter().map(|(k, t, _)| (k.as_str(), t.as_str())),
                level,
            )?;
            let dir = self.dir.join(pack::PACKS);
            std::fs::create_dir_all(&dir).map_err(|e| CaseStudyError::io("create", &dir, e))?;
            lanecast::format::write_atomic(&file, &bytes)?;
            // Read back before anything is removed: the new pack alone
            // (the others were read when the cache was opened).
            let check = Packs::read(&file)?;
            for (key, text, _) in &texts {
                if check.get(key).map(|(t, _)| t) != Some(text.as_str()) {
                    return Err(CaseStudyError::invalid(format!(
                        "the new pack {} does not give back run {key}; the loose files are kept",
                        file.display()
                    )));
                }
            }
            packed.file = Some(file);
        }
        for p in texts.iter().map(|(_, _, p)| p).chain(&already) {
            std::fs::remove_file(p).map_err(|e| CaseStudyError::io("remove", p, e))?;
        }
        Ok(packed)
    }
}

/// The run keys being run now in this process, so that two jobs that need
/// the same run (two controlled runs of one case need the same training
/// baselines) do not run it twice at once in one work folder — the first
/// to finish removed the files the other was still to read.
#[derive(Debug, Default)]
pub struct InFlight {
    keys: std::sync::Mutex<std::collections::HashSet<String>>,
    done: std::sync::Condvar,
}

/// A claim on a run key ([`InFlight::claim`]), released when dropped.
#[derive(Debug)]
pub struct Claim<'a> {
    in_flight: &'a InFlight,
    key: String,
}

impl InFlight {
    /// Claims `key`, first waiting while another thread holds it.
    pub fn claim(&self, key: &str) -> Claim<'_> {
        let mut keys = self.keys.lock().unwrap_or_else(|e| e.into_inner());
        while keys.contains(key) {
            keys = self.done.wait(keys).unwrap_or_else(|e| e.into_inner());
        }
        keys.insert(key.to_string());
        Claim {
            in_flight: self,
            key: key.to_string(),
        }
    }
}

impl Drop for Claim<'_> {
    fn drop(&mut self) {
        let mut keys = self
            .in_flight
            .keys
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        keys.remove(&self.key);
        self.in_flight.done.notify_all();
    }
}

/// Everything a run needs besides its spec: simulator, road, network,
/// table and folders.
#[derive(Debug)]
pub struct Context {
    sumo: PathBuf,
    road: Road,
    net: PathBuf,
    table: Table,
    work: PathBuf,
    cache: Cache,
    sumo_version: String,
    in_flight: InFlight,
}

impl Context {
    /// Finds SUMO, checks the road (it must have a lane drop), builds the
    /// network once into a folder of this context's own under `work`, and
    /// opens the cache.
    ///
    /// Several contexts — several `case-study run` processes on one cache —
    /// may share `work`: each builds its network and runs SUMO in its own
    /// subfolder (`work/PID-N`), so none reads a file another is writing
    /// or removes files another still needs; two processes that need the
    /// same run at once both run it, and the cache keeps one record (it is
    /// written atomically, and both are the same but for the wall time).
    /// The subfolder is removed when the context is dropped, unless a
    /// failed run's files are kept in it; the folders of processes killed
    /// before they could clean up are removed here once they have been
    /// quiet for an hour ([`remove_stale_folders`]).
    pub fn new(
        road: Road,
        table: Table,
        cache: &Path,
        work: &Path,
    ) -> Result<Context, CaseStudyError> {
        if road.drops.is_empty() {
            return Err(CaseStudyError::invalid(format!(
                "road `{}` has no lane drop: the case study needs a lane that ends (give each link its lane count; a later link with fewer lanes makes a drop)",
                road.name
            )));
        }
        let sumo_bin = sumo::find("sumo")?;
        let netconvert = sumo::find("netconvert")?;
        let sumo_version = sumo_version(&sumo_bin)?;
        remove_stale_folders(work, STALE_AFTER);
        let work = private_folder(work);
        let net_dir = work.join(NETWORK_FOLDER);
        std::fs::create_dir_all(&net_dir).map_err(|e| CaseStudyError::io("create", &net_dir, e))?;
        let net = network::build(
            &road,
            network::SPEED_LIMIT_70_MPH,
            &net_dir,
            "road",
            &netconvert,
        )
        .inspect_err(|_| {
            let _ = std::fs::remove_dir_all(&work);
        })?;
        Ok(Context {
            sumo: sumo_bin,
            road,
            net,
            table,
            work,
            cache: Cache::new(cache)?,
            sumo_version,
            in_flight: InFlight::default(),
        })
    }

    /// The base spec of a sweep with this table and SUMO ([`base_spec`]).
    pub fn base_spec(&self) -> RunSpec {
        RunSpec {
            road_hash: road_hash(&self.road),
            ..base_spec(&self.sumo_version, self.table.header().payload_crc32)
        }
    }

    /// The cache.
    pub fn cache(&self) -> &Cache {
        &self.cache
    }

    /// This context's own work folder: the network (in `network/`), and the
    /// SUMO files of each run while it runs (kept after a failed run).
    pub fn work(&self) -> &Path {
        &self.work
    }

    /// The result of `spec`: from the cache, or run now and cached. A
    /// controlled run first gets its baseline the same way.
    ///
    /// Jobs on several threads may need the same run (the training
    /// baselines of a case): one runs it, the others wait for it and take
    /// it from the cache. (A controlled run claims its own key, then its
    /// baselines'; a baseline needs no other run, so claims never wait in
    /// a cycle.)
    ///
    /// A run that records no lanes is also served by the same run that
    /// recorded them ([`Cache::get_same_run`]); one that records lanes
    /// needs its own record, which holds the time-space data.
    pub fn result(&self, spec: &RunSpec) -> Result<(RunRecord, bool), CaseStudyError> {
        let cached = |spec: &RunSpec| {
            if spec.record_lanes.is_empty() {
                self.cache.get_same_run(spec)
            } else {
                self.cache.get(spec)
            }
        };
        if let Some(r) = cached(spec)? {
            return Ok((r, true));
        }
        let _claim = self.in_flight.claim(&spec.key());
        if let Some(r) = cached(spec)? {
            return Ok((r, true));
        }
        let base = match spec.threshold {
            Some(_) => Some(self.result(&spec.baseline())?.0),
            None => None,
        };
        // Training parameters: the average over the training seeds' baselines.
        let training = match (&spec.threshold, &spec.training_seeds) {
            (Some(_), Some(seeds)) => {
                if seeds.is_empty() {
                    return Err(CaseStudyError::invalid(
                        "the list of training seeds is empty",
                    ));
                }
                let mut parts = Vec::with_capacity(seeds.len());
                for &seed in seeds {
                    let b = RunSpec {
                        seed,
                        ..spec.baseline()
                    };
                    let (r, _) = self.result(&b)?;
                    let csv = r.traffic_csv.as_deref().ok_or_else(|| {
                        CaseStudyError::invalid(format!(
                            "baseline {} has no traffic parameters",
                            b.label()
                        ))
                    })?;
                    parts.push(TrafficParams::from_csv(csv).map_err(|e| {
                        CaseStudyError::Traffic {
                            what: format!("the record of baseline {}", b.label()),
                            source: e,
                        }
                    })?);
                }
                Some(TrafficParams::average(&parts))
            }
            _ => None,
        };
        let r = self.execute(spec, base.as_ref(), training)?;
        self.cache.put(&r)?;
        Ok((r, false))
    }

    fn execute(
        &self,
        spec: &RunSpec,
        base: Option<&RunRecord>,
        training: Option<TrafficParams>,
    ) -> Result<RunRecord, CaseStudyError> {
        let mut demand = DemandSpec::paper(spec.peak_flow, spec.smart, spec.seed);
        demand.duration = spec.duration;
        demand.validate()?;
        if !(spec.step > 0.0 && spec.step <= 1.0) {
            return Err(CaseStudyError::invalid(format!(
                "step {} s must be in (0, 1]",
                spec.step
            )));
        }
        let mut deps = generate(&demand);
        if let Some(shift) = spec.placebo_shift {
            if !(shift > 0.0 && shift <= 1.0) || spec.threshold.is_some() {
                return Err(CaseStudyError::invalid(format!(
                    "a placebo run has no advisor and a shift in (0, 1] s, not {shift} s"
                )));
            }
            let delayed = match spec.placebo_cars {
                PlaceboCars::One => {
                    usize::from(delay_one_departure(&mut deps, ANALYSIS.0, shift).is_some())
                }
                PlaceboCars::Smart => {
                    delay_smart_departures(&mut deps, ANALYSIS.0, shift, spec.seed)
                }
            };
            if delayed == 0 {
                return Err(CaseStudyError::invalid(format!(
                    "no departure after {} s to delay for the placebo",
                    ANALYSIS.0
                )));
            }
        }
        let dir = self.work.join(spec.key());
        std::fs::create_dir_all(&dir).map_err(|e| CaseStudyError::io("create", &dir, e))?;
        let edges: Vec<String> = (0..self.road.links.len())
            .map(|i| network::edge_id(&self.road, i))
            .collect();
        let routes = dir.join("demand.rou.xml");
        std::fs::write(&routes, routes_xml(&deps, &edges, &spec.behaviour))
            .map_err(|e| CaseStudyError::io("write", &routes, e))?;
        let setup = RunSetup {
            sumo: &self.sumo,
            road: &self.road,
            net: &self.net,
            routes: &routes,
            departures: &deps,
            behaviour: spec.behaviour,
            speed_limit: demand.speed_limit,
            step: spec.step,
            end: spec.duration,
            dir: &dir,
            record_lanes: &spec.record_lanes,
            record_from: ANALYSIS.0,
            control_period: spec.control_period.unwrap_or(spec.step),
        };
        let (outcome, control, traffic_csv) = match (spec.threshold, base) {
            (None, _) => {
                let o = run::baseline_with(&setup, spec.reaction)?;
                let params = TrafficParams::fit(&o.detector_csv, INTERVAL_S, 30).map_err(|e| {
                    CaseStudyError::Traffic {
                        what: "the baseline's detectors".into(),
                        source: e,
                    }
                })?;
                let csv = params.to_csv();
                (o, None, Some(csv))
            }
            (Some(p), Some(base)) => {
                let csv = base.traffic_csv.as_deref().ok_or_else(|| {
                    CaseStudyError::invalid(format!(
                        "baseline {} has no traffic parameters",
                        base.spec.label()
                    ))
                })?;
                let params = match training {
                    Some(t) => t,
                    None => TrafficParams::from_csv(csv).map_err(|e| CaseStudyError::Traffic {
                        what: format!("the record of baseline {}", base.spec.label()),
                        source: e,
                    })?,
                };
                let view = self.table.view();
                let config = AdvisorConfig {
                    threshold: p,
                    ..AdvisorConfig::default()
                };
                let mut advisor = Advisor::new(&view, self.road.clone(), params, config);
                let c = run::controlled_with(
                    &setup,
                    Some(&mut advisor),
                    spec.seed,
                    run::ControlOptions {
                        advice: spec.advice,
                        execution: spec.execution,
                        reaction: spec.reaction,
                        adaptive: spec.adaptive,
                    },
                )?;
                let counts = ControlCounts {
                    evaluations: c.evaluations,
                    commanded: c.commanded,
                    held_back: c.held_back,
                    advised_vehicles: c.advised_vehicles as u64,
                    rearmed: c.rearmed,
                };
                (c.outcome, Some(counts), None)
            }
            (Some(_), None) => {
                return Err(CaseStudyError::invalid(
                    "a controlled run needs its baseline",
                ));
            }
        };
        let end = ANALYSIS.1.min(spec.duration);
        let (analysis, intervals, finished) = by_exit(&outcome.delays, end);
        let departed = deps.iter().filter(|d| d.time < end).count() as u64;
        let record = RunRecord {
            spec: spec.clone(),
            vehicles: deps.len() as u64,
            analysis,
            intervals,
            unfinished: departed.saturating_sub(finished),
            trouble: outcome.trouble.clone(),
            collisions: outcome.collisions,
            teleports: outcome.teleports,
            sumo_warnings: outcome.warnings.clone(),
            traffic_csv,
            control,
            time_space: outcome.time_space,
            wall_s: outcome.wall_s,
        };
        // The run folder holds SUMO's raw outputs (tens of MB); the record
        // has what the report needs.
        let _ = std::fs::remove_dir_all(&dir);
        Ok(record)
    }
}

impl Drop for Context {
    /// Removes the network and then the work folder, which is left in
    /// place while a failed run's files are in it.
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(self.work.join(NETWORK_FOLDER));
        let _ = std::fs::remove_dir(&self.work);
    }
}

/// The subfolder of a context's work folder that holds its network (run
/// folders are named by run key, 16 hex digits, so never clash with it).
const NETWORK_FOLDER: &str = "network";

/// A subfolder of `work` that no other context, in this process or
/// another, uses: `PID-N`.
fn private_folder(work: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    work.join(format!("{}-{n}", std::process::id()))
}

/// How long a dead process's work folder is left alone before
/// [`remove_stale_folders`] removes it.
const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(3600);

/// Removes the work folders (`PID-N`) of contexts whose process was killed
/// before it could clean up: a folder whose process is not running (on
/// Linux, no `/proc/PID`), that still holds its `network/` subfolder (a
/// context that ended removes it first, so a folder kept for a failed
/// run's files has none and is left alone), and in which nothing was
/// modified for `quiet` (a process in another PID namespace sharing the
/// folder keeps writing run files). Without `/proc` nothing is removed.
/// Returns the folders removed; errors only skip a folder.
pub fn remove_stale_folders(work: &Path, quiet: std::time::Duration) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    if !Path::new("/proc/self").exists() {
        return removed;
    }
    let Ok(entries) = std::fs::read_dir(work) else {
        return removed;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.split_once('-'))
            .filter(|(_, n)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|(p, _)| p.parse::<u32>().ok())
        else {
            continue;
        };
        let dir = entry.path();
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if !is_dir
            || pid == std::process::id()
            || Path::new(&format!("/proc/{pid}")).exists()
            || !dir.join(NETWORK_FOLDER).is_dir()
            || !quiet_for(&dir, quiet)
        {
            continue;
        }
        if std::fs::remove_dir_all(&dir).is_ok() {
            log::info!(
                "removed the work folder {} of a process that ended without cleaning up",
                dir.display()
            );
            removed.push(dir);
        }
    }
    removed
}

/// Whether nothing in `dir` and its subfolders (two levels: the run
/// folders and the network) was modified for `quiet`.
fn quiet_for(dir: &Path, quiet: std::time::Duration) -> bool {
    let recent = |p: &Path| {
        std::fs::symlink_metadata(p)
            .and_then(|m| m.modified())
            .map_or(true, |t| t.elapsed().map_or(true, |age| age < quiet))
    };
    if recent(dir) {
        return false;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    for e in entries.flatten() {
        let p = e.path();
        if recent(&p) {
            return false;
        }
        if e.file_type().is_ok_and(|t| t.is_dir())
            && let Ok(inner) = std::fs::read_dir(&p)
            && inner.flatten().any(|f| recent(&f.path()))
        {
            return false;
        }
    }
    true
}

/// The delays of the vehicles that left the section in the analysis period
/// (up to `end`), pooled and per 900 s interval of exit, and how many
/// vehicles left the section before `end` at all.
pub fn by_exit(delays: &[run::Delay], end: f64) -> (Stats, Vec<Stats>, u64) {
    let mut analysis = Stats::default();
    let n_int = ((ANALYSIS.1 - ANALYSIS.0) / INTERVAL_S).ceil() as usize;
    let mut intervals = vec![Stats::default(); n_int];
    let mut finished = 0u64;
    for d in delays {
        if d.exit < end {
            finished += 1;
        }
        if d.exit >= ANALYSIS.0 && d.exit < end {
            analysis.push(d.delay);
            let k = ((d.exit - ANALYSIS.0) / INTERVAL_S) as usize;
            intervals[k.min(n_int - 1)].push(d.delay);
        }
    }
    (analysis, intervals, finished)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Claims on one key are held by one thread at a time; claims on
    /// different keys do not wait for each other.
    #[test]
    fn a_run_key_is_run_by_one_job_at_a_time() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let in_flight = InFlight::default();
        let (holding, most) = (AtomicUsize::new(0), AtomicUsize::new(0));
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| {
                    for _ in 0..20 {
                        let _c = in_flight.claim("same");
                        let now = holding.fetch_add(1, Ordering::SeqCst) + 1;
                        most.fetch_max(now, Ordering::SeqCst);
                        std::thread::sleep(std::time::Duration::from_millis(1));
                        holding.fetch_sub(1, Ordering::SeqCst);
                    }
                });
            }
        });
        assert_eq!(most.load(Ordering::SeqCst), 1);
        let _a = in_flight.claim("a");
        let _b = in_flight.claim("b");
        assert_eq!(in_flight.keys.lock().unwrap().len(), 2);
        drop(_a);
        assert_eq!(in_flight.keys.lock().unwrap().len(), 1);
    }

    fn base() -> RunSpec {
        RunSpec {
            scenario_version: SCENARIO_VERSION,
            sumo_version: "Eclipse SUMO sumo 1.28.0".into(),
            peak_flow: 4600.0,
            smart: 0.4,
            seed: 42,
            threshold: None,
            behaviour: calibrated_behaviour(),
            step: 0.5,
            duration: 9000.0,
            table_crc32: Some(0x1234_5678),
            record_lanes: Vec::new(),
            control_period: Some(1.0),
            advice: AdviceMode::Replaces,
            execution: Execution::Sumo,
            reaction: Reaction::Lc2013,
            adaptive: None,
            road_hash: "0123456789abcdef".into(),
            training_seeds: None,
            placebo_shift: None,
            placebo_cars: PlaceboCars::One,
        }
    }

    #[test]
    fn delays_belong_to_the_interval_of_exit() {
        let d = |entry: f64, exit: f64, delay: f64| run::Delay {
            index: 0,
            entry,
            exit,
            delay,
        };
        let delays = [
            d(1700.0, 1810.0, 1.0), // entered before the analysis period: counts
            d(1750.0, 1790.0, 9.0), // left before it: does not
            d(2650.0, 2750.0, 3.0), // entered in the first interval, left in the second
            d(8850.0, 8990.0, 5.0), // the last interval
            d(8900.0, 9000.0, 7.0), // left at the end: not in the period
        ];
        let (all, per, finished) = by_exit(&delays, 9000.0);
        assert_eq!((all.n, all.sum, all.max), (3, 9.0, 5.0));
        assert_eq!(per.len(), 8);
        assert_eq!((per[0].n, per[0].sum), (1, 1.0));
        assert_eq!((per[1].n, per[1].sum), (1, 3.0));
        assert_eq!((per[7].n, per[7].sum), (1, 5.0));
        assert_eq!(per[2..7].iter().map(|s| s.n).sum::<u64>(), 0);
        assert_eq!(finished, 4);
        // A shortened run: its end closes the period.
        let (all, _, finished) = by_exit(&delays, 2700.0);
        assert_eq!((all.n, finished), (1, 2));
    }

    #[test]
    fn presets_have_the_papers_runs() {
        let p = Preset::named("paper").unwrap();
        let runs = p.runs(&base());
        assert_eq!(runs.len(), 9 * 9 * 16);
        let baselines = runs.iter().filter(|r| r.threshold.is_none()).count();
        assert_eq!(baselines, 9 * 16);
        // Baselines first, without a table; controlled runs with it.
        assert!(runs[..baselines].iter().all(|r| r.table_crc32.is_none()));
        assert!(runs[baselines..].iter().all(|r| r.table_crc32.is_some()));
        // Every key distinct.
        let keys: std::collections::HashSet<String> = runs.iter().map(RunSpec::key).collect();
        assert_eq!(keys.len(), runs.len());
        // Time-space records: cases A and B, first seed, all 9 variants.
        let recorded = runs.iter().filter(|r| !r.record_lanes.is_empty()).count();
        assert_eq!(recorded, 2 * 9);
        assert_eq!(
            Preset::named("quick").unwrap().runs(&base()).len(),
            3 * 4 * 2
        );
        let e = Preset::named("full").unwrap_err().to_string();
        assert!(e.contains("quick") && e.contains("paper"), "{e}");
    }

    /// The placebo arm adds one run per baseline, with its own key, no
    /// table and no recording, whose baseline is that baseline; presets
    /// without it plan exactly the runs they planned before.
    #[test]
    fn the_placebo_arm_pairs_with_the_baselines() {
        let mut p = Preset::named("quick").unwrap();
        let without = p.runs(&base());
        p.placebo = true;
        let with = p.runs(&base());
        assert_eq!(&with[..without.len()], &without[..]);
        let placebos = &with[without.len()..];
        let baselines: Vec<&RunSpec> = without.iter().filter(|r| r.threshold.is_none()).collect();
        assert_eq!(placebos.len(), baselines.len());
        for (pl, b) in placebos.iter().zip(baselines) {
            assert_eq!(pl.placebo_shift, Some(base().step));
            assert_eq!(pl.threshold, None);
            assert_eq!(pl.table_crc32, None);
            assert!(pl.record_lanes.is_empty());
            let unrecorded = RunSpec {
                record_lanes: Vec::new(),
                ..(*b).clone()
            };
            assert_eq!(pl.baseline(), unrecorded);
            assert_ne!(pl.key(), b.key());
            assert_eq!(pl.arm_title(), "placebo");
            assert!(pl.label().ends_with(" placebo"), "{}", pl.label());
        }
        // Runs without a placebo serialise as before (no new field).
        let json = serde_json::to_string(&base()).unwrap();
        assert!(!json.contains("placebo"), "{json}");
        let json = serde_json::to_string(&base().placebo()).unwrap();
        assert!(json.contains("\"placebo_shift\":0.5"), "{json}");
        assert!(!json.contains("placebo_cars"), "{json}");
    }

    /// The smart-car placebo adds one run per baseline after the one-car
    /// placebo, differs from it only in the cars it delays, and has its
    /// own key, title and column.
    #[test]
    fn the_smart_placebo_arm_pairs_with_the_baselines() {
        let mut p = Preset::named("quick").unwrap();
        p.placebo = true;
        let one = p.runs(&base());
        p.placebo_smart = true;
        let both = p.runs(&base());
        assert_eq!(&both[..one.len()], &one[..]);
        let smart = &both[one.len()..];
        let placebos: Vec<&RunSpec> = one.iter().filter(|r| r.placebo_shift.is_some()).collect();
        assert_eq!(smart.len(), placebos.len());
        assert_eq!(p.columns(), 1 + 3 + 2);
        for (s, pl) in smart.iter().zip(placebos) {
            assert_eq!(s.placebo_cars, PlaceboCars::Smart);
            assert_eq!(
                RunSpec {
                    placebo_cars: PlaceboCars::One,
                    ..s.clone()
                },
                *pl
            );
            assert_eq!(s.baseline(), pl.baseline());
            assert_ne!(s.key(), pl.key());
            assert_eq!(s.arm_title(), "placebo-smart");
            assert_eq!(p.column_of(s), Some(5));
            assert_eq!(p.column_of(pl), Some(4));
            let json = serde_json::to_string(s).unwrap();
            assert!(json.contains("\"placebo_cars\":\"smart\""), "{json}");
        }
        assert_eq!(
            (0..p.columns())
                .map(|j| p.column_name(j))
                .collect::<Vec<_>>(),
            [
                "baseline",
                "0.99",
                "0.9",
                "0.75",
                "placebo",
                "placebo-smart"
            ]
        );
        // Without the one-car placebo the smart one takes its column; a
        // preset without either has no column for them.
        p.placebo = false;
        assert_eq!(p.column_of(&smart[0]), Some(4));
        assert_eq!(p.column_name(4), "placebo-smart");
        // and its runs follow the plan without a placebo, one per
        // baseline in the baselines' order.
        let alone = p.runs(&base());
        let before = one.len() - smart.len();
        assert_eq!(&alone[..before], &one[..before]);
        assert_eq!(&alone[before..], smart);
        p.placebo_smart = false;
        assert_eq!(p.column_of(&smart[0]), None);
        assert_eq!(p.column_of(&one[0]), Some(0));
    }

    #[test]
    fn a_controlled_runs_baseline_is_the_run_that_shares_its_demand() {
        let p = Preset::named("quick").unwrap();
        let runs = p.runs(&base());
        for r in runs.iter().filter(|r| r.threshold.is_some()) {
            assert!(runs.contains(&r.baseline()), "{}", r.label());
        }
    }

    #[test]
    fn the_key_changes_with_every_field() {
        let b = base();
        let k = b.key();
        let variants = [
            RunSpec {
                scenario_version: SCENARIO_VERSION + 1,
                ..b.clone()
            },
            RunSpec {
                sumo_version: "1.27".into(),
                ..b.clone()
            },
            RunSpec {
                peak_flow: 4400.0,
                ..b.clone()
            },
            RunSpec {
                smart: 0.1,
                ..b.clone()
            },
            RunSpec {
                seed: 47,
                ..b.clone()
            },
            RunSpec {
                threshold: Some(0.9),
                ..b.clone()
            },
            RunSpec {
                behaviour: Behaviour::default(),
                ..b.clone()
            },
            RunSpec {
                step: 1.0,
                ..b.clone()
            },
            RunSpec {
                duration: 1500.0,
                ..b.clone()
            },
            RunSpec {
                table_crc32: None,
                ..b.clone()
            },
            RunSpec {
                record_lanes: vec![3],
                ..b.clone()
            },
            RunSpec {
                control_period: Some(0.5),
                advice: AdviceMode::Replaces,
                ..b.clone()
            },
            RunSpec {
                advice: AdviceMode::Adds,
                ..b.clone()
            },
            RunSpec {
                execution: Execution::Toledo,
                ..b.clone()
            },
            RunSpec {
                road_hash: "fedcba9876543210".into(),
                ..b.clone()
            },
            RunSpec {
                reaction: Reaction::Signs,
                ..b.clone()
            },
            RunSpec {
                adaptive: Some(AdaptiveRule::default()),
                ..b.clone()
            },
            RunSpec {
                training_seeds: Some(vec![42, 47]),
                ..b.clone()
            },
            RunSpec {
                placebo_shift: Some(0.5),
                ..b.clone()
            },
            RunSpec {
                placebo_cars: PlaceboCars::Smart,
                ..b.clone()
            },
            RunSpec {
                behaviour: Behaviour {
                    hgv_cc8: 3.5,
                    ..b.behaviour
                },
                ..b.clone()
            },
            RunSpec {
                behaviour: Behaviour {
                    overtake_right: false,
                    ..b.behaviour
                },
                ..b.clone()
            },
        ];
        for v in variants {
            assert_ne!(v.key(), k, "{v:?}");
        }
        // The default advice mode is left out of the JSON, so the keys of
        // runs cached before the mode existed still match.
        assert!(!serde_json::to_string(&b).unwrap().contains("advice"));
        assert_eq!(b.clone().key(), k);
    }

    #[test]
    fn pooled_stats_equal_the_stats_of_all_values() {
        let xs: Vec<f64> = (0..100)
            .map(|i| (i as f64 * 0.37).sin() * 50.0 + 60.0)
            .collect();
        let mut all = Stats::default();
        let (mut a, mut b) = (Stats::default(), Stats::default());
        for (i, &x) in xs.iter().enumerate() {
            all.push(x);
            if i % 3 == 0 { a.push(x) } else { b.push(x) }
        }
        a.merge(&b);
        assert_eq!(a.n, all.n);
        assert!((a.mean().unwrap() - all.mean().unwrap()).abs() < 1e-12);
        assert!((a.sd().unwrap() - all.sd().unwrap()).abs() < 1e-9);
        assert_eq!(a.max, all.max);
        let mean = xs.iter().sum::<f64>() / 100.0;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 100.0).sqrt();
        assert!((all.sd().unwrap() - sd).abs() < 1e-9);
        assert_eq!(Stats::default().mean(), None);
    }

    /// Only the folders of dead processes that never cleaned up and have
    /// been quiet go; a failed run's kept folder, a live process's folder,
    /// a recent one and anything not named `PID-N` stay.
    #[test]
    #[cfg(target_os = "linux")]
    fn stale_work_folders_of_killed_processes_are_removed() {
        use std::time::{Duration, SystemTime};
        let work = std::env::temp_dir().join(format!("lanecast-stale-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&work);
        // A PID above Linux's largest (2^22) is never running.
        let dead = 4_194_400u32;
        let age = |p: &Path, d: Duration| {
            let t = SystemTime::now() - d;
            let f = std::fs::File::open(p).unwrap();
            f.set_modified(t).unwrap();
        };
        let make = |name: &str, network: bool, old: bool| {
            let dir = work.join(name);
            let run = dir.join("0123456789abcdef");
            std::fs::create_dir_all(&run).unwrap();
            std::fs::write(run.join("sumo.log"), b"x").unwrap();
            if network {
                std::fs::create_dir_all(dir.join(NETWORK_FOLDER)).unwrap();
                std::fs::write(dir.join(NETWORK_FOLDER).join("road.net.xml"), b"x").unwrap();
            }
            if old {
                let two_hours = Duration::from_secs(7200);
                for p in [run.join("sumo.log"), run.clone()] {
                    age(&p, two_hours);
                }
                if network {
                    let n = dir.join(NETWORK_FOLDER);
                    age(&n.join("road.net.xml"), two_hours);
                    age(&n, two_hours);
                }
                age(&dir, two_hours);
            }
            dir
        };
        let killed = make(&format!("{dead}-0"), true, true);
        let failed = make(&format!("{dead}-1"), false, true);
        let recent = make(&format!("{dead}-2"), true, false);
        let alive = make(&format!("{}-7", std::process::id()), true, true);
        let init = make("1-0", true, true);
        let other = make(&format!("{dead}-x"), true, true);
        let removed = remove_stale_folders(&work, Duration::from_secs(3600));
        assert_eq!(removed, vec![killed.clone()]);
        assert!(!killed.exists());
        for kept in [&failed, &recent, &alive, &init, &other] {
            assert!(kept.exists(), "{} was removed", kept.display());
        }
        assert!(remove_stale_folders(&work.join("missing"), Duration::ZERO).is_empty());
        let _ = std::fs::remove_dir_all(&work);
    }

    /// An adaptive run is titled as such, not by the p_l its spec holds.
    #[test]
    fn arms_are_titled_by_what_they_are() {
        let spec = base();
        assert_eq!(spec.arm_title(), "baseline");
        let fixed = RunSpec {
            threshold: Some(0.9),
            ..spec.clone()
        };
        assert_eq!(fixed.arm_title(), "p_l = 0.9");
        let rule = AdaptiveRule::default();
        let adaptive = RunSpec {
            threshold: Some(rule.p_high),
            adaptive: Some(rule),
            ..spec.clone()
        };
        assert_eq!(adaptive.arm_title(), "adaptive");
        assert!(
            spec.label().ends_with(" seed=42 baseline"),
            "{}",
            spec.label()
        );
        assert!(fixed.label().ends_with(" p_l=0.9"), "{}", fixed.label());
        assert!(
            adaptive.label().ends_with(" adaptive"),
            "{}",
            adaptive.label()
        );
    }

    /// A baseline's record of `spec` with one delay of 12.5 s.
    fn record(spec: RunSpec) -> RunRecord {
        let mut stats = Stats::default();
        stats.push(12.5);
        RunRecord {
            spec,
            vehicles: 10,
            analysis: stats,
            intervals: vec![stats; 8],
            unfinished: 0,
            trouble: Vec::new(),
            collisions: 0,
            teleports: 0,
            sumo_warnings: Vec::new(),
            traffic_csv: Some("x".into()),
            control: None,
            time_space: None,
            wall_s: 1.0,
        }
    }

    #[test]
    fn the_cache_round_trips_and_refuses_damage() {
        let dir = std::env::temp_dir().join(format!("lanecast-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cache = Cache::new(&dir).unwrap();
        let spec = base();
        assert_eq!(cache.get(&spec).unwrap(), None);
        let r = record(spec.clone());
        cache.put(&r).unwrap();
        assert_eq!(cache.get(&spec).unwrap(), Some(r.clone()));
        // The same run recording lanes stands in for it, and it for that
        // run; another seed does not.
        let recording = RunSpec {
            record_lanes: RECORDED_LANES.to_vec(),
            ..spec.clone()
        };
        assert_eq!(cache.get(&recording).unwrap(), None);
        assert_eq!(cache.get_same_run(&recording).unwrap(), Some(r.clone()));
        let r2 = RunRecord {
            spec: recording.clone(),
            ..r.clone()
        };
        cache.put(&r2).unwrap();
        assert_eq!(cache.get_same_run(&spec).unwrap(), Some(r.clone()));
        assert_eq!(cache.get_same_run(&recording).unwrap(), Some(r2.clone()));
        let other_seed = RunSpec {
            seed: spec.seed + 1,
            ..spec.clone()
        };
        assert_eq!(cache.get_same_run(&other_seed).unwrap(), None);
        std::fs::remove_file(dir.join("runs").join(format!("{}.json", spec.key()))).unwrap();
        assert_eq!(cache.get_same_run(&spec).unwrap(), Some(r2));
        cache.put(&r).unwrap();
        let file = dir.join("runs").join(format!("{}.json", spec.key()));
        std::fs::write(&file, b"{\"spec\":").unwrap();
        let e = cache.get(&spec).unwrap_err().to_string();
        assert!(e.contains("damaged") && e.contains("delete"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `pack` moves loose results into a pack that the cache reads in
    /// place, the same records byte for byte; a loose file that a pack
    /// holds already goes, one that differs from it is refused, and
    /// damaged or misnamed files stop the pack before anything is removed.
    #[test]
    fn packed_results_are_served_as_the_loose_ones_were() {
        let dir = std::env::temp_dir().join(format!("lanecast-pack-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cache = Cache::new(&dir).unwrap();
        let record = |seed: u64| RunRecord {
            vehicles: 10 + seed,
            sumo_warnings: vec!["a \"quoted\" warning\nover two lines".into()],
            traffic_csv: Some("a,b\n1,2\n".into()),
            ..record(RunSpec { seed, ..base() })
        };
        let (a, b) = (record(1), record(2));
        cache.put(&a).unwrap();
        cache.put(&b).unwrap();
        let loose = |r: &RunRecord| dir.join("runs").join(format!("{}.json", r.spec.key()));
        let bytes = std::fs::read(loose(&a)).unwrap();
        let done = cache.pack("one", 3).unwrap();
        assert_eq!((done.runs, done.already_packed), (2, 0));
        assert!(!loose(&a).exists() && !loose(&b).exists());
        let packed = Cache::new(&dir).unwrap();
        assert_eq!(packed.get(&a.spec).unwrap(), Some(a.clone()));
        assert_eq!(packed.get(&b.spec).unwrap(), Some(b.clone()));
        assert_eq!(
            packed.packs.get(&a.spec.key()).unwrap().0.as_bytes(),
            &bytes[..]
        );
        let versions: Vec<String> = packed.sumo_versions().unwrap().into_iter().collect();
        assert_eq!(versions, std::slice::from_ref(&a.spec.sumo_version));
        // Nothing loose: nothing to pack, and the name is never reused.
        assert_eq!(packed.pack("two", 3).unwrap().file, None);
        assert!(
            packed
                .pack("one", 3)
                .unwrap_err()
                .to_string()
                .contains("exists")
        );
        assert!(packed.pack("../x", 3).is_err());
        // The same record loose again is removed; a different one refused.
        packed.put(&a).unwrap();
        let again = packed.pack("two", 3).unwrap();
        assert_eq!((again.file, again.already_packed), (None, 1));
        assert!(!loose(&a).exists());
        let changed = RunRecord {
            wall_s: 9.0,
            ..a.clone()
        };
        packed.put(&changed).unwrap();
        let e = packed.pack("two", 3).unwrap_err().to_string();
        assert!(e.contains("differs") && e.contains("one.jsonl.zst"), "{e}");
        // A loose file wins over the pack (it is what `run` just wrote).
        assert_eq!(packed.get(&a.spec).unwrap(), Some(changed));
        std::fs::remove_file(loose(&a)).unwrap();
        // A damaged loose file stops the pack and is kept.
        let c = record(3);
        packed.put(&c).unwrap();
        std::fs::write(loose(&c), b"{\"spec\":").unwrap();
        assert!(packed.pack("two", 3).is_err());
        assert!(loose(&c).exists());
        assert!(!dir.join("packs/two.jsonl.zst").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_paper_preset_runs_the_reports_scenario() {
        let paper = Preset::named("paper").unwrap();
        assert_eq!(paper.default_scenario(), Scenario::VISSIM_LIKE);
        assert_eq!(Scenario::VISSIM_LIKE.reaction, Reaction::Signs);
        assert_eq!(Scenario::VISSIM_LIKE.advice, AdviceMode::Adds);
        assert_eq!(
            Preset::named("quick").unwrap().default_scenario(),
            Scenario::LC2013
        );
        for s in Scenario::ALL {
            assert_eq!(Scenario::named(s.name).unwrap(), s);
            if let Some(b) = s.behaviour {
                assert!(calibrated_behaviour().with_overrides(b).is_ok(), "{b}");
            }
        }
        let e = Scenario::named("vissim").unwrap_err().to_string();
        assert!(e.contains("vissim-like") && e.contains("lc2013"), "{e}");
    }

    /// Under `signs` a baseline runs the controller at its controlled runs'
    /// period (and is a version-6 run); under `lc2013` it is a plain SUMO
    /// run without a control period.
    #[test]
    fn signs_baselines_keep_the_control_period() {
        let lc = RunSpec {
            threshold: Some(0.9),
            ..base()
        };
        assert_eq!(lc.baseline().control_period, None);
        let signs = RunSpec {
            reaction: Reaction::Signs,
            scenario_version: scenario_version(Reaction::Signs),
            ..lc.clone()
        };
        assert_eq!(signs.baseline().control_period, signs.control_period);
        assert!(signs.control_period.is_some());
        assert_eq!(scenario_version(Reaction::Signs), SCENARIO_VERSION + 1);
        assert_eq!(scenario_version(Reaction::Lc2013), SCENARIO_VERSION);
        let preset = Preset::named("quick").unwrap();
        for spec in preset.runs(&signs) {
            assert_eq!(
                spec.control_period,
                signs.control_period,
                "{}",
                spec.label()
            );
        }
        for spec in preset.runs(&lc) {
            assert_eq!(spec.control_period.is_some(), spec.threshold.is_some());
        }
    }
}
