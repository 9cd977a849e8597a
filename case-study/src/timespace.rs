//! Time-space records of a run, like the lane-drop paper's Figures 4–6: density
//! and speed of all vehicles, and the lane departure density d_l of smart
//! cars, per lane over blocks of 100 ft × 100 s.
//!
//! * Density and speed come from SUMO lane-area (E2) detectors, one per
//!   lane and 100 ft cell of the road (a cell that straddles two links gets
//!   one detector on each; their samples are added). Density of a cell =
//!   vehicle-seconds / (period × cell length), speed = the sample-weighted
//!   mean speed.
//! * Departures come from SUMO's lane-change output: a smart car's *last*
//!   change out of a lane counts once, in the cell where it happened
//!   (d_l = N / (|D| |T|), paper Eq. 4).
//!
//! Cells are numbered from the start of the road; a lane's grid covers the
//! links on which the lane exists.

use super::CaseStudyError;
use super::xml::elements;
use lanecast::advisor::road::{FOOT, Road};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

/// Cell length (ft), the paper's D.
pub const CELL_FT: f64 = 100.0;
/// Aggregation period (s), the paper's T.
pub const PERIOD_S: f64 = 100.0;
/// Metres in a mile.
const MILE: f64 = 1609.344;

/// One E2 detector: `lane` (0 = rightmost) of link `link`, covering
/// `[start, end)` metres of the link, part of road cell `cell`.
#[derive(Clone, Debug, PartialEq)]
struct Piece {
    link: usize,
    lane: u32,
    cell: usize,
    start: f64,
    end: f64,
}

/// The detector pieces of `lanes` (indices from the right), clamped to the
/// SUMO lane lengths in `lane_length` (edge id, lane) → m.
fn pieces(road: &Road, lanes: &[u32], lane_length: &HashMap<String, f64>) -> Vec<Piece> {
    let cell_m = CELL_FT * FOOT;
    let mut out = Vec::new();
    for &lane in lanes {
        for (i, link) in road.links.iter().enumerate() {
            if lane >= link.lanes {
                continue;
            }
            let id = format!("{}_{lane}", super::network::edge_id(road, i));
            let len = lane_length.get(&id).copied().unwrap_or(link.length);
            let first = (link.start / cell_m).floor() as usize;
            let mut cell = first;
            loop {
                let a = (cell as f64 * cell_m - link.start).max(0.0);
                let b = ((cell + 1) as f64 * cell_m - link.start).min(len);
                if a >= len - 0.05 {
                    break;
                }
                if b - a > 0.05 {
                    out.push(Piece {
                        link: i,
                        lane,
                        cell,
                        start: a,
                        end: b,
                    });
                }
                cell += 1;
            }
        }
    }
    out
}

/// The SUMO lane lengths of a `.net.xml`: lane id → length (m).
pub fn lane_lengths(net_xml: &str, source: &str) -> Result<HashMap<String, f64>, CaseStudyError> {
    elements(net_xml, "lane", source)?
        .iter()
        .map(|e| Ok((e.need("id")?.to_string(), e.number("length")?)))
        .collect()
}

fn piece_id(p: &Piece) -> String {
    format!("ts_{}_{}_{}", p.lane, p.link, p.cell)
}

/// The additional file with the E2 detectors for `lanes`, writing to `output`.
pub fn detectors_xml(
    road: &Road,
    lanes: &[u32],
    lane_length: &HashMap<String, f64>,
    output: &str,
) -> String {
    let mut s = String::from("<additional>\n");
    for p in pieces(road, lanes, lane_length) {
        let _ = writeln!(
            s,
            r#"    <laneAreaDetector id="{}" lane="{}_{}" pos="{:.3}" endPos="{:.3}" period="{PERIOD_S}" file="{output}" friendlyPos="true"/>"#,
            piece_id(&p),
            super::network::edge_id(road, p.link),
            p.lane,
            p.start,
            p.end
        );
    }
    s += "</additional>\n";
    s
}

/// The grids of one lane. Arrays are row-major, `[period][cell]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneGrid {
    /// Lane index from the right (0 = rightmost).
    pub lane: u32,
    /// Number of 100 ft cells from the road start that the lane covers.
    pub cells: usize,
    /// Start of the first period (s).
    pub t0: f64,
    /// Number of 100 s periods.
    pub periods: usize,
    /// Density (veh/mi); `None` where the lane has no detector.
    pub density: Vec<Option<f32>>,
    /// Mean speed (mph); `None` where no vehicle was seen.
    pub speed: Vec<Option<f32>>,
    /// Smart cars leaving the lane for the last time.
    pub departures: Vec<u32>,
}

impl LaneGrid {
    /// Length the lane covers (ft), from the road start.
    pub fn length_ft(&self) -> f64 {
        self.cells as f64 * CELL_FT
    }

    /// d_l of a cell, lane departures / (ft·s) (paper Eq. 4).
    pub fn departure_density(&self, period: usize, cell: usize) -> f64 {
        f64::from(self.departures[period * self.cells + cell]) / (CELL_FT * PERIOD_S)
    }
}

