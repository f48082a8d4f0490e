//! The closed-loop stability map of a rig (a damped Campbell diagram): the linearized rotor on
//! its bearings with the built-in controller, as eigenvalues vs spin speed.
//!
//! The model, in the complex coordinate z = C₁ + i·C₂ of the modal model (the rotor is
//! axisymmetric and the controller decentralized with the same law on x and y, so one complex
//! equation carries both planes and the sign of a frequency is the whirl direction: forward
//! for Im s > 0, backward for Im s < 0):
//!
//! `z'' = −Ω z + iν/m·G z' − 2ζ_e ω z' − iη·sg·Ω z + (1/m)·Σ_b φ_b·f_b`
//!
//! * Ω = diag(ω_k²) of the basis on the assigned stiffness, G the modal gyroscopic matrix (as
//!   [`amb_core::rotor::campbell`]), ζ_e the external modal damping of the rig;
//! * inner damping, the first-harmonic equivalent of the paper's amplitude-independent law
//!   (eq. 5, r_k = −m·ω_k²·(δ_k/2)·|q_k|·sign q_k'): over a cycle it dissipates m·ω_k²·δ_k·u²,
//!   as a hysteretic (structural) damper of loss factor η_k = δ_k/π in the rotating frame. For a
//!   whirl e^{st} of frequency ω = Im s the rotating-frame rate is i(ω − ν)·q, so the fixed-frame
//!   force is a circulatory stiffness −i·η_k·m·ω_k²·sg·z_k with sg = sign(ω − ν): it damps a
//!   whirl faster than the spin and drives one slower than the spin (a supercritical forward
//!   whirl). The sign depends on the eigenvalue sought, so the map solves the system for
//!   sg = +1 and sg = −1 and keeps, for each mode, the eigenvalue consistent with its own sign.
//!   It uses m·ω_k² of the basis, like the plant ([`amb_core::plant::inner_damping`]);
//! * bearings: the basis's assigned stiffness k_a added back at every bearing, then an AMB's
//!   linearized force f = k_s·x_b + k_i·i_c at its bias (k_i = 4k·i₀/g₀², k_s = 4k·i₀²/g₀³),
//!   or a linear bearing's −k·x_b − c·x_b';
//! * the amplifier: `linear` a first-order current loop di/dt = ω_b(i_ref − i); `ideal` and
//!   `relay` i = i_ref (the relay's small-signal current follows its reference within its
//!   band; the band itself and the input dead zone are nonlinearities a linearization drops,
//!   see the case-study report for what they do);
//! * the controller, exactly as [`amb_core::control`] computes it, in discrete time at the
//!   polling rate T: the sensor of each bearing (non-collocated: its own station, its gain),
//!   the notches (the same biquad coefficients), the velocity filter (backward difference and
//!   low-pass), the integral, the law (linear: i_c = (f_d − k_s·x)/k_i, the inverse force
//!   law linearized at the bias; PID on current), and N + L samples of delay (the
//!   controller's computation delay N and the amplifier's lag L);
//! * sample-and-hold: the continuous part is discretized exactly with a zero-order hold over T
//!   (Φ = e^{A T}, Γ = ∫₀ᵀ e^{Aτ}dτ·B from the exponential of the augmented matrix), so the
//!   closed loop is a discrete system x_{k+1} = A_d·x_k whose eigenvalues μ map to
//!   s = ln(μ)/T: no Padé approximation, the hold and the delays are exact.
//!
//! With no AMB (linear bearings only) the model is the continuous one, eigenvalues of A.
//! Each eigenvalue is attributed to a mode and a whirl direction by its eigenvector (inverse
//! iteration): the mode with the largest share of |z_k|² + |z_k'|²/|s|², one eigenvalue per
//! (mode, direction), greedily by share; eigenvalues without a mode (filter poles) are
//! reported only if unstable. Frequency f = |Im s|/2π, damping ratio ζ = −Re s/|s|, log
//! decrement Λ = −2π·Re s/|Im s|.

pub mod design;
pub mod map;
pub mod sensitivity_design;
mod siso;

use std::f64::consts::PI;

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use crate::{Error, Result};
use amb_core::plant::amplifier::AmplifierKind;
use amb_core::plant::bearing::BearingKind;
use amb_core::rotor::{ModalModel, StationKind};
use amb_rig::config::Rig;
use siso::{axis_controller, Siso};

type C64 = Complex<f64>;

/// Whirl direction of an eigenvalue relative to the spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Whirl {
    /// Im s > 0: whirls with the spin.
    Forward,
    /// Im s < 0: whirls against the spin.
    Backward,
}

/// One eigenvalue attributed to a mode.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ModeEigen {
    /// Mode of the basis (0-based).
    pub mode: usize,
    /// Whirl direction.
    pub whirl: Whirl,
    /// Damped frequency |Im s|/2π, Hz.
    pub frequency_hz: f64,
    /// Re s, 1/s (positive: grows).
    pub growth_rate_per_s: f64,
    /// ζ = −Re s/|s|.
    pub damping_ratio: f64,
    /// Λ = −2π·Re s/|Im s| (per damped cycle).
    pub log_decrement: f64,
    /// Share of the eigenvector's rotor motion in this mode, 0 … 1.
    pub share: f64,
}

