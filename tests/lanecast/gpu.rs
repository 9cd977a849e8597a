//! The GPU backend against its CPU twin: WGSL kernels bit for bit, Philox
//! known answers, and whole tables byte for byte.
//!
//! These tests need a GPU adapter; Mesa's software Vulkan (lavapipe) is
//! enough (`apt-get install mesa-vulkan-drivers libvulkan1`, and
//! `WGPU_BACKEND=vulkan`). Without one they print why and pass, unless
//! `LANECAST_REQUIRE_GPU=1` (set by CI), which turns the skip into a failure.
#![cfg(feature = "gpu")]

use lanecast::format::{Encoding, Table};
use lanecast::generator::gpu::{Gpu, GpuError, GpuGenerator, selftest};
use lanecast::generator::{Control, Counts, GenerateError, Workload, cpu};
use lanecast::grid::{Axis, Grid};
use std::time::Duration;

fn gpu() -> Option<Gpu> {
    match Gpu::open(None) {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.description());
            Some(g)
        }
        Err(e) => {
            if std::env::var("LANECAST_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("LANECAST_REQUIRE_GPU=1 but no GPU: {e}");
            }
            eprintln!("skipping GPU test: {e}");
            None
        }
    }
}

/// A few hundred cells: σ = 0, μ at both ends of the default range, d = 0 and 1.
fn small_grid() -> Grid {
    Grid {
        mu: Axis {
            start: -6.0,
            step: 0.5,
            count: 17,
        },
        sigma: Axis {
            start: 0.0,
            step: 0.25,
            count: 9,
        },
        d: Axis {
            start: 0.0,
            step: 0.05,
            count: 21,
        },
    }
}

fn work(grid: Grid, paths: std::ops::Range<u64>) -> Workload {
    Workload {
        grid,
        seed: 2021,
        paths,
    }
}

fn table_bytes(c: &Counts, samples: u64) -> Vec<u8> {
    Table::from_counts(c, samples, Encoding::Unorm16, "{}")
        .unwrap()
        .bytes()
        .to_vec()
}

#[test]
fn philox_known_answers_in_wgsl() {
    let Some(gpu) = gpu() else { return };
    // Random123 known-answer vectors for philox4x32-10.
    let input = [
        [0, 0, 0, 0, 0, 0],
        [u32::MAX; 6],
        [
            0x243f_6a88,
            0x85a3_08d3,
            0x1319_8a2e,
            0x0370_7344,
            0xa409_3822,
            0x299f_31d0,
        ],
    ]
    .concat();
    let got = selftest::Kernel::Philox.gpu(&gpu, &input).unwrap();
    assert_eq!(
        got,
        [
            0x6627_e8d5,
            0xe169_c58d,
            0xbc57_ac4c,
            0x9b00_dbd8,
            0x408f_276d,
            0x41c8_3b0e,
            0xa20b_c7c6,
            0x6d54_51fd,
            0xd16c_fe09,
            0x94fd_cceb,
            0x5001_e420,
            0x2412_6ea1
        ]
    );
}

#[test]
fn wgsl_kernels_match_the_cpu_bit_for_bit() {
    let Some(gpu) = gpu() else { return };
    let checks = selftest::check(&gpu, 200_000).unwrap();
    for c in &checks {
        eprintln!("{:?}: {} words, {} differ", c.kernel, c.words, c.mismatches);
    }
    for c in &checks {
        assert!(
            c.words >= 200_000,
            "{:?} swept only {} words",
            c.kernel,
            c.words
        );
        assert_eq!(
            c.mismatches, 0,
            "{:?} differs; first (input, cpu, gpu) = {:x?}",
            c.kernel, c.first
        );
    }
}

#[test]
fn gpu_table_is_byte_identical_to_the_cpu_table() {
    let Some(gpu) = gpu() else { return };
    let generator = GpuGenerator::with_gpu(gpu, 32 * 1024).unwrap();
    let w = work(small_grid(), 0..3000);
    let (cc, gc) = (Control::new(), Control::new());
    let want = cpu::generate(&w, 2, &cc).unwrap();
    let got = generator.generate(&w, &gc).unwrap();
    assert!(want == got, "counts differ");
    assert_eq!(table_bytes(&want, 3000), table_bytes(&got, 3000));
    assert_eq!(cc.draws(), gc.draws(), "headway draws differ");
    assert_eq!(gc.paths_done(), 3000);
}

