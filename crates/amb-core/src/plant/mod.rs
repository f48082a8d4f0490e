//! The plant: one fixed step of the flexible rotor on its bearings at the sensor polling
//! rate (paper, sections II–III). State: modal coordinates C₁, C₂ (x and y, fixed frame) and
//! their rates, rotor angle φ and speed φ', coil currents and amplifier states.
//!
//! Equations, per transverse direction i (eq. 1 plus the force elements):
//! `m C₁'' + m Ω C₁ = F₁`, `m C₂'' + m Ω C₂ = F₂`, with F the sum of the active elements:
//! bearings (assigned stiffness added back, AMB or linear), gravity, external (non-rotating)
//! modal damping, gyroscopic −φ'·G·C₂' − φ''·G·C₂ (and +φ'·G·C₁' + φ''·G·C₁), unbalance,
//! cross-coupled stiffness, touchdown bearings and the paper's inner damping.
//!
//! Integrator (see ARCHITECTURE.md): an exponential midpoint rule. Over a substep h each
//! mode is propagated exactly as an undamped oscillator under a force held constant,
//! `x'' + ω²x = F/m` (cos, sin and 1 − cos of ω_k·h precomputed). F is evaluated at the
//! start, the state is predicted to h/2 with it, F is evaluated again at that predicted
//! midpoint (positions, velocities, coil currents and rotor angle all at t + h/2), and the
//! whole substep is taken with the midpoint force. Second order; free modes are propagated
//! exactly, so no mode is unstable at any rate and energy without forces is conserved to
//! round-off; a static equilibrium is an exact fixed point with zero velocity, so
//! velocity-dependent forces (damping, friction signs) never see a spurious rate.
//!
//! Faults ([`faults`]): the shell sets actuation faults per AMB axis and mechanical faults
//! (base acceleration, loads, fault unbalances, touchdown offsets) between steps; the step
//! stays allocation-free with all of them active, and with none set it is bit-identical to a
//! plant that never heard of faults.
//!
//! Initial states: [`Plant::settle`] puts the rotor in the static equilibrium of given axis
//! commands (Newton on the modal static balance).
//!
//! Invariants: [`Plant::step`] allocates nothing, takes no lock and does no I/O; all storage
//! is sized in [`Plant::new`]. Same configuration, inputs and seed give bit-identical output.

/// Calls the kernel `$f::<N>` with the mode count `$n` as a constant N for the common sizes
/// (its loops then unroll, and with the slices as arguments need no bounds or alias checks),
/// and `$f::<0>` (the count read at run time) for any other: one match per call. Every
/// kernel does the same operations in the same order for every N, so the results are
/// bit-identical whichever instance runs.
macro_rules! with_modes {
    ($n:expr, $f:ident $(::<$({ $g:expr }),+>)? ($($arg:expr),* $(,)?)) => {
        match $n {
            4 => $f::<4 $($(, { $g })+)?>($($arg),*),
            5 => $f::<5 $($(, { $g })+)?>($($arg),*),
            6 => $f::<6 $($(, { $g })+)?>($($arg),*),
            8 => $f::<8 $($(, { $g })+)?>($($arg),*),
            10 => $f::<10 $($(, { $g })+)?>($($arg),*),
            12 => $f::<12 $($(, { $g })+)?>($($arg),*),
            16 => $f::<16 $($(, { $g })+)?>($($arg),*),
            20 => $f::<20 $($(, { $g })+)?>($($arg),*),
            24 => $f::<24 $($(, { $g })+)?>($($arg),*),
            _ => $f::<0 $($(, { $g })+)?>($($arg),*),
        }
    };
}

pub mod amb;
pub mod amplifier;
pub mod bearing;
pub mod cross_coupling;
pub mod faults;
pub mod imbalance;
pub mod inner_damping;
pub mod kernels;
pub mod sensor;
mod settle;
pub mod station;
pub mod touchdown;

use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::rotor::{ModalModel, StationKind};
use crate::{ModelError, Result};
use amplifier::{dead_zone, AmplifierConfig, CoilAmplifier, SampleLag};
use bearing::{BearingConfig, BearingKind};
use cross_coupling::CrossCoupling;
use faults::{AxisFault, Coast, FaultError, MechanicalFaults};
use imbalance::Unbalance;
use inner_damping::{InnerDamping, InnerDampingLaw};
use kernels::Kernels;
use sensor::{Channel, Reading, Sampler};
pub use settle::Settled;
use station::{StationMotion, StationSet, StationShape};
use touchdown::{ContactForce, TouchdownParams};

/// A displacement sensor of the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Name of the sensor station in the modal model.
    pub name: String,
    /// The measurement channel (both axes alike), m.
    pub channel: Channel,
}

/// A force element placed at a named station of the modal model.
#[derive(Debug, Clone, PartialEq)]
pub struct AtStation<T> {
    /// Station kind in the modal model.
    pub kind: StationKind,
    /// Station name.
    pub station: String,
    /// The element.
    pub element: T,
}

/// The drive that spins the rotor: follows the speed command at a limited acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveConfig {
    /// Largest angular acceleration, rad/s².
    pub max_acceleration_rad_s2: f64,
}

/// Everything the plant needs besides the modal model.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Sensor polling rate = step rate, Hz.
    pub rate_hz: f64,
    /// Integration substeps per step.
    pub substeps: usize,
    /// Bearings (names of bearing stations); AMB bearings own two axes each, x then y.
    pub bearings: Vec<BearingConfig>,
    /// Coil amplifiers.
    pub amplifier: AmplifierConfig,
    /// Displacement sensors.
    pub sensors: Vec<SensorConfig>,
    /// Coil-current measurement, A.
    pub current_sensor: Channel,
    /// Unbalances.
    pub unbalances: Vec<AtStation<Unbalance>>,
    /// Touchdown bearings.
    pub touchdowns: Vec<AtStation<TouchdownParams>>,
    /// Cross-coupled stiffnesses.
    pub cross_couplings: Vec<AtStation<CrossCoupling>>,
    /// Stations where the shell may apply external loads ([`Plant::set_load`]); default none.
    pub load_stations: Vec<(StationKind, String)>,
    /// Unbalances that appear only when a fault sets them ([`Plant::set_fault_unbalance`]):
    /// part loss; absent at start. Default none.
    pub fault_unbalances: Vec<AtStation<Unbalance>>,
    /// Inner damping (None = off).
    pub inner_damping: Option<InnerDampingLaw>,
    /// Non-rotating (external) modal damping ratio ζ_e per mode (last value repeats; empty = 0).
    pub external_damping_ratio: Vec<f64>,
    /// Lateral gravity along −y, m/s² (0 for a vertical rotor).
    pub gravity_m_s2: f64,
    /// The drive.
    pub drive: DriveConfig,
    /// Seed of the sensor-noise generator.
    pub seed: u64,
}

