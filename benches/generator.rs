//! Generator throughput: cell-paths/s (grid cells × paths per second) and
//! headway draws/s, on the CPU backend and (when an adapter opens) the GPU
//! backend. `WGPU_BACKEND=vulkan` picks Vulkan; on a machine without a GPU
//! the GPU group runs on lavapipe if installed, and is skipped otherwise.
//!
//! `cargo bench --bench generator`; docs/BENCHMARKS.md records the figures.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use lanecast::generator::{Control, Workload, cpu};
use lanecast::grid::Grid;
use std::hint::black_box;

fn bench_generator(c: &mut Criterion) {
    let mut group = c.benchmark_group("generate_cpu");
    group.sample_size(10);
    let paths = 200u64;
    for (name, grid) in [
        ("default", Grid::default_grid()),
        ("reference", Grid::reference()),
    ] {
        let work = Workload {
            grid,
            seed: 1,
            paths: 0..paths,
        };
        // Cell-paths per iteration: every cell is advanced by every path.
        group.throughput(Throughput::Elements(grid.cells() * paths));
        for threads in [1usize, 2] {
            group.bench_with_input(
                BenchmarkId::new(format!("{name}/cell-paths"), threads),
                &threads,
                |b, &t| b.iter(|| black_box(cpu::generate(&work, t, &Control::new()).unwrap())),
            );
        }
    }
    // Headway draws per iteration, measured once outside the timed loop.
    let work = Workload {
        grid: Grid::default_grid(),
        seed: 1,
        paths: 0..paths,
    };
    let control = Control::new();
    cpu::generate(&work, 1, &control).unwrap();
    group.throughput(Throughput::Elements(control.draws()));
    group.bench_function("default/draws/1", |b| {
        b.iter(|| black_box(cpu::generate(&work, 1, &Control::new()).unwrap()))
    });
    group.finish();
}

#[cfg(feature = "gpu")]
fn bench_gpu(c: &mut Criterion) {
    use lanecast::generator::gpu::GpuGenerator;
    let generator = match GpuGenerator::new(None) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("generate_gpu skipped: {e}");
            return;
        }
    };
    eprintln!("generate_gpu on {}", generator.gpu().description());
    let mut group = c.benchmark_group("generate_gpu");
    group.sample_size(10);
    let paths = 2048u64;
    let work = Workload {
        grid: Grid::reference(),
        seed: 1,
        paths: 0..paths,
    };
    // Warm-up outside the timed loop: shader compilation and allocation.
    generator.generate(&work, &Control::new()).unwrap();
    group.throughput(Throughput::Elements(work.grid.cells() * paths));
    group.bench_function("reference/cell-paths", |b| {
        b.iter(|| black_box(generator.generate(&work, &Control::new()).unwrap()))
    });
    group.finish();
}

#[cfg(not(feature = "gpu"))]
fn bench_gpu(_: &mut Criterion) {}

criterion_group!(benches, bench_generator, bench_gpu);
criterion_main!(benches);
