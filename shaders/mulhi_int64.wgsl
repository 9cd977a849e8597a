// High 32 bits of the 64-bit product a·b with a native 64-bit
// multiplication (needs wgpu's SHADER_INT64; mulhi_emulated.wgsl is the
// fallback with the same bits).

fn mulhi32(a: u32, b: u32) -> u32 {
    return u32((u64(a) * u64(b)) >> 32u);
}
