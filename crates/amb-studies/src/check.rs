//! The check of a rig (`amb-hil check --rig FILE`): loads and validates a rig (its `[can]` section included) and
//! computes the worst-case bus load of its frame set at the polling rate.
//!
//! Frame set: the messages the emulator sends with at least one mapped signal, plus every
//! message the DBC says another node sends (the controller puts those on the bus whether we map
//! them or not). Loop messages (no `GenMsgCycleTime`) go once per period, the others at their
//! cycle time. Frame times use [`amb_can::busload`]: worst-case stuffing, 3-bit interframe
//! space, FD arbitration at the nominal and data phase at the data bit rate when the rig sets
//! `data_bitrate` (BRS).
//!
//! Verdict: above 100 % the command fails (exit 1, one line); above 70 % it warns; either way
//! it says what would fit: the highest polling rate, FD instead of classic, fewer loop frames.

use std::path::Path;

use serde::Serialize;

use amb_can::busload::{frame_time_s, Bitrates, FrameSpec};
use amb_core::plant::Plant;
use amb_core::rotor::ModalModel;
use amb_emu::runtime::LoopConfig;
use amb_emu::session::{Bus, Session};
use amb_rig::assembly::controller_of;
use amb_rig::config::{load_rig, CanConfig, Rig};
use amb_rig::scenario::Scenario;

use crate::sim::run::check_scenario;
use crate::Result;

/// Load above which `check` warns.
pub const WARN_LOAD: f64 = 0.70;

/// Data bit rate assumed when suggesting CAN FD for a classic bus, bit/s.
pub const SUGGESTED_FD_DATA_BITRATE: f64 = 8e6;

/// Everything `simulate` and `run` validate before they start, without running: the rig
/// file (every section, the DBC and its mapping), with the scenario's overrides if one is
/// given; the modal model and the plant built from it (the model's own checks: stations on
/// the mesh, the modal basis); the built-in controller; the scenario against the rig
/// (initial modes, telemetry memory). A rig that passes fails later only for a reason
/// outside its files (the interface, the machine).
pub fn validate(rig_path: &Path, scenario: Option<&Scenario>) -> Result<Rig> {
    let rig = load_rig(rig_path, scenario.map_or(&[][..], |s| &s.overrides[..]))?;
    let plant = rig.plant_config()?;
    if rig.controller.is_some() {
        controller_of(&rig)?;
    }
    if let Some(s) = scenario {
        if s.faults.is_empty() {
            check_scenario(&rig, s)?;
        }
    }
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    Plant::new(&model, &plant)?;
    if let Some(s) = scenario.filter(|s| !s.faults.is_empty()) {
        // Faults are played by the emulator: build it (plant, CAN endpoint, supervision and
        // the faults' targets) as `amb-hil run --scenario` will.
        Session::new(&rig, s, LoopConfig::new(rig.loop_rate_hz), Bus::Loopback).check()?;
    }
    Ok(rig)
}

/// One message of the frame set.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MessageLoad {
    /// DBC message name.
    pub message: String,
    /// CAN id (without flags).
    pub id: u32,
    /// `tx` (emulator → controller) or `rx`.
    pub direction: &'static str,
    /// Payload bytes.
    pub len: usize,
    /// CAN FD frame.
    pub fd: bool,
    /// Bit-rate switch.
    pub brs: bool,
    /// `None` = once per loop period.
    pub cycle_time_ms: Option<u32>,
    /// Frames per second.
    pub frames_per_s: f64,
    /// Worst-case time on the wire, µs.
    pub frame_time_us: f64,
    /// Share of the bus (1 = 100 %).
    pub load: f64,
}

