//! The fixed 168-byte header: decoding, checks, encoding.

use super::{
    Encoding, FORMAT_VERSION, FormatError, HEADER_LEN, Inconsistency, MAGIC, MAX_ENTRIES,
    MAX_PROVENANCE_LEN, PAYLOAD_ALIGN,
};
use crate::grid::{Axis, Grid};
use crate::rng::RNG_ID_PHILOX4X32_10_V1;
/// The decoded fixed header.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// Format version (1).
    pub format_version: u32,
    /// The axes.
    pub grid: Grid,
    /// Paths per (μ, σ) cell of the complete table.
    pub samples_per_cell: u64,
    /// First path index counted (0 for a complete table).
    pub path_start: u64,
    /// One past the last path index counted.
    pub path_end: u64,
    /// RNG seed.
    pub seed: u64,
    /// RNG and stream layout id (1 = Philox4x32-10, lanecast layout v1).
    pub rng_id: u32,
    /// Payload encoding.
    pub encoding: Encoding,
    /// Offset of the provenance JSON (always 168).
    pub provenance_offset: u64,
    /// Length of the provenance JSON.
    pub provenance_len: u64,
    /// Offset of the payload.
    pub payload_offset: u64,
    /// Length of the payload.
    pub payload_len: u64,
    /// CRC-32 of the provenance bytes.
    pub provenance_crc32: u32,
    /// CRC-32 of the payload bytes.
    pub payload_crc32: u32,
}

impl Header {
    /// Paths actually counted.
    pub fn path_count(&self) -> u64 {
        self.path_end - self.path_start
    }

    /// Whether the table counts all of `0..samples_per_cell`.
    pub fn is_complete(&self) -> bool {
        self.path_start == 0 && self.path_end == self.samples_per_cell
    }

