//! Table export for embedded consumers: cut a table to the (μ, σ) range a
//! deployment needs, resample its axes, quantise, check the size against a
//! flash budget, measure the error that all this introduces, and write the
//! result as an artifact, a C header or a Rust source file.
//!
//! The resampled table holds the source table's most accurate reading
//! ([`Scheme::Cubic`], [`Interpolator::point`]) at the new grid points. Its
//! error is measured at a dense set of seeded random points inside the
//! range: the export read by the scheme its consumer will use
//! ([`ExportSpec::scheme`]) against the source read by the cubic scheme,
//! reporting the largest, the 99th percentile and the root-mean-square
//! difference: resampling, quantisation and the consumer's reading.
//!
//! (The cubic scheme reads a table along lines of constant headway/gap
//! ratio, whose rows lie at μ + ln(d_j / d); near the low-d end of the μ
//! range those reads leave a cut table and clamp to its edge. Export a
//! range with a margin of a few tenths in μ beyond what the deployment
//! evaluates.)

use crate::format::{Encoding, FormatError, Table, TableView};
use crate::grid::{Axis, Grid};
use crate::interp::{Interpolator, Scheme};
use crate::rng::{philox4x32_10, uniform_open01};
use std::fmt::Write as _;

/// What to export.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportSpec {
    /// μ range `[lo, hi]` (on the source grid's μ axis).
    pub mu_range: (f64, f64),
    /// σ range `[lo, hi]`.
    pub sigma_range: (f64, f64),
    /// μ step (`None`: the source's).
    pub mu_step: Option<f64>,
    /// σ step (`None`: the source's).
    pub sigma_step: Option<f64>,
    /// d step; the d axis runs from 0 to 1.
    pub d_step: f64,
    /// Payload encoding.
    pub encoding: Encoding,
    /// How the consumer reads the export: the error is measured that way.
    pub scheme: Scheme,
    /// μ added below `mu_range` (rounded up to whole μ steps, clipped to the
    /// source), so that the cubic scheme's lines of constant u stay inside
    /// the export; `None`: [`ExportSpec::auto_mu_margin`].
    pub mu_margin: Option<f64>,
}

impl ExportSpec {
    /// The default μ margin, ln 2: from the lowest point of the range a
    /// line of constant u = μ − ln d reaches μ + ln(d_j / d), at most
    /// ln(d_1 / d_2) = −ln 2 below it on the first d cell after 0 (the
    /// rows at or above P's near-step; above the range the lines meet
    /// P ≈ 1, and no margin is needed there). Without it, a table cut at
    /// μ = −4 with d step 0.02 was 0.23 off next to its low edge.
    pub fn auto_mu_margin() -> f64 {
        core::f64::consts::LN_2
    }
}

/// The output form.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    /// A `.lct` artifact (docs/FORMAT.md).
    Lct,
    /// A C header: axis constants and a `static const` array of the payload.
    C,
    /// A Rust source file holding the artifact's bytes, for
    /// `TableView::parse` (no_std).
    Rust,
}

impl OutputFormat {
    /// `lct`, `c` or `rust`.
    pub fn from_name(name: &str) -> Option<OutputFormat> {
        Some(match name {
            "lct" => OutputFormat::Lct,
            "c" => OutputFormat::C,
            "rust" => OutputFormat::Rust,
            _ => return None,
        })
    }
}

/// Why an export cannot be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// The request itself is wrong (range outside the table, bad step).
    #[error("{0}")]
    BadRequest(String),
    /// The exported table's axes make no valid grid; why is the source.
    #[error("the exported axes make no valid grid")]
    Grid(#[source] crate::grid::GridError),
    /// The result would not fit the budget; the message says which knob
    /// would make it fit.
    #[error("{0}")]
    OverBudget(String),
    /// The table could not be encoded (the cause is the source).
    #[error("the exported table cannot be encoded")]
    Format(#[source] FormatError),
}

/// The error the export introduces, measured against the source table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasuredError {
    /// Points compared.
    pub points: usize,
    /// Largest |exported − source|.
    pub max: f64,
    /// Root mean square of exported − source.
    pub rms: f64,
    /// 99th percentile of |exported − source| (the maximum sits where P is
    /// nearly a step in d, at small σ).
    pub p99: f64,
}

