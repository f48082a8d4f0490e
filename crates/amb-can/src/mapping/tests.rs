//! Tests of the CAN mapping: building it from the FD DBC, encoding and receiving through
//! its endpoints, the validation errors and multiplexed pages.

use super::*;
use crate::crc;
use crate::Frame;
use amb_core::plant::sensor::Reading;
use std::f64::consts::TAU;

const SENSORS: [&str; 2] = ["lower", "upper"];
const BEARINGS: [&str; 2] = ["lower", "upper"];

fn fd_db() -> Database {
    Database::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../dbc/amb-hil-fd.dbc"
    ))
    .unwrap()
}

fn req(pairs: &[(&str, &str)]) -> Vec<MapRequest> {
    pairs
        .iter()
        .map(|(k, t)| MapRequest {
            key: k.to_string(),
            target: t.to_string(),
        })
        .collect()
}

fn loop_map() -> Vec<MapRequest> {
    req(&[
        ("sensor.lower.x", "EMU_LOOP.LowerDispX"),
        ("sensor.lower.y", "EMU_LOOP.LowerDispY"),
        ("sensor.upper.x", "EMU_LOOP.UpperDispX"),
        ("sensor.upper.y", "EMU_LOOP.UpperDispY"),
        ("coil.upper.y.current", "EMU_LOOP.UpperCurrentY"),
        ("rotor.speed_hz", "EMU_LOOP.RotorSpeed"),
        ("rotor.angle", "EMU_LOOP.RotorAngle"),
        ("status.step", "EMU_LOOP.StepCounter"),
        ("status.fault", "EMU_LOOP.FaultActive"),
        ("coil.lower.x.command", "CTRL_LOOP.LowerCmdX"),
        ("coil.lower.y.command", "CTRL_LOOP.LowerCmdY"),
        ("coil.upper.x.command", "CTRL_LOOP.UpperCmdX"),
        ("coil.upper.y.command", "CTRL_LOOP.UpperCmdY"),
        ("coil.upper.bias", "DRIVE_CMD.UpperBias"),
        ("drive.speed_command_hz", "DRIVE_CMD.SpeedCmd"),
        ("drive.enable", "DRIVE_CMD.DriveEnable"),
    ])
}

fn mapping() -> Mapping {
    Mapping::build(&fd_db(), "EMU", &SENSORS, &BEARINGS, &loop_map(), &[]).unwrap()
}

/// SI in, DBC units on the wire: 12.35 µm → raw 247 (0.05 µm/bit), 90° → 16384.
#[test]
fn tx_encodes_si_values_with_counter_and_crc() {
    let m = mapping();
    let mut tx = EmulatorEndpoint::emulator(&m, 5000.0, true);
    let mut v = EmulatorValues::new(2, 4);
    v.displacement_m[2] = 12.35e-6; // upper x
    v.control_current_a[3] = -1.5;
    v.speed_hz = 50.0;
    v.angle_rad = std::f64::consts::FRAC_PI_2;
    v.step = 0x1_0000_0102;
    v.fault_flags = 0x10;
    let mut frames = [Frame::classic(0, false, &[]).unwrap(); 2];
    let rep = tx.encode_due(&v, v.step, &mut frames);
    assert_eq!(
        rep,
        TxReport {
            frames: 1,
            clamped: 0,
            pages: 0
        }
    );
    let f = &frames[0];
    assert_eq!((f.id, f.len, f.fd, f.brs), (0x100, 32, true, true));
    assert!(crc::verify(f.payload()));
    let plan = &m.tx[0].plan;
    let mut out = [0.0; 32];
    plan.decode(f.payload(), &mut out).unwrap();
    let ix = |n: &str| plan.signal_index(n).unwrap();
    assert_eq!(out[ix("Counter")], 2.0, "low 8 bits of the step");
    assert_eq!(
        out[ix("StepCounter")],
        0x102 as f64,
        "step wrapped to 32 bits"
    );
    assert!((out[ix("UpperDispX")] - 12.35).abs() < 0.025);
    assert_eq!(out[ix("UpperCurrentY")], -1.5);
    assert_eq!(out[ix("RotorSpeed")], 50.0);
    assert!((out[ix("RotorAngle")] - 90.0).abs() < 0.003);
    assert_eq!(out[ix("FaultActive")], 1.0);
}

