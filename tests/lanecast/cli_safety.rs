//! The output policy end to end: no command replaces a device, a symbolic
//! link or one of its own inputs, impossible outputs are refused before any
//! work, a stale checkpoint is never silently dropped, and a usage error
//! with an unwritable stderr still exits cleanly. Each test is named for
//! the finding it pins.

use crate::common::scratch::Scratch;
use std::fs;
use std::path::Path;
use std::process::{Command, Output};

const GRID: &str = "mu=-1:0:0.5;sigma=0.5;d=0:1:0.5";
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// `lanecast ARGS` on the Vulkan backend (lavapipe here, as in CI).
fn lanecast(args: &[&str]) -> Output {
    crate::common::cli::command(args)
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("run lanecast")
}

fn tmp(name: &str) -> Scratch {
    Scratch::new(&format!("safety-{name}"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn small_table(path: &Path) {
    let o = lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "200",
        "--backend",
        "cpu",
        "-q",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `generate` of the small grid with 100 paths into `out`.
fn generate_small(out: &str) -> Output {
    lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "100",
        "-q",
        "-o",
        out,
    ])
}

fn refused(o: &Output, words: &str) {
    assert_eq!(o.status.code(), Some(2), "{}", stderr(o));
    assert!(stderr(o).contains(words), "{}", stderr(o));
}

#[cfg(unix)]
#[test]
fn generate_to_dev_null_is_refused_and_dev_null_stays_a_device() {
    use std::os::unix::fs::FileTypeExt;
    let o = generate_small("/dev/null");
    refused(&o, "character device");
    assert!(
        fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
}

#[cfg(unix)]
#[test]
fn a_symlinked_output_is_written_through_and_stays_a_link() {
    let d = tmp("link");
    let target = d.join("target.lct");
    fs::write(&target, b"old").unwrap();
    let link = d.join("link.lct");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    small_table(&link);
    assert!(
        fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(lanecast::format::Table::load(&target).is_ok());
    let dangling = d.join("dangling.lct");
    std::os::unix::fs::symlink(d.join("nowhere.lct"), &dangling).unwrap();
    let o = generate_small(dangling.to_str().unwrap());
    refused(&o, "symbolic link");
}

#[test]
fn export_over_its_own_source_table_is_refused_and_the_source_kept() {
    let d = tmp("export");
    let t = d.join("T.lct");
    fs::copy(format!("{ROOT}/tables/default.lct"), &t).unwrap();
    let before = fs::read(&t).unwrap();
    let other_name = d.join(".").join("T.lct");
    let o = lanecast(&[
        "export",
        "--table",
        t.to_str().unwrap(),
        "--mu-range",
        "-4,0",
        "--sigma-range",
        "0.2,0.8",
        "-o",
        other_name.to_str().unwrap(),
    ]);
    refused(&o, "same file as the input");
    assert!(fs::read(&t).unwrap() == before, "the source table changed");
}

#[test]
fn merge_into_one_of_its_parts_is_refused() {
    let d = tmp("merge");
    let a = d.join("a.lct");
    small_table(&a);
    let b = d.join("b.lct");
    fs::copy(&a, &b).unwrap();
    let before = fs::read(&a).unwrap();
    let o = lanecast(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "-o",
        a.to_str().unwrap(),
    ]);
    refused(&o, "same file as the input");
    assert!(fs::read(&a).unwrap() == before);
}

#[test]
fn fit_traffic_over_its_own_records_is_refused() {
    let d = tmp("fit");
    let x = d.join("x.csv");
    let mut csv = String::from("detector,lane,time_s,speed_mps\n");
    for i in 0..200 {
        csv += &format!("1,0,{},30\n", i * 2);
    }
    fs::write(&x, &csv).unwrap();
    let o = lanecast(&[
        "fit-traffic",
        x.to_str().unwrap(),
        "-o",
        x.to_str().unwrap(),
    ]);
    refused(&o, "same file as the input");
    assert_eq!(fs::read_to_string(&x).unwrap(), csv);
}

#[test]
fn a_stale_checkpoint_without_resume_is_refused_not_deleted() {
    let d = tmp("checkpoint");
    let out = d.join("out.lct");
    let cp = d.join("out.lct.checkpoint");
    fs::write(&cp, b"an earlier run").unwrap();
    let o = generate_small(out.to_str().unwrap());
    refused(&o, "--resume");
    assert_eq!(fs::read(&cp).unwrap(), b"an earlier run");
    assert!(!out.exists());
}

/// The workload would take hours; the refusal comes before any of it.
#[cfg(target_os = "linux")]
#[test]
fn an_unwritable_output_folder_is_refused_before_computing() {
    let o = lanecast(&[
        "generate",
        "--grid",
        "default",
        "--samples",
        "100000000",
        "--backend",
        "cpu",
        "-q",
        "-o",
        "/proc/x.lct",
    ]);
    refused(&o, "cannot write into the folder /proc");
}

#[cfg(unix)]
#[test]
fn a_plot_into_a_fifo_is_refused() {
    let d = tmp("fifo");
    let fifo = d.join("plot.png");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("mkfifo unavailable: skipped");
        return;
    }
    let o = lanecast(&[
        "curve",
        "--max-distance",
        "100",
        "--ego-speed",
        "30",
        "--lane",
        "30,1.1,0.6",
        "--table",
        &format!("{ROOT}/tables/default.lct"),
        "--plot",
        fifo.to_str().unwrap(),
    ]);
    refused(&o, "a FIFO");
}

#[cfg(target_os = "linux")]
#[test]
fn a_usage_error_with_an_unwritable_stderr_exits_2_without_a_panic() {
    let full = fs::OpenOptions::new().write(true).open("/dev/full");
    let Ok(full) = full else {
        eprintln!("/dev/full unavailable: skipped");
        return;
    };
    let o = crate::common::cli::command::<&str>(&[])
        .args(["generate", "--no-such-flag"])
        .stderr(full)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_successful_run_prints_no_mesa_runtime_dir_noise() {
    let d = tmp("quiet");
    let out = d.join("q.lct");
    let o = crate::common::cli::command::<&str>(&[])
        .args(["generate", "--grid", GRID, "--samples", "100", "-q", "-o"])
        .arg(&out)
        .env_remove("XDG_RUNTIME_DIR")
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("XDG_RUNTIME_DIR"), "{}", stderr(&o));
}

#[test]
fn a_grid_beyond_the_format_limit_is_refused_before_allocating() {
    let o = lanecast(&[
        "generate",
        "--grid",
        "mu=-6:2:0.001;sigma=0:5:0.001;d=0:1:0.001",
        "--samples",
        "10",
        "-o",
        std::env::temp_dir()
            .join("lanecast-never.lct")
            .to_str()
            .unwrap(),
    ]);
    refused(&o, "beyond the table format's limit");
    let o = lanecast(&[
        "bench",
        "--grid",
        "mu=-6:2:0.001;sigma=0:5:0.001;d=0:1:0.001",
        "--samples",
        "10",
    ]);
    refused(&o, "beyond the table format's limit");
}

/// A 2.5e8-entry grid under a 3 GB address-space limit: refused with the
/// figures and the knobs, not a failed allocation.
#[cfg(target_os = "linux")]
#[test]
fn a_grid_beyond_the_memory_limit_is_refused_with_the_figures() {
    for cmd in ["generate", "bench"] {
        let script = format!(
            "ulimit -v 3000000 && exec \"$0\" {cmd} --grid 'mu=-6:2:0.004;sigma=0:5:0.004;d=0:1:0.002' --samples 10 --backend cpu -o {}",
            std::env::temp_dir().join("lanecast-never.lct").display()
        );
        let script = if cmd == "bench" {
            script
                .replace(" --backend cpu", " --backends cpu")
                .split(" -o ")
                .next()
                .unwrap()
                .to_string()
        } else {
            script
        };
        let o = Command::new("sh")
            .args(["-c", &script, env!("CARGO_BIN_EXE_lanecast")])
            .output()
            .unwrap();
        refused(&o, "of memory, but");
        assert!(stderr(&o).contains("coarser") || stderr(&o).contains("smaller --grid"));
    }
}

#[test]
fn export_with_more_points_than_memory_is_refused() {
    let o = lanecast(&[
        "export",
        "--points",
        "100000000000",
        "--table",
        &format!("{ROOT}/tables/default.lct"),
        "--mu-range",
        "-4,0",
        "--sigma-range",
        "0.2,0.8",
        "-o",
        std::env::temp_dir()
            .join("lanecast-never.lct")
            .to_str()
            .unwrap(),
    ]);
    refused(&o, "fewer --points");
}

#[test]
fn plan_refuses_what_generate_would_refuse_and_creates_its_folder() {
    let o = lanecast(&[
        "plan",
        "--samples",
        "99999999999",
        "--shards",
        "4",
        "--out-dir",
        "/tmp/p",
        "-o",
        "/tmp/p.lct",
    ]);
    refused(&o, "32-bit");
    let o = lanecast(&[
        "plan",
        "--samples",
        "1000",
        "--shards",
        "2",
        "--out-dir",
        "/tmp/p",
        "-o",
        "/tmp/p.lct",
    ]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("mkdir -p /tmp/p\n"));
}

fn lookup_points(csv: &str) -> Output {
    let d = tmp("points");
    let f = d.join("p.csv");
    fs::write(&f, csv).unwrap();
    lanecast(&[
        "lookup",
        &format!("{ROOT}/tables/default.lct"),
        "--points",
        f.to_str().unwrap(),
    ])
}

#[test]
fn points_csv_with_a_bom_and_quoted_fields_is_read() {
    let o = lookup_points("\u{feff}\"mu\",sigma,d\n\"-2\",0.6,0.3\n");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.lines().nth(1).unwrap().starts_with("-2,0.6,0.3,0.4207"),
        "{out}"
    );
}

#[test]
fn a_points_row_with_an_extra_field_is_refused_with_its_line() {
    let o = lookup_points("mu,sigma,d\n-2,0.6,0.3\n-2,0.6,0.3,9\n");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("line 3: 4 fields, but the header has 3"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn fit_traffic_refuses_min_count_below_two() {
    let d = tmp("mincount");
    let x = d.join("x.csv");
    fs::write(&x, "detector,lane,time_s,speed_mps\n1,0,1,30\n1,0,3,30\n").unwrap();
    let o = lanecast(&[
        "fit-traffic",
        x.to_str().unwrap(),
        "--min-count",
        "0",
        "-o",
        d.join("p.csv").to_str().unwrap(),
    ]);
    refused(&o, "needs at least 2");
}

#[test]
fn advise_refuses_a_speed_guard_that_is_not_a_finite_nonnegative_speed() {
    for bad in ["NaN", "-4", "inf"] {
        let o = lanecast(&[
            "advise",
            &format!("--speed-guard={bad}"),
            "--road",
            "x.json",
            "--params",
            "p.csv",
            "--lane",
            "0",
            "--position",
            "0",
            "--speed",
            "30",
        ]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("--speed-guard"),
            "{bad}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn link_ids_with_commas_and_quotes_survive_the_parameter_file() {
    use lanecast::advisor::traffic::TrafficParams;
    let mut csv = String::from("detector,lane,time_s,speed_mps\n");
    for i in 0..20 {
        csv += &format!("\"link, \"\"A\"\"\",0,{},30\n", i * 3);
    }
    let p = TrafficParams::fit(&csv, 900.0, 2).unwrap();
    let back = TrafficParams::from_csv(&p.to_csv()).unwrap();
    let row = back.rows().next().unwrap();
    assert_eq!(row.link, "link, \"A\"");
    assert_eq!(p.to_csv(), back.to_csv());
}

#[test]
fn prob_advises_its_own_knobs_not_a_step_it_does_not_have() {
    let o = lanecast(&[
        "prob",
        "--distance",
        "1e9",
        "--ego-speed",
        "34",
        "--lane",
        "33,1.15,0.65",
        "--lane",
        "32,1.1,0.6",
    ]);
    refused(&o, "use a shorter --distance");
    assert!(!stderr(&o).contains("--step"), "{}", stderr(&o));
}

#[test]
fn advisor_errors_are_typed_and_said_once() {
    use lanecast::model::{InputError, ModelError};
    let e = ModelError::BadInput(InputError::OffRoad {
        position: -5.0,
        length: 100.0,
    });
    let want = "position -5 m is not on the road (0 to 100.0 m)";
    assert_eq!(e.to_string(), want);
    // An error-chain printer (anyhow's {:#}) must not repeat the message.
    assert_eq!(format!("{:#}", anyhow::Error::from(e)), want);
}

// ---- Robustness, round 2 (issue 33): one test per failure found ----

/// A table counting paths 0..50 of 100 (a shard).
fn shard(path: &Path) {
    let o = lanecast(&[
        "generate",
        "--grid",
        GRID,
        "--samples",
        "100",
        "--paths",
        "0..50",
        "--backend",
        "cpu",
        "-q",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn counts_that_would_overflow_are_refused_with_the_knob_to_turn() {
    let lane = ["--ego-speed", "25", "--lane", "25,0.5,0.6"];
    let curve = |extra: &[&str]| {
        let mut args = vec!["curve"];
        args.extend_from_slice(&lane);
        args.extend_from_slice(extra);
        lanecast(&args)
    };
    // `(x as usize) + 1` wrapped to 0 here: a header and exit 0.
    let o = curve(&["--step", "1e-300", "--max-distance", "100"]);
    refused(&o, "use a larger --step or a shorter --max-distance");
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    refused(
        &curve(&["--step", "1", "--max-distance", "1e20"]),
        "grid points exceed the limit",
    );
    // Two lanes at 2e19 m panicked with an index out of bounds.
    let o = lanecast(&[
        "prob",
        "--ego-speed",
        "25",
        "--lane",
        "25,0.5,0.6",
        "--lane",
        "25,0.5,0.6",
        "--distance",
        "2e19",
    ]);
    refused(&o, "use a shorter --distance");
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    // The count is printed short, not in 20+ digits.
    assert!(
        stderr(&o).contains("2.000e19 grid points"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn thread_counts_beyond_the_bound_are_refused_not_spawned() {
    let d = tmp("threads");
    let out = d.join("t.lct");
    for threads in ["100000", "18446744073709551615"] {
        let o = lanecast(&[
            "generate",
            "--grid",
            GRID,
            "--samples",
            "100",
            "--threads",
            threads,
            "-q",
            "-o",
            out.to_str().unwrap(),
        ]);
        refused(&o, "worker threads asked for; this machine allows at most");
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
        let o = lanecast(&[
            "bench",
            "--grid",
            GRID,
            "--samples",
            "100",
            "--backends",
            "cpu",
            "--threads",
            threads,
        ]);
        refused(&o, "--threads");
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    assert!(!out.exists());
    // The bound itself is allowed and gives the same table as one thread.
    let max = lanecast::generator::cpu::max_threads().to_string();
    let one = d.join("one.lct");
    for (t, p) in [(max.as_str(), &out), ("1", &one)] {
        let o = lanecast(&[
            "generate",
            "--grid",
            GRID,
            "--samples",
            "300",
            "--threads",
            t,
            "--backend",
            "cpu",
            "--encoding",
            "counts",
            "-q",
            "-o",
            p.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let counts = |p: &Path| {
        lanecast::format::Table::load(p)
            .unwrap()
            .view()
            .counts()
            .unwrap()
            .data
    };
    assert_eq!(counts(&out), counts(&one));
}

#[test]
fn every_reader_refuses_a_shard_and_names_merge() {
    let d = tmp("shard-readers");
    let part = d.join("part.lct");
    shard(&part);
    let p = part.to_str().unwrap();
    let road = format!("{ROOT}/examples/i81.json");
    let params = crate::common::one_interval_params(&d);
    let lane = ["--ego-speed", "25", "--lane", "25,0.5,0.6"];
    let mut cases: Vec<Vec<&str>> = vec![
        vec!["lookup", p, "--mu", "-0.5", "--sigma", "0.5", "--d", "0.5"],
        [&["prob", "--table", p, "--distance", "300"][..], &lane[..]].concat(),
        [
            &["curve", "--table", p, "--max-distance", "300"][..],
            &lane[..],
        ]
        .concat(),
        vec![
            "advise",
            "--table",
            p,
            "--road",
            &road,
            "--params",
            params.to_str().unwrap(),
            "--lane",
            "2",
            "--position",
            "1812",
            "--speed",
            "25",
            "--time",
            "100",
        ],
    ];
    let header = d.join("x.h");
    cases.push(vec![
        "export",
        "--table",
        p,
        "--mu-range",
        "-1,0",
        "--sigma-range",
        "0.5,0.5",
        "-o",
        header.to_str().unwrap(),
    ]);
    for args in &cases {
        let o = lanecast(args);
        refused(&o, "is a partial table (a shard: paths 0..50 of 100)");
        assert!(
            stderr(&o).contains("merge the shards first"),
            "{}",
            stderr(&o)
        );
        assert!(
            o.stdout.is_empty(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    // `inspect` still shows it: it is how one finds out what a file is.
    let o = lanecast(&["inspect", p]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[cfg(unix)]
#[test]
fn sigterm_and_sighup_stop_generate_like_ctrl_c() {
    use crate::common::interrupt::signalled;
    for (signal, code) in [("TERM", 143), ("HUP", 129), ("INT", 130)] {
        let d = tmp(&format!("signal-{signal}"));
        let out = d.join("big.lct");
        let (o, stopping) = signalled(
            crate::common::cli::command::<&str>(&[]).args([
                "generate",
                "--grid",
                "default",
                "--samples",
                "100000000",
                "--backend",
                "cpu",
                "--checkpoint-every",
                "1",
                "-q",
                "-o",
                out.to_str().unwrap(),
            ]),
            std::time::Duration::from_millis(2500),
            signal,
        );
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "SIG{signal}: {msg}");
        assert!(msg.contains("no table written"), "{msg}");
        // A loose bound: a busy machine; the stop itself takes milliseconds.
        assert!(stopping.as_secs() < 20, "took {stopping:?} to stop");
        // Only the checkpoint may be left (kept for --resume), and no
        // temporary file.
        let left: Vec<String> = fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(
            left.iter().all(|n| n == "big.lct.checkpoint"),
            "SIG{signal}: files left: {left:?}"
        );
        if !left.is_empty() {
            assert!(msg.contains("kept for --resume"), "{msg}");
        }
    }
}

#[cfg(unix)]
#[test]
fn sigterm_stops_bench_with_exit_143() {
    let (o, _) = crate::common::interrupt::signalled(
        crate::common::cli::command::<&str>(&[]).args([
            "bench",
            "--grid",
            "default",
            "--samples",
            "100000000",
            "--backends",
            "cpu",
        ]),
        std::time::Duration::from_millis(2500),
        "TERM",
    );
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(143), "{msg}");
    assert!(msg.contains("stopped by SIGTERM"), "{msg}");
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

#[test]
fn a_corrupt_checkpoint_says_to_delete_it_not_to_drop_resume() {
    let d = tmp("corrupt-checkpoint");
    let out = d.join("out.lct");
    let cp = d.join("out.lct.checkpoint");
    fs::write(&cp, b"not a table").unwrap();
    let mut args = vec![
        "generate",
        "--grid",
        GRID,
        "--samples",
        "100",
        "-q",
        "--resume",
    ];
    args.extend_from_slice(&["-o", out.to_str().unwrap()]);
    let o = lanecast(&args);
    refused(&o, "cannot resume: ");
    assert!(stderr(&o).contains("delete"), "{}", stderr(&o));
    assert!(
        !stderr(&o).contains("run without --resume"),
        "{}",
        stderr(&o)
    );
    // What the message says works: deleted, a plain run succeeds.
    fs::remove_file(&cp).unwrap();
    assert!(generate_small(out.to_str().unwrap()).status.success());
}

/// A process id that is not running: a child that has exited and been
/// reaped (Linux does not reuse it at once).
#[cfg(target_os = "linux")]
fn dead_pid() -> u32 {
    let mut c = Command::new("true").spawn().unwrap();
    let pid = c.id();
    c.wait().unwrap();
    assert!(!Path::new(&format!("/proc/{pid}")).exists());
    pid
}

#[cfg(target_os = "linux")]
#[test]
fn temporary_files_of_a_killed_run_are_removed_by_the_next_write() {
    let d = tmp("stale-temp");
    let out = d.join("out.lct");
    let dead = dead_pid();
    // What a run killed mid-write leaves (the old naming and the new).
    let stale = [
        d.join(format!(".out.lct.tmp-{dead}-0.lct")),
        d.join(format!(".out.lct.tmp-{dead}-Ab3xYz09QwEr.lct")),
    ];
    for s in &stale {
        fs::write(s, vec![7u8; 4096]).unwrap();
    }
    // Not ours to remove: a live process's (pid 1), a link, another output's.
    let live = d.join(".out.lct.tmp-1-0.lct");
    fs::write(&live, b"live").unwrap();
    let victim = d.join("victim.txt");
    fs::write(&victim, b"keep me").unwrap();
    let link = d.join(format!(".out.lct.tmp-{dead}-1.lct"));
    std::os::unix::fs::symlink(&victim, &link).unwrap();
    let other = d.join(format!(".other.lct.tmp-{dead}-0.lct"));
    fs::write(&other, b"other").unwrap();
    let o = generate_small(out.to_str().unwrap());
    assert!(o.status.success(), "{}", stderr(&o));
    for s in &stale {
        assert!(!s.exists(), "{} left", s.display());
    }
    assert!(live.exists() && other.exists());
    assert!(
        fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(fs::read(&victim).unwrap(), b"keep me");
}

#[test]
fn fit_traffic_on_an_empty_records_file_names_that_file() {
    let d = tmp("empty-records");
    let records = d.join("records.csv");
    fs::write(&records, b"").unwrap();
    let o = lanecast(&[
        "fit-traffic",
        records.to_str().unwrap(),
        "-o",
        d.join("p.csv").to_str().unwrap(),
    ]);
    refused(&o, "records.csv: not readable CSV: empty file");
    assert!(!stderr(&o).contains("traffic parameters"), "{}", stderr(&o));
}

#[test]
fn advise_names_the_value_that_is_not_a_number() {
    let d = tmp("advise-nan");
    let params = crate::common::one_interval_params(&d);
    let road = format!("{ROOT}/examples/i81.json");
    let advise = |pos: &str, speed: &str, time: &str| {
        lanecast(&[
            "advise",
            "--road",
            &road,
            "--params",
            params.to_str().unwrap(),
            "--lane",
            "2",
            "--position",
            pos,
            "--speed",
            speed,
            "--time",
            time,
        ])
    };
    let o = advise("1812", "nan", "100");
    refused(&o, "vehicle speed NaN m/s must be a positive finite number");
    assert!(!stderr(&o).contains("position"), "{}", stderr(&o));
    let o = advise("1812", "25", "inf");
    refused(&o, "vehicle time inf s must be finite");
    assert!(!stderr(&o).contains("speed"), "{}", stderr(&o));
}

/// A road file with one change from examples/i81.json.
fn road_with(d: &Path, name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let text = fs::read_to_string(format!("{ROOT}/examples/i81.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    let p = d.join(name);
    fs::write(&p, v.to_string()).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn road_files_with_a_repeated_drop_deep_nesting_or_an_endless_link_are_refused() {
    let d = tmp("road-files");
    let params = crate::common::one_interval_params(&d);
    let advise = |road: &str| {
        lanecast(&[
            "advise",
            "--road",
            road,
            "--params",
            params.to_str().unwrap(),
            "--lane",
            "2",
            "--position",
            "1812",
            "--speed",
            "25",
            "--time",
            "100",
        ])
    };
    let twice = road_with(&d, "twice.json", |v| {
        let first = v["drops"][0].clone();
        v["drops"].as_array_mut().unwrap().push(first);
    });
    refused(&advise(&twice), "drop after link 2 is given twice");
    let long = road_with(&d, "long.json", |v| v["links"][0]["length"] = 1e308.into());
    let o = advise(&long);
    refused(&o, "link 1: length 1e308 ft makes the road longer than");
    assert!(!stderr(&o).contains("inf"), "{}", stderr(&o));
    let deep = d.join("deep.json");
    fs::write(
        &deep,
        format!(
            "{{\"links\":{}{}}}",
            "[".repeat(100_000),
            "]".repeat(100_000)
        ),
    )
    .unwrap();
    refused(
        &advise(deep.to_str().unwrap()),
        "the JSON nests 100001 levels deep, but a road file has at most",
    );
    let array = d.join("array.json");
    fs::write(&array, "[\"1\", \"ft\", []]").unwrap();
    refused(
        &advise(array.to_str().unwrap()),
        "the file is not a JSON object",
    );
}

#[test]
fn out_of_table_warnings_print_numbers_short_and_a_million_points_warn_a_few_times() {
    let o = lanecast(&[
        "lookup",
        &format!("{ROOT}/tables/default.lct"),
        "--mu",
        "1e308",
        "--sigma",
        "0.5",
        "--d",
        "0.3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("(mu 1e308, sigma 0.5, d 0.3) lies outside"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).len() < 200, "{}", stderr(&o));
    let d = tmp("warn-points");
    let points = d.join("points.csv");
    let mut csv = String::from("mu,sigma,d\n");
    for k in 0..500 {
        csv += &format!("{},0.5,0.3\n", 10 + k);
    }
    fs::write(&points, csv).unwrap();
    let o = lanecast(&[
        "lookup",
        &format!("{ROOT}/tables/default.lct"),
        "--points",
        points.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 11, "{err}");
    assert!(
        err.contains("490 more points lie outside the table"),
        "{err}"
    );
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 501);
}

#[test]
fn line_numbers_stay_right_in_a_large_points_file() {
    let d = tmp("points-lines");
    let points = d.join("points.csv");
    let mut csv = String::from("mu,sigma,d\n# a comment\n");
    for _ in 0..20_000 {
        csv += "-2,0.6,0.3\n\n";
    }
    csv += "-2,0.6,x\n";
    fs::write(&points, csv).unwrap();
    let o = lanecast(&[
        "lookup",
        &format!("{ROOT}/tables/default.lct"),
        "--points",
        points.to_str().unwrap(),
    ]);
    // 2 header lines, 20,000 rows each followed by a blank line.
    refused(&o, "line 40003: `x` is not a number");
}

#[test]
fn export_steps_too_fine_for_an_axis_are_refused_by_name_not_as_count_0() {
    let d = tmp("export-steps");
    let out = d.join("e.lct");
    for (flag, step) in [("--d-step", "1e-300"), ("--mu-step", "1e-300")] {
        let o = lanecast(&[
            "export",
            "--mu-range",
            "-2,0",
            "--sigma-range",
            "0.5,1",
            flag,
            step,
            "-o",
            out.to_str().unwrap(),
        ]);
        refused(&o, "an axis can hold: use a larger");
        assert!(!stderr(&o).contains("count 0"), "{}", stderr(&o));
    }
    assert!(!out.exists());
}

/// Campaign C4: an input that never ends is refused, not read until
/// memory runs out.
#[cfg(target_os = "linux")]
#[test]
fn an_endless_input_is_refused_not_read_until_memory_runs_out() {
    let d = tmp("endless");
    let params = crate::common::one_interval_params(&d);
    let road = format!("{ROOT}/examples/i81.json");
    // A table: read only as far as its header says.
    let o = lanecast(&[
        "lookup",
        "/dev/zero",
        "--mu",
        "0",
        "--sigma",
        "0.5",
        "--d",
        "0.3",
    ]);
    refused(
        &o,
        "/dev/zero is not a valid table: not a lanecast table (bad magic",
    );
    // Text: at most MAX_TEXT_INPUT bytes (2 GiB of zeros, read in seconds).
    let o = lanecast(&[
        "advise",
        "--road",
        "/dev/zero",
        "--params",
        params.to_str().unwrap(),
        "--lane",
        "2",
        "--position",
        "1812",
        "--speed",
        "25",
        "--time",
        "100",
    ]);
    refused(&o, "/dev/zero holds more than 2 GiB of text");
    let o = lanecast(&[
        "advise",
        "--road",
        &road,
        "--params",
        "/dev/zero",
        "--lane",
        "2",
        "--position",
        "1812",
        "--speed",
        "25",
        "--time",
        "100",
    ]);
    refused(&o, "/dev/zero holds more than 2 GiB of text");
}

/// Campaign C6: intervals of one lane that overlap are refused, naming both.
#[test]
fn a_parameter_file_with_overlapping_intervals_is_refused() {
    use lanecast::advisor::traffic::TrafficParams;
    let head = "link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n";
    for (rows, want) in [
        (
            "2,1,0,900,30,0.8,0.6,100,\n2,1,450,1350,30,0.8,0.6,100,\n",
            "line 3: link 2 lane 1: interval 450..1350 s overlaps 0..900 s",
        ),
        (
            "2,1,450,1350,30,0.8,0.6,100,\n2,1,0,900,30,0.8,0.6,100,\n",
            "line 3: link 2 lane 1: interval 0..900 s overlaps 450..1350 s",
        ),
        (
            "2,1,0,900,30,0.8,0.6,100,\n2,1,0,900,30,0.8,0.6,100,\n",
            "line 3: link 2 lane 1 at 0 s is given twice",
        ),
    ] {
        let e = TrafficParams::from_csv(&format!("{head}{rows}")).unwrap_err();
        assert!(e.to_string().starts_with(want), "{e}");
    }
    // Touching intervals, in any order, and other lanes are fine.
    let p = TrafficParams::from_csv(&format!(
        "{head}2,1,900,1800,31,0.8,0.6,100,\n2,1,0,900,30,0.8,0.6,100,\n2,2,450,1350,30,0.8,0.6,100,\n"
    ))
    .unwrap();
    assert_eq!(p.at("2", 1, 899.0).unwrap().start, 0.0);
    assert_eq!(p.at("2", 1, 900.0).unwrap().start, 900.0);
    assert!(p.at("2", 1, 1800.0).is_none());
}