/// An exported table with its measured error.
#[derive(Clone, Debug)]
pub struct Export {
    /// The exported table (an artifact).
    pub table: Table,
    /// The error against the source.
    pub error: MeasuredError,
}

/// Bytes the data of an export occupies in flash: the whole artifact for
/// [`OutputFormat::Lct`] and [`OutputFormat::Rust`], the payload array for
/// [`OutputFormat::C`].
pub fn flash_bytes(
    grid: &Grid,
    encoding: Encoding,
    format: OutputFormat,
    provenance_len: usize,
) -> u64 {
    let payload = grid.entries() * encoding.entry_size() as u64;
    match format {
        OutputFormat::C => payload,
        _ => {
            let head = crate::format::HEADER_LEN as u64 + provenance_len as u64;
            head.div_ceil(crate::format::PAYLOAD_ALIGN as u64) * crate::format::PAYLOAD_ALIGN as u64
                + payload
        }
    }
}

fn sub_axis(
    name: &'static str,
    flag: &str,
    source: &Axis,
    (lo, hi): (f64, f64),
    step: Option<f64>,
) -> Result<Axis, ExportError> {
    let bad = |s: String| Err(ExportError::BadRequest(s));
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return bad(format!(
            "--{flag}-range {lo},{hi} must be two finite numbers, low first"
        ));
    }
    let tol = 1e-9 * source.step.max(1e-300);
    if lo < source.start - tol || hi > source.last() + tol {
        return bad(format!(
            "--{flag}-range {lo},{hi} reaches beyond the table's {name} axis {}..{}",
            source.start,
            source.last()
        ));
    }
    let step = step.unwrap_or(source.step);
    if !(step.is_finite() && step > 0.0) {
        return bad(format!("--{flag}-step {step} must be positive"));
    }
    if hi == lo {
        return Ok(Axis {
            start: lo,
            step: source.step,
            count: 1,
        });
    }
    let intervals = ((hi - lo) / step).round();
    // Checked as a float before it becomes an integer: `as u32` saturates
    // and the `+ 1` then wrapped to a count of 0.
    if intervals + 1.0 > f64::from(crate::grid::MAX_AXIS_COUNT) {
        return bad(format!(
            "--{flag}-step {step:?} gives {:.4e} values over {lo}..{hi}, more than the {} an axis can hold: use a larger --{flag}-step",
            intervals + 1.0,
            crate::grid::MAX_AXIS_COUNT
        ));
    }
    if ((intervals * step) - (hi - lo)).abs() > 1e-9 * (hi - lo).max(step) || intervals < 1.0 {
        return bad(format!(
            "--{flag}-step {step} does not divide the range {lo}..{hi} into whole steps"
        ));
    }
    Ok(Axis {
        start: lo,
        step,
        count: intervals as u32 + 1,
    })
}

/// The grid of an export of a table on `source`.
pub fn export_grid(source: &Grid, spec: &ExportSpec) -> Result<Grid, ExportError> {
    let mut mu = sub_axis("mu", "mu", &source.mu, spec.mu_range, spec.mu_step)?;
    let margin = spec.mu_margin.unwrap_or_else(ExportSpec::auto_mu_margin);
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(ExportError::BadRequest(format!(
            "mu_margin {margin} must be a non-negative number"
        )));
    }
    if mu.count > 1 && margin > 0.0 {
        // Whole steps below, as far as the source reaches.
        let room = ((mu.start - source.mu.start) / mu.step + 1e-9)
            .floor()
            .max(0.0);
        let k = (margin / mu.step - 1e-9).ceil().min(room);
        mu = Axis {
            start: mu.start - k * mu.step,
            step: mu.step,
            count: mu.count + k as u32,
        };
    }
    let sigma = sub_axis(
        "sigma",
        "sigma",
        &source.sigma,
        spec.sigma_range,
        spec.sigma_step,
    )?;
    if source.d.start != 0.0 || (source.d.last() - 1.0).abs() > 1e-9 {
        return Err(ExportError::BadRequest(
            "the source table's d axis must run from 0 to 1".into(),
        ));
    }
    if spec.d_step > 0.0 && 1.0 / spec.d_step + 1.0 > f64::from(crate::grid::MAX_AXIS_COUNT) {
        return Err(ExportError::BadRequest(format!(
            "d_step {:?} gives more than the {} values an axis can hold: use a larger --d-step (e.g. 0.01)",
            spec.d_step,
            crate::grid::MAX_AXIS_COUNT
        )));
    }
    let d = sub_axis("d", "d", &source.d, (0.0, 1.0), Some(spec.d_step)).map_err(|_| {
        ExportError::BadRequest(format!(
            "d_step {} must divide 1 into whole steps (e.g. 0.01, 0.02, 0.05)",
            spec.d_step
        ))
    })?;
    let grid = Grid { mu, sigma, d };
    grid.validate().map_err(ExportError::Grid)?;
    Ok(grid)
}

