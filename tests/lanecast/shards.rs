//! Shards over path ranges merge into exactly the one-run table; bad sets of
//! shards are refused; a run killed with SIGKILL resumes to the same table.

use crate::common::scratch::Scratch;
use lanecast::format::{Encoding, Table};
use lanecast::generator::{Control, Workload, cpu};
use lanecast::grid::Grid;
use lanecast::merge::{MergeError, merge};
use std::path::Path;

const SPEC: &str = "mu=-4:1:0.5;sigma=0:1.5:0.25;d=0:1:0.05";

fn part(spec: &str, seed: u64, samples: u64, paths: std::ops::Range<u64>) -> Table {
    let work = Workload {
        grid: Grid::parse_spec(spec).unwrap(),
        seed,
        paths,
    };
    let c = cpu::generate(&work, 2, &Control::new()).unwrap();
    Table::from_counts(&c, samples, Encoding::Counts, "{}").unwrap()
}

fn named(parts: &[(&str, &Table)]) -> Vec<(String, lanecast::format::TableView<'static>)> {
    // Leak the tables' bytes for 'static views: tests only.
    parts
        .iter()
        .map(|(n, t)| {
            let bytes: &'static [u8] = Box::leak(t.bytes().to_vec().into_boxed_slice());
            (
                n.to_string(),
                lanecast::format::TableView::parse(bytes).unwrap(),
            )
        })
        .collect()
}

#[test]
fn three_shards_merge_to_the_one_run_table() {
    let n = 9000;
    let whole = part(SPEC, 5, n, 0..n);
    let a = part(SPEC, 5, n, 0..n / 3);
    let b = part(SPEC, 5, n, n / 3..2 * n / 3);
    let c = part(SPEC, 5, n, 2 * n / 3..n);
    let (merged, samples) = merge(&named(&[("c", &c), ("a", &a), ("b", &b)])).unwrap();
    assert_eq!(samples, n);
    assert_eq!(merged, whole.view().counts().unwrap());
    let t1 = Table::from_counts(&merged, n, Encoding::Unorm16, "{}").unwrap();
    let t2 =
        Table::from_counts(&whole.view().counts().unwrap(), n, Encoding::Unorm16, "{}").unwrap();
    assert_eq!(t1.bytes(), t2.bytes());
}

#[test]
fn bad_shard_sets_are_refused_with_the_file_named() {
    let n = 3000;
    let a = part(SPEC, 5, n, 0..1000);
    let b = part(SPEC, 5, n, 1000..2000);
    let c = part(SPEC, 5, n, 2000..3000);
    let overlap = part(SPEC, 5, n, 1500..2500);
    let other_seed = part(SPEC, 6, n, 1000..2000);
    let other_grid = part("mu=-4:1:0.5;sigma=0:1.5:0.25;d=0:1:0.1", 5, n, 1000..2000);
    let other_samples = part(SPEC, 5, 4000, 1000..2000);
    let complete =
        Table::from_counts(&a.view().counts().unwrap(), 1000, Encoding::Unorm16, "{}").unwrap();
    assert!(matches!(
        merge(&named(&[("a", &a), ("x", &overlap), ("b", &b)])),
        Err(MergeError::Overlap { .. })
    ));
    match merge(&named(&[("a", &a), ("c", &c)])) {
        Err(MergeError::Gap {
            before,
            after,
            from: 1000,
            to: 2000,
        }) => assert_eq!((before.as_str(), after.as_str()), ("a", "c")),
        other => panic!("{other:?}"),
    }
    for (bad, what) in [
        (&other_seed, "seed"),
        (&other_grid, "grid"),
        (&other_samples, "number of samples per cell"),
    ] {
        match merge(&named(&[("a", &a), ("bad", bad)])) {
            Err(MergeError::Mismatch { file, what: w, .. }) => {
                assert_eq!((file.as_str(), w), ("bad", what))
            }
            other => panic!("{other:?}"),
        }
    }
    assert!(
        matches!(merge(&named(&[("a", &complete)])), Err(MergeError::NotCounts(f)) if f == "a")
    );
    assert!(matches!(merge(&[]), Err(MergeError::Empty)));
    // A contiguous subset is a valid partial result.
    let (partial, _) = merge(&named(&[("b", &b), ("a", &a)])).unwrap();
    assert_eq!(partial.paths, 0..2000);
}

