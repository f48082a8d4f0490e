//! The supervision rules through the real loop: the emulator (`Emulator::run`, lock-step) and
//! the simulated controller (`Peer`, misbehaving on purpose) on two threads over the in-process
//! loopback, the RSM rig at its 5 kHz. Each test reads the summary and the telemetry and checks
//! what the emulator decided, when, and what it told the controller.
//!
//! Rules (see `src/supervision/mod.rs`): a frozen controller's repeated counters never feed the
//! watchdog; a silent heartbeat trips after five missing frames; frames of the wrong kind or
//! with a bad CRC are flagged in `FaultFlags`; a latched trip is released only by the
//! controller's re-arm sequence, an automatic one by fresh commands; the vertical `land` safe
//! state holds the bias until the rotor rests on its touchdown bearings, then ramps it to zero;
//! after a trip the lock-step loop stays paced.

#[path = "support/loop_run.rs"]
mod loop_run;

use amb_emu::runtime::sim_controller::{Misbehaviour, PeerConfig};
use amb_emu::supervision::{flags, ReleasePolicy};
use loop_run::{lift_off, run, Run, RATE_HZ};

/// Whether `step` is `expected` within the little a late controller thread can move it: on a
/// loaded machine an answer may come after a 2 ms lock-step timeout, so the last fresh
/// command before a loss can be one step earlier and a heartbeat can be seen a few later.
fn at_or_just_after(step: u64, expected: u64) -> bool {
    (expected - 1..=expected + 5).contains(&step)
}

fn step_of_trip(r: &Run) -> u64 {
    r.json()["supervision"]["trips"][0]["step"]
        .as_u64()
        .unwrap()
}

/// A healthy lift-off: armed at the first command, no trip, no fault bit but the conditions
/// that hold, status frames sent.
#[test]
fn a_healthy_run_is_armed_and_never_trips() {
    let r = run("healthy", lift_off(0.6, ""), |_| {}, PeerConfig::default());
    let j = r.json();
    assert_eq!(r.s.watchdog_trips, 0, "{j}");
    assert_eq!(j["supervision"]["state_end"], "armed");
    assert_eq!(j["supervision"]["link_end"], "valid");
    assert_eq!(j["supervision"]["flags_end"], 0);
    let st = &j["supervision"]["statuses"];
    // One answer per frame 0 … steps − 1 (the last frame is not waited for), each waited for.
    assert_eq!(st["ok"].as_u64().unwrap(), r.s.steps, "{st}");
    assert_eq!(r.s.lockstep_timeouts, 0, "{j}");
    assert_eq!(st["repeated"], 0);
    // EMU_LOOP every period and EMU_STATUS every 10 ms (50 periods), from step 0 — plus a
    // resend of frame 0 when the controller's thread was not listening yet.
    let sent = (r.s.steps + 1) + (r.s.steps / 50 + 1);
    assert!(
        (sent..sent + 5).contains(&r.s.frames_out),
        "{}",
        r.s.frames_out
    );
    assert!(r.col("supervisor").iter().skip(1).all(|s| *s == 1.0));
}

/// A controller that freezes and retransmits its last CTRL_LOOP (same counter): the repeats
/// are counted, never fed to the watchdog; the E2E window (more than 4 bad periods in 16)
/// trips with cause `link_invalid`; the counter-error bit reaches the fault flags.
#[test]
fn a_frozen_controller_trips_and_its_repeats_never_feed_the_watchdog() {
    let r = run(
        "frozen",
        lift_off(0.6, ""),
        |_| {},
        PeerConfig {
            no_rearm: true,
            misbehave: Misbehaviour {
                freeze_after: Some(1500),
                ..Misbehaviour::default()
            },
            ..PeerConfig::default()
        },
    );
    let j = r.json();
    assert_eq!(r.s.watchdog_trips, 1, "{j}");
    assert_eq!(j["supervision"]["trips"][0]["cause"], "link_invalid");
    let trip = step_of_trip(&r);
    assert!((1500..1510).contains(&trip), "tripped at {trip}");
    let repeated = j["supervision"]["statuses"]["repeated"].as_u64().unwrap();
    assert!(repeated >= 5, "{repeated}");
    assert!(r.s.rx.counter_duplicates >= repeated);
    // The row of step k is written after the plant step from k − 1: the trip decided at
    // step `trip` shows in the row of step trip + 1, the latched counter errors before it.
    let ff = r.col("fault_flags");
    let step = r.col("step");
    let k = step.iter().position(|s| *s as u64 == trip + 1).unwrap();
    assert_ne!(ff[k] as u32 & flags::SAFE_STATE, 0, "{:#x}", ff[k] as u32);
    assert!(
        ff[..=k]
            .iter()
            .any(|f| (*f as u32) & flags::COUNTER_ERROR != 0),
        "no counter-error bit"
    );
    // From the trip on the coils get no control current.
    for (a, s) in r.col("command_upper_x").iter().zip(step) {
        if *s as u64 > trip {
            assert_eq!(*a, 0.0);
        }
    }
}