/// The eigenvalues at one spin speed.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedPoint {
    /// Spin speed, Hz.
    pub speed_hz: f64,
    /// Rotor modes, forward then backward per mode, by mode.
    pub modes: Vec<ModeEigen>,
    /// Unstable eigenvalues not attributed to a rotor mode: (Re s 1/s, Im s/2π Hz).
    pub other_unstable: Vec<(f64, f64)>,
}

/// A speed where a mode's damping ratio changes sign (linear interpolation between points).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Crossing {
    /// Mode (0-based).
    pub mode: usize,
    /// Whirl direction.
    pub whirl: Whirl,
    /// Spin speed, Hz.
    pub speed_hz: f64,
    /// True when the mode becomes unstable with rising speed.
    pub destabilizes: bool,
}

/// One AMB bearing in the loop.
#[derive(Debug, Clone)]
struct AmbLoop {
    name: String,
    /// Mode values at the bearing.
    bearing_shape: DVector<f64>,
    /// Mode values at its sensor × the sensor gain.
    sensor_shape: DVector<f64>,
    /// The sensor gain.
    sensor_gain: f64,
    /// k_i, N/A.
    current_gain: f64,
    /// k_s, N/m (the magnet's negative stiffness at the bias).
    position_stiffness_n_per_m: f64,
    /// The basis's assigned stiffness at the bearing (the linear law's default k), N/m.
    assigned_n_per_m: f64,
    /// Measured displacement → control current.
    controller: Siso,
}

/// The linearized closed loop of a rig.
#[derive(Debug, Clone)]
pub struct LoopModel {
    n: usize,
    mass_kg: f64,
    omega_sq: Vec<f64>,
    gyroscopic: DMatrix<f64>,
    /// 2ζ_e,k·ω_k, 1/s.
    external: Vec<f64>,
    /// η_k·ω_k² = (δ_k/π)·ω_k², 1/s².
    inner: Vec<f64>,
    /// (1/m)·Σ_b φ_b·(k_a + k_s or k_a − k)·φ_bᵀ, 1/s².
    stiffness: DMatrix<f64>,
    /// (1/m)·Σ_b c_b·φ_b·φ_bᵀ of linear bearings, 1/s.
    damping: DMatrix<f64>,
    amb: Vec<AmbLoop>,
    /// First-order amplifier bandwidth, rad/s (None: i = i_ref).
    amplifier_rad_s: Option<f64>,
    /// Samples from the sensor reading to the held current: the controller's computation
    /// delay plus the amplifier's lag.
    delay_samples: usize,
    /// The amplifier's lag alone, samples.
    lag_samples: usize,
    step_s: f64,
    /// How the rig's amplifier entered the model (for the printout).
    pub amplifier_note: String,
    /// What the model leaves out for this rig, one sentence each (for the reports).
    notes: Vec<String>,
    /// The standstill plant sampled at the loop rate, (Φ, Γ): made once, at the first
    /// sensitivity (it does not depend on the frequency), for every line and axis after.
    sampled: std::sync::OnceLock<Sampled>,
}

/// A plant sampled at the loop rate with a zero-order hold ([`LoopModel::sample`]).
#[derive(Debug, Clone)]
pub struct Sampled {
    /// Φ = e^{A·T}.
    pub phi: DMatrix<C64>,
    /// Γ = ∫₀ᵀ e^{A·τ} dτ · B.
    pub gamma: DMatrix<C64>,
}

