//! The supervision rules over a real virtual CAN interface, through the binaries: `amb-hil run
//! --lockstep` and `amb-hil controller` (misbehaving on purpose) as separate processes on
//! vcan0, the RSM rig at its 5 kHz. The same rules run in-process in
//! `tests/supervision_loop.rs`; here each one is checked end to end — what the emulator
//! decided and when (summary), what it logged (JSON log lines), what it told the controller
//! (telemetry `fault_flags`, `supervisor`) — and every run's bookkeeping: the loop kept
//! stepping to the end, one whole telemetry row per step, every frame in the traffic log.
//!
//! Lock-step makes the figures the in-process ones: the emulator steps only when the answer
//! echoing its newest frame has arrived, so the controller process sees the same frames at the
//! same steps. Where a figure is exact in-process it is asserted exactly here, with a slack of
//! the run's lock-step timeouts (a timeout lets the loop step before the answer, which moves
//! that answer's frames by one step; on an idle machine there are none). Two things a separate
//! process changes are bounded and explained where they matter: in the safe state the loop
//! waits at most one period (0.2 ms) for an answer, which a round trip through UML can exceed,
//! so answers may land a step late there; and the controller's start-up is not synchronised
//! with the emulator's (frame 0 is re-sent until answered). Start-up grace in real time is
//! covered in-process only.

#[path = "support/vcan_procs.rs"]
mod vcan_procs;

mod common;

use std::time::{Duration, Instant};

use amb_emu::supervision::flags;
use vcan_procs::{bus, controller, emulator, lift_off, run, wait_line, workdir, RATE_HZ, WAIT};

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

/// `actual` is `expected` up to `slack` steps later.
fn at_step(what: &str, actual: u64, expected: u64, slack: u64) {
    assert!(
        (expected..=expected + slack).contains(&actual),
        "{what} at step {actual}, expected {expected} (slack {slack} for lock-step timeouts)"
    );
}

/// A frozen controller (`--freeze-after 1500`) retransmits its last CTRL_LOOP, same counter
/// and echo, once per sensor frame. The repeats are counted (`statuses.repeated`, the
/// receiver's `counter_duplicates`), never fed to the watchdog; the E2E window (more than 4
/// bad periods in 16) trips with cause `link_invalid` within 10 steps of the freeze; the
/// counter-error bit reaches the controller in `fault_flags` before the trip, the safe-state
/// bit right after it; the coils get no control current from then on. The loop keeps
/// stepping to the end of the 0.6 s (each armed step without the awaited echo costs one 5 ms
/// lock-step timeout, a handful until the trip).
#[test]
fn a_frozen_controller_trips_link_invalid_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("frozen") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-frozen");
    let sc = lift_off(&dir, 0.6, "");
    let o = run(
        &iface,
        &dir,
        &sc,
        &[],
        &["--lift-off", "--no-rearm", "--freeze-after", "1500"],
    );
    o.check_bookkeeping(3000);
    o.check_events_logged();
    let s = &o.s;
    assert_eq!(s["watchdog_trips"], 1, "{s}");
    assert_eq!(o.trip(0)["cause"], "link_invalid");
    let trip = u(&o.trip(0)["step"]);
    assert!((1500..1510).contains(&trip), "tripped at {trip}");
    let repeated = u(&s["supervision"]["statuses"]["repeated"]);
    assert!(repeated >= 5, "{repeated} repeats");
    assert!(u(&s["rx"]["counter_duplicates"]) >= repeated);
    // The row of step k is written after the plant step from k − 1: the trip decided at step
    // `trip` shows in the row of step trip + 1, the latched counter errors before it.
    let ff = o.col("fault_flags");
    let k = o.row(trip + 1);
    assert_ne!(ff[k] as u32 & flags::SAFE_STATE, 0, "{:#x}", ff[k] as u32);
    assert!(
        ff[..=k]
            .iter()
            .any(|f| (*f as u32) & flags::COUNTER_ERROR != 0),
        "no counter-error bit before the trip"
    );
    for k in o.rows(trip + 1, 3001) {
        assert_eq!(o.col("command_upper_x")[k], 0.0, "row {k}");
    }
    assert_eq!(s["supervision"]["state_end"], "tripped");
}

