//! The evaluator against a direct Monte Carlo simulation of the same
//! assumptions, independent of the table (tests/lanecast/common), on the model
//! paper's validation set: v = (34, 33, 32) m/s, μ_t = (1.15, 1.1),
//! σ = (0.65, 0.6), g = 7 + 2·v, t = 0 and 3 s, d = 0..3200 m.

use crate::common::{SimLane, simulate_lane_changes, table};
use lanecast::model::{Evaluator, Lane};
use rand::SeedableRng;

fn lanes(speeds: &[f64], mu_t: &[f64], sigma: &[f64], t: f64) -> Vec<Lane> {
    (0..mu_t.len())
        .map(|i| Lane {
            speed: speeds[i + 1],
            mu_t: mu_t[i],
            sigma: sigma[i],
            critical_gap: 7.0 + 2.0 * speeds[i + 1],
            lane_change_time: t,
        })
        .collect()
}

fn sim_lanes(l: &[Lane]) -> Vec<SimLane> {
    l.iter()
        .map(|l| SimLane {
            speed: l.speed,
            mu_t: l.mu_t,
            sigma: l.sigma,
            gap: l.critical_gap,
            t: l.lane_change_time,
        })
        .collect()
}

/// Model curve against the simulated distribution of completion distances.
/// Returns the largest |model − simulation|.
fn compare(ego: f64, lanes: &[Lane], runs: usize, seed: u64) -> f64 {
    let t = table();
    let view = t.view();
    let mut ev = Evaluator::new(&view);
    let curve = ev.curve(ego, lanes, 3200.0, 1.0).unwrap();
    let sims = sim_lanes(lanes);
    let mut worst = 0f64;
    for n in 1..=lanes.len() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + n as u64);
        let mut done: Vec<f64> = (0..runs)
            .map(|_| simulate_lane_changes(&mut rng, ego, &sims[..n], 3200.0))
            .collect();
        done.sort_by(f64::total_cmp);
        for d in (0..=3200).step_by(200) {
            let sim = done.partition_point(|&x| x <= d as f64) as f64 / runs as f64;
            let model = curve.by_lanes[n - 1][d];
            let se = (sim * (1.0 - sim) / runs as f64).sqrt();
            eprintln!(
                "{} lanes, d = {d:4}: model {model:.4}, simulation {sim:.4} (SE {se:.4})",
                n + 1
            );
            worst = worst.max((model - sim).abs());
            assert!(
                (model - sim).abs() <= 0.01,
                "{} lanes at d = {d}: model {model}, simulation {sim}",
                n + 1
            );
        }
    }
    worst
}

const RUNS: usize = 200_000;

#[test]
fn two_and_three_lanes_without_lane_change_time() {
    let l = lanes(&[34.0, 33.0, 32.0], &[1.15, 1.1], &[0.65, 0.6], 0.0);
    let worst = compare(34.0, &l, RUNS, 100);
    eprintln!("t = 0: worst |model - simulation| = {worst:.4}");
}

#[test]
fn two_and_three_lanes_with_lane_change_time() {
    let l = lanes(&[34.0, 33.0, 32.0], &[1.15, 1.1], &[0.65, 0.6], 3.0);
    let worst = compare(34.0, &l, RUNS, 200);
    eprintln!("t = 3: worst |model - simulation| = {worst:.4}");
}

#[test]
fn four_lanes() {
    let l = lanes(
        &[34.0, 33.0, 32.0, 30.0],
        &[1.15, 1.1, 1.0],
        &[0.65, 0.6, 0.5],
        3.0,
    );
    let worst = compare(34.0, &l, RUNS, 300);
    eprintln!("four lanes: worst |model - simulation| = {worst:.4}");
}

/// Nearly deterministic headways (σ = 0.1, 0.2): the table is close to a step
/// there, which the evaluator reads along constant headway/gap ratio.
#[test]
fn small_sigma_lanes() {
    let l = lanes(&[34.0, 30.0, 27.0], &[0.9, 1.3], &[0.1, 0.2], 3.0);
    let worst = compare(34.0, &l, RUNS, 400);
    eprintln!("small sigma: worst |model - simulation| = {worst:.4}");
}
