//! The readers on the target: scripts/embedded-qemu.sh runs the no_std
//! Rust reader and the C reader on an emulated Cortex-M4F (QEMU mps2-an386)
//! over exports of the shipped table, and every probability must be the
//! std build's, bit for bit: a few hundred random point lookups and
//! one-lane-change cases per reader, encoding (unorm16, unorm8) and
//! precision (f64; f32 against `lanecast::eval32` on the host).
//!
//! Needs qemu-system-arm, arm-none-eabi-gcc with newlib and python3; without
//! them the test prints why and passes, except in CI (`CI` set), where
//! .ci/run installs them and a missing tool is a failure.

use crate::common::scratch::Scratch;

use lanecast::eval32::{Interp32, Lane32};
use lanecast::export;
use lanecast::format::{Encoding, TableView};
use lanecast::interp::{Interpolator, Scheme};
use lanecast::model::{Evaluator, Lane};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn tools_present() -> bool {
    let missing: Vec<&str> = ["qemu-system-arm", "arm-none-eabi-gcc", "python3"]
        .into_iter()
        .filter(|t| Command::new(t).arg("--version").output().is_err())
        .collect();
    if missing.is_empty() {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI runs the readers on the emulated target and needs {missing:?} \
         (apt install qemu-system-arm gcc-arm-none-eabi libnewlib-arm-none-eabi)"
    );
    eprintln!(
        "skipping: {missing:?} not installed (scripts/embedded-qemu.sh installs them with apt)"
    );
    false
}

/// An export of the shipped table, as `lanecast export --format lct` writes it.
fn export_table(dir: &Path, encoding: Encoding) -> (std::path::PathBuf, Vec<u8>) {
    let table = crate::common::table();
    let (step, d_step) = match encoding {
        Encoding::Unorm16 => (0.05, 0.01),
        _ => (0.1, 0.02),
    };
    let spec = export::ExportSpec {
        mu_range: (-5.0, 2.0),
        sigma_range: (0.0, 2.0),
        mu_step: Some(step),
        sigma_step: Some(step),
        d_step,
        encoding,
        scheme: Scheme::Cubic,
        mu_margin: None,
    };
    let e = export::export(&table.view(), &spec, "{}", 1000).unwrap();
    let path = dir.join(format!("{}.lct", encoding.name()));
    std::fs::write(&path, e.table.bytes()).unwrap();
    (path, e.table.bytes().to_vec())
}

/// Random points, with some outside the export (clamped) and d at its ends.
fn points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|k| {
            let mu = rng.random_range(-7.0..3.0);
            let sigma = rng.random_range(0.0..2.3);
            let d = match k % 50 {
                0 => 0.0,
                1 => 1.0,
                _ => rng.random_range(0.0..1.0),
            };
            [mu, sigma, d]
        })
        .collect()
}

/// Random one-lane-change cases, some too short for the change (P = 0).
fn cases(n: usize, seed: u64) -> Vec<[f64; 7]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let ego = rng.random_range(3.0..40.0);
            let v2 = rng.random_range(3.0..40.0);
            let mu_t = rng.random_range(-0.5..2.5);
            let sigma = rng.random_range(0.0..2.2);
            let gap = 1.6 * v2 + 1.0 + rng.random_range(0.0..6.0);
            let t = rng.random_range(0.0..4.0);
            let dist = rng.random_range(0.0..3000.0);
            [ego, v2, mu_t, sigma, gap, t, dist]
        })
        .collect()
}

fn write_csv<const N: usize>(path: &Path, header: &str, rows: &[[f64; N]]) {
    let mut s = format!("{header}\n");
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

/// Runs the script; the `p` column and the JSON report.
fn on_target(
    reader: &str,
    precision: &str,
    table: &Path,
    flag: &str,
    csv: &Path,
) -> (Vec<f64>, serde_json::Value) {
    let o = Command::new("bash")
        .arg(format!("{ROOT}/scripts/embedded-qemu.sh"))
        .args(["--reader", reader, "--precision", precision, "--table"])
        .arg(table)
        .arg(flag)
        .arg(csv)
        .args(["--build-dir", &format!("{ROOT}/target/embedded-qemu-test")])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success(),
        "embedded-qemu.sh --reader {reader} failed:\n{stderr}"
    );
    let stdout = String::from_utf8(o.stdout).unwrap();
    let mut lines = stdout.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let ip = header.iter().position(|h| *h == "p").expect("a column p");
    let ps = lines
        .map(|l| l.split(',').nth(ip).unwrap().parse::<f64>().unwrap())
        .collect();
    let report = stderr.lines().last().unwrap();
    let json: serde_json::Value = serde_json::from_str(report)
        .unwrap_or_else(|e| panic!("the last line of stderr is not JSON ({e}): {report}"));
    (ps, json)
}

