//! The real-time runtime (I/O shell): one emulator loop that plays the rotor, its sensors and
//! coil amplifiers against an AMB controller over a [`Transport`]. The physics core
//! (`plant`, `rotor`, `control`) never depends on this module.
//!
//! One period, in this fixed order ([`Emulator::cycle`]):
//! drain the command frames that arrived (non-blocking, at most `drain_max`) →
//! [`RxSet::accept`] (newest value per signal wins) → axis commands (or the watchdog's safe
//! state) → plant step (the drive follows the commanded speed, or the scenario's profile) →
//! fault check → [`EmulatorValues::fill`] + [`TxSet::encode`] → send (non-blocking, failures
//! counted) → counters and telemetry (`try_send` only) → sleep to the next absolute deadline,
//! or, in lock-step, wait for the controller's answer to the frame just sent.
//!
//! Time is integer: the step count and ns. After [`Emulator::start`] the loop does not allocate
//! (`tests/runtime_no_alloc.rs`).

pub mod clock;
pub mod histogram;
pub mod notify;
pub mod peer;
pub mod rt;
pub mod service;
pub mod writer;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crate::can::candump::Frame;
use crate::can::mapping::{EmulatorValues, RxOutcome, RxSet, RxStats, TxSet};
use crate::can::traffic_log::{Direction as LogDir, LogRecord};
use crate::can::transport::{RxEvent, Transport};
use crate::config::Rig;
use crate::plant::{AxisCommand, Plant, PlantFault, PlantInput};
use crate::sim::{Scenario, Simulation};
use crate::{Error, Result};
use clock::{Clock, Deadline, OverrunPolicy};
use histogram::{Histogram, Percentiles};
use writer::{Sinks, TelemetryRow, MAX_COLUMNS};

/// What the watchdog applies when the controller falls silent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeState {
    /// Coil control currents and bias zero: no magnetic force; the rotor drops onto the
    /// touchdown bearings under gravity (horizontal rigs) or floats free (vertical rigs).
    Zero,
    /// Control currents zero, bias kept: the biased magnets' negative stiffness pulls the
    /// rotor onto the touchdown bearings (what a dead controller with live amplifiers does).
    HoldBias,
}

impl std::str::FromStr for SafeState {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "zero" => Ok(SafeState::Zero),
            "hold-bias" => Ok(SafeState::HoldBias),
            _ => Err(format!("`{s}` is not a safe state (zero, hold-bias)")),
        }
    }
}

/// Settings of one run of the loop.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    /// Loop (plant step) rate, Hz.
    pub rate_hz: f64,
    /// Steps to run (0: until stopped).
    pub steps: u64,
    /// Lock-step (virtual time): advance only on the controller's matching answer.
    pub lockstep: bool,
    /// Lock-step: give up waiting for an answer after this long (counted), ns.
    pub lockstep_timeout_ns: u64,
    /// Lock-step: how long to wait for the controller's first answer before the first step, ns.
    pub peer_wait_ns: u64,
    /// Trip when no valid command frame came for this many steps (0: never).
    pub watchdog_steps: u64,
    /// What a trip applies.
    pub safe_state: SafeState,
    /// Overrun policy (real-time mode).
    pub overrun: OverrunPolicy,
    /// Most received events handled per drain.
    pub drain_max: usize,
    /// Crossover frequency for the phase cost of the loop delay, Hz.
    pub crossover_hz: f64,
    /// Drive speed profile (None: the drive follows the controller's DRIVE_CMD).
    pub speed_profile: Option<Scenario>,
    /// One telemetry row every this many steps.
    pub telemetry_every: u64,
}

impl LoopConfig {
    /// Defaults at `rate_hz`: real-time, 20 ms watchdog, 100 ms lock-step timeout.
    pub fn new(rate_hz: f64) -> Self {
        LoopConfig {
            rate_hz,
            steps: 0,
            lockstep: false,
            lockstep_timeout_ns: 100_000_000,
            peer_wait_ns: 10_000_000_000,
            watchdog_steps: (0.020 * rate_hz).round() as u64,
            safe_state: SafeState::Zero,
            overrun: OverrunPolicy::Count,
            drain_max: 64,
            crossover_hz: 100.0,
            speed_profile: None,
            telemetry_every: 1,
        }
    }
}

