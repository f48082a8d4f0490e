//! The analytic sensitivity of the rig with its built-in controller: the linearized plant and
//! controller as transfer functions evaluated at z = e^{jωT}, for comparison with a
//! measurement (`amb-hil commission sensitivity`).
//!
//! One plane (x; at standstill the rotor is axisymmetric and without gyroscopic coupling, so
//! y is the same), N modes, n AMBs, sampled at T = 1/rate:
//!
//! * plant, continuous: m·C̈ = −m·Ω·C − (D_ext + D_inner(ω))·Ċ + Bᵀ(K_a + K_s)·B·C + Bᵀ·k_i·i,
//!   B the mode values at the bearings (n × N), K_a the assigned stiffness the plant adds
//!   back, K_s the electromagnets' negative stiffness 4k·i₀²/g₀³, k_i = 4k·i₀/g₀²; the coil
//!   current i follows its reference at once (ideal amplifier) or as di/dt = ω_b·(u − i)
//!   (linear amplifier, voltage limit ignored); y = gain·S·C at each bearing's sensor.
//!   The inner damping of the paper's law (α = 1, r = −m·ω_k²·(δ_k/2)·|q|·sign q̇) dissipates
//!   per cycle what a viscous damper c_k = m·ω_k²·δ_k/(π·ω) does at the frequency ω (its
//!   describing function); at standstill q = C. The plant is discretized with the input held
//!   over each period (zero-order hold, exact: e^{AT} of the augmented matrix), so
//!   P(z) = C·(zI − Φ)⁻¹·Γ from the commands of one period to the readings at its end.
//! * controller per axis, as `amb-core/src/control` computes it: notches N(z) (the bilinear
//!   transform prewarped at the centre, i.e. N(s) at s = k·j·tan(ωT/2)), velocity
//!   V(z) = (1 − α)(1 − z⁻¹)/(T(1 − αz⁻¹)), integral T/(1 − z⁻¹); the linear law through the
//!   linearized inverse i_c = (f_d − k_s·x)/k_i, so that
//!   K(z) = −N(z)·(k + k_s + c·V + k_I·T/(1 − z⁻¹))/k_i; PID
//!   K(z) = −N(z)·(K_p + K_d·V + K_i·T/(1 − z⁻¹)); then the computation delay and the
//!   amplifier's sample lag z^{−(N_c + L)}.
//! * loop: the controller receives x_m = y + d, so x_m = (I − P·H)⁻¹·d with H = diag(K_j),
//!   and the sensitivity of axis j is G_s = [(I − P·H)⁻¹]_jj (the other axes' loops closed,
//!   as in the measurement).
//!
//! Not in the model (each small at standstill and in the linear range, and said in the
//! report): the relay amplifier's switching (treated as ideal), the input dead zone, the
//! plant's integration error (midpoint rule over the substeps), sensor noise and
//! quantization, the amplitude-dependent inner-damping law (α ≠ 1: left out).
//!
//! A later `amb-hil stability` linear model (src/stability) could share this plant model.

use nalgebra::{Complex, DMatrix};

use crate::config::Rig;
use crate::control::{ControllerConfig, Law};
use crate::plant::amplifier::AmplifierKind;
use crate::plant::bearing::BearingKind;
use crate::plant::inner_damping::InnerDampingLaw;
use crate::rotor::modal::{ModalModel, StationKind};
use crate::{Error, Result};

type C64 = Complex<f64>;

/// The linear model of one plane of the rig with its built-in controller.
#[derive(Debug, Clone)]
pub struct LinearLoop {
    step_s: f64,
    mass_kg: f64,
    omega_sq: Vec<f64>,
    /// Per mode: constant viscous damping, N·s/m of modal coordinate.
    damping: Vec<f64>,
    /// Per mode: δ_k/π (inner damping, divided by ω at evaluation).
    inner: Vec<f64>,
    /// n × N mode values at the bearings and at each bearing's sensor.
    b: DMatrix<f64>,
    s: DMatrix<f64>,
    sensor_gain: Vec<f64>,
    /// Per bearing: assigned stiffness + negative stiffness, N/m; current gain, N/A.
    k_back: Vec<f64>,
    k_i: Vec<f64>,
    /// Ideal (None) or the linear amplifier's bandwidth, rad/s.
    amp_rad_s: Option<f64>,
    axes: Vec<AxisLaw>,
    delay_samples: usize,
    notes: Vec<String>,
}

