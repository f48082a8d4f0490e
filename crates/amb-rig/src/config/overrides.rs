//! Overrides of rig values by dotted key (`inner_damping.log_decrement = 0.1`,
//! `bearing[1].gap = 4e-4`), from `--set` flags and scenario `[set]` tables. Each override
//! keeps its origin, so an error it causes names it (`--set inner_damping.log_decrament=0.1:
//! unknown field …`, `hil/scenarios/x.toml:7: set."inner_damping.chi": …`), never a line of
//! the rig file that the user did not write.
//!
//! Overrides are applied to the parsed document (a `toml_edit` tree that keeps the byte spans
//! of the rig text), not to a re-serialized copy: values of the rig keep their positions in
//! the file, and each override value is parsed at a virtual offset past the end of the text
//! that [`super::Source`] maps back to the override. An override whose value is a table
//! (`inner_damping = { chi = 0.02, alpha = 1.5 }`) replaces the whole table; dotted keys
//! replace single values.

use std::path::PathBuf;

use toml_edit::{Item, Key, Table};

use crate::Error;

/// Where an override came from.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// A `--set KEY=VALUE` flag.
    Flag,
    /// A scenario file's `[set]` table, at this 1-based line.
    File {
        /// The scenario file.
        path: PathBuf,
        /// Line of the override's value.
        line: usize,
    },
    /// A scenario built into the program (e.g. `amb-hil demo`), named here.
    Builtin(String),
}

/// One override: a dotted key with `[i]` array indices, a TOML value as text, its origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted key, e.g. `bearing[1].gap`.
    pub key: String,
    /// The value as TOML text (`0.1`, `"relay"`, `{ chi = 0.02, alpha = 1.5 }`).
    pub text: String,
    /// Where it came from.
    pub origin: Origin,
}

impl Override {
    /// An override from a `--set` flag; the value must be one TOML value, or a bare word
    /// (`ideal`), taken as that string.
    pub fn flag(key: &str, text: &str) -> Result<Override, Error> {
        let key = key.trim();
        let text =
            flag_value(text.trim()).map_err(|m| Error::Usage(format!("--set {key}: {m}")))?;
        check_key(key).map_err(|m| Error::Usage(format!("--set {key}={text}: {m}")))?;
        Ok(Override {
            key: key.to_string(),
            text,
            origin: Origin::Flag,
        })
    }

    /// An override of a built-in scenario (`what` names it in errors).
    pub fn builtin(what: &str, key: &str, value: &toml::Value) -> Override {
        Override {
            key: key.to_string(),
            text: value.to_string(),
            origin: Origin::Builtin(what.to_string()),
        }
    }

    /// The value.
    pub fn value(&self) -> Result<toml::Value, String> {
        parse_value(&self.text)
    }

    /// The override as the user gave it: `--set k=v`, `set."k" (x.toml:7)`, `set k=v (demo)`.
    pub fn describe(&self) -> String {
        match &self.origin {
            Origin::Flag => format!("--set {}={}", self.key, self.text),
            Origin::File { path, line } => format!(
                "set.{} = {} ({}:{line})",
                quoted_key(&self.key),
                self.text,
                path.display()
            ),
            Origin::Builtin(what) => format!("set {}={} ({what})", self.key, self.text),
        }
    }

    /// Whether this override sets a key of the table that holds `key` (or under it).
    pub fn touches_table_of(&self, key: &str) -> bool {
        let table = match key.rfind('.') {
            Some(i) => &key[..i],
            None => return false,
        };
        self.key == table
            || self
                .key
                .strip_prefix(table)
                .is_some_and(|r| r.starts_with('.'))
    }