/// The heartbeat stops after the controller's 1000th answer while its commands go on: the
/// last heartbeat answered frame 950 (heartbeats go with the answers to every 50th step) and
/// was seen at step 950; lost when more than 5 × 10 ms = 250 steps passed: trip
/// `heartbeat_lost` at step 1201, as in-process. Bit 5 stays set to the end (a condition).
#[test]
fn a_silent_heartbeat_trips_heartbeat_lost_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("heartbeat") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-heartbeat");
    let sc = lift_off(&dir, 0.5, "");
    let o = run(
        &iface,
        &dir,
        &sc,
        &[],
        &["--lift-off", "--no-rearm", "--heartbeat-stop-after", "1000"],
    );
    o.check_bookkeeping(2500);
    o.check_events_logged();
    assert_eq!(o.s["watchdog_trips"], 1, "{}", o.s);
    assert_eq!(o.trip(0)["cause"], "heartbeat_lost");
    at_step("heartbeat trip", u(&o.trip(0)["step"]), 1201, o.timeouts());
    let trip = u(&o.trip(0)["step"]);
    assert_ne!(
        u(&o.s["supervision"]["flags_end"]) as u32 & flags::HEARTBEAT_LOST,
        0
    );
    let ff = o.col("fault_flags");
    for k in o.rows(trip + 1, 2501) {
        assert_ne!(ff[k] as u32 & flags::HEARTBEAT_LOST, 0, "row {k}");
    }
    for k in o.rows(1, 1150) {
        assert_eq!(ff[k] as u32 & flags::HEARTBEAT_LOST, 0, "row {k}");
    }
}

/// DRIVE_CMD and CTRL_HEARTBEAT sent as classic CAN on the FD bus: each rejected as the wrong
/// kind (2 frames per 10 ms: at least 2 × 50 in 0.5 s), the first one named in the summary
/// (`kind_mismatch` "DRIVE_CMD") and in a warning, bit 6 in `fault_flags`; the bias never
/// arrives (0 A throughout). The heartbeat never arrives either, so the start-up grace —
/// shortened to 0.4 s here (`--startup-grace-s`) — runs out: trip `heartbeat_lost` at step
/// 2000 exactly (a step count of the emulator, whatever the controller does).
#[test]
fn classic_frames_on_the_fd_bus_are_flagged_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("classic") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-classic");
    let sc = lift_off(&dir, 0.5, "");
    let o = run(
        &iface,
        &dir,
        &sc,
        &["--startup-grace-s", "0.4"],
        &["--lift-off", "--no-rearm", "--classic-slow-frames"],
    );
    o.check_bookkeeping(2500);
    o.check_events_logged();
    let s = &o.s;
    assert_eq!(s["supervision"]["kind_mismatch"], "DRIVE_CMD", "{s}");
    assert!(u(&s["rx"]["wrong_kind"]) >= 2 * 50, "{}", s["rx"]);
    assert!(o
        .col("fault_flags")
        .iter()
        .any(|f| (*f as u32) & flags::FRAME_MISMATCH != 0));
    assert!(o.col("bias_upper").iter().all(|b| *b == 0.0));
    assert!(o.col("bias_lower").iter().all(|b| *b == 0.0));
    let warned = o.logged("DRIVE_CMD arrives with the wrong frame kind");
    assert_eq!(warned.len(), 1, "said once: {:?}", o.log);
    assert_eq!(warned[0]["level"], "WARN");
    assert_eq!(o.trip(0)["cause"], "heartbeat_lost");
    assert_eq!(o.trip(0)["step"], 2000);
}

/// Slow frames (DRIVE_CMD, CTRL_HEARTBEAT) with a bad CRC: counted (2 per 10 ms: at least 40
/// in 0.2 s), bit 1 in `fault_flags`, their values never used (bias 0 A). The loop command
/// frames are good: every period's command is fresh (`ok` = one per step but the last, whose
/// answer is not waited for), none has a bad CRC, no trip within the 2 s start-up grace of the
/// heartbeat.
#[test]
fn bad_crc_slow_frames_set_the_crc_bit_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("crc") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-crc");
    let sc = lift_off(&dir, 0.2, "");
    let o = run(
        &iface,
        &dir,
        &sc,
        &[],
        &["--lift-off", "--no-rearm", "--bad-crc-slow-frames"],
    );
    o.check_bookkeeping(1000);
    o.check_events_logged();
    let s = &o.s;
    assert!(u(&s["rx"]["bad_crc"]) >= 2 * 20, "{}", s["rx"]);
    assert!(o.col("bias_upper").iter().all(|b| *b == 0.0));
    assert!(o
        .col("fault_flags")
        .iter()
        .any(|f| (*f as u32) & flags::CRC_ERROR != 0));
    let st = &s["supervision"]["statuses"];
    assert_eq!(st["wrong_crc"], 0, "{st}");
    // Every answer waited for, none late.
    assert_eq!(u(&st["ok"]), 1000, "{st}");
    assert_eq!(o.timeouts(), 0);
    assert_eq!(s["watchdog_trips"], 0);
}

