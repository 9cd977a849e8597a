// The table generator: the WGSL twin of src/generator/kernel.rs.
//
// One workgroup takes one σ value and a group of paths. Each invocation
// walks its paths along the standard traffic stream exactly as the CPU
// kernel does (same draws, same f32 operations, same order), once, through
// every window. The windows are visited in blocks that fit a histogram in
// workgroup memory: the walks stop at each block's end with their state
// kept, the workgroup adds its histogram to the global one (once per
// non-empty bin), clears it, and the walks resume. So every headway is
// drawn once per (path, σ), as on the CPU. Integer counts add exactly, so
// the result does not depend on how the work was split.
//
// Needs math.wgsl and philox.wgsl. The host replaces the `const` lines
// marked HOST with the adapter's values.

const WORKGROUP_SIZE: u32 = 256u; // HOST
const LOCAL_WORDS: u32 = 8192u; // HOST
const PATHS_PER_INVOCATION: u32 = 8u; // HOST

// The largest finite f32: a window end that no vehicle lies beyond.
const BEYOND: f32 = 0x1.fffffep+127f;

struct Params {
    // RNG key: the seed's low and high words.
    seed_lo: u32,
    seed_hi: u32,
    // Index of the first path of this dispatch.
    path_base_lo: u32,
    path_base_hi: u32,
    // Paths in this dispatch.
    path_count: u32,
    // Paths per workgroup (workgroup id y selects the group).
    paths_per_group: u32,
    // Windows of the grid, and windows per block.
    n_windows: u32,
    window_block: u32,
    // Blocks of windows (each workgroup visits all of them in turn).
    n_blocks: u32,
    // d values (bins = n_d + 1).
    n_d: u32,
    // Global index of the first σ of this dispatch, and of the first σ the
    // bound histogram holds.
    sigma_first: u32,
    hist_sigma_first: u32,
    // For the bin guess only: the first d value and 1 / d step.
    d_start: f32,
    d_inv_step: f32,
    // Blocks of four normals per path held in normal_cache (0: none), and
    // the cache's stride between blocks (paths it holds per block).
    cache_blocks: u32,
    cache_stride: u32,
    // Half-width in bins of the band around bin edges where the exact
    // comparisons decide the bin.
    bin_eps: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(1) var<uniform> params: Params;
// Window lengths e^(−μ) on the standard stream, ascending.
@group(0) @binding(2) var<storage, read> window_len: array<f32>;
// 1 / window length (bin guess only).
@group(0) @binding(3) var<storage, read> window_inv_len: array<f32>;
// σ values of the grid.
@group(0) @binding(4) var<storage, read> sigma_values: array<f32>;
// d values of the grid.
@group(0) @binding(5) var<storage, read> d_values: array<f32>;
// Counts per (σ, window, bin), bin fastest, for the σ range of this buffer.
@group(0) @binding(6) var<storage, read_write> histogram: array<atomic<u32>>;
// Headways drawn and normals generated, as 64-bit counts:
// (draws lo, draws hi, normals lo, normals hi).
@group(0) @binding(7) var<storage, read_write> draws: array<atomic<u32>, 4>;

// The first cache_blocks blocks of normals of every path of this batch,
// block-major (block · cache_stride + path): filled once by fill_normals and
// read by the walks of every σ, as the CPU shares its normals between σ.
@group(0) @binding(8) var<storage, read_write> normal_cache: array<vec4<f32>>;

var<workgroup> local_hist: array<atomic<u32>, LOCAL_WORDS>;
var<workgroup> local_draws: atomic<u32>;
var<workgroup> local_normals: atomic<u32>;

// The bin of largest gap g in window k: j + 1 for the largest j with
// d_j · len_k ≤ g, or 0 (src/generator/kernel.rs: Windows::bin).
//
// The quotient x = (g / L − d₀) / Δd gives the bin directly, floor(x) + 1
// clamped, when it is further than bin_eps from an integer: its rounding
// error is far below that margin (src/generator/kernel.rs: Windows::bin_eps),
// so the exact comparisons would agree. Otherwise they decide.
fn gap_bin(k: u32, l: f32, g: f32) -> u32 {
    let n = params.n_d;
    let x = fence(fence(fence(g * window_inv_len[k]) - params.d_start) * params.d_inv_step);
    let f = floor_t(x);
    let frac = x - f;
    if frac >= params.bin_eps && frac <= 1.0 - params.bin_eps && abs(x) < 4194304.0 {
        return u32(clamp(f + 1.0, 0.0, f32(n)));
    }
    var b = u32(clamp(f + 1.0, 0.0, f32(n)));
    while b < n && d_values[b] * l <= g {
        b = b + 1u;
    }
    while b > 0u && d_values[b - 1u] * l > g {
        b = b - 1u;
    }
    return b;
}

// The state of one path's walk at one σ, carried from one block of windows
// to the next (src/generator/kernel.rs: walk_one's variables).
struct Walk {
    // Next vehicle, last vehicle at or before the current window end, the
    // largest gap up to `prev`, and the gap that ends at `pos`.
    pos: f32,
    prev: f32,
    run_max: f32,
    gap_to_pos: f32,
    // Next window, index of the next normal, headways drawn so far.
    k: u32,
    next: u32,
    drawn: u32,
    _pad: u32,
    // Normals z[4·(next / 4) ..][..4] (the block that `next` reads from).
    z: vec4<f32>,
}

// Normals z[4·block ..][..4] of path `path` (number p of this batch): from
// the cache when it holds them, else computed.
fn normals_of(p: u32, path: vec2<u32>, block: u32) -> vec4<f32> {
    if block < params.cache_blocks {
        return normal_cache[block * params.cache_stride + p];
    }
    return path_normals(vec2<u32>(params.seed_lo, params.seed_hi), path, block);
}

// Fills normal_cache for the paths of this batch (one invocation a path).
@compute @workgroup_size(WORKGROUP_SIZE)
fn fill_normals(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if p >= params.path_count {
        return;
    }
    let key = vec2<u32>(params.seed_lo, params.seed_hi);
    let path = path_index(p);
    for (var b = 0u; b < params.cache_blocks; b = b + 1u) {
        normal_cache[b * params.cache_stride + p] = path_normals(key, path, b);
    }
}

// The walk of path `path` (number p of this batch) at σ before its first
// window.
fn walk_start(p: u32, path: vec2<u32>, sigma: f32) -> Walk {
    let key = vec2<u32>(params.seed_lo, params.seed_hi);
    let u = path_start_uniform(key, path);
    let z = normals_of(p, path, 0u);
    let h0 = exp_p(fence(sigma * sigma) + fence(sigma * z.x));
    // The first vehicle; the product feeds later subtractions (L − prev).
    let pos = fence(u * h0);
    return Walk(pos, 0.0, 0.0, pos, 0u, 1u, 1u, 0u, z);
}

// Continues the walk `st` of path `path` at σ through windows up to k1,
// counting windows [k0, k1) into local_hist. The same sequence of steps as
// the CPU's walk, cut at window k1 and resumed there by the next call.
fn walk_block(st: ptr<function, Walk>, p: u32, path: vec2<u32>, sigma: f32, k0: u32, k1: u32) {
    let bins = params.n_d + 1u;
    var pos = (*st).pos;
    var prev = (*st).prev;
    var run_max = (*st).run_max;
    var gap_to_pos = (*st).gap_to_pos;
    var k = (*st).k;
    var next = (*st).next;
    var drawn = (*st).drawn;
    var z = (*st).z;
    // The current window's length, kept in a register: past the block it
    // is the largest f32, which no vehicle lies beyond.
    var len_k = BEYOND;
    if k < k1 {
        len_k = window_len[k];
    }
    loop {
        while len_k < pos {
            let g = max(run_max, len_k - prev);
            atomicAdd(&local_hist[(k - k0) * bins + gap_bin(k, len_k, g)], 1u);
            k = k + 1u;
            len_k = BEYOND;
            if k < k1 {
                len_k = window_len[k];
            }
        }
        if k == k1 {
            break;
        }
        run_max = max(run_max, gap_to_pos);
        prev = pos;
        let slot = next & 3u;
        if slot == 0u {
            z = normals_of(p, path, next >> 2u);
        }
        let h = exp_p(fence(sigma * z[slot]));
        next = next + 1u;
        drawn = drawn + 1u;
        pos = prev + h;
        gap_to_pos = h;
    }
    *st = Walk(pos, prev, run_max, gap_to_pos, k, next, drawn, 0u, z);
}

// The 64-bit index of path `p` of this dispatch.
fn path_index(p: u32) -> vec2<u32> {
    let lo = params.path_base_lo + p;
    let hi = params.path_base_hi + select(0u, 1u, lo < p);
    return vec2<u32>(lo, hi);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn generate(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let s = params.sigma_first + wid.x;
    let sigma = sigma_values[s];
    let bins = params.n_d + 1u;
    let group_first = wid.y * params.paths_per_group;
    let group_end = min(group_first + params.paths_per_group, params.path_count);

    // Each invocation walks PATHS_PER_INVOCATION paths, once each, through
    // every block of windows; their states wait in `walks` between blocks.
    var walks: array<Walk, PATHS_PER_INVOCATION>;
    for (var i = 0u; i < PATHS_PER_INVOCATION; i = i + 1u) {
        let p = group_first + lid + i * WORKGROUP_SIZE;
        if p < group_end {
            walks[i] = walk_start(p, path_index(p), sigma);
        }
    }
    if lid == 0u {
        atomicStore(&local_draws, 0u);
        atomicStore(&local_normals, 0u);
    }

    for (var block = 0u; block < params.n_blocks; block = block + 1u) {
        let k0 = block * params.window_block;
        let k1 = min(k0 + params.window_block, params.n_windows);
        let n_local = (k1 - k0) * bins;
        for (var i = lid; i < n_local; i = i + WORKGROUP_SIZE) {
            atomicStore(&local_hist[i], 0u);
        }
        workgroupBarrier();
        for (var i = 0u; i < PATHS_PER_INVOCATION; i = i + 1u) {
            let p = group_first + lid + i * WORKGROUP_SIZE;
            if p < group_end {
                var st = walks[i];
                walk_block(&st, p, path_index(p), sigma, k0, k1);
                walks[i] = st;
            }
        }
        workgroupBarrier();
        let hist_base = ((s - params.hist_sigma_first) * params.n_windows + k0) * bins;
        for (var i = lid; i < n_local; i = i + WORKGROUP_SIZE) {
            let v = atomicLoad(&local_hist[i]);
            if v != 0u {
                atomicAdd(&histogram[hist_base + i], v);
            }
        }
        workgroupBarrier();
    }

    var drawn = 0u;
    var normals = 0u;
    for (var i = 0u; i < PATHS_PER_INVOCATION; i = i + 1u) {
        let p = group_first + lid + i * WORKGROUP_SIZE;
        if p < group_end {
            let d = walks[i].drawn;
            drawn = drawn + d;
            // Blocks of four normals read: the first, then one at every
            // multiple of four among the headway indices 1..d-1; those past
            // the cache were computed here.
            let blocks = 1u + (d - 1u) / 4u;
            normals = normals + 4u * (blocks - min(blocks, params.cache_blocks));
        }
    }
    atomicAdd(&local_draws, drawn);
    atomicAdd(&local_normals, normals);
    workgroupBarrier();
    if lid == 0u {
        add64(0u, atomicLoad(&local_draws));
        add64(2u, atomicLoad(&local_normals));
    }
}

// Adds v to the 64-bit count draws[i], draws[i + 1] (lo, hi).
fn add64(i: u32, v: u32) {
    let old = atomicAdd(&draws[i], v);
    if old + v < old {
        atomicAdd(&draws[i + 1u], 1u);
    }
}
