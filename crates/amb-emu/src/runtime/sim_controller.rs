//! The simulated AMB controller: a reference client of the DBC that behaves like controller
//! firmware. Per sensor frame from the emulator (`EMU_LOOP`):
//!
//! 1. decode it with the controller's end of the rig's mapping ([`PeerEndpoint`]): sensor
//!    displacements in m, the emulator's step counter, rolling counter and — where the rig
//!    maps `EMU_STATUS` — what the emulator's supervision decided;
//! 2. lift-off sequence ([`LiftOff`]: the bias ramps from 0 to nominal, then centred
//!    levitation) and the control law ([`Controller::update`], the same law the offline
//!    simulation runs, with its computation delay);
//! 3. optionally wait a computation time (`--compute-delay-us`, `--jitter-us`);
//! 4. send, in this order: the slow frames when due (`DRIVE_CMD`: speed command from the
//!    speed profile at the emulator's time, bias per bearing; `CTRL_HEARTBEAT`: state), then
//!    the loop command frame (`CTRL_LOOP`: control current per axis, `EchoCounter` = the
//!    sensor frame's `Counter`), so that the bias is there when the command is.
//!
//! Time is the emulator's: the step counter of the sensor frame, so the peer is as
//! deterministic as the emulator in lock-step. A repeated step (the emulator re-sending its
//! first frame while waiting for us) is not answered twice.
//!
//! Re-arming, as the interface document describes it for firmware: when the emulator reports
//! its safe state (`SupervisorState` 2 or 3), the controller goes to state `init` (0) with zero
//! currents — which requests the re-arm — and keeps answering; once the emulator reports
//! `armed` (1) again, it starts a new lift-off.

use amb_can::version::INTERFACE;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::{Error, Result};
use amb_can::mapping::{ControllerCommands, PeerEndpoint, RxOutcome};
use amb_can::transport::{RxEvent, Transport};
use amb_can::Frame;
use amb_core::control::{Controller, LiftOff, LiftOffPhase};
use amb_core::plant::AxisCommand;
use amb_rig::config::Rig;
use amb_rig::{assembly::controller_of, scenario::Scenario};

/// `CTRL_HEARTBEAT.State` values (see the DBC).
pub mod state {
    /// Initialising (no sensor frame yet).
    pub const INIT: u32 = 0;
    /// Lift-off: bias ramping.
    pub const LIFT_OFF: u32 = 1;
    /// Levitating.
    pub const LEVITATING: u32 = 2;
    /// Landing (see [`super::Peer::land_at`]).
    pub const LANDING: u32 = 3;
    /// Fault: not controlling (here: the emulator runs at another rate than the law's).
    pub const FAULT: u32 = 4;
}

/// Longest bias hold of a landing before the bias ramps down, s (the emulator's `land`
/// default).
pub const LAND_HOLD_S: f64 = 1.0;

/// A landing in progress (see [`Peer::land_at`]).
#[derive(Debug, Clone, Copy)]
struct Landing {
    start_step: u64,
    /// Step the bias ramp started (every touchdown in contact, or the hold ran out).
    ramp_step: Option<u64>,
}

/// Cycle of the slow frames when the DBC gives none (the DBC comments say 10 ms).
pub const SLOW_FRAME_MS: u32 = 10;

/// Settings of the peer.
#[derive(Debug, Clone, Default)]
pub struct PeerConfig {
    /// Computation time to add before answering, ns.
    pub compute_delay_ns: u64,
    /// Uniform extra time 0 … this, ns.
    pub jitter_ns: u64,
    /// Start with a lift-off (bias ramp) instead of the nominal bias.
    pub lift_off: bool,
    /// Speed command profile (time = the emulator's step time); None: 0 Hz, drive off.
    pub speed_profile: Option<Scenario>,
    /// Do not re-arm after the emulator's safe state (keep controlling as if nothing
    /// happened: what a firmware that ignores the status frame does).
    pub no_rearm: bool,
    /// Ways to misbehave, for rehearsing the emulator's supervision.
    pub misbehave: Misbehaviour,
}

/// How the simulated controller can misbehave (each `None`/`false` = behaves).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Misbehaviour {
    /// After this many answers, retransmit the last loop command unchanged (same counter and
    /// echo): a frozen controller whose CAN peripheral keeps sending.
    pub freeze_after: Option<u64>,
    /// After this many answers, stop sending the heartbeat.
    pub heartbeat_stop_after: Option<u64>,
    /// Send the slow frames (drive, heartbeat) as classic CAN frames (on an FD bus: the wrong
    /// kind).
    pub classic_slow_frames: bool,
    /// Send the slow frames with a wrong CRC.
    pub bad_crc_slow_frames: bool,
    /// A client of interface 1: its heartbeat says neither its loop rate nor its interface
    /// major (both 0).
    pub legacy_heartbeat: bool,
    /// State this interface major in the heartbeat instead of this build's.
    pub interface_major: Option<u32>,
}