impl LoopModel {
    /// The loop of `rig` on its modal model `model`: its bearings, amplifier and controller
    /// (`controller` overrides the rig's, e.g. for a design).
    pub fn new(
        rig: &Rig,
        model: &ModalModel,
        controller: Option<&amb_core::control::ControllerConfig>,
    ) -> Result<LoopModel> {
        let plant = rig.plant_config()?;
        let n = model.modes();
        let m = model.mass_kg;
        let step_s = 1.0 / rig.loop_rate_hz;
        let station = |kind: StationKind, name: &str| {
            model
                .station(kind, name)
                .map(|s| s.shape.clone())
                .ok_or_else(|| Error::Check(format!("no {kind:?} station `{name}` in the model")))
        };
        let omega_sq: Vec<f64> = model.omega_sq.iter().copied().collect();
        let zeta = |k: usize| {
            let z = &plant.external_damping_ratio;
            z.get(k).or(z.last()).copied().unwrap_or(0.0)
        };
        let external = (0..n).map(|k| 2.0 * zeta(k) * omega_sq[k].sqrt()).collect();
        let mut notes = Vec::new();
        let inner: Vec<f64> = (0..n)
            .map(|k| {
                plant.inner_damping.as_ref().map_or(0.0, |law| {
                    let (chi, alpha) = law.chi_alpha(k);
                    // χ = δ/2 for α = 1; the friction law's equivalent at other α depends on
                    // the amplitude and is not linear: the map takes its α = 1 part only.
                    if alpha == 1.0 {
                        2.0 * chi / PI * omega_sq[k]
                    } else {
                        0.0
                    }
                })
            })
            .collect();
        if plant
            .inner_damping
            .as_ref()
            .is_some_and(|law| (0..n).any(|k| law.chi_alpha(k).1 != 1.0))
        {
            notes.push(
                "the amplitude-dependent inner-damping law is not in the linear model".to_string(),
            );
        }
        let mut stiffness = DMatrix::zeros(n, n);
        let mut damping = DMatrix::zeros(n, n);
        let mut ambs = Vec::new();
        let ctrl = controller.or(rig.controller.as_ref());
        for (bi, b) in plant.bearings.iter().enumerate() {
            let phi = station(StationKind::Bearing, &b.name)?;
            let outer = &phi * phi.transpose() / m;
            match b.kind {
                BearingKind::Linear {
                    stiffness_n_per_m,
                    damping_n_s_per_m,
                } => {
                    stiffness += &outer * (b.assigned_stiffness_n_per_m - stiffness_n_per_m);
                    damping += &outer * damping_n_s_per_m;
                }
                BearingKind::Amb(magnet) => {
                    let (ki, ks) = (
                        magnet.current_gain_n_per_a(),
                        magnet.position_stiffness_n_per_m(),
                    );
                    stiffness += &outer * (b.assigned_stiffness_n_per_m + ks);
                    let si = rig
                        .sensors
                        .iter()
                        .position(|s| s.bearing == bi)
                        .ok_or_else(|| Error::Check(format!("AMB `{}` has no sensor", b.name)))?;
                    let sensor = &plant.sensors[si];
                    let sensor_shape =
                        station(StationKind::Sensor, &sensor.name)? * sensor.channel.gain;
                    let config = ctrl.ok_or_else(|| {
                        Error::Check("the rig has AMBs but no [controller] section".into())
                    })?;
                    let controller = axis_controller(
                        config,
                        &b.name,
                        b.assigned_stiffness_n_per_m,
                        ki,
                        ks,
                        step_s,
                    );
                    ambs.push(AmbLoop {
                        name: b.name.clone(),
                        bearing_shape: phi.clone(),
                        sensor_shape,
                        sensor_gain: sensor.channel.gain,
                        current_gain: ki,
                        position_stiffness_n_per_m: ks,
                        assigned_n_per_m: b.assigned_stiffness_n_per_m,
                        controller,
                    });
                }
            }
        }
        let (amplifier_rad_s, amplifier_note) = match plant.amplifier.kind {
            AmplifierKind::Ideal => (None, "ideal: i = i_ref".to_string()),
            AmplifierKind::Linear { bandwidth_hz, .. } => (
                Some(2.0 * PI * bandwidth_hz),
                format!("first-order current loop, {bandwidth_hz} Hz"),
            ),
            AmplifierKind::Relay { dead_zone_a, .. } => (
                None,
                format!(
                    "relay: small-signal i = i_ref (its ±{dead_zone_a} A band is a \
                     nonlinearity the linear map drops)"
                ),
            ),
        };
        if matches!(plant.amplifier.kind, AmplifierKind::Relay { .. }) {
            notes.push(
                "the relay amplifier is taken as ideal (its switching band and slew limit are \
                 not linear): expect the measurement to differ"
                    .to_string(),
            );
        }
        if plant.amplifier.input_dead_zone_a > 0.0 {
            notes.push("the amplifier's input dead zone is not in the linear model".to_string());
        }
        let delay_samples = ctrl.map_or(0, |c| c.delay_samples) + plant.amplifier.lag_samples;
        Ok(LoopModel {
            n,
            mass_kg: m,
            omega_sq,
            gyroscopic: model.gyroscopic.clone(),
            external,
            inner,
            stiffness,
            damping,
            amb: ambs,
            amplifier_rad_s,
            delay_samples,
            lag_samples: plant.amplifier.lag_samples,
            step_s,
            amplifier_note,
            notes,
            sampled: std::sync::OnceLock::new(),
        })
    }

    /// What the model leaves out for this rig (one sentence each).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// The same plant with `controller` on every AMB axis (its law, filter, notches and
    /// computation delay; the amplifier's lag stays): a design's candidate, without building
    /// the plant again (the sampled standstill plant is kept, it does not depend on the
    /// controller).
    pub fn with_controller(&self, controller: &amb_core::control::ControllerConfig) -> LoopModel {
        let mut m = self.clone();
        for l in &mut m.amb {
            l.controller = axis_controller(
                controller,
                &l.name,
                l.assigned_n_per_m,
                l.current_gain,
                l.position_stiffness_n_per_m,
                self.step_s,
            );
        }
        m.delay_samples = controller.delay_samples + self.lag_samples;
        m
    }

