//! The CAN layer over a real virtual CAN interface (`vcan0`, see `tests/common`; run through
//! `hil/vcan-test` or `hil/test`): mapped frames out and back decoded to SI values, a logged
//! candump file that cantools decodes to the values we logged, error frames as typed events,
//! and the receive counters for unknown ids, wrong lengths, counter gaps, duplicates and bad
//! CRCs. The tests share the bus, so they take a lock and run one at a time.

mod common;

use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use amb_can::mapping::{CounterCheck, EmulatorEndpoint, EmulatorValues, RxOutcome};
use amb_can::traffic_log::{Direction, LogRecord, TrafficLogger};
use amb_can::transport::{
    err_class, BusEvent, RxEvent, RxFrame, SendOutcome, SocketCan, TimeSource, Transport,
};
use amb_can::{crc, Frame, MessagePlan};
use amb_rig::config::{CanConfig, Rig};

static BUS: Mutex<()> = Mutex::new(());

/// Generous: inside user-mode Linux every syscall is slow, and the machine may be loaded.
const TIMEOUT: Duration = Duration::from_secs(10);

fn rsm_can() -> CanConfig {
    let rig = Rig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml")).unwrap();
    rig.can.unwrap()
}

/// Receives `n` events (waiting up to [`TIMEOUT`] in all).
fn recv_n(t: &mut dyn Transport, n: usize) -> Vec<RxEvent> {
    let start = Instant::now();
    let mut out = Vec::new();
    while out.len() < n {
        if t.drain(n - out.len(), &mut |e| out.push(e)) == 0 {
            assert!(
                start.elapsed() < TIMEOUT,
                "got {} of {n} frames: {out:?}",
                out.len()
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    out
}

fn frames(events: &[RxEvent]) -> Vec<RxFrame> {
    events
        .iter()
        .map(|e| match e {
            RxEvent::Frame(f) => *f,
            other => panic!("expected a data frame, got {other:?}"),
        })
        .collect()
}

/// A controller frame of `msg` with `values` by signal name, counter and CRC set.
fn ctrl_frame(plan: &MessagePlan, values: &[(&str, f64)], counter: u64) -> Frame {
    let mut v = vec![0.0; plan.len_signals()];
    for (name, x) in values {
        v[plan.signal_index(name).unwrap()] = *x;
    }
    if let Some(c) = plan.signal_index("Counter") {
        v[c] = counter as f64;
    }
    let mut data = [0u8; 64];
    let data = &mut data[..plan.len];
    plan.encode(&v, data).unwrap();
    crc::seal(data);
    if plan.fd {
        Frame::fd(plan.id, plan.extended, true, data).unwrap()
    } else {
        Frame::classic(plan.id, plan.extended, data).unwrap()
    }
}

fn sample_values() -> EmulatorValues {
    let mut v = EmulatorValues::new(2, 4);
    // Rig order: sensors lower, upper; axes lower x, lower y, upper x, upper y.
    v.displacement_m
        .copy_from_slice(&[-3.2e-6, 4.05e-6, 12.35e-6, -0.6e-6]);
    v.control_current_a
        .copy_from_slice(&[0.25, -1.5, 2.001, 0.0]);
    v.speed_hz = 42.5;
    v.angle_rad = std::f64::consts::FRAC_PI_2;
    v.step = 300;
    v.touchdown_mask = 0b01;
    v
}

/// (a) + (b): EMU_LOOP out of one socket, decoded from another to SI within the DBC
/// resolution; controller frames the other way reach `ControllerCommands` in SI; the traffic
/// logged from the emulator's socket decodes in cantools to the logged values.
#[test]
fn mapped_frames_round_trip_and_the_log_decodes_in_cantools() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_can_layer::round_trip") else {
        return;
    };
    let _bus = BUS.lock().unwrap_or_else(|e| e.into_inner());
    let can = rsm_can();
    let mut tx = EmulatorEndpoint::emulator(&can.mapping, 5000.0, can.brs());
    let mut rx = EmulatorEndpoint::emulator(&can.mapping, 5000.0, can.brs());
    let rx_ids: Vec<(u32, bool)> = rx.input_ids().collect();
    let emu_ids: Vec<(u32, bool)> = can
        .mapping
        .tx
        .iter()
        .map(|m| (m.plan.id, m.plan.extended))
        .collect();
    let mut emu = SocketCan::open(&iface, true, Some(&rx_ids), false).unwrap();
    let mut ctrl = SocketCan::open(&iface, true, Some(&emu_ids), false).unwrap();
    let mut log = TrafficLogger::new(Vec::new(), &iface);

    // Emulator → controller.
    let v = sample_values();
    let mut out = [Frame::classic(0, false, &[]).unwrap(); 4];
    let rep = tx.encode_due(&v, v.step, &mut out);
    assert_eq!(
        (rep.frames, rep.clamped),
        (2, 0),
        "EMU_LOOP and EMU_STATUS at period 0"
    );
    assert_eq!(emu.send(&out[0]), SendOutcome::Sent);
    let got = frames(&recv_n(&mut ctrl, 1));
    assert_eq!(
        got[0].source,
        TimeSource::Kernel,
        "kernel receive timestamp"
    );
    let f = got[0].frame;
    assert_eq!(f, out[0]);
    assert!(f.fd && f.brs, "FD with BRS");
    log.write(&LogRecord {
        timestamp_ns: got[0].timestamp_ns,
        direction: Direction::Tx,
        frame: f,
    })
    .unwrap();
    let m = &can.mapping.tx[0];
    let mut dec = vec![0.0; m.plan.len_signals()];
    m.plan.decode(f.payload(), &mut dec).unwrap();
    let si = |name: &str| {
        let i = m.plan.signal_index(name).unwrap();
        (
            dec[i] * m.slots[i].si_per_unit,
            m.plan.signal(i).resolution() * m.slots[i].si_per_unit,
        )
    };
    for (name, want) in [
        ("UpperDispX", 12.35e-6),
        ("LowerDispY", 4.05e-6),
        ("UpperCurrentX", 2.001),
        ("LowerCurrentY", -1.5),
        ("RotorSpeed", 42.5),
        ("RotorAngle", std::f64::consts::FRAC_PI_2),
        ("StepCounter", 300.0),
        ("TouchdownContact", 1.0),
    ] {
        let (got, res) = si(name);
        assert!(
            (got - want).abs() <= res / 2.0 + 1e-12,
            "{name}: {got} vs {want}"
        );
    }
    assert_eq!(si("Counter").0, 44.0, "300 mod 256");

    // Controller → emulator.
    let plan = |name: &str| {
        &can.mapping
            .rx
            .iter()
            .find(|m| m.plan.name == name)
            .unwrap()
            .plan
    };
    let sent = [
        ctrl_frame(
            plan("CTRL_LOOP"),
            &[
                ("UpperCmdX", 1.234),
                ("LowerCmdY", -0.5),
                ("EchoCounter", 44.0),
            ],
            7,
        ),
        ctrl_frame(
            plan("DRIVE_CMD"),
            &[
                ("UpperBias", 2.5),
                ("LowerBias", 3.0),
                ("SpeedCmd", 25.05),
                ("DriveEnable", 1.0),
            ],
            1,
        ),
        ctrl_frame(
            plan("CTRL_HEARTBEAT"),
            &[("State", 2.0), ("FaultFlags", 5.0)],
            1,
        ),
    ];
    for s in &sent {
        assert_eq!(ctrl.send(s), SendOutcome::Sent);
    }
    for r in frames(&recv_n(&mut emu, sent.len())) {
        assert!(
            matches!(rx.accept(&r.frame), RxOutcome::Accepted { .. }),
            "{r:?}"
        );
        log.write(&LogRecord {
            timestamp_ns: r.timestamp_ns,
            direction: Direction::Rx,
            frame: r.frame,
        })
        .unwrap();
    }
    assert_eq!((rx.echo(), rx.loop_counter()), (Some(44), Some(7)));
    let c = rx.received();
    assert_eq!(&*c.control_a, &[0.0, -0.5, 1.234, 0.0]);
    assert_eq!(&*c.bias_a, &[3.0, 2.5]);
    assert!((c.speed_command_hz - 25.05).abs() < 0.025);
    assert!(c.drive_enable);
    assert_eq!((c.ctrl_state, c.ctrl_fault), (2, 5));

    // (b) The log, decoded by cantools for real.
    let Some(py) = common::tools::python_or_skip("vcan_can_layer::cantools_decode") else {
        return;
    };
    let text = log.into_inner();
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc/amb-hil-fd.dbc");
    let decoded = common::tools::cantools_decode(&py, &dbc, &text);
    let log_text = String::from_utf8_lossy(&text);
    assert!(
        decoded.contains("EMU_LOOP(") && decoded.contains("CTRL_LOOP("),
        "{decoded}"
    );
    assert!(decoded.contains("State: levitating"), "{decoded}");
    // cantools prints Python floats (12.350000000000001): compare numbers, in DBC units.
    let value = |msg: &str, sig: &str| -> f64 {
        let line = decoded
            .lines()
            .find(|l| l.contains(&format!(":: {msg}(")))
            .unwrap_or_else(|| panic!("no {msg} in:\n{decoded}\nlog:\n{log_text}"));
        let at = [format!("({sig}: "), format!(" {sig}: ")]
            .iter()
            .find_map(|p| line.find(p.as_str()))
            .unwrap_or_else(|| panic!("no {sig} in {line}"));
        let rest = &line[at + sig.len() + 3..];
        let end = rest.find([' ', ',', ')']).unwrap_or(rest.len());
        rest[..end].parse().unwrap()
    };
    for (msg, sig, want) in [
        ("EMU_LOOP", "Counter", 44.0),
        ("EMU_LOOP", "StepCounter", 300.0),
        ("EMU_LOOP", "UpperDispX", 12.35),
        ("EMU_LOOP", "LowerDispY", 4.05),
        ("EMU_LOOP", "UpperCurrentX", 2.001),
        ("EMU_LOOP", "LowerCurrentY", -1.5),
        ("EMU_LOOP", "RotorSpeed", 42.5),
        ("EMU_LOOP", "RotorAngle", 90.0),
        ("EMU_LOOP", "TouchdownContact", 1.0),
        ("CTRL_LOOP", "Counter", 7.0),
        ("CTRL_LOOP", "EchoCounter", 44.0),
        ("CTRL_LOOP", "UpperCmdX", 1.234),
        ("CTRL_LOOP", "LowerCmdY", -0.5),
        ("DRIVE_CMD", "UpperBias", 2.5),
        ("DRIVE_CMD", "LowerBias", 3.0),
        ("DRIVE_CMD", "SpeedCmd", 25.05),
        ("CTRL_HEARTBEAT", "FaultFlags", 5.0),
    ] {
        let got = value(msg, sig);
        assert!(
            (got - want).abs() < 1e-9,
            "{msg}.{sig}: cantools {got}, we logged {want}"
        );
    }
}

/// (c) An error frame written on a raw socket (the CAN_ERR_FLAG id, as a driver would
/// report) reaches a socket with error reception switched on as typed events.
#[test]
fn error_frames_become_typed_events() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_can_layer::error_frames") else {
        return;
    };
    let _bus = BUS.lock().unwrap_or_else(|e| e.into_inner());
    use socketcan::{CanErrorFrame, Socket};
    let mut emu = SocketCan::open(&iface, true, Some(&[]), true).unwrap();
    let raw = socketcan::CanSocket::open(&iface).unwrap();
    let class = err_class::CONTROLLER | err_class::BUS_OFF | err_class::LOST_ARBITRATION;
    let e = CanErrorFrame::new_error(class, &[5, 0x20, 0, 0, 0, 0, 0, 0]).unwrap();
    raw.write_frame(&e).expect("write an error frame on vcan");
    let got = recv_n(&mut emu, 1);
    let RxEvent::Error(ef) = got[0] else {
        panic!("expected an error event, got {got:?}")
    };
    assert_eq!(ef.class, class);
    assert!(ef.reports(BusEvent::BusOff));
    assert!(ef.reports(BusEvent::TxErrorPassive));
    assert!(ef.reports(BusEvent::LostArbitration { bit: 5 }));
    assert_eq!(emu.stats().error_frames, 1);
}

