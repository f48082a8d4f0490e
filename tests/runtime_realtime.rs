//! The real-time branch of the loop (`Pacing::RealTime`, the default of `amb-hil run`)
//! through `Emulator::cycle`, on a test clock: time moves only when the loop sleeps, and it
//! wakes `late_ns` after each deadline, so deadlines, overruns, skipped periods and the
//! latency histogram are exact. The controller is the test itself, answering over the
//! in-process loopback with the controller's end of the rig's mapping (`PeerEndpoint`) when
//! it chooses to — so the watchdog, the start-up grace and the loop delay are checked in real
//! time too.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use amb_can::mapping::{ControllerCommands, PeerEndpoint, RxOutcome};
use amb_can::transport::{loopback_pair, Loopback, RxEvent, Transport};
use amb_can::Frame;
use amb_emu::runtime::clock::{Clock, OverrunPolicy};
use amb_emu::runtime::writer::Sinks;
use amb_emu::runtime::{Emulator, Io, Live, LoopConfig, Pacing, Stop};
use amb_rig::config::load_rig;
use amb_rig::config::Rig;
use amb_rig::scenario::Scenario;

const RATE_HZ: f64 = 5000.0;
const PERIOD_NS: u64 = 200_000;

/// Time moves only by sleeping: `sleep_until(d)` wakes at `d + late_ns`.
struct TestClock {
    now: AtomicU64,
    late_ns: u64,
}

impl TestClock {
    /// At `now_ns`, waking `late_ns` after each deadline.
    fn new(now_ns: u64, late_ns: u64) -> Self {
        TestClock {
            now: AtomicU64::new(now_ns),
            late_ns,
        }
    }
}

impl Clock for TestClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::Relaxed)
    }
    fn sleep_until(&self, deadline_ns: u64) {
        self.now
            .fetch_max(deadline_ns + self.late_ns, Ordering::Relaxed);
    }
}

fn rig() -> Rig {
    load_rig(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
        &[],
    )
    .unwrap()
}

fn emulator(rig: &Rig, edit: impl FnOnce(&mut LoopConfig)) -> Emulator {
    let mut cfg = LoopConfig::new(RATE_HZ);
    cfg.speed_profile = None;
    edit(&mut cfg);
    Emulator::new(rig, &Scenario::constant("rt", 0.0, 1.0), cfg, "loopback").unwrap()
}

/// The test's controller: answers every loop frame it has read with a CTRL_LOOP echoing it,
/// and sends DRIVE_CMD and CTRL_HEARTBEAT every 50th answer.
struct Controller {
    end: Loopback,
    set: PeerEndpoint,
    commands: ControllerCommands,
    frame: Frame,
    answered: u64,
}

impl Controller {
    fn new(rig: &Rig, end: Loopback) -> Self {
        let can = rig.can.as_ref().unwrap();
        let mut commands = ControllerCommands::new(2);
        commands.ctrl_state = 2;
        Controller {
            set: PeerEndpoint::peer(&can.mapping, RATE_HZ, can.brs()),
            commands,
            end,
            frame: Frame::classic(0, false, &[]).unwrap(),
            answered: 0,
        }
    }

    /// Reads what the emulator sent; answers the loop frames if `answer`.
    fn serve(&mut self, answer: bool) {
        while let Some(ev) = self.end.try_recv() {
            let RxEvent::Frame(f) = ev else { continue };
            let RxOutcome::Accepted { message, .. } = self.set.accept(&f.frame) else {
                panic!("the emulator sent a bad frame: {:?}", f.frame);
            };
            if !answer || !self.set.input_is_loop(message) {
                continue;
            }
            let echo = u64::from(self.set.loop_counter().unwrap());
            for i in 0..self.set.outputs() {
                if self.set.output_is_loop(i) || self.answered % 50 == 0 {
                    self.set.encode(i, &self.commands, echo, &mut self.frame);
                    self.end.send(&self.frame);
                }
            }
            self.answered += 1;
        }
    }
}

fn io<'a>(
    t: &'a mut Loopback,
    clock: &'a TestClock,
    sinks: &'a mut Sinks,
    live: &'a Live,
    stop: &'a AtomicBool,
) -> Io<'a> {
    Io {
        transport: t,
        clock,
        sinks,
        live,
        stop,
    }
}