/// One bearing's law in the units of the model.
#[derive(Debug, Clone)]
struct AxisLaw {
    /// Force law (k, c, k_I, k_s, k_i) or current law (K_p, K_d, K_i).
    law: Law,
    k_s: f64,
    k_i: f64,
    notches: Vec<crate::control::NotchSpec>,
    velocity_alpha: f64,
}

impl LinearLoop {
    /// The model of `rig` (its `[controller]`), from its modal model `model`.
    pub fn new(rig: &Rig, model: &ModalModel) -> Result<LinearLoop> {
        let plant = rig.plant_config()?;
        let ctrl: ControllerConfig = rig.controller.clone().ok_or_else(|| Error::Config {
            file: rig.path.clone(),
            line: 0,
            key: "controller".into(),
            message: "missing: the analytic sensitivity needs the built-in controller".into(),
        })?;
        let step_s = 1.0 / rig.loop_rate_hz;
        let n = model.modes();
        let mut notes = Vec::new();
        let mut b_rows = Vec::new();
        let mut s_rows = Vec::new();
        let (mut k_back, mut k_i, mut gains, mut axes) = (vec![], vec![], vec![], vec![]);
        for (i, bc) in plant.bearings.iter().enumerate() {
            let BearingKind::Amb(magnet) = bc.kind else {
                return Err(Error::Usage(format!(
                    "bearing `{}` is not an AMB: the sensitivity is measured on AMB axes",
                    bc.name
                )));
            };
            let station = |kind, name: &str| {
                model.station(kind, name).ok_or_else(|| {
                    Error::Run(format!("no {kind:?} station `{name}` in the modal model"))
                })
            };
            let sensor = rig
                .sensors
                .iter()
                .position(|s| s.bearing == i)
                .ok_or_else(|| Error::Config {
                    file: rig.path.clone(),
                    line: 0,
                    key: format!("bearing[{i}]"),
                    message: format!("AMB `{}` has no [[sensor]] of its own", bc.name),
                })?;
            b_rows.push(station(StationKind::Bearing, &bc.name)?.shape.clone());
            s_rows.push(
                station(StationKind::Sensor, &rig.sensors[sensor].name)?
                    .shape
                    .clone(),
            );
            gains.push(plant.sensors[sensor].channel.gain);
            let ks = magnet.position_stiffness_n_per_m();
            let ki = magnet.current_gain_n_per_a();
            k_back.push(bc.assigned_stiffness_n_per_m + ks);
            k_i.push(ki);
            let law = match ctrl.law {
                Law::Linear {
                    stiffness_n_per_m,
                    damping_n_s_per_m,
                    integral_n_per_m_s,
                } => Law::Linear {
                    stiffness_n_per_m: Some(
                        stiffness_n_per_m.unwrap_or(bc.assigned_stiffness_n_per_m),
                    ),
                    damping_n_s_per_m,
                    integral_n_per_m_s,
                },
                pid @ Law::Pid { .. } => pid,
            };
            axes.push(AxisLaw {
                law,
                k_s: ks,
                k_i: ki,
                notches: ctrl
                    .notches
                    .iter()
                    .filter(|nc| nc.bearing.as_ref().is_none_or(|b| *b == bc.name))
                    .map(|nc| nc.spec)
                    .collect(),
                velocity_alpha: (-2.0 * std::f64::consts::PI * ctrl.velocity_cutoff_hz * step_s)
                    .exp(),
            });
        }
        let rows = |r: &[nalgebra::DVector<f64>]| DMatrix::from_fn(r.len(), n, |i, k| r[i][k]);
        let zeta = |k: usize| {
            plant
                .external_damping_ratio
                .get(k)
                .or(plant.external_damping_ratio.last())
                .copied()
                .unwrap_or(0.0)
        };
        let omega_sq: Vec<f64> = model.omega_sq.iter().copied().collect();
        let damping = (0..n)
            .map(|k| 2.0 * zeta(k) * omega_sq[k].sqrt() * model.mass_kg)
            .collect();
        let inner = match &plant.inner_damping {
            None => vec![0.0; n],
            Some(InnerDampingLaw::LogDecrement(d)) => (0..n)
                .map(|k| d.get(k).or(d.last()).copied().unwrap_or(0.0) / std::f64::consts::PI)
                .collect(),
            Some(InnerDampingLaw::Friction { .. }) => {
                notes.push(
                    "the amplitude-dependent inner-damping law is not in the linear model".into(),
                );
                vec![0.0; n]
            }
        };
        let amp_rad_s = match plant.amplifier.kind {
            AmplifierKind::Ideal => None,
            AmplifierKind::Linear { bandwidth_hz, .. } => {
                Some(2.0 * std::f64::consts::PI * bandwidth_hz)
            }
            AmplifierKind::Relay { .. } => {
                notes.push(
                    "the relay amplifier is taken as ideal (its switching band and slew limit \
                     are not linear): expect the measurement to differ"
                        .into(),
                );
                None
            }
        };
        if plant.amplifier.input_dead_zone_a > 0.0 {
            notes.push("the amplifier's input dead zone is not in the linear model".into());
        }
        Ok(LinearLoop {
            step_s,
            mass_kg: model.mass_kg,
            omega_sq,
            damping,
            inner,
            b: rows(&b_rows),
            s: rows(&s_rows),
            sensor_gain: gains,
            k_back,
            k_i,
            amp_rad_s,
            axes,
            delay_samples: ctrl.delay_samples + plant.amplifier.lag_samples,
            notes,
        })
    }

