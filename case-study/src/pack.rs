//! Packs of cached run records: many results of the case study in one
//! zstd-compressed JSON-lines file, read in place by the cache.
//!
//! The cache ([`crate::sweep::Cache`]) stores each new result as its own
//! file, `<cache>/runs/<key>.json`. Thousands of such files make a heavy
//! checkout, so `lanecast case-study pack` folds them into
//! `<cache>/packs/<name>.jsonl.zst`: one line per run,
//!
//! ```text
//! {"key":"0007a9e44abfd57e","record":{…the run's JSON file, unchanged…}}
//! ```
//!
//! sorted by key, each key once, compressed with zstd (level 19: the
//! committed records, 120 MB of JSON, pack into about 24 MB). The record
//! is the loose file's bytes, so a packed result reads back exactly as it
//! was written. A reader holds the decompressed text of its packs and an
//! index of keys; reading is linear in the packs' size.

use crate::CaseStudyError;
use std::collections::HashMap;
use std::io::Read;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The folder of packs inside a cache folder.
pub const PACKS: &str = "packs";
/// A pack's file name ends so.
pub const EXTENSION: &str = ".jsonl.zst";
/// The largest decompressed pack read (4 GiB, some 250 000 runs).
pub const MAX_PACK_TEXT: u64 = 4 << 30;
/// The zstd level packs are written at.
pub const LEVEL: i32 = 19;

/// The packs of one cache folder, decompressed, with an index of keys.
#[derive(Debug, Default)]
pub struct Packs {
    files: Vec<PathBuf>,
    texts: Vec<String>,
    /// key → (pack, byte range of the record in its text).
    index: HashMap<String, (usize, Range<usize>)>,
}

#[derive(serde::Deserialize)]
struct Line<'a> {
    #[serde(borrow)]
    key: &'a str,
    #[serde(borrow)]
    record: &'a serde_json::value::RawValue,
}

#[derive(serde::Serialize)]
struct LineOut<'a> {
    key: &'a str,
    record: &'a serde_json::value::RawValue,
}

impl Packs {
    /// Reads every `*.jsonl.zst` in `<cache>/packs` (none when the folder
    /// is missing), in name order. A pack that does not decompress, a line
    /// that is not `{"key":…,"record":…}`, and a key found twice are errors
    /// naming the file (and line).
    pub fn open(cache: &Path) -> Result<Packs, CaseStudyError> {
        let dir = cache.join(PACKS);
        let mut files = match std::fs::read_dir(&dir) {
            Ok(entries) => entries
                .map(|e| e.map(|e| e.path()))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| CaseStudyError::io("list", &dir, e))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(CaseStudyError::io("list", &dir, e)),
        };
        files.retain(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with(EXTENSION) && !n.starts_with('.'))
        });
        files.sort();
        let mut packs = Packs::default();
        for file in files {
            let text = decompress(&file)?;
            packs.add(file, text)?;
        }
        Ok(packs)
    }

    /// The one pack `file`, read as [`Packs::open`] reads each.
    pub fn read(file: &Path) -> Result<Packs, CaseStudyError> {
        let mut packs = Packs::default();
        let text = decompress(file)?;
        packs.add(file.to_path_buf(), text)?;
        Ok(packs)
    }

    fn add(&mut self, file: PathBuf, text: String) -> Result<(), CaseStudyError> {
        let pack = self.texts.len();
        let mut start = 0;
        for (i, line) in text.split_inclusive('\n').enumerate() {
            let at = start;
            start += line.len();
            let body = line.trim_end_matches('\n');
            if body.is_empty() {
                continue;
            }
            let damaged = |why: String| {
                CaseStudyError::invalid(format!(
                    "the pack {} is damaged at line {}: {why}; restore it from the repository (`git checkout -- {}`) or delete it and rerun the runs it held",
                    file.display(),
                    i + 1,
                    file.display()
                ))
            };
            let l: Line<'_> = serde_json::from_str(body).map_err(|e| damaged(e.to_string()))?;
            let record = l.record.get();
            let offset = record.as_ptr() as usize - body.as_ptr() as usize;
            let range = at + offset..at + offset + record.len();
            if let Some((other, _)) = self.index.get(l.key) {
                return Err(damaged(format!(
                    "run {} is also in {}",
                    l.key,
                    self.files.get(*other).unwrap_or(&file).display()
                )));
            }
            self.index.insert(l.key.to_string(), (pack, range));
        }
        self.files.push(file);
        self.texts.push(text);
        Ok(())
    }

    /// The JSON text of the run `key` and the pack that holds it.
    pub fn get(&self, key: &str) -> Option<(&str, &Path)> {
        let (pack, range) = self.index.get(key)?;
        Some((&self.texts[*pack][range.clone()], &self.files[*pack]))
    }

    /// How many runs the packs hold.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether the packs hold no run.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The JSON text of every packed run, in no particular order.
    pub fn records(&self) -> impl Iterator<Item = (&str, &str)> {
        self.index
            .iter()
            .map(|(k, (pack, range))| (k.as_str(), &self.texts[*pack][range.clone()]))
    }
}

