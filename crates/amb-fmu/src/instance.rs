//! One FMU instance without the C ABI: the FMI 3.0 co-simulation state machine, the
//! parameters and inputs of [`crate::layout`], and the plant of `amb-core` that
//! [`Instance::do_step`] advances. Every refusal is an `Err` with the one line the entry
//! point logs; [`Instance::do_step`] allocates nothing unless it fails.

use std::f64::consts::TAU;

use amb_core::plant::{AxisCommand, Plant, PlantInput};
use amb_rig::assembly::build_plant;
use amb_rig::config::{Override, Rig, Source};
use amb_rig::scenario::Scenario;

use crate::layout::{Causality, Layout, Slot, Type};

/// The states of FMI 3.0 co-simulation this FMU has (no event mode, no configuration mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// After instantiation or `fmi3Reset`: parameters and inputs may be set.
    Instantiated,
    /// Between `fmi3EnterInitializationMode` and `fmi3ExitInitializationMode`.
    InitializationMode,
    /// `fmi3DoStep` may be called.
    StepMode,
    /// After `fmi3Terminate`: values may be read.
    Terminated,
    /// A call failed in the plant (non-finite state, touchdown overload): values may be read,
    /// then only `fmi3Reset` or `fmi3FreeInstance`.
    Error,
}

/// Name of the rig inside `resources/`.
pub const RIG_RESOURCE: &str = "rig.toml";

/// A step count is whole when it is within this fraction of a step of an integer.
const STEP_SLACK: f64 = 1e-9;

/// The instantiation token of a rig text: FNV-1a 64 of its bytes, in braces (the token
/// `modelDescription.xml` carries and `fmi3InstantiateCoSimulation` checks).
pub fn token(rig_text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in rig_text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{{amb-hil-rig-{h:016x}}}")
}

/// Parameter values of an instance (`None`: the rig's own, nothing overridden).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Parameters {
    seed: Option<u64>,
    sensor_noise: bool,
    levitated: bool,
    initial_speed_hz: f64,
    log_decrement: Option<f64>,
}

impl Parameters {
    const START: Parameters = Parameters {
        seed: None,
        sensor_noise: true,
        levitated: true,
        initial_speed_hz: 0.0,
        log_decrement: None,
    };
}

/// One instance of the FMU.
pub struct Instance {
    layout: Layout,
    rig_text: String,
    state: State,
    parameters: Parameters,
    command_a: Box<[f64]>,
    bias_a: Box<[f64]>,
    speed_command_hz: f64,
    drive_enable: bool,
    commands: Box<[AxisCommand]>,
    /// Built when it is first needed after the parameters last changed.
    plant: Option<Plant>,
}

impl Instance {
    /// An instance of the rig `rig_text` (the FMU's `resources/rig.toml`).
    pub fn new(rig_text: &str) -> Result<Instance, String> {
        let rig =
            Rig::from_source(&Source::inline(RIG_RESOURCE, rig_text)).map_err(|e| e.to_string())?;
        let layout = Layout::of(&rig).map_err(|e| e.to_string())?;
        let axes = layout.axes;
        let mut i = Instance {
            rig_text: rig_text.to_string(),
            state: State::Instantiated,
            parameters: Parameters::START,
            command_a: vec![0.0; axes].into(),
            bias_a: layout.nominal_bias_a.clone().into(),
            speed_command_hz: 0.0,
            drive_enable: true,
            commands: vec![AxisCommand::default(); axes].into(),
            plant: None,
            layout,
        };
        i.reset();
        Ok(i)
    }

    /// The variables.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The plant, once built (after initialization).
    pub fn plant(&self) -> Option<&Plant> {
        self.plant.as_ref()
    }

    /// `fmi3Reset`: back to Instantiated with every start value, from any state.
    pub fn reset(&mut self) {
        self.state = State::Instantiated;
        self.parameters = Parameters::START;
        self.command_a.fill(0.0);
        self.bias_a.copy_from_slice(&self.layout.nominal_bias_a);
        self.speed_command_hz = 0.0;
        self.drive_enable = true;
        self.plant = None;
    }

