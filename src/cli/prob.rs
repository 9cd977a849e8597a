//! `lanecast prob` and `lanecast curve`: lane-change success probabilities
//! from physical inputs.

use super::{Failure, InternalContext, UsageContext, out};
use crate::format::Table;
use crate::model::{self, Clamped, Evaluator, GapRule, Lane};
use anyhow::{anyhow, bail};
use serde_json::json;
use std::path::PathBuf;

/// The shipped table, used when `--table` is not given and the binary has
/// no bundled table.
pub const DEFAULT_TABLE: &str = "tables/default.lct";

/// The table of `--table FILE`, or without it the table built into the
/// binary (the `bundled-table` feature), or else `tables/default.lct` in
/// the working folder.
///
/// A partial table (a shard over a range of paths) is refused: every
/// command that answers from a table does so (the shard rule, README).
pub fn load_table(path: Option<&std::path::Path>) -> anyhow::Result<Table> {
    let table = load_any_table(path)?;
    require_complete(&table, path)?;
    Ok(table)
}

/// The one rule for shards: a table that counts only part of its
/// `samples_per_cell` paths carries more Monte Carlo error than its header
/// claims, so no command answers from it; `inspect` shows it and `merge`
/// adds it up.
pub fn require_complete(table: &Table, path: Option<&std::path::Path>) -> anyhow::Result<()> {
    let h = table.header();
    if h.is_complete() {
        return Ok(());
    }
    let name = path.map_or_else(|| DEFAULT_TABLE.to_string(), |p| p.display().to_string());
    Err(anyhow!(
        "{name} is a partial table (a shard: paths {}..{} of {}), whose answers would carry more Monte Carlo error than its {} paths per cell claim; merge the shards first (`lanecast merge -o FULL.lct SHARD.lct ...`) and use the merged table",
        h.path_start,
        h.path_end,
        h.samples_per_cell,
        h.samples_per_cell
    ))
}

fn load_any_table(path: Option<&std::path::Path>) -> anyhow::Result<Table> {
    match path {
        Some(p) => Table::load(p).map_err(|e| anyhow!("{e}", e = crate::error::Chain(&e))),
        None => match crate::format::bundled_table() {
            Some(t) => Ok(t),
            None => Table::load(std::path::Path::new(DEFAULT_TABLE)).map_err(|e| {
                anyhow!(
                    "{e}: this lanecast has no bundled table (built without the bundled-table feature); give --table FILE"
                )
            }),
        },
    }
}

/// Lane and behaviour flags shared by `prob` and `curve`.
#[derive(clap::Args, Debug)]
pub struct LaneArgs {
    /// Table file [default: tables/default.lct].
    #[arg(long)]
    table: Option<PathBuf>,
    /// Ego speed v1 (m/s).
    #[arg(long = "ego-speed")]
    ego_speed: f64,
    /// A target lane as `V,MU_T,SIGMA`: speed (m/s) and the lognormal
    /// parameters of its time headway (s). Repeat in the order the lanes
    /// are crossed.
    #[arg(long = "lane", required = true, allow_hyphen_values = true)]
    lanes: Vec<String>,
    #[command(flatten)]
    gap: GapArgs,
    /// Lane-change time t (s).
    #[arg(long = "lane-change-time", default_value_t = model::DEFAULT_LANE_CHANGE_TIME)]
    lane_change_time: f64,
    /// How to read between the table's nodes.
    #[arg(long, value_enum, default_value_t = super::lookup::Interp::Cubic)]
    interp: super::lookup::Interp,
}

/// The critical-gap rule g = delta·v + s0 + gap-extra, as `prob`, `curve`
/// and `advise` take it.
#[derive(clap::Args, Debug)]
pub struct GapArgs {
    /// Critical gap g = delta·v + s0 + gap-extra: delta (s).
    #[arg(long, default_value_t = model::DEFAULT_DELTA)]
    delta: f64,
    /// s0 (m).
    #[arg(long, default_value_t = model::DEFAULT_S0, allow_hyphen_values = true)]
    s0: f64,
    /// A further constant in the critical gap (m), e.g. a vehicle length.
    #[arg(long = "gap-extra", default_value_t = 0.0, allow_hyphen_values = true)]
    gap_extra: f64,
}

impl GapArgs {
    /// The rule of these flags.
    pub fn rule(&self) -> GapRule {
        GapRule {
            delta: self.delta,
            s0: self.s0,
            extra: self.gap_extra,
        }
    }
}