    /// The same loop without any delay (the controller's computation delay and the
    /// amplifier's lag set to 0; the hold stays): what the delays cost, for a diagnosis.
    pub fn without_delay(&self) -> LoopModel {
        let mut m = self.clone();
        m.delay_samples = 0;
        m
    }

    /// The same loop with each sensor moved onto its bearing (collocated; the sensor gain
    /// stays): what the non-collocation costs, for a diagnosis.
    pub fn collocated(&self) -> LoopModel {
        let mut m = self.clone();
        for l in &mut m.amb {
            l.sensor_shape = &l.bearing_shape * l.sensor_gain;
        }
        m
    }

    /// The sensitivity G_s of every AMB axis at `f_hz` > 0, at standstill, where ISO 14839-3
    /// measures it: the loop opened at the summing point of axis j's reading, the other
    /// axes' loops closed, G_s = [(I − P·H)⁻¹]_jj with P(z) = C_s·(zI − Φ)⁻¹·Γ the sampled
    /// plant (commands of one period → readings at its end, the hold exact) and H the
    /// controllers with their delays, at z = e^{jωT}.
    ///
    /// At standstill the complex coordinate's response to a forward whirl e^{jωt} is each
    /// plane's response (no gyroscopic coupling; the inner damping's sign is that of ω), so
    /// one evaluation gives the x and the y axis of a bearing. Index: the rig's AMBs in order.
    pub fn sensitivity(&self, f_hz: f64) -> Vec<C64> {
        if self.amb.is_empty() {
            return Vec::new();
        }
        let plant = self.sampled.get_or_init(|| self.sample(0.0, 1.0));
        let nan = || vec![C64::new(f64::NAN, 0.0); self.amb.len()];
        match self.plant_response(plant, f_hz) {
            Some(p) => self.loop_response(&p, f_hz).map_or_else(nan, |r| r.0),
            None => nan(),
        }
    }

    /// The control current per unit disturbance at the reading, H·G_s (A/m), of every AMB
    /// axis at `f_hz` > 0 at standstill (the current a commissioning line commands).
    pub fn current_per_disturbance(&self, f_hz: f64) -> Vec<C64> {
        if self.amb.is_empty() {
            return Vec::new();
        }
        let plant = self.sampled.get_or_init(|| self.sample(0.0, 1.0));
        let nan = || vec![C64::new(f64::NAN, 0.0); self.amb.len()];
        match self.plant_response(plant, f_hz) {
            Some(p) => self.loop_response(&p, f_hz).map_or_else(nan, |r| r.1),
            None => nan(),
        }
    }

    /// The sampled plant's frequency response P(z) = C_s·(zI − Φ)⁻¹·Γ at z = e^{j2πfT}
    /// (`f_hz` may be negative: a backward whirl in the complex coordinate), AMB readings
    /// over AMB commands. None where zI − Φ is singular.
    pub fn plant_response(&self, plant: &Sampled, f_hz: f64) -> Option<DMatrix<C64>> {
        let nc = plant.phi.nrows();
        let z = C64::from_polar(1.0, 2.0 * PI * f_hz * self.step_s);
        let zi = DMatrix::<C64>::identity(nc, nc) * z - &plant.phi;
        let x = zi.lu().solve(&plant.gamma)?;
        let cs = DMatrix::<C64>::from_fn(self.amb.len(), nc, |j, k| {
            if k < self.n {
                C64::new(self.amb[j].sensor_shape[k], 0.0)
            } else {
                C64::new(0.0, 0.0)
            }
        });
        Some(cs * x)
    }

    /// With the plant's response `p` at `f_hz` (from [`LoopModel::plant_response`]) and this
    /// model's controllers and delays: per AMB, the diagonal of S = (I − P·H)⁻¹ and of the
    /// current per unit disturbance at the reading, H·S (A/m). None where I − P·H is
    /// singular (a closed-loop pole on the unit circle).
    pub fn loop_response(&self, p: &DMatrix<C64>, f_hz: f64) -> Option<(Vec<C64>, Vec<C64>)> {
        let nb = self.amb.len();
        let z = C64::from_polar(1.0, 2.0 * PI * f_hz * self.step_s);
        let delay = z.inv().powu(self.delay_samples as u32);
        let hj: Vec<C64> = (0..nb)
            .map(|j| self.controller_response(j, f_hz) * delay)
            .collect();
        let h = DMatrix::<C64>::from_fn(
            nb,
            nb,
            |i, j| {
                if i == j {
                    hj[i]
                } else {
                    C64::new(0.0, 0.0)
                }
            },
        );
        let loop_ = DMatrix::<C64>::identity(nb, nb) - p * h;
        let inv = loop_.try_inverse()?;
        let s: Vec<C64> = (0..nb).map(|i| inv[(i, i)]).collect();
        let current = (0..nb).map(|i| hj[i] * s[i]).collect();
        Some((s, current))
    }

