//! One end of the CAN link, for both ends: [`Endpoint`] encodes the messages its side sends
//! (from that side's values: [`EmulatorValues`] for the emulator, [`ControllerCommands`] for
//! the controller) and checks and decodes the messages it receives into the other side's
//! values. The emulator is [`EmulatorEndpoint`], the simulated controller and reference
//! client is [`PeerEndpoint`]: the same code, so the two ends cannot disagree about counters,
//! CRCs, echoes or multiplexed pages.
//!
//! Per period: no allocation, no string or hash look-up; each signal has a precomputed slot
//! (its quantity, role and unit scale).
//!
//! * Sent rolling counters: in loop messages (no `GenMsgCycleTime`) the caller's loop counter
//!   (the emulator: the low bits of the plant step, so all loop frames of one period carry the
//!   same value); in cyclic messages a per-message frame count.
//! * Multiplexed messages go through their pages: when page 0 exists it is every other frame
//!   (it carries the urgent content) and the other pages take turns in between (0, 1, 0, 2, …);
//!   otherwise the pages take turns.

use super::values::{ControllerCommands, EmulatorValues, Side};
use super::{MappedMessage, Mapping, SlotKind};
use crate::codec::{decode_raw, encode_raw, MessagePlan, SignalPlan};
use crate::crc;
use crate::Frame;

/// The emulator's end: sends [`EmulatorValues`], receives [`ControllerCommands`].
pub type EmulatorEndpoint = Endpoint<EmulatorValues, ControllerCommands>;
/// The controller's end: sends [`ControllerCommands`], receives [`EmulatorValues`].
pub type PeerEndpoint = Endpoint<ControllerCommands, EmulatorValues>;

/// Role of one signal of a compiled message.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role<Q> {
    Unmapped,
    Value(Q),
    Counter,
    Crc,
    Echo,
    Mux,
}

#[derive(Debug, Clone)]
struct Msg<Q> {
    plan: MessagePlan,
    cycle_time_ms: Option<u32>,
    /// Role and SI per signal unit, per signal.
    slots: Box<[(Role<Q>, f64)]>,
    key: u32,
    counter: Option<usize>,
    echo: Option<usize>,
    pages: Box<[u64]>,
    crc: bool,
    is_loop: bool,
    /// Sent: frames so far; received: unused.
    sent: u64,
    /// Received: the last rolling counter.
    last_counter: Option<u64>,
    /// Sent every `every` periods.
    every: u64,
}

impl<Q: Copy + PartialEq> Msg<Q> {
    fn compile<S: Side<Q = Q>>(m: &MappedMessage, rate_hz: f64) -> Msg<Q> {
        let slots: Box<[(Role<Q>, f64)]> = m
            .slots
            .iter()
            .map(|s| {
                let role = match s.kind {
                    SlotKind::Unmapped => Role::Unmapped,
                    SlotKind::Quantity(q) => S::quantity(q).map_or(Role::Unmapped, Role::Value),
                    SlotKind::Counter => Role::Counter,
                    SlotKind::Crc => Role::Crc,
                    SlotKind::EchoCounter => Role::Echo,
                    SlotKind::MuxSwitch => Role::Mux,
                };
                (role, s.si_per_unit)
            })
            .collect();
        let find = |r: Role<Q>| slots.iter().position(|(x, _)| *x == r);
        Msg {
            counter: find(Role::Counter),
            echo: find(Role::Echo),
            crc: find(Role::Crc).is_some(),
            is_loop: slots
                .iter()
                .any(|(r, _)| matches!(r, Role::Value(q) if S::is_loop(*q))),
            key: id_key(m.plan.id, m.plan.extended),
            pages: m.pages.clone().into(),
            every: periods(m.cycle_time_ms, rate_hz),
            cycle_time_ms: m.cycle_time_ms,
            plan: m.plan.clone(),
            slots,
            sent: 0,
            last_counter: None,
        }
    }

