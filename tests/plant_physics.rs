//! Physics of the plant step against analytic results (the plant issue's tests 1, 3, 4, 5, 7
//! and determinism). Each test states its formula and tolerance.

#[path = "support/plant_rigs.rs"]
mod plant_rigs;

use std::f64::consts::PI;

use amb_core::plant::amb::Electromagnet;
use amb_core::plant::imbalance::Unbalance;
use amb_core::plant::inner_damping::InnerDampingLaw;
use amb_core::plant::{AtStation, AxisCommand, Plant, PlantInput};
use amb_core::rotor::{ModalModel, StationKind, StationSpec};
use amb_rig::config::Rig;
use nalgebra::{Complex, DMatrix, DVector};
use plant_rigs::*;

fn no_axes(speed: f64) -> PlantInput<'static> {
    PlantInput {
        axes: &[],
        speed_command_rad_s: speed,
    }
}

/// Positive peaks of a sampled signal, refined by a parabola through the three samples.
fn peaks(x: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 1..x.len() - 1 {
        if x[i] > x[i - 1] && x[i] >= x[i + 1] && x[i] > 0.0 {
            let (a, b, c) = (x[i - 1], x[i], x[i + 1]);
            let denom = a - 2.0 * b + c;
            let p = if denom != 0.0 {
                0.5 * (a - c) / denom
            } else {
                0.0
            };
            out.push(b - 0.25 * (a - c) * p);
        }
    }
    out
}

/// Test 1 (α = 1). The friction law r = −(m/2)·δ·ω²·|q|·sign(q') makes the oscillator
/// piecewise linear: stiffer, ω²(1 + δ/2), moving out; softer, ω²(1 − δ/2), moving back. The
/// speed at each zero crossing scales by √((1 − δ/2)/(1 + δ/2)) per half-cycle, so the exact
/// logarithmic decrement is Λ = ln((1 + δ/2)/(1 − δ/2)) = 2·artanh(δ/2) = δ·(1 + δ²/12 + …).
/// Measured over 10 cycles: Λ within 1% of δ and within 0.1% of 2·artanh(δ/2).
#[test]
fn free_decay_log_decrement_equals_delta() {
    let model = uniform_shaft(1);
    let w = model.omega_sq[0].sqrt();
    for delta in [0.05, 0.10] {
        let mut cfg = bare_config(
            20_000.0,
            linear_bearings(&model, &["a", "b"], &[5e8, 5e8], 0.0),
        );
        cfg.inner_damping = Some(InnerDampingLaw::LogDecrement(vec![delta]));
        let mut plant = Plant::new(&model, &cfg).unwrap();
        plant.set_modal_state(&[1e-4], &[0.0], &[0.0], &[0.0]);
        let steps = (12.0 * 2.0 * PI / w / plant.step_s()) as usize;
        let mut x = Vec::with_capacity(steps);
        for _ in 0..steps {
            plant.step(&no_axes(0.0)).unwrap();
            x.push(plant.modal_coordinates().0[0]);
        }
        let p = peaks(&x);
        let cycles = 10;
        let measured = (p[0] / p[cycles]).ln() / cycles as f64;
        let exact = 2.0 * (delta / 2.0f64).atanh();
        assert!(
            (measured - delta).abs() < 0.01 * delta,
            "δ = {delta}: Λ = {measured}"
        );
        assert!(
            (measured - exact).abs() < 1e-3 * exact,
            "δ = {delta}: Λ = {measured} vs {exact}"
        );
    }
}

/// Test 1 (α = 2). Eqs. (3)–(4): per cycle the energy drops by ΔW = 4s·χ·u³/3 with
/// W = s·u²/2, so du/dN = −(4χ/3)·u² and 1/u_N = 1/u₀ + (4χ/3)·N (slow-decay average).
/// After 20 cycles (amplitude halved) within 2%.
#[test]
fn free_decay_with_alpha_two_follows_eq_4() {
    let model = uniform_shaft(1);
    let w = model.omega_sq[0].sqrt();
    let (chi, u0) = (375.0, 1e-4);
    let mut cfg = bare_config(
        20_000.0,
        linear_bearings(&model, &["a", "b"], &[5e8, 5e8], 0.0),
    );
    cfg.inner_damping = Some(InnerDampingLaw::Friction { chi, alpha: 2.0 });
    let mut plant = Plant::new(&model, &cfg).unwrap();
    plant.set_modal_state(&[u0], &[0.0], &[0.0], &[0.0]);
    let steps = (22.0 * 2.0 * PI / w / plant.step_s()) as usize;
    let mut x = Vec::with_capacity(steps);
    for _ in 0..steps {
        plant.step(&no_axes(0.0)).unwrap();
        x.push(plant.modal_coordinates().0[0]);
    }
    let p = peaks(&x);
    // The start (t = 0, at rest at u₀) is peak 0; p[j] is the peak j + 1 cycles later.
    for cycles in [5, 10, 20] {
        let expect = 1.0 / (1.0 / u0 + 4.0 * chi / 3.0 * cycles as f64);
        let measured = p[cycles - 1];
        let n = cycles;
        assert!(
            (measured - expect).abs() < 0.02 * expect,
            "N = {n}: {measured} vs {expect}"
        );
    }
}

