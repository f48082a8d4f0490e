//! The run summary: what a run did, as `summary.json` says it (steps, timing, frames,
//! supervision, faults, vibration zones), built from the emulator and its `Live` counters.

use super::*;

/// Receive counters, for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RxStatsReport {
    /// Frames accepted.
    pub accepted: u64,
    /// Unknown ids (ignored).
    pub unknown_ids: u64,
    /// Wrong classic/FD kind or remote frames.
    pub wrong_kind: u64,
    /// Wrong length.
    pub wrong_length: u64,
    /// Bad CRC.
    pub bad_crc: u64,
    /// Rolling-counter jumps.
    pub counter_gaps: u64,
    /// Frames estimated lost from the jumps.
    pub frames_missed: u64,
    /// Repeated counters.
    pub counter_duplicates: u64,
    /// Frames the kernel dropped from the socket's receive queue.
    pub kernel_drops: u64,
    /// Frames received while the commands were ignored (controller-loss fault).
    pub ignored: u64,
    /// Periods whose commands asked a coil for a current outside 0 … the amplifier's limit
    /// (bias ± control): the amplifier saturates, as a real one does.
    pub commands_out_of_range: u64,
}

impl From<RxStats> for RxStatsReport {
    fn from(s: RxStats) -> Self {
        RxStatsReport {
            accepted: s.accepted,
            unknown_ids: s.unknown_id,
            wrong_kind: s.wrong_kind,
            wrong_length: s.wrong_length,
            bad_crc: s.bad_crc,
            counter_gaps: s.counter_gaps,
            frames_missed: s.frames_missed,
            counter_duplicates: s.duplicates,
            kernel_drops: 0,
            ignored: 0,
            commands_out_of_range: 0,
        }
    }
}

/// The end-to-end loop delay τ: loop frame sent → the command echoing its counter seen by
/// the loop. In lock-step the loop waits on the bus, so τ is the controller's round trip; in
/// real time the loop looks at the bus once per period (at its start), so τ there is the
/// delay the plant actually sees, rounded up to the next period start.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct LoopDelay {
    /// τ, µs.
    pub tau_us: Percentiles,
    /// Age of the commands when applied, periods (0: they answer the newest frame).
    pub command_age_periods_max: u64,
    /// The crossover frequency of the phase cost, Hz.
    pub crossover_hz: f64,
    /// Phase-margin cost 360°·f_c·τ at the mean τ, degrees.
    pub phase_cost_deg: f64,
    /// The same at p99 τ, degrees.
    pub phase_cost_deg_p99: f64,
}

/// The conditions the interface's error frames reported (SocketCAN error class bits). After
/// bus-off the socket stays open: the interface restarts on its own (`restart-ms`) and frames
/// flow again; meanwhile sends fail and are counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct BusEvents {
    /// The CAN controller went bus-off.
    pub bus_off: u64,
    /// It restarted after bus-off.
    pub restarted: u64,
    /// Error-passive reports (receive or transmit).
    pub error_passive: u64,
    /// Error-warning reports.
    pub warnings: u64,
    /// No acknowledgement of a frame.
    pub no_ack: u64,
    /// Protocol violations and bus errors.
    pub protocol: u64,
    /// Controller buffer overflows.
    pub overflows: u64,
    /// Anything else (timeouts, lost arbitration, back to error active, transceiver).
    pub other: u64,
}

/// One trip in the summary, in steps and seconds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TripReport {
    /// Step of the trip.
    pub step: u64,
    /// Time of the trip, s.
    pub time_s: f64,
    /// Why.
    pub cause: TripCause,
    /// Step of the release (None: tripped at the end).
    pub released_step: Option<u64>,
    /// Time in the safe state, s (to the release or the end of the run).
    pub safe_s: f64,
}

/// What the supervision decided over the run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SupervisionReport {
    /// State at the end.
    pub state_end: Option<SupervisorState>,
    /// The E2E link state at the end.
    pub link_end: Option<LinkState>,
    /// The safe-state policy.
    pub safe_state: Option<SafeState>,
    /// The release policy.
    pub release: Option<ReleasePolicy>,
    /// Every trip, in order.
    pub trips: Vec<TripReport>,
    /// Total time in the safe state, s.
    pub safe_s: f64,
    /// Command frames and silent periods per E2E status.
    pub statuses: StatusCounts,
    /// The fault flags of the last frame sent.
    pub flags_end: u32,
    /// The first received message that came with the wrong classic/FD kind.
    pub kind_mismatch: Option<String>,
    /// The loop rate the controller's heartbeat said last (`ctrl.loop_rate_hz`), Hz; None:
    /// not mapped or never said.
    pub controller_rate_hz: Option<f64>,
    /// Heartbeats whose loop rate was not the emulator's.
    pub rate_mismatches: u64,
    /// The interface major the controller's heartbeat said last (`ctrl.interface_major`);
    /// None: not mapped or never said (a client of interface 1). Another major than the
    /// emulator's (`interface_major`) trips `interface_mismatch`.
    pub controller_interface_major: Option<u32>,
    /// The interface version the emulator speaks, `major.minor`.
    pub interface_version: String,
}

