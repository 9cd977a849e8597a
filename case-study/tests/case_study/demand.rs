//! The case study's demand: flows, shares and speeds within 4 standard
//! errors of what was asked, reproducible by seed, and a route file SUMO
//! loads.

use lanecast_case_study::demand::{Behaviour, DemandSpec, Kind, MPH, generate, routes_xml};

#[test]
fn flows_shares_and_speeds_follow_the_spec() {
    let spec = DemandSpec::paper(4800.0, 0.4, 42);
    spec.validate().unwrap();
    let deps = generate(&spec);
    assert!(
        deps.windows(2).all(|w| w[0].time <= w[1].time),
        "time order"
    );
    let count =
        |lo: f64, hi: f64| deps.iter().filter(|d| d.time >= lo && d.time < hi).count() as f64;
    // Poisson counts: mean λT, SE sqrt(λT).
    for (lo, hi, q) in [
        (0.0, 3600.0, 2400.0),
        (3600.0, 7200.0, 4800.0),
        (7200.0, 9000.0, 2400.0),
    ] {
        let mean = q * (hi - lo) / 3600.0;
        let n = count(lo, hi);
        assert!(
            (n - mean).abs() <= 4.0 * mean.sqrt(),
            "{lo}..{hi}: {n} vehicles, expected {mean}"
        );
    }
    // Shares: binomial, SE sqrt(p(1-p)/n).
    let share = |kind: Kind, peak: bool| {
        let sel: Vec<_> = deps
            .iter()
            .filter(|d| (d.time >= 3600.0 && d.time < 7200.0) == peak)
            .collect();
        let n = sel.len() as f64;
        (sel.iter().filter(|d| d.kind == kind).count() as f64 / n, n)
    };
    for (kind, peak, p) in [
        (Kind::Hgv, true, 0.15),
        (Kind::Hgv, false, 0.20),
        (Kind::Smart, true, 0.40),
        (Kind::Smart, false, 0.40),
        (Kind::Car, true, 0.45),
        (Kind::Car, false, 0.40),
    ] {
        let (got, n) = share(kind, peak);
        let se = (p * (1.0 - p) / n).sqrt();
        assert!(
            (got - p).abs() <= 4.0 * se,
            "{kind:?} peak={peak}: {got} vs {p} ± {se}"
        );
    }
    // Desired speeds: uniform on 67..80 mph; mean 73.5 mph, SD 13/sqrt(12).
    let speeds: Vec<f64> = deps.iter().map(|d| d.speed_factor * 70.0).collect();
    assert!(speeds.iter().all(|&v| (67.0..=80.0).contains(&v)));
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    let se = 13.0 / 12f64.sqrt() / (speeds.len() as f64).sqrt();
    assert!(
        (mean - 73.5).abs() <= 4.0 * se,
        "mean desired speed {mean} mph"
    );
    // Lanes: uniform over 4.
    for lane in 0..4 {
        let p = deps.iter().filter(|d| d.lane == lane).count() as f64 / deps.len() as f64;
        let se = (0.25 * 0.75 / deps.len() as f64).sqrt();
        assert!((p - 0.25).abs() <= 4.0 * se, "lane {lane}: {p}");
    }
    // The same seed gives the same vehicles; another seed others.
    assert_eq!(generate(&spec), deps);
    assert_ne!(generate(&DemandSpec::paper(4800.0, 0.4, 47)), deps);
    let _ = MPH;
}

#[test]
fn bad_specs_are_refused() {
    let mut s = DemandSpec::paper(4400.0, 0.7, 1);
    s.smart = 0.9;
    assert!(s.validate().unwrap_err().to_string().contains("exceeds 1"));
    let mut s = DemandSpec::paper(4400.0, 0.1, 1);
    s.base_flow = -1.0;
    assert!(s.validate().is_err());
}

#[test]
fn the_route_file_names_every_vehicle_with_its_speed_factor() {
    let mut spec = DemandSpec::paper(4400.0, 0.1, 42);
    spec.duration = 120.0;
    let deps = generate(&spec);
    let edges: Vec<String> = (1..=5).map(|i| format!("link{i}")).collect();
    let behaviour = Behaviour::default();
    let xml = routes_xml(&deps, &edges, &behaviour);
    assert_eq!(xml.matches("<vehicle ").count(), deps.len());
    assert!(xml.contains(r#"carFollowModel="W99" minGap="1.50" cc1="0.90" cc2="4.00""#));
    assert!(xml.contains(r#"<route id="road" edges="link1 link2 link3 link4 link5"/>"#));
    assert!(xml.contains(&format!("speedFactor=\"{:.4}\"", deps[0].speed_factor)));
}

#[test]
fn hgv_accelerations_and_simulation_options_follow_the_behaviour() {
    let b = Behaviour {
        hgv_cc8: 1.25,
        hgv_cc9: 0.625,
        overtake_right: true,
        lane_change_duration: 3.0,
        ..Behaviour::default()
    };
    let xml = routes_xml(&[], &["link1".to_string()], &b);
    let line = |id: &str| {
        xml.lines()
            .find(|l| l.contains(&format!(r#"<vType id="{id}""#)))
            .unwrap()
            .to_string()
    };
    assert!(
        line("hgv").contains(r#"cc8="1.25" cc9="0.625""#),
        "{}",
        line("hgv")
    );
    for car in ["car", "smart"] {
        assert!(!line(car).contains("cc8="), "{}", line(car));
    }
    assert_eq!(
        b.sumo_options(),
        [
            "--lanechange.overtake-right",
            "true",
            "--lanechange.duration",
            "3"
        ]
    );
    assert!(Behaviour::default().sumo_options().is_empty());
    // A behaviour written before these knobs existed reads as SUMO's defaults.
    let old: Behaviour = serde_json::from_str(
        r#"{"lc_strategic":1,"lc_cooperative":1,"lc_speed_gain":1,"lc_assertive":2,"lc_keep_right":0.6}"#,
    )
    .unwrap();
    assert_eq!(
        (old.hgv_cc8, old.hgv_cc9, old.overtake_right),
        (3.5, 1.5, false)
    );
}
