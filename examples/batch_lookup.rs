//! Cost of `Interpolator::point` against `point_x4` and `points` (which
//! asks for the table's lines ahead), with and without the σ-major copy, on
//! 10⁶ points of the shipped table, and a check that every value has the
//! same bits (docs/BENCHMARKS.md, Python section).
//!
//! `cargo run --release --example batch_lookup -- [random|sorted|corner]`
//!
//! `random`: uniform over the table, in input order; `sorted`: the same
//! points sorted by (μ, σ) cell; `corner`: points in a 1 % corner, whose
//! nodes stay in L1/L2. Prints ns a point, the best of three passes each.

use lanecast::interp::{Interpolator, LANES, SigmaMajor};
use rand::{RngExt, SeedableRng};
use std::time::Instant;

fn main() {
    let order = std::env::args().nth(1).unwrap_or_else(|| "random".into());
    let Some(table) = lanecast::format::bundled_table() else {
        eprintln!("this build has no bundled table; build with the default features");
        std::process::exit(2);
    };
    let view = table.view();
    let n = 1_000_000usize;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x9e37_79b9_7f4a_7c15);
    let mut u = || rng.random::<f64>();
    let mut pts: Vec<[f64; 3]> = (0..n).map(|_| [u() * 8.0 - 6.0, u() * 2.0, u()]).collect();
    match order.as_str() {
        "random" => {}
        "sorted" => pts.sort_by_key(|p| (((p[0] + 6.0) * 40.0) as u32, (p[1] * 40.0) as u32)),
        "corner" => {
            for p in &mut pts {
                *p = [-1.0 + p[0] * 0.01, 1.0 + p[1] * 0.01, 0.5 + p[2] * 0.05];
            }
        }
        other => {
            eprintln!("unknown order {other:?}: use random, sorted or corner");
            std::process::exit(2);
        }
    }
    let copy = SigmaMajor::new(&view).expect("the shipped table is unorm16");
    let plain = Interpolator::new(&view);
    let by_sigma = Interpolator::new(&view).with_sigma_major(&copy, &view);
    let want: Vec<u64> = pts
        .iter()
        .map(|&[m, s, d]| plain.point(m, s, d).probability.to_bits())
        .collect();
    let best = |f: &mut dyn FnMut() -> Vec<f64>| {
        let mut t = f64::MAX;
        let mut out = Vec::new();
        for _ in 0..3 {
            let t0 = Instant::now();
            out = f();
            t = t.min(t0.elapsed().as_secs_f64());
        }
        (t / n as f64 * 1e9, out)
    };
    let x4 = |ip: &Interpolator<'_>| {
        let mut out = vec![0.0; n];
        for (q, o) in pts.chunks_exact(LANES).zip(out.chunks_exact_mut(LANES)) {
            let got = ip.point_x4(
                [q[0][0], q[1][0], q[2][0], q[3][0]],
                [q[0][1], q[1][1], q[2][1], q[3][1]],
                [q[0][2], q[1][2], q[2][2], q[3][2]],
            );
            for (o, g) in o.iter_mut().zip(got) {
                *o = g.probability;
            }
        }
        out
    };
    let (t_point, _) = best(&mut || {
        pts.iter()
            .map(|&[m, s, d]| plain.point(m, s, d).probability)
            .collect()
    });
    let (t_x4, a) = best(&mut || x4(&plain));
    let (t_sm, b) = best(&mut || x4(&by_sigma));
    let column = |k: usize| pts.iter().map(|p| p[k]).collect::<Vec<f64>>();
    let (m, s, d) = (column(0), column(1), column(2));
    let many = |ip: &Interpolator<'_>| {
        let mut got = vec![lanecast::interp::Lookup::default(); n];
        ip.points(&m, &s, &d, &mut got);
        got.iter().map(|g| g.probability).collect::<Vec<f64>>()
    };
    let (t_many, c) = best(&mut || many(&plain));
    let (t_many_sm, e) = best(&mut || many(&by_sigma));
    let differ = |v: &[f64]| {
        v.iter()
            .zip(&want)
            .filter(|(a, w)| a.to_bits() != **w)
            .count()
    };
    println!(
        "{order}: point {t_point:.1} ns, point_x4 {t_x4:.1} ns, point_x4 + sigma-major {t_sm:.1} ns, \
         points {t_many:.1} ns, points + sigma-major {t_many_sm:.1} ns a point; \
         values differing from point: {} {} {} {}",
        differ(&a),
        differ(&b),
        differ(&c),
        differ(&e)
    );
}
