//! `lanecast case-study`: the lane-drop paper's I-81 experiment in SUMO — run a
//! preset (resumable, cached), plan it for a cluster, collect the results
//! into tables and time-space plots.

mod timespace_plot;

use anyhow::{Context as _, anyhow};
use clap::{Args as ClapArgs, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use lanecast::advisor::road::Road;
use lanecast::cli::{Failure, InternalContext, UsageContext};
use lanecast::format::Table;
use lanecast_case_study::controller::AdviceMode;
use lanecast_case_study::controller::{AdaptiveRule, Execution, Reaction};
use lanecast_case_study::report::Report;
use lanecast_case_study::sweep::{
    self, CASE_A, CASE_B, Cache, Context, Preset, RunRecord, RunSpec, Scenario,
};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The case-study subcommands.
#[derive(Subcommand, Debug)]
pub enum CaseStudy {
    /// Run a preset (cached runs are skipped), then write the tables and plots.
    Run(RunArgs),
    /// Print one `lanecast case-study one` command per run, baselines first.
    Plan(PlanArgs),
    /// Run one run of a preset by its index in `plan`.
    One(OneArgs),
    /// Write the tables and plots from the cached results of a preset.
    Collect(CollectArgs),
    /// Fold a cache's loose results into one compressed pack, read in place.
    Pack(PackArgs),
    /// Write the SUMO network of a road (plain XML and netconvert's
    /// `.net.xml`), the one every run uses: for your own TraCI controllers,
    /// e.g. python/examples/sumo_advisor.py.
    Network(NetworkArgs),
}

/// Arguments of `lanecast case-study network`.
#[derive(ClapArgs, Debug)]
pub struct NetworkArgs {
    /// Road file (JSON).
    #[arg(long, default_value = "examples/i81.json")]
    road: PathBuf,
    /// Folder for NAME.nod.xml, NAME.edg.xml, NAME.con.xml and NAME.net.xml
    /// (created if missing; the files are written atomically).
    #[arg(long)]
    out: PathBuf,
    /// The files' base name.
    #[arg(long, default_value = "road")]
    name: String,
    /// Speed limit (m/s) [default: 70 mph, the paper's segment].
    #[arg(long)]
    speed: Option<f64>,
}

/// What every case-study command shares.
#[derive(ClapArgs, Debug, Clone)]
pub struct Common {
    /// `quick` (3 cases × baseline and 3 thresholds × 2 seeds) or `paper`
    /// (9 cases × baseline and 8 thresholds × 16 seeds).
    #[arg(long)]
    preset: String,
    /// The scenario: `vissim-like` (plain cars keep an ending lane until its
    /// first sign, as in the paper's VISSIM runs; advice adds to SUMO's own
    /// lane changing; behaviour lc_assertive=2.5,hgv_cc9=0.7) or `lc2013`
    /// (SUMO's own model throughout; advice replaces its strategic changes).
    /// --reaction, --advice and --behaviour override its parts. Default:
    /// `vissim-like` for --preset paper, the scenario of the report's
    /// headline (docs/CASE_STUDY.md) and the closest to the paper;
    /// `lc2013` for --preset quick, a fast smoke test.
    #[arg(long)]
    scenario: Option<String>,
    /// Use only the first N seeds of the preset (with --seed-start: N seeds
    /// S, S+5, S+10, …).
    #[arg(long)]
    seeds: Option<usize>,
    /// First seed of an explicit list S, S+5, … (the paper's spacing) of
    /// --seeds N seeds, instead of the preset's.
    #[arg(long, requires = "seeds", conflicts_with = "seed_list")]
    seed_start: Option<u64>,
    /// The seeds to run, e.g. 122,127,132 (instead of the preset's).
    #[arg(long, value_delimiter = ',', conflicts_with = "seeds")]
    seed_list: Option<Vec<u64>>,
    /// Where a controlled run's traffic parameters come from: `training`
    /// (the average over the baselines of --training-seeds of the same
    /// case: never the evaluated seed's own run) or `own` (its own
    /// baseline).
    #[arg(long, value_enum, default_value_t = Params::Training)]
    params: Params,
    /// The training seeds of --params training.
    #[arg(long, value_delimiter = ',', default_value = "42,47,52,57")]
    training_seeds: Vec<u64>,
    /// How plain cars react to a lane that ends: `lc2013` (SUMO's model
    /// throughout) or `signs` (VISSIM-like: they keep the ending lane,
    /// without strategic or keep-right changes, until they pass its first
    /// lane-end sign; in baselines and controlled runs alike). Default: the
    /// scenario's.
    #[arg(long, value_enum)]
    reaction: Option<ReactionArg>,
    /// How a commanded lane change is carried out: `sumo` (SUMO's own gap
    /// acceptance decides when) or `toledo` (at once, once the advisor's
    /// Toledo lead and lag gaps pass; SUMO only avoids collisions).
    #[arg(long, value_enum, default_value_t = ExecutionArg::Sumo)]
    execution: ExecutionArg,
    /// Use only these cases of the preset, as Q_P:R pairs, e.g. 4600:0.4,4800:0.7.
    #[arg(long)]
    cases: Option<String>,
    /// Only the baseline runs (e.g. to calibrate).
    #[arg(long)]
    baselines_only: bool,
    /// The arms instead of the preset's thresholds: numbers p_l and/or
    /// `adaptive`, e.g. 0.99,0.9,0.75,adaptive; `placebo` adds the
    /// baseline with one car leaving one simulation step late (no advice), which shows
    /// how far chance alone moves a paired result; `placebo-smart` the
    /// baseline with each smart car one step late with probability 1/2
    /// (no advice), chance at the size of the advice.
    #[arg(long, value_delimiter = ',')]
    thresholds: Option<Vec<String>>,
    /// Parameters of the adaptive threshold, as KEY=VALUE pairs over the
    /// defaults: zone (m), free and full (target-lane density, veh/km),
    /// low and high (p_l), queue (speed / limit), share and max_share
    /// (least and most equipped share), p_free (p_l in free flow; default:
    /// no advice there), silent_in_queue (1: no advice in a queue instead
    /// of p_l = high), smoothing (s); e.g. free=10,full=25,high=0.99.
    #[arg(long)]
    adaptive_rule: Option<String>,
    /// Driving behaviour over the calibrated one, as KEY=VALUE pairs
    /// (lc_strategic, lc_cooperative, lc_speed_gain, lc_assertive,
    /// lc_keep_right, overtake_right 0/1, lane_change_duration,
    /// hgv_cc8, hgv_cc9), e.g. lc_strategic=2,hgv_cc8=1.2; part of each
    /// run's cache key. For calibrating to another site. Default: the
    /// scenario's.
    #[arg(long)]
    behaviour: Option<String>,
    /// Result cache folder.
    #[arg(long, default_value = "case-study/cache")]
    cache: PathBuf,
    /// Probability table [default: tables/default.lct].
    #[arg(long)]
    table: Option<PathBuf>,
    /// Road file.
    #[arg(long, default_value = "examples/i81.json")]
    road: PathBuf,
    /// Simulated duration of every run (s). The paper's is 9000; a shorter
    /// one (> 1800, the start of the analysis period) is for smoke tests.
    #[arg(long, default_value_t = 9000.0)]
    duration: f64,
    /// How often the controller acts (s, a multiple of the 0.5 s step).
    #[arg(long, default_value_t = sweep::DEFAULT_CONTROL_PERIOD)]
    control_period: f64,
    /// How advice combines with SUMO's lane changing: `replaces` (the
    /// advisor alone decides when a smart car starts leaving an ending lane)
    /// or `adds` (SUMO's own model stays on; advice can only make the
    /// departure earlier). Default: the scenario's.
    #[arg(long, value_enum)]
    advice: Option<Advice>,
}

/// `--params`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Params {
    Training,
    Own,
}

