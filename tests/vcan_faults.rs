//! Fault injection over a real virtual CAN interface, through the binaries: each shipped
//! scenario of `hil/scenarios/faults/` (one per fault class) run by `amb-hil run --lockstep
//! --scenario` against the `amb-hil controller` process on vcan0. The same scenarios run
//! in-process in `tests/faults_loop.rs`; here each one is checked end to end: the run ends by
//! its duration, every fault activates once at its step (summary event log, telemetry
//! `faults_active`, the emulator's log), each class's own figures, and the bookkeeping — one
//! whole telemetry row per step (`amb-hil run` writes every step by default, whatever the
//! scenario's `[output] decimation`), nothing dropped, every frame in `traffic.log`.
//!
//! Lock-step makes the figures the in-process ones: the emulator steps when the answer to its
//! newest frame has arrived, so the seeded faults (drop share, noise) and the plant see the
//! same steps. Exact in-process figures are asserted exactly. What a separate process changes
//! is said where it matters: the controller starts on its own, so frame 0 may be re-sent
//! before its first answer (the frame count takes the re-sends from the traffic log); a fault
//! that keeps the controller from answering (a dropped, late, corrupted or stopped sensor
//! frame, a deaf emulator) costs one 5 ms lock-step timeout per step, counted.

#[path = "support/fault_expect.rs"]
mod fault_expect;
#[path = "support/vcan_procs.rs"]
mod vcan_procs;

mod common;

use vcan_procs::{bus, repo, run, workdir, Outcome, RATE_HZ};

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

/// Runs the shipped scenario `hil/scenarios/faults/{class}.toml`.
fn shipped(iface: &str, class: &str, ctrl: &[&str]) -> Outcome {
    let dir = workdir(&format!("faults-{class}"));
    let sc = repo(&format!("hil/scenarios/faults/{class}.toml"));
    run(iface, &dir, &sc, &[], ctrl)
}

/// What every fault run satisfies: the bookkeeping of `steps` steps, `faults` faults each
/// activated exactly once, each activation (and end) an event in the summary and counted in
/// the log, and `faults_active` in the telemetry set exactly in the rows of the fault's window
/// (the row of step k carries the mask of the frame sent at step k: faults of step k − 1 on,
/// so bit i is set in the rows on + 1 … off).
fn common_checks(o: &Outcome, steps: u64, faults: usize) {
    o.check_bookkeeping(steps);
    o.check_events_logged();
    let f = o.s["faults"]["faults"].as_array().unwrap();
    assert_eq!(f.len(), faults, "{}", o.s["faults"]);
    let active = o.col("faults_active");
    let step = o.col("step");
    for (i, x) in f.iter().enumerate() {
        assert_eq!(x["activations"], 1, "fault {i}: {x}");
        let (on, off) = o.window(i);
        let off = off.unwrap_or(u64::MAX - 1);
        for k in 0..step.len() {
            let s = step[k] as u64;
            let bit = (active[k] as u64) >> i & 1 == 1;
            assert_eq!(
                bit,
                s > on && s <= off,
                "fault {i} ({}) bit at step {s}, window {on} … {off}",
                x["name"]
            );
        }
    }
}

/// Sensor faults (`sensors.toml`, 4 s): each changes the reading the controller receives
/// (`sent_*`) and only that, in its window: +20 µm offset on upper x from 0.5 s (steps 2500 …
/// 4000); a 5 µm rms noise burst on lower x (rms within 5 %, 1500 seeded samples); gain 0.8
/// on upper y; lower x held (dropout) while the rotor moves; upper saturated at ±30 µm; lower
/// y sign flipped; upper x stuck at 0. Outside every window the controller receives the plant's
/// reading exactly. No trip.
#[test]
fn sensor_faults_change_the_reading_sent_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("sensors") else {
        return;
    };
    let _bus = bus();
    let o = shipped(&iface, "sensors", &[]);
    common_checks(&o, 20_000, 7);
    let (ux, us) = (o.col("sensor_upper_x"), o.col("sent_upper_x"));
    let (uy, uys) = (o.col("sensor_upper_y"), o.col("sent_upper_y"));
    let (lx, lxs) = (o.col("sensor_lower_x"), o.col("sent_lower_x"));
    let (ly, lys) = (o.col("sensor_lower_y"), o.col("sent_lower_y"));
    let win = |i| {
        let (a, b) = o.window(i);
        o.rows(a + 1, b.unwrap() + 1)
    };
    assert_eq!(o.window(0), (2500, Some(4000)), "0.5 s … 0.8 s at 5 kHz");
    for k in win(0) {
        assert!((us[k] - ux[k] - 20e-6).abs() < 1e-12, "offset at row {k}");
    }
    let d: Vec<f64> = win(1).iter().map(|&k| lxs[k] - lx[k]).collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    assert!((rms / 5e-6 - 1.0).abs() < 0.05, "noise rms {rms}");
    for k in win(2) {
        assert!((uys[k] - 0.8 * uy[k]).abs() < 1e-15, "gain at row {k}");
    }
    let held = win(3);
    assert!(
        held.iter().all(|&k| lxs[k] == lxs[held[0]]),
        "dropout holds"
    );
    assert!(
        held.iter().any(|&k| lx[k] != lx[held[0]]),
        "while the rotor moves"
    );
    for k in win(4) {
        assert!(
            us[k].abs() <= 30e-6 && uys[k].abs() <= 30e-6,
            "saturation at row {k}"
        );
    }
    for k in win(5) {
        assert_eq!(lys[k], -ly[k], "sign at row {k}");
    }
    for k in win(6) {
        assert_eq!(us[k], 0.0, "stuck at row {k}");
    }
    let all: Vec<(u64, u64)> = (0..7)
        .map(|i| {
            let (a, b) = o.window(i);
            (a, b.unwrap())
        })
        .collect();
    let step = o.col("step");
    for k in 0..step.len() {
        let s = step[k] as u64;
        if all.iter().all(|&(a, b)| s <= a || s > b) {
            assert_eq!(
                (us[k], uys[k], lxs[k], lys[k]),
                (ux[k], uy[k], lx[k], ly[k]),
                "row {k}"
            );
        }
    }
    assert_eq!(o.s["watchdog_trips"], 0);
}

