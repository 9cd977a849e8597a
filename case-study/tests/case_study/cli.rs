//! `lanecast case-study` end to end against a real SUMO: a shortened quick
//! preset (one seed, 2100 s runs) is run, resumed from the cache, planned
//! and collected; bad input gets clear errors.
//!
//! Needs SUMO (`pip install eclipse-sumo==1.28.0`); without it the SUMO
//! parts print why and pass, unless `LANECAST_REQUIRE_SUMO=1`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository (workspace) root, where the commands run.
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// `lanecast case-study ARGS` (the member's binary) in the repository root,
/// not yet started.
fn case_study_command<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_lanecast-case-study"));
    c.current_dir(ROOT).args(args);
    c
}

fn case_study<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    case_study_command(args)
        .output()
        .expect("run lanecast-case-study")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn have_sumo() -> bool {
    match lanecast_case_study::sumo::find("sumo") {
        Ok(_) => true,
        Err(e) => {
            assert!(
                std::env::var("LANECAST_REQUIRE_SUMO").map_or(true, |v| v != "1"),
                "LANECAST_REQUIRE_SUMO=1: {e}"
            );
            eprintln!("skipping: {e}");
            false
        }
    }
}

use crate::common::scratch::Scratch;

fn temp(name: &str) -> Scratch {
    Scratch::new(&format!("cs-{name}"))
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

#[test]
fn an_unknown_preset_is_a_usage_error_that_names_the_presets() {
    let o = case_study(&["plan", "--preset", "full"]);
    assert_eq!(o.status.code(), Some(2));
    let (_, err) = text(&o);
    assert!(err.contains("unknown preset `full`"), "{err}");
    assert!(err.contains("quick") && err.contains("paper"), "{err}");
}

#[test]
fn a_too_short_duration_is_a_usage_error() {
    let o = case_study(&["plan", "--preset", "quick", "--duration", "600"]);
    assert_eq!(o.status.code(), Some(2));
    let (_, err) = text(&o);
    assert!(
        err.contains("--duration 600") && err.contains("1800"),
        "{err}"
    );
}

/// `--behaviour` is checked before any work, with a message that names the
/// pair and the range; a good one is carried into the planned commands.
#[test]
fn a_bad_behaviour_is_a_usage_error_and_a_good_one_is_planned() {
    let o = case_study(&[
        "plan",
        "--preset",
        "quick",
        "--behaviour",
        "lc_strategic=0.5,lc_cooperative=2",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let (_, err) = text(&o);
    assert!(
        err.contains("--behaviour") && err.contains("lc_cooperative=2") && err.contains("0..=1"),
        "{err}"
    );
    if !have_sumo() {
        return;
    }
    let dir = temp("behaviour-plan");
    // A blank in the behaviour and in the cache's path: each planned line
    // must still reach the shell as the same words.
    let (behaviour, cache) = ("lc_strategic=0.5, lc_assertive=2", s(&dir.join("my cache")));
    let o = case_study(&[
        "plan",
        "--preset",
        "quick",
        "--behaviour",
        behaviour,
        "--cache",
        &cache,
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(!out.is_empty(), "{err}");
    for line in out.lines() {
        let rest = line.strip_prefix("lanecast ").expect(line);
        let words = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!("printf '%s\\n' {rest}"))
            .output()
            .unwrap();
        let words = String::from_utf8(words.stdout).unwrap();
        let words: Vec<&str> = words.lines().collect();
        let after = |flag: &str| {
            let i = words.iter().position(|w| *w == flag).expect(flag);
            words[i + 1]
        };
        assert_eq!(after("--behaviour"), behaviour, "{line}");
        assert_eq!(after("--cache"), cache, "{line}");
        assert_eq!(words[..2], ["case-study", "one"], "{line}");
    }
}

#[test]
fn a_road_without_a_lane_drop_is_refused() {
    if !have_sumo() {
        return;
    }
    let dir = temp("nodrop");
    let road = dir.join("flat.json");
    std::fs::write(
        &road,
        r#"{"name": "flat", "length_unit": "ft", "links": [{"id": "a", "length": 3000, "lanes": 2}, {"id": "b", "length": 3000, "lanes": 2}], "drops": []}"#,
    )
    .unwrap();
    let o = case_study(&[
        "plan",
        "--preset",
        "quick",
        "--road",
        &s(&road),
        "--cache",
        &s(&dir.join("cache")),
    ]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no lane drop"), "{err}");
}

#[test]
fn missing_sumo_is_a_usage_error_with_install_advice() {
    let dir = temp("nosumo");
    let o = Command::new(env!("CARGO_BIN_EXE_lanecast-case-study"))
        .current_dir(ROOT)
        .env("SUMO_HOME", &dir)
        .env("PATH", &dir)
        .args(["run", "--preset", "quick", "--cache"])
        .arg(dir.join("cache"))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("pip install eclipse-sumo==1.28.0"), "{err}");
}

#[test]
fn a_shortened_quick_preset_runs_resumes_plans_and_collects() {
    if !have_sumo() {
        return;
    }
    let dir = temp("quick");
    let (cache, out, out2) = (dir.join("cache"), dir.join("out"), dir.join("out2"));
    let common = [
        "--preset",
        "quick",
        "--seeds",
        "1",
        "--duration",
        "2100",
        "--cache",
        &s(&cache),
        // Training parameters from the evaluated seed itself: the averaging
        // path without extra runs.
        "--params",
        "training",
        "--training-seeds",
        "42",
    ];
    let run = |out: &Path| {
        let mut a = vec!["run", "--quiet", "--jobs", "2"];
        a.extend(common);
        let o = s(out);
        a.extend(["--out", &o]);
        case_study(&a)
    };
    let started = std::time::Instant::now();
    let o = run(&out);
    let (table, err) = text(&o);
    assert!(o.status.success(), "{err}");
    eprintln!(
        "first run: {:.0} s\n{table}{err}",
        started.elapsed().as_secs_f64()
    );
    // 3 cases × (baseline + 3 thresholds) × 1 seed.
    assert!(
        err.contains("12 runs: 12 run now, 0 from the cache, 0 failed"),
        "{err}"
    );
    let csv = std::fs::read_to_string(out.join("table3.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 12, "{csv}");
    for r in &rows {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(f[3], "1", "one seed: {r}");
        let avg: f64 = f[4].parse().unwrap();
        assert!(avg.is_finite() && avg > -5.0 && avg < 300.0, "{r}");
    }
    // The controlled rows name their change against the baseline.
    assert!(
        rows.iter().filter(|r| r.contains(",0.9,")).all(|r| !r
            .split(',')
            .nth(8)
            .unwrap()
            .is_empty())
    );
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(
        md.contains("Case A, paper Table 4") && md.contains("Case B, paper Table 5"),
        "{md}"
    );
    assert!(md.contains("3 baseline, 9 controlled; 0 missing"), "{md}");
    assert!(md.contains("analysis period 1800–2100 s"), "{md}");
    // Paired changes: a row per baseline and arm, the issue's columns.
    let paired = std::fs::read_to_string(out.join("paired.csv")).unwrap();
    assert!(paired.starts_with(
        "peak_flow_veh_h,smart_share,arm,seeds,mean_change_pct,ci95_low_pct,ci95_high_pct,collisions\n"
    ));
    assert_eq!(paired.lines().count(), 13, "{paired}");
    assert!(
        md.contains("## Paired changes against the baseline"),
        "{md}"
    );
    // Only the files written are named.
    assert!(
        err.contains("wrote results.md") || err.contains("paired.csv"),
        "{err}"
    );
    // Time-space plots: cases A and B, lanes 4, 3, 2; real PNGs.
    for case in ["a", "b"] {
        for lane in [4, 3, 2] {
            let p = out.join(format!("timespace_case_{case}_lane{lane}.png"));
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
        }
    }
    // Again: everything comes from the cache, and the tables are the same.
    let started = std::time::Instant::now();
    let o = run(&out2);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("12 runs: 0 run now, 12 from the cache, 0 failed"),
        "{err}"
    );
    eprintln!("resumed: {:.1} s", started.elapsed().as_secs_f64());
    assert_eq!(
        std::fs::read_to_string(out2.join("table3.csv")).unwrap(),
        csv
    );
    // plan: one command per run, baselines first.
    let mut a = vec!["plan"];
    a.extend(common);
    let (plan, _) = text(&case_study(&a));
    let lines: Vec<&str> = plan.lines().collect();
    assert_eq!(lines.len(), 12, "{plan}");
    assert!(lines[..3].iter().all(|l| l.contains("baseline")), "{plan}");
    assert!(
        lines[11].contains("--index 11") && lines[11].contains("--duration 2100"),
        "{plan}"
    );
    assert!(!plan.contains("--advice"), "{plan}");
    assert!(
        lines
            .iter()
            .all(|l| l.contains("--params training --training-seeds 42")),
        "{plan}"
    );
    // With the advice added to SUMO's model, every line says so, and the
    // baselines are the same runs (the cache already holds them).
    let mut a = vec!["plan", "--advice", "adds"];
    a.extend(common);
    let (plan_adds, _) = text(&case_study(&a));
    assert!(
        plan_adds.lines().all(|l| l.contains("--advice adds")),
        "{plan_adds}"
    );
    let mut a = vec!["one", "--advice", "adds", "--index", "0"];
    a.extend(common);
    let (one, err) = text(&case_study(&a));
    assert!(one.contains("(cached)"), "{one}{err}");
    // one: a cached run answers at once; an index out of range is refused.
    let mut a = vec!["one", "--index", "5"];
    a.extend(common);
    let (one, err) = text(&case_study(&a));
    assert!(one.contains("(cached)"), "{one}{err}");
    let mut a = vec!["one", "--index", "12"];
    a.extend(common);
    let o = case_study(&a);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("out of range"), "{}", text(&o).1);
    // collect reproduces the tables from the cache alone.
    let out3 = dir.join("out3");
    let mut a = vec!["collect"];
    a.extend(common);
    let o3 = s(&out3);
    a.extend(["--out", &o3]);
    let o = case_study(&a);
    assert!(o.status.success(), "{}", text(&o).1);
    assert_eq!(
        std::fs::read_to_string(out3.join("table3.csv")).unwrap(),
        csv
    );
    assert_eq!(
        std::fs::read_to_string(out3.join("paired.csv")).unwrap(),
        paired
    );
    // command.txt: the `collect` line that writes the run's folder again,
    // pasted into a shell where the run was started.
    let command = std::fs::read_to_string(out.join("command.txt")).unwrap();
    assert!(
        command.starts_with("lanecast case-study collect --preset quick --scenario lc2013 --seeds 1 --duration 2100 --params training --training-seeds 42 --cache ")
            && command.ends_with(&format!(" --out {}\n", s(&out))),
        "{command}"
    );
    std::fs::remove_file(out.join("table3.csv")).unwrap();
    std::fs::remove_file(out.join("paired.csv")).unwrap();
    let bin = env!("CARGO_BIN_EXE_lanecast-case-study");
    let o = Command::new("sh")
        .current_dir(ROOT)
        .arg("-c")
        .arg(command.replacen("lanecast case-study", &format!("'{bin}'"), 1))
        .output()
        .unwrap();
    assert!(o.status.success(), "{command}: {}", text(&o).1);
    assert_eq!(
        std::fs::read_to_string(out.join("table3.csv")).unwrap(),
        csv
    );
    assert_eq!(
        std::fs::read_to_string(out.join("paired.csv")).unwrap(),
        paired
    );
    assert_eq!(
        std::fs::read_to_string(out.join("command.txt")).unwrap(),
        command
    );
    // One case collected alone still compares its arms with each other:
    // 0.9 against 0.99 is the difference of their paired changes (one seed).
    let out4 = dir.join("out4");
    let mut a = vec!["collect", "--cases", "4400:0.7"];
    a.extend(common);
    let o4 = s(&out4);
    a.extend(["--out", &o4]);
    let o = case_study(&a);
    assert!(o.status.success(), "{}", text(&o).1);
    let change = |arm: &str| -> f64 {
        let row = paired
            .lines()
            .find(|l| l.starts_with(&format!("4400,0.7,{arm},")))
            .unwrap_or_else(|| panic!("no {arm} row in {paired}"));
        row.split(',').nth(4).unwrap().parse().unwrap()
    };
    let arms = std::fs::read_to_string(out4.join("arms.csv")).unwrap();
    let row = arms
        .lines()
        .find(|l| l.starts_with("0.9,0.99,1,1,"))
        .unwrap_or_else(|| panic!("{arms}"));
    let v: Vec<f64> = row.split(',').skip(4).map(|x| x.parse().unwrap()).collect();
    let want = change("0.9") - change("0.99");
    assert!((v[0] - want).abs() < 2e-3, "{row} against {want}");
    assert_eq!(
        (v[1], v[2]),
        (v[0], v[0]),
        "one seed: a point interval, {row}"
    );
    // A relative --cache (SUMO resolves detector paths relative to the
    // additional file: it used to be doubled) runs from another folder.
    let o = Command::new(env!("CARGO_BIN_EXE_lanecast-case-study"))
        .current_dir(&dir)
        .args([
            "one",
            "--preset",
            "quick",
            "--seeds",
            "1",
            "--duration",
            "1900",
            "--road",
            &format!("{ROOT}/examples/i81.json"),
            "--cache",
            "relative-cache",
            "--index",
            "0",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o).1);
    assert!(dir.join("relative-cache/runs").is_dir());
}

/// The cache key holds the road: the same preset on a road with another
/// link length plans other runs (other keys), so results of one road are
/// never served for the other.
#[test]
fn the_road_is_part_of_every_runs_key() {
    use lanecast::advisor::road::Road;
    use lanecast_case_study::sweep::{Preset, RunSpec, base_spec, road_hash};
    let text = lanecast::advisor::road::I81_JSON;
    let a = Road::from_json(text).unwrap();
    let b = Road::from_json(&text.replace("3275.312", "3275.313")).unwrap();
    assert_ne!(road_hash(&a), road_hash(&b));
    let preset = Preset::named("quick").unwrap();
    let keys = |r: &Road| -> Vec<String> {
        preset
            .runs(&RunSpec {
                road_hash: road_hash(r),
                ..base_spec("v", 1)
            })
            .iter()
            .map(RunSpec::key)
            .collect()
    };
    let (ka, kb) = (keys(&a), keys(&b));
    assert!(ka.iter().all(|k| !kb.contains(k)));
    assert_eq!(ka, keys(&a));
}

/// Two jobs whose controlled runs need the same missing training baseline
/// get one run of it, the same record as a run of it alone (both jobs
/// used to run it at once in one work folder, and a record was made from
/// a half-written trip file: 5927 of 6952 vehicles in a held-out case).
#[test]
fn parallel_jobs_share_a_training_baseline_without_damaging_it() {
    if !have_sumo() {
        return;
    }
    let dir = temp("shared-training");
    let (together, alone) = (dir.join("together"), dir.join("alone"));
    let (t, o) = (s(&together), s(&dir.join("out")));
    let a = short_signs_run(&[
        "--seed-list",
        "42,47",
        "--thresholds",
        "0.9,0.75",
        "--training-seeds",
        "52",
        "--jobs",
        "2",
        "--cache",
        &t,
        "--out",
        &o,
    ]);
    let out = case_study(&a);
    assert!(out.status.success(), "{}", text(&out).1);
    let b = baseline_alone(&alone, &dir.join("out2"), "52");
    let out = case_study(&b);
    assert!(out.status.success(), "{}", text(&out).1);
    let (name, solo) = only_record(&alone);
    assert_eq!(
        record_without_wall_time(&together.join("runs").join(name)),
        solo,
        "the training baseline made beside another job differs from one made alone"
    );
}

/// Two `case-study run` processes on one cache that need the same run at
/// the same moment both succeed, and the record is the one a run alone
/// makes (both used to build the network and run SUMO in one shared work
/// folder, and the first to finish removed the other's files).
#[test]
fn two_processes_on_one_cache_do_not_damage_each_others_runs() {
    if !have_sumo() {
        return;
    }
    let dir = temp("two-processes");
    let (shared, alone) = (dir.join("shared"), dir.join("alone"));
    let start = std::time::Instant::now();
    let out = case_study(&baseline_alone(&alone, &dir.join("out-alone"), "42"));
    assert!(out.status.success(), "{}", text(&out).1);
    // The second process starts while the first is half way through its
    // run, so that the first finishes (and cleans up) while the second's
    // SUMO is still writing.
    let stagger = start.elapsed() / 2;
    let mut children = Vec::new();
    for i in 0..2 {
        if i > 0 {
            std::thread::sleep(stagger);
        }
        children.push(
            case_study_command(&baseline_alone(&shared, &dir.join(format!("out{i}")), "42"))
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("run lanecast-case-study"),
        );
    }
    for child in children {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", text(&out).1);
    }
    let (name, solo) = only_record(&alone);
    assert_eq!(
        record_without_wall_time(&shared.join("runs").join(name)),
        solo,
        "the run made beside another process differs from one made alone"
    );
    let left: Vec<_> = std::fs::read_dir(shared.join("work"))
        .map(|d| d.map(|e| e.unwrap().file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "work folders left behind: {left:?}");
}

/// `case-study run` of the quick preset's 4400 veh/h, 70 % case with the
/// VISSIM-like reaction, shortened to 2100 s, plus `extra`.
fn short_signs_run<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "run",
        "--quiet",
        "--preset",
        "quick",
        "--cases",
        "4400:0.7",
        "--duration",
        "2100",
        "--reaction",
        "signs",
    ];
    a.extend_from_slice(extra);
    a
}

/// [`short_signs_run`] of the baseline of one seed, alone, into `cache`.
fn baseline_alone(cache: &Path, out: &Path, seed: &str) -> Vec<String> {
    let (c, o) = (s(cache), s(out));
    short_signs_run(&[
        "--seed-list",
        seed,
        "--baselines-only",
        "--jobs",
        "1",
        "--cache",
        &c,
        "--out",
        &o,
    ])
    .into_iter()
    .map(String::from)
    .collect()
}

/// The one record in `cache`: its file name and its JSON without the wall
/// time.
fn only_record(cache: &Path) -> (std::ffi::OsString, serde_json::Value) {
    let records: Vec<PathBuf> = std::fs::read_dir(cache.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(records.len(), 1, "{records:?}");
    let v = record_without_wall_time(&records[0]);
    (records[0].file_name().unwrap().to_owned(), v)
}

/// A run record's JSON without `wall_s`, the one field that differs
/// between two runs of one spec.
fn record_without_wall_time(p: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_s");
    v
}

/// The adaptive rule's no-advice fallback is exactly a plain car: a rule
/// that advises no one (the equipped share is below its `share`) gives the
/// baseline's run bit for bit, and a rule that is p_l = 0.99 everywhere
/// gives the fixed 0.99 arm's — so a paired change of a silent rule is 0,
/// not noise.
#[test]
fn a_silent_rule_is_the_baseline_and_a_constant_rule_the_fixed_threshold() {
    if !have_sumo() {
        return;
    }
    let dir = temp("silent-rule");
    let cache = s(&dir.join("cache"));
    let run = |extra: &[&str]| {
        let (o, mut a) = (s(&dir.join("out")), extra.to_vec());
        a.extend([
            "--seed-list",
            "42",
            "--training-seeds",
            "42",
            "--advice",
            "adds",
            "--jobs",
            "1",
            "--cache",
            &cache,
            "--out",
            &o,
        ]);
        let out = case_study(&short_signs_run(&a));
        assert!(out.status.success(), "{}", text(&out).1);
    };
    run(&[
        "--thresholds",
        "0.99,adaptive",
        "--adaptive-rule",
        "low=0.99,high=0.99,p_free=0.99",
    ]);
    run(&[
        "--thresholds",
        "adaptive",
        "--adaptive-rule",
        "share=0.9,max_share=0.95",
    ]);
    let mut records = std::collections::HashMap::new();
    for e in std::fs::read_dir(dir.join("cache").join("runs")).unwrap() {
        let v = record_without_wall_time(&e.unwrap().path());
        let spec = &v["spec"];
        let arm = match (&spec["threshold"], &spec["adaptive"]["min_share"]) {
            (serde_json::Value::Null, _) => "baseline",
            (_, serde_json::Value::Null) => "0.99",
            (_, share) if share.as_f64() == Some(0.9) => "silent",
            _ => "constant",
        };
        assert!(records.insert(arm, v).is_none(), "two records of {arm}");
    }
    assert_eq!(records.len(), 4, "{:?}", records.keys());
    let outcome = |arm: &str| {
        let v = &records[arm];
        [
            "analysis",
            "intervals",
            "unfinished",
            "trouble",
            "collisions",
            "teleports",
        ]
        .map(|k| v[k].clone())
    };
    assert!(
        records["0.99"]["control"]["commanded"].as_u64() > Some(0),
        "the 0.99 arm commanded lane changes"
    );
    assert_ne!(
        outcome("0.99"),
        outcome("baseline"),
        "advice changed the run"
    );
    assert_eq!(records["silent"]["control"]["evaluations"], 0);
    assert_eq!(outcome("silent"), outcome("baseline"));
    assert_eq!(records["constant"]["control"], records["0.99"]["control"]);
    assert_eq!(outcome("constant"), outcome("0.99"));
}

/// Every committed case-study folder that holds its `command.txt` is
/// written again byte for byte from the committed records by that command
/// (with `--out` pointed elsewhere) from the packed records: tables, CSVs,
/// the plots kept and the command itself. This is what lets
/// docs/CASE_STUDY.md say that every number in it comes from `collect` on
/// the repository alone; it needs no SUMO. The folders are the
/// repository's, not the package's: a packaged crate skips this test, a
/// checkout never does.
#[test]
fn the_committed_case_study_folders_are_collected_again_byte_for_byte() {
    let root = Path::new(ROOT).join("docs/case-study");
    if !root.is_dir() {
        assert!(
            !Path::new(ROOT).join(".git").exists(),
            "{} is missing from this checkout",
            root.display()
        );
        eprintln!(
            "skipping: {} is not here (a packaged crate)",
            root.display()
        );
        return;
    }
    let mut folders = Vec::new();
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() && p.file_name() != Some("records".as_ref()) {
                stack.push(p);
            } else if p.file_name() == Some("command.txt".as_ref()) {
                folders.push(d.clone());
            }
        }
    }
    folders.sort();
    assert!(
        folders.len() >= 30,
        "only {} folders with command.txt",
        folders.len()
    );
    let files = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    for folder in &folders {
        let command = std::fs::read_to_string(folder.join("command.txt")).unwrap();
        let words: Vec<&str> = command.split_whitespace().collect();
        assert_eq!(
            &words[..3],
            ["lanecast", "case-study", "collect"],
            "{command}"
        );
        let at = words.iter().position(|&w| w == "--out").expect("--out");
        let rel = folder.strip_prefix(ROOT).unwrap();
        assert_eq!(Path::new(words[at + 1]), rel, "{command}");
        let out = temp("committed");
        let mut args: Vec<String> = words[2..].iter().map(|w| w.to_string()).collect();
        args[at - 1] = s(&out);
        let o = case_study(&args);
        let (_, err) = text(&o);
        assert!(o.status.success(), "{}: {err}", folder.display());
        // Every committed file is written again; of what collect writes,
        // only the time-space plots that the report does not show are not
        // committed (a light checkout).
        let (committed, written) = (files(folder), files(&out));
        let missing: Vec<&String> = committed.iter().filter(|f| !written.contains(f)).collect();
        assert!(
            missing.is_empty(),
            "{}: {missing:?} not written",
            folder.display()
        );
        let extra: Vec<&String> = written
            .iter()
            .filter(|f| !committed.contains(f) && !f.ends_with(".png"))
            .collect();
        assert!(
            extra.is_empty(),
            "{}: {extra:?} not committed",
            folder.display()
        );
        for name in committed {
            let b = std::fs::read(out.join(&name)).unwrap();
            if name == "command.txt" {
                let b = String::from_utf8(b).unwrap().replace(&s(&out), &s(rel));
                assert_eq!(command, b, "{}", folder.display());
            } else {
                let a = std::fs::read(folder.join(&name)).unwrap();
                assert!(
                    a == b,
                    "{}/{name} differs from a new collect",
                    folder.display()
                );
            }
        }
    }
}

/// Issue 33: SIGTERM (what batch schedulers and `timeout` send) reaches
/// only lanecast, not its SUMO children as a terminal's Ctrl-C does; the
/// runs in flight must stop too, at once, and nothing half-done be cached.
#[cfg(unix)]
#[test]
fn sigterm_stops_a_case_study_run_promptly_and_caches_no_partial_run() {
    if !have_sumo() {
        return;
    }
    let dir = temp("sigterm");
    let cache = dir.join("cache");
    let mut c = case_study_command(&[
        "run",
        "--quiet",
        "--jobs",
        "2",
        "--preset",
        "quick",
        "--seeds",
        "1",
        "--cache",
        &s(&cache),
        "--out",
        &s(&dir.join("out")),
    ]);
    // Long enough for SUMO to be running (the baselines take tens of
    // seconds each here).
    let (o, stopping) =
        crate::common::interrupt::signalled(&mut c, std::time::Duration::from_secs(4), "TERM");
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(143), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    // A loose bound for a busy machine: a run stops within a control step
    // or a poll of 20 ms, not at the end of its simulation.
    assert!(stopping.as_secs() < 15, "took {stopping:?} to stop: {err}");
    assert!(!dir.join("out").join("table3.csv").exists());
    // No SUMO of this test is left running.
    std::thread::sleep(std::time::Duration::from_millis(500));
    let ps = Command::new("ps").args(["-eo", "args"]).output().unwrap();
    let cache_text = s(&cache);
    let left: Vec<String> = String::from_utf8_lossy(&ps.stdout)
        .lines()
        .filter(|l| l.contains("sumo") && l.contains(&cache_text))
        .map(str::to_string)
        .collect();
    assert!(left.is_empty(), "SUMO still running: {left:?}");
}

/// Issue 34: `--preset paper` alone plans the report's scenario
/// (vissim-like: signs, advice adds, the recalibrated behaviour), and each
/// planned command names its scenario, so it means the same whatever a
/// preset's default; explicit flags override the scenario's parts, and an
/// unknown scenario is refused with the names there are.
#[test]
fn the_paper_preset_plans_the_reports_scenario() {
    if !have_sumo() {
        return;
    }
    let dir = temp("scenario");
    let cache = s(&dir.join("cache"));
    let plan = |extra: &[&str]| {
        let mut a = vec![
            "plan", "--preset", "paper", "--seeds", "1", "--cases", "4400:0.7",
        ];
        a.extend(extra);
        a.extend(["--cache", &cache]);
        let o = case_study(&a);
        assert!(o.status.success(), "{}", text(&o).1);
        text(&o).0
    };
    let default = plan(&[]);
    assert_eq!(default.lines().count(), 9, "{default}");
    for line in default.lines() {
        assert!(line.contains(" --scenario vissim-like "), "{line}");
        // The scenario's parts are not repeated.
        assert!(
            !line.contains("--reaction") && !line.contains("--advice"),
            "{line}"
        );
        assert!(!line.contains("--behaviour"), "{line}");
    }
    assert_eq!(plan(&["--scenario", "vissim-like"]), default);
    let lc = plan(&["--scenario", "lc2013"]);
    assert!(
        lc.lines().all(|l| l.contains(" --scenario lc2013 ")),
        "{lc}"
    );
    // Parts given over another scenario are named, as they differ from it.
    let parts = plan(&[
        "--scenario",
        "lc2013",
        "--reaction",
        "signs",
        "--advice",
        "adds",
        "--behaviour",
        "lc_assertive=2.5,hgv_cc9=0.7",
    ]);
    assert!(
        parts.lines().all(|l| l.contains(" --scenario lc2013 ")
            && l.contains("--advice adds")
            && l.contains("--reaction signs")
            && l.contains("--behaviour lc_assertive=2.5,hgv_cc9=0.7")),
        "{parts}"
    );
    let o = case_study(&[
        "plan",
        "--preset",
        "paper",
        "--scenario",
        "vissim",
        "--cache",
        &cache,
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o).1;
    assert!(
        err.contains("unknown scenario `vissim`") && err.contains("vissim-like"),
        "{err}"
    );
}
