//! Faults injected into the plant between steps: actuation faults of an AMB axis (coil open,
//! amplifier dead, reduced current limit, supply sag; the coil physics is in
//! `amplifier.rs`) and mechanical ones — base (seismic) acceleration of the frame, external
//! loads at registered stations, fault unbalances (part loss) and displaced touchdown
//! bearings (a rub). Everything is sized in `Plant::new`; setting a fault is a few stores, and
//! the step stays allocation-free with every fault active. With no fault set, the step does
//! exactly the arithmetic it did before faults existed (bit-identical output).
//!
//! Base acceleration: the frame that carries bearings, sensors and catchers accelerates with
//! a(t); the plant's coordinates are relative to the frame (gaps, sensor readings and contacts
//! are relative), so the rotor feels the inertial load −M·e·a, modal −a·Φᵀ M e — the same
//! translation participation as gravity.
//!
//! Drive trip ([`Coast`]): the drive lets go of the rotor (a real machine's drive trips with
//! its bearings). Nothing holds the speed any more; the spin follows
//! J_p·φ'' = Σ_k T_k, J_p the rotor's total polar moment of inertia (shaft elements and
//! disks, [`crate::rotor::ModalModel::polar_inertia_kg_m2`]) and T_k the friction torque of
//! touchdown contact k ([`super::touchdown::ContactForce::torque_nm`]). What is modelled: the
//! catcher is a fixed ring (no inner-race spin-up inertia), friction μ from the rig, no
//! windage, no bearing drag, no unbalance or gyroscopic torque on the spin — so the time to
//! stop is that of a dry-friction coast-down. Friction never reverses the spin: an update
//! that would cross zero stops at zero, and a stopped rotor stays stopped.

use super::amplifier::CoilFault;
use super::imbalance::Unbalance;
use super::station::StationShape;
use super::Plant;

/// What is wrong with one AMB axis's actuation; `Default` = healthy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFault {
    /// Coil open (+ coil, − coil): that coil carries no current whatever its amplifier does
    /// (zero at once: a broken circuit).
    pub coil_open: [bool; 2],
    /// The axis's amplifier is dead: both coils' currents freewheel down to zero through the
    /// bridge diodes, L·di/dt = −V_s − R·i (ideal amplifier: zero at once).
    pub amplifier_dead: bool,
    /// Reduced current limit, A (None = the configured limit; a larger value changes nothing).
    pub current_limit_a: Option<f64>,
    /// Supply voltage as a share of nominal (sag), 1.0 = healthy; scales V in L·di/dt = V − R·i
    /// of the relay and linear amplifiers (no effect on the ideal one).
    pub supply_scale: f64,
}

impl AxisFault {
    /// A healthy axis.
    pub const HEALTHY: AxisFault = AxisFault {
        coil_open: [false, false],
        amplifier_dead: false,
        current_limit_a: None,
        supply_scale: 1.0,
    };

    /// True when nothing is wrong.
    pub fn is_healthy(&self) -> bool {
        *self == AxisFault::HEALTHY
    }

    /// The fault of the + coil (`side` 0) or the − coil (`side` 1).
    pub fn coil(&self, side: usize) -> CoilFault {
        CoilFault {
            open: self.coil_open[side],
            amplifier_dead: self.amplifier_dead,
            current_limit_a: self.current_limit_a,
            supply_scale: self.supply_scale,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), FaultError> {
        if let Some(l) = self.current_limit_a {
            if !(l.is_finite() && l >= 0.0) {
                return Err(FaultError::OutOfRange {
                    what: "current limit, A (finite, ≥ 0)",
                    value: l,
                });
            }
        }
        if !(self.supply_scale.is_finite() && self.supply_scale >= 0.0) {
            return Err(FaultError::OutOfRange {
                what: "supply share (finite, ≥ 0)",
                value: self.supply_scale,
            });
        }
        Ok(())
    }
}

impl Default for AxisFault {
    fn default() -> Self {
        AxisFault::HEALTHY
    }
}

/// Why a fault could not be set: the plant is left unchanged. No allocation, so the shell can
/// set faults from inside its real-time loop.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// An index beyond the plant's axes, loads, fault unbalances or touchdown bearings.
    #[error("no {what} {index}: the plant has {count}")]
    NoSuch {
        /// What was indexed ("AMB axis", "load station", …).
        what: &'static str,
        /// The index given.
        index: usize,
        /// How many there are.
        count: usize,
    },
    /// A value that is not finite or outside its physical range.
    #[error("{what}: {value} is out of range")]
    OutOfRange {
        /// The quantity, with its unit and range.
        what: &'static str,
        /// The value given.
        value: f64,
    },
}

