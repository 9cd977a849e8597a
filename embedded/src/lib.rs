//! A lane-drop advisory unit's view of lanecast, without std or an
//! allocator: the table lives in flash (`table.rs`, made by
//! `lanecast export --format rust`), is validated once, and answers
//! lane-change probabilities from physical inputs.
//!
//! The C-callable functions are what a firmware written in C would link
//! against (`cargo build --release --target thumbv7em-none-eabihf` gives
//! `liblanecast_embedded_example.a`).
#![no_std]

mod table {
    include!("table.rs");
}

use lanecast::format::TableView;
use lanecast::interp::{Interpolator, LnDComputed};
use lanecast::model::{Lane, several_lanes, two_lane};

/// The table in flash, validated (CRCs, layout, values).
pub fn table() -> Option<TableView<'static>> {
    TableView::parse(&table::LANECAST_TABLE.0).ok()
}

/// Validates the table in flash: 0 when it is intact.
#[unsafe(no_mangle)]
pub extern "C" fn lanecast_check_table() -> i32 {
    match TableView::parse(&table::LANECAST_TABLE.0) {
        Ok(_) => 0,
        Err(_) => 1,
    }
}

/// P of one lane change into a lane of speed `v2` (m/s), time-headway
/// lognormal (`mu_t`, `sigma`), critical gap `gap` (m) and lane-change time
/// `t` (s) within `distance` m at ego speed `ego`; negative on bad input.
#[unsafe(no_mangle)]
pub extern "C" fn lanecast_two_lane(
    ego: f64,
    v2: f64,
    mu_t: f64,
    sigma: f64,
    gap: f64,
    t: f64,
    distance: f64,
) -> f64 {
    let Some(view) = table() else { return -2.0 };
    let interp = Interpolator::with_ln_d(&view, LnDComputed::new(&view.grid().d));
    let lane = Lane {
        speed: v2,
        mu_t,
        sigma,
        critical_gap: gap,
        lane_change_time: t,
    };
    two_lane(&interp, ego, &lane, distance).map_or(-1.0, |e| e.probability)
}

/// P of reaching the second of two lanes (same traffic in both) within
/// `distance` m on a 10 m grid, with the recursion in a stack buffer.
#[unsafe(no_mangle)]
pub extern "C" fn lanecast_two_changes(ego: f64, v: f64, mu_t: f64, sigma: f64, distance: f64) -> f64 {
    let Some(view) = table() else { return -2.0 };
    let interp = Interpolator::with_ln_d(&view, LnDComputed::new(&view.grid().d));
    let lane = Lane::with_defaults(v, mu_t, sigma);
    let mut scratch = [0.0f64; 4 * 201]; // up to 2 km at 10 m
    several_lanes(&interp, ego, &[lane, lane], distance, 10.0, &mut scratch)
        .map_or(-1.0, |e| e.probability)
}

#[cfg(not(test))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
