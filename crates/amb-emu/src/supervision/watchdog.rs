//! The command watchdog and the heartbeat consumer: timeouts in loop time (steps), so they
//! mean the same in real time and in lock-step.

/// The command watchdog: fed only by fresh command frames (E2E `Ok`/`OkSomeLost`); trips when
/// none came for `timeout_steps`, or — if none ever came — at the end of the start-up grace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandWatchdog {
    timeout_steps: u64,
    grace_steps: u64,
    last_fed: Option<u64>,
}

/// Why a watchdog says the controller is gone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Silence {
    /// No fresh command ever came within the start-up grace.
    NeverAnswered,
    /// The last fresh command is older than the timeout.
    TimedOut,
}

impl CommandWatchdog {
    /// Trips after `timeout_steps` without a fresh command (0: never), or after
    /// `grace_steps` from the start when no command came at all (0: never).
    pub fn new(timeout_steps: u64, grace_steps: u64) -> Self {
        CommandWatchdog {
            timeout_steps,
            grace_steps,
            last_fed: None,
        }
    }

    /// A fresh command arrived at `step`.
    pub fn feed(&mut self, step: u64) {
        self.last_fed = Some(step);
    }

    /// The step of the last fresh command.
    pub fn last_fed(&self) -> Option<u64> {
        self.last_fed
    }

    /// Whether the controller counts as silent at `step`.
    pub fn check(&self, step: u64) -> Option<Silence> {
        match self.last_fed {
            None if self.grace_steps > 0 && step >= self.grace_steps => {
                Some(Silence::NeverAnswered)
            }
            None => None,
            Some(last) if self.timeout_steps > 0 && step - last.min(step) > self.timeout_steps => {
                Some(Silence::TimedOut)
            }
            Some(_) => None,
        }
    }
}

/// A heartbeat consumer after CANopen (CiA 301): monitoring starts with the first heartbeat;
/// the producer is lost when no fresh heartbeat came for `timeout_steps`. Our addition,
/// stated in the interface document: a heartbeat that never comes is lost at the end of the
/// start-up grace too, so a controller cannot escape supervision by never sending one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeartbeatConsumer {
    timeout_steps: u64,
    grace_steps: u64,
    last: Option<u64>,
    state: Option<u32>,
}

impl HeartbeatConsumer {
    /// Lost after `timeout_steps` without a fresh heartbeat (0: not monitored), or at
    /// `grace_steps` when none ever came (0: only after the first).
    pub fn new(timeout_steps: u64, grace_steps: u64) -> Self {
        HeartbeatConsumer {
            timeout_steps,
            grace_steps,
            last: None,
            state: None,
        }
    }

    /// A fresh heartbeat carrying the controller's `state` arrived at `step`.
    pub fn seen(&mut self, step: u64, state: u32) {
        self.last = Some(step);
        self.state = Some(state);
    }

    /// The controller state of the last heartbeat.
    pub fn producer_state(&self) -> Option<u32> {
        self.state
    }

    /// Steps since the last fresh heartbeat at `step` (None: none yet).
    pub fn age_steps(&self, step: u64) -> Option<u64> {
        self.last.map(|last| step.saturating_sub(last))
    }

    /// Whether the heartbeat is monitored (a timeout is set).
    pub fn monitored(&self) -> bool {
        self.timeout_steps > 0
    }

    /// Whether the producer is lost at `step`.
    pub fn lost(&self, step: u64) -> bool {
        if self.timeout_steps == 0 {
            return false;
        }
        match self.last {
            None => self.grace_steps > 0 && step >= self.grace_steps,
            Some(last) => step - last.min(step) > self.timeout_steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watchdog_trips_after_the_timeout_not_before() {
        let mut w = CommandWatchdog::new(10, 0);
        assert_eq!(
            w.check(1_000),
            None,
            "no grace: waits for the first command"
        );
        w.feed(100);
        assert_eq!(w.check(110), None);
        assert_eq!(w.check(111), Some(Silence::TimedOut));
        w.feed(111);
        assert_eq!(w.check(111), None, "fed again: quiet");
    }

    #[test]
    fn a_controller_that_never_answers_trips_at_the_end_of_the_grace() {
        let w = CommandWatchdog::new(10, 500);
        assert_eq!(w.check(499), None);
        assert_eq!(w.check(500), Some(Silence::NeverAnswered));
    }

    #[test]
    fn a_zero_timeout_never_trips_once_fed() {
        let mut w = CommandWatchdog::new(0, 0);
        w.feed(1);
        assert_eq!(w.check(1 << 40), None);
    }

    #[test]
    fn heartbeat_is_lost_after_its_timeout_and_without_a_first_one() {
        let mut h = HeartbeatConsumer::new(250, 5_000);
        assert!(!h.lost(4_999));
        assert!(h.lost(5_000), "never came within the grace");
        h.seen(5_000, 2);
        assert!(!h.lost(5_250));
        assert!(h.lost(5_251));
        assert_eq!(h.producer_state(), Some(2));
        assert!(!HeartbeatConsumer::new(0, 10).lost(1_000), "not monitored");
    }

    #[test]
    fn heartbeat_age_counts_from_the_last_fresh_one() {
        let mut h = HeartbeatConsumer::new(250, 5_000);
        assert!(h.monitored());
        assert_eq!(h.age_steps(100), None, "none yet");
        h.seen(100, 2);
        assert_eq!(h.age_steps(100), Some(0));
        assert_eq!(h.age_steps(351), Some(251));
        h.seen(400, 2);
        assert_eq!(h.age_steps(401), Some(1));
        assert!(!HeartbeatConsumer::new(0, 10).monitored());
    }
}
