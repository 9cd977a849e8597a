//! One uncontrolled (baseline) SUMO run of the case study and what comes
//! out of it: per-vehicle delays over the measured section, and detector
//! records at each link's midpoint for `lanecast fit-traffic`.
//!
//! Detectors are SUMO instant induction loops: one per lane at the middle of
//! every link (the lane-drop paper's data collection points) and one per lane at
//! the end of the measured section, whose passage time ends each vehicle's
//! section travel time. Vehicles enter the section at their (actual)
//! departure, at the start of the first link.

use super::CaseStudyError;
use super::controller::{
    AdviceMode, Command as Control, Controller, Execution, Observation, Reaction,
};
use super::demand::{Behaviour, Departure, Kind};
use super::network::{self, edge_id};
use super::timespace::{self, TimeSpace};
use super::xml::elements;
use lanecast::advisor::road::{FOOT, Road};
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Length of the lane-drop paper's travel-time section (ft).
pub const MEASURED_SECTION_FT: f64 = 12_178.38;

/// Detector id of the midpoint loop of link `i`, lane `lane`.
fn mid_id(road: &Road, i: usize, lane: u32) -> String {
    format!("mid_{}_{lane}", road.links[i].id)
}

/// The additional file: midpoint loops on every lane of every link, and exit
/// loops at the end of the measured section, all writing to `output`.
pub fn detectors_xml(road: &Road, section_m: f64, output: &str) -> Result<String, CaseStudyError> {
    let mut s = String::from("<additional>\n");
    for (i, link) in road.links.iter().enumerate() {
        for lane in 0..link.lanes {
            let _ = writeln!(
                s,
                r#"    <instantInductionLoop id="{}" lane="{}_{lane}" pos="{:.3}" file="{output}"/>"#,
                mid_id(road, i, lane),
                edge_id(road, i),
                link.length / 2.0
            );
        }
    }
    let i = road
        .links
        .iter()
        .position(|l| l.start + l.length >= section_m)
        .ok_or_else(|| {
            CaseStudyError::invalid(format!(
                "the measured section ({section_m:.1} m) is longer than the road"
            ))
        })?;
    let link = &road.links[i];
    for lane in 0..link.lanes {
        let _ = writeln!(
            s,
            r#"    <instantInductionLoop id="exit_{lane}" lane="{}_{lane}" pos="{:.3}" file="{output}"/>"#,
            edge_id(road, i),
            (section_m - link.start).min(link.length - 0.1)
        );
    }
    s += "</additional>\n";
    Ok(s)
}

/// One detector passage.
#[derive(Clone, Debug, PartialEq)]
pub struct Passage {
    /// Detector id.
    pub detector: String,
    /// Time (s).
    pub time: f64,
    /// Vehicle id.
    pub vehicle: String,
    /// Speed (m/s).
    pub speed: f64,
}

/// The `enter` events of an instant induction loop output file (`source`
/// names it in errors).
pub fn passages(xml: &str, source: &str) -> Result<Vec<Passage>, CaseStudyError> {
    let mut out = Vec::new();
    for e in elements(xml, "instantOut", source)? {
        if e.need("state")? != "enter" {
            continue;
        }
        out.push(Passage {
            detector: e.need("id")?.to_string(),
            time: e.number("time")?,
            vehicle: e.need("vehID")?.to_string(),
            speed: e.number("speed")?,
        });
    }
    Ok(out)
}

/// The `depart` times of a tripinfo file (actual insertion times).
pub fn departs(tripinfo_xml: &str, source: &str) -> Result<HashMap<String, f64>, CaseStudyError> {
    elements(tripinfo_xml, "tripinfo", source)?
        .iter()
        .map(|e| Ok((e.need("id")?.to_string(), e.number("depart")?)))
        .collect()
}