/// Counters the status reporter reads while the loop runs (relaxed atomics).
#[derive(Debug, Default)]
pub struct Live {
    /// Steps done.
    pub steps: AtomicU64,
    /// Overruns.
    pub overruns: AtomicU64,
    /// Wake-up latency p99 so far, ns (updated every 1024 steps).
    pub latency_p99_ns: AtomicU64,
    /// Frames received.
    pub frames_in: AtomicU64,
    /// Frames sent.
    pub frames_out: AtomicU64,
    /// Watchdog trips.
    pub watchdog_trips: AtomicU64,
    /// Set when the loop has finished.
    pub done: AtomicBool,
}

/// Matches the controller's `EchoCounter` to the loop frames sent: send time per 8-bit
/// counter value, the counter the loop waits for in lock-step.
#[derive(Debug, Clone)]
pub struct EchoMatcher {
    sent_ns: [u64; 256],
    expected: Option<u8>,
}

impl Default for EchoMatcher {
    fn default() -> Self {
        EchoMatcher {
            sent_ns: [u64::MAX; 256],
            expected: None,
        }
    }
}

impl EchoMatcher {
    /// A loop frame with rolling counter `counter` left at `now_ns`.
    pub fn sent(&mut self, counter: u8, now_ns: u64) {
        self.sent_ns[usize::from(counter)] = now_ns;
        self.expected = Some(counter);
    }

    /// A command echoing `echo` arrived at `now_ns`: (answers the newest frame, loop delay in
    /// ns if the frame's send time is known — once per frame).
    pub fn answered(&mut self, echo: u8, now_ns: u64) -> (bool, Option<u64>) {
        let slot = &mut self.sent_ns[usize::from(echo)];
        let tau = (*slot != u64::MAX).then(|| now_ns.saturating_sub(*slot));
        *slot = u64::MAX;
        (self.expected == Some(echo), tau)
    }

    /// The counter the loop waits for.
    pub fn expected(&self) -> Option<u8> {
        self.expected
    }
}

/// Receive counters, for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RxStatsReport {
    /// Frames accepted.
    pub accepted: u64,
    /// Unknown ids (ignored).
    pub unknown_ids: u64,
    /// Wrong classic/FD kind or remote frames.
    pub wrong_kind: u64,
    /// Wrong length.
    pub wrong_length: u64,
    /// Bad CRC.
    pub bad_crc: u64,
    /// Rolling-counter jumps.
    pub counter_gaps: u64,
    /// Frames estimated lost from the jumps.
    pub frames_missed: u64,
    /// Repeated counters.
    pub counter_duplicates: u64,
}

impl From<RxStats> for RxStatsReport {
    fn from(s: RxStats) -> Self {
        RxStatsReport {
            accepted: s.accepted,
            unknown_ids: s.unknown_id,
            wrong_kind: s.wrong_kind,
            wrong_length: s.wrong_length,
            bad_crc: s.bad_crc,
            counter_gaps: s.counter_gaps,
            frames_missed: s.frames_missed,
            counter_duplicates: s.duplicates,
        }
    }
}

/// The end-to-end loop delay τ: loop frame sent → the command echoing its counter seen by
/// the loop. In lock-step the loop waits on the bus, so τ is the controller's round trip; in
/// real time the loop looks at the bus once per period (at its start), so τ there is the
/// delay the plant actually sees, rounded up to the next period start.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct LoopDelay {
    /// τ, µs.
    pub tau_us: Percentiles,
    /// Age of the commands when applied, periods (0: they answer the newest frame).
    pub command_age_periods_max: u64,
    /// The crossover frequency of the phase cost, Hz.
    pub crossover_hz: f64,
    /// Phase-margin cost 360°·f_c·τ at the mean τ, degrees.
    pub phase_cost_deg: f64,
    /// The same at p99 τ, degrees.
    pub phase_cost_deg_p99: f64,
}

