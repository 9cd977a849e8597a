//! CSV input for every table lanecast reads (detector records, traffic
//! parameters, lookup points), through the `csv` crate: columns found by
//! header name in any order, quoted fields unquoted, surrounding spaces
//! trimmed, `#` comment lines and blank lines skipped, a UTF-8 byte-order
//! mark accepted, and a row whose field count differs from the header's
//! refused with its line number.

use std::fmt;

/// A CSV file that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvProblem {
    /// No header row.
    Empty,
    /// The header lacks a column.
    MissingColumn {
        /// The header row as read.
        header: String,
        /// The column wanted.
        column: String,
        /// Every column wanted, comma-separated.
        expected: String,
    },
    /// A row is malformed.
    Row {
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        why: String,
    },
}

impl fmt::Display for CsvProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CsvProblem::Empty => write!(f, "empty file: expected a header row"),
            CsvProblem::MissingColumn {
                header,
                column,
                expected,
            } => write!(
                f,
                "line 1: header `{header}` has no `{column}` column; expected {expected}"
            ),
            CsvProblem::Row { line, why } => write!(f, "line {line}: {why}"),
        }
    }
}

/// Rows of a CSV file: the indices of the wanted columns, and per data row
/// its line number and fields.
#[derive(Debug)]
pub struct Rows {
    /// Index of each wanted column, in the order asked for.
    pub columns: Vec<usize>,
    /// (1-based line number, fields).
    pub rows: Vec<(u64, csv::StringRecord)>,
}

/// Reads `text` and finds the columns `need` in its header; every row is
/// kept (see [`each`] to stream them).
pub fn read(text: &str, need: &[&str]) -> Result<Rows, CsvProblem> {
    let mut rows = Vec::new();
    let columns = each(text, need, |_, line, record| {
        rows.push((line, record.clone()));
        Ok::<(), CsvProblem>(())
    })?;
    Ok(Rows { columns, rows })
}

/// Streams the rows of `text`: finds the columns `need` in its header,
/// then calls `row(columns, line, record)` for each data row in file order,
/// with one record buffer reused throughout (no allocation per row).
/// Returns the column indices. The first error, from the CSV or from
/// `row`, stops the reading.
pub fn each<E: From<CsvProblem>>(
    text: &str,
    need: &[&str],
    mut row: impl FnMut(&[usize], u64, &csv::StringRecord) -> Result<(), E>,
) -> Result<Vec<usize>, E> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(text.as_bytes());
    // Line numbers from byte offsets: the csv crate counts neither comment
    // lines nor blank lines, and a record's position is where reading
    // resumed, before the comment and blank lines that precede it. Records
    // come in file order, so the count goes on from the last position
    // asked for: linear in the file, not quadratic.
    let lines = std::cell::RefCell::new(LineCounter::new(text.as_bytes()));
    let line_at = |byte: u64| lines.borrow_mut().line_at(byte);
    let problem = |e: csv::Error| {
        let line = e.position().map_or(0, |p| line_at(p.byte()));
        let why = match e.kind() {
            csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => format!("{len} fields, but the header has {expected_len}"),
            csv::ErrorKind::Utf8 { .. } => "not valid UTF-8".to_string(),
            _ => e.to_string(),
        };
        CsvProblem::Row { line, why }
    };
    let header = reader.headers().map_err(problem)?.clone();
    if header.is_empty() || header.iter().all(str::is_empty) {
        return Err(CsvProblem::Empty.into());
    }
    let columns = need
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|c| c == *n)
                .ok_or_else(|| CsvProblem::MissingColumn {
                    header: header.iter().collect::<Vec<_>>().join(","),
                    column: (*n).to_string(),
                    expected: need.join(","),
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut record = csv::StringRecord::new();
    while reader.read_record(&mut record).map_err(problem)? {
        let line = record.position().map_or(0, |p| line_at(p.byte()));
        row(&columns, line, &record)?;
    }
    Ok(columns)
}

/// 1-based line numbers of byte offsets, counted on from the last offset
/// asked for (from the start again only for an earlier one).
struct LineCounter<'t> {
    bytes: &'t [u8],
    /// The last offset asked for, and the line it starts.
    at: usize,
    line: u64,
    /// Bytes looked at so far (the reader's cost, for the linearity test).
    #[cfg_attr(not(test), allow(dead_code))]
    scanned: u64,
}

impl<'t> LineCounter<'t> {
    fn new(bytes: &'t [u8]) -> Self {
        LineCounter {
            bytes,
            at: 0,
            line: 1,
            scanned: 0,
        }
    }

