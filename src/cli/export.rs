//! `lanecast export`: a table cut, resampled and quantised for a device,
//! written as an artifact, a C header or a Rust source file.

use super::{Failure, InternalContext, UsageContext};
use crate::export::{self, ExportError, ExportSpec, OutputFormat};
use crate::format::{Encoding, write_atomic};
use anyhow::anyhow;
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `lanecast export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Source table [default: tables/default.lct].
    #[arg(long)]
    table: Option<PathBuf>,
    /// μ range `A,B` the deployment needs (μ of the normalised table).
    #[arg(long, value_name = "A,B", allow_hyphen_values = true)]
    mu_range: String,
    /// σ range `A,B`.
    #[arg(long, value_name = "A,B", allow_hyphen_values = true)]
    sigma_range: String,
    /// μ step of the export [default: the source's].
    #[arg(long)]
    mu_step: Option<f64>,
    /// σ step of the export [default: the source's].
    #[arg(long)]
    sigma_step: Option<f64>,
    /// d step of the export (the d axis runs from 0 to 1).
    #[arg(long, default_value_t = 0.01)]
    d_step: f64,
    /// Payload encoding: unorm16, unorm8 or f16.
    #[arg(long, default_value = "unorm16")]
    encoding: String,
    /// Flash budget in bytes for the table data (the artifact for lct and
    /// rust, the payload array for c); refused with advice when over.
    #[arg(long)]
    budget: Option<u64>,
    /// Output form: lct, c or rust.
    #[arg(long, default_value = "lct")]
    format: String,
    /// Identifier prefix in C and Rust output.
    #[arg(long, default_value = "lanecast_table")]
    name: String,
    /// Random points at which the error against the source is measured.
    #[arg(long, default_value_t = 200_000)]
    points: usize,
    /// Output file (written atomically).
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// μ added below --mu-range so that the cubic reading's lines of
    /// constant u stay inside the export [default: ln 2 = 0.693, rounded up
    /// to whole μ steps; 0 for none].
    #[arg(long)]
    mu_margin: Option<f64>,
    /// How the consumer reads the export (the error is measured that way):
    /// cubic (lanecast's default, lct_lookup LCT_CUBIC) or trilinear.
    #[arg(long, value_enum, default_value_t = super::lookup::Interp::Cubic)]
    interp: super::lookup::Interp,
}

fn range(flag: &str, text: &str) -> anyhow::Result<(f64, f64)> {
    let (a, b) = text
        .split_once(',')
        .ok_or_else(|| anyhow!("--{flag} `{text}` must be A,B, e.g. -4,0"))?;
    let num = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| anyhow!("--{flag} `{text}`: `{s}` is not a number"))
    };
    Ok((num(a)?, num(b)?))
}

/// Runs `lanecast export`.
pub fn run(a: ExportArgs) -> Result<(), Failure> {
    let encoding = super::parse_encoding(&a.encoding).usage()?;
    if !matches!(
        encoding,
        Encoding::Unorm16 | Encoding::Unorm8 | Encoding::F16
    ) {
        return Err(Failure::Usage(anyhow!(
            "--encoding {} is not for export; use unorm16, unorm8 or f16",
            a.encoding
        )));
    }
    let format = OutputFormat::from_name(&a.format)
        .ok_or_else(|| anyhow!("unknown --format `{}`: use lct, c or rust", a.format))
        .usage()?;
    let name = export::c_identifier(&a.name)
        .ok_or_else(|| {
            anyhow!(
                "--name `{}` must be letters, digits and _ (not starting with a digit)",
                a.name
            )
        })
        .usage()?;
    if a.points == 0 {
        return Err(Failure::Usage(anyhow!(
            "--points must be at least 1: the error is always measured"
        )));
    }
    // The measured errors are kept, one f64 a point, for the percentile.
    crate::resources::check_memory(
        &format!("measuring the error at {} points", a.points),
        (a.points as u64).saturating_mul(8),
    )
    .map_err(|e| {
        anyhow!(
            "{e}; use fewer --points (20000 gives the 99th percentile to about 1e-4)",
            e = crate::error::Chain(&e)
        )
    })
    .usage()?;
    let inputs: Vec<&std::path::Path> = a.table.iter().map(PathBuf::as_path).collect();
    super::check_output_path(&a.output, "output", &inputs).usage()?;
    let spec = ExportSpec {
        mu_range: range("mu-range", &a.mu_range).usage()?,
        sigma_range: range("sigma-range", &a.sigma_range).usage()?,
        mu_step: a.mu_step,
        sigma_step: a.sigma_step,
        d_step: a.d_step,
        encoding,
        scheme: a.interp.into(),
        mu_margin: a.mu_margin,
    };
    let source = super::prob::load_table(a.table.as_deref()).usage()?;
    let source_path = a
        .table
        .clone()
        .unwrap_or_else(|| PathBuf::from("(bundled) tables/default.lct"));
    let request = export::Request {
        format,
        name: &name,
        points: a.points,
        budget: a.budget,
        knobs: &FLAGS,
    };
    let origin = export::Origin {
        file: source_path.display().to_string(),
        command_line: std::env::args().collect(),
    };
    let made = export::artifact(&source.view(), &spec, &request, &origin).map_err(over_budget)?;
    let (grid, error, bytes) = (*made.table.view().grid(), made.error, &made.bytes);
    write_atomic(&a.output, bytes)
        .map_err(super::cannot_write)
        .internal()?;
    let flash = made.flash_bytes;
    if a.json {
        super::out(&format!(
            "{}\n",
            json!({
                "output": a.output.display().to_string(),
                "format": a.format,
                "grid": grid.spec(),
                "entries": grid.entries(),
                "encoding": encoding.name(),
                "flash_bytes": flash,
                "file_bytes": bytes.len(),
                "error": {"points": error.points, "max": error.max, "p99": error.p99, "rms": error.rms, "read_by": spec.scheme.name()},
            })
        ))?;
    } else {
        super::out(&format!(
            "wrote {} ({} form): mu {} x sigma {} x d {} = {} entries, {}, {flash} bytes of table data\nerror against {} over {} random points (read by the {} scheme): max {:.3e}, 99th percentile {:.3e}, RMS {:.3e}\n",
            a.output.display(),
            a.format,
            grid.mu.count,
            grid.sigma.count,
            grid.d.count,
            grid.entries(),
            encoding.name(),
            source_path.display(),
            error.points,
            a.interp.name(),
            error.max,
            error.p99,
            error.rms
        ))?;
    }
    Ok(())
}

/// The export's knobs by the names of this command's flags.
const FLAGS: export::KnobNames = export::KnobNames {
    encoding: "--encoding",
    d_step: "--d-step",
    mu_step: "--mu-step",
    sigma_step: "--sigma-step",
    mu_range: "--mu-range",
    sigma_range: "--sigma-range",
    budget: "--budget",
};

fn over_budget(e: ExportError) -> Failure {
    if let ExportError::Format(_) = e {
        // The library could not encode what it made: not the user's input.
        return Failure::Internal(anyhow::Error::new(e));
    }
    // The library names the spec's fields; a request it refuses names
    // the field first, which is a flag here.
    let text = crate::error::Chain(&e).to_string();
    let text = match &e {
        ExportError::BadRequest(_) => {
            text.replacen("d_step ", "--d-step ", 1)
                .replacen("mu_margin ", "--mu-margin ", 1)
        }
        _ => text,
    };
    Failure::Usage(anyhow!(text))
}
