//! The table artifact, format version 1 (`.lct`).
//!
//! A file is a fixed 168-byte little-endian header, a JSON provenance
//! block, zero padding to a multiple of 16, and the payload. docs/FORMAT.md
//! is the byte-level specification; this module is its reference reader and
//! writer.
//!
//! * [`TableView`] validates a byte slice and reads entries from it in place
//!   (zero-copy: no allocation, no alignment requirement).
//! * [`Table`] owns its bytes; [`Table::from_counts`] encodes a generation
//!   result and [`Table::write_atomic`] writes it through a temporary file
//!   renamed into place.
//!
//! Every offset and length read from a file is checked before use; the
//! reader never panics, whatever the input.

#[cfg(feature = "std")]
use crate::generator::Counts;
use crate::grid::{Axis, Grid, GridError};
use crate::rng::RNG_ID_PHILOX4X32_10_V1;
use core::fmt;
#[cfg(feature = "std")]
use std::path::Path;

/// The first 8 bytes of every table.
pub const MAGIC: [u8; 8] = *b"LANECAST";
/// The format version this module reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// Size of the fixed header.
pub const HEADER_LEN: usize = 168;
/// The payload starts at a multiple of this.
pub const PAYLOAD_ALIGN: usize = 16;
/// Largest provenance block accepted.
pub const MAX_PROVENANCE_LEN: u64 = 1 << 20;
/// Largest number of entries accepted (μ × σ × d).
pub const MAX_ENTRIES: u64 = 1 << 31;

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

/// Why bytes are not a valid table.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum FormatError {
    /// The input ends before a structure it announces.
    Truncated {
        /// Bytes the structure needs.
        needed: u64,
        /// Bytes there are.
        got: u64,
    },
    /// The first 8 bytes are not `LANECAST`.
    BadMagic,
    /// A format version this reader does not know.
    UnknownVersion(u32),
    /// A stored CRC-32 does not match the data.
    CrcMismatch {
        /// `header`, `provenance` or `payload`.
        part: &'static str,
        /// The stored value.
        stored: u32,
        /// The value computed from the data.
        computed: u32,
    },
    /// Header fields contradict each other or the file length.
    Inconsistent(Inconsistency),
    /// An entry is NaN or outside [0, 1] (or a count exceeds the paths).
    BadValue {
        /// Entry index (row-major μ, σ, d).
        index: u64,
        /// The value, as a probability.
        value: f64,
    },
}

/// How the header of a table contradicts itself or the file (no
/// allocation, so that the no_std reader reports it too).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Inconsistency {
    /// The header length field is not [`HEADER_LEN`].
    HeaderLen(u32),
    /// A reserved field is not zero.
    ReservedNotZero,
    /// An axis is invalid.
    Axis(GridError),
    /// An encoding code this reader does not know.
    UnknownEncoding(u32),
    /// An RNG id this reader does not know.
    UnknownRng(u32),
    /// An empty path range, or one beyond the samples per cell.
    PathRange {
        /// First path.
        start: u64,
        /// One past the last path.
        end: u64,
        /// Samples per cell.
        samples: u64,
    },
    /// More samples per cell than 32-bit counts hold.
    TooManySamples(u64),
    /// A partial path range in an encoding other than counts.
    PartialNotCounts,
    /// The provenance does not start right after the header.
    ProvenanceOffset(u64),
    /// The provenance is longer than [`MAX_PROVENANCE_LEN`].
    ProvenanceTooLong(u64),
    /// The payload does not start where it must.
    PayloadOffset {
        /// The stored offset.
        got: u64,
        /// The offset it must have.
        want: u64,
    },
    /// More entries than [`MAX_ENTRIES`].
    TooManyEntries(u64),
    /// The payload length does not match the grid and encoding.
    PayloadLen {
        /// The stored length.
        got: u64,
        /// Entries of the grid.
        entries: u64,
        /// The encoding.
        encoding: Encoding,
        /// The length it must have.
        want: u64,
    },
    /// Bytes after the payload.
    TrailingBytes(u64),
    /// Padding between provenance and payload is not zero.
    PaddingNotZero,
    /// The provenance is not UTF-8.
    ProvenanceNotUtf8,
    /// Probabilities cannot be stored as counts.
    ProbabilitiesAsCounts,
    /// A number of values that does not match the grid.
    ValueCount {
        /// Values given.
        got: u64,
        /// Entries of the grid.
        want: u64,
    },
}