    /// The sensitivity G_s and the current per unit disturbance (A/m) of every AMB axis at
    /// `f_hz` > 0 and spin `speed_hz`, from `plant` = (this speed sampled for the inner-damping
    /// sign +1, and for −1). One plane's axis, excited with cos ωt = (e^{jωt} + e^{−jωt})/2,
    /// answers in the complex coordinate with the forward part at +ω (inner-damping sign that
    /// of ω − ν) and the backward part at −ω (sign −1); the plane's own response is the real
    /// part, G_xx = ½·[S(+ω) + conj S(−ω)] (the same for y: the rotor is axisymmetric). At
    /// standstill S(−ω) = conj S(+ω), and this is [`LoopModel::sensitivity`].
    pub fn axis_response(
        &self,
        plant: &(Sampled, Sampled),
        speed_hz: f64,
        f_hz: f64,
    ) -> Option<(Vec<C64>, Vec<C64>)> {
        let forward = if f_hz > speed_hz { &plant.0 } else { &plant.1 };
        let pf = self.plant_response(forward, f_hz)?;
        let pb = self.plant_response(&plant.1, -f_hz)?;
        let (sf, cf) = self.loop_response(&pf, f_hz)?;
        let (sb, cb) = self.loop_response(&pb, -f_hz)?;
        let half = |a: &[C64], b: &[C64]| -> Vec<C64> {
            a.iter().zip(b).map(|(x, y)| (x + y.conj()) * 0.5).collect()
        };
        Some((half(&sf, &sb), half(&cf, &cb)))
    }

    /// Samples of delay from reading to held current.
    pub fn delay_samples(&self) -> usize {
        self.delay_samples
    }

    /// Whether the model is sampled (AMBs with a controller) or continuous.
    pub fn is_sampled(&self) -> bool {
        !self.amb.is_empty()
    }

    /// Continuous part: state (z, z', i), input i_ref per AMB. Returns (A, B).
    fn continuous(&self, speed_hz: f64, sg: f64) -> (DMatrix<C64>, DMatrix<C64>) {
        let n = self.n;
        let na = if self.amplifier_rad_s.is_some() {
            self.amb.len()
        } else {
            0
        };
        let nu = 2.0 * PI * speed_hz;
        let size = 2 * n + na;
        let re = |v: f64| C64::new(v, 0.0);
        let mut a = DMatrix::<C64>::zeros(size, size);
        let mut b = DMatrix::<C64>::zeros(size, self.amb.len());
        for k in 0..n {
            a[(k, n + k)] = re(1.0);
            a[(n + k, k)] = C64::new(-self.omega_sq[k], -self.inner[k] * sg);
            a[(n + k, n + k)] = re(-self.external[k]);
        }
        for r in 0..n {
            for c in 0..n {
                a[(n + r, c)] += re(self.stiffness[(r, c)]);
                a[(n + r, n + c)] += C64::new(
                    -self.damping[(r, c)],
                    nu * self.gyroscopic[(r, c)] / self.mass_kg,
                );
            }
        }
        for (j, amb) in self.amb.iter().enumerate() {
            let force = amb.current_gain / self.mass_kg;
            match self.amplifier_rad_s {
                Some(w) => {
                    let col = 2 * n + j;
                    for r in 0..n {
                        a[(n + r, col)] = re(force * amb.bearing_shape[r]);
                    }
                    a[(col, col)] = re(-w);
                    b[(col, j)] = re(w);
                }
                None => {
                    for r in 0..n {
                        b[(n + r, j)] = re(force * amb.bearing_shape[r]);
                    }
                }
            }
        }
        (a, b)
    }

    /// The system matrix at `speed_hz` for the inner-damping sign `sg`: discrete (one sample)
    /// with AMBs, continuous without. Rotor states come first: z (n), z' (n).
    pub fn matrix(&self, speed_hz: f64, sg: f64) -> DMatrix<C64> {
        if !self.is_sampled() {
            return self.continuous(speed_hz, sg).0;
        }
        self.closed_loop(&self.sample(speed_hz, sg))
    }

    /// The plant (rotor, bearings, amplifier) at `speed_hz` for the inner-damping sign `sg`,
    /// sampled with a zero-order hold over one period: (Φ, Γ) from exp([[A, B], [0, 0]]·T).
    /// It does not depend on the controller.
    pub fn sample(&self, speed_hz: f64, sg: f64) -> Sampled {
        let (a, b) = self.continuous(speed_hz, sg);
        let nc = a.nrows();
        let nb = self.amb.len();
        let mut aug = DMatrix::<C64>::zeros(nc + nb, nc + nb);
        aug.view_mut((0, 0), (nc, nc)).copy_from(&a);
        aug.view_mut((0, nc), (nc, nb)).copy_from(&b);
        let e = (aug * C64::new(self.step_s, 0.0)).exp();
        Sampled {
            phi: e.view((0, 0), (nc, nc)).into_owned(),
            gamma: e.view((0, nc), (nc, nb)).into_owned(),
        }
    }

