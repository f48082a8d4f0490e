//! What the plant is built from besides the modal model ([`PlantConfig`]), what one step
//! takes ([`PlantInput`]) and gives ([`Outputs`]), and why a step can fail ([`PlantFault`]).

use crate::rotor::StationKind;

use super::amplifier::AmplifierConfig;
use super::bearing::BearingConfig;
use super::cross_coupling::CrossCoupling;
use super::imbalance::Unbalance;
use super::inner_damping::InnerDampingLaw;
use super::sensor::{Channel, Reading};
use super::touchdown::{ContactForce, TouchdownParams};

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
    /// Stations where the shell may apply external loads
    /// ([`Plant::set_load`](super::Plant::set_load)); default none.
    pub load_stations: Vec<(StationKind, String)>,
    /// Unbalances that appear only when a fault sets them
    /// ([`Plant::set_fault_unbalance`](super::Plant::set_fault_unbalance)):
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
