//! Fuzzing of the file readers with proptest: the DBC reader (mutated shipped DBC text and
//! random text), the rig reader (mutated `hil/rsm.toml`: deleted, duplicated and swapped
//! lines, swapped numbers, huge, tiny, NaN and infinite values, random bytes) and the
//! scenario reader. Each case must end — in an error of one line or in a valid result —
//! without a panic, within a few seconds, and without unbounded memory (a rig that loads
//! is built into a modal model and a plant only while its mesh is small, so every case is
//! bounded in time by construction).
//!
//! Cases: 400 DBC, 200 random DBC texts, 300 rigs, 300 scenarios (7–11 s in a debug
//! build on a 2-core machine); `PROPTEST_CASES` overrides the counts for a longer run.

use std::path::Path;
use std::time::{Duration, Instant};

use amb_can::Database;
use amb_core::plant::Plant;
use amb_core::rotor::ModalModel;
use amb_rig::config::{Rig, Source};
use amb_rig::scenario::Scenario;
use proptest::prelude::*;

/// Longest a single case may take: far above the normal milliseconds, so a case that nears
/// it is a hang in the making.
const CASE_LIMIT: Duration = Duration::from_secs(5);

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap()
}

fn cases(default: u32) -> ProptestConfig {
    let n = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default);
    ProptestConfig::with_cases(n)
}

/// Values that probe the edges of every range and of the parsers.
const NASTY: &[&str] = &[
    "0",
    "-0.0",
    "-1",
    "1e308",
    "-1e308",
    "1e-308",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "2147483648",
    "65535",
    "1e30",
    "0.5",
    "3",
    "\"x\"",
    "[]",
    "[1, 2, 3]",
    "{}",
    "true",
];

/// One edit of a text.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize, usize),
    SwapLines(usize, usize),
    /// Replace the n-th number with a value of `NASTY` (or a random float).
    Number(usize, Result<usize, f64>),
    SwapNumbers(usize, usize),
    Truncate(usize),
    Insert(usize, String),
    Byte(usize, u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let nasty = prop_oneof![
        (0..NASTY.len()).prop_map(Ok),
        any::<f64>().prop_map(Err),
        (-1e6f64..1e6).prop_map(Err),
    ];
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::DuplicateLine(a, b)),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        (any::<usize>(), nasty).prop_map(|(i, v)| Mutation::Number(i, v)),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapNumbers(a, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), "[ -~\n]{0,12}").prop_map(|(p, s)| Mutation::Insert(p, s)),
        (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Mutation::Byte(p, b)),
    ]
}

/// Byte ranges of the numbers in `text` (a digit, or a sign before one, then digits, `.`,
/// `_`, `e`, `E`, signs after an exponent).
fn numbers(text: &str) -> Vec<std::ops::Range<usize>> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !after_word {
            let start = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit()
                    || matches!(b[i], b'.' | b'_' | b'e' | b'E')
                    || (matches!(b[i], b'+' | b'-') && matches!(b[i - 1], b'e' | b'E')))
            {
                i += 1;
            }
            out.push(start..i);
        } else {
            i += 1;
        }
    }
    out
}

fn char_boundary(text: &str, at: usize) -> usize {
    let mut p = at % (text.len() + 1);
    while !text.is_char_boundary(p) {
        p -= 1;
    }
    p
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
    let n = lines.len().max(1);
    match m {
        Mutation::DeleteLine(i) if !lines.is_empty() => {
            lines.remove(i % n);
            lines.concat()
        }
        Mutation::DuplicateLine(i, to) if !lines.is_empty() => {
            let l = lines[i % n];
            lines.insert(to % n, l);
            lines.concat()
        }
        Mutation::SwapLines(a, b) if !lines.is_empty() => {
            lines.swap(a % n, b % n);
            lines.concat()
        }
        Mutation::Number(i, v) => {
            let nums = numbers(text);
            if nums.is_empty() {
                return text.to_string();
            }
            let r = nums[i % nums.len()].clone();
            let value = match v {
                Ok(k) => NASTY[*k].to_string(),
                Err(x) => format!("{x:e}"),
            };
            format!("{}{value}{}", &text[..r.start], &text[r.end..])
        }
        Mutation::SwapNumbers(a, b) => {
            let nums = numbers(text);
            if nums.len() < 2 {
                return text.to_string();
            }
            let (mut x, mut y) = (nums[a % nums.len()].clone(), nums[b % nums.len()].clone());
            if x.start > y.start {
                std::mem::swap(&mut x, &mut y);
            }
            if x == y {
                return text.to_string();
            }
            format!(
                "{}{}{}{}{}",
                &text[..x.start],
                &text[y.clone()],
                &text[x.end..y.start],
                &text[x],
                &text[y.end..]
            )
        }
        Mutation::Truncate(at) => text[..char_boundary(text, *at)].to_string(),
        Mutation::Insert(at, s) => {
            let p = char_boundary(text, *at);
            format!("{}{s}{}", &text[..p], &text[p..])
        }
        Mutation::Byte(at, byte) => {
            let p = char_boundary(text, *at);
            let mut out = text[..p].to_string();
            out.push(char::from(*byte));
            let rest = &text[p..];
            let skip = rest.chars().next().map_or(0, char::len_utf8);
            out.push_str(&rest[skip..]);
            out
        }
        _ => text.to_string(),
    }
}

fn mutated(text: &str, ms: &[Mutation]) -> String {
    ms.iter().fold(text.to_string(), |t, m| apply(&t, m))
}

fn one_line(e: &impl std::fmt::Display) {
    let s = e.to_string();
    assert!(!s.contains('\n'), "error of more than one line: {s:?}");
    assert!(!s.is_empty());
}

