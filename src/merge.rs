//! Exact merging of partial tables (shards over path ranges).
//!
//! Every path is independent and counts are integers, so shards computed on
//! any number of machines sum to exactly the table one machine would have
//! produced. [`merge`] checks that the shards belong together and tile a
//! contiguous path range before adding them.

use crate::format::{Encoding, TableView};
use crate::generator::Counts;
use std::fmt;

/// Why shards cannot be merged. Each names the offending file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MergeError {
    /// No parts were given.
    Empty,
    /// A part is not in the counts encoding.
    NotCounts(String),
    /// A part differs from the first in grid, seed, RNG, samples or version.
    Mismatch {
        /// The offending file.
        file: String,
        /// The first file.
        first: String,
        /// Which field differs.
        what: &'static str,
    },
    /// Two parts share paths.
    Overlap {
        /// One file.
        a: String,
        /// The other.
        b: String,
    },
    /// Paths between two parts are missing.
    Gap {
        /// The part before the gap.
        before: String,
        /// The part after it.
        after: String,
        /// First missing path.
        from: u64,
        /// One past the last missing path.
        to: u64,
    },
}

impl fmt::Display for MergeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MergeError::Empty => write!(f, "no parts to merge"),
            MergeError::NotCounts(file) => write!(
                f,
                "{file} does not hold raw counts; only tables generated for a path range or in the counts encoding can be merged"
            ),
            MergeError::Mismatch { file, first, what } => {
                write!(
                    f,
                    "{file} has a different {what} than {first}; it belongs to another table"
                )
            }
            MergeError::Overlap { a, b } => {
                write!(f, "{a} and {b} overlap: they count some paths twice")
            }
            MergeError::Gap {
                before,
                after,
                from,
                to,
            } => write!(
                f,
                "paths {from}..{to} are missing between {before} and {after}; generate paths {from}..{to} and merge them too"
            ),
        }
    }
}

/// Sums `parts` (name, view) into one set of counts over their joint,
/// contiguous path range. Returns the counts and the samples per cell of the
/// complete table.
pub fn merge(parts: &[(String, TableView<'_>)]) -> Result<(Counts, u64), MergeError> {
    let (first_name, first) = parts.first().ok_or(MergeError::Empty)?;
    let h0 = first.header();
    for (name, v) in parts {
        let h = v.header();
        if h.encoding != Encoding::Counts {
            return Err(MergeError::NotCounts(name.clone()));
        }
        let what = if h.format_version != h0.format_version {
            Some("format version")
        } else if h.grid != h0.grid {
            Some("grid")
        } else if h.seed != h0.seed {
            Some("seed")
        } else if h.rng_id != h0.rng_id {
            Some("RNG")
        } else if h.samples_per_cell != h0.samples_per_cell {
            Some("number of samples per cell")
        } else {
            None
        };
        if let Some(what) = what {
            return Err(MergeError::Mismatch {
                file: name.clone(),
                first: first_name.clone(),
                what,
            });
        }
    }
    let mut order: Vec<usize> = (0..parts.len()).collect();
    order.sort_by_key(|&i| (parts[i].1.header().path_start, parts[i].1.header().path_end));
    for w in order.windows(2) {
        let (a, b) = (&parts[w[0]], &parts[w[1]]);
        let (ha, hb) = (a.1.header(), b.1.header());
        if hb.path_start < ha.path_end {
            return Err(MergeError::Overlap {
                a: a.0.clone(),
                b: b.0.clone(),
            });
        }
        if hb.path_start > ha.path_end {
            return Err(MergeError::Gap {
                before: a.0.clone(),
                after: b.0.clone(),
                from: ha.path_end,
                to: hb.path_start,
            });
        }
    }
    let mut total = parts[order[0]]
        .1
        .counts()
        .expect("checked: counts encoding");
    for &i in &order[1..] {
        let next = parts[i].1.counts().expect("checked: counts encoding");
        total
            .extend(&next)
            .expect("checked: same grid and seed, contiguous");
    }
    Ok((total, h0.samples_per_cell))
}
