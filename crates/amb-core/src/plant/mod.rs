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
mod config;
pub mod cross_coupling;
pub mod faults;
pub mod imbalance;
pub mod inner_damping;
pub mod kernels;
mod propagate;
mod resolution;
pub mod sensor;
mod settle;
pub mod station;
pub mod touchdown;

use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::rotor::{ModalModel, StationKind};
use crate::{ModelError, Result};
use amplifier::{dead_zone, AmplifierConfig, CoilAmplifier, SampleLag};
use bearing::BearingKind;
pub use config::{
    AtStation, AxisCommand, DriveConfig, Outputs, PlantConfig, PlantFault, PlantInput, SensorConfig,
};
use cross_coupling::CrossCoupling;
use faults::{AxisFault, Coast, MechanicalFaults};
use imbalance::Unbalance;
use inner_damping::InnerDamping;
use kernels::Kernels;
use propagate::*;
use resolution::integration_warnings;
pub use resolution::EXPLICIT_OMEGA_H_LIMIT;
use sensor::{Reading, Sampler};
pub use settle::Settled;
use station::{StationMotion, StationSet, StationShape};
use touchdown::{ContactForce, TouchdownParams};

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
        let mut stations = StationSet::new(n);
        let (bearings, axes) = place_bearings(model, config, &mut stations)?;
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
        let (sensors, sensor_set) = place_sensors(model, config)?;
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

/// The bearings in configuration order, each with its row in `stations`, and the number of
/// AMB axes (two per AMB bearing, x then y).
fn place_bearings(
    model: &ModalModel,
    config: &PlantConfig,
    stations: &mut StationSet,
) -> Result<(Vec<Bearing>, usize)> {
    let mut bearings = Vec::new();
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
    Ok((bearings, axes))
}

/// The sensors with their samplers, and their stations one row per sensor (not shared: a
/// sensor's index is its row).
fn place_sensors(
    model: &ModalModel,
    config: &PlantConfig,
) -> Result<(Vec<(StationShape, Sampler)>, StationSet)> {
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
    let mut sensor_set = StationSet::new(model.modes());
    for (shape, _) in &sensors {
        sensor_set.push_row(shape);
    }
    Ok((sensors, sensor_set))
}

/// Looks up the station of every placed element once, at start-up.
fn place<T: Copy>(model: &ModalModel, list: &[AtStation<T>]) -> Result<Vec<(StationShape, T)>> {
    list.iter()
        .map(|a| Ok((shape_of(model, a.kind, &a.station)?, a.element)))
        .collect()
}
