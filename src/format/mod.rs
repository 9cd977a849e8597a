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
//!
//! The module follows the file: [`header`](Header) (the fixed 168 bytes),
//! [`encoding`](Encoding) (one encoder and one decoder per payload
//! encoding), [`view`](TableView) (the zero-copy validating reader),
//! [`table`](Table) (owned tables, writing) and the errors.

mod crc;
mod encoding;
mod error;
mod header;
#[cfg(feature = "std")]
mod table;
mod view;

#[cfg(feature = "std")]
pub use encoding::unorm8;
pub use encoding::{Encoding, decode_unorm8, decode_unorm16, unorm16};
#[cfg(feature = "std")]
pub use error::LoadError;
pub use error::{FormatError, Inconsistency};
pub use header::Header;
pub(crate) use header::bytes_at;
#[cfg(all(test, feature = "std"))]
pub(crate) use table::shipped_table;
#[cfg(feature = "std")]
pub use table::{Table, bundled_table, write_atomic};
#[cfg(feature = "std")]
pub use view::NotMonotone;
pub use view::TableView;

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
/// Largest number of entries accepted (μ × σ × d): the grid's limit.
pub use crate::grid::MAX_ENTRIES;
