//! Same seed ⇒ same counts, whatever the thread count, the path split, or
//! the cells asked for.

use lanecast::generator::{Control, Counts, Workload, cpu};
use lanecast::grid::Grid;

const SPEC: &str = "mu=-6:2:0.5;sigma=0:2:0.25;d=0:1:0.05";

fn run(spec: &str, paths: std::ops::Range<u64>, threads: usize) -> Counts {
    let work = Workload {
        grid: Grid::parse_spec(spec).unwrap(),
        seed: 77,
        paths,
    };
    cpu::generate(&work, threads, &Control::new()).unwrap()
}

#[test]
fn thread_count_does_not_change_a_bit() {
    let one = run(SPEC, 0..3000, 1);
    let two = run(SPEC, 0..3000, 2);
    let five = run(SPEC, 0..3000, 5);
    assert_eq!(one.data, two.data);
    assert_eq!(one.data, five.data);
}

#[test]
fn path_ranges_add_up_exactly() {
    let whole = run(SPEC, 0..3000, 2);
    let a = run(SPEC, 0..1000, 1);
    let b = run(SPEC, 1000..2345, 2);
    let c = run(SPEC, 2345..3000, 1);
    let sum: Vec<u32> = (0..whole.data.len())
        .map(|i| a.data[i] + b.data[i] + c.data[i])
        .collect();
    assert_eq!(whole.data, sum);
}

#[test]
fn a_single_cell_recomputes_identically() {
    let whole = run(SPEC, 0..3000, 2);
    let g = whole.grid;
    for (i_mu, i_sigma) in [(0u32, 0u32), (0, 8), (7, 3), (16, 0), (16, 8), (11, 5)] {
        let mu = g.mu.value(i_mu);
        let sigma = g.sigma.value(i_sigma);
        let cell = run(&format!("mu={mu};sigma={sigma};d=0:1:0.05"), 0..3000, 1);
        let row: Vec<u32> = (0..g.d.count)
            .map(|j| whole.data[g.index(i_mu, i_sigma, j)])
            .collect();
        assert_eq!(cell.data, row, "cell mu {mu}, sigma {sigma}");
    }
}

#[test]
fn a_different_seed_gives_different_counts() {
    let work = Workload {
        grid: Grid::parse_spec(SPEC).unwrap(),
        seed: 78,
        paths: 0..3000,
    };
    let other = cpu::generate(&work, 2, &Control::new()).unwrap();
    assert_ne!(other.data, run(SPEC, 0..3000, 2).data);
}

#[test]
fn cancel_stops_with_an_error() {
    let work = Workload {
        grid: Grid::default_grid(),
        seed: 1,
        paths: 0..1_000_000,
    };
    let control = Control::new();
    control.cancel();
    assert!(matches!(
        cpu::generate(&work, 2, &control),
        Err(lanecast::generator::GenerateError::Cancelled)
    ));
}

#[test]
fn counts_are_monotone_and_start_at_all_paths() {
    let c = run(SPEC, 0..3000, 2);
    let g = c.grid;
    for i in 0..g.mu.count {
        for s in 0..g.sigma.count {
            assert_eq!(c.data[g.index(i, s, 0)], 3000, "P(d = 0) must be 1");
            for j in 1..g.d.count {
                assert!(c.data[g.index(i, s, j)] <= c.data[g.index(i, s, j - 1)]);
            }
        }
    }
    // Large mu: windows are mostly empty, so P(d = 1) is high; tiny mu: 0.
    assert!(c.probability(g.mu.count - 1, 4, g.d.count - 1) > 0.5);
    assert_eq!(c.probability(0, 0, g.d.count - 1), 0.0);
}