/// The bus load of a rig's frame set at one polling rate.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BusReport {
    /// Rig name.
    pub rig: String,
    /// Polling rate, Hz.
    pub rate_hz: f64,
    /// CAN FD bus.
    pub fd: bool,
    /// Nominal bit rate, bit/s.
    pub nominal_bitrate: f64,
    /// Data bit rate, bit/s (= nominal without BRS).
    pub data_bitrate: f64,
    /// Per message.
    pub messages: Vec<MessageLoad>,
    /// Load of what the emulator sends.
    pub tx_load: f64,
    /// Load of what the controller sends.
    pub rx_load: f64,
    /// Total.
    pub total_load: f64,
    /// `ok`, `warning` (above 70 %) or `overload` (above 100 %).
    pub verdict: &'static str,
    /// Highest polling rate at which the load stays ≤ 100 %, Hz (`None`: no loop frames).
    pub max_rate_hz: Option<f64>,
    /// Highest polling rate at which the load stays ≤ 70 %, Hz.
    pub max_rate_hz_at_70: Option<f64>,
    /// Classic bus only: the total if the same frames went as CAN FD with BRS at
    /// [`SUGGESTED_FD_DATA_BITRATE`].
    pub load_as_fd: Option<f64>,
    /// Loop frames per period that would fit at this rate (of `loop_frames`), at their mean
    /// frame time.
    pub loop_frames_that_fit: usize,
    /// Loop frames per period in the frame set.
    pub loop_frames: usize,
    /// Suggestions, in words.
    pub advice: Vec<String>,
}

fn spec(m: &amb_can::Message, brs: bool) -> FrameSpec {
    FrameSpec {
        extended: m.extended,
        fd: m.fd,
        brs: m.fd && brs,
        len: m.size_bytes,
    }
}

/// Computes the report for `can` at `rate_hz`.
pub fn bus_report(rig_name: &str, can: &CanConfig, rate_hz: f64) -> BusReport {
    let rates = can.bitrates();
    let tx_names: Vec<&str> = can
        .mapping
        .tx
        .iter()
        .map(|m| m.plan.name.as_str())
        .collect();
    let mut set = Vec::new();
    for m in &can.database.messages {
        let ours = m.senders.contains(&can.node);
        if ours && !tx_names.contains(&m.name.as_str()) {
            continue;
        }
        set.push((m, if ours { "tx" } else { "rx" }));
    }
    let per_s = |m: &amb_can::Message| m.cycle_time_ms.map_or(rate_hz, |ms| 1000.0 / f64::from(ms));
    let messages: Vec<MessageLoad> = set
        .iter()
        .map(|(m, dir)| {
            let t = frame_time_s(&spec(m, can.brs()), &rates);
            let n = per_s(m);
            MessageLoad {
                message: m.name.clone(),
                id: m.id,
                direction: dir,
                len: m.size_bytes,
                fd: m.fd,
                brs: m.fd && can.brs(),
                cycle_time_ms: m.cycle_time_ms,
                frames_per_s: n,
                frame_time_us: t * 1e6,
                load: n * t,
            }
        })
        .collect();
    let sum = |d: &str| {
        messages
            .iter()
            .filter(|m| m.direction == d)
            .map(|m| m.load)
            .sum::<f64>()
    };
    let (tx_load, rx_load) = (sum("tx"), sum("rx"));
    let total = tx_load + rx_load;
    let loop_time_s: f64 = messages
        .iter()
        .filter(|m| m.cycle_time_ms.is_none())
        .map(|m| m.frame_time_us * 1e-6)
        .sum();
    let cyclic: f64 = messages
        .iter()
        .filter(|m| m.cycle_time_ms.is_some())
        .map(|m| m.load)
        .sum();
    let loop_frames = messages
        .iter()
        .filter(|m| m.cycle_time_ms.is_none())
        .count();
    let max_rate =
        |limit: f64| (loop_time_s > 0.0).then(|| ((limit - cyclic) / loop_time_s).max(0.0));
    let max_rate_hz = max_rate(1.0);
    let max_rate_hz_at_70 = max_rate(WARN_LOAD);
    let loop_frames_that_fit = if loop_frames == 0 {
        0
    } else {
        let mean = loop_time_s / loop_frames as f64;
        (((1.0 - cyclic) / (rate_hz * mean)).max(0.0).floor() as usize).min(loop_frames)
    };
    let load_as_fd = (!can.fd).then(|| {
        let r = Bitrates {
            nominal: rates.nominal,
            data: SUGGESTED_FD_DATA_BITRATE,
        };
        set.iter()
            .map(|(m, _)| {
                let s = FrameSpec {
                    fd: true,
                    brs: true,
                    ..spec(m, true)
                };
                per_s(m) * frame_time_s(&s, &r)
            })
            .sum::<f64>()
    });
    let verdict = if total > 1.0 {
        "overload"
    } else if total > WARN_LOAD {
        "warning"
    } else {
        "ok"
    };
    let mut advice = Vec::new();
    if verdict != "ok" {
        if let (Some(r1), Some(r7)) = (max_rate_hz, max_rate_hz_at_70) {
            advice.push(format!(
                "highest polling rate that fits: {r1:.0} Hz ({r7:.0} Hz stays under {:.0} %)",
                100.0 * WARN_LOAD
            ));
        }
        if let Some(fd) = load_as_fd {
            advice.push(format!(
                "as CAN FD frames with BRS at {:.0} + {:.0} Mbit/s the same frames would load {:.1} %",
                rates.nominal / 1e6,
                SUGGESTED_FD_DATA_BITRATE / 1e6,
                100.0 * fd
            ));
        }
        if loop_frames_that_fit < loop_frames {
            advice.push(format!(
                "at {rate_hz:.0} Hz only {loop_frames_that_fit} of the {loop_frames} loop frames per period fit: pack signals into fewer frames"
            ));
        }
    }
    BusReport {
        rig: rig_name.to_owned(),
        rate_hz,
        fd: can.fd,
        nominal_bitrate: rates.nominal,
        data_bitrate: rates.data,
        messages,
        tx_load,
        rx_load,
        total_load: total,
        verdict,
        max_rate_hz,
        max_rate_hz_at_70,
        load_as_fd,
        loop_frames_that_fit,
        loop_frames,
        advice,
    }
}

