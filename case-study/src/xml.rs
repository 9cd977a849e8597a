//! SUMO's XML (networks and outputs) read with quick-xml: comments are
//! skipped, entities such as `&amp;` decoded, attributes found whatever
//! whitespace separates them, and a missing or malformed attribute is an
//! error that names the file, the element and its line, never a silently
//! dropped element.

use std::str::FromStr;

use super::CaseStudyError;

/// One element: its tag, its decoded attributes and where it stands.
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    tag: String,
    attributes: Vec<(String, String)>,
    line: usize,
    source: String,
}

impl Element {
    /// The attribute `name`, if present.
    pub fn get(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// The attribute `name`, or an error naming the file, element and line.
    pub fn need(&self, name: &str) -> Result<&str, CaseStudyError> {
        self.get(name)
            .ok_or_else(|| CaseStudyError::MissingAttribute {
                file: self.source.clone(),
                line: self.line,
                element: self.tag.clone(),
                attribute: name.to_string(),
            })
    }

    /// The attribute `name` parsed as a `T`.
    pub fn number<T: FromStr>(&self, name: &str) -> Result<T, CaseStudyError> {
        let text = self.need(name)?;
        text.parse().map_err(|_| CaseStudyError::NotANumber {
            file: self.source.clone(),
            line: self.line,
            element: self.tag.clone(),
            attribute: name.to_string(),
            value: text.to_string(),
        })
    }
}

/// Every `<tag …>` element of `xml` (from the file `source`, for messages).
pub fn elements(xml: &str, tag: &str, source: &str) -> Result<Vec<Element>, CaseStudyError> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    // Line numbers counted forward from the last position asked for (the
    // positions only grow), so a file is scanned once, not once per element.
    let counted = std::cell::Cell::new((0usize, 1usize));
    let line_of = |pos: u64| {
        let end = (pos as usize).min(xml.len());
        let (from, mut line) = counted.get();
        if end < from {
            return 1 + xml.as_bytes()[..end]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
        }
        line += xml.as_bytes()[from..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        counted.set((end, line));
        line
    };
    let mut out = Vec::new();
    loop {
        let before = reader.buffer_position();
        let event = reader.read_event().map_err(|e| CaseStudyError::Xml {
            file: source.to_string(),
            line: line_of(reader.error_position()),
            source: e,
        })?;
        match event {
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == tag.as_bytes() => {
                let line = line_of(before);
                let mut attributes = Vec::new();
                let bad = |err: quick_xml::Error| CaseStudyError::XmlAttribute {
                    file: source.to_string(),
                    line,
                    element: tag.to_string(),
                    source: err,
                };
                for a in e.attributes() {
                    let a = a.map_err(|err| bad(err.into()))?;
                    let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
                    let value = a.unescape_value().map_err(bad)?.into_owned();
                    attributes.push((key, value));
                }
                out.push(Element {
                    tag: tag.to_string(),
                    attributes,
                    line,
                    source: source.to_string(),
                });
            }
            Event::Eof => return Ok(out),
            _ => {}
        }
    }
}

/// `text` escaped for an XML attribute value or text node.
pub fn escape(text: &str) -> String {
    quick_xml::escape::escape(text).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_entities_and_whitespace_are_xml_not_text() {
        let xml = "<root>\n<!-- <lane id=\"ghost\" length=\"1\"/> -->\n<lane\tid=\"a&amp;b\"\n  length=\"12.5\"/>\n<lane id=\"c\" length=\"3\"></lane>\n</root>";
        let lanes = elements(xml, "lane", "t.net.xml").unwrap();
        assert_eq!(lanes.len(), 2, "the commented-out element is not read");
        assert_eq!(lanes[0].get("id"), Some("a&b"));
        assert_eq!(lanes[0].number::<f64>("length").unwrap(), 12.5);
        assert_eq!(lanes[1].get("id"), Some("c"));
    }

    #[test]
    fn a_missing_attribute_is_an_error_that_names_file_element_and_line() {
        let xml = "<r>\n<instantOut id=\"d\" time=\"1\"/>\n</r>";
        let e = &elements(xml, "instantOut", "loops.xml").unwrap()[0];
        let msg = e.need("speed").unwrap_err().to_string();
        assert!(
            msg.contains("loops.xml line 2: <instantOut> has no `speed`"),
            "{msg}"
        );
        let msg = e.number::<f64>("id").unwrap_err().to_string();
        assert!(msg.contains("not a number"), "{msg}");
        assert!(elements("<r><a x=\"1\"></r>", "a", "bad.xml").is_err());
    }

    /// Every element's line is right when lines are counted forward (the
    /// counter is carried from element to element, not recounted).
    #[test]
    fn lines_are_counted_forward_correctly() {
        let mut xml = String::from("<r>\n");
        for k in 0..500 {
            xml += &format!("<e k=\"{k}\"/>\n\n");
        }
        xml += "<e/>\n</r>";
        let es = elements(&xml, "e", "x.xml").unwrap();
        assert_eq!(es.len(), 501);
        for (k, e) in es.iter().take(500).enumerate() {
            assert_eq!(e.get("k"), Some(k.to_string().as_str()));
            let msg = e.need("missing").unwrap_err().to_string();
            assert!(msg.contains(&format!("x.xml line {}:", 2 + 2 * k)), "{msg}");
        }
        assert!(
            es[500]
                .need("k")
                .unwrap_err()
                .to_string()
                .contains("line 1002:")
        );
        let bad = format!("{}<e k=\"1\" k=\"2\"/></r>", &xml[..xml.len() - 4]);
        let err = elements(&bad, "e", "x.xml").unwrap_err().to_string();
        assert!(err.contains("line 1003"), "{err}");
    }

    #[test]
    fn escaping_round_trips() {
        let id = "a<&>\"b";
        let xml = format!("<e id=\"{}\"/>", escape(id));
        assert_eq!(elements(&xml, "e", "x").unwrap()[0].get("id"), Some(id));
    }
}
