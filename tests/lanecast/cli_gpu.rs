//! `lanecast generate --backend` / `--adapter` and `lanecast bench`.
//!
//! The GPU cases need an adapter (lavapipe is enough); without one they
//! print why and pass, unless `LANECAST_REQUIRE_GPU=1` (CI).

use lanecast::format::Table;
use std::process::{Command, Output};

use crate::common::cli::lanecast;
use crate::common::scratch::Scratch;

fn tmpdir(name: &str) -> Scratch {
    Scratch::new(&format!("cli-gpu-{name}"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const GRID: &str = "mu=-6:2:1;sigma=0:2:0.5;d=0:1:0.05";

fn generate(out: &std::path::Path, backend: &str) -> Output {
    lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "3000",
        "--backend",
        backend,
        "-q",
        "-o",
        out.to_str().unwrap(),
    ])
}

fn gpu_required() -> bool {
    std::env::var("LANECAST_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

#[test]
fn gpu_and_cpu_generate_the_same_payload() {
    let dir = tmpdir("same");
    let (c, g) = (dir.join("cpu.lct"), dir.join("gpu.lct"));
    let o = generate(&c, "cpu");
    assert!(o.status.success(), "{}", stderr(&o));
    let o = generate(&g, "gpu");
    if !o.status.success() {
        let msg = stderr(&o);
        assert!(!gpu_required(), "--backend gpu failed: {msg}");
        assert!(msg.contains("GPU adapter"), "unhelpful message: {msg}");
        assert!(!g.exists(), "a failed run left a file");
        eprintln!("skipping: {msg}");
        return;
    }
    let (tc, tg) = (Table::load(&c).unwrap(), Table::load(&g).unwrap());
    assert_eq!(tc.view().payload(), tg.view().payload());
    assert_eq!(tc.header().payload_crc32, tg.header().payload_crc32);
    let crc = |p: &std::path::Path| {
        let o = lanecast(&["inspect", p.to_str().unwrap(), "--json"]);
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["payload_crc32"].clone()
    };
    assert_eq!(crc(&c), crc(&g));
    assert!(crc(&c).as_str().is_some_and(|s| s.len() == 8));
    let o = lanecast(&["inspect", g.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["backend"], "gpu");
    assert!(
        v["provenance"]["adapter"]
            .as_str()
            .is_some_and(|s| !s.is_empty())
    );
    assert!(v["provenance"]["graphics_api"].as_str().is_some());
    assert!(v["provenance"]["driver"].as_str().is_some());
}

#[test]
fn backend_errors_are_clear_and_write_nothing() {
    let dir = tmpdir("errors");
    let out = dir.join("t.lct");
    let o = lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "10",
        "--backend",
        "cpu",
        "--adapter",
        "x",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--adapter chooses a GPU adapter"),
        "{}",
        stderr(&o)
    );
    let o = lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "10",
        "--backend",
        "gpu",
        "--adapter",
        "no-such-adapter-anywhere",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let msg = stderr(&o);
    assert!(
        msg.contains("no adapter matches `no-such-adapter-anywhere`")
            || msg.contains("GPU adapter"),
        "{msg}"
    );
    let o = lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "10",
        "--backend",
        "tpu",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}

#[test]
fn auto_says_which_backend_it_took() {
    let dir = tmpdir("auto");
    let out = dir.join("t.lct");
    let o = lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "100",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let msg = stderr(&o);
    // Either a hardware GPU ran, or a notice says why the CPU did.
    assert!(msg.contains("GPU ") || msg.contains("note:"), "{msg}");
    assert!(msg.contains("wrote"), "{msg}");
}

#[test]
fn bench_reports_both_backends_and_their_agreement() {
    let o = lanecast(&["bench", "--grid", GRID, "--samples", "2000", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs[0]["backend"], "cpu");
    assert!(runs[0]["cell_paths_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["threads"].as_u64().unwrap() >= 1);
    if runs.len() == 1 {
        assert!(
            !gpu_required(),
            "bench ran no GPU: {}",
            v["gpu_unavailable"]
        );
        assert!(v["gpu_unavailable"].as_str().is_some());
        assert_eq!(
            o.status.code(),
            Some(1),
            "a GPU that did not run fails bench"
        );
        return;
    }
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(runs[1]["backend"], "gpu");
    assert_eq!(v["identical"], true);
    assert_eq!(
        runs[0]["draws"], runs[1]["draws"],
        "the same workload draws the same headways"
    );
    // The GPU walks each (path, σ) once, as the CPU does.
    assert_eq!(runs[0]["headways"], runs[1]["headways"]);
    assert_eq!(v["gpu_over_cpu_headways"], 1.0);
    assert!(runs[0]["normals"].as_u64().unwrap() > 0 && runs[1]["normals"].as_u64().unwrap() > 0);
    assert!(v["gpu_native_int64"].is_boolean());
    let ratio = v["gpu_over_cpu"].as_f64().unwrap();
    let want = runs[1]["cell_paths_per_s"].as_f64().unwrap()
        / runs[0]["cell_paths_per_s"].as_f64().unwrap();
    assert!((ratio - want).abs() <= 1e-9 * want);
    assert!(v["adapter"].as_str().is_some());
    let o = lanecast(&[
        "bench",
        "--grid",
        GRID,
        "--samples",
        "10",
        "--backends",
        "auto",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bench_fails_when_a_requested_gpu_does_not_run_and_compares_the_scalar_walk() {
    let o = lanecast(&[
        "bench",
        "--grid",
        GRID,
        "--samples",
        "300",
        "--backends",
        "cpu,scalar,gpu",
        "--adapter",
        "no-such-adapter",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("did not run"), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        v["gpu_unavailable"]
            .as_str()
            .unwrap()
            .contains("no-such-adapter")
    );
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[1]["backend"], "scalar");
    assert_eq!(v["identical"], true, "SIMD and scalar walks agree");
    assert_eq!(runs[0]["headways"], runs[1]["headways"]);
    assert!(v["simd_over_scalar"].as_f64().unwrap() > 0.0);
}

#[test]
fn ctrl_c_stops_a_gpu_run_cleanly() {
    let dir = tmpdir("sigint");
    let out = dir.join("big.lct");
    let (o, stopping) = crate::common::interrupt::interrupted(
        Command::new(env!("CARGO_BIN_EXE_lanecast")).args([
            "generate",
            "--grid",
            "default",
            "--samples",
            "100000000",
            "--backend",
            "gpu",
            "-q",
            "-o",
            out.to_str().unwrap(),
        ]),
        std::time::Duration::from_millis(2500),
    );
    let msg = stderr(&o);
    if o.status.code() == Some(2) && msg.contains("GPU adapter") {
        assert!(!gpu_required(), "{msg}");
        eprintln!("skipping: {msg}");
        return;
    }
    assert_eq!(o.status.code(), Some(130), "{msg}");
    assert!(msg.contains("no table written"), "{msg}");
    // Submissions are short, so the stop is prompt (a loose bound: the
    // machine may be busy; the submission target is 0.1 s).
    assert!(stopping.as_secs() < 20, "took {stopping:?} to stop");
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert!(left.is_empty(), "files left: {left:?}");
}

/// A GPU run with `LANECAST_GPU_FAULT=fault` (empty: unset) and more
/// arguments, on the small grid.
fn faulty(out: &std::path::Path, fault: &str, extra: &[&str]) -> Output {
    let mut c = crate::common::cli::command(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "3000",
        "-o",
        out.to_str().unwrap(),
    ]);
    c.args(extra);
    if fault.is_empty() {
        c.env_remove("LANECAST_GPU_FAULT");
    } else {
        c.env("LANECAST_GPU_FAULT", fault);
    }
    c.output().unwrap()
}

/// The provenance JSON of a table file.
fn provenance(p: &std::path::Path) -> serde_json::Value {
    let t = Table::load(p).unwrap();
    serde_json::from_str(t.view().provenance()).unwrap()
}

/// Whether a GPU adapter opens here (lavapipe will do); says why not.
fn gpu_here() -> bool {
    let o = lanecast(&[
        "bench",
        "--grid",
        GRID,
        "--samples",
        "8",
        "--backends",
        "gpu",
        "--json",
    ]);
    let ok = o.status.success() && String::from_utf8_lossy(&o.stdout).contains("\"adapter\": \"");
    if !ok {
        assert!(!gpu_required(), "no GPU adapter: {}", stderr(&o));
        eprintln!("skipping: no GPU adapter ({})", stderr(&o));
    }
    ok
}

/// Every GPU run checks itself first and records it; a fault injected in
/// any kernel's read-back stops `--backend gpu` with the kernel and the
/// input, leaving no file.
#[test]
fn gpu_runs_check_themselves_and_stop_on_a_fault() {
    if !gpu_here() {
        return;
    }
    let dir = tmpdir("selftest");
    let out = dir.join("t.lct");
    let o = faulty(&out, "", &["--backend", "gpu", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p = provenance(&out);
    let st = &p["gpu_selftest"];
    assert_eq!(st["passed"], true, "{p}");
    assert_eq!(st["kernels"].as_array().unwrap().len(), 8);
    assert_eq!(st["spot_cells"], 4, "the corners of the grid");
    assert_eq!(st["spot_paths"], 256);
    assert!(st["kernel_words"].as_u64().unwrap() > 8 * 1000);
    for kernel in [
        "exp", "ln", "sqrt", "floor", "sin_cos", "uniform", "philox", "normals", "walk",
    ] {
        let out = dir.join(format!("{kernel}.lct"));
        let o = faulty(&out, kernel, &["--backend", "gpu", "-q"]);
        let msg = stderr(&o);
        assert!(
            !o.status.success(),
            "{kernel}: a faulty GPU finished a table"
        );
        assert!(msg.contains("failed its self-check"), "{kernel}: {msg}");
        if kernel == "walk" {
            assert!(
                msg.contains("walk kernel's counts differ at cell (mu"),
                "{msg}"
            );
        } else {
            assert!(
                msg.contains(&format!("kernel {kernel} differs from its CPU twin")),
                "{msg}"
            );
            assert!(msg.contains("first at input"), "{msg}");
        }
        assert!(!out.exists(), "{kernel}: a failed run left a file");
    }
    let o = faulty(&dir.join("x.lct"), "nonsense", &["--backend", "gpu", "-q"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("names no GPU kernel; it takes one of exp, ln"),
        "{}",
        stderr(&o)
    );
}

/// `--backend auto` with a GPU that fails its self-check makes the table on
/// the CPU (the same payload), says so, and records the failed check.
#[test]
fn auto_hands_a_faulty_gpu_s_job_to_the_cpu() {
    if !gpu_here() {
        return;
    }
    let dir = tmpdir("auto-fault");
    let (cpu, auto) = (dir.join("cpu.lct"), dir.join("auto.lct"));
    let o = faulty(&cpu, "", &["--backend", "cpu", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for fault in ["philox", "walk"] {
        let o = faulty(
            &auto,
            fault,
            &["--backend", "auto", "--adapter", "llvmpipe"],
        );
        let msg = stderr(&o);
        assert!(o.status.success(), "{fault}: {msg}");
        assert!(
            msg.contains("failed its self-check") && msg.contains("using the CPU backend"),
            "{msg}"
        );
        let (tc, ta) = (Table::load(&cpu).unwrap(), Table::load(&auto).unwrap());
        assert_eq!(tc.view().payload(), ta.view().payload(), "{fault}");
        let p = provenance(&auto);
        assert_eq!(p["backend"], "cpu");
        assert_eq!(p["gpu_selftest"]["passed"], false, "{p}");
        assert!(
            p["gpu_selftest"]["failure"]
                .as_str()
                .unwrap()
                .contains(if fault == "walk" { "walk" } else { "philox" })
        );
    }
}

/// `--backend auto --adapter llvmpipe` on the `default` grid measures both
/// backends, keeps the CPU (lavapipe is a software GPU) and says why; the
/// rates are in the provenance.
#[test]
fn auto_measures_the_backends_and_keeps_the_faster() {
    if !gpu_here() {
        return;
    }
    let dir = tmpdir("auto-probe");
    let out = dir.join("t.lct");
    let o = lanecast(&[
        "generate",
        "--grid",
        "default",
        "--samples",
        "64",
        "--backend",
        "auto",
        "--adapter",
        "llvmpipe",
        "-o",
        out.to_str().unwrap(),
    ]);
    let msg = stderr(&o);
    assert!(o.status.success(), "{msg}");
    assert!(msg.contains("--backend auto measured the CPU at"), "{msg}");
    assert!(msg.contains("using the CPU, the faster"), "{msg}");
    let p = provenance(&out);
    assert_eq!(p["backend"], "cpu");
    let probe = &p["auto_probe"];
    assert_eq!(probe["chosen"], "cpu", "{p}");
    let c = probe["candidates"].as_array().unwrap();
    assert_eq!(c.len(), 2);
    let rate = |i: usize| c[i]["cell_paths_per_s"].as_f64().unwrap();
    assert_eq!(c[0]["backend"], "cpu");
    assert_eq!(c[1]["backend"], "gpu");
    assert!(c[1]["adapter"].as_str().unwrap().contains("llvmpipe"));
    assert!(rate(0) > rate(1), "CPU {} vs lavapipe {}", rate(0), rate(1));
    eprintln!(
        "auto probe: CPU {:.3e}, lavapipe {:.3e} cell-paths/s, {:.3} s of probing; self-check {:.3} s",
        rate(0),
        rate(1),
        probe["seconds"].as_f64().unwrap(),
        p["gpu_selftest"]["seconds"].as_f64().unwrap()
    );
}
