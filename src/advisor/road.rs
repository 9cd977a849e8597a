//! The road: links with lane counts, lane drops and their first signs.
//!
//! A road is a sequence of links along one carriageway. Where a link has
//! fewer lanes than the one before, the leftmost lanes end at the boundary
//! (the lane end). Lanes are numbered from the right, 0 = rightmost, as in
//! SUMO; positions are metres from the start of the first link.
//!
//! # File format (JSON)
//!
//! ```json
//! {
//!   "name": "I-81 southbound, exit 118",
//!   "length_unit": "ft",
//!   "links": [ { "id": "1", "length": 3275.312, "lanes": 4 }, ... ],
//!   "drops": [ { "after_link": "2", "sign_distance": 2880 }, ... ]
//! }
//! ```
//!
//! `length_unit` is `m` (default) or `ft`; it applies to `length` and
//! `sign_distance`. Each drop names the link at whose end lanes end and the
//! distance of the first lane-end sign before that point; every lane-count
//! reduction needs one drop entry, and an entry where the lane count does
//! not fall is an error.

use serde::Deserialize;

/// Metres per foot.
pub const FOOT: f64 = 0.3048;

/// The road of the lane-drop paper (IJTST 2020, Table 1): I-81 southbound
/// after exit 118, four lanes to two in two drops; the text of
/// examples/i81.json, built in so that packages without that folder (the
/// case study's) have it.
pub const I81_JSON: &str = include_str!("../../examples/i81.json");

/// A link of the road.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Identifier (from the file).
    pub id: String,
    /// Start position (m).
    pub start: f64,
    /// Length (m).
    pub length: f64,
    /// Number of lanes.
    pub lanes: u32,
}

/// A lane drop: lanes `lanes_after..lanes_before` end at `position`.
#[derive(Clone, Debug, PartialEq)]
pub struct LaneDrop {
    /// Index of the link at whose end the lanes end.
    pub link: usize,
    /// Lane-end position (m).
    pub position: f64,
    /// Position of the first lane-end sign (m).
    pub sign_position: f64,
    /// Lanes before the drop.
    pub lanes_before: u32,
    /// Lanes after the drop.
    pub lanes_after: u32,
}

/// A validated road.
#[derive(Clone, Debug, PartialEq)]
pub struct Road {
    /// Name of the road.
    pub name: String,
    /// Links in order.
    pub links: Vec<Link>,
    /// Lane drops in order.
    pub drops: Vec<LaneDrop>,
}

/// Where a vehicle's lane ends and what it must do about it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneEnd {
    /// Distance from the vehicle to the lane end (m).
    pub distance: f64,
    /// Lane changes to the right needed to reach a lane that continues.
    pub changes: u32,
    /// Index of the drop.
    pub drop: usize,
}

