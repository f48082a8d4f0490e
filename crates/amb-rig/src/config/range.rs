//! Physical ranges of configuration numbers: one checker for rig files, scenario files,
//! overrides and command-line flags, so every number is finite, inside a stated range, and
//! an error says the value, the range and the unit (`1e30 kg/m³ is not in 100 … 100000 kg/m³`).

use std::fmt;

/// A closed range `min … max` of a number in `unit` (SI; empty for dimensionless numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Smallest accepted value, in `unit`.
    pub min: f64,
    /// Largest accepted value, in `unit`.
    pub max: f64,
    /// Unit shown in messages (`m`, `Hz`, `kg/m³`, …; `""` for none).
    pub unit: &'static str,
}

impl Range {
    /// `min … max` in `unit`.
    pub const fn new(min: f64, max: f64, unit: &'static str) -> Range {
        Range { min, max, unit }
    }

    /// The value if it is finite and inside the range, else the message
    /// `"{x} {unit} is not in {min} … {max} {unit}"`.
    pub fn check(&self, x: f64) -> Result<f64, String> {
        if x.is_finite() && x >= self.min && x <= self.max {
            Ok(x)
        } else {
            Err(format!("{} is not in {self}", with_unit(x, self.unit)))
        }
    }

    /// An integer in the range (its bounds taken as integers).
    pub fn check_int(&self, x: i64) -> Result<i64, String> {
        // i64 → f64 is exact for every bound used here (|bound| < 2⁵³).
        let xf = x as f64;
        if xf >= self.min && xf <= self.max {
            Ok(x)
        } else {
            Err(format!("{} is not in {self}", with_unit(xf, self.unit)))
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        write!(f, "{} … {}{unit}", num(self.min), num(self.max))
    }
}

/// A number as a reader wants it: plain between 10⁻³ and 10⁶, else in exponent form
/// (`7850`, `0.05`, `1e30`, `2.1e11`); `nan`, `inf`, `-inf` as such.
pub fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if !x.is_finite() {
        format!("{x}").to_lowercase()
    } else if (1e-3..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn with_unit(x: f64, unit: &str) -> String {
    if unit.is_empty() {
        num(x)
    } else {
        format!("{} {unit}", num(x))
    }
}

/// A command-line number: `--name VALUE` checked against `range`; the error is a usage error
/// naming the flag (`--rate-hz: 1e30 Hz is not in 1 … 100000 Hz`).
pub fn flag(name: &str, x: f64, range: Range) -> crate::Result<f64> {
    range
        .check(x)
        .map_err(|m| crate::Error::Usage(format!("{name}: {m}")))
}

/// A command-line integer, as [`flag`].
pub fn flag_int(name: &str, x: i64, range: Range) -> crate::Result<i64> {
    range
        .check_int(x)
        .map_err(|m| crate::Error::Usage(format!("{name}: {m}")))
}

/// The ranges of the rig and scenario keys, in one place. Chosen wide enough for any
/// machine from a lab spindle to a large turbo-generator, narrow enough that the model stays
/// well-posed, its eigen-analysis converges and run time and memory stay bounded.
pub mod ranges {
    use super::Range;

    /// Young's modulus: soft polymers (1 MPa) to diamond-like (2 TPa).
    pub const YOUNGS_MODULUS_PA: Range = Range::new(1e6, 2e12, "Pa");
    /// Shear modulus.
    pub const SHEAR_MODULUS_PA: Range = Range::new(1e5, 1e12, "Pa");
    /// Density: foams to beyond osmium (22 600 kg/m³).
    pub const DENSITY_KG_PER_M3: Range = Range::new(100.0, 1e5, "kg/m³");
    /// Poisson's ratio of engineering materials (auxetic ones excluded).
    pub const POISSON_RATIO: Range = Range::new(0.0, 0.49, "");
    /// Length of one rotor segment.
    pub const SEGMENT_LENGTH_M: Range = Range::new(1e-3, 100.0, "m");
    /// Outer diameter of a segment.
    pub const DIAMETER_M: Range = Range::new(1e-3, 10.0, "m");
    /// Finite elements of one segment.
    pub const ELEMENTS: Range = Range::new(1.0, 200.0, "");
    /// Finite elements of the whole rotor: the eigen-analysis is dense, O(n³).
    pub const MAX_TOTAL_ELEMENTS: usize = 400;
    /// Stiffness of a flexible clutch, lateral (up to 10⁶ × a shaft's, which stands in for
    /// a rigid joint).
    pub const CLUTCH_LATERAL_N_PER_M: Range = Range::new(1.0, 1e18, "N/m");
    /// Stiffness of a flexible clutch, angular.
    pub const CLUTCH_ANGULAR_NM_PER_RAD: Range = Range::new(1e-3, 1e16, "N·m/rad");
    /// Mass of a rigid disk.
    pub const DISK_MASS_KG: Range = Range::new(1e-6, 1e6, "kg");
    /// Polar or diametral inertia of a disk.
    pub const DISK_INERTIA_KG_M2: Range = Range::new(0.0, 1e6, "kg·m²");
    /// Assigned stiffness of the modal basis at a bearing.
    pub const ASSIGNED_STIFFNESS_N_PER_M: Range = Range::new(1e2, 1e11, "N/m");
    /// Eigenmodes kept per direction.
    pub const MODES: Range = Range::new(1.0, 200.0, "");
    /// Gravity (horizontal rotors): 0 (space) to 10 g.
    pub const GRAVITY_M_S2: Range = Range::new(0.0, 100.0, "m/s²");
    /// Random seed.
    pub const SEED: Range = Range::new(0.0, 9.007_199_254_740_991e15, "");
    /// Sensor polling rate = plant step rate.
    pub const LOOP_RATE_HZ: Range = Range::new(1.0, 1e5, "Hz");
    /// Integration substeps per step.
    pub const SUBSTEPS: Range = Range::new(1.0, 1000.0, "");

    /// AMB nominal air gap.
    pub const GAP_M: Range = Range::new(1e-5, 1e-2, "m");
    /// Bias current, and every other current limit.
    pub const CURRENT_A: Range = Range::new(1e-3, 1e3, "A");
    /// Force constant of one electromagnet, k in F = k·i²/g².
    pub const FORCE_CONSTANT_N_M2_PER_A2: Range = Range::new(1e-10, 1.0, "N·m²/A²");
    /// Winding turns.
    pub const TURNS: Range = Range::new(1.0, 1e5, "");
    /// Pole area.
    pub const POLE_AREA_M2: Range = Range::new(1e-7, 1.0, "m²");
    /// Angle of a pole to its axis.
    pub const POLE_ANGLE_DEG: Range = Range::new(0.0, 80.0, "°");
    /// Linear bearing stiffness.
    pub const BEARING_STIFFNESS_N_PER_M: Range = Range::new(0.0, 1e11, "N/m");
    /// Linear bearing or contact damping.
    pub const DAMPING_N_S_PER_M: Range = Range::new(0.0, 1e9, "N·s/m");

    /// Displacement-sensor gain (negative: inverted axis).
    pub const GAIN: Range = Range::new(-100.0, 100.0, "");
    /// Displacement-sensor offset.
    pub const SENSOR_OFFSET_M: Range = Range::new(-0.1, 0.1, "m");
    /// Displacement-sensor noise, rms.
    pub const SENSOR_NOISE_M: Range = Range::new(0.0, 1e-2, "m");
    /// Displacement-sensor resolution (one count).
    pub const SENSOR_RESOLUTION_M: Range = Range::new(1e-12, 1e-2, "m");
    /// Displacement-sensor range, ±.
    pub const SENSOR_RANGE_M: Range = Range::new(1e-6, 1.0, "m");
    /// Current-sensor offset.
    pub const CURRENT_OFFSET_A: Range = Range::new(-1e3, 1e3, "A");
    /// Current-sensor noise, rms.
    pub const CURRENT_NOISE_A: Range = Range::new(0.0, 1e2, "A");
    /// Current-sensor resolution.
    pub const CURRENT_RESOLUTION_A: Range = Range::new(1e-9, 10.0, "A");
    /// Current-sensor range, ±.
    pub const CURRENT_RANGE_A: Range = Range::new(1e-3, 1e4, "A");
    /// ADC counts of a range: readings are `i32` counts.
    pub const MAX_COUNTS: f64 = 2_147_483_647.0;

    /// Coil inductance.
    pub const INDUCTANCE_H: Range = Range::new(1e-6, 10.0, "H");
    /// Coil resistance.
    pub const RESISTANCE_OHM: Range = Range::new(1e-4, 1e3, "Ω");
    /// Amplifier supply voltage.
    pub const SUPPLY_VOLTAGE_V: Range = Range::new(1.0, 1e4, "V");
    /// Linear amplifier bandwidth.
    pub const BANDWIDTH_HZ: Range = Range::new(1.0, 1e6, "Hz");
    /// Relay dead zone, hysteresis, input dead zone.
    pub const CURRENT_BAND_A: Range = Range::new(0.0, 1e2, "A");
    /// Relay micro-steps per coil advance.
    pub const MICRO_STEPS: Range = Range::new(1.0, 1e4, "");
    /// Sample lag of the control signal.
    pub const LAG_SAMPLES: Range = Range::new(0.0, 1000.0, "");

    /// Touchdown clearance.
    pub const CLEARANCE_M: Range = Range::new(1e-6, 1e-2, "m");
    /// Touchdown contact stiffness.
    pub const CONTACT_STIFFNESS_N_PER_M: Range = Range::new(1e3, 1e12, "N/m");
    /// Coulomb friction coefficient.
    pub const FRICTION: Range = Range::new(0.0, 2.0, "");
    /// Journal radius at a touchdown bearing.
    pub const JOURNAL_RADIUS_M: Range = Range::new(1e-3, 5.0, "m");
    /// Unbalance magnitude (mass × eccentricity).
    pub const UNBALANCE_KG_M: Range = Range::new(0.0, 100.0, "kg·m");
    /// A phase angle.
    pub const PHASE_DEG: Range = Range::new(-360.0, 360.0, "°");
    /// Cross-coupled (circulation) stiffness.
    pub const CROSS_STIFFNESS_N_PER_M: Range = Range::new(-1e11, 1e11, "N/m");
    /// Inner-damping logarithmic decrement of a mode.
    pub const LOG_DECREMENT: Range = Range::new(0.0, 2.0, "");
    /// Inner-damping friction-law coefficient χ, m^(1−α).
    pub const CHI: Range = Range::new(0.0, 1e12, "m^(1−α)");
    /// Inner-damping friction-law exponent α.
    pub const ALPHA: Range = Range::new(0.1, 5.0, "");
    /// External (non-rotating) modal damping ratio.
    pub const DAMPING_RATIO: Range = Range::new(0.0, 0.99, "");
    /// Drive acceleration limit.
    pub const DRIVE_HZ_PER_S: Range = Range::new(1e-3, 1e4, "Hz/s");

    /// Controller stiffness k.
    pub const CONTROL_STIFFNESS_N_PER_M: Range = Range::new(1.0, 1e11, "N/m");
    /// Controller damping c.
    pub const CONTROL_DAMPING_N_S_PER_M: Range = Range::new(0.0, 1e9, "N·s/m");
    /// Controller integral gain k_I.
    pub const CONTROL_INTEGRAL_N_PER_M_S: Range = Range::new(0.0, 1e13, "N/(m·s)");
    /// PID proportional gain.
    pub const PID_P_A_PER_M: Range = Range::new(1e-3, 1e9, "A/m");
    /// PID integral gain.
    pub const PID_I_A_PER_M_S: Range = Range::new(0.0, 1e12, "A/(m·s)");
    /// PID derivative gain.
    pub const PID_D_A_S_PER_M: Range = Range::new(0.0, 1e6, "A·s/m");
    /// Velocity filter cut-off.
    pub const CUTOFF_HZ: Range = Range::new(1.0, 1e5, "Hz");
    /// Lift-off bias ramp.
    pub const RAMP_S: Range = Range::new(0.0, 3600.0, "s");
    /// Notch centre (also below the Nyquist frequency).
    pub const NOTCH_HZ: Range = Range::new(0.1, 5e4, "Hz");
    /// Notch width.
    pub const NOTCH_WIDTH_HZ: Range = Range::new(0.01, 1e4, "Hz");
    /// Notch depth.
    pub const NOTCH_DEPTH_DB: Range = Range::new(0.1, 200.0, "dB");

    /// Scenario duration: up to a day of simulated time.
    pub const DURATION_S: Range = Range::new(1e-3, 86_400.0, "s");
    /// Rotation speed (the DBC's RotorSpeed spans ±2000 Hz).
    pub const SPEED_HZ: Range = Range::new(-2000.0, 2000.0, "Hz");
    /// Speed ramp rate.
    pub const RAMP_HZ_PER_S: Range = Range::new(1e-4, 1e4, "Hz/s");
    /// Hold time of a speed segment.
    pub const HOLD_S: Range = Range::new(0.0, 86_400.0, "s");
    /// Initial modal displacement.
    pub const MODAL_DISPLACEMENT_M: Range = Range::new(-0.1, 0.1, "m");
    /// Initial modal velocity.
    pub const MODAL_VELOCITY_M_S: Range = Range::new(-100.0, 100.0, "m/s");
    /// Telemetry decimation.
    pub const DECIMATION: Range = Range::new(1.0, 1e6, "");
    /// Telemetry rows an offline run keeps in memory (one row: a few hundred bytes).
    pub const MAX_TELEMETRY_ROWS: u64 = 2_000_000;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_names_value_range_and_unit() {
        let r = Range::new(100.0, 1e5, "kg/m³");
        assert_eq!(r.check(7850.0), Ok(7850.0));
        assert_eq!(
            r.check(1e30).unwrap_err(),
            "1e30 kg/m³ is not in 100 … 100000 kg/m³"
        );
        assert_eq!(
            r.check(f64::NAN).unwrap_err(),
            "nan kg/m³ is not in 100 … 100000 kg/m³"
        );
        assert!(r.check(f64::INFINITY).is_err());
        assert!(r.check(f64::NEG_INFINITY).is_err());
        assert_eq!(
            Range::new(1.0, 200.0, "").check_int(0).unwrap_err(),
            "0 is not in 1 … 200"
        );
        assert_eq!(num(2.1e11), "2.1e11");
        assert_eq!(num(5e-8), "5e-8");
        assert_eq!(num(0.05), "0.05");
    }
}