    /// The closed loop of the sampled plant `plant` with this model's controllers and delays:
    /// the discrete system matrix (plant states, controller states, delay line).
    pub fn closed_loop(&self, plant: &Sampled) -> DMatrix<C64> {
        let (phi, gamma) = (&plant.phi, &plant.gamma);
        let nc = phi.nrows();
        let nb = self.amb.len();
        let nd = self.delay_samples;
        let nw: Vec<usize> = self.amb.iter().map(|l| l.controller.states()).collect();
        let size = nc + nw.iter().sum::<usize>() + nd * nb;
        let mut m = DMatrix::<C64>::zeros(size, size);
        m.view_mut((0, 0), (nc, nc)).copy_from(phi);
        let re = |v: f64| C64::new(v, 0.0);
        let mut w0 = nc;
        let d0 = nc + nw.iter().sum::<usize>();
        for (j, l) in self.amb.iter().enumerate() {
            let s = &l.controller;
            let ns = s.states();
            // Sensor row over the rotor displacement z.
            let sensor = |col: usize| l.sensor_shape[col];
            // i_c = C w + D·y: as a row over the whole state.
            let mut row = vec![C64::new(0.0, 0.0); size];
            for (k, r) in row.iter_mut().enumerate().take(self.n) {
                *r = re(s.d * sensor(k));
            }
            for q in 0..ns {
                row[w0 + q] = re(s.c[q]);
            }
            // w' = A w + B y.
            for p in 0..ns {
                for q in 0..ns {
                    m[(w0 + p, w0 + q)] = re(s.a[(p, q)]);
                }
                for k in 0..self.n {
                    m[(w0 + p, k)] = re(s.b[p] * sensor(k));
                }
            }
            // Held current: the oldest delay entry, or i_c itself.
            if nd == 0 {
                for (col, v) in row.iter().enumerate() {
                    for r in 0..nc {
                        m[(r, col)] += gamma[(r, j)] * v;
                    }
                }
            } else {
                let first = d0 + j * nd;
                for (col, v) in row.iter().enumerate() {
                    m[(first, col)] = *v;
                }
                for q in 1..nd {
                    m[(first + q, first + q - 1)] = re(1.0);
                }
                for r in 0..nc {
                    m[(r, first + nd - 1)] = gamma[(r, j)];
                }
            }
            w0 += ns;
        }
        m
    }

    /// Eigenvalues in s (1/s) with their rotor-mode shares, for sign `sg`.
    fn eigen(&self, m: DMatrix<C64>) -> Vec<(C64, Vec<f64>)> {
        let size = m.nrows();
        let Some(mu) = m.clone().eigenvalues() else {
            return Vec::new();
        };
        let n = self.n;
        let mut out = Vec::with_capacity(size);
        for &ev in mu.iter() {
            let s = if self.is_sampled() {
                if ev.norm() < 1e-12 {
                    continue;
                }
                ev.ln() / self.step_s
            } else {
                ev
            };
            // Inverse iteration on (M − (μ + ε) I).
            let eps = C64::new(1e-10 * ev.norm().max(1e-3), 1e-10 * ev.norm().max(1e-3));
            let shifted = &m - DMatrix::<C64>::identity(size, size) * (ev + eps);
            let lu = shifted.lu();
            let mut v = DVector::<C64>::from_element(size, C64::new(1.0, 0.3));
            for _ in 0..3 {
                match lu.solve(&v) {
                    Some(x) => {
                        let norm = x.norm();
                        if !(norm.is_finite() && norm > 0.0) {
                            break;
                        }
                        v = x / C64::new(norm, 0.0);
                    }
                    None => break,
                }
            }
            let s_abs = s.norm().max(1e-9);
            let mut share: Vec<f64> = (0..n)
                .map(|k| v[k].norm_sqr() + v[n + k].norm_sqr() / (s_abs * s_abs))
                .collect();
            let total: f64 = share.iter().sum();
            if total > 0.0 {
                share.iter_mut().for_each(|x| *x /= total);
            }
            out.push((s, share));
        }
        out
    }

    /// The eigenvalues at one speed, attributed to modes.
    pub fn at_speed(&self, speed_hz: f64) -> SpeedPoint {
        self.at_speed_of(speed_hz, &|sg| self.matrix(speed_hz, sg))
    }

    /// [`LoopModel::at_speed`] with the plant already sampled at that speed (for the signs
    /// +1 and −1, as [`LoopModel::sample`] makes them): a design's many controllers on one
    /// plant.
    pub fn at_speed_sampled(&self, speed_hz: f64, plant: &(Sampled, Sampled)) -> SpeedPoint {
        self.at_speed_of(speed_hz, &|sg| {
            self.closed_loop(if sg > 0.0 { &plant.0 } else { &plant.1 })
        })
    }