/// Controller loss (the emulator ignores every frame) for 50 ms from 0.3 s: the last fresh
/// command was seen at step 1500, the watchdog (100 steps) trips at 1601 with cause
/// `command_timeout`, as in-process. The trip is latched: the controller process sees
/// `tripped` in EMU_STATUS, reports `init` in its heartbeat (the re-arm request: the emulator
/// goes to `rearming`, state 3 in the telemetry — only an `init` heartbeat does that here,
/// there is no operator), sends fresh commands, and the emulator releases after 10 of them —
/// after the loss ended at 1750. The emulator logs the trip, the re-arm request and the
/// release, each with its own step; the controller logs its re-arm (`rearms` 1 when it stops);
/// it lifts off again and the rotor is centred within 50 µm at the end. `safe_s` is the
/// trip-to-release time.
#[test]
fn a_latched_trip_is_released_by_the_controller_process_rearming() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("rearm") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-rearm");
    let sc = lift_off(
        &dir,
        1.8,
        "[[fault]]\nkind = \"controller.loss\"\nstart_s = 0.3\nduration_s = 0.05\n",
    );
    let o = run(&iface, &dir, &sc, &[], &["--lift-off"]);
    o.check_bookkeeping(9000);
    o.check_events_logged();
    let s = &o.s;
    let t = o.trip(0);
    assert_eq!(s["watchdog_trips"], 1, "{s}");
    assert_eq!(t["cause"], "command_timeout");
    // Under the loss the controller still answers and lock-step keeps pace with it: the trip
    // comes at its step exactly, with no wait timed out.
    assert_eq!(o.timeouts(), 0, "{s}");
    at_step(
        "trip",
        u(&t["step"]),
        1601,
        o.timeouts().saturating_sub(100),
    );
    let trip = u(&t["step"]);
    let released = t["released_step"].as_u64().expect("released");
    assert!(
        released > 1750,
        "released at {released}, before the loss ended"
    );
    assert_eq!(s["supervision"]["state_end"], "armed");
    let safe_s = t["safe_s"].as_f64().unwrap();
    assert!((safe_s - (released - trip) as f64 / RATE_HZ).abs() < 1e-9);
    let sup = o.col("supervisor");
    let rearming: Vec<usize> = (0..sup.len()).filter(|&k| sup[k] == 3.0).collect();
    assert!(!rearming.is_empty(), "never in `rearming`");
    let step = o.col("step");
    assert!(rearming
        .iter()
        .all(|&k| (trip as f64..=released as f64 + 1.0).contains(&step[k])));
    assert!(sup[o.row(released + 1)] == 1.0, "armed after the release");
    let ev = &s["faults"]["events"];
    assert_eq!(
        (ev[0]["step"].as_u64(), ev[0]["active"].as_bool()),
        (Some(1500), Some(true))
    );
    assert_eq!(
        (ev[1]["step"].as_u64(), ev[1]["active"].as_bool()),
        (Some(1750), Some(false))
    );
    assert!(u(&s["faults"]["faults"][0]["frames_ignored"]) > 200);
    let x = *o.col("sensor_upper_x").last().unwrap();
    assert!(x.abs() < 50e-6, "re-lifted: {x} m");
    assert_eq!(o.controller_stopped()["fields"]["rearms"], 1);
    // The re-arm request is logged with its step: after the trip and before the release
    // (which needs `--rearm-frames` (10) fresh command frames — in fewer steps when late
    // answers land together in one period, as they can in the safe state's short waits inside
    // UML), and the first `rearming` row is the next step's.
    let rearm = o.logged("supervision: re-arm requested at");
    assert_eq!(rearm.len(), 1, "{:?}", o.log);
    let rearm_step = u(&rearm[0]["fields"]["step"]);
    assert!(
        rearm_step > trip && rearm_step < released,
        "re-arm at {rearm_step}"
    );
    assert_eq!(step[rearming[0]] as u64, rearm_step + 1);
}