/// Steps worth suggesting for an axis, finest first.
const NICE_STEPS: [f64; 16] = [
    0.001, 0.002, 0.0025, 0.004, 0.005, 0.01, 0.0125, 0.02, 0.025, 0.04, 0.05, 0.1, 0.125, 0.2,
    0.25, 0.5,
];

/// `x` without the rounding noise of a product of steps (12 digits).
fn short(x: f64) -> f64 {
    let scale = 10f64.powi(11 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// Random points at which each knob of [`check_budget`]'s advice is
/// measured (the 99th percentile to about 1e-4).
pub const ADVICE_POINTS: usize = 20_000;

/// What the knobs of an export are called in [`check_budget`]'s advice: by
/// default the [`ExportSpec`] field names; a front end passes its own
/// (the command line its flags).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KnobNames {
    /// [`ExportSpec::encoding`].
    pub encoding: &'static str,
    /// [`ExportSpec::d_step`].
    pub d_step: &'static str,
    /// [`ExportSpec::mu_step`].
    pub mu_step: &'static str,
    /// [`ExportSpec::sigma_step`].
    pub sigma_step: &'static str,
    /// [`ExportSpec::mu_range`].
    pub mu_range: &'static str,
    /// [`ExportSpec::sigma_range`].
    pub sigma_range: &'static str,
    /// The budget.
    pub budget: &'static str,
}

impl KnobNames {
    /// The [`ExportSpec`] field names.
    pub const SPEC: KnobNames = KnobNames {
        encoding: "encoding",
        d_step: "d_step",
        mu_step: "mu_step",
        sigma_step: "sigma_step",
        mu_range: "mu_range",
        sigma_range: "sigma_range",
        budget: "budget",
    };
}

/// Checks `grid` in `encoding` against `budget` bytes; when over, the error
/// names the knobs that would make it fit, each with its size and its
/// error measured as [`export`] would report it (on [`ADVICE_POINTS`]
/// points).
pub fn check_budget(
    table: &TableView<'_>,
    spec: &ExportSpec,
    format: OutputFormat,
    provenance_len: usize,
    budget: u64,
) -> Result<(), ExportError> {
    check_budget_named(
        table,
        spec,
        format,
        provenance_len,
        budget,
        &KnobNames::SPEC,
    )
}

/// [`check_budget`] with the knobs called by `names`.
pub fn check_budget_named(
    table: &TableView<'_>,
    spec: &ExportSpec,
    format: OutputFormat,
    provenance_len: usize,
    budget: u64,
    names: &KnobNames,
) -> Result<(), ExportError> {
    let source = table.grid();
    let grid = export_grid(source, spec)?;
    let need = flash_bytes(&grid, spec.encoding, format, provenance_len);
    if need <= budget {
        return Ok(());
    }
    let fits = |s: &ExportSpec| {
        export_grid(source, s)
            .ok()
            .map(|g| flash_bytes(&g, s.encoding, format, provenance_len))
            .filter(|&b| b <= budget)
    };
    let mut knobs = Vec::new();
    let measured = |s: &ExportSpec| match export(table, s, "{}", ADVICE_POINTS) {
        Ok(e) => format!(
            "max error {:.2e}, 99th percentile {:.2e}",
            e.error.max, e.error.p99
        ),
        Err(e) => format!("not measured: {e}"),
    };
    for enc in [Encoding::Unorm8, Encoding::F16, Encoding::Unorm16] {
        if enc.entry_size() < spec.encoding.entry_size() {
            let s = ExportSpec {
                encoding: enc,
                ..spec.clone()
            };
            if let Some(b) = fits(&s) {
                knobs.push(format!(
                    "{} {} ({b} bytes; {})",
                    names.encoding,
                    enc.name(),
                    measured(&s)
                ));
                break;
            }
        }
    }
    if let Some((step, b)) = NICE_STEPS
        .iter()
        .filter(|&&s| s > spec.d_step)
        .find_map(|&s| {
            fits(&ExportSpec {
                d_step: s,
                ..spec.clone()
            })
            .map(|b| (s, b))
        })
    {
        let s = ExportSpec {
            d_step: step,
            ..spec.clone()
        };
        knobs.push(format!(
            "{} {step} ({b} bytes; {})",
            names.d_step,
            measured(&s)
        ));
    }
    let mu_step = spec.mu_step.unwrap_or(source.mu.step);
    if let Some((k, b)) = (1..=64).find_map(|k| {
        fits(&ExportSpec {
            mu_step: Some(mu_step * f64::from(2 * k)),
            ..spec.clone()
        })
        .map(|b| (k, b))
    }) {
        let s = ExportSpec {
            mu_step: Some(mu_step * f64::from(2 * k)),
            ..spec.clone()
        };
        knobs.push(format!(
            "{} {} ({b} bytes; {})",
            names.mu_step,
            short(mu_step * f64::from(2 * k)),
            measured(&s)
        ));
    }
    let sigma_step = spec.sigma_step.unwrap_or(source.sigma.step);
    if let Some((k, b)) = (1..=64).find_map(|k| {
        fits(&ExportSpec {
            sigma_step: Some(sigma_step * f64::from(2 * k)),
            ..spec.clone()
        })
        .map(|b| (k, b))
    }) {
        let s = ExportSpec {
            sigma_step: Some(sigma_step * f64::from(2 * k)),
            ..spec.clone()
        };
        knobs.push(format!(
            "{} {} ({b} bytes; {})",
            names.sigma_step,
            short(sigma_step * f64::from(2 * k)),
            measured(&s)
        ));
    }
    let entry = spec.encoding.entry_size();
    let mut msg = format!(
        "the export needs {need} bytes (mu {} x sigma {} x d {} entries x {entry} byte{}{}), over {} {budget}",
        grid.mu.count,
        grid.sigma.count,
        grid.d.count,
        if entry == 1 { "" } else { "s" },
        if format == OutputFormat::C {
            String::new()
        } else {
            " + header and provenance".to_string()
        },
        names.budget
    );
    if knobs.is_empty() {
        msg += &format!(
            "; no single knob fits it: narrow {} and {}, or raise {}",
            names.mu_range, names.sigma_range, names.budget
        );
    } else {
        msg += &format!(
            "; any one of these would fit: {}; or narrow {} / {}",
            knobs.join(", "),
            names.mu_range,
            names.sigma_range
        );
    }
    Err(ExportError::OverBudget(msg))
}

/// Where an export comes from, for its provenance and its comment.
#[derive(Clone, Debug)]
pub struct Origin {
    /// The source table's file, as the user named it.
    pub file: String,
    /// The command line that asked for the export.
    pub command_line: Vec<String>,
}

/// A finished export: the table with its provenance (the measured error
/// included), the bytes of the file in the chosen form, and its size in
/// flash.
#[derive(Clone, Debug)]
pub struct Artifact {
    /// The exported table.
    pub table: Table,
    /// The file's bytes: the artifact, a C header or a Rust source.
    pub bytes: Vec<u8>,
    /// The error against the source.
    pub error: MeasuredError,
    /// Bytes of table data in flash ([`flash_bytes`]).
    pub flash_bytes: u64,
}

/// What [`artifact`] is asked for, besides the source and the spec.
#[derive(Clone, Copy, Debug)]
pub struct Request<'a> {
    /// The form of the file.
    pub format: OutputFormat,
    /// The C or Rust identifier of the table ([`c_identifier`]).
    pub name: &'a str,
    /// Random points the error is measured on.
    pub points: usize,
    /// Flash budget for the table data, in bytes.
    pub budget: Option<u64>,
    /// The knobs' names in messages.
    pub knobs: &'a KnobNames,
}

