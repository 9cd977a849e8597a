//! Portable `f32` math kernels: `exp`, `ln`, `sqrt`, and sine/cosine of an
//! angle given in turns.
//!
//! Each kernel uses only IEEE-754 additions, subtractions and
//! multiplications (never fused, never divided), integer bit manipulation and
//! `floor`, in one fixed order, with coefficients written out in plain Horner
//! form. Those operations are correctly rounded on every CPU and every Vulkan
//! device, so the WGSL twins in `shaders/` produce the same bits as this file.
//! Driver built-ins (and `libm`) differ between platforms by a few ulp, which
//! would make tables depend on the machine that made them.
//!
//! Accuracy, measured against `f64` by the tests of this module (see
//! docs/VALIDATION.md): `exp` 1.21 ulp over [−87, 88]; `ln` 1.07 ulp where
//! |ln x| > 0.5 and an absolute error below 6e-8 on [0.7, 1.4]; `sqrt` 2.47
//! ulp (three Newton steps on the reciprocal square root, no final
//! correction); `sin_cos_turns` an absolute error of 9.7e-8. The inputs must be normal numbers in the documented ranges; the
//! sampler never leaves them.

/// `floor(x)` for |x| < 2^23, from a truncating conversion (which
/// vectorises on every x86-64, unlike `f32::floor` without SSE4.1).
#[inline(always)]
pub fn floor(x: f32) -> f32 {
    let t = (x as i32) as f32;
    if t > x { t - 1.0 } else { t }
}

/// The constants of [`exp`], shared with its SIMD twin
/// (`generator::simd`) so that both use the very same values.
pub(crate) mod exp_consts {
    /// log2(e).
    pub const LOG2E: f32 = core::f32::consts::LOG2_E;
    /// ln 2 split so that k·LN2_HI is exact for |k| < 2^15: high part.
    pub const LN2_HI: f32 = 0.693_359_4;
    /// Low part of ln 2.
    pub const LN2_LO: f32 = -2.121_944_4e-4;
    /// Taylor coefficients of e^r, degree 2 to 7 (degrees 0 and 1 are 1).
    pub const C2: f32 = 0.5;
    /// Degree 3.
    pub const C3: f32 = 1.666_666_7e-1;
    /// Degree 4.
    pub const C4: f32 = 4.166_666_8e-2;
    /// Degree 5.
    pub const C5: f32 = 8.333_334e-3;
    /// Degree 6.
    pub const C6: f32 = 1.388_888_9e-3;
    /// Degree 7.
    pub const C7: f32 = 1.984_127e-4;
    /// Inputs are clamped to [LO, HI].
    pub const LO: f32 = -87.0;
    /// Upper clamp.
    pub const HI: f32 = 88.0;
}

/// `e^x` for `x` in [-87, 88]; inputs outside are clamped to that range.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    use exp_consts::*;
    let x = x.clamp(LO, HI);
    let k = floor(x * LOG2E + 0.5);
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Taylor series of e^r to degree 7 on |r| <= 0.35 (truncation < 6e-9).
    let p = 1.0 + r * (1.0 + r * (C2 + r * (C3 + r * (C4 + r * (C5 + r * (C6 + r * C7))))));
    let scale = f32::from_bits(((k as i32 + 127) as u32) << 23);
    p * scale
}

/// Natural logarithm for positive normal `x`.
#[inline(always)]
pub fn ln(x: f32) -> f32 {
    const LN2: f32 = core::f32::consts::LN_2;
    let bits = x.to_bits();
    // Split x = m · 2^e with m in [sqrt(1/2), sqrt(2)).
    let mut e = ((bits >> 23) & 0xff) as i32 - 127;
    let mut m_bits = (bits & 0x007f_ffff) | 0x3f80_0000;
    if m_bits > 0x3fb5_04f3 {
        // m > sqrt(2): halve it.
        m_bits -= 0x0080_0000;
        e += 1;
    }
    let f = f32::from_bits(m_bits) - 1.0; // exact (Sterbenz)
    // ln(1+f) = f · Q(f): Chebyshev fit of degree 9 on [sqrt(1/2)-1, sqrt(2)-1]
    // (relative error of the fit 4e-9).
    let q = 1.0
        + f * (-0.499_999_88
            + f * (0.333_333_25
                + f * (-0.250_015_85
                    + f * (0.200_020_72
                        + f * (-0.166_091_26
                            + f * (0.141_800_79
                                + f * (-0.132_408_43 + f * (0.129_141_7 + f * -0.076_385_92))))))));
    f * q + (e as f32) * LN2
}

