//! The shipped default databases `dbc/amb-hil.dbc` (classic) and `dbc/amb-hil-fd.dbc` (FD):
//! they load in our parser and in Python cantools, are fully commented, and their layouts
//! compile into plans that round-trip a loop frame.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use amb_can::{crc, Database, MessagePlan, MuxRole};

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

/// `CTRL_HEARTBEAT` with its `LoopRate` (the rate the controller's law is designed for, Hz,
/// 16 bits at bit 32) in both databases: our codec's frame (State 2, Counter 7, FaultFlags
/// 0x1234, LoopRate 5000, CRC sealed) decodes in cantools to the same values, and the 8-byte
/// frame is unchanged in length (the bus-load figures stay).
#[test]
fn the_heartbeat_loop_rate_agrees_with_cantools() {
    let Some(py) = common::tools::python_or_skip("dbc_files heartbeat") else {
        return;
    };
    for name in ["amb-hil.dbc", "amb-hil-fd.dbc"] {
        let db = Database::from_file(dbc_path(name)).unwrap();
        let m = db.message("CTRL_HEARTBEAT").unwrap();
        assert_eq!(m.size_bytes, 8, "{name}");
        let r = m.signal("LoopRate").unwrap();
        assert_eq!((r.start_bit, r.length, r.unit.as_str()), (32, 16, "Hz"));
        let plan = MessagePlan::compile(m).unwrap();
        let mut values = vec![0.0; plan.len_signals()];
        for (sig, v) in [
            ("State", 2.0),
            ("Counter", 7.0),
            ("FaultFlags", 4660.0),
            ("LoopRate", 5000.0),
        ] {
            values[plan.signal_index(sig).unwrap()] = v;
        }
        let mut data = [0u8; 8];
        assert_eq!(plan.encode(&values, &mut data), Ok(0));
        amb_can::crc::seal(&mut data);
        let hex: String = data.iter().map(|b| format!("{b:02X}")).collect();
        let out = Command::new(&py)
            .args([
                "-c",
                "import sys, cantools\n\
                 db = cantools.database.load_file(sys.argv[1], strict=True)\n\
                 d = db.decode_message('CTRL_HEARTBEAT', bytes.fromhex(sys.argv[2]), decode_choices=False)\n\
                 print(d['State'], d['Counter'], d['FaultFlags'], d['LoopRate'])",
            ])
            .arg(dbc_path(name))
            .arg(&hex)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            "2 7 4660 5000",
            "{name}: {hex}"
        );
    }
}

const HEAD: &str = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: EMU CTRL\n\n";

/// DBC layouts that cantools' strict mode rejects (and one it accepts): (what, body, a piece
/// of our error, or None when the file is valid).
fn strict_cases() -> Vec<(&'static str, String, Option<&'static str>)> {
    let sg = |name: &str, mux: &str, at: &str| {
        format!(" SG_ {name} {mux} : {at} (1,0) [0|0] \"\" CTRL\n")
    };
    vec![
        (
            "overlap",
            format!(
                "BO_ 1 M: 8 EMU\n{}{}",
                sg("A", "", "0|8@1+"),
                sg("B", "", "7|8@1+")
            ),
            Some("message M, signal B: overlaps signal A (bit 7)"),
        ),
        (
            "overlap over the CRC byte",
            format!(
                "BO_ 1 M: 8 EMU\n{}{}",
                sg("V", "", "50|8@1+"),
                sg("Crc", "", "56|8@1+")
            ),
            Some("signal Crc: overlaps signal V"),
        ),
        (
            "Motorola overlap",
            format!(
                "BO_ 1 M: 8 EMU\n{}{}",
                sg("A", "", "7|12@0+"),
                sg("B", "", "12|4@1+")
            ),
            Some("signal B: overlaps signal A (bit 12)"),
        ),
        (
            "multiplexor overlaps a multiplexed signal",
            format!(
                "BO_ 1 M: 8 EMU\n{}{}",
                sg("P", "M", "0|4@1+"),
                sg("A", "m0", "2|8@1+")
            ),
            Some("signal A: overlaps signal P"),
        ),
        (
            "multiplexed signals of one value overlap",
            format!(
                "BO_ 1 M: 8 EMU\n{}{}{}",
                sg("P", "M", "0|4@1+"),
                sg("A", "m1", "8|16@1+"),
                sg("B", "m1", "16|16@1+")
            ),
            Some("signal B: overlaps signal A"),
        ),
        (
            "plain signal over a multiplexed one",
            format!(
                "BO_ 1 M: 8 EMU\n{}{}{}",
                sg("P", "M", "0|4@1+"),
                sg("A", "m0", "8|16@1+"),
                sg("B", "", "16|16@1+")
            ),
            Some("signal B: overlaps signal A"),
        ),
        (
            "signal beyond the message length",
            format!("BO_ 1 M: 4 EMU\n{}", sg("A", "", "24|16@1+")),
            Some("signal A: signal does not fit a 4-byte frame"),
        ),
        (
            "standard id above 0x7FF",
            "BO_ 2048 M: 8 EMU\n".into(),
            Some("message M: CAN id 2048 (0x800) is out of range for a standard frame"),
        ),
        (
            "extended id above 0x1FFFFFFF",
            "BO_ 3758096385 M: 8 EMU\n".into(),
            Some("out of range for an extended frame"),
        ),
        (
            "duplicate id",
            "BO_ 1 M: 8 EMU\nBO_ 1 N: 8 EMU\n".into(),
            Some("message N: duplicate CAN id 0x1 (also used by message M)"),
        ),
        (
            "multiplexed signals of different values share bits",
            format!(
                "BO_ 1 M: 8 EMU\n{}{}{}",
                sg("P", "M", "0|4@1+"),
                sg("A", "m0", "8|16@1+"),
                sg("B", "m1", "16|16@1+")
            ),
            None,
        ),
    ]
}