/// The time-space records of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeSpace {
    /// One grid per recorded lane.
    pub lanes: Vec<LaneGrid>,
}

impl TimeSpace {
    /// The grid of `lane` (0 = rightmost).
    pub fn lane(&self, lane: u32) -> Option<&LaneGrid> {
        self.lanes.iter().find(|g| g.lane == lane)
    }
}

/// One change in SUMO's lane-change output: vehicle, lane left, road
/// coordinate (m) and time (s).
struct Change<'a> {
    id: &'a str,
    lane: u32,
    x: f64,
    time: f64,
}

/// Calls `f` for every change out of a lane of `road` in `lanechange_xml`
/// by a vehicle that `keep` accepts.
fn for_each_change(
    road: &Road,
    lanechange_xml: &str,
    keep: impl Fn(&str) -> bool,
    mut f: impl FnMut(Change<'_>),
) -> Result<(), CaseStudyError> {
    let link_of: HashMap<String, usize> = (0..road.links.len())
        .map(|i| (super::network::edge_id(road, i), i))
        .collect();
    for e in elements(lanechange_xml, "change", "the lane-change output")? {
        let (id, from, time, pos) = (
            e.need("id")?,
            e.need("from")?,
            e.number::<f64>("time")?,
            e.number::<f64>("pos")?,
        );
        if !keep(id) {
            continue;
        }
        let Some((edge, lane)) = from.rsplit_once('_') else {
            continue;
        };
        let (Some(&link), Ok(lane)) = (link_of.get(edge), lane.parse::<u32>()) else {
            continue;
        };
        f(Change {
            id,
            lane,
            x: road.links[link].start + pos,
            time,
        });
    }
    Ok(())
}

/// Reaction distances from SUMO's lane-change output: for each vehicle
/// and each drop, how far before the drop it first left a lane that ends
/// there (m), by drop index. Vehicles in `only` (when given) alone.
pub fn reaction_distances(
    road: &Road,
    lanechange_xml: &str,
    only: Option<&HashSet<String>>,
) -> Result<Vec<Vec<f64>>, CaseStudyError> {
    let mut first: HashMap<(String, usize), (f64, f64)> = HashMap::new();
    for_each_change(
        road,
        lanechange_xml,
        |id| only.is_none_or(|o| o.contains(id)),
        |c| {
            let Some(end) = road.lane_end(c.lane, c.x) else {
                return;
            };
            let e = first
                .entry((c.id.to_string(), end.drop))
                .or_insert((c.time, end.distance));
            if c.time < e.0 {
                *e = (c.time, end.distance);
            }
        },
    )?;
    let mut out = vec![Vec::new(); road.drops.len()];
    for ((_, drop), (_, distance)) in first {
        out[drop].push(distance);
    }
    for v in &mut out {
        v.sort_by(f64::total_cmp);
    }
    Ok(out)
}

/// Builds the grids from the E2 output `e2_xml` and the lane-change output
/// `lanechange_xml` for periods starting at `t0` up to `t1`, counting the
/// departures of the vehicles in `smart`.
#[allow(clippy::too_many_arguments)]
pub fn collect(
    road: &Road,
    lanes: &[u32],
    lane_length: &HashMap<String, f64>,
    e2_xml: &str,
    lanechange_xml: &str,
    smart: &HashSet<String>,
    t0: f64,
    t1: f64,
) -> Result<TimeSpace, CaseStudyError> {
    let ps = pieces(road, lanes, lane_length);
    let periods = ((t1 - t0) / PERIOD_S).ceil().max(0.0) as usize;
    let by_id: HashMap<String, &Piece> = ps.iter().map(|p| (piece_id(p), p)).collect();
    let mut grids: Vec<LaneGrid> = lanes
        .iter()
        .map(|&lane| {
            let cells = ps
                .iter()
                .filter(|p| p.lane == lane)
                .map(|p| p.cell + 1)
                .max()
                .unwrap_or(0);
            LaneGrid {
                lane,
                cells,
                t0,
                periods,
                density: vec![None; cells * periods],
                speed: vec![None; cells * periods],
                departures: vec![0; cells * periods],
            }
        })
        .collect();
    let slot = |lane: u32| lanes.iter().position(|&l| l == lane);
    // (lane slot, cell) → covered length (m), for the density.
    let mut covered: HashMap<(usize, usize), f64> = HashMap::new();
    for p in &ps {
        if let Some(k) = slot(p.lane) {
            *covered.entry((k, p.cell)).or_default() += p.end - p.start;
        }
    }
    // (slot, period, cell) → (vehicle-seconds, speed × vehicle-seconds).
    let mut acc: HashMap<(usize, usize, usize), (f64, f64)> = HashMap::new();
    for e in elements(e2_xml, "interval", "the lane-area detector output")? {
        let (id, begin, sampled, speed) = (
            e.need("id")?,
            e.number::<f64>("begin")?,
            e.number::<f64>("sampledSeconds")?,
            e.number::<f64>("meanSpeed")?,
        );
        let (Some(p), Some(period)) = (by_id.get(id), period_of(begin, t0, periods)) else {
            continue;
        };
        let Some(k) = slot(p.lane) else { continue };
        let a = acc.entry((k, period, p.cell)).or_default();
        a.0 += sampled;
        if sampled > 0.0 && speed >= 0.0 {
            a.1 += speed * sampled;
        }
    }
    for (&(k, period, cell), &(sampled, speed_sum)) in &acc {
        let g = &mut grids[k];
        let len = covered.get(&(k, cell)).copied().unwrap_or(0.0);
        if len > 0.0 {
            g.density[period * g.cells + cell] = Some((sampled / (PERIOD_S * len) * MILE) as f32);
        }
        if sampled > 0.0 {
            g.speed[period * g.cells + cell] = Some((speed_sum / sampled / 0.447_04) as f32);
        }
    }
    // The last change out of each lane, per smart vehicle.
    let mut last: HashMap<(String, u32), (f64, f64)> = HashMap::new();
    for_each_change(
        road,
        lanechange_xml,
        |id| smart.contains(id),
        |c| {
            let e = last
                .entry((c.id.to_string(), c.lane))
                .or_insert((c.time, c.x));
            if c.time >= e.0 {
                *e = (c.time, c.x);
            }
        },
    )?;
    for ((_, lane), (time, x)) in last {
        let (Some(k), Some(period)) = (slot(lane), period_of(time, t0, periods)) else {
            continue;
        };
        let g = &mut grids[k];
        let cell = (x / (CELL_FT * FOOT)).floor() as usize;
        if cell < g.cells {
            g.departures[period * g.cells + cell] += 1;
        }
    }
    Ok(TimeSpace { lanes: grids })
}

fn period_of(t: f64, t0: f64, periods: usize) -> Option<usize> {
    if t < t0 {
        return None;
    }
    let k = ((t - t0) / PERIOD_S).floor() as usize;
    (k < periods).then_some(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn road() -> Road {
        Road::from_json(lanecast::advisor::road::I81_JSON).unwrap()
    }

    #[test]
    fn pieces_tile_each_lane_without_gaps() {
        let road = road();
        let ps = pieces(&road, &[1, 2, 3], &HashMap::new());
        for lane in [1u32, 2, 3] {
            let total: f64 = ps
                .iter()
                .filter(|p| p.lane == lane)
                .map(|p| p.end - p.start)
                .sum();
            let want: f64 = road
                .links
                .iter()
                .filter(|l| lane < l.lanes)
                .map(|l| l.length)
                .sum();
            assert!((total - want).abs() < 0.2, "lane {lane}: {total} vs {want}");
        }
        // Lane 3 (leftmost) exists on links 1-2: 6273.67 ft = 63 cells.
        let cells = ps.iter().filter(|p| p.lane == 3).map(|p| p.cell).max();
        assert_eq!(cells, Some(62));
    }

    #[test]
    fn collect_counts_only_a_smart_cars_last_departure() {
        let road = road();
        let e2 = r#"<interval begin="1800.00" end="1900.00" id="ts_3_0_5" sampledSeconds="304.80" meanSpeed="20.00"/>
<interval begin="1900.00" end="2000.00" id="ts_3_0_5" sampledSeconds="0.00" meanSpeed="-1.00"/>"#;
        let lc = r#"<change id="v1" time="1850.00" from="link1_3" to="link1_2" pos="520.0"/>
<change id="v1" time="1860.00" from="link1_2" to="link1_3" pos="600.0"/>
<change id="v1" time="1950.00" from="link1_3" to="link1_2" pos="700.0"/>
<change id="v2" time="1950.00" from="link1_3" to="link1_2" pos="700.0"/>"#;
        let smart: HashSet<String> = ["v1".to_string()].into();
        let ts = collect(&road, &[3], &HashMap::new(), e2, lc, &smart, 1800.0, 2000.0).unwrap();
        let g = ts.lane(3).unwrap();
        assert_eq!(g.periods, 2);
        // 304.8 vehicle-seconds over 100 s and 30.48 m: 0.1 veh/m.
        let d = g.density[5].unwrap();
        assert!((f64::from(d) - 0.1 * MILE).abs() < 0.01, "{d}");
        assert!((f64::from(g.speed[5].unwrap()) - 20.0 / 0.447_04).abs() < 1e-3);
        assert_eq!(g.speed[g.cells + 5], None);
        // v1 left lane 3 twice: only the last (1950 s, 700 m = cell 22) counts;
        // v2 is not smart.
        let cell = (700.0 / (CELL_FT * FOOT)) as usize;
        assert_eq!(g.departures[g.cells + cell], 1);
        assert_eq!(g.departures.iter().sum::<u32>(), 1);
    }
}
