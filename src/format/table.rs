//! [`Table`]: a table that owns its bytes; encoding generation results and
//! writing files.

use super::TableView;
use super::header::align_up;
use super::{
    Encoding, FORMAT_VERSION, FormatError, HEADER_LEN, Header, Inconsistency, LoadError, unorm8,
    unorm16,
};
use crate::generator::Counts;
use crate::grid::Grid;
use crate::rng::RNG_ID_PHILOX4X32_10_V1;
use std::path::Path;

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
    ///
    /// The header is read first and says how long the file is; no more
    /// than that (and one byte, to see trailing data) is read, so a device
    /// or pipe that never ends (`/dev/zero`) is refused, not read until
    /// memory runs out.
    pub fn load(path: &Path) -> Result<Table, LoadError> {
        use std::io::Read;
        let io = |e| LoadError::Io(path.display().to_string(), e);
        let mut f = std::fs::File::open(path).map_err(io)?;
        let mut bytes = Vec::with_capacity(HEADER_LEN);
        (&mut f)
            .take(HEADER_LEN as u64)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        // A header that is valid but for the length of the file names the
        // length it needs (bounded by the format's limits, checked there).
        let declared = match Header::parse(&bytes) {
            Err(FormatError::Truncated { needed, .. }) if needed > bytes.len() as u64 => needed,
            _ => bytes.len() as u64,
        };
        let rest = declared.saturating_add(1) - bytes.len() as u64;
        if let Ok(n) = usize::try_from(declared.saturating_add(1)) {
            bytes
                .try_reserve_exact(n.saturating_sub(bytes.len()))
                .map_err(|_| {
                    io(std::io::Error::new(
                        std::io::ErrorKind::OutOfMemory,
                        format!(
                            "the header declares {declared} bytes, more than this machine can hold"
                        ),
                    ))
                })?;
        }
        f.take(rest).read_to_end(&mut bytes).map_err(io)?;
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
            provenance_crc32: super::crc::crc32(prov),
            payload_crc32: super::crc::crc32(&payload),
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
    pub fn write_atomic(&self, path: &Path) -> Result<(), crate::output::OutputError> {
        write_atomic(path, &self.bytes)
    }
}

#[cfg(feature = "std")]
/// Writes `bytes` to `path` under lanecast's output policy
/// ([`crate::output`]): atomically through a temporary file in the same
/// folder, never over a device, FIFO or folder, through a symbolic link.
/// The error names the file once and keeps the cause as its source.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), crate::output::OutputError> {
    crate::output::write_atomic(path, bytes)
}

/// The shipped default table, `tables/default.lct`, as built into the
/// library by the `bundled-table` feature (`None` without it).
#[cfg(feature = "std")]
pub fn bundled_table() -> Option<Table> {
    #[cfg(feature = "bundled-table")]
    {
        static BYTES: &[u8] = include_bytes!("../../tables/default.lct");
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