    fn at_speed_of(&self, speed_hz: f64, matrix: &dyn Fn(f64) -> DMatrix<C64>) -> SpeedPoint {
        let nu = 2.0 * PI * speed_hz;
        let with_inner = self.inner.iter().any(|&x| x != 0.0);
        let plus = attribute(self.n, &self.eigen(matrix(1.0)));
        let minus = if with_inner {
            attribute(self.n, &self.eigen(matrix(-1.0)))
        } else {
            plus.clone()
        };
        // Each (mode, whirl) from the system whose sign matches its own ω − ν.
        let mut modes = Vec::new();
        for k in 0..self.n {
            for whirl in [Whirl::Forward, Whirl::Backward] {
                let slot = |set: &Attributed| {
                    set.slots
                        .iter()
                        .find(|(kk, w, _, _)| *kk == k && *w == whirl)
                        .map(|x| x.2)
                };
                let p = slot(&plus);
                let q = slot(&minus);
                let pick = match (p, q) {
                    (Some(p), _) if p.im > nu => Some(p),
                    (_, Some(q)) if q.im <= nu => Some(q),
                    (p, q) => p.or(q),
                };
                if let Some(s) = pick {
                    let share = plus
                        .slots
                        .iter()
                        .chain(&minus.slots)
                        .find(|x| x.2 == s)
                        .map_or(0.0, |x| x.3);
                    modes.push(describe(k, whirl, s, share));
                }
            }
        }
        let mut other_unstable: Vec<(f64, f64)> = plus
            .others
            .iter()
            .filter(|s| s.re > 0.0)
            .map(|s| (s.re, s.im / (2.0 * PI)))
            .collect();
        other_unstable.sort_by(|a, b| b.0.total_cmp(&a.0));
        SpeedPoint {
            speed_hz,
            modes,
            other_unstable,
        }
    }

    /// The map over `speeds_hz`.
    pub fn map(&self, speeds_hz: &[f64]) -> Vec<SpeedPoint> {
        speeds_hz.iter().map(|&f| self.at_speed(f)).collect()
    }

    /// The rotor's own damping ratio of mode `k`, without control: its external damping and
    /// its inner damping's equivalent (η_k/2 = δ_k/2π, the loss factor of the rotating frame).
    pub fn own_damping_ratio(&self, k: usize) -> f64 {
        let w2 = self.omega_sq[k];
        self.external[k] / (2.0 * w2.sqrt()) + self.inner[k] / (2.0 * w2)
    }

    /// Frequency response of bearing `j`'s controller, A/m, at `f_hz`.
    pub fn controller_response(&self, j: usize, f_hz: f64) -> C64 {
        self.amb[j].controller.response(f_hz, self.step_s)
    }

    /// Names of the AMB bearings in the loop.
    pub fn amb_names(&self) -> Vec<String> {
        self.amb.iter().map(|a| a.name.clone()).collect()
    }
}

#[derive(Debug, Clone)]
struct Attributed {
    /// (mode, whirl, s, share).
    slots: Vec<(usize, Whirl, C64, f64)>,
    others: Vec<C64>,
}

