//! The shipped table against the authors' published table
//! (../shared/reference/PN.npy, read in place, never copied into the
//! project). docs/VALIDATION.md explains what differs and why.
//!
//! Set LANECAST_COMPARE_TABLE=FILE to compare another table whose grid
//! contains the reference grid points.

use lanecast::format::{Table, TableView};
use std::path::PathBuf;

/// Samples per cell of the authors' table (every value is a multiple of 1e-5).
const THEIR_SAMPLES: f64 = 1e5;

fn reference_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/PN.npy")
}

/// Reads a little-endian f64 C-order .npy file: (shape, data).
fn read_npy(bytes: &[u8]) -> (Vec<usize>, Vec<f64>) {
    assert_eq!(&bytes[..6], b"\x93NUMPY", "not a .npy file");
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
    };
    let header = std::str::from_utf8(&bytes[start..start + header_len]).unwrap();
    assert!(header.contains("'descr': '<f8'"), "{header}");
    assert!(header.contains("'fortran_order': False"), "{header}");
    let shape_text = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let shape: Vec<usize> = shape_text
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse().unwrap())
        .collect();
    let data: Vec<f64> = bytes[start + header_len..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(data.len(), shape.iter().product::<usize>());
    (shape, data)
}

struct Stats {
    points: usize,
    beyond3: usize,
    beyond4: usize,
    max_z: f64,
    max_abs: f64,
    mean_diff: f64,
    excluded: usize,
}

/// Their own binomial standard error at p (floored at p(1-p) = 1e-5).
fn their_se(p: f64) -> f64 {
    (p * (1.0 - p)).max(1e-5).sqrt() / THEIR_SAMPLES.sqrt()
}

/// Whether the authors' entry (i, j, k) contradicts its own d curve: a true
/// P is non-increasing in d, so a value more than 4 of their standard errors
/// above its predecessor or below its successor is a defect of that entry.
fn self_inconsistent(pn: &[f64], i: usize, j: usize, k: usize) -> bool {
    let at = |k: usize| pn[(i * 41 + j) * 101 + k];
    let t = at(k);
    (k > 0 && t > at(k - 1) + 4.0 * their_se(t)) || (k < 100 && t < at(k + 1) - 4.0 * their_se(t))
}

/// Compares `ours` with the reference at its grid points, for the μ, σ and
/// d index ranges given, leaving out the authors' self-inconsistent
/// entries.
fn compare(
    ours: &TableView<'_>,
    pn: &[f64],
    mus: std::ops::Range<usize>,
    sigmas: std::ops::Range<usize>,
    ds: std::ops::Range<usize>,
) -> Stats {
    let g = ours.grid();
    let n = ours.header().path_count() as f64;
    let mut s = Stats {
        points: 0,
        beyond3: 0,
        beyond4: 0,
        max_z: 0.0,
        max_abs: 0.0,
        mean_diff: 0.0,
        excluded: 0,
    };
    for i in mus {
        let mu = -5.0 + 0.05 * i as f64;
        let im = g.mu.index_of(mu).expect("table grid lacks a reference mu");
        for j in sigmas.clone() {
            let is = g
                .sigma
                .index_of(0.05 * j as f64)
                .expect("table grid lacks a reference sigma");
            for k in ds.clone() {
                if self_inconsistent(pn, i, j, k) {
                    s.excluded += 1;
                    continue;
                }
                let id =
                    g.d.index_of(0.01 * k as f64)
                        .expect("table grid lacks a reference d");
                let p = ours.get(im, is, id);
                let theirs = pn[(i * 41 + j) * 101 + k];
                // Two-proportion z statistic: pooled binomial variance of
                // both tables, plus their 1e-5 rounding.
                let pooled = (theirs * THEIR_SAMPLES + p * n) / (THEIR_SAMPLES + n);
                let var = pooled * (1.0 - pooled) * (1.0 / THEIR_SAMPLES + 1.0 / n) + 1e-10;
                let z = (theirs - p).abs() / var.sqrt();
                s.points += 1;
                s.beyond3 += usize::from(z > 3.0);
                s.beyond4 += usize::from(z > 4.0);
                s.max_z = s.max_z.max(z);
                s.max_abs = s.max_abs.max((theirs - p).abs());
                s.mean_diff += theirs - p;
            }
        }
    }
    s.mean_diff /= s.points as f64;
    s
}

fn report(name: &str, s: &Stats) {
    eprintln!(
        "{name}: {} points ({} of theirs left out as self-inconsistent): {:.3}% beyond 3 SE, {:.4}% beyond 4 SE, max {:.2} SE, max |diff| {:.2e}, mean diff (theirs - ours) {:.2e}",
        s.points,
        s.excluded,
        100.0 * s.beyond3 as f64 / s.points as f64,
        100.0 * s.beyond4 as f64 / s.points as f64,
        s.max_z,
        s.max_abs,
        s.mean_diff
    );
}