/// The figures of a run (`--summary FILE`).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Summary {
    /// Rig name.
    pub rig: String,
    /// Transport used.
    pub iface: String,
    /// Lock-step (virtual time).
    pub lockstep: bool,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Plant steps done.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time of the loop, s.
    pub wall_s: f64,
    /// Steps per wall second.
    pub steps_per_s: f64,
    /// Periods whose work ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped (`--overrun skip`).
    pub skipped_periods: u64,
    /// Wake-up latency (real-time mode), µs.
    pub latency_us: Percentiles,
    /// Work per period (drain to send), µs.
    pub compute_us: Percentiles,
    /// Frames received.
    pub frames_in: u64,
    /// Frames sent.
    pub frames_out: u64,
    /// Sends that failed (full queue, interface down).
    pub send_failures: u64,
    /// Bus error frames received.
    pub bus_errors: u64,
    /// What the error frames reported.
    pub bus_events: BusEvents,
    /// Touchdown contact onsets: per touchdown bearing, the steps at whose end it is in contact
    /// and at the end of the step before was not, summed over the bearings; a contact at the
    /// start is none (`Plant::contacts_started`). The telemetry's per-bearing normal forces
    /// give the same count when every step is a row (`--telemetry-every 1`).
    pub touchdown_contacts: u64,
    /// Touchdown contact bits at the end.
    pub touchdown_mask_end: u32,
    /// Trips (watchdog, heartbeat, E2E window, operator).
    pub watchdog_trips: u64,
    /// Step of the first trip.
    pub watchdog_first_trip_step: Option<u64>,
    /// Safe state applied on a trip.
    pub safe_state: Option<SafeState>,
    /// What the supervision decided.
    pub supervision: SupervisionReport,
    /// Fault injection: every event with its step.
    pub faults: FaultLog,
    /// Telemetry rows handed to the writer.
    pub telemetry_rows: u64,
    /// Telemetry rows dropped (writer queue full).
    pub telemetry_dropped: u64,
    /// Traffic records dropped (writer queue full).
    pub traffic_dropped: u64,
    /// Loop delay.
    pub loop_delay: LoopDelay,
    /// Lock-step waits that timed out: the controller stopped answering (each one starts a
    /// stretch of `lockstep_silent_steps`).
    pub lockstep_timeouts: u64,
    /// Lock-step steps taken without waiting because the controller had stopped answering.
    pub lockstep_silent_steps: u64,
    /// Lock-step periods with no answer to wait for: an injected bus fault dropped, delayed,
    /// stopped or corrupted the frame the controller answers on.
    pub lockstep_unawaited: u64,
    /// Lock-step answers that repeated an answered frame's echo (a frozen controller re-sending
    /// its last command): they pace the loop; the supervision judges them.
    pub lockstep_repeats: u64,
    /// Answers that came while a controller-loss fault made the emulator ignore them: they
    /// pace the loop, their commands are not applied.
    pub ignored_answers: u64,
    /// Lock-step start-up: times the first loop frames were sent again because no controller
    /// had answered them yet (one per [`STARTUP_RESEND_NS`](super::STARTUP_RESEND_NS) of
    /// waiting, or the timeout if shorter).
    pub startup_resends: u64,
    /// Receive counters.
    pub rx: RxStatsReport,
    /// Largest radius each sensor read, m, by sensor name.
    pub peak_displacement_m: std::collections::BTreeMap<String, f64>,
    /// The smallest touchdown clearance C_min, m.
    pub clearance_m: Option<f64>,
    /// ISO 14839-2 vibration zone of each sensor's largest radius against C_min.
    pub vibration_zones: std::collections::BTreeMap<String, amb_rig::zones::VibrationVerdict>,
    /// Plant fault that ended the run.
    pub fault: Option<String>,
    /// Why the run ended: `duration`, `stopped`, `fault`, `overruns`.
    pub ended_by: String,
    /// Real-time set-up obtained.
    pub rt: rt::RtReport,
}

impl Summary {
    /// Whether the run repeats bit for bit: lock-step, and no wait ran out on the wall-clock
    /// timeout (a step taken without the controller's answer depends on the machine's load).
    pub fn repeatable(&self) -> bool {
        self.lockstep && self.lockstep_timeouts == 0 && self.lockstep_silent_steps == 0
    }