/// Greedy attribution: one eigenvalue per (mode, whirl), the largest shares first; real or
/// overdamped eigenvalues (|Im s| < 0.5 Hz·2π or ζ > 0.95) only as "others".
fn attribute(n: usize, eig: &[(C64, Vec<f64>)]) -> Attributed {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (e, (s, share)) in eig.iter().enumerate() {
        let zeta = -s.re / s.norm().max(1e-12);
        if s.im.abs() < PI || zeta > 0.95 {
            continue;
        }
        for (k, &p) in share.iter().enumerate() {
            pairs.push((p, e, k));
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut used = vec![false; eig.len()];
    let mut slots: Vec<(usize, Whirl, C64, f64)> = Vec::new();
    for (p, e, k) in pairs {
        let s = eig[e].0;
        let whirl = if s.im > 0.0 {
            Whirl::Forward
        } else {
            Whirl::Backward
        };
        if used[e] || slots.iter().any(|x| x.0 == k && x.1 == whirl) {
            continue;
        }
        used[e] = true;
        slots.push((k, whirl, s, p));
        if slots.len() == 2 * n {
            break;
        }
    }
    let others = eig
        .iter()
        .enumerate()
        .filter(|(e, _)| !used[*e])
        .map(|(_, x)| x.0)
        .collect();
    Attributed { slots, others }
}

fn describe(mode: usize, whirl: Whirl, s: C64, share: f64) -> ModeEigen {
    let omega = s.im.abs();
    ModeEigen {
        mode,
        whirl,
        frequency_hz: omega / (2.0 * PI),
        growth_rate_per_s: s.re,
        damping_ratio: -s.re / s.norm().max(1e-12),
        log_decrement: if omega > 0.0 {
            -2.0 * PI * s.re / omega
        } else {
            f64::INFINITY
        },
        share,
    }
}

/// Speeds where a mode's damping ratio changes sign along `points`.
pub fn crossings(points: &[SpeedPoint]) -> Vec<Crossing> {
    let mut out = Vec::new();
    for w in points.windows(2) {
        for a in &w[0].modes {
            let Some(b) = w[1]
                .modes
                .iter()
                .find(|b| b.mode == a.mode && b.whirl == a.whirl)
            else {
                continue;
            };
            let (za, zb) = (a.damping_ratio, b.damping_ratio);
            if (za > 0.0) != (zb > 0.0) {
                let t = za / (za - zb);
                out.push(Crossing {
                    mode: a.mode,
                    whirl: a.whirl,
                    speed_hz: w[0].speed_hz + t * (w[1].speed_hz - w[0].speed_hz),
                    destabilizes: za > 0.0,
                });
            }
        }
    }
    out
}

/// Parses `FROM:TO:STEP` (Hz) into a list of speeds.
pub fn parse_speeds(text: &str) -> Result<Vec<f64>> {
    let bad = || {
        Error::Usage(format!(
            "--speeds `{text}`: expected FROM:TO:STEP in Hz, 0 ≤ FROM ≤ TO ≤ 1000, STEP > 0, \
             at most 10 000 speeds"
        ))
    };
    let parts: Vec<f64> = text
        .split(':')
        .map(|p| p.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad())?;
    let [from, to, step] = parts[..] else {
        return Err(bad());
    };
    if !(from >= 0.0 && to >= from && to <= 1000.0 && step > 0.0 && step.is_finite()) {
        return Err(bad());
    }
    let count = ((to - from) / step + 1e-9).floor() as usize + 1;
    if count > 10_000 {
        return Err(bad());
    }
    Ok((0..count).map(|i| from + i as f64 * step).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic sensitivity of the RSM rig: far below the first mode the controller's
    /// gain is the static one, (k + k_s)/k_i (the delays only cost phase); far above crossover
    /// the loop gain vanishes and G_s → 1.
    #[test]
    fn sensitivity_limits_at_low_and_high_frequency() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hil/rsm.toml");
        let rig = amb_rig::config::load_rig(&path, &[]).unwrap();
        let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
        let m = LoopModel::new(&rig, &model, None).unwrap();
        let plant = rig.plant_config().unwrap();
        let b = &plant.bearings[0];
        let BearingKind::Amb(magnet) = b.kind else {
            panic!("the RSM rig's bearings are AMBs");
        };
        let k = m.controller_response(0, 0.1);
        let expect = (b.assigned_stiffness_n_per_m + magnet.position_stiffness_n_per_m())
            / magnet.current_gain_n_per_a();
        assert!((k.norm() - expect).abs() < 1e-3 * expect, "{k} vs {expect}");
        for s in m.sensitivity(2400.0) {
            assert!(
                (s.norm() - 1.0).abs() < 0.2,
                "|G_s(2.4 kHz)| = {}",
                s.norm()
            );
        }
    }
    /// One plane's sensitivity and current at speed, ½·[S(+ω) + conj S(−ω)], is at standstill
    /// the standstill sensitivity (S(−ω) = conj S(+ω) there: the plant is real), and its
    /// current is the controller's H·G_s; at 25 Hz the gyroscopic and inner-damping terms
    /// move it, but not far above the modes, where the loop gain vanishes (|G_s| → 1).
    #[test]
    fn axis_response_at_speed_reduces_to_the_standstill_sensitivity() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hil/rsm.toml");
        let rig = amb_rig::config::load_rig(&path, &[]).unwrap();
        let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
        let m = LoopModel::new(&rig, &model, None).unwrap();
        let still = (m.sample(0.0, 1.0), m.sample(0.0, -1.0));
        let spun = (m.sample(25.0, 1.0), m.sample(25.0, -1.0));
        for f in [2.0, 7.1, 40.0, 300.0] {
            let (g, i) = m.axis_response(&still, 0.0, f).unwrap();
            let want = m.sensitivity(f);
            let cur = m.current_per_disturbance(f);
            for j in 0..2 {
                assert!(
                    (g[j] - want[j]).norm() < 1e-9 * want[j].norm(),
                    "{f}: {g:?} {want:?}"
                );
                assert!(
                    (i[j] - cur[j]).norm() < 1e-9 * cur[j].norm(),
                    "{f}: {i:?} {cur:?}"
                );
            }
            let (g25, _) = m.axis_response(&spun, 25.0, f).unwrap();
            assert!(
                g25.iter().zip(&g).any(|(a, b)| (a - b).norm() > 1e-6),
                "{f} Hz"
            );
        }
        let (g, _) = m.axis_response(&spun, 25.0, 2400.0).unwrap();
        assert!(g.iter().all(|g| (g.norm() - 1.0).abs() < 0.2), "{g:?}");
    }

    /// `parse_speeds`: FROM:TO:STEP inclusive of TO, errors for the rest.
    #[test]
    fn speeds_parse() {
        assert_eq!(parse_speeds("0:1:0.5").unwrap(), vec![0.0, 0.5, 1.0]);
        assert_eq!(parse_speeds("5:5:1").unwrap(), vec![5.0]);
        for bad in ["0:1", "1:0:1", "0:1:0", "a:b:c", "0:1000:0.01", "-1:2:1"] {
            assert!(parse_speeds(bad).is_err(), "{bad}");
        }
    }
}