fn ctrl_frame(m: &Mapping, counter: u64, cmd_a: f64) -> Frame {
    let plan = &m.rx[0].plan;
    let mut vals = vec![0.0; plan.len_signals()];
    vals[plan.signal_index("Counter").unwrap()] = counter as f64;
    vals[plan.signal_index("EchoCounter").unwrap()] = 7.0;
    vals[plan.signal_index("UpperCmdY").unwrap()] = cmd_a;
    let mut data = [0u8; 12];
    plan.encode(&vals, &mut data).unwrap();
    crc::seal(&mut data);
    Frame::fd(plan.id, false, true, &data).unwrap()
}

#[test]
fn rx_counts_gaps_duplicates_crc_length_unknown() {
    let m = mapping();
    let mut rx = EmulatorEndpoint::emulator(&m, 5000.0, true);
    let ok = |c| RxOutcome::Accepted {
        message: 0,
        counter: c,
    };
    assert_eq!(
        rx.accept(&ctrl_frame(&m, 254, 1.25)),
        ok(CounterCheck::First)
    );
    assert_eq!(rx.received().control_a[3], 1.25);
    assert_eq!(rx.echo(), Some(7));
    assert_eq!(rx.loop_counter(), Some(254));
    assert_eq!(
        rx.accept(&ctrl_frame(&m, 255, -2.0)),
        ok(CounterCheck::InSequence)
    );
    assert_eq!(
        rx.accept(&ctrl_frame(&m, 0, -2.0)),
        ok(CounterCheck::InSequence)
    );
    assert_eq!(
        rx.accept(&ctrl_frame(&m, 0, -2.0)),
        ok(CounterCheck::Duplicate)
    );
    assert_eq!(
        rx.accept(&ctrl_frame(&m, 3, 0.5)),
        ok(CounterCheck::Gap { missed: 2 })
    );
    assert_eq!(rx.received().control_a[3], 0.5);
    let mut bad = ctrl_frame(&m, 4, 9.0);
    bad.data[2] ^= 1;
    assert_eq!(rx.accept(&bad), RxOutcome::BadCrc { message: 0 });
    assert_eq!(
        rx.received().control_a[3],
        0.5,
        "rejected frames change nothing"
    );
    let short = Frame::fd(0x110, false, true, &[0; 8]).unwrap();
    assert_eq!(rx.accept(&short), RxOutcome::WrongLength { message: 0 });
    let classic = Frame::classic(0x110, false, &[0; 8]).unwrap();
    assert_eq!(rx.accept(&classic), RxOutcome::WrongKind { message: 0 });
    assert_eq!(
        rx.accept(&Frame::classic(0x7FF, false, &[1]).unwrap()),
        RxOutcome::UnknownId
    );
    assert_eq!(
        rx.accept(&Frame::classic(0x110, true, &[1]).unwrap()),
        RxOutcome::UnknownId
    );
    let s = *rx.stats();
    assert_eq!(
        s,
        RxStats {
            accepted: 5,
            unknown_id: 2,
            wrong_kind: 1,
            wrong_length: 1,
            bad_crc: 1,
            counter_gaps: 1,
            frames_missed: 2,
            duplicates: 1,
        }
    );
}

#[test]
fn bias_and_drive_reach_axis_commands() {
    let m = mapping();
    let mut rx = EmulatorEndpoint::emulator(&m, 5000.0, true);
    let plan = &m.rx[1].plan;
    assert_eq!(plan.name, "DRIVE_CMD");
    let mut vals = vec![0.0; plan.len_signals()];
    vals[plan.signal_index("UpperBias").unwrap()] = 2.5;
    vals[plan.signal_index("SpeedCmd").unwrap()] = 10.0;
    vals[plan.signal_index("DriveEnable").unwrap()] = 1.0;
    let mut data = [0u8; 8];
    plan.encode(&vals, &mut data).unwrap();
    crc::seal(&mut data);
    let f = Frame::fd(plan.id, false, true, &data).unwrap();
    assert!(matches!(
        rx.accept(&f),
        RxOutcome::Accepted { message: 1, .. }
    ));
    let mut axes = [amb_core::plant::AxisCommand::default(); 4];
    rx.received().axis_commands(&mut axes);
    assert_eq!(axes[2].bias_a, 2.5);
    assert_eq!(axes[3].bias_a, 2.5);
    assert_eq!(axes[0].bias_a, 0.0);
    assert!((rx.received().speed_command_rad_s() - 20.0 * std::f64::consts::PI).abs() < 1e-9);
}

#[test]
fn cyclic_messages_follow_their_cycle_time() {
    assert_eq!(periods(None, 5000.0), 1);
    assert_eq!(periods(Some(10), 5000.0), 50);
    assert_eq!(periods(Some(10), 10.0), 1);
}