/// Deadlines advance by whole periods from the previous one; every wake-up 30 µs late is
/// recorded as 30 µs of latency; waking 250 µs late makes every period overrun (its work
/// ends after the next deadline), which `count` counts, `skip` answers by skipping the missed
/// deadline, and `abort:5` turns into an error at the fifth.
#[test]
fn deadlines_latency_and_overrun_policies() {
    let rig = rig();
    let (mut a, mut b) = loopback_pair(1 << 16);
    let (live, never) = (Live::default(), AtomicBool::new(false));
    let mut sinks = Sinks::default();
    // On time but 30 µs late at each wake-up: no overrun.
    let clock = TestClock::new(1_000_000, 30_000);
    let mut emu = emulator(&rig, |c| c.supervision.startup_grace_s = 0.0);
    let mut io_ = io(&mut a, &clock, &mut sinks, &live, &never);
    emu.start(&mut io_).unwrap();
    for _ in 0..1000 {
        assert_eq!(emu.cycle(&mut io_).unwrap(), Stop::No);
    }
    while b.try_recv().is_some() {}
    let s = emu.summary(&clock, &live);
    assert_eq!(s.overruns, 0);
    assert_eq!(clock.now_ns(), 1_000_000 + 1000 * PERIOD_NS + 30_000);
    assert_eq!(s.latency_us.count, 1000);
    assert_eq!((s.latency_us.p99, s.latency_us.max), (30.0, 30.0));
    // 250 µs late: each period's work ends after the next deadline (all but the first,
    // which starts on time).
    for (policy, overruns, skipped) in
        [(OverrunPolicy::Count, 99, 0), (OverrunPolicy::Skip, 99, 99)]
    {
        let live = Live::default();
        let clock = TestClock::new(0, 250_000);
        let mut emu = emulator(&rig, |c| {
            c.pacing = Pacing::RealTime { overrun: policy };
            c.supervision.startup_grace_s = 0.0;
        });
        let mut io_ = io(&mut a, &clock, &mut sinks, &live, &never);
        emu.start(&mut io_).unwrap();
        for _ in 0..100 {
            emu.cycle(&mut io_).unwrap();
        }
        while b.try_recv().is_some() {}
        let s = emu.summary(&clock, &live);
        assert_eq!(
            (s.overruns, s.skipped_periods),
            (overruns, skipped),
            "{policy:?}"
        );
        assert_eq!(live.overruns.load(Ordering::Relaxed), overruns);
        // The overrun bit is latched into the fault flags the controller sees.
        assert_ne!(s.supervision.flags_end & 0x08, 0);
    }
    let live = Live::default();
    let clock = TestClock::new(0, 250_000);
    let mut emu = emulator(&rig, |c| {
        c.pacing = Pacing::RealTime {
            overrun: OverrunPolicy::Abort(5),
        };
        c.supervision.startup_grace_s = 0.0;
    });
    let mut io_ = io(&mut a, &clock, &mut sinks, &live, &never);
    emu.start(&mut io_).unwrap();
    let mut n = 0;
    let err = loop {
        match emu.cycle(&mut io_) {
            Ok(_) => n += 1,
            Err(e) => break e,
        }
        assert!(n < 100);
    };
    assert!(err.to_string().contains("5 overruns"), "{err}");
    assert_eq!(err.exit_code(), 1);
}

/// In real time the controller answers each frame within its period; the commands are
/// applied at the next period start (age 0) and τ is the time to that start. Then it stops:
/// the watchdog trips 20 ms (100 periods) of loop time after the last fresh command, while the
/// loop keeps its deadlines.
#[test]
fn the_watchdog_trips_in_real_time_when_the_answers_stop() {
    let rig = rig();
    let (mut a, b) = loopback_pair(1 << 16);
    let mut ctrl = Controller::new(&rig, b);
    let (live, never) = (Live::default(), AtomicBool::new(false));
    let mut sinks = Sinks::default();
    let clock = TestClock::new(0, 0);
    let mut emu = emulator(&rig, |_| {});
    let mut io_ = io(&mut a, &clock, &mut sinks, &live, &never);
    emu.start(&mut io_).unwrap();
    for k in 0..1000u64 {
        ctrl.serve(k < 500);
        assert_eq!(emu.cycle(&mut io_).unwrap(), Stop::No);
    }
    let s = emu.summary(&clock, &live);
    assert_eq!(clock.now_ns(), 1000 * PERIOD_NS, "deadlines kept");
    assert_eq!(s.loop_delay.command_age_periods_max, 0);
    assert_eq!(s.loop_delay.tau_us.max, 200.0, "answered within the period");
    assert_eq!(s.watchdog_trips, 1);
    let t = &s.supervision.trips[0];
    assert_eq!(format!("{:?}", t.cause), "CommandTimeout");
    // Answers to frames 0 … 499, each read by the cycle at the same step: the last fresh
    // command at step 499, the trip when more than 100 steps passed.
    assert_eq!(t.step, 600);
    assert_eq!(live.watchdog_trips.load(Ordering::Relaxed), 1);
}

/// Nobody ever answers: the start-up grace (0.1 s here) ends in a trip `no_controller`, and
/// the status frames the controller would read say so: SupervisorState 2 in page 0 (every
/// 20 ms), TripCause 1 and Trips 1 in page 2 (every 60 ms).
#[test]
fn a_controller_that_never_answers_trips_at_the_end_of_the_grace() {
    let rig = rig();
    let (mut a, b) = loopback_pair(1 << 16);
    let mut ctrl = Controller::new(&rig, b);
    let (live, never) = (Live::default(), AtomicBool::new(false));
    let mut sinks = Sinks::default();
    let clock = TestClock::new(0, 0);
    let mut emu = emulator(&rig, |c| c.supervision.startup_grace_s = 0.1);
    let mut io_ = io(&mut a, &clock, &mut sinks, &live, &never);
    emu.start(&mut io_).unwrap();
    for _ in 0..800 {
        ctrl.serve(false);
        emu.cycle(&mut io_).unwrap();
    }
    ctrl.serve(false);
    let s = emu.summary(&clock, &live);
    assert_eq!(s.supervision.trips.len(), 1);
    assert_eq!(s.supervision.trips[0].step, 500);
    assert_eq!(
        format!("{:?}", s.supervision.trips[0].cause),
        "NoController"
    );
    let seen = ctrl.set.received();
    assert_eq!((seen.supervisor, seen.trip_cause, seen.trips), (2, 1, 1));
    assert_ne!(seen.fault_flags & 1, 0, "safe-state bit");
    assert_eq!(seen.loop_rate_hz, RATE_HZ);
}