/// Test 3: no damping and no forces (linear bearings equal to the assigned stiffness, no
/// spin): the modal energy Σ(m/2)(C'² + ω²C²) stays constant, relative drift ≤ 1e-6 over
/// 10⁶ steps of the RSM rig at 10 kHz. (The integrator rotates free modes exactly.)
#[test]
fn energy_is_conserved_without_damping_and_forces() {
    let rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let cfg = bare_config(
        10_000.0,
        linear_bearings(&model, &["lower", "upper"], &[6.37e5, 9.43e5], 0.0),
    );
    let mut plant = Plant::new(&model, &cfg).unwrap();
    let n = model.modes();
    let c1: Vec<f64> = (0..n).map(|k| 1e-5 / (k + 1) as f64).collect();
    let v2: Vec<f64> = (0..n).map(|k| 1e-4 * (k as f64 - 3.0)).collect();
    plant.set_modal_state(&c1, &vec![0.0; n], &vec![0.0; n], &v2);
    let e0 = plant.modal_energy_j();
    for _ in 0..1_000_000 {
        plant.step(&no_axes(0.0)).unwrap();
    }
    let drift = (plant.modal_energy_j() - e0).abs() / e0;
    assert!(drift <= 1e-6, "relative energy drift {drift:e}");
}

/// RSM rig with an unbalance station at the generator-body centre and linear bearings.
fn rsm_with_unbalance_station() -> ModalModel {
    let mut rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    rig.rotor.stations.push(StationSpec {
        name: "unbalance".into(),
        kind: StationKind::Force,
        position_m: 2.0275,
    });
    ModalModel::build(&rig.rotor, rig.modes).unwrap()
}

/// Linear steady-state synchronous response Z (modal, complex, z = C₁ + iC₂ = Z·e^{iνt}):
/// (mΩ − mν² + ν²G + iν·Σ c·φ_bφ_bᵀ)·Z = φ_u·U·ν²·e^{iβ}.
fn synchronous_response(
    model: &ModalModel,
    bearings: &[&str],
    c: f64,
    zeta: f64,
    u: f64,
    nu: f64,
) -> DVector<Complex<f64>> {
    let n = model.modes();
    let m = model.mass_kg;
    let mut a = DMatrix::<Complex<f64>>::zeros(n, n);
    for r in 0..n {
        for k in 0..n {
            let mut v = Complex::new(nu * nu * model.gyroscopic[(r, k)], 0.0);
            if r == k {
                v += model.omega_sq[k] * m - m * nu * nu;
                v += Complex::new(0.0, nu * 2.0 * zeta * model.omega_sq[k].sqrt() * m);
            }
            for b in bearings {
                let s = model.station(StationKind::Bearing, b).unwrap();
                v += Complex::new(0.0, nu * c * s.shape[r] * s.shape[k]);
            }
            a[(r, k)] = v;
        }
    }
    let phi_u = &model
        .stations
        .iter()
        .find(|s| s.kind == StationKind::Force)
        .unwrap()
        .shape;
    let rhs = DVector::from_fn(n, |r, _| Complex::new(phi_u[r] * u * nu * nu, 0.0));
    a.lu().solve(&rhs).unwrap()
}