    /// The page of the `k`-th frame of a multiplexed message.
    fn page(&self, k: u64) -> Option<u64> {
        let n = self.pages.len() as u64;
        match n {
            0 => None,
            1 => Some(self.pages[0]),
            _ if self.pages[0] == 0 => Some(if k % 2 == 0 {
                0
            } else {
                self.pages[1 + ((k / 2) % (n - 1)) as usize]
            }),
            _ => Some(self.pages[(k % n) as usize]),
        }
    }
}

/// Result of one [`Endpoint::encode_due`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TxReport {
    /// Frames written to the front of the output slice.
    pub frames: usize,
    /// Signals saturated to their DBC range.
    pub clamped: usize,
    /// Bit p: a frame of page p of a multiplexed message went out (p < 64).
    pub pages: u64,
}

/// What [`Endpoint::accept`] did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxOutcome {
    /// Decoded; values updated. `counter` tells how its rolling counter compared.
    Accepted {
        /// Index of the message among the received ones.
        message: usize,
        /// Rolling-counter check.
        counter: CounterCheck,
    },
    /// No mapped message has this id: ignored.
    UnknownId,
    /// Remote frame, or classic/FD kind not as the DBC says: rejected.
    WrongKind {
        /// Index of the message whose id it has.
        message: usize,
    },
    /// Payload length differs from the DBC: rejected.
    WrongLength {
        /// Index of the message whose id it has.
        message: usize,
    },
    /// CRC mismatch: rejected.
    BadCrc {
        /// Index of the message whose id it has.
        message: usize,
    },
}

/// Rolling-counter comparison with the previous frame of the same message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterCheck {
    /// The message has no counter.
    None,
    /// First frame of this message.
    First,
    /// Previous + 1 (mod 2ⁿ).
    InSequence,
    /// Same as the previous one.
    Duplicate,
    /// Jumped; `missed` frames lost (mod 2ⁿ; also stale or reordered frames show here).
    Gap {
        /// Frames missing between the previous and this one.
        missed: u32,
    },
}

/// Receive counters (monotonic since start).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Frames accepted.
    pub accepted: u64,
    /// Frames with an id we do not map (ignored).
    pub unknown_id: u64,
    /// Remote frames or the wrong classic/FD kind (rejected).
    pub wrong_kind: u64,
    /// Frames with a length other than the DBC's (rejected).
    pub wrong_length: u64,
    /// Frames with a bad CRC (rejected).
    pub bad_crc: u64,
    /// Counter jumps seen.
    pub counter_gaps: u64,
    /// Frames estimated lost from counter jumps.
    pub frames_missed: u64,
    /// Repeated counters seen.
    pub duplicates: u64,
}

fn id_key(id: u32, extended: bool) -> u32 {
    id | if extended { 0x8000_0000 } else { 0 }
}

fn low_mask(bits: u32) -> u64 {
    u64::MAX >> (64 - bits.clamp(1, 64))
}

/// Periods between sends of a message with `cycle_ms` at `rate_hz` (1 for loop messages).
pub fn periods(cycle_ms: Option<u32>, rate_hz: f64) -> u64 {
    match cycle_ms {
        None => 1,
        Some(ms) => ((f64::from(ms) * rate_hz / 1000.0).round() as u64).max(1),
    }
}

/// Id, kind and length of a frame of `plan` (`brs`: bit-rate switch on FD frames).
fn set_header(f: &mut Frame, plan: &MessagePlan, brs: bool) {
    f.id = plan.id;
    f.extended = plan.extended;
    f.fd = plan.fd;
    f.brs = plan.fd && brs;
    f.esi = false;
    f.rtr = false;
    f.len = plan.len as u8;
}

/// One end of the link: `O` is what it sends, `I` what it receives (see the module doc).
#[derive(Debug, Clone)]
pub struct Endpoint<O: Side, I: Side> {
    out: Box<[Msg<O::Q>]>,
    inp: Box<[Msg<I::Q>]>,
    scratch: Box<[f64]>,
    received: I,
    stats: RxStats,
    period: u64,
    brs: bool,
    echo: Option<u32>,
    loop_counter: Option<u32>,
}

