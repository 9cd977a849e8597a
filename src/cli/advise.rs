//! `lanecast advise` and `lanecast fit-traffic`.

use super::{Failure, InternalContext, UsageContext, out};
use crate::advisor::road::Road;
use crate::advisor::traffic::{self, TrafficParams};
use crate::advisor::{self, Advisor, AdvisorConfig, Decision, Neighbours, SafetyRng, Vehicle};
use anyhow::anyhow;
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `lanecast advise`.
#[derive(clap::Args, Debug)]
pub struct AdviseArgs {
    /// Road file (JSON; see examples/i81.json).
    #[arg(long)]
    road: PathBuf,
    /// Traffic parameter file (CSV, as written by `lanecast fit-traffic`).
    #[arg(long)]
    params: PathBuf,
    /// Table file [default: tables/default.lct].
    #[arg(long)]
    table: Option<PathBuf>,
    /// The vehicle's lane, 0 = rightmost.
    #[arg(long)]
    lane: u32,
    /// Position along the road (m from the start of the first link).
    #[arg(long)]
    position: f64,
    /// Speed (m/s).
    #[arg(long)]
    speed: f64,
    /// Time (s), to pick the traffic interval.
    #[arg(long)]
    time: f64,
    /// Advise a lane change when P falls below this.
    #[arg(long, default_value_t = advisor::DEFAULT_THRESHOLD)]
    threshold: f64,
    /// Speed guard v_l (m/s).
    #[arg(long = "speed-guard", default_value_t = advisor::DEFAULT_SPEED_GUARD)]
    speed_guard: f64,
    /// Lane-change time (s).
    #[arg(long = "lane-change-time", default_value_t = crate::model::DEFAULT_LANE_CHANGE_TIME)]
    lane_change_time: f64,
    #[command(flatten)]
    gap: super::prob::GapArgs,
    /// Lead vehicle in the target lane for the safety check: `GAP,SPEED` (m, m/s).
    #[arg(long)]
    lead: Option<String>,
    /// Lag vehicle in the target lane for the safety check: `GAP,SPEED` (m, m/s).
    #[arg(long)]
    lag: Option<String>,
    /// Seed of the safety check's random terms.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn gap_speed(text: &str, flag: &str) -> anyhow::Result<(f64, f64)> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [g, v] = parts[..] else {
        return Err(anyhow!("--{flag} `{text}` must be GAP,SPEED, e.g. 25,30"));
    };
    let g: f64 = g
        .parse()
        .map_err(|_| anyhow!("--{flag}: gap `{g}` is not a number"))?;
    let v: f64 = v
        .parse()
        .map_err(|_| anyhow!("--{flag}: speed `{v}` is not a number"))?;
    if !(g.is_finite() && v.is_finite()) {
        return Err(anyhow!("--{flag} `{text}` must be finite"));
    }
    Ok((g, v))
}

/// Runs `lanecast advise`.
pub fn run_advise(a: AdviseArgs) -> Result<(), Failure> {
    if !(a.speed_guard.is_finite() && a.speed_guard >= 0.0) {
        return Err(Failure::Usage(anyhow!(
            "--speed-guard {} must be a finite speed of at least 0 m/s (0 turns the guard off)",
            a.speed_guard
        )));
    }
    if !(0.0..=1.0).contains(&a.threshold) {
        return Err(Failure::Usage(anyhow!(
            "--threshold {} must lie in [0, 1]",
            a.threshold
        )));
    }
    let road = super::parse_file(&a.road, Road::from_json).usage()?;
    let params = super::parse_file(&a.params, TrafficParams::from_csv).usage()?;
    let table = super::prob::load_table(a.table.as_deref()).usage()?;
    let view = table.view();
    let config = AdvisorConfig {
        threshold: a.threshold,
        speed_guard: a.speed_guard,
        gap: a.gap.rule(),
        lane_change_time: a.lane_change_time,
    };
    let mut adv = Advisor::new(&view, road, params, config);
    let vehicle = Vehicle {
        lane: a.lane,
        position: a.position,
        speed: a.speed,
        time: a.time,
    };
    let neighbours = if a.lead.is_some() || a.lag.is_some() {
        let lead = a
            .lead
            .as_deref()
            .map(|t| gap_speed(t, "lead"))
            .transpose()
            .usage()?;
        let lag = a
            .lag
            .as_deref()
            .map(|t| gap_speed(t, "lag"))
            .transpose()
            .usage()?;
        Some(Neighbours { lead, lag })
    } else {
        None
    };
    let mut rng = SafetyRng::new(a.seed);
    let advice = adv
        .advise(&vehicle, neighbours.as_ref().map(|n| (n, &mut rng)))
        .usage()?;
    let decision = match advice.decision {
        Decision::ChangeLanes => "change_lanes",
        Decision::Stay => "stay",
    };
    if a.json {
        let v = json!({
            "decision": decision,
            "reason": advice.reason.code(),
            "explanation": advice.reason.to_string(),
            "probability": advice.probability,
            "threshold": a.threshold,
            "distance_to_lane_end": advice.distance_to_lane_end,
            "lane_changes": advice.lane_changes,
            "speed_guard_applied": advice.speed_guard_applied,
        });
        out(&format!("{v}\n"))
    } else {
        let p = advice
            .probability
            .map_or("-".to_string(), |p| format!("{p:.4}"));
        out(&format!("{decision} (P = {p}, {})\n", advice.reason))
    }
}

/// Arguments of `lanecast fit-traffic`.
#[derive(clap::Args, Debug)]
pub struct FitArgs {
    /// Detector records: CSV with columns detector,lane,time_s,speed_mps.
    records: PathBuf,
    /// Output parameter file (CSV, written atomically).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Interval length (s).
    #[arg(long, default_value_t = traffic::DEFAULT_INTERVAL)]
    interval: f64,
    /// Fewest headways for a fitted interval; fewer are flagged.
    #[arg(long = "min-count", default_value_t = traffic::DEFAULT_MIN_COUNT)]
    min_count: usize,
}

/// Runs `lanecast fit-traffic`.
pub fn run_fit(a: FitArgs) -> Result<(), Failure> {
    super::check_output_path(&a.output, "output", &[&a.records]).usage()?;
    let p = super::parse_file(&a.records, |text| {
        TrafficParams::fit(text, a.interval, a.min_count)
    })
    .usage()?;
    crate::format::write_atomic(&a.output, p.to_csv().as_bytes())
        .map_err(super::cannot_write)
        .internal()?;
    let flagged = p.rows().filter(|r| r.fit.is_none()).count();
    eprintln!(
        "fitted {} intervals ({} flagged with fewer than {} headways) -> {}",
        p.rows().count(),
        flagged,
        a.min_count,
        a.output.display()
    );
    Ok(())
}
