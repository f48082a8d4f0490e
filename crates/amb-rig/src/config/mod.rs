//! Configuration files (rig and scenario files): TOML text → raw serde types → validated
//! domain types. Every error names the file, the line and the dotted key — or, for a value
//! set by an override (`--set`, a scenario's `[set]`), the override.
//!
//! Raw types keep `toml::Spanned` values where validation needs a position; the validated
//! types are plain and carry no spans. Numbers are checked against the physical ranges of
//! [`range::ranges`] with [`Source::number`] and [`Source::integer`].

pub mod can;
pub mod controller;
pub mod overrides;
pub mod plant;
pub mod range;
pub mod rig;

use std::ops::Range as Span;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use toml::Spanned;

use crate::{Error, Result};

pub use can::CanConfig;
pub use overrides::{parse_sets, Origin, Override};
pub use range::Range;
pub use rig::Rig;

/// Reads and validates the rig file at `path` with `overrides` applied in order (a later one
/// wins). An error names the rig file's line and key, or the override that caused it.
pub fn load_rig(path: &Path, overrides: &[Override]) -> Result<Rig> {
    Rig::from_source(&Source::read(path)?.with_overrides(overrides))
}

/// A configuration text and where it came from; turns byte offsets into line numbers.
///
/// Overrides applied on top of the text get virtual byte offsets past its end (one range
/// each), so that a value an override set is reported as the override's.
#[derive(Debug, Clone)]
pub struct Source {
    /// Path shown in error messages.
    pub path: PathBuf,
    /// The whole text.
    pub text: String,
    /// Overrides applied by [`Source::parse`], with their virtual byte ranges.
    overrides: Vec<(Override, Span<usize>)>,
}

