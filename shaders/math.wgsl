// Portable f32 math kernels: the WGSL twins of src/math.rs.
//
// Every kernel here performs the same IEEE-754 additions, subtractions and
// multiplications as its Rust twin, in the same order, with the same
// coefficients (written as hexadecimal floats, so no decimal-to-binary
// rounding can differ between compilers). Those operations are correctly
// rounded on every Vulkan device, so the results are bit-identical to the CPU.
//
// One hazard remains: a shader compiler may contract `a * b + c` into a fused
// multiply-add (SPIR-V allows it unless an operation is marked NoContraction,
// and GPU drivers do it eagerly). A fused result is rounded once instead of
// twice and differs in the last bit. Every product that feeds an addition or
// a subtraction therefore passes through `fence`, which XORs its bits with a
// zero read from a uniform buffer at run time: the compiler cannot see that
// the value is unchanged, so it cannot fuse across it.

struct Fence {
    // Always 0; written by the host. Its only purpose is to be unknown to the
    // shader compiler.
    zero: u32,
}

@group(0) @binding(0) var<uniform> contraction_fence: Fence;

// The product `x`, rounded, and kept out of any fused multiply-add.
fn fence(x: f32) -> f32 {
    return bitcast<f32>(bitcast<u32>(x) ^ contraction_fence.zero);
}

// floor(x) for |x| < 2^23, from a truncating conversion (src/math.rs: floor).
fn floor_t(x: f32) -> f32 {
    let t = f32(i32(x));
    return select(t, t - 1.0, t > x);
}

const LOG2E: f32 = 0x1.715476p0f;     // 1.442695e0
const LN2_HI: f32 = 0x1.630000p-1f;   // 6.933594e-1
const LN2_LO: f32 = -0x1.bd0106p-13f; // -2.1219444e-4
const E3: f32 = 0x1.555556p-3f;       // 1.6666667e-1
const E4: f32 = 0x1.555556p-5f;       // 4.1666668e-2
const E5: f32 = 0x1.111112p-7f;       // 8.333334e-3
const E6: f32 = 0x1.6c16c2p-10f;      // 1.3888889e-3
const E7: f32 = 0x1.a01a02p-13f;      // 1.984127e-4

// e^x for x in [-87, 88]; inputs outside are clamped (src/math.rs: exp).
fn exp_p(x_in: f32) -> f32 {
    let x = clamp(x_in, -87.0, 88.0);
    let k = floor_t(fence(x * LOG2E) + 0.5);
    let r = (x - fence(k * LN2_HI)) - fence(k * LN2_LO);
    var p = E7;
    p = E6 + fence(r * p);
    p = E5 + fence(r * p);
    p = E4 + fence(r * p);
    p = E3 + fence(r * p);
    p = 0.5 + fence(r * p);
    p = 1.0 + fence(r * p);
    p = 1.0 + fence(r * p);
    let scale = bitcast<f32>(u32(i32(k) + 127) << 23u);
    return p * scale;
}

const LN2: f32 = 0x1.62e430p-1f;      // 6.931472e-1
const L1: f32 = -0x1.fffff8p-2f;      // -4.9999988e-1
const L2: f32 = 0x1.555550p-2f;       // 3.3333325e-1
const L3: f32 = -0x1.000428p-2f;      // -2.5001585e-1
const L4: f32 = 0x1.99a476p-3f;       // 2.0002072e-1
const L5: f32 = -0x1.5427a8p-3f;      // -1.6609126e-1
const L6: f32 = 0x1.226874p-3f;       // 1.4180079e-1
const L7: f32 = -0x1.0f2c26p-3f;      // -1.3240843e-1
const L8: f32 = 0x1.087b72p-3f;       // 1.291417e-1
const L9: f32 = -0x1.38e072p-4f;      // -7.638592e-2

// Natural logarithm of a positive normal x (src/math.rs: ln).
fn ln_p(x: f32) -> f32 {
    let bits = bitcast<u32>(x);
    var e = i32((bits >> 23u) & 0xffu) - 127;
    var m_bits = (bits & 0x007fffffu) | 0x3f800000u;
    if m_bits > 0x3fb504f3u {
        m_bits = m_bits - 0x00800000u;
        e = e + 1;
    }
    let f = bitcast<f32>(m_bits) - 1.0;
    var q = L9;
    q = L8 + fence(f * q);
    q = L7 + fence(f * q);
    q = L6 + fence(f * q);
    q = L5 + fence(f * q);
    q = L4 + fence(f * q);
    q = L3 + fence(f * q);
    q = L2 + fence(f * q);
    q = L1 + fence(f * q);
    q = 1.0 + fence(f * q);
    return fence(f * q) + fence(f32(e) * LN2);
}

// Square root of a positive normal x by three Newton steps on the
// reciprocal square root (src/math.rs: sqrt).
fn sqrt_p(x: f32) -> f32 {
    var y = bitcast<f32>(0x5f3759dfu - (bitcast<u32>(x) >> 1u));
    let half_x = 0.5 * x;
    y = y * (1.5 - fence(half_x * y * y));
    y = y * (1.5 - fence(half_x * y * y));
    y = y * (1.5 - fence(half_x * y * y));
    return x * y;
}

const HALF_PI: f32 = 0x1.921fb6p0f;   // 1.5707964e0
const S3: f32 = -0x1.555556p-3f;      // -1.6666667e-1
const S5: f32 = 0x1.111112p-7f;       // 8.333334e-3
const S7: f32 = -0x1.a01a02p-13f;     // -1.984127e-4
const S9: f32 = 0x1.71de3cp-19f;      // 2.755732e-6
const C4: f32 = 0x1.555556p-5f;       // 4.1666668e-2
const C6: f32 = -0x1.6c16c2p-10f;     // -1.3888889e-3
const C8: f32 = 0x1.a01a02p-16f;      // 2.4801588e-5
const C10: f32 = -0x1.27e4fcp-22f;    // -2.755732e-7

// (sin 2πt, cos 2πt) for t in [0, 1] (src/math.rs: sin_cos_turns).
fn sin_cos_turns(t: f32) -> vec2<f32> {
    let t4 = t * 4.0;
    let q = floor_t(t4 + 0.5);
    let r = t4 - q;
    let x = r * HALF_PI;
    let x2 = x * x;
    var s = S9;
    s = S7 + fence(x2 * s);
    s = S5 + fence(x2 * s);
    s = S3 + fence(x2 * s);
    s = 1.0 + fence(x2 * s);
    s = x * s;
    var c = C10;
    c = C8 + fence(x2 * c);
    c = C6 + fence(x2 * c);
    c = C4 + fence(x2 * c);
    c = -0.5 + fence(x2 * c);
    c = 1.0 + fence(x2 * c);
    switch i32(q) & 3 {
        case 0: { return vec2<f32>(s, c); }
        case 1: { return vec2<f32>(c, -s); }
        case 2: { return vec2<f32>(-s, -c); }
        default: { return vec2<f32>(-c, s); }
    }
}
