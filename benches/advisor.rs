//! Advisor decisions per second on the I-81 road. `cargo bench --bench advisor`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lanecast::advisor::road::Road;
use lanecast::advisor::traffic::{LaneTraffic, TrafficParams};
use lanecast::advisor::{Advisor, AdvisorConfig, Vehicle};
use lanecast::format::Table;
use std::hint::black_box;

fn bench_advisor(c: &mut Criterion) {
    let table = Table::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tables/default.lct"
    )))
    .expect("tables/default.lct");
    let view = table.view();
    let road = Road::from_json(include_str!("../examples/i81.json")).unwrap();
    let mut params = TrafficParams::default();
    for link in ["1", "2", "3", "4", "5"] {
        for lane in 0..4 {
            for k in 0..10 {
                params.push(LaneTraffic {
                    link: link.into(),
                    lane,
                    start: 900.0 * k as f64,
                    end: 900.0 * (k + 1) as f64,
                    fit: Some((25.0 + lane as f64, 1.0, 0.6)),
                    count: 400,
                });
            }
        }
    }
    let drop = road.drops[0].position;
    let mut adv = Advisor::new(&view, road, params, AdvisorConfig::default());
    let mut group = c.benchmark_group("advisor");
    group.throughput(Throughput::Elements(1));
    let mut k = 0u32;
    group.bench_function("decision_one_lane_change", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let x = drop - 50.0 - f64::from(k % 1500);
            let v = Vehicle {
                lane: 3,
                position: x,
                speed: 30.0 + f64::from(k % 7),
                time: f64::from(k % 9000),
            };
            black_box(adv.advise(black_box(&v), None).unwrap())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_advisor);
criterion_main!(benches);
