//! The `lanecast` binary: subcommands, JSON keys, errors and exit codes.

use crate::common::cli::lanecast;
use crate::common::scratch::Scratch;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmpdir(name: &str) -> Scratch {
    Scratch::new(&format!("cli-{name}"))
}

fn small_table(dir: &Path) -> PathBuf {
    let out = dir.join("small.lct");
    let o = lanecast(&[
        "generate",
        "--grid",
        "mu=-2:1:0.5;sigma=0:1:0.5;d=0:1:0.1",
        "--samples",
        "5000",
        "--seed",
        "9",
        "-q",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

#[test]
fn generate_inspect_lookup() {
    let dir = tmpdir("basic");
    let t = small_table(&dir);
    let o = lanecast(&["inspect", t.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["format_version"], 1);
    assert_eq!(v["encoding"], "unorm16");
    assert_eq!(v["samples_per_cell"], 5000);
    assert_eq!(v["seed"], 9);
    assert_eq!(v["backend"], "cpu");
    assert_eq!(v["axes"]["mu"]["start"], -2.0);
    assert_eq!(v["axes"]["mu"]["step"], 0.5);
    assert_eq!(v["axes"]["mu"]["count"], 7);
    assert_eq!(v["axes"]["sigma"]["count"], 3);
    assert_eq!(v["axes"]["d"]["count"], 11);
    assert_eq!(v["checks"]["monotone_in_d"], "ok");
    let cmd = v["provenance"]["command_line"].as_array().unwrap();
    assert!(cmd.iter().any(|a| a == "generate"));

    // A grid point returns the stored value exactly; between points it interpolates.
    let table = lanecast::format::Table::load(&t).unwrap();
    let view = table.view();
    let o = lanecast(&[
        "lookup",
        t.to_str().unwrap(),
        "--mu",
        "-0.5",
        "--sigma",
        "0.5",
        "--d",
        "0.3",
    ]);
    assert!(o.status.success());
    let p: f64 = stdout(&o).trim().parse().unwrap();
    assert_eq!(p, view.get(3, 1, 3));
    let mid = |interp: &str| -> f64 {
        let o = lanecast(&[
            "lookup",
            t.to_str().unwrap(),
            "--mu",
            "-0.25",
            "--sigma",
            "0.5",
            "--d",
            "0.3",
            "--interp",
            interp,
        ]);
        assert!(o.status.success());
        stdout(&o).trim().parse().unwrap()
    };
    let (lo, hi) = (view.get(3, 1, 3), view.get(4, 1, 3));
    // Trilinear: the midpoint; cubic (the default): a monotone piece
    // between the two nodes.
    assert!((mid("trilinear") - 0.5 * (lo + hi)).abs() < 1e-12);
    let p = mid("cubic");
    assert!(
        p >= lo.min(hi) && p <= lo.max(hi),
        "{p} outside [{lo}, {hi}]"
    );

    // Points from CSV.
    let csv = dir.join("points.csv");
    std::fs::write(&csv, "mu,sigma,d\n-0.5,0.5,0.3\n5,0.5,0.3\n").unwrap();
    let o = lanecast(&[
        "lookup",
        t.to_str().unwrap(),
        "--points",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let s = stdout(&o);
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines[0], "mu,sigma,d,p");
    assert_eq!(lines.len(), 3);
    assert!(lines[1].starts_with("-0.5,0.5,0.3,"));
    assert!(String::from_utf8_lossy(&o.stderr).contains("clamped mu"));
}

#[test]
fn clamping_is_reported_in_json() {
    let dir = tmpdir("clamp");
    let t = small_table(&dir);
    let o = lanecast(&[
        "lookup",
        t.to_str().unwrap(),
        "--mu",
        "-9",
        "--sigma",
        "3",
        "--d",
        "0.5",
        "--json",
    ]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["clamped"]["mu"], true);
    assert_eq!(v["clamped"]["sigma"], true);
    assert_eq!(v["clamped"]["d"], false);
    assert!(v["probability"].as_f64().unwrap() >= 0.0);
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning"));
}

#[test]
fn bad_input_exits_2_with_a_message() {
    let dir = tmpdir("bad");
    let t = small_table(&dir);
    let ts = t.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["lookup", ts, "--mu", "0", "--sigma", "0.5", "--d", "1.5"],
            "outside [0, 1]",
        ),
        (
            vec!["lookup", ts, "--mu", "0", "--sigma", "-0.5", "--d", "0.5"],
            "negative",
        ),
        (
            vec!["lookup", ts, "--mu", "NaN", "--sigma", "0.5", "--d", "0.5"],
            "not a finite number",
        ),
        (
            vec![
                "lookup",
                "/nonexistent.lct",
                "--mu",
                "0",
                "--sigma",
                "0.5",
                "--d",
                "0.5",
            ],
            "cannot read table",
        ),
        (
            vec![
                "generate",
                "--grid",
                "mu=0:1:0.3;sigma=0;d=0:1:0.5",
                "-o",
                "/tmp/x.lct",
            ],
            "whole number of steps",
        ),
        (
            vec!["generate", "--grid", "nonsense", "-o", "/tmp/x.lct"],
            "unknown grid",
        ),
        (
            vec![
                "generate",
                "--grid",
                "reference",
                "--samples",
                "0",
                "-o",
                "/tmp/x.lct",
            ],
            "at least one sample",
        ),
        (
            vec![
                "generate",
                "--grid",
                "reference",
                "-o",
                "/nonexistent-dir/x.lct",
            ],
            "does not exist",
        ),
        (
            vec![
                "generate",
                "--grid",
                "reference",
                "--encoding",
                "f8",
                "-o",
                "/tmp/x.lct",
            ],
            "unknown encoding",
        ),
        (vec!["frobnicate"], ""),
    ];
    for (args, msg) in cases {
        let o = lanecast(&args);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(msg), "{args:?}: message `{err}` lacks `{msg}`");
    }
    // A corrupt table is named and explained.
    let mut b = std::fs::read(&t).unwrap();
    let n = b.len();
    b[n - 1] ^= 0xff;
    let bad = dir.join("corrupt.lct");
    std::fs::write(&bad, &b).unwrap();
    let o = lanecast(&["inspect", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("CRC-32"));
}

#[test]
fn points_csv_errors_name_the_line() {
    let dir = tmpdir("csv");
    let t = small_table(&dir);
    let csv = dir.join("p.csv");
    std::fs::write(&csv, "mu,sigma,d\n0,0.5,0.5\n0,zero,0.5\n").unwrap();
    let o = lanecast(&[
        "lookup",
        t.to_str().unwrap(),
        "--points",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("line 3"));
    std::fs::write(&csv, "mu,s,d\n0,0.5,0.5\n").unwrap();
    let o = lanecast(&[
        "lookup",
        t.to_str().unwrap(),
        "--points",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no `sigma` column"));
}

#[cfg(unix)]
#[test]
fn ctrl_c_stops_cleanly_and_writes_nothing() {
    let dir = tmpdir("sigint");
    let out = dir.join("big.lct");
    let (o, _) = crate::common::interrupt::interrupted(
        Command::new(env!("CARGO_BIN_EXE_lanecast")).args([
            "generate",
            "--grid",
            "default",
            "--samples",
            "100000000",
            "-q",
            "-o",
            out.to_str().unwrap(),
        ]),
        std::time::Duration::from_millis(1500),
    );
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("no table written"));
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert!(left.is_empty(), "files left: {left:?}");
}

#[test]
fn axis_flags_replace_the_grid_axes() {
    let dir = tmpdir("axes");
    let out = dir.join("axes.lct");
    let o = lanecast(&[
        "generate",
        "--grid",
        "reference",
        "--mu",
        "-2:-1:0.5",
        "--sigma",
        "0.4",
        "--samples",
        "100",
        "-q",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = lanecast::format::Table::load(&out).unwrap();
    let g = t.header().grid;
    assert_eq!(
        (g.mu.start, g.mu.count, g.sigma.start, g.sigma.count),
        (-2.0, 3, 0.4, 1)
    );
    assert_eq!(
        g.d,
        lanecast::grid::Grid::reference().d,
        "d keeps the reference axis"
    );
    let o = lanecast(&["generate", "--mu", "1:0:0.5", "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("below start"));
}

/// `lanecast case-study ARGS` runs `lanecast-case-study ARGS` found beside
/// the running `lanecast` (then on PATH), with its arguments unchanged
/// (`--help` included) and its exit code; without it the message says
/// how to build or install it.
#[cfg(unix)]
#[test]
fn case_study_is_dispatched_to_its_own_binary() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tmpdir("external");
    let exe = dir.join("lanecast");
    std::fs::copy(env!("CARGO_BIN_EXE_lanecast"), &exe).unwrap();
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let run = |args: &[&str], path: &Path| {
        Command::new(&exe)
            .args(args)
            .env("PATH", path)
            .output()
            .expect("run lanecast")
    };
    let o = run(&["case-study", "run", "--preset", "paper"], &empty);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("lanecast-case-study")
            && err.contains("cargo build --release -p lanecast-case-study")
            && err.contains("cargo install --path case-study"),
        "{err}"
    );
    let script = |at: &Path, word: &str| {
        let p = at.join("lanecast-case-study");
        std::fs::write(&p, format!("#!/bin/sh\necho {word} \"$@\"\nexit 3\n")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    };
    // On PATH only.
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    script(&bin, "path");
    let o = run(&["case-study", "plan", "--help", "--x=1"], &bin);
    assert_eq!(o.status.code(), Some(3));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        "path plan --help --x=1\n"
    );
    // Beside lanecast comes first.
    script(&dir, "beside");
    let o = run(&["case-study", "collect"], &bin);
    assert_eq!(o.status.code(), Some(3));
    assert_eq!(String::from_utf8_lossy(&o.stdout), "beside collect\n");
    // `lanecast --help` lists it.
    let o = run(&["--help"], &empty);
    assert!(String::from_utf8_lossy(&o.stdout).contains("case-study"));
}

/// `lookup --points` reads its rows in blocks with `Interpolator::points`:
/// every value must be `Interpolator::point`'s, bit for bit, in both
/// schemes, over more than one block and a tail that is not a quad, with
/// points on nodes, at d = 0 and 1, σ = 0 and off the table.
#[test]
fn points_csv_is_point_bit_for_bit() {
    use lanecast::interp::{Interpolator, Scheme};
    use rand::{RngExt, SeedableRng};
    let dir = tmpdir("points-bits");
    let table_path = format!("{}/tables/default.lct", env!("CARGO_MANIFEST_DIR"));
    // The table the command reads (not `common::table()`, which an
    // environment variable may point elsewhere).
    let table = lanecast::format::Table::load(std::path::Path::new(&table_path)).unwrap();
    let view = table.view();
    let g = *view.grid();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(36);
    let (mu, sigma, d) = (&g.mu, &g.sigma, &g.d);
    let node = |a: &lanecast::grid::Axis, r: &mut rand_chacha::ChaCha8Rng| {
        a.value(r.random_range(0..a.count))
    };
    let mut pts = Vec::new();
    for k in 0..9_003 {
        let p = match k % 6 {
            // Off the table by up to a quarter of each axis.
            0 => [
                rng.random_range(mu.start - 2.0..mu.last() + 2.0),
                rng.random_range(0.0..sigma.last() * 1.25),
                rng.random_range(0.0..1.0),
            ],
            1 => [node(mu, &mut rng), node(sigma, &mut rng), node(d, &mut rng)],
            2 => [
                rng.random_range(mu.start..mu.last()),
                0.0,
                rng.random_range(0.0..1.0),
            ],
            3 => [
                rng.random_range(mu.start..mu.last()),
                rng.random_range(0.0..sigma.last()),
                // (k is odd here: alternate by k / 6.)
                [0.0, 1.0][(k / 6) % 2],
            ],
            _ => [
                rng.random_range(mu.start..mu.last()),
                rng.random_range(0.0..sigma.last()),
                rng.random_range(0.0..1.0),
            ],
        };
        pts.push(p);
    }
    let csv = dir.join("points.csv");
    let mut text = String::from("mu,sigma,d\n");
    for [m, s, x] in &pts {
        text += &format!("{m:?},{s:?},{x:?}\n");
    }
    std::fs::write(&csv, text).unwrap();
    for (scheme, name) in [(Scheme::Cubic, "cubic"), (Scheme::Trilinear, "trilinear")] {
        let ip = Interpolator::new(&view).with_scheme(scheme);
        let o = lanecast(&[
            "lookup",
            &table_path,
            "--points",
            csv.to_str().unwrap(),
            "--interp",
            name,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = stdout(&o);
        let rows: Vec<&str> = s.lines().skip(1).collect();
        assert_eq!(rows.len(), pts.len());
        let mut differ = 0;
        for (row, &[m, sg, x]) in rows.iter().zip(&pts) {
            let p: f64 = row.rsplit(',').next().unwrap().parse().unwrap();
            differ += usize::from(p.to_bits() != ip.point(m, sg, x).probability.to_bits());
        }
        assert_eq!(differ, 0, "{name}: {differ} of {} values differ", pts.len());
        // Off-table points were warned about, and counted.
        assert!(String::from_utf8_lossy(&o.stderr).contains("more points lie outside"));
    }
    // A bad row after thousands of good ones: its line, and no output.
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text += "-1,-0.5,0.3\n";
    std::fs::write(&csv, text).unwrap();
    let o = lanecast(&["lookup", &table_path, "--points", csv.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("line {}", pts.len() + 2)), "{err}");
    assert!(err.contains("sigma"), "{err}");
    assert!(o.stdout.is_empty());
}
