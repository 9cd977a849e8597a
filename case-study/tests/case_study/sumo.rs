//! The case study's network and TraCI client against a real SUMO.
//!
//! Needs SUMO (`pip install eclipse-sumo==1.28.0`); without it the tests
//! print why and pass, unless `LANECAST_REQUIRE_SUMO=1`.

use lanecast::advisor::road::Road;
use lanecast_case_study::traci::{Client, Value, var};
use lanecast_case_study::{network, run, sumo};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The repository (workspace) root.
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn binaries() -> Option<(PathBuf, PathBuf)> {
    match (sumo::find("sumo"), sumo::find("netconvert")) {
        (Ok(s), Ok(n)) => Some((s, n)),
        (Err(e), _) | (_, Err(e)) => {
            assert!(
                std::env::var("LANECAST_REQUIRE_SUMO").map_or(true, |v| v != "1"),
                "LANECAST_REQUIRE_SUMO=1: {e}"
            );
            eprintln!("skipping: {e}");
            None
        }
    }
}

fn i81() -> Road {
    Road::from_json(lanecast::advisor::road::I81_JSON).unwrap()
}

/// A 1200 s run at step 0.5 s; the controlled test records lanes 1-3.
fn setup<'a>(
    sumo: &'a std::path::Path,
    road: &'a Road,
    net: &'a std::path::Path,
    routes: &'a std::path::Path,
    deps: &'a [lanecast_case_study::demand::Departure],
    dir: &'a std::path::Path,
    record_lanes: &'a [u32],
) -> run::RunSetup<'a> {
    run::RunSetup {
        sumo,
        road,
        net,
        routes,
        departures: deps,
        behaviour: lanecast_case_study::demand::Behaviour::default(),
        speed_limit: lanecast_case_study::demand::MPH * 70.0,
        step: 0.5,
        end: 1500.0,
        dir,
        record_lanes,
        record_from: 0.0,
        control_period: lanecast_case_study::sweep::DEFAULT_CONTROL_PERIOD,
    }
}

/// The scenario files of a test run in a fresh folder: the network, the
/// generated departures of `spec` and their route file with `behaviour`.
struct Scenario {
    dir: Scratch,
    road: Road,
    net: PathBuf,
    rou: PathBuf,
    deps: Vec<lanecast_case_study::demand::Departure>,
}

fn scenario(
    name: &str,
    netconvert: &std::path::Path,
    spec: &lanecast_case_study::demand::DemandSpec,
    behaviour: &lanecast_case_study::demand::Behaviour,
) -> Scenario {
    use lanecast_case_study::demand::{generate, routes_xml};
    let dir = net_dir(name);
    let road = i81();
    let net = network::build(&road, network::SPEED_LIMIT_70_MPH, &dir, "i81", netconvert).unwrap();
    let deps = generate(spec);
    let edges: Vec<String> = (0..road.links.len())
        .map(|i| network::edge_id(&road, i))
        .collect();
    let rou = dir.join("demand.rou.xml");
    std::fs::write(&rou, routes_xml(&deps, &edges, behaviour)).unwrap();
    Scenario {
        dir,
        road,
        net,
        rou,
        deps,
    }
}

use crate::common::scratch::Scratch;

fn net_dir(name: &str) -> Scratch {
    Scratch::new(&format!("sumo-{name}"))
}

#[test]
fn missing_sumo_is_a_clear_error() {
    let e = sumo::find("no-such-sumo-binary").unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("pip install eclipse-sumo==1.28.0"), "{msg}");
    assert!(msg.contains("SUMO_HOME"), "{msg}");
}

