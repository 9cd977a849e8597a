//! Printing an error with its causes.
//!
//! Every error type of lanecast keeps a cause that is an error value (an
//! I/O error, a parse error, another lanecast error) as its
//! [`source`](std::error::Error::source) and does not repeat it in its own
//! message. Causes that reach lanecast only as text are part of the
//! message: wgpu's reports of a lost device, a failed mapping or an
//! uncaptured error ([`generator::gpu::GpuError`](crate::generator::gpu::GpuError)),
//! and the workload checks that explain themselves in words
//! (`BadInput`, `BadRequest`). A message is printed whole by walking the
//! chain:
//! `anyhow`'s `{:#}` does that, and so does [`Chain`] for a plain
//! [`Display`](fmt::Display) (a log line, a record, a report).
//!
//! ```
//! use lanecast::error::Chain;
//! let e = lanecast::format::Table::load(std::path::Path::new("no/such/table.lct")).unwrap_err();
//! let text = Chain(&e).to_string();
//! assert!(text.starts_with("cannot read table no/such/table.lct: "), "{text}");
//! ```

use std::error::Error;
use std::fmt;

/// Displays an error and each of its sources, joined by `": "`.
#[derive(Clone, Copy, Debug)]
pub struct Chain<'a>(pub &'a (dyn Error + 'static));

impl fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = self.0.source();
        while let Some(c) = cause {
            write!(f, ": {c}")?;
            cause = c.source();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each cause appears once, outermost first.
    #[test]
    fn a_chain_prints_every_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = crate::format::LoadError::Io("t.lct".into(), io);
        assert_eq!(e.to_string(), "cannot read table t.lct");
        assert_eq!(Chain(&e).to_string(), "cannot read table t.lct: gone");
        assert_eq!(
            format!("{:#}", anyhow::Error::new(e)),
            "cannot read table t.lct: gone"
        );
    }
}
