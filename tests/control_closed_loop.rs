//! The built-in controller in closed loop with the plant (RSM rig, AMB numbers of
//! `plant_rigs::rsm_magnet`). Each test states its formula and tolerance.

#[path = "support/plant_rigs.rs"]
mod plant_rigs;

use amb_core::control::{Controller, ControllerConfig, Law, LiftOff, LiftOffPhase};
use amb_core::plant::amplifier::AmplifierKind;
use amb_core::plant::{AxisCommand, Plant, PlantConfig, PlantInput};
use amb_core::rotor::{ModalModel, StationKind};
use amb_rig::config::Rig;
use plant_rigs::*;

/// One closed-loop sample: sensor readings → controller → plant step.
struct Loop {
    plant: Plant,
    controller: Controller,
    measured: Vec<f64>,
    commands: Vec<AxisCommand>,
}

impl Loop {
    fn new(model: &ModalModel, cfg: &PlantConfig, rig: &Rig, ctrl: &ControllerConfig) -> Loop {
        let plant = Plant::new(model, cfg).unwrap();
        let controller = Controller::new(
            ctrl,
            &bearing_setups(rig, rsm_magnet()),
            rig.sensors.len(),
            cfg.rate_hz,
        )
        .unwrap();
        Loop {
            measured: vec![0.0; 2 * rig.sensors.len()],
            commands: vec![AxisCommand::default(); controller.axes()],
            plant,
            controller,
        }
    }

    fn step(&mut self) {
        for (m, r) in self
            .measured
            .iter_mut()
            .zip(self.plant.outputs().displacement.iter())
        {
            *m = r.value;
        }
        self.controller.update(&self.measured, &mut self.commands);
        self.plant
            .step(&PlantInput {
                axes: &self.commands,
                speed_command_rad_s: 0.0,
            })
            .unwrap();
    }

    fn readings(&self) -> Vec<f64> {
        self.plant
            .outputs()
            .displacement
            .iter()
            .map(|r| r.value)
            .collect()
    }
}

/// Mean frequency of a sampled signal from its upward zero crossings (linear interpolation),
/// Hz, over the first `cycles` full cycles.
fn zero_crossing_frequency(x: &[f64], step_s: f64, cycles: usize) -> f64 {
    let mut t = Vec::new();
    for i in 1..x.len() {
        if x[i - 1] < 0.0 && x[i] >= 0.0 {
            t.push((i - 1) as f64 + x[i - 1] / (x[i - 1] - x[i]));
            if t.len() > cycles {
                break;
            }
        }
    }
    assert!(t.len() > cycles, "only {} crossings", t.len());
    cycles as f64 / ((t[cycles] - t[0]) * step_s)
}

fn rsm_plant_config(rig: &Rig) -> PlantConfig {
    let mut cfg = bare_config(rig.loop_rate_hz, amb_bearings(rig, rsm_magnet()));
    cfg.substeps = rig.substeps;
    cfg.sensors = rig_sensors(rig);
    cfg
}

