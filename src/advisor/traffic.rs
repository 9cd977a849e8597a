//! Traffic parameters per link, lane and time interval, and their fit from
//! detector records.
//!
//! # Parameter file (CSV)
//!
//! Header `link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag`; one
//! row per link, lane (0 = rightmost) and interval [start_s, end_s). `mu_t`
//! and `sigma` are the mean and standard deviation of ln(time headway in s),
//! `speed_mps` the mean speed, `count` the number of headways they were
//! fitted from. A row whose `flag` is not empty (`too_few_vehicles`) has
//! empty parameters: the advisor reports them missing.
//!
//! # Detector records (CSV)
//!
//! Header with at least `detector,lane,time_s,speed_mps` (any order, other
//! columns ignored): one row per vehicle passage. `detector` names the link
//! the detector measures (as in the seed paper, one detector at the middle
//! of each link).

use std::collections::BTreeMap;
use std::fmt;

/// Default interval length (s), as in the seed paper.
pub const DEFAULT_INTERVAL: f64 = 900.0;
/// Default fewest headways for a fitted interval.
pub const DEFAULT_MIN_COUNT: usize = 30;

/// Fitted traffic of one lane in one interval.
#[derive(Clone, Debug, PartialEq)]
pub struct LaneTraffic {
    /// Link id.
    pub link: String,
    /// Lane, 0 = rightmost.
    pub lane: u32,
    /// Interval start (s).
    pub start: f64,
    /// Interval end (s).
    pub end: f64,
    /// Mean speed (m/s), time-headway lognormal μ_t and σ; `None` when the
    /// interval had too few vehicles.
    pub fit: Option<(f64, f64, f64)>,
    /// Headways the fit used.
    pub count: usize,
}

/// Traffic parameters, looked up by link, lane and time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrafficParams {
    rows: BTreeMap<(String, u32), Vec<LaneTraffic>>,
}

/// Bad CSV, with the line number.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrafficError {
    /// A line that cannot be read.
    Line {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// A problem with the file as a whole.
    File(String),
    /// The text is not CSV lanecast can read (the cause is the source).
    Csv(#[source] crate::csv_input::CsvProblem),
}

impl fmt::Display for TrafficError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrafficError::Line { line, why } => write!(f, "line {line}: {why}"),
            TrafficError::File(s) => write!(f, "{s}"),
            TrafficError::Csv(_) => write!(f, "not readable CSV"),
        }
    }
}

/// One vehicle passage: time (s), speed (m/s), line number.
type Passage = (f64, f64, usize);

/// CSV rows: (1-based line number, fields).
type Rows = Vec<(usize, Vec<String>)>;

/// Reads CSV text (through [`crate::csv_input`]): the indices of `need` in
/// the header, and the rows with their line numbers.
fn csv(text: &str, need: &[&str]) -> Result<(Vec<usize>, Rows), TrafficError> {
    let r = crate::csv_input::read(text, need).map_err(|e| match e {
        crate::csv_input::CsvProblem::Row { line, why } => TrafficError::Line {
            line: line as usize,
            why,
        },
        e @ crate::csv_input::CsvProblem::MissingColumn { .. } => TrafficError::Line {
            line: 1,
            why: e.to_string().trim_start_matches("line 1: ").to_string(),
        },
        e => TrafficError::Csv(e),
    })?;
    let rows = r
        .rows
        .into_iter()
        .map(|(line, rec)| (line as usize, rec.iter().map(str::to_string).collect()))
        .collect();
    Ok((r.columns, rows))
}

fn field<'r>(
    row: &'r [String],
    col: usize,
    line: usize,
    name: &str,
) -> Result<&'r str, TrafficError> {
    row.get(col)
        .map(String::as_str)
        .ok_or_else(|| TrafficError::Line {
            line,
            why: format!("missing `{name}` field"),
        })
}

fn number(row: &[String], col: usize, line: usize, name: &str) -> Result<f64, TrafficError> {
    let s = field(row, col, line, name)?;
    let v: f64 = s.parse().map_err(|_| TrafficError::Line {
        line,
        why: format!("{name} `{s}` is not a number"),
    })?;
    if !v.is_finite() {
        return Err(TrafficError::Line {
            line,
            why: format!("{name} `{s}` is not finite"),
        });
    }
    Ok(v)
}