/// `--reaction`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum ReactionArg {
    Lc2013,
    Signs,
}

impl From<ReactionArg> for Reaction {
    fn from(r: ReactionArg) -> Reaction {
        match r {
            ReactionArg::Lc2013 => Reaction::Lc2013,
            ReactionArg::Signs => Reaction::Signs,
        }
    }
}

/// `--execution`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum ExecutionArg {
    Sumo,
    Toledo,
}

impl From<ExecutionArg> for Execution {
    fn from(e: ExecutionArg) -> Execution {
        match e {
            ExecutionArg::Sumo => Execution::Sumo,
            ExecutionArg::Toledo => Execution::Toledo,
        }
    }
}

/// `--advice`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Advice {
    Replaces,
    Adds,
}

impl From<Advice> for AdviceMode {
    fn from(a: Advice) -> AdviceMode {
        match a {
            Advice::Replaces => AdviceMode::Replaces,
            Advice::Adds => AdviceMode::Adds,
        }
    }
}

impl Common {
    /// The options of this command line that say which runs are meant
    /// (all but --preset, --cache, --road and --table), each with a
    /// leading space, as `plan` and `command.txt` write them.
    /// The scenario named by --scenario, else the preset's default (an
    /// unknown name is refused by [`preset`] before any use).
    fn scenario(&self) -> Scenario {
        match &self.scenario {
            Some(name) => Scenario::named(name).unwrap_or(Scenario::LC2013),
            None => Preset::named(&self.preset).map_or(Scenario::LC2013, |p| p.default_scenario()),
        }
    }

