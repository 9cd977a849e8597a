//! `lanecast fit-traffic` and `lanecast advise` end to end.

use crate::common::cli::lanecast;
use crate::common::scratch::Scratch;

#[test]
fn fit_then_advise() {
    let dir = Scratch::new("advise");
    // Deterministic detector records: lane 2 of link 2 (998.3 m to 1912.2 m), a passage every 2.5-3.5 s.
    let mut csv = String::from("detector,lane,time_s,speed_mps\n");
    let mut t = 0.0;
    let mut k = 0u64;
    loop {
        k = k
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        t += 2.5 + (k >> 40) as f64 / (1u64 << 24) as f64;
        if t >= 1800.0 {
            break;
        }
        csv += &format!("2,2,{t:.3},26.5\n");
    }
    let records = dir.join("records.csv");
    std::fs::write(&records, csv).unwrap();
    let params = dir.join("params.csv");
    let o = lanecast(&[
        "fit-traffic",
        records.to_str().unwrap(),
        "-o",
        params.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&params).unwrap();
    assert!(text.starts_with("link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n"));
    assert_eq!(text.lines().count(), 3, "{text}");

    let advise = |position: &str, extra: &[&str]| -> serde_json::Value {
        let mut a = vec![
            "advise",
            "--road",
            "examples/i81.json",
            "--params",
            params.to_str().unwrap(),
            "--lane",
            "3",
            "--position",
            position,
            "--speed",
            "31",
            "--time",
            "100",
            "--json",
        ];
        a.extend(extra);
        let o = lanecast(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    // 1912.2 m is the first lane end; 100 m before it a change is due.
    let near = advise("1812", &[]);
    assert_eq!(near["decision"], "change_lanes");
    assert_eq!(near["reason"], "threshold_crossed");
    assert!(near["probability"].as_f64().unwrap() < 0.9);
    assert_eq!(near["lane_changes"], 1);
    let far = advise("1000", &["--threshold", "0.1"]);
    assert_eq!(far["decision"], "stay");
    assert_eq!(far["reason"], "above_threshold");
    let unsafe_gap = advise("1812", &["--lead", "1,31", "--lag", "200,31"]);
    assert_eq!(unsafe_gap["decision"], "stay");
    assert_eq!(unsafe_gap["reason"], "unsafe_gap");
    // Link 1 has no parameters: reported, not guessed.
    let missing = advise("500", &[]);
    assert_eq!(missing["reason"], "parameters_missing");

    // Errors: a road without a lane drop, a malformed record, a bad threshold.
    let flat = dir.join("flat.json");
    std::fs::write(
        &flat,
        r#"{"links": [{"id": "1", "length": 1000, "lanes": 2}]}"#,
    )
    .unwrap();
    let o = lanecast(&[
        "advise",
        "--road",
        flat.to_str().unwrap(),
        "--params",
        params.to_str().unwrap(),
        "--lane",
        "1",
        "--position",
        "5",
        "--speed",
        "30",
        "--time",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no lane drop"));
    std::fs::write(
        &records,
        "detector,lane,time_s,speed_mps\n1,0,1,30\n1,0,oops,30\n",
    )
    .unwrap();
    let o = lanecast(&[
        "fit-traffic",
        records.to_str().unwrap(),
        "-o",
        params.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("line 3"));
}

/// Issue 34, item 7: `advise` takes the critical gap as `prob` does.
#[test]
fn advise_takes_the_critical_gap_flags_of_prob() {
    let dir = Scratch::new("advise-gap");
    let params = crate::common::one_interval_params(&dir);
    let road = format!("{}/examples/i81.json", env!("CARGO_MANIFEST_DIR"));
    let p = |extra: &[&str]| -> f64 {
        let mut args = vec![
            "advise",
            "--road",
            &road,
            "--params",
            params.to_str().unwrap(),
            "--lane",
            "2",
            "--position",
            "1000",
            "--speed",
            "25",
            "--time",
            "100",
            "--json",
        ];
        args.extend_from_slice(extra);
        let o = lanecast(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["probability"].as_f64().unwrap()
    };
    let default = p(&[]);
    // The defaults spelled out give the same bits.
    assert_eq!(
        default.to_bits(),
        p(&["--delta", "1.6", "--s0", "1", "--gap-extra", "0"]).to_bits()
    );
    // A longer critical gap, by any of the three terms, is harder to find.
    for extra in [
        &["--delta", "3"][..],
        &["--s0", "50"],
        &["--gap-extra", "30"],
    ] {
        let q = p(extra);
        assert!(q < default, "{extra:?}: {q} is not below {default}");
    }
    let o = lanecast(&["advise", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    for flag in ["--delta", "--s0", "--gap-extra"] {
        assert!(help.contains(flag), "{help}");
    }
}