/// The heartbeat stops while commands go on: lost after 5 missing 10 ms frames (250 steps of
/// loop time after the last one), trip `heartbeat_lost`, bit 5 in the fault flags.
#[test]
fn a_silent_heartbeat_trips_after_five_missing_frames() {
    let r = run(
        "heartbeat",
        lift_off(0.5, ""),
        |_| {},
        PeerConfig {
            no_rearm: true,
            misbehave: Misbehaviour {
                heartbeat_stop_after: Some(1000),
                ..Misbehaviour::default()
            },
            ..PeerConfig::default()
        },
    );
    let j = r.json();
    assert_eq!(
        j["supervision"]["trips"][0]["cause"], "heartbeat_lost",
        "{j}"
    );
    // Heartbeats go with the answers to the frames of every 50th step; the last one, before
    // the 1000th answer, answered frame 950 and was seen at step 950; lost when more than
    // 250 steps passed.
    let trip = step_of_trip(&r);
    assert!(at_or_just_after(trip, 1201), "tripped at {trip}");
    assert_ne!(
        j["supervision"]["flags_end"].as_u64().unwrap() as u32 & flags::HEARTBEAT_LOST,
        0
    );
}

/// DRIVE_CMD and CTRL_HEARTBEAT sent as classic CAN on the FD bus: rejected as the wrong kind,
/// named in the summary, bit 6 in the fault flags — and since the heartbeat never arrives,
/// the start-up grace runs out: trip `heartbeat_lost` at 2 s.
#[test]
fn classic_frames_on_the_fd_bus_are_flagged_as_the_wrong_kind() {
    let r = run(
        "classic",
        lift_off(2.1, ""),
        |_| {},
        PeerConfig {
            no_rearm: true,
            misbehave: Misbehaviour {
                classic_slow_frames: true,
                ..Misbehaviour::default()
            },
            ..PeerConfig::default()
        },
    );
    let j = r.json();
    assert_eq!(j["supervision"]["kind_mismatch"], "DRIVE_CMD", "{j}");
    assert!(r.s.rx.wrong_kind >= 2 * 200, "{}", r.s.rx.wrong_kind);
    let ff = r.col("fault_flags");
    assert!(ff.iter().any(|f| (*f as u32) & flags::FRAME_MISMATCH != 0));
    // The bias never arrived: the coils carried none.
    assert!(r.col("bias_upper").iter().all(|b| *b == 0.0));
    assert_eq!(j["supervision"]["trips"][0]["cause"], "heartbeat_lost");
    assert_eq!(step_of_trip(&r), 10_000);
}

/// Slow frames with a bad CRC: counted, bit 1 in the fault flags, their values never used.
#[test]
fn bad_crc_slow_frames_set_the_crc_bit_and_are_not_used() {
    let r = run(
        "crc",
        lift_off(0.2, ""),
        |_| {},
        PeerConfig {
            no_rearm: true,
            misbehave: Misbehaviour {
                bad_crc_slow_frames: true,
                ..Misbehaviour::default()
            },
            ..PeerConfig::default()
        },
    );
    assert!(r.s.rx.bad_crc >= 2 * 20, "{}", r.s.rx.bad_crc);
    assert!(r.col("bias_upper").iter().all(|b| *b == 0.0));
    let ff = r.col("fault_flags");
    assert!(ff.iter().any(|f| (*f as u32) & flags::CRC_ERROR != 0));
}

