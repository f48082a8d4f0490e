//! End-to-end protection of received frames, after AUTOSAR E2E: one status per frame (or per
//! period with no frame) and the windowed state machine that decides whether a link is valid.
//! Only `Ok` and `OkSomeLost` may feed a watchdog; the other statuses are counted.

use amb_can::mapping::CounterCheck;

/// The status of one received frame, or of a period without one (E2E's `E2E_P_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum E2eStatus {
    /// New data, counter in sequence (or the first frame, or a message without a counter).
    Ok,
    /// New data after a gap of at most the allowed counter delta: frames were lost, the data
    /// is fresh.
    OkSomeLost,
    /// The same counter again: a frozen sender retransmitting; not new data.
    Repeated,
    /// The counter jumped beyond the allowed delta (or backwards: a stale frame).
    WrongSequence,
    /// The CRC does not match: the frame is not used.
    WrongCrc,
    /// No frame of the message arrived this period.
    NoNewData,
}

impl E2eStatus {
    /// Classifies an accepted frame's counter check; `max_delta` is the largest counter
    /// step still counted as fresh (1 = no loss allowed; E2E's `MaxDeltaCounter`).
    pub fn of(check: CounterCheck, max_delta: u32) -> E2eStatus {
        match check {
            CounterCheck::None | CounterCheck::First | CounterCheck::InSequence => E2eStatus::Ok,
            CounterCheck::Gap { missed } if missed < max_delta => E2eStatus::OkSomeLost,
            CounterCheck::Gap { .. } => E2eStatus::WrongSequence,
            CounterCheck::Duplicate => E2eStatus::Repeated,
        }
    }

    /// Fresh data that may feed a watchdog.
    pub fn is_fresh(self) -> bool {
        matches!(self, E2eStatus::Ok | E2eStatus::OkSomeLost)
    }

    /// The worse of two statuses of one period (errors before freshness, CRC first).
    pub fn worst(self, other: E2eStatus) -> E2eStatus {
        fn rank(s: E2eStatus) -> u8 {
            match s {
                E2eStatus::NoNewData => 0,
                E2eStatus::Ok => 1,
                E2eStatus::OkSomeLost => 2,
                E2eStatus::Repeated => 3,
                E2eStatus::WrongSequence => 4,
                E2eStatus::WrongCrc => 5,
            }
        }
        if rank(other) > rank(self) {
            other
        } else {
            self
        }
    }
}

/// The state of a link as E2E's state machine decides it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkState {
    /// Nothing received yet.
    NoData,
    /// Receiving; not yet enough good periods to call it valid.
    Init,
    /// Enough good periods in the window, few enough errors.
    Valid,
    /// Too many errors in the window.
    Invalid,
}

impl LinkState {
    /// Every state, in code order.
    pub const ALL: [LinkState; 4] = [
        LinkState::NoData,
        LinkState::Init,
        LinkState::Valid,
        LinkState::Invalid,
    ];

    /// The state of code `code` (`state as u32`); None: not a code.
    pub fn from_code(code: u32) -> Option<LinkState> {
        LinkState::ALL.into_iter().find(|s| *s as u32 == code)
    }

    /// Its name, as `summary.json` and the live API give it.
    pub fn name(self) -> &'static str {
        match self {
            LinkState::NoData => "no_data",
            LinkState::Init => "init",
            LinkState::Valid => "valid",
            LinkState::Invalid => "invalid",
        }
    }
}

/// Thresholds of the state machine over a window of period statuses (E2E_SMConfigType).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowConfig {
    /// Periods in the window (at most 64).
    pub window: u32,
    /// Init → Valid needs at least this many good periods in the window.
    pub min_ok_init: u32,
    /// Valid stays valid with at most this many bad periods in the window.
    pub max_error_valid: u32,
    /// Invalid → Valid needs at least this many good periods (and no more errors than valid).
    pub min_ok_invalid: u32,
}

impl Default for WindowConfig {
    /// 16 periods; valid after 4 good ones; invalid at more than 4 bad ones in 16; back to
    /// valid after 12 good ones.
    fn default() -> Self {
        WindowConfig {
            window: 16,
            min_ok_init: 4,
            max_error_valid: 4,
            min_ok_invalid: 12,
        }
    }
}

/// What the window holds: good and bad periods of the last `window`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WindowTally {
    /// Good periods (`Ok`, `OkSomeLost`).
    pub ok: u32,
    /// Bad periods (`Repeated`, `WrongSequence`, `WrongCrc`).
    pub errors: u32,
    /// Periods in the window.
    pub window: u32,
}

/// E2E's windowed state machine: one status per period in, the link state out. `NoNewData`
/// counts as neither good nor bad (a real-time loop may see a period without a frame and the
/// next with two), so a silent link is the watchdog's business, not the window's.
#[derive(Debug, Clone)]
pub struct LinkWindow {
    cfg: WindowConfig,
    /// Bit i: the i-th newest period was good / bad.
    ok_bits: u64,
    err_bits: u64,
    state: LinkState,
}

impl LinkWindow {
    /// A window in `NoData`.
    pub fn new(cfg: WindowConfig) -> Self {
        let window = cfg.window.clamp(1, 64);
        LinkWindow {
            cfg: WindowConfig { window, ..cfg },
            ok_bits: 0,
            err_bits: 0,
            state: LinkState::NoData,
        }
    }

    /// The state now.
    pub fn state(&self) -> LinkState {
        self.state
    }

    /// Good and bad periods in the window now, and its length.
    pub fn tally(&self) -> WindowTally {
        WindowTally {
            ok: self.ok_bits.count_ones(),
            errors: self.err_bits.count_ones(),
            window: self.cfg.window,
        }
    }