/// Tiny workgroup memory (3 windows per block), tiny submissions and a
/// path range that starts mid-way: every boundary of the dispatch layout.
#[test]
fn dispatch_boundaries_do_not_change_the_counts() {
    let Some(gpu) = gpu() else { return };
    let grid = small_grid();
    let bins = grid.d.count + 1;
    let reserved = lanecast::generator::gpu::RESERVED_WORDS;
    let mut generator = GpuGenerator::with_gpu(gpu, 4 * (3 * bins + reserved)).unwrap();
    generator.set_submission_target(Duration::from_micros(50));
    let w = work(grid, 1234..3001);
    let lay = generator.layout(&w).unwrap();
    assert_eq!(lay.window_block, 3);
    assert_eq!(lay.n_blocks, 6);
    let (cc, gc) = (Control::new(), Control::new());
    let want = cpu::generate(&w, 1, &cc).unwrap();
    let got = generator.generate(&w, &gc).unwrap();
    assert!(want == got, "counts differ");
    // Six blocks of windows, yet every (path, σ) is walked once: the GPU
    // draws exactly the CPU's headways.
    assert_eq!(gc.draws(), cc.draws(), "headways walked");
}

/// The normal cache (normals computed once per batch for every σ) at its
/// default, far too small (walks continue past it) and off: the same table,
/// and with a cache big enough the GPU generates no more normals than the
/// CPU's walk needs.
#[test]
fn the_normal_cache_does_not_change_the_table() {
    let w = work(small_grid(), 100..2200);
    let want = cpu::generate(&w, 1, &Control::new()).unwrap();
    for blocks in [None, Some(0), Some(3), Some(200)] {
        let Some(gpu) = gpu() else { return };
        let mut generator = GpuGenerator::with_gpu(gpu, 32 * 1024).unwrap();
        if let Some(b) = blocks {
            generator.set_normal_cache_blocks(b);
        }
        let gc = Control::new();
        let got = generator.generate(&w, &gc).unwrap();
        assert!(want == got, "counts differ with cache {blocks:?}");
        if blocks == Some(200) {
            // 200 blocks (800 normals) cover every walk of this grid
            // (longest window e^6 ≈ 403): exactly 800 normals per path.
            assert_eq!(gc.normals(), 800 * w.path_count());
        }
    }
}

/// The 32-bit emulation of Philox's 64-bit products (the fallback for
/// adapters without SHADER_INT64) gives the same table as the CPU.
#[test]
fn emulated_64_bit_products_give_the_same_table() {
    let Some(mut gpu) = gpu() else { return };
    eprintln!("adapter has SHADER_INT64: {}", gpu.native_int64());
    gpu.emulate_int64();
    assert!(!gpu.native_int64());
    let generator = GpuGenerator::with_gpu(gpu, 32 * 1024).unwrap();
    let w = work(small_grid(), 500..1500);
    let want = cpu::generate(&w, 1, &Control::new()).unwrap();
    let got = generator.generate(&w, &Control::new()).unwrap();
    assert!(want == got, "counts differ");
}

#[test]
fn cancelled_and_impossible_runs_are_errors() {
    let Some(gpu) = gpu() else { return };
    let grid = small_grid();
    let bins = grid.d.count + 1;
    let reserved = lanecast::generator::gpu::RESERVED_WORDS;
    let generator = GpuGenerator::with_gpu(gpu, 4 * (bins + reserved - 1)).unwrap();
    // One window's bins need bins words besides the reserved ones.
    match generator.layout(&work(grid, 0..10)) {
        Err(GpuError::Limits(msg)) => assert!(msg.contains("coarser d step"), "{msg}"),
        other => panic!("expected a limits error, got {other:?}"),
    }
    let Some(gpu) = self::gpu() else { return };
    let generator = GpuGenerator::with_gpu(gpu, 32 * 1024).unwrap();
    let control = Control::new();
    control.cancel();
    assert!(matches!(
        generator.generate(&work(grid, 0..100), &control),
        Err(GenerateError::Cancelled)
    ));
}