impl LaneArgs {
    fn lanes(&self) -> anyhow::Result<Vec<Lane>> {
        let rule = self.gap.rule();
        self.lanes
            .iter()
            .map(|text| {
                let parts: Vec<&str> = text.split(',').map(str::trim).collect();
                let [v, mu, sigma] = parts[..] else {
                    bail!("--lane `{text}` must be V,MU_T,SIGMA, e.g. --lane 33,1.1,0.6");
                };
                let num = |s: &str, what: &str| {
                    s.parse::<f64>()
                        .map_err(|_| anyhow!("--lane `{text}`: {what} `{s}` is not a number"))
                };
                Ok(Lane::new(
                    num(v, "speed")?,
                    num(mu, "mu_t")?,
                    num(sigma, "sigma")?,
                    rule,
                    self.lane_change_time,
                ))
            })
            .collect()
    }

    fn load(&self) -> anyhow::Result<Table> {
        load_table(self.table.as_deref())
    }
}

/// The model's error, with `advice` (this command's knobs) where the grid
/// of the evaluation was too long.
fn with_advice(e: crate::model::ModelError, advice: &str) -> anyhow::Error {
    use crate::model::{InputError, ModelError};
    match e {
        ModelError::BadInput(InputError::TooManyPoints(_)) => {
            anyhow!("{e}; {advice}", e = crate::error::Chain(&e))
        }
        e => anyhow!("{e}", e = crate::error::Chain(&e)),
    }
}

fn clamped_json(c: &Clamped) -> serde_json::Value {
    json!({ "mu": c.mu, "sigma": c.sigma, "d": c.d })
}

fn warn(c: &Clamped) {
    if c.any() {
        eprintln!(
            "lanecast: warning: the situation leaves the table's range ({}{}{}); values at its edge were used",
            if c.mu { "mu " } else { "" },
            if c.sigma { "sigma " } else { "" },
            if c.d { "d" } else { "" }
        );
    }
}

/// Arguments of `lanecast prob`.
#[derive(clap::Args, Debug)]
pub struct ProbArgs {
    #[command(flatten)]
    lanes: LaneArgs,
    /// Distance to the goal, e.g. the lane end (m).
    #[arg(long)]
    distance: f64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `lanecast prob`.
pub fn run_prob(a: ProbArgs) -> Result<(), Failure> {
    let lanes = a.lanes.lanes().usage()?;
    let table = a.lanes.load().usage()?;
    let view = table.view();
    let mut ev = Evaluator::new(&view).with_scheme(a.lanes.interp.into());
    let e = ev
        .probability(a.lanes.ego_speed, &lanes, a.distance)
        .map_err(|e| with_advice(e, "use a shorter --distance (several lanes use a 1 m grid)"))
        .usage()?;
    warn(&e.clamped);
    if a.json {
        let v = json!({
            "probability": e.probability,
            "distance": a.distance,
            "ego_speed": a.lanes.ego_speed,
            "lanes": lanes.iter().map(|l| json!({
                "speed": l.speed, "mu_t": l.mu_t, "sigma": l.sigma,
                "critical_gap": l.critical_gap, "lane_change_time": l.lane_change_time,
            })).collect::<Vec<_>>(),
            "clamped": clamped_json(&e.clamped),
        });
        out(&format!("{v}\n"))
    } else {
        out(&format!("{}\n", e.probability))
    }
}

/// Arguments of `lanecast curve`.
#[derive(clap::Args, Debug)]
pub struct CurveArgs {
    #[command(flatten)]
    lanes: LaneArgs,
    /// Largest distance (m).
    #[arg(long = "max-distance")]
    max_distance: f64,
    /// Grid step (m).
    #[arg(long, default_value_t = model::DEFAULT_STEP)]
    step: f64,
    /// Write a plot (.png or .svg) instead of CSV.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Runs `lanecast curve`.
pub fn run_curve(a: CurveArgs) -> Result<(), Failure> {
    let lanes = a.lanes.lanes().usage()?;
    if let Some(p) = &a.plot {
        let inputs: Vec<&std::path::Path> = a.lanes.table.iter().map(PathBuf::as_path).collect();
        crate::cli::plot::check_plot_path(p, &inputs).usage()?;
    }
    let table = a.lanes.load().usage()?;
    let view = table.view();
    let mut ev = Evaluator::new(&view).with_scheme(a.lanes.interp.into());
    let c = ev
        .curve(a.lanes.ego_speed, &lanes, a.max_distance, a.step)
        .map_err(|e| with_advice(e, "use a larger --step or a shorter --max-distance"))
        .usage()?;
    warn(&c.clamped);
    if let Some(path) = &a.plot {
        return crate::cli::plot::plot_curve(&c, path).internal();
    }
    let mut s = String::from("distance");
    for j in 0..c.by_lanes.len() {
        s += &format!(",p_{}_lanes", j + 2);
    }
    s.push('\n');
    for k in 0..c.len() {
        s += &format!("{}", c.distance(k));
        for curve in &c.by_lanes {
            s += &format!(",{}", curve[k]);
        }
        s.push('\n');
    }
    out(&s)
}