#[test]
fn validation_errors() {
    let db = fd_db();
    let mut map = loop_map();
    map.retain(|r| r.key != "sensor.upper.y");
    let e = Mapping::build(&db, "EMU", &SENSORS, &BEARINGS, &map, &[]).unwrap_err();
    assert_eq!(e.site, ErrorSite::Missing("sensor.upper.y".into()));
    let mut map = loop_map();
    map.push(MapRequest {
        key: "status.touchdown".into(),
        target: "EMU_LOOP.UpperDispX".into(),
    });
    let e = Mapping::build(&db, "EMU", &SENSORS, &BEARINGS, &map, &[]).unwrap_err();
    assert_eq!(e.site, ErrorSite::Map(map.len() - 1));
    let mut map = loop_map();
    map.push(MapRequest {
        key: "status.step".into(),
        target: "EMU_STATUS.Page".into(),
    });
    let e = Mapping::build(&db, "EMU", &SENSORS, &BEARINGS, &map, &[]).unwrap_err();
    assert!(e.message.contains("multiplexor switch"), "{}", e.message);
    let e = Mapping::build(
        &db,
        "EMU",
        &SENSORS,
        &BEARINGS,
        &loop_map(),
        &[RoleRequest {
            target: "CTRL_LOOP.EchoCounter".into(),
            role: "none".into(),
        }],
    )
    .unwrap_err();
    assert!(e.message.contains("no EchoCounter"), "{}", e.message);
    let e = Mapping::build(&db, "PLANT", &SENSORS, &BEARINGS, &loop_map(), &[]).unwrap_err();
    assert_eq!(e.site, ErrorSite::Database);
}

#[test]
fn fill_from_plant_readings() {
    let r = |value| Reading {
        value,
        counts: 0,
        saturated: false,
    };
    let mut v = EmulatorValues::new(1, 2);
    v.fill_plant(
        &[r(1e-6), r(-2e-6)],
        &[r(3.0), r(1.0), r(1.5), r(2.5)],
        TAU * 30.0,
        5.0 * TAU + 1.0,
        9,
    );
    assert_eq!(&*v.displacement_m, &[1e-6, -2e-6]);
    assert_eq!(&*v.control_current_a, &[1.0, -0.5]);
    assert!((v.speed_hz - 30.0).abs() < 1e-12);
    assert!((v.angle_rad - 1.0).abs() < 1e-9);
    assert_eq!(v.step, 9);
}

/// The peer decodes what the emulator encodes and the emulator decodes what the peer
/// encodes, with the echoed counter.
#[test]
fn peer_set_is_the_mirror_of_tx_and_rx() {
    let m = mapping();
    let mut tx = EmulatorEndpoint::emulator(&m, 5000.0, true);
    let mut peer = PeerEndpoint::peer(&m, 5000.0, true);
    let mut v = EmulatorValues::new(2, 4);
    v.displacement_m[1] = -3.2e-6;
    v.speed_hz = 12.5;
    v.step = 0x1234;
    let mut frames = [Frame::classic(0, false, &[]).unwrap(); 2];
    let n = tx.encode_due(&v, v.step, &mut frames).frames;
    assert!(matches!(
        peer.accept(&frames[0]),
        RxOutcome::Accepted { .. }
    ));
    assert_eq!(n, 1);
    assert!((peer.received().displacement_m[1] + 3.2e-6).abs() < 1e-12);
    assert_eq!(peer.received().speed_hz, 12.5);
    assert_eq!(peer.received().step, 0x1234);
    assert_eq!(peer.loop_counter(), Some(0x34));
    let mut c = ControllerCommands::new(2);
    c.control_a[3] = -1.25;
    c.bias_a[1] = 2.5;
    c.speed_command_hz = 10.0;
    c.drive_enable = true;
    let mut rx = EmulatorEndpoint::emulator(&m, 5000.0, true);
    let mut f = Frame::classic(0, false, &[]).unwrap();
    for i in 0..peer.outputs() {
        peer.encode(i, &c, 0x34, &mut f);
        assert!(
            matches!(rx.accept(&f), RxOutcome::Accepted { .. }),
            "{}",
            peer.output_name(i)
        );
    }
    assert!(rx.input_is_loop(0) && !rx.input_is_loop(1));
    assert_eq!(rx.echo(), Some(0x34));
    let got = rx.received();
    assert_eq!(got.control_a[3], -1.25);
    assert_eq!(got.bias_a[1], 2.5);
    assert!((got.speed_command_rad_s() - 20.0 * std::f64::consts::PI).abs() < 1e-9);
}