/// The mechanical faults in force, with the stations they act at (built once).
#[derive(Debug, Clone)]
pub(crate) struct MechanicalFaults {
    /// Φᵀ M e of the modal model, kg.
    translation_mass: Box<[f64]>,
    /// Base acceleration (x, y), m/s².
    pub(crate) base_acceleration_m_s2: (f64, f64),
    load_shapes: Box<[StationShape]>,
    /// Force (x, y) at each load station, N.
    pub(crate) loads_n: Box<[(f64, f64)]>,
    unbalances: Box<[(StationShape, Unbalance)]>,
    /// (sin β, cos β) of each fault unbalance.
    unbalance_phase: Box<[(f64, f64)]>,
    /// Scale of each fault unbalance (0 absent, 1 present).
    pub(crate) unbalance_scale: Box<[f64]>,
    /// Centre offset (x, y) of each touchdown bearing, m.
    pub(crate) touchdown_offset_m: Box<[(f64, f64)]>,
}

impl MechanicalFaults {
    pub(crate) fn new(
        translation_mass: &[f64],
        load_shapes: Vec<StationShape>,
        unbalances: Vec<(StationShape, Unbalance)>,
        touchdowns: usize,
    ) -> Self {
        MechanicalFaults {
            translation_mass: translation_mass.into(),
            base_acceleration_m_s2: (0.0, 0.0),
            loads_n: vec![(0.0, 0.0); load_shapes.len()].into_boxed_slice(),
            load_shapes: load_shapes.into_boxed_slice(),
            unbalance_phase: unbalances
                .iter()
                .map(|(_, u)| u.phase_rad.sin_cos())
                .collect(),
            unbalance_scale: vec![0.0; unbalances.len()].into_boxed_slice(),
            unbalances: unbalances.into_boxed_slice(),
            touchdown_offset_m: vec![(0.0, 0.0); touchdowns].into_boxed_slice(),
        }
    }

    /// Loads, fault unbalances.
    pub(crate) fn counts(&self) -> (usize, usize) {
        (self.load_shapes.len(), self.unbalances.len())
    }

    /// True when any mechanical fault is in force.
    pub(crate) fn any(&self) -> bool {
        self.base_acceleration_m_s2 != (0.0, 0.0)
            || self.loads_n.iter().any(|l| *l != (0.0, 0.0))
            || self.unbalance_scale.iter().any(|s| *s != 0.0)
            || self.touchdown_offset_m.iter().any(|o| *o != (0.0, 0.0))
    }

    /// Adds the base-acceleration load, the external loads and the fault unbalances to the
    /// generalized forces, at rotor angle (sin φ, cos φ), speed φ' and acceleration φ''.
    /// Terms that are not in force are skipped, so no fault adds no arithmetic.
    #[inline]
    pub(crate) fn add_forces(
        &self,
        f1: &mut [f64],
        f2: &mut [f64],
        (sp, cp): (f64, f64),
        speed_rad_s: f64,
        accel_rad_s2: f64,
    ) {
        let (ax, ay) = self.base_acceleration_m_s2;
        if ax != 0.0 || ay != 0.0 {
            for ((a, b), mt) in f1.iter_mut().zip(f2.iter_mut()).zip(&self.translation_mass) {
                *a -= ax * mt;
                *b -= ay * mt;
            }
        }
        for (shape, &(fx, fy)) in self.load_shapes.iter().zip(self.loads_n.iter()) {
            if fx != 0.0 || fy != 0.0 {
                shape.add_force(f1, fx);
                shape.add_force(f2, fy);
            }
        }
        for (((shape, u), &(sb, cb)), &scale) in self
            .unbalances
            .iter()
            .zip(self.unbalance_phase.iter())
            .zip(self.unbalance_scale.iter())
        {
            if scale != 0.0 {
                let theta = (sp * cb + cp * sb, cp * cb - sp * sb);
                let (fx, fy) = u.force_at(theta, speed_rad_s, accel_rad_s2);
                shape.add_force(f1, scale * fx);
                shape.add_force(f2, scale * fy);
            }
        }
    }
}