impl Source {
    /// Reads a file.
    pub fn read(path: &Path) -> Result<Source> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Ok(Source {
            path: path.to_path_buf(),
            text,
            overrides: Vec::new(),
        })
    }

    /// A text that did not come from a file (tests, embedded defaults).
    pub fn inline(name: &str, text: &str) -> Source {
        Source {
            path: PathBuf::from(name),
            text: text.to_string(),
            overrides: Vec::new(),
        }
    }

    /// The same text with `overrides` applied (after any already there) when it is parsed.
    pub fn with_overrides(mut self, overrides: &[Override]) -> Source {
        for ov in overrides {
            let start = self
                .overrides
                .last()
                .map_or(self.text.len() + 1, |(_, r)| r.end + 1);
            // Room for the key (every part quoted) and the value, as `parse_at` lays them out.
            let len = 3 * ov.key.len() + ov.text.len() + 16;
            self.overrides.push((ov.clone(), start..start + len));
        }
        self
    }

    /// 1-based line of a byte offset of the text.
    pub fn line_of(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    /// The override whose virtual range holds `offset`.
    fn override_at(&self, offset: usize) -> Option<&Override> {
        self.override_at_with_start(offset).map(|(o, _)| o)
    }

    /// The override whose virtual range holds `offset`, and the start of the range.
    fn override_at_with_start(&self, offset: usize) -> Option<(&Override, usize)> {
        self.overrides
            .iter()
            .find(|(_, r)| r.contains(&offset))
            .map(|(o, r)| (o, r.start))
    }

    /// Virtual offset of the last override of `key` or of a key under it (`controller` finds
    /// `controller.linear.damping`), for errors about a table an override made.
    pub fn override_offset(&self, key: &str) -> Option<usize> {
        self.overrides
            .iter()
            .rev()
            .find(|(o, _)| {
                o.key == key
                    || o.key.strip_prefix(key).is_some_and(|r| r.starts_with('.'))
                    || key.strip_prefix(&o.key).is_some_and(|r| r.starts_with('.'))
            })
            .map(|(_, r)| r.start)
    }

    /// A configuration error at a spanned value.
    pub fn error_at<T>(&self, value: &Spanned<T>, key: &str, message: impl Into<String>) -> Error {
        self.error_at_offset(value.span().start, key, message)
    }

    /// A configuration error at a byte offset (of the text, or of an override).
    pub fn error_at_offset(&self, offset: usize, key: &str, message: impl Into<String>) -> Error {
        let message = message.into();
        if let Some(ov) = self.override_at(offset) {
            return ov.error(key, &message);
        }
        // A value of the file that an override of its table made wrong (e.g. a bias above
        // an overridden current limit) says so.
        let related: Vec<String> = self
            .overrides
            .iter()
            .filter(|(o, _)| o.touches_table_of(key))
            .map(|(o, _)| o.describe())
            .collect();
        let message = if related.is_empty() {
            message
        } else {
            format!("{message} (with {})", related.join(", "))
        };
        Error::Config {
            file: self.path.clone(),
            line: self.line_of(offset),
            key: key.to_string(),
            message,
        }
    }

    /// A number in `range`: finite and inside it, else an error naming the value, the range
    /// and the unit.
    pub fn number(&self, v: &Spanned<f64>, key: &str, range: Range) -> Result<f64> {
        range
            .check(*v.get_ref())
            .map_err(|m| self.error_at(v, key, m))
    }

    /// An optional number in `range`, `default` when absent.
    pub fn number_or(
        &self,
        v: &Option<Spanned<f64>>,
        key: &str,
        default: f64,
        range: Range,
    ) -> Result<f64> {
        v.as_ref()
            .map_or(Ok(default), |v| self.number(v, key, range))
    }

    /// An integer in `range`.
    pub fn integer(&self, v: &Spanned<i64>, key: &str, range: Range) -> Result<i64> {
        range
            .check_int(*v.get_ref())
            .map_err(|m| self.error_at(v, key, m))
    }

    /// A count (non-negative integer) in `range`, as `usize`.
    pub fn count(&self, v: &Spanned<i64>, key: &str, range: Range) -> Result<usize> {
        // The ranges used for counts start at 0 or above, so the cast is exact.
        self.integer(v, key, range).map(|x| x as usize)
    }

    /// An axial position on a rotor of `length_m`: finite and within 0 … length, m.
    pub fn position_on_rotor(&self, v: &Spanned<f64>, key: &str, length_m: f64) -> Result<f64> {
        let z = *v.get_ref();
        if z.is_finite() && (0.0..=length_m * (1.0 + 1e-12)).contains(&z) {
            Ok(z.min(length_m))
        } else {
            Err(self.error_at(
                v,
                key,
                format!(
                    "{} m is off the rotor (0 … {} m)",
                    range::num(z),
                    range::num(length_m)
                ),
            ))
        }
    }

    /// Parses the text into a `toml_edit` tree with byte spans and applies the overrides.
    fn tree(&self) -> Result<toml_edit::Table> {
        let doc = toml_edit::ImDocument::parse(self.text.as_str())
            .map_err(|e| self.toml_error(e.span(), e.message()))?;
        let mut root = doc.into_table();
        for (ov, r) in &self.overrides {
            overrides::apply(&mut root, ov, r.start).map_err(|m| ov.error("", &m))?;
        }
        Ok(root)
    }

    /// Deserializes the whole text (overrides applied), mapping TOML and serde errors
    /// (syntax, unknown key, missing key, wrong type) to one-line errors with line and key.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T> {
        let root = self.tree()?;
        toml_edit::de::from_document(toml_edit::DocumentMut::from(root))
            .map_err(|e| self.toml_error(e.span(), e.message()))
    }

    /// The parsed text without overrides, with byte spans (for readers that walk it, e.g. a
    /// scenario's `[set]`).
    pub fn document(&self) -> Result<toml_edit::ImDocument<&str>> {
        toml_edit::ImDocument::parse(self.text.as_str())
            .map_err(|e| self.toml_error(e.span(), e.message()))
    }

    fn toml_error(&self, span: Option<Span<usize>>, message: &str) -> Error {
        let offset = span.map_or(0, |s| s.start);
        let message = message.trim().replace('\n', "; ");
        let mut key = match self.override_at_with_start(offset) {
            Some((ov, start)) => ov.key_prefix(ov.part_at(offset - start)),
            None => self.key_path_at(offset),
        };
        // serde names a missing or unknown field in backticks; report its full path.
        if let Some(field) = backticked(&message) {
            if message.starts_with("missing field") || message.starts_with("unknown field") {
                let last = key.rsplit('.').next().unwrap_or("");
                if last != field {
                    key = join_key(&key, field);
                }
            }
        }
        self.error_at_offset(
            offset,
            if key.is_empty() { "(top level)" } else { &key },
            message,
        )
    }

    /// Dotted key path at a byte offset: the innermost table header before it (with array
    /// indices, e.g. `rotor.segment[2]`) plus the key on the offset's line, if any.
    pub fn key_path_at(&self, offset: usize) -> String {
        let end = offset.min(self.text.len());
        // Headers up to and including the offset's own line.
        let line_end = self.text[end..]
            .find('\n')
            .map_or(self.text.len(), |i| end + i);
        let mut header = String::new();
        let mut counts: std::collections::HashMap<String, usize> = Default::default();
        for line in self.text[..line_end].split_inclusive('\n') {
            let t = line.trim();
            if let Some(name) = t.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
                let name = name.trim().to_string();
                let n = counts.entry(name.clone()).or_insert(0);
                header = format!("{name}[{n}]");
                *n += 1;
                // Sub-tables of an array element inherit its index.
                let prefix = format!("{name}.");
                counts.retain(|k, _| !k.starts_with(&prefix));
            } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.split(']').next()) {
                header = indexed(name.trim(), &counts);
            }
        }
        // The key on the line that holds the offset.
        let line_begin = self.text[..end].rfind('\n').map_or(0, |i| i + 1);
        let rest = &self.text[line_begin..];
        let line = rest.lines().next().unwrap_or("");
        match line.split_once('=') {
            Some((k, _)) if !line.trim_start().starts_with('[') => join_key(&header, k.trim()),
            _ => header,
        }
    }
}

/// Rewrites `rotor.segment.clutch` as `rotor.segment[i].clutch` using the array counts seen.
fn indexed(name: &str, counts: &std::collections::HashMap<String, usize>) -> String {
    let mut out = String::new();
    let mut path = String::new();
    for part in name.split('.') {
        if !path.is_empty() {
            path.push('.');
            out.push('.');
        }
        path.push_str(part);
        out.push_str(part);
        if let Some(&n) = counts.get(&path) {
            out.push_str(&format!("[{}]", n.saturating_sub(1)));
        }
    }
    out
}

fn join_key(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

fn backticked(message: &str) -> Option<&str> {
    let start = message.find('`')? + 1;
    let len = message[start..].find('`')?;
    Some(&message[start..start + len])
}
