//! Frames encoded with our codec from the default databases, written with our candump
//! writer, are decoded by `python -m cantools decode` to the same values.

mod common;

use std::path::Path;

use amb_can::candump::write_line_io;
use amb_can::Frame;
use amb_can::{crc, Database, MessagePlan};

#[test]
fn cantools_decodes_our_candump_log() {
    let Some(py) = common::tools::python_or_skip("candump_cantools") else {
        return;
    };
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc/amb-hil-fd.dbc");
    let db = Database::from_file(&dbc).unwrap();
    let mut log = Vec::new();
    for (k, name) in ["EMU_LOOP", "CTRL_LOOP"].iter().enumerate() {
        let plan = MessagePlan::compile(db.message(name).unwrap()).unwrap();
        let mut values = vec![0.0; plan.len_signals()];
        values[plan.signal_index("Counter").unwrap()] = 42.0;
        let first_current = (0..plan.len_signals())
            .find(|&i| {
                plan.signal_name(i).contains("Cmd") || plan.signal_name(i).contains("Current")
            })
            .unwrap();
        values[first_current] = -1.234;
        let mut data = [0u8; 64];
        let data = &mut data[..plan.len];
        assert_eq!(plan.encode(&values, data), Ok(0));
        crc::seal(data);
        let f = Frame::fd(plan.id, plan.extended, true, data).unwrap();
        write_line_io(
            &mut log,
            1_700_000_000_000_000 + k as u64 * 200,
            "vcan0",
            &f,
        )
        .unwrap();
    }
    let text = common::tools::cantools_decode(Path::new(&py), &dbc, &log);
    assert!(text.contains("EMU_LOOP(Counter: 42"), "{text}");
    assert!(text.contains("UpperCurrentX: -1.234 A"), "{text}");
    assert!(text.contains("CTRL_LOOP(Counter: 42"), "{text}");
    assert!(text.contains("UpperCmdX: -1.234 A"), "{text}");
}