/// What the peer did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PeerStats {
    /// Sensor frames answered.
    pub answered: u64,
    /// Repeated steps not answered again.
    pub repeats: u64,
    /// Frames sent.
    pub sent: u64,
    /// Sends that failed.
    pub send_failures: u64,
    /// Frames rejected (CRC, length, kind) or unknown.
    pub rejected: u64,
    /// Re-arm sequences run after the emulator's safe state.
    pub rearms: u64,
    /// Sensor frames answered with zero currents (heartbeat `fault`) because the emulator's
    /// `EMU_STATUS.LoopRate` is not the rate this controller's law is designed for.
    pub rate_mismatch: u64,
    /// The emulator's loop rate as its status frame said it last, Hz (0: not yet).
    pub emulator_rate_hz: f64,
}

/// The controller state as the heartbeat carries it.
fn is_heartbeat(set: &PeerEndpoint, i: usize) -> bool {
    set.output_carrying(i, amb_can::mapping::CtrlQuantity::CtrlState)
}

/// The simulated controller.
pub struct Peer {
    set: PeerEndpoint,
    waiting_rearm: bool,
    lift_off_ramp_s: f64,
    controller: Controller,
    /// The loop rate the law is designed for, Hz.
    rate_hz: f64,
    lift_off: Option<LiftOff>,
    landing: Option<Landing>,
    touchdown_all: u32,
    commands: ControllerCommands,
    measured: Box<[f64]>,
    axes: Box<[AxisCommand]>,
    cfg: PeerConfig,
    step_s: f64,
    slow_every: Box<[u64]>,
    last_step: Option<u64>,
    /// The last of the loop messages the emulator sends per period (DBC order).
    last_loop_input: Option<usize>,
    rng: u64,
    frame: Frame,
    loop_frame: Frame,
    stats: PeerStats,
}

impl Peer {
    /// The controller of `rig` (its `[controller]` law) on the rig's `[can]` mapping.
    pub fn new(rig: &Rig, cfg: PeerConfig) -> Result<Peer> {
        let can = rig.can.as_ref().ok_or_else(|| Error::Config {
            file: rig.path.clone(),
            line: 0,
            key: "can".into(),
            message: "missing: the controller peer needs a [can] section".into(),
        })?;
        let mut controller = controller_of(rig)?;
        let lift_off = cfg.lift_off.then(|| {
            LiftOff::start(
                rig.controller.as_ref().map_or(1.0, |c| c.lift_off_ramp_s),
                &mut controller,
            )
        });
        let touchdowns = rig.plant_config()?.touchdowns.len() as u32;
        let set = PeerEndpoint::peer(&can.mapping, rig.loop_rate_hz, can.brs());
        let slow_every = (0..set.outputs())
            .map(|i| {
                let ms = set.output_cycle_ms(i).unwrap_or(SLOW_FRAME_MS);
                ((f64::from(ms) * rig.loop_rate_hz / 1000.0).round() as u64).max(1)
            })
            .collect();
        let last_loop_input = (0..set.inputs()).rev().find(|&i| set.input_is_loop(i));
        let mut commands = ControllerCommands::new(can.mapping.bearings);
        // The rate and the interface version are part of the contract: the heartbeat says the
        // rate the law is built for and the major the peer is written for.
        let legacy = cfg.misbehave.legacy_heartbeat;
        commands.loop_rate_hz = if legacy { 0.0 } else { rig.loop_rate_hz };
        commands.interface_major = match (legacy, cfg.misbehave.interface_major) {
            (true, _) => 0,
            (false, Some(m)) => m,
            (false, None) => INTERFACE.major,
        };
        Ok(Peer {
            rate_hz: rig.loop_rate_hz,
            commands,
            measured: vec![0.0; 2 * can.mapping.sensors].into(),
            axes: vec![AxisCommand::default(); controller.axes()].into(),
            step_s: 1.0 / rig.loop_rate_hz,
            set,
            waiting_rearm: false,
            lift_off_ramp_s: rig.controller.as_ref().map_or(1.0, |c| c.lift_off_ramp_s),
            controller,
            lift_off,
            landing: None,
            touchdown_all: (1u32 << touchdowns.min(31)) - 1,
            slow_every,
            cfg,
            last_step: None,
            last_loop_input,
            rng: 0x9E37_79B9_7F4A_7C15,
            frame: Frame::classic(0, false, &[]).expect("empty frame"),
            loop_frame: Frame::classic(0, false, &[]).expect("empty frame"),
            stats: PeerStats::default(),
        })
    }

