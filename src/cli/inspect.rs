//! `lanecast inspect`: header, provenance and checks of a table.

use super::{Failure, UsageContext, out};
use crate::format::Table;
use crate::grid::Axis;
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `lanecast inspect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Table file.
    file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

fn axis_json(a: &Axis) -> serde_json::Value {
    json!({ "start": a.start, "step": a.step, "count": a.count })
}

/// Runs `lanecast inspect`.
pub fn run(a: Args) -> Result<(), Failure> {
    // Loading validates header, CRCs, sizes and value bounds.
    let table = Table::load(&a.file).usage()?;
    let view = table.view();
    let h = view.header();
    let monotone = view.check_monotone();
    let provenance: serde_json::Value = serde_json::from_str(view.provenance())
        .unwrap_or(serde_json::Value::String(view.provenance().into()));
    let backend = provenance
        .get("backend")
        .and_then(|b| b.as_str())
        .unwrap_or("unknown")
        .to_string();
    if a.json {
        let v = json!({
            "file": a.file.display().to_string(),
            "format_version": h.format_version,
            "encoding": h.encoding.name(),
            "samples_per_cell": h.samples_per_cell,
            "paths": [h.path_start, h.path_end],
            "complete": h.is_complete(),
            "seed": h.seed,
            "rng_id": h.rng_id,
            "backend": backend,
            "axes": {
                "mu": axis_json(&h.grid.mu),
                "sigma": axis_json(&h.grid.sigma),
                "d": axis_json(&h.grid.d),
            },
            "bytes": table.bytes().len(),
            // Equal for two tables with the same payload, whatever their
            // provenance (e.g. a GPU and a CPU table of one workload).
            "payload_crc32": format!("{:08x}", h.payload_crc32),
            "checks": {
                "crc": "ok",
                "bounds": "ok",
                "monotone_in_d": monotone.as_ref().map(|()| "ok".to_string()).unwrap_or_else(|e| e.to_string()),
            },
            "provenance": provenance,
        });
        out(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).expect("json")
        ))?;
    } else {
        let ax = |a: &Axis| {
            format!(
                "{} .. {} step {} ({} values)",
                a.start,
                a.last(),
                a.step,
                a.count
            )
        };
        let mut s = String::new();
        s += &format!("file            {}\n", a.file.display());
        s += &format!("format version  {}\n", h.format_version);
        s += &format!("encoding        {}\n", h.encoding.name());
        s += &format!("samples/cell    {}\n", h.samples_per_cell);
        s += &format!(
            "paths           {}..{}{}\n",
            h.path_start,
            h.path_end,
            if h.is_complete() { "" } else { " (partial)" }
        );
        s += &format!("seed            {}\n", h.seed);
        s += &format!("rng             philox4x32-10 (id {})\n", h.rng_id);
        s += &format!("backend         {backend}\n");
        s += &format!("mu              {}\n", ax(&h.grid.mu));
        s += &format!("sigma           {}\n", ax(&h.grid.sigma));
        s += &format!("d               {}\n", ax(&h.grid.d));
        s += &format!("size            {} bytes\n", table.bytes().len());
        s += "checks          crc ok, bounds ok, ";
        match &monotone {
            Ok(()) => s += "monotone in d ok\n",
            Err(e) => s += &format!("NOT monotone in d: {e}\n"),
        }
        s += &format!(
            "provenance\n{}\n",
            serde_json::to_string_pretty(&provenance).expect("json")
        );
        out(&s)?;
    }
    if let Err(e) = monotone {
        return Err(Failure::Usage(anyhow::anyhow!("{}: {e}", a.file.display())));
    }
    Ok(())
}