/// A rig that loaded: its plant configuration, and — while the mesh is small — its modal
/// model and plant, each an error of one line or a value.
fn exercise(rig: &Rig) {
    if let Err(e) = rig.plant_config() {
        one_line(&e);
        return;
    }
    let elements: usize = rig.rotor.segments.iter().map(|s| s.elements).sum();
    if elements > 80 || rig.modes > 16 {
        return;
    }
    match ModalModel::build(&rig.rotor, rig.modes) {
        Ok(model) => {
            if let Err(e) = Plant::new(&model, &rig.plant_config().unwrap()) {
                one_line(&e);
            }
        }
        Err(e) => one_line(&e),
    }
}

proptest! {
    #![proptest_config(cases(400))]

    /// The shipped DBC files with a few edits: an error of one line or a database.
    #[test]
    fn dbc_reader_survives_mutated_dbc_files(
        which in 0..3usize,
        ms in prop::collection::vec(mutation(), 1..6),
    ) {
        let base = ["dbc/amb-hil-fd.dbc", "dbc/amb-hil.dbc", "tests/data/cantools_vectors.dbc"];
        let text = mutated(&read(base[which]), &ms);
        let start = Instant::now();
        if let Err(e) = Database::parse(&text, Path::new("fuzz.dbc")) {
            one_line(&e);
        }
        prop_assert!(start.elapsed() < CASE_LIMIT);
    }
}

proptest! {
    #![proptest_config(cases(200))]

    /// Random text, and DBC-looking lines of random fields.
    #[test]
    fn dbc_reader_survives_random_text(
        text in "[ -~\n\t]{0,400}",
        id in any::<u64>(), size in any::<u16>(), start in any::<u16>(), len in any::<u16>(),
        order in 0..2u8, mux in prop_oneof![Just(""), Just("M"), Just("m0"), Just("m1"), Just("m3M")],
    ) {
        if let Err(e) = Database::parse(&text, Path::new("r.dbc")) {
            one_line(&e);
        }
        let dbc = format!(
            "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: A B\n\nBO_ {id} M: {size} A\n \
             SG_ S {mux} : {start}|{len}@{order}+ (1,0) [0|0] \"\" B\n \
             SG_ T : 0|8@1- (1,0) [0|0] \"\" B\n"
        );
        if let Err(e) = Database::parse(&dbc, Path::new("f.dbc")) {
            one_line(&e);
        }
    }
}

proptest! {
    #![proptest_config(cases(300))]

    /// `hil/rsm.toml` with a few edits: one error of one line naming the file (or an
    /// override), or a rig whose plant and model build or fail in one line.
    #[test]
    fn rig_reader_survives_mutated_rigs(ms in prop::collection::vec(mutation(), 1..5)) {
        let text = mutated(&read("hil/rsm.toml"), &ms);
        // In hil/, so that the rig's `../dbc/…` resolves.
        let src = Source::inline(&root().join("hil/fuzz.toml").to_string_lossy(), &text);
        let start = Instant::now();
        match Rig::from_source(&src) {
            Ok(rig) => exercise(&rig),
            Err(e) => {
                one_line(&e);
                prop_assert!(e.exit_code() == 2, "not a configuration error: {e}");
            }
        }
        prop_assert!(start.elapsed() < CASE_LIMIT, "took {:?}", start.elapsed());
    }

    /// Scenario files with a few edits, then (if valid) applied to the RSM rig.
    #[test]
    fn scenario_reader_survives_mutated_scenarios(
        which in 0..3usize,
        ms in prop::collection::vec(mutation(), 1..5),
    ) {
        let base = [
            "hil/scenarios/runup-0.1hz.toml",
            "hil/scenarios/free-decay-mode3.toml",
            "hil/scenarios/constant-10hz.toml",
        ];
        let text = mutated(&read(base[which]), &ms);
        let src = Source::inline("s.toml", &text);
        let start = Instant::now();
        match Scenario::from_source(&src) {
            Ok(s) => {
                match amb_rig::config::load_rig(&root().join("hil/rsm.toml"), &s.overrides) {
                    Ok(rig) => {
                        if let Err(e) = s.check_memory(rig.loop_rate_hz) {
                            one_line(&e);
                        }
                    }
                    Err(e) => one_line(&e),
                }
            }
            Err(e) => one_line(&e),
        }
        prop_assert!(start.elapsed() < CASE_LIMIT);
    }
}

/// The mutation helpers do what they say (so the fuzzers above explore what they claim).
#[test]
fn mutations_edit_the_text() {
    let t = "a = 1.5e3\nb = -2\n[c]\nd = 7\n";
    assert_eq!(
        numbers(t).into_iter().map(|r| &t[r]).collect::<Vec<_>>(),
        ["1.5e3", "-2", "7"]
    );
    assert_eq!(
        apply(t, &Mutation::Number(1, Ok(6))),
        "a = 1.5e3\nb = nan\n[c]\nd = 7\n"
    );
    assert_eq!(
        apply(t, &Mutation::SwapNumbers(0, 2)),
        "a = 7\nb = -2\n[c]\nd = 1.5e3\n"
    );
    assert_eq!(
        apply(t, &Mutation::DeleteLine(2)),
        "a = 1.5e3\nb = -2\nd = 7\n"
    );
    assert_eq!(
        apply(t, &Mutation::DuplicateLine(0, 3)),
        "a = 1.5e3\nb = -2\n[c]\na = 1.5e3\nd = 7\n"
    );
    assert_eq!(apply(t, &Mutation::Truncate(3)), "a =");
}