    fn reaction(&self) -> Reaction {
        self.reaction.map_or(self.scenario().reaction, Into::into)
    }

    fn advice(&self) -> AdviceMode {
        self.advice.map_or(self.scenario().advice, Into::into)
    }

    fn behaviour(&self) -> Option<&str> {
        self.behaviour.as_deref().or(self.scenario().behaviour)
    }

    fn flags(&self) -> String {
        // The scenario always, so that the command means the same whatever
        // a preset's default; then only the parts that differ from it.
        let scenario = self.scenario();
        let mut f = format!(" --scenario {}", scenario.name);
        if let Some(n) = self.seeds {
            f += &format!(" --seeds {n}");
        }
        if let Some(cases) = &self.cases {
            f += &format!(" --cases {}", shell_word(cases));
        }
        if self.baselines_only {
            f += " --baselines-only";
        }
        if self.duration != 9000.0 {
            f += &format!(" --duration {}", self.duration);
        }
        if self.control_period != sweep::DEFAULT_CONTROL_PERIOD {
            f += &format!(" --control-period {}", self.control_period);
        }
        if self.advice() != scenario.advice {
            f += match self.advice() {
                AdviceMode::Adds => " --advice adds",
                AdviceMode::Replaces => " --advice replaces",
            };
        }
        if let Some(list) = &self.seed_list {
            let l: Vec<String> = list.iter().map(u64::to_string).collect();
            f += &format!(" --seed-list {}", l.join(","));
        }
        if let Some(s) = self.seed_start {
            f += &format!(" --seed-start {s}");
        }
        match self.params {
            Params::Own => f += " --params own",
            Params::Training => {
                let l: Vec<String> = self.training_seeds.iter().map(u64::to_string).collect();
                f += &format!(" --params training --training-seeds {}", l.join(","));
            }
        }
        if self.execution == ExecutionArg::Toledo {
            f += " --execution toledo";
        }
        if self.reaction() != scenario.reaction {
            f += match self.reaction() {
                Reaction::Signs => " --reaction signs",
                Reaction::Lc2013 => " --reaction lc2013",
            };
        }
        if let Some(arms) = &self.thresholds {
            f += &format!(" --thresholds {}", shell_word(&arms.join(",")));
        }
        if let Some(rule) = &self.adaptive_rule {
            f += &format!(" --adaptive-rule {}", shell_word(rule));
        }
        if let Some(b) = self.behaviour().filter(|&b| Some(b) != scenario.behaviour) {
            f += &format!(" --behaviour {}", shell_word(b));
        }
        f
    }

    /// ` --table FILE` where a table was named, else nothing.
    fn table_flag(&self) -> String {
        self.table.as_ref().map_or(String::new(), |t| {
            format!(" --table {}", shell_word(&t.to_string_lossy()))
        })
    }

    /// The `collect` command that writes the tables and plots of this
    /// command line into `out` again from the cache alone.
    fn collect_command(&self, out: &Path) -> String {
        format!(
            "lanecast case-study collect --preset {}{} --cache {} --road {}{} --out {}\n",
            shell_word(&self.preset),
            self.flags(),
            shell_word(&self.cache.to_string_lossy()),
            shell_word(&self.road.to_string_lossy()),
            self.table_flag(),
            shell_word(&out.to_string_lossy())
        )
    }

