//! The real-time runtime (I/O shell): one emulator loop that plays the rotor, its sensors and
//! coil amplifiers against an AMB controller over a [`Transport`]. The physics core
//! (`amb-core`) never depends on this module.
//!
//! One period, in this fixed order ([`Emulator::cycle`]):
//! drain the command frames that arrived (non-blocking, at most `drain_max`) →
//! [`Endpoint::accept`](amb_can::mapping::Endpoint::accept) (newest value per signal wins)
//! → per-frame E2E status into the [`Supervisor`] → end of the supervision period (watchdog,
//! E2E window, heartbeat; trip or release) → axis commands (the controller's, or the safe
//! state's) → plant faults → plant step (the drive follows the commanded speed, or the
//! scenario's profile) → fault check → outputs into [`EmulatorValues`] → sensor faults →
//! encode → bus faults → send (non-blocking, failures counted) → counters and telemetry
//! (non-blocking pushes) → sleep to the next absolute deadline, or, in lock-step, wait for
//! the controller's answer to the frame just sent.
//!
//! The loop thread does the loop only: no logging, no lock, no allocation after
//! [`Emulator::start`] (`tests/runtime_no_alloc.rs`). What happens becomes counters and
//! flags in [`Live`]; the status thread ([`report_events`]) logs it.
//!
//! Time is integer: the step count and ns.

pub mod clock;
pub mod control_socket;
pub mod excitation;
pub mod histogram;
pub mod notify;
pub mod operator;
pub mod rt;
pub mod service;
pub mod sim_controller;
pub mod writer;

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

use crate::faults::{FaultLog, FaultSet};
use crate::supervision::e2e::{E2eStatus, LinkState, WindowConfig};
use crate::supervision::safe_state::{SafeSequence, SafeState};
use crate::supervision::{
    flags, ReleasePolicy, StatusCounts, SupervisionConfig, Supervisor, SupervisorState, Transition,
    TripCause, TripRecord,
};
use crate::telemetry::{emulator_columns, Layout, Names, Sample};
use crate::{Error, Result};
use amb_can::mapping::{
    ControllerCommands, CtrlQuantity, EmulatorEndpoint, EmulatorValues, RxOutcome, RxStats,
};
use amb_can::traffic_log::{Direction as LogDir, LogRecord};
use amb_can::transport::{BusEvent, RxEvent, SendOutcome, Transport};
use amb_can::Frame;
use amb_core::plant::{AxisCommand, Plant, PlantFault, PlantInput};
use amb_core::rotor::Orientation;
use amb_rig::config::Rig;
use amb_rig::{assembly::build_plant, scenario::Scenario};
use clock::{Clock, Deadline, OverrunPolicy};
use histogram::{Histogram, Percentiles};
use writer::{Sinks, TelemetryRow, MAX_COLUMNS};

mod build;
mod echo;
mod live;
mod settings;
mod summary;

pub use echo::EchoMatcher;
pub use live::{report_events, Live, Reported};
pub use settings::{
    LoopConfig, Pacing, SupervisionSettings, LOCKSTEP_PEER_WAIT_NS, LOCKSTEP_TIMEOUT_NS,
    STARTUP_RESEND_NS,
};
pub use summary::{BusEvents, LoopDelay, RxStatsReport, Summary, SupervisionReport, TripReport};

/// What one period needs from outside: transport, clock, telemetry sinks, the shared
/// counters and the stop flag.
pub struct Io<'a> {
    /// The CAN transport.
    pub transport: &'a mut dyn Transport,
    /// The loop's clock.
    pub clock: &'a dyn Clock,
    /// Telemetry and traffic sinks.
    pub sinks: &'a mut Sinks,
    /// Shared counters.
    pub live: &'a Live,
    /// Set by a signal: stop at the next period (also ends a lock-step wait).
    pub stop: &'a AtomicBool,
}