/// Each layout cantools' strict mode rejects is refused at load with one line naming the
/// file, the message and the signal; the legitimate multiplexed overlap loads.
#[test]
fn layouts_cantools_strict_rejects_are_refused() {
    for (what, body, expect) in strict_cases() {
        let r = Database::parse(&format!("{HEAD}{body}"), Path::new("x.dbc"));
        match (expect, r) {
            (None, Ok(_)) => {}
            (None, Err(e)) => panic!("{what}: refused: {e}"),
            (Some(_), Ok(_)) => panic!("{what}: accepted"),
            (Some(piece), Err(e)) => {
                let e = e.to_string();
                assert!(e.starts_with("x.dbc: message "), "{what}: {e}");
                assert!(e.contains(piece), "{what}: `{e}` lacks `{piece}`");
                assert!(!e.contains('\n'), "{what}: {e}");
            }
        }
    }
}

/// cantools (strict) agrees on every case of the table.
#[test]
fn cantools_strict_agrees() {
    let Some(py) = common::tools::python_or_skip("dbc_files strict") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("amb-hil-strict-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (what, body, expect)) in strict_cases().into_iter().enumerate() {
        if what == "duplicate id" {
            // cantools overwrites the earlier message (a warning, not an error); we refuse.
            continue;
        }
        let path = dir.join(format!("c{i}.dbc"));
        std::fs::write(&path, format!("{HEAD}{body}")).unwrap();
        let out = Command::new(&py)
            .args([
                "-c",
                "import sys, cantools\ncantools.database.load_file(sys.argv[1], strict=True)",
            ])
            .arg(&path)
            .output()
            .unwrap();
        assert_eq!(
            out.status.success(),
            expect.is_none(),
            "{what}: cantools says {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    std::fs::remove_dir_all(dir).ok();
}

/// Through the binary: a rig whose DBC has overlapping signals fails `check` with exit 2
/// and one line naming the rig line, the DBC, the message and the signal.
#[test]
fn check_refuses_a_rig_with_an_overlapping_dbc() {
    let dir = std::env::temp_dir().join(format!("amb-hil-dbc-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fd = std::fs::read_to_string(dbc_path("amb-hil-fd.dbc")).unwrap();
    // CTRL_LOOP's EchoCounter moved onto the first command's bits.
    let bad = fd.replace("SG_ EchoCounter : 8|8@1+", "SG_ EchoCounter : 16|8@1+");
    assert_ne!(bad, fd);
    std::fs::write(dir.join("bad.dbc"), bad).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rig = std::fs::read_to_string(root.join("hil/rsm.toml"))
        .unwrap()
        .replace("../dbc/amb-hil-fd.dbc", "bad.dbc");
    std::fs::write(dir.join("rig.toml"), rig).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args(["-q", "check", "--rig"])
        .arg(dir.join("rig.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("rig.toml:"), "{err}");
    assert!(err.contains("can.dbc"), "{err}");
    assert!(
        err.contains("bad.dbc: message CTRL_LOOP, signal UpperCmdX: overlaps signal EchoCounter"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).ok();
}
