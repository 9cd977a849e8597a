//! A lane-drop advisory unit's view of lanecast, without std or an
//! allocator: the table lives in flash (`table.rs`, made by
//! `lanecast export --format rust`), is validated once, and answers
//! lane-change probabilities from physical inputs.
//!
//! The C-callable functions are what a firmware written in C would link
//! against (`cargo build --release --target thumbv7em-none-eabihf` gives
//! `liblanecast_embedded_example.a`). Two sets:
//! - `lanecast_check_table`, `lanecast_two_lane`, `lanecast_two_changes` on
//!   the table compiled in from `table.rs`;
//! - `lanecast_open`, `lanecast_lookup`, `lanecast_prob_one` on a table
//!   handed over at run time (read from an SD card, received over a bus):
//!   validated once, then read in place; and their single-precision twins
//!   `lanecast_open_f32`, `lanecast_lookup_f32`, `lanecast_prob_one_f32`
//!   (lanecast::eval32) for an FPU without double precision.
//!   scripts/embedded-qemu.sh runs both on an emulated Cortex-M4F.
#![no_std]

mod table {
    include!("table.rs");
}

use core::cell::UnsafeCell;

use lanecast::eval32::{Interp32, Lane32};
use lanecast::format::TableView;
use lanecast::interp::{Interpolator, LnDComputed};
use lanecast::model::{Lane, several_lanes, two_lane};

/// Status codes of the run-time functions, those of the C reader
/// (`enum lct_status` in c/lanecast.h) where they mean the same.
pub mod status {
    /// Success.
    pub const OK: i32 = 0;
    /// The bytes are not a valid table (any `FormatError`).
    pub const BAD_TABLE: i32 = 4;
    /// A physical input is not valid (NaN, a negative speed, d > 1...).
    pub const BAD_INPUT: i32 = 7;
    /// No table was opened with `lanecast_open`.
    pub const NOT_OPEN: i32 = 8;
}

/// A table opened by [`lanecast_open`] (f64) or [`lanecast_open_f32`], as
/// an interpolator over its bytes (ln d computed at each use: no RAM
/// beyond the struct itself).
struct Opened<T>(UnsafeCell<Option<T>>);

// SAFETY: the functions that touch it are documented as single-threaded
// (no call from an interrupt handler while another runs).
unsafe impl<T> Sync for Opened<T> {}

static OPENED: Opened<Interpolator<'static, LnDComputed>> = Opened(UnsafeCell::new(None));
static OPENED_F32: Opened<Interp32<'static>> = Opened(UnsafeCell::new(None));

/// The clamp flags of a lookup as the C reader sets them: 1 μ, 2 σ, 4 d.
fn clamp_flags(mu: bool, sigma: bool, d: bool) -> u32 {
    u32::from(mu) | u32::from(sigma) << 1 | u32::from(d) << 2
}

fn opened() -> Option<&'static Interpolator<'static, LnDComputed>> {
    // SAFETY: single-threaded by contract; the slot is only written by
    // `lanecast_open`, never while a reference from here is in use.
    unsafe { (*OPENED.0.get()).as_ref() }
}

fn opened_f32() -> Option<&'static Interp32<'static>> {
    // SAFETY: as for `opened`.
    unsafe { (*OPENED_F32.0.get()).as_ref() }
}

/// Validates `len` bytes at `bytes` (see [`lanecast_open`]).
///
/// # Safety
/// As [`lanecast_open`].
unsafe fn parse_static(bytes: *const u8, len: usize) -> Option<TableView<'static>> {
    if bytes.is_null() {
        return None;
    }
    // SAFETY: the caller promises `len` readable bytes that outlive the use.
    let bytes: &'static [u8] = unsafe { core::slice::from_raw_parts(bytes, len) };
    TableView::parse(bytes).ok()
}

/// Validates the `len` bytes at `bytes` as a table (CRCs, layout, every
/// value) and keeps it for [`lanecast_lookup`] and [`lanecast_prob_one`]:
/// 0, or `status::BAD_TABLE` (the previous table, if any, is dropped).
///
/// # Safety
/// `bytes` must point to `len` readable bytes that stay valid and
/// unchanged for as long as the table is used. Not reentrant: call these
/// functions from one thread of execution.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn lanecast_open(bytes: *const u8, len: usize) -> i32 {
    // SAFETY: single-threaded by contract; no reference from `opened()`
    // outlives the calls that took it.
    let slot = unsafe { &mut *OPENED.0.get() };
    *slot = None;
    // SAFETY: passed on from the caller.
    match unsafe { parse_static(bytes, len) } {
        Some(view) => {
            *slot = Some(Interpolator::with_ln_d(
                &view,
                LnDComputed::new(&view.grid().d),
            ));
            status::OK
        }
        None => status::BAD_TABLE,
    }
}

