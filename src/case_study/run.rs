//! One uncontrolled (baseline) SUMO run of the case study and what comes
//! out of it: per-vehicle delays over the measured section, and detector
//! records at each link's midpoint for `lanecast fit-traffic`.
//!
//! Detectors are SUMO instant induction loops: one per lane at the middle of
//! every link (the seed paper's data collection points) and one per lane at
//! the end of the measured section, whose passage time ends each vehicle's
//! section travel time. Vehicles enter the section at their (actual)
//! departure, at the start of the first link.

use super::demand::Departure;
use super::network::edge_id;
use crate::advisor::road::{FOOT, Road};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

/// Length of the seed paper's travel-time section (ft).
pub const MEASURED_SECTION_FT: f64 = 12_178.38;

/// Detector id of the midpoint loop of link `i`, lane `lane`.
fn mid_id(road: &Road, i: usize, lane: u32) -> String {
    format!("mid_{}_{lane}", road.links[i].id)
}

/// The additional file: midpoint loops on every lane of every link, and exit
/// loops at the end of the measured section, all writing to `output`.
pub fn detectors_xml(road: &Road, section_m: f64, output: &str) -> Result<String, String> {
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
            format!("the measured section ({section_m:.1} m) is longer than the road")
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

fn attr<'t>(tag: &'t str, name: &str) -> Option<&'t str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')? + i;
    Some(&tag[i..j])
}

/// The `enter` events of an instant induction loop output file.
pub fn passages(xml: &str) -> Vec<Passage> {
    xml.split("<instantOut")
        .skip(1)
        .filter_map(|rest| {
            let tag = format!(" {}", &rest[..rest.find('>')?]);
            if attr(&tag, "state")? != "enter" {
                return None;
            }
            Some(Passage {
                detector: attr(&tag, "id")?.to_string(),
                time: attr(&tag, "time")?.parse().ok()?,
                vehicle: attr(&tag, "vehID")?.to_string(),
                speed: attr(&tag, "speed")?.parse().ok()?,
            })
        })
        .collect()
}

/// The `depart` times of a tripinfo file (actual insertion times).
pub fn departs(tripinfo_xml: &str) -> HashMap<String, f64> {
    tripinfo_xml
        .split("<tripinfo ")
        .skip(1)
        .filter_map(|rest| {
            let tag = format!(" {}", &rest[..rest.find('>')?]);
            Some((
                attr(&tag, "id")?.to_string(),
                attr(&tag, "depart")?.parse().ok()?,
            ))
        })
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
                delay: (exit - entry) - free,
            })
        })
        .collect()
}

/// Average, standard deviation and maximum of the delays of vehicles that
/// entered in `[from, to)`.
pub fn summary(delays: &[Delay], from: f64, to: f64) -> Option<(f64, f64, f64, usize)> {
    let v: Vec<f64> = delays
        .iter()
        .filter(|d| d.entry >= from && d.entry < to)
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

/// The outputs of a baseline run.
#[derive(Clone, Debug)]
pub struct Baseline {
    /// Per-vehicle delays.
    pub delays: Vec<Delay>,
    /// Detector records (CSV for `fit-traffic`).
    pub detector_csv: String,
    /// Wall time of the SUMO process (s).
    pub wall_s: f64,
}

/// Runs SUMO without control on `net` and `routes` in `dir` until `end`.
#[allow(clippy::too_many_arguments)]
pub fn baseline(
    sumo: &Path,
    road: &Road,
    net: &Path,
    routes: &Path,
    departures: &[Departure],
    speed_limit: f64,
    step: f64,
    end: f64,
    dir: &Path,
) -> Result<Baseline, String> {
    let section = MEASURED_SECTION_FT * FOOT;
    let det_out = dir.join("detectors.xml");
    let add = dir.join("detectors.add.xml");
    std::fs::write(
        &add,
        detectors_xml(road, section, &det_out.display().to_string())?,
    )
    .map_err(|e| format!("cannot write {}: {e}", add.display()))?;
    let trips = dir.join("tripinfo.xml");
    let started = std::time::Instant::now();
    let out = Command::new(sumo)
        .arg("-n")
        .arg(net)
        .arg("-r")
        .arg(routes)
        .arg("-a")
        .arg(&add)
        .arg("--tripinfo-output")
        .arg(&trips)
        .args([
            "--step-length",
            &step.to_string(),
            "--end",
            &end.to_string(),
        ])
        .args(["--no-step-log", "true", "--collision.action", "warn"])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", sumo.display()))?;
    let wall_s = started.elapsed().as_secs_f64();
    if !out.status.success() {
        return Err(format!(
            "sumo failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let read = |p: &Path| {
        std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))
    };
    let ps = passages(&read(&det_out)?);
    let dep = departs(&read(&trips)?);
    Ok(Baseline {
        delays: delays(departures, &dep, &ps, section, speed_limit),
        detector_csv: detector_csv(road, &ps),
        wall_s,
    })
}