#[test]
fn the_leftmost_lanes_end_at_each_drop() {
    let Some((_, netconvert)) = binaries() else {
        return;
    };
    let dir = net_dir("net");
    let net = network::build(
        &i81(),
        network::SPEED_LIMIT_70_MPH,
        &dir,
        "i81",
        &netconvert,
    )
    .unwrap();
    let text = std::fs::read_to_string(&net).unwrap();
    let mut by_pair: BTreeMap<(String, String), BTreeSet<(u32, u32)>> = BTreeMap::new();
    for (from, fl, to, tl) in network::connections(&text).unwrap() {
        by_pair.entry((from, to)).or_default().insert((fl, tl));
    }
    let pairs = |from: &str, to: &str| {
        by_pair
            .get(&(from.into(), to.into()))
            .cloned()
            .unwrap_or_default()
    };
    let straight = |n: u32| (0..n).map(|l| (l, l)).collect::<BTreeSet<_>>();
    assert_eq!(pairs("link1", "link2"), straight(4));
    // 4 -> 3: lanes 0..2 continue, lane 3 (leftmost) ends.
    assert_eq!(pairs("link2", "link3"), straight(3));
    assert_eq!(pairs("link3", "link4"), straight(3));
    // 3 -> 2: lane 2 (leftmost) ends.
    assert_eq!(pairs("link4", "link5"), straight(2));
    assert_eq!(by_pair.len(), 4, "no other edge pairs: {by_pair:?}");
    // Aligned on the right side: lane k lies at the same lateral offset on
    // every edge, so the continuing lanes run straight through each drop.
    let mut y_of_lane: BTreeMap<u32, BTreeSet<String>> = BTreeMap::new();
    for lane in text.split("<lane id=\"").skip(1) {
        let id = &lane[..lane.find('"').unwrap()];
        let Some(k) = id.strip_prefix("link").and_then(|r| r.split_once('_')) else {
            continue;
        };
        let shape = lane.split("shape=\"").nth(1).unwrap();
        let shape = &shape[..shape.find('"').unwrap()];
        for point in shape.split(' ') {
            let y = point.split(',').nth(1).unwrap().to_string();
            y_of_lane.entry(k.1.parse().unwrap()).or_default().insert(y);
        }
    }
    assert_eq!(y_of_lane.len(), 4, "{y_of_lane:?}");
    for (k, ys) in &y_of_lane {
        assert_eq!(ys.len(), 1, "lane {k} moves sideways: {ys:?}");
    }
    // Lane counts and the 70 mph limit.
    assert!(text.contains(r#"<edge id="link2" from="n1" to="n2""#));
    assert!(text.contains(r#"speed="31.29""#), "speed limit 70 mph");
}

/// The I-81 network in a fresh folder `name` and a route file of `n` cars
/// (`v0`, `v1`, …) entering every `spacing` seconds on lanes 0, 1, 2, 3 in
/// turn at full speed: (folder, network, route file).
fn few_cars(
    name: &str,
    netconvert: &std::path::Path,
    n: u32,
    spacing: f64,
) -> (Scratch, PathBuf, PathBuf) {
    let dir = net_dir(name);
    let net = network::build(&i81(), network::SPEED_LIMIT_70_MPH, &dir, "i81", netconvert).unwrap();
    let mut routes = String::from(
        r#"<routes>
    <vType id="car" length="4.8" maxSpeed="40" carFollowModel="W99"/>
    <route id="r" edges="link1 link2 link3 link4 link5"/>
"#,
    );
    for k in 0..n {
        routes += &format!(
            "    <vehicle id=\"v{k}\" type=\"car\" route=\"r\" depart=\"{}\" departLane=\"{}\" departSpeed=\"max\"/>\n",
            f64::from(k) * spacing,
            k % 4
        );
    }
    routes += "</routes>\n";
    let rou = dir.join("i81.rou.xml");
    std::fs::write(&rou, routes).unwrap();
    (dir, net, rou)
}

/// SUMO's arguments for the [`few_cars`] network and routes, without the
/// step log, plus `extra`.
fn few_cars_args<'a>(net: &'a Path, rou: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "-n",
        net.to_str().unwrap(),
        "-r",
        rou.to_str().unwrap(),
        "--no-step-log",
        "true",
    ];
    a.extend_from_slice(extra);
    a
}

/// The ids of a subscription's string-list variable `v`, none where the
/// step did not report it.
fn str_list(s: &lanecast_case_study::traci::Subscription, v: u8) -> Vec<String> {
    s.get(v)
        .and_then(|x| x.as_str_list())
        .unwrap_or(&[])
        .to_vec()
}

#[test]
fn traci_steps_subscribes_and_changes_lanes_on_a_real_sumo() {
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let (dir, net, rou) = few_cars("traci", &netconvert, 20, 2.0);
    let (mut child, mut c) = Client::launch(
        &sumo_bin,
        &few_cars_args(
            &net,
            &rou,
            &[
                "--step-length",
                "0.5",
                "--collision.action",
                "warn",
                "--end",
                "900",
            ],
        ),
        &dir.join("sumo.log"),
    )
    .unwrap();
    let (api, name) = c.version().unwrap();
    assert!(api >= 20, "TraCI API {api}");
    assert!(name.contains("SUMO"), "{name}");
    c.subscribe_simulation(&[
        var::DEPARTED_IDS,
        var::ARRIVED_IDS,
        var::COLLIDING_IDS,
        var::TELEPORT_STARTING_IDS,
        var::TIME,
    ])
    .unwrap();
    let (mut departed, mut arrived, mut trouble) = (BTreeSet::new(), BTreeSet::new(), Vec::new());
    let mut asked = false;
    let mut changed = false;
    let mut steps = 0;
    while arrived.len() < 20 && steps < 1800 {
        let subs = c.step(0.0).unwrap();
        steps += 1;
        let mut new = Vec::new();
        for s in &subs {
            if s.id.is_empty() {
                new.extend(str_list(s, var::DEPARTED_IDS));
                arrived.extend(str_list(s, var::ARRIVED_IDS));
                trouble.extend(str_list(s, var::COLLIDING_IDS));
                trouble.extend(str_list(s, var::TELEPORT_STARTING_IDS));
                let t = s.get(var::TIME).and_then(|v| v.as_f64()).unwrap();
                assert!(
                    (t - steps as f64 * 0.5).abs() < 1e-9,
                    "time {t} after {steps} steps"
                );
            } else if s.id == "v3" {
                let lane = s.get(var::LANE_INDEX).and_then(|v| v.as_i32()).unwrap();
                let road = s
                    .get(var::ROAD_ID)
                    .and_then(|v| v.as_str())
                    .unwrap()
                    .to_string();
                let speed = s.get(var::SPEED).and_then(|v| v.as_f64()).unwrap();
                assert!((0.0..45.0).contains(&speed));
                if road == "link1" && lane == 3 && !asked {
                    c.change_lane("v3", 1, 30.0).unwrap();
                    asked = true;
                }
                if asked && lane == 1 {
                    changed = true;
                }
            }
        }
        for id in new {
            c.subscribe_vehicle(
                &id,
                &[
                    var::SPEED,
                    var::LANE_INDEX,
                    var::ROAD_ID,
                    var::LANE_POSITION,
                ],
            )
            .unwrap();
            departed.insert(id);
        }
    }
    c.close().unwrap();
    let _ = child.wait();
    assert_eq!(departed.len(), 20, "all vehicles departed");
    assert_eq!(
        arrived.len(),
        20,
        "all vehicles arrived after {steps} steps"
    );
    assert!(trouble.is_empty(), "collisions or teleports: {trouble:?}");
    assert!(asked, "v3 was seen on the leftmost lane of link 1");
    assert!(changed, "v3 moved to lane 1 when asked");
    // A refused command is an error value, not a panic.
    let (mut child, mut c) = Client::launch(
        &sumo_bin,
        &few_cars_args(&net, &rou, &[]),
        &dir.join("sumo2.log"),
    )
    .unwrap();
    let e = c.change_lane("nobody", 0, 1.0).unwrap_err();
    assert!(e.to_string().contains("refused"), "{e}");
    c.close().unwrap();
    let _ = child.wait();
}

/// `step_visit` (no allocation per object) reads exactly what `step` reads:
/// two identical SUMO processes in lockstep, one read each way, with every
/// vehicle's position in one context subscription.
#[test]
fn step_visit_reads_the_same_context_as_step() {
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let (dir, net, rou) = few_cars("visit", &netconvert, 40, 1.0);
    let args = few_cars_args(&net, &rou, &["--step-length", "0.5", "--end", "300"]);
    let (mut child_a, mut a) = Client::launch(&sumo_bin, &args, &dir.join("a.log")).unwrap();
    let (mut child_b, mut b) = Client::launch(&sumo_bin, &args, &dir.join("b.log")).unwrap();
    for c in [&mut a, &mut b] {
        c.subscribe_simulation(&[var::TIME]).unwrap();
        c.subscribe_all_vehicles(&[var::POSITION]).unwrap();
    }
    let (mut seen, mut most) = (0usize, 0usize);
    for k in 1..=150 {
        let t = k as f64;
        let from_step: Vec<(String, Vec<(u8, Value)>)> = a
            .step(t)
            .unwrap()
            .into_iter()
            .map(|s| (s.id, s.values))
            .collect();
        let mut from_visit = Vec::new();
        b.step_visit(t, |_, id, values| {
            from_visit.push((id.to_string(), values.to_vec()))
        })
        .unwrap();
        assert_eq!(from_step, from_visit, "at {t} s");
        seen += from_visit.len();
        most = most.max(from_visit.len());
    }
    assert!(most > 10, "at most {most} objects in one answer");
    assert!(seen > 1000, "{seen} objects over the run");
    a.close().unwrap();
    b.close().unwrap();
    let _ = child_a.wait();
    let _ = child_b.wait();
}

#[test]
fn sumo_runs_the_generated_demand_without_teleports() {
    use lanecast_case_study::demand::{Behaviour, DemandSpec};
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let mut spec = DemandSpec::paper(4400.0, 0.4, 42);
    spec.duration = 600.0;
    let Scenario {
        dir,
        net,
        rou,
        deps,
        ..
    } = scenario("demand", &netconvert, &spec, &Behaviour::default());
    let stats = dir.join("stats.xml");
    let o = std::process::Command::new(&sumo_bin)
        .args([
            "-n",
            net.to_str().unwrap(),
            "-r",
            rou.to_str().unwrap(),
            "--step-length",
            "0.5",
            "--end",
            "900",
        ])
        .args([
            "--no-step-log",
            "true",
            "--duration-log.statistics",
            "true",
            "--statistic-output",
        ])
        .arg(&stats)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = std::fs::read_to_string(&stats).unwrap();
    let attr = |tag: &str, name: &str| -> f64 {
        let t = &s[s.find(&format!("<{tag} ")).unwrap()..];
        let k = format!(" {name}=\"");
        let i = t.find(&k).unwrap() + k.len();
        t[i..i + t[i..].find('"').unwrap()].parse().unwrap()
    };
    assert_eq!(attr("vehicles", "loaded") as usize, deps.len());
    assert_eq!(
        attr("vehicles", "inserted") as usize,
        deps.len(),
        "every vehicle got in"
    );
    assert_eq!(attr("teleports", "total"), 0.0);
    assert_eq!(attr("safety", "collisions"), 0.0);
}

#[test]
fn a_baseline_run_gives_delays_and_detector_records_that_fit() {
    use lanecast::advisor::traffic::TrafficParams;
    use lanecast_case_study::demand::{Behaviour, DemandSpec};
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let mut spec = DemandSpec::paper(4400.0, 0.4, 42);
    spec.duration = 1200.0;
    let Scenario {
        dir,
        road,
        net,
        rou,
        deps,
    } = scenario("baseline", &netconvert, &spec, &Behaviour::default());
    let b = run::baseline(&setup(&sumo_bin, &road, &net, &rou, &deps, &dir, &[])).unwrap();
    eprintln!(
        "1500 s baseline: {} delays in {:.1} s wall",
        b.delays.len(),
        b.wall_s
    );
    // Every vehicle crosses the section within the extra 300 s.
    assert_eq!(b.delays.len(), deps.len());
    assert!(
        b.delays.iter().all(|d| d.delay > -1.0),
        "no vehicle beats its desired speed by more than a step"
    );
    let (mean, _, max, n) = run::summary(&b.delays, 0.0, 1500.0).unwrap();
    assert_eq!(n, deps.len());
    assert!(mean >= 0.0 && mean < max);
    // 2400 veh/h on four lanes: the fit has parameters for every lane of link 1.
    let params = TrafficParams::fit(&b.detector_csv, 900.0, 30).unwrap();
    for lane in 0..4 {
        let t = params.at("1", lane, 450.0).expect("link 1 fitted");
        let (v, mu, sigma) = t.fit.expect("enough vehicles");
        assert!((25.0..40.0).contains(&v), "lane {lane} speed {v}");
        assert!(mu.is_finite() && sigma > 0.0, "lane {lane}: {mu} {sigma}");
    }
}

#[test]
fn a_controlled_run_advises_smart_cars_without_teleports_or_collisions() {
    use lanecast::advisor::traffic::TrafficParams;
    use lanecast::advisor::{Advisor, AdvisorConfig};
    use lanecast_case_study::demand::{Behaviour, DemandSpec};
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let mut spec = DemandSpec::paper(4400.0, 0.7, 42);
    spec.duration = 1200.0;
    spec.peak = (300.0, 900.0);
    let Scenario {
        dir,
        road,
        net,
        rou,
        deps,
    } = scenario("controlled", &netconvert, &spec, &Behaviour::default());
    let b = run::baseline(&setup(&sumo_bin, &road, &net, &rou, &deps, &dir, &[])).unwrap();
    let params = TrafficParams::fit(&b.detector_csv, 900.0, 30).unwrap();
    let table =
        lanecast::format::Table::load(std::path::Path::new(&format!("{ROOT}/tables/default.lct")))
            .unwrap();
    let view = table.view();
    let mut advisor = Advisor::new(&view, road.clone(), params, AdvisorConfig::default());
    let c = run::controlled(
        &setup(&sumo_bin, &road, &net, &rou, &deps, &dir, &[1, 2, 3]),
        &mut advisor,
        std::env::var("SAFETY_SEED").map_or(7, |s| s.parse().unwrap()),
        lanecast_case_study::controller::AdviceMode::Replaces,
        lanecast_case_study::controller::Execution::Sumo,
    )
    .unwrap();
    eprintln!(
        "1500 s: baseline {:.1} s wall, controlled {:.1} s wall ({:.2}x); {} evaluations, {} lane changes commanded ({} vehicles), {} held back",
        b.wall_s,
        c.outcome.wall_s,
        c.outcome.wall_s / b.wall_s,
        c.evaluations,
        c.commanded,
        c.advised_vehicles,
        c.held_back
    );
    assert!(
        c.outcome.trouble.is_empty(),
        "teleports or collisions: {:?}",
        c.outcome.trouble
    );
    assert_eq!(
        c.outcome.delays.len(),
        deps.len(),
        "every vehicle crossed the section"
    );
    assert!(c.evaluations > 1000, "the advisor was consulted");
    assert!(
        c.advised_vehicles > 50,
        "smart cars received advice: {}",
        c.advised_vehicles
    );
    // Time-space records: lane 3 (leftmost) covers links 1-2 (63 cells of
    // 100 ft), 15 periods of 100 s; smart cars left it, density was seen.
    let ts = c.outcome.time_space.as_ref().expect("time-space records");
    let g = ts.lane(3).unwrap();
    assert_eq!((g.cells, g.periods), (63, 15));
    let left: u32 = g.departures.iter().sum();
    let smart_on_3 = deps
        .iter()
        .filter(|d| d.kind == lanecast_case_study::demand::Kind::Smart && d.lane == 3)
        .count() as u32;
    eprintln!("lane 3: {left} smart departures, {smart_on_3} smart cars entered on it");
    assert!(left >= smart_on_3 / 2 && left > 10, "{left} departures");
    assert!(g.density.iter().flatten().any(|&d| d > 5.0));
    assert!(g.speed.iter().flatten().all(|&v| (0.0..100.0).contains(&v)));
    assert!(b.time_space.is_none());
    let (mean_b, ..) = run::summary(&b.delays, 0.0, 1500.0).unwrap();
    let (mean_c, ..) = run::summary(&c.outcome.delays, 0.0, 1500.0).unwrap();
    eprintln!("mean delay: baseline {mean_b:.1} s, controlled {mean_c:.1} s");
    assert!(mean_c.is_finite() && mean_c >= 0.0);
}

/// One smart car entering on the leftmost lane among a few plain cars: it
/// is advised and commanded for the first drop (its lane, the 4th from the
/// right, ends there), re-armed on the 3rd lane, which ends at the second
/// drop, and advised and commanded again for it, in both executions.
#[test]
fn one_smart_car_is_advised_at_both_drops() {
    use lanecast::advisor::traffic::TrafficParams;
    use lanecast::advisor::{Advisor, AdvisorConfig};
    use lanecast_case_study::controller::Execution;
    use lanecast_case_study::demand::{Behaviour, Departure, Kind, routes_xml};
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let dir = net_dir("two-drops");
    let road = i81();
    let net = network::build(&road, network::SPEED_LIMIT_70_MPH, &dir, "i81", &netconvert).unwrap();
    // v0 smart on lane 3 at t = 10 s; plain cars every 3 s on lanes 0-2.
    let mut deps = vec![Departure {
        index: 0,
        time: 10.0,
        kind: Kind::Smart,
        speed_factor: 1.0,
        lane: 3,
    }];
    for k in 1..12u64 {
        deps.push(Departure {
            index: k,
            time: 3.0 * k as f64,
            kind: Kind::Car,
            speed_factor: 1.0,
            lane: (k % 3) as u32,
        });
    }
    deps.sort_by(|a, b| a.time.total_cmp(&b.time));
    let edges: Vec<String> = (0..road.links.len())
        .map(|i| network::edge_id(&road, i))
        .collect();
    let rou = dir.join("demand.rou.xml");
    std::fs::write(&rou, routes_xml(&deps, &edges, &Behaviour::default())).unwrap();
    // The advisor believes in dense target lanes (median time headway 1 s,
    // sigma 0.5), so P is below the threshold for each lane end at once;
    // the real plain traffic is light, so the safety check passes.
    let mut csv = String::from("link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n");
    for l in &road.links {
        for lane in 0..l.lanes {
            csv += &format!("{},{lane},0,10000,30,0,0.5,100,\n", l.id);
        }
    }
    let table =
        lanecast::format::Table::load(std::path::Path::new(&format!("{ROOT}/tables/default.lct")))
            .unwrap();
    let view = table.view();
    for execution in [Execution::Sumo, Execution::Toledo] {
        let params = TrafficParams::from_csv(&csv).unwrap();
        let config = AdvisorConfig {
            threshold: 0.99,
            ..AdvisorConfig::default()
        };
        let mut advisor = Advisor::new(&view, road.clone(), params, config);
        let mut s = setup(&sumo_bin, &road, &net, &rou, &deps, &dir, &[]);
        s.end = 400.0;
        let c = run::controlled(
            &s,
            &mut advisor,
            7,
            lanecast_case_study::controller::AdviceMode::Replaces,
            execution,
        )
        .unwrap();
        eprintln!(
            "{execution:?}: {} evaluations, {} commanded, {} re-armed, {} advised vehicles",
            c.evaluations, c.commanded, c.rearmed, c.advised_vehicles
        );
        assert_eq!(c.advised_vehicles, 1, "{execution:?}");
        assert_eq!(c.rearmed, 1, "{execution:?}: re-armed for the second drop");
        assert!(c.commanded >= 2, "{execution:?}: commanded at both drops");
        assert!(c.outcome.trouble.is_empty(), "{:?}", c.outcome.trouble);
        assert_eq!(c.outcome.delays.len(), deps.len());
    }
}

/// Plain cars entering on the leftmost lane in light traffic: with SUMO's
/// LC2013 they leave it long before the first lane-end sign (keep-right);
/// with `--reaction signs` none leaves it before the sign.
#[test]
fn plain_cars_keep_the_ending_lane_until_the_sign_under_signs() {
    use lanecast_case_study::controller::Reaction;
    use lanecast_case_study::demand::{Behaviour, Departure, Kind, routes_xml};
    use lanecast_case_study::timespace::reaction_distances;
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let dir = net_dir("signs");
    let road = i81();
    let net = network::build(&road, network::SPEED_LIMIT_70_MPH, &dir, "i81", &netconvert).unwrap();
    let deps: Vec<Departure> = (0..20u64)
        .map(|k| Departure {
            index: k,
            time: 4.0 * k as f64,
            kind: Kind::Car,
            speed_factor: 1.0,
            lane: 3,
        })
        .collect();
    let edges: Vec<String> = (0..road.links.len())
        .map(|i| network::edge_id(&road, i))
        .collect();
    let rou = dir.join("demand.rou.xml");
    std::fs::write(&rou, routes_xml(&deps, &edges, &Behaviour::default())).unwrap();
    let sign_1 = road.drops[0].position - road.drops[0].sign_position;
    let mut medians = Vec::new();
    for reaction in [Reaction::Lc2013, Reaction::Signs] {
        // Recording lane 3 writes SUMO's lane-change output.
        let mut s = setup(&sumo_bin, &road, &net, &rou, &deps, &dir, &[3]);
        s.end = 400.0;
        let o = run::baseline_with(&s, reaction).unwrap();
        assert!(o.trouble.is_empty(), "{:?}", o.trouble);
        let xml = std::fs::read_to_string(dir.join("baseline-lanechanges.xml")).unwrap();
        let d = reaction_distances(&road, &xml, None).unwrap();
        assert_eq!(
            d[0].len(),
            deps.len(),
            "{reaction:?}: every car left lane 3"
        );
        let median = d[0][d[0].len() / 2];
        eprintln!(
            "{reaction:?}: distances before drop 1 where cars left lane 3: {:.0}..{:.0} m, median {median:.0} m (first sign {sign_1:.0} m before it)",
            d[0][0],
            d[0][d[0].len() - 1]
        );
        medians.push(median);
        if reaction == Reaction::Signs {
            assert!(
                d[0].iter().all(|&x| x <= sign_1 + 1.0),
                "left before the sign: {:?}",
                d[0]
            );
        }
    }
    assert!(medians[0] > sign_1, "LC2013 leaves earlier: {medians:?}");
}

/// A SUMO that exits before it listens (here `false`, which exits at once)
/// fails the launch at once, not after the 20 s connect timeout, and the
/// error says so.
#[cfg(unix)]
#[test]
fn a_sumo_that_exits_at_once_fails_the_launch_without_waiting() {
    let dir = net_dir("exits-at-once");
    let started = std::time::Instant::now();
    let err = Client::launch(std::path::Path::new("false"), &[], &dir.join("sumo.log"))
        .expect_err("`false` never accepts a connection");
    assert!(
        started.elapsed() < std::time::Duration::from_secs(10),
        "took {:?}",
        started.elapsed()
    );
    assert!(err.to_string().contains("exited"), "{err}");
}

/// Launches from several threads at once each get their own SUMO: every
/// client passes the handshake and steps its own simulation to its end
/// (two clients handed one port used to connect to the same SUMO, which
/// reset one of them).
#[test]
fn simultaneous_launches_each_get_their_own_sumo() {
    let Some((sumo_bin, netconvert)) = binaries() else {
        return;
    };
    let (dir, net, rou) = few_cars("parallel-launch", &netconvert, 4, 2.0);
    let ends: Vec<f64> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..6u32)
            .map(|k| {
                let (sumo_bin, net, rou, dir) = (&sumo_bin, &net, &rou, &dir);
                s.spawn(move || {
                    let (mut child, mut c) = Client::launch(
                        sumo_bin,
                        &few_cars_args(net, rou, &["--end", "1000"]),
                        &dir.join(format!("sumo-{k}.log")),
                    )
                    .unwrap();
                    c.subscribe_simulation(&[var::TIME]).unwrap();
                    let mut time = 0.0;
                    for _ in 0..(20 + 5 * k) {
                        for sub in c.step(0.0).unwrap() {
                            for (id, value) in &sub.values {
                                if let (true, Value::Double(t)) = (*id == var::TIME, value) {
                                    time = *t;
                                }
                            }
                        }
                    }
                    c.close().unwrap();
                    let _ = child.wait();
                    time
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    // Each simulation is at its own step count: no client drove another's.
    for (k, t) in ends.iter().enumerate() {
        assert_eq!(*t, f64::from(20 + 5 * k as u32), "launch {k}");
    }
}