impl Endpoint<EmulatorValues, ControllerCommands> {
    /// The emulator's end of `mapping` at `rate_hz`; `brs`: bit-rate switch on FD frames.
    pub fn emulator(mapping: &Mapping, rate_hz: f64, brs: bool) -> Self {
        Endpoint::new(
            &mapping.tx,
            &mapping.rx,
            ControllerCommands::new(mapping.bearings),
            rate_hz,
            brs,
        )
    }
}

impl Endpoint<ControllerCommands, EmulatorValues> {
    /// The controller's end of `mapping` (the directions swap).
    pub fn peer(mapping: &Mapping, rate_hz: f64, brs: bool) -> Self {
        Endpoint::new(
            &mapping.rx,
            &mapping.tx,
            EmulatorValues::new(mapping.sensors, 2 * mapping.bearings),
            rate_hz,
            brs,
        )
    }
}

impl<O: Side, I: Side> Endpoint<O, I> {
    fn new(
        out: &[MappedMessage],
        inp: &[MappedMessage],
        received: I,
        rate_hz: f64,
        brs: bool,
    ) -> Self {
        let out: Box<[Msg<O::Q>]> = out.iter().map(|m| Msg::compile::<O>(m, rate_hz)).collect();
        let inp: Box<[Msg<I::Q>]> = inp.iter().map(|m| Msg::compile::<I>(m, rate_hz)).collect();
        let n = out
            .iter()
            .map(|m| m.slots.len())
            .chain(inp.iter().map(|m| m.slots.len()))
            .max()
            .unwrap_or(0);
        Endpoint {
            out,
            inp,
            scratch: vec![0.0; n].into(),
            received,
            stats: RxStats::default(),
            period: 0,
            brs,
            echo: None,
            loop_counter: None,
        }
    }

    // ------------------------------------------------------------ sending

    /// Most frames one period can produce (size the frame slice with it).
    pub fn max_frames(&self) -> usize {
        self.out.len()
    }

    /// Number of messages this end sends.
    pub fn outputs(&self) -> usize {
        self.out.len()
    }

    /// Name of sent message `i`.
    pub fn output_name(&self, i: usize) -> &str {
        &self.out[i].plan.name
    }

    /// Whether sent message `i` is the loop frame (sent once per period and answered).
    pub fn output_is_loop(&self, i: usize) -> bool {
        self.out[i].is_loop
    }

    /// Whether sent message `i` carries `q`.
    pub fn output_carrying(&self, i: usize, q: O::Q) -> bool {
        self.out[i].slots.iter().any(|(r, _)| *r == Role::Value(q))
    }

    /// Whether sent message `i` is multiplexed (goes through pages).
    pub fn output_has_pages(&self, i: usize) -> bool {
        !self.out[i].pages.is_empty()
    }

    /// CAN id of sent message `i` (without the extended flag).
    pub fn output_id(&self, i: usize) -> u32 {
        self.out[i].plan.id
    }

    /// Whether `f` is a frame of sent message `i` (id and format).
    pub fn is_output(&self, i: usize, f: &Frame) -> bool {
        let p = &self.out[i].plan;
        f.id == p.id && f.extended == p.extended
    }

    /// The rolling-counter signal of sent message `i` and whether the message has a CRC.
    pub fn output_counter(&self, i: usize) -> Option<(SignalPlan, bool)> {
        let m = &self.out[i];
        m.counter.map(|c| (*m.plan.signal(c), m.crc))
    }

    /// `GenMsgCycleTime` of sent message `i`, ms (`None`: a loop message).
    pub fn output_cycle_ms(&self, i: usize) -> Option<u32> {
        self.out[i].cycle_time_ms
    }