/// The emulator: plant, CAN endpoint and the loop's bookkeeping, sized at start-up.
pub struct Emulator {
    plant: Plant,
    endpoint: EmulatorEndpoint,
    values: EmulatorValues,
    frames: Box<[Frame]>,
    axes: Box<[AxisCommand]>,
    cfg: LoopConfig,
    period_ns: u64,
    layout: Layout,
    /// The bus's bit rates, for the wire time of each frame (`Live::wire_ns`).
    bitrates: amb_can::busload::Bitrates,
    /// Wire time of the frames received and sent so far, ns.
    wire_ns: u64,
    echo: EchoMatcher,
    deadline: Deadline,
    started: bool,
    t0_mono_ns: u64,
    t0_real_ns: u64,
    supervisor: Supervisor,
    heartbeat_msg: Option<usize>,
    faults: FaultSet,
    /// The command rings: the operator's (socket or stdin) and the live panel's.
    control: [Option<operator::OperatorRx>; 2],
    injection: Option<Box<excitation::Injection>>,
    sends_pages: bool,
    /// Loop frames the emulator sends per period (the first of `frames` after an encode).
    loop_frames: usize,
    /// The sent message the controller answers on (the last loop message: the controller
    /// answers once a period's loop frames are all in), its rolling counter and whether it
    /// carries a CRC — found once at start-up.
    answered_output: Option<(usize, amb_can::SignalPlan, bool)>,
    /// This period: the index in `frames` of the answered-on frame that left intact after
    /// the bus faults, and the counter it carries (None: no answer is coming).
    answered_frame: Option<(usize, u8)>,
    /// Lock-step: the controller did not answer within the timeout; until it does, the loop
    /// does not wait (a silent controller costs one timeout, not one per step).
    controller_silent: bool,
    /// Lock-step periods whose answered-on frame did not leave intact (no wait).
    lockstep_unawaited: u64,
    /// Lock-step steps taken without waiting, the controller silent.
    lockstep_silent_steps: u64,
    command_age_max: u64,
    frames_in: u64,
    frames_out: u64,
    send_failures: u64,
    bus_errors: u64,
    bus_events: BusEvents,
    ignored: u64,
    max_current_a: f64,
    out_of_range: u64,
    kind_mismatch: Option<usize>,
    /// The loop rate the controller's heartbeat said last, Hz (0: never).
    controller_rate_hz: f64,
    /// Heartbeats whose loop rate was not the emulator's.
    rate_mismatches: u64,
    lockstep_timeouts: u64,
    startup_resends: u64,
    /// Frames the controller sent while ignored (controller loss) that still answered a frame.
    ignored_answers: u64,
    telemetry_rows: u64,
    telemetry_dropped: u64,
    traffic_dropped: u64,
    contacts_at_start: u64,
    touchdowns: usize,
    /// Largest radius √(x² + y²) each sensor read so far, m (ISO 14839-2 in the summary).
    peak_radius_m: Box<[f64]>,
    /// The sensors' names, in the plant's order.
    sensor_names: Vec<String>,
    /// The smallest touchdown clearance C_min, m (None: no touchdown bearing).
    clearance_m: Option<f64>,
    fault: Option<PlantFault>,
    speed_cmd_hz: f64,
    max_jitter_ns: u64,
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
    /// The stop flag was set.
    Stopped,
}

fn steps_of(s: f64, rate_hz: f64) -> u64 {
    (s.max(0.0) * rate_hz).round() as u64
}

impl Emulator {
    /// Telemetry CSV header: `name [unit]` per column.
    pub fn telemetry_header(&self) -> String {
        self.layout.header()
    }

    /// CAN ids and extended flags of the messages the emulator receives (kernel filters).
    pub fn input_ids(&self) -> Vec<(u32, bool)> {
        self.endpoint.input_ids().collect()
    }

