use lanecast::generator::{Control, Workload, cpu};
use lanecast::grid::Grid;
fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(2000);
    let t: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1);
    let w = Workload {
        grid: Grid::default_grid(),
        seed: 1,
        paths: 0..n,
    };
    let c = Control::new();
    let t0 = std::time::Instant::now();
    let r = cpu::generate(&w, t, &c).unwrap();
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{n} paths {dt:.2}s  {:.1} us/path  draws/path {:.1}  p={}",
        dt / n as f64 * 1e6,
        c.draws() as f64 / n as f64,
        r.probability(0, 40, 100)
    );
}