/// Detector records for `lanecast fit-traffic` from the midpoint loops:
/// `detector,lane,time_s,speed_mps`, detector = link id.
pub fn detector_csv(road: &Road, passages: &[Passage]) -> String {
    let mut s = String::from("detector,lane,time_s,speed_mps\n");
    for p in passages {
        let Some(rest) = p.detector.strip_prefix("mid_") else {
            continue;
        };
        let Some((link, lane)) = rest.rsplit_once('_') else {
            continue;
        };
        if road.links.iter().any(|l| l.id == link) {
            let _ = writeln!(s, "{link},{lane},{:.2},{:.3}", p.time, p.speed);
        }
    }
    s
}

/// A vehicle's delay over the measured section.
#[derive(Clone, Debug, PartialEq)]
pub struct Delay {
    /// Index of the departure (`v{index}`).
    pub index: u64,
    /// Entry time (s): the actual departure.
    pub entry: f64,
    /// Exit time (s): the passage of the exit loop.
    pub exit: f64,
    /// Travel time minus free-flow time at the desired speed (s).
    pub delay: f64,
}

/// Delays of the vehicles that left the section: travel time from the
/// actual departure to the exit loop, minus section length / desired speed.
pub fn delays(
    departures: &[Departure],
    departs: &HashMap<String, f64>,
    passages: &[Passage],
    section_m: f64,
    speed_limit: f64,
) -> Vec<Delay> {
    let exits: HashMap<&str, f64> = passages
        .iter()
        .filter(|p| p.detector.starts_with("exit_"))
        .map(|p| (p.vehicle.as_str(), p.time))
        .collect();
    departures
        .iter()
        .filter_map(|d| {
            let id = format!("v{}", d.index);
            let entry = *departs.get(&id)?;
            let exit = *exits.get(id.as_str())?;
            let free = section_m / (d.speed_factor * speed_limit);
            Some(Delay {
                index: d.index,
                entry,
                exit,
                delay: (exit - entry) - free,
            })
        })
        .collect()
}

/// Average, standard deviation and maximum of the delays of vehicles that
/// left the section in `[from, to)` (VISSIM's convention: a vehicle reports
/// its delay when it leaves the travel-time measurement).
pub fn summary(delays: &[Delay], from: f64, to: f64) -> Option<(f64, f64, f64, usize)> {
    let v: Vec<f64> = delays
        .iter()
        .filter(|d| d.exit >= from && d.exit < to)
        .map(|d| d.delay)
        .collect();
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n).sqrt();
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some((mean, sd, max, v.len()))
}

/// What one run needs: the simulator, the scenario files and what to record.
#[derive(Clone, Copy, Debug)]
pub struct RunSetup<'a> {
    /// The `sumo` binary.
    pub sumo: &'a Path,
    /// The road the network was built from.
    pub road: &'a Road,
    /// The `.net.xml`.
    pub net: &'a Path,
    /// The route file of `departures`.
    pub routes: &'a Path,
    /// The generated vehicles.
    pub departures: &'a [Departure],
    /// The driving behaviour the route file's vehicle types were written
    /// with; its simulation-wide options go on SUMO's command line.
    pub behaviour: Behaviour,
    /// Speed limit (m/s): desired speed = speed factor × limit.
    pub speed_limit: f64,
    /// Simulation step (s).
    pub step: f64,
    /// End of the simulation (s).
    pub end: f64,
    /// Folder for SUMO's inputs and outputs.
    pub dir: &'a Path,
    /// Lanes (0 = rightmost) whose time-space records to keep; empty for none.
    pub record_lanes: &'a [u32],
    /// Start of the time-space records (s).
    pub record_from: f64,
    /// How often the controller acts (s): SUMO runs its steps in between
    /// and answers once (at least one step).
    pub control_period: f64,
}

/// The outputs that every run has.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Per-vehicle delays.
    pub delays: Vec<Delay>,
    /// Detector records (CSV for `fit-traffic`).
    pub detector_csv: String,
    /// Time-space records of [`RunSetup::record_lanes`].
    pub time_space: Option<TimeSpace>,
    /// SUMO's warnings about teleports and collisions (at most 50 lines).
    pub warnings: Vec<String>,
    /// Vehicles that SUMO reported teleporting or colliding.
    pub trouble: Vec<String>,
    /// Collisions SUMO reported (warnings `collision with vehicle`).
    pub collisions: u64,
    /// Teleports SUMO reported (warnings `Teleporting vehicle`).
    pub teleports: u64,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// The vehicles in SUMO's teleport and collision warnings
