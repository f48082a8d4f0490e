//! Supervision of the controller under test: small types with one rule each, combined by
//! [`Supervisor`] into what the emulator decides every period — and what it tells the
//! firmware (`EMU_STATUS`: [`SupervisorState`], [`TripCause`], [`flags`]).
//!
//! * `e2e.rs` — per-frame statuses after AUTOSAR E2E (Ok, OkSomeLost, Repeated,
//!   WrongSequence, WrongCrc, NoNewData) and the windowed link state machine;
//! * `watchdog.rs` — the command watchdog (fed only by fresh command frames; a start-up
//!   grace after which a controller that never answered is a trip) and the heartbeat
//!   consumer (CANopen CiA 301);
//! * `safe_state.rs` — what the coils do after a trip, per rotor orientation.
//!
//! The rules, in loop time (steps), each a unit test here or in its file:
//! 1. Only a fresh command frame (E2E `Ok`/`OkSomeLost`) feeds the watchdog; a repeated
//!    counter (a frozen controller retransmitting), a jump beyond the allowed delta or a bad
//!    CRC is counted and latched into the fault flags, never fed.
//! 2. Waiting → Armed on the first fresh command; Waiting → trip `NoController` at the end of
//!    the start-up grace.
//! 3. Armed → trip on the watchdog timeout (`CommandTimeout`), on the E2E window going invalid
//!    (`LinkInvalid`), on the heartbeat consumer losing the controller (`HeartbeatLost`), or
//!    on an operator's command (`Operator`).
//! 4. Tripped: the safe-state sequence drives the coils; commands are not applied.
//! 5. Release: `auto` — after `rearm_frames` consecutive fresh commands (and a live heartbeat);
//!    `latched` — only after a re-arm request (the controller's heartbeat reports state 0
//!    `init` after the trip, or the operator's `rearm`), then `rearm_frames` consecutive fresh
//!    commands (state `Rearming`). Every trip and release is recorded with its step.

pub mod e2e;
pub mod safe_state;
pub mod watchdog;

use amb_can::mapping::ControllerCommands;
use amb_can::version::INTERFACE;
use amb_core::plant::AxisCommand;
use e2e::{E2eStatus, LinkState, LinkWindow, WindowConfig, WindowTally};
use safe_state::SafeSequence;
use watchdog::{CommandWatchdog, HeartbeatConsumer, Silence};

/// The emulator's fault bits (`EMU_STATUS.FaultFlags`, `EMU_LOOP.FaultActive` = any). Bits
/// 0, 5 and 7 are conditions (set while they hold); the others are events, latched until a
/// status frame has carried them.
pub mod flags {
    /// The safe state is applied (a trip; the cause is in `TripCause`).
    pub const SAFE_STATE: u32 = 1 << 0;
    /// A frame of a controller message had a bad CRC.
    pub const CRC_ERROR: u32 = 1 << 1;
    /// A command counter repeated or jumped beyond the allowed delta.
    pub const COUNTER_ERROR: u32 = 1 << 2;
    /// A real-time period overran its deadline.
    pub const OVERRUN: u32 = 1 << 3;
    /// The model diverged (non-finite state): the run stops.
    pub const MODEL_DIVERGED: u32 = 1 << 4;
    /// The controller's heartbeat is lost.
    pub const HEARTBEAT_LOST: u32 = 1 << 5;
    /// A frame with a mapped id had the wrong kind (classic vs FD, remote) or length.
    pub const FRAME_MISMATCH: u32 = 1 << 6;
    /// A fault injection is active.
    pub const FAULT_INJECTED: u32 = 1 << 7;
    /// The condition bits (not latched).
    pub const CONDITIONS: u32 = SAFE_STATE | HEARTBEAT_LOST | FAULT_INJECTED;
}

/// What the supervision decided (`EMU_STATUS.SupervisorState`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SupervisorState {
    /// No fresh command yet (start-up).
    Waiting = 0,
    /// Commands are applied.
    Armed = 1,
    /// The safe state is applied.
    Tripped = 2,
    /// Re-arm requested; waiting for enough fresh commands (safe state still applied).
    Rearming = 3,
}

