//! tables/default.lct: what it claims to be, made by the tool itself, and
//! reproducible bit for bit from the seed and path count in its header.

use lanecast::format::{Encoding, Table, unorm16};
use lanecast::generator::{Control, Workload, cpu};
use lanecast::grid::Grid;
use lanecast::provenance::Provenance;

fn shipped() -> Table {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tables/default.lct");
    Table::load(std::path::Path::new(path)).expect("tables/default.lct loads")
}

#[test]
fn shipped_table_is_the_documented_default() {
    let t = shipped();
    let v = t.view();
    let h = v.header();
    assert_eq!(h.grid, Grid::default_grid());
    assert!(h.is_complete());
    assert_eq!(h.encoding, Encoding::Unorm16);
    // Standard error <= 5e-4 everywhere needs at least 10^6 paths.
    assert!(
        h.samples_per_cell >= 1_000_000,
        "{} paths",
        h.samples_per_cell
    );
    assert!(0.5 / (h.samples_per_cell as f64).sqrt() <= 5e-4);
    v.check_monotone().unwrap();
    let p = Provenance::from_json(v.provenance()).expect("lanecast provenance");
    assert_eq!(p.seed, h.seed);
    assert_eq!(p.samples_per_cell, h.samples_per_cell);
    assert_eq!(p.grid, h.grid);
    let cmd = p.command_line.join(" ");
    assert!(
        cmd.contains("generate") && cmd.contains("--grid default"),
        "made by: {cmd}"
    );
    assert!(
        cmd.contains(&format!("--samples {}", h.samples_per_cell)),
        "made by: {cmd}"
    );
}

/// Cells recomputed alone, with the recorded seed and path count, give the
/// very same unorm16 values: cheap cells at large μ and one at μ = −6.
#[test]
fn shipped_cells_recompute_bit_identically() {
    let t = shipped();
    let v = t.view();
    let h = v.header();
    let g = h.grid;
    for (mu, sigma) in [
        (2.0, 0.0),
        (1.5, 1.0),
        (0.5, 0.35),
        (-1.0, 2.0),
        (-6.0, 2.0),
    ] {
        let (im, is) = (g.mu.index_of(mu).unwrap(), g.sigma.index_of(sigma).unwrap());
        let grid = Grid::parse_spec(&format!(
            "mu={};sigma={};d=0:1:{}",
            g.mu.value(im),
            g.sigma.value(is),
            g.d.step
        ))
        .unwrap();
        assert_eq!(grid.d, g.d);
        let work = Workload {
            grid,
            seed: h.seed,
            paths: 0..h.samples_per_cell,
        };
        let c = cpu::generate(&work, 0, &Control::new()).unwrap();
        for j in 0..g.d.count {
            let want =
                lanecast::format::decode_unorm16(unorm16(c.data[j as usize], h.samples_per_cell));
            assert_eq!(
                v.get(im, is, j),
                want,
                "mu {mu}, sigma {sigma}, d index {j}"
            );
        }
    }
}
