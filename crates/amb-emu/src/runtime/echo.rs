//! Lock-step's matching of answers to the frame just sent: every loop command frame must
//! echo the last sensor counter.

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