/// Why the last trip happened (`EMU_STATUS.TripCause`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TripCause {
    /// No trip yet.
    None = 0,
    /// No fresh command within the start-up grace.
    NoController = 1,
    /// No fresh command for the watchdog time.
    CommandTimeout = 2,
    /// Too many bad command periods in the E2E window.
    LinkInvalid = 3,
    /// The controller's heartbeat stopped.
    HeartbeatLost = 4,
    /// The operator asked for it.
    Operator = 5,
    /// The controller's heartbeat says it is written for another interface major.
    InterfaceMismatch = 6,
}

impl TripCause {
    /// Every cause, in code order.
    pub const ALL: [TripCause; 7] = [
        TripCause::None,
        TripCause::NoController,
        TripCause::CommandTimeout,
        TripCause::LinkInvalid,
        TripCause::HeartbeatLost,
        TripCause::Operator,
        TripCause::InterfaceMismatch,
    ];

    /// The cause of `EMU_STATUS.TripCause` code `code` (None: not a code).
    pub fn from_code(code: u32) -> Option<TripCause> {
        TripCause::ALL.into_iter().find(|c| *c as u32 == code)
    }

    /// The name `summary.json` and the live API give it.
    pub fn name(self) -> &'static str {
        match self {
            TripCause::None => "none",
            TripCause::NoController => "no_controller",
            TripCause::CommandTimeout => "command_timeout",
            TripCause::LinkInvalid => "link_invalid",
            TripCause::HeartbeatLost => "heartbeat_lost",
            TripCause::Operator => "operator",
            TripCause::InterfaceMismatch => "interface_mismatch",
        }
    }

    /// What it means, for a log line.
    pub fn describe(self) -> &'static str {
        match self {
            TripCause::None => "no trip",
            TripCause::NoController => "no controller answered within the start-up grace",
            TripCause::CommandTimeout => "no fresh command for the watchdog time",
            TripCause::LinkInvalid => {
                "too many bad command frames (repeated, out of sequence or bad CRC)"
            }
            TripCause::HeartbeatLost => "the controller's heartbeat stopped",
            TripCause::Operator => "operator",
            TripCause::InterfaceMismatch => {
                "the controller's heartbeat says another interface major"
            }
        }
    }
}

impl SupervisorState {
    /// The state of code `code` (`EMU_STATUS.SupervisorState`); None: not a code.
    pub fn from_code(code: u32) -> Option<SupervisorState> {
        [
            SupervisorState::Waiting,
            SupervisorState::Armed,
            SupervisorState::Tripped,
            SupervisorState::Rearming,
        ]
        .into_iter()
        .find(|c| *c as u32 == code)
    }

    /// Its name, as the operator's `status` and the live API say it.
    pub fn name(self) -> &'static str {
        match self {
            SupervisorState::Waiting => "waiting",
            SupervisorState::Armed => "armed",
            SupervisorState::Tripped => "tripped",
            SupervisorState::Rearming => "rearming",
        }
    }
}

/// How a trip is released.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReleasePolicy {
    /// After `rearm_frames` consecutive fresh commands.
    Auto,
    /// Only after a re-arm request, then `rearm_frames` consecutive fresh commands.
    Latched,
}

impl std::str::FromStr for ReleasePolicy {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(ReleasePolicy::Auto),
            "latched" => Ok(ReleasePolicy::Latched),
            _ => Err(format!("`{s}` is not a release policy (auto, latched)")),
        }
    }
}

/// The rules' parameters, in steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisionConfig {
    /// Trip when no fresh command came for this many steps (0: never).
    pub watchdog_steps: u64,
    /// A controller that never answered trips after this many steps (0: never).
    pub startup_grace_steps: u64,
    /// The heartbeat is lost after this many steps without one (0: not monitored).
    pub heartbeat_timeout_steps: u64,
    /// Largest command counter step still fresh (E2E `MaxDeltaCounter`).
    pub max_counter_delta: u32,
    /// The E2E window.
    pub window: WindowConfig,
    /// The safe state.
    pub safe: SafeSequence,
    /// The release policy.
    pub release: ReleasePolicy,
    /// Consecutive fresh commands that release (or complete a re-arm).
    pub rearm_frames: u32,
}

/// One trip, for the summary.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TripRecord {
    /// Step of the trip.
    pub step: u64,
    /// Why.
    pub cause: TripCause,
    /// Step of the release (None: still tripped at the end).
    pub released_step: Option<u64>,
}

/// Most trips recorded one by one (the rest are counted).
pub const MAX_TRIP_RECORDS: usize = 256;

