//! Time-space plots of the case study, like the lane-drop paper's Figures 4–6:
//! one PNG per case and lane; rows are the smart cars' lane departures
//! (ln(K·d_l/(q_p·r) + 1), K = 10⁴, q_p in veh/s; lanes that end only),
//! density (veh/mi) and speed (mph) of all vehicles; columns the baseline
//! and the thresholds p_l of the recorded runs.

use anyhow::anyhow;
use lanecast_case_study::report::Report;
use lanecast_case_study::sweep::{CASE_A, CASE_B, RunRecord};
use lanecast_case_study::timespace::{CELL_FT, LaneGrid, PERIOD_S};
use plotters::prelude::*;
use std::path::Path;

/// The paper's scaling factor K.
const K: f64 = 10_000.0;
/// Colour scale ends: density (veh/mi), speed (mph).
const DENSITY_MAX: f64 = 200.0;
const SPEED_MAX: f64 = 80.0;
/// Thresholds shown, as in the paper (those recorded).
const SHOWN: [f64; 3] = [0.99, 0.9, 0.75];

/// What a row shows.
#[derive(Clone, Copy)]
enum Row {
    Departures,
    Density,
    Speed,
}

/// Blue (0) → red (1).
fn colour(x: f64) -> RGBColor {
    let x = x.clamp(0.0, 1.0);
    let (r, g, b) = if x < 0.5 {
        let t = x / 0.5;
        (t, t, 1.0)
    } else {
        let t = (x - 0.5) / 0.5;
        (1.0, 1.0 - t, 1.0 - t)
    };
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// Writes every case's plots into `out`; returns the file names.
pub fn plot_all(rep: &Report, out: &Path) -> anyhow::Result<Vec<String>> {
    let mut files = Vec::new();
    for (tag, case) in [("a", CASE_A), ("b", CASE_B)] {
        let mut cols: Vec<&RunRecord> = rep
            .time_space
            .iter()
            .filter(|r| (r.spec.peak_flow, r.spec.smart) == case)
            .filter(|r| r.spec.threshold.is_none_or(|p| SHOWN.contains(&p)))
            .collect();
        if cols.is_empty() {
            continue;
        }
        // Baseline first, then p_l descending; one seed (the first recorded).
        let seed = cols.iter().map(|r| r.spec.seed).min().unwrap_or(0);
        cols.retain(|r| r.spec.seed == seed);
        cols.sort_by(|a, b| {
            let key = |r: &RunRecord| r.spec.threshold.map_or(f64::INFINITY, |p| p);
            key(b).total_cmp(&key(a))
        });
        for lane in [3u32, 2, 1] {
            if cols.iter().any(|r| lane_grid(r, lane).is_none()) {
                continue;
            }
            let rows: Vec<Row> = if lane >= 2 {
                vec![Row::Departures, Row::Density, Row::Speed]
            } else {
                vec![Row::Density, Row::Speed]
            };
            let name = format!("timespace_case_{tag}_lane{}.png", lane + 1);
            let path = out.join(&name);
            lanecast::cli::register_fonts();
            let size = (360 * cols.len() as u32 + 40, 300 * rows.len() as u32 + 60);
            lanecast::cli::write_plot(
                &path,
                size,
                false,
                |area| draw(area, &cols, lane, &rows, case),
                |area| draw(area, &cols, lane, &rows, case),
            )?;
            files.push(name);
        }
    }
    Ok(files)
}

fn lane_grid(r: &RunRecord, lane: u32) -> Option<&LaneGrid> {
    r.time_space.as_ref()?.lane(lane)
}

fn draw<DB: DrawingBackend>(
    area: DrawingArea<DB, plotters::coord::Shift>,
    cols: &[&RunRecord],
    lane: u32,
    rows: &[Row],
    case: (f64, f64),
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    area.fill(&WHITE).map_err(err)?;
    let area = area
        .titled(
            &format!(
                "Lane {} (from the right), q_p = {} veh/h, r = {:.0} %, seed {}",
                lane + 1,
                case.0,
                case.1 * 100.0,
                cols[0].spec.seed
            ),
            ("sans-serif", 22),
        )
        .map_err(err)?;
    let panels = area.split_evenly((rows.len(), cols.len()));
    let q = case.0 / 3600.0 * case.1;
    // One departure scale per figure: the largest value of its panels.
    let dep_max = cols
        .iter()
        .filter_map(|r| lane_grid(r, lane))
        .flat_map(|g| (0..g.periods * g.cells).map(move |i| (g, i)))
        .map(|(g, i)| (K * g.departure_density(i / g.cells, i % g.cells) / q + 1.0).ln())
        .fold(1e-9, f64::max);
    for (ri, row) in rows.iter().enumerate() {
        for (ci, rec) in cols.iter().enumerate() {
            let Some(g) = lane_grid(rec, lane) else {
                continue;
            };
            let panel = &panels[ri * cols.len() + ci];
            let what = rec.spec.arm_title();
            let (title, scale) = match row {
                Row::Departures => (
                    format!("{what}: ln(K d_l/(q r) + 1), 0–{dep_max:.1}"),
                    dep_max,
                ),
                Row::Density => (
                    format!("{what}: density, 0–{DENSITY_MAX} veh/mi"),
                    DENSITY_MAX,
                ),
                Row::Speed => (format!("{what}: speed, {SPEED_MAX}–0 mph"), SPEED_MAX),
            };
            let t1 = g.t0 + g.periods as f64 * PERIOD_S;
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 13))
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(48)
                .build_cartesian_2d(g.t0..t1, 0.0..g.length_ft())
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("time (s)")
                .y_desc("distance (ft)")
                .x_labels(5)
                .y_labels(5)
                .label_style(("sans-serif", 11))
                .draw()
                .map_err(err)?;
            let cells = (0..g.periods).flat_map(|t| (0..g.cells).map(move |x| (t, x)));
            chart
                .draw_series(cells.filter_map(|(t, x)| {
                    let i = t * g.cells + x;
                    let v = match row {
                        Row::Departures => {
                            Some((K * g.departure_density(t, x) / q + 1.0).ln() / scale)
                        }
                        Row::Density => g.density[i].map(|d| f64::from(d) / scale),
                        // Slow is red, like congestion in the density rows.
                        Row::Speed => g.speed[i].map(|v| 1.0 - f64::from(v) / scale),
                    }?;
                    let (ta, xa) = (g.t0 + t as f64 * PERIOD_S, x as f64 * CELL_FT);
                    Some(Rectangle::new(
                        [(ta, xa), (ta + PERIOD_S, xa + CELL_FT)],
                        colour(v).filled(),
                    ))
                }))
                .map_err(err)?;
        }
    }
    area.present().map_err(err)?;
    Ok(())
}