    /// The base spec of this command line.
    fn base(&self, base: RunSpec) -> Result<RunSpec, Failure> {
        if !(self.duration.is_finite()
            && self.duration > sweep::ANALYSIS.0
            && self.duration <= 86_400.0)
        {
            return Err(Failure::Usage(anyhow!(
                "--duration {} s must be above {} s (the analysis period starts there) and at most a day",
                self.duration,
                sweep::ANALYSIS.0
            )));
        }
        let steps = self.control_period / 0.5;
        if !(steps.is_finite()
            && steps >= 1.0
            && (steps - steps.round()).abs() < 1e-9
            && steps <= 120.0)
        {
            return Err(Failure::Usage(anyhow!(
                "--control-period {} s must be a multiple of the 0.5 s step, from 0.5 to 60",
                self.control_period
            )));
        }
        if self.params == Params::Training && self.training_seeds.is_empty() {
            return Err(Failure::Usage(anyhow!(
                "--params training needs at least one --training-seeds seed"
            )));
        }
        let behaviour = match self.behaviour() {
            Some(text) => base.behaviour.with_overrides(text).map_err(|e| {
                Failure::Usage(anyhow!("--behaviour: {e}", e = lanecast::error::Chain(&e)))
            })?,
            None => base.behaviour,
        };
        Ok(RunSpec {
            scenario_version: sweep::scenario_version(self.reaction()),
            behaviour,
            duration: self.duration,
            control_period: Some(self.control_period),
            advice: self.advice(),
            execution: self.execution.into(),
            reaction: self.reaction(),
            training_seeds: (self.params == Params::Training).then(|| self.training_seeds.clone()),
            ..base
        })
    }
}

/// `case-study run`.
#[derive(ClapArgs, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    common: Common,
    /// Runs at a time (each is one SUMO process and one controller thread).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Folder for the tables and plots.
    #[arg(long, default_value = "case-study/results")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `case-study plan`.
#[derive(ClapArgs, Debug)]
pub struct PlanArgs {
    #[command(flatten)]
    common: Common,
}

/// `case-study one`.
#[derive(ClapArgs, Debug)]
pub struct OneArgs {
    #[command(flatten)]
    common: Common,
    /// Index of the run in `plan`'s list (0-based).
    #[arg(long)]
    index: usize,
}

/// `case-study collect`.
#[derive(ClapArgs, Debug)]
pub struct CollectArgs {
    #[command(flatten)]
    common: Common,
    /// Folder for the tables and plots.
    #[arg(long, default_value = "case-study/results")]
    out: PathBuf,
}

/// `case-study pack`.
#[derive(ClapArgs, Debug)]
pub struct PackArgs {
    /// Result cache folder whose loose results (`runs/*.json`) are packed.
    #[arg(long, default_value = "case-study/cache")]
    cache: PathBuf,
    /// The pack's name: `<cache>/packs/<NAME>.jsonl.zst` (letters, digits,
    /// `-`, `_`); an existing pack is never replaced.
    #[arg(long)]
    name: String,
    /// zstd level, 1 (fast) to 22 (smallest).
    #[arg(long, default_value_t = lanecast_case_study::pack::LEVEL, value_parser = clap::value_parser!(i32).range(1..=22))]
    level: i32,
}

/// Runs a case-study subcommand.
pub fn run(c: CaseStudy) -> Result<(), Failure> {
    match c {
        CaseStudy::Run(a) => run_preset(a),
        CaseStudy::Plan(a) => plan(a),
        CaseStudy::One(a) => one(a),
        CaseStudy::Collect(a) => collect(a),
        CaseStudy::Pack(a) => pack(a),
        CaseStudy::Network(a) => network(a),
    }
}

fn network(a: NetworkArgs) -> Result<(), Failure> {
    use lanecast_case_study::{network, sumo};
    if !(sweep::is_plain_name(&a.name) && a.name.len() <= 64) {
        return Err(Failure::Usage(anyhow!(
            "--name {:?} must be 1 to 64 ASCII letters, digits, '-' or '_'",
            a.name
        )));
    }
    let speed = a.speed.unwrap_or(network::SPEED_LIMIT_70_MPH);
    if !(speed.is_finite() && speed > 0.0 && speed <= 100.0) {
        return Err(Failure::Usage(anyhow!(
            "--speed {speed} must be a speed limit in m/s, above 0 and at most 100"
        )));
    }
    let road = lanecast::cli::parse_file(&a.road, Road::from_json).usage()?;
    let netconvert = sumo::find("netconvert").map_err(|e| Failure::Usage(anyhow!(e)))?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))
        .usage()?;
    let net = network::build(&road, speed, &a.out, &a.name, &netconvert)
        .map_err(|e| Failure::Internal(anyhow!(e)))?;
    lanecast::cli::out(&format!("{}\n", net.display()))
}

fn pack(a: PackArgs) -> Result<(), Failure> {
    let cache = Cache::new(&a.cache).map_err(|e| Failure::Usage(anyhow!(e)))?;
    let done = cache
        .pack(&a.name, a.level)
        .map_err(|e| Failure::Usage(anyhow!(e)))?;
    let mut s = match &done.file {
        Some(f) => format!("packed {} runs into {}\n", done.runs, f.display()),
        None => format!(
            "no loose results in {} to pack\n",
            a.cache.join("runs").display()
        ),
    };
    if done.already_packed > 0 {
        s += &format!(
            "removed {} loose files that a pack already held\n",
            done.already_packed
        );
    }
    lanecast::cli::out(&s)
}

