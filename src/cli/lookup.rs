//! `lanecast lookup`: interpolated probabilities from a table.

use super::{Failure, UsageContext, out};
use crate::format::Table;
use crate::interp::{self, Lookup};
use anyhow::anyhow;
use serde_json::json;
use std::fmt::Write;
use std::path::PathBuf;

/// Arguments of `lanecast lookup`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Table file.
    file: PathBuf,
    /// μ of ln(headway / window length).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "points")]
    mu: Option<f64>,
    /// σ of ln(headway).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "points")]
    sigma: Option<f64>,
    /// Normalised critical gap (critical gap / window length), in [0, 1].
    #[arg(long, allow_hyphen_values = true, required_unless_present = "points")]
    d: Option<f64>,
    /// CSV file with header `mu,sigma,d` (`-` for stdin); writes `mu,sigma,d,p` rows.
    #[arg(long, conflicts_with_all = ["mu", "sigma", "d"])]
    points: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// How to read between the table's nodes.
    #[arg(long, value_enum, default_value_t = Interp::Cubic)]
    interp: Interp,
    /// Arithmetic: f64 (the default), or f32, the single-precision path of
    /// FPUs without double (lanecast::eval32, the C reader's
    /// -DLCT_EVAL_F32): the values a device computes, bit for bit (inputs
    /// rounded to f32; cubic scheme only).
    #[arg(long, value_enum, default_value_t = Precision::F64)]
    precision: Precision,
}

/// `--precision`: the evaluator's arithmetic.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// Double precision (the host's, Python's, the default everywhere).
    F64,
    /// Single precision (`lanecast::eval32`).
    F32,
}

/// The reader of one table in the precision asked for.
enum Reader<'a> {
    F64(interp::Interpolator<'a>),
    F32(crate::eval32::Interp32<'a>),
}

/// Points `--points` looks up in one call of [`Interpolator::points`].
///
/// [`Interpolator::points`]: interp::Interpolator::points
const BLOCK: usize = 4096;

impl Reader<'_> {
    /// Every row's lookup, in order, handed to `each` with its point, or
    /// the first failing row's line and error. The f64 reader checks every
    /// row first (nothing is handed on before an error), then reads them in
    /// blocks of [`BLOCK`] by
    /// [`Interpolator::points`](interp::Interpolator::points), whose values
    /// are `point`'s bit for bit; the f32 reader reads one at a time.
    fn points(
        &self,
        rows: &[(usize, [f64; 3])],
        mut each: impl FnMut([f64; 3], &Lookup),
    ) -> Result<(), (usize, interp::LookupError)> {
        let Reader::F64(ip) = self else {
            // (Its own checks, on the inputs rounded to f32.)
            for &(line, p @ [mu, sigma, d]) in rows {
                each(p, &self.point(mu, sigma, d).map_err(|e| (line, e))?);
            }
            return Ok(());
        };
        for &(line, [mu, sigma, d]) in rows {
            interp::check_point(mu, sigma, d).map_err(|e| (line, e))?;
        }
        let mut got = vec![Lookup::default(); BLOCK.min(rows.len())];
        let mut columns = [Vec::new(), Vec::new(), Vec::new()];
        for block in rows.chunks(BLOCK) {
            for (k, c) in columns.iter_mut().enumerate() {
                c.clear();
                c.extend(block.iter().map(|(_, p)| p[k]));
            }
            let got = &mut got[..block.len()];
            ip.points(&columns[0], &columns[1], &columns[2], got);
            for ((_, p), l) in block.iter().zip(got.iter()) {
                each(*p, l);
            }
        }
        Ok(())
    }

    fn point(&self, mu: f64, sigma: f64, d: f64) -> Result<Lookup, interp::LookupError> {
        match self {
            Reader::F64(i) => i.checked_point(mu, sigma, d),
            Reader::F32(i) => {
                let l = i.lookup(mu as f32, sigma as f32, d as f32)?;
                Ok(Lookup {
                    probability: f64::from(l.probability),
                    clamped_mu: l.clamped_mu,
                    clamped_sigma: l.clamped_sigma,
                    clamped_d: l.clamped_d,
                })
            }
        }
    }
}

/// `--interp`: the interpolation scheme ([`crate::interp::Scheme`]).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interp {
    /// Along constant u = mu - ln d, limited cubic in mu and sigma, linear in d (the default: follows the table's shape).
    Cubic,
    /// Trilinear at fixed mu: cheaper, up to 0.13 off at small sigma.
    Trilinear,
}

impl Interp {
    /// The scheme's name.
    pub fn name(self) -> &'static str {
        interp::Scheme::from(self).name()
    }
}

