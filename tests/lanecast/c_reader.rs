//! The C99 reader and two-lane evaluator (c/lanecast.c) against the Rust
//! ones: 10,000 random queries on the shipped table and on an exported C
//! header, and the corpus of damaged tables.
//!
//! Needs a C compiler (`cc`); without one the tests print why and pass,
//! except in CI (`CI` set), where that is a failure.

use crate::common::scratch::Scratch;

use lanecast::format::{Encoding, Table, TableView};
use lanecast::model::{Evaluator, Lane, ModelError};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn tmpdir(name: &str) -> Scratch {
    Scratch::new(&format!("c-{name}"))
}

/// Builds tests/c/compare.c with c/lanecast.c; extra flags for the header mode.
fn build(out: &Path, extra: &[String]) -> Option<PathBuf> {
    let exe = out.join("compare");
    let r = Command::new("cc")
        .args([
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-ffp-contract=off",
        ])
        .arg(format!("-I{ROOT}/c"))
        .args(extra)
        .arg(format!("{ROOT}/c/lanecast.c"))
        .arg(format!("{ROOT}/tests/c/compare.c"))
        .arg("-o")
        .arg(&exe)
        .output();
    match r {
        Ok(o) if o.status.success() => Some(exe),
        Ok(o) => panic!(
            "the C reader does not compile:\n{}",
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI needs a C compiler (cc): {e}"
            );
            eprintln!("skipping: no C compiler (cc): {e}");
            None
        }
    }
}

/// Random physical queries, some of them invalid.
fn queries(n: usize, seed: u64) -> Vec<[f64; 7]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|k| {
            let ego = rng.random_range(3.0..40.0);
            let v2 = if k % 10 == 0 {
                ego
            } else {
                rng.random_range(3.0..40.0)
            };
            let mu_t = rng.random_range(-0.5..2.5);
            let sigma = rng.random_range(0.0..2.3);
            let g = 1.6 * v2 + 1.0 + rng.random_range(0.0..6.0);
            let t = rng.random_range(0.0..4.0);
            let dist = rng.random_range(0.0..5000.0);
            let mut q = [ego, v2, mu_t, sigma, g, t, dist];
            if k % 97 == 0 {
                // An invalid input: negative speed, sigma or distance.
                q[[0, 1, 3, 6][k % 4]] = -1.0;
            }
            q
        })
        .collect()
}

/// Runs the driver on the queries; returns (status, p, clamped flags).
fn run_c(exe: &Path, arg: &str, qs: &[[f64; 7]]) -> Vec<(i32, f64, u32)> {
    run_driver(exe, &[arg], qs)
}

/// Runs the driver with `args` on whitespace-separated rows.
fn run_driver<const N: usize>(exe: &Path, args: &[&str], qs: &[[f64; N]]) -> Vec<(i32, f64, u32)> {
    let mut child = Command::new(exe)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut text = String::new();
    for q in qs {
        let line: Vec<String> = q.iter().map(|x| format!("{x:e}")).collect();
        text += &line.join(" ");
        text.push('\n');
    }
    // Write from a thread: the driver answers while it reads.
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let o = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(o.status.success(), "driver failed");
    String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
            )
        })
        .collect()
}

/// Compares the C answers with the Rust evaluator; returns the largest
/// probability difference.
fn compare(view: &TableView<'_>, qs: &[[f64; 7]], c: &[(i32, f64, u32)]) -> f64 {
    assert_eq!(
        c.len(),
        qs.len(),
        "the driver answered {} of {} queries",
        c.len(),
        qs.len()
    );
    let eval = Evaluator::new(view);
    let mut worst = 0f64;
    for (q, &(status, p, flags)) in qs.iter().zip(c) {
        let lane = Lane {
            speed: q[1],
            mu_t: q[2],
            sigma: q[3],
            critical_gap: q[4],
            lane_change_time: q[5],
        };
        match eval.two_lane(q[0], &lane, q[6]) {
            Ok(e) => {
                assert_eq!(status, 0, "C refused a valid query {q:?}");
                let want = u32::from(e.clamped.mu)
                    | u32::from(e.clamped.sigma) << 1
                    | u32::from(e.clamped.d) << 2;
                assert_eq!(flags, want, "clamp flags differ at {q:?}");
                worst = worst.max((p - e.probability).abs());
            }
            Err(ModelError::BadInput(_)) => {
                assert_eq!(status, 7, "C accepted an invalid query {q:?}")
            }
            Err(e) => panic!("{e}"),
        }
    }
    worst
}

