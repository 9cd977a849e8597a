//! `lanecast merge` and `lanecast plan`: tables split by path range.

use super::generate::resolve_grid;
use super::{Failure, InternalContext, UsageContext, out};
use crate::format::{Encoding, Table};
use crate::merge::merge;
use crate::provenance::Provenance;
use anyhow::anyhow;
use std::path::PathBuf;

/// Arguments of `lanecast merge`.
#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Partial tables (raw counts) to add up.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// Output table (written atomically).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Encoding of a complete result: unorm16, unorm8, f16, f32 or counts. A result
    /// that does not yet cover every path is always written as counts.
    #[arg(long, default_value = "unorm16")]
    encoding: String,
}

/// Runs `lanecast merge`.
pub fn run_merge(a: MergeArgs) -> Result<(), Failure> {
    let encoding = super::parse_encoding(&a.encoding).usage()?;
    let inputs: Vec<&std::path::Path> = a.parts.iter().map(PathBuf::as_path).collect();
    super::check_output_path(&a.output, "output", &inputs).usage()?;
    let tables: Vec<(String, Table)> = a
        .parts
        .iter()
        .map(|p| Table::load(p).map(|t| (p.display().to_string(), t)))
        .collect::<Result<_, _>>()
        .usage()?;
    let views: Vec<(String, crate::format::TableView<'_>)> =
        tables.iter().map(|(n, t)| (n.clone(), t.view())).collect();
    let (counts, samples) = merge(&views)
        .map_err(|e| {
            let flags = match &e {
                crate::merge::MergeError::NotCounts(_) => {
                    "; generate the parts with --paths A..B (or --encoding counts)"
                }
                crate::merge::MergeError::Gap { .. } => "; generate them with --paths",
                _ => "",
            };
            anyhow::anyhow!("{e}{flags}")
        })
        .usage()?;
    let complete = counts.paths == (0..samples);
    let encoding = if complete { encoding } else { Encoding::Counts };
    let first = Provenance::from_json(views[0].1.provenance());
    let mut prov = Provenance::new(
        "merge",
        0,
        0.0,
        counts.grid,
        samples,
        counts.paths.clone(),
        counts.seed,
        std::env::args().collect(),
    );
    if let Some(f) = first {
        prov.backend = format!("merge of {} parts ({} ...)", views.len(), f.backend);
    }
    let table = Table::from_counts(&counts, samples, encoding, &prov.to_json()).internal()?;
    table
        .write_atomic(&a.output)
        .map_err(super::cannot_write)
        .internal()?;
    eprintln!(
        "merged {} parts: paths {}..{} of {}{} -> {} ({})",
        views.len(),
        counts.paths.start,
        counts.paths.end,
        samples,
        if complete { "" } else { " (partial)" },
        a.output.display(),
        encoding.name()
    );
    Ok(())
}

/// Arguments of `lanecast plan`.
#[derive(clap::Args, Debug)]
pub struct PlanArgs {
    /// Grid, as for `generate`.
    #[arg(long, default_value = "default")]
    grid: String,
    /// Paths per cell of the complete table.
    #[arg(long)]
    samples: u64,
    /// RNG seed.
    #[arg(long, default_value_t = 2021)]
    seed: u64,
    /// Number of shards.
    #[arg(long)]
    shards: u64,
    /// Folder for the shard files.
    #[arg(long = "out-dir", default_value = "shards")]
    out_dir: PathBuf,
    /// Final table.
    #[arg(short = 'o', long = "output", default_value = "table.lct")]
    output: PathBuf,
}

/// Runs `lanecast plan`: one `generate` command per shard, then the merge.
pub fn run_plan(a: PlanArgs) -> Result<(), Failure> {
    let grid = resolve_grid(&a.grid).usage()?;
    // The commands must be ones `generate` accepts.
    crate::generator::Workload {
        grid,
        seed: a.seed,
        paths: 0..a.samples,
    }
    .validate()
    .usage()?;
    if a.shards == 0 || a.shards > a.samples {
        return Err(Failure::Usage(anyhow!(
            "--shards {} must be between 1 and --samples {}",
            a.shards,
            a.samples
        )));
    }
    let quote = |s: &str| {
        if s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=,".contains(c))
        {
            s.to_string()
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    let grid = quote(&a.grid);
    let dir = a.out_dir.display().to_string();
    let mut s = format!("mkdir -p {}\n", quote(&dir));
    let mut parts = Vec::new();
    for k in 0..a.shards {
        let from = a.samples * k / a.shards;
        let to = a.samples * (k + 1) / a.shards;
        let part = format!("{dir}/shard-{k:04}.lct");
        s += &format!(
            "lanecast generate --grid {grid} --samples {} --seed {} --paths {from}..{to} -q -o {}\n",
            a.samples,
            a.seed,
            quote(&part)
        );
        parts.push(quote(&part));
    }
    s += &format!(
        "# then: lanecast merge {} -o {}\n",
        parts.join(" "),
        quote(&a.output.display().to_string())
    );
    out(&s)
}