/// Key check of the linear law. Linear law with k = k_a (the default), c = 0, no integral,
/// ideal amplifier, no computation delay, sensors collocated with the bearings, vertical
/// RSM at the rig's 5 kHz: each AMB then makes f = −k_a·x_k at the sampled displacement, and
/// the plant's add-back +k_a·x cancels it, so the closed loop is the modal basis up to the
/// sample-and-hold: the deviation force at a bearing is K·(x(t) − x_k), K = k_a + k_s (the
/// inverse cancels the negative stiffness k_s only at the sample). Averaged over a sample
/// this is K·(1 − e^{−iωT/2})·x ≈ K·(T/2)·ẋ + K·(ω²T²/8)·x: a negative damping ≈ K·T/2
/// (1.5·10³ N·s/m here, growth σ ≈ K·T/2·Σφ_b²/(2m) of a few 1/s) and a softening
/// Δω/ω ≈ −K·T²·Σφ_b²/(16m) ≈ −10⁻⁴: both far below 1%. Pure-mode initial conditions, the
/// mode's own coordinate over 8 cycles: frequency within 1% of the basis (the five lowest,
/// 7.5 … 77.5 Hz).
#[test]
fn linear_law_with_assigned_stiffness_reproduces_the_modal_basis() {
    let rig = rsm_rig(false, true);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let cfg = rsm_plant_config(&rig);
    let ctrl = ControllerConfig {
        delay_samples: 0,
        ..ControllerConfig::linear(0.0)
    };
    let n = model.modes();
    for j in 0..5 {
        let mut lp = Loop::new(&model, &cfg, &rig, &ctrl);
        let mut c1 = vec![0.0; n];
        c1[j] = 1e-5;
        lp.plant
            .set_modal_state(&c1, &vec![0.0; n], &vec![0.0; n], &vec![0.0; n]);
        let f_basis = model.frequency_hz(j);
        let cycles = 8;
        let steps = ((cycles as f64 + 1.5) / f_basis * cfg.rate_hz) as usize;
        let mut x = Vec::with_capacity(steps);
        let mut other = 0.0f64;
        for _ in 0..steps {
            lp.step();
            let (c, _) = lp.plant.modal_coordinates();
            x.push(c[j]);
            for (k, ck) in c.iter().enumerate() {
                if k != j {
                    other = other.max(ck.abs());
                }
            }
        }
        let f = zero_crossing_frequency(&x, lp.plant.step_s(), cycles);
        let amp = x.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        eprintln!(
            "mode {j}: basis {f_basis:.4} Hz, closed loop {f:.4} Hz ({:+.3}%), peak {amp:.3e}, \
             largest other modal coordinate {other:.3e}",
            100.0 * (f / f_basis - 1.0)
        );
        assert!(
            (f - f_basis).abs() < 0.01 * f_basis,
            "mode {j}: {f} Hz vs basis {f_basis} Hz"
        );
    }
}

