//! What TraCI costs SUMO: the same scenario run plain and over TraCI with
//! different ways of fetching vehicle state, each mode timed in turn.
//!
//! `cargo run --release --example traci_cost -- [DURATION_S [ROUNDS]]`
//!
//! Modes: `plain` (no TraCI), `step` (TraCI, simulation variables only),
//! `vars4` (one variable subscription per vehicle: edge, lane, position,
//! speed), `ctx4` (one context subscription for all vehicles, same
//! variables), `ctx2` and `vars2` (the same with position and speed only),
//! `ctx4_1s`, `ctx2_1s` (`ctx4`, `ctx2` answered every second 0.5 s step)
//! and `ctx1_1s` (position only, every second step). Needs SUMO (`pip install eclipse-sumo==1.28.0`).

use lanecast::advisor::road::Road;
use lanecast_case_study::demand::{DemandSpec, generate, routes_xml};
use lanecast_case_study::sweep::calibrated_behaviour;
use lanecast_case_study::traci::{Client, var};
use lanecast_case_study::{network, sumo};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let duration: f64 = a
        .get(1)
        .map_or(Ok(3600.0), |s| s.parse())
        .map_err(|e| format!("{e}"))?;
    let rounds: usize = a
        .get(2)
        .map_or(Ok(2), |s| s.parse())
        .map_err(|e| format!("{e}"))?;
    let sumo_bin = sumo::find("sumo")?;
    let netconvert = sumo::find("netconvert")?;
    let road = Road::from_json(include_str!("../../examples/i81.json"))?;
    let dir = std::env::temp_dir().join(format!("lanecast-traci-cost-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let net = network::build(&road, network::SPEED_LIMIT_70_MPH, &dir, "i81", &netconvert)?;
    let mut spec = DemandSpec::paper(4600.0, 0.4, 42);
    spec.duration = duration;
    let deps = generate(&spec);
    let edges: Vec<String> = (0..road.links.len())
        .map(|i| network::edge_id(&road, i))
        .collect();
    let rou = dir.join("demand.rou.xml");
    std::fs::write(&rou, routes_xml(&deps, &edges, &calibrated_behaviour()))?;
    let mut args = vec![
        "-n".to_string(),
        net.display().to_string(),
        "-r".into(),
        rou.display().to_string(),
        "--step-length".into(),
        "0.5".into(),
        "--end".into(),
        duration.to_string(),
        "--no-step-log".into(),
        "true".into(),
    ];
    args.extend(calibrated_behaviour().sumo_options());
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let vars = [
        var::ROAD_ID,
        var::LANE_INDEX,
        var::LANE_POSITION,
        var::SPEED,
    ];
    let vars2 = [var::POSITION, var::SPEED];
    let mut times: Vec<(&str, Vec<f64>)> = [
        "plain", "step", "vars4", "ctx4", "ctx2", "vars2", "ctx4_1s", "ctx2_1s", "ctx1_1s",
    ]
    .iter()
    .map(|m| (*m, Vec::new()))
    .collect();
    for _ in 0..rounds {
        for (mode, t) in times.iter_mut() {
            let started = Instant::now();
            let mut rows = 0u64;
            if *mode == "plain" {
                let out = std::process::Command::new(&sumo_bin).args(&args).output()?;
                if !out.status.success() {
                    return Err(String::from_utf8_lossy(&out.stderr).into_owned().into());
                }
            } else {
                let (mut child, mut c) = Client::launch(&sumo_bin, &args, &dir.join("sumo.log"))?;
                let e = |e: lanecast_case_study::traci::TraciError| e.to_string();
                c.subscribe_simulation(&[var::DEPARTED_IDS, var::TIME])
                    .map_err(e)?;
                match *mode {
                    "ctx4" | "ctx4_1s" => c.subscribe_all_vehicles(&vars).map_err(e)?,
                    "ctx2" | "ctx2_1s" => c.subscribe_all_vehicles(&vars2).map_err(e)?,
                    "ctx1_1s" => c.subscribe_all_vehicles(&[var::POSITION]).map_err(e)?,
                    _ => {}
                }
                let mut time = 0.0;
                while time < duration {
                    // ctx4_1s: the controller acts every second step.
                    let target = if mode.ends_with("_1s") {
                        time + 1.0
                    } else {
                        0.0
                    };
                    let subs = c.step(target).map_err(e)?;
                    rows += subs.len() as u64;
                    for s in &subs {
                        if s.id.is_empty() {
                            time = s.get(var::TIME).and_then(|x| x.as_f64()).unwrap_or(time);
                            let v: &[u8] = match *mode {
                                "vars4" => &vars,
                                "vars2" => &vars2,
                                _ => &[],
                            };
                            if !v.is_empty() {
                                for id in s
                                    .get(var::DEPARTED_IDS)
                                    .and_then(|x| x.as_str_list())
                                    .unwrap_or(&[])
                                {
                                    c.subscribe_vehicle(id, v).map_err(e)?;
                                }
                            }
                        }
                    }
                }
                c.close().map_err(e)?;
                let _ = child.wait();
            }
            let s = started.elapsed().as_secs_f64();
            eprintln!("{mode}: {s:.2} s ({rows} subscription rows)");
            t.push(s);
        }
    }
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let plain = median(&times[0].1);
    for (mode, t) in &times {
        println!(
            "{mode:6} median {:.2} s  ({:.2}x plain)",
            median(t),
            median(t) / plain
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