fn preset(c: &Common) -> Result<Preset, Failure> {
    if let Some(name) = &c.scenario {
        Scenario::named(name).map_err(|e| Failure::Usage(anyhow!(e)))?;
    }
    let mut p = Preset::named(&c.preset).map_err(|e| Failure::Usage(anyhow!(e)))?;
    if let Some(list) = &c.cases {
        let cases = list
            .split(',')
            .map(|pair| {
                let (q, r) = pair.trim().split_once(':')?;
                Some((q.trim().parse::<f64>().ok()?, r.trim().parse::<f64>().ok()?))
            })
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| {
                Failure::Usage(anyhow!(
                    "--cases `{list}` must be Q_P:R pairs separated by commas, e.g. 4600:0.4,4800:0.7"
                ))
            })?;
        p = p
            .only_cases(&cases)
            .map_err(|e| Failure::Usage(anyhow!(e)))?;
    }
    if let Some(arms) = &c.thresholds {
        p.thresholds.clear();
        for a in arms {
            if a == "adaptive" {
                p.adaptive = Some(adaptive_rule(c)?);
            } else if a == "placebo" {
                p.placebo = true;
            } else if a == "placebo-smart" {
                p.placebo_smart = true;
            } else {
                let v: f64 = a
                    .parse()
                    .ok()
                    .filter(|v: &f64| *v > 0.0 && *v <= 1.0)
                    .ok_or_else(|| {
                        Failure::Usage(anyhow!(
                            "--thresholds: `{a}` is neither a probability in (0, 1] nor `adaptive`, `placebo` or `placebo-smart`"
                        ))
                    })?;
                p.thresholds.push(v);
            }
        }
    } else if c.adaptive_rule.is_some() {
        return Err(Failure::Usage(anyhow!(
            "--adaptive-rule needs an adaptive arm: add --thresholds ...,adaptive"
        )));
    }
    if c.baselines_only {
        p.thresholds.clear();
        p.adaptive = None;
        p.placebo = false;
        p.placebo_smart = false;
    }
    if let Some(list) = &c.seed_list {
        if list.is_empty() {
            return Err(Failure::Usage(anyhow!(
                "--seed-list needs at least one seed"
            )));
        }
        p.seeds = list.clone();
        return Ok(p);
    }
    Ok(match (c.seeds, c.seed_start) {
        (Some(0), _) => {
            return Err(Failure::Usage(anyhow!("--seeds must be at least 1")));
        }
        (Some(n), Some(s)) => {
            p.seeds = (0..n as u64).map(|k| s + 5 * k).collect();
            p
        }
        (Some(n), None) => p.first_seeds(n),
        (None, _) => p,
    })
}

/// The adaptive rule of `--adaptive-rule` (defaults where not given).
fn adaptive_rule(c: &Common) -> Result<AdaptiveRule, Failure> {
    let default = AdaptiveRule::default();
    let rule = match &c.adaptive_rule {
        Some(text) => default.with_overrides(text),
        None => default.validate().map(|()| default),
    };
    rule.map_err(|e| {
        Failure::Usage(anyhow!(
            "--adaptive-rule: {e}",
            e = lanecast::error::Chain(&e)
        ))
    })
}

fn table(c: &Common) -> Result<Table, Failure> {
    lanecast::cli::load_table(c.table.as_deref()).usage()
}

/// The preset's runs with SUMO found and the network built.
fn context(c: &Common) -> Result<(Preset, Context, Vec<RunSpec>), Failure> {
    let preset = preset(c)?;
    c.base(sweep::base_spec("", 0))?;
    let road = lanecast::cli::parse_file(&c.road, Road::from_json).usage()?;
    let table = table(c)?;
    // Absolute: SUMO resolves output paths in an additional file relative
    // to that file's folder, so a relative cache would be doubled.
    let cache = std::path::absolute(&c.cache)
        .with_context(|| format!("--cache {}", c.cache.display()))
        .usage()?;
    let work = cache.join("work");
    let ctx = Context::new(road, table, &cache, &work).map_err(|e| Failure::Usage(anyhow!(e)))?;
    let runs = preset.runs(&c.base(ctx.base_spec())?);
    Ok((preset, ctx, runs))
}