/// The figures of a run (`--summary FILE`).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Summary {
    /// Rig name.
    pub rig: String,
    /// Transport used.
    pub iface: String,
    /// Lock-step (virtual time).
    pub lockstep: bool,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Plant steps done.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time of the loop, s.
    pub wall_s: f64,
    /// Steps per wall second.
    pub steps_per_s: f64,
    /// Periods whose work ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped (`--overrun skip`).
    pub skipped_periods: u64,
    /// Wake-up latency (real-time mode), µs.
    pub latency_us: Percentiles,
    /// Work per period (drain to send), µs.
    pub compute_us: Percentiles,
    /// Frames received.
    pub frames_in: u64,
    /// Frames sent.
    pub frames_out: u64,
    /// Sends that failed (full queue, interface down).
    pub send_failures: u64,
    /// Bus error frames received.
    pub bus_errors: u64,
    /// Touchdown contacts begun.
    pub touchdown_contacts: u64,
    /// Touchdown contact bits at the end.
    pub touchdown_mask_end: u32,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Step of the first trip.
    pub watchdog_first_trip_step: Option<u64>,
    /// Safe state applied on a trip.
    pub safe_state: Option<SafeState>,
    /// Telemetry rows handed to the writer.
    pub telemetry_rows: u64,
    /// Telemetry rows dropped (writer channel full).
    pub telemetry_dropped: u64,
    /// Traffic records dropped (writer channel full).
    pub traffic_dropped: u64,
    /// Loop delay.
    pub loop_delay: LoopDelay,
    /// Lock-step waits that timed out.
    pub lockstep_timeouts: u64,
    /// Receive counters.
    pub rx: RxStatsReport,
    /// Plant fault that ended the run.
    pub fault: Option<String>,
    /// Why the run ended: `duration`, `stopped`, `fault`, `overruns`.
    pub ended_by: String,
    /// Real-time set-up obtained.
    pub rt: rt::RtReport,
}

/// The emulator: plant, CAN mapping and the loop's bookkeeping, sized at start-up.
pub struct Emulator {
    plant: Plant,
    tx: TxSet,
    rx: RxSet,
    values: EmulatorValues,
    frames: Box<[Frame]>,
    axes: Box<[AxisCommand]>,
    cfg: LoopConfig,
    period_ns: u64,
    columns: Vec<(String, &'static str)>,
    sensors: usize,
    bearings: usize,
    latency: Histogram,
    compute: Histogram,
    tau: Histogram,
    echo: EchoMatcher,
    deadline: Deadline,
    started: bool,
    t0_mono_ns: u64,
    t0_real_ns: u64,
    last_command_step: Option<u64>,
    tripped: bool,
    trips: u64,
    first_trip: Option<u64>,
    command_age_max: u64,
    frames_in: u64,
    frames_out: u64,
    send_failures: u64,
    bus_errors: u64,
    lockstep_timeouts: u64,
    telemetry_rows: u64,
    telemetry_dropped: u64,
    traffic_dropped: u64,
    contacts_at_start: u64,
    fault: Option<PlantFault>,
    speed_cmd_hz: f64,
    row: TelemetryRow,
    iface: String,
    rig_name: String,
}

/// Why [`Emulator::cycle`] says stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Keep going.
    No,
    /// The configured steps are done.
    Duration,
    /// The plant faulted.
    Fault,
}