/// [`lanecast_open`] for the single-precision functions
/// ([`lanecast_lookup_f32`], [`lanecast_prob_one_f32`]), which a firmware on
/// an FPU without double precision uses instead (lanecast::eval32).
///
/// # Safety
/// As [`lanecast_open`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn lanecast_open_f32(bytes: *const u8, len: usize) -> i32 {
    // SAFETY: single-threaded by contract.
    let slot = unsafe { &mut *OPENED_F32.0.get() };
    *slot = None;
    // SAFETY: passed on from the caller.
    match unsafe { parse_static(bytes, len) } {
        Some(view) => {
            *slot = Some(Interp32::new(&view));
            status::OK
        }
        None => status::BAD_TABLE,
    }
}

/// [`lanecast_lookup`] in single precision, on the table of
/// [`lanecast_open_f32`]: the bits of `lanecast::eval32::Interp32::lookup`
/// on any machine.
///
/// # Safety
/// `p` and `clamped` must be valid for writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn lanecast_lookup_f32(
    mu: f32,
    sigma: f32,
    d: f32,
    p: *mut f32,
    clamped: *mut u32,
) -> i32 {
    let Some(interp) = opened_f32() else {
        return status::NOT_OPEN;
    };
    match interp.lookup(mu, sigma, d) {
        Ok(l) => {
            // SAFETY: the caller promises valid pointers.
            unsafe {
                *p = l.probability;
                *clamped = clamp_flags(l.clamped_mu, l.clamped_sigma, l.clamped_d);
            }
            status::OK
        }
        Err(_) => status::BAD_INPUT,
    }
}

/// [`lanecast_prob_one`] in single precision, on the table of
/// [`lanecast_open_f32`].
///
/// # Safety
/// `p` must be valid for writes.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn lanecast_prob_one_f32(
    ego: f32,
    v2: f32,
    mu_t: f32,
    sigma: f32,
    gap: f32,
    t: f32,
    distance: f32,
    p: *mut f32,
) -> i32 {
    let Some(interp) = opened_f32() else {
        return status::NOT_OPEN;
    };
    let lane = Lane32 {
        speed: v2,
        mu_t,
        sigma,
        critical_gap: gap,
        lane_change_time: t,
    };
    match interp.two_lane(ego, &lane, distance) {
        Ok(l) => {
            // SAFETY: the caller promises a valid pointer.
            unsafe { *p = l.probability };
            status::OK
        }
        Err(_) => status::BAD_INPUT,
    }
}

/// The opened table's probability at (`mu`, `sigma`, `d`) by the default
/// (cubic) scheme, as `lanecast lookup` gives it: clamped coordinates are
/// read at the table's edge and flagged in `*clamped` (1 μ, 2 σ, 4 d).
/// `status::BAD_INPUT` for NaN, σ < 0 or d outside [0, 1].
///
/// # Safety
/// `p` and `clamped` must be valid for writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn lanecast_lookup(
    mu: f64,
    sigma: f64,
    d: f64,
    p: *mut f64,
    clamped: *mut u32,
) -> i32 {
    let Some(interp) = opened() else {
        return status::NOT_OPEN;
    };
    match interp.checked_point(mu, sigma, d) {
        Ok(l) => {
            // SAFETY: the caller promises valid pointers.
            unsafe {
                *p = l.probability;
                *clamped = clamp_flags(l.clamped_mu, l.clamped_sigma, l.clamped_d);
            }
            status::OK
        }
        Err(_) => status::BAD_INPUT,
    }
}

/// P of one lane change on the opened table, as `lanecast prob --ego-speed
/// EGO --lane V2,MU_T,SIGMA --delta 0 --s0 GAP --lane-change-time T
/// --distance DISTANCE` gives it. `status::BAD_INPUT` for an invalid input.
///
/// # Safety
/// `p` must be valid for writes.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn lanecast_prob_one(
    ego: f64,
    v2: f64,
    mu_t: f64,
    sigma: f64,
    gap: f64,
    t: f64,
    distance: f64,
    p: *mut f64,
) -> i32 {
    let Some(interp) = opened() else {
        return status::NOT_OPEN;
    };
    let lane = Lane {
        speed: v2,
        mu_t,
        sigma,
        critical_gap: gap,
        lane_change_time: t,
    };
    match two_lane(interp, ego, &lane, distance) {
        Ok(e) => {
            // SAFETY: the caller promises a valid pointer.
            unsafe { *p = e.probability };
            status::OK
        }
        Err(_) => status::BAD_INPUT,
    }
}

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
pub extern "C" fn lanecast_two_changes(
    ego: f64,
    v: f64,
    mu_t: f64,
    sigma: f64,
    distance: f64,
) -> f64 {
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