/// Bus faults (`bus.toml`, 3.6 s) on the frames the emulator sends, each one's
/// `frames_affected`: 20 % of the 1500 EMU_LOOP of 0.3 s dropped (within 4 points; the draw is
/// seeded); all 1500 of 0.3 s delayed by 2 periods; 500 duplicated (0.1 s); 50 counter jumps
/// and 50 bad CRCs (10 ms each); 4 babble frames per period for 0.3 s; 200 EMU_LOOP not sent
/// (40 ms stop) — the controller, deprived of sensor frames, stops answering and the watchdog
/// trips 100 … 110 steps into the stop. The emulator's frames out: one EMU_LOOP per step and
/// frame 0 (with its re-sends, counted in traffic.log), one EMU_STATUS per 50 steps and at 0,
/// plus duplicates and babble, minus dropped and stopped frames and the 2 still in the delay
/// line at its end — exactly. Lock-step knows which periods' EMU_LOOP left intact: those
/// dropped, corrupted or stopped, and the 2 periods at the delay's start with nothing leaving
/// the delay line, have no answer to wait for (`lockstep_unawaited`); every other period
/// waits for the answer echoing the counter its frame carried (delayed or jumped), and no
/// wait times out.
#[test]
fn bus_faults_count_every_frame_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("bus") else {
        return;
    };
    let _bus = bus();
    let o = shipped(&iface, "bus", &[]);
    common_checks(&o, 18_000, 7);
    let s = &o.s;
    let f = |i: usize| u(&s["faults"]["faults"][i]["frames_affected"]);
    fault_expect::bus_frames_affected(s);
    let (stop, _) = o.window(6);
    let t = o.trip(0);
    assert_eq!(t["cause"], "command_timeout", "{s}");
    let trip = u(&t["step"]);
    assert!(
        (stop + 100..stop + 110).contains(&trip),
        "trip at {trip}, stop at {stop}"
    );
    // Frame 0 and its re-sends: the first line of traffic.log and its copies (same lock-step
    // timestamp, same data).
    let traffic = o.traffic();
    let sends_of_frame0 = traffic.iter().filter(|l| **l == traffic[0]).count() as u64;
    let steps = o.steps();
    let expected = steps + sends_of_frame0 + (steps / 50 + 1) + f(2) + f(5) - f(0) - f(6) - 2;
    assert_eq!(u(&s["frames_out"]), expected, "{s}");
    assert_eq!(s["send_failures"], 0);
    assert_eq!(o.timeouts(), 0, "{s}");
    assert_eq!(u(&s["lockstep_unawaited"]), f(0) + f(4) + f(6) + 2, "{s}");
}