/// A finite value, or the error naming it.
pub(crate) fn finite(what: &'static str, value: f64) -> Result<f64, FaultError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(FaultError::OutOfRange { what, value })
    }
}

/// An index below `count`, or the error naming it.
pub(crate) fn index(what: &'static str, index: usize, count: usize) -> Result<usize, FaultError> {
    if index < count {
        Ok(index)
    } else {
        Err(FaultError::NoSuch { what, index, count })
    }
}

/// The spin while the drive is tripped: the midpoint rule of the plant's substep applied to
/// J_p·φ'' = T. The force evaluation at the start of the substep gives the acceleration of
/// the predicted half step, the one at the midpoint (torque T_m) the whole substep:
/// φ'₁ = φ'₀ + T_m·h/J_p (limited at zero), φ₁ = φ₀ + (φ'₀ + φ'₁)·h/2.
#[derive(Debug, Clone)]
pub(crate) struct Coast {
    /// The drive is tripped (off): the spin coasts.
    pub(crate) tripped: bool,
    /// 1/J_p, 1/(kg·m²) (0 for a rotor without polar inertia: its spin keeps its speed).
    inverse_inertia: f64,
    /// Σ of the touchdown friction torques of the last force evaluation, N·m.
    pub(crate) torque_nm: f64,
    /// (φ, φ') at the start of the substep, rad, rad/s.
    start: (f64, f64),
    /// Energy the touchdown friction took from the spin since start, J: Σ −T_m·φ'_m·h over the
    /// substeps (midpoint quadrature of −∫T·φ' dt; while the drive runs it supplies it).
    pub(crate) friction_work_j: f64,
}

/// `w1` where it has the sign of `w0`, else 0: friction brakes, it never reverses.
#[inline]
fn no_reversal(w0: f64, w1: f64) -> f64 {
    let w1 = if w0 >= 0.0 { w1.max(0.0) } else { w1 };
    if w0 <= 0.0 {
        w1.min(0.0)
    } else {
        w1
    }
}

impl Coast {
    /// Drive running, for a rotor of polar moment of inertia `polar_inertia_kg_m2`.
    pub(crate) fn new(polar_inertia_kg_m2: f64) -> Coast {
        Coast {
            tripped: false,
            inverse_inertia: if polar_inertia_kg_m2 > 0.0 {
                1.0 / polar_inertia_kg_m2
            } else {
                0.0
            },
            torque_nm: 0.0,
            start: (0.0, 0.0),
            friction_work_j: 0.0,
        }
    }

    /// Tripped: keeps (φ, φ') at the start of the substep and returns φ'' for the predicted
    /// half step `half_s` from the torque of the force evaluation just done (limited so that
    /// the predicted speed does not cross zero).
    #[inline]
    pub(crate) fn predict(&mut self, angle_rad: f64, speed_rad_s: f64, half_s: f64) -> f64 {
        self.start = (angle_rad, speed_rad_s);
        let w = no_reversal(
            speed_rad_s,
            speed_rad_s + self.torque_nm * self.inverse_inertia * half_s,
        );
        (w - speed_rad_s) / half_s
    }

    /// After the midpoint force evaluation, at the midpoint speed `speed_mid_rad_s`: counts
    /// the friction's work over the substep `h_s`.
    #[inline]
    pub(crate) fn account(&mut self, speed_mid_rad_s: f64, h_s: f64) {
        self.friction_work_j -= self.torque_nm * speed_mid_rad_s * h_s;
    }

    /// Tripped: the whole substep `h_s` from the start with the midpoint torque.
    #[inline]
    pub(crate) fn finish(
        &self,
        angle_rad: &mut f64,
        speed_rad_s: &mut f64,
        accel: &mut f64,
        h_s: f64,
    ) {
        let (a0, w0) = self.start;
        let w1 = no_reversal(w0, w0 + self.torque_nm * self.inverse_inertia * h_s);
        *angle_rad = a0 + 0.5 * (w0 + w1) * h_s;
        *accel = (w1 - w0) / h_s;
        *speed_rad_s = w1;
    }
}