/// The same loss with `--release auto` and a controller that ignores the status frame
/// (`--no-rearm`): fresh commands alone release the trip. After the loss (steps 1501 … 1750
/// ignored) the commands are fresh from the second one (the first jumped by 250: out of
/// sequence), but the heartbeat was lost at 1701: its first frame after the loss (answering
/// frame 1800) jumped too, the second (frame 1850) is fresh — the release waits for it: step
/// 1850 in-process, with the controller's thread on time. Here the answers in the safe state
/// come late (the loop waits at most one 0.2 ms period for them there; inside a loaded
/// user-mode kernel they were seen 10–23 steps late): a heartbeat that answers a frame of the
/// loss then arrives after it and the next one is in sequence sooner (release earlier, seen at
/// 1810), or the answer to frame 1850 arrives later (seen at 1873). Never before the 10 fresh
/// commands after the loss (1760); at most 50 steps (one heartbeat) late. No `rearming` state.
#[test]
fn an_auto_trip_is_released_by_fresh_commands_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("auto") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-auto");
    let sc = lift_off(
        &dir,
        0.5,
        "[[fault]]\nkind = \"controller.loss\"\nstart_s = 0.3\nduration_s = 0.05\n",
    );
    let o = run(
        &iface,
        &dir,
        &sc,
        &["--release", "auto"],
        &["--lift-off", "--no-rearm"],
    );
    o.check_bookkeeping(2500);
    o.check_events_logged();
    let t = o.trip(0);
    assert_eq!(t["cause"], "command_timeout", "{}", o.s);
    at_step(
        "trip",
        u(&t["step"]),
        1601,
        o.timeouts().saturating_sub(100),
    );
    let released = t["released_step"].as_u64().expect("released");
    assert!(
        (1760..=1900).contains(&released),
        "released at step {released}, expected 1760 ..= 1900"
    );
    assert!(o.col("supervisor").iter().all(|s| *s != 3.0));
    assert_eq!(o.s["supervision"]["state_end"], "armed");
}

/// Vertical rotor, `--safe-state land`, the controller lost for good at 0.6 s (it keeps
/// answering, the emulator ignores it): trip at step 3101 (last fresh at 3000 + 100 + 1);
/// control currents 0 at once; the bias of the last command held until both touchdown bearings
/// touch (mask 0b11; the negative stiffness pulls the rotor over), before the 1 s hold limit;
/// then ramped to zero over 0.2 s (`--bias-ramp-s 0.2`; in-process 0.5 s, shortened here
/// because each safe-state step costs about 1 ms inside UML): half after 500 steps, zero after
/// 1005 (the supervisor sees the contact of the frame before). With the controller deaf from
/// 3000 on, everything after is the plant's own: the landing (step 3828 here) is deterministic,
/// well inside the 1.0 s run. And in lock-step throughout: the deaf emulator still waits for
/// each of the controller's answers (it ignores what they say), before the trip and in the
/// safe state, and no wait times out.
#[test]
fn vertical_land_holds_the_bias_until_landed_then_ramps_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("land") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-land");
    let sc = lift_off(
        &dir,
        1.0,
        "[[fault]]\nkind = \"controller.loss\"\nstart_s = 0.6\n",
    );
    let o = run(
        &iface,
        &dir,
        &sc,
        &[
            "--safe-state",
            "land",
            "--land-hold-s",
            "1.0",
            "--bias-ramp-s",
            "0.2",
        ],
        &["--lift-off"],
    );
    o.check_bookkeeping(5000);
    o.check_events_logged();
    let trip = u(&o.trip(0)["step"]);
    at_step("trip", trip, 3101, o.timeouts().saturating_sub(100));
    assert_eq!(o.s["safe_state"], "land");
    let bias = o.col("bias_upper");
    let td = o.col("touchdown");
    let step = o.col("step");
    let b0 = bias[o.row(trip - 1)];
    assert!(b0 > 1.0, "bias before the trip {b0} A");
    assert_eq!(bias[o.row(trip + 1)], b0, "bias held at the trip");
    for k in o.rows(trip + 1, 5001) {
        assert_eq!(
            o.col("command_lower_y")[k],
            0.0,
            "control current at row {k}"
        );
    }
    let landed = (o.row(trip)..step.len())
        .find(|&k| td[k] as u32 == 0b11)
        .expect("the rotor never landed on both touchdown bearings");
    let landed_step = step[landed] as u64;
    assert!(landed_step < trip + 5000, "landed at {landed_step}");
    assert_eq!(bias[landed - 1], b0, "held until landed");
    let half = bias[o.row(landed_step + 500)] / b0;
    assert!((half - 0.5).abs() < 0.01, "{half}");
    assert!(bias[o.row(landed_step + 400)] > 0.0, "still ramping");
    assert_eq!(bias[o.row(landed_step + 1005)], 0.0);
    assert_eq!(o.timeouts(), 0, "{}", o.s);
    assert!(u(&o.s["ignored_answers"]) >= 5000 - 3001, "{}", o.s);
}