/// Command of one AMB axis: the coil references are bias ± control.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisCommand {
    /// Bias current i₀ of both coils, A.
    pub bias_a: f64,
    /// Control current i_c, A (+ coil gets i₀ + i_c, − coil i₀ − i_c).
    pub control_a: f64,
}

/// Inputs of one step.
#[derive(Debug, Clone, Copy)]
pub struct PlantInput<'a> {
    /// One command per AMB axis (bearing-major, x then y), as the controller sent it.
    pub axes: &'a [AxisCommand],
    /// Drive speed command, rad/s.
    pub speed_command_rad_s: f64,
}

/// A step that could not be completed: the runtime decides what to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlantFault {
    /// The state became NaN or infinite (a force model diverged).
    #[error("plant state is not finite at step {step}")]
    NonFinite {
        /// Step counter when it was detected.
        step: u64,
    },
    /// The input did not have one command per AMB axis.
    #[error("expected {expected} axis commands, got {got}")]
    InputSize {
        /// Axes of the plant.
        expected: usize,
        /// Commands given.
        got: usize,
    },
}

/// Outputs sampled at the end of a step.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// Per sensor: x then y readings.
    pub displacement: Box<[Reading]>,
    /// Per AMB axis: + coil then − coil measured currents.
    pub coil_current: Box<[Reading]>,
    /// Per AMB axis: electromagnet force on the rotor, N.
    pub amb_force_n: Box<[f64]>,
    /// Per touchdown bearing: the last contact force.
    pub contact: Box<[ContactForce]>,
}

#[derive(Clone)]
struct Bearing {
    shape: StationShape,
    /// Row of its station in [`Plant::stations`].
    row: usize,
    assigned: f64,
    kind: BearingKind,
    /// Index of the x axis among the AMB axes (AMB only).
    first_axis: usize,
}

/// The rotor on its bearings. `Clone` copies the whole state (the benchmark starts two
/// plants from one), never in the step.
#[derive(Clone)]
pub struct Plant {
    n: usize,
    /// The instance of the kernels this plant runs (chosen once, in [`Plant::new`]).
    kernels: Kernels,
    mass_kg: f64,
    step_s: f64,
    substep_s: f64,
    substeps: usize,
    // Exact propagation of every mode under a constant force, over h and h/2.
    full: Propagator,
    half: Propagator,
    omega_sq: Box<[f64]>,
    // State.
    c1: Box<[f64]>,
    c2: Box<[f64]>,
    c1_dot: Box<[f64]>,
    c2_dot: Box<[f64]>,
    angle_rad: f64,
    speed_rad_s: f64,
    accel_rad_s2: f64,
    step_count: u64,
    // Force elements.
    bearings: Vec<Bearing>,
    /// The distinct stations of bearings, touchdowns and cross-couplings: their motions
    /// come from one pass over the state per force evaluation, into `motion`.
    stations: StationSet,
    motion: Box<[StationMotion]>,
    /// Modal gyroscopic matrix G, column-major (G·u as a sum of columns, vectorized over rows).
    gyroscopic: Box<[f64]>,
    external_damping: Box<[f64]>,
    gravity_force: Box<[f64]>,
    unbalances: Vec<(StationShape, Unbalance)>,
    /// (sin β, cos β) of each unbalance's phase.
    unbalance_phase: Box<[(f64, f64)]>,
    touchdowns: Vec<(StationShape, TouchdownParams)>,
    /// Row in `stations` of each touchdown bearing.
    touchdown_rows: Box<[usize]>,
    cross_couplings: Vec<(StationShape, CrossCoupling)>,
    /// Row in `stations` of each cross-coupling.
    cross_rows: Box<[usize]>,
    inner_damping: Option<InnerDamping>,
    inner_damping_enabled: bool,
    // Faults in force.
    axis_faults: Box<[AxisFault]>,
    faults: MechanicalFaults,
    /// The spin with the drive tripped, and the friction torque and work on it.
    coast: Coast,
    // Actuation.
    amplifier: AmplifierConfig,
    coils: Box<[CoilAmplifier]>,
    lags: Box<[(SampleLag, SampleLag)]>,
    coil_reference: Box<[f64]>,
    drive: DriveConfig,
    // Sensing.
    sensors: Vec<(StationShape, Sampler)>,
    /// The sensors' stations, one row each in sensor order, and their displacements.
    sensor_set: StationSet,
    sensor_disp: Box<[(f64, f64)]>,
    /// Scratch: the noise of every reading of a step (2 per sensor, then one per coil).
    sensor_noise: Box<[f64]>,
    current_sensor: Sampler,
    rng: Xoshiro256PlusPlus,
    // Scratch.
    f1: Box<[f64]>,
    f2: Box<[f64]>,
    tmp1: Box<[f64]>,
    tmp2: Box<[f64]>,
    // Inner-damping force of the last midpoint.
    inner_f1: Box<[f64]>,
    inner_f2: Box<[f64]>,
    // State at the start of the substep: the live state moves here (a swap of the buffers,
    // not a copy) before the midpoint prediction overwrites the live state.
    c1_0: Box<[f64]>,
    c2_0: Box<[f64]>,
    c1_dot_0: Box<[f64]>,
    c2_dot_0: Box<[f64]>,
    outputs: Outputs,
    contacts_started: u64,
    /// Bit j: touchdown bearing j was in contact at the end of the last step.
    contact_mask: u32,
    warnings: Vec<String>,
}

fn shape_of(model: &ModalModel, kind: StationKind, name: &str) -> Result<StationShape> {
    model
        .station(kind, name)
        .map(|s| StationShape::new(s.shape.as_slice()))
        .ok_or_else(|| {
            ModelError::Plant(format!(
                "no {kind:?} station named `{name}` in the modal model"
            ))
        })
}