fn run_preset(a: RunArgs) -> Result<(), Failure> {
    if a.jobs == 0 {
        return Err(Failure::Usage(anyhow!("--jobs must be at least 1")));
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))
        .usage()?;
    let (preset, ctx, runs) = context(&a.common)?;
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let signal = {
        let stop = stop.clone();
        lanecast::cli::Stop::install(move || {
            stop.store(true, Ordering::SeqCst);
            // The SUMO runs in flight stop too: SIGTERM reaches only this
            // process, not its SUMO children as a terminal's Ctrl-C does.
            lanecast_case_study::run::cancel_runs();
        })
        .internal()?
    };
    let bar = ProgressBar::new(runs.len() as u64);
    if a.quiet {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} runs  {msg}  ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let errors: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let ran = AtomicUsize::new(0);
    // Without a terminal (a log file, CI) the bar is hidden: a line per run.
    let lines = !a.quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let done = AtomicUsize::new(0);
    let total = runs.len();
    // Baselines first: every controlled run needs its baseline's parameters.
    let (baselines, controlled): (Vec<&RunSpec>, Vec<&RunSpec>) =
        runs.iter().partition(|r| r.threshold.is_none());
    for phase in [baselines, controlled] {
        let next = AtomicUsize::new(0);
        std::thread::scope(|s| {
            for _ in 0..a.jobs.min(phase.len()).max(1) {
                s.spawn(|| {
                    loop {
                        if stop.load(Ordering::SeqCst) {
                            return;
                        }
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        let Some(spec) = phase.get(i) else { return };
                        let result = ctx.result(spec);
                        let k = done.fetch_add(1, Ordering::SeqCst) + 1;
                        match result {
                            Ok((r, cached)) => {
                                let msg = format!(
                                    "{}: {:.1} s mean delay, {:.0} s wall{}",
                                    spec.label(),
                                    r.analysis.mean().unwrap_or(f64::NAN),
                                    r.wall_s,
                                    if cached { " (cached)" } else { "" }
                                );
                                if lines {
                                    eprintln!("[{k}/{total}] {msg}");
                                }
                                if !cached {
                                    ran.fetch_add(1, Ordering::SeqCst);
                                    bar.set_message(msg);
                                }
                            }
                            Err(e) if stop.load(Ordering::SeqCst) => {
                                let _ = e;
                                return;
                            }
                            Err(e) => {
                                if lines {
                                    eprintln!(
                                        "[{k}/{total}] {} failed: {e}",
                                        spec.label(),
                                        e = lanecast::error::Chain(&e)
                                    );
                                }
                                errors.lock().expect("error list").push(format!(
                                    "{}: {e}",
                                    spec.label(),
                                    e = lanecast::error::Chain(&e)
                                ))
                            }
                        }
                        bar.inc(1);
                    }
                });
            }
        });
    }
    bar.finish_and_clear();
    let ran = ran.load(Ordering::SeqCst);
    if stop.load(Ordering::SeqCst) {
        return Err(signal.failure(format_args!(
            "{ran} new runs finished and are cached in {}; run the same command again to resume",
            a.common.cache.display()
        )));
    }
    let errors = errors.into_inner().expect("error list");
    eprintln!(
        "{} runs: {ran} run now, {} from the cache, {} failed",
        runs.len(),
        runs.len() - ran - errors.len(),
        errors.len()
    );
    if errors.len() < runs.len() {
        write_outputs(
            &preset,
            &runs,
            ctx.cache(),
            &a.out,
            &a.common.collect_command(&a.out),
        )?;
    } else {
        eprintln!(
            "no run succeeded: {} left as it was",
            a.out.join("results.md").display()
        );
    }
    if !errors.is_empty() {
        return Err(Failure::Internal(anyhow!(
            "{} runs failed (their SUMO files are kept under {}):\n{}",
            errors.len(),
            ctx.work().display(),
            errors.join("\n")
        )));
    }
    Ok(())
}

/// `word` as one POSIX shell word: as it is when it holds only characters
/// no shell treats specially, else in single quotes (a `'` inside written
/// `'\''`), so that a printed plan line can be pasted into a shell.
fn shell_word(word: &str) -> std::borrow::Cow<'_, str> {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_-+=.,:/@%".contains(c);
    if !word.is_empty() && word.chars().all(plain) {
        word.into()
    } else {
        format!("'{}'", word.replace('\'', r"'\''")).into()
    }
}