/// The decompressed text of the pack `file`, at most [`MAX_PACK_TEXT`].
fn decompress(file: &Path) -> Result<String, CaseStudyError> {
    let f = std::fs::File::open(file).map_err(|e| CaseStudyError::io("read", file, e))?;
    let mut text = Vec::new();
    zstd::stream::read::Decoder::new(f)
        .and_then(|d| d.take(MAX_PACK_TEXT + 1).read_to_end(&mut text))
        .map_err(|e| CaseStudyError::io("decompress", file, e))?;
    if text.len() as u64 > MAX_PACK_TEXT {
        return Err(CaseStudyError::invalid(format!(
            "the pack {} holds more than {} GiB of records, the most a pack may; split it",
            file.display(),
            MAX_PACK_TEXT >> 30
        )));
    }
    String::from_utf8(text).map_err(|e| {
        CaseStudyError::invalid(format!(
            "the pack {} is not UTF-8 text after decompression (first bad byte at {}); restore or delete it",
            file.display(),
            e.utf8_error().valid_up_to()
        ))
    })
}

/// The bytes of a pack holding `records` (key, record JSON), sorted by key.
/// A record must be one line of JSON (as the cache writes them).
pub fn encode<'a>(
    records: impl IntoIterator<Item = (&'a str, &'a str)>,
    level: i32,
) -> Result<Vec<u8>, CaseStudyError> {
    let mut records: Vec<(&str, &str)> = records.into_iter().collect();
    records.sort_unstable_by_key(|r| r.0);
    if let Some(w) = records.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(CaseStudyError::invalid(format!(
            "run {} is given twice",
            w[0].0
        )));
    }
    let mut text = String::new();
    for (key, json) in records {
        let record: &serde_json::value::RawValue = serde_json::from_str(json)?;
        if json.contains('\n') {
            return Err(CaseStudyError::invalid(format!(
                "the record of run {key} spans several lines; a pack holds one line per run"
            )));
        }
        text.push_str(&serde_json::to_string(&LineOut { key, record })?);
        text.push('\n');
    }
    zstd::stream::encode_all(text.as_bytes(), level)
        .map_err(|e| CaseStudyError::invalid(format!("zstd could not compress a pack: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("lanecast-pack-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join(PACKS)).unwrap();
        d
    }

    #[test]
    fn records_read_back_byte_for_byte_from_packs() {
        let d = scratch("roundtrip");
        let a = r#"{"spec":{"seed":1},"x":[1.5,2e-7],"s":"é\"\\n"}"#;
        let b = r#"{"spec":{"seed":2}}"#;
        let c = r#"{"spec":{"seed":3},"y":null}"#;
        let one = encode([("bbbb", b), ("aaaa", a)], 3).unwrap();
        std::fs::write(d.join(PACKS).join("one.jsonl.zst"), one).unwrap();
        std::fs::write(
            d.join(PACKS).join("two.jsonl.zst"),
            encode([("cccc", c)], 3).unwrap(),
        )
        .unwrap();
        // Not packs: other names, hidden temporary files.
        std::fs::write(d.join(PACKS).join("notes.txt"), "x").unwrap();
        std::fs::write(d.join(PACKS).join(".two.jsonl.zst.tmp-1-x"), "garbage").unwrap();
        let p = Packs::open(&d).unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p.get("aaaa").unwrap().0, a);
        assert_eq!(p.get("bbbb").unwrap().0, b);
        let (text, file) = p.get("cccc").unwrap();
        assert_eq!(text, c);
        assert!(file.ends_with("packs/two.jsonl.zst"));
        assert!(p.get("dddd").is_none());
        let mut all: Vec<_> = p.records().map(|(k, _)| k.to_string()).collect();
        all.sort();
        assert_eq!(all, ["aaaa", "bbbb", "cccc"]);
        assert!(Packs::open(&d.join("no-such-cache")).unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn damaged_or_overlapping_packs_are_refused_with_their_name() {
        let d = scratch("damaged");
        let p = d.join(PACKS);
        std::fs::write(p.join("a.jsonl.zst"), encode([("k1", "{}")], 3).unwrap()).unwrap();
        std::fs::write(p.join("b.jsonl.zst"), encode([("k1", "{}")], 3).unwrap()).unwrap();
        let e = Packs::open(&d).unwrap_err().to_string();
        assert!(
            e.contains("b.jsonl.zst") && e.contains("run k1 is also in"),
            "{e}"
        );
        std::fs::remove_file(p.join("b.jsonl.zst")).unwrap();
        // Not zstd.
        std::fs::write(p.join("c.jsonl.zst"), b"{\"key\":\"k2\"}\n").unwrap();
        let e = lanecast::error::Chain(&Packs::open(&d).unwrap_err()).to_string();
        assert!(
            e.contains("cannot decompress") && e.contains("c.jsonl.zst"),
            "{e}"
        );
        // zstd, but a line without a record.
        let bad = zstd::stream::encode_all(
            &b"{\"key\":\"k1x\",\"record\":{}}\n{\"key\":\"k2\"}\n"[..],
            3,
        )
        .unwrap();
        std::fs::write(p.join("c.jsonl.zst"), bad).unwrap();
        let e = Packs::open(&d).unwrap_err().to_string();
        assert!(e.contains("c.jsonl.zst is damaged at line 2"), "{e}");
        // Truncated.
        let whole = encode([("k3", "{\"a\":1}")], 3).unwrap();
        std::fs::write(p.join("c.jsonl.zst"), &whole[..whole.len() - 4]).unwrap();
        assert!(Packs::open(&d).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_pack_refuses_a_key_twice_and_records_of_several_lines() {
        assert!(encode([("k", "{}"), ("k", "{}")], 3).is_err());
        assert!(encode([("k", "{\n}")], 3).is_err());
        assert!(encode([("k", "not json")], 3).is_err());
    }
}