    /// The error `message` about `key` (a key at or under this override's key), attributed
    /// to this override.
    pub fn error(&self, key: &str, message: &str) -> Error {
        let detail = if key.is_empty() || key == self.key {
            message.to_string()
        } else {
            format!("{key}: {message}")
        };
        match &self.origin {
            Origin::Flag => Error::Override {
                origin: format!("--set {}={}", self.key, self.text),
                message: detail,
            },
            Origin::File { path, line } => Error::Config {
                file: path.clone(),
                line: *line,
                key: format!("set.{}", quoted_key(&self.key)),
                message: detail,
            },
            Origin::Builtin(what) => Error::Override {
                origin: format!("{what}: set {}={}", self.key, self.text),
                message: detail,
            },
        }
    }
}

/// The TOML text of a `--set` value: as typed when it is a TOML value (`1.5`, `true`,
/// `{ a = 1 }`, `"relay"`), quoted when it is a bare word that is not one (`ideal` →
/// `"ideal"`), else the TOML error.
pub fn flag_value(text: &str) -> Result<String, String> {
    match parse_value(text) {
        Ok(_) => Ok(text.to_string()),
        Err(_) if is_bare_word(text) => Ok(format!("\"{text}\"")),
        Err(m) => Err(m),
    }
}

/// Letters, digits, `_`, `-` and `.` only (nothing a TOML string would need escaped).
fn is_bare_word(text: &str) -> bool {
    !text.is_empty()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

/// A `[set]` key as written in a scenario: bare when it is one TOML bare key, else quoted.
fn quoted_key(key: &str) -> String {
    if !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        key.to_string()
    } else {
        format!("\"{}\"", key.replace('\\', "\\\\").replace('"', "\\\""))
    }
}

/// One part of a dotted key: a name and an optional array index.
fn parts(key: &str) -> Result<Vec<(&str, Option<usize>)>, String> {
    if key.is_empty() {
        return Err("empty key".into());
    }
    key.split('.')
        .map(|part| {
            let (name, index) = match part.find('[') {
                Some(open) if part.ends_with(']') => {
                    let idx: usize = part[open + 1..part.len() - 1]
                        .parse()
                        .map_err(|_| format!("`{part}`: bad index"))?;
                    (&part[..open], Some(idx))
                }
                _ => (part, None),
            };
            if name.is_empty() || name.contains(['[', ']', '"', '\'', ' ', '=']) {
                return Err(format!("`{part}` is not a key"));
            }
            Ok((name, index))
        })
        .collect()
}

/// Checks the form of a dotted key (`a.b[1].c`).
pub fn check_key(key: &str) -> Result<(), String> {
    parts(key).map(|_| ())
}

