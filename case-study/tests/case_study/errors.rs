//! The case study's errors keep their causes as `source()` and do not
//! repeat them (issue 15, item 4; the core crate's side is tests/errors.rs).

use crate::common::chain::{assert_no_repeats, assert_no_repeats_in, causes};
use lanecast::error::Chain;
use std::error::Error;

#[test]
fn case_study_errors_chain_their_causes() {
    use lanecast_case_study::CaseStudyError;
    use lanecast_case_study::traci::TraciError;
    let io = std::io::Error::new(std::io::ErrorKind::ConnectionReset, "reset by peer");
    let e = CaseStudyError::from(TraciError::from(io));
    assert_no_repeats_in(&e, 2);
    let c = causes(&e);
    assert_eq!(
        c,
        [
            "the TraCI session with SUMO failed",
            "the TraCI connection to SUMO failed",
            "reset by peer"
        ]
    );
    let e = CaseStudyError::io(
        "write",
        "/x/y.xml",
        std::io::Error::new(std::io::ErrorKind::PermissionDenied, "denied"),
    );
    assert_eq!(Chain(&e).to_string(), "cannot write /x/y.xml: denied");
    // XML: a missing attribute names file, element and line.
    let xml = "<r>\n<tripinfo id=\"v1\"/>\n</r>";
    let es = lanecast_case_study::xml::elements(xml, "tripinfo", "trips.xml").unwrap();
    let e = es[0].need("duration").unwrap_err();
    assert!(
        matches!(e, CaseStudyError::MissingAttribute { line: 2, .. }),
        "{e:?}"
    );
    // Not well-formed: the parser's error is the source.
    let e = lanecast_case_study::xml::elements("<r><a></r>", "a", "bad.xml").unwrap_err();
    assert!(matches!(e, CaseStudyError::Xml { .. }), "{e:?}");
    assert!(e.source().is_some());
    assert_no_repeats(&e);
    // The advisor's error, under a context.
    let m = lanecast::model::ModelError::BadInput(lanecast::model::InputError::Sigma(-1.0));
    let e = CaseStudyError::from(m);
    assert_eq!(
        Chain(&e).to_string(),
        "the advisor could not evaluate a vehicle: sigma -1 must be finite and >= 0"
    );
}
