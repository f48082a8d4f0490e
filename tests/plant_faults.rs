//! Faults injected into the plant (`amb_core::plant::faults`): actuation faults of an AMB axis
//! (coil open, amplifier dead, reduced current limit, supply sag) and mechanical ones (base
//! acceleration, load impulse, fault unbalance, displaced touchdown bearing). Each test states
//! the physics it checks, with its formula and tolerance.

#[path = "support/plant_rigs.rs"]
mod plant_rigs;

use std::f64::consts::PI;

use nalgebra::{Complex, DMatrix, DVector};

use amb_core::plant::amplifier::{AmplifierKind, Coil};
use amb_core::plant::faults::{AxisFault, FaultError};
use amb_core::plant::imbalance::Unbalance;
use amb_core::plant::touchdown::TouchdownParams;
use amb_core::plant::{AtStation, AxisCommand, Plant, PlantConfig, PlantInput};
use amb_core::rotor::{ModalModel, StationKind};
use plant_rigs::*;

/// Coil and supply of the amplifier tests: 20 mH, 1 Ω, 150 V.
const COIL: Coil = RSM_COIL;

fn relay() -> AmplifierKind {
    AmplifierKind::Relay {
        coil: COIL,
        dead_zone_a: 0.05,
        hysteresis_a: 0.02,
        micro_steps: 10,
    }
}

fn linear() -> AmplifierKind {
    AmplifierKind::Linear {
        bandwidth_hz: 5000.0,
        coil: COIL,
    }
}