fn basic_key(name: &str) -> String {
    format!("\"{}\"", name.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Parses `"k0"."k1"… = text` (every name of the key, indices left out) with every span
/// shifted by `base` bytes, and returns the entry of `names[from]` (its key, with its span,
/// and its item). Key part j therefore always lies at the same virtual offset, whichever
/// part the document lacked first (see [`Override::part_at`]).
fn parse_at(base: usize, names: &[&str], from: usize, text: &str) -> Result<(Key, Item), String> {
    let dotted: Vec<String> = names.iter().map(|k| basic_key(k)).collect();
    let doc = format!("{}{} = {text}\n", " ".repeat(base), dotted.join("."));
    let mut table = toml_edit::ImDocument::parse(doc)
        .map_err(|e| format!("`{text}` is not a TOML value: {}", e.message().trim()))?
        .into_table();
    for name in &names[..from] {
        table = match table.remove(name) {
            Some(Item::Table(t)) => t,
            _ => return Err(format!("`{text}` is not a TOML value")),
        };
    }
    let key = table.key(names[from]).cloned();
    match (key, table.remove(names[from])) {
        (Some(key), Some(item)) => Ok((key, item)),
        _ => Err(format!("`{text}` is not a TOML value")),
    }
}

impl Override {
    /// The index of the key part at `offset` bytes into this override's virtual range (the
    /// layout of [`parse_at`]); the last part for an offset in the value.
    pub fn part_at(&self, offset: usize) -> usize {
        let Ok(parts) = parts(&self.key) else {
            return 0;
        };
        let mut end = 0;
        for (j, (name, _)) in parts.iter().enumerate() {
            end += basic_key(name).len() + 1;
            if offset < end {
                return j;
            }
        }
        parts.len().saturating_sub(1)
    }

    /// The key up to and including part `j` (`bearing[1].gap` → `bearing[1]` for j = 0).
    pub fn key_prefix(&self, j: usize) -> String {
        self.key
            .split('.')
            .take(j + 1)
            .collect::<Vec<_>>()
            .join(".")
    }
}

/// Applies `ov` to the document `root`; the override's value gets spans from `base` on.
/// Missing tables are created; array elements must exist. Returns a message on a bad path.
pub fn apply(root: &mut Table, ov: &Override, base: usize) -> Result<(), String> {
    let parts = parts(&ov.key)?;
    let mut table: &mut dyn TableLike = root;
    for (i, (name, index)) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        match index {
            None if last || !table.has(name) => {
                // Everything from here down comes from the override's own text.
                let names: Vec<&str> = parts.iter().map(|p| p.0).collect();
                if parts[i..].iter().any(|p| p.1.is_some()) {
                    return Err(format!(
                        "`{name}` in `{}`: the rig has no such table",
                        ov.key
                    ));
                }
                let (key, item) = parse_at(base, &names, i, &ov.text)?;
                table.put(&key, item);
                return Ok(());
            }
            None => {
                table = table
                    .child(name)
                    .ok_or_else(|| format!("`{name}` in `{}` is not a table", ov.key))?;
            }
            Some(idx) => {
                let len = table
                    .array_len(name)
                    .ok_or_else(|| format!("`{name}` in `{}` is not an array of tables", ov.key))?;
                if *idx >= len {
                    return Err(format!("`{name}[{idx}]`: the rig has {len}"));
                }
                if last {
                    return Err(format!(
                        "`{name}[{idx}]`: set its keys (`{name}[{idx}].KEY`), not the element"
                    ));
                }
                table = table
                    .element(name, *idx)
                    .ok_or_else(|| format!("`{name}[{idx}]` is not a table"))?;
            }
        }
    }
    Err(format!("empty key `{}`", ov.key))
}

/// What `apply` needs of a standard or inline table.
trait TableLike {
    fn has(&self, name: &str) -> bool;
    fn put(&mut self, key: &Key, item: Item);
    fn child(&mut self, name: &str) -> Option<&mut dyn TableLike>;
    fn array_len(&self, name: &str) -> Option<usize>;
    fn element(&mut self, name: &str, index: usize) -> Option<&mut dyn TableLike>;
}

fn child_of(item: &mut Item) -> Option<&mut dyn TableLike> {
    match item {
        Item::Table(t) => Some(t),
        Item::Value(toml_edit::Value::InlineTable(t)) => Some(t),
        _ => None,
    }
}

fn array_len_of(item: Option<&Item>) -> Option<usize> {
    match item? {
        Item::ArrayOfTables(a) => Some(a.len()),
        Item::Value(toml_edit::Value::Array(a)) if a.iter().all(|v| v.is_inline_table()) => {
            Some(a.len())
        }
        _ => None,
    }
}

fn element_of(item: &mut Item, index: usize) -> Option<&mut dyn TableLike> {
    match item {
        Item::ArrayOfTables(a) => a.get_mut(index).map(|t| t as &mut dyn TableLike),
        Item::Value(toml_edit::Value::Array(a)) => match a.get_mut(index)? {
            toml_edit::Value::InlineTable(t) => Some(t),
            _ => None,
        },
        _ => None,
    }
}

impl TableLike for Table {
    fn has(&self, name: &str) -> bool {
        self.contains_key(name)
    }
    fn put(&mut self, key: &Key, item: Item) {
        self.insert_formatted(key, item);
    }
    fn child(&mut self, name: &str) -> Option<&mut dyn TableLike> {
        child_of(self.get_mut(name)?)
    }
    fn array_len(&self, name: &str) -> Option<usize> {
        array_len_of(self.get(name))
    }
    fn element(&mut self, name: &str, index: usize) -> Option<&mut dyn TableLike> {
        element_of(self.get_mut(name)?, index)
    }
}

impl TableLike for toml_edit::InlineTable {
    fn has(&self, name: &str) -> bool {
        self.contains_key(name)
    }
    fn put(&mut self, key: &Key, item: Item) {
        let value = match item.into_value() {
            Ok(v) => v,
            // A dotted table becomes an inline one inside an inline table.
            Err(other) => match other {
                Item::Table(t) => toml_edit::Value::InlineTable(t.into_inline_table()),
                _ => return,
            },
        };
        self.insert_formatted(key, value);
    }
    fn child(&mut self, name: &str) -> Option<&mut dyn TableLike> {
        match self.get_mut(name)? {
            toml_edit::Value::InlineTable(t) => Some(t),
            _ => None,
        }
    }
    fn array_len(&self, name: &str) -> Option<usize> {
        match self.get(name)? {
            toml_edit::Value::Array(a) if a.iter().all(|v| v.is_inline_table()) => Some(a.len()),
            _ => None,
        }
    }
    fn element(&mut self, name: &str, index: usize) -> Option<&mut dyn TableLike> {
        match self.get_mut(name)? {
            toml_edit::Value::Array(a) => match a.get_mut(index)? {
                toml_edit::Value::InlineTable(t) => Some(t),
                _ => None,
            },
            _ => None,
        }
    }
}

/// Parses the text of one override value as TOML (`0.1`, `"relay"`, `[0.05, 0.1]`, `true`).
pub fn parse_value(text: &str) -> Result<toml::Value, String> {
    let doc: toml::Table = toml::from_str(&format!("v = {text}")).map_err(|e| {
        // toml's message can span lines ("invalid string\nexpected `\"`, `'`").
        let m: Vec<&str> = e
            .message()
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        format!("`{text}` is not a TOML value: {}", m.join("; "))
    })?;
    doc.get("v").cloned().ok_or_else(|| "no value".to_string())
}

/// A value as a person reads it in a table: a TOML string without its quotes (`"ideal"` →
/// `ideal`), anything else as typed (`0.10` stays `0.10`).
pub fn plain(text: &str) -> String {
    match parse_value(text) {
        Ok(toml::Value::String(s)) => s,
        _ => text.to_string(),
    }
}

/// Parses `KEY=VALUE` overrides (`--set` flags).
pub fn parse_sets(sets: &[String]) -> Result<Vec<Override>, Error> {
    sets.iter()
        .map(|s| {
            let (k, v) = s
                .split_once('=')
                .ok_or_else(|| Error::Usage(format!("--set `{s}`: expected KEY=VALUE")))?;
            Override::flag(k, v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(text: &str) -> Table {
        toml_edit::ImDocument::parse(text.to_string())
            .unwrap()
            .into_table()
    }

    fn flag(key: &str, text: &str) -> Override {
        Override::flag(key, text).unwrap()
    }

    #[test]
    fn sets_nested_and_indexed_keys() {
        let mut d = doc("[a]\nb = 1\n[[c]]\nd = 2\n[[c]]\nd = 3\n");
        let base = 100;
        apply(&mut d, &flag("a.b", "5"), base).unwrap();
        apply(&mut d, &flag("c[1].d", "0.5"), base).unwrap();
        apply(&mut d, &flag("e.f", "true"), base).unwrap();
        assert_eq!(d["a"]["b"].as_integer(), Some(5));
        assert_eq!(
            d["c"].as_array_of_tables().unwrap().get(1).unwrap()["d"].as_float(),
            Some(0.5)
        );
        assert_eq!(d["e"]["f"].as_bool(), Some(true));
        // The override's value and key carry spans at the virtual offset.
        assert!(d["a"]["b"].span().unwrap().start >= base);
        assert!(
            d["a"]
                .as_table()
                .unwrap()
                .key("b")
                .unwrap()
                .span()
                .unwrap()
                .start
                >= base
        );
        assert!(apply(&mut d, &flag("c[7].d", "1"), base).is_err());
        assert!(apply(&mut d, &flag("a.b.c", "1"), base).is_err());
        assert!(apply(&mut d, &flag("c[0]", "1"), base).is_err());
    }

    #[test]
    fn a_table_value_replaces_the_table() {
        let mut d = doc("[inner_damping]\nlog_decrement = 0.05\n");
        apply(
            &mut d,
            &flag("inner_damping", "{ chi = 0.02, alpha = 1.5 }"),
            50,
        )
        .unwrap();
        let t = d["inner_damping"].as_inline_table().unwrap();
        assert!(t.get("log_decrement").is_none());
        assert_eq!(t.get("alpha").and_then(|v| v.as_float()), Some(1.5));
    }

    #[test]
    fn parses_values_and_keys() {
        assert_eq!(parse_value("0.1").unwrap().as_float(), Some(0.1));
        assert_eq!(parse_value("\"relay\"").unwrap().as_str(), Some("relay"));
        assert!(parse_value("[0.05, 0.1]").unwrap().is_array());
        assert!(parse_value("= 3").is_err());
        assert!(check_key("a..b").is_err());
        assert!(check_key("a[x].b").is_err());
        assert!(check_key("bearing[1].gap").is_ok());
        assert!(Override::flag("a", "nan").is_ok());
        assert!(Override::flag("a", "1 2").is_err());
    }

    /// `--set amplifier.type=ideal` was refused as "not a TOML value": a bare word is taken
    /// as a string, and TOML values keep their type.
    #[test]
    fn a_bare_word_flag_is_a_string_and_toml_values_keep_their_type() {
        let sets: Vec<String> = [
            "amplifier.type=ideal",
            "x=1.5",
            "x=true",
            "x={a=1}",
            "x=v1.2-rc_3",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let values: Vec<toml::Value> = parse_sets(&sets)
            .unwrap()
            .iter()
            .map(|o| o.value().unwrap())
            .collect();
        assert_eq!(values[0].as_str(), Some("ideal"));
        assert_eq!(values[1].as_float(), Some(1.5));
        assert_eq!(values[2].as_bool(), Some(true));
        assert_eq!(values[3].as_table().unwrap()["a"].as_integer(), Some(1));
        assert_eq!(values[4].as_str(), Some("v1.2-rc_3"));
        let mut d = doc("[amplifier]\ntype = \"relay\"\n");
        apply(&mut d, &flag("amplifier.type", "ideal"), 40).unwrap();
        assert_eq!(d["amplifier"]["type"].as_str(), Some("ideal"));
        for junk in ["a b", "ideal!", "\"open", "[1,"] {
            let e = Override::flag("x", junk).unwrap_err().to_string();
            assert!(e.contains("is not a TOML value"), "{junk}: {e}");
        }
    }

    #[test]
    fn errors_name_the_override() {
        let e = flag("inner_damping.log_decrament", "0.1").error(
            "inner_damping.log_decrament",
            "unknown field `log_decrament`",
        );
        assert_eq!(
            e.to_string(),
            "--set inner_damping.log_decrament=0.1: unknown field `log_decrament`"
        );
        let ov = Override {
            key: "inner_damping.chi".into(),
            text: "0.1".into(),
            origin: Origin::File {
                path: "hil/scenarios/x.toml".into(),
                line: 7,
            },
        };
        assert_eq!(
            ov.error("inner_damping", "chi and alpha go together").to_string(),
            "hil/scenarios/x.toml:7: set.\"inner_damping.chi\": inner_damping: chi and alpha go together"
        );
    }
}