    /// Encodes the messages due this period into `frames[..report.frames]`, in DBC order,
    /// and advances to the next period: loop messages every period with rolling counter
    /// `loop_counter`, cyclic ones every `round(cycle_ms · rate / 1000)` periods with their
    /// own frame count. Messages that do not fit `frames` are skipped.
    pub fn encode_due(&mut self, v: &O, loop_counter: u64, frames: &mut [Frame]) -> TxReport {
        let mut rep = TxReport::default();
        let period = self.period;
        self.period += 1;
        for i in 0..self.out.len() {
            if period % self.out[i].every != 0 {
                continue;
            }
            let Some(f) = frames.get_mut(rep.frames) else {
                break;
            };
            let counter = if self.out[i].cycle_time_ms.is_none() {
                loop_counter
            } else {
                self.out[i].sent
            };
            let echo = u64::from(self.loop_counter.unwrap_or(0));
            let (clamped, page) = self.encode_message(i, v, counter, echo, f);
            rep.clamped += clamped;
            if let Some(p) = page.filter(|p| *p < 64) {
                rep.pages |= 1 << p;
            }
            rep.frames += 1;
        }
        rep
    }

    /// Encodes sent message `i` now (the controller's way: it decides when): its own rolling
    /// counter (+1 per frame), `echo` (the counter of the frame answered) in its echo signal,
    /// CRC last. Returns the number of signals clamped to the DBC range.
    pub fn encode(&mut self, i: usize, v: &O, echo: u64, out: &mut Frame) -> usize {
        let counter = self.out[i].sent;
        self.encode_message(i, v, counter, echo, out).0
    }

    fn encode_message(
        &mut self,
        i: usize,
        v: &O,
        counter: u64,
        echo: u64,
        f: &mut Frame,
    ) -> (usize, Option<u64>) {
        let t = &mut self.out[i];
        let page = t.page(t.sent);
        let plan = &t.plan;
        for (k, &(role, si_per_unit)) in t.slots.iter().enumerate() {
            let bits = plan.signal(k).length();
            self.scratch[k] = match role {
                Role::Value(q) => v.get(q, bits) / si_per_unit,
                Role::Mux => page.unwrap_or(0) as f64,
                Role::Unmapped | Role::Counter | Role::Crc | Role::Echo => 0.0,
            };
        }
        set_header(f, plan, self.brs);
        f.data = [0; 64];
        let data = &mut f.data[..plan.len];
        let clamped = plan.encode(&self.scratch, data).unwrap_or(0);
        for (slot, raw) in [(t.counter, counter), (t.echo, echo)] {
            if let Some(k) = slot {
                let sig = plan.signal(k);
                let _ = encode_raw(sig, raw & low_mask(sig.length()), data);
            }
        }
        if t.crc {
            crc::seal(data);
        }
        t.sent += 1;
        (clamped, page)
    }

    // ------------------------------------------------------------ receiving