    /// Lands the rotor from sensor frame `step` on (emulator steps), in the order the
    /// emulator's `land` safe state uses: the control currents go to zero at once; the bias
    /// is held — the biased magnets' negative stiffness (and, horizontal, gravity) pulls the
    /// rotor onto the touchdown bearings — until the sensor frame reports every touchdown
    /// bearing in contact or [`LAND_HOLD_S`] has passed; then it ramps linearly to zero over
    /// the rig's `lift_off_ramp_s`. The heartbeat reports `landing` (3) from then on.
    pub fn land_at(&mut self, step: u64) {
        self.landing = Some(Landing {
            start_step: step,
            ramp_step: None,
        });
    }

    /// The landing's bias fraction at `step` (None: not landing yet).
    fn landing_fraction(&mut self, step: u64, mask: u32) -> Option<f64> {
        let l = self.landing.as_mut().filter(|l| step >= l.start_step)?;
        let hold = (LAND_HOLD_S / self.step_s).round() as u64;
        if l.ramp_step.is_none()
            && (mask & self.touchdown_all == self.touchdown_all || step - l.start_step >= hold)
        {
            l.ramp_step = Some(step);
        }
        let ramp = (self.lift_off_ramp_s / self.step_s).round() as u64;
        Some(match l.ramp_step {
            None => 1.0,
            Some(_) if ramp == 0 => 0.0,
            Some(r) => 1.0 - ((step - r) as f64 / ramp as f64).min(1.0),
        })
    }

    /// The counters.
    pub fn stats(&self) -> PeerStats {
        self.stats
    }

    /// The CAN ids the peer listens to (kernel filter).
    pub fn input_ids(&self) -> Vec<(u32, bool)> {
        self.set.input_ids().collect()
    }

    fn jitter_ns(&mut self) -> u64 {
        if self.cfg.jitter_ns == 0 {
            return 0;
        }
        // xorshift64: no allocation, reproducible.
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        self.rng % (self.cfg.jitter_ns + 1)
    }

