//! [`TableView`]: a validated table over borrowed bytes (zero-copy).

use super::{Encoding, FormatError, Header, Inconsistency, decode_unorm8, decode_unorm16};
#[cfg(feature = "std")]
use crate::generator::Counts;
use crate::grid::Grid;
/// A validated table over borrowed bytes; entries are decoded on access.
#[derive(Clone, Debug)]
pub struct TableView<'a> {
    pub(super) header: Header,
    pub(super) provenance: &'a str,
    pub(super) payload: &'a [u8],
}

impl<'a> TableView<'a> {
    /// Validates `bytes` completely: header, CRCs, layout, and every value.
    pub fn parse(bytes: &'a [u8]) -> Result<TableView<'a>, FormatError> {
        let header = Header::parse(bytes)?;
        // check_layout proved these ranges lie inside `bytes` (read with
        // `get`, so that no panic path is compiled in).
        let p0 = header.provenance_offset as usize;
        let p1 = p0.saturating_add(header.provenance_len as usize);
        let short = || FormatError::Truncated {
            needed: header.payload_offset,
            got: bytes.len() as u64,
        };
        let prov = bytes.get(p0..p1).ok_or_else(short)?;
        let pad = bytes
            .get(p1..header.payload_offset as usize)
            .ok_or_else(short)?;
        let payload = bytes
            .get(header.payload_offset as usize..)
            .ok_or_else(short)?;
        let computed = super::crc::crc32(prov);
        if computed != header.provenance_crc32 {
            return Err(FormatError::CrcMismatch {
                part: "provenance",
                stored: header.provenance_crc32,
                computed,
            });
        }
        let computed = super::crc::crc32(payload);
        if computed != header.payload_crc32 {
            return Err(FormatError::CrcMismatch {
                part: "payload",
                stored: header.payload_crc32,
                computed,
            });
        }
        if pad.iter().any(|&b| b != 0) {
            return Err(FormatError::Inconsistent(Inconsistency::PaddingNotZero));
        }
        let provenance = core::str::from_utf8(prov)
            .map_err(|_| FormatError::Inconsistent(Inconsistency::ProvenanceNotUtf8))?;
        let view = TableView {
            header,
            provenance,
            payload,
        };
        view.check_values()?;
        Ok(view)
    }

    fn check_values(&self) -> Result<(), FormatError> {
        let n = self.header.grid.entries();
        let paths = self.header.path_count();
        for i in 0..n {
            // check_layout proved the payload holds n entries.
            let Some(p) = self.value(i as usize) else {
                return Err(FormatError::Truncated {
                    needed: self.header.payload_len,
                    got: self.payload.len() as u64,
                });
            };
            let bad = match self.header.encoding {
                Encoding::Counts => self
                    .raw(4 * i as usize)
                    .is_none_or(|b| u64::from(u32::from_le_bytes(b)) > paths),
                _ => !(0.0..=1.0).contains(&p),
            };
            if bad {
                return Err(FormatError::BadValue { index: i, value: p });
            }
        }
        Ok(())
    }

    /// `N` payload bytes at `at`, `None` past the end (no panic path).
    fn raw<const N: usize>(&self, at: usize) -> Option<[u8; N]> {
        super::header::bytes_at(self.payload, at)
    }

    /// [`TableView::get_flat`] without its panic: `None` out of range.
    fn value(&self, i: usize) -> Option<f64> {
        Some(match self.header.encoding {
            Encoding::F32 => f64::from(f32::from_le_bytes(self.raw(4 * i)?)),
            Encoding::F16 => half::f16::from_le_bytes(self.raw(2 * i)?).to_f64(),
            Encoding::Unorm16 => decode_unorm16(u16::from_le_bytes(self.raw(2 * i)?)),
            Encoding::Unorm8 => decode_unorm8(self.payload.get(i).copied()?),
            Encoding::Counts => {
                f64::from(u32::from_le_bytes(self.raw(4 * i)?)) / self.header.path_count() as f64
            }
        })
    }

    /// The fixed header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The axes.
    pub fn grid(&self) -> &Grid {
        &self.header.grid
    }

    /// The provenance JSON text.
    pub fn provenance(&self) -> &'a str {
        self.provenance
    }

