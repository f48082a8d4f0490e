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

/// How the loop keeps time: a setting of one mode cannot apply in the other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// Absolute deadlines at the loop rate.
    RealTime {
        /// What an overrun does.
        overrun: OverrunPolicy,
    },
    /// Virtual time: a step when the command echoing the last sensor frame has arrived, or
    /// after `timeout_ns` (counted). After a trip, the wait is at most one period, so a dead
    /// controller never makes the loop run unpaced.
    LockStep {
        /// Give up waiting for an answer after this long, ns.
        timeout_ns: u64,
        /// How long to wait for the controller's first answer before the first step, ns.
        peer_wait_ns: u64,
    },
}

/// Lock-step: how long the loop waits for the controller's first answer by default, ns.
pub const LOCKSTEP_PEER_WAIT_NS: u64 = 10_000_000_000;

impl Pacing {
    /// Lock-step with the default 100 ms timeout and 10 s first wait: the one lock-step
    /// default of every front end.
    pub const LOCKSTEP: Pacing = Pacing::LockStep {
        timeout_ns: 100_000_000,
        peer_wait_ns: LOCKSTEP_PEER_WAIT_NS,
    };

    /// Lock-step with this answer timeout and the default first wait.
    pub const fn lockstep_with_timeout(timeout_ns: u64) -> Pacing {
        Pacing::LockStep {
            timeout_ns,
            peer_wait_ns: LOCKSTEP_PEER_WAIT_NS,
        }
    }

    /// Whether this is lock-step.
    pub fn is_lockstep(&self) -> bool {
        matches!(self, Pacing::LockStep { .. })
    }
}

/// The supervision rules' settings in SI units (converted to steps at the loop rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisionSettings {
    /// Trip when no fresh command came for this long of loop time, s (0: never).
    pub watchdog_s: f64,
    /// A controller that never answered trips after this long, s (0: never).
    pub startup_grace_s: f64,
    /// The heartbeat is lost after this many of its cycle times without one (0: not
    /// monitored; the DBC's "flagged after 5 missing frames").
    pub heartbeat_missing_frames: u32,
    /// Largest command counter step still fresh (1: no loss allowed).
    pub max_counter_delta: u32,
    /// What a trip applies.
    pub safe_state: SafeState,
    /// Vertical `land`: longest bias hold before the ramp, s.
    pub land_hold_s: f64,
    /// `land`: bias ramp to zero, s.
    pub bias_ramp_s: f64,
    /// How a trip is released.
    pub release: ReleasePolicy,
    /// Consecutive fresh commands that release (or complete a re-arm).
    pub rearm_frames: u32,
}

