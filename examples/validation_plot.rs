//! Draws docs/validation.png: the model curves of the model paper's
//! validation set against the direct simulation of tests/lanecast/common.
//!
//! `cargo run --release --example validation_plot -- docs/validation.png`

#[path = "../tests/lanecast/common/mod.rs"]
mod common;

use lanecast::format::Table;
use lanecast::model::{Evaluator, Lane};
use plotters::prelude::*;
use rand::SeedableRng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The bundled font, as the CLI's plots use it (no system font libraries).
    plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        include_bytes!("../assets/fonts/DejaVuSans.ttf"),
    )
    .map_err(|_| "the bundled font did not load")?;
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "docs/validation.png".into());
    let table = Table::load(std::path::Path::new("tables/default.lct"))?;
    let view = table.view();
    let mut ev = Evaluator::new(&view);
    let speeds = [34.0, 33.0, 32.0];
    let root = BitMapBackend::new(&out, (1000, 620)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Model (lines) against direct simulation (points), v = (34, 33, 32) m/s",
            ("sans-serif", 20),
        )
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..3200.0, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("distance d (m)")
        .y_desc("P(success)")
        .draw()?;
    let mut series = 0;
    for t in [0.0, 3.0] {
        let lanes: Vec<Lane> = (0..2)
            .map(|i| Lane {
                speed: speeds[i + 1],
                mu_t: [1.15, 1.1][i],
                sigma: [0.65, 0.6][i],
                critical_gap: 7.0 + 2.0 * speeds[i + 1],
                lane_change_time: t,
            })
            .collect();
        let curve = ev.curve(34.0, &lanes, 3200.0, 1.0)?;
        let sims: Vec<common::SimLane> = lanes
            .iter()
            .map(|l| common::SimLane {
                speed: l.speed,
                mu_t: l.mu_t,
                sigma: l.sigma,
                gap: l.critical_gap,
                t,
            })
            .collect();
        for n in 1..=2 {
            let color = Palette99::pick(series).to_rgba();
            series += 1;
            chart
                .draw_series(LineSeries::new(
                    curve.by_lanes[n - 1]
                        .iter()
                        .enumerate()
                        .map(|(k, &p)| (k as f64, p)),
                    color.stroke_width(2),
                ))?
                .label(format!("{} lanes, t = {t} s", n + 1))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1000 + series as u64);
            let runs = 200_000;
            let mut done: Vec<f64> = (0..runs)
                .map(|_| common::simulate_lane_changes(&mut rng, 34.0, &sims[..n], 3200.0))
                .collect();
            done.sort_by(f64::total_cmp);
            chart.draw_series((0..=3200).step_by(200).map(|d| {
                let p = done.partition_point(|&x| x <= d as f64) as f64 / runs as f64;
                Circle::new((d as f64, p), 4, color.filled())
            }))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    root.present()?;
    println!("wrote {out}");
    Ok(())
}