/// Dead zone (the mechanism behind the paper's "displacement determined by dead space"). PD
/// on current, i_c = −(K_p·x + K_d·v), amplifier input dead zone of half-width D: outside
/// it the coil gets i_c ∓ D, so the static balance k_i·(−K_p·x ± D) + k_s·x = −W gives an
/// equilibrium shifted by x* = k_i·D/(k_i·K_p − k_s) from the one without dead zone.
/// Horizontal RSM, collocated sensors, gravity (bearing loads 2.1 and 4.2 kN), ideal
/// amplifier, D = 0.1 A, K_p = 47 500 A/m (k_i·K_p − k_s = 9.96·10⁷ N/m: stiff enough that
/// the PD sag, ≈ 20–45 µm, stays small against g₀), K_d = 50 A·s/m, 5% structural damping so
/// that the lightly damped flexural modes settle within the 4 s.
/// * x axes (no load): inside ±D/K_p there is no control and k_s pushes the rotor out, so
///   each settles at |x| = x* = 2.41 µm with the centre k_i, k_s; within 1% (nonlinearity of
///   the force law O((x*/g₀)²) ≈ 2·10⁻⁵, sensor resolution 1 nm = 4·10⁻⁴ of x*).
/// * y axes (weight): the shift between runs with and without the dead zone equals
///   −k_i·D/(k_i·K_p − k_s) with k_i = ∂f/∂i_c and k_s = ∂f/∂x of the force law at the
///   loaded equilibrium (there they differ from the centre values by up to ~20%); within 1%
///   (over the 2.4 µm shift the derivatives change by ≈ 2.4 µm/g₀·3 ≈ 1.5%, half of it on
///   average, and the sensor's 1 nm is 4·10⁻⁴).
#[test]
fn dead_zone_offsets_the_equilibrium_by_ki_d_over_ki_kp_minus_ks() {
    let rig = rsm_rig(true, true);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let magnet = rsm_magnet();
    let (ki, ks) = (
        magnet.current_gain_n_per_a(),
        magnet.position_stiffness_n_per_m(),
    );
    let (kp, kd, dz) = (47_500.0, 50.0, 0.1);
    let ctrl = ControllerConfig {
        law: Law::Pid {
            proportional_a_per_m: kp,
            integral_a_per_m_s: 0.0,
            derivative_a_s_per_m: kd,
        },
        ..ControllerConfig::linear(0.0)
    };
    let run = |d: f64| {
        let mut cfg = rsm_plant_config(&rig);
        cfg.gravity_m_s2 = 9.81;
        cfg.amplifier.input_dead_zone_a = d;
        cfg.external_damping_ratio = vec![0.05];
        let mut lp = Loop::new(&model, &cfg, &rig, &ctrl);
        // A small push in x so that the unloaded axes leave the unstable centre.
        let n = model.modes();
        let mut c1 = vec![0.0; n];
        c1[0] = 1e-6;
        lp.plant
            .set_modal_state(&c1, &vec![0.0; n], &vec![0.0; n], &vec![0.0; n]);
        for _ in 0..(4.0 * cfg.rate_hz) as usize {
            lp.step();
        }
        let v = lp
            .plant
            .modal_rates()
            .0
            .iter()
            .chain(lp.plant.modal_rates().1.iter())
            .fold(0.0f64, |a, b| a.max(b.abs()));
        // Settled: rates below 1 µm/s, i.e. < 3 nm of motion at the ≈ 50 Hz of the slowest
        // closed-loop mode (0.1% of x*; 4–6·10⁻⁷ m/s measured).
        eprintln!("D = {d} A: largest modal rate {v:e} m/s");
        assert!(v < 1e-6, "settled: modal rates {v:e}");
        (lp.readings(), lp.commands.clone())
    };
    let (free, cmd_free) = run(0.0);
    let (dead, _) = run(dz);
    let x_star = ki * dz / (ki * kp - ks);
    eprintln!("x* (centre k_i, k_s) = {x_star:.4e} m");
    for s in 0..rig.sensors.len() {
        let x = dead[2 * s];
        eprintln!(
            "sensor {s}: x = {x:.4e} m (no dead zone {:.3e})",
            free[2 * s]
        );
        assert!(
            (x.abs() - x_star).abs() < 0.01 * x_star,
            "x axis of sensor {s}: {x} vs ±{x_star}"
        );
        // y: local derivatives of the force law at the loaded equilibrium without dead zone.
        let (y0, ic0, i0) = (free[2 * s + 1], cmd_free[2 * s + 1].control_a, 3.0);
        let f = |ic: f64, y: f64| magnet.force_n(i0 + ic, i0 - ic, y);
        let (di, dy) = (1e-4, 1e-8);
        let ki_loc = (f(ic0 + di, y0) - f(ic0 - di, y0)) / (2.0 * di);
        let ks_loc = (f(ic0, y0 + dy) - f(ic0, y0 - dy)) / (2.0 * dy);
        let expect = -ki_loc * dz / (ki_loc * kp - ks_loc);
        let shift = dead[2 * s + 1] - y0;
        eprintln!(
            "sensor {s}: y0 = {y0:.4e} m, i_c0 = {ic0:.3} A, local k_i = {ki_loc:.1} N/A, \
             k_s = {ks_loc:.4e} N/m: shift {shift:.4e} m vs {expect:.4e} (centre formula \
             {:.4e})",
            -x_star
        );
        assert!(
            (shift - expect).abs() < 0.01 * expect.abs(),
            "y shift of sensor {s}: {shift} vs {expect}"
        );
    }
}