fn lane_number(row: &[String], col: usize, line: usize) -> Result<u32, TrafficError> {
    let s = field(row, col, line, "lane")?;
    s.parse().map_err(|_| TrafficError::Line {
        line,
        why: format!("lane `{s}` is not a lane index (0 = rightmost)"),
    })
}

impl TrafficParams {
    /// The parameters of `link`, `lane` at time `t` (s), if present and fitted.
    pub fn at(&self, link: &str, lane: u32, t: f64) -> Option<&LaneTraffic> {
        self.rows
            .get(&(link.to_string(), lane))?
            .iter()
            .find(|r| r.start <= t && t < r.end)
    }

    /// Adds a row.
    pub fn push(&mut self, row: LaneTraffic) {
        let v = self.rows.entry((row.link.clone(), row.lane)).or_default();
        v.push(row);
        v.sort_by(|a, b| a.start.total_cmp(&b.start));
    }

    /// All rows, by link, lane and time.
    pub fn rows(&self) -> impl Iterator<Item = &LaneTraffic> {
        self.rows.values().flatten()
    }

    /// The parameters of several runs (or days) of the same road combined:
    /// for every link, lane and interval, the headway-count-weighted mean of
    /// the fitted speed, μ_t and σ over the parts that have a fit there, and
    /// the sum of the counts; an interval no part could fit stays unfitted.
    /// Intervals are matched by their start and end.
    pub fn average(parts: &[TrafficParams]) -> TrafficParams {
        type Key = (String, u32, u64, u64);
        let mut sums: BTreeMap<Key, (f64, f64, f64, f64, usize)> = BTreeMap::new();
        for p in parts {
            for r in p.rows() {
                let key = (r.link.clone(), r.lane, r.start.to_bits(), r.end.to_bits());
                let e = sums.entry(key).or_insert((0.0, 0.0, 0.0, 0.0, 0));
                e.4 += r.count;
                if let Some((v, mu, sg)) = r.fit {
                    let w = r.count.max(1) as f64;
                    e.0 += w * v;
                    e.1 += w * mu;
                    e.2 += w * sg;
                    e.3 += w;
                }
            }
        }
        let mut out = TrafficParams::default();
        for ((link, lane, start, end), (v, mu, sg, w, count)) in sums {
            out.push(LaneTraffic {
                link,
                lane,
                start: f64::from_bits(start),
                end: f64::from_bits(end),
                fit: (w > 0.0).then(|| (v / w, mu / w, sg / w)),
                count,
            });
        }
        out
    }

    /// Parses a parameter file.
    pub fn from_csv(text: &str) -> Result<TrafficParams, TrafficError> {
        let need = [
            "link",
            "lane",
            "start_s",
            "end_s",
            "speed_mps",
            "mu_t",
            "sigma",
            "count",
            "flag",
        ];
        let (c, rows) = csv(text, &need)?;
        let mut p = TrafficParams::default();
        for (line, row) in rows {
            let flag = row.get(c[8]).map_or("", String::as_str);
            let (start, end) = (
                number(&row, c[2], line, "start_s")?,
                number(&row, c[3], line, "end_s")?,
            );
            if end <= start {
                return Err(TrafficError::Line {
                    line,
                    why: format!("interval {start}..{end} is empty"),
                });
            }
            let count_s = field(&row, c[7], line, "count")?;
            let count = count_s.parse().map_err(|_| TrafficError::Line {
                line,
                why: format!("count `{count_s}` is not a whole number"),
            })?;
            let fit = if flag.is_empty() {
                let v = number(&row, c[4], line, "speed_mps")?;
                let mu = number(&row, c[5], line, "mu_t")?;
                let s = number(&row, c[6], line, "sigma")?;
                if v <= 0.0 || s < 0.0 {
                    return Err(TrafficError::Line {
                        line,
                        why: format!("speed {v} must be > 0 and sigma {s} >= 0"),
                    });
                }
                Some((v, mu, s))
            } else {
                None
            };
            let link = field(&row, c[0], line, "link")?.to_string();
            let lane = lane_number(&row, c[1], line)?;
            if p.at(&link, lane, start).is_some() {
                return Err(TrafficError::Line {
                    line,
                    why: format!("link {link} lane {lane} at {start} s is given twice"),
                });
            }
            p.push(LaneTraffic {
                link,
                lane,
                start,
                end,
                fit,
                count,
            });
        }
        Ok(p)
    }