/// Renders the table.
pub fn render(r: &BusReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let bus = if r.fd {
        format!(
            "CAN FD, {:.3} Mbit/s nominal + {:.3} Mbit/s data",
            r.nominal_bitrate / 1e6,
            r.data_bitrate / 1e6
        )
    } else {
        format!("classic CAN, {:.3} Mbit/s", r.nominal_bitrate / 1e6)
    };
    let _ = writeln!(
        s,
        "rig {}: {bus}, polling rate {:.0} Hz (worst-case stuffing)",
        r.rig, r.rate_hz
    );
    let _ = writeln!(
        s,
        "{:<16} {:>5} {:>3} {:>5} {:>8} {:>10} {:>12} {:>8}",
        "message", "id", "dir", "bytes", "cycle", "frames/s", "frame µs", "load %"
    );
    for m in &r.messages {
        let cycle = m
            .cycle_time_ms
            .map_or("loop".to_owned(), |c| format!("{c} ms"));
        let _ = writeln!(
            s,
            "{:<16} {:>5} {:>3} {:>5} {:>8} {:>10.0} {:>12.3} {:>8.2}",
            m.message,
            format!("0x{:X}", m.id),
            m.direction,
            m.len,
            cycle,
            m.frames_per_s,
            m.frame_time_us,
            100.0 * m.load
        );
    }
    let _ = writeln!(
        s,
        "load: emulator -> controller {:.1} %, controller -> emulator {:.1} %, total {:.1} % ({})",
        100.0 * r.tx_load,
        100.0 * r.rx_load,
        100.0 * r.total_load,
        r.verdict
    );
    if let Some(max) = r.max_rate_hz {
        let _ = writeln!(s, "highest polling rate that fits: {max:.0} Hz");
    }
    for a in &r.advice {
        let _ = writeln!(s, "advice: {a}");
    }
    s
}