impl Default for SupervisionSettings {
    /// 20 ms watchdog, 2 s start-up grace, heartbeat lost after 5 missing frames, counter
    /// delta 3 (two lost frames tolerated), `land` (1 s hold, 0.5 s ramp), `latched` release
    /// after 10 fresh commands.
    fn default() -> Self {
        SupervisionSettings {
            watchdog_s: 0.020,
            startup_grace_s: 2.0,
            heartbeat_missing_frames: 5,
            max_counter_delta: 3,
            safe_state: SafeState::Land,
            land_hold_s: 1.0,
            bias_ramp_s: 0.5,
            release: ReleasePolicy::Latched,
            rearm_frames: 10,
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
    /// Real time or lock-step.
    pub pacing: Pacing,
    /// The supervision rules.
    pub supervision: SupervisionSettings,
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
    /// Defaults at `rate_hz`: real-time (overruns counted), default supervision.
    pub fn new(rate_hz: f64) -> Self {
        LoopConfig {
            rate_hz,
            steps: 0,
            pacing: Pacing::RealTime {
                overrun: OverrunPolicy::Count,
            },
            supervision: SupervisionSettings::default(),
            drain_max: 64,
            crossover_hz: 100.0,
            speed_profile: None,
            telemetry_every: 1,
        }
    }
}

/// Counters the status thread reads while the loop runs (relaxed atomics, one writer).
#[derive(Debug)]
pub struct Live {
    /// Steps done.
    pub steps: AtomicU64,
    /// Overruns.
    pub overruns: AtomicU64,
    /// Wake-up latency p99, ns: refreshed by [`Live::refresh`] on the status thread.
    pub latency_p99_ns: AtomicU64,
    /// Frames received.
    pub frames_in: AtomicU64,
    /// Frames sent.
    pub frames_out: AtomicU64,
    /// Trips (watchdog, heartbeat, link, operator).
    pub watchdog_trips: AtomicU64,
    /// Releases of a trip.
    pub releases: AtomicU64,
    /// [`SupervisorState`] code.
    pub supervisor: AtomicU32,
    /// [`TripCause`] code of the last trip.
    pub trip_cause: AtomicU32,
    /// Step of the last trip (written before `watchdog_trips`).
    pub trip_step: AtomicU64,
    /// Re-arm requests accepted (latched release).
    pub rearm_requests: AtomicU64,
    /// Step of the last re-arm request (written before `rearm_requests`).
    pub rearm_step: AtomicU64,
    /// Step of the last release (written before `releases`).
    pub release_step: AtomicU64,
    /// The fault flags of the last frame sent.
    pub fault_flags: AtomicU32,
    /// Frames rejected (kind, length, CRC).
    pub bad_frames: AtomicU64,
    /// 1 + the index of the first received message that came with the wrong classic/FD kind
    /// (0: none).
    pub kind_mismatch: AtomicU32,
    /// The loop rate the controller's heartbeat says when it is not the emulator's, Hz as
    /// `f64` bits (0: none said, or the same).
    pub controller_rate_bits: AtomicU64,
    /// Frames the kernel dropped from the receive queue.
    pub kernel_drops: AtomicU64,
    /// Bus-off reports received.
    pub bus_off: AtomicU64,
    /// Fault-injection events so far (activations and clears).
    pub fault_events: AtomicU64,
    /// Bit i: fault i of the scenario is active.
    pub faults_active: AtomicU32,
    /// Telemetry rows dropped.
    pub telemetry_dropped: AtomicU64,
    /// Wake-up latency histogram (real-time mode), shared with the status thread.
    pub latency: Histogram,
    /// Names of the received messages (set before the loop starts; for the reports).
    pub inputs: std::sync::OnceLock<Vec<String>>,
    /// Set when the loop has finished.
    pub done: AtomicBool,
}

impl Default for Live {
    fn default() -> Self {
        Live {
            steps: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            latency_p99_ns: AtomicU64::new(0),
            frames_in: AtomicU64::new(0),
            frames_out: AtomicU64::new(0),
            watchdog_trips: AtomicU64::new(0),
            releases: AtomicU64::new(0),
            supervisor: AtomicU32::new(0),
            trip_cause: AtomicU32::new(0),
            trip_step: AtomicU64::new(0),
            rearm_requests: AtomicU64::new(0),
            rearm_step: AtomicU64::new(0),
            release_step: AtomicU64::new(0),
            fault_flags: AtomicU32::new(0),
            bad_frames: AtomicU64::new(0),
            kind_mismatch: AtomicU32::new(0),
            controller_rate_bits: AtomicU64::new(0),
            kernel_drops: AtomicU64::new(0),
            bus_off: AtomicU64::new(0),
            fault_events: AtomicU64::new(0),
            faults_active: AtomicU32::new(0),
            telemetry_dropped: AtomicU64::new(0),
            // Wake-up latency: 100 ns buckets up to 10 ms.
            latency: Histogram::new(100, 100_000),
            inputs: std::sync::OnceLock::new(),
            done: AtomicBool::new(false),
        }
    }
}

impl Live {
    /// Recomputes the figures that need a scan (p99 latency) — on the caller's thread, never
    /// the loop's.
    pub fn refresh(&self) {
        self.latency_p99_ns
            .store(self.latency.quantile_ns(0.99), Ordering::Relaxed);
    }
}

/// What [`report_events`] has already said.
#[derive(Debug, Clone, Default)]
pub struct Reported {
    trips: u64,
    rearm_requests: u64,
    releases: u64,
    kind_mismatch: u32,
    controller_rate_bits: u64,
    kernel_drops: u64,
    bus_off: u64,
    telemetry_dropped: u64,
    fault_events: u64,
}

/// Logs what the loop decided since the last call (trips and their causes, releases,
/// re-arming, a classic/FD mismatch once, kernel drops, lost telemetry): called by the status
/// thread, since the loop itself never logs.
pub fn report_events(live: &Live, seen: &mut Reported, rate_hz: f64) {
    let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
    // Each transition has its own step (several may happen between two calls); the count is
    // read first (Acquire: its step was written before it).
    let trips = live.watchdog_trips.load(Ordering::Acquire);
    if trips > seen.trips {
        let step = l(&live.trip_step);
        let t = step as f64 / rate_hz;
        let cause = live.trip_cause.load(Ordering::Relaxed);
        tracing::warn!(
            step,
            trips,
            "supervision: trip at {t:.4} s ({}); the safe state is applied",
            cause_text(cause)
        );
        seen.trips = trips;
    }
    let rearms = live.rearm_requests.load(Ordering::Acquire);
    if rearms > seen.rearm_requests {
        let step = l(&live.rearm_step);
        let t = step as f64 / rate_hz;
        tracing::info!(step, "supervision: re-arm requested at {t:.4} s");
        seen.rearm_requests = rearms;
    }
    let releases = live.releases.load(Ordering::Acquire);
    if releases > seen.releases {
        let step = l(&live.release_step);
        let t = step as f64 / rate_hz;
        tracing::info!(
            step,
            "supervision: released at {t:.4} s; the controller's commands apply again"
        );
        seen.releases = releases;
    }
    let mismatch = live.kind_mismatch.load(Ordering::Relaxed);
    if mismatch != 0 && seen.kind_mismatch == 0 {
        let name = live
            .inputs
            .get()
            .and_then(|v| v.get(mismatch as usize - 1))
            .map_or("a controller message", String::as_str);
        tracing::warn!(
            "{name} arrives with the wrong frame kind (classic CAN vs CAN FD, or a remote \
             frame): it is rejected and its values do not reach the rotor; send it as the DBC \
             says (status bit 6 FRAME_MISMATCH)"
        );
        seen.kind_mismatch = mismatch;
    }
    let bits = l(&live.controller_rate_bits);
    if bits != 0 && bits != seen.controller_rate_bits {
        tracing::error!(
            "rate mismatch: the controller's heartbeat says its law is designed for {} Hz, the \
             emulator runs at {rate_hz} Hz: a law designed for another sample period does not \
             hold the rotor (run both at one rate; docs/interface.md §6.1)",
            f64::from_bits(bits)
        );
        seen.controller_rate_bits = bits;
    }
    if let Some((total, new)) = grown(&live.kernel_drops, &mut seen.kernel_drops) {
        tracing::warn!(
            dropped = total,
            "the kernel dropped {new} received frames (socket receive queue full)"
        );
    }
    if let Some((total, _)) = grown(&live.bus_off, &mut seen.bus_off) {
        tracing::error!(
            bus_off = total,
            "the CAN controller went bus-off: nothing reaches the bus until the interface \
             restarts (set restart-ms, e.g. `ip link set can0 type can restart-ms 100`)"
        );
    }
    if let Some((total, new)) = grown(&live.telemetry_dropped, &mut seen.telemetry_dropped) {
        tracing::warn!(
            dropped = total,
            "telemetry: {new} rows dropped (the writer falls behind)"
        );
    }
    if let Some((total, new)) = grown(&live.fault_events, &mut seen.fault_events) {
        tracing::info!(events = total, "fault injection: {new} new events");
    }
}

/// A counter that grew since `seen`: (its value, the increase); `seen` catches up.
fn grown(counter: &AtomicU64, seen: &mut u64) -> Option<(u64, u64)> {
    let now = counter.load(Ordering::Relaxed);
    (now > *seen).then(|| {
        let new = now - *seen;
        *seen = now;
        (now, new)
    })
}

fn cause_text(code: u32) -> &'static str {
    match code {
        1 => "no controller answered within the start-up grace",
        2 => "no fresh command for the watchdog time",
        3 => "too many bad command frames (repeated, out of sequence or bad CRC)",
        4 => "the controller's heartbeat stopped",
        5 => "operator",
        _ => "unknown",
    }
}

/// Matches the controller's `EchoCounter` to the loop frames sent: send time per 8-bit
/// counter value, the counter the loop waits for in lock-step. An answer is whole when all
/// the controller's loop command frames of the period echoed the newest counter (the classic
/// set has two, `CMD_UPPER` and `CMD_LOWER`): the loop then has every axis's command.
#[derive(Debug, Clone)]
pub struct EchoMatcher {
    sent_ns: [u64; 256],
    expected: Option<u8>,
    /// Loop command frames per answer (≥ 1).
    frames_per_answer: u32,
    /// Frames echoing `expected` since it was sent.
    echoed: u32,
}

impl Default for EchoMatcher {
    fn default() -> Self {
        EchoMatcher::with_frames_per_answer(1)
    }
}

impl EchoMatcher {
    /// A matcher for answers of `frames` loop command frames (at least 1).
    pub fn with_frames_per_answer(frames: u32) -> Self {
        EchoMatcher {
            sent_ns: [u64::MAX; 256],
            expected: None,
            frames_per_answer: frames.max(1),
            echoed: 0,
        }
    }