impl Plant {
    /// Builds the plant; the rotor starts centred and at rest, coils at zero current.
    pub fn new(model: &ModalModel, config: &PlantConfig) -> Result<Plant> {
        let n = model.modes();
        if !(config.rate_hz.is_finite() && config.rate_hz > 0.0) || config.substeps == 0 {
            return Err(ModelError::Plant(
                "rate and substeps must be positive".into(),
            ));
        }
        let step_s = 1.0 / config.rate_hz;
        let substep_s = step_s / config.substeps as f64;
        let omega: Vec<f64> = model.omega_sq.iter().map(|w2| w2.sqrt()).collect();
        let mut bearings = Vec::new();
        let mut stations = StationSet::new(n);
        let mut axes = 0;
        for b in &config.bearings {
            let first_axis = axes;
            if matches!(b.kind, BearingKind::Amb(_)) {
                axes += 2;
            }
            let shape = shape_of(model, StationKind::Bearing, &b.name)?;
            bearings.push(Bearing {
                row: stations.row_of(&shape),
                shape,
                assigned: b.assigned_stiffness_n_per_m,
                kind: b.kind,
                first_axis,
            });
        }
        let unbalances = place(model, &config.unbalances)?;
        let touchdowns = place(model, &config.touchdowns)?;
        let cross_couplings = place(model, &config.cross_couplings)?;
        let touchdown_rows = touchdowns.iter().map(|(s, _)| stations.row_of(s)).collect();
        let cross_rows = cross_couplings
            .iter()
            .map(|(s, _)| stations.row_of(s))
            .collect();
        let load_shapes = config
            .load_stations
            .iter()
            .map(|(kind, name)| shape_of(model, *kind, name))
            .collect::<Result<Vec<_>>>()?;
        let faults = MechanicalFaults::new(
            model.translation_mass.as_slice(),
            load_shapes,
            place(model, &config.fault_unbalances)?,
            config.touchdowns.len(),
        );
        let sensors = config
            .sensors
            .iter()
            .map(|s| {
                Ok((
                    shape_of(model, StationKind::Sensor, &s.name)?,
                    Sampler::new(s.channel),
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut sensor_set = StationSet::new(n);
        for (shape, _) in &sensors {
            // One row per sensor (not shared: a sensor's index is its row).
            sensor_set.push_row(shape);
        }
        let zeta = |k: usize| {
            config
                .external_damping_ratio
                .get(k)
                .or(config.external_damping_ratio.last())
                .copied()
                .unwrap_or(0.0)
        };
        let coils = (0..2 * axes)
            .map(|_| CoilAmplifier::new(&config.amplifier, 0.5 * substep_s, 0.0))
            .collect();
        let lags = (0..axes)
            .map(|_| {
                (
                    SampleLag::new(config.amplifier.lag_samples, 0.0),
                    SampleLag::new(config.amplifier.lag_samples, 0.0),
                )
            })
            .collect();
        let zeros = || vec![0.0; n].into_boxed_slice();
        let outputs = Outputs {
            displacement: vec![Reading::default(); 2 * config.sensors.len()].into_boxed_slice(),
            coil_current: vec![Reading::default(); 2 * axes].into_boxed_slice(),
            amb_force_n: vec![0.0; axes].into_boxed_slice(),
            contact: vec![ContactForce::default(); config.touchdowns.len()].into_boxed_slice(),
        };
        let mut plant = Plant {
            n,
            kernels: Kernels::detect(),
            mass_kg: model.mass_kg,
            step_s,
            substep_s,
            substeps: config.substeps,
            full: Propagator::new(&omega, substep_s),
            half: Propagator::new(&omega, 0.5 * substep_s),
            omega_sq: model.omega_sq.iter().copied().collect(),
            c1: zeros(),
            c2: zeros(),
            c1_dot: zeros(),
            c2_dot: zeros(),
            angle_rad: 0.0,
            speed_rad_s: 0.0,
            accel_rad_s2: 0.0,
            step_count: 0,
            bearings,
            motion: vec![StationMotion::default(); stations.len()].into_boxed_slice(),
            stations,
            gyroscopic: model.gyroscopic.iter().copied().collect(),
            external_damping: (0..n)
                .map(|k| 2.0 * zeta(k) * omega[k] * model.mass_kg)
                .collect(),
            gravity_force: model
                .translation_mass
                .iter()
                .map(|mt| -config.gravity_m_s2 * mt)
                .collect(),
            unbalance_phase: config
                .unbalances
                .iter()
                .map(|u| u.element.phase_rad.sin_cos())
                .collect(),
            unbalances,
            touchdowns,
            touchdown_rows,
            cross_couplings,
            cross_rows,
            inner_damping: config
                .inner_damping
                .as_ref()
                .map(|law| InnerDamping::new(law, model.mass_kg, model.omega_sq.as_slice())),
            inner_damping_enabled: config.inner_damping.is_some(),
            axis_faults: vec![AxisFault::HEALTHY; axes].into_boxed_slice(),
            faults,
            coast: Coast::new(model.polar_inertia_kg_m2),
            amplifier: config.amplifier,
            coils,
            lags,
            coil_reference: vec![0.0; 2 * axes].into_boxed_slice(),
            drive: config.drive,
            sensor_disp: vec![(0.0, 0.0); sensors.len()].into_boxed_slice(),
            sensor_noise: vec![0.0; 2 * sensors.len() + 2 * axes].into_boxed_slice(),
            sensors,
            sensor_set,
            current_sensor: Sampler::new(config.current_sensor),
            rng: Xoshiro256PlusPlus::seed_from_u64(config.seed),
            f1: zeros(),
            f2: zeros(),
            tmp1: zeros(),
            tmp2: zeros(),
            inner_f1: zeros(),
            inner_f2: zeros(),
            c1_0: zeros(),
            c2_0: zeros(),
            c1_dot_0: zeros(),
            c2_dot_0: zeros(),
            outputs,
            contacts_started: 0,
            contact_mask: 0,
            warnings: Vec::new(),
        };
        plant.warnings = integration_warnings(model, config, substep_s);
        plant.sample_outputs();
        Ok(plant)
    }

    /// What the integrator cannot resolve well at this rate (built once in [`Plant::new`]):
    /// the caller logs these at start-up.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Number of AMB axes (two per AMB bearing).
    pub fn axes(&self) -> usize {
        self.coils.len() / 2
    }

    /// Number of modes n.
    pub fn modes(&self) -> usize {
        self.n
    }

    /// Step length h = 1/rate, s.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step_count
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.step_count as f64 * self.step_s
    }

    /// Rotor angle φ, rad.
    pub fn angle_rad(&self) -> f64 {
        self.angle_rad
    }

    /// Rotor speed φ', rad/s.
    pub fn speed_rad_s(&self) -> f64 {
        self.speed_rad_s
    }

    /// Modal coordinates (C₁, C₂), m.
    pub fn modal_coordinates(&self) -> (&[f64], &[f64]) {
        (&self.c1, &self.c2)
    }

    /// Modal rates (C₁', C₂'), m/s.
    pub fn modal_rates(&self) -> (&[f64], &[f64]) {
        (&self.c1_dot, &self.c2_dot)
    }

    /// Sets the modal state (initial conditions, tests).
    pub fn set_modal_state(&mut self, c1: &[f64], c2: &[f64], c1_dot: &[f64], c2_dot: &[f64]) {
        self.c1.copy_from_slice(c1);
        self.c2.copy_from_slice(c2);
        self.c1_dot.copy_from_slice(c1_dot);
        self.c2_dot.copy_from_slice(c2_dot);
        self.sample_outputs();
    }

    /// Sets rotor angle and speed (initial conditions, prescribed-speed runs).
    pub fn set_spin(&mut self, angle_rad: f64, speed_rad_s: f64) {
        self.angle_rad = angle_rad;
        self.speed_rad_s = speed_rad_s;
    }

    /// Switches inner damping on or off (for comparisons); no effect if not configured.
    pub fn set_inner_damping(&mut self, enabled: bool) {
        self.inner_damping_enabled = enabled && self.inner_damping.is_some();
        self.inner_f1.fill(0.0);
        self.inner_f2.fill(0.0);
    }

    /// Sets what is wrong with AMB axis `axis` (bearing-major, x then y); takes effect from
    /// the next step ([`AxisFault::HEALTHY`] clears it). See [`faults::AxisFault`] for how
    /// each fault acts on the coil currents.
    pub fn set_axis_fault(&mut self, axis: usize, fault: AxisFault) -> Result<(), FaultError> {
        let a = faults::index("AMB axis", axis, self.axes())?;
        fault.validate()?;
        self.axis_faults[a] = fault;
        self.coils[2 * a].set_fault(fault.coil(0));
        self.coils[2 * a + 1].set_fault(fault.coil(1));
        Ok(())
    }

    /// The fault of AMB axis `axis` (None beyond the plant's axes).
    pub fn axis_fault(&self, axis: usize) -> Option<AxisFault> {
        self.axis_faults.get(axis).copied()
    }

    /// Base (seismic) acceleration of the frame that carries bearings, sensors and touchdown
    /// bearings, m/s², fixed-frame x and y, held until changed: acts on the rotor as −m·a
    /// (modal −a·Φᵀ M e); the plant's displacements stay relative to the frame.
    pub fn set_base_acceleration(&mut self, ax_m_s2: f64, ay_m_s2: f64) -> Result<(), FaultError> {
        let ax = faults::finite("base acceleration x, m/s²", ax_m_s2)?;
        let ay = faults::finite("base acceleration y, m/s²", ay_m_s2)?;
        self.faults.base_acceleration_m_s2 = (ax, ay);
        Ok(())
    }

    /// The base acceleration in force, m/s².
    pub fn base_acceleration_m_s2(&self) -> (f64, f64) {
        self.faults.base_acceleration_m_s2
    }

    /// External force (fx, fy), N, at load station `load` (index into
    /// [`PlantConfig::load_stations`]), held over every step until changed: a shock impulse is
    /// a force over k steps, impulse F·k·h.
    pub fn set_load(&mut self, load: usize, fx_n: f64, fy_n: f64) -> Result<(), FaultError> {
        let j = faults::index("load station", load, self.faults.counts().0)?;
        let fx = faults::finite("load x, N", fx_n)?;
        let fy = faults::finite("load y, N", fy_n)?;
        self.faults.loads_n[j] = (fx, fy);
        Ok(())
    }

    /// The force at load station `load`, N (None beyond the load stations).
    pub fn load_n(&self, load: usize) -> Option<(f64, f64)> {
        self.faults.loads_n.get(load).copied()
    }

    /// Scale of fault unbalance `j` ([`PlantConfig::fault_unbalances`]): 0 = absent (the
    /// initial value), 1 = present (part loss); the force is scale·U·(φ'²…) as any unbalance.
    pub fn set_fault_unbalance(&mut self, j: usize, scale: f64) -> Result<(), FaultError> {
        let j = faults::index("fault unbalance", j, self.faults.counts().1)?;
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(FaultError::OutOfRange {
                what: "fault-unbalance scale (finite, ≥ 0)",
                value: scale,
            });
        }
        self.faults.unbalance_scale[j] = scale;
        Ok(())
    }

    /// The scale of fault unbalance `j` (None beyond them).
    pub fn fault_unbalance(&self, j: usize) -> Option<f64> {
        self.faults.unbalance_scale.get(j).copied()
    }

    /// Displaces touchdown bearing `j`'s centre by (dx, dy), m (a rub: the catcher closes in
    /// on the orbit; contact begins where the journal's distance from the displaced centre
    /// exceeds the clearance).
    pub fn set_touchdown_offset(
        &mut self,
        j: usize,
        dx_m: f64,
        dy_m: f64,
    ) -> Result<(), FaultError> {
        let j = faults::index("touchdown bearing", j, self.touchdowns.len())?;
        let dx = faults::finite("touchdown offset x, m", dx_m)?;
        let dy = faults::finite("touchdown offset y, m", dy_m)?;
        self.faults.touchdown_offset_m[j] = (dx, dy);
        Ok(())
    }

    /// The centre offset of touchdown bearing `j`, m (None beyond them).
    pub fn touchdown_offset_m(&self, j: usize) -> Option<(f64, f64)> {
        self.faults.touchdown_offset_m.get(j).copied()
    }

    /// Trips the drive (`true`: it lets go of the rotor, whose spin then coasts under the
    /// touchdown friction, see [`faults`]) or restores it (`false`: it follows the speed
    /// command again from the speed reached); takes effect from the next step.
    pub fn set_drive_tripped(&mut self, tripped: bool) {
        self.coast.tripped = tripped;
    }

    /// Whether the drive is tripped.
    pub fn drive_tripped(&self) -> bool {
        self.coast.tripped
    }

    /// Energy the touchdown friction took from the spin since start, J (−∫ΣT·φ' dt; while
    /// the drive runs, the drive supplies it).
    pub fn spin_friction_work_j(&self) -> f64 {
        self.coast.friction_work_j
    }

    /// True when any fault is in force (an axis fault, a mechanical one, the drive trip).
    pub fn any_fault(&self) -> bool {
        self.axis_faults.iter().any(|f| !f.is_healthy()) || self.faults.any() || self.coast.tripped
    }

    /// Clears every fault: healthy axes, no base acceleration, no loads, fault unbalances
    /// absent, catchers centred, the drive restored.
    pub fn clear_faults(&mut self) {
        for a in 0..self.axes() {
            self.axis_faults[a] = AxisFault::HEALTHY;
            self.coils[2 * a].set_fault(AxisFault::HEALTHY.coil(0));
            self.coils[2 * a + 1].set_fault(AxisFault::HEALTHY.coil(1));
        }
        self.faults.base_acceleration_m_s2 = (0.0, 0.0);
        self.faults.loads_n.fill((0.0, 0.0));
        self.faults.unbalance_scale.fill(0.0);
        self.faults.touchdown_offset_m.fill((0.0, 0.0));
        self.coast.tripped = false;
    }

    /// Outputs of the last step.
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }

    /// Actual current of coil `j` (2·axis + 0 for the + coil, 1 for the − coil), A; 0 for
    /// an index out of range.
    pub fn coil_current_a(&self, j: usize) -> f64 {
        self.coils.get(j).map_or(0.0, |c| c.current_a)
    }

    /// Actual coil currents, A (per axis: + coil then − coil).
    pub fn coil_currents(&self) -> impl Iterator<Item = f64> + '_ {
        self.coils.iter().map(|c| c.current_a)
    }