    #[cfg(feature = "std")]
    pub(super) fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0..8].copy_from_slice(&MAGIC);
        put_u32(&mut b, 8, self.format_version);
        put_u32(&mut b, 12, HEADER_LEN as u32);
        let axes = [self.grid.mu, self.grid.sigma, self.grid.d];
        for (i, a) in axes.iter().enumerate() {
            put_f64(&mut b, 16 + 16 * i, a.start);
            put_f64(&mut b, 24 + 16 * i, a.step);
            put_u32(&mut b, 64 + 4 * i, a.count);
        }
        put_u32(&mut b, 76, self.encoding.code());
        put_u64(&mut b, 80, self.samples_per_cell);
        put_u64(&mut b, 88, self.path_start);
        put_u64(&mut b, 96, self.path_end);
        put_u64(&mut b, 104, self.seed);
        put_u32(&mut b, 112, self.rng_id);
        put_u32(&mut b, 116, 0);
        put_u64(&mut b, 120, self.provenance_offset);
        put_u64(&mut b, 128, self.provenance_len);
        put_u64(&mut b, 136, self.payload_offset);
        put_u64(&mut b, 144, self.payload_len);
        put_u32(&mut b, 152, self.provenance_crc32);
        put_u32(&mut b, 156, self.payload_crc32);
        put_u32(&mut b, 160, 0);
        let crc = super::crc::crc32(&b[..164]);
        put_u32(&mut b, 164, crc);
        b
    }

    /// Parses and checks the fixed header against a file of `file_len` bytes.
    pub(super) fn parse(bytes: &[u8]) -> Result<Header, FormatError> {
        let got = bytes.len() as u64;
        if bytes.len() < 8 {
            return Err(if MAGIC.starts_with(bytes) {
                FormatError::Truncated {
                    needed: HEADER_LEN as u64,
                    got,
                }
            } else {
                FormatError::BadMagic
            });
        }
        if bytes[0..8] != MAGIC {
            return Err(FormatError::BadMagic);
        }
        if bytes.len() < 12 {
            return Err(FormatError::Truncated {
                needed: HEADER_LEN as u64,
                got,
            });
        }
        let version = get_u32(bytes, 8);
        if version != FORMAT_VERSION {
            return Err(FormatError::UnknownVersion(version));
        }
        if bytes.len() < HEADER_LEN {
            return Err(FormatError::Truncated {
                needed: HEADER_LEN as u64,
                got,
            });
        }
        let stored = get_u32(bytes, 164);
        let computed = super::crc::crc32(&bytes[..164]);
        if stored != computed {
            return Err(FormatError::CrcMismatch {
                part: "header",
                stored,
                computed,
            });
        }
        let inconsistent = FormatError::Inconsistent;
        if get_u32(bytes, 12) as usize != HEADER_LEN {
            return Err(inconsistent(Inconsistency::HeaderLen(get_u32(bytes, 12))));
        }
        if get_u32(bytes, 116) != 0 || get_u32(bytes, 160) != 0 {
            return Err(inconsistent(Inconsistency::ReservedNotZero));
        }
        let axis = |i: usize, name: &'static str| -> Result<Axis, FormatError> {
            Axis::new(
                name,
                get_f64(bytes, 16 + 16 * i),
                get_f64(bytes, 24 + 16 * i),
                get_u32(bytes, 64 + 4 * i),
            )
            .map_err(|e| inconsistent(Inconsistency::Axis(e)))
        };
        let grid = Grid {
            mu: axis(0, "mu")?,
            sigma: axis(1, "sigma")?,
            d: axis(2, "d")?,
        };
        let encoding = Encoding::from_code(get_u32(bytes, 76))
            .ok_or_else(|| inconsistent(Inconsistency::UnknownEncoding(get_u32(bytes, 76))))?;
        let h = Header {
            format_version: version,
            grid,
            samples_per_cell: get_u64(bytes, 80),
            path_start: get_u64(bytes, 88),
            path_end: get_u64(bytes, 96),
            seed: get_u64(bytes, 104),
            rng_id: get_u32(bytes, 112),
            encoding,
            provenance_offset: get_u64(bytes, 120),
            provenance_len: get_u64(bytes, 128),
            payload_offset: get_u64(bytes, 136),
            payload_len: get_u64(bytes, 144),
            provenance_crc32: get_u32(bytes, 152),
            payload_crc32: get_u32(bytes, 156),
        };
        h.check_layout(got)?;
        Ok(h)
    }

    pub(super) fn check_layout(&self, file_len: u64) -> Result<(), FormatError> {
        let inconsistent = |i: Inconsistency| Err(FormatError::Inconsistent(i));
        if self.rng_id != RNG_ID_PHILOX4X32_10_V1 {
            return inconsistent(Inconsistency::UnknownRng(self.rng_id));
        }
        if self.path_start >= self.path_end || self.path_end > self.samples_per_cell {
            return inconsistent(Inconsistency::PathRange {
                start: self.path_start,
                end: self.path_end,
                samples: self.samples_per_cell,
            });
        }
        if self.samples_per_cell > u64::from(u32::MAX) {
            return inconsistent(Inconsistency::TooManySamples(self.samples_per_cell));
        }
        if self.encoding != Encoding::Counts && !self.is_complete() {
            return inconsistent(Inconsistency::PartialNotCounts);
        }
        if self.provenance_offset != HEADER_LEN as u64 {
            return inconsistent(Inconsistency::ProvenanceOffset(self.provenance_offset));
        }
        if self.provenance_len > MAX_PROVENANCE_LEN {
            return inconsistent(Inconsistency::ProvenanceTooLong(self.provenance_len));
        }
        let expected_payload_offset = align_up(HEADER_LEN as u64 + self.provenance_len);
        if self.payload_offset != expected_payload_offset {
            return inconsistent(Inconsistency::PayloadOffset {
                got: self.payload_offset,
                want: expected_payload_offset,
            });
        }
        let entries = self.grid.entries();
        if entries > MAX_ENTRIES {
            return inconsistent(Inconsistency::TooManyEntries(entries));
        }
        let expected_len = entries * self.encoding.entry_size() as u64;
        if self.payload_len != expected_len {
            return inconsistent(Inconsistency::PayloadLen {
                got: self.payload_len,
                entries,
                encoding: self.encoding,
                want: expected_len,
            });
        }
        let end = self.payload_offset + self.payload_len;
        if file_len < end {
            return Err(FormatError::Truncated {
                needed: end,
                got: file_len,
            });
        }
        if file_len > end {
            return inconsistent(Inconsistency::TrailingBytes(file_len - end));
        }
        Ok(())
    }
}

pub(super) fn align_up(x: u64) -> u64 {
    x.div_ceil(PAYLOAD_ALIGN as u64) * PAYLOAD_ALIGN as u64
}

#[cfg(feature = "std")]
pub(super) fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
#[cfg(feature = "std")]
pub(super) fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
#[cfg(feature = "std")]
pub(super) fn put_f64(b: &mut [u8], at: usize, v: f64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
/// `N` bytes at `at`, or `None` past the end: the readers check lengths
/// first, so `None` is unreachable there, but an indexing panic would pull
/// the panic message formatting (about 6 KB) into a firmware.
pub(crate) fn bytes_at<const N: usize>(b: &[u8], at: usize) -> Option<[u8; N]> {
    b.get(at..at.checked_add(N)?)?.try_into().ok()
}
pub(super) fn get_u32(b: &[u8], at: usize) -> u32 {
    bytes_at(b, at).map_or(0, u32::from_le_bytes)
}
pub(super) fn get_u64(b: &[u8], at: usize) -> u64 {
    bytes_at(b, at).map_or(0, u64::from_le_bytes)
}
pub(super) fn get_f64(b: &[u8], at: usize) -> f64 {
    f64::from_bits(get_u64(b, at))
}