/// What changed at the end of a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// Nothing.
    None,
    /// The first fresh command: commands apply.
    Armed,
    /// A trip: the safe state applies.
    Tripped(TripCause),
    /// A re-arm request was accepted.
    RearmRequested,
    /// The trip was released: commands apply again.
    Released,
}

/// Frames per E2E status, for the summary and the live API.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct StatusCounts {
    /// Fresh, in sequence.
    pub ok: u64,
    /// Fresh after lost frames.
    pub ok_some_lost: u64,
    /// Same counter again.
    pub repeated: u64,
    /// Counter jump beyond the delta, or backwards.
    pub wrong_sequence: u64,
    /// Bad CRC.
    pub wrong_crc: u64,
    /// Periods without a command frame.
    pub no_new_data: u64,
}

impl StatusCounts {
    /// The statuses' names, in [`StatusCounts::as_array`] order (as `summary.json` says them).
    pub const NAMES: [&'static str; 6] = [
        "ok",
        "ok_some_lost",
        "repeated",
        "wrong_sequence",
        "wrong_crc",
        "no_new_data",
    ];

    /// The counts in [`StatusCounts::NAMES`] order.
    pub fn as_array(&self) -> [u64; 6] {
        // Destructured, so a new status does not compile until it is named here.
        let StatusCounts {
            ok,
            ok_some_lost,
            repeated,
            wrong_sequence,
            wrong_crc,
            no_new_data,
        } = *self;
        [
            ok,
            ok_some_lost,
            repeated,
            wrong_sequence,
            wrong_crc,
            no_new_data,
        ]
    }
}

/// The supervisor: the rules above over one run. Sized at start-up; per period it does not
/// allocate.
#[derive(Debug, Clone)]
pub struct Supervisor {
    cfg: SupervisionConfig,
    watchdog: CommandWatchdog,
    heartbeat: HeartbeatConsumer,
    window: LinkWindow,
    period_status: E2eStatus,
    state: SupervisorState,
    cause: TripCause,
    trip_step: u64,
    landed_at: Option<u64>,
    bias_at_trip: Box<[f64]>,
    rearm_requested: bool,
    /// The interface major the controller's last fresh heartbeat stated (0: not said).
    controller_major: u32,
    fresh_run: u32,
    latched: u32,
    trips: u64,
    records: Vec<TripRecord>,
    safe_steps: u64,
    counts: StatusCounts,
}

