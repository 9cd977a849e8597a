//! Why bytes are not a table, and why a file could not be loaded.

use super::{Encoding, FORMAT_VERSION, HEADER_LEN, MAX_ENTRIES, MAX_PROVENANCE_LEN};
use crate::grid::GridError;
use core::fmt;

/// Why bytes are not a valid table.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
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

#[cfg(feature = "std")]
/// A table file that could not be loaded; the cause is its
/// [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be read.
    #[error("cannot read table {0}")]
    Io(String, #[source] std::io::Error),
    /// The bytes are not a valid table.
    #[error("{0} is not a valid table")]
    Format(String, #[source] FormatError),
}