/// EMU_STATUS is multiplexed: page 0 every other frame, pages 1 and 2 in turn between;
/// each page carries its own signals, the controller's end decodes them, and a quantity
/// mapped twice (status.step in EMU_LOOP and in EMU_STATUS) goes out in both.
#[test]
fn multiplexed_status_pages_take_turns_and_decode() {
    let db = Database::parse(
        r#"VERSION ""
BU_: EMU CTRL
BO_ 256 EMU_LOOP: 12 EMU
 SG_ Counter : 0|8@1+ (1,0) [0|255] "" CTRL
 SG_ StepCounter : 8|32@1+ (1,0) [0|4294967295] "" CTRL
 SG_ DispX : 40|16@1- (0.05,0) [-1600|1600] "um" CTRL
 SG_ DispY : 56|16@1- (0.05,0) [-1600|1600] "um" CTRL
 SG_ Crc : 88|8@1+ (1,0) [0|255] "" CTRL
BO_ 272 CTRL_LOOP: 8 CTRL
 SG_ Counter : 0|8@1+ (1,0) [0|255] "" EMU
 SG_ EchoCounter : 8|8@1+ (1,0) [0|255] "" EMU
 SG_ CmdX : 16|16@1- (0.001,0) [-20|20] "A" EMU
 SG_ CmdY : 32|16@1- (0.001,0) [-20|20] "A" EMU
 SG_ Crc : 56|8@1+ (1,0) [0|255] "" EMU
BO_ 768 EMU_STATUS: 8 EMU
 SG_ Page M : 0|4@1+ (1,0) [0|15] "" CTRL
 SG_ Counter : 4|4@1+ (1,0) [0|15] "" CTRL
 SG_ StepCounter m0 : 8|32@1+ (1,0) [0|4294967295] "" CTRL
 SG_ FaultFlags m0 : 40|8@1+ (1,0) [0|255] "" CTRL
 SG_ LoopRate m1 : 8|16@1+ (1,0) [0|65535] "Hz" CTRL
 SG_ MaxJitter m1 : 24|16@1+ (0.1,0) [0|6553.5] "us" CTRL
 SG_ Trips m2 : 8|8@1+ (1,0) [0|255] "" CTRL
 SG_ Crc : 56|8@1+ (1,0) [0|255] "" CTRL
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_ "GenMsgCycleTime" BO_ 768 10;
"#,
        std::path::Path::new("test.dbc"),
    )
    .unwrap();
    let map = req(&[
        ("sensor.s.x", "EMU_LOOP.DispX"),
        ("sensor.s.y", "EMU_LOOP.DispY"),
        ("status.step", "EMU_LOOP.StepCounter"),
        ("status.step", "EMU_STATUS.StepCounter"),
        ("status.fault", "EMU_STATUS.FaultFlags"),
        ("status.loop_rate_hz", "EMU_STATUS.LoopRate"),
        ("status.max_jitter", "EMU_STATUS.MaxJitter"),
        ("status.trips", "EMU_STATUS.Trips"),
        ("coil.b.x.command", "CTRL_LOOP.CmdX"),
        ("coil.b.y.command", "CTRL_LOOP.CmdY"),
    ]);
    let m = Mapping::build(&db, "EMU", &["s"], &["b"], &map, &[]).unwrap();
    assert_eq!(m.tx[1].pages, vec![0, 1, 2]);
    // 1 kHz: the 10 ms status frame every 10 periods.
    let mut emu = EmulatorEndpoint::emulator(&m, 1000.0, false);
    let mut peer = PeerEndpoint::peer(&m, 1000.0, false);
    let mut v = EmulatorValues::new(1, 2);
    v.loop_rate_hz = 1000.0;
    v.max_jitter_s = 12.3e-6;
    v.trips = 3;
    v.fault_flags = 0x21;
    let mut frames = [Frame::classic(0, false, &[]).unwrap(); 2];
    let mut pages = Vec::new();
    for step in 0..60u64 {
        v.step = 1000 + step;
        let rep = emu.encode_due(&v, step, &mut frames);
        for f in &frames[..rep.frames] {
            assert!(matches!(peer.accept(f), RxOutcome::Accepted { .. }));
        }
        if rep.frames == 2 {
            pages.push(rep.pages.trailing_zeros());
            assert_eq!(frames[1].id, 768);
            assert!(crc::verify(frames[1].payload()));
        }
    }
    assert_eq!(pages, vec![0, 1, 0, 2, 0, 1]);
    let got = peer.received();
    assert_eq!(got.fault_flags, 0x21);
    assert_eq!(got.loop_rate_hz, 1000.0);
    assert!((got.max_jitter_s - 12.3e-6).abs() < 1e-12);
    assert_eq!(got.trips, 3);
    assert_eq!(got.step, 1059, "EMU_LOOP carries the step every period");
}