/// Controller loss for 50 ms at 0.3 s: the watchdog trips 20 ms later (`command_timeout`);
/// the trip is latched; the controller sees `tripped` in EMU_STATUS, reports `init` (the
/// re-arm request), sends fresh commands and the emulator releases; the controller lifts off
/// again and the rotor is levitated at the end. The trip and its release are in the summary.
#[test]
fn a_latched_trip_is_released_by_the_controllers_rearm_sequence() {
    let sc = lift_off(
        1.8,
        "[[fault]]\nkind = \"controller.loss\"\nstart_s = 0.3\nduration_s = 0.05\n",
    );
    let r = run("rearm", sc, |_| {}, PeerConfig::default());
    let j = r.json();
    let t = &j["supervision"]["trips"][0];
    assert_eq!(t["cause"], "command_timeout", "{j}");
    // Loss from step 1500; the last fresh command was seen at 1500; 100 steps of watchdog.
    assert!(at_or_just_after(t["step"].as_u64().unwrap(), 1601), "{t}");
    let released = t["released_step"].as_u64().expect("released");
    assert!(
        released > 1750,
        "released at {released}, before the loss ended"
    );
    assert_eq!(r.peer.rearms, 1);
    assert_eq!(j["supervision"]["state_end"], "armed");
    let safe_s = t["safe_s"].as_f64().unwrap();
    let trip = t["step"].as_u64().unwrap();
    assert!((safe_s - (released - trip) as f64 / RATE_HZ).abs() < 1e-9);
    // The fault log: on at step 1500, off at 1750; frames ignored in between.
    let ev = &j["faults"]["events"];
    assert_eq!(
        (ev[0]["step"].as_u64(), ev[0]["active"].as_bool()),
        (Some(1500), Some(true))
    );
    assert_eq!(
        (ev[1]["step"].as_u64(), ev[1]["active"].as_bool()),
        (Some(1750), Some(false))
    );
    assert!(j["faults"]["faults"][0]["frames_ignored"].as_u64().unwrap() > 200);
    // Re-lifted: centred within 50 µm at the end.
    let x = r.col("sensor_upper_x");
    assert!(x.last().unwrap().abs() < 50e-6, "{}", x.last().unwrap());
}

/// The same loss with the `auto` policy and a controller that ignores the status frame:
/// fresh commands alone release the trip, 10 of them after the loss ends.
#[test]
fn an_auto_trip_is_released_by_fresh_commands_alone() {
    let sc = lift_off(
        0.5,
        "[[fault]]\nkind = \"controller.loss\"\nstart_s = 0.3\nduration_s = 0.05\n",
    );
    let r = run(
        "auto",
        sc,
        |c| c.supervision.release = ReleasePolicy::Auto,
        PeerConfig {
            no_rearm: true,
            ..PeerConfig::default()
        },
    );
    let j = r.json();
    let t = &j["supervision"]["trips"][0];
    assert!(at_or_just_after(t["step"].as_u64().unwrap(), 1601), "{j}");
    // After the loss (steps 1501 … 1750 ignored) the commands are fresh again from the second
    // one (the first jumped by 250: out of sequence), but the heartbeat was lost at 1701:
    // its first frame after the loss (frame 1800) jumped too, the second (frame 1850) is
    // fresh — the release waits for it. (When the controller's thread lags, a heartbeat that
    // answers a frame of the loss arrives after it and the next one is in sequence sooner:
    // then the release comes earlier, but never before 10 fresh commands after the loss.)
    let released = t["released_step"].as_u64().unwrap();
    assert!((1760..=1850).contains(&released), "released at {released}");
    assert_eq!(r.peer.rearms, 0);
}

