//! Lock-step's matching of answers to the frame just sent: the answer to a loop frame is the
//! controller's loop command frames echoing that frame's rolling counter.
//!
//! Each reply is one of three things:
//! * **the answer** — it echoes the counter the loop waits for ([`EchoMatcher::expected`]);
//! * **late** — it echoes a frame that was sent and never answered (an answer that missed its
//!   wait): it feeds the loop-delay figure but does not pace the loop;
//! * **a repeat** — it echoes a frame answered already, or none sent: a frozen controller
//!   re-sending its last command in reply to the newest frame. It paces the loop like an
//!   answer (the supervision judges the stale counter), so a frozen controller costs no
//!   timeout per step and the run stays in step with its frames.

/// Matches the controller's `EchoCounter` to the loop frames sent: send time per 8-bit
/// counter value, the counter the loop waits for in lock-step. An answer is whole when all
/// the controller's loop command frames of the period echoed the newest counter (the classic
/// set has two, `CMD_UPPER` and `CMD_LOWER`): the loop then has every axis's command.
#[derive(Debug, Clone)]
pub struct EchoMatcher {
    /// Send time per counter value, ns; `u64::MAX`: answered, or never sent.
    sent_ns: [u64; 256],
    expected: Option<u8>,
    /// Loop command frames per answer (≥ 1).
    frames_per_answer: u32,
    /// Frames echoing `expected` since it was sent.
    echoed: u32,
    /// Repeats since `expected` was sent.
    repeated: u32,
    /// The echo of the last late reply (its other frames are late too).
    late: Option<u8>,
    /// Whole answers that were repeats (a frozen controller), in all.
    repeats: u64,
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
            repeated: 0,
            late: None,
            repeats: 0,
        }
    }

    /// A loop frame with rolling counter `counter` left at `now_ns`: its answer is awaited.
    pub fn sent(&mut self, counter: u8, now_ns: u64) {
        self.sent_ns[usize::from(counter)] = now_ns;
        if self.expected != Some(counter) {
            self.echoed = 0;
            self.repeated = 0;
        }
        self.expected = Some(counter);
    }

    /// This period's answered-on loop frame did not leave intact (dropped, delayed, stopped,
    /// corrupted by an injected fault): no answer is coming, nothing is awaited.
    pub fn expect_none(&mut self) {
        self.expected = None;
        self.echoed = 0;
        self.repeated = 0;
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
            let whole = self.echoed >= self.frames_per_answer;
            if whole {
                self.late = None;
            }
            return (whole, tau);
        }
        if tau.is_some() || self.late == Some(echo) {
            // An answer to a frame whose wait timed out.
            self.late = Some(echo);
            return (false, tau);
        }
        if self.expected.is_none() {
            return (false, None);
        }
        self.repeated += 1;
        let whole = self.repeated >= self.frames_per_answer;
        if whole && self.repeated == self.frames_per_answer {
            self.repeats += 1;
        }
        (whole, None)
    }

    /// The counter the loop waits for (None: no answer is coming this period).
    pub fn expected(&self) -> Option<u8> {
        self.expected
    }

    /// Whole answers that were repeats of an answered frame (a frozen controller), so far.
    pub fn repeats(&self) -> u64 {
        self.repeats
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
        // An answer to the older frame: late, not the match, but its delay counts.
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
        assert_eq!(m.answered(4, 2_200), (false, Some(200)));
        // The start-up re-send of the same frame keeps the count.
        m.sent(4, 2_300);
        assert_eq!(m.answered(4, 2_400), (true, Some(100)));
    }

    /// A frozen controller re-sends the command that answered frame 10 in reply to frames 11
    /// and 12: each reply is a repeat and paces the loop (both frames of a classic answer),
    /// with no delay figure; a real answer is an answer again.
    #[test]
    fn repeats_of_an_answered_frame_pace_like_answers() {
        let mut m = EchoMatcher::with_frames_per_answer(2);
        m.sent(10, 0);
        assert_eq!(m.answered(10, 100), (false, Some(100)));
        assert_eq!(m.answered(10, 110), (true, None));
        m.sent(11, 1_000);
        assert_eq!(m.answered(10, 1_100), (false, None));
        assert_eq!(m.answered(10, 1_110), (true, None));
        m.sent(12, 2_000);
        assert_eq!(m.answered(10, 2_100), (false, None));
        assert_eq!(m.answered(10, 2_110), (true, None));
        assert_eq!(m.repeats(), 2);
        m.sent(13, 3_000);
        assert_eq!(m.answered(13, 3_050), (false, Some(50)));
        assert_eq!(m.answered(13, 3_060), (true, None));
        assert_eq!(m.repeats(), 2);
    }

    /// An answer that missed its wait (frame 20 timed out, frame 21 sent) arrives during the
    /// next wait: both its frames are late and do not count as the answer to frame 21.
    #[test]
    fn a_late_answer_does_not_pace_the_next_frame() {
        let mut m = EchoMatcher::with_frames_per_answer(2);
        m.sent(20, 0);
        m.sent(21, 1_000);
        assert_eq!(m.answered(20, 1_200), (false, Some(1_200)));
        assert_eq!(m.answered(20, 1_210), (false, None));
        assert_eq!(m.answered(21, 1_300), (false, Some(300)));
        assert_eq!(m.answered(21, 1_310), (true, None));
        assert_eq!(m.repeats(), 0);
    }

    /// A period whose loop frame did not leave awaits nothing: replies then pace nothing.
    #[test]
    fn nothing_is_awaited_when_no_frame_left() {
        let mut m = EchoMatcher::default();
        m.sent(5, 0);
        assert_eq!(m.answered(5, 10), (true, Some(10)));
        m.expect_none();
        assert_eq!(m.expected(), None);
        assert_eq!(m.answered(5, 20), (false, None));
        assert_eq!(m.repeats(), 0);
    }
}
