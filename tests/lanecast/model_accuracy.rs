//! The generator against independent references: the σ = 0 closed form and
//! a deterministic integral-equation solver. Tolerances: 4 binomial standard
//! errors plus the reference's own error.

use lanecast::generator::{Control, Workload, cpu};
use lanecast::grid::Grid;

fn counts(spec: &str, samples: u64, seed: u64) -> lanecast::generator::Counts {
    let work = Workload {
        grid: Grid::parse_spec(spec).unwrap(),
        seed,
        paths: 0..samples,
    };
    cpu::generate(&work, 0, &Control::new()).unwrap()
}

#[test]
fn sigma_zero_matches_closed_form() {
    let n = 200_000u64;
    let c = counts("mu=-1.5:0.5:0.125; sigma=0; d=0:1:0.025", n, 11);
    let g = c.grid;
    let mut checked = 0;
    for i in 0..g.mu.count {
        let a = g.mu.value(i).exp();
        for j in 0..g.d.count {
            let d = g.d.value(j);
            let want = crate::common::sigma0_probability(a, d);
            let got = c.probability(i, 0, j);
            // Binomial SE, plus one count for the 2^-24 grid of the start uniform.
            let tol = 4.0 * (want * (1.0 - want) / n as f64).sqrt() + 2.0 / n as f64;
            assert!(
                (got - want).abs() <= tol,
                "a = {a:.4}, d = {d}: generator {got}, closed form {want}, tolerance {tol}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 17 * 41);
}

#[test]
fn closed_form_is_right_at_hand_checked_points() {
    // a = e^-0.5 = 0.6065, d = 0.6: two-vehicle part (1 - a) plus the
    // one-vehicle part 2 (a - ... ) = 0.013; P = 0.670 (docs/VALIDATION.md).
    let a = (-0.5f64).exp();
    let p = crate::common::sigma0_probability(a, 0.6);
    assert!((p - ((1.0 - a) + (a - 0.6) + (0.4 - (1.0 - a))) / a).abs() < 1e-12);
    assert_eq!(crate::common::sigma0_probability(0.3, 0.29), 1.0);
    assert_eq!(crate::common::sigma0_probability(0.3, 0.31), 0.0);
    // a >= 1, d <= 1/2: a vehicle, if any, leaves a half-window gap.
    assert_eq!(crate::common::sigma0_probability(2.0, 0.5), 1.0);
    // a = 2, d = 0.75: empty with prob 1/2, else r in [0,1] must be <= 0.25 or >= 0.75.
    assert!((crate::common::sigma0_probability(2.0, 0.75) - 0.75).abs() < 1e-12);
}

#[test]
fn lognormal_matches_integral_equation() {
    let n = 200_000u64;
    let spec = "mu=-4:0.5:1.5; sigma=0.2:1.6:0.35; d=0:1:0.1";
    let c = counts(spec, n, 5);
    let g = c.grid;
    let mut checked = 0;
    let (mut worst_z, mut worst_solver) = (0f64, 0f64);
    for i in 0..g.mu.count {
        for s in 0..g.sigma.count {
            for j in 1..g.d.count {
                let (mu, sigma, d) = (g.mu.value(i), g.sigma.value(s), g.d.value(j));
                let (want, solver_err) =
                    crate::common::integral_equation_with_error(mu, sigma, d, 2000);
                let got = c.probability(i, s, j);
                let se = (want * (1.0 - want) / n as f64).sqrt();
                let tol = 4.0 * se + solver_err + 1.0 / n as f64;
                assert!(
                    (got - want).abs() <= tol,
                    "mu {mu}, sigma {sigma}, d {d}: generator {got}, solver {want} (solver error {solver_err:.1e}), tolerance {tol:.2e}"
                );
                worst_z = worst_z.max((got - want).abs() / (se + 1.0 / n as f64));
                worst_solver = worst_solver.max(solver_err);
                checked += 1;
            }
        }
    }
    eprintln!(
        "{checked} points: worst |generator - solver| = {worst_z:.2} SE, worst solver error {worst_solver:.1e}"
    );
    assert!(checked >= 20);
    // The tolerance must stay dominated by the Monte Carlo error.
    assert!(
        worst_solver < 2e-4,
        "solver error {worst_solver} too large: refine its grid"
    );
}