    /// One line per duration histogram (wake-up latency, compute, loop delay τ) that had
    /// samples above its range: their percentiles beyond it read the maximum.
    pub fn range_notes(&self) -> Vec<String> {
        [
            (&self.latency_us, "wake-up latency"),
            (&self.compute_us, "compute time"),
            (&self.loop_delay.tau_us, "loop delay τ"),
        ]
        .into_iter()
        .filter_map(|(p, what)| p.range_note(what))
        .collect()
    }
}

impl Emulator {
    /// The figures so far.
    pub fn summary(&self, clock: &dyn Clock, live: &Live) -> Summary {
        let steps = self.plant.step_count();
        let rate = self.cfg.rate_hz;
        let wall_s = if self.started {
            clock.now_ns().saturating_sub(self.t0_mono_ns) as f64 / 1e9
        } else {
            0.0
        };
        let tau = live.loop_delay.percentiles();
        let fc = self.cfg.crossover_hz;
        let sup = &self.supervisor;
        let trips: Vec<TripReport> = sup
            .records()
            .iter()
            .map(|r: &TripRecord| TripReport {
                step: r.step,
                time_s: r.step as f64 / rate,
                cause: r.cause,
                released_step: r.released_step,
                safe_s: (r.released_step.unwrap_or(steps) - r.step) as f64 / rate,
            })
            .collect();
        let mut rx: RxStatsReport = (*self.endpoint.stats()).into();
        rx.ignored = self.ignored;
        rx.commands_out_of_range = self.out_of_range;
        rx.kernel_drops = self.values.rx_dropped;
        Summary {
            rig: self.rig_name.clone(),
            iface: self.iface.clone(),
            lockstep: self.cfg.pacing.is_lockstep(),
            rate_hz: rate,
            steps,
            simulated_s: self.plant.time_s(),
            wall_s,
            steps_per_s: if wall_s > 0.0 {
                steps as f64 / wall_s
            } else {
                0.0
            },
            overruns: self.deadline.overruns,
            skipped_periods: self.deadline.skipped,
            latency_us: live.latency.percentiles(),
            compute_us: live.compute.percentiles(),
            frames_in: self.frames_in,
            frames_out: self.frames_out,
            send_failures: self.send_failures,
            bus_errors: self.bus_errors,
            bus_events: self.bus_events,
            touchdown_contacts: self.plant.contacts_started() - self.contacts_at_start,
            touchdown_mask_end: self.values.touchdown_mask,
            watchdog_trips: sup.trips(),
            watchdog_first_trip_step: sup.records().first().map(|r| r.step),
            safe_state: (sup.trips() > 0).then_some(sup.config().safe.policy),
            supervision: SupervisionReport {
                state_end: Some(sup.state()),
                link_end: Some(sup.link()),
                safe_state: Some(sup.config().safe.policy),
                release: Some(sup.config().release),
                trips,
                safe_s: sup.safe_steps() as f64 / rate,
                statuses: sup.counts(),
                flags_end: self.values.fault_flags,
                kind_mismatch: self
                    .kind_mismatch
                    .map(|m| self.endpoint.input_name(m).to_string()),
                controller_rate_hz: (self.controller_rate_hz > 0.0)
                    .then_some(self.controller_rate_hz),
                rate_mismatches: self.rate_mismatches,
                controller_interface_major: Some(sup.controller_major()).filter(|&m| m > 0),
                interface_version: format!(
                    "{}.{}",
                    amb_can::version::INTERFACE.major,
                    amb_can::version::INTERFACE.minor
                ),
            },
            faults: self.faults.log(rate),
            telemetry_rows: self.telemetry_rows,
            telemetry_dropped: self.telemetry_dropped,
            traffic_dropped: self.traffic_dropped,
            loop_delay: LoopDelay {
                tau_us: tau,
                command_age_periods_max: self.command_age_max,
                crossover_hz: fc,
                phase_cost_deg: 360.0 * fc * tau.mean * 1e-6,
                phase_cost_deg_p99: 360.0 * fc * tau.p99 * 1e-6,
            },
            lockstep_timeouts: self.lockstep_timeouts,
            lockstep_silent_steps: self.lockstep_silent_steps,
            lockstep_unawaited: self.lockstep_unawaited,
            lockstep_repeats: self.echo.repeats(),
            ignored_answers: self.ignored_answers,
            startup_resends: self.startup_resends,
            rx,
            peak_displacement_m: self
                .sensor_names
                .iter()
                .cloned()
                .zip(self.peak_radius_m.iter().copied())
                .collect(),
            clearance_m: self.clearance_m,
            vibration_zones: match self.clearance_m {
                Some(c) => self
                    .sensor_names
                    .iter()
                    .cloned()
                    .zip(
                        self.peak_radius_m
                            .iter()
                            .map(|&p| amb_rig::zones::vibration_zone(p, c)),
                    )
                    .collect(),
                None => Default::default(),
            },
            fault: self.fault.map(|f| f.to_string()),
            ended_by: String::new(),
            rt: rt::RtReport::default(),
        }
    }
}