fn payload(path: &Path) -> Vec<u8> {
    let t = Table::load(path).unwrap();
    t.view().payload().to_vec()
}

fn tmpdir(name: &str) -> Scratch {
    Scratch::new(name)
}

#[test]
fn cli_shards_and_merge_match_one_run() {
    let dir = tmpdir("cli-shards");
    let out = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let generate = |extra: &[&str], o: &str| {
        let s = crate::common::cli::command::<&str>(&[])
            .args([
                "generate",
                "--grid",
                SPEC,
                "--samples",
                "6000",
                "--seed",
                "3",
                "-q",
                "-o",
                o,
            ])
            .args(extra)
            .status()
            .unwrap();
        assert!(s.success());
    };
    generate(&[], &out("one.lct"));
    generate(&["--paths", "0..2500"], &out("s0.lct"));
    generate(&["--paths", "2500..6000"], &out("s1.lct"));
    let o = crate::common::cli::command::<&str>(&[])
        .args([
            "merge",
            &out("s1.lct"),
            &out("s0.lct"),
            "-o",
            &out("merged.lct"),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        payload(&dir.join("merged.lct")),
        payload(&dir.join("one.lct"))
    );
    // A shard with a non-count encoding is refused, and so is a gap.
    let o = crate::common::cli::command::<&str>(&[])
        .args([
            "generate",
            "--grid",
            SPEC,
            "--samples",
            "6000",
            "--paths",
            "0..10",
            "--encoding",
            "f16",
            "-o",
            &out("x.lct"),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = crate::common::cli::command::<&str>(&[])
        .args([
            "merge",
            &out("s1.lct"),
            &out("one.lct"),
            "-o",
            &out("x.lct"),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("one.lct"));
}

#[cfg(unix)]
#[test]
fn sigkill_after_a_checkpoint_then_resume_gives_the_same_table() {
    let dir = tmpdir("resume");
    let spec = "mu=-6:2:0.1;sigma=0:2:0.1;d=0:1:0.01";
    // Long enough (several seconds with the SIMD walk on two cores) for a
    // checkpoint after 1 s; 65,536 paths finished before one on an idle VM.
    const SAMPLES: u64 = 1 << 20;
    let samples = SAMPLES.to_string();
    let args = |o: &Path, every: &str| {
        vec![
            "generate".to_string(),
            "--grid".into(),
            spec.into(),
            "--samples".into(),
            samples.clone(),
            "--seed".into(),
            "8".into(),
            "--checkpoint-every".into(),
            every.into(),
            "-q".into(),
            "-o".into(),
            o.to_str().unwrap().into(),
        ]
    };
    let target = dir.join("resumed.lct");
    let checkpoint = dir.join("resumed.lct.checkpoint");
    let mut child = crate::common::cli::command::<&str>(&[])
        .args(args(&target, "1"))
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !checkpoint.exists() {
        assert!(started.elapsed().as_secs() < 60, "no checkpoint appeared");
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before a checkpoint; make the run longer"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(!target.exists(), "a killed run must not leave a table");
    let partial = Table::load(&checkpoint).unwrap();
    assert!(partial.header().path_end < SAMPLES);
    let mut resumed = args(&target, "1");
    resumed.push("--resume".into());
    let o = crate::common::cli::command::<&str>(&[])
        .args(&resumed)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !checkpoint.exists(),
        "the checkpoint is removed once the table is written"
    );
    let straight = dir.join("straight.lct");
    assert!(
        crate::common::cli::command::<&str>(&[])
            .args(args(&straight, "0"))
            .status()
            .unwrap()
            .success()
    );
    assert_eq!(payload(&target), payload(&straight));
    let (h1, h2) = (
        Table::load(&target).unwrap(),
        Table::load(&straight).unwrap(),
    );
    assert_eq!(h1.header().grid, h2.header().grid);
    assert_eq!(
        (h1.header().seed, h1.header().samples_per_cell),
        (h2.header().seed, h2.header().samples_per_cell)
    );
    // Resuming without a checkpoint is a clear error.
    let o = crate::common::cli::command::<&str>(&[])
        .args(&resumed)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot resume"));
}
