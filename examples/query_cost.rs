//! Runs N two-lane queries through the no_std code path (the free
//! `model::two_lane` over an `Interpolator` with ln d computed on the fly,
//! exactly what a `--no-default-features` build runs), for instruction
//! counting:
//!
//! ```sh
//! cargo build --release --example query_cost
//! valgrind --tool=callgrind target/release/examples/query_cost TABLE 0
//! valgrind --tool=callgrind target/release/examples/query_cost TABLE 10000
//! ```
//!
//! (instructions of the second run − the first) / 10000 = cost per query.
//! `tests/c/cost.c` runs the same queries through the C evaluator.

use lanecast::format::Table;
use lanecast::interp::{Interpolator, LnDComputed, LnDTable, Scheme};
use lanecast::model::{Lane, two_lane};

/// The query generator shared with tests/c/cost.c: a 64-bit LCG.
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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: query_cost TABLE N [computed|table] [cubic|trilinear]");
        std::process::exit(2);
    }
    let table = Table::load(std::path::Path::new(&args[1])).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let n: usize = args[2].parse().expect("N is a count");
    let view = table.view();
    let scheme = match args.get(4).map(String::as_str) {
        Some("trilinear") => Scheme::Trilinear,
        _ => Scheme::Cubic,
    };
    let mut rng = Lcg(2021);
    let mut sum = 0.0;
    let mut run = |p: &dyn Fn(f64, &Lane, f64) -> f64| {
        for _ in 0..n {
            let ego = 10.0 + 25.0 * rng.next();
            let lane = Lane::with_defaults(
                10.0 + 25.0 * rng.next(),
                0.5 + rng.next(),
                0.2 + 0.8 * rng.next(),
            );
            let d = 3000.0 * rng.next();
            sum += p(ego, &lane, d);
        }
    };
    if args.get(3).map(String::as_str) == Some("table") {
        let mut storage = vec![0.0; view.grid().d.count as usize];
        let interp = Interpolator::with_ln_d(
            &view,
            LnDTable::fill(&view.grid().d, &mut storage[..]).expect("storage fits"),
        )
        .with_scheme(scheme);
        run(&|e, l, d| two_lane(&interp, e, l, d).map_or(-1.0, |x| x.probability));
    } else {
        let interp =
            Interpolator::with_ln_d(&view, LnDComputed::new(&view.grid().d)).with_scheme(scheme);
        run(&|e, l, d| two_lane(&interp, e, l, d).map_or(-1.0, |x| x.probability));
    }
    println!("{n} queries, sum {sum:.12}");
}