/// Vertical rotor, `land`: control currents zero at the trip; the bias of the last command
/// held until every touchdown bearing touches (the negative stiffness pulls the rotor over),
/// then ramped to zero over 0.5 s. And lock-step keeps pace with the controller throughout:
/// under `controller.loss` it still answers and the loop, which ignores the answers, waits
/// for each one — before the trip and in the safe state — so no wait times out.
#[test]
fn vertical_land_holds_the_bias_until_landed_then_ramps_and_stays_paced() {
    let sc = lift_off(
        2.2,
        "[[fault]]\nkind = \"controller.loss\"\nstart_s = 0.6\n",
    );
    let r = run(
        "land",
        sc,
        |c| {
            c.supervision.land_hold_s = 1.0;
            c.supervision.bias_ramp_s = 0.5;
        },
        PeerConfig::default(),
    );
    let j = r.json();
    let trip = step_of_trip(&r);
    assert!((3100..=3106).contains(&trip), "{j}");
    let step = r.col("step");
    let bias = r.col("bias_upper");
    let td = r.col("touchdown");
    let at = |s: u64| step.iter().position(|x| *x as u64 == s).unwrap();
    let b0 = bias[at(trip - 1)];
    assert!(b0 > 1.0, "bias before the trip {b0}");
    assert_eq!(bias[at(trip + 1)], b0, "bias held at the trip");
    // Landed: both touchdown bearings in contact (mask 0b11) before the hold limit.
    let landed = (at(trip)..step.len())
        .find(|&k| td[k] as u32 == 0b11)
        .expect("the rotor never landed on both touchdown bearings");
    let landed_step = step[landed] as u64;
    assert!(landed_step < trip + 5000, "landed at {landed_step}");
    assert_eq!(bias[landed - 1], b0, "held until landed");
    // Then the ramp: halfway after 0.25 s, zero after 0.5 s (the supervisor sees the contact
    // of the frame before: a step or two after the telemetry row shows it).
    let half = at(landed_step + 1250);
    assert!((bias[half] / b0 - 0.5).abs() < 0.01, "{}", bias[half] / b0);
    assert_eq!(bias[at(landed_step + 2505)], 0.0);
    // Paced by the answers: every step from the loss (step 3000) on waited for one, ignored.
    assert_eq!(r.s.lockstep_timeouts, 0, "{j}");
    assert_eq!(r.s.lockstep_silent_steps, 0, "{j}");
    assert!(
        r.s.ignored_answers >= r.s.steps - 3001,
        "{} ignored answers over {} steps after the loss",
        r.s.ignored_answers,
        r.s.steps - 3000
    );
    assert!(r.peer.answered >= r.s.steps, "{} answers", r.peer.answered);
}

/// A client of interface 1 (its heartbeat says neither its loop rate nor its interface major:
/// both 0) is served: it lifts off and levitates, no trip, no rate mismatch, and the summary
/// says that it stated neither (`controller_rate_hz`, `controller_interface_major`: null).
#[test]
fn a_client_of_interface_1_is_served() {
    let r = run(
        "legacy",
        lift_off(0.6, ""),
        |_| {},
        PeerConfig {
            lift_off: true,
            misbehave: Misbehaviour {
                legacy_heartbeat: true,
                ..Misbehaviour::default()
            },
            ..PeerConfig::default()
        },
    );
    let j = r.json();
    assert_eq!(r.s.watchdog_trips, 0, "{j}");
    assert_eq!(j["supervision"]["state_end"], "armed");
    assert_eq!(
        j["supervision"]["controller_interface_major"],
        serde_json::Value::Null
    );
    assert_eq!(
        j["supervision"]["controller_rate_hz"],
        serde_json::Value::Null
    );
    assert_eq!(j["supervision"]["rate_mismatches"], 0);
    assert_eq!(j["supervision"]["interface_version"], "2.0");
}

