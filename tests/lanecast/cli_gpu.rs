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