/// A road file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RoadError {
    /// Not valid JSON or missing fields (serde_json's error, with its line
    /// and column, is the source).
    #[error("road file is not a road description")]
    Parse(#[source] serde_json::Error),
    /// Valid JSON that does not describe a usable road.
    #[error("road file: {0}")]
    Invalid(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RoadFile {
    #[serde(default)]
    name: String,
    #[serde(default = "metre")]
    length_unit: String,
    links: Vec<LinkFile>,
    #[serde(default)]
    drops: Vec<DropFile>,
}

fn metre() -> String {
    "m".into()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkFile {
    id: String,
    length: f64,
    lanes: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DropFile {
    after_link: String,
    sign_distance: f64,
}

/// The longest road a road file may describe (m): 10⁹ m, 25 times round
/// the Earth. Longer lengths are typing errors, and positions on them lose
/// the precision of a metre in f64.
pub const MAX_ROAD_LENGTH: f64 = 1e9;

/// The deepest nesting of arrays and objects a road file may have: the
/// file's object, its `links` array, a link object (three), with room.
const MAX_ROAD_JSON_DEPTH: usize = 8;

/// The deepest nesting of `[` and `{` in JSON text, outside strings; one
/// pass, no recursion.
fn json_depth(text: &str) -> usize {
    let (mut depth, mut deepest) = (0usize, 0usize);
    let (mut in_string, mut escaped) = (false, false);
    for b in text.bytes() {
        if in_string {
            match b {
                _ if escaped => escaped = false,
                b'\\' => escaped = true,
                b'"' => in_string = false,
                _ => {}
            }
            continue;
        }
        match b {
            b'"' => in_string = true,
            b'[' | b'{' => {
                depth += 1;
                deepest = deepest.max(depth);
            }
            b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    deepest
}

impl Road {
    /// Parses and validates a road file.
    pub fn from_json(text: &str) -> Result<Road, RoadError> {
        let bad = |s: String| Err(RoadError::Invalid(s));
        // The shape first, in one linear pass: a road file is an object
        // with arrays of objects of numbers and strings, three levels deep.
        // Without this a top-level array reads as a struct by position
        // ("expected a string"), and deep nesting as serde's recursion limit.
        match text.trim_start_matches('\u{feff}').trim_start().chars().next() {
            Some('{') => {}
            None => return bad("the file is empty; a road file is a JSON object with `links` and `drops` (see examples/i81.json)".into()),
            Some(_) => return bad("the file is not a JSON object; a road file is an object with `links` and `drops` (see examples/i81.json)".into()),
        }
        let depth = json_depth(text);
        if depth > MAX_ROAD_JSON_DEPTH {
            return bad(format!(
                "the JSON nests {depth} levels deep, but a road file has at most {MAX_ROAD_JSON_DEPTH} (an object of `links` and `drops` arrays of flat objects; see examples/i81.json)"
            ));
        }
        let f: RoadFile = serde_json::from_str(text).map_err(RoadError::Parse)?;
        let unit = match f.length_unit.as_str() {
            "m" => 1.0,
            "ft" => FOOT,
            u => return bad(format!("length_unit `{u}` must be `m` or `ft`")),
        };
        if f.links.is_empty() {
            return bad("a road needs at least one link".into());
        }
        let mut links = Vec::with_capacity(f.links.len());
        // Link id -> index: every check below is a lookup, so a road of n
        // links validates in O(n log n), not O(n²).
        let mut index: std::collections::HashMap<&str, usize> =
            std::collections::HashMap::with_capacity(f.links.len());
        let mut start = 0.0;
        for l in &f.links {
            // Link ids become SUMO edge ids, XML attributes and CSV fields.
            let id_ok = !l.id.is_empty()
                && l.id.len() <= 64
                && l.id
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.');
            if !id_ok {
                return bad(format!(
                    "link id {:?} must be 1 to 64 ASCII letters, digits, '-' or '.' (it names SUMO edges and detector records)",
                    l.id
                ));
            }
            if !(l.length.is_finite() && l.length > 0.0) {
                return bad(format!(
                    "link {}: length {} must be positive",
                    l.id, l.length
                ));
            }
            if l.lanes == 0 {
                return bad(format!("link {}: it needs at least one lane", l.id));
            }
            if index.insert(&l.id, links.len()).is_some() {
                return bad(format!("link id {} appears twice", l.id));
            }
            let length = l.length * unit;
            if !(length.is_finite() && start + length <= MAX_ROAD_LENGTH) {
                return bad(format!(
                    "link {}: length {:?} {} makes the road longer than {MAX_ROAD_LENGTH:e} m; give lengths in metres or feet of a real road",
                    l.id, l.length, f.length_unit
                ));
            }
            links.push(Link {
                id: l.id.clone(),
                start,
                length,
                lanes: l.lanes,
            });
            start += length;
        }
        let mut drops = Vec::new();
        let mut dropped = vec![false; links.len()];
        for d in &f.drops {
            let Some(&i) = index.get(d.after_link.as_str()) else {
                return bad(format!("drop after link {}: no such link", d.after_link));
            };
            if dropped[i] {
                return bad(format!(
                    "drop after link {} is given twice; give each lane drop once",
                    d.after_link
                ));
            }
            dropped[i] = true;
            if i + 1 >= links.len() || links[i + 1].lanes >= links[i].lanes {
                return bad(format!(
                    "drop after link {}: the next link does not have fewer lanes, so no lane ends there",
                    d.after_link
                ));
            }
            let position = links[i].start + links[i].length;
            let sign = d.sign_distance * unit;
            if !(sign.is_finite() && sign >= 0.0 && sign <= position) {
                return bad(format!(
                    "drop after link {}: sign distance {} is not within the road",
                    d.after_link, d.sign_distance
                ));
            }
            drops.push(LaneDrop {
                link: i,
                position,
                sign_position: position - sign,
                lanes_before: links[i].lanes,
                lanes_after: links[i + 1].lanes,
            });
        }
        drops.sort_by(|a, b| a.position.total_cmp(&b.position));
        for (i, w) in links.windows(2).enumerate() {
            if w[1].lanes < w[0].lanes && !dropped[i] {
                return bad(format!(
                    "links {} -> {}: the lane count falls from {} to {} but no drop is given; add {{\"after_link\": \"{}\", \"sign_distance\": ...}}",
                    w[0].id, w[1].id, w[0].lanes, w[1].lanes, w[0].id
                ));
            }
        }
        if drops.is_empty() {
            return bad("the road has no lane drop: there is nothing to advise on".into());
        }
        Ok(Road {
            name: f.name,
            links,
            drops,
        })
    }

    /// Total length (m).
    pub fn length(&self) -> f64 {
        self.links.last().map_or(0.0, |l| l.start + l.length)
    }

    /// Index of the link at `position` (the last link for the very end).
    pub fn link_at(&self, position: f64) -> Option<usize> {
        if !(0.0..=self.length()).contains(&position) {
            return None;
        }
        Some(
            self.links
                .iter()
                .rposition(|l| l.start <= position)
                .unwrap_or(0),
        )
    }

    /// Where lane `lane` ends ahead of `position`, if it does: the first drop
    /// ahead that removes it, the distance to it and the lane changes to a
    /// lane that continues there.
    pub fn lane_end(&self, lane: u32, position: f64) -> Option<LaneEnd> {
        self.drops.iter().enumerate().find_map(|(i, d)| {
            (d.position >= position && lane >= d.lanes_after && lane < d.lanes_before).then(|| {
                LaneEnd {
                    distance: d.position - position,
                    changes: lane - (d.lanes_after - 1),
                    drop: i,
                }
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const I81: &str = super::I81_JSON;

    #[test]
    fn i81_has_two_left_lane_drops() {
        let r = Road::from_json(I81).unwrap();
        assert_eq!(r.links.len(), 5);
        assert!((r.length() - 12195.045 * FOOT).abs() < 1e-6);
        assert_eq!(r.drops.len(), 2);
        assert!((r.drops[0].position - 6273.672 * FOOT).abs() < 1e-6);
        assert!((r.drops[0].position - r.drops[0].sign_position - 2880.0 * FOOT).abs() < 1e-6);
        assert!((r.drops[1].position - 10562.539 * FOOT).abs() < 1e-6);
        // Leftmost lane of link 1 (lane 3) ends at the first drop; lane 2 at the second.
        let e = r.lane_end(3, 100.0).unwrap();
        assert_eq!((e.drop, e.changes), (0, 1));
        let e = r.lane_end(2, 100.0).unwrap();
        assert_eq!((e.drop, e.changes), (1, 1));
        assert!(r.lane_end(1, 100.0).is_none() && r.lane_end(0, 100.0).is_none());
        assert!(
            r.lane_end(3, 6273.672 * FOOT + 1.0).is_none(),
            "past the drop"
        );
    }

    #[test]
    fn bad_roads_are_refused() {
        for (text, msg) in [
            (r#"{"links": []}"#, "at least one link"),
            (
                r#"{"links": [{"id":"a","length":100,"lanes":2}]}"#,
                "no lane drop",
            ),
            (
                r#"{"links": [{"id":"a","length":100,"lanes":2},{"id":"b","length":100,"lanes":1}]}"#,
                "no drop is given",
            ),
            (
                r#"{"links": [{"id":"a","length":100,"lanes":2},{"id":"b","length":100,"lanes":2}], "drops":[{"after_link":"a","sign_distance":10}]}"#,
                "no lane ends",
            ),
            (
                r#"{"links": [{"id":"a","length":-1,"lanes":2}]}"#,
                "positive",
            ),
            (
                r#"{"length_unit":"yd","links": [{"id":"a","length":1,"lanes":2}]}"#,
                "length_unit",
            ),
            (
                r#"{"links": [{"id":"a","length":1,"lanes":2,"speed":3}]}"#,
                "unknown field",
            ),
        ] {
            let e = crate::error::Chain(&Road::from_json(text).unwrap_err()).to_string();
            assert!(e.contains(msg), "{text}: {e}");
        }
    }
}