impl Supervisor {
    /// For `axes` AMB axes.
    pub fn new(cfg: SupervisionConfig, axes: usize) -> Self {
        Supervisor {
            watchdog: CommandWatchdog::new(cfg.watchdog_steps, cfg.startup_grace_steps),
            heartbeat: HeartbeatConsumer::new(cfg.heartbeat_timeout_steps, cfg.startup_grace_steps),
            window: LinkWindow::new(cfg.window),
            cfg,
            period_status: E2eStatus::NoNewData,
            state: SupervisorState::Waiting,
            cause: TripCause::None,
            trip_step: 0,
            landed_at: None,
            bias_at_trip: vec![0.0; axes].into(),
            rearm_requested: false,
            controller_major: 0,
            fresh_run: 0,
            latched: 0,
            trips: 0,
            records: Vec::with_capacity(MAX_TRIP_RECORDS),
            safe_steps: 0,
            counts: StatusCounts::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SupervisionConfig {
        &self.cfg
    }

    /// The state now.
    pub fn state(&self) -> SupervisorState {
        self.state
    }

    /// The cause of the last trip (`None` before any).
    pub fn cause(&self) -> TripCause {
        self.cause
    }

    /// Trips since start.
    pub fn trips(&self) -> u64 {
        self.trips
    }

    /// The trips, in order (at most [`MAX_TRIP_RECORDS`]).
    pub fn records(&self) -> &[TripRecord] {
        &self.records
    }

    /// Steps spent in the safe state (Tripped or Rearming).
    pub fn safe_steps(&self) -> u64 {
        self.safe_steps
    }

    /// Frames (and silent periods) per status.
    pub fn counts(&self) -> StatusCounts {
        self.counts
    }

    /// The interface major the controller's last fresh heartbeat stated (0: not said).
    pub fn controller_major(&self) -> u32 {
        self.controller_major
    }

    /// The link state of E2E's window.
    pub fn link(&self) -> LinkState {
        self.window.state()
    }

    /// Good and bad periods in E2E's window now.
    pub fn window_tally(&self) -> WindowTally {
        self.window.tally()
    }

    /// Steps since the controller's last fresh heartbeat at `step`; None when none came yet
    /// or the heartbeat is not monitored.
    pub fn heartbeat_age_steps(&self, step: u64) -> Option<u64> {
        self.heartbeat
            .monitored()
            .then(|| self.heartbeat.age_steps(step))
            .flatten()
    }

    /// Whether the controller's commands drive the coils now.
    pub fn applies_commands(&self) -> bool {
        matches!(
            self.state,
            SupervisorState::Waiting | SupervisorState::Armed
        )
    }

    /// A command frame arrived with status `s` (a frame of the loop command message, also a
    /// rejected one with `WrongCrc`).
    pub fn command_frame(&mut self, step: u64, s: E2eStatus) {
        self.period_status = self.period_status.worst(s);
        let c = &mut self.counts;
        match s {
            E2eStatus::Ok => c.ok += 1,
            E2eStatus::OkSomeLost => c.ok_some_lost += 1,
            E2eStatus::Repeated => c.repeated += 1,
            E2eStatus::WrongSequence => c.wrong_sequence += 1,
            E2eStatus::WrongCrc => c.wrong_crc += 1,
            E2eStatus::NoNewData => c.no_new_data += 1,
        }
        match s {
            E2eStatus::Ok | E2eStatus::OkSomeLost => {
                self.watchdog.feed(step);
                self.fresh_run = self.fresh_run.saturating_add(1);
            }
            E2eStatus::Repeated | E2eStatus::WrongSequence => {
                self.latched |= flags::COUNTER_ERROR;
                self.fresh_run = 0;
            }
            E2eStatus::WrongCrc => {
                self.latched |= flags::CRC_ERROR;
                self.fresh_run = 0;
            }
            E2eStatus::NoNewData => {}
        }
    }

    /// A heartbeat frame arrived with status `s`, carrying the controller's `state` and the
    /// interface major it is written for (`interface_major`, 0: not said).
    pub fn heartbeat_frame(
        &mut self,
        step: u64,
        s: E2eStatus,
        ctrl_state: u32,
        interface_major: u32,
    ) {
        if s.is_fresh() {
            self.controller_major = interface_major;
            self.heartbeat.seen(step, ctrl_state);
            if self.state == SupervisorState::Tripped && ctrl_state == 0 {
                self.rearm_requested = true;
            }
        }
    }

    /// Latches event bits (`flags::*`), e.g. a bad CRC of another controller message.
    pub fn latch(&mut self, bits: u32) {
        self.latched |= bits & !flags::CONDITIONS;
    }

    /// The fault bits now: conditions and the events latched since [`Supervisor::clear_latched`].
    pub fn flags(&self, heartbeat_step: u64) -> u32 {
        let mut f = self.latched;
        if !self.applies_commands() {
            f |= flags::SAFE_STATE;
        }
        if self.heartbeat.lost(heartbeat_step) {
            f |= flags::HEARTBEAT_LOST;
        }
        f
    }

    /// The latched events have been sent: start latching anew.
    pub fn clear_latched(&mut self) {
        self.latched = 0;
    }

    /// The operator asks to re-arm after a trip (latched policy).
    pub fn request_rearm(&mut self) {
        if self.state == SupervisorState::Tripped {
            self.rearm_requested = true;
        }
    }

    /// The operator trips the supervision at `step` (commissioning rehearsal).
    pub fn operator_trip(&mut self, step: u64, commands: &ControllerCommands) -> Transition {
        if self.applies_commands() {
            self.trip(step, TripCause::Operator, commands)
        } else {
            Transition::None
        }
    }

    fn trip(&mut self, step: u64, cause: TripCause, commands: &ControllerCommands) -> Transition {
        self.state = SupervisorState::Tripped;
        self.cause = cause;
        self.trip_step = step;
        self.landed_at = None;
        self.rearm_requested = false;
        self.fresh_run = 0;
        self.trips += 1;
        for (a, b) in self.bias_at_trip.iter_mut().enumerate() {
            *b = commands.bias_a.get(a / 2).copied().unwrap_or(0.0);
        }
        if self.records.len() < self.records.capacity() {
            self.records.push(TripRecord {
                step,
                cause,
                released_step: None,
            });
        }
        Transition::Tripped(cause)
    }

    fn release(&mut self, step: u64) -> Transition {
        self.state = SupervisorState::Armed;
        self.rearm_requested = false;
        if let Some(r) = self.records.last_mut() {
            if r.released_step.is_none() && self.trips as usize <= MAX_TRIP_RECORDS {
                r.released_step = Some(step);
            }
        }
        Transition::Released
    }

    /// Ends the period at `step`: updates the window and the timers and decides. `touching_all`:
    /// every touchdown bearing is in contact (the vertical landing is done). `commands` are the
    /// newest received (their bias is held by the safe state).
    pub fn end_period(
        &mut self,
        step: u64,
        touching_all: bool,
        commands: &ControllerCommands,
    ) -> Transition {
        let period = std::mem::replace(&mut self.period_status, E2eStatus::NoNewData);
        if period == E2eStatus::NoNewData {
            self.counts.no_new_data += 1;
        }
        let link = self.window.push(period);
        let heartbeat_ok = !self.heartbeat.lost(step);
        let compatible = INTERFACE.serves(self.controller_major);
        match self.state {
            SupervisorState::Waiting | SupervisorState::Armed if !compatible => {
                self.trip(step, TripCause::InterfaceMismatch, commands)
            }
            SupervisorState::Waiting => match self.watchdog.check(step) {
                _ if self.watchdog.last_fed().is_some() => {
                    self.state = SupervisorState::Armed;
                    Transition::Armed
                }
                Some(Silence::NeverAnswered) => self.trip(step, TripCause::NoController, commands),
                Some(Silence::TimedOut) | None => Transition::None,
            },
            SupervisorState::Armed => {
                if self.watchdog.check(step).is_some() {
                    self.trip(step, TripCause::CommandTimeout, commands)
                } else if link == LinkState::Invalid {
                    self.trip(step, TripCause::LinkInvalid, commands)
                } else if !heartbeat_ok {
                    self.trip(step, TripCause::HeartbeatLost, commands)
                } else {
                    Transition::None
                }
            }
            SupervisorState::Tripped | SupervisorState::Rearming => {
                self.safe_steps += 1;
                if touching_all && self.landed_at.is_none() {
                    self.landed_at = Some(step - self.trip_step);
                }
                let fresh_enough = self.fresh_run >= self.cfg.rearm_frames.max(1)
                    && heartbeat_ok
                    && compatible
                    && link != LinkState::Invalid
                    && self.watchdog.check(step).is_none();
                match (self.cfg.release, self.state) {
                    (ReleasePolicy::Auto, _) if fresh_enough => self.release(step),
                    (ReleasePolicy::Latched, SupervisorState::Tripped) if self.rearm_requested => {
                        self.state = SupervisorState::Rearming;
                        self.fresh_run = 0;
                        Transition::RearmRequested
                    }
                    (ReleasePolicy::Latched, SupervisorState::Rearming) if fresh_enough => {
                        self.release(step)
                    }
                    _ => Transition::None,
                }
            }
        }
    }

    /// The coil commands of this period: the controller's while they apply, else the safe
    /// state's sequence.
    pub fn axis_commands(&self, step: u64, commands: &ControllerCommands, out: &mut [AxisCommand]) {
        if self.applies_commands() {
            commands.axis_commands(out);
        } else {
            self.cfg.safe.commands(
                step.saturating_sub(self.trip_step),
                self.landed_at,
                &self.bias_at_trip,
                out,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::safe_state::SafeState;
    use super::*;

    /// Every trip cause and state is found by its code and named as `summary.json` names it
    /// (serde's snake case), so the status thread, the API and the metrics say the same.
    #[test]
    fn codes_and_names_round_trip() {
        for (code, c) in TripCause::ALL.iter().enumerate() {
            assert_eq!(*c as usize, code);
            assert_eq!(TripCause::from_code(code as u32), Some(*c));
            assert_eq!(serde_json::to_value(c).unwrap(), c.name());
            assert!(!c.describe().is_empty());
        }
        assert_eq!(TripCause::from_code(7), None);
        for code in 0..4 {
            let s = SupervisorState::from_code(code).unwrap();
            assert_eq!(s as u32, code);
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
        }
        assert_eq!(SupervisorState::from_code(4), None);
        assert_eq!(
            StatusCounts::NAMES.len(),
            StatusCounts::default().as_array().len()
        );
        let counts = StatusCounts {
            ok: 1,
            ok_some_lost: 2,
            repeated: 3,
            wrong_sequence: 4,
            wrong_crc: 5,
            no_new_data: 6,
        };
        let json = serde_json::to_value(counts).unwrap();
        for (name, n) in StatusCounts::NAMES.iter().zip(counts.as_array()) {
            assert_eq!(json[name], n, "{name}");
        }
    }

    /// The trip causes a scenario's `[[expect]]` may name are the ones the summary writes,
    /// all of them (the match is exhaustive: a new cause must be named there too).
    #[test]
    fn expectations_name_every_trip_cause() {
        let all = [
            TripCause::None,
            TripCause::NoController,
            TripCause::CommandTimeout,
            TripCause::LinkInvalid,
            TripCause::HeartbeatLost,
            TripCause::Operator,
            TripCause::InterfaceMismatch,
        ];
        let named: Vec<String> = all
            .iter()
            .filter(|c| match c {
                TripCause::None => false,
                TripCause::NoController
                | TripCause::CommandTimeout
                | TripCause::LinkInvalid
                | TripCause::HeartbeatLost
                | TripCause::Operator
                | TripCause::InterfaceMismatch => true,
            })
            .map(|c| {
                serde_json::to_value(c)
                    .unwrap()
                    .as_str()
                    .unwrap()
                    .to_string()
            })
            .collect();
        assert_eq!(named, amb_rig::expect::TRIP_CAUSES);
    }
    use amb_core::rotor::Orientation;

    fn cfg(release: ReleasePolicy) -> SupervisionConfig {
        SupervisionConfig {
            watchdog_steps: 10,
            startup_grace_steps: 100,
            heartbeat_timeout_steps: 50,
            max_counter_delta: 2,
            window: WindowConfig::default(),
            safe: SafeSequence {
                policy: SafeState::Land,
                orientation: Orientation::Horizontal,
                land_hold_steps: 0,
                bias_ramp_steps: 20,
            },
            release,
            rearm_frames: 5,
        }
    }

    fn cmds(bias: f64) -> ControllerCommands {
        let mut c = ControllerCommands::new(1);
        c.bias_a.fill(bias);
        c.control_a.fill(0.7);
        c
    }

    /// Runs `n` periods from `from`, each with a fresh command (and heartbeat) if `fresh`.
    fn run(s: &mut Supervisor, from: u64, n: u64, fresh: bool) -> Vec<(u64, Transition)> {
        let c = cmds(2.0);
        let mut out = Vec::new();
        for step in from..from + n {
            if fresh {
                s.command_frame(step, E2eStatus::Ok);
                s.heartbeat_frame(step, E2eStatus::Ok, 2, INTERFACE.major);
            }
            let t = s.end_period(step, false, &c);
            if t != Transition::None {
                out.push((step, t));
            }
        }
        out
    }

    #[test]
    fn first_fresh_command_arms() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        assert_eq!(s.state(), SupervisorState::Waiting);
        assert!(s.applies_commands());
        assert_eq!(run(&mut s, 0, 3, true), vec![(0, Transition::Armed)]);
        assert_eq!(s.state(), SupervisorState::Armed);
    }

    #[test]
    fn a_controller_that_never_answers_trips_after_the_grace() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        let t = run(&mut s, 0, 200, false);
        assert_eq!(t, vec![(100, Transition::Tripped(TripCause::NoController))]);
        assert!(!s.applies_commands());
        assert_ne!(s.flags(100) & flags::SAFE_STATE, 0);
    }

    #[test]
    fn repeated_counters_do_not_feed_the_watchdog() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        run(&mut s, 0, 5, true);
        // A frozen controller: the same counter every period, heartbeat still fresh.
        let c = cmds(2.0);
        let mut tripped = None;
        for step in 5..40 {
            s.command_frame(step, E2eStatus::Repeated);
            s.heartbeat_frame(step, E2eStatus::Ok, 2, INTERFACE.major);
            if let Transition::Tripped(cause) = s.end_period(step, false, &c) {
                tripped = Some((step, cause));
                break;
            }
        }
        // The window (more than 4 bad periods in 16) trips before the 10-step watchdog.
        assert_eq!(tripped, Some((9, TripCause::LinkInvalid)));
        assert_ne!(s.flags(9) & flags::COUNTER_ERROR, 0);
        assert_eq!(s.counts().repeated, 5);
    }

    /// Silence is the watchdog's: the periods without a frame are `NoNewData`, not bad
    /// periods of the E2E window, so the trip is `CommandTimeout` at the watchdog time — were
    /// they bad, the window (more than 4 in 16) would trip `LinkInvalid` at step 24 (ICD §4.4).
    #[test]
    fn silence_trips_the_watchdog_after_its_time() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        run(&mut s, 0, 20, true);
        let t = run(&mut s, 20, 20, false);
        // Last fresh command at step 19; 10 steps of silence allowed.
        assert_eq!(
            t,
            vec![(30, Transition::Tripped(TripCause::CommandTimeout))]
        );
        assert_eq!(s.records()[0].step, 30);
    }

    #[test]
    fn heartbeat_loss_trips_while_commands_go_on() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        run(&mut s, 0, 10, true);
        let c = cmds(2.0);
        let mut trip = None;
        for step in 10..100 {
            s.command_frame(step, E2eStatus::Ok);
            if let Transition::Tripped(cause) = s.end_period(step, false, &c) {
                trip = Some((step, cause));
                break;
            }
        }
        // Last heartbeat at step 9, timeout 50 steps.
        assert_eq!(trip, Some((60, TripCause::HeartbeatLost)));
        assert_ne!(s.flags(60) & flags::HEARTBEAT_LOST, 0);
    }

