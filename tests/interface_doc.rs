//! The interface control document `docs/interface.md` against the shipped databases
//! (`dbc/amb-hil-fd.dbc`, `dbc/amb-hil.dbc`): every message has a section whose heading names
//! it with its id and length, every signal a row in that section whose bit position, length,
//! value type, scale and unit are the DBC's, every value table (`VAL_`) entry is in the
//! signal's row, and the DBC says the cycle in `GenMsgCycleTime` (0 or none: every period,
//! else the document's 10 ms). A signal added to a DBC and not documented fails here.

use std::path::{Path, PathBuf};

use amb_can::dbc::{Database, Message, Signal, ValueType};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn doc() -> String {
    std::fs::read_to_string(repo("docs/interface.md")).expect("docs/interface.md")
}

/// The lines of the `###` section whose heading names `message` in backticks.
fn section<'a>(doc: &'a str, message: &str) -> (&'a str, Vec<&'a str>) {
    let tick = format!("`{message}`");
    let lines: Vec<&str> = doc.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.starts_with("### ") && l.contains(&tick))
        .unwrap_or_else(|| panic!("docs/interface.md: no `### ` section names {tick}"));
    let end = lines[start + 1..]
        .iter()
        .position(|l| l.starts_with('#'))
        .map_or(lines.len(), |k| start + 1 + k);
    (lines[start], lines[start + 1..end].to_vec())
}

/// The cells of the table row of `signal` (first cell `` `signal` ``).
fn row(lines: &[&str], signal: &str) -> Vec<String> {
    let first = format!("`{signal}`");
    let l = lines
        .iter()
        .find(|l| l.starts_with('|') && l.split('|').nth(1).map(str::trim) == Some(&first))
        .unwrap_or_else(|| panic!("no table row for {first}"));
    // `\|` inside a cell is the DBC's `start|length`, not a column separator.
    let l = l.replace("\\|", "\u{1}");
    l.split('|')
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .map(|c| c.replace('\u{1}', "|"))
        .collect()
}

fn check_signal(m: &Message, s: &Signal, cells: &[String]) {
    let what = format!("{}.{}", m.name, s.name);
    let k = cells
        .iter()
        .position(|c| c.split_whitespace().next().is_some_and(|b| b.contains('|')))
        .unwrap_or_else(|| panic!("{what}: no `start|length` cell in {cells:?}"));
    let mut bits = cells[k].split_whitespace();
    assert_eq!(
        bits.next().unwrap(),
        format!("{}|{}", s.start_bit, s.length),
        "{what}: bit position"
    );
    let kind = bits.next();
    let want = match s.value_type {
        ValueType::Unsigned => None,
        ValueType::Signed => Some("signed"),
        ValueType::Float32 => Some("float32"),
        ValueType::Float64 => Some("float64"),
    };
    assert_eq!(kind, want, "{what}: value type");
    let factor: f64 = cells[k + 1]
        .parse()
        .unwrap_or_else(|_| panic!("{what}: scale {:?}", cells[k + 1]));
    assert_eq!(factor, s.factor, "{what}: scale");
    assert_eq!(s.offset, 0.0, "{what}: the document has no offset column");
    // An empty unit leaves the meaning in the unit's column position.
    let unit = if s.unit.is_empty() {
        ""
    } else {
        cells[k + 2].as_str()
    };
    assert_eq!(unit, s.unit, "{what}: unit");
}

/// One `VAL_ <id> <signal> <v> "<label>" … ;` line of a DBC.
struct ValueTable {
    id: u32,
    signal: String,
    entries: Vec<(i64, String)>,
}

/// The value tables of a DBC text.
fn value_tables(text: &str) -> Vec<ValueTable> {
    text.lines()
        .filter_map(|l| l.strip_prefix("VAL_ "))
        .map(|l| {
            let mut it = l.splitn(3, ' ');
            let id: u32 = it.next().unwrap().parse().unwrap();
            let sig = it.next().unwrap().to_owned();
            let rest = it.next().unwrap();
            let parts: Vec<&str> = rest.split('"').collect();
            let entries = parts
                .chunks(2)
                .filter(|c| c.len() == 2)
                .map(|c| (c[0].trim().parse().unwrap(), c[1].to_owned()))
                .collect();
            ValueTable {
                id,
                signal: sig,
                entries,
            }
        })
        .collect()
}

/// Every message of both databases has its section (heading: name, id, length) and every
/// signal its row with the DBC's layout; every value-table entry `v "label"` reads `v label`
/// in the signal's row.
#[test]
fn every_message_and_signal_of_the_shipped_dbcs_is_documented() {
    let doc = doc();
    for name in ["amb-hil-fd.dbc", "amb-hil.dbc"] {
        let path = repo("dbc").join(name);
        let db = Database::from_file(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let tables = value_tables(&text);
        assert!(!db.messages.is_empty());
        for m in &db.messages {
            let (heading, lines) = section(&doc, &m.name);
            let id = format!("0x{:X}", m.id);
            assert!(heading.contains(&id), "{name}: {heading:?} lacks {id}");
            let size = format!("{} bytes", m.size_bytes);
            assert!(heading.contains(&size), "{name}: {heading:?} lacks {size}");
            for s in &m.signals {
                let cells = row(&lines, &s.name);
                check_signal(m, s, &cells);
                for t in tables.iter().filter(|t| t.id == m.id && t.signal == s.name) {
                    let text = cells.join(" | ");
                    for (v, label) in &t.entries {
                        assert!(
                            text.contains(&format!("{v} {label}")),
                            "{name}: {}.{}: value {v} {label:?} not in {text:?}",
                            m.name,
                            s.name
                        );
                    }
                }
            }
        }
    }
}

/// The cycle of every message is in the DBC: loop messages (those the document says go
/// every period) have no `GenMsgCycleTime` or 0, the others 10 ms, as the document says; the
/// heading of every message's section says which.
#[test]
fn the_dbc_cycle_times_are_the_documents() {
    let doc = doc();
    for name in ["amb-hil-fd.dbc", "amb-hil.dbc"] {
        let db = Database::from_file(repo("dbc").join(name)).unwrap();
        for m in &db.messages {
            let (heading, _) = section(&doc, &m.name);
            let every_period = heading.contains("every period");
            let ten = heading.contains("10 ms");
            assert!(every_period != ten, "{name}: {heading:?}: one cycle");
            if every_period {
                assert!(
                    m.cycle_time_ms.is_none_or(|c| c == 0),
                    "{name}: {} is a loop message: {:?}",
                    m.name,
                    m.cycle_time_ms
                );
            } else {
                assert_eq!(m.cycle_time_ms, Some(10), "{name}: {}", m.name);
            }
        }
    }
}

/// The document's CRC is the codec's: CRC-8 SAE J1850 with the check value it states
/// (0x4B for "123456789"), and the value it names is in the text.
#[test]
fn the_documented_crc_check_value_is_the_codecs() {
    let doc = doc();
    assert!(doc.contains("`\"123456789\"`: 0x4B"), "the check value");
    assert_eq!(amb_can::crc::crc8_j1850(b"123456789"), 0x4B);
}
