//! `lanecast prob` and `lanecast curve` on the shipped table.

use crate::common::cli::lanecast;
use crate::common::scratch::Scratch;
use std::process::Output;

fn text(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

const LANES: [&str; 6] = [
    "--ego-speed",
    "34",
    "--lane",
    "33,1.15,0.65",
    "--lane",
    "32,1.1,0.6",
];

#[test]
fn prob_prints_the_library_value() {
    let mut args = vec!["prob", "--distance", "1200"];
    args.extend(LANES);
    let o = lanecast(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: f64 = text(&o).trim().parse().unwrap();

    let table = lanecast::format::Table::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tables/default.lct"
    )))
    .unwrap();
    let view = table.view();
    let mut ev = lanecast::model::Evaluator::new(&view);
    let lanes = [
        lanecast::model::Lane::with_defaults(33.0, 1.15, 0.65),
        lanecast::model::Lane::with_defaults(32.0, 1.1, 0.6),
    ];
    assert_eq!(p, ev.probability(34.0, &lanes, 1200.0).unwrap().probability);

    args.push("--json");
    let o = lanecast(&args);
    let v: serde_json::Value = serde_json::from_str(&text(&o)).unwrap();
    assert_eq!(v["probability"].as_f64().unwrap(), p);
    assert_eq!(v["clamped"]["mu"], false);
    let gap = v["lanes"][0]["critical_gap"].as_f64().unwrap();
    assert!(
        (gap - (1.6 * 33.0 + 1.0)).abs() < 1e-12,
        "critical gap {gap}"
    );
}

#[test]
fn gap_and_time_flags_change_the_answer() {
    let base = {
        let mut a = vec!["prob", "--distance", "800"];
        a.extend(LANES);
        a
    };
    let p = |extra: &[&str]| -> f64 {
        let mut a = base.clone();
        a.extend(extra);
        let o = lanecast(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        text(&o).trim().parse().unwrap()
    };
    let default = p(&[]);
    assert!(
        p(&["--gap-extra", "5"]) < default,
        "a larger gap is harder to find"
    );
    assert!(
        p(&["--lane-change-time", "6"]) < default,
        "a longer change leaves less road"
    );
    assert!(p(&["--delta", "1.0"]) > default);
    assert!(p(&["--s0", "0"]) >= default);
}

#[test]
fn curve_writes_csv_and_plots() {
    let mut args = vec!["curve", "--max-distance", "400", "--step", "50"];
    args.extend(LANES);
    let o = lanecast(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = text(&o);
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines[0], "distance,p_2_lanes,p_3_lanes");
    assert_eq!(lines.len(), 1 + 9);
    assert!(lines[9].starts_with("400,"));
    let dir = Scratch::new("plot");
    for ext in ["png", "svg"] {
        let path = dir.join(format!("c.{ext}"));
        let mut a = args.clone();
        a.extend(["--plot", path.to_str().unwrap()]);
        let o = lanecast(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.len() > 1000);
        if ext == "png" {
            assert_eq!(&bytes[1..4], b"PNG");
        } else {
            assert!(String::from_utf8_lossy(&bytes).contains("<svg"));
        }
    }
}

#[test]
fn model_input_errors_exit_2() {
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "prob",
                "--distance",
                "100",
                "--ego-speed",
                "0",
                "--lane",
                "30,1,0.5",
            ],
            "positive",
        ),
        (
            vec![
                "prob",
                "--distance",
                "100",
                "--ego-speed",
                "30",
                "--lane",
                "30,1,-0.5",
            ],
            "sigma",
        ),
        (
            vec![
                "prob",
                "--distance",
                "100",
                "--ego-speed",
                "30",
                "--lane",
                "30,1",
            ],
            "V,MU_T,SIGMA",
        ),
        (
            vec![
                "prob",
                "--distance",
                "100",
                "--ego-speed",
                "30",
                "--lane",
                "30,x,0.5",
            ],
            "not a number",
        ),
        (
            vec![
                "prob",
                "--distance",
                "-5",
                "--ego-speed",
                "30",
                "--lane",
                "30,1,0.5",
            ],
            "distance",
        ),
        (
            vec![
                "prob",
                "--distance",
                "100",
                "--ego-speed",
                "30",
                "--lane",
                "30,1,0.5",
                "--s0",
                "-60",
            ],
            "critical gap",
        ),
        (
            vec![
                "prob",
                "--table",
                "/nonexistent.lct",
                "--distance",
                "1",
                "--ego-speed",
                "3",
                "--lane",
                "3,1,0.5",
            ],
            "cannot read",
        ),
        (
            vec![
                "curve",
                "--max-distance",
                "100",
                "--ego-speed",
                "30",
                "--lane",
                "30,1,0.5",
                "--plot",
                "x.gif",
            ],
            ".png or .svg",
        ),
        (
            vec![
                "curve",
                "--max-distance",
                "100",
                "--step",
                "0",
                "--ego-speed",
                "30",
                "--lane",
                "30,1,0.5",
            ],
            "step",
        ),
    ];
    for (args, msg) in cases {
        let o = lanecast(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: `{err}` lacks `{msg}`");
    }
}
