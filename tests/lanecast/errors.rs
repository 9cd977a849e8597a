//! Typed errors with their causes as `source()` (issue 15, item 4): every
//! library error keeps its cause as a source and does not repeat it, the
//! CLI prints each cause exactly once, the library returns no `String`
//! errors and its messages name no command-line flags.

use crate::common::chain::assert_no_repeats;
use lanecast::error::Chain;
use std::error::Error;
use std::process::Command;

#[test]
fn a_missing_table_has_the_io_error_as_its_source() {
    let e = lanecast::format::Table::load(std::path::Path::new("/no/such/dir/t.lct")).unwrap_err();
    let io = e
        .source()
        .and_then(|s| s.downcast_ref::<std::io::Error>())
        .expect("the io::Error is the source");
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    assert_eq!(e.to_string(), "cannot read table /no/such/dir/t.lct");
    assert_no_repeats(&e);
}

#[test]
fn a_damaged_table_has_the_format_error_as_its_source() {
    let dir = crate::common::scratch::Scratch::new("errors");
    let p = dir.join("bad.lct");
    std::fs::write(&p, b"LANECAST but not a table").unwrap();
    let e = lanecast::format::Table::load(&p).unwrap_err();
    let f = e
        .source()
        .and_then(|s| s.downcast_ref::<lanecast::format::FormatError>())
        .expect("the FormatError is the source");
    let text = Chain(&e).to_string();
    assert_eq!(text, format!("{} is not a valid table: {f}", p.display()));
    assert_no_repeats(&e);
}

#[test]
fn a_road_that_is_not_json_keeps_serde_s_line_and_column() {
    let e = lanecast::advisor::road::Road::from_json("{\"links\": [}").unwrap_err();
    assert!(e.source().is_some());
    let text = Chain(&e).to_string();
    assert!(text.contains("line 1 column"), "{text}");
    assert_no_repeats(&e);
}

#[test]
fn a_gpu_failure_is_the_source_of_the_generation_error() {
    let e = lanecast::generator::GenerateError::Backend {
        backend: "gpu",
        source: Box::new(std::io::Error::other("device lost")),
    };
    assert_eq!(Chain(&e).to_string(), "the gpu backend failed: device lost");
    assert_no_repeats(&e);
}

/// Library messages do not name the CLI's flags: a program using the
/// library has none. (The CLI adds them.)
#[test]
fn library_messages_name_no_command_line_flags() {
    use lanecast::merge::MergeError;
    let msgs = [
        MergeError::NotCounts("a.lct".into()).to_string(),
        MergeError::Gap {
            before: "a".into(),
            after: "b".into(),
            from: 10,
            to: 20,
        }
        .to_string(),
    ];
    for m in &msgs {
        assert!(!m.contains("--"), "{m}");
    }
    // The export's budget advice names the spec's fields by default.
    let table = crate::common::table();
    let spec = lanecast::export::ExportSpec {
        mu_range: (-2.0, 0.0),
        sigma_range: (0.2, 0.6),
        mu_step: None,
        sigma_step: None,
        d_step: 0.01,
        encoding: lanecast::format::Encoding::Unorm16,
        scheme: lanecast::interp::Scheme::Cubic,
        mu_margin: None,
    };
    let e = lanecast::export::check_budget(
        &table.view(),
        &spec,
        lanecast::export::OutputFormat::Lct,
        100,
        1000,
    )
    .unwrap_err()
    .to_string();
    assert!(!e.contains("--"), "{e}");
    assert!(e.contains("over budget 1000"), "{e}");
}

/// No library function returns `Result<_, String>` (the CLI may).
#[test]
fn the_library_returns_no_string_errors() {
    fn walk(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n != "cli") {
                    walk(&p, out);
                }
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &mut files,
    );
    assert!(files.len() > 20);
    let mut found = Vec::new();
    for f in files {
        if f.ends_with("main.rs") {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let flat: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
        let mut at = 0;
        while let Some(i) = flat[at..].find("Result<") {
            let s = &flat[at + i..];
            let end = s.find('{').or_else(|| s.find(';')).unwrap_or(s.len());
            if s[..end].contains(", String>") {
                found.push(format!("{}: {}", f.display(), &s[..end.min(80)]));
            }
            at += i + 7;
        }
    }
    assert!(found.is_empty(), "{found:#?}");
}

/// The CLI prints the whole chain, each cause once.
#[test]
fn the_cli_prints_each_cause_once() {
    let o = Command::new(env!("CARGO_BIN_EXE_lanecast"))
        .args([
            "lookup",
            "/no/such/dir/t.lct",
            "--mu",
            "0",
            "--sigma",
            "0.5",
            "--d",
            "0.5",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cannot read table /no/such/dir/t.lct: No such file or directory"),
        "{err}"
    );
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
}