fn load() -> Option<(Table, Vec<f64>)> {
    let path = reference_path();
    let Ok(bytes) = std::fs::read(&path) else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have {}",
            path.display()
        );
        eprintln!(
            "skipping: {} not found (it lives in ../shared beside the checkout)",
            path.display()
        );
        return None;
    };
    let (shape, pn) = read_npy(&bytes);
    assert_eq!(shape, [121, 41, 101]);
    let table_path = std::env::var_os("LANECAST_COMPARE_TABLE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tables/default.lct"));
    Some((Table::load(&table_path).unwrap(), pn))
}

/// Where the authors' Monte Carlo is sound (μ −5..−0.55, σ 0.05..0.65,
/// d < 1), the two tables agree within their combined standard errors: the
/// share beyond 3 SE is near what a normal law gives (0.27%; their 1e-5
/// rounding adds a little), and no point is far out.
#[test]
fn agrees_with_the_authors_table_where_it_is_sound() {
    let Some((table, pn)) = load() else { return };
    let view = table.view();
    let s = compare(&view, &pn, 0..90, 1..14, 0..100);
    report("mu -5..-0.55, sigma 0.05..0.65", &s);
    let share3 = s.beyond3 as f64 / s.points as f64;
    assert!(s.points > 100_000);
    assert!(
        share3 < 0.006,
        "{:.3}% of points beyond 3 SE",
        100.0 * share3
    );
    assert!(s.max_z < 6.0, "a point lies {:.2} SE away", s.max_z);
    assert!(s.mean_diff.abs() < 1e-4, "mean difference {}", s.mean_diff);
}

/// At μ ≥ 0 a window holds at most a few vehicles and the authors' finite
/// run of vehicles leaves windows that run past the last one: their values
/// lie above ours for large d. Ours is the one that matches the σ = 0 closed
/// form there (tests/model_accuracy.rs), e.g. μ = 0.65, d = 0.93: (a − 1 + 2(1 − d))/a.
#[test]
fn the_authors_large_mu_bias() {
    let Some((table, pn)) = load() else { return };
    let view = table.view();
    let s = compare(&view, &pn, 100..121, 1..7, 80..100);
    report("mu 0..1, sigma 0.05..0.3, d 0.8..0.99", &s);
    assert!(
        s.mean_diff > 0.003,
        "their values should lie above ours: {}",
        s.mean_diff
    );
    let g = view.grid();
    let a = 0.65f64.exp();
    let closed = (a - 1.0 + 2.0 * (1.0 - 0.93)) / a;
    let ours = view.get(g.mu.index_of(0.65).unwrap(), 0, g.d.index_of(0.93).unwrap());
    let tol = 4.0 * (closed * (1.0 - closed) / 4e6).sqrt() + 1e-5;
    assert!(
        (ours - closed).abs() < tol,
        "ours {ours}, closed form {closed}"
    );
    let theirs = pn[(113 * 41 + 1) * 101 + 93];
    assert!(
        theirs - closed > 0.01,
        "theirs {theirs} at sigma 0.05, closed form {closed} at sigma 0"
    );
}

/// Above σ ≈ 0.65 the authors' finite burn-in under-samples long gaps: their
/// values fall below ours, by more as σ grows, as docs/VALIDATION.md shows.
#[test]
fn the_authors_high_sigma_bias_grows_with_sigma() {
    let Some((table, pn)) = load() else { return };
    let view = table.view();
    let mut previous = f64::INFINITY;
    for (lo, hi) in [(14, 18), (18, 21), (21, 24), (24, 32), (32, 41)] {
        let s = compare(&view, &pn, 0..121, lo..hi, 0..100);
        report(
            &format!(
                "sigma {:.2}..{:.2}",
                0.05 * lo as f64,
                0.05 * (hi - 1) as f64
            ),
            &s,
        );
        assert!(s.mean_diff < 0.0, "their values should lie below ours");
        assert!(s.mean_diff < previous, "the bias should grow with sigma");
        previous = s.mean_diff;
    }
}

/// The flaws that docs/VALIDATION.md describes are there, and ours is the
/// side that is right: the authors' d = 1 slice is biased low (floating-point
/// trap), and their σ = 0 slice is the step 1[e^μ ≥ d].
#[test]
fn the_authors_known_flaws_are_where_documented() {
    let Some((table, pn)) = load() else { return };
    let view = table.view();
    let g = view.grid();
    // d = 1, σ = 0.5..1: their values sit below ours on average.
    let d1 = compare(&view, &pn, 0..121, 10..21, 100..101);
    assert!(
        d1.mean_diff < -0.005,
        "d = 1 mean difference {}",
        d1.mean_diff
    );
    // σ = 0 at μ = -0.5, d = 0.6: theirs 1, the closed form (and ours) 0.670.
    let (im, id) = (g.mu.index_of(-0.5).unwrap(), g.d.index_of(0.6).unwrap());
    assert_eq!(pn[(90 * 41) * 101 + 60], 1.0);
    let ours = view.get(im, 0, id);
    assert!((ours - 0.6698).abs() < 0.002, "ours {ours}");
}