fn plan(a: PlanArgs) -> Result<(), Failure> {
    let (_, _, runs) = context(&a.common)?;
    let c = &a.common;
    let mut s = String::new();
    let seeds = c.flags();
    let table = c.table_flag();
    for (i, r) in runs.iter().enumerate() {
        s += &format!(
            "lanecast case-study one --preset {}{seeds} --cache {} --road {}{table} --index {i}  # {}\n",
            c.preset,
            shell_word(&c.cache.to_string_lossy()),
            shell_word(&c.road.to_string_lossy()),
            r.label()
        );
    }
    let baselines = runs.iter().filter(|r| r.threshold.is_none()).count();
    eprintln!(
        "{} runs; the first {baselines} are baselines: run them first (a controlled run runs its baseline itself if it is missing). Then `lanecast case-study collect` with the same --preset{seeds} and --cache.",
        runs.len()
    );
    lanecast::cli::out(&s)
}

fn one(a: OneArgs) -> Result<(), Failure> {
    let (_, ctx, runs) = context(&a.common)?;
    let spec = runs.get(a.index).ok_or_else(|| {
        Failure::Usage(anyhow!(
            "--index {} is out of range: the preset has {} runs (0 to {})",
            a.index,
            runs.len(),
            runs.len() - 1
        ))
    })?;
    let (r, cached) = ctx
        .result(spec)
        .map_err(|e| Failure::Internal(anyhow!(e)))?;
    lanecast::cli::out(&format!(
        "{}: mean delay {:.1} s over {} vehicles{}\n",
        spec.label(),
        r.analysis.mean().unwrap_or(f64::NAN),
        r.analysis.n,
        if cached { " (cached)" } else { "" }
    ))
}

fn collect(a: CollectArgs) -> Result<(), Failure> {
    let c = &a.common;
    let preset = preset(c)?;
    let table = table(c)?;
    let cache = Cache::new(&c.cache).map_err(|e| Failure::Usage(anyhow!(e)))?;
    let versions = cache
        .sumo_versions()
        .map_err(|e| Failure::Usage(anyhow!(e)))?;
    let installed = lanecast_case_study::sumo::find("sumo")
        .ok()
        .and_then(|s| sweep::sumo_version(&s).ok());
    let version = match (versions.len(), installed) {
        (0, _) => {
            return Err(Failure::Usage(anyhow!(
                "the cache {} has no results; run `lanecast case-study run --preset {}` first",
                c.cache.display(),
                c.preset
            )));
        }
        (1, _) => versions.into_iter().next().unwrap_or_default(),
        (_, Some(v)) if versions.contains(&v) => v,
        _ => {
            return Err(Failure::Usage(anyhow!(
                "the cache {} holds results of several SUMO versions ({}); collect on a machine with the one you want installed, or use one cache per version",
                c.cache.display(),
                versions.into_iter().collect::<Vec<_>>().join(", ")
            )));
        }
    };
    let road = lanecast::cli::parse_file(&c.road, Road::from_json).usage()?;
    let runs = preset.runs(&c.base(RunSpec {
        road_hash: sweep::road_hash(&road),
        ..sweep::base_spec(&version, table.header().payload_crc32)
    })?);
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))
        .usage()?;
    write_outputs(&preset, &runs, &cache, &a.out, &c.collect_command(&a.out))
}

