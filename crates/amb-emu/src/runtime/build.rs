//! Building the emulator at start-up: the plant in the scenario's initial state, the CAN
//! endpoint of the rig's mapping, the supervision, the faults and the telemetry layout, every
//! buffer of the loop sized once.

use super::*;

impl Emulator {
    /// Builds the plant from the rig and the scenario's initial state (at rest — the static
    /// equilibrium with the coils off — unless `levitated`; no built-in controller: the
    /// controller under test is on the bus), the CAN endpoint from the rig's `[can]` mapping,
    /// the supervision and the scenario's `[[fault]]`s.
    pub fn new(rig: &Rig, scenario: &Scenario, cfg: LoopConfig, iface: &str) -> Result<Emulator> {
        let can = rig.can.as_ref().ok_or_else(|| Error::Config {
            file: rig.path.clone(),
            line: 0,
            key: "can".into(),
            message: "missing: the emulator needs a [can] section".into(),
        })?;
        let rig = rig.with_loop_rate(cfg.rate_hz, "loop rate")?;
        let (_, plant) = build_plant(&rig, scenario)?;
        let mapping = &can.mapping;
        let endpoint = EmulatorEndpoint::emulator(mapping, cfg.rate_hz, can.brs());
        let bearings = mapping.bearings;
        if plant.axes() != 2 * bearings {
            return Err(Error::Config {
                file: rig.path.clone(),
                line: 0,
                key: "can.map".into(),
                message: format!(
                    "the plant has {} AMB axes but the CAN mapping {} bearings: every bearing \
                     of a rig run over CAN must be an AMB",
                    plant.axes(),
                    bearings
                ),
            });
        }
        let layout = Layout::new(
            emulator_columns(rig.sensors.len(), bearings, plant.outputs().contact.len()),
            &Names {
                sensors: rig.sensors.iter().map(|s| s.name.clone()).collect(),
                bearings: rig.bearings.iter().map(|b| b.name.clone()).collect(),
            },
        );
        if layout.kinds.len() > MAX_COLUMNS {
            return Err(Error::Config {
                file: rig.path.clone(),
                line: 0,
                key: "sensor".into(),
                message: format!(
                    "{} telemetry columns; at most {MAX_COLUMNS}",
                    layout.kinds.len()
                ),
            });
        }
        let rate = cfg.rate_hz;
        let s = cfg.supervision;
        let heartbeat_msg = endpoint.input_carrying(CtrlQuantity::CtrlState);
        let heartbeat_cycle_s = heartbeat_msg
            .and_then(|i| endpoint.input_cycle_ms(i))
            .map_or(0.010, |ms| f64::from(ms) * 1e-3);
        let supervision = SupervisionConfig {
            watchdog_steps: steps_of(s.watchdog_s, rate),
            startup_grace_steps: steps_of(s.startup_grace_s, rate),
            heartbeat_timeout_steps: match heartbeat_msg {
                Some(_) => steps_of(
                    f64::from(s.heartbeat_missing_frames) * heartbeat_cycle_s,
                    rate,
                ),
                None => 0,
            },
            max_counter_delta: s.max_counter_delta.max(1),
            window: WindowConfig::default(),
            safe: SafeSequence {
                policy: s.safe_state,
                orientation: rig.rotor.orientation,
                land_hold_steps: steps_of(s.land_hold_s, rate),
                bias_ramp_steps: steps_of(s.bias_ramp_s, rate),
            },
            release: s.release,
            rearm_frames: s.rearm_frames,
        };
        let faults = FaultSet::new(&scenario.faults, &rig, &plant, &endpoint, rate)?;
        let period_ns = (1e9 / rate).round() as u64;
        let contacts_at_start = plant.contacts_started();
        let touchdowns = plant.outputs().contact.len();
        let sends_pages = (0..endpoint.outputs()).any(|i| endpoint.output_has_pages(i));
        let frames = faults.frame_capacity(endpoint.max_frames().max(1));
        let loop_frames = (0..endpoint.outputs())
            .filter(|&i| endpoint.output_is_loop(i))
            .count();
        let answered_output = (0..endpoint.outputs())
            .rev()
            .find(|&i| endpoint.output_is_loop(i))
            .and_then(|i| endpoint.output_counter(i).map(|(plan, crc)| (i, plan, crc)));
        let loop_inputs = (0..endpoint.inputs())
            .filter(|&i| endpoint.input_is_loop(i))
            .count() as u32;
        Ok(Emulator {
            frames: vec![Frame::classic(0, false, &[]).expect("empty frame"); frames].into(),
            axes: vec![AxisCommand::default(); plant.axes()].into(),
            values: EmulatorValues::new(rig.sensors.len(), 2 * bearings),
            supervisor: Supervisor::new(supervision, plant.axes()),
            heartbeat_msg,
            faults,
            control: [None, None],
            injection: None,
            sends_pages,
            loop_frames,
            plant,
            endpoint,
            period_ns,
            layout,
            bitrates: can.bitrates(),
            wire_ns: 0,
            echo: EchoMatcher::with_frames_per_answer(loop_inputs),
            deadline: Deadline::new(0, period_ns),
            started: false,
            t0_mono_ns: 0,
            t0_real_ns: 0,
            command_age_max: 0,
            frames_in: 0,
            frames_out: 0,
            send_failures: 0,
            bus_errors: 0,
            bus_events: BusEvents::default(),
            ignored: 0,
            max_current_a: rig.plant_config()?.amplifier.max_current_a,
            peak_radius_m: vec![0.0; rig.sensors.len()].into(),
            sensor_names: rig.sensors.iter().map(|s| s.name.clone()).collect(),
            clearance_m: amb_rig::assembly::min_clearance_m(&rig)?,
            out_of_range: 0,
            kind_mismatch: None,
            controller_rate_hz: 0.0,
            rate_mismatches: 0,
            lockstep_timeouts: 0,
            startup_resends: 0,
            ignored_answers: 0,
            answered_output,
            answered_frame: None,
            controller_silent: false,
            lockstep_unawaited: 0,
            lockstep_silent_steps: 0,
            telemetry_rows: 0,
            telemetry_dropped: 0,
            traffic_dropped: 0,
            contacts_at_start,
            touchdowns,
            fault: None,
            speed_cmd_hz: 0.0,
            max_jitter_ns: 0,
            row: TelemetryRow::default(),
            iface: iface.to_owned(),
            rig_name: rig.name.clone(),
            cfg,
        })
    }
}