/// A transport that reports a bus-off, an error-passive and a restart before the frames of
/// the loopback: the loop counts them by kind, keeps running, and the summary says so.
struct WithBusErrors {
    inner: Loopback,
    errors: Vec<amb_can::transport::ErrorFrame>,
}

impl Transport for WithBusErrors {
    fn send(&mut self, frame: &Frame) -> amb_can::transport::SendOutcome {
        self.inner.send(frame)
    }
    fn try_recv(&mut self) -> Option<RxEvent> {
        match self.errors.pop() {
            Some(e) => Some(RxEvent::Error(e)),
            None => self.inner.try_recv(),
        }
    }
    fn stats(&self) -> amb_can::transport::TransportStats {
        self.inner.stats()
    }
}

#[test]
fn bus_errors_are_counted_by_kind_and_the_loop_goes_on() {
    use amb_can::transport::{err_class, ErrorFrame};
    let rig = rig();
    let (a, mut b) = loopback_pair(1 << 16);
    let e = |class: u32, d1: u8| ErrorFrame {
        class,
        data: [0, d1, 0, 0, 0, 0, 0, 0],
        timestamp_ns: 0,
    };
    let mut t = WithBusErrors {
        inner: a,
        errors: vec![
            e(err_class::RESTARTED, 0),
            e(err_class::CONTROLLER, 0x20),
            e(err_class::BUS_OFF, 0),
        ],
    };
    let (live, never) = (Live::default(), AtomicBool::new(false));
    let mut sinks = Sinks::default();
    let clock = TestClock::new(0, 0);
    let mut emu = emulator(&rig, |c| c.supervision.startup_grace_s = 0.0);
    let mut io_ = Io {
        transport: &mut t,
        clock: &clock,
        sinks: &mut sinks,
        live: &live,
        stop: &never,
    };
    emu.start(&mut io_).unwrap();
    for _ in 0..20 {
        assert_eq!(emu.cycle(&mut io_).unwrap(), Stop::No);
        while b.try_recv().is_some() {}
    }
    let s = emu.summary(&clock, &live);
    assert_eq!(s.bus_errors, 3);
    assert_eq!(
        (
            s.bus_events.bus_off,
            s.bus_events.error_passive,
            s.bus_events.restarted
        ),
        (1, 1, 1)
    );
    assert_eq!(live.bus_off.load(Ordering::Relaxed), 1);
    assert_eq!(s.steps, 20);
}

/// A flood from a second sender: 20 000 frames waiting (unknown ids, and CTRL_LOOP as classic
/// frames — the wrong kind). Each period drains at most `drain_max` (64) of them, so the work
/// per period stays bounded and the deadlines are kept; everything is counted.
#[test]
fn a_flood_is_drained_in_bounded_slices_and_counted() {
    let rig = rig();
    let (mut a, mut b) = loopback_pair(1 << 16);
    for k in 0..20_000u32 {
        let f = if k % 2 == 0 {
            Frame::classic(0x7A0 + (k % 16), false, &[k as u8; 8]).unwrap()
        } else {
            Frame::classic(0x110, false, &[0xEE; 8]).unwrap()
        };
        b.send(&f);
    }
    let (live, never) = (Live::default(), AtomicBool::new(false));
    let mut sinks = Sinks::default();
    let clock = TestClock::new(0, 0);
    let mut emu = emulator(&rig, |c| c.supervision.startup_grace_s = 0.0);
    let mut io_ = io(&mut a, &clock, &mut sinks, &live, &never);
    emu.start(&mut io_).unwrap();
    for _ in 0..100 {
        assert_eq!(emu.cycle(&mut io_).unwrap(), Stop::No);
        while b.try_recv().is_some() {}
    }
    let s = emu.summary(&clock, &live);
    assert_eq!(s.frames_in, 100 * 64, "64 events per period, no more");
    assert_eq!(s.rx.unknown_ids + s.rx.wrong_kind, 6400);
    assert_eq!(s.rx.wrong_kind, 3200);
    assert_eq!(clock.now_ns(), 100 * PERIOD_NS, "deadlines kept");
    assert_eq!(s.supervision.kind_mismatch.as_deref(), Some("CTRL_LOOP"));
    for _ in 0..300 {
        emu.cycle(&mut io_).unwrap();
    }
    let s = emu.summary(&clock, &live);
    assert_eq!(s.frames_in, 20_000, "and all of it, in the end");
}
