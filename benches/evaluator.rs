//! Evaluator speed: a two-lane point query and a four-lane curve over 4 km
//! at 1 m, on the shipped table. `cargo bench --bench evaluator`.

use criterion::{Criterion, criterion_group, criterion_main};
use lanecast::format::Table;
use lanecast::model::{Evaluator, Lane};
use std::hint::black_box;

fn bench_evaluator(c: &mut Criterion) {
    let table = Table::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tables/default.lct"
    )))
    .expect("tables/default.lct");
    let view = table.view();
    let mut ev = Evaluator::new(&view);
    let lanes = [
        Lane::with_defaults(33.0, 1.15, 0.65),
        Lane::with_defaults(32.0, 1.1, 0.6),
        Lane::with_defaults(30.0, 1.0, 0.5),
    ];
    let mut d = 0.0;
    c.bench_function("two_lane_point", |b| {
        b.iter(|| {
            d = if d > 3000.0 { 0.0 } else { d + 7.3 };
            black_box(ev.two_lane(34.0, &lanes[0], black_box(d)).unwrap())
        })
    });
    c.bench_function("four_lane_curve_4km_1m", |b| {
        b.iter(|| black_box(ev.curve(34.0, black_box(&lanes), 4000.0, 1.0).unwrap()))
    });
}

criterion_group!(benches, bench_evaluator);
criterion_main!(benches);
