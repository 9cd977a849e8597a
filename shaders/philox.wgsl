// Counter-based random numbers: the WGSL twin of src/rng.rs.
//
// Philox4x32-10 (Salmon et al., SC 2011) and lanecast's stream layout v1:
// key = (seed lo, seed hi); counter = (block, path lo, path hi, stream).
// Needs math.wgsl (sqrt_p, ln_p, sin_cos_turns, fence) and one of
// mulhi_int64.wgsl (native 64-bit products, where the adapter has
// SHADER_INT64) or mulhi_emulated.wgsl (32-bit operations only): both give
// the same bits.

const PHILOX_M0: u32 = 0xD2511F53u;
const PHILOX_M1: u32 = 0xCD9E8D57u;
const PHILOX_W0: u32 = 0x9E3779B9u;
const PHILOX_W1: u32 = 0xBB67AE85u;

const STREAM_NORMALS: u32 = 0u;
const STREAM_START: u32 = 1u;

// The Philox4x32 block function with 10 rounds.
fn philox4x32_10(counter: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = counter;
    var k = key;
    for (var round = 0u; round < 10u; round = round + 1u) {
        if round > 0u {
            k = k + vec2<u32>(PHILOX_W0, PHILOX_W1);
        }
        let hi0 = mulhi32(PHILOX_M0, c.x);
        let lo0 = PHILOX_M0 * c.x;
        let hi1 = mulhi32(PHILOX_M1, c.z);
        let lo1 = PHILOX_M1 * c.z;
        c = vec4<u32>(hi1 ^ c.y ^ k.x, lo1, hi0 ^ c.w ^ k.y, lo0);
    }
    return c;
}

const U24: f32 = 0x1.000000p-24f; // 2^-24
const U25: f32 = 0x1.000000p-25f; // 2^-25

// A 32-bit word to a uniform in (0, 1] (src/rng.rs: uniform_open01).
fn uniform_open01(x: u32) -> f32 {
    return fence(f32(x >> 8u) * U24) + U25;
}

// Two standard normals from two words by Box–Muller.
fn box_muller(x_radius: u32, x_angle: u32) -> vec2<f32> {
    let u1 = uniform_open01(x_radius);
    let u2 = uniform_open01(x_angle);
    let r = sqrt_p(-2.0 * ln_p(u1));
    let sc = sin_cos_turns(u2);
    return vec2<f32>(r * sc.y, r * sc.x);
}

// Four standard normals from one Philox block (src/rng.rs: normals_from_block).
fn normals_from_block(w: vec4<u32>) -> vec4<f32> {
    let a = box_muller(w.x, w.y);
    let b = box_muller(w.z, w.w);
    return vec4<f32>(a.x, a.y, b.x, b.y);
}

// Normals z[4·block .. 4·block + 4] of the path (lo, hi) under key.
fn path_normals(key: vec2<u32>, path: vec2<u32>, block: u32) -> vec4<f32> {
    return normals_from_block(philox4x32_10(vec4<u32>(block, path.x, path.y, STREAM_NORMALS), key));
}

// The uniform that places the window start inside its covering gap.
fn path_start_uniform(key: vec2<u32>, path: vec2<u32>) -> f32 {
    return uniform_open01(philox4x32_10(vec4<u32>(0u, path.x, path.y, STREAM_START), key).x);
}