impl From<Interp> for interp::Scheme {
    fn from(i: Interp) -> interp::Scheme {
        match i {
            Interp::Cubic => interp::Scheme::Cubic,
            Interp::Trilinear => interp::Scheme::Trilinear,
        }
    }
}

/// Clamped points of `--points` warned about one by one.
const WARN_POINTS: usize = 10;

/// Warns that a point was clamped to the table's edge (numbers in their
/// shortest form: `1e308`, not 309 digits).
fn warn_clamped(l: &Lookup, mu: f64, sigma: f64, d: f64) {
    if l.clamped() {
        eprintln!(
            "lanecast: warning: (mu {mu:?}, sigma {sigma:?}, d {d:?}) lies outside the table; clamped{}{}{} to its edge",
            if l.clamped_mu { " mu" } else { "" },
            if l.clamped_sigma { " sigma" } else { "" },
            if l.clamped_d { " d" } else { "" },
        );
    }
}

fn lookup_json(l: &Lookup, mu: f64, sigma: f64, d: f64) -> serde_json::Value {
    json!({
        "mu": mu, "sigma": sigma, "d": d, "probability": l.probability,
        "clamped": { "mu": l.clamped_mu, "sigma": l.clamped_sigma, "d": l.clamped_d },
    })
}

/// Runs `lanecast lookup`.
pub fn run(a: Args) -> Result<(), Failure> {
    if a.precision == Precision::F32 && a.interp != Interp::Cubic {
        return Err(anyhow!(
            "--precision f32 reads by the cubic scheme only (the one exports are measured for); drop --interp {}",
            a.interp.name()
        ))
        .usage();
    }
    let table = Table::load(&a.file).usage()?;
    super::prob::require_complete(&table, Some(&a.file)).usage()?;
    let view = table.view();
    // One interpolator for every point (the same bits as one lookup).
    let reader = match a.precision {
        Precision::F64 => {
            Reader::F64(interp::Interpolator::new(&view).with_scheme(a.interp.into()))
        }
        Precision::F32 => Reader::F32(crate::eval32::Interp32::new(&view)),
    };
    if let Some(points) = &a.points {
        let text = super::read_text(points).usage()?;
        let rows = parse_points(&text)
            .map_err(|e| e.context(points.display().to_string()))
            .usage()?;
        let mut csv = String::from("mu,sigma,d,p\n");
        let mut js = Vec::new();
        // One line for each of the first clamped points, then a count: a
        // file of a million points off the table must not print a million
        // warnings.
        let mut clamped = 0usize;
        reader
            .points(&rows, |[mu, sigma, d], l| {
                if l.clamped() {
                    clamped += 1;
                    if clamped <= WARN_POINTS {
                        warn_clamped(l, mu, sigma, d);
                    }
                }
                if a.json {
                    js.push(lookup_json(l, mu, sigma, d));
                } else {
                    // (Writing to a String cannot fail.)
                    let _ = writeln!(csv, "{mu},{sigma},{d},{}", l.probability);
                }
            })
            .map_err(|(line, e)| {
                anyhow!(
                    "{} line {line}: {e}",
                    points.display(),
                    e = crate::error::Chain(&e)
                )
            })
            .usage()?;
        if clamped > WARN_POINTS {
            eprintln!(
                "lanecast: warning: {} more points lie outside the table and were clamped to its edge ({clamped} in all)",
                clamped - WARN_POINTS
            );
        }
        return if a.json {
            out(&format!("{}\n", serde_json::Value::Array(js)))
        } else {
            out(&csv)
        };
    }
    let (mu, sigma, d) = (
        a.mu.unwrap_or(f64::NAN),
        a.sigma.unwrap_or(f64::NAN),
        a.d.unwrap_or(f64::NAN),
    );
    let l = reader.point(mu, sigma, d).usage()?;
    warn_clamped(&l, mu, sigma, d);
    if a.json {
        out(&format!("{}\n", lookup_json(&l, mu, sigma, d)))
    } else {
        out(&format!("{}\n", l.probability))
    }
}

/// Parses CSV with a `mu,sigma,d` header (columns in any order, extra
/// columns ignored). Returns (line number, [mu, sigma, d]).
fn parse_points(text: &str) -> anyhow::Result<Vec<(usize, [f64; 3])>> {
    let mut rows = Vec::new();
    crate::csv_input::each(text, &["mu", "sigma", "d"], |columns, line, fields| {
        let mut v = [0.0; 3];
        for (k, &c) in columns.iter().enumerate() {
            let f = &fields[c];
            v[k] = f
                .parse()
                .map_err(|_| anyhow!("line {line}: `{f}` is not a number"))?;
        }
        rows.push((usize::try_from(line).unwrap_or(usize::MAX), v));
        Ok::<(), anyhow::Error>(())
    })?;
    Ok(rows)
}