/// (`Teleporting vehicle 'v1'; …`, `Vehicle 'v2'; collision with vehicle 'v3', …`),
/// in order of first mention.
pub fn trouble_vehicles(log: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut add = |id: &str| {
        if !out.iter().any(|x| x == id) {
            out.push(id.to_string());
        }
    };
    let quoted = |rest: &str| rest.split('\'').next().map(str::to_string);
    for l in log.lines() {
        if let Some(rest) = l.split("Teleporting vehicle '").nth(1) {
            if let Some(id) = quoted(rest) {
                add(&id);
            }
        }
        if l.contains("collision with vehicle") {
            for part in l.split("ehicle '").skip(1) {
                if let Some(id) = quoted(part) {
                    add(&id);
                }
            }
        }
    }
    out
}

/// The teleport and collision warnings in SUMO's messages.
pub fn trouble_warnings(log: &str) -> Vec<String> {
    log.lines()
        .filter(|l| l.contains("Teleporting") || l.contains("collision"))
        .take(50)
        .map(|l| l.trim().to_string())
        .collect()
}

/// Output files of a run tagged `tag` ("baseline", "controlled").
struct Files {
    additional: Vec<PathBuf>,
    detectors: PathBuf,
    tripinfo: PathBuf,
    e2: PathBuf,
    lanechange: PathBuf,
    /// SUMO's lane lengths (read once when time-space records are kept).
    lane_length: HashMap<String, f64>,
}

impl RunSetup<'_> {
    /// Writes the detector files and returns SUMO's arguments.
    fn prepare(&self, tag: &str) -> Result<(Vec<String>, Files), CaseStudyError> {
        let section = MEASURED_SECTION_FT * FOOT;
        let f = |name: &str| self.dir.join(format!("{tag}-{name}"));
        let mut files = Files {
            additional: vec![f("detectors.add.xml"), f("timespace.add.xml")],
            detectors: f("detectors.xml"),
            tripinfo: f("tripinfo.xml"),
            e2: f("timespace.xml"),
            lanechange: f("lanechanges.xml"),
            lane_length: HashMap::new(),
        };
        let write = |p: &Path, text: String| {
            std::fs::write(p, text).map_err(|e| CaseStudyError::io("write", p, e))
        };
        write(
            &files.additional[0],
            detectors_xml(self.road, section, &files.detectors.display().to_string())?,
        )?;
        let mut args: Vec<String> = ["-n", &self.net.display().to_string()]
            .iter()
            .map(|s| s.to_string())
            .collect();
        args.extend(["-r".into(), self.routes.display().to_string()]);
        let mut add = files.additional[0].display().to_string();
        if !self.record_lanes.is_empty() {
            let net = std::fs::read_to_string(self.net)
                .map_err(|e| CaseStudyError::io("read", self.net, e))?;
            files.lane_length = timespace::lane_lengths(&net, &self.net.display().to_string())?;
            write(
                &files.additional[1],
                timespace::detectors_xml(
                    self.road,
                    self.record_lanes,
                    &files.lane_length,
                    &files.e2.display().to_string(),
                ),
            )?;
            add = format!("{add},{}", files.additional[1].display());
            args.extend([
                "--lanechange-output".into(),
                files.lanechange.display().to_string(),
            ]);
        }
        args.extend([
            "-a".into(),
            add,
            "--tripinfo-output".into(),
            files.tripinfo.display().to_string(),
            "--step-length".into(),
            self.step.to_string(),
            "--end".into(),
            self.end.to_string(),
            "--no-step-log".into(),
            "true".into(),
            "--collision.action".into(),
            "warn".into(),
        ]);
        args.extend(self.behaviour.sumo_options());
        Ok((args, files))
    }

    /// Reads the outputs of a finished run; `log` is SUMO's messages.
    fn finish(&self, files: &Files, log: &str, wall_s: f64) -> Result<Outcome, CaseStudyError> {
        let read =
            |p: &Path| std::fs::read_to_string(p).map_err(|e| CaseStudyError::io("read", p, e));
        let ps = passages(
            &read(&files.detectors)?,
            &files.detectors.display().to_string(),
        )?;
        let dep = departs(
            &read(&files.tripinfo)?,
            &files.tripinfo.display().to_string(),
        )?;
        let time_space = if self.record_lanes.is_empty() {
            None
        } else {
            let smart: HashSet<String> = self
                .departures
                .iter()
                .filter(|d| d.kind == Kind::Smart)
                .map(|d| format!("v{}", d.index))
                .collect();
            Some(timespace::collect(
                self.road,
                self.record_lanes,
                &files.lane_length,
                &read(&files.e2)?,
                &read(&files.lanechange)?,
                &smart,
                self.record_from,
                self.end,
            )?)
        };
        Ok(Outcome {
            delays: delays(
                self.departures,
                &dep,
                &ps,
                MEASURED_SECTION_FT * FOOT,
                self.speed_limit,
            ),
            detector_csv: detector_csv(self.road, &ps),
            time_space,
            warnings: trouble_warnings(log),
            trouble: trouble_vehicles(log),
            collisions: log
                .lines()
                .filter(|l| l.contains("collision with vehicle"))
                .count() as u64,
            teleports: log
                .lines()
                .filter(|l| l.contains("Teleporting vehicle"))
                .count() as u64,
            wall_s,
        })
    }
}