impl Emulator {
    /// Builds the plant from the rig and the scenario's initial state (at rest on the touchdown
    /// bearings unless `levitated`), and the CAN sets from the rig's `[can]` mapping.
    pub fn new(rig: &Rig, scenario: &Scenario, cfg: LoopConfig, iface: &str) -> Result<Emulator> {
        let can = rig.can.as_ref().ok_or_else(|| Error::Config {
            file: rig.path.clone(),
            line: 0,
            key: "can".into(),
            message: "missing: the emulator needs a [can] section".into(),
        })?;
        if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
            return Err(Error::Usage(format!(
                "rate {} Hz is not positive",
                cfg.rate_hz
            )));
        }
        let mut rig = rig.clone();
        rig.loop_rate_hz = cfg.rate_hz;
        let sim = Simulation::new(&rig, scenario)?;
        let plant = sim.plant;
        let mapping = &can.mapping;
        let tx = TxSet::new(mapping, cfg.rate_hz, can.brs());
        let rx = RxSet::new(mapping);
        let sensors = mapping.sensors;
        let bearings = mapping.bearings;
        if plant.axes() != 2 * bearings {
            return Err(Error::Usage(format!(
                "the plant has {} AMB axes but the CAN mapping {} bearings: every bearing of a \
                 rig run over CAN must be an AMB",
                plant.axes(),
                bearings
            )));
        }
        let mut columns: Vec<(String, &'static str)> = vec![
            ("time".into(), "s"),
            ("step".into(), "1"),
            ("speed".into(), "Hz"),
            ("speed_command".into(), "Hz"),
        ];
        for s in &rig.sensors {
            columns.push((format!("sensor_{}_x", s.name), "m"));
            columns.push((format!("sensor_{}_y", s.name), "m"));
        }
        let bnames: Vec<&str> = rig.bearings.iter().map(|b| b.name.as_str()).collect();
        for a in 0..2 * bearings {
            let xy = if a % 2 == 0 { "x" } else { "y" };
            columns.push((format!("command_{}_{xy}", bnames[a / 2]), "A"));
        }
        for b in &bnames[..bearings] {
            columns.push((format!("bias_{b}"), "A"));
        }
        for a in 0..2 * bearings {
            let xy = if a % 2 == 0 { "x" } else { "y" };
            columns.push((format!("current_{}_{xy}", bnames[a / 2]), "A"));
        }
        columns.push(("touchdown".into(), "1"));
        columns.push(("watchdog".into(), "1"));
        if columns.len() > MAX_COLUMNS {
            return Err(Error::Usage(format!(
                "{} telemetry columns; at most {MAX_COLUMNS}",
                columns.len()
            )));
        }
        let period_ns = (1e9 / cfg.rate_hz).round() as u64;
        let contacts_at_start = plant.contacts_started();
        Ok(Emulator {
            frames: vec![
                Frame::classic(0, false, &[]).expect("empty frame");
                tx.max_frames().max(1)
            ]
            .into(),
            axes: vec![AxisCommand::default(); plant.axes()].into(),
            values: EmulatorValues::new(sensors, 2 * bearings),
            plant,
            tx,
            rx,
            period_ns,
            columns,
            sensors,
            bearings,
            // Wake-up latency: 100 ns buckets up to 10 ms; compute: same; τ: 1 µs up to 100 ms.
            latency: Histogram::new(100, 100_000),
            compute: Histogram::new(100, 100_000),
            tau: Histogram::new(1_000, 100_000),
            echo: EchoMatcher::default(),
            deadline: Deadline::new(0, period_ns),
            started: false,
            t0_mono_ns: 0,
            t0_real_ns: 0,
            last_command_step: None,
            tripped: false,
            trips: 0,
            first_trip: None,
            command_age_max: 0,
            frames_in: 0,
            frames_out: 0,
            send_failures: 0,
            bus_errors: 0,
            lockstep_timeouts: 0,
            telemetry_rows: 0,
            telemetry_dropped: 0,
            traffic_dropped: 0,
            contacts_at_start,
            fault: None,
            speed_cmd_hz: 0.0,
            row: TelemetryRow::default(),
            iface: iface.to_owned(),
            rig_name: rig.name.clone(),
            cfg,
        })
    }

    /// Telemetry CSV header: `name [unit]` per column.
    pub fn telemetry_header(&self) -> String {
        self.columns
            .iter()
            .map(|(n, u)| format!("{n} [{u}]"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Watchdog trips so far.
    pub fn watchdog_trips(&self) -> u64 {
        self.trips
    }

    /// Sends the initial outputs (step 0) and, in lock-step, waits for the controller's first
    /// answer (re-sending every lock-step timeout) before the first step.
    pub fn start(
        &mut self,
        t: &mut dyn Transport,
        clock: &dyn Clock,
        sinks: &mut Sinks,
        stop: &AtomicBool,
    ) -> Result<()> {
        self.t0_mono_ns = clock.now_ns();
        self.t0_real_ns = clock::realtime_ns();
        self.started = true;
        // One short blocking wait on this thread before anything is sent (nothing can be
        // there yet): a channel-backed transport sets up its per-thread wait context now, not
        // at the loop's first real wait (crossbeam allocates it lazily). A frame that does
        // come is kept for the first drain.
        t.wait_readable(1_000);
        self.send_outputs(t, clock, sinks);
        if self.cfg.lockstep {
            let until = self.t0_mono_ns + self.cfg.peer_wait_ns;
            loop {
                if self.wait_answer(t, clock, sinks, self.cfg.lockstep_timeout_ns) {
                    break;
                }
                if stop.load(Ordering::Relaxed) {
                    return Ok(());
                }
                if clock.now_ns() >= until {
                    return Err(Error::Run(format!(
                        "lock-step: no controller answered on {} within {:.1} s (start \
                         `amb-hil controller` on the same bus)",
                        self.iface,
                        self.cfg.peer_wait_ns as f64 / 1e9
                    )));
                }
                // Nobody listened yet: send the same frame again (same step and counter).
                self.resend_outputs(t, clock, sinks);
            }
        }
        self.deadline = Deadline::new(clock.now_ns(), self.period_ns);
        Ok(())
    }

    fn log_ts(&self, now_mono: u64) -> u64 {
        if self.cfg.lockstep {
            self.t0_real_ns + self.plant.step_count() * self.period_ns
        } else {
            self.t0_real_ns + now_mono.saturating_sub(self.t0_mono_ns)
        }
    }

    fn log(&mut self, sinks: &mut Sinks, dir: LogDir, frame: &Frame, now: u64) {
        if sinks.records_traffic() {
            let rec = LogRecord {
                timestamp_ns: self.log_ts(now),
                direction: dir,
                frame: *frame,
            };
            if !sinks.traffic(&rec) {
                self.traffic_dropped += 1;
            }
        }
    }

    /// Handles one received event; `true` when it is the command answering the newest frame.
    fn handle(&mut self, ev: RxEvent, now: u64, sinks: &mut Sinks) -> bool {
        let f = match ev {
            RxEvent::Frame(f) => f.frame,
            RxEvent::Error(_) => {
                self.bus_errors += 1;
                return false;
            }
        };
        self.frames_in += 1;
        self.log(sinks, LogDir::Rx, &f, now);
        let RxOutcome::Accepted { message, .. } = self.rx.accept(&f) else {
            return false;
        };
        if !self.rx.carries_commands(message) {
            return false;
        }
        let step = self.plant.step_count();
        self.last_command_step = Some(step);
        if self.tripped {
            self.tripped = false;
            tracing::info!(step, "watchdog: valid commands again, safe state released");
        }
        let Some(e) = self.rx.commands().echo_counter else {
            return false;
        };
        let e = (e & 0xFF) as u8;
        let (matched, tau) = self.echo.answered(e, now);
        if let Some(tau) = tau {
            self.tau.record(tau);
        }
        let age = u64::from((step as u8).wrapping_sub(e));
        self.command_age_max = self.command_age_max.max(age);
        matched
    }

    fn drain(&mut self, t: &mut dyn Transport, clock: &dyn Clock, sinks: &mut Sinks) -> bool {
        let mut matched = false;
        let max = self.cfg.drain_max;
        t.drain(max, &mut |ev| {
            let now = clock.now_ns();
            matched |= self.handle(ev, now, sinks);
        });
        matched
    }

    /// Lock-step: drains until the answer to the newest frame came or `timeout_ns` passed.
    fn wait_answer(
        &mut self,
        t: &mut dyn Transport,
        clock: &dyn Clock,
        sinks: &mut Sinks,
        timeout_ns: u64,
    ) -> bool {
        let until = clock.now_ns() + timeout_ns;
        loop {
            if self.drain(t, clock, sinks) {
                return true;
            }
            let now = clock.now_ns();
            if now >= until {
                return false;
            }
            t.wait_readable(until - now);
        }
    }

    fn send_outputs(&mut self, t: &mut dyn Transport, clock: &dyn Clock, sinks: &mut Sinks) {
        let out = self.plant.outputs();
        let mask = out.contact.iter().enumerate().fold(0u32, |m, (i, c)| {
            if c.normal_n > 0.0 {
                m | 1 << i
            } else {
                m
            }
        });
        let faults = u32::from(self.tripped) | if self.fault.is_some() { 0x10 } else { 0 };
        self.values.fill(
            &out.displacement,
            &out.coil_current,
            self.plant.speed_rad_s(),
            self.plant.angle_rad(),
            self.plant.step_count(),
            mask,
            faults,
        );
        let n = self.tx.encode(&self.values, &mut self.frames).frames;
        self.transmit(n, t, clock, sinks);
    }

    fn resend_outputs(&mut self, t: &mut dyn Transport, clock: &dyn Clock, sinks: &mut Sinks) {
        // The frames of the last encode are still in `frames`; only the loop frames are resent.
        let n = self.frames.len().min(1);
        self.transmit(n, t, clock, sinks);
    }

    fn transmit(&mut self, n: usize, t: &mut dyn Transport, clock: &dyn Clock, sinks: &mut Sinks) {
        let counter = self.plant.step_count() as u8;
        for i in 0..n {
            let f = self.frames[i];
            let now = clock.now_ns();
            match t.send(&f) {
                crate::can::transport::SendOutcome::Sent => self.frames_out += 1,
                _ => self.send_failures += 1,
            }
            if i == 0 {
                self.echo.sent(counter, now);
            }
            self.log(sinks, LogDir::Tx, &f, now);
        }
    }

    fn telemetry(&mut self, sinks: &mut Sinks) {
        if !sinks.records_telemetry() {
            return;
        }
        if self.cfg.telemetry_every > 1 && self.plant.step_count() % self.cfg.telemetry_every != 0 {
            return;
        }
        let r = &mut self.row;
        let mut i = 0;
        let mut push = |v: f64| {
            r.values[i] = v;
            i += 1;
        };
        push(self.plant.time_s());
        push(self.plant.step_count() as f64);
        push(self.plant.speed_rad_s() / std::f64::consts::TAU);
        push(self.speed_cmd_hz);
        for d in self.values.displacement_m.iter().take(2 * self.sensors) {
            push(*d);
        }
        for a in self.axes.iter() {
            push(a.control_a);
        }
        for b in 0..self.bearings {
            push(self.axes[2 * b].bias_a);
        }
        for c in self.values.control_current_a.iter() {
            push(*c);
        }
        push(f64::from(self.values.touchdown_mask));
        push(f64::from(u8::from(self.tripped)));
        r.len = i as u8;
        if sinks.telemetry(r) {
            self.telemetry_rows += 1;
        } else {
            self.telemetry_dropped += 1;
        }
    }

    /// One period (see the module doc). Allocation-free.
    pub fn cycle(
        &mut self,
        t: &mut dyn Transport,
        clock: &dyn Clock,
        sinks: &mut Sinks,
        live: &Live,
    ) -> Result<Stop> {
        let t_start = clock.now_ns();
        // 1–2. Command frames that arrived, newest value per signal wins.
        self.drain(t, clock, sinks);
        // Watchdog, in loop time (steps).
        let step = self.plant.step_count();
        if let Some(last) = self.last_command_step {
            if !self.tripped
                && self.cfg.watchdog_steps > 0
                && step.saturating_sub(last) > self.cfg.watchdog_steps
            {
                self.tripped = true;
                self.trips += 1;
                self.first_trip.get_or_insert(step);
                live.watchdog_trips.store(self.trips, Ordering::Relaxed);
                tracing::warn!(
                    step,
                    silent_steps = step - last,
                    safe_state = ?self.cfg.safe_state,
                    "watchdog: no valid command frame for {} ms of loop time; safe state applied",
                    self.cfg.watchdog_steps as f64 * 1e3 / self.cfg.rate_hz
                );
            }
        }
        // 3. Axis commands (the lag and the amplifiers are in the plant).
        if self.tripped {
            for a in self.axes.iter_mut() {
                a.control_a = 0.0;
                if self.cfg.safe_state == SafeState::Zero {
                    a.bias_a = 0.0;
                }
            }
        } else {
            self.rx.commands().axis_commands(&mut self.axes);
        }
        // 4. Plant step; the drive follows the profile or the commanded speed.
        let t_next = self.plant.time_s() + self.plant.step_s();
        self.speed_cmd_hz = match &self.cfg.speed_profile {
            Some(p) => p.speed_hz(t_next),
            None if self.tripped => 0.0,
            None => self.rx.commands().speed_command_rad_s() / std::f64::consts::TAU,
        };
        let result = self.plant.step(&PlantInput {
            axes: &self.axes,
            speed_command_rad_s: self.speed_cmd_hz * std::f64::consts::TAU,
        });
        // 5. Fault check.
        if let Err(f) = result {
            self.fault = Some(f);
            tracing::error!("plant fault: {f}; the run stops");
            return Ok(Stop::Fault);
        }
        // 6–7. Outputs → frames → bus.
        self.send_outputs(t, clock, sinks);
        // 8. Counters and telemetry.
        self.telemetry(sinks);
        let steps = self.plant.step_count();
        live.steps.store(steps, Ordering::Relaxed);
        live.frames_in.store(self.frames_in, Ordering::Relaxed);
        live.frames_out.store(self.frames_out, Ordering::Relaxed);
        if steps % 1024 == 0 {
            live.latency_p99_ns
                .store(self.latency.quantile_ns(0.99), Ordering::Relaxed);
        }
        let now = clock.now_ns();
        self.compute.record(now.saturating_sub(t_start));
        let done = self.cfg.steps > 0 && steps >= self.cfg.steps;
        // 9. Wait: for the answer (lock-step) or the next absolute deadline.
        if self.cfg.lockstep {
            if !done
                && !self.tripped
                && !self.wait_answer(t, clock, sinks, self.cfg.lockstep_timeout_ns)
            {
                self.lockstep_timeouts += 1;
            }
        } else {
            let end = self.deadline.finish_period(now, self.cfg.overrun);
            live.overruns
                .store(self.deadline.overruns, Ordering::Relaxed);
            if end.abort {
                return Err(Error::Run(format!(
                    "{} overruns (--overrun abort:{}): the loop cannot keep {} Hz here",
                    self.deadline.overruns, self.deadline.overruns, self.cfg.rate_hz
                )));
            }
            if !done {
                clock.sleep_until(self.deadline.next_ns);
                let woke = clock.now_ns();
                self.latency
                    .record(woke.saturating_sub(self.deadline.next_ns));
                self.deadline.advance();
            }
        }
        Ok(if done { Stop::Duration } else { Stop::No })
    }

    /// Runs [`Emulator::start`] and cycles until the steps are done, `stop` is set or the
    /// plant faults; returns the summary.
    pub fn run(
        &mut self,
        t: &mut dyn Transport,
        clock: &dyn Clock,
        sinks: &mut Sinks,
        stop: &AtomicBool,
        live: &Live,
    ) -> Result<Summary> {
        self.start(t, clock, sinks, stop)?;
        let ended = loop {
            if stop.load(Ordering::Relaxed) {
                break "stopped";
            }
            match self.cycle(t, clock, sinks, live) {
                Ok(Stop::No) => {}
                Ok(Stop::Duration) => break "duration",
                Ok(Stop::Fault) => break "fault",
                Err(e) => {
                    live.done.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            }
        };
        let mut s = self.summary(clock);
        s.ended_by = ended.into();
        Ok(s)
    }

    /// The figures so far.
    pub fn summary(&self, clock: &dyn Clock) -> Summary {
        let steps = self.plant.step_count();
        let wall_s = if self.started {
            clock.now_ns().saturating_sub(self.t0_mono_ns) as f64 / 1e9
        } else {
            0.0
        };
        let tau = self.tau.percentiles();
        let fc = self.cfg.crossover_hz;
        let mask = self
            .plant
            .outputs()
            .contact
            .iter()
            .enumerate()
            .fold(
                0u32,
                |m, (i, c)| if c.normal_n > 0.0 { m | 1 << i } else { m },
            );
        Summary {
            rig: self.rig_name.clone(),
            iface: self.iface.clone(),
            lockstep: self.cfg.lockstep,
            rate_hz: self.cfg.rate_hz,
            steps,
            simulated_s: self.plant.time_s(),
            wall_s,
            steps_per_s: if wall_s > 0.0 {
                steps as f64 / wall_s
            } else {
                0.0
            },
            overruns: self.deadline.overruns,
            skipped_periods: self.deadline.skipped,
            latency_us: self.latency.percentiles(),
            compute_us: self.compute.percentiles(),
            frames_in: self.frames_in,
            frames_out: self.frames_out,
            send_failures: self.send_failures,
            bus_errors: self.bus_errors,
            touchdown_contacts: self.plant.contacts_started() - self.contacts_at_start,
            touchdown_mask_end: mask,
            watchdog_trips: self.trips,
            watchdog_first_trip_step: self.first_trip,
            safe_state: (self.trips > 0).then_some(self.cfg.safe_state),
            telemetry_rows: self.telemetry_rows,
            telemetry_dropped: self.telemetry_dropped,
            traffic_dropped: self.traffic_dropped,
            loop_delay: LoopDelay {
                tau_us: tau,
                command_age_periods_max: self.command_age_max,
                crossover_hz: fc,
                phase_cost_deg: 360.0 * fc * tau.mean * 1e-6,
                phase_cost_deg_p99: 360.0 * fc * tau.p99 * 1e-6,
            },
            lockstep_timeouts: self.lockstep_timeouts,
            rx: (*self.rx.stats()).into(),
            fault: self.fault.map(|f| f.to_string()),
            ended_by: String::new(),
            rt: rt::RtReport::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn echo_matching_waits_for_the_newest_frame_and_measures_once() {
        let mut m = EchoMatcher::default();
        assert_eq!(m.expected(), None);
        m.sent(7, 1_000);
        m.sent(8, 2_000);
        // An answer to the older frame: not the match, but its delay counts.
        assert_eq!(m.answered(7, 2_500), (false, Some(1_500)));
        assert_eq!(m.answered(8, 2_600), (true, Some(600)));
        // The same answer again (a duplicate): matches, no second delay.
        assert_eq!(m.answered(8, 2_700), (true, None));
        // Wrap-around of the 8-bit counter.
        m.sent(255, 3_000);
        m.sent(0, 4_000);
        assert_eq!(m.answered(0, 4_100), (true, Some(100)));
        assert_eq!(m.answered(255, 4_200), (false, Some(1_200)));
    }

    #[test]
    fn policies_parse() {
        assert_eq!("zero".parse::<SafeState>(), Ok(SafeState::Zero));
        assert_eq!("hold-bias".parse::<SafeState>(), Ok(SafeState::HoldBias));
        assert!("drop".parse::<SafeState>().is_err());
    }
}