    /// What the model leaves out for this rig (one sentence each).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Number of AMB bearings (axes per plane).
    pub fn bearings(&self) -> usize {
        self.k_i.len()
    }

    /// The discrete plant P(e^{jωT}) at `f_hz`: commands (A, per bearing) → readings (m).
    pub fn plant_response(&self, f_hz: f64) -> DMatrix<C64> {
        let n = self.omega_sq.len();
        let nb = self.bearings();
        let na = if self.amp_rad_s.is_some() { nb } else { 0 };
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let dim = 2 * n + na;
        // Augmented [A B; 0 0]·T for the zero-order hold.
        let mut m = DMatrix::<f64>::zeros(dim + nb, dim + nb);
        let inv_m = 1.0 / self.mass_kg;
        // K_b = Bᵀ·diag(k_back)·B, the stiffness the bearings add (positive: destabilising).
        let kb = self.b.transpose() * DMatrix::from_diagonal(&self.k_back.clone().into()) * &self.b;
        // Force input matrix Bᵀ·diag(k_i) (N × nb).
        let bf = self.b.transpose() * DMatrix::from_diagonal(&self.k_i.clone().into());
        for k in 0..n {
            m[(k, n + k)] = 1.0;
            m[(n + k, k)] -= self.omega_sq[k];
            let inner = if w > 0.0 {
                self.mass_kg * self.omega_sq[k] * self.inner[k] / w
            } else {
                0.0
            };
            m[(n + k, n + k)] -= (self.damping[k] + inner) * inv_m;
            for j in 0..n {
                m[(n + k, j)] += kb[(k, j)] * inv_m;
            }
            for a in 0..nb {
                let col = if na > 0 { 2 * n + a } else { dim + a };
                m[(n + k, col)] += bf[(k, a)] * inv_m;
            }
        }
        if let Some(wb) = self.amp_rad_s {
            for a in 0..nb {
                m[(2 * n + a, 2 * n + a)] = -wb;
                m[(2 * n + a, dim + a)] = wb;
            }
        }
        let e = (m * self.step_s).exp();
        let phi = e.view((0, 0), (dim, dim)).into_owned();
        let gamma = e.view((0, dim), (dim, nb)).into_owned();
        let mut c = DMatrix::<f64>::zeros(nb, dim);
        for a in 0..nb {
            for k in 0..n {
                c[(a, k)] = self.sensor_gain[a] * self.s[(a, k)];
            }
        }
        let z = C64::from_polar(1.0, w * self.step_s);
        let mut zi = phi.map(|x| C64::new(-x, 0.0));
        for i in 0..dim {
            zi[(i, i)] += z;
        }
        let gamma_c = gamma.map(|x| C64::new(x, 0.0));
        let x = zi
            .lu()
            .solve(&gamma_c)
            .unwrap_or_else(|| DMatrix::from_element(dim, nb, C64::new(f64::NAN, 0.0)));
        c.map(|v| C64::new(v, 0.0)) * x
    }