/// Exports `source` by `spec` as `request` says: checks the budget before
/// any resampling (with the provenance as long as it will be) and again
/// after, measures the error, records source, grid, encoding and error in
/// the provenance, and renders the file.
pub fn artifact(
    source: &TableView<'_>,
    spec: &ExportSpec,
    request: &Request<'_>,
    origin: &Origin,
) -> Result<Artifact, ExportError> {
    let h = source.header();
    let grid = export_grid(source.grid(), spec)?;
    let provenance = |error: Option<MeasuredError>| {
        serde_json::json!({
            "exported_from": {
                "file": origin.file,
                "payload_crc32": format!("{:08x}", h.payload_crc32),
                "provenance_crc32": format!("{:08x}", h.provenance_crc32),
                "grid": source.grid().spec(),
                "samples_per_cell": h.samples_per_cell,
                "seed": h.seed,
            },
            "export": {
                "grid": grid.spec(),
                "encoding": spec.encoding.name(),
                "resampling": "the source read by the cubic scheme at the new grid points",
            },
            "measured_error": error.map(|e| serde_json::json!({
                "points": e.points, "max": e.max, "rms": e.rms, "p99": e.p99,
                "read_by": format!("the export by the {} scheme, the source by the cubic scheme", spec.scheme.name()),
            })),
            "crate_version": env!("CARGO_PKG_VERSION"),
            "command_line": origin.command_line,
        })
        .to_string()
    };
    let budget = |provenance_len: usize| match request.budget {
        Some(b) => check_budget_named(
            source,
            spec,
            request.format,
            provenance_len,
            b,
            request.knobs,
        ),
        None => Ok(()),
    };
    // Fail fast, before resampling, with the provenance's size as it will be.
    let widest = 0.123_456_789_012_345_6;
    budget(
        provenance(Some(MeasuredError {
            points: request.points,
            max: widest,
            rms: widest,
            p99: widest,
        }))
        .len(),
    )?;
    let first = export(source, spec, &provenance(None), request.points)?;
    let error = first.error;
    let v = first.table.view();
    let values: Vec<f64> = (0..v.grid().entries() as usize)
        .map(|i| v.get_flat(i))
        .collect();
    let table = encode(&grid, &values, h, spec.encoding, &provenance(Some(error)))?;
    let provenance_len = table.view().provenance().len();
    budget(provenance_len)?;
    let comment = format!(
        "lanecast table exported by `lanecast export` (lanecast {})\nsource: {} (payload CRC-32 {:08x}, provenance CRC-32 {:08x}; {} paths per cell, seed {})\ngrid: {}\nencoding: {}\nmeasured error against the source, {} random points (this table read by the {} scheme, the source by the cubic): max {:.3e}, 99th percentile {:.3e}, RMS {:.3e}",
        env!("CARGO_PKG_VERSION"),
        origin.file,
        h.payload_crc32,
        h.provenance_crc32,
        h.samples_per_cell,
        h.seed,
        grid.spec(),
        spec.encoding.name(),
        error.points,
        spec.scheme.name(),
        error.max,
        error.p99,
        error.rms
    );
    let bytes = match request.format {
        OutputFormat::Lct => table.bytes().to_vec(),
        OutputFormat::C => to_c_header(&table, request.name, &comment).into_bytes(),
        OutputFormat::Rust => to_rust_source(&table, request.name, &comment).into_bytes(),
    };
    Ok(Artifact {
        flash_bytes: flash_bytes(&grid, spec.encoding, request.format, provenance_len),
        table,
        bytes,
        error,
    })
}