/// Runs SUMO without control.
pub fn baseline(setup: &RunSetup<'_>) -> Result<Outcome, CaseStudyError> {
    let (args, files) = setup.prepare("baseline")?;
    let started = std::time::Instant::now();
    let mut child = super::sumo::own_group(&mut Command::new(setup.sumo))
        .args(&args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| CaseStudyError::Launch {
            program: setup.sumo.to_path_buf(),
            source: e,
        })?;
    // SUMO's messages are read beside it, so that a full pipe never stalls
    // it, while this thread watches for a stop request.
    let mut pipe = child.stderr.take();
    let reader = std::thread::spawn(move || {
        let mut text = Vec::new();
        if let Some(p) = pipe.as_mut() {
            let _ = std::io::Read::read_to_end(p, &mut text);
        }
        text
    });
    let status = loop {
        if runs_cancelled() {
            // The whole group: SUMO's own child holds the pipe open too.
            super::sumo::kill_tree(&mut child);
            let _ = reader.join();
            return Err(CaseStudyError::Cancelled);
        }
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(20)),
            Err(e) => {
                super::sumo::kill_tree(&mut child);
                return Err(CaseStudyError::Launch {
                    program: setup.sumo.to_path_buf(),
                    source: e,
                });
            }
        }
    };
    let stderr = reader.join().unwrap_or_default();
    let wall_s = started.elapsed().as_secs_f64();
    if !status.success() {
        return Err(CaseStudyError::Failed {
            program: "sumo".into(),
            status: status.to_string(),
            output: String::from_utf8_lossy(&stderr).trim().to_string(),
        });
    }
    setup.finish(&files, &String::from_utf8_lossy(&stderr), wall_s)
}