    /// Touchdown contact onsets since the start: per touchdown bearing, the steps at whose end
    /// it is in contact (normal force > 0) and at the end of the step before was not, summed
    /// over the bearings. A contact at the start (a rotor at rest) is no onset. The same rule
    /// as the telemetry's `touchdown` bits read row by row.
    pub fn contacts_started(&self) -> u64 {
        self.contacts_started
    }

    /// Bit j: touchdown bearing j is in contact (normal force > 0) at the end of the step.
    pub fn contact_mask(&self) -> u32 {
        self.contact_mask
    }

    /// [`Plant::contact_mask`] of the outputs as they are now.
    pub(crate) fn contact_mask_now(&self) -> u32 {
        self.outputs
            .contact
            .iter()
            .enumerate()
            .fold(0, |m, (j, c)| if c.normal_n > 0.0 { m | 1 << j } else { m })
    }

    /// Mechanical energy of the modal oscillators, J: Σ (m/2)(C'² + ω²C²), both directions.
    pub fn modal_energy_j(&self) -> f64 {
        let mut e = 0.0;
        for k in 0..self.n {
            e += self.c1_dot[k].powi(2) + self.c2_dot[k].powi(2);
            e += self.omega_sq[k] * (self.c1[k].powi(2) + self.c2[k].powi(2));
        }
        0.5 * self.mass_kg * e
    }

