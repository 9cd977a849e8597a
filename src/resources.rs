//! What the machine can give a command, checked before the command starts:
//! memory available now (the smallest of the kernel's `MemAvailable`, the
//! cgroup's limit less its usage, and the process's address-space limit),
//! and what the generator needs for a workload ([`generation_memory`]).
//!
//! The figures come from Linux's `/proc` and `/sys/fs/cgroup`; elsewhere
//! [`available_memory`] returns `None` and only the format's own limits are
//! checked.

use crate::grid::Grid;
use std::fmt;

/// Work refused because it cannot fit.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct TooBig {
    /// What was asked for, in words (e.g. "generating this grid").
    pub what: String,
    /// Bytes it needs.
    pub needs: u64,
    /// Bytes available.
    pub available: u64,
}

impl fmt::Display for TooBig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} needs about {} of memory, but {} are available",
            self.what,
            human(self.needs),
            human(self.available)
        )
    }
}

/// `1.5 GB`-style figures (powers of 1000).
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{bytes} bytes")
    }
}

/// Bytes of memory this process can still allocate, where the system says.
pub fn available_memory() -> Option<u64> {
    let mut limits = Vec::new();
    if let Ok(text) = std::fs::read_to_string("/proc/meminfo") {
        limits.extend(meminfo_available(&text));
    }
    if let Some(v) = cgroup_room() {
        limits.push(v);
    }
    if let Ok(text) = std::fs::read_to_string("/proc/self/limits") {
        limits.extend(address_space_limit(&text));
    }
    limits.into_iter().min()
}

/// `MemAvailable` of /proc/meminfo, in bytes.
fn meminfo_available(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The soft "Max address space" of /proc/self/limits, in bytes (None when
/// unlimited).
fn address_space_limit(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    let soft = line
        .trim_start_matches("Max address space")
        .split_whitespace()
        .next()?;
    soft.parse().ok()
}

/// cgroup v2: memory.max − memory.current of this process's group.
fn cgroup_room() -> Option<u64> {
    let cg = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let rel = cg.lines().find_map(|l| l.strip_prefix("0::"))?;
    let dir = std::path::Path::new("/sys/fs/cgroup").join(rel.trim_start_matches('/'));
    let max: u64 = std::fs::read_to_string(dir.join("memory.max"))
        .ok()?
        .trim()
        .parse()
        .ok()?; // "max" (no limit) does not parse
    let current: u64 = std::fs::read_to_string(dir.join("memory.current"))
        .ok()?
        .trim()
        .parse()
        .ok()?;
    Some(max.saturating_sub(current))
}

/// Bytes the CPU backend needs to generate `grid` on `threads` threads and
/// write it: one histogram per thread and one merged (σ × μ × (d + 1)
/// 32-bit counts each), the counts, the running total, the table and its
/// checkpoint (4 bytes an entry each), and 64 MB for the rest.
pub fn generation_memory(grid: &Grid, threads: usize) -> u64 {
    let hist = grid
        .cells()
        .saturating_mul(u64::from(grid.d.count) + 1)
        .saturating_mul(4);
    let entries = grid.entries();
    hist.saturating_mul(threads as u64 + 1)
        .saturating_add(entries.saturating_mul(16))
        .saturating_add(64 << 20)
}

/// Refuses `needs` bytes when the system says fewer are available.
pub fn check_memory(what: &str, needs: u64) -> Result<(), TooBig> {
    match available_memory() {
        Some(available) if needs > available => Err(TooBig {
            what: what.to_string(),
            needs,
            available,
        }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_files_parse() {
        let meminfo = "MemTotal:       24000000 kB\nMemFree:  1 kB\nMemAvailable:   23000000 kB\n";
        assert_eq!(meminfo_available(meminfo), Some(23_000_000 * 1024));
        let limits = "Limit                     Soft Limit           Hard Limit           Units\nMax address space         3000000000           unlimited            bytes\n";
        assert_eq!(address_space_limit(limits), Some(3_000_000_000));
        let unlimited =
            "Max address space         unlimited            unlimited            bytes\n";
        assert_eq!(address_space_limit(unlimited), None);
    }

    #[test]
    fn the_default_grid_needs_what_its_histograms_and_table_take() {
        let g = Grid::default_grid();
        // 26001 cells × 202 bins × 4 bytes ≈ 21 MB per histogram.
        let hist = 26_001 * 202 * 4;
        assert_eq!(
            generation_memory(&g, 2),
            3 * hist + 16 * 26_001 * 201 + (64 << 20)
        );
        assert!(check_memory("nothing", 1).is_ok());
        let e = TooBig {
            what: "generating".into(),
            needs: 3_000_000_000,
            available: 1_500_000_000,
        };
        assert_eq!(
            e.to_string(),
            "generating needs about 3.0 GB of memory, but 1.5 GB are available"
        );
    }
}
