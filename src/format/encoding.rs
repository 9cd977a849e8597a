//! Payload encodings: one encoder and one decoder per encoding.

/// How the payload stores each entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Encoding {
    /// IEEE-754 binary32 probability.
    F32,
    /// IEEE-754 binary16 probability (step 4.9e-4 just below 1).
    F16,
    /// `round(p · 65535)` as u16 (step 1.5e-5 everywhere).
    Unorm16,
    /// Raw u32 count of successful paths out of `path_end − path_start`;
    /// partial runs in this encoding merge exactly.
    Counts,
    /// `round(p · 255)` as u8 (step 3.9e-3): for small embedded tables
    /// (`lanecast export`).
    Unorm8,
}

impl Encoding {
    /// The code stored in the header.
    pub fn code(self) -> u32 {
        match self {
            Encoding::F32 => 0,
            Encoding::F16 => 1,
            Encoding::Unorm16 => 2,
            Encoding::Counts => 3,
            Encoding::Unorm8 => 4,
        }
    }

    /// The encoding of a header code.
    pub fn from_code(code: u32) -> Option<Encoding> {
        Some(match code {
            0 => Encoding::F32,
            1 => Encoding::F16,
            2 => Encoding::Unorm16,
            3 => Encoding::Counts,
            4 => Encoding::Unorm8,
            _ => return None,
        })
    }

    /// Bytes per entry.
    pub fn entry_size(self) -> usize {
        match self {
            Encoding::Unorm8 => 1,
            Encoding::F16 | Encoding::Unorm16 => 2,
            Encoding::F32 | Encoding::Counts => 4,
        }
    }

    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::F32 => "f32",
            Encoding::F16 => "f16",
            Encoding::Unorm16 => "unorm16",
            Encoding::Counts => "counts",
            Encoding::Unorm8 => "unorm8",
        }
    }

    /// The encoding of a command-line name.
    pub fn from_name(name: &str) -> Option<Encoding> {
        [
            Encoding::F32,
            Encoding::F16,
            Encoding::Unorm16,
            Encoding::Counts,
            Encoding::Unorm8,
        ]
        .into_iter()
        .find(|e| e.name() == name)
    }

    /// Largest quantisation error of a probability in this encoding.
    pub fn max_quantisation_error(self) -> f64 {
        match self {
            Encoding::F32 => 1.0 / 33_554_432.0, // 2^-25
            Encoding::F16 => 1.0 / 4096.0,       // 2^-12
            Encoding::Unorm16 => 0.5 / 65535.0,
            Encoding::Counts => 0.0,
            Encoding::Unorm8 => 0.5 / 255.0,
        }
    }
}

#[cfg(feature = "std")]
/// `round(p · 255)` for p in [0, 1] (clamped).
pub fn unorm8(p: f64) -> u8 {
    (p.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The probability of unorm16 code `c`: `c · (1/65535)`, the one decoder
/// every reader uses (the table view, the interpolators, export; the C
/// reader computes the same product). Exact at 0 and 1, within one ulp of
/// `c / 65535` (it differs from the division for 88 of the 65,536 codes).
#[inline(always)]
pub fn decode_unorm16(c: u16) -> f64 {
    f64::from(c) * (1.0 / 65535.0)
}

/// The probability of unorm8 code `c`: `c / 255` (correctly rounded), the
/// one decoder every reader uses.
#[inline(always)]
pub fn decode_unorm8(c: u8) -> f64 {
    f64::from(c) / 255.0
}

/// `round(c / n · 65535)`, computed exactly in integers (halves round up).
pub fn unorm16(c: u32, n: u64) -> u16 {
    let num = u128::from(c) * 65535 * 2 + u128::from(n);
    (num / (2 * u128::from(n))) as u16
}