    /// CAN ids (without flags) and extended flags of the received messages, for kernel
    /// receive filters.
    pub fn input_ids(&self) -> impl Iterator<Item = (u32, bool)> + '_ {
        self.inp.iter().map(|m| (m.plan.id, m.plan.extended))
    }

    /// Number of messages this end receives.
    pub fn inputs(&self) -> usize {
        self.inp.len()
    }

    /// Name of received message `i`.
    pub fn input_name(&self, i: usize) -> &str {
        &self.inp[i].plan.name
    }

    /// Whether received message `i` is the other side's loop frame.
    pub fn input_is_loop(&self, i: usize) -> bool {
        self.inp.get(i).is_some_and(|m| m.is_loop)
    }

    /// `GenMsgCycleTime` of received message `i`, ms.
    pub fn input_cycle_ms(&self, i: usize) -> Option<u32> {
        self.inp[i].cycle_time_ms
    }

    /// Whether received message `i` is sent as CAN FD.
    pub fn input_is_fd(&self, i: usize) -> bool {
        self.inp[i].plan.fd
    }

    /// The first received message that carries `q`.
    pub fn input_carrying(&self, q: I::Q) -> Option<usize> {
        self.inp
            .iter()
            .position(|m| m.slots.iter().any(|(r, _)| *r == Role::Value(q)))
    }

    /// The newest values received (SI).
    pub fn received(&self) -> &I {
        &self.received
    }

    /// The receive counters.
    pub fn stats(&self) -> &RxStats {
        &self.stats
    }

    /// The last echo of our loop counter received (in any message with an echo signal).
    pub fn echo(&self) -> Option<u32> {
        self.echo
    }

    /// The rolling counter of the last accepted loop frame of the other side: what an answer
    /// must echo.
    pub fn loop_counter(&self) -> Option<u32> {
        self.loop_counter
    }

    /// The echo a received loop command frame carries, if it is one that [`Endpoint::accept`]
    /// would take (known id, kind, length and CRC), without storing anything: how a deaf
    /// emulator (an injected controller loss) still keeps pace with the answers it ignores.
    pub fn peek_loop_echo(&self, f: &Frame) -> Option<u32> {
        let key = id_key(f.id, f.extended);
        let r = self.inp.iter().find(|m| m.key == key)?;
        let data = f.payload();
        if !r.is_loop || f.rtr || f.fd != r.plan.fd || data.len() != r.plan.len {
            return None;
        }
        if r.crc && !crc::verify(data) {
            return None;
        }
        decode_raw(r.plan.signal(r.echo?), data)
            .ok()
            .map(|v| v as u32)
    }

    /// Checks one received frame — kind (classic/FD, no remote frames), length, CRC, decoding,
    /// rolling counter — and stores its values (newest value per signal wins). Counts what
    /// happened. Never panics, never allocates.
    pub fn accept(&mut self, f: &Frame) -> RxOutcome {
        let key = id_key(f.id, f.extended);
        let Some(mi) = self.inp.iter().position(|m| m.key == key) else {
            self.stats.unknown_id += 1;
            return RxOutcome::UnknownId;
        };
        let r = &mut self.inp[mi];
        let plan = &r.plan;
        if f.rtr || f.fd != plan.fd {
            self.stats.wrong_kind += 1;
            return RxOutcome::WrongKind { message: mi };
        }
        let data = f.payload();
        if data.len() != plan.len || plan.decode(data, &mut self.scratch).is_err() {
            self.stats.wrong_length += 1;
            return RxOutcome::WrongLength { message: mi };
        }
        if r.crc && !crc::verify(data) {
            self.stats.bad_crc += 1;
            return RxOutcome::BadCrc { message: mi };
        }
        let counter = match r.counter {
            None => CounterCheck::None,
            Some(c) => {
                let sig = plan.signal(c);
                let now = decode_raw(sig, data).unwrap_or(0);
                let mask = low_mask(sig.length());
                let check = match r.last_counter {
                    None => CounterCheck::First,
                    Some(prev) if now == prev => CounterCheck::Duplicate,
                    Some(prev) => match now.wrapping_sub(prev) & mask {
                        1 => CounterCheck::InSequence,
                        step => CounterCheck::Gap {
                            missed: (step.wrapping_sub(1) & mask) as u32,
                        },
                    },
                };
                r.last_counter = Some(now);
                match check {
                    CounterCheck::Duplicate => self.stats.duplicates += 1,
                    CounterCheck::Gap { missed } => {
                        self.stats.counter_gaps += 1;
                        self.stats.frames_missed += u64::from(missed);
                    }
                    CounterCheck::None | CounterCheck::First | CounterCheck::InSequence => {}
                }
                if r.is_loop {
                    self.loop_counter = Some(now as u32);
                }
                check
            }
        };
        if let Some(e) = r.echo {
            self.echo = decode_raw(plan.signal(e), data).ok().map(|v| v as u32);
        }
        for (&(role, si_per_unit), v) in r.slots.iter().zip(self.scratch.iter()) {
            if let Role::Value(q) = role {
                let x = v * si_per_unit;
                // Inactive multiplexed signals decode as NaN: they keep their last value.
                if x.is_finite() {
                    self.received.set(q, x);
                }
            }
        }
        self.stats.accepted += 1;
        RxOutcome::Accepted {
            message: mi,
            counter,
        }
    }
}