/// The message timeline of one period, in the order the frames go: the emulator's loop
/// frames, its cyclic frames when due, the controller's cyclic frames when due (before its
/// loop command, so that their values apply with it) and its loop command frames last. Times
/// are worst-case wire times back to back from the start of the period; cyclic frames come
/// every `round(cycle · rate)` periods (loop time: steps in lock-step).
pub fn timeline(r: &BusReport) -> String {
    use std::fmt::Write;
    let period_us = 1e6 / r.rate_hz;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "timeline of one period ({period_us:.1} µs at {:.0} Hz; worst-case wire times, back to back):",
        r.rate_hz
    );
    let order = |m: &MessageLoad| match (m.direction, m.cycle_time_ms.is_none()) {
        ("tx", true) => 0,
        ("tx", false) => 1,
        (_, false) => 2,
        (_, true) => 3,
    };
    let mut ms: Vec<&MessageLoad> = r.messages.iter().collect();
    ms.sort_by_key(|m| order(m));
    let (mut t, mut t_loop) = (0.0, 0.0);
    for m in ms {
        let (who, when) = match (m.direction, m.cycle_time_ms) {
            ("tx", None) => ("EMU ", "every period".to_owned()),
            (_, None) => (
                "CTRL",
                "every period, answering the emulator's loop frames".to_owned(),
            ),
            (_, Some(c)) => {
                let n = (f64::from(c) * r.rate_hz / 1000.0).round().max(1.0);
                (
                    if m.direction == "tx" { "EMU " } else { "CTRL" },
                    format!("every {n:.0} periods ({c} ms)"),
                )
            }
        };
        let _ = writeln!(
            s,
            "  {:>8.1} … {:>8.1} µs  {who} {:<16} {when}",
            t,
            t + m.frame_time_us,
            m.message
        );
        t += m.frame_time_us;
        if m.cycle_time_ms.is_none() {
            t_loop += m.frame_time_us;
        }
    }
    let _ = writeln!(
        s,
        "  bus busy {t_loop:.1} µs of {period_us:.1} µs in a period with the loop frames only, \
         {t:.1} µs when every cyclic frame falls in it too{}",
        if t > period_us {
            " (then the last frames spill into the next period; the load above is the average)"
        } else {
            ""
        }
    );
    s
}

/// What a client needs to know of a rig's interface, in one line: the loop rate, the bus, the
/// message set (who sends what, how often) and the pacing.
pub fn interface_line(rig: &Rig, can: &CanConfig, iface: &str, lockstep: bool) -> String {
    let rate = rig.loop_rate_hz;
    let bus = if can.fd {
        format!(
            "CAN FD {:.3} + {:.3} Mbit/s",
            can.bitrates().nominal / 1e6,
            can.bitrates().data / 1e6
        )
    } else {
        format!("classic CAN {:.3} Mbit/s", can.bitrates().nominal / 1e6)
    };
    let list = |ms: &[amb_can::mapping::MappedMessage]| {
        ms.iter()
            .map(|m| match m.cycle_time_ms {
                None => format!("{} every period", m.plan.name),
                Some(c) => format!("{} every {c} ms", m.plan.name),
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let pacing = if lockstep {
        "lock-step: one step per answer echoing the newest loop frame, every time in steps"
    } else {
        "real time: absolute deadlines, times are wall-clock"
    };
    format!(
        "loop {rate:.0} Hz (period {:.1} µs; EMU_STATUS LoopRate says it) on {iface}, {bus}, \
         database {}; emulator sends {}; controller sends {} (slow frames before the loop \
         command); {pacing}; see docs/interface.md",
        1e6 / rate,
        can.dbc_path.display(),
        list(&can.mapping.tx),
        list(&can.mapping.rx)
    )
}