/// Reads the cached results and writes tables and plots into `out`.
fn write_outputs(
    preset: &Preset,
    runs: &[RunSpec],
    cache: &Cache,
    out: &Path,
    command: &str,
) -> Result<(), Failure> {
    let records: Vec<Option<RunRecord>> = runs
        .iter()
        .map(|r| cache.get_same_run(r))
        .collect::<Result<_, _>>()
        .map_err(|e| Failure::Usage(anyhow!(e)))?;
    if records.iter().all(Option::is_none) {
        return Err(Failure::Usage(anyhow!(
            "the cache {} has none of these {} runs; nothing was written",
            cache.dir().display(),
            runs.len()
        )));
    }
    let end = runs
        .iter()
        .map(|r| r.duration)
        .fold(0.0, f64::max)
        .min(sweep::ANALYSIS.1);
    let rep = Report::new(preset, runs, records);
    let written = std::cell::RefCell::new(Vec::<String>::new());
    let write = |name: &str, text: &str| -> Result<(), Failure> {
        let p = out.join(name);
        lanecast::format::write_atomic(&p, text.as_bytes())
            .map_err(lanecast::cli::cannot_write)
            .internal()?;
        written.borrow_mut().push(name.to_string());
        Ok(())
    };
    let mut md = format!(
        "# Case study results: preset `{}`\n\nSeeds: {:?}. Delays in seconds of the vehicles that left the measured section in the analysis period {}–{} s (VISSIM's convention), per 900 s interval of exit in the interval tables; per-run statistics averaged over seeds; ± SE = standard error of the average over seeds; (±x %) = change against the baseline. {}\n\n## Table 3 analogue\n\n{}\n",
        preset.name,
        preset.seeds,
        sweep::ANALYSIS.0,
        end,
        if runs.iter().any(|r| r.advice == AdviceMode::Adds) {
            "Advice adds to SUMO's own lane changing (`--advice adds`): a smart car also leaves when P < p_l."
        } else {
            "Advice replaces SUMO's strategic lane changes on ending lanes (smart cars leave when P < p_l)."
        },
        rep.table3_markdown()
    );
    // How to write this folder again, whether `run` or `collect` wrote it.
    write("command.txt", command)?;
    write("table3.csv", &rep.table3_csv())?;
    write("paired.csv", &rep.paired_csv())?;
    write("paired_delay.csv", &rep.paired_delay_csv())?;
    md += &format!(
        "## Paired changes against the baseline\n\nMean change: per seed, the arm's mean delay against its own baseline (same demand, same seed), in %, and the mean over seeds. Change of the mean delay: the arm's mean delay over the paired seeds against the baseline's, in % (the mean paired difference over the baseline's mean; the paper's measure, and not pulled up, as the mean change is, where one car's lane change decides whether a run breaks down). Each with a percentile-bootstrap 95 % interval ({} resamples, seeds resampled with both their runs, seeded by the case and the paired runs themselves, so that the same runs give the same interval whatever else is collected beside them); collisions and teleports SUMO reported in the arm's runs.\n\n{}\n",
        lanecast_case_study::report::BOOTSTRAP_RESAMPLES,
        rep.paired_markdown()
    );
    // With one case too: there it compares the arms with each other in
    // that case (e.g. an arm against the placebo).
    if !rep.preset.cases.is_empty() {
        write("arms.csv", &rep.over_cases_csv())?;
        md += &format!(
            "## The arms over all cases\n\nAgainst the baseline: the mean over the cases (equal weights) of the arm's paired change, in %. Against another arm: the mean over the cases of the per-seed difference of the two arms' paired changes, in percentage points (negative: the first arm's delay is lower). Intervals: stratified percentile bootstrap, seeds resampled within each case ({} resamples), seeded by the arms' names.\n\n{}\n",
            lanecast_case_study::report::BOOTSTRAP_RESAMPLES,
            rep.over_cases_markdown()
        );
        write("arms_delay.csv", &rep.over_cases_delay_csv())?;
        md += &format!(
            "## The arms over all cases: change of the mean delay\n\nAgainst the baseline: the mean over the cases (equal weights) of each case's change of the mean delay over its paired seeds, in %. Against another arm: the mean over the cases of 100·(Σ arm − Σ other) / Σ baseline over the seeds run in all three, in percentage points. Intervals as above (seeds resampled within each case).\n\n{}\n",
            rep.over_cases_delay_markdown()
        );
    }
    for (name, case) in [("case_a", CASE_A), ("case_b", CASE_B)] {
        if let (Some(m), Some(csv)) = (rep.intervals_markdown(case), rep.intervals_csv(case)) {
            md += &format!(
                "## Average delay per 900 s interval, q_p = {} veh/h, r = {:.0} % ({})\n\n{m}\n",
                case.0,
                case.1 * 100.0,
                if name == "case_a" {
                    "Case A, paper Table 4"
                } else {
                    "Case B, paper Table 5"
                }
            );
            write(&format!("{name}.csv"), &csv)?;
        }
    }
    md += &format!("## Runs\n\n{}", rep.cost_markdown());
    if !rep.missing.is_empty() {
        md += &format!(
            "\n{} runs of the preset are not in the cache yet; the tables show the seeds that are.\n",
            rep.missing.len()
        );
    }
    let plots = timespace_plot::plot_all(&rep, out).internal()?;
    if !plots.is_empty() {
        md += "\n## Time-space plots\n\n";
        for p in &plots {
            md += &format!("- {p}\n");
        }
    }
    write("results.md", &md)?;
    eprintln!(
        "wrote {} in {} and {} plots",
        written.borrow().join(", "),
        out.display(),
        plots.len()
    );
    lanecast::cli::out(&rep.table3_markdown())
}
