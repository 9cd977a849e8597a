// Entry points that apply one kernel of math.wgsl or philox.wgsl to every
// element of an input buffer, so that the host can compare the results bit
// for bit with the CPU twins (src/generator/gpu/selftest.rs).
//
// Inputs and outputs are raw 32-bit words; floats travel as their bits.

@group(0) @binding(1) var<storage, read> input: array<u32>;
@group(0) @binding(2) var<storage, read_write> output: array<u32>;

fn f(i: u32) -> f32 {
    return bitcast<f32>(input[i]);
}

fn put(i: u32, x: f32) {
    output[i] = bitcast<u32>(x);
}

@compute @workgroup_size(64)
fn exp_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i < arrayLength(&output) { put(i, exp_p(f(i))); }
}

@compute @workgroup_size(64)
fn ln_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i < arrayLength(&output) { put(i, ln_p(f(i))); }
}

@compute @workgroup_size(64)
fn sqrt_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i < arrayLength(&output) { put(i, sqrt_p(f(i))); }
}

@compute @workgroup_size(64)
fn floor_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i < arrayLength(&output) { put(i, floor_t(f(i))); }
}

@compute @workgroup_size(64)
fn sin_cos_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if 2u * i < arrayLength(&output) {
        let sc = sin_cos_turns(f(i));
        put(2u * i, sc.x);
        put(2u * i + 1u, sc.y);
    }
}

@compute @workgroup_size(64)
fn uniform_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i < arrayLength(&output) { put(i, uniform_open01(input[i])); }
}

// Input: counter (4 words) and key (2 words) per item; output: 4 words.
@compute @workgroup_size(64)
fn philox_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if 4u * i < arrayLength(&output) {
        let b = 6u * i;
        let r = philox4x32_10(
            vec4<u32>(input[b], input[b + 1u], input[b + 2u], input[b + 3u]),
            vec2<u32>(input[b + 4u], input[b + 5u]),
        );
        output[4u * i] = r.x;
        output[4u * i + 1u] = r.y;
        output[4u * i + 2u] = r.z;
        output[4u * i + 3u] = r.w;
    }
}

// Input: one Philox block (4 words) per item; output: its 4 normals.
@compute @workgroup_size(64)
fn normals_kernel(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if 4u * i < arrayLength(&output) {
        let b = 4u * i;
        let z = normals_from_block(vec4<u32>(input[b], input[b + 1u], input[b + 2u], input[b + 3u]));
        put(b, z.x);
        put(b + 1u, z.y);
        put(b + 2u, z.z);
        put(b + 3u, z.w);
    }
}