    /// A loop frame with rolling counter `counter` left at `now_ns`.
    pub fn sent(&mut self, counter: u8, now_ns: u64) {
        self.sent_ns[usize::from(counter)] = now_ns;
        if self.expected != Some(counter) {
            self.echoed = 0;
        }
        self.expected = Some(counter);
    }

    /// A command frame echoing `echo` arrived at `now_ns`: (the answer to the newest frame is
    /// whole, loop delay in ns if the frame's send time is known — once per frame, at its
    /// first command frame).
    pub fn answered(&mut self, echo: u8, now_ns: u64) -> (bool, Option<u64>) {
        let slot = &mut self.sent_ns[usize::from(echo)];
        let tau = (*slot != u64::MAX).then(|| now_ns.saturating_sub(*slot));
        *slot = u64::MAX;
        if self.expected == Some(echo) {
            self.echoed += 1;
        }
        (
            self.expected == Some(echo) && self.echoed >= self.frames_per_answer,
            tau,
        )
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
    /// Frames the kernel dropped from the socket's receive queue.
    pub kernel_drops: u64,
    /// Frames received while the commands were ignored (controller-loss fault).
    pub ignored: u64,
    /// Periods whose commands asked a coil for a current outside 0 … the amplifier's limit
    /// (bias ± control): the amplifier saturates, as a real one does.
    pub commands_out_of_range: u64,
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
            kernel_drops: 0,
            ignored: 0,
            commands_out_of_range: 0,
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

/// The conditions the interface's error frames reported (SocketCAN error class bits). After
/// bus-off the socket stays open: the interface restarts on its own (`restart-ms`) and frames
/// flow again; meanwhile sends fail and are counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct BusEvents {
    /// The CAN controller went bus-off.
    pub bus_off: u64,
    /// It restarted after bus-off.
    pub restarted: u64,
    /// Error-passive reports (receive or transmit).
    pub error_passive: u64,
    /// Error-warning reports.
    pub warnings: u64,
    /// No acknowledgement of a frame.
    pub no_ack: u64,
    /// Protocol violations and bus errors.
    pub protocol: u64,
    /// Controller buffer overflows.
    pub overflows: u64,
    /// Anything else (timeouts, lost arbitration, back to error active, transceiver).
    pub other: u64,
}

/// One trip in the summary, in steps and seconds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TripReport {
    /// Step of the trip.
    pub step: u64,
    /// Time of the trip, s.
    pub time_s: f64,
    /// Why.
    pub cause: TripCause,
    /// Step of the release (None: tripped at the end).
    pub released_step: Option<u64>,
    /// Time in the safe state, s (to the release or the end of the run).
    pub safe_s: f64,
}

/// What the supervision decided over the run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SupervisionReport {
    /// State at the end.
    pub state_end: Option<SupervisorState>,
    /// The E2E link state at the end.
    pub link_end: Option<LinkState>,
    /// The safe-state policy.
    pub safe_state: Option<SafeState>,
    /// The release policy.
    pub release: Option<ReleasePolicy>,
    /// Every trip, in order.
    pub trips: Vec<TripReport>,
    /// Total time in the safe state, s.
    pub safe_s: f64,
    /// Command frames and silent periods per E2E status.
    pub statuses: StatusCounts,
    /// The fault flags of the last frame sent.
    pub flags_end: u32,
    /// The first received message that came with the wrong classic/FD kind.
    pub kind_mismatch: Option<String>,
    /// The loop rate the controller's heartbeat said last (`ctrl.loop_rate_hz`), Hz; None:
    /// not mapped or never said.
    pub controller_rate_hz: Option<f64>,
    /// Heartbeats whose loop rate was not the emulator's.
    pub rate_mismatches: u64,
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
    /// What the error frames reported.
    pub bus_events: BusEvents,
    /// Touchdown contacts begun.
    pub touchdown_contacts: u64,
    /// Touchdown contact bits at the end.
    pub touchdown_mask_end: u32,
    /// Trips (watchdog, heartbeat, E2E window, operator).
    pub watchdog_trips: u64,
    /// Step of the first trip.
    pub watchdog_first_trip_step: Option<u64>,
    /// Safe state applied on a trip.
    pub safe_state: Option<SafeState>,
    /// What the supervision decided.
    pub supervision: SupervisionReport,
    /// Fault injection: every event with its step.
    pub faults: FaultLog,
    /// Telemetry rows handed to the writer.
    pub telemetry_rows: u64,
    /// Telemetry rows dropped (writer queue full).
    pub telemetry_dropped: u64,
    /// Traffic records dropped (writer queue full).
    pub traffic_dropped: u64,
    /// Loop delay.
    pub loop_delay: LoopDelay,
    /// Lock-step waits that timed out.
    pub lockstep_timeouts: u64,
    /// Lock-step start-up: times the first loop frames were sent again because no controller
    /// had answered them yet (one per `timeout_ns` of waiting).
    pub startup_resends: u64,
    /// Receive counters.
    pub rx: RxStatsReport,
    /// Largest radius each sensor read, m, by sensor name.
    pub peak_displacement_m: std::collections::BTreeMap<String, f64>,
    /// The smallest touchdown clearance C_min, m.
    pub clearance_m: Option<f64>,
    /// ISO 14839-2 vibration zone of each sensor's largest radius against C_min.
    pub vibration_zones: std::collections::BTreeMap<String, amb_rig::zones::VibrationVerdict>,
    /// Plant fault that ended the run.
    pub fault: Option<String>,
    /// Why the run ended: `duration`, `stopped`, `fault`, `overruns`.
    pub ended_by: String,
    /// Real-time set-up obtained.
    pub rt: rt::RtReport,
}