    fn expect(&self, allowed: &[State], call: &str) -> Result<(), String> {
        if allowed.contains(&self.state) {
            Ok(())
        } else {
            Err(format!("{call} is not allowed in state {:?}", self.state))
        }
    }

    /// `fmi3EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self, start_time_s: f64) -> Result<(), String> {
        self.expect(&[State::Instantiated], "fmi3EnterInitializationMode")?;
        if start_time_s != 0.0 {
            return Err(format!(
                "start time {start_time_s} s: this FMU starts at t = 0 s"
            ));
        }
        self.state = State::InitializationMode;
        Ok(())
    }

    /// `fmi3ExitInitializationMode`: builds the plant with the parameters set.
    pub fn exit_initialization_mode(&mut self) -> Result<(), String> {
        self.expect(&[State::InitializationMode], "fmi3ExitInitializationMode")?;
        self.build()?;
        self.state = State::StepMode;
        Ok(())
    }

    /// `fmi3Terminate`.
    pub fn terminate(&mut self) -> Result<(), String> {
        self.expect(&[State::StepMode], "fmi3Terminate")?;
        self.state = State::Terminated;
        Ok(())
    }

    /// The rig with the parameters that were set applied as overrides, and its plant in the
    /// initial state: the assembly `amb-hil simulate` uses ([`build_plant`]).
    fn build(&mut self) -> Result<(), String> {
        if self.plant.is_some() {
            return Ok(());
        }
        let p = self.parameters;
        let mut sets: Vec<(String, String)> = Vec::new();
        if let Some(seed) = p.seed {
            sets.push(("model.seed".into(), seed.to_string()));
        }
        if !p.sensor_noise {
            let sensors = self
                .layout
                .variables
                .iter()
                .filter(|v| matches!(v.slot, Slot::Sensor(k) if k % 2 == 0))
                .count();
            for s in 0..sensors {
                sets.push((format!("sensor[{s}].noise"), "0.0".into()));
            }
            sets.push(("current_sensor.noise".into(), "0.0".into()));
        }
        if let Some(d) = p.log_decrement {
            sets.push(("inner_damping.log_decrement".into(), format!("{d:?}")));
        }
        let overrides = sets
            .iter()
            .map(|(k, v)| Override::flag(k, v))
            .collect::<amb_rig::Result<Vec<_>>>()
            .map_err(|e| e.to_string())?;
        let rig = Rig::from_source(
            &Source::inline(RIG_RESOURCE, &self.rig_text).with_overrides(&overrides),
        )
        .map_err(|e| e.to_string())?;
        let mut scenario = Scenario::constant("fmu", p.initial_speed_hz, 0.0);
        scenario.levitated = p.levitated;
        let (_, plant) = build_plant(&rig, &scenario).map_err(|e| e.to_string())?;
        if plant.axes() != self.layout.axes {
            return Err(format!(
                "the plant has {} AMB axes, the model description {}",
                plant.axes(),
                self.layout.axes
            ));
        }
        self.plant = Some(plant);
        Ok(())
    }

    fn variable(&self, vr: u32, ty: Type) -> Result<(Slot, Causality), String> {
        let v = self
            .layout
            .variables
            .get(vr as usize)
            .ok_or_else(|| format!("no variable with value reference {vr}"))?;
        if v.ty != ty {
            return Err(format!(
                "variable {} (value reference {vr}) is {:?}, not {ty:?}",
                v.name, v.ty
            ));
        }
        Ok((v.slot, v.causality))
    }

    fn check_get(&self, vrs: &[u32], n_values: usize) -> Result<(), String> {
        self.expect(
            &[
                State::InitializationMode,
                State::StepMode,
                State::Terminated,
                State::Error,
            ],
            "fmi3Get",
        )?;
        if vrs.len() != n_values {
            return Err(format!(
                "{} value references but {n_values} values: every variable is a scalar",
                vrs.len()
            ));
        }
        Ok(())
    }

    fn check_set(&self, causality: Causality, vr: u32) -> Result<(), String> {
        let ok = match causality {
            Causality::Parameter => {
                matches!(self.state, State::Instantiated | State::InitializationMode)
            }
            Causality::Input => matches!(
                self.state,
                State::Instantiated | State::InitializationMode | State::StepMode
            ),
            Causality::Independent | Causality::Output => false,
        };
        if ok {
            Ok(())
        } else {
            Err(format!(
                "variable {} ({causality:?}) cannot be set in state {:?}",
                self.layout.variables[vr as usize].name, self.state
            ))
        }
    }

    /// `fmi3GetFloat64`. Allocation-free unless it fails.
    pub fn get_f64(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), String> {
        self.check_get(vrs, out.len())?;
        if self.state == State::InitializationMode {
            self.build()?;
        }
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            let (slot, _) = self.variable(vr, Type::Float64)?;
            *o = match slot {
                Slot::InitialSpeed => self.parameters.initial_speed_hz,
                Slot::LogDecrement => self
                    .parameters
                    .log_decrement
                    .or(self.layout.log_decrement)
                    .unwrap_or(0.0),
                Slot::Command(a) => self.command_a[a],
                Slot::Bias(b) => self.bias_a[b],
                Slot::SpeedCommand => self.speed_command_hz,
                slot => {
                    let p = self.plant.as_ref().ok_or("the plant is not built yet")?;
                    let out = p.outputs();
                    match slot {
                        Slot::Time => p.time_s(),
                        Slot::Sensor(k) => out.displacement[k].value,
                        Slot::Coil(j) => p.coil_current_a(j),
                        Slot::AmbForce(a) => out.amb_force_n[a],
                        Slot::Speed => p.speed_rad_s() / TAU,
                        Slot::Angle => p.angle_rad(),
                        Slot::ContactFx(t) => out.contact[t].fx,
                        Slot::ContactFy(t) => out.contact[t].fy,
                        Slot::ContactNormal(t) => out.contact[t].normal_n,
                        _ => return Err(format!("value reference {vr} has no Float64 value")),
                    }
                }
            };
        }
        Ok(())
    }

    /// `fmi3SetFloat64`.
    pub fn set_f64(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        if vrs.len() != values.len() {
            return Err("every variable is a scalar: as many values as references".into());
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            let (slot, causality) = self.variable(vr, Type::Float64)?;
            self.check_set(causality, vr)?;
            if !x.is_finite() {
                return Err(format!(
                    "{} = {x}: not a finite number",
                    self.layout.variables[vr as usize].name
                ));
            }
            match slot {
                Slot::InitialSpeed => {
                    self.parameters.initial_speed_hz = x;
                    self.plant = None;
                }
                Slot::LogDecrement => {
                    self.parameters.log_decrement = Some(x);
                    self.plant = None;
                }
                Slot::Command(a) => self.command_a[a] = x,
                Slot::Bias(b) => self.bias_a[b] = x,
                Slot::SpeedCommand => self.speed_command_hz = x,
                _ => return Err(format!("value reference {vr} cannot be set")),
            }
        }
        Ok(())
    }

    /// `fmi3GetUInt64`.
    pub fn get_u64(&mut self, vrs: &[u32], out: &mut [u64]) -> Result<(), String> {
        self.check_get(vrs, out.len())?;
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            match self.variable(vr, Type::UInt64)?.0 {
                Slot::Seed => *o = self.parameters.seed.unwrap_or(self.layout.seed),
                _ => return Err(format!("value reference {vr} has no UInt64 value")),
            }
        }
        Ok(())
    }

    /// `fmi3SetUInt64`.
    pub fn set_u64(&mut self, vrs: &[u32], values: &[u64]) -> Result<(), String> {
        if vrs.len() != values.len() {
            return Err("every variable is a scalar: as many values as references".into());
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            let (slot, causality) = self.variable(vr, Type::UInt64)?;
            self.check_set(causality, vr)?;
            match slot {
                Slot::Seed => {
                    self.parameters.seed = Some(x);
                    self.plant = None;
                }
                _ => return Err(format!("value reference {vr} cannot be set")),
            }
        }
        Ok(())
    }

    /// `fmi3GetBoolean`.
    pub fn get_bool(&mut self, vrs: &[u32], out: &mut [bool]) -> Result<(), String> {
        self.check_get(vrs, out.len())?;
        if self.state == State::InitializationMode {
            self.build()?;
        }
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            *o = match self.variable(vr, Type::Boolean)?.0 {
                Slot::SensorNoise => self.parameters.sensor_noise,
                Slot::Levitated => self.parameters.levitated,
                Slot::DriveEnable => self.drive_enable,
                Slot::Contact(t) => {
                    let p = self.plant.as_ref().ok_or("the plant is not built yet")?;
                    p.contact_mask() & (1 << t) != 0
                }
                _ => return Err(format!("value reference {vr} has no Boolean value")),
            };
        }
        Ok(())
    }

    /// `fmi3SetBoolean`.
    pub fn set_bool(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), String> {
        if vrs.len() != values.len() {
            return Err("every variable is a scalar: as many values as references".into());
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            let (slot, causality) = self.variable(vr, Type::Boolean)?;
            self.check_set(causality, vr)?;
            match slot {
                Slot::SensorNoise => {
                    self.parameters.sensor_noise = x;
                    self.plant = None;
                }
                Slot::Levitated => {
                    self.parameters.levitated = x;
                    self.plant = None;
                }
                Slot::DriveEnable => self.drive_enable = x,
                _ => return Err(format!("value reference {vr} cannot be set")),
            }
        }
        Ok(())
    }

    /// `fmi3DoStep` from `t_s` over `h_s`: `h_s` must be a whole number of plant steps (the
    /// rig's loop period). The inputs are held over the step. A non-finite state or a
    /// touchdown overload (a penetration beyond the catcher's clearance) is an error and
    /// leaves the instance in [`State::Error`]. Allocation-free unless it fails.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), String> {
        self.expect(&[State::StepMode], "fmi3DoStep")?;
        let step_s = self.layout.step_s;
        let n = (h_s / step_s).round();
        if !(h_s.is_finite() && n >= 1.0 && (h_s - n * step_s).abs() <= STEP_SLACK * step_s) {
            return Err(format!(
                "communication step {h_s} s is not a whole multiple of the plant step \
                 {step_s} s (the rig's loop period)"
            ));
        }
        let plant = self.plant.as_mut().ok_or("the plant is not built")?;
        if (t_s - plant.time_s()).abs() > 0.5 * step_s {
            return Err(format!(
                "communication point {t_s} s, but the FMU is at {} s",
                plant.time_s()
            ));
        }
        for (a, c) in self.commands.iter_mut().enumerate() {
            *c = AxisCommand {
                bias_a: self.bias_a[a / 2],
                control_a: self.command_a[a],
            };
        }
        let speed_command_rad_s = if self.drive_enable {
            self.speed_command_hz * TAU
        } else {
            0.0
        };
        for _ in 0..n as u64 {
            let input = PlantInput {
                axes: &self.commands,
                speed_command_rad_s,
            };
            if let Err(e) = plant.step(&input) {
                self.state = State::Error;
                return Err(format!("at t = {} s: {e}", plant.time_s()));
            }
            for (t, c) in plant.outputs().contact.iter().enumerate() {
                if c.penetration_m > self.layout.clearance_m[t] {
                    self.state = State::Error;
                    return Err(format!(
                        "at t = {} s: touchdown overload at catcher {t}: penetration {} m \
                         beyond its clearance {} m",
                        plant.time_s(),
                        c.penetration_m,
                        self.layout.clearance_m[t]
                    ));
                }
            }
        }
        Ok(())
    }
}
