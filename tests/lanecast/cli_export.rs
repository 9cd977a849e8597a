//! `lanecast export`: outputs, budget refusals with advice, bad requests,
//! and the printed error figures against an independent recomputation.

use lanecast::format::{Encoding, Table};
use lanecast::interp;
use lanecast::rng::{philox4x32_10, uniform_open01};
use std::path::PathBuf;
use std::process::Output;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

use crate::common::cli::lanecast;
use crate::common::scratch::Scratch;

/// A scratch folder of its own for the test, and `name` in it.
fn tmp(name: &str) -> (Scratch, PathBuf) {
    let d = Scratch::new(&format!("export-{name}"));
    let p = d.join(name);
    (d, p)
}

fn export(extra: &[&str], out: &std::path::Path) -> Output {
    let table = format!("{ROOT}/tables/default.lct");
    let mut args = vec!["export", "--table", &table, "--points", "20000", "--json"];
    args.extend_from_slice(extra);
    let o = out.to_str().unwrap();
    args.extend_from_slice(&["-o", o]);
    lanecast(&args)
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn error_figures_match_an_independent_recomputation() {
    let (_dir, out) = tmp("e.lct");
    let v = json(&export(
        &[
            "--mu-range",
            "-4,0",
            "--sigma-range",
            "0.2,0.8",
            "--mu-step",
            "0.05",
            "--d-step",
            "0.02",
            "--encoding",
            "unorm8",
        ],
        &out,
    ));
    let full = Table::load(std::path::Path::new(&format!("{ROOT}/tables/default.lct"))).unwrap();
    let cut = Table::load(&out).unwrap();
    assert_eq!(cut.header().encoding, Encoding::Unorm8);
    let g = *cut.view().grid();
    // μ −4..0 plus the default margin below, ln 2 in whole steps of 0.05.
    assert_eq!(g.mu.start, -4.7);
    assert_eq!((g.mu.count, g.sigma.count, g.d.count), (95, 25, 51));
    assert_eq!(v["entries"], 95 * 25 * 51);
    assert_eq!(v["flash_bytes"].as_u64().unwrap(), cut.bytes().len() as u64);
    // The measurement's points (src/export.rs: measure) inside the asked
    // range, read through the public lookup (the cubic scheme) of each table.
    let (mut max, mut sum2) = (0f64, 0f64);
    let n = 20_000;
    for k in 0..n {
        let w = philox4x32_10([k as u32, 0, 0, 0x6578_7074], [2021, 7]);
        let mu = -4.0 + f64::from(uniform_open01(w[0])) * 4.0;
        let s = g.sigma.start + f64::from(uniform_open01(w[1])) * (g.sigma.last() - g.sigma.start);
        let d = f64::from(uniform_open01(w[2]));
        let a = interp::lookup(&full.view(), mu, s, d).unwrap().probability;
        let b = interp::lookup(&cut.view(), mu, s, d).unwrap().probability;
        max = max.max((a - b).abs());
        sum2 += (a - b) * (a - b);
    }
    let rms = (sum2 / n as f64).sqrt();
    let e = &v["error"];
    assert_eq!(e["points"], n);
    assert!(
        (e["max"].as_f64().unwrap() - max).abs() <= 1e-15,
        "{e} vs max {max}"
    );
    assert!(
        (e["rms"].as_f64().unwrap() - rms).abs() <= 1e-15,
        "{e} vs rms {rms}"
    );
    assert!(e["p99"].as_f64().unwrap() <= max);
    // At every exported grid point the cut table holds the source value
    // (it is a grid point of the source) up to the unorm8 step.
    let (fv, cv) = (full.view(), cut.view());
    let fg = *fv.grid();
    let mut worst = 0f64;
    for i in 0..g.mu.count {
        for s in 0..g.sigma.count {
            for j in 0..g.d.count {
                let (fi, fs, fj) = (
                    fg.mu.index_of(g.mu.value(i)).unwrap(),
                    fg.sigma.index_of(g.sigma.value(s)).unwrap(),
                    fg.d.index_of(g.d.value(j)).unwrap(),
                );
                worst = worst.max((cv.get(i, s, j) - fv.get(fi, fs, fj)).abs());
            }
        }
    }
    assert!(worst <= 0.5 / 255.0 + 1e-12, "grid points off by {worst}");
}

/// The whole table in its own grid and encoding reproduces it: error 0.
/// A cut in the source's steps is off only by the cut: its edges have no
/// neighbours for the cubic pieces and no μ margin above (measured 6.3e-4
/// for this one, at small d next to μ = 0).
#[test]
fn the_same_grid_in_the_same_encoding_is_exact() {
    let (_dir, out) = tmp("same.lct");
    let v = json(&export(
        &[
            "--mu-range",
            "-6,2",
            "--sigma-range",
            "0,2",
            "--d-step",
            "0.005",
        ],
        &out,
    ));
    assert_eq!(v["error"]["max"], 0.0);
    assert_eq!(v["error"]["rms"], 0.0);
    let v = json(&export(
        &[
            "--mu-range",
            "-1,0",
            "--sigma-range",
            "0.5,0.75",
            "--d-step",
            "0.005",
        ],
        &out,
    ));
    let max = v["error"]["max"].as_f64().unwrap();
    assert!(max > 0.0 && max < 1e-3, "cut: max error {max}");
}

#[test]
fn c_and_rust_forms_name_the_source_and_the_error() {
    let (_dir, h) = tmp("t.h");
    let v = json(&export(
        &[
            "--mu-range",
            "-2,0",
            "--sigma-range",
            "0.2,0.6",
            "--mu-step",
            "0.1",
            "--sigma-step",
            "0.1",
            "--d-step",
            "0.05",
            "--encoding",
            "unorm8",
            "--format",
            "c",
            "--name",
            "lct_demo",
        ],
        &h,
    ));
    let text = std::fs::read_to_string(&h).unwrap();
    assert!(
        text.contains("payload CRC-32 e450af15"),
        "names the source table's CRC"
    );
    assert!(text.contains(&format!("max {:.3e}", v["error"]["max"].as_f64().unwrap())));
    assert!(text.contains("static const double lct_demo_AXES[9]"));
    assert!(text.contains(&format!(
        "static const uint8_t lct_demo_payload[{}]",
        // μ −2..0 by 0.1 and 7 steps of margin below (ln 2 rounded up).
        (21 + 7) * 5 * 21
    )));
    assert!(text.contains("#define LCT_DEMO_ENCODING 4u"));
    assert_eq!(v["flash_bytes"], (21 + 7) * 5 * 21);
    let (_dir, r) = tmp("t.rs");
    json(&export(
        &[
            "--mu-range",
            "-2,0",
            "--sigma-range",
            "0.2,0.6",
            "--mu-step",
            "0.1",
            "--format",
            "rust",
        ],
        &r,
    ));
    let text = std::fs::read_to_string(&r).unwrap();
    assert!(text.contains("pub static LANECAST_TABLE: LanecastTableBytes"));
}

#[test]
fn over_budget_is_refused_with_the_knobs_that_fit() {
    let (_dir, out) = tmp("big.h");
    // A unorm16 C header of μ -4..0, σ 0.2..0.8 at a d step, under a budget.
    let c_export = |d_step: &str, budget: &str| {
        export(
            &[
                "--mu-range",
                "-4,0",
                "--sigma-range",
                "0.2,0.8",
                "--d-step",
                d_step,
                "--encoding",
                "unorm16",
                "--format",
                "c",
                "--budget",
                budget,
            ],
            &out,
        )
    };
    let o = c_export("0.01", "300000");
    assert_eq!(o.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("the export needs 954450 bytes"), "{msg}");
    assert!(msg.contains("over --budget 300000"), "{msg}");
    for knob in ["--d-step", "--mu-step", "--sigma-step"] {
        assert!(msg.contains(knob), "no {knob} advice: {msg}");
    }
    assert!(!out.exists(), "nothing is written over budget");
    // The advice works: the suggested d step fits.
    let step = msg
        .split("--d-step ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap();
    let o = c_export(step, "300000");
    assert!(json(&o)["flash_bytes"].as_u64().unwrap() <= 300_000);
    // unorm8 is suggested when it alone fits.
    let o = c_export("0.01", "480000");
    let msg = String::from_utf8_lossy(&o.stderr);
    // Each knob with its size and its measured error.
    assert!(
        msg.contains("--encoding unorm8 (477225 bytes; max error "),
        "{msg}"
    );
    let p99: f64 = msg
        .split("--encoding unorm8 (")
        .nth(1)
        .and_then(|t| t.split("99th percentile ").nth(1))
        .and_then(|t| t.split(')').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(p99 > 0.0 && p99 < 5e-3, "{msg}");
}

#[test]
fn bad_requests_say_what_to_change() {
    let (_dir, out) = tmp("bad.lct");
    for (args, want) in [
        (
            vec!["--mu-range", "-7,0", "--sigma-range", "0,1"],
            "reaches beyond the table's mu axis -6..2",
        ),
        (
            vec!["--mu-range", "0,-1", "--sigma-range", "0,1"],
            "low first",
        ),
        (
            vec![
                "--mu-range",
                "-1,0",
                "--sigma-range",
                "0,1",
                "--d-step",
                "0.3",
            ],
            "must divide 1",
        ),
        (
            vec![
                "--mu-range",
                "-1,0",
                "--sigma-range",
                "0,1",
                "--mu-step",
                "0.3",
            ],
            "whole steps",
        ),
        (
            vec![
                "--mu-range",
                "-1,0",
                "--sigma-range",
                "0,1",
                "--encoding",
                "counts",
            ],
            "not for export",
        ),
        (
            vec![
                "--mu-range",
                "-1,0",
                "--sigma-range",
                "0,1",
                "--format",
                "json",
            ],
            "use lct, c or rust",
        ),
        (
            vec![
                "--mu-range",
                "-1,0",
                "--sigma-range",
                "0,1",
                "--name",
                "9lives",
            ],
            "--name",
        ),
        (
            vec!["--mu-range", "-1", "--sigma-range", "0,1"],
            "must be A,B",
        ),
    ] {
        let o = export(&args, &out);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let msg = String::from_utf8_lossy(&o.stderr);
        assert!(msg.contains(want), "{args:?}: {msg}");
        assert!(!out.exists());
    }
}