/// The exported table of `values` on `grid`, keeping the source's paths per
/// cell and seed (`source`: its header).
fn encode(
    grid: &Grid,
    values: &[f64],
    source: &crate::format::Header,
    encoding: Encoding,
    provenance: &str,
) -> Result<Table, ExportError> {
    Table::from_probabilities(
        *grid,
        values,
        source.samples_per_cell,
        source.seed,
        encoding,
        provenance,
    )
    .map_err(ExportError::Format)
}

/// Resamples `source` onto the grid of `spec`, quantises it and measures the
/// error on `points` seeded random points.
pub fn export(
    source: &TableView<'_>,
    spec: &ExportSpec,
    provenance: &str,
    points: usize,
) -> Result<Export, ExportError> {
    let grid = export_grid(source.grid(), spec)?;
    let interp = Interpolator::new(source);
    let mut values = Vec::with_capacity(grid.entries() as usize);
    for i in 0..grid.mu.count {
        let mu = grid.mu.value(i);
        for s in 0..grid.sigma.count {
            let sigma = grid.sigma.value(s);
            for j in 0..grid.d.count {
                let d = grid.d.value(j).min(1.0);
                values.push(interp.point(mu, sigma, d).probability);
            }
        }
    }
    let table = encode(&grid, &values, source.header(), spec.encoding, provenance)?;
    let error = measure(source, &table.view(), spec.scheme, points, spec.mu_range);
    Ok(Export { table, error })
}

