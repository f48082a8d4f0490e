//! Configuration files (rig files, later scenarios): TOML text → raw serde types → validated
//! domain types. Every error names the file, the line and the dotted key.
//!
//! Raw types keep `toml::Spanned` values where validation needs a position; the validated
//! types are plain and carry no spans.

pub mod can;
pub mod controller;
pub mod overrides;
pub mod plant;
pub mod rig;

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use toml::Spanned;

use crate::{Error, Result};

pub use can::CanConfig;
pub use rig::Rig;

/// A configuration text and where it came from; turns byte offsets into line numbers.
#[derive(Debug, Clone)]
pub struct Source {
    /// Path shown in error messages.
    pub path: PathBuf,
    /// The whole text.
    pub text: String,
}

impl Source {
    /// Reads a file.
    pub fn read(path: &Path) -> Result<Source> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Ok(Source {
            path: path.to_path_buf(),
            text,
        })
    }

    /// A text that did not come from a file (tests, embedded defaults).
    pub fn inline(name: &str, text: &str) -> Source {
        Source {
            path: PathBuf::from(name),
            text: text.to_string(),
        }
    }

    /// 1-based line of a byte offset.
    pub fn line_of(&self, offset: usize) -> usize {
        let end = offset.min(self.text.len());
        self.text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    /// A configuration error at a spanned value.
    pub fn error_at<T>(&self, value: &Spanned<T>, key: &str, message: impl Into<String>) -> Error {
        Error::Config {
            file: self.path.clone(),
            line: self.line_of(value.span().start),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// An axial position on a rotor of `length_m`: finite and within 0 … length, m.
    pub fn position_on_rotor(&self, v: &Spanned<f64>, key: &str, length_m: f64) -> Result<f64> {
        let z = *v.get_ref();
        if z.is_finite() && (0.0..=length_m * (1.0 + 1e-12)).contains(&z) {
            Ok(z.min(length_m))
        } else {
            Err(self.error_at(v, key, format!("{z} m is off the rotor (0 … {length_m} m)")))
        }
    }

    /// A configuration error at a byte offset.
    pub fn error_at_offset(&self, offset: usize, key: &str, message: impl Into<String>) -> Error {
        Error::Config {
            file: self.path.clone(),
            line: self.line_of(offset),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// Deserializes the whole text, mapping TOML and serde errors (syntax, unknown key,
    /// missing key, wrong type) to one-line [`Error::Config`]s with line and key.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T> {
        toml::from_str(&self.text).map_err(|e| {
            let offset = e.span().map(|s| s.start).unwrap_or(0);
            let message = e.message().trim().replace('\n', "; ");
            let mut key = self.key_path_at(offset);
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
        })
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