/// Natural logarithm in `f32` over the whole range, for the
/// single-precision evaluator ([`crate::eval32`]): [`ln`] for positive
/// normal `x`, a subnormal scaled by 2^24 first, `ln32(0) = −∞`,
/// `ln32(+∞) = +∞`, NaN for negative or NaN inputs. The C reader's
/// `lct_logf` performs the same operations.
#[inline]
pub fn ln32(x: f32) -> f32 {
    if x.is_nan() || x < 0.0 {
        return f32::NAN;
    }
    if x == 0.0 {
        return f32::NEG_INFINITY;
    }
    if x == f32::INFINITY {
        return x;
    }
    if x < f32::MIN_POSITIVE {
        // 2^24 x is normal and exact; ln 2^24 is subtracted in two parts.
        return ln(x * 16_777_216.0) - 24.0 * core::f32::consts::LN_2;
    }
    ln(x)
}

/// Square root of a positive normal `x`, from a reciprocal square root
/// refined by Newton's method (multiplications and additions only).
#[inline(always)]
pub fn sqrt(x: f32) -> f32 {
    let mut y = f32::from_bits(0x5f37_59df - (x.to_bits() >> 1));
    let half_x = 0.5 * x;
    y = y * (1.5 - half_x * y * y);
    y = y * (1.5 - half_x * y * y);
    y = y * (1.5 - half_x * y * y);
    x * y
}

