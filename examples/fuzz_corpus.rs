//! Writes the seed corpus of the table-reader fuzz target: small valid
//! tables in every encoding and hand-broken copies of them.
//!
//! `cargo run --example fuzz_corpus -- fuzz/corpus/table_reader`

use lanecast::format::{Encoding, Table};
use lanecast::generator::{Control, Workload, cpu};
use lanecast::grid::Grid;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "fuzz/corpus/table_reader".into()),
    );
    std::fs::create_dir_all(&dir)?;
    let grid = Grid::parse_spec("mu=-1:0:0.5;sigma=0:0.5:0.5;d=0:1:0.25")?;
    let counts = cpu::generate(
        &Workload {
            grid,
            seed: 1,
            paths: 0..200,
        },
        1,
        &Control::new(),
    )?;
    let encodings = [
        Encoding::F32,
        Encoding::F16,
        Encoding::Unorm16,
        Encoding::Counts,
    ];
    for enc in encodings {
        let t = Table::from_counts(&counts, 200, enc, "{\"corpus\":true}")?;
        let b = t.bytes().to_vec();
        std::fs::write(dir.join(format!("valid-{}.lct", enc.name())), &b)?;
        // Truncated, flipped header byte, flipped payload byte, trailing byte.
        std::fs::write(
            dir.join(format!("truncated-{}.lct", enc.name())),
            &b[..b.len() - 3],
        )?;
        let mut h = b.clone();
        h[70] ^= 1;
        std::fs::write(dir.join(format!("header-flip-{}.lct", enc.name())), &h)?;
        let mut p = b.clone();
        let n = p.len();
        p[n - 1] ^= 0x80;
        std::fs::write(dir.join(format!("payload-flip-{}.lct", enc.name())), &p)?;
        let mut long = b.clone();
        long.push(0);
        std::fs::write(dir.join(format!("trailing-{}.lct", enc.name())), &long)?;
    }
    let partial = cpu::generate(
        &Workload {
            grid,
            seed: 1,
            paths: 50..120,
        },
        1,
        &Control::new(),
    )?;
    let t = Table::from_counts(&partial, 200, Encoding::Counts, "{}")?;
    std::fs::write(dir.join("valid-partial-counts.lct"), t.bytes())?;
    std::fs::write(dir.join("header-only.lct"), &t.bytes()[..168])?;
    std::fs::write(dir.join("magic-only.lct"), b"LANECAST")?;
    println!("wrote the corpus to {}", dir.display());
    Ok(())
}