    /// The line of the first row at or after `byte` that is neither blank
    /// nor a `#` comment (or of the last line, if every one is).
    fn line_at(&mut self, byte: u64) -> u64 {
        let bytes = self.bytes;
        let to = usize::try_from(byte).map_or(bytes.len(), |b| b.min(bytes.len()));
        if to < self.at {
            (self.at, self.line) = (0, 1);
        }
        self.line += bytes[self.at..to].iter().filter(|&&b| b == b'\n').count() as u64;
        self.scanned += (to - self.at) as u64;
        self.at = to;
        let (mut at, mut line) = (to, self.line);
        loop {
            let rest = &bytes[at..];
            // Only the first byte or two decide whether a line is skipped.
            let len = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
            let this = &rest[..len];
            let skipped = this.is_empty() || this == b"\r" || this[0] == b'#';
            if !skipped || len == rest.len() {
                return line;
            }
            self.scanned += len as u64 + 1;
            at += len + 1;
            line += 1;
        }
    }
}

/// One CSV row of `fields`, quoted where needed (user-named strings such as
/// link ids may hold commas or quotes), with its line end.
pub fn row(fields: &[&str]) -> String {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(fields);
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_by_name_quotes_bom_comments_and_blank_lines() {
        let text = "\u{feff}b, a\n# a comment\n\n\"2\", 1\n\"x,y\",3\n";
        let r = read(text, &["a", "b"]).unwrap();
        assert_eq!(r.columns, vec![1, 0]);
        assert_eq!(r.rows.len(), 2);
        assert_eq!(&r.rows[0].1[0], "2");
        assert_eq!(r.rows[0].0, 4);
        assert_eq!(&r.rows[1].1[0], "x,y");
    }

    #[test]
    fn rows_of_the_wrong_length_and_missing_columns_are_refused() {
        let e = read("a,b\n1,2\n1,2,3\n", &["a"]).unwrap_err();
        assert_eq!(
            e,
            CsvProblem::Row {
                line: 3,
                why: "3 fields, but the header has 2".into()
            }
        );
        assert!(matches!(
            read("a,b\n", &["c"]),
            Err(CsvProblem::MissingColumn { .. })
        ));
        assert_eq!(read("", &["a"]).unwrap_err(), CsvProblem::Empty);
    }

    #[test]
    fn line_numbers_count_comments_blank_lines_and_quoted_newlines() {
        let text = "a,b\n1,2\n\n# c\n\"x\ny\",3\n4,5\n#\n6,7\n";
        let r = read(text, &["a"]).unwrap();
        let lines: Vec<u64> = r.rows.iter().map(|(l, _)| *l).collect();
        assert_eq!(lines, vec![2, 5, 7, 9]);
        let mut c = LineCounter::new(text.as_bytes());
        // An earlier offset after a later one counts again from the start.
        assert_eq!(c.line_at(text.len() as u64), 10);
        assert_eq!(c.line_at(4), 2);
        assert_eq!(c.line_at(u64::MAX), 10);
    }

    /// Issue 33, finding 4: the line of every record was counted from the
    /// start of the file (0.25 s for 10k rows, 6.2 s for 50k).
    #[test]
    fn line_numbers_cost_one_pass_over_the_file() {
        let mut text = String::from("a,b\n");
        for i in 0..20_000 {
            text += &format!("{i},{i}\n");
            if i % 7 == 0 {
                text += "# note\n\n";
            }
        }
        let mut c = LineCounter::new(text.as_bytes());
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let mut last = 0;
        for r in reader.records() {
            let line = c.line_at(r.unwrap().position().unwrap().byte());
            assert!(line > last);
            last = line;
        }
        assert_eq!(last, text.lines().count() as u64 - 2, "the last row's line");
        // Each byte is counted once (and skipped lines read once more).
        assert!(
            c.scanned <= 2 * text.len() as u64,
            "{} bytes scanned for {}",
            c.scanned,
            text.len()
        );
    }

    #[test]
    fn written_rows_quote_what_needs_it() {
        assert_eq!(
            row(&["plain", "a,b", "say \"hi\""]),
            "plain,\"a,b\",\"say \"\"hi\"\"\"\n"
        );
        let back = read(&format!("x,y,z\n{}", row(&["plain", "a,b", "q\""])), &["y"]).unwrap();
        assert_eq!(&back.rows[0].1[1], "a,b");
    }
}