    /// Writes the parameter file.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n");
        for r in self.rows() {
            let (lane, start, end, count) = (
                r.lane.to_string(),
                r.start.to_string(),
                r.end.to_string(),
                r.count.to_string(),
            );
            // The link id is the user's string: quoted where it needs it.
            s += &match r.fit {
                Some((v, mu, sg)) => crate::csv_input::row(&[
                    &r.link,
                    &lane,
                    &start,
                    &end,
                    &format!("{v:.4}"),
                    &format!("{mu:.6}"),
                    &format!("{sg:.6}"),
                    &count,
                    "",
                ]),
                None => crate::csv_input::row(&[
                    &r.link,
                    &lane,
                    &start,
                    &end,
                    "",
                    "",
                    "",
                    &count,
                    "too_few_vehicles",
                ]),
            };
        }
        s
    }

    /// Fits parameters from detector records: per detector (link), lane and
    /// interval of `interval` seconds, the mean speed of the passages and the
    /// lognormal maximum-likelihood fit of the time headways between
    /// consecutive passages in the lane (μ_t = mean ln h, σ = sd ln h, with
    /// 1/n). A headway belongs to the interval of its later passage.
    /// Intervals with fewer than `min_count` headways are flagged.
    pub fn fit(
        records_csv: &str,
        interval: f64,
        min_count: usize,
    ) -> Result<TrafficParams, TrafficError> {
        if !(interval.is_finite() && interval > 0.0) {
            return Err(TrafficError::File(format!(
                "interval {interval} s must be positive"
            )));
        }
        if min_count < 2 {
            return Err(TrafficError::File(format!(
                "the fewest headways for a fit is {min_count}, but a lognormal fit needs at least 2"
            )));
        }
        let (c, rows) = csv(records_csv, &["detector", "lane", "time_s", "speed_mps"])?;
        let mut passages: BTreeMap<(String, u32), Vec<Passage>> = BTreeMap::new();
        for (line, row) in rows {
            let det = field(&row, c[0], line, "detector")?.to_string();
            let lane = lane_number(&row, c[1], line)?;
            let t = number(&row, c[2], line, "time_s")?;
            let v = number(&row, c[3], line, "speed_mps")?;
            // Interval indices must be exact integers: |t / interval| < 2^52.
            if !t.is_finite() || (t / interval).abs() >= 4_503_599_627_370_496.0 {
                return Err(TrafficError::Line {
                    line,
                    why: format!("time {t} s is not a finite time within 2^52 intervals of 0"),
                });
            }
            if !v.is_finite() || v < 0.0 {
                return Err(TrafficError::Line {
                    line,
                    why: format!("speed {v} must be a finite non-negative number"),
                });
            }
            passages.entry((det, lane)).or_default().push((t, v, line));
        }
        let mut out = TrafficParams::default();
        for ((det, lane), mut ps) in passages {
            ps.sort_by(|a, b| a.0.total_cmp(&b.0));
            // interval index -> (sum ln h, sum ln² h, n, sum v, n_v)
            let mut acc: BTreeMap<i64, (f64, f64, usize, f64, usize)> = BTreeMap::new();
            for (i, &(t, v, line)) in ps.iter().enumerate() {
                let k = (t / interval).floor() as i64;
                let e = acc.entry(k).or_default();
                e.3 += v;
                e.4 += 1;
                if i > 0 {
                    let h = t - ps[i - 1].0;
                    if h <= 0.0 {
                        return Err(TrafficError::Line {
                            line,
                            why: format!(
                                "passage at {t} s in detector {det} lane {lane} has the same time as line {}; headways must be positive",
                                ps[i - 1].2
                            ),
                        });
                    }
                    let l = h.ln();
                    e.0 += l;
                    e.1 += l * l;
                    e.2 += 1;
                }
            }
            for (k, (s1, s2, n, sv, nv)) in acc {
                let (start, end) = (k as f64 * interval, (k + 1) as f64 * interval);
                let fit = (n >= min_count.max(2)).then(|| {
                    let mu = s1 / n as f64;
                    let var = (s2 / n as f64 - mu * mu).max(0.0);
                    (sv / nv as f64, mu, var.sqrt())
                });
                out.push(LaneTraffic {
                    link: det.clone(),
                    lane,
                    start,
                    end,
                    fit,
                    count: n,
                });
            }
        }
        Ok(out)
    }
}