    #[test]
    fn auto_release_after_enough_fresh_commands_and_records_it() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        run(&mut s, 0, 20, true);
        run(&mut s, 20, 15, false);
        assert_eq!(s.state(), SupervisorState::Tripped);
        let t = run(&mut s, 35, 10, true);
        assert_eq!(t, vec![(39, Transition::Released)], "5 fresh frames");
        let r = s.records()[0];
        assert_eq!((r.step, r.released_step), (30, Some(39)));
        assert_eq!(s.safe_steps(), 39 - 30);
        assert!(s.applies_commands());
    }

    #[test]
    fn latched_release_needs_a_rearm_request_then_fresh_commands() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Latched), 2);
        run(&mut s, 0, 20, true);
        run(&mut s, 20, 15, false);
        // Fresh commands alone (controller state 2 = levitating) do not release.
        assert!(run(&mut s, 35, 30, true).is_empty());
        assert_eq!(s.state(), SupervisorState::Tripped);
        // The controller reports `init` (0): re-arm requested, then 5 fresh commands.
        let c = cmds(2.0);
        s.heartbeat_frame(65, E2eStatus::Ok, 0, INTERFACE.major);
        s.command_frame(65, E2eStatus::Ok);
        assert_eq!(s.end_period(65, false, &c), Transition::RearmRequested);
        assert_eq!(s.state(), SupervisorState::Rearming);
        assert!(!s.applies_commands(), "still safe while re-arming");
        let t = run(&mut s, 66, 10, true);
        assert_eq!(t, vec![(70, Transition::Released)]);
        // The operator's re-arm works the same way.
        let mut s = Supervisor::new(cfg(ReleasePolicy::Latched), 2);
        run(&mut s, 0, 20, true);
        run(&mut s, 20, 15, false);
        s.request_rearm();
        let t = run(&mut s, 35, 10, true);
        assert_eq!(
            t,
            vec![(35, Transition::RearmRequested), (40, Transition::Released)]
        );
    }

    /// The re-arm counts fresh command *frames* in a row (ICD §4.5): a period without a frame
    /// neither counts nor resets the run, a bad frame starts it again.
    #[test]
    fn the_rearm_counts_fresh_frames_not_periods() {
        let c = cmds(2.0);
        let rearming = || {
            let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
            run(&mut s, 0, 20, true);
            run(&mut s, 20, 15, false); // tripped at 30 (watchdog 10)
            assert_eq!(s.state(), SupervisorState::Tripped);
            s
        };
        // Fresh frames every other period (heartbeat alive): released at the 5th frame.
        let mut s = rearming();
        let mut released = None;
        for (i, step) in (35..60).enumerate() {
            s.heartbeat_frame(step, E2eStatus::Ok, 2, INTERFACE.major);
            if i % 2 == 0 {
                s.command_frame(step, E2eStatus::Ok);
            }
            if s.end_period(step, false, &c) == Transition::Released {
                released = Some(step);
                break;
            }
        }
        assert_eq!(released, Some(43), "5 frames at 35, 37, 39, 41, 43");
        // A repeated frame after 4 fresh ones starts the count again.
        let mut s = rearming();
        let mut released = None;
        for (i, step) in (35..60).enumerate() {
            s.heartbeat_frame(step, E2eStatus::Ok, 2, INTERFACE.major);
            s.command_frame(
                step,
                if i == 4 {
                    E2eStatus::Repeated
                } else {
                    E2eStatus::Ok
                },
            );
            if s.end_period(step, false, &c) == Transition::Released {
                released = Some(step);
                break;
            }
        }
        assert_eq!(
            released,
            Some(44),
            "4 fresh, 1 repeated, then 5 fresh from 40"
        );
    }

    #[test]
    fn safe_state_holds_the_bias_at_trip_and_zeroes_control() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        run(&mut s, 0, 20, true);
        run(&mut s, 20, 11, false);
        assert_eq!(s.state(), SupervisorState::Tripped);
        let mut axes = [AxisCommand::default(); 2];
        // Horizontal land: the bias ramps from 2 A at the trip (step 30) over 20 steps.
        s.axis_commands(40, &cmds(5.0), &mut axes);
        assert_eq!(axes[0].control_a, 0.0);
        assert!((axes[0].bias_a - 1.0).abs() < 1e-12, "{}", axes[0].bias_a);
        s.axis_commands(60, &cmds(5.0), &mut axes);
        assert_eq!(axes[1].bias_a, 0.0);
    }

    #[test]
    fn latched_events_clear_after_sending_conditions_do_not() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        s.command_frame(0, E2eStatus::WrongCrc);
        s.latch(flags::OVERRUN | flags::SAFE_STATE);
        assert_eq!(s.flags(0), flags::CRC_ERROR | flags::OVERRUN);
        s.clear_latched();
        assert_eq!(s.flags(0), 0);
        run(&mut s, 0, 200, false);
        s.clear_latched();
        assert_eq!(s.flags(0) & flags::SAFE_STATE, flags::SAFE_STATE);
    }

    #[test]
    fn operator_trip() {
        let mut s = Supervisor::new(cfg(ReleasePolicy::Auto), 2);
        run(&mut s, 0, 5, true);
        assert_eq!(
            s.operator_trip(5, &cmds(1.0)),
            Transition::Tripped(TripCause::Operator)
        );
        assert_eq!(s.operator_trip(6, &cmds(1.0)), Transition::None);
    }

    /// Periods from `from` with fresh commands and heartbeats stating `major`.
    fn run_with_major(
        s: &mut Supervisor,
        from: u64,
        n: u64,
        major: u32,
        state: u32,
    ) -> Vec<(u64, Transition)> {
        let c = cmds(2.0);
        let mut out = Vec::new();
        for step in from..from + n {
            s.command_frame(step, E2eStatus::Ok);
            s.heartbeat_frame(step, E2eStatus::Ok, state, major);
            let t = s.end_period(step, false, &c);
            if t != Transition::None {
                out.push((step, t));
            }
        }
        out
    }

    /// A controller of this major, or one that does not say (0: a client of interface 1), is
    /// served; one of another major trips at once, armed or not, and is never released while
    /// it says so — even when it asks for the re-arm and sends fresh commands.
    #[test]
    fn another_interface_major_trips_and_is_not_released() {
        for major in [0, INTERFACE.major] {
            let mut s = Supervisor::new(cfg(ReleasePolicy::Latched), 2);
            assert_eq!(
                run_with_major(&mut s, 0, 50, major, 2),
                vec![(0, Transition::Armed)]
            );
            assert_eq!(s.controller_major(), major);
        }
        let mut s = Supervisor::new(cfg(ReleasePolicy::Latched), 2);
        let t = run_with_major(&mut s, 0, 5, INTERFACE.major + 1, 2);
        assert_eq!(
            t,
            vec![(0, Transition::Tripped(TripCause::InterfaceMismatch))]
        );
        // It asks for the re-arm (State 0) with fresh commands: rearming, never armed.
        let t = run_with_major(&mut s, 5, 50, INTERFACE.major + 1, 0);
        assert_eq!(t, vec![(5, Transition::RearmRequested)]);
        assert_eq!(s.state(), SupervisorState::Rearming);
        // The same controller, now stating this major: released after the re-arm frames.
        let t = run_with_major(&mut s, 55, 10, INTERFACE.major, 0);
        assert_eq!(t, vec![(55, Transition::Released)]);
    }
}
