//! The seed paper's I-81 lane-drop case study in Eclipse SUMO (work in
//! progress: network, simulator discovery and the TraCI client so far).
//!
//! * [`sumo`] finds the `sumo` and `netconvert` binaries.
//! * [`network`] builds the SUMO network of a [`crate::advisor::road::Road`]:
//!   plain XML with explicit lane connections so that the LEFTmost lanes end
//!   at each drop, converted by netconvert.
//! * [`traci`] is a small TraCI client (the binary protocol over TCP).
//! * [`demand`] generates the vehicles (seeded) and the route file.

pub mod demand;
pub mod network;
pub mod report;
pub mod run;
pub mod sumo;
pub mod sweep;
pub mod timespace;
pub mod traci;

/// The attribute text of every `<tag …>` element of `xml`, with a leading
/// space so that [`attr`] finds the first attribute too. A scanner for
/// SUMO's own flat XML (networks and outputs), not a general XML parser.
pub(crate) fn elements(xml: &str, tag: &str) -> Vec<String> {
    xml.split(format!("<{tag} ").as_str())
        .skip(1)
        .filter_map(|rest| Some(format!(" {}", &rest[..rest.find('>')?])))
        .collect()
}

/// The value of attribute `name` in an element's text from [`elements`].
pub(crate) fn attr<'t>(element: &'t str, name: &str) -> Option<&'t str> {
    let key = format!(" {name}=\"");
    let i = element.find(&key)? + key.len();
    let j = element[i..].find('"')? + i;
    Some(&element[i..j])
}
