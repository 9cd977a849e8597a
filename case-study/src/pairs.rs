//! `KEY=NUMBER,...` lists: how `--behaviour` and `--adaptive-rule` are
//! written.
//!
//! [`key_numbers`] splits and parses such a list once, for every option
//! that takes one; each caller keeps its own key table and range checks
//! ([`crate::demand::Behaviour::with_overrides`],
//! [`crate::controller::AdaptiveRule::with_overrides`]).

use super::CaseStudyError;

/// One `KEY=NUMBER` pair of a list.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyNumber<'a> {
    /// The pair as written, trimmed (for error messages).
    pub pair: &'a str,
    /// The key, one of the caller's keys.
    pub key: &'a str,
    /// The number, finite.
    pub value: f64,
}

/// Splits `text` at commas into `KEY=NUMBER` pairs (blanks around keys,
/// values and pairs, and empty pairs, are ignored). Each key must be one
/// of `keys` and each number finite; the error names the pair and lists
/// the keys.
pub fn key_numbers<'a>(text: &'a str, keys: &[&str]) -> Result<Vec<KeyNumber<'a>>, CaseStudyError> {
    let list = || keys.join(", ");
    let mut pairs = Vec::new();
    for pair in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').ok_or_else(|| {
            CaseStudyError::invalid(format!(
                "`{pair}` must be KEY=NUMBER with KEY one of {}",
                list()
            ))
        })?;
        let (key, value) = (key.trim(), value.trim());
        if !keys.contains(&key) {
            return Err(CaseStudyError::invalid(format!(
                "`{pair}`: unknown key `{key}`; the keys are {}",
                list()
            )));
        }
        let value = value
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| {
                CaseStudyError::invalid(format!("`{pair}`: `{value}` is not a finite number"))
            })?;
        pairs.push(KeyNumber { pair, key, value });
    }
    Ok(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;

    const KEYS: &[&str] = &["a", "bb"];

    fn message(text: &str) -> String {
        key_numbers(text, KEYS).unwrap_err().to_string()
    }

    #[test]
    fn a_list_is_split_trimmed_and_parsed_in_order() {
        let p = key_numbers(" bb = -2.5 ,, a=1e3,", KEYS).unwrap();
        assert_eq!(
            p,
            [
                KeyNumber {
                    pair: "bb = -2.5",
                    key: "bb",
                    value: -2.5
                },
                KeyNumber {
                    pair: "a=1e3",
                    key: "a",
                    value: 1000.0
                },
            ]
        );
        assert!(key_numbers("", KEYS).unwrap().is_empty());
    }

    #[test]
    fn every_malformed_pair_is_named_in_its_error() {
        let m = message("a=1,bb");
        assert!(
            m.contains("`bb` must be KEY=NUMBER") && m.contains("a, bb"),
            "{m}"
        );
        let m = message("c=1");
        assert!(m.contains("unknown key `c`") && m.contains("a, bb"), "{m}");
        for bad in ["a=", "a=x", "a=inf", "a=NaN", "a=1=2"] {
            let m = message(bad);
            assert!(
                m.contains(&format!("`{bad}`")) && m.contains("not a finite number"),
                "{m}"
            );
        }
    }
}