    /// Physical motion at a station shape (telemetry, tests).
    pub fn motion_at(&self, shape: &StationShape) -> StationMotion {
        shape.motion(&self.c1, &self.c2, &self.c1_dot, &self.c2_dot)
    }

    /// The instance of the kernels this plant runs: the widest the CPU has (AVX-512, AVX2,
    /// else baseline; detected once, in [`Plant::new`]). All give bit-identical states.
    pub fn kernels(&self) -> Kernels {
        self.kernels
    }

    /// Runs `kernels` from now on (one of [`Kernels::available`], to compare the paths; the
    /// state is bit-identical on every one).
    pub fn use_kernels(&mut self, kernels: Kernels) {
        self.kernels = kernels;
    }

    /// Advances one step h with the given commands. Allocation-free.
    pub fn step(&mut self, input: &PlantInput) -> Result<(), PlantFault> {
        if input.axes.len() != self.axes() {
            return Err(PlantFault::InputSize {
                expected: self.axes(),
                got: input.axes.len(),
            });
        }
        // Command → lag → input dead zone → coil references.
        let d = self.amplifier.input_dead_zone_a;
        for (a, cmd) in input.axes.iter().enumerate() {
            let bias = self.lags[a].0.push(cmd.bias_a);
            let control = dead_zone(self.lags[a].1.push(cmd.control_a), d);
            self.coil_reference[2 * a] = bias + control;
            self.coil_reference[2 * a + 1] = bias - control;
        }
        // Drive: reach the command at the limited acceleration (tripped: the spin coasts).
        if !self.coast.tripped {
            let dv_max = self.drive.max_acceleration_rad_s2 * self.step_s;
            let dv = (input.speed_command_rad_s - self.speed_rad_s).clamp(-dv_max, dv_max);
            self.accel_rad_s2 = dv / self.step_s;
        }

        let h = self.substep_s;
        let inv_m = 1.0 / self.mass_kg;
        for _ in 0..self.substeps {
            // Predict the midpoint with the force at the start of the substep.
            self.evaluate_forces(Stage::Predict);
            if self.coast.tripped {
                self.accel_rad_s2 = self
                    .coast
                    .predict(self.angle_rad, self.speed_rad_s, 0.5 * h);
            }
            // The start state becomes the propagators' source; the live buffers are written
            // whole by the propagation.
            std::mem::swap(&mut self.c1_0, &mut self.c1);
            std::mem::swap(&mut self.c2_0, &mut self.c2);
            std::mem::swap(&mut self.c1_dot_0, &mut self.c1_dot);
            std::mem::swap(&mut self.c2_dot_0, &mut self.c2_dot);
            self.propagate(Half, inv_m);
            for (coil, &reference) in self.coils.iter_mut().zip(self.coil_reference.iter()) {
                coil.advance(reference);
            }
            self.advance_spin(0.5 * h);
            // The whole substep with the midpoint force.
            self.evaluate_forces(Stage::Midpoint);
            self.coast.account(self.speed_rad_s, h);
            self.propagate(Full, inv_m);
            for (coil, &reference) in self.coils.iter_mut().zip(self.coil_reference.iter()) {
                coil.advance(reference);
            }
            if self.coast.tripped {
                let (phi, w, a) = (
                    &mut self.angle_rad,
                    &mut self.speed_rad_s,
                    &mut self.accel_rad_s2,
                );
                self.coast.finish(phi, w, a, h);
            } else {
                self.advance_spin(0.5 * h);
            }
        }
        self.angle_rad = self.angle_rad.rem_euclid(std::f64::consts::TAU);
        self.step_count += 1;
        // Contact onsets from the last evaluation's contact forces, per bearing.
        let mask = self.contact_mask_now();
        self.contacts_started += u64::from((mask & !self.contact_mask).count_ones());
        self.contact_mask = mask;
        if !self.state_is_finite() {
            return Err(PlantFault::NonFinite {
                step: self.step_count,
            });
        }
        self.sample_outputs();
        Ok(())
    }

    /// True when every modal coordinate and rate and the speed are finite: x − x is 0 for a
    /// finite x and NaN otherwise, and one NaN makes the sum NaN (no branch per value).
    #[inline]
    #[allow(clippy::eq_op)] // x − x on purpose: NaN exactly when x is not finite.
    fn state_is_finite(&self) -> bool {
        let (x1, x2, v1, v2) = (&self.c1, &self.c2, &self.c1_dot, &self.c2_dot);
        let s = with_modes!(self.n, non_finite_sum(self.n, x1, x2, v1, v2));
        s + (self.speed_rad_s - self.speed_rad_s) == 0.0
    }

