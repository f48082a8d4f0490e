//! The loop's settings: its pacing (real time or lock-step), the supervision rules in SI
//! units, and the rest of a run's loop configuration.

use super::*;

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

/// Lock-step: how long the loop waits for an answer before it takes the controller for gone,
/// by default, ns. Only a controller that stopped answering reaches it — never a busy machine
/// — so a run's telemetry depends on the controller's answers alone.
pub const LOCKSTEP_TIMEOUT_NS: u64 = 1_000_000_000;

/// Lock-step start-up: the first frame is sent again this often until it is answered, ns.
pub const STARTUP_RESEND_NS: u64 = 100_000_000;

impl Pacing {
    /// Lock-step with the default 1 s timeout and 10 s first wait: the one lock-step default
    /// of every front end.
    pub const LOCKSTEP: Pacing = Pacing::LockStep {
        timeout_ns: LOCKSTEP_TIMEOUT_NS,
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