fn check_report(json: &serde_json::Value, key: &str, n: usize) {
    for k in [
        "flash_bytes",
        "table_bytes",
        "ram_bytes",
        "stack_high_water_bytes",
    ] {
        assert!(
            json[k].as_u64().is_some_and(|v| v > 0),
            "{k} missing in {json}"
        );
    }
    let per = json[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {json}"));
    assert!(per > 100.0, "{key} = {per}: the count cannot be that small");
    assert_eq!(json["calls"].as_u64(), Some(n as u64));
}

#[test]
fn both_readers_answer_on_the_target_as_the_host_does_bit_for_bit() {
    if !tools_present() {
        return;
    }
    let dir = Scratch::new("qemu");
    let pts = points(300, 35);
    let cs = cases(300, 36);
    let pts_csv = dir.join("points.csv");
    let cases_csv = dir.join("cases.csv");
    write_csv(&pts_csv, "mu,sigma,d", &pts);
    write_csv(
        &cases_csv,
        "ego_speed,speed,mu_t,sigma,critical_gap,lane_change_time,distance",
        &cs,
    );
    for encoding in [Encoding::Unorm16, Encoding::Unorm8] {
        let (path, bytes) = export_table(&dir, encoding);
        let view = TableView::parse(&bytes).unwrap();
        // The host's answers: the std build in f64, lanecast::eval32 in f32
        // (inputs rounded to f32 as the firmware rounds them).
        let interp = Interpolator::new(&view);
        let eval = Evaluator::new(&view);
        let i32_ = Interp32::new(&view);
        let f64_points: Vec<f64> = pts
            .iter()
            .map(|&[mu, s, d]| interp.checked_point(mu, s, d).unwrap().probability)
            .collect();
        let f32_points: Vec<f64> = pts
            .iter()
            .map(|&[mu, s, d]| {
                let l = i32_.lookup(mu as f32, s as f32, d as f32).unwrap();
                f64::from(l.probability)
            })
            .collect();
        let f64_cases: Vec<f64> = cs
            .iter()
            .map(|&[ego, v2, mu_t, sigma, gap, t, dist]| {
                let lane = Lane {
                    speed: v2,
                    mu_t,
                    sigma,
                    critical_gap: gap,
                    lane_change_time: t,
                };
                eval.two_lane(ego, &lane, dist).unwrap().probability
            })
            .collect();
        let f32_cases: Vec<f64> = cs
            .iter()
            .map(|q| {
                let q = q.map(|x| x as f32);
                let lane = Lane32 {
                    speed: q[1],
                    mu_t: q[2],
                    sigma: q[3],
                    critical_gap: q[4],
                    lane_change_time: q[5],
                };
                f64::from(i32_.two_lane(q[0], &lane, q[6]).unwrap().probability)
            })
            .collect();
        assert!(
            f64_cases.contains(&0.0) && f64_cases.iter().any(|&p| p > 0.5),
            "the cases should reach both ends"
        );
        for (precision, want_points, want_cases) in [
            ("f64", &f64_points, &f64_cases),
            ("f32", &f32_points, &f32_cases),
        ] {
            for reader in ["rust", "c"] {
                for (flag, csv, want, key) in [
                    ("--points", &pts_csv, want_points, "instructions_per_lookup"),
                    (
                        "--cases",
                        &cases_csv,
                        want_cases,
                        "instructions_per_evaluation",
                    ),
                ] {
                    let (got, json) = on_target(reader, precision, &path, flag, csv);
                    assert_eq!(got.len(), want.len(), "{reader} {flag}: one row per input");
                    let differ: Vec<usize> = (0..got.len())
                        .filter(|&i| got[i].to_bits() != want[i].to_bits())
                        .collect();
                    assert!(
                        differ.is_empty(),
                        "{reader} reader, {precision}, {encoding:?}, {flag}: {} of {} values differ \
                         from the host, first at row {}: target {} host {}",
                        differ.len(),
                        got.len(),
                        differ[0],
                        got[differ[0]],
                        want[differ[0]]
                    );
                    check_report(&json, key, want.len());
                    assert_eq!(json["precision"].as_str(), Some(precision));
                    eprintln!(
                        "{reader} {precision} {encoding:?} {flag}: {} values bit-identical; {key} {}, \
                         flash {} B, RAM {} B",
                        got.len(),
                        json[key],
                        json["flash_bytes"],
                        json["ram_bytes"]
                    );
                }
            }
        }
    }
}

#[test]
fn the_script_refuses_bad_arguments_with_a_reason() {
    let dir = Scratch::new("qemu-args");
    let csv = dir.join("p.csv");
    std::fs::write(&csv, "mu,sigma,d\n-2,0.5,0.3\n").unwrap();
    let run = |args: &[&str]| {
        let o = Command::new("bash")
            .arg(format!("{ROOT}/scripts/embedded-qemu.sh"))
            .args(args)
            .output()
            .unwrap();
        assert!(!o.status.success(), "accepted {args:?}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let table = format!("{ROOT}/tables/default.lct");
    let csv = csv.to_str().unwrap();
    assert!(run(&["--table", &table, "--points", csv]).contains("--reader rust|c is required"));
    assert!(
        run(&["--reader", "go", "--table", &table, "--points", csv]).contains("must be rust or c")
    );
    assert!(run(&["--reader", "c", "--points", csv]).contains("--table FILE.lct is required"));
    assert!(run(&["--reader", "c", "--table", &table]).contains("--points CSV or --cases CSV"));
    assert!(
        run(&[
            "--reader",
            "c",
            "--precision",
            "f16",
            "--table",
            &table,
            "--points",
            csv
        ])
        .contains("must be f64 or f32")
    );
    assert!(
        run(&[
            "--reader", "c", "--table", &table, "--points", csv, "--cases", csv
        ])
        .contains("not both")
    );
    assert!(
        run(&[
            "--reader",
            "c",
            "--table",
            "/nonexistent.lct",
            "--points",
            csv
        ])
        .contains("cannot read the table")
    );
    // The shipped table (10 MB) is larger than the firmware's buffer.
    assert!(
        run(&["--reader", "c", "--table", &table, "--points", csv])
            .contains("export a smaller grid")
    );
}

/// `lanecast lookup --precision f32` prints `lanecast::eval32`'s values (the
/// device's, which the test above compares with the target), and refuses
/// the trilinear scheme in f32 with a reason.
#[test]
fn lookup_in_f32_prints_the_single_precision_path() {
    let dir = Scratch::new("lookup-f32");
    let pts = points(200, 37);
    let csv = dir.join("p.csv");
    write_csv(&csv, "mu,sigma,d", &pts);
    let table = format!("{ROOT}/tables/default.lct");
    let o = Command::new(env!("CARGO_BIN_EXE_lanecast"))
        .args(["lookup", &table, "--precision", "f32", "--points"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shipped = crate::common::table();
    let view = shipped.view();
    let i32_ = Interp32::new(&view);
    let f64_ = Interpolator::new(&view);
    let text = String::from_utf8(o.stdout).unwrap();
    let mut differ_from_f64 = 0;
    for (line, q) in text.lines().skip(1).zip(&pts) {
        let p: f64 = line.rsplit(',').next().unwrap().parse().unwrap();
        let want = i32_.lookup(q[0] as f32, q[1] as f32, q[2] as f32).unwrap();
        assert_eq!(
            p.to_bits(),
            f64::from(want.probability).to_bits(),
            "at {q:?}"
        );
        let p64 = f64_.checked_point(q[0], q[1], q[2]).unwrap().probability;
        differ_from_f64 += usize::from(p != p64);
    }
    assert_eq!(text.lines().count(), pts.len() + 1);
    // It is a different computation: most values differ from f64's in the
    // last bits.
    assert!(
        differ_from_f64 > pts.len() / 2,
        "{differ_from_f64} of {} differ from f64",
        pts.len()
    );
    let o = Command::new(env!("CARGO_BIN_EXE_lanecast"))
        .args([
            "lookup",
            &table,
            "--precision",
            "f32",
            "--interp",
            "trilinear",
        ])
        .args(["--mu", "-2", "--sigma", "0.6", "--d", "0.3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cubic scheme only"));
}