    /// Adds the status of one period and returns the new state.
    pub fn push(&mut self, s: E2eStatus) -> LinkState {
        let mask = u64::MAX >> (64 - self.cfg.window);
        let (ok, err) = match s {
            E2eStatus::NoNewData => (false, false),
            E2eStatus::Ok | E2eStatus::OkSomeLost => (true, false),
            E2eStatus::Repeated | E2eStatus::WrongSequence | E2eStatus::WrongCrc => (false, true),
        };
        self.ok_bits = ((self.ok_bits << 1) | u64::from(ok)) & mask;
        self.err_bits = ((self.err_bits << 1) | u64::from(err)) & mask;
        let oks = self.ok_bits.count_ones();
        let errs = self.err_bits.count_ones();
        let c = &self.cfg;
        self.state = match self.state {
            LinkState::NoData if s == E2eStatus::NoNewData => LinkState::NoData,
            LinkState::NoData | LinkState::Init => {
                if errs > c.max_error_valid {
                    LinkState::Invalid
                } else if oks >= c.min_ok_init {
                    LinkState::Valid
                } else {
                    LinkState::Init
                }
            }
            LinkState::Valid if errs > c.max_error_valid => LinkState::Invalid,
            LinkState::Valid => LinkState::Valid,
            LinkState::Invalid if oks >= c.min_ok_invalid && errs <= c.max_error_valid => {
                LinkState::Valid
            }
            LinkState::Invalid => LinkState::Invalid,
        };
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_statuses_follow_the_counter() {
        use CounterCheck as C;
        assert_eq!(E2eStatus::of(C::First, 1), E2eStatus::Ok);
        assert_eq!(E2eStatus::of(C::InSequence, 1), E2eStatus::Ok);
        assert_eq!(E2eStatus::of(C::None, 1), E2eStatus::Ok);
        assert_eq!(E2eStatus::of(C::Duplicate, 3), E2eStatus::Repeated);
        // Delta 3 allows up to 2 lost frames.
        assert_eq!(
            E2eStatus::of(C::Gap { missed: 2 }, 3),
            E2eStatus::OkSomeLost
        );
        assert_eq!(
            E2eStatus::of(C::Gap { missed: 3 }, 3),
            E2eStatus::WrongSequence
        );
        // A stale frame (counter one back, mod 256) is a huge jump.
        assert_eq!(
            E2eStatus::of(C::Gap { missed: 254 }, 3),
            E2eStatus::WrongSequence
        );
        assert!(E2eStatus::OkSomeLost.is_fresh() && !E2eStatus::Repeated.is_fresh());
        assert_eq!(
            E2eStatus::Ok.worst(E2eStatus::WrongCrc),
            E2eStatus::WrongCrc
        );
        assert_eq!(
            E2eStatus::Repeated.worst(E2eStatus::Ok),
            E2eStatus::Repeated
        );
        assert_eq!(E2eStatus::NoNewData.worst(E2eStatus::Ok), E2eStatus::Ok);
    }

    #[test]
    fn link_states_are_found_by_code_and_named() {
        for s in LinkState::ALL {
            assert_eq!(LinkState::from_code(s as u32), Some(s));
        }
        assert_eq!(LinkState::from_code(4), None);
        let names: Vec<_> = LinkState::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names, ["no_data", "init", "valid", "invalid"]);
    }

    #[test]
    fn the_tally_counts_the_window_only() {
        let mut w = LinkWindow::new(WindowConfig::default());
        for _ in 0..3 {
            w.push(E2eStatus::WrongCrc);
        }
        w.push(E2eStatus::NoNewData);
        for _ in 0..20 {
            w.push(E2eStatus::Ok);
        }
        assert_eq!(
            w.tally(),
            WindowTally {
                ok: 16,
                errors: 0,
                window: 16
            }
        );
        w.push(E2eStatus::Repeated);
        w.push(E2eStatus::NoNewData);
        assert_eq!(
            w.tally(),
            WindowTally {
                ok: 14,
                errors: 1,
                window: 16
            }
        );
    }

    #[test]
    fn window_goes_valid_after_enough_good_periods() {
        let mut w = LinkWindow::new(WindowConfig::default());
        assert_eq!(w.push(E2eStatus::NoNewData), LinkState::NoData);
        for _ in 0..3 {
            assert_eq!(w.push(E2eStatus::Ok), LinkState::Init);
        }
        assert_eq!(w.push(E2eStatus::Ok), LinkState::Valid);
        // Silence does not invalidate (the watchdog handles it).
        for _ in 0..40 {
            assert_eq!(w.push(E2eStatus::NoNewData), LinkState::Valid);
        }
    }

    #[test]
    fn window_goes_invalid_on_too_many_errors_and_recovers() {
        let mut w = LinkWindow::new(WindowConfig::default());
        for _ in 0..8 {
            w.push(E2eStatus::Ok);
        }
        // Four bad periods in sixteen are tolerated, the fifth is not.
        for _ in 0..4 {
            assert_eq!(w.push(E2eStatus::Repeated), LinkState::Valid);
        }
        assert_eq!(w.push(E2eStatus::WrongCrc), LinkState::Invalid);
        // Back to valid needs 12 good periods and the errors out of the window.
        let mut n = 0;
        while w.push(E2eStatus::Ok) == LinkState::Invalid {
            n += 1;
            assert!(n < 64);
        }
        assert_eq!(
            n + 1,
            12,
            "12 good periods push the 5 errors out of a 16-window"
        );
    }

    #[test]
    fn errors_before_any_good_period_make_it_invalid() {
        let mut w = LinkWindow::new(WindowConfig::default());
        for _ in 0..5 {
            w.push(E2eStatus::WrongSequence);
        }
        assert_eq!(w.state(), LinkState::Invalid);
    }
}
