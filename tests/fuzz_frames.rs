//! Fuzzing of what arrives from a bus or a log with proptest: `MessagePlan::decode` of every
//! message of the shipped databases and of the cantools vectors on random payloads of random
//! lengths, and the candump line parser and reader on random and mutated lines. No panic;
//! a short frame is an ordinary `Err`, never a read past the payload; a long payload decodes
//! like its first `len` bytes; the reader holds at most one line's worth of memory.
//!
//! Cases: 10000 frames, 10000 random lines, 2000 mutated lines, 200 random logs (about 2 s in a
//! debug build; under 1 s); `PROPTEST_CASES` overrides the counts.

use std::io::BufReader;
use std::path::Path;

use amb_can::candump::{parse_line, write_line, Reader};
use amb_can::{Database, Frame, MessagePlan};
use proptest::prelude::*;

/// Every message plan of the three databases, compiled once.
fn plans() -> &'static [MessagePlan] {
    static PLANS: std::sync::OnceLock<Vec<MessagePlan>> = std::sync::OnceLock::new();
    PLANS.get_or_init(compile_all)
}

fn compile_all() -> Vec<MessagePlan> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for f in [
        "dbc/amb-hil-fd.dbc",
        "dbc/amb-hil.dbc",
        "tests/data/cantools_vectors.dbc",
    ] {
        let db = Database::from_file(root.join(f)).unwrap();
        for m in &db.messages {
            out.push(MessagePlan::compile(m).unwrap());
        }
    }
    out
}

fn cases(default: u32) -> ProptestConfig {
    let n = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default);
    ProptestConfig::with_cases(n)
}

proptest! {
    #![proptest_config(cases(10000))]

    /// Any payload of any length (0 … 80 bytes) into any plan: `Err` when shorter than the
    /// message, else values that depend only on the message's bytes.
    #[test]
    fn decode_takes_any_payload(
        which in any::<prop::sample::Index>(),
        data in prop::collection::vec(any::<u8>(), 0..80),
        tail in prop::collection::vec(any::<u8>(), 0..16),
    ) {
        let plans = plans();
        let plan = &plans[which.index(plans.len())];
        let mut out = vec![0.0; plan.len_signals()];
        match plan.decode(&data, &mut out) {
            Err(_) => prop_assert!(data.len() < plan.len),
            Ok(_) => {
                prop_assert!(data.len() >= plan.len);
                // Extra bytes after the message change nothing.
                let mut longer = data[..plan.len].to_vec();
                longer.extend_from_slice(&tail);
                let mut again = vec![0.0; plan.len_signals()];
                plan.decode(&longer, &mut again).unwrap();
                for (a, b) in out.iter().zip(&again) {
                    prop_assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
                }
            }
        }
        // Too small an output buffer is an error too, not a panic.
        if plan.len_signals() > 0 {
            let mut small = vec![0.0; plan.len_signals() - 1];
            prop_assert!(plan.decode(&data, &mut small).is_err());
        }
    }

    /// Random printable lines.
    #[test]
    fn candump_parser_takes_random_lines(line in "[ -~]{0,200}") {
        let _ = parse_line(&line);
    }
}

/// Edits of a valid candump line: a character replaced, inserted or removed.
fn edit(line: &str, at: usize, c: char, kind: u8) -> String {
    let mut chars: Vec<char> = line.chars().collect();
    let i = at % (chars.len() + 1);
    match kind % 3 {
        0 if i < chars.len() => chars[i] = c,
        1 => chars.insert(i, c),
        _ if i < chars.len() => {
            chars.remove(i);
        }
        _ => {}
    }
    chars.into_iter().collect()
}

proptest! {
    #![proptest_config(cases(2000))]

    /// Written lines parse back to the same frame; edited ones parse or are refused, and a
    /// frame that parses is a valid frame (length within its kind, id within its width).
    #[test]
    fn candump_parser_takes_edited_lines(
        id in any::<u32>(), extended in any::<bool>(), fd in any::<bool>(), brs in any::<bool>(),
        data in prop::collection::vec(any::<u8>(), 0..64),
        ts in any::<u64>(),
        edits in prop::collection::vec((any::<usize>(), any::<char>(), any::<u8>()), 0..4),
    ) {
        let id = if extended { id & 0x1FFF_FFFF } else { id & 0x7FF };
        let frame = if fd {
            let n = [0, 1, 8, 12, 16, 20, 24, 32, 48, 64]
                .into_iter()
                .rfind(|&n| n <= data.len())
                .unwrap_or(0);
            Frame::fd(id, extended, brs, &data[..n])
        } else {
            Frame::classic(id, extended, &data[..data.len().min(8)])
        };
        let frame = frame.unwrap();
        let mut line = String::new();
        write_line(&mut line, ts % 10_000_000_000_000_000, "vcan0", &frame).unwrap();
        let parsed = parse_line(&line).unwrap();
        prop_assert_eq!(parsed.frame, frame);
        let edited = edits.iter().fold(line, |l, (at, c, k)| edit(&l, *at, *c, *k));
        if let Ok(p) = parse_line(&edited) {
            let f = p.frame;
            let (max_len, max_id) = if f.fd { (64, 0) } else { (8, 0) };
            let max_id = max_id + if f.extended { 0x1FFF_FFFF } else { 0x7FF };
            prop_assert!(usize::from(f.len) <= max_len, "{:?}", f);
            prop_assert!(f.id <= max_id, "{:?}", f);
        }
    }
}

proptest! {
    #![proptest_config(cases(200))]

    /// A log of random bytes (invalid UTF-8 included): every line is a frame, a parse error
    /// or an I/O error — and the reader ends.
    #[test]
    fn candump_reader_takes_random_logs(bytes in prop::collection::vec(any::<u8>(), 0..4000)) {
        let mut r = Reader::new(BufReader::new(&bytes[..]));
        let mut lines = 0;
        loop {
            match r.next_line() {
                Ok(None) => break,
                Ok(Some(_)) => lines += 1,
                Err(_) => break,
            }
            prop_assert!(lines <= bytes.len() + 1);
        }
    }
}