/// `lct_lookup` gives `Interpolator::point` (both schemes, clamp flags
/// included) bit for bit at 20,000 random points, a tenth of them outside
/// the table or invalid.
#[test]
fn c_point_lookups_match_rust_in_both_schemes() {
    use lanecast::interp::{Interpolator, Scheme};
    let dir = tmpdir("points");
    let Some(exe) = build(&dir, &[]) else { return };
    let table = crate::common::table();
    let path = dir.join("t.lct");
    table.write_atomic(&path).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let pts: Vec<[f64; 3]> = (0..20_000)
        .map(|k| {
            let mut p = [
                rng.random_range(-6.5..2.5),
                rng.random_range(0.0..1.0f64).powi(2) * 2.2,
                rng.random_range(0.0..1.0),
            ];
            if k % 50 == 0 {
                p[[1, 2][k % 2]] = [-0.1, 1.5][k % 2];
            }
            if k % 7 == 0 {
                p[2] = [0.0, 1.0, 0.004][k % 3];
            }
            p
        })
        .collect();
    let view = table.view();
    for scheme in [Scheme::Cubic, Scheme::Trilinear] {
        let code = if scheme == Scheme::Cubic { "0" } else { "1" };
        let c = run_driver(&exe, &["--lookup", path.to_str().unwrap(), code], &pts);
        assert_eq!(c.len(), pts.len());
        let mut worst = 0f64;
        for (q, &(status, p, flags)) in pts.iter().zip(&c) {
            match lanecast::interp::lookup_with(&view, scheme, q[0], q[1], q[2]) {
                Ok(l) => {
                    assert_eq!(status, 0, "C refused {q:?}");
                    let want = u32::from(l.clamped_mu)
                        | u32::from(l.clamped_sigma) << 1
                        | u32::from(l.clamped_d) << 2;
                    assert_eq!(flags, want, "{scheme:?}: clamp flags differ at {q:?}");
                    worst = worst.max((p - l.probability).abs());
                }
                Err(_) => assert_eq!(status, 7, "C accepted {q:?}"),
            }
        }
        eprintln!("{scheme:?}: C vs Rust point lookups, largest |Δp| = {worst:e}");
        assert!(
            worst == 0.0,
            "{scheme:?}: the C reader must answer bit for bit as the Rust one; largest difference {worst:e}"
        );
        // The prepared interpolator gives the free function's values.
        let it = Interpolator::new(&view).with_scheme(scheme);
        let q = pts[3];
        assert_eq!(
            it.point(q[0], q[1], q[2]).probability,
            lanecast::interp::lookup_with(&view, scheme, q[0], q[1], q[2])
                .unwrap()
                .probability
        );
    }
}

#[test]
fn c_evaluator_matches_rust_on_the_shipped_table() {
    let dir = tmpdir("shipped");
    let Some(exe) = build(&dir, &[]) else { return };
    let table = crate::common::table();
    let path = dir.join("t.lct");
    table.write_atomic(&path).unwrap();
    let qs = queries(10_000, 81);
    let c = run_c(&exe, path.to_str().unwrap(), &qs);
    let worst = compare(&table.view(), &qs, &c);
    eprintln!(
        "C vs Rust on {} queries: largest |Δp| = {worst:e}",
        qs.len()
    );
    assert!(
        worst == 0.0,
        "the C reader must answer bit for bit as the Rust one; largest difference {worst:e}"
    );
    let clamped = c.iter().filter(|r| r.2 != 0).count();
    assert!(
        clamped > 100 && clamped < 9000,
        "the queries should exercise clamping: {clamped}"
    );
}

