//! One uncontrolled run of the lane-drop paper's I-81 scenario in SUMO: prints
//! the average, standard deviation and maximum delay over the analysis
//! period (1800-9000 s) and the SUMO wall time.
//!
//! `cargo run --release --example case_study_baseline -- 4400 0.4 42 [DIR [STRATEGIC COOPERATIVE SPEEDGAIN ASSERTIVE KEEPRIGHT OVERTAKERIGHT LCDURATION HGV_CC8 HGV_CC9]]`
//! (peak flow veh/h, smart share, seed, then SUMO's LC2013 knobs, 1 or 0 for passing on the right, the lane-change duration in s, the HGVs' W99 accelerations cc8 and cc9 in m/s²). A first step towards
//! `lanecast case-study`; needs SUMO (`pip install eclipse-sumo==1.28.0`).

use lanecast::advisor::road::Road;
use lanecast_case_study::demand::{Behaviour, DemandSpec, generate, routes_xml};
use lanecast_case_study::{network, run, sumo};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 4 {
        eprintln!("usage: case_study_baseline PEAK_FLOW SMART_SHARE SEED [DIR]");
        std::process::exit(2);
    }
    let (q_p, r, seed): (f64, f64, u64) = (
        a[1].parse().unwrap(),
        a[2].parse().unwrap(),
        a[3].parse().unwrap(),
    );
    let dir = std::path::PathBuf::from(
        a.get(4)
            .cloned()
            .unwrap_or_else(|| format!("/tmp/lanecast-baseline-{q_p}-{seed}")),
    );
    std::fs::create_dir_all(&dir).unwrap();
    let fail = |e: String| -> ! {
        eprintln!("{e}");
        std::process::exit(1)
    };
    let (sumo_bin, netconvert) = (
        sumo::find("sumo").unwrap_or_else(|e| fail(lanecast::error::Chain(&e).to_string())),
        sumo::find("netconvert").unwrap_or_else(|e| fail(lanecast::error::Chain(&e).to_string())),
    );
    let road = Road::from_json(
        &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/i81.json"))
            .unwrap(),
    )
    .unwrap_or_else(|e| fail(lanecast::error::Chain(&e).to_string()));
    let net = network::build(&road, network::SPEED_LIMIT_70_MPH, &dir, "i81", &netconvert)
        .unwrap_or_else(|e| fail(lanecast::error::Chain(&e).to_string()));
    let spec = DemandSpec::paper(q_p, r, seed);
    spec.validate()
        .unwrap_or_else(|e| fail(lanecast::error::Chain(&e).to_string()));
    let deps = generate(&spec);
    let edges: Vec<String> = (0..road.links.len())
        .map(|i| network::edge_id(&road, i))
        .collect();
    // Optional knobs: lcStrategic lcCooperative lcSpeedGain lcAssertive lcKeepRight,
    // overtaking on the right (1/0), lane-change duration (s), HGV cc8 and cc9 (m/s²).
    let knob = |i: usize, d: f64| a.get(i).map_or(d, |v| v.parse().unwrap());
    let behaviour = Behaviour {
        lc_strategic: knob(5, 1.0),
        lc_cooperative: knob(6, 1.0),
        lc_speed_gain: knob(7, 1.0),
        lc_assertive: knob(8, 1.0),
        lc_keep_right: knob(9, 1.0),
        overtake_right: knob(10, 0.0) != 0.0,
        lane_change_duration: knob(11, 0.0),
        hgv_cc8: knob(12, 3.5),
        hgv_cc9: knob(13, 1.5),
    };
    let end: f64 = std::env::var("LANECAST_END").map_or(9000.0, |v| v.parse().unwrap());
    let rou = dir.join("demand.rou.xml");
    std::fs::write(&rou, routes_xml(&deps, &edges, &behaviour)).unwrap();
    let b = run::baseline(&run::RunSetup {
        sumo: &sumo_bin,
        road: &road,
        net: &net,
        routes: &rou,
        departures: &deps,
        behaviour,
        speed_limit: spec.speed_limit,
        step: 0.5,
        end,
        dir: &dir,
        record_lanes: &[2, 3],
        record_from: 0.0,
        control_period: lanecast_case_study::sweep::DEFAULT_CONTROL_PERIOD,
    })
    .unwrap_or_else(|e| fail(lanecast::error::Chain(&e).to_string()));
    std::fs::write(dir.join("detectors.csv"), &b.detector_csv).unwrap();
    let (mean, sd, max, n) =
        run::summary(&b.delays, 1800.0, end).unwrap_or_else(|| fail("no vehicle finished".into()));
    let entered = deps.iter().filter(|d| d.time >= 1800.0).count();
    println!(
        "{behaviour:?} q_p {q_p} r {r} seed {seed}: analysis-period delay mean {mean:.1} s, sd {sd:.1} s, max {max:.1} s over {n} of {entered} vehicles; {} colliding or teleporting; SUMO {:.1} s wall",
        b.trouble.len(),
        b.wall_s
    );
}