/// Lift-off. Horizontal RSM (sensors as in `hil/rsm.toml`, 0.115 m and 0.15 m outboard of
/// the bearings), gravity, touchdown bearings with 0.25 mm clearance, linear amplifiers
/// (1 kHz loop, 20 mH, 1 Ω, 150 V), default one-sample computation delay, 1% structural
/// damping. The rotor first falls onto its touchdown bearings with the coils off and comes to
/// rest there (both journals ≥ 0.2 mm below the centre). Then [`LiftOff`] ramps the bias
/// 0 → 3 A over 1 s under the linear law k = 3·10⁶ N/m, c = 1.5·10⁴ N·s/m,
/// k_I = 1.5·10⁷ N/(m·s) (the integral carries the weight, 2.1 and 4.2 kN; k = k_a with a
/// slow integral also lifts, but takes far longer). Claim: within 5 s of the start of the
/// ramp the rotor levitates centred — over the last 0.5 s every sensor reading within
/// ±10 µm — and no touchdown bearing is touched then. (Centred at the sensors: the journals
/// then hang 0.07–0.11 mm low, from the static bending of this flexible rotor between sensor
/// and bearing; the test prints them.)
#[test]
fn lift_off_from_the_touchdown_bearings_to_centred_levitation() {
    let rig = rsm_rig(true, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let mut cfg = rsm_plant_config(&rig);
    cfg.gravity_m_s2 = 9.81;
    cfg.external_damping_ratio = vec![0.01];
    cfg.amplifier.kind = AmplifierKind::Linear {
        bandwidth_hz: 1000.0,
        coil: RSM_COIL,
    };
    cfg.amplifier.max_current_a = rsm_magnet().max_current_a;
    let names: Vec<&str> = rig.bearings.iter().map(|b| b.name.as_str()).collect();
    cfg.touchdowns = rsm_touchdowns(&names);
    let ctrl = ControllerConfig {
        law: Law::Linear {
            stiffness_n_per_m: Some(3e6),
            damping_n_s_per_m: 1.5e4,
            integral_n_per_m_s: 1.5e7,
        },
        ..ControllerConfig::linear(0.0)
    };
    let mut lp = Loop::new(&model, &cfg, &rig, &ctrl);
    let rate = cfg.rate_hz;
    // Coils off: fall and come to rest.
    let off = vec![AxisCommand::default(); lp.controller.axes()];
    for _ in 0..(1.0 * rate) as usize {
        lp.plant
            .step(&PlantInput {
                axes: &off,
                speed_command_rad_s: 0.0,
            })
            .unwrap();
    }
    let rest = lp.readings();
    eprintln!("at rest: {rest:?}");
    let journals: Vec<f64> = rig
        .bearings
        .iter()
        .map(|b| {
            let s = model.station(StationKind::Bearing, &b.name).unwrap();
            let shape = amb_core::plant::station::StationShape::new(s.shape.as_slice());
            lp.plant.motion_at(&shape).y
        })
        .collect();
    assert!(journals.iter().all(|&y| y < -2e-4), "resting: {journals:?}");
    let mut lift = LiftOff::start(ctrl.lift_off_ramp_s, &mut lp.controller);
    let total = (5.0 * rate) as usize;
    let last = (0.5 * rate) as usize;
    let mut worst = 0.0f64;
    let mut touched = 0.0f64;
    let mut lifted_at = None;
    for k in 0..total {
        lift.advance(&mut lp.controller);
        lp.step();
        let r = lp.readings();
        if lifted_at.is_none() && r.iter().skip(1).step_by(2).all(|y| *y > -1e-4) {
            lifted_at = Some(k as f64 / rate);
        }
        if k >= total - last {
            worst = r.iter().fold(worst, |a, b| a.max(b.abs()));
            touched = lp
                .plant
                .outputs()
                .contact
                .iter()
                .fold(touched, |a, c| a.max(c.normal_n));
        }
    }
    eprintln!(
        "lift-off: journals above −0.1 mm at {lifted_at:?} s; last 0.5 s: largest |reading| \
         {worst:.3e} m, largest contact force {touched} N; final {:?}, bias {} A",
        lp.readings(),
        lp.controller.bias_a(0)
    );
    for b in &rig.bearings {
        let s = model.station(StationKind::Bearing, &b.name).unwrap();
        let shape = amb_core::plant::station::StationShape::new(s.shape.as_slice());
        eprintln!(
            "journal {}: y = {:.3e} m",
            b.name,
            lp.plant.motion_at(&shape).y
        );
    }
    assert_eq!(lift.phase(), LiftOffPhase::Levitating);
    assert!(worst < 1e-5, "centred within ±10 µm: {worst:e}");
    assert_eq!(touched, 0.0, "no contact while levitating");
}