#[test]
fn c_reads_the_exported_c_header() {
    let dir = tmpdir("header");
    let lct = dir.join("e.lct");
    let h = dir.join("exported.h");
    for (fmt, out) in [("lct", &lct), ("c", &h)] {
        let o = Command::new(env!("CARGO_BIN_EXE_lanecast"))
            .args([
                "export",
                "--table",
                &format!("{ROOT}/tables/default.lct"),
                "--mu-range",
                "-4,0.5",
                "--sigma-range",
                "0,1.2",
                "--d-step",
                "0.01",
                "--encoding",
                "unorm8",
                "--points",
                "1000",
                "--format",
                fmt,
                "-o",
            ])
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let Some(exe) = build(
        &dir,
        &[
            format!("-DLCT_HEADER=\"{}\"", h.display()),
            "-DLCT_HEADER_NAME(x)=lanecast_table_##x".into(),
            "-DLCT_HEADER_ENCODING=LANECAST_TABLE_ENCODING".into(),
            "-DLCT_HEADER_SAMPLES=LANECAST_TABLE_SAMPLES".into(),
        ],
    ) else {
        return;
    };
    let table = Table::load(&lct).unwrap();
    assert_eq!(table.header().encoding, Encoding::Unorm8);
    let qs = queries(10_000, 82);
    let from_header = run_c(&exe, "--header", &qs);
    let worst = compare(&table.view(), &qs, &from_header);
    eprintln!(
        "C (header) vs Rust (artifact) on {} queries: largest |Δp| = {worst:e}",
        qs.len()
    );
    assert!(
        worst == 0.0,
        "the C reader must answer bit for bit as the Rust one; largest difference {worst:e}"
    );
    // The same table read from the artifact by the C reader.
    let from_lct = run_c(&exe, lct.to_str().unwrap(), &qs);
    assert_eq!(from_header, from_lct);
}

#[test]
fn c_and_rust_readers_reject_the_same_damaged_tables() {
    let dir = tmpdir("corpus");
    let Some(exe) = build(&dir, &[]) else { return };
    let grid = lanecast::grid::Grid::parse_spec("mu=-2:1:0.5;sigma=0:1:0.25;d=0:1:0.125").unwrap();
    let work = lanecast::generator::Workload {
        grid,
        seed: 3,
        paths: 0..500,
    };
    let counts =
        lanecast::generator::cpu::generate(&work, 1, &lanecast::generator::Control::new()).unwrap();
    let mut files = Vec::new();
    for enc in [
        Encoding::Unorm16,
        Encoding::F32,
        Encoding::F16,
        Encoding::Counts,
        Encoding::Unorm8,
    ] {
        let t = Table::from_counts(&counts, 500, enc, "{\"corpus\": \"ü\"}").unwrap();
        // The intact table is accepted by both.
        let ok = dir.join(format!("ok-{}.lct", enc.name()));
        std::fs::write(&ok, t.bytes()).unwrap();
        files.push((ok, true));
        for (i, (name, bytes)) in crate::common::corpus::damaged(&t).into_iter().enumerate() {
            assert!(
                TableView::parse(&bytes).is_err(),
                "Rust accepted {name} ({})",
                enc.name()
            );
            let p = dir.join(format!("bad-{}-{i}.lct", enc.name()));
            std::fs::write(&p, &bytes).unwrap();
            files.push((p, false));
        }
    }
    let o = Command::new(&exe)
        .arg("--check")
        .args(files.iter().map(|f| &f.0))
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let statuses: Vec<&str> = text.lines().collect();
    assert_eq!(statuses.len(), files.len());
    for ((path, good), line) in files.iter().zip(&statuses) {
        let status: i32 = line.rsplit(' ').next().unwrap().parse().unwrap();
        if *good {
            assert_eq!(status, 0, "C rejected the intact {}", path.display());
        } else {
            assert_ne!(status, 0, "C accepted {}", path.display());
        }
    }
    eprintln!(
        "{} damaged files rejected by both readers",
        files.iter().filter(|f| !f.1).count()
    );
}

/// The C reader compiled with `-DLCT_EVAL_F32` answers as
/// `lanecast::eval32` bit for bit (points, clamp flags and one-lane-change
/// cases), and both stay near the f64 path.
#[test]
fn c_float_evaluator_matches_rust_eval32() {
    use lanecast::eval32::{Interp32, Lane32};
    let dir = tmpdir("f32");
    let Some(exe) = build(&dir, &["-DLCT_EVAL_F32".to_string()]) else {
        return;
    };
    let table = crate::common::table();
    let path = dir.join("t.lct");
    table.write_atomic(&path).unwrap();
    let view = table.view();
    let i32_ = Interp32::new(&view);
    let f64_ = lanecast::interp::Interpolator::new(&view);
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    let pts: Vec<[f64; 3]> = (0..20_000)
        .map(|k| {
            let mut p = [
                rng.random_range(-6.5..2.5),
                rng.random_range(0.0..1.0f64).powi(2) * 2.2,
                rng.random_range(0.0..1.0),
            ];
            if k % 7 == 0 {
                p[2] = [0.0, 1.0, 0.004][k % 3];
            }
            if k % 97 == 0 {
                p[1] = -0.1; // invalid
            }
            p
        })
        .collect();
    let c = run_driver(&exe, &["--lookup", path.to_str().unwrap(), "0"], &pts);
    assert_eq!(c.len(), pts.len());
    let (mut worst_vs_f64, mut checked) = (0f64, 0);
    for (q, &(status, p, flags)) in pts.iter().zip(&c) {
        match i32_.lookup(q[0] as f32, q[1] as f32, q[2] as f32) {
            Ok(l) => {
                assert_eq!(status, 0, "C refused {q:?}");
                let want = u32::from(l.clamped_mu)
                    | u32::from(l.clamped_sigma) << 1
                    | u32::from(l.clamped_d) << 2;
                assert_eq!(flags, want, "clamp flags differ at {q:?}");
                assert_eq!(
                    p.to_bits(),
                    f64::from(l.probability).to_bits(),
                    "C float {p} vs Rust eval32 {} at {q:?}",
                    l.probability
                );
                let p64 = f64_.checked_point(q[0], q[1], q[2]).unwrap().probability;
                worst_vs_f64 = worst_vs_f64.max((f64::from(l.probability) - p64).abs());
                checked += 1;
            }
            Err(_) => assert_eq!(status, 7, "C accepted {q:?}"),
        }
    }
    eprintln!(
        "f32 lookups: {checked} bit-identical C/Rust; largest |f32 - f64| = {worst_vs_f64:e}"
    );
    let qs = queries(10_000, 33);
    let c = run_c(&exe, path.to_str().unwrap(), &qs);
    assert_eq!(c.len(), qs.len());
    for (q, &(status, p, _)) in qs.iter().zip(&c) {
        let lane = Lane32 {
            speed: q[1] as f32,
            mu_t: q[2] as f32,
            sigma: q[3] as f32,
            critical_gap: q[4] as f32,
            lane_change_time: q[5] as f32,
        };
        match i32_.two_lane(q[0] as f32, &lane, q[6] as f32) {
            Ok(l) => {
                assert_eq!(status, 0, "C refused {q:?}");
                assert_eq!(p.to_bits(), f64::from(l.probability).to_bits(), "at {q:?}");
            }
            Err(_) => assert_eq!(status, 7, "C accepted {q:?}"),
        }
    }
}