/// The controller is killed (SIGKILL) after its 2000th answer: the watchdog trips within
/// 20 ms of loop time (100 steps, plus the few the killed process had answered before it
/// died), the safe state applies, and the loop keeps stepping to the end. Lock-step takes
/// the controller for gone at the first answer that does not come within the timeout (one
/// timeout, 1 s by default) and then steps on without waiting for it: the rest of the run
/// costs no wait per step.
#[test]
fn a_killed_controller_costs_one_timeout_and_the_loop_steps_on() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("paced") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-paced");
    let sc = lift_off(&dir, 1.0, "");
    let mut c = controller(&iface, &dir, &["--lift-off", "--progress-every", "500"]);
    let mut e = emulator(&iface, &dir, &sc, &[]);
    wait_line(
        &c.stdout,
        "`answered 2000`",
        |l| l == "answered 2000",
        Some(&mut e.proc),
    );
    c.proc.signal(libc::SIGKILL);
    let _ = c.proc.wait_exit("the killed controller");
    let o = e.finish();
    o.check_bookkeeping(5000);
    o.check_events_logged();
    let t = o.trip(0);
    assert_eq!(t["cause"], "command_timeout", "{}", o.s);
    let trip = u(&t["step"]);
    assert!((2100..2200).contains(&trip), "tripped at {trip}");
    assert!(t["released_step"].is_null());
    assert_eq!(o.timeouts(), 1, "{}", o.s);
    // From the killed controller's last answer (2000 … 2100, 100 steps before the trip) on,
    // every step but the one that timed out went without a wait.
    let silent = u(&o.s["lockstep_silent_steps"]);
    assert!(
        (4899 - trip..=4999 - trip + 100).contains(&silent),
        "{silent} steps without waiting, trip at {trip}"
    );
}

/// SIGTERM while the emulator waits in lock-step: the controller is frozen (SIGSTOP) after
/// 1000 answers and the emulator, with a 60 s lock-step timeout, waits for an answer; once
/// two consecutive status lines show the same step count it is known to wait; SIGTERM then
/// ends the run within a few seconds (the wait checks the stop flag every 20 ms; bound 15 s,
/// far below the 60 s wait) with exit 0, a summary ending `stopped`, and whole telemetry
/// rows, one per step done.
#[test]
fn sigterm_during_a_lockstep_wait_ends_the_run_with_a_summary() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("sigterm") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("sup-sigterm");
    let sc = lift_off(&dir, 10.0, "");
    let c = controller(&iface, &dir, &["--lift-off", "--progress-every", "1000"]);
    let mut e = emulator(&iface, &dir, &sc, &["--lockstep-timeout-ms", "60000"]);
    wait_line(
        &c.stdout,
        "`answered 1000`",
        |l| l == "answered 1000",
        Some(&mut e.proc),
    );
    c.proc.signal(libc::SIGSTOP);
    let steps_of = |l: &str| -> Option<u64> {
        let v: serde_json::Value = serde_json::from_str(l).ok()?;
        let m = v["fields"]["message"].as_str()?;
        m.strip_prefix("steps ")?.split(' ').next()?.parse().ok()
    };
    let mut last = None;
    let stalled = wait_line(
        &e.log,
        "two status lines with the same step count",
        |l| {
            let n = steps_of(l);
            let same = n.is_some() && n == last;
            if n.is_some() {
                last = n;
            }
            same
        },
        None,
    );
    e.proc.signal(libc::SIGTERM);
    let t0 = Instant::now();
    let status = e.proc.wait_exit("amb-hil run after SIGTERM");
    let took = t0.elapsed();
    assert!(status.success(), "{status}");
    assert!(
        took < Duration::from_secs(15).min(WAIT),
        "SIGTERM took {took:?} (waiting at {stalled})"
    );
    let o = e.finish();
    assert_eq!(o.s["ended_by"], "stopped", "{}", o.s);
    let steps = o.steps();
    assert_eq!(Some(steps), steps_of(&stalled), "stopped where it waited");
    assert!(steps >= 1000, "{steps}");
    o.check_rows();
    assert_eq!(o.s["telemetry_rows"], steps);
    assert_eq!(o.logged("SIGTERM received").len(), 1, "{:?}", o.log);
    c.proc.signal(libc::SIGCONT);
}