/// The vertical RSM rotor (no lateral gravity) on the RSM-like AMBs of the closed-loop tests
/// (k = 5·10⁻⁵ N·m²/A², g₀ = 0.5 mm, 8 A), 10 kHz, one substep, with amplifier `kind`.
fn amb_rig(kind: AmplifierKind) -> (ModalModel, PlantConfig) {
    let rig = rsm_rig(false, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let mut cfg = bare_config(10_000.0, amb_bearings(&rig, rsm_magnet()));
    cfg.amplifier.kind = kind;
    cfg.amplifier.max_current_a = rsm_magnet().max_current_a;
    (model, cfg)
}

fn step(plant: &mut Plant, axes: &[AxisCommand], speed_rad_s: f64) {
    plant
        .step(&PlantInput {
            axes,
            speed_command_rad_s: speed_rad_s,
        })
        .unwrap();
}

fn currents(plant: &Plant) -> Vec<f64> {
    plant.coil_currents().collect()
}

/// Displacement (x, y) of the `lower` bearing journal, m.
fn lower_journal(model: &ModalModel, plant: &Plant) -> (f64, f64) {
    let m = plant.motion_at(&shape(model, StationKind::Bearing, "lower"));
    (m.x, m.y)
}

/// Coil open. With the + coil of the lower x axis open, that coil carries no current at once
/// (all amplifier kinds: a broken circuit) while the − coil follows its reference i₀ − i_c, so
/// the electromagnet pulls one-sided: f = −k·i₋²/(g₀ + x)², and with the − coil open instead
/// f = +k·i₊²/(g₀ − x)². The plant evaluates the force at the midpoint of a step, where the
/// journal sits between its positions at the start and the end of that step (it moves
/// monotonically over 100 µs), so over the second step after the fault the force must lie
/// between the one-coil law at those two positions (slack 1e-12 relative). The y axis,
/// healthy, keeps both coils.
#[test]
fn open_coil_pulls_one_sided_with_the_one_coil_law() {
    let k = rsm_magnet().force_constant_n_m2_per_a2;
    let g0 = rsm_magnet().gap_m;
    let (i0, ic) = (3.0, 0.5);
    for side in 0..2 {
        let (model, cfg) = amb_rig(AmplifierKind::Ideal);
        let mut plant = Plant::new(&model, &cfg).unwrap();
        let n = model.modes();
        let mut c1 = vec![0.0; n];
        c1[0] = 1e-4;
        plant.set_modal_state(&c1, &vec![0.0; n], &vec![0.0; n], &vec![0.0; n]);
        let axes = [AxisCommand {
            bias_a: i0,
            control_a: ic,
        }; 4];
        let mut open = [false; 2];
        open[side] = true;
        plant
            .set_axis_fault(
                0,
                AxisFault {
                    coil_open: open,
                    ..AxisFault::HEALTHY
                },
            )
            .unwrap();
        // The first step brings the coils to the faulty currents; over the second, both
        // force evaluations see them, and the journal moves monotonically.
        step(&mut plant, &axes, 0.0);
        let x_start = lower_journal(&model, &plant).0;
        step(&mut plant, &axes, 0.0);
        let x_end = lower_journal(&model, &plant).0;
        let i = currents(&plant);
        let law = |x: f64| {
            if side == 0 {
                assert_eq!((i[0], i[1]), (0.0, i0 - ic), "+ coil open");
                -k * (i0 - ic).powi(2) / (g0 + x).powi(2)
            } else {
                assert_eq!((i[0], i[1]), (i0 + ic, 0.0), "− coil open");
                k * (i0 + ic).powi(2) / (g0 - x).powi(2)
            }
        };
        let f = plant.outputs().amb_force_n[0];
        let (lo, hi) = (law(x_start).min(law(x_end)), law(x_start).max(law(x_end)));
        eprintln!("side {side}: x {x_start:e} → {x_end:e}, f = {f} N in [{lo}, {hi}]");
        assert!(
            f >= lo - 1e-12 * lo.abs() && f <= hi + 1e-12 * hi.abs(),
            "one-coil law"
        );
        assert_eq!(
            (i[2], i[3]),
            (i0 + ic, i0 - ic),
            "the healthy y axis keeps both coils"
        );
    }
    // Relay and linear amplifiers too: the open coil carries nothing after one step, the
    // other coil of the pair follows its reference.
    for kind in [relay(), linear()] {
        let (model, cfg) = amb_rig(kind);
        let mut plant = Plant::new(&model, &cfg).unwrap();
        let axes = [AxisCommand {
            bias_a: i0,
            control_a: 0.0,
        }; 4];
        plant.settle(&axes).unwrap();
        plant
            .set_axis_fault(
                0,
                AxisFault {
                    coil_open: [true, false],
                    ..AxisFault::HEALTHY
                },
            )
            .unwrap();
        step(&mut plant, &axes, 0.0);
        let i = currents(&plant);
        assert_eq!(i[0], 0.0, "{kind:?}");
        assert!((i[1] - i0).abs() < 0.1, "{kind:?}: {}", i[1]);
    }
}

/// Amplifier dead. Its switches off, each coil's current freewheels through the bridge diodes
/// against the supply: L·di/dt = −V − R·i from i₀, so i(t) = −V/R + (i₀ + V/R)·e^{−Rt/L} until
/// it reaches zero at t_off = (L/R)·ln(1 + R·i₀/V) (the diodes then block). With 20 mH, 1 Ω,
/// 150 V and i₀ = 3 A: t_off = 396 µs; with the supply sagged to 50 %, 784 µs. Checked after
/// every 100 µs step for the relay and the linear amplifier: the current equals the formula
/// within 1e-9 A (the plant integrates it exactly), is zero from the first step after t_off,
/// and the axis's AMB force is then exactly zero while the healthy y axis still pulls. The
/// ideal amplifier has no circuit: zero at once.
#[test]
fn dead_amplifier_current_freewheels_to_zero_and_the_force_vanishes() {
    let i0 = 3.0;
    for kind in [relay(), linear(), AmplifierKind::Ideal] {
        for sag in [1.0, 0.5] {
            let (model, cfg) = amb_rig(kind);
            let mut plant = Plant::new(&model, &cfg).unwrap();
            let axes = [AxisCommand {
                bias_a: i0,
                control_a: 0.0,
            }; 4];
            plant.settle(&axes).unwrap();
            // Off centre, so that a healthy pair pulls (negative stiffness k_s·x).
            let n = model.modes();
            let mut c = vec![0.0; n];
            c[0] = 5e-5;
            plant.set_modal_state(&c, &c, &vec![0.0; n], &vec![0.0; n]);
            assert_eq!(currents(&plant), vec![i0; 8]);
            plant
                .set_axis_fault(
                    0,
                    AxisFault {
                        amplifier_dead: true,
                        supply_scale: sag,
                        ..AxisFault::HEALTHY
                    },
                )
                .unwrap();
            let (l, r, v) = (
                COIL.inductance_h,
                COIL.resistance_ohm,
                sag * COIL.supply_voltage_v,
            );
            let t_off = (l / r) * (1.0 + r * i0 / v).ln();
            let h = plant.step_s();
            let mut zero_at = None;
            for s in 1..=20 {
                step(&mut plant, &axes, 0.0);
                let t = s as f64 * h;
                let i = currents(&plant);
                let expect = if matches!(kind, AmplifierKind::Ideal) {
                    0.0
                } else {
                    (-v / r + (i0 + v / r) * (-r * t / l).exp()).max(0.0)
                };
                assert!(
                    (i[0] - expect).abs() < 1e-9 && (i[1] - expect).abs() < 1e-9,
                    "{kind:?}, sag {sag}: t = {t:e}: {:?} vs {expect}",
                    &i[..2]
                );
                if i[0] == 0.0 && zero_at.is_none() {
                    zero_at = Some(t);
                }
                if t > t_off + h {
                    assert_eq!(plant.outputs().amb_force_n[0], 0.0, "dead axis pulls");
                    assert!(plant.outputs().amb_force_n[1].abs() > 1.0, "y axis healthy");
                }
            }
            let zero_at = zero_at.unwrap();
            eprintln!("{kind:?} sag {sag}: t_off = {t_off:e} s, zero after step at {zero_at:e} s");
            if !matches!(kind, AmplifierKind::Ideal) {
                assert!(zero_at >= t_off && zero_at < t_off + h, "t_off {t_off}");
            }
        }
    }
}

/// Reduced current limit 5 A (configured 8 A). The + coil's reference i₀ + i_c = 7 A is
/// clamped to the limit: the ideal amplifier holds exactly 5 A (and 0 A in the − coil, whose
/// reference −1 A clamps at zero); the relay amplifier never exceeds 5 A and regulates to
/// within its dead zone plus one micro-step of slew (V·Δt/L = 0.0375 A) below it. Cleared,
/// the ideal amplifier follows 7 A again.
#[test]
fn reduced_current_limit_clamps_the_coil_currents() {
    let limited = AxisFault {
        current_limit_a: Some(5.0),
        ..AxisFault::HEALTHY
    };
    let axes = [AxisCommand {
        bias_a: 3.0,
        control_a: 4.0,
    }; 4];
    let (model, cfg) = amb_rig(AmplifierKind::Ideal);
    let mut plant = Plant::new(&model, &cfg).unwrap();
    plant.set_axis_fault(2, limited).unwrap();
    step(&mut plant, &axes, 0.0);
    let i = currents(&plant);
    assert_eq!(&i[4..6], &[5.0, 0.0]);
    assert_eq!(&i[0..2], &[7.0, 0.0], "other axes keep the configured 8 A");
    plant.set_axis_fault(2, AxisFault::HEALTHY).unwrap();
    step(&mut plant, &axes, 0.0);
    assert_eq!(currents(&plant)[4], 7.0);

    let (model, cfg) = amb_rig(relay());
    let mut plant = Plant::new(&model, &cfg).unwrap();
    plant.set_axis_fault(2, limited).unwrap();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for s in 0..400 {
        step(&mut plant, &axes, 0.0);
        let i = currents(&plant)[4];
        hi = hi.max(i);
        if s >= 200 {
            lo = lo.min(i);
        }
    }
    let slew = COIL.supply_voltage_v / COIL.inductance_h * (0.5e-4 / 10.0);
    eprintln!("relay at the 5 A limit: {lo} … {hi} A");
    assert!(hi <= 5.0, "{hi}");
    assert!(lo > 5.0 - 0.05 - slew, "{lo}");
}

/// Supply sag. From zero current with a large reference the relay switches to +V at once and
/// the linear amplifier (5 kHz bandwidth) is voltage-limited, so both follow
/// L·di/dt = s·V − R·i: i(t) = (s·V/R)(1 − e^{−Rt/L}), linear in the supply share s. After one
/// 100 µs step: i/h = s·V/L within 1% (the curvature R·t/(2L) is 0.25 %), and i(s)/i(1) = s
/// within 1e-12. The ideal amplifier has no supply: unaffected.
#[test]
fn supply_sag_scales_the_current_slope() {
    let axes = [AxisCommand {
        bias_a: 4.0,
        control_a: 4.0,
    }; 4];
    for kind in [relay(), linear()] {
        let mut first = None;
        for s in [1.0, 0.6, 0.25] {
            let (model, cfg) = amb_rig(kind);
            let mut plant = Plant::new(&model, &cfg).unwrap();
            plant
                .set_axis_fault(
                    1,
                    AxisFault {
                        supply_scale: s,
                        ..AxisFault::HEALTHY
                    },
                )
                .unwrap();
            step(&mut plant, &axes, 0.0);
            let h = plant.step_s();
            let i = currents(&plant)[2];
            let slope = s * COIL.supply_voltage_v / COIL.inductance_h;
            eprintln!(
                "{kind:?}: s = {s}: di/dt = {} A/s vs s·V/L = {slope}",
                i / h
            );
            assert!((i / h - slope).abs() < 0.01 * slope);
            let i1 = *first.get_or_insert(i);
            assert!((i / i1 - s).abs() < 1e-12);
            assert!(currents(&plant)[0] >= i, "healthy axis at full supply");
        }
    }
    let (model, cfg) = amb_rig(AmplifierKind::Ideal);
    let mut plant = Plant::new(&model, &cfg).unwrap();
    plant
        .set_axis_fault(
            0,
            AxisFault {
                supply_scale: 0.1,
                ..AxisFault::HEALTHY
            },
        )
        .unwrap();
    step(&mut plant, &axes, 0.0);
    assert_eq!(currents(&plant)[0], 8.0);
}

/// The short stiff rotor on linear bearings equal to the assigned supports (k = 10⁵ N/m each),
/// 10 kHz, in its two rigid-body modes (12.8 Hz translation, 17.5 Hz tilt; the first bending
/// mode, 1.68 kHz, is left out: the explicit modal damping of such a mode would not be
/// resolved at 10 kHz), with damping ratio `zeta` in both.
fn short_rotor_on_springs(zeta: f64) -> (ModalModel, PlantConfig) {
    let model = short_rotor(2, 1e5);
    let mut cfg = bare_config(
        10_000.0,
        linear_bearings(&model, &["a", "b"], &[1e5, 1e5], 0.0),
    );
    cfg.external_damping_ratio = vec![zeta];
    (model, cfg)
}

/// Base acceleration. The frame accelerating with a = (0.3, −2.0) m/s² loads the rotor with
/// −m·a; on its two springs (2k = 2·10⁵ N/m, rotor mass m) the rigid translation mode
/// (ω² = 2k/m) deflects relative to the frame by −a/ω² = −a·m/(2k) at every station (the
/// symmetric rotor does not tilt). At the centre sensor within 1% (the basis mode's own
/// bending is ≈ (12.8/1680)² ≈ 10⁻⁴ of it), both from [`Plant::settle`] and after 2 s of
/// steps from the centred rotor with 30% damping (the transient decays as e^{−ζωt} ≈ e^{−48}),
/// which must land on the settled state within 1e-6 of it.
#[test]
fn base_acceleration_deflects_the_rotor_on_springs_by_minus_a_over_omega_squared() {
    let (model, cfg) = short_rotor_on_springs(0.3);
    let (ax, ay) = (0.3, -2.0);
    let omega_sq = 2.0 * 1e5 / model.mass_kg;
    let expect = (-ax / omega_sq, -ay / omega_sq);
    let s = shape(&model, StationKind::Sensor, "s");

    let mut settled = Plant::new(&model, &cfg).unwrap();
    settled.set_base_acceleration(ax, ay).unwrap();
    let report = settled.settle(&[]).unwrap();
    let at_rest = settled.motion_at(&s);

    let mut plant = Plant::new(&model, &cfg).unwrap();
    plant.set_base_acceleration(ax, ay).unwrap();
    for _ in 0..20_000 {
        step(&mut plant, &[], 0.0);
    }
    let moved = plant.motion_at(&s);
    eprintln!(
        "−a/ω² = {expect:?} m; settled ({:e}, {:e}) m ({report:?}); stepped ({:e}, {:e}) m",
        at_rest.x, at_rest.y, moved.x, moved.y
    );
    for (got, want) in [
        (at_rest.x, expect.0),
        (at_rest.y, expect.1),
        (moved.x, expect.0),
        (moved.y, expect.1),
    ] {
        assert!((got - want).abs() < 0.01 * want.abs(), "{got} vs {want}");
    }
    assert!((moved.x - at_rest.x).abs() < 1e-6 * at_rest.x.abs());
    assert!((moved.y - at_rest.y).abs() < 1e-6 * at_rest.y.abs());
}

/// Load impulse. A free rotor (the short rotor with its assigned supports removed again: linear
/// bearings of zero stiffness) in the full modal basis (22 modes, so that rigid translation
/// lies in the basis and the linear momentum p = eᵀ·M·u̇ = Σ_k (Φᵀ M e)_k·C_k' exactly), hit
/// by F = (50, −120) N at the off-centre station for k = 7 steps of h = 100 µs: Δp = F·k·h
/// within 1e-6 relative right after the impulse and 50 steps later (no external force then:
/// momentum conserved while the rotor drifts and tumbles).
#[test]
fn load_impulse_changes_the_momentum_of_a_free_rotor_by_f_k_h() {
    let model = short_rotor(22, 1e4);
    let free = free_bearings(&["a", "b"], 1e4);
    let mut cfg = bare_config(10_000.0, free);
    cfg.load_stations = vec![(StationKind::Force, "off".into())];
    let mut plant = Plant::new(&model, &cfg).unwrap();
    let momentum = |p: &Plant| {
        let (v1, v2) = p.modal_rates();
        let tm = &model.translation_mass;
        (
            v1.iter().zip(tm.iter()).map(|(v, m)| v * m).sum::<f64>(),
            v2.iter().zip(tm.iter()).map(|(v, m)| v * m).sum::<f64>(),
        )
    };
    let (fx, fy, k) = (50.0, -120.0, 7);
    let h = plant.step_s();
    plant.set_load(0, fx, fy).unwrap();
    for _ in 0..k {
        step(&mut plant, &[], 0.0);
    }
    let after = momentum(&plant);
    plant.set_load(0, 0.0, 0.0).unwrap();
    for _ in 0..50 {
        step(&mut plant, &[], 0.0);
    }
    let later = momentum(&plant);
    let expect = (fx * k as f64 * h, fy * k as f64 * h);
    eprintln!("Δp = {after:?}, later {later:?}, F·k·h = {expect:?} kg·m/s");
    for p in [after, later] {
        assert!((p.0 - expect.0).abs() < 1e-6 * expect.0.abs(), "{p:?}");
        assert!((p.1 - expect.1).abs() < 1e-6 * expect.1.abs(), "{p:?}");
    }
}

/// Fault unbalance (part loss). U = 10⁻⁴ kg·m at the off-centre station, absent at first
/// (scale 0: the rotor spinning at ν = 2π·6 Hz on its springs does not move at all), then set
/// to 1: the synchronous force U·ν² appears and, after 2 s (10% damping: transient e^{−ζωt}
/// below e^{−16}), the forward circular orbit at the sensor has the radius of the linear
/// steady-state solution (mΩ − mν² + ν²G + iν·2ζω_k m)·Z = φ_u·U·ν² (z = C₁ + iC₂ = Z·e^{iνt},
/// G the modal gyroscopic matrix), |φ_s·Z|: the smallest and largest radius over the last
/// 0.25 s within 1%.
#[test]
fn fault_unbalance_at_speed_drives_the_predicted_synchronous_orbit() {
    let zeta = 0.1;
    let (model, mut cfg) = short_rotor_on_springs(zeta);
    let u = 1e-4;
    cfg.fault_unbalances = vec![AtStation {
        kind: StationKind::Force,
        station: "off".into(),
        element: Unbalance {
            magnitude_kg_m: u,
            phase_rad: 0.7,
        },
    }];
    let nu = 2.0 * PI * 6.0;
    let mut plant = Plant::new(&model, &cfg).unwrap();
    plant.set_spin(0.0, nu);
    let s = shape(&model, StationKind::Sensor, "s");
    for _ in 0..1000 {
        step(&mut plant, &[], nu);
    }
    let m = plant.motion_at(&s);
    assert_eq!((m.x, m.y), (0.0, 0.0), "absent fault unbalance: no force");
    plant.set_fault_unbalance(0, 1.0).unwrap();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..20_000 {
        step(&mut plant, &[], nu);
        if k >= 17_500 {
            let m = plant.motion_at(&s);
            let r = m.x.hypot(m.y);
            lo = lo.min(r);
            hi = hi.max(r);
        }
    }
    let n = model.modes();
    let mass = model.mass_kg;
    let a = DMatrix::from_fn(n, n, |r, k| {
        let mut v = Complex::new(nu * nu * model.gyroscopic[(r, k)], 0.0);
        if r == k {
            v += mass * (model.omega_sq[k] - nu * nu);
            v += Complex::new(0.0, nu * 2.0 * zeta * model.omega_sq[k].sqrt() * mass);
        }
        v
    });
    let phi_u = &model.station(StationKind::Force, "off").unwrap().shape;
    let phi_s = &model.station(StationKind::Sensor, "s").unwrap().shape;
    let rhs = DVector::from_fn(n, |r, _| Complex::new(phi_u[r] * u * nu * nu, 0.0));
    let z = a.lu().solve(&rhs).unwrap();
    let predicted = (0..n).map(|k| z[k] * phi_s[k]).sum::<Complex<f64>>().norm();
    eprintln!("orbit radius {lo:e} … {hi:e} m, predicted {predicted:e} m");
    assert!(lo > 0.99 * predicted && hi < 1.01 * predicted);
}

/// Touchdown offset (rub). The short rotor on its springs (70% damping) is pushed up slowly by
/// a load at its centre (40 N/s: the journals rise ≈ 0.2 mm/s, 20 nm per step); catchers of
/// 0.1 mm clearance at both journals. Contact begins when the journal's distance from the
/// catcher's centre reaches the clearance: at y = c with the catchers centred, at y = c − d
/// with them displaced by (0, −d), d = 30 µm. The journal's y at the step where the first
/// contact is counted lies in [onset, onset + 1.5·(largest per-step rise)]; the two onsets
/// differ by d within the same resolution.
#[test]
fn touchdown_offset_brings_the_contact_closer_by_the_offset() {
    let (clearance, d) = (1e-4, 3e-5);
    let onset = |offset: f64| {
        let (model, mut cfg) = short_rotor_on_springs(0.7);
        cfg.load_stations = vec![(StationKind::Force, "c".into())];
        cfg.touchdowns = ["a", "b"]
            .iter()
            .map(|n| AtStation {
                kind: StationKind::Bearing,
                station: n.to_string(),
                element: TouchdownParams {
                    clearance_m: clearance,
                    contact_stiffness_n_per_m: 1e7,
                    contact_damping_n_s_per_m: 100.0,
                    friction_coefficient: 0.0,
                    journal_radius_m: 0.05,
                },
            })
            .collect();
        let mut plant = Plant::new(&model, &cfg).unwrap();
        for j in 0..2 {
            plant.set_touchdown_offset(j, 0.0, -offset).unwrap();
        }
        let a = shape(&model, StationKind::Bearing, "a");
        let h = plant.step_s();
        let mut rise = 0.0f64;
        for k in 0..20_000 {
            let y0 = plant.motion_at(&a).y;
            plant.set_load(0, 0.0, 40.0 * k as f64 * h).unwrap();
            step(&mut plant, &[], 0.0);
            let y = plant.motion_at(&a).y;
            rise = rise.max(y - y0);
            if plant.contacts_started() > 0 {
                return (y, rise);
            }
        }
        panic!("no contact")
    };
    let (centred, rise0) = onset(0.0);
    let (offset, rise1) = onset(d);
    let tol = 1.5 * rise0.max(rise1);
    eprintln!(
        "contact at y = {centred:e} m (centred), {offset:e} m (offset {d:e}); step rise {tol:e}"
    );
    assert!(centred >= clearance && centred < clearance + tol);
    assert!(offset >= clearance - d && offset < clearance - d + tol);
    assert!(((centred - offset) - d).abs() < tol);
}

/// The healthy values change nothing: a plant whose faults were all set to their healthy or
/// zero values, and one whose faults were set and then cleared, step bit-identically with one
/// never touched (relay amplifiers, touchdowns, unbalance, inner damping, sensor noise: the
/// RSM rig file), 5000 steps at a varying command. Faults in force do change the output.
#[test]
fn healthy_fault_values_are_bit_identical_to_no_faults() {
    let rig = rsm_rig(false, false);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let mut cfg = rig.plant_config().unwrap();
    cfg.load_stations = vec![(StationKind::Bearing, "upper".into())];
    cfg.fault_unbalances = vec![AtStation {
        kind: StationKind::Bearing,
        station: "lower".into(),
        element: Unbalance {
            magnitude_kg_m: 1e-3,
            phase_rad: 0.0,
        },
    }];
    let run = |setup: &dyn Fn(&mut Plant)| {
        let mut plant = Plant::new(&model, &cfg).unwrap();
        setup(&mut plant);
        let mut bits = Vec::new();
        for k in 0..5000 {
            let axes: Vec<AxisCommand> = (0..4)
                .map(|a| AxisCommand {
                    bias_a: 3.0,
                    control_a: 1.5 * (k as f64 * 0.01 + a as f64).sin(),
                })
                .collect();
            step(&mut plant, &axes, 100.0);
            let (c1, c2) = plant.modal_coordinates();
            bits.extend(c1.iter().chain(c2).map(|x| x.to_bits()));
            bits.extend(plant.coil_currents().map(|x| x.to_bits()));
            bits.extend(
                plant
                    .outputs()
                    .displacement
                    .iter()
                    .map(|r| r.value.to_bits()),
            );
        }
        bits
    };
    let set_all = |p: &mut Plant, on: bool| {
        let s = if on { 1.0 } else { 0.0 };
        for a in 0..4 {
            let fault = if on {
                AxisFault {
                    coil_open: [a == 0, false],
                    amplifier_dead: a == 1,
                    current_limit_a: Some(2.0),
                    supply_scale: 0.5,
                }
            } else {
                AxisFault::HEALTHY
            };
            p.set_axis_fault(a, fault).unwrap();
        }
        p.set_base_acceleration(0.5 * s, -0.3 * s).unwrap();
        p.set_load(0, 10.0 * s, 5.0 * s).unwrap();
        p.set_fault_unbalance(0, s).unwrap();
        p.set_touchdown_offset(1, 1e-5 * s, -2e-5 * s).unwrap();
    };
    let untouched = run(&|_| {});
    assert_eq!(run(&|p| set_all(p, false)), untouched);
    assert_eq!(
        run(&|p| {
            set_all(p, true);
            assert!(p.any_fault());
            p.clear_faults();
            assert!(!p.any_fault());
        }),
        untouched
    );
    assert_ne!(run(&|p| set_all(p, true)), untouched);
}

/// Bad fault values are refused with a typed error and leave the plant as it was: an axis,
/// load, fault unbalance or touchdown index out of range, a non-finite value, a negative
/// limit, supply share or unbalance scale.
#[test]
fn bad_fault_values_are_refused_and_change_nothing() {
    let (model, mut cfg) = amb_rig(AmplifierKind::Ideal);
    cfg.touchdowns = rsm_touchdowns(&["lower", "upper"]);
    let mut plant = Plant::new(&model, &cfg).unwrap();
    assert_eq!(
        plant.set_axis_fault(4, AxisFault::HEALTHY),
        Err(FaultError::NoSuch {
            what: "AMB axis",
            index: 4,
            count: 4
        })
    );
    for bad in [
        AxisFault {
            supply_scale: f64::NAN,
            ..AxisFault::HEALTHY
        },
        AxisFault {
            supply_scale: -0.1,
            ..AxisFault::HEALTHY
        },
        AxisFault {
            current_limit_a: Some(-1.0),
            ..AxisFault::HEALTHY
        },
        AxisFault {
            current_limit_a: Some(f64::INFINITY),
            ..AxisFault::HEALTHY
        },
    ] {
        assert!(matches!(
            plant.set_axis_fault(0, bad),
            Err(FaultError::OutOfRange { .. })
        ));
    }
    assert!(plant.set_base_acceleration(f64::NAN, 0.0).is_err());
    assert!(plant.set_load(0, 1.0, 0.0).is_err(), "no load stations");
    assert!(
        plant.set_fault_unbalance(0, 1.0).is_err(),
        "none configured"
    );
    assert!(plant.set_touchdown_offset(2, 0.0, 0.0).is_err());
    assert!(plant.set_touchdown_offset(0, 0.0, f64::INFINITY).is_err());
    assert!(!plant.any_fault());
    assert_eq!(plant.axis_fault(0), Some(AxisFault::HEALTHY));
    assert_eq!(plant.axis_fault(4), None);
    assert_eq!(plant.base_acceleration_m_s2(), (0.0, 0.0));
    assert_eq!(plant.touchdown_offset_m(0), Some((0.0, 0.0)));
}
