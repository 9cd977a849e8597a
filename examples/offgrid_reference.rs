//! Independent off-grid references for the interpolation tests: single
//! (μ, σ) cells generated exactly at random off-grid points, with a d axis
//! whose values fall between the shipped table's d values, each with its
//! own seed (never the table's 2021).
//!
//! ```sh
//! cargo run --release --example offgrid_reference -- tests/fixtures
//! ```
//!
//! writes (in about 17 minutes on the dev VM) `offgrid_pairs.csv`, one row
//! per cell: `pair,mu,sigma,d_start,d_step,d_count,paths,seed`, and
//! `offgrid_points.csv`: `pair,k,hits`, where `hits` of the pair's `paths`
//! paths had a largest gap ≥ d_k = d_start + k·d_step, so P = hits/paths
//! with the binomial standard error √(P(1−P)/paths). Rows where the reference is exactly 0 or 1 are kept
//! one in eight (they are many and say little). The points are drawn by a
//! fixed 64-bit LCG, so the file is reproduced bit for bit by the command
//! above; `tests/interp_accuracy.rs` regenerates two pairs and compares.

use lanecast::generator::{Control, Workload, cpu};
use lanecast::grid::{Axis, Grid};
use std::fmt::Write as _;

/// Paths per reference cell.
const PATHS: u64 = 4_000_000;
/// Number of (μ, σ) pairs.
const PAIRS: u32 = 200;
/// Seed of pair k: `SEED_BASE + k`.
const SEED_BASE: u64 = 20_261_216;
/// The d axis of each pair: `start + k·D_STEP` for k < D_COUNT.
const D_STEP: f64 = 0.0123;
const D_COUNT: u32 = 81;

/// The point generator: a 64-bit LCG (Knuth's MMIX constants).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / 9_007_199_254_740_992.0
    }
}

/// Distance of x from the nearest node of a grid with `step` from 0, in steps.
fn off_grid(x: f64, start: f64, step: f64) -> f64 {
    let t = (x - start) / step;
    (t - t.round()).abs()
}

/// A value in [lo, hi) at least a tenth of a step from the table's nodes.
fn draw_off_grid(rng: &mut Lcg, lo: f64, hi: f64, start: f64, step: f64) -> f64 {
    loop {
        let x = lo + (hi - lo) * rng.next();
        if off_grid(x, start, step) >= 0.1 {
            // Rounded to 6 decimals so the CSV holds the exact value.
            let r = (x * 1e6).round() / 1e6;
            if off_grid(r, start, step) >= 0.1 {
                return r;
            }
        }
    }
}

/// The reference pairs: (μ, σ, d start), weighted to small σ (where the
/// table is steepest): 40 % in [0.05, 0.3), 30 % in [0.3, 0.6), 30 % in
/// [0.6, 1.8).
fn pairs() -> Vec<(f64, f64, f64)> {
    let table = Grid::default_grid();
    let mut rng = Lcg(0x6c61_6e65_6361_7374); // "lanecast"
    (0..PAIRS)
        .map(|_| {
            let mu = draw_off_grid(&mut rng, -4.0, 1.8, table.mu.start, table.mu.step);
            let band = rng.next();
            let (lo, hi) = if band < 0.4 {
                (0.05, 0.3)
            } else if band < 0.7 {
                (0.3, 0.6)
            } else {
                (0.6, 1.8)
            };
            let sigma = draw_off_grid(&mut rng, lo, hi, table.sigma.start, table.sigma.step);
            let d0 = draw_off_grid(&mut rng, 0.0005, D_STEP, table.d.start, table.d.step);
            (mu, sigma, d0)
        })
        .collect()
}

/// The single-cell grid of one pair.
fn pair_grid(mu: f64, sigma: f64, d0: f64) -> Grid {
    Grid {
        mu: Axis {
            start: mu,
            step: 1.0,
            count: 1,
        },
        sigma: Axis {
            start: sigma,
            step: 1.0,
            count: 1,
        },
        d: Axis {
            start: d0,
            step: D_STEP,
            count: D_COUNT,
        },
    }
}

fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "tests/fixtures".to_string());
    let table = Grid::default_grid();
    let mut pairs_csv = String::from("pair,mu,sigma,d_start,d_step,d_count,paths,seed\n");
    let mut points_csv = String::from("pair,k,hits\n");
    let (mut kept, mut trivial) = (0usize, 0usize);
    for (k, (mu, sigma, d0)) in pairs().into_iter().enumerate() {
        let work = Workload {
            grid: pair_grid(mu, sigma, d0),
            seed: SEED_BASE + k as u64,
            paths: 0..PATHS,
        };
        let counts = cpu::generate(&work, 0, &Control::new()).expect("reference cell");
        writeln!(
            pairs_csv,
            "{k},{mu},{sigma},{d0},{D_STEP},{D_COUNT},{PATHS},{}",
            work.seed
        )
        .unwrap();
        for j in 0..D_COUNT {
            let d = work.grid.d.value(j);
            if off_grid(d, table.d.start, table.d.step) < 0.1 {
                continue;
            }
            let hits = counts.data[j as usize];
            if hits == 0 || u64::from(hits) == PATHS {
                trivial += 1;
                if trivial % 8 != 1 {
                    continue;
                }
            }
            kept += 1;
            writeln!(points_csv, "{k},{j},{hits}").unwrap();
        }
        eprintln!("pair {k}: mu {mu} sigma {sigma}");
    }
    for (name, text) in [
        ("offgrid_pairs.csv", pairs_csv),
        ("offgrid_points.csv", points_csv),
    ] {
        let out = format!("{dir}/{name}");
        let tmp = format!("{out}.tmp");
        std::fs::write(&tmp, text).expect("write the fixture");
        std::fs::rename(&tmp, &out).expect("rename the fixture");
    }
    eprintln!("wrote {dir}: {kept} points ({trivial} trivial points, one in eight kept)");
}
