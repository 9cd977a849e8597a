//! Lookup and evaluator speed on the shipped table, in both interpolation
//! schemes: a point lookup (`Interpolator::point` at 4096 random (μ, σ, d)
//! spread over the whole table, so most reads miss the cache), a two-lane
//! point query and a four-lane curve over 4 km at 1 m; and the cubic point
//! lookup four at a time (`Interpolator::point_x4`) on the same points
//! and on the same points sorted by (μ, σ) cell, as the Python batch path
//! visits them (time per call of four points).
//! `cargo bench --bench evaluator`.

use criterion::{Criterion, criterion_group, criterion_main};
use lanecast::format::Table;
use lanecast::interp::{Interpolator, Scheme};
use lanecast::model::{Evaluator, Lane};
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn bench_evaluator(c: &mut Criterion) {
    let table = Table::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tables/default.lct"
    )))
    .expect("tables/default.lct");
    let view = table.view();
    let lanes = [
        Lane::with_defaults(33.0, 1.15, 0.65),
        Lane::with_defaults(32.0, 1.1, 0.6),
        Lane::with_defaults(30.0, 1.0, 0.5),
    ];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x9e37_79b9_7f4a_7c15);
    let mut u = || rng.random::<f64>();
    let points: Vec<[f64; 3]> = (0..4096)
        .map(|_| [-5.0 + 6.5 * u(), 1.8 * u() * u() + 0.05, u()])
        .collect();
    for scheme in [Scheme::Cubic, Scheme::Trilinear] {
        let name = scheme.name();
        let it = Interpolator::new(&view).with_scheme(scheme);
        let mut k = 0;
        c.bench_function(&format!("point_lookup_{name}"), |b| {
            b.iter(|| {
                k = (k + 1) & 4095;
                let [mu, sigma, d] = points[k];
                black_box(it.point(black_box(mu), black_box(sigma), black_box(d)))
            })
        });
        if scheme == Scheme::Cubic {
            let mut sorted = points.clone();
            sorted.sort_by_key(|p| ((p[0] + 6.0) * 40.0) as u32 * 100 + (p[1] * 40.0) as u32);
            for (order, pts) in [("random", &points), ("sorted", &sorted)] {
                let mut k = 0;
                c.bench_function(&format!("point_lookup_x4_{name}_{order}"), |b| {
                    b.iter(|| {
                        k = (k + 4) & 4095;
                        let q = &pts[k..k + 4];
                        black_box(it.point_x4(
                            black_box([q[0][0], q[1][0], q[2][0], q[3][0]]),
                            black_box([q[0][1], q[1][1], q[2][1], q[3][1]]),
                            black_box([q[0][2], q[1][2], q[2][2], q[3][2]]),
                        ))
                    })
                });
            }
        }
        let mut ev = Evaluator::new(&view).with_scheme(scheme);
        let mut d = 0.0;
        c.bench_function(&format!("two_lane_point_{name}"), |b| {
            b.iter(|| {
                d = if d > 3000.0 { 0.0 } else { d + 7.3 };
                black_box(ev.two_lane(34.0, &lanes[0], black_box(d)).unwrap())
            })
        });
        c.bench_function(&format!("four_lane_curve_4km_1m_{name}"), |b| {
            b.iter(|| black_box(ev.curve(34.0, black_box(&lanes), 4000.0, 1.0).unwrap()))
        });
    }
}

criterion_group!(benches, bench_evaluator);
criterion_main!(benches);