    /// The raw payload bytes.
    pub fn payload(&self) -> &'a [u8] {
        self.payload
    }

    fn raw_u32(&self, i: usize) -> u32 {
        let b = &self.payload[4 * i..4 * i + 4];
        u32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }

    fn raw_u16(&self, i: usize) -> u16 {
        u16::from_le_bytes([self.payload[2 * i], self.payload[2 * i + 1]])
    }

    /// The probability at row-major entry `i` (panics if out of range).
    #[inline]
    pub fn get_flat(&self, i: usize) -> f64 {
        match self.header.encoding {
            Encoding::F32 => f64::from(f32::from_bits(self.raw_u32(i))),
            Encoding::F16 => half::f16::from_bits(self.raw_u16(i)).to_f64(),
            Encoding::Unorm16 => decode_unorm16(self.raw_u16(i)),
            Encoding::Unorm8 => decode_unorm8(self.payload[i]),
            Encoding::Counts => f64::from(self.raw_u32(i)) / self.header.path_count() as f64,
        }
    }

    /// The probability at grid point (μ index, σ index, d index).
    #[inline]
    pub fn get(&self, i_mu: u32, i_sigma: u32, i_d: u32) -> f64 {
        self.get_flat(self.header.grid.index(i_mu, i_sigma, i_d))
    }

    /// The raw count at an entry, for tables in the counts encoding.
    pub fn count_flat(&self, i: usize) -> Option<u32> {
        (self.header.encoding == Encoding::Counts).then(|| self.raw_u32(i))
    }

    #[cfg(feature = "std")]
    /// The raw counts as generation [`Counts`], for tables in the counts encoding.
    pub fn counts(&self) -> Option<Counts> {
        if self.header.encoding != Encoding::Counts {
            return None;
        }
        let n = self.header.grid.entries() as usize;
        Some(Counts {
            grid: self.header.grid,
            seed: self.header.seed,
            paths: self.header.path_start..self.header.path_end,
            data: (0..n).map(|i| self.raw_u32(i)).collect(),
        })
    }

    /// The payload as a `u16` slice without copying, when the encoding has
    /// 2-byte entries, the bytes are 2-aligned and the machine little-endian.
    pub fn as_u16_slice(&self) -> Option<&'a [u16]> {
        if self.header.encoding.entry_size() != 2 || cfg!(target_endian = "big") {
            return None;
        }
        bytemuck::try_cast_slice(self.payload).ok()
    }

    /// The payload as a `u32` slice (f32 bits or counts) without copying,
    /// when the bytes are 4-aligned and the machine little-endian.
    pub fn as_u32_slice(&self) -> Option<&'a [u32]> {
        if self.header.encoding.entry_size() != 4 || cfg!(target_endian = "big") {
            return None;
        }
        bytemuck::try_cast_slice(self.payload).ok()
    }

    #[cfg(feature = "std")]
    /// Checks that every d curve is non-increasing and starts at 1 when the
    /// d axis starts at 0. Returns the first offending entry.
    pub fn check_monotone(&self) -> Result<(), NotMonotone> {
        let g = self.header.grid;
        for i in 0..g.mu.count {
            for s in 0..g.sigma.count {
                if g.d.start == 0.0 && self.get(i, s, 0) != 1.0 {
                    return Err(NotMonotone::NotOneAtZero {
                        mu: i,
                        sigma: s,
                        value: self.get(i, s, 0),
                    });
                }
                for j in 1..g.d.count {
                    if self.get(i, s, j) > self.get(i, s, j - 1) {
                        return Err(NotMonotone::Rises {
                            mu: i,
                            sigma: s,
                            d: j,
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(feature = "std")]
/// Why a table's d curves are not what P must be (see
/// [`TableView::check_monotone`]); indices are grid indices.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NotMonotone {
    /// The d axis starts at 0 and P there is not 1.
    #[error("P(mu index {mu}, sigma index {sigma}, d = 0) = {value} is not 1")]
    NotOneAtZero {
        /// μ index.
        mu: u32,
        /// σ index.
        sigma: u32,
        /// The value found.
        value: f64,
    },
    /// P rises from d index `d − 1` to `d`.
    #[error("P rises along d at mu index {mu}, sigma index {sigma}, d index {d}")]
    Rises {
        /// μ index.
        mu: u32,
        /// σ index.
        sigma: u32,
        /// d index.
        d: u32,
    },
}
