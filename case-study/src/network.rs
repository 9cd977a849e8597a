//! The SUMO network of a road: one straight carriageway of links, the
//! LEFTmost lanes ending at each lane drop.
//!
//! netconvert, left to itself, drops the rightmost lane where the lane count
//! falls. We write the plain XML (`.nod.xml`, `.edg.xml`, `.con.xml`) with
//! an explicit connection for every continuing lane — lane i to lane i,
//! counting from the right — so the lanes above the next link's count end,
//! and every edge's line is its left border (`spreadType="right"`) drawn
//! lanes × width above y = 0, which aligns all edges on their right side:
//! the continuing lanes run straight through each drop and the leftmost
//! lanes end, as on the real road.

use super::CaseStudyError;
use lanecast::advisor::road::Road;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Lane width (m), SUMO's default.
pub const LANE_WIDTH: f64 = 3.2;

/// 70 mph in m/s, the speed limit of the lane-drop paper's segment.
pub const SPEED_LIMIT_70_MPH: f64 = 70.0 * 0.447_04;

/// The plain-XML files of a road's network.
#[derive(Clone, Debug, PartialEq)]
pub struct PlainXml {
    /// `.nod.xml`.
    pub nodes: String,
    /// `.edg.xml`.
    pub edges: String,
    /// `.con.xml`.
    pub connections: String,
}

/// The edge id of link `i` (0-based) of a road.
pub fn edge_id(road: &Road, i: usize) -> String {
    format!("link{}", road.links[i].id)
}

/// Plain XML for `road` with speed limit `speed` (m/s).
pub fn plain_xml(road: &Road, speed: f64) -> PlainXml {
    let mut nodes = String::from("<nodes>\n");
    let mut x = 0.0;
    let _ = writeln!(
        nodes,
        r#"    <node id="n0" x="0.00" y="0.00" type="priority"/>"#
    );
    for (i, link) in road.links.iter().enumerate() {
        x += link.length;
        let _ = writeln!(
            nodes,
            r#"    <node id="n{}" x="{x:.3}" y="0.00" type="priority"/>"#,
            i + 1
        );
    }
    nodes.push_str("</nodes>\n");
    let mut edges = String::from("<edges>\n");
    let mut x0 = 0.0;
    for (i, link) in road.links.iter().enumerate() {
        // The edge's line is its left border (spreadType="right"), at
        // lanes × width above y = 0, so every edge's right border is y = 0.
        let y = f64::from(link.lanes) * LANE_WIDTH;
        let _ = writeln!(
            edges,
            r#"    <edge id="{}" from="n{i}" to="n{}" numLanes="{}" speed="{speed:.4}" width="{LANE_WIDTH:.2}" spreadType="right" shape="{x0:.3},{y:.2} {:.3},{y:.2}"/>"#,
            edge_id(road, i),
            i + 1,
            link.lanes,
            x0 + link.length
        );
        x0 += link.length;
    }
    edges.push_str("</edges>\n");
    let mut connections = String::from("<connections>\n");
    for i in 0..road.links.len().saturating_sub(1) {
        let keep = road.links[i].lanes.min(road.links[i + 1].lanes);
        for lane in 0..keep {
            let _ = writeln!(
                connections,
                r#"    <connection from="{}" to="{}" fromLane="{lane}" toLane="{lane}"/>"#,
                edge_id(road, i),
                edge_id(road, i + 1)
            );
        }
    }
    connections.push_str("</connections>\n");
    PlainXml {
        nodes,
        edges,
        connections,
    }
}

/// Writes the plain XML into `dir` and runs `netconvert` to make
/// `dir/NAME.net.xml`; returns its path.
pub fn build(
    road: &Road,
    speed: f64,
    dir: &Path,
    name: &str,
    netconvert: &Path,
) -> Result<PathBuf, CaseStudyError> {
    let xml = plain_xml(road, speed);
    let file = |ext: &str| dir.join(format!("{name}.{ext}"));
    for (ext, text) in [
        ("nod.xml", &xml.nodes),
        ("edg.xml", &xml.edges),
        ("con.xml", &xml.connections),
    ] {
        lanecast::format::write_atomic(&file(ext), text.as_bytes())?;
    }
    let net = file("net.xml");
    let out = Command::new(netconvert)
        .arg("--node-files")
        .arg(file("nod.xml"))
        .arg("--edge-files")
        .arg(file("edg.xml"))
        .arg("--connection-files")
        .arg(file("con.xml"))
        .args([
            "--no-turnarounds",
            "true",
            "--no-warnings",
            "true",
            "--output-file",
        ])
        .arg(&net)
        .output()
        .map_err(|e| CaseStudyError::Launch {
            program: netconvert.to_path_buf(),
            source: e,
        })?;
    if !out.status.success() {
        return Err(CaseStudyError::Failed {
            program: "netconvert".into(),
            status: out.status.to_string(),
            output: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(net)
}

/// The lane-to-lane connections between edges in a `.net.xml` (internal
/// junction lanes left out): `(from edge, from lane, to edge, to lane)`.
pub fn connections(net_xml: &str) -> Result<Vec<(String, u32, String, u32)>, CaseStudyError> {
    let mut out = Vec::new();
    for e in super::xml::elements(net_xml, "connection", "the network")? {
        let (from, to) = (e.need("from")?, e.need("to")?);
        if from.starts_with(':') || to.starts_with(':') {
            continue;
        }
        out.push((
            from.to_string(),
            e.number("fromLane")?,
            to.to_string(),
            e.number("toLane")?,
        ));
    }
    Ok(out)
}