    /// From the state at the start of the substep, propagates every mode over h/2 or h under
    /// the force now in (f1, f2), writing the live state.
    #[inline]
    fn propagate(&mut self, span: Span, inv_m: f64) {
        let p = match span {
            Span::Half => &self.half,
            Span::Full => &self.full,
        };
        let (x1_0, v1_0, x2_0, v2_0) = (&self.c1_0, &self.c1_dot_0, &self.c2_0, &self.c2_dot_0);
        let (x1, v1) = (&mut self.c1, &mut self.c1_dot);
        let (x2, v2) = (&mut self.c2, &mut self.c2_dot);
        let (f1, f2) = (&self.f1, &self.f2);
        let n = self.n;
        self.kernels.run(
            #[inline(always)]
            || {
                with_modes!(
                    n,
                    propagate_modes(n, p, x1_0, v1_0, x2_0, v2_0, f1, f2, x1, v1, x2, v2, inv_m)
                )
            },
        );
    }

    #[inline]
    fn advance_spin(&mut self, dt: f64) {
        self.angle_rad += self.speed_rad_s * dt + 0.5 * self.accel_rad_s2 * dt * dt;
        self.speed_rad_s += self.accel_rad_s2 * dt;
    }

    /// Sums the active force elements into (f1, f2) at the current state, in the plant's
    /// instance of the kernels (all of them inlined into it).
    fn evaluate_forces(&mut self, stage: Stage) {
        let kernels = self.kernels;
        kernels.run(
            #[inline(always)]
            || self.forces_on_path(stage),
        );
    }

    #[inline(always)]
    fn forces_on_path(&mut self, stage: Stage) {
        let n = self.n;
        let (c1, c2, v1, v2) = (&self.c1, &self.c2, &self.c1_dot, &self.c2_dot);
        let (f1, f2) = (&mut self.f1[..n], &mut self.f2[..n]);
        let (damping, gravity) = (&self.external_damping, &self.gravity_force);
        with_modes!(n, damping_and_gravity(n, damping, gravity, v1, v2, f1, f2));
        // Every station's motion at once (bearings, touchdowns, cross-couplings share rows).
        self.stations.motions(c1, c2, v1, v2, &mut self.motion);
        // Bearings: assigned stiffness back in, then the device.
        for b in &self.bearings {
            let m = self.motion[b.row];
            let (mut fx, mut fy) = (b.assigned * m.x, b.assigned * m.y);
            match b.kind {
                BearingKind::Amb(magnet) => {
                    let a = b.first_axis;
                    let i = |j: usize| self.coils[j].current_a;
                    let amb_x = magnet.force_n(i(2 * a), i(2 * a + 1), m.x);
                    let amb_y = magnet.force_n(i(2 * a + 2), i(2 * a + 3), m.y);
                    self.outputs.amb_force_n[a] = amb_x;
                    self.outputs.amb_force_n[a + 1] = amb_y;
                    fx += amb_x;
                    fy += amb_y;
                }
                BearingKind::Linear {
                    stiffness_n_per_m: k,
                    damping_n_s_per_m: c,
                } => {
                    fx -= k * m.x + c * m.x_dot;
                    fy -= k * m.y + c * m.y_dot;
                }
            }
            b.shape.add_force_xy(f1, f2, fx, fy);
        }
        // Gyroscopic: F₁ −= φ'·G·C₂' + φ''·G·C₂, F₂ += φ'·G·C₁' + φ''·G·C₁.
        let (w, a) = (self.speed_rad_s, self.accel_rad_s2);
        if w != 0.0 || a != 0.0 {
            // u = φ'·C' + φ''·C once, then G·u as a sum of G's columns: each row's sum runs
            // over the columns in order from +0.0, as a row-by-row dot product would, with
            // blocks of rows held in registers across the columns.
            let g = &self.gyroscopic;
            let (u1, u2) = (&mut self.tmp1[..n], &mut self.tmp2[..n]);
            let lanes = self.kernels.lanes();
            with_modes!(
                n,
                gyroscopic(n, g, (c1, c2, v1, v2), (w, a), lanes, u1, u2, f1, f2)
            );
        }
        let sin_cos = self.angle_rad.sin_cos();
        let (sp, cp) = sin_cos;
        for ((shape, u), &(sb, cb)) in self.unbalances.iter().zip(self.unbalance_phase.iter()) {
            let theta = (sp * cb + cp * sb, cp * cb - sp * sb);
            let (fx, fy) = u.force_at(theta, w, a);
            shape.add_force_xy(f1, f2, fx, fy);
        }
        for ((shape, k), &row) in self.cross_couplings.iter().zip(self.cross_rows.iter()) {
            let m = self.motion[row];
            let (fx, fy) = k.force(m.x, m.y);
            shape.add_force_xy(f1, f2, fx, fy);
        }
        let mut torque_nm = 0.0;
        for (j, ((shape, td), &row)) in self
            .touchdowns
            .iter()
            .zip(self.touchdown_rows.iter())
            .enumerate()
        {
            // Relative to the catcher's centre (displaced by a rub fault; x − 0 is x exactly).
            let mut motion = self.motion[row];
            let (dx, dy) = self.faults.touchdown_offset_m[j];
            motion.x -= dx;
            motion.y -= dy;
            let contact = td.force(&motion, w);
            torque_nm += contact.torque_nm;
            self.outputs.contact[j] = contact;
            // Without contact the force is zero: nothing to add (free flight is the rule).
            if contact.normal_n > 0.0 {
                shape.add_force_xy(f1, f2, contact.fx, contact.fy);
            }
        }
        self.coast.torque_nm = torque_nm;
        if self.inner_damping_enabled {
            // The predictor only needs the force to first order: it reuses the inner-damping
            // force of the last midpoint, which halves the cost of the paper's algorithm.
            // At the midpoint the kernel keeps the force it adds (as 0 + N, the sum into a
            // cleared buffer that it replaces).
            let held = (&mut self.inner_f1[..], &mut self.inner_f2[..]);
            match (stage, &self.inner_damping) {
                (Stage::Midpoint, Some(d)) => {
                    d.hold_and_add_forces(c1, c2, v1, v2, sin_cos, w, held, f1, f2);
                }
                _ => {
                    let (i1, i2) = held;
                    with_modes!(n, add_into(n, i1, i2, f1, f2));
                }
            }
        }
        // Base acceleration, loads and fault unbalances: nothing at all when none is set.
        self.faults.add_forces(f1, f2, sin_cos, w, a);
    }

