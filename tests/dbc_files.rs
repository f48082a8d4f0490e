//! The shipped default databases `dbc/amb-hil.dbc` (classic) and `dbc/amb-hil-fd.dbc` (FD):
//! they load in our parser and in Python cantools, are fully commented, and their layouts
//! compile into plans that round-trip a loop frame.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use amb_hil::can::{crc, Database, MessagePlan, MuxRole};

fn dbc_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc").join(name)
}

#[test]
fn default_databases_load_and_are_commented() {
    for name in ["amb-hil.dbc", "amb-hil-fd.dbc"] {
        let db = Database::from_file(dbc_path(name)).unwrap();
        assert_eq!(db.nodes, ["EMU", "CTRL"], "{name}");
        for m in &db.messages {
            assert!(m.comment.is_some(), "{name}: {} has no comment", m.name);
            assert_eq!(m.senders.len(), 1, "{name}: {}", m.name);
            for s in &m.signals {
                assert!(
                    s.comment.is_some(),
                    "{name}: {}.{} uncommented",
                    m.name,
                    s.name
                );
            }
            // Every frame ends with a CRC byte and carries a rolling counter.
            let crc = m.signal("Crc").unwrap();
            assert_eq!(
                usize::from(crc.start_bit),
                8 * m.size_bytes - 8,
                "{}",
                m.name
            );
            assert!(m.signal("Counter").is_some(), "{}", m.name);
            MessagePlan::compile(m).unwrap();
        }
        let st = db.message("EMU_STATUS").unwrap();
        assert_eq!(st.signal("Page").unwrap().mux, MuxRole::Multiplexor);
        assert_eq!(st.cycle_time_ms, Some(10));
    }
    let fd = Database::from_file(dbc_path("amb-hil-fd.dbc")).unwrap();
    for m in &fd.messages {
        assert!(m.fd, "{}", m.name);
    }
    // Loop frames are the shortest DLC-valid lengths that hold their content (bus load at
    // 5 kHz, see `amb-hil check`).
    assert_eq!(fd.message("EMU_LOOP").unwrap().size_bytes, 32);
    assert_eq!(fd.message("CTRL_LOOP").unwrap().size_bytes, 12);
    let classic = Database::from_file(dbc_path("amb-hil.dbc")).unwrap();
    assert!(classic.messages.iter().all(|m| !m.fd && m.size_bytes == 8));
}

#[test]
fn fd_loop_frame_round_trip_with_crc() {
    let db = Database::from_file(dbc_path("amb-hil-fd.dbc")).unwrap();
    let plan = MessagePlan::compile(db.message("EMU_LOOP").unwrap()).unwrap();
    let ix = |n: &str| plan.signal_index(n).unwrap();
    let mut values = vec![0.0; plan.len_signals()];
    values[ix("Counter")] = 17.0;
    values[ix("StepCounter")] = 123_456.0;
    values[ix("UpperDispX")] = -12.35;
    values[ix("LowerCurrentY")] = 1.234;
    values[ix("RotorSpeed")] = 250.5;
    values[ix("RotorAngle")] = 90.0;
    let mut frame = [0u8; 32];
    assert_eq!(plan.len, 32);
    assert_eq!(plan.encode(&values, &mut frame), Ok(0));
    crc::seal(&mut frame);
    assert!(crc::verify(&frame));
    let mut out = vec![0.0; plan.len_signals()];
    plan.decode(&frame, &mut out).unwrap();
    for (i, (v, o)) in values.iter().zip(&out).enumerate() {
        if plan.signal_name(i) != "Crc" {
            assert!(
                (v - o).abs() <= plan.signal(i).resolution() / 2.0,
                "{i}: {v} {o}"
            );
        }
    }
    values[ix("UpperCurrentX")] = 25.0;
    assert_eq!(
        plan.encode(&values, &mut frame),
        Ok(1),
        "25 A is outside ±20 A"
    );
}

/// The controller commands the bias current of each bearing (1 mA/bit, 0 … 20 A) in the
/// 10 ms DRIVE_CMD frame of both databases.
#[test]
fn bias_commands_in_both_databases() {
    for name in ["amb-hil.dbc", "amb-hil-fd.dbc"] {
        let db = Database::from_file(dbc_path(name)).unwrap();
        let m = db.message("DRIVE_CMD").unwrap();
        assert_eq!(m.senders, ["CTRL"], "{name}");
        let plan = MessagePlan::compile(m).unwrap();
        for bias in ["UpperBias", "LowerBias"] {
            let s = m.signal(bias).unwrap();
            assert_eq!(
                (s.factor, s.min, s.max),
                (0.001, 0.0, 20.0),
                "{name} {bias}"
            );
            assert_eq!(s.unit, "A");
            let i = plan.signal_index(bias).unwrap();
            let mut values = vec![0.0; plan.len_signals()];
            values[i] = 19.999;
            let mut data = [0u8; 8];
            assert_eq!(plan.encode(&values, &mut data), Ok(0));
            let mut out = [0.0; 16];
            plan.decode(&data, &mut out).unwrap();
            assert!((out[i] - 19.999).abs() < 1e-9, "{name} {bias}: {}", out[i]);
        }
    }
}

#[test]
fn default_databases_load_in_cantools() {
    let Some(py) = common::tools::python_or_skip("dbc_files") else {
        return;
    };
    for name in ["amb-hil.dbc", "amb-hil-fd.dbc"] {
        let path = dbc_path(name);
        let out = Command::new(&py)
            .args([
                "-c",
                "import sys, cantools\n\
                 db = cantools.database.load_file(sys.argv[1], strict=True)\n\
                 print(len(db.messages))",
            ])
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let n: usize = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap();
        assert_eq!(
            n,
            Database::from_file(&path).unwrap().messages.len(),
            "{name}"
        );
    }
}