/// A controller written for another interface major is refused: the supervision trips
/// `interface_mismatch` at its first heartbeat (step 0, the start-up answer) and never
/// releases it, though the controller re-arms and keeps sending fresh commands; the coils get
/// no control current.
#[test]
fn a_controller_of_another_interface_major_is_refused() {
    let other = amb_can::version::INTERFACE.major + 1;
    let r = run(
        "major",
        lift_off(0.6, ""),
        |_| {},
        PeerConfig {
            lift_off: true,
            misbehave: Misbehaviour {
                interface_major: Some(other),
                ..Misbehaviour::default()
            },
            ..PeerConfig::default()
        },
    );
    let j = r.json();
    assert_eq!(r.s.watchdog_trips, 1, "{j}");
    let trip = &j["supervision"]["trips"][0];
    assert_eq!(trip["cause"], "interface_mismatch", "{j}");
    assert_eq!(trip["step"], 0, "{j}");
    assert_eq!(trip["released_step"], serde_json::Value::Null, "{j}");
    assert_eq!(j["supervision"]["controller_interface_major"], other);
    assert!(r.col("command_upper_x").iter().all(|a| *a == 0.0));
}

/// Contact onsets in `from_s … to_s` from the telemetry: per catcher, the rows whose normal
/// force turns positive (the summary's `touchdown_contacts` rule).
fn onsets(r: &Run, from_s: f64, to_s: f64) -> usize {
    let t = r.col("time");
    (0..2)
        .map(|k| {
            let f = r.col(&format!("touchdown{k}_normal"));
            (1..t.len())
                .filter(|&i| t[i] >= from_s && t[i] < to_s && f[i] > 0.0 && f[i - 1] <= 0.0)
                .count()
        })
        .sum()
}

/// The re-arm of ICD §4.5 as the reference peer does it, through the shipped controller-loss
/// scenario (silent 100 ms from 1.5 s, a lift-off from rest before it): the request at once,
/// the release 10 frames after the silence, and the lift-off from contact (integrators reset,
/// bias ramped from 0 with the law running) makes no more contact onsets after the release
/// than the lift-off from rest made before the fault.
#[test]
fn a_lift_off_after_a_rearm_touches_no_more_than_one_from_rest() {
    let r = run(
        "rearm-contacts",
        loop_run::scenario_file("hil/scenarios/faults/controller.toml"),
        |_| {},
        PeerConfig::default(),
    );
    let j = r.json();
    let t = &j["supervision"]["trips"][0];
    let released_s = t["released_step"].as_u64().expect("released") as f64 / RATE_HZ;
    let from_rest = onsets(&r, 0.0, 1.5);
    let after_rearm = onsets(&r, released_s, 4.0);
    eprintln!(
        "lift-off from rest: {from_rest} onsets; landing: {}; after the re-arm: {after_rearm}",
        onsets(&r, 1.5, released_s)
    );
    assert!(after_rearm <= from_rest, "{after_rearm} > {from_rest}");
    assert_eq!(r.peer.rearms, 1);
    assert_eq!(j["supervision"]["state_end"], "armed");
}

/// A trip ignores every command, `DRIVE_CMD` included (ICD §4.4): with the drive on the
/// controller's `SpeedCmd` (2 Hz, no scenario profile), the speed command is 2 Hz until the
/// trip, 0 Hz from it until the release, whatever `DRIVE_CMD` asks, and 2 Hz again after.
#[test]
fn a_trip_ignores_the_drive_command_too() {
    let sc = lift_off(
        1.2,
        "[[fault]]\nkind = \"controller.loss\"\nstart_s = 0.3\nduration_s = 0.05\n",
    );
    let profile = loop_run::scenario(
        "[scenario]\nname = \"speed\"\nduration_s = 1.2\n[speed]\nstart_hz = 2.0\n",
    );
    let r = run(
        "drive",
        sc,
        |c| c.speed_profile = None,
        PeerConfig {
            speed_profile: Some(profile),
            ..PeerConfig::default()
        },
    );
    let j = r.json();
    let t = &j["supervision"]["trips"][0];
    let trip = t["step"].as_u64().unwrap();
    let released = t["released_step"].as_u64().expect("released");
    let (step, cmd) = (r.col("step"), r.col("speed_command"));
    let at = |s: u64| cmd[step.iter().position(|x| *x as u64 == s).unwrap()];
    assert_eq!(at(trip - 10), 2.0, "before the trip");
    for s in trip + 2..released {
        assert_eq!(at(s), 0.0, "step {s}, tripped");
    }
    assert_eq!(at(released + 10), 2.0, "after the release");
}