    fn sample_outputs(&mut self) {
        self.sensor_set
            .displacements(&self.c1, &self.c2, &mut self.sensor_disp);
        // The noise of every reading first, in the generator's order (x then y of each
        // sensor, then each coil), then the readings from it: the same values as drawing
        // each reading's noise as it is formed, with the draws back to back and the
        // quantization of each channel's readings side by side.
        let (noise_d, noise_c) = self.sensor_noise.split_at_mut(2 * self.sensors.len());
        let rng = &mut self.rng;
        for ((_, ch), n) in self.sensors.iter().zip(noise_d.chunks_exact_mut(2)) {
            n[0] = ch.noise(rng);
            n[1] = ch.noise(rng);
        }
        let current = self.current_sensor;
        for n in noise_c.iter_mut() {
            *n = current.noise(rng);
        }
        let readings = self.outputs.displacement.chunks_exact_mut(2);
        for ((((_, ch), &(x, y)), n), r) in self
            .sensors
            .iter()
            .zip(self.sensor_disp.iter())
            .zip(noise_d.chunks_exact(2))
            .zip(readings)
        {
            r[0] = ch.reading(x, n[0]);
            r[1] = ch.reading(y, n[1]);
        }
        for ((r, coil), &n) in self
            .outputs
            .coil_current
            .iter_mut()
            .zip(self.coils.iter())
            .zip(noise_c.iter())
        {
            *r = current.reading(coil.current_a, n);
        }
    }
}

/// Limit of ω·h for a force that the substep treats explicitly (held over the substep at its
/// midpoint value): beyond it the coupling of that force is under-resolved.
pub const EXPLICIT_OMEGA_H_LIMIT: f64 = 0.5;

/// The integrator's limits, checked once at start-up (see ARCHITECTURE.md, "Integrator"):
/// modes are propagated exactly at any rate, but forces are held over a substep, so a mode
/// with ω_k·h > 0.5, a contact or bearing spring whose frequency on the rotor mass is that
/// fast, or a mode above the Nyquist frequency of the polling rate are reported. (The relay
/// amplifier needs no check: its switching instants are solved in closed form.)
fn integration_warnings(model: &ModalModel, config: &PlantConfig, h: f64) -> Vec<String> {
    let mut out = Vec::new();
    for k in 0..model.modes() {
        let wh = model.omega_sq[k].sqrt() * h;
        let f = model.frequency_hz(k);
        if wh > EXPLICIT_OMEGA_H_LIMIT {
            out.push(format!(
                "mode {} ({f:.1} Hz) is fast for the {:.1} µs substep (ω·h = {wh:.2} > {EXPLICIT_OMEGA_H_LIMIT}): its forced response is under-resolved; raise [loop] substeps or keep fewer modes",
                k + 1,
                h * 1e6
            ));
        }
        if f > 0.5 * config.rate_hz {
            out.push(format!(
                "mode {} ({f:.1} Hz) lies above the Nyquist frequency of the {} Hz polling rate: the controller sees it aliased",
                k + 1,
                config.rate_hz
            ));
        }
    }
    let max_shape_sq = |kind: StationKind, name: &str| {
        model
            .station(kind, name)
            .map_or(0.0, |s| s.shape.iter().map(|p| p * p).fold(0.0, f64::max))
    };
    let mut springs: Vec<(String, f64, f64)> = config
        .touchdowns
        .iter()
        .map(|t| {
            (
                format!("touchdown at {}", t.station),
                t.element.contact_stiffness_n_per_m,
                max_shape_sq(t.kind, &t.station),
            )
        })
        .collect();
    for b in &config.bearings {
        if let BearingKind::Linear {
            stiffness_n_per_m, ..
        } = b.kind
        {
            springs.push((
                format!("linear bearing {}", b.name),
                (stiffness_n_per_m - b.assigned_stiffness_n_per_m).abs(),
                max_shape_sq(StationKind::Bearing, &b.name),
            ));
        }
    }
    for (what, k, phi2) in springs {
        let wh = (k * phi2 / model.mass_kg).sqrt() * h;
        if wh > EXPLICIT_OMEGA_H_LIMIT {
            out.push(format!("{what}: stiffness {k:e} N/m gives ω·h = {wh:.2} > {EXPLICIT_OMEGA_H_LIMIT}; raise [loop] substeps"));
        }
    }
    out
}

/// Which force evaluation of the substep.
#[derive(Clone, Copy)]
enum Stage {
    /// At the start, for the midpoint prediction.
    Predict,
    /// At the predicted midpoint, for the whole substep.
    Midpoint,
}

#[derive(Clone, Copy)]
enum Span {
    Half,
    Full,
}
use Span::{Full, Half};

/// Exact solution of x'' + ω²x = a (a constant) over a fixed interval Δt, per mode:
/// x₁ = cos·x₀ + (sin/ω)·v₀ + ((1 − cos)/ω²)·a, v₁ = −ω·sin·x₀ + cos·v₀ + (sin/ω)·a.
#[derive(Debug, Clone)]
struct Propagator {
    cos: Box<[f64]>,
    sin_over_w: Box<[f64]>,
    w_sin: Box<[f64]>,
    one_minus_cos_over_w2: Box<[f64]>,
}

impl Propagator {
    fn new(omega: &[f64], dt: f64) -> Self {
        Propagator {
            cos: omega.iter().map(|w| (w * dt).cos()).collect(),
            sin_over_w: omega.iter().map(|w| (w * dt).sin() / w).collect(),
            w_sin: omega.iter().map(|w| w * (w * dt).sin()).collect(),
            // 2·sin²(ωΔt/2)/ω² avoids the cancellation of 1 − cos for slow modes.
            one_minus_cos_over_w2: omega
                .iter()
                .map(|w| 2.0 * (0.5 * w * dt).sin().powi(2) / (w * w))
                .collect(),
        }
    }
}

/// The propagation of [`Plant::propagate`] for N modes (0: `n` read at run time): from the
/// start state (C₁, C₁', C₂, C₂')₀ under the force (f1, f2) into (C₁, C₁', C₂, C₂'). Every
/// slice a parameter of its own: the written ones are then known not to alias the read ones,
/// and the loop vectorizes.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn propagate_modes<const N: usize>(
    n: usize,
    p: &Propagator,
    x1_0: &[f64],
    v1_0: &[f64],
    x2_0: &[f64],
    v2_0: &[f64],
    f1: &[f64],
    f2: &[f64],
    x1: &mut [f64],
    v1: &mut [f64],
    x2: &mut [f64],
    v2: &mut [f64],
    inv_m: f64,
) {
    let n = if N > 0 { N } else { n };
    let (cos, sin_w, w_sin, omc) = (
        &p.cos[..n],
        &p.sin_over_w[..n],
        &p.w_sin[..n],
        &p.one_minus_cos_over_w2[..n],
    );
    let (x1_0, v1_0, x2_0, v2_0) = (&x1_0[..n], &v1_0[..n], &x2_0[..n], &v2_0[..n]);
    let (f1, f2) = (&f1[..n], &f2[..n]);
    let (x1, v1, x2, v2) = (&mut x1[..n], &mut v1[..n], &mut x2[..n], &mut v2[..n]);
    for k in 0..n {
        let (a1, a2) = (f1[k] * inv_m, f2[k] * inv_m);
        x1[k] = cos[k] * x1_0[k] + sin_w[k] * v1_0[k] + omc[k] * a1;
        v1[k] = -w_sin[k] * x1_0[k] + cos[k] * v1_0[k] + sin_w[k] * a1;
        x2[k] = cos[k] * x2_0[k] + sin_w[k] * v2_0[k] + omc[k] * a2;
        v2[k] = -w_sin[k] * x2_0[k] + cos[k] * v2_0[k] + sin_w[k] * a2;
    }
}