/// The shell's fault inputs: set between steps, each a few stores.
impl Plant {
    /// Sets what is wrong with AMB axis `axis` (bearing-major, x then y); takes effect from
    /// the next step ([`AxisFault::HEALTHY`] clears it). See [`AxisFault`] for how
    /// each fault acts on the coil currents.
    pub fn set_axis_fault(&mut self, axis: usize, fault: AxisFault) -> Result<(), FaultError> {
        let a = index("AMB axis", axis, self.axes())?;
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
        let ax = finite("base acceleration x, m/s²", ax_m_s2)?;
        let ay = finite("base acceleration y, m/s²", ay_m_s2)?;
        self.faults.base_acceleration_m_s2 = (ax, ay);
        Ok(())
    }

    /// The base acceleration in force, m/s².
    pub fn base_acceleration_m_s2(&self) -> (f64, f64) {
        self.faults.base_acceleration_m_s2
    }

    /// External force (fx, fy), N, at load station `load` (index into
    /// [`PlantConfig::load_stations`](super::PlantConfig::load_stations)), held over every
    /// step until changed: a shock impulse is a force over k steps, impulse F·k·h.
    pub fn set_load(&mut self, load: usize, fx_n: f64, fy_n: f64) -> Result<(), FaultError> {
        let j = index("load station", load, self.faults.counts().0)?;
        let fx = finite("load x, N", fx_n)?;
        let fy = finite("load y, N", fy_n)?;
        self.faults.loads_n[j] = (fx, fy);
        Ok(())
    }

    /// The force at load station `load`, N (None beyond the load stations).
    pub fn load_n(&self, load: usize) -> Option<(f64, f64)> {
        self.faults.loads_n.get(load).copied()
    }

    /// Scale of fault unbalance `j`
    /// ([`PlantConfig::fault_unbalances`](super::PlantConfig::fault_unbalances)): 0 = absent
    /// (the initial value), 1 = present (part loss); the force is scale·U·(φ'²…) as any
    /// unbalance.
    pub fn set_fault_unbalance(&mut self, j: usize, scale: f64) -> Result<(), FaultError> {
        let j = index("fault unbalance", j, self.faults.counts().1)?;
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
        let j = index("touchdown bearing", j, self.touchdowns.len())?;
        let dx = finite("touchdown offset x, m", dx_m)?;
        let dy = finite("touchdown offset y, m", dy_m)?;
        self.faults.touchdown_offset_m[j] = (dx, dy);
        Ok(())
    }

    /// The centre offset of touchdown bearing `j`, m (None beyond them).
    pub fn touchdown_offset_m(&self, j: usize) -> Option<(f64, f64)> {
        self.faults.touchdown_offset_m.get(j).copied()
    }

    /// Trips the drive (`true`: it lets go of the rotor, whose spin then coasts under the
    /// touchdown friction, see the module doc) or restores it (`false`: it follows the speed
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Friction brakes a spin to zero and no further, in either direction; a stopped rotor
    /// stays stopped whatever the torque.
    #[test]
    fn friction_never_reverses_the_spin() {
        assert_eq!(no_reversal(1.0, 0.5), 0.5);
        assert_eq!(no_reversal(1.0, -0.5), 0.0);
        assert_eq!(no_reversal(-1.0, 0.5), 0.0);
        assert_eq!(no_reversal(-1.0, -0.5), -0.5);
        assert_eq!(no_reversal(0.0, 0.5), 0.0);
        assert_eq!(no_reversal(0.0, -0.5), 0.0);
        let mut c = Coast::new(2.0);
        c.tripped = true;
        c.torque_nm = -10.0;
        // 1 rad/s, −5 rad/s² over 1 s would reach −4 rad/s: it stops at 0, the angle advances
        // by the mean speed over the step, and the predicted half step stops too.
        let a = c.predict(0.0, 1.0, 0.5);
        assert!((1.0 + a * 0.5).abs() < 1e-15);
        let (mut phi, mut w, mut acc) = (0.0, 1.0, 0.0);
        c.finish(&mut phi, &mut w, &mut acc, 1.0);
        assert_eq!(w, 0.0);
        assert_eq!(phi, 0.5);
        assert_eq!(acc, -1.0);
        // Unlimited: φ'₁ = φ'₀ + T·h/J.
        c.predict(0.0, 100.0, 0.5);
        c.finish(&mut phi, &mut w, &mut acc, 1.0);
        assert_eq!(w, 95.0);
        assert_eq!(acc, -5.0);
    }
}