/// Coil and amplifier faults (`amplifiers.toml`, 3.5 s) act on the coil currents the
/// emulator measures and reports: with the upper x + coil open only the − coil pulls, the
/// control current −i₋/2 ≤ 0; a dead amplifier's current freewheels to zero within 2 ms
/// (L/R of the RSM coils); a 2 A limit on both coils keeps |i_c| = |i₊ − i₋|/2 ≤ 1 A; the
/// supply sag runs 2.8 s … 3.3 s (steps 14000 … 16500). The bounds allow the current sensor's
/// noise (1.4 mA rms on i_c): 10 mA.
#[test]
fn amplifier_faults_act_on_the_coil_currents_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("amplifiers") else {
        return;
    };
    let _bus = bus();
    let o = shipped(&iface, "amplifiers", &[]);
    common_checks(&o, 17_500, 4);
    let (a, b) = o.window(0);
    let ux = o.col("current_upper_x");
    for k in o.rows(a + 2, b.unwrap() + 1) {
        assert!(
            ux[k] <= 10e-3,
            "upper x control current {} with its + coil open",
            ux[k]
        );
    }
    let (a, b) = o.window(1);
    let ly = o.col("current_lower_y");
    let worst = o
        .rows(a + 10, b.unwrap() + 1)
        .iter()
        .map(|&k| ly[k].abs())
        .fold(0.0, f64::max);
    assert!(worst < 10e-3, "dead amplifier still drives: {worst} A");
    let (a, b) = o.window(2);
    for n in ["upper_x", "upper_y", "lower_x", "lower_y"] {
        let c = o.col(&format!("current_{n}"));
        for k in o.rows(a + 2, b.unwrap() + 1) {
            assert!(
                c[k].abs() <= 1.0 + 10e-3,
                "{n}: {} A with both coils at ≤ 2 A",
                c[k]
            );
        }
    }
    assert_eq!(o.window(3), (14_000, Some(16_500)));
    assert_eq!(o.s["watchdog_trips"], 0);
}

/// Mechanical faults (`mechanics.toml`, 4 s, run-up 10 → 14 Hz at 1 Hz/s): the part loss
/// starts when the rotor passes 12 Hz — 2.0 s, step 10 000, within the drive's lag of 30
/// steps; the recorded base series (`quake.csv`, 0.6 s) starts at 2.6 s and ends with its last
/// row; the 2 kN, 2 ms shock at 0.5 s moves the upper sensor by more than twice what it moved
/// in the 0.2 s before. The telemetry's speed passes 12 Hz where the part loss starts.
#[test]
fn mechanical_faults_start_by_time_and_by_speed_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("mechanics") else {
        return;
    };
    let _bus = bus();
    let o = shipped(&iface, "mechanics", &[]);
    common_checks(&o, 20_000, 5);
    let (loss, _) = o.window(1);
    assert!((9_990..10_020).contains(&loss), "part loss at step {loss}");
    let speed = o.col("speed");
    let k = o.row(loss);
    assert!(
        speed[k] >= 12.0 - 1e-9 && speed[k - 1] < 12.0 + 0.01,
        "{} Hz",
        speed[k]
    );
    let (a, b) = o.window(3);
    assert_eq!(a, 13_000);
    assert_eq!(
        b.unwrap() - a,
        (0.6 * RATE_HZ) as u64,
        "the series lasts 0.6 s"
    );
    let ux = o.col("sensor_upper_x");
    let amp = |from, to| {
        o.rows(from, to)
            .iter()
            .map(|&k| ux[k].abs())
            .fold(0.0, f64::max)
    };
    let (before, after) = (amp(1500, 2500), amp(2500, 3500));
    assert!(after > 2.0 * before + 1e-6, "shock: {before} → {after} m");
    assert_eq!(o.s["watchdog_trips"], 0);
}

/// Controller loss (`controller.toml`, 4 s, lift-off at 5 Hz): the emulator ignores the
/// controller from 1.5 s for 100 ms (steps 7500 … 8000, every frame counted as ignored: at
/// least 500 loop commands); the watchdog trips 100 steps after the last fresh command, at
/// 7601 (`command_timeout`); the safe state holds (no control current) until the release; the controller
/// process sees the trip in EMU_STATUS and re-arms (its log says `rearms=1`); the emulator
/// releases after the loss, and the controller lifts off again: centred within 50 µm at the
/// end.
#[test]
fn controller_loss_trips_and_the_controller_process_rearms() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("controller") else {
        return;
    };
    let _bus = bus();
    let o = shipped(&iface, "controller", &["--lift-off"]);
    common_checks(&o, 20_000, 1);
    assert_eq!(o.window(0), (7500, Some(8000)));
    let t = o.trip(0);
    assert_eq!(t["cause"], "command_timeout", "{}", o.s);
    let trip = u(&t["step"]);
    let slack = o.timeouts().saturating_sub(100);
    assert!((7601..=7601 + slack).contains(&trip), "trip at {trip}");
    let released = t["released_step"].as_u64().expect("released");
    assert!(released > 8000, "released at {released}");
    assert_eq!(o.s["watchdog_trips"], 1);
    assert!(u(&o.s["faults"]["faults"][0]["frames_ignored"]) >= 500);
    for k in o.rows(trip + 1, released + 1) {
        assert_eq!(
            o.col("command_upper_y")[k],
            0.0,
            "safe state: no control at row {k}"
        );
        assert_eq!(o.col("watchdog")[k], 1.0, "row {k}");
    }
    let x = *o.col("sensor_upper_x").last().unwrap();
    assert!(x.abs() < 50e-6, "re-lifted: {x} m");
    assert_eq!(o.controller_stopped()["fields"]["rearms"], 1);
}