/// Largest, 99th-percentile and RMS difference between `exported` read by
/// `scheme` and `source` read by [`Scheme::Cubic`] at `points` seeded
/// random (μ, σ, d) with μ in `mu_range`, σ in the exported σ axis and d in
/// (0, 1].
pub fn measure(
    source: &TableView<'_>,
    exported: &TableView<'_>,
    scheme: Scheme,
    points: usize,
    mu_range: (f64, f64),
) -> MeasuredError {
    let a = Interpolator::new(source);
    let b = Interpolator::new(exported).with_scheme(scheme);
    let g = exported.grid();
    let (mut max, mut sum2) = (0f64, 0f64);
    let mut abs = Vec::with_capacity(points);
    for k in 0..points {
        let w = philox4x32_10([k as u32, (k >> 32) as u32, 0, 0x65787074], [2021, 7]);
        let mu = mu_range.0 + f64::from(uniform_open01(w[0])) * (mu_range.1 - mu_range.0);
        let sigma =
            g.sigma.start + f64::from(uniform_open01(w[1])) * (g.sigma.last() - g.sigma.start);
        let d = f64::from(uniform_open01(w[2]));
        let diff = b.point(mu, sigma, d).probability - a.point(mu, sigma, d).probability;
        max = max.max(diff.abs());
        sum2 += diff * diff;
        abs.push(diff.abs());
    }
    abs.sort_by(f64::total_cmp);
    let p99 = abs
        .get((points * 99 / 100).min(points.saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    MeasuredError {
        points,
        max,
        rms: (sum2 / points.max(1) as f64).sqrt(),
        p99,
    }
}

/// An identifier made of `name`'s ASCII letters, digits and underscores.
pub fn c_identifier(name: &str) -> Option<String> {
    let ok = !name.is_empty()
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !name.starts_with(|c: char| c.is_ascii_digit());
    ok.then(|| name.to_string())
}

/// The C header form: axis constants, the encoding and a `static const`
/// array of the payload, with `comment` (source, hash, measured error) on
/// top. `name` prefixes every identifier.
pub fn to_c_header(table: &Table, name: &str, comment: &str) -> String {
    let v = table.view();
    let h = v.header();
    let g = h.grid;
    let up = name.to_uppercase();
    let mut s = String::new();
    let _ = writeln!(s, "/*");
    for line in comment.lines() {
        let _ = writeln!(s, " * {}", line.replace("*/", "* /"));
    }
    let _ = writeln!(
        s,
        " *\n * Read it with c/lanecast.h: lct_table_from_arrays(&t, {name}_AXES, {up}_ENCODING,\n *     {up}_SAMPLES, {name}_payload, sizeof {name}_payload).\n */"
    );
    let _ = writeln!(s, "#ifndef {up}_H\n#define {up}_H\n\n#include <stdint.h>\n");
    let _ = writeln!(
        s,
        "/* Encoding code of docs/FORMAT.md: {} ({} byte(s) per entry). */\n#define {up}_ENCODING {}u",
        h.encoding.name(),
        h.encoding.entry_size(),
        h.encoding.code()
    );
    let _ = writeln!(s, "#define {up}_SAMPLES {}ull", h.samples_per_cell);
    let _ = writeln!(
        s,
        "#define {up}_ENTRIES {}u /* mu x sigma x d, d fastest */\n",
        g.entries()
    );
    let _ = writeln!(
        s,
        "/* Axes: start, step, count for mu, sigma, d (bit-exact doubles). */\nstatic const double {name}_AXES[9] = {{"
    );
    for (axis, n) in [(&g.mu, "mu"), (&g.sigma, "sigma"), (&g.d, "d")] {
        let _ = writeln!(
            s,
            "    {}, {}, {}, /* {n}: {} .. {} */",
            c_double(axis.start),
            c_double(axis.step),
            axis.count,
            axis.start,
            axis.last()
        );
    }
    let _ = writeln!(s, "}};\n");
    let payload = v.payload();
    let _ = writeln!(
        s,
        "static const uint8_t {name}_payload[{}] = {{",
        payload.len()
    );
    for chunk in payload.chunks(16) {
        let row: Vec<String> = chunk.iter().map(|b| format!("0x{b:02x}")).collect();
        let _ = writeln!(s, "    {},", row.join(", "));
    }
    let _ = writeln!(s, "}};\n\n#endif /* {up}_H */");
    s
}

/// A double as a C hexadecimal floating literal (exact).
fn c_double(x: f64) -> String {
    if x == 0.0 {
        return if x.is_sign_negative() {
            "-0.0".into()
        } else {
            "0.0".into()
        };
    }
    let bits = x.to_bits();
    let sign = if bits >> 63 == 1 { "-" } else { "" };
    let exp = ((bits >> 52) & 0x7ff) as i64;
    let man = bits & ((1u64 << 52) - 1);
    if exp == 0 {
        return format!("{sign}0x0.{man:013x}p-1022");
    }
    format!("{sign}0x1.{man:013x}p{}", exp - 1023)
}

/// The Rust source form: the artifact's bytes as a `static`, to be parsed
/// with `lanecast::format::TableView::parse` (which works without std).
pub fn to_rust_source(table: &Table, name: &str, comment: &str) -> String {
    let mut s = String::new();
    for line in comment.lines() {
        let _ = writeln!(s, "// {line}");
    }
    let bytes = table.bytes();
    let up = name.to_uppercase();
    let _ = writeln!(
        s,
        "//\n// Parse with `lanecast::format::TableView::parse(&{up}.0)` (no_std, no allocation).\n\n/// A lanecast table artifact (docs/FORMAT.md), 16-byte aligned.\n#[repr(C, align(16))]\npub struct {}Bytes(pub [u8; {}]);\n\n/// The exported table.\npub static {up}: {}Bytes = {}Bytes([",
        camel(name),
        bytes.len(),
        camel(name),
        camel(name)
    );
    for chunk in bytes.chunks(16) {
        let row: Vec<String> = chunk.iter().map(|b| format!("0x{b:02x}")).collect();
        let _ = writeln!(s, "    {},", row.join(", "));
    }
    let _ = writeln!(s, "]);");
    s
}

fn camel(name: &str) -> String {
    name.split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c_doubles_are_exact() {
        for x in [1.0, -6.0, 0.025, 0.005, 1e-300, -2.5, 0.1] {
            let s = c_double(x);
            // Parse the hex float back.
            let neg = s.starts_with('-');
            let t = s.trim_start_matches('-').trim_start_matches("0x");
            let (m, e) = t.split_once('p').unwrap();
            let (int, frac) = m.split_once('.').unwrap();
            let man = u64::from_str_radix(frac, 16).unwrap() as f64 / 2f64.powi(52);
            let v = (int.parse::<f64>().unwrap() + man) * 2f64.powi(e.parse().unwrap());
            assert_eq!(if neg { -v } else { v }, x, "{s}");
        }
        assert_eq!(c_double(0.0), "0.0");
    }

    #[test]
    fn identifiers_and_names() {
        assert_eq!(
            c_identifier("lanecast_table").as_deref(),
            Some("lanecast_table")
        );
        assert_eq!(c_identifier("9x"), None);
        assert_eq!(c_identifier("a-b"), None);
        assert_eq!(camel("lanecast_table"), "LanecastTable");
    }
}