/// Test 4, below the critical speed: the steady synchronous unbalance orbit at the upper
/// sensor of the RSM rig (5 Hz, isotropic linear supports with damping) has the radius of
/// the linear solution within 1%, with inner damping on and off: the orbit is fixed in the
/// rotating frame (Q' = 0), so inner damping does no work on it. Inner damping off, the run
/// starts from rest and the transient dies out; inner damping on, the run starts on the
/// linear orbit and must stay there for 5 s. (From rest with inner damping on, the friction
/// law sticks once Q' vanishes and keeps whatever deformation the transient left: the final
/// orbit then depends on the start — about 5% larger here — which is the law, not an error.)
#[test]
fn subcritical_unbalance_orbit_matches_linear_solution_with_and_without_inner_damping() {
    let model = rsm_with_unbalance_station();
    let n = model.modes();
    let (c, u, nu) = (3000.0, 1e-3, 2.0 * PI * 5.0);
    let z = synchronous_response(&model, &["lower", "upper"], c, 0.0, u, nu);
    let sensor = model.station(StationKind::Sensor, "upper").unwrap();
    let expect = sensor
        .shape
        .iter()
        .zip(z.iter())
        .map(|(p, z)| z * *p)
        .sum::<Complex<f64>>()
        .norm();
    for (inner, from_rest) in [(false, true), (false, false), (true, false)] {
        let mut cfg = bare_config(
            10_000.0,
            linear_bearings(&model, &["lower", "upper"], &[6.37e5, 9.43e5], c),
        );
        cfg.unbalances = vec![AtStation {
            kind: StationKind::Force,
            station: "unbalance".into(),
            element: Unbalance {
                magnitude_kg_m: u,
                phase_rad: 0.0,
            },
        }];
        cfg.inner_damping = inner.then(|| InnerDampingLaw::LogDecrement(vec![0.1]));
        let mut plant = Plant::new(&model, &cfg).unwrap();
        plant.set_spin(0.0, nu);
        if !from_rest {
            let re: Vec<f64> = z.iter().map(|z| z.re).collect();
            let im: Vec<f64> = z.iter().map(|z| z.im).collect();
            let v1: Vec<f64> = im.iter().map(|i| -nu * i).collect();
            let v2: Vec<f64> = re.iter().map(|r| nu * r).collect();
            plant.set_modal_state(&re, &im, &v1, &v2);
        }
        assert_eq!(n, z.len());
        let shape = amb_core::plant::station::StationShape::new(sensor.shape.as_slice());
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        let steps = if from_rest { 80_000 } else { 50_000 };
        for i in 0..steps {
            plant.step(&no_axes(nu)).unwrap();
            if i >= steps - 5_000 {
                let m = plant.motion_at(&shape);
                let r = m.x.hypot(m.y);
                lo = lo.min(r);
                hi = hi.max(r);
            }
        }
        let label = format!("inner damping {inner}, from rest {from_rest}");
        assert!(
            (hi - expect).abs() < 0.01 * expect,
            "{label}: {hi} vs {expect}"
        );
        assert!(
            (lo - expect).abs() < 0.01 * expect,
            "{label}: circular {lo}"
        );
    }
}