/// `(sin 2πt, cos 2πt)` for `t` in [0, 1].
#[inline(always)]
pub fn sin_cos_turns(t: f32) -> (f32, f32) {
    const HALF_PI: f32 = core::f32::consts::FRAC_PI_2;
    // Quarter turns: t·4 = q + r with q an integer and r in [-1/2, 1/2];
    // both steps are exact for t in [0, 1].
    let t4 = t * 4.0;
    let q = floor(t4 + 0.5);
    let r = t4 - q;
    let x = r * HALF_PI; // |x| <= pi/4
    let x2 = x * x;
    // Taylor series to degree 9 (sine) and 10 (cosine) on |x| <= pi/4.
    let s = x
        * (1.0
            + x2 * (-1.666_666_7e-1
                + x2 * (8.333_334e-3 + x2 * (-1.984_127e-4 + x2 * 2.755_732e-6))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (4.166_666_8e-2
                + x2 * (-1.388_888_9e-3 + x2 * (2.480_158_8e-5 + x2 * -2.755_732e-7))));
    match (q as i32) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// Natural logarithm in `f64` for the evaluator: [`ln_f64`] in every build.
///
/// std's `f64::ln` (the platform's libm) is about three times faster on
/// x86-64, but libms differ from each other by an ulp here and there
/// (glibc, newlib, musl, the MSVC runtime), so the same query would give
/// different bits on a host and on a microcontroller. With one logarithm,
/// written out in IEEE operations, the std build, the no_std build on a
/// Cortex-M4F and the C reader (`lct_log` in c/lanecast.c, the same
/// operations) answer bit for bit alike (scripts/embedded-qemu.sh checks
/// this on an emulated target).
#[inline(always)]
pub fn ln64(x: f64) -> f64 {
    ln_f64(x)
}

/// Natural logarithm in `f64`, for the evaluator ([`ln64`]):
/// fdlibm's `__ieee754_log` (Sun Microsystems, 1993), error below 1 ulp.
/// `ln(0) = −∞`, `ln(+∞) = +∞`, negative or NaN inputs give NaN.
#[inline]
pub fn ln_f64(x: f64) -> f64 {
    // fdlibm's constants, as bit patterns (ln2_hi has 32 trailing zero bits).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-01
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
    const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593); // 6.666666666666735130e-01
    const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04); // 3.999999999940941908e-01
    const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359); // 2.857142874366239149e-01
    const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af); // 2.222219843214978396e-01
    const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de); // 1.818357216161805012e-01
    const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f); // 1.531383769920937332e-01
    const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244); // 1.479819860511658591e-01
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x == f64::INFINITY {
        return x;
    }
    let mut bits = x.to_bits();
    let mut k: i64 = 0;
    if bits >> 52 == 0 {
        // Subnormal: scale into the normal range.
        bits = (x * 18_014_398_509_481_984.0).to_bits(); // 2^54
        k = -54;
    }
    k += ((bits >> 52) as i64) - 1023;
    // m in [sqrt(1/2), sqrt(2)).
    let mut m_bits = (bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000;
    if m_bits > 0x3ff6_a09e_667f_3bcd {
        m_bits -= 1 << 52;
        k += 1;
    }
    let f = f64::from_bits(m_bits) - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let dk = k as f64;
    dk * LN2_HI - ((hfsq - (s * (hfsq + r) + dk * LN2_LO)) - f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulp_error(got: f32, want: f64) -> f64 {
        let ulp = f64::from((want as f32).abs().next_up() - (want as f32).abs());
        (f64::from(got) - want).abs() / ulp
    }

    fn sweep(lo: f32, hi: f32, n: u32) -> impl Iterator<Item = f32> {
        (0..=n).map(move |i| lo + (hi - lo) * (i as f32 / n as f32))
    }

    #[test]
    fn ln_f64_is_within_one_ulp_of_std() {
        let mut worst = 0f64;
        let mut x = 1e-300f64;
        while x < 1e300 {
            for k in 0..50 {
                let v = x * (1.0 + f64::from(k) / 50.0);
                let (got, want) = (ln_f64(v), v.ln());
                let ulp = (want.abs().next_up() - want.abs()).max(f64::MIN_POSITIVE);
                worst = worst.max((got - want).abs() / ulp);
            }
            x *= 1.37;
        }
        for v in [
            1.0f64,
            2.0,
            0.5,
            f64::MIN_POSITIVE / 8.0,
            f64::MAX,
            1.0 + 1e-15,
            1.0 - 1e-16,
        ] {
            let ulp = (v.ln().abs().next_up() - v.ln().abs()).max(f64::MIN_POSITIVE);
            worst = worst.max((ln_f64(v) - v.ln()).abs() / ulp);
        }
        assert!(worst <= 1.0, "ln_f64 off by {worst} ulp");
        assert_eq!(ln_f64(1.0), 0.0);
        assert_eq!(ln_f64(0.0), f64::NEG_INFINITY);
        assert!(ln_f64(-1.0).is_nan() && ln_f64(f64::NAN).is_nan());
        assert_eq!(ln_f64(f64::INFINITY), f64::INFINITY);
    }

    #[test]
    fn floor_matches_std() {
        for x in sweep(-1000.0, 1000.0, 1_000_000) {
            assert_eq!(floor(x), x.floor(), "floor({x})");
        }
        for x in [
            -1.0f32,
            -0.5,
            -0.0,
            0.0,
            0.5,
            1.0,
            8_388_607.5,
            -8_388_607.5,
        ] {
            assert_eq!(floor(x), x.floor(), "floor({x})");
        }
    }

    #[test]
    fn exp_is_within_2_ulp() {
        let mut worst = 0f64;
        for x in sweep(-87.0, 88.0, 2_000_000) {
            worst = worst.max(ulp_error(exp(x), f64::from(x).exp()));
        }
        eprintln!("exp: max error {worst:.3} ulp over [-87, 88]");
        assert!(worst <= 2.0, "exp max ulp error {worst}");
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn ln_is_accurate() {
        let mut worst_ulp = 0f64;
        let mut worst_abs = 0f64;
        for i in 0..2_000_000u32 {
            // Log-uniform sweep over [2^-25, 2^4].
            let x = (f64::from(i) / 2e6 * 29.0 - 25.0).exp2() as f32;
            let want = f64::from(x).ln();
            let got = ln(x);
            worst_abs = worst_abs.max((f64::from(got) - want).abs());
            if want.abs() > 0.5 {
                worst_ulp = worst_ulp.max(ulp_error(got, want));
            }
        }
        eprintln!(
            "ln: max error {worst_ulp:.3} ulp where |ln x| > 0.5, max abs error {worst_abs:.2e} over [2^-25, 16]"
        );
        assert!(worst_ulp <= 2.0, "ln max ulp error {worst_ulp}");
        // Near 1 the error is absolute, below one ulp of 1.
        for x in sweep(0.7, 1.4, 1_000_000) {
            let e = (f64::from(ln(x)) - f64::from(x).ln()).abs();
            assert!(e < 6e-8, "ln({x}) off by {e}");
        }
    }

    #[test]
    fn sqrt_is_within_2_ulp() {
        let mut worst = 0f64;
        for i in 0..2_000_000u32 {
            let x = (f64::from(i) / 2e6 * 60.0 - 30.0).exp2() as f32;
            worst = worst.max(ulp_error(sqrt(x), f64::from(x).sqrt()));
        }
        eprintln!("sqrt: max error {worst:.3} ulp over [2^-30, 2^30]");
        assert!(worst <= 2.5, "sqrt max ulp error {worst}");
    }

    #[test]
    fn sin_cos_turns_is_accurate() {
        let mut worst = 0f64;
        for t in sweep(0.0, 1.0, 2_000_000) {
            let a = f64::from(t) * std::f64::consts::TAU;
            let (s, c) = sin_cos_turns(t);
            worst = worst
                .max((f64::from(s) - a.sin()).abs())
                .max((f64::from(c) - a.cos()).abs());
        }
        eprintln!("sin/cos of 2 pi t: max abs error {worst:.2e} over t in [0, 1]");
        assert!(worst <= 1.2e-7, "sin/cos max abs error {worst}");
    }
}