/// What [`fuse_products`] did to one source.
#[derive(Clone, Debug, Default)]
struct Fused {
    /// `a * b + c`, `c + a * b`, `c - a * b` and `a * b - c` made `fma`s.
    fused: Vec<String>,
    /// Products feeding an addition that could not be fused in place, and why.
    not_expressible: Vec<String>,
}

/// The contraction an aggressive driver may perform, done to the WGSL:
/// every f32 (scalar or vector) multiplication whose result is an operand
/// of an addition or a subtraction becomes an `fma`, with one rounding
/// instead of two. Parsed and written again by naga (the WGSL front end
/// wgpu uses). A product that passes through `fence` is a call's argument,
/// not an operand of the addition, and stays as it is: that is the fence.
///
/// The rewrite changes expressions in place (naga's arena order must hold):
/// `c - a * b` turns the product into `-a` (fma(-a, b, c)), `a * b - c` turns
/// it into `-c` when c comes before it; a product with other uses, or a
/// subtrahend computed after the product, is left and listed.
fn fuse_products(source: &str) -> Result<(String, Fused), String> {
    use naga::{
        BinaryOperator as B, Expression as E, MathFunction, ScalarKind, TypeInner, UnaryOperator,
    };
    let mut module = naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string(source))?;
    let validate = |m: &naga::Module| {
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(m)
        .map_err(|e| format!("{e:?}"))
    };
    let info = validate(&module)?;
    let mut out = Fused::default();
    let types = module.types.clone();
    let mut fix = |f: &mut naga::Function, fi: &naga::valid::FunctionInfo, name: &str| {
        let is_f32 = |h: naga::Handle<naga::Expression>| {
            let scalar = match fi[h].ty.inner_with(&types) {
                TypeInner::Scalar(s) => Some(*s),
                TypeInner::Vector { scalar, .. } => Some(*scalar),
                _ => None,
            };
            scalar.is_some_and(|s| s.kind == ScalarKind::Float && s.width == 4)
        };
        let handles: Vec<_> = f.expressions.iter().map(|(h, _)| h).collect();
        for h in handles {
            let E::Binary { op, left, right } = f.expressions[h].clone() else {
                continue;
            };
            if !matches!(op, B::Add | B::Subtract) || !is_f32(h) {
                continue;
            }
            let product = |x| match f.expressions[x] {
                E::Binary {
                    op: B::Multiply,
                    left,
                    right,
                } => Some((left, right)),
                _ => None,
            };
            let what = format!("{name}: expression {h:?} ({op:?})");
            let fma = |a, b, c| E::Math {
                fun: MathFunction::Fma,
                arg: a,
                arg1: Some(b),
                arg2: Some(c),
                arg3: None,
            };
            match (op, product(left), product(right)) {
                (B::Add, Some((a, b)), _) => {
                    f.expressions[h] = fma(a, b, right);
                    out.fused.push(what);
                }
                (B::Add, None, Some((a, b))) => {
                    f.expressions[h] = fma(a, b, left);
                    out.fused.push(what);
                }
                // c - a * b = fma(-a, b, c): the product becomes -a.
                (B::Subtract, _, Some((a, b))) if fi[right].ref_count == 1 => {
                    f.expressions[right] = E::Unary { op: UnaryOperator::Negate, expr: a };
                    f.expressions[h] = fma(right, b, left);
                    out.fused.push(what);
                }
                // a * b - c = fma(a, b, -c): the product becomes -c.
                (B::Subtract, Some((a, b)), _) if fi[left].ref_count == 1 && right < left => {
                    f.expressions[left] = E::Unary { op: UnaryOperator::Negate, expr: right };
                    f.expressions[h] = fma(a, b, left);
                    out.fused.push(what);
                }
                (B::Subtract, Some(_), _) | (B::Subtract, _, Some(_)) => out.not_expressible.push(format!(
                    "{what}: the product has other uses or its subtrahend comes after it, so no expression slot can hold the negation"
                )),
                _ => {}
            }
        }
    };
    for (h, f) in module.functions.iter_mut() {
        let name = f.name.clone().unwrap_or_default();
        fix(f, &info[h], &name);
    }
    for (i, ep) in module.entry_points.iter_mut().enumerate() {
        let name = ep.name.clone();
        fix(&mut ep.function, info.get_entry_point(i), &name);
    }
    let info = validate(&module)?;
    let text =
        naga::back::wgsl::write_string(&module, &info, naga::back::wgsl::WriterFlags::empty())
            .map_err(|e| format!("{e:?}"))?;
    Ok((text, out))
}