impl fmt::Display for Inconsistency {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Inconsistency::HeaderLen(n) => write!(f, "header length {n} is not {HEADER_LEN}"),
            Inconsistency::ReservedNotZero => write!(f, "reserved fields are not zero"),
            Inconsistency::Axis(e) => write!(f, "{e}"),
            Inconsistency::UnknownEncoding(c) => write!(f, "unknown payload encoding {c}"),
            Inconsistency::UnknownRng(id) => write!(f, "unknown RNG id {id}"),
            Inconsistency::PathRange {
                start,
                end,
                samples,
            } => write!(
                f,
                "path range {start}..{end} is empty or beyond the {samples} samples per cell"
            ),
            Inconsistency::TooManySamples(n) => {
                write!(f, "{n} samples per cell exceed 2^32 - 1")
            }
            Inconsistency::PartialNotCounts => {
                write!(f, "a partial path range needs the counts encoding")
            }
            Inconsistency::ProvenanceOffset(o) => {
                write!(f, "provenance offset {o} is not {HEADER_LEN}")
            }
            Inconsistency::ProvenanceTooLong(n) => {
                write!(f, "provenance length {n} exceeds {MAX_PROVENANCE_LEN}")
            }
            Inconsistency::PayloadOffset { got, want } => {
                write!(f, "payload offset {got} should be {want}")
            }
            Inconsistency::TooManyEntries(n) => {
                write!(f, "{n} entries exceed the limit {MAX_ENTRIES}")
            }
            Inconsistency::PayloadLen {
                got,
                entries,
                encoding,
                want,
            } => write!(
                f,
                "payload length {got} does not match {entries} {} entries ({want} bytes)",
                encoding.name()
            ),
            Inconsistency::TrailingBytes(n) => write!(f, "{n} trailing bytes after the payload"),
            Inconsistency::PaddingNotZero => write!(f, "padding before the payload is not zero"),
            Inconsistency::ProvenanceNotUtf8 => write!(f, "provenance is not UTF-8"),
            Inconsistency::ProbabilitiesAsCounts => {
                write!(f, "probabilities cannot be stored as counts")
            }
            Inconsistency::ValueCount { got, want } => {
                write!(f, "{got} values for a grid of {want} entries")
            }
        }
    }
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FormatError::Truncated { needed, got } => write!(
                f,
                "table is truncated: needs {needed} bytes, has {got} (was the file copied completely?)"
            ),
            FormatError::BadMagic => {
                write!(f, "not a lanecast table (bad magic; expected `LANECAST`)")
            }
            FormatError::UnknownVersion(v) => write!(
                f,
                "table format version {v} is not supported (this lanecast reads version {FORMAT_VERSION}); use a matching lanecast"
            ),
            FormatError::CrcMismatch {
                part,
                stored,
                computed,
            } => write!(
                f,
                "table {part} is corrupt: CRC-32 stored {stored:#010x}, computed {computed:#010x}"
            ),
            FormatError::Inconsistent(s) => write!(f, "table header is inconsistent: {s}"),
            FormatError::BadValue { index, value } => {
                write!(f, "table entry {index} holds {value}, outside [0, 1]")
            }
        }
    }
}

