//! The controller's per-sample call allocates nothing: a counting global allocator in this
//! test binary (its own process; one test only, so nothing else allocates meanwhile) checks
//! every [`Controller::update`] and [`LiftOff::advance`] after start-up, with notches, the
//! integrator, a 3-sample delay and both laws.

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

use amb_core::control::{
    BearingSetup, Controller, ControllerConfig, Law, LiftOff, NotchConfig, NotchSpec,
};
use amb_core::plant::amb::Electromagnet;
use amb_core::plant::AxisCommand;

#[test]
fn controller_update_allocates_nothing() {
    let magnet = Electromagnet {
        force_constant_n_m2_per_a2: 5e-5,
        gap_m: 5e-4,
        bias_current_a: 3.0,
        max_current_a: 8.0,
    };
    let setups: Vec<BearingSetup> = ["lower", "upper"]
        .iter()
        .enumerate()
        .map(|(i, n)| BearingSetup {
            name: n.to_string(),
            magnet,
            assigned_stiffness_n_per_m: 7e5,
            sensor: i,
        })
        .collect();
    let notch = |f: f64, bearing: Option<&str>| NotchConfig {
        spec: NotchSpec {
            frequency_hz: f,
            width_hz: 8.0,
            depth_db: 30.0,
        },
        bearing: bearing.map(str::to_string),
    };
    let laws = [
        Law::Linear {
            stiffness_n_per_m: None,
            damping_n_s_per_m: 3000.0,
            integral_n_per_m_s: 1e6,
        },
        Law::Pid {
            proportional_a_per_m: 6500.0,
            integral_a_per_m_s: 1e4,
            derivative_a_s_per_m: 5.0,
        },
    ];
    for law in laws {
        let cfg = ControllerConfig {
            law,
            delay_samples: 3,
            notches: vec![notch(77.5, None), notch(39.3, Some("upper"))],
            ..ControllerConfig::linear(0.0)
        };
        let mut c = Controller::new(&cfg, &setups, 2, 5000.0).unwrap();
        let mut lift = LiftOff::start(0.1, &mut c);
        let mut out = [AxisCommand::default(); 4];
        let mut measured = [0.0; 4];
        counting_alloc::track_this_thread();
        let before = counting_alloc::allocations();
        for k in 0..5_000 {
            let t = k as f64 * 2e-4;
            for (j, m) in measured.iter_mut().enumerate() {
                *m = 1e-4 * (60.0 * t + j as f64).sin();
            }
            lift.advance(&mut c);
            c.update(&measured, &mut out);
        }
        let after = counting_alloc::allocations();
        assert_eq!(
            after - before,
            0,
            "{law:?}: the controller update allocated"
        );
        assert!(out
            .iter()
            .all(|o| o.bias_a == 3.0 && o.control_a.is_finite()));
    }
}