/// The contraction stress test: with every product that feeds an addition
/// fused into an `fma` (what an aggressive driver may do), the kernels and
/// the generator still give the CPU's bits, because the products the
/// arithmetic depends on pass through `fence`. With the fences taken out
/// first, the same rewrite changes the kernels' outputs: it has teeth.
#[test]
fn fused_multiply_adds_cannot_change_a_table() {
    use std::sync::{Arc, Mutex};
    let Some(mut gpu) = gpu() else { return };
    let log: Arc<Mutex<Vec<Fused>>> = Arc::default();
    let l = Arc::clone(&log);
    gpu.set_shader_rewrite(Arc::new(move |src: &str| {
        let (text, fused) = fuse_products(src)?;
        l.lock().unwrap().push(fused);
        Ok(text)
    }));
    for c in selftest::check(&gpu, 4096).unwrap() {
        assert_eq!(
            c.mismatches, 0,
            "{:?} differs after fusing; first {:x?}",
            c.kernel, c.first
        );
    }
    let generator = GpuGenerator::with_gpu(gpu, 32 * 1024).unwrap();
    let w = work(small_grid(), 0..3000);
    let want = cpu::generate(&w, 2, &Control::new()).unwrap();
    let got = generator.generate(&w, &Control::new()).unwrap();
    assert!(want == got, "fused shaders changed the counts");
    let log = log.lock().unwrap();
    let fused: usize = log.iter().map(|f| f.fused.len()).sum();
    let mut distinct: Vec<&String> = log.iter().flat_map(|f| &f.fused).collect();
    distinct.sort();
    distinct.dedup();
    let mut left: Vec<&String> = log.iter().flat_map(|f| &f.not_expressible).collect();
    left.sort();
    left.dedup();
    eprintln!(
        "fused {fused} products into fma over {} compiled sources (kernels and generator), {} distinct: {distinct:?}; not expressible in place: {left:?}",
        log.len(),
        distinct.len(),
    );
    assert!(
        log.len() >= 9,
        "every kernel and both generator entry points were rewritten"
    );

    // The control: the fences removed textually (a call `fence(x)` becomes
    // `(x)`), then the same rewrite. Now products feed additions directly,
    // get fused, and the kernels' bits change.
    let Some(mut gpu) = self::gpu() else { return };
    let count = Arc::new(Mutex::new(0usize));
    let c2 = Arc::clone(&count);
    gpu.set_shader_rewrite(Arc::new(move |src: &str| {
        let unfenced = src
            .replace("fence(", "(")
            .replace("fn (x: f32)", "fn fence(x: f32)");
        let (text, fused) = fuse_products(&unfenced)?;
        *c2.lock().unwrap() += fused.fused.len();
        Ok(text)
    }));
    let checks = selftest::check(&gpu, 4096).unwrap();
    let changed: Vec<_> = checks
        .iter()
        .filter(|c| c.mismatches > 0)
        .map(|c| (c.kernel, c.mismatches))
        .collect();
    eprintln!(
        "without the fences: {} products fused; kernels changed: {changed:?}",
        count.lock().unwrap()
    );
    assert!(
        !changed.is_empty(),
        "the rewrite changed nothing even without fences: it tests nothing"
    );
}