/// Σ (x − x) over the state, N modes (0: `n` read at run time): 0 when every value is
/// finite, NaN otherwise.
#[allow(clippy::eq_op)] // x − x on purpose: NaN exactly when x is not finite.
#[inline(never)]
fn non_finite_sum<const N: usize>(n: usize, x1: &[f64], x2: &[f64], v1: &[f64], v2: &[f64]) -> f64 {
    let n = if N > 0 { N } else { n };
    let (x1, x2, v1, v2) = (&x1[..n], &x2[..n], &v1[..n], &v2[..n]);
    let mut s = [0.0f64; 4];
    for k in 0..n {
        s[0] += x1[k] - x1[k];
        s[1] += x2[k] - x2[k];
        s[2] += v1[k] - v1[k];
        s[3] += v2[k] - v2[k];
    }
    s[0] + s[1] + s[2] + s[3]
}

/// F₁ += a₁, F₂ += a₂ over N modes (0: `n` read at run time).
#[inline(always)]
fn add_into<const N: usize>(n: usize, a1: &[f64], a2: &[f64], f1: &mut [f64], f2: &mut [f64]) {
    let n = if N > 0 { N } else { n };
    let (a1, a2, f1, f2) = (&a1[..n], &a2[..n], &mut f1[..n], &mut f2[..n]);
    for k in 0..n {
        f1[k] += a1[k];
        f2[k] += a2[k];
    }
}

/// The start of every force evaluation, N modes (0: `n` read at run time): external damping
/// and gravity, F₁ = −d·C₁', F₂ = g − d·C₂'.
#[inline(always)]
fn damping_and_gravity<const N: usize>(
    n: usize,
    damping: &[f64],
    gravity: &[f64],
    v1: &[f64],
    v2: &[f64],
    f1: &mut [f64],
    f2: &mut [f64],
) {
    let n = if N > 0 { N } else { n };
    let (damping, gravity, v1, v2) = (&damping[..n], &gravity[..n], &v1[..n], &v2[..n]);
    let (f1, f2) = (&mut f1[..n], &mut f2[..n]);
    for k in 0..n {
        f1[k] = -damping[k] * v1[k];
        f2[k] = gravity[k] - damping[k] * v2[k];
    }
}

/// Gyroscopic forces, N modes (0: `n` read at run time): F₁ −= G·u₂, F₂ += G·u₁ with
/// u = φ'·C' + φ''·C (into the scratch `u1`, `u2`); G column-major. Rows in blocks of 32
/// (`lanes` 8: AVX-512), 16 (`lanes` ≥ 4: AVX2 and up), 8, 4, 2, 1 with their sums in
/// registers over all columns; each sum from +0.0 over the columns in order, whatever the
/// blocks.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gyroscopic<const N: usize>(
    n: usize,
    g: &[f64],
    (c1, c2, v1, v2): (&[f64], &[f64], &[f64], &[f64]),
    (w, a): (f64, f64),
    lanes: usize,
    u1: &mut [f64],
    u2: &mut [f64],
    f1: &mut [f64],
    f2: &mut [f64],
) {
    let n = if N > 0 { N } else { n };
    let (c1, c2, v1, v2) = (&c1[..n], &c2[..n], &v1[..n], &v2[..n]);
    let (u1, u2, f1, f2) = (&mut u1[..n], &mut u2[..n], &mut f1[..n], &mut f2[..n]);
    let g = &g[..n * n];
    for k in 0..n {
        u2[k] = w * v2[k] + a * c2[k];
        u1[k] = w * v1[k] + a * c1[k];
    }
    let mut r0 = 0;
    // 32 rows (8 accumulators of 8 lanes) take a quarter of AVX-512's 32 registers; 16 rows
    // (8 accumulators of 4 lanes) fill AVX2's 16 registers half, not SSE2's all.
    if lanes >= 8 {
        while r0 + 32 <= n {
            gyroscopic_rows::<32>(n, g, r0, u1, u2, f1, f2);
            r0 += 32;
        }
    }
    if lanes >= 4 {
        while r0 + 16 <= n {
            gyroscopic_rows::<16>(n, g, r0, u1, u2, f1, f2);
            r0 += 16;
        }
    }
    while r0 + 8 <= n {
        gyroscopic_rows::<8>(n, g, r0, u1, u2, f1, f2);
        r0 += 8;
    }
    if r0 + 4 <= n {
        gyroscopic_rows::<4>(n, g, r0, u1, u2, f1, f2);
        r0 += 4;
    }
    if r0 + 2 <= n {
        gyroscopic_rows::<2>(n, g, r0, u1, u2, f1, f2);
        r0 += 2;
    }
    if r0 < n {
        gyroscopic_rows::<1>(n, g, r0, u1, u2, f1, f2);
    }
}

/// Rows r0 … r0 + B of [`gyroscopic`].
#[inline(always)]
fn gyroscopic_rows<const B: usize>(
    n: usize,
    g: &[f64],
    r0: usize,
    u1: &[f64],
    u2: &[f64],
    f1: &mut [f64],
    f2: &mut [f64],
) {
    let (mut s1, mut s2) = ([0.0f64; B], [0.0f64; B]);
    for ((col, &u1), &u2) in g.chunks_exact(n).zip(u1).zip(u2) {
        let col: &[f64; B] = col[r0..r0 + B].try_into().expect("B rows");
        for i in 0..B {
            s1[i] += col[i] * u2;
            s2[i] += col[i] * u1;
        }
    }
    let (f1, f2) = (&mut f1[r0..r0 + B], &mut f2[r0..r0 + B]);
    for i in 0..B {
        f1[i] -= s1[i];
        f2[i] += s2[i];
    }
}

/// Looks up the station of every placed element once, at start-up.
fn place<T: Copy>(model: &ModalModel, list: &[AtStation<T>]) -> Result<Vec<(StationShape, T)>> {
    list.iter()
        .map(|a| Ok((shape_of(model, a.kind, &a.station)?, a.element)))
        .collect()
}
