//! The output policy end to end: no command replaces a device, a symbolic
//! link or one of its own inputs, impossible outputs are refused before any
//! work, a stale checkpoint is never silently dropped, and a usage error
//! with an unwritable stderr still exits cleanly. Each test is named for
//! the finding it pins.

mod common;
use common::scratch::Scratch;
use std::fs;
use std::path::Path;
use std::process::{Command, Output};

const GRID: &str = "mu=-1:0:0.5;sigma=0.5;d=0:1:0.5";
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn lanecast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lanecast"))
        .args(args)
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
    let o = Command::new(env!("CARGO_BIN_EXE_lanecast"))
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
    let o = Command::new(env!("CARGO_BIN_EXE_lanecast"))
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