    /// Handles one frame from the emulator; answers a new sensor frame. Returns whether it
    /// answered.
    pub fn on_frame(&mut self, f: &Frame, t: &mut dyn Transport) -> bool {
        let RxOutcome::Accepted { message, .. } = self.set.accept(f) else {
            self.stats.rejected += 1;
            return false;
        };
        // A period's loop frames come in DBC order (the classic set has four): answer once
        // they are all in, at the last.
        if Some(message) != self.last_loop_input {
            return false;
        }
        // The step of the period: the newest step received plus the loop counter's advance
        // since (the classic loop frames carry only the counter, `EMU_STATUS` the step; in
        // `EMU_LOOP` both agree and the advance is 0).
        let known = self.set.received().step;
        let counter = u64::from(self.set.loop_counter().unwrap_or(known as u32) & 0xFF);
        let step = known + (counter.wrapping_sub(known) & 0xFF);
        if self.last_step == Some(step) {
            self.stats.repeats += 1;
            return false;
        }
        let first = self.last_step.is_none();
        self.last_step = Some(step);
        // The control law on the decoded displacements (SI).
        self.measured
            .copy_from_slice(&self.set.received().displacement_m[..self.measured.len()]);
        let emulator = self.set.received().supervisor;
        if !self.cfg.no_rearm {
            if !self.waiting_rearm && (emulator == 2 || emulator == 3) {
                // The emulator applies its safe state: stop, report `init` (requests the
                // re-arm) and wait for `armed`.
                self.waiting_rearm = true;
                self.stats.rearms += 1;
            } else if self.waiting_rearm && emulator == 1 {
                self.waiting_rearm = false;
                self.controller.reset();
                self.lift_off = Some(LiftOff::start(self.lift_off_ramp_s, &mut self.controller));
            }
        }
        if let Some(l) = &mut self.lift_off {
            l.advance(&mut self.controller);
        }
        self.controller.update(&self.measured, &mut self.axes);
        // The emulator's rate (EMU_STATUS page 1; 0 until it came): a law designed for
        // another sample period must not drive the coils.
        let emulator_rate = self.set.received().loop_rate_hz;
        self.stats.emulator_rate_hz = emulator_rate;
        let wrong_rate = emulator_rate > 0.0 && (emulator_rate - self.rate_hz).abs() > 0.5;
        if wrong_rate {
            self.stats.rate_mismatch += 1;
        }
        // The emulator's interface major (EMU_STATUS page 4; this build's until it came): a
        // peer written for another major does not drive the coils.
        let wrong_interface = self.set.received().interface.major != INTERFACE.major;
        let mask = self.set.received().touchdown_mask;
        let landing = self.landing_fraction(step, mask);
        if let Some(f) = landing {
            for (j, a) in self.axes.iter_mut().enumerate() {
                *a = AxisCommand {
                    control_a: 0.0,
                    bias_a: f * self.controller.nominal_bias_a(j),
                };
            }
        }
        if self.waiting_rearm || wrong_rate || wrong_interface {
            self.axes.fill(AxisCommand::default());
        }
        for (c, a) in self.commands.control_a.iter_mut().zip(self.axes.iter()) {
            *c = a.control_a;
        }
        for (b, bias) in self.commands.bias_a.iter_mut().enumerate() {
            *bias = self.axes[2 * b].bias_a;
        }
        // The command answers frame `step` and is applied to step `step + 1`.
        let t_apply = (step + 1) as f64 * self.step_s;
        self.commands.speed_command_hz = self
            .cfg
            .speed_profile
            .as_ref()
            .map_or(0.0, |p| p.speed_hz(t_apply));
        self.commands.drive_enable = self.cfg.speed_profile.is_some();
        self.commands.ctrl_state = match self.lift_off.map(|l| l.phase()) {
            _ if wrong_rate => state::FAULT,
            _ if self.waiting_rearm => state::INIT,
            _ if landing.is_some() => state::LANDING,
            Some(LiftOffPhase::Ramp) => state::LIFT_OFF,
            _ => state::LEVITATING,
        };
        let wait = self.cfg.compute_delay_ns + self.jitter_ns();
        if wait > 0 {
            std::thread::sleep(Duration::from_nanos(wait));
        }
        let echo = self.set.loop_counter().unwrap_or(0);
        let m = self.cfg.misbehave;
        let n = self.stats.answered;
        // Slow frames first (when due), the loop command last.
        for i in 0..self.set.outputs() {
            if self.set.output_is_loop(i) || !(first || step % self.slow_every[i] == 0) {
                continue;
            }
            if is_heartbeat(&self.set, i) && m.heartbeat_stop_after.is_some_and(|k| n >= k) {
                continue;
            }
            self.set
                .encode(i, &self.commands, u64::from(echo), &mut self.frame);
            if m.classic_slow_frames && self.frame.len <= 8 {
                self.frame.fd = false;
                self.frame.brs = false;
            }
            if m.bad_crc_slow_frames && self.frame.len > 0 {
                self.frame.data[usize::from(self.frame.len) - 1] ^= 0xFF;
            }
            self.transmit(self.frame, t);
        }
        for i in 0..self.set.outputs() {
            if !self.set.output_is_loop(i) {
                continue;
            }
            // Frozen: the last loop command again, counter and echo unchanged.
            if m.freeze_after.is_none_or(|k| n < k) {
                self.set
                    .encode(i, &self.commands, u64::from(echo), &mut self.loop_frame);
            }
            self.transmit(self.loop_frame, t);
        }
        self.stats.answered += 1;
        true
    }

    fn transmit(&mut self, f: Frame, t: &mut dyn Transport) {
        match t.send(&f) {
            amb_can::transport::SendOutcome::Sent => self.stats.sent += 1,
            _ => self.stats.send_failures += 1,
        }
    }

    /// Serves until `stop` is set, or nothing came for `idle_exit` (None: never); blocks in
    /// the transport's wait (no spinning). `on_answer` is called after every answer.
    pub fn serve(
        &mut self,
        t: &mut dyn Transport,
        stop: &AtomicBool,
        idle_exit: Option<Duration>,
        on_answer: &mut dyn FnMut(&PeerStats),
    ) -> PeerStats {
        let mut last = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if !t.wait_readable(50_000_000) {
                if idle_exit.is_some_and(|d| self.last_step.is_some() && last.elapsed() > d) {
                    break;
                }
                continue;
            }
            while let Some(ev) = t.try_recv() {
                if let RxEvent::Frame(f) = ev {
                    last = Instant::now();
                    if self.on_frame(&f.frame, t) {
                        on_answer(&self.stats);
                    }
                }
            }
        }
        self.stats
    }
}
