//! `Live`: the relaxed atomics the loop publishes and the status thread reads, and
//! [`report_events`], which logs on that thread what the loop decided.

use super::*;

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
    /// Compute time of a period (its work, from the start of the period to the wait).
    pub compute: Histogram,
    /// Rotor speed at the end of the last step, Hz as `f64` bits.
    pub speed_hz_bits: AtomicU64,
    /// The drive's speed command of the last step, Hz as `f64` bits.
    pub speed_command_hz_bits: AtomicU64,
    /// Touchdown contact onsets since the start (per catcher, at step ends).
    pub contacts: AtomicU64,
    /// Command frames and silent periods per E2E status, in [`StatusCounts::NAMES`] order.
    pub e2e: [AtomicU64; StatusCounts::NAMES.len()],
    /// Trips per cause, indexed by the [`TripCause`] code.
    pub trips_by_cause: [AtomicU64; TripCause::ALL.len()],
    /// [`LinkState`](crate::supervision::e2e::LinkState) code of E2E's window.
    pub link: AtomicU32,
    /// Good periods in E2E's window now.
    pub window_ok: AtomicU32,
    /// Bad periods in E2E's window now.
    pub window_errors: AtomicU32,
    /// Steps since the controller's last fresh heartbeat (`u64::MAX`: none yet, or not
    /// monitored).
    pub heartbeat_age_steps: AtomicU64,
    /// The loop rate the controller's last heartbeat said, Hz as `f64` bits (0: never said).
    pub controller_rate_said_bits: AtomicU64,
    /// The end-to-end loop delay τ (see `LoopDelay`).
    pub loop_delay: Histogram,
    /// Time on the wire of the frames received and sent, ns (worst case, `[can]` bit rates).
    pub wire_ns: AtomicU64,
    /// Samples published to the panel's stream ring, and those it had no room for.
    pub stream_published: AtomicU64,
    /// See [`Live::stream_published`].
    pub stream_dropped: AtomicU64,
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
            // Compute time: the same buckets.
            compute: Histogram::new(100, 100_000),
            speed_hz_bits: AtomicU64::new(0),
            speed_command_hz_bits: AtomicU64::new(0),
            contacts: AtomicU64::new(0),
            e2e: Default::default(),
            trips_by_cause: Default::default(),
            link: AtomicU32::new(0),
            window_ok: AtomicU32::new(0),
            window_errors: AtomicU32::new(0),
            heartbeat_age_steps: AtomicU64::new(u64::MAX),
            controller_rate_said_bits: AtomicU64::new(0),
            // τ: 1 µs buckets up to 100 ms.
            loop_delay: Histogram::new(1_000, 100_000),
            wire_ns: AtomicU64::new(0),
            stream_published: AtomicU64::new(0),
            stream_dropped: AtomicU64::new(0),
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
    TripCause::from_code(code).map_or("unknown", TripCause::describe)
}