    /// The controller of bearing `j` at `f_hz`, commands per reading (A/m), delays included.
    pub fn controller_response(&self, j: usize, f_hz: f64) -> C64 {
        let a = &self.axes[j];
        let t = self.step_s;
        let wt = 2.0 * std::f64::consts::PI * f_hz * t;
        let zinv = C64::from_polar(1.0, -wt);
        let one = C64::new(1.0, 0.0);
        let v = (one - zinv) * (1.0 - a.velocity_alpha) / ((one - zinv * a.velocity_alpha) * t);
        let integ = t / (one - zinv);
        let mut notch = one;
        for s in &a.notches {
            let w0 = 2.0 * std::f64::consts::PI * s.frequency_hz;
            let k = w0 / (0.5 * w0 * t).tan();
            let sj = C64::new(0.0, k * (0.5 * wt).tan());
            let zp = s.width_hz / (2.0 * s.frequency_hz);
            let zz = zp * 10f64.powf(-s.depth_db / 20.0);
            notch *= (sj * sj + sj * (2.0 * zz * w0) + w0 * w0)
                / (sj * sj + sj * (2.0 * zp * w0) + w0 * w0);
        }
        let law = match a.law {
            Law::Linear {
                stiffness_n_per_m,
                damping_n_s_per_m,
                integral_n_per_m_s,
            } => {
                -(v * damping_n_s_per_m
                    + stiffness_n_per_m.unwrap_or(0.0)
                    + a.k_s
                    + if integral_n_per_m_s != 0.0 {
                        integ * integral_n_per_m_s
                    } else {
                        C64::new(0.0, 0.0)
                    })
                    / a.k_i
            }
            Law::Pid {
                proportional_a_per_m,
                integral_a_per_m_s,
                derivative_a_s_per_m,
            } => {
                -(v * derivative_a_s_per_m
                    + proportional_a_per_m
                    + if integral_a_per_m_s != 0.0 {
                        integ * integral_a_per_m_s
                    } else {
                        C64::new(0.0, 0.0)
                    })
            }
        };
        law * notch * zinv.powu(self.delay_samples as u32)
    }

    /// The sensitivity G_s of every bearing's axis at `f_hz` (the other loops closed).
    pub fn sensitivity(&self, f_hz: f64) -> Vec<C64> {
        let nb = self.bearings();
        let p = self.plant_response(f_hz);
        let h = DMatrix::from_fn(nb, nb, |i, j| {
            if i == j {
                self.controller_response(j, f_hz)
            } else {
                C64::new(0.0, 0.0)
            }
        });
        let mut l = -(p * h);
        for i in 0..nb {
            l[(i, i)] += C64::new(1.0, 0.0);
        }
        match l.try_inverse() {
            Some(inv) => (0..nb).map(|i| inv[(i, i)]).collect(),
            None => vec![C64::new(f64::NAN, 0.0); nb],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> (Rig, ModalModel) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml");
        let rig = crate::config::load_rig(&path, &[]).unwrap();
        let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
        (rig, model)
    }

    /// Far below the first mode the plant is the static compliance of the free rotor on its
    /// (negative) bearing stiffness, real; the controller's delay only costs phase, so |K|
    /// at 0.1 Hz is (k + k_s)/k_i; far above crossover the loop gain vanishes and G_s → 1.
    #[test]
    fn limits_at_low_and_high_frequency() {
        let (rig, model) = rig();
        let m = LinearLoop::new(&rig, &model).unwrap();
        let k = m.controller_response(0, 0.1);
        let ks = rig.plant_config().unwrap().bearings[0].assigned_stiffness_n_per_m;
        let expect = (ks + m.axes[0].k_s) / m.axes[0].k_i;
        assert!((k.norm() - expect).abs() < 1e-3 * expect, "{k} vs {expect}");
        let g = m.sensitivity(2400.0);
        for s in g {
            assert!(
                (s.norm() - 1.0).abs() < 0.2,
                "|G_s(2.4 kHz)| = {}",
                s.norm()
            );
        }
    }
}