/// (d) Bad traffic is counted, never a panic: unknown ids ignored, wrong lengths and bad CRCs
/// rejected, counter gaps and duplicates seen.
#[test]
fn bad_traffic_is_counted() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_can_layer::bad_traffic") else {
        return;
    };
    let _bus = BUS.lock().unwrap_or_else(|e| e.into_inner());
    let can = rsm_can();
    let mut rx = EmulatorEndpoint::emulator(&can.mapping, 5000.0, can.brs());
    // No kernel filter here: the unknown ids must reach the endpoint to be counted.
    let mut emu = SocketCan::open(&iface, true, None, false).unwrap();
    let mut ctrl = SocketCan::open(&iface, true, Some(&[]), false).unwrap();
    let loop_plan = &can.mapping.rx[0].plan;
    let good = |c| ctrl_frame(loop_plan, &[("UpperCmdY", 0.1 * c as f64)], c);
    let mut bad_crc = good(9);
    bad_crc.data[3] ^= 0x40;
    let sent = [
        good(1),
        good(2),
        good(2),                                                 // duplicate
        good(5),                                                 // gap: 3, 4 missing
        Frame::classic(0x7AB, false, &[1, 2, 3]).unwrap(),       // unknown id
        Frame::fd(0x1234, true, true, &[0; 12]).unwrap(),        // unknown (extended) id
        Frame::fd(loop_plan.id, false, true, &[0; 16]).unwrap(), // wrong length
        bad_crc,
        good(6),
    ];
    for s in &sent {
        assert_eq!(ctrl.send(s), SendOutcome::Sent);
    }
    let mut outcomes = Vec::new();
    for r in frames(&recv_n(&mut emu, sent.len())) {
        outcomes.push(rx.accept(&r.frame));
    }
    let acc = |counter| RxOutcome::Accepted {
        message: 0,
        counter,
    };
    assert_eq!(
        outcomes,
        [
            acc(CounterCheck::First),
            acc(CounterCheck::InSequence),
            acc(CounterCheck::Duplicate),
            acc(CounterCheck::Gap { missed: 2 }),
            RxOutcome::UnknownId,
            RxOutcome::UnknownId,
            RxOutcome::WrongLength { message: 0 },
            RxOutcome::BadCrc { message: 0 },
            acc(CounterCheck::InSequence),
        ]
    );
    let s = rx.stats();
    assert_eq!(
        (
            s.accepted,
            s.unknown_id,
            s.wrong_length,
            s.bad_crc,
            s.counter_gaps,
            s.duplicates
        ),
        (5, 2, 1, 1, 1, 1)
    );
    assert!((rx.received().control_a[3] - 0.6).abs() < 1e-9);
}
