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
//! the detector measures (as in the lane-drop paper, one detector at the middle
//! of each link).

use std::collections::BTreeMap;
use std::fmt;

/// Default interval length (s), as in the lane-drop paper.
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

impl From<crate::csv_input::CsvProblem> for TrafficError {
    fn from(e: crate::csv_input::CsvProblem) -> Self {
        match e {
            crate::csv_input::CsvProblem::Row { line, why } => TrafficError::Line {
                line: usize::try_from(line).unwrap_or(usize::MAX),
                why,
            },
            e @ crate::csv_input::CsvProblem::MissingColumn { .. } => TrafficError::Line {
                line: 1,
                why: e.to_string().trim_start_matches("line 1: ").to_string(),
            },
            e => TrafficError::Csv(e),
        }
    }
}

/// Streams the rows of CSV text (through [`crate::csv_input::each`]):
/// `row(columns, line, fields)` for each, with the indices of `need`.
fn each_row(
    text: &str,
    need: &[&str],
    mut row: impl FnMut(&[usize], usize, &csv::StringRecord) -> Result<(), TrafficError>,
) -> Result<(), TrafficError> {
    crate::csv_input::each(text, need, |c, line, rec| {
        row(c, usize::try_from(line).unwrap_or(usize::MAX), rec)
    })
    .map(|_| ())
}

fn field<'r>(
    row: &'r csv::StringRecord,
    col: usize,
    line: usize,
    name: &str,
) -> Result<&'r str, TrafficError> {
    row.get(col).ok_or_else(|| TrafficError::Line {
        line,
        why: format!("missing `{name}` field"),
    })
}

fn number(
    row: &csv::StringRecord,
    col: usize,
    line: usize,
    name: &str,
) -> Result<f64, TrafficError> {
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

fn lane_number(row: &csv::StringRecord, col: usize, line: usize) -> Result<u32, TrafficError> {
    let s = field(row, col, line, "lane")?;
    s.parse().map_err(|_| TrafficError::Line {
        line,
        why: format!("lane `{s}` is not a lane index (0 = rightmost)"),
    })
}

impl TrafficParams {
    /// The parameters of `link`, `lane` at time `t` (s), if present: the
    /// interval that holds `t` (a binary search over the lane's intervals,
    /// which are kept in order of start and do not overlap).
    pub fn at(&self, link: &str, lane: u32, t: f64) -> Option<&LaneTraffic> {
        let v = self.rows.get(&(link.to_string(), lane))?;
        let i = v.partition_point(|r| r.start <= t);
        let r = v.get(i.checked_sub(1)?)?;
        (t < r.end).then_some(r)
    }

    /// Adds a row, in order of start among its lane's (a row after the
    /// last costs O(1), so a file in time order loads in linear time).
    /// Intervals of one lane must not overlap: [`TrafficParams::from_csv`]
    /// refuses files where they do.
    pub fn push(&mut self, row: LaneTraffic) {
        let v = self.rows.entry((row.link.clone(), row.lane)).or_default();
        let i = v.partition_point(|r| r.start.total_cmp(&row.start).is_le());
        v.insert(i, row);
    }

    /// The interval of `link`, `lane` that overlaps `start..end`, if any.
    fn overlapping(&self, link: &str, lane: u32, start: f64, end: f64) -> Option<&LaneTraffic> {
        let v = self.rows.get(&(link.to_string(), lane))?;
        let i = v.partition_point(|r| r.start < end);
        // Sorted by start and disjoint: only the last one starting before
        // `end` can reach past `start`.
        let r = v.get(i.checked_sub(1)?)?;
        (r.end > start).then_some(r)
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
        let mut p = TrafficParams::default();
        each_row(text, &need, |c, line, row| {
            let flag = row.get(c[8]).unwrap_or("");
            let (start, end) = (
                number(row, c[2], line, "start_s")?,
                number(row, c[3], line, "end_s")?,
            );
            if end <= start {
                return Err(TrafficError::Line {
                    line,
                    why: format!("interval {start}..{end} is empty"),
                });
            }
            let count_s = field(row, c[7], line, "count")?;
            let count = count_s.parse().map_err(|_| TrafficError::Line {
                line,
                why: format!("count `{count_s}` is not a whole number"),
            })?;
            let fit = if flag.is_empty() {
                let v = number(row, c[4], line, "speed_mps")?;
                let mu = number(row, c[5], line, "mu_t")?;
                let s = number(row, c[6], line, "sigma")?;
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
            let link = field(row, c[0], line, "link")?.to_string();
            let lane = lane_number(row, c[1], line)?;
            if let Some(r) = p.overlapping(&link, lane, start, end) {
                let why = if r.start == start {
                    format!("link {link} lane {lane} at {start} s is given twice")
                } else {
                    format!(
                        "link {link} lane {lane}: interval {start}..{end} s overlaps {}..{} s given earlier; each time belongs to one interval",
                        r.start, r.end
                    )
                };
                return Err(TrafficError::Line { line, why });
            }
            p.push(LaneTraffic {
                link,
                lane,
                start,
                end,
                fit,
                count,
            });
            Ok(())
        })?;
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
        // detector -> lane -> passages; looked up by &str, so a row costs
        // no allocation once its detector is known.
        let mut passages: BTreeMap<String, BTreeMap<u32, Vec<Passage>>> = BTreeMap::new();
        let need = ["detector", "lane", "time_s", "speed_mps"];
        each_row(records_csv, &need, |c, line, row| {
            let det = field(row, c[0], line, "detector")?;
            let lane = lane_number(row, c[1], line)?;
            let t = number(row, c[2], line, "time_s")?;
            let v = number(row, c[3], line, "speed_mps")?;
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
            if let Some(lanes) = passages.get_mut(det) {
                lanes.entry(lane).or_default().push((t, v, line));
            } else {
                let lanes = passages.entry(det.to_string()).or_default();
                lanes.entry(lane).or_default().push((t, v, line));
            }
            Ok(())
        })?;
        let mut out = TrafficParams::default();
        for (det, lanes) in passages {
            for (lane, mut ps) in lanes {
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
        }
        Ok(out)
    }
}