impl core::error::Error for FormatError {}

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
    fn to_bytes(&self) -> [u8; HEADER_LEN] {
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
        let crc = crc32fast::hash(&b[..164]);
        put_u32(&mut b, 164, crc);
        b
    }

    /// Parses and checks the fixed header against a file of `file_len` bytes.
    fn parse(bytes: &[u8]) -> Result<Header, FormatError> {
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
        let computed = crc32fast::hash(&bytes[..164]);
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

    fn check_layout(&self, file_len: u64) -> Result<(), FormatError> {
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

fn align_up(x: u64) -> u64 {
    x.div_ceil(PAYLOAD_ALIGN as u64) * PAYLOAD_ALIGN as u64
}

#[cfg(feature = "std")]
fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
#[cfg(feature = "std")]
fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
#[cfg(feature = "std")]
fn put_f64(b: &mut [u8], at: usize, v: f64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}
fn get_u64(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}
fn get_f64(b: &[u8], at: usize) -> f64 {
    f64::from_bits(get_u64(b, at))
}

/// A validated table over borrowed bytes; entries are decoded on access.
#[derive(Clone, Debug)]
pub struct TableView<'a> {
    header: Header,
    provenance: &'a str,
    payload: &'a [u8],
}

impl<'a> TableView<'a> {
    /// Validates `bytes` completely: header, CRCs, layout, and every value.
    pub fn parse(bytes: &'a [u8]) -> Result<TableView<'a>, FormatError> {
        let header = Header::parse(bytes)?;
        // check_layout proved these ranges lie inside `bytes`.
        let p0 = header.provenance_offset as usize;
        let prov = &bytes[p0..p0 + header.provenance_len as usize];
        let pad = &bytes[p0 + prov.len()..header.payload_offset as usize];
        let payload = &bytes[header.payload_offset as usize..];
        let computed = crc32fast::hash(prov);
        if computed != header.provenance_crc32 {
            return Err(FormatError::CrcMismatch {
                part: "provenance",
                stored: header.provenance_crc32,
                computed,
            });
        }
        let computed = crc32fast::hash(payload);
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
            let bad = match self.header.encoding {
                Encoding::Counts => u64::from(self.raw_u32(i as usize)) > paths,
                _ => {
                    let p = self.get_flat(i as usize);
                    !(0.0..=1.0).contains(&p)
                }
            };
            if bad {
                return Err(FormatError::BadValue {
                    index: i,
                    value: self.get_flat(i as usize),
                });
            }
        }
        Ok(())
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
    pub fn check_monotone(&self) -> Result<(), String> {
        let g = self.header.grid;
        for i in 0..g.mu.count {
            for s in 0..g.sigma.count {
                if g.d.start == 0.0 && self.get(i, s, 0) != 1.0 {
                    return Err(format!(
                        "P(mu index {i}, sigma index {s}, d = 0) = {} is not 1",
                        self.get(i, s, 0)
                    ));
                }
                for j in 1..g.d.count {
                    if self.get(i, s, j) > self.get(i, s, j - 1) {
                        return Err(format!(
                            "P rises along d at mu index {i}, sigma index {s}, d index {j}"
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(feature = "std")]
/// A table that owns its bytes.
#[derive(Clone, Debug)]
pub struct Table {
    bytes: Vec<u8>,
    header: Header,
}

#[cfg(feature = "std")]
impl Table {
    /// Validates and takes `bytes`.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Table, FormatError> {
        let header = TableView::parse(&bytes)?.header;
        Ok(Table { bytes, header })
    }

    /// Reads and validates a table file.
    pub fn load(path: &Path) -> Result<Table, LoadError> {
        let bytes =
            std::fs::read(path).map_err(|e| LoadError::Io(path.display().to_string(), e))?;
        Table::from_bytes(bytes).map_err(|e| LoadError::Format(path.display().to_string(), e))
    }

    /// A view of the table (cheap: the bytes were validated already).
    pub fn view(&self) -> TableView<'_> {
        let p0 = self.header.provenance_offset as usize;
        TableView {
            header: self.header.clone(),
            provenance: std::str::from_utf8(
                &self.bytes[p0..p0 + self.header.provenance_len as usize],
            )
            .unwrap_or(""),
            payload: &self.bytes[self.header.payload_offset as usize..],
        }
    }

    /// The header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The complete file bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Encodes generation counts with `samples_per_cell` total paths per cell.
    ///
    /// Encodings other than [`Encoding::Counts`] need the counts to cover
    /// `0..samples_per_cell`.
    pub fn from_counts(
        counts: &Counts,
        samples_per_cell: u64,
        encoding: Encoding,
        provenance: &str,
    ) -> Result<Table, FormatError> {
        let n = counts.path_count();
        let mut payload = Vec::with_capacity(counts.data.len() * encoding.entry_size());
        for &c in &counts.data {
            match encoding {
                Encoding::Counts => payload.extend_from_slice(&c.to_le_bytes()),
                Encoding::F32 => {
                    payload.extend_from_slice(&((f64::from(c) / n as f64) as f32).to_le_bytes())
                }
                Encoding::F16 => payload
                    .extend_from_slice(&half::f16::from_f64(f64::from(c) / n as f64).to_le_bytes()),
                Encoding::Unorm16 => payload.extend_from_slice(&unorm16(c, n).to_le_bytes()),
                Encoding::Unorm8 => payload.push(unorm8(f64::from(c) / n as f64)),
            }
        }
        Table::assemble(
            counts.grid,
            samples_per_cell,
            counts.paths.clone(),
            counts.seed,
            encoding,
            provenance,
            payload,
        )
    }

    /// Encodes probabilities (row-major μ, σ, d, each in [0, 1]) of a table
    /// derived from `0..samples_per_cell` paths under `seed`, e.g. a cut or
    /// resampled table. [`Encoding::Counts`] is refused: there are no counts.
    pub fn from_probabilities(
        grid: Grid,
        values: &[f64],
        samples_per_cell: u64,
        seed: u64,
        encoding: Encoding,
        provenance: &str,
    ) -> Result<Table, FormatError> {
        if encoding == Encoding::Counts {
            return Err(FormatError::Inconsistent(
                Inconsistency::ProbabilitiesAsCounts,
            ));
        }
        if values.len() as u64 != grid.entries() {
            return Err(FormatError::Inconsistent(Inconsistency::ValueCount {
                got: values.len() as u64,
                want: grid.entries(),
            }));
        }
        let mut payload = Vec::with_capacity(values.len() * encoding.entry_size());
        for &p in values {
            match encoding {
                Encoding::F32 => payload.extend_from_slice(&(p as f32).to_le_bytes()),
                Encoding::F16 => payload.extend_from_slice(&half::f16::from_f64(p).to_le_bytes()),
                Encoding::Unorm16 => payload.extend_from_slice(
                    &((p.clamp(0.0, 1.0) * 65535.0).round() as u16).to_le_bytes(),
                ),
                Encoding::Unorm8 => payload.push(unorm8(p)),
                Encoding::Counts => unreachable!("refused above"),
            }
        }
        Table::assemble(
            grid,
            samples_per_cell,
            0..samples_per_cell,
            seed,
            encoding,
            provenance,
            payload,
        )
    }

    fn assemble(
        grid: Grid,
        samples_per_cell: u64,
        paths: std::ops::Range<u64>,
        seed: u64,
        encoding: Encoding,
        provenance: &str,
        payload: Vec<u8>,
    ) -> Result<Table, FormatError> {
        let prov = provenance.as_bytes();
        let payload_offset = align_up((HEADER_LEN + prov.len()) as u64);
        let header = Header {
            format_version: FORMAT_VERSION,
            grid,
            samples_per_cell,
            path_start: paths.start,
            path_end: paths.end,
            seed,
            rng_id: RNG_ID_PHILOX4X32_10_V1,
            encoding,
            provenance_offset: HEADER_LEN as u64,
            provenance_len: prov.len() as u64,
            payload_offset,
            payload_len: payload.len() as u64,
            provenance_crc32: crc32fast::hash(prov),
            payload_crc32: crc32fast::hash(&payload),
        };
        header.check_layout(payload_offset + payload.len() as u64)?;
        let mut bytes = Vec::with_capacity(payload_offset as usize + payload.len());
        bytes.extend_from_slice(&header.to_bytes());
        bytes.extend_from_slice(prov);
        bytes.resize(payload_offset as usize, 0);
        bytes.extend_from_slice(&payload);
        Table::from_bytes(bytes)
    }

    /// Writes the table to `path` atomically: to a temporary file in the
    /// same folder, synced, then renamed over `path`. An interrupted write
    /// never leaves a partial file under the final name.
    pub fn write_atomic(&self, path: &Path) -> std::io::Result<()> {
        write_atomic(path, &self.bytes)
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

#[cfg(feature = "std")]
/// Writes `bytes` to `path` under lanecast's output policy
/// ([`crate::output`]): atomically through a temporary file in the same
/// folder, never over a device, FIFO or folder, through a symbolic link.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    crate::output::write_atomic(path, bytes).map_err(std::io::Error::other)
}

#[cfg(feature = "std")]
/// A table file that could not be loaded.
#[derive(Debug)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be read.
    Io(String, std::io::Error),
    /// The bytes are not a valid table.
    Format(String, FormatError),
}

#[cfg(feature = "std")]
impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LoadError::Io(p, e) => write!(f, "cannot read table {p}: {e}"),
            LoadError::Format(p, e) => write!(f, "{p}: {e}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for LoadError {}

/// The shipped default table, `tables/default.lct`, as built into the
/// library by the `bundled-table` feature (`None` without it).
#[cfg(feature = "std")]
pub fn bundled_table() -> Option<Table> {
    #[cfg(feature = "bundled-table")]
    {
        static BYTES: &[u8] = include_bytes!("../tables/default.lct");
        // The shipped table is checked by tests/shipped_table.rs.
        Table::from_bytes(BYTES.to_vec()).ok()
    }
    #[cfg(not(feature = "bundled-table"))]
    {
        None
    }
}

/// The shipped table, for unit tests of the modules that read it.
#[cfg(all(test, feature = "std"))]
pub(crate) fn shipped_table() -> Table {
    Table::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tables/default.lct"
    )))
    .expect("tables/default.lct")
}
