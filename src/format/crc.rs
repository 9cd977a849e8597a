//! CRC-32 (IEEE 802.3, reflected: zlib's, and docs/FORMAT.md's) of the
//! header, provenance and payload.
//!
//! With std it is crc32fast's (SIMD where the CPU has it). Without std it is
//! a four-bit table of 64 bytes: crc32fast's portable fallback carries a
//! 16 KiB table, as large as a microcontroller's whole reader budget, and a
//! table is checked once, when it is opened.

/// The CRC-32 of `bytes`.
#[cfg(feature = "std")]
#[inline]
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// The CRC-32 of `bytes`.
#[cfg(not(feature = "std"))]
#[inline]
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32_small(bytes)
}

/// The CRC-32 by four-bit steps (two table reads per byte).
#[cfg_attr(feature = "std", allow(dead_code))]
pub(crate) fn crc32_small(bytes: &[u8]) -> u32 {
    // NIBBLE[i] = the CRC register after shifting in the four bits of i.
    const NIBBLE: [u32; 16] = {
        let mut t = [0u32; 16];
        let mut i = 0;
        while i < 16 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 4 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0xedb8_8320
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut c = !0u32;
    for &b in bytes {
        c ^= u32::from(b);
        c = (c >> 4) ^ NIBBLE[(c & 15) as usize];
        c = (c >> 4) ^ NIBBLE[(c & 15) as usize];
    }
    !c
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    #[test]
    fn the_small_crc_is_crc32fast_s() {
        // The check value of CRC-32/ISO-HDLC, then lengths 0..=300 of a
        // pseudo-random stream (every tail length of crc32fast's blocks).
        assert_eq!(crc32_small(b"123456789"), 0xcbf4_3926);
        let mut x = 0x1234_5678u32;
        let bytes: Vec<u8> = (0..300)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                x as u8
            })
            .collect();
        for n in 0..=bytes.len() {
            assert_eq!(
                crc32_small(&bytes[..n]),
                crc32fast::hash(&bytes[..n]),
                "length {n}"
            );
        }
    }
}
