//! Independent references for the normalised table, used by the tests.
#![allow(dead_code)]

pub mod chain;
// Only tests have the binary (CARGO_BIN_EXE_*): examples/validation_plot.rs
// includes this module too.
#[cfg(test)]
pub mod cli;
pub mod corpus;
pub mod interrupt;
pub mod scratch;

/// A traffic parameter file in `dir` with one fitted interval (0..900 s)
/// for lane 1 of link 2 of examples/i81.json: the lane next to the ending
/// one at the first drop, enough for `advise`.
pub fn one_interval_params(dir: &std::path::Path) -> std::path::PathBuf {
    let p = dir.join("params.csv");
    std::fs::write(
        &p,
        "link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n2,1,0,900,30,0.8,0.6,100,\n",
    )
    .unwrap();
    p
}

/// The shipped table, or the one LANECAST_TABLE names.
pub fn table() -> lanecast::format::Table {
    let path = std::env::var_os("LANECAST_TABLE")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tables/default.lct"))
        });
    lanecast::format::Table::load(&path).expect("the table loads")
}

/// Closed form of P(largest gap >= d) for deterministic headways `a`
/// (σ = 0, `a = e^μ` in window units), window start uniform in a headway.
///
/// The first vehicle is at r ~ U(0, a). For a <= 1/2 every window holds a
/// full headway and the largest gap is a. For 1/2 < a < 1 it holds one or
/// two vehicles; for a >= 1 none or one.
pub fn sigma0_probability(a: f64, d: f64) -> f64 {
    if d <= 0.0 {
        return 1.0;
    }
    if a <= 0.5 {
        return if a >= d { 1.0 } else { 0.0 };
    }
    // Measure of r in [0, a) where the largest gap is >= d.
    // One vehicle at r in the window: gaps r and 1 - r.
    let one_vehicle = |lo: f64, hi: f64| -> f64 {
        if hi <= lo {
            return 0.0;
        }
        if d <= 0.5 {
            return hi - lo;
        }
        // r >= d or r <= 1 - d, inside [lo, hi]
        (hi - d.max(lo)).max(0.0) + ((1.0 - d).min(hi) - lo).max(0.0)
    };
    let measure = if a < 1.0 {
        // r <= 1 - a: two vehicles r, r + a; gaps r, a, 1 - a - r.
        let two = if a >= d {
            1.0 - a
        } else {
            2.0 * (1.0 - a - d).max(0.0)
        };
        two + one_vehicle(1.0 - a, a)
    } else {
        // r > 1: empty window (gap 1 >= d); r <= 1: one vehicle.
        (a - 1.0) + one_vehicle(0.0, 1.0)
    };
    measure / a
}

fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// P(largest gap >= d) for lognormal(μ, σ) headways in a unit window at a
/// stationary point, from the backward integral equation, on a grid of
/// `k` steps per unit length (d·k must be an integer).
///
/// Q(x) = P(every gap < d in a stretch of length x that starts at a vehicle)
/// is 1 for x < d and Q(x) = ∫₀^d f(h) Q(x − h) dh for x >= d (product
/// integration with exact CDF weights; Q jumps only at x = d, which is a
/// grid point). The first vehicle sits at the residual headway R with
/// density (1 − F(r)) / E[h]; P = 1 − ∫₀^d g_R(r) Q(1 − r) dr.
pub fn integral_equation_probability(mu: f64, sigma: f64, d: f64, k: usize) -> f64 {
    assert!(sigma > 0.0);
    let m = (d * k as f64).round() as usize;
    assert!(
        ((m as f64) - d * k as f64).abs() < 1e-9,
        "d must be a multiple of 1/k"
    );
    if m == 0 {
        return 1.0;
    }
    let dx = 1.0 / k as f64;
    let cdf = |h: f64| {
        if h <= 0.0 {
            0.0
        } else {
            normal_cdf((h.ln() - mu) / sigma)
        }
    };
    // Weights of the headway on each grid interval [j dx, (j+1) dx), j < m.
    let w: Vec<f64> = (0..m)
        .map(|j| cdf((j + 1) as f64 * dx) - cdf(j as f64 * dx))
        .collect();
    // q[i] = Q(i dx) (right limit); the left limit differs only at i = m (it is 1).
    let mut q = vec![1.0f64; k + 1];
    let left = |q: &[f64], i: usize| if i == m { 1.0 } else { q[i] };
    for i in m..=k {
        // h in [j dx, (j+1) dx): x - h in (x_{i-j-1}, x_{i-j}], Q averaged
        // over the ends. The j = 0 term holds Q(x_i) itself (except at
        // i = m, where the left limit 1 applies): solve for it.
        let mut s = 0.0;
        for (j, wj) in w.iter().enumerate().skip(1) {
            s += wj * 0.5 * (left(&q, i - j) + q[i - j - 1]);
        }
        q[i] = if i == m {
            s + w[0] * 0.5 * (1.0 + q[i - 1])
        } else {
            (s + w[0] * 0.5 * q[i - 1]) / (1.0 - 0.5 * w[0])
        };
    }
    let mean = (mu + 0.5 * sigma * sigma).exp();
    let g = |r: f64| (1.0 - cdf(r)) / mean;
    // ∫₀^d g(r) Q(1 − r) dr by the trapezoid rule, interval by interval,
    // with the left limit of Q where 1 − r reaches d from above.
    let mut fail = 0.0;
    for j in 0..m {
        let (r0, r1) = (j as f64 * dx, (j + 1) as f64 * dx);
        // 1 - r runs from x_{k-j} down to x_{k-j-1} on this interval.
        let q0 = left(&q, k - j);
        let q1 = q[k - j - 1];
        fail += 0.5 * dx * (g(r0) * q0 + g(r1) * q1);
    }
    1.0 - fail
}