impl Summary {
    /// One line per duration histogram (wake-up latency, compute, loop delay τ) that had
    /// samples above its range: their percentiles beyond it read the maximum.
    pub fn range_notes(&self) -> Vec<String> {
        [
            (&self.latency_us, "wake-up latency"),
            (&self.compute_us, "compute time"),
            (&self.loop_delay.tau_us, "loop delay τ"),
        ]
        .into_iter()
        .filter_map(|(p, what)| p.range_note(what))
        .collect()
    }
}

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
    compute: Histogram,
    tau: Histogram,
    echo: EchoMatcher,
    deadline: Deadline,
    started: bool,
    t0_mono_ns: u64,
    t0_real_ns: u64,
    supervisor: Supervisor,
    heartbeat_msg: Option<usize>,
    faults: FaultSet,
    control: Option<operator::OperatorRx>,
    injection: Option<Box<excitation::Injection>>,
    sends_pages: bool,
    /// Loop frames the emulator sends per period (the first of `frames` after an encode).
    loop_frames: usize,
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
    /// Builds the plant from the rig and the scenario's initial state (at rest — the static
    /// equilibrium with the coils off — unless `levitated`; no built-in controller: the
    /// controller under test is on the bus), the CAN endpoint from the rig's `[can]` mapping,
    /// the supervision and the scenario's `[[fault]]`s.
    pub fn new(rig: &Rig, scenario: &Scenario, cfg: LoopConfig, iface: &str) -> Result<Emulator> {
        let can = rig.can.as_ref().ok_or_else(|| Error::Config {
            file: rig.path.clone(),
            line: 0,
            key: "can".into(),
            message: "missing: the emulator needs a [can] section".into(),
        })?;
        let rig = rig.with_loop_rate(cfg.rate_hz, "loop rate")?;
        let (_, plant) = build_plant(&rig, scenario)?;
        let mapping = &can.mapping;
        let endpoint = EmulatorEndpoint::emulator(mapping, cfg.rate_hz, can.brs());
        let bearings = mapping.bearings;
        if plant.axes() != 2 * bearings {
            return Err(Error::Config {
                file: rig.path.clone(),
                line: 0,
                key: "can.map".into(),
                message: format!(
                    "the plant has {} AMB axes but the CAN mapping {} bearings: every bearing \
                     of a rig run over CAN must be an AMB",
                    plant.axes(),
                    bearings
                ),
            });
        }
        let layout = Layout::new(
            emulator_columns(rig.sensors.len(), bearings, plant.outputs().contact.len()),
            &Names {
                sensors: rig.sensors.iter().map(|s| s.name.clone()).collect(),
                bearings: rig.bearings.iter().map(|b| b.name.clone()).collect(),
            },
        );
        if layout.kinds.len() > MAX_COLUMNS {
            return Err(Error::Config {
                file: rig.path.clone(),
                line: 0,
                key: "sensor".into(),
                message: format!(
                    "{} telemetry columns; at most {MAX_COLUMNS}",
                    layout.kinds.len()
                ),
            });
        }
        let rate = cfg.rate_hz;
        let s = cfg.supervision;
        let heartbeat_msg = endpoint.input_carrying(CtrlQuantity::CtrlState);
        let heartbeat_cycle_s = heartbeat_msg
            .and_then(|i| endpoint.input_cycle_ms(i))
            .map_or(0.010, |ms| f64::from(ms) * 1e-3);
        let supervision = SupervisionConfig {
            watchdog_steps: steps_of(s.watchdog_s, rate),
            startup_grace_steps: steps_of(s.startup_grace_s, rate),
            heartbeat_timeout_steps: match heartbeat_msg {
                Some(_) => steps_of(
                    f64::from(s.heartbeat_missing_frames) * heartbeat_cycle_s,
                    rate,
                ),
                None => 0,
            },
            max_counter_delta: s.max_counter_delta.max(1),
            window: WindowConfig::default(),
            safe: SafeSequence {
                policy: s.safe_state,
                orientation: rig.rotor.orientation,
                land_hold_steps: steps_of(s.land_hold_s, rate),
                bias_ramp_steps: steps_of(s.bias_ramp_s, rate),
            },
            release: s.release,
            rearm_frames: s.rearm_frames,
        };
        let faults = FaultSet::new(&scenario.faults, &rig, &plant, &endpoint, rate)?;
        let period_ns = (1e9 / rate).round() as u64;
        let contacts_at_start = plant.contacts_started();
        let touchdowns = plant.outputs().contact.len();
        let sends_pages = (0..endpoint.outputs()).any(|i| endpoint.output_has_pages(i));
        let frames = faults.frame_capacity(endpoint.max_frames().max(1));
        let loop_frames = (0..endpoint.outputs())
            .filter(|&i| endpoint.output_is_loop(i))
            .count();
        let loop_inputs = (0..endpoint.inputs())
            .filter(|&i| endpoint.input_is_loop(i))
            .count() as u32;
        Ok(Emulator {
            frames: vec![Frame::classic(0, false, &[]).expect("empty frame"); frames].into(),
            axes: vec![AxisCommand::default(); plant.axes()].into(),
            values: EmulatorValues::new(rig.sensors.len(), 2 * bearings),
            supervisor: Supervisor::new(supervision, plant.axes()),
            heartbeat_msg,
            faults,
            control: None,
            injection: None,
            sends_pages,
            loop_frames,
            plant,
            endpoint,
            period_ns,
            layout,
            // Compute time: 100 ns buckets up to 10 ms; τ: 1 µs up to 100 ms.
            compute: Histogram::new(100, 100_000),
            tau: Histogram::new(1_000, 100_000),
            echo: EchoMatcher::with_frames_per_answer(loop_inputs),
            deadline: Deadline::new(0, period_ns),
            started: false,
            t0_mono_ns: 0,
            t0_real_ns: 0,
            command_age_max: 0,
            frames_in: 0,
            frames_out: 0,
            send_failures: 0,
            bus_errors: 0,
            bus_events: BusEvents::default(),
            ignored: 0,
            max_current_a: rig.plant_config()?.amplifier.max_current_a,
            peak_radius_m: vec![0.0; rig.sensors.len()].into(),
            sensor_names: rig.sensors.iter().map(|s| s.name.clone()).collect(),
            clearance_m: amb_rig::assembly::min_clearance_m(&rig)?,
            out_of_range: 0,
            kind_mismatch: None,
            controller_rate_hz: 0.0,
            rate_mismatches: 0,
            lockstep_timeouts: 0,
            startup_resends: 0,
            telemetry_rows: 0,
            telemetry_dropped: 0,
            traffic_dropped: 0,
            contacts_at_start,
            touchdowns,
            fault: None,
            speed_cmd_hz: 0.0,
            max_jitter_ns: 0,
            row: TelemetryRow::default(),
            iface: iface.to_owned(),
            rig_name: rig.name.clone(),
            cfg,
        })
    }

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

    /// Takes operator commands from `rx` ([`operator::channel`]) from now on.
    pub fn attach_operator(&mut self, rx: operator::OperatorRx) {
        self.control = Some(rx);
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
        for _ in 0..operator::MAX_PER_PERIOD {
            let Some(c) = self.control.as_mut().and_then(|rx| rx.pop()) else {
                break;
            };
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
            loop {
                if self.wait_answer(io, timeout_ns) {
                    break;
                }
                if io.stop.load(Ordering::Relaxed) {
                    return Ok(());
                }
                if io.clock.now_ns() >= until {
                    return Err(Error::Run(format!(
                        "lock-step: no controller answered on {} within {:.1} s (start \
                         `amb-hil controller` on the same bus)",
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
    fn handle(&mut self, ev: RxEvent, now: u64, sinks: &mut Sinks) -> bool {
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
        self.log(sinks, LogDir::Rx, &f, now);
        if self.faults.commands_ignored() {
            // Controller loss: the emulator plays deaf. Counted, not decoded.
            self.ignored += 1;
            self.faults.count_ignored();
            return false;
        }
        let step = self.plant.step_count();
        let message = match self.endpoint.accept(&f) {
            RxOutcome::Accepted { message, counter } => {
                let status = E2eStatus::of(counter, self.supervisor.config().max_counter_delta);
                if self.endpoint.input_is_loop(message) {
                    self.supervisor.command_frame(step, status);
                } else if Some(message) == self.heartbeat_msg {
                    let state = self.endpoint.received().ctrl_state;
                    self.supervisor.heartbeat_frame(step, status, state);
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
            self.tau.record(tau);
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
        io.transport.drain(max, &mut |ev| {
            let now = clock.now_ns();
            matched |= self.handle(ev, now, sinks);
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
        let mask = out.contact.iter().enumerate().fold(0u32, |m, (i, c)| {
            if c.normal_n > 0.0 {
                m | 1 << i
            } else {
                m
            }
        });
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
        self.transmit(0, n, io);
    }

    fn resend_loop_frame(&mut self, io: &mut Io) {
        // The frames of the last encode are still in `frames`, the loop frames first; only
        // they are resent (the classic set has four per period).
        let n = self.loop_frames.min(self.frames.len()).max(1);
        self.transmit(0, n, io);
    }

    fn transmit(&mut self, from: usize, n: usize, io: &mut Io) {
        let counter = self.plant.step_count() as u8;
        for i in from..n {
            let f = self.frames[i];
            let now = io.clock.now_ns();
            match io.transport.send(&f) {
                SendOutcome::Sent => self.frames_out += 1,
                _ => self.send_failures += 1,
            }
            if i == 0 {
                self.echo.sent(counter, now);
            }
            self.log(io.sinks, LogDir::Tx, &f, now);
        }
    }

    fn telemetry(&mut self, sinks: &mut Sinks) {
        if !sinks.records_telemetry() {
            return;
        }
        if self.cfg.telemetry_every > 1 && self.plant.step_count() % self.cfg.telemetry_every != 0 {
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
        if sinks.telemetry(r) {
            self.telemetry_rows += 1;
        } else {
            self.telemetry_dropped += 1;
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
        self.telemetry(io.sinks);
        let live = io.live;
        let steps = self.plant.step_count();
        let r = Ordering::Relaxed;
        live.steps.store(steps, r);
        live.frames_in.store(self.frames_in, r);
        live.frames_out.store(self.frames_out, r);
        live.fault_flags.store(self.values.fault_flags, r);
        live.bad_frames.store(self.values.bad_frames, r);
        live.kernel_drops.store(self.values.rx_dropped, r);
        live.bus_off.store(self.bus_events.bus_off, r);
        live.telemetry_dropped.store(self.telemetry_dropped, r);
        live.faults_active.store(self.values.faults_active, r);
        if let Some(m) = self.kind_mismatch {
            live.kind_mismatch.store(m as u32 + 1, r);
        }
        if self.rate_mismatches > 0 {
            live.controller_rate_bits
                .store(self.controller_rate_hz.to_bits(), r);
        }
        let now = io.clock.now_ns();
        self.compute.record(now.saturating_sub(t_start));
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
                let armed = self.supervisor.applies_commands();
                let wait = if armed {
                    timeout_ns
                } else {
                    timeout_ns.min(self.period_ns)
                };
                if !self.wait_answer(io, wait) && armed && !io.stop.load(r) {
                    self.lockstep_timeouts += 1;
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

    /// The figures so far.
    pub fn summary(&self, clock: &dyn Clock, live: &Live) -> Summary {
        let steps = self.plant.step_count();
        let rate = self.cfg.rate_hz;
        let wall_s = if self.started {
            clock.now_ns().saturating_sub(self.t0_mono_ns) as f64 / 1e9
        } else {
            0.0
        };
        let tau = self.tau.percentiles();
        let fc = self.cfg.crossover_hz;
        let sup = &self.supervisor;
        let trips: Vec<TripReport> = sup
            .records()
            .iter()
            .map(|r: &TripRecord| TripReport {
                step: r.step,
                time_s: r.step as f64 / rate,
                cause: r.cause,
                released_step: r.released_step,
                safe_s: (r.released_step.unwrap_or(steps) - r.step) as f64 / rate,
            })
            .collect();
        let mut rx: RxStatsReport = (*self.endpoint.stats()).into();
        rx.ignored = self.ignored;
        rx.commands_out_of_range = self.out_of_range;
        rx.kernel_drops = self.values.rx_dropped;
        Summary {
            rig: self.rig_name.clone(),
            iface: self.iface.clone(),
            lockstep: self.cfg.pacing.is_lockstep(),
            rate_hz: rate,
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
            latency_us: live.latency.percentiles(),
            compute_us: self.compute.percentiles(),
            frames_in: self.frames_in,
            frames_out: self.frames_out,
            send_failures: self.send_failures,
            bus_errors: self.bus_errors,
            bus_events: self.bus_events,
            touchdown_contacts: self.plant.contacts_started() - self.contacts_at_start,
            touchdown_mask_end: self.values.touchdown_mask,
            watchdog_trips: sup.trips(),
            watchdog_first_trip_step: sup.records().first().map(|r| r.step),
            safe_state: (sup.trips() > 0).then_some(sup.config().safe.policy),
            supervision: SupervisionReport {
                state_end: Some(sup.state()),
                link_end: Some(sup.link()),
                safe_state: Some(sup.config().safe.policy),
                release: Some(sup.config().release),
                trips,
                safe_s: sup.safe_steps() as f64 / rate,
                statuses: sup.counts(),
                flags_end: self.values.fault_flags,
                kind_mismatch: self
                    .kind_mismatch
                    .map(|m| self.endpoint.input_name(m).to_string()),
                controller_rate_hz: (self.controller_rate_hz > 0.0)
                    .then_some(self.controller_rate_hz),
                rate_mismatches: self.rate_mismatches,
            },
            faults: self.faults.log(rate),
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
            startup_resends: self.startup_resends,
            rx,
            peak_displacement_m: self
                .sensor_names
                .iter()
                .cloned()
                .zip(self.peak_radius_m.iter().copied())
                .collect(),
            clearance_m: self.clearance_m,
            vibration_zones: match self.clearance_m {
                Some(c) => self
                    .sensor_names
                    .iter()
                    .cloned()
                    .zip(
                        self.peak_radius_m
                            .iter()
                            .map(|&p| amb_rig::zones::vibration_zone(p, c)),
                    )
                    .collect(),
                None => Default::default(),
            },
            fault: self.fault.map(|f| f.to_string()),
            ended_by: String::new(),
            rt: rt::RtReport::default(),
        }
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

    /// Two loop command frames per answer (the classic set's `CMD_UPPER`, `CMD_LOWER`): the
    /// answer is whole at the second frame echoing the newest counter, not at the first; the
    /// delay is measured at the first; a new frame starts the count again.
    #[test]
    fn echo_matching_waits_for_every_command_frame_of_the_answer() {
        let mut m = EchoMatcher::with_frames_per_answer(2);
        m.sent(3, 1_000);
        assert_eq!(m.answered(3, 1_400), (false, Some(400)));
        assert_eq!(m.answered(3, 1_500), (true, None));
        m.sent(4, 2_000);
        // A late frame of the previous answer does not count for this one.
        assert_eq!(m.answered(3, 2_100), (false, None));
        assert_eq!(m.answered(4, 2_200), (false, Some(200)));
        // The start-up re-send of the same frame keeps the count.
        m.sent(4, 2_300);
        assert_eq!(m.answered(4, 2_400), (true, Some(100)));
    }
}