/// Forward-whirl amplitude on top of the synchronous orbit: z − ⟨z·e^{−iφ}⟩·e^{iφ}, RMS.
fn whirl_amplitude(z: &[Complex<f64>], phi: &[f64]) -> f64 {
    let n = z.len() as f64;
    let a: Complex<f64> = z
        .iter()
        .zip(phi)
        .map(|(z, p)| z * Complex::from_polar(1.0, -p))
        .sum::<Complex<f64>>()
        / n;
    (z.iter()
        .zip(phi)
        .map(|(z, p)| (z - a * Complex::from_polar(1.0, *p)).norm_sqr())
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Test 4, above the critical speed: inner damping sustains a forward whirl on top of the
/// unbalance orbit. Harmonic balance (first harmonic of r in the rotating frame; see
/// ARCHITECTURE.md, "inner damping above the critical speed"): with the synchronous modal
/// amplitude A (constant Q = (A₁, A₂) in the rotating frame) and a whirl W > |A₁|, |A₂|, the
/// rotating-frame equivalent damping of each component is c_j = 2a·(A_j² + W²)/(πW²·(ν−ω)),
/// a = mω²δ/2; the energy balance against the external damping 2ζ_e·ω·m gives
/// 1 + A²/(2W²) = ρ with ρ = 2πζ_e/δ, i.e. W* = A/√(2(ρ − 1)). One mode, ν = 2.6ω,
/// δ = 0.1, ρ = 1.2: the whirl grows from 0.6·W* and decays from 1.5·W* to W* within 20%;
/// with inner damping off it dies out (< 2% of W*).
#[test]
fn supercritical_inner_damping_sustains_forward_whirl_of_harmonic_balance_amplitude() {
    let model = uniform_shaft(1);
    let (w, m) = (model.omega_sq[0].sqrt(), model.mass_kg);
    let (delta, rho, nu, u) = (0.1, 1.2, 2.6 * model.omega_sq[0].sqrt(), 1e-5);
    let zeta = rho * delta / (2.0 * PI);
    let z_sync = synchronous_response(&model, &[], 0.0, zeta, u, nu)[0];
    let a = z_sync.norm();
    let w_star = a / (2.0 * (rho - 1.0)).sqrt();
    assert!(a > 0.0 && w_star.is_finite());
    for (inner, w0) in [(true, 0.6), (true, 1.5), (false, 1.0)] {
        let mut cfg = bare_config(
            20_000.0,
            linear_bearings(&model, &["a", "b"], &[5e8, 5e8], 0.0),
        );
        cfg.external_damping_ratio = vec![zeta];
        cfg.unbalances = vec![AtStation {
            kind: StationKind::Force,
            station: "mid".into(),
            element: Unbalance {
                magnitude_kg_m: u,
                phase_rad: 0.0,
            },
        }];
        cfg.inner_damping = inner.then(|| InnerDampingLaw::LogDecrement(vec![delta]));
        let mut plant = Plant::new(&model, &cfg).unwrap();
        // Synchronous steady state plus a forward whirl w0·W* at ω.
        let whirl = w0 * w_star;
        plant.set_modal_state(
            &[z_sync.re + whirl],
            &[z_sync.im],
            &[-nu * z_sync.im],
            &[nu * z_sync.re + w * whirl],
        );
        plant.set_spin(0.0, nu);
        let steps = 80_000; // 4 s; relaxation rate 2(ρ−1)·ω·δ/2π ≈ 5 /s
        let (mut z, mut phi) = (Vec::new(), Vec::new());
        for i in 0..steps {
            plant.step(&no_axes(nu)).unwrap();
            if i >= steps - 10_000 {
                let (c1, c2) = plant.modal_coordinates();
                z.push(Complex::new(c1[0], c2[0]));
                phi.push(plant.angle_rad());
            }
        }
        let measured = whirl_amplitude(&z, &phi);
        if inner {
            assert!(
                (measured - w_star).abs() < 0.2 * w_star,
                "from {w0}·W*: {measured:e} vs W* = {w_star:e} (A = {a:e}, m = {m})"
            );
        } else {
            assert!(
                measured < 0.02 * w_star,
                "inner damping off: whirl {measured:e} should die out"
            );
        }
    }
}

/// Growth rate σ of a free forward whirl of mode 1: least-squares slope of ln|C₁ + iC₂|.
fn whirl_rate(inner: Option<f64>, zeta: f64, speed_ratio: f64) -> (f64, f64) {
    let model = uniform_shaft(2);
    let w = model.omega_sq[0].sqrt();
    let mut cfg = bare_config(
        20_000.0,
        linear_bearings(&model, &["a", "b"], &[5e8, 5e8], 0.0),
    );
    cfg.external_damping_ratio = vec![zeta];
    cfg.inner_damping = inner.map(|d| InnerDampingLaw::LogDecrement(vec![d]));
    let mut plant = Plant::new(&model, &cfg).unwrap();
    let w0 = 1e-5;
    plant.set_modal_state(&[w0, 0.0], &[0.0, 0.0], &[0.0, 0.0], &[w * w0, 0.0]);
    let nu = speed_ratio * w;
    plant.set_spin(0.0, nu);
    let (mut t, mut y) = (Vec::new(), Vec::new());
    for i in 0..12_000 {
        plant.step(&no_axes(nu)).unwrap();
        if i >= 2_000 {
            let (c1, c2) = plant.modal_coordinates();
            t.push(plant.time_s());
            y.push(c1[0].hypot(c2[0]).ln());
        }
    }
    let n = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let num: f64 = t.iter().zip(&y).map(|(t, y)| (t - mt) * (y - my)).sum();
    let den: f64 = t.iter().map(|t| (t - mt).powi(2)).sum();
    (num / den, w)
}

/// Test 5: destabilization. To first order the forward-whirl rate of a mode with external
/// damping ratio ζ_e is σ = −ω·[ζ_e + (δ/2π)·sign(1 − ν/ω)]: below the critical speed the
/// whirl decays; above it, it grows when ζ_e < δ/2π and decays when ζ_e > δ/2π; with inner
/// damping off it always decays (σ = −ωζ_e). Measured rates within 5% of ω·δ/(2π).
/// Speeds ν/ω = 0.3 and 2.6 keep clear of the friction law's resonances.
#[test]
fn inner_damping_destabilizes_forward_whirl_above_the_critical_speed() {
    let delta = 0.1;
    let d2pi = delta / (2.0 * PI);
    for (inner, zeta, ratio) in [
        (Some(delta), 0.005, 0.3),
        (Some(delta), 0.005, 2.6),
        (Some(delta), 0.030, 2.6),
        (None, 0.005, 2.6),
        (None, 0.005, 0.3),
    ] {
        let (sigma, w) = whirl_rate(inner, zeta, ratio);
        let expect = match inner {
            Some(_) => -w * (zeta + d2pi * (1.0 - ratio).signum()),
            None => -w * zeta,
        };
        assert!(
            (sigma - expect).abs() < 0.05 * w * d2pi,
            "δ {inner:?}, ζ_e {zeta}, ν/ω {ratio}: σ = {sigma} vs {expect} (tolerance {})",
            0.05 * w * d2pi
        );
        if inner.is_some() && ratio > 1.0 {
            assert_eq!(sigma > 0.0, zeta < d2pi, "grows exactly when ζ_e < δ/2π");
        } else {
            assert!(sigma < 0.0);
        }
    }
}

/// Test 7: with the coils off, the horizontal RSM rotor falls onto its touchdown bearings and
/// comes to rest with the contact forces balancing its weight: ΣF_n = m·g within 1%, both
/// contacts at the bottom. (Gravity is the modal load −g·Φᵀ M e; 5% structural damping in
/// every mode lets the motion the impact rings die out within the 6 s.)
#[test]
fn coils_off_rotor_rests_on_touchdown_bearings() {
    let rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let magnet = Electromagnet {
        force_constant_n_m2_per_a2: 1.5e-4,
        gap_m: 5e-4,
        bias_current_a: 2.5,
        max_current_a: 10.0,
    };
    let bearings = amb_bearings(&rig, magnet);
    let mut cfg = bare_config(10_000.0, bearings);
    cfg.gravity_m_s2 = 9.81;
    // Structural damping lets the flexural modes rung by the impact die out.
    cfg.external_damping_ratio = vec![0.05];
    cfg.touchdowns = rsm_touchdowns(&["lower", "upper"]);
    let mut plant = Plant::new(&model, &cfg).unwrap();
    let off = [AxisCommand::default(); 4];
    for _ in 0..60_000 {
        plant
            .step(&PlantInput {
                axes: &off,
                speed_command_rad_s: 0.0,
            })
            .unwrap();
    }
    let v_max = plant
        .modal_rates()
        .1
        .iter()
        .fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(v_max < 1e-5, "at rest: modal rates {v_max:e} m/s");
    let contact = &plant.outputs().contact;
    let total: f64 = contact.iter().map(|c| c.normal_n).sum();
    let weight = model.mass_kg * 9.81;
    assert!(
        (total - weight).abs() < 0.01 * weight,
        "ΣF_n = {total} N vs m·g = {weight} N"
    );
    for c in contact.iter() {
        assert!(
            c.normal_n > 0.0 && c.fy > 0.0 && c.fx.abs() < 1e-3 * c.fy,
            "{c:?}"
        );
    }
    assert!(plant.contacts_started() >= 1);
}

/// Determinism: two plants with the same configuration and seed (with sensor noise, relay
/// switching through AMB commands is covered in the rig tests) give bit-identical outputs
/// over 20 000 steps; another seed gives other noise.
#[test]
fn same_seed_same_bits() {
    let model = uniform_shaft(3);
    let run = |seed: u64| {
        let mut cfg = bare_config(
            10_000.0,
            linear_bearings(&model, &["a", "b"], &[5e8, 5e8], 100.0),
        );
        let mut s = ideal_sensor("s");
        s.channel.noise_rms = 1e-7;
        cfg.sensors = vec![s];
        cfg.seed = seed;
        cfg.inner_damping = Some(InnerDampingLaw::LogDecrement(vec![0.05]));
        cfg.unbalances = vec![AtStation {
            kind: StationKind::Force,
            station: "mid".into(),
            element: Unbalance {
                magnitude_kg_m: 1e-4,
                phase_rad: 0.3,
            },
        }];
        let mut plant = Plant::new(&model, &cfg).unwrap();
        let mut bits = Vec::new();
        for i in 0..20_000 {
            plant.step(&no_axes(100.0 + i as f64 * 0.01)).unwrap();
            bits.push(plant.outputs().displacement[0].value.to_bits());
            bits.push(plant.modal_coordinates().0[0].to_bits());
        }
        bits
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}