static CANCEL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Asks every SUMO run of this process to stop now: a controlled run at its
/// next control step, a plain run at once (SUMO is killed); each returns
/// [`CaseStudyError::Cancelled`] and writes no record. For a stop signal
/// (the CLI calls it on Ctrl-C, SIGTERM and SIGHUP): no run starts after it.
pub fn cancel_runs() {
    CANCEL.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Whether [`cancel_runs`] was called.
pub fn runs_cancelled() -> bool {
    CANCEL.load(std::sync::atomic::Ordering::SeqCst)
}

/// The outputs of a controlled run.
#[derive(Clone, Debug)]
pub struct Controlled {
    /// Delays, detector records, time-space records and wall time.
    pub outcome: Outcome,
    /// Advisor evaluations made (smart cars on ending lanes, per step).
    pub evaluations: u64,
    /// Lane changes commanded.
    pub commanded: u64,
    /// Changes advised by the threshold but held back by the safety check.
    pub held_back: u64,
    /// Distinct smart cars released to leave their lane (P below the
    /// threshold, or no parameters).
    pub advised_vehicles: usize,
    /// Times a car was re-armed for a further lane end (after a lane change
    /// or a drop its lane survived).
    pub rearmed: u64,
}

/// The index of vehicle `v{index}`.
fn vehicle_index(id: &str) -> Option<u32> {
    id.strip_prefix('v')?.parse().ok()
}

/// Runs SUMO with the advisor deciding when smart cars start leaving an
/// ending lane: a thin TraCI loop around [`Controller`] (one round trip per
/// control period for every vehicle's position, then the controller's
/// commands). The SUMO child is killed when the run fails.
pub fn controlled(
    setup: &RunSetup<'_>,
    advisor: &mut lanecast::advisor::Advisor<'_>,
    seed: u64,
    mode: AdviceMode,
    execution: Execution,
) -> Result<Controlled, CaseStudyError> {
    controlled_with(
        setup,
        Some(advisor),
        seed,
        ControlOptions {
            advice: mode,
            execution,
            reaction: Reaction::Lc2013,
            adaptive: None,
        },
    )
}

/// How a controlled run is controlled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOptions {
    /// How advice combines with SUMO's lane changing.
    pub advice: AdviceMode,
    /// How commanded changes are carried out.
    pub execution: Execution,
    /// How plain cars react to a lane end.
    pub reaction: Reaction,
    /// The adaptive threshold, if any.
    pub adaptive: Option<super::controller::AdaptiveRule>,
}

/// A run without advice in which plain cars react by `reaction`: the plain
/// SUMO run of [`baseline`] for [`Reaction::Lc2013`], a TraCI run that
/// holds them on an ending lane until its first sign for
/// [`Reaction::Signs`].
pub fn baseline_with(setup: &RunSetup<'_>, reaction: Reaction) -> Result<Outcome, CaseStudyError> {
    match reaction {
        Reaction::Lc2013 => baseline(setup),
        Reaction::Signs => Ok(controlled_with(
            setup,
            None,
            0,
            ControlOptions {
                advice: AdviceMode::Replaces,
                execution: Execution::Sumo,
                reaction,
                adaptive: None,
            },
        )?
        .outcome),
    }
}

/// [`controlled`] with plain cars reacting by `reaction`, and without
/// advice when `advisor` is `None`.
pub fn controlled_with(
    setup: &RunSetup<'_>,
    advisor: Option<&mut lanecast::advisor::Advisor<'_>>,
    seed: u64,
    options: ControlOptions,
) -> Result<Controlled, CaseStudyError> {
    let tag = if advisor.is_some() {
        "controlled"
    } else {
        "baseline"
    };
    let (args, files) = setup.prepare(tag)?;
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let log = setup.dir.join(format!("{tag}-sumo.log"));
    let started = std::time::Instant::now();
    let (mut child, mut c) = super::traci::Client::launch(setup.sumo, &args, &log)?;
    let result = control_loop(setup, &mut c, advisor, seed, options);
    match &result {
        Ok(_) => {
            c.close()?;
            let _ = child.wait();
        }
        Err(_) => super::sumo::kill_tree(&mut child),
    }
    let counts = result?;
    let wall_s = started.elapsed().as_secs_f64();
    Ok(Controlled {
        outcome: setup.finish(
            &files,
            &std::fs::read_to_string(&log).unwrap_or_default(),
            wall_s,
        )?,
        evaluations: counts.evaluations,
        commanded: counts.commanded,
        held_back: counts.held_back,
        advised_vehicles: counts.advised_vehicles as usize,
        rearmed: counts.rearmed,
    })
}