/// The solver at `k` and `2k` steps: (finer value, |difference| as its error bound).
pub fn integral_equation_with_error(mu: f64, sigma: f64, d: f64, k: usize) -> (f64, f64) {
    let coarse = integral_equation_probability(mu, sigma, d, k);
    let fine = integral_equation_probability(mu, sigma, d, 2 * k);
    (fine, (fine - coarse).abs())
}

/// A target lane of the direct lane-change simulation.
#[derive(Clone, Copy, Debug)]
pub struct SimLane {
    /// Speed of the lane (m/s).
    pub speed: f64,
    /// μ_t of ln(time headway).
    pub mu_t: f64,
    /// σ of ln(time headway).
    pub sigma: f64,
    /// Critical gap (m).
    pub gap: f64,
    /// Lane-change time (s).
    pub t: f64,
}

/// One run of the direct simulation of the model's assumptions, without the
/// table: each target lane is a stationary stream of point vehicles at its
/// own speed (distance headways lognormal(μ_t + ln v, σ); the gap around
/// the ego length-biased, the ego uniform inside it); the ego drives at the
/// speed of its current lane, takes the first moment at which the stretch of
/// length g behind it in the next lane is vehicle-free, then spends t changing
/// lanes. Returns the distance at which it completes its last lane change
/// (infinity if beyond `horizon`).
pub fn simulate_lane_changes<R: rand::RngExt>(
    rng: &mut R,
    ego_speed: f64,
    lanes: &[SimLane],
    horizon: f64,
) -> f64 {
    use rand_distr::{Distribution, LogNormal, StandardNormal};
    let mut x = 0.0; // ego position
    let mut v = ego_speed;
    for lane in lanes {
        let mu = lane.mu_t + lane.speed.ln();
        let headway = LogNormal::new(mu, lane.sigma).unwrap();
        let z: f64 = StandardNormal.sample(rng);
        let covering = (mu + lane.sigma * lane.sigma + lane.sigma * z).exp();
        let u: f64 = rng.random();
        // Relative to the ego in this lane's moving frame.
        let behind = -u * covering;
        let mut ahead = behind + covering;
        let w = (v - lane.speed).abs();
        // Largest relative sweep that still leaves time for the change.
        let budget = horizon - x - v * lane.t;
        if budget < 0.0 {
            return f64::INFINITY;
        }
        let max_sweep = if w > 0.0 { budget * w / v } else { 0.0 };
        // First s >= 0 with no vehicle in (s - g, s).
        let s = if -behind >= lane.gap {
            0.0
        } else {
            let mut last = behind;
            loop {
                if ahead - last >= lane.gap {
                    break last + lane.gap;
                }
                if last + lane.gap > max_sweep {
                    return f64::INFINITY;
                }
                last = ahead;
                ahead += headway.sample(rng);
            }
        };
        if s > max_sweep {
            return f64::INFINITY;
        }
        let travel = if s > 0.0 { v * s / w } else { 0.0 };
        x += travel + v * lane.t;
        v = lane.speed;
    }
    x
}