    /// Names of the messages the emulator receives (for [`report_events`]).
    pub fn input_names(&self) -> Vec<String> {
        (0..self.endpoint.inputs())
            .map(|i| self.endpoint.input_name(i).to_string())
            .collect()
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The supervisor.
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// The fault injection.
    pub fn faults_mut(&mut self) -> &mut FaultSet {
        &mut self.faults
    }

    /// Trips so far.
    pub fn watchdog_trips(&self) -> u64 {
        self.supervisor.trips()
    }

    /// Asks the supervisor to re-arm (the operator's `rearm`).
    pub fn request_rearm(&mut self) {
        self.supervisor.request_rearm();
    }

    /// Names of the scenario's faults, in order (for the control channel).
    pub fn fault_names(&self) -> Vec<String> {
        self.faults.names()
    }

    /// The bus's bit rates (for the panel's view of the rig).
    pub fn bitrates(&self) -> crate::panel::BitratesView {
        crate::panel::BitratesView {
            nominal: self.bitrates.nominal,
            data: self.bitrates.data,
        }
    }

    /// The supervision's limits (for the panel's view of the rig).
    pub fn supervision_view(&self) -> crate::panel::SupervisionView {
        let c = self.supervisor.config();
        let s_of = |steps: u64| steps as f64 / self.cfg.rate_hz;
        crate::panel::SupervisionView {
            watchdog_s: s_of(c.watchdog_steps),
            heartbeat_timeout_s: (c.heartbeat_timeout_steps > 0)
                .then(|| s_of(c.heartbeat_timeout_steps)),
            window: c.window.window,
            window_max_errors: c.window.max_error_valid,
        }
    }

    /// Takes operator commands from `rx` ([`operator::channel`]) from now on.
    /// Two sources at most (the operator's and the panel's): a third replaces the second.
    pub fn attach_operator(&mut self, rx: operator::OperatorRx) {
        match &mut self.control {
            [slot @ None, _] => *slot = Some(rx),
            [Some(_), slot] => *slot = Some(rx),
        }
    }

    /// Adds a commissioning excitation to the readings sent from now on
    /// ([`excitation::Injection`]: after the sensor faults, before encoding). Its storage is
    /// all sized already; the loop only indexes it.
    pub fn set_injection(&mut self, injection: excitation::Injection) {
        self.injection = Some(Box::new(injection));
    }

    /// The excitation with what the loop recorded (after [`Emulator::run`]).
    pub fn take_injection(&mut self) -> Option<excitation::Injection> {
        self.injection.take().map(|b| *b)
    }

    /// Applies the operator's queued commands (at most a few per period).
    fn apply_control(&mut self, step: u64, live: &Live) {
        let mut applied = 0;
        for source in 0..self.control.len() {
            while applied < operator::MAX_PER_PERIOD {
                let Some(c) = self.control[source].as_mut().and_then(|rx| rx.pop()) else {
                    break;
                };
                applied += 1;
                self.apply_command(c, step, live);
            }
        }
    }

    /// Applies one operator command (a fault, a re-arm, a trip).
    fn apply_command(&mut self, c: operator::LoopCommand, step: u64, live: &Live) {
        match c {
            operator::LoopCommand::Fault(f) => {
                self.faults.command(f, step, self.cfg.rate_hz);
                live.fault_events.fetch_add(1, Ordering::Relaxed);
            }
            operator::LoopCommand::Rearm => self.supervisor.request_rearm(),
            operator::LoopCommand::Trip => {
                let t = self
                    .supervisor
                    .operator_trip(step, self.endpoint.received());
                self.publish(live, t);
            }
        }
    }

    /// Sends the initial outputs (step 0) and, in lock-step, waits for the controller's first
    /// answer (re-sending the same frame every lock-step timeout) before the first step.
    pub fn start(&mut self, io: &mut Io) -> Result<()> {
        let _ = io.live.inputs.set(self.input_names());
        self.t0_mono_ns = io.clock.now_ns();
        self.t0_real_ns = clock::realtime_ns();
        self.started = true;
        // One short blocking wait on this thread before anything is sent (nothing can be
        // there yet): a channel-backed transport sets up its per-thread wait context now, not
        // at the loop's first real wait (crossbeam allocates it lazily). A frame that does
        // come is kept for the first drain.
        io.transport.wait_readable(1_000);
        self.send_outputs(io);
        if let Pacing::LockStep {
            timeout_ns,
            peer_wait_ns,
        } = self.cfg.pacing
        {
            let until = self.t0_mono_ns + peer_wait_ns;
            // Nobody may be listening yet: the first frame is re-sent every STARTUP_RESEND_NS
            // (or sooner with a shorter timeout) until it is answered.
            let resend_ns = timeout_ns.min(STARTUP_RESEND_NS);
            while self.echo.expected().is_some() {
                if self.wait_answer(io, resend_ns) {
                    break;
                }
                if io.stop.load(Ordering::Relaxed) {
                    return Ok(());
                }
                if io.clock.now_ns() >= until {
                    let advice = if self.iface == "loopback" {
                        "nothing answers on the in-process loopback: run over a CAN interface \
                         (vcan0) with the controller on it, or `amb-hil demo` for the simulated \
                         controller"
                            .to_string()
                    } else {
                        format!(
                            "start the controller under test, or `amb-hil controller --iface {}`, \
                             on the same bus",
                            self.iface
                        )
                    };
                    return Err(Error::Run(format!(
                        "lock-step: no controller answered on {} within {:.1} s ({advice})",
                        self.iface,
                        peer_wait_ns as f64 / 1e9
                    )));
                }
                // Nobody listened yet: send the same frame again (same step and counter).
                self.startup_resends += 1;
                self.resend_loop_frame(io);
            }
        }
        self.deadline = Deadline::new(io.clock.now_ns(), self.period_ns);
        Ok(())
    }

    fn log_ts(&self, now_mono: u64) -> u64 {
        if self.cfg.pacing.is_lockstep() {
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
    fn handle(&mut self, ev: RxEvent, now: u64, sinks: &mut Sinks, live: &Live) -> bool {
        let f = match ev {
            RxEvent::Frame(f) => f.frame,
            RxEvent::Error(e) => {
                self.bus_errors += 1;
                let b = &mut self.bus_events;
                e.for_each_event(|ev| match ev {
                    BusEvent::BusOff => b.bus_off += 1,
                    BusEvent::Restarted => b.restarted += 1,
                    BusEvent::RxErrorPassive | BusEvent::TxErrorPassive => b.error_passive += 1,
                    BusEvent::RxErrorWarning | BusEvent::TxErrorWarning => b.warnings += 1,
                    BusEvent::NoAck => b.no_ack += 1,
                    BusEvent::Protocol { .. } | BusEvent::BusError => b.protocol += 1,
                    BusEvent::RxOverflow | BusEvent::TxOverflow => b.overflows += 1,
                    BusEvent::TxTimeout
                    | BusEvent::LostArbitration { .. }
                    | BusEvent::ErrorActive
                    | BusEvent::Transceiver(_) => b.other += 1,
                });
                return false;
            }
        };
        self.frames_in += 1;
        self.wire_ns += self.frame_wire_ns(&f);
        self.log(sinks, LogDir::Rx, &f, now);
        if self.faults.commands_ignored() {
            // Controller loss: the emulator plays deaf — counted, not decoded. The controller
            // still answers, and lock-step keeps pace with the answers it ignores.
            self.ignored += 1;
            self.faults.count_ignored();
            let Some(e) = self.endpoint.peek_loop_echo(&f) else {
                return false;
            };
            let whole = self.echo.answered((e & 0xFF) as u8, now).0;
            self.ignored_answers += u64::from(whole);
            return whole;
        }
        let step = self.plant.step_count();
        let message = match self.endpoint.accept(&f) {
            RxOutcome::Accepted { message, counter } => {
                let status = E2eStatus::of(counter, self.supervisor.config().max_counter_delta);
                if self.endpoint.input_is_loop(message) {
                    self.supervisor.command_frame(step, status);
                } else if Some(message) == self.heartbeat_msg {
                    let received = self.endpoint.received();
                    let (state, major) = (received.ctrl_state, received.interface_major);
                    self.supervisor.heartbeat_frame(step, status, state, major);
                    // The rate is part of the contract (0: the controller does not say).
                    let r = self.endpoint.received().loop_rate_hz;
                    if r > 0.0 {
                        self.controller_rate_hz = r;
                        if (r - self.cfg.rate_hz).abs() > 0.5 {
                            self.rate_mismatches += 1;
                        }
                    }
                } else if !status.is_fresh() {
                    self.supervisor.latch(flags::COUNTER_ERROR);
                }
                message
            }
            RxOutcome::UnknownId => return false,
            RxOutcome::BadCrc { message } => {
                if self.endpoint.input_is_loop(message) {
                    self.supervisor.command_frame(step, E2eStatus::WrongCrc);
                } else {
                    self.supervisor.latch(flags::CRC_ERROR);
                }
                return false;
            }
            RxOutcome::WrongKind { message } => {
                self.kind_mismatch.get_or_insert(message);
                self.supervisor.latch(flags::FRAME_MISMATCH);
                return false;
            }
            RxOutcome::WrongLength { .. } => {
                self.supervisor.latch(flags::FRAME_MISMATCH);
                return false;
            }
        };
        if !self.endpoint.input_is_loop(message) {
            return false;
        }
        let Some(e) = self.endpoint.echo() else {
            return false;
        };
        let e = (e & 0xFF) as u8;
        let (matched, tau) = self.echo.answered(e, now);
        if let Some(tau) = tau {
            live.loop_delay.record(tau);
        }
        let age = u64::from((step as u8).wrapping_sub(e));
        self.command_age_max = self.command_age_max.max(age);
        matched
    }

    fn drain(&mut self, io: &mut Io) -> bool {
        let mut matched = false;
        let max = self.cfg.drain_max;
        let clock = io.clock;
        let sinks = &mut *io.sinks;
        let live = io.live;
        io.transport.drain(max, &mut |ev| {
            let now = clock.now_ns();
            matched |= self.handle(ev, now, sinks, live);
        });
        matched
    }

    /// Lock-step: drains until the answer to the newest frame came, `timeout_ns` passed or
    /// the stop flag is set (checked at least every 20 ms).
    fn wait_answer(&mut self, io: &mut Io, timeout_ns: u64) -> bool {
        let until = io.clock.now_ns().saturating_add(timeout_ns);
        loop {
            if self.drain(io) {
                return true;
            }
            let now = io.clock.now_ns();
            if now >= until || io.stop.load(Ordering::Relaxed) {
                return false;
            }
            io.transport.wait_readable((until - now).min(20_000_000));
        }
    }

    fn send_outputs(&mut self, io: &mut Io) {
        let out = self.plant.outputs();
        let mask = self.plant.contact_mask();
        let step = self.plant.step_count();
        for (peak, xy) in self
            .peak_radius_m
            .iter_mut()
            .zip(out.displacement.chunks_exact(2))
        {
            *peak = peak.max(xy[0].value.hypot(xy[1].value));
        }
        let v = &mut self.values;
        v.fill_plant(
            &out.displacement,
            &out.coil_current,
            self.plant.speed_rad_s(),
            self.plant.angle_rad(),
            step,
        );
        v.touchdown_mask = mask;
        let mut extra = 0;
        if self.fault.is_some() {
            extra |= flags::MODEL_DIVERGED;
        }
        if self.faults.any_active() {
            extra |= flags::FAULT_INJECTED;
        }
        v.fault_flags = self.supervisor.flags(step) | extra;
        v.supervisor = self.supervisor.state() as u32;
        v.trip_cause = self.supervisor.cause() as u32;
        v.trips = self.supervisor.trips();
        v.loop_rate_hz = self.cfg.rate_hz;
        v.overruns = self.deadline.overruns;
        v.max_jitter_s = self.max_jitter_ns as f64 * 1e-9;
        let rx = self.endpoint.stats();
        v.bad_frames = rx.bad_crc + rx.wrong_kind + rx.wrong_length;
        let c = self.supervisor.counts();
        v.counter_errors = c.repeated + c.wrong_sequence;
        v.rx_dropped = io.transport.kernel_drops();
        v.commands_out_of_range = self.out_of_range;
        v.faults_active = self.faults.active_mask();
        self.faults.apply_sensors(step, &mut self.values);
        if let Some(inj) = self.injection.as_deref_mut() {
            inj.apply(step, &mut self.values.displacement_m, &self.axes);
        }
        let rep = self
            .endpoint
            .encode_due(&self.values, step, &mut self.frames);
        if rep.pages & 1 != 0 || !self.sends_pages {
            // The latched events went out in a page-0 status frame (or there is none).
            self.supervisor.clear_latched();
        }
        if rep.pages & 0b10 != 0 {
            self.max_jitter_ns = 0;
        }
        let n = self.faults.apply_bus(step, &mut self.frames, rep.frames);
        self.answered_frame = self.answered_frame_of(n);
        if self.answered_frame.is_none() {
            self.echo.expect_none();
        }
        self.transmit(0, n, io);
    }

    /// The answered-on frame among `frames[..n]` as it leaves after the bus faults — the last
    /// one, intact (its CRC holds) — and the counter it carries, which the answer echoes.
    /// None when a fault dropped, delayed, stopped or corrupted it: no answer is coming.
    fn answered_frame_of(&self, n: usize) -> Option<(usize, u8)> {
        let (out, plan, sealed) = self.answered_output.as_ref()?;
        let (i, f) = self.frames[..n]
            .iter()
            .enumerate()
            .rev()
            .find(|(_, f)| self.endpoint.is_output(*out, f))?;
        let data = f.payload();
        if *sealed && !amb_can::crc::verify(data) {
            return None;
        }
        let counter = amb_can::decode_raw(plan, data).ok()?;
        Some((i, (counter & 0xFF) as u8))
    }

    /// Worst-case time on the wire of `f`, ns: a few float operations, no table (the loop
    /// computes it per frame).
    fn frame_wire_ns(&self, f: &Frame) -> u64 {
        let spec = amb_can::busload::FrameSpec {
            extended: f.extended,
            fd: f.fd,
            brs: f.brs,
            len: usize::from(f.len),
        };
        (amb_can::busload::frame_time_s(&spec, &self.bitrates) * 1e9).round() as u64
    }

    fn resend_loop_frame(&mut self, io: &mut Io) {
        // The frames of the last encode are still in `frames`, the loop frames first; only
        // they are resent (the classic set has four per period).
        let n = self.loop_frames.min(self.frames.len()).max(1);
        self.transmit(0, n, io);
    }

    fn transmit(&mut self, from: usize, n: usize, io: &mut Io) {
        let answered = self.answered_frame;
        for i in from..n {
            let f = self.frames[i];
            let now = io.clock.now_ns();
            match io.transport.send(&f) {
                SendOutcome::Sent => {
                    self.frames_out += 1;
                    self.wire_ns += self.frame_wire_ns(&f);
                }
                _ => self.send_failures += 1,
            }
            if let Some((_, counter)) = answered.filter(|a| a.0 == i) {
                self.echo.sent(counter, now);
            }
            self.log(io.sinks, LogDir::Tx, &f, now);
        }
    }

    fn telemetry(&mut self, sinks: &mut Sinks, live: &Live) {
        let step = self.plant.step_count();
        let to_log = sinks.records_telemetry()
            && (self.cfg.telemetry_every <= 1 || step % self.cfg.telemetry_every == 0);
        let to_panel = sinks.panel_due(step);
        if !to_log && !to_panel {
            return;
        }
        let sample = Sample {
            plant: &self.plant,
            commands: &self.axes,
            sent_m: &self.values.displacement_m,
            control_current_a: &self.values.control_current_a,
            speed_command_hz: self.speed_cmd_hz,
            touchdown_mask: self.values.touchdown_mask,
            safe_state: !self.supervisor.applies_commands(),
            supervisor: self.values.supervisor,
            fault_flags: self.values.fault_flags,
            faults_active: self.values.faults_active,
        };
        let r = &mut self.row;
        r.len = self.layout.fill(&sample, &mut r.values) as u8;
        if to_log {
            if sinks.telemetry(r) {
                self.telemetry_rows += 1;
            } else {
                self.telemetry_dropped += 1;
            }
        }
        if to_panel {
            // Single writer: a load and a store, no read-modify-write.
            let counter = if sinks.panel(r) {
                &live.stream_published
            } else {
                &live.stream_dropped
            };
            counter.store(counter.load(Ordering::Relaxed) + 1, Ordering::Relaxed);
        }
    }

    fn publish(&self, live: &Live, transition: Transition) {
        let r = Ordering::Relaxed;
        let step = self.plant.step_count();
        // The step (and cause) first, then the count with Release: a reader that sees the
        // count sees its step.
        match transition {
            Transition::None | Transition::Armed => {}
            Transition::Tripped(cause) => {
                live.trip_cause.store(cause as u32, r);
                let by_cause = &live.trips_by_cause[cause as usize];
                by_cause.store(by_cause.load(r) + 1, r);
                live.trip_step.store(step, r);
                live.watchdog_trips
                    .store(self.supervisor.trips(), Ordering::Release);
            }
            Transition::RearmRequested => {
                live.rearm_step.store(step, r);
                live.rearm_requests.fetch_add(1, Ordering::Release);
            }
            Transition::Released => {
                live.release_step.store(step, r);
                live.releases.fetch_add(1, Ordering::Release);
            }
        }
        live.supervisor.store(self.supervisor.state() as u32, r);
    }

    /// One period (see the module doc). Allocation-free.
    pub fn cycle(&mut self, io: &mut Io) -> Result<Stop> {
        let t_start = io.clock.now_ns();
        // 1–2. Frames that arrived, newest value per signal wins, statuses to the supervisor.
        self.drain(io);
        // 3. Supervision: the operator's commands, then the rules at the end of the receive
        // part of the period.
        let step = self.plant.step_count();
        self.apply_control(step, io.live);
        let all_touching = self.touchdowns > 0
            && self.values.touchdown_mask.count_ones() as usize == self.touchdowns;
        let transition = self
            .supervisor
            .end_period(step, all_touching, self.endpoint.received());
        self.publish(io.live, transition);
        // 4. Axis commands: the controller's, or the safe state's.
        let commands: &ControllerCommands = self.endpoint.received();
        self.supervisor
            .axis_commands(step, commands, &mut self.axes);
        let max = self.max_current_a;
        if self.axes.iter().any(|a| {
            let (p, m) = (a.bias_a + a.control_a, a.bias_a - a.control_a);
            !(0.0..=max).contains(&p) || !(0.0..=max).contains(&m)
        }) {
            self.out_of_range += 1;
        }
        // 5. Plant faults (actuation, mechanics) of this step.
        self.faults
            .apply_plant(step, &mut self.plant, &mut self.axes, io.live);
        // 6. Plant step; the drive follows the profile or the commanded speed (coasting down
        // in the safe state).
        let t_next = self.plant.time_s() + self.plant.step_s();
        self.speed_cmd_hz = match &self.cfg.speed_profile {
            Some(p) => p.speed_hz(t_next),
            None if !self.supervisor.applies_commands() => 0.0,
            None => commands.speed_command_rad_s() / std::f64::consts::TAU,
        };
        let result = self.plant.step(&PlantInput {
            axes: &self.axes,
            speed_command_rad_s: self.speed_cmd_hz * std::f64::consts::TAU,
        });
        // 7. Fault check: the controller hears about it in one last frame.
        if let Err(f) = result {
            self.fault = Some(f);
            self.send_outputs(io);
            return Ok(Stop::Fault);
        }
        // 8. Outputs → frames → bus.
        self.send_outputs(io);
        // 9. Counters and telemetry.
        self.telemetry(io.sinks, io.live);
        let live = io.live;
        let steps = self.plant.step_count();
        let r = Ordering::Relaxed;
        live.steps.store(steps, r);
        live.frames_in.store(self.frames_in, r);
        live.frames_out.store(self.frames_out, r);
        live.wire_ns.store(self.wire_ns, r);
        live.fault_flags.store(self.values.fault_flags, r);
        live.bad_frames.store(self.values.bad_frames, r);
        live.kernel_drops.store(self.values.rx_dropped, r);
        live.bus_off.store(self.bus_events.bus_off, r);
        live.telemetry_dropped.store(self.telemetry_dropped, r);
        live.faults_active.store(self.values.faults_active, r);
        live.speed_hz_bits.store(
            (self.plant.speed_rad_s() / std::f64::consts::TAU).to_bits(),
            r,
        );
        live.speed_command_hz_bits
            .store(self.speed_cmd_hz.to_bits(), r);
        live.contacts
            .store(self.plant.contacts_started() - self.contacts_at_start, r);
        let counts = self.supervisor.counts();
        for (slot, n) in live.e2e.iter().zip(counts.as_array()) {
            slot.store(n, r);
        }
        if let Some(m) = self.kind_mismatch {
            live.kind_mismatch.store(m as u32 + 1, r);
        }
        let tally = self.supervisor.window_tally();
        live.link.store(self.supervisor.link() as u32, r);
        live.window_ok.store(tally.ok, r);
        live.window_errors.store(tally.errors, r);
        live.heartbeat_age_steps.store(
            self.supervisor
                .heartbeat_age_steps(steps)
                .unwrap_or(u64::MAX),
            r,
        );
        live.controller_rate_said_bits
            .store(self.controller_rate_hz.to_bits(), r);
        if self.rate_mismatches > 0 {
            live.controller_rate_bits
                .store(self.controller_rate_hz.to_bits(), r);
        }
        let now = io.clock.now_ns();
        live.compute.record(now.saturating_sub(t_start));
        let done = self.cfg.steps > 0 && steps >= self.cfg.steps;
        if done {
            return Ok(Stop::Duration);
        }
        if io.stop.load(r) {
            return Ok(Stop::Stopped);
        }
        // 10. Wait: for the answer (lock-step) or the next absolute deadline.
        match self.cfg.pacing {
            Pacing::LockStep { timeout_ns, .. } => {
                // The answer to this period's frame, in every supervisor state; none when a
                // fault kept the frame from leaving intact (the step is taken at once).
                if self.echo.expected().is_none() {
                    self.lockstep_unawaited += 1;
                } else if self.controller_silent {
                    // Gone quiet: look, do not wait, until it answers again.
                    if self.wait_answer(io, 0) {
                        self.controller_silent = false;
                    } else {
                        self.lockstep_silent_steps += 1;
                    }
                } else if !self.wait_answer(io, timeout_ns) && !io.stop.load(r) {
                    self.lockstep_timeouts += 1;
                    self.controller_silent = true;
                }
            }
            Pacing::RealTime { overrun } => {
                let end = self.deadline.finish_period(now, overrun);
                live.overruns.store(self.deadline.overruns, r);
                if end.overrun {
                    self.supervisor.latch(flags::OVERRUN);
                }
                if end.abort {
                    return Err(Error::Run(format!(
                        "{} overruns (--overrun abort:{}): the loop cannot keep {} Hz here",
                        self.deadline.overruns, self.deadline.overruns, self.cfg.rate_hz
                    )));
                }
                io.clock.sleep_until(self.deadline.next_ns);
                let late = io.clock.now_ns().saturating_sub(self.deadline.next_ns);
                live.latency.record(late);
                self.max_jitter_ns = self.max_jitter_ns.max(late);
                self.deadline.advance();
            }
        }
        Ok(Stop::No)
    }

    /// Runs [`Emulator::start`] and cycles until the steps are done, `stop` is set or the
    /// plant faults; returns the summary.
    pub fn run(&mut self, io: &mut Io) -> Result<Summary> {
        self.start(io)?;
        let ended = loop {
            if io.stop.load(Ordering::Relaxed) {
                break "stopped";
            }
            match self.cycle(io) {
                Ok(Stop::No) => {}
                Ok(Stop::Duration) => break "duration",
                Ok(Stop::Fault) => break "fault",
                Ok(Stop::Stopped) => break "stopped",
                Err(e) => {
                    io.live.done.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            }
        };
        let mut s = self.summary(io.clock, io.live);
        s.ended_by = ended.into();
        Ok(s)
    }
}

/// The orientation's default safe state, for messages.
pub fn describe_safe_state(s: SafeState, o: Orientation) -> &'static str {
    match (s, o) {
        (SafeState::Land, Orientation::Horizontal) => {
            "control currents 0, bias ramped to 0: gravity lands the rotor"
        }
        (SafeState::Land, Orientation::Vertical) => {
            "control currents 0, bias held until the rotor rests on its touchdown bearings, \
             then ramped to 0"
        }
        (SafeState::Zero, _) => "all coil currents 0 at once",
        (SafeState::HoldBias, _) => "control currents 0, bias kept",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: a trip, a re-arm request and a release between two calls of the status
    /// thread (50 ms apart; in lock-step over vcan a latched re-arm completes in 10 steps)
    /// were logged as one trip line carrying the release's step, and the re-arm request was
    /// not logged at all (it sampled the state, already `armed` again). Each is logged with
    /// its own step.
    #[test]
    fn report_events_logs_each_transition_with_its_own_step() {
        #[derive(Clone, Default)]
        struct Buf(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
        impl std::io::Write for Buf {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                self.0.lock().unwrap().extend_from_slice(b);
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let buf = Buf::default();
        let out = buf.clone();
        let sub = tracing_subscriber::fmt()
            .with_writer(move || out.clone())
            .with_ansi(false)
            .finish();
        let live = Live::default();
        let mut seen = Reported::default();
        tracing::subscriber::with_default(sub, || {
            live.trip_step.store(1601, Ordering::Relaxed);
            live.trip_cause
                .store(TripCause::CommandTimeout as u32, Ordering::Relaxed);
            live.watchdog_trips.store(1, Ordering::Release);
            live.rearm_step.store(1806, Ordering::Relaxed);
            live.rearm_requests.store(1, Ordering::Release);
            live.release_step.store(1816, Ordering::Relaxed);
            live.releases.store(1, Ordering::Release);
            report_events(&live, &mut seen, 5000.0);
            report_events(&live, &mut seen, 5000.0);
        });
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        assert!(lines[0].contains("trip at 0.3202 s") && lines[0].contains("step=1601"));
        assert!(
            lines[1].contains("re-arm requested at 0.3612 s") && lines[1].contains("step=1806")
        );
        assert!(lines[2].contains("released at 0.3632 s") && lines[2].contains("step=1816"));
    }
}
