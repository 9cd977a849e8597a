//! An installed `lanecast` works anywhere: the default table is built in
//! (feature `bundled-table`), plots need no system font libraries (feature
//! `fonts` draws with a bundled font), and the binary links only the C
//! runtime.

use std::process::Command;

#[cfg(feature = "bundled-table")]
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

#[cfg(feature = "bundled-table")]
#[test]
fn prob_runs_from_any_folder_with_the_bundled_table() {
    let args = [
        "prob",
        "--distance",
        "1200",
        "--ego-speed",
        "34",
        "--lane",
        "33,1.15,0.65",
        "--lane",
        "32,1.1,0.6",
    ];
    let elsewhere = Command::new(env!("CARGO_BIN_EXE_lanecast"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap();
    assert!(
        elsewhere.status.success(),
        "{}",
        String::from_utf8_lossy(&elsewhere.stderr)
    );
    let explicit = Command::new(env!("CARGO_BIN_EXE_lanecast"))
        .args(args)
        .args(["--table", &format!("{ROOT}/tables/default.lct")])
        .output()
        .unwrap();
    assert!(explicit.status.success());
    assert_eq!(
        elsewhere.stdout, explicit.stdout,
        "the bundled table is the shipped one"
    );
}

#[cfg(feature = "bundled-table")]
#[test]
fn the_bundled_table_is_the_shipped_file_byte_for_byte() {
    let bundled = lanecast::format::bundled_table().expect("bundled table");
    let file = std::fs::read(format!("{ROOT}/tables/default.lct")).unwrap();
    assert!(bundled.bytes() == file.as_slice());
}

#[cfg(target_os = "linux")]
#[test]
fn the_binary_links_only_the_c_runtime() {
    let Ok(o) = Command::new("ldd")
        .arg(env!("CARGO_BIN_EXE_lanecast"))
        .output()
    else {
        eprintln!("no ldd here: skipped");
        return;
    };
    let text = String::from_utf8_lossy(&o.stdout);
    let allowed = [
        "linux-vdso",
        "libc.so",
        "libm.so",
        "libgcc_s.so",
        "libdl.so",
        "libpthread.so",
        "librt.so",
        "ld-linux",
    ];
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        assert!(
            allowed
                .iter()
                .any(|a| line.starts_with(a) || line.contains(&format!("/{a}"))),
            "lanecast links {line}"
        );
    }
}
