// The table generator: the WGSL twin of src/generator/kernel.rs.
//
// One workgroup takes one σ value and one block of consecutive windows
// (μ values), and a group of paths. Each invocation walks its paths along
// the standard traffic stream exactly as the CPU kernel does (same draws,
// same f32 operations, same order), far enough to pass the longest window
// of its block, and counts each window's largest-gap bin in a histogram in
// workgroup memory. At the end the workgroup adds its histogram to the
// global one, once per non-empty bin. Integer counts add exactly, so the
// result does not depend on how the work was split.
//
// Needs math.wgsl and philox.wgsl. The host replaces the two `const` lines
// marked HOST with the adapter's values.

const WORKGROUP_SIZE: u32 = 256u; // HOST
const LOCAL_WORDS: u32 = 8192u; // HOST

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
    // Blocks of windows (workgroup id x = block + blocks · σ).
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
    _pad0: u32,
    _pad1: u32,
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
// Headways drawn along the longest windows, as a 64-bit count (lo, hi).
@group(0) @binding(7) var<storage, read_write> draws: array<atomic<u32>, 2>;

var<workgroup> local_hist: array<atomic<u32>, LOCAL_WORDS>;
var<workgroup> local_draws: atomic<u32>;

// The bin of largest gap g in window k: j + 1 for the largest j with
// d_j · len_k ≤ g, or 0 (src/generator/kernel.rs: Windows::bin).
fn gap_bin(k: u32, g: f32) -> u32 {
    let n = params.n_d;
    let l = window_len[k];
    let guess = floor_t(fence(fence(g * window_inv_len[k]) - params.d_start) * params.d_inv_step) + 1.0;
    var b = u32(clamp(guess, 0.0, f32(n)));
    while b < n && d_values[b] * l <= g {
        b = b + 1u;
    }
    while b > 0u && d_values[b - 1u] * l > g {
        b = b - 1u;
    }
    return b;
}

// Walks path `path` at σ over windows [k0, k1), counting into local_hist.
// Returns the headways drawn.
fn walk(path: vec2<u32>, sigma: f32, k0: u32, k1: u32) -> u32 {
    let key = vec2<u32>(params.seed_lo, params.seed_hi);
    let bins = params.n_d + 1u;
    let u = path_start_uniform(key, path);
    var z = path_normals(key, path, 0u);
    let h0 = exp_p(fence(sigma * sigma) + fence(sigma * z.x));
    var pos = u * h0;
    var gap_to_pos = pos;
    var prev = 0.0;
    var run_max = 0.0;
    var k = 0u;
    var next = 1u;
    var drawn = 1u;
    loop {
        while k < k1 && window_len[k] < pos {
            if k >= k0 {
                let g = max(run_max, window_len[k] - prev);
                atomicAdd(&local_hist[(k - k0) * bins + gap_bin(k, g)], 1u);
            }
            k = k + 1u;
        }
        if k == k1 {
            break;
        }
        run_max = max(run_max, gap_to_pos);
        prev = pos;
        let slot = next & 3u;
        if slot == 0u {
            z = path_normals(key, path, next >> 2u);
        }
        let h = exp_p(fence(sigma * z[slot]));
        next = next + 1u;
        drawn = drawn + 1u;
        pos = prev + h;
        gap_to_pos = h;
    }
    return drawn;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn generate(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let block = wid.x % params.n_blocks;
    let s_local = wid.x / params.n_blocks;
    let s = params.sigma_first + s_local;
    let sigma = sigma_values[s];
    let k0 = block * params.window_block;
    let k1 = min(k0 + params.window_block, params.n_windows);
    let bins = params.n_d + 1u;
    let n_local = (k1 - k0) * bins;

    for (var i = lid; i < n_local; i = i + WORKGROUP_SIZE) {
        atomicStore(&local_hist[i], 0u);
    }
    if lid == 0u {
        atomicStore(&local_draws, 0u);
    }
    workgroupBarrier();

    let group_first = wid.y * params.paths_per_group;
    let group_end = min(group_first + params.paths_per_group, params.path_count);
    var drawn = 0u;
    for (var p = group_first + lid; p < group_end; p = p + WORKGROUP_SIZE) {
        // 64-bit path index = base + p.
        let lo = params.path_base_lo + p;
        let hi = params.path_base_hi + select(0u, 1u, lo < p);
        drawn = drawn + walk(vec2<u32>(lo, hi), sigma, k0, k1);
    }
    if k1 == params.n_windows {
        // Only the block with the longest windows walks as far as the CPU
        // does, so its draws are the table's draws.
        atomicAdd(&local_draws, drawn);
    }
    workgroupBarrier();

    let hist_base = ((s - params.hist_sigma_first) * params.n_windows + k0) * bins;
    for (var i = lid; i < n_local; i = i + WORKGROUP_SIZE) {
        let v = atomicLoad(&local_hist[i]);
        if v != 0u {
            atomicAdd(&histogram[hist_base + i], v);
        }
    }
    if lid == 0u {
        let v = atomicLoad(&local_draws);
        let old = atomicAdd(&draws[0], v);
        if old + v < old {
            atomicAdd(&draws[1], 1u);
        }
    }
}
