//! Why a case-study step failed.
//!
//! One error type for the case study, [`CaseStudyError`]: each variant
//! says what was being done, and the cause (an I/O error, the XML parser's,
//! a TraCI or advisor failure) is its [`source`](std::error::Error::source),
//! never repeated in its message. Advice on command-line flags belongs to
//! the CLI, which adds it to these messages.

use std::path::PathBuf;

use super::sumo::NotFound;
use super::traci::TraciError;
use lanecast::advisor::traffic::TrafficError;
use lanecast::model::ModelError;

/// Why a case-study step failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaseStudyError {
    /// A file or folder could not be read, written or created.
    #[error("cannot {action} {}", .path.display())]
    Io {
        /// `read`, `write`, `create`, `list`.
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A program (SUMO, netconvert) could not be started.
    #[error("cannot run {}", .program.display())]
    Launch {
        /// The program.
        program: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A program ran and reported failure.
    #[error("{program} failed ({status}): {output}")]
    Failed {
        /// Which program, in words.
        program: String,
        /// Its exit status.
        status: String,
        /// The end of what it printed.
        output: String,
    },
    /// SUMO or netconvert is not installed where it was looked for.
    #[error(transparent)]
    NotFound(#[from] NotFound),
    /// SUMO's XML is not well-formed.
    #[error("{file} line {line}: not well-formed XML")]
    Xml {
        /// The file, in words.
        file: String,
        /// 1-based line.
        line: usize,
        /// The parser's error.
        #[source]
        source: quick_xml::Error,
    },
    /// An attribute of SUMO's XML cannot be read.
    #[error("{file} line {line}: <{element}>: an attribute cannot be read")]
    XmlAttribute {
        /// The file, in words.
        file: String,
        /// 1-based line.
        line: usize,
        /// The element.
        element: String,
        /// The parser's error.
        #[source]
        source: quick_xml::Error,
    },
    /// An element lacks an attribute lanecast reads.
    #[error(
        "{file} line {line}: <{element}> has no `{attribute}` attribute (a SUMO version with other output names?)"
    )]
    MissingAttribute {
        /// The file, in words.
        file: String,
        /// 1-based line.
        line: usize,
        /// The element.
        element: String,
        /// The attribute.
        attribute: String,
    },
    /// An attribute that should be a number is not.
    #[error("{file} line {line}: <{element}> attribute `{attribute}` is `{value}`, not a number")]
    NotANumber {
        /// The file, in words.
        file: String,
        /// 1-based line.
        line: usize,
        /// The element.
        element: String,
        /// The attribute.
        attribute: String,
        /// Its text.
        value: String,
    },
    /// A setup lanecast refuses (a preset, a share, a step, a road, a
    /// cache that does not fit its runs); the message says what.
    #[error("{0}")]
    Invalid(String),
    /// A cached run record cannot be read as one.
    #[error("cached run record {} is damaged; delete it and the run will be repeated", .path.display())]
    DamagedRecord {
        /// The record file.
        path: PathBuf,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// The TraCI session with SUMO failed.
    #[error("the TraCI session with SUMO failed")]
    Traci(#[from] TraciError),
    /// The advisor could not evaluate a vehicle.
    #[error("the advisor could not evaluate a vehicle")]
    Advisor(#[from] ModelError),
    /// The baseline's detector records give no traffic parameters.
    #[error("the traffic parameters cannot be fitted from {what}")]
    Traffic {
        /// Whose records.
        what: String,
        /// Why.
        #[source]
        source: TrafficError,
    },
    /// A file could not be written under the output policy (the error
    /// names the file).
    #[error(transparent)]
    Output(#[from] lanecast::output::OutputError),
    /// The run was stopped by [`super::run::cancel_runs`] (a stop signal).
    #[error("the run was stopped before it finished")]
    Cancelled,
    /// A value could not be written as JSON.
    #[error("cannot encode a run record as JSON")]
    Json(#[from] serde_json::Error),
}

impl CaseStudyError {
    /// A [`CaseStudyError::Io`].
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CaseStudyError::Io {
            action,
            path: path.into(),
            source,
        }
    }

    /// A [`CaseStudyError::Invalid`].
    pub fn invalid(message: impl Into<String>) -> Self {
        CaseStudyError::Invalid(message.into())
    }
}