/// The TraCI side of [`controlled`]: positions to the controller, its
/// commands to SUMO.
fn control_loop(
    setup: &RunSetup<'_>,
    c: &mut super::traci::Client,
    advisor: Option<&mut lanecast::advisor::Advisor<'_>>,
    seed: u64,
    options: ControlOptions,
) -> Result<super::controller::Counts, CaseStudyError> {
    use super::traci::var;
    let (road, departures, end) = (setup.road, setup.departures, setup.end);
    let e = CaseStudyError::Traci;
    c.subscribe_simulation(&[var::TIME]).map_err(e)?;
    // Every vehicle's position in one context subscription. The network is
    // straight along x (network.rs), so x is the road coordinate and y
    // gives the lane. Position alone is the cheapest state SUMO can send
    // (examples/traci_cost).
    c.subscribe_all_vehicles(&[var::POSITION]).map_err(e)?;
    // Vehicles are `v{index}` (demand.rs).
    let slots = departures.iter().map(|d| d.index + 1).max().unwrap_or(0) as usize;
    let mut kinds: Vec<(Kind, f64)> = vec![(Kind::Car, 0.0); slots];
    for d in departures {
        kinds[d.index as usize] = (d.kind, d.speed_factor * setup.speed_limit);
    }
    let ids: Vec<String> = (0..slots).map(|i| format!("v{i}")).collect();
    let mut controller = Controller::with_reaction(
        road,
        advisor,
        kinds,
        seed,
        options.advice,
        options.execution,
        options.reaction,
    );
    if let Some(rule) = options.adaptive {
        controller = controller.with_adaptive(rule, setup.speed_limit);
    }
    let lanes = road.links.iter().map(|l| l.lanes).max().unwrap_or(1) as i32;
    let period = setup.control_period.max(setup.step);
    let mut time = 0.0;
    let mut observed: Vec<Observation> = Vec::new();
    let mut commands: Vec<Control> = Vec::new();
    while time < end {
        if runs_cancelled() {
            return Err(CaseStudyError::Cancelled);
        }
        observed.clear();
        // SUMO runs its steps up to the next control time and answers once.
        c.step_visit((time + period).min(end), |_, id, values| {
            for (var, value) in values {
                match (*var, value) {
                    (var::TIME, v) if id.is_empty() => time = v.as_f64().unwrap_or(time),
                    (var::POSITION, v) => {
                        if let (Some(i), Some((x, y))) = (vehicle_index(id), v.as_position())
                            && (i as usize) < slots
                        {
                            let lane = (((y - network::LANE_WIDTH / 2.0) / network::LANE_WIDTH)
                                .round() as i32)
                                .clamp(0, lanes - 1);
                            observed.push(Observation {
                                vehicle: i,
                                x,
                                lane: lane as u32,
                            });
                        }
                    }
                    _ => {}
                }
            }
        })
        .map_err(e)?;
        commands.clear();
        controller.step(time, &observed, &mut commands)?;
        for cmd in &commands {
            match *cmd {
                Control::LaneChangeMode { vehicle, mode } => {
                    c.set_lane_change_mode(&ids[vehicle as usize], mode)
                        .map_err(e)?;
                }
                Control::ChangeLane { vehicle, lane } => {
                    c.change_lane(&ids[vehicle as usize], lane as i8, 5.0)
                        .map_err(e)?;
                }
            }
        }
    }
    Ok(controller.counts())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trouble_vehicles_come_from_teleport_and_collision_warnings() {
        let log = "Warning: Vehicle 'v313'; collision with vehicle 'v310', lane='link2_2', gap=-0.00, time=526.00, stage=move.\n\
Warning: Teleporting vehicle 'v7'; waited too long (wrong lane), lane='link2_3', time=900.00.\n\
Warning: Vehicle 'v7' ends teleporting on edge 'link3', time=901.00.\n\
Warning: Teleporting vehicle 'v310'; waited too long (jam), lane='link4_1', time=950.00.\n";
        assert_eq!(trouble_vehicles(log), ["v313", "v310", "v7"]);
        assert_eq!(trouble_warnings(log).len(), 3);
        assert!(trouble_vehicles("Warning: something else\n").is_empty());
    }
}
