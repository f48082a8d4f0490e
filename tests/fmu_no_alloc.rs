//! The FMU's entry points allocate nothing per communication step: a counting global
//! allocator in this test binary (its own process) counts `fmi3SetFloat64`,
//! `fmi3SetBoolean`, `fmi3DoStep` (of one and of several plant steps), `fmi3GetFloat64` and
//! `fmi3GetBoolean` of a closed loop on `hil/rsm.toml`'s FMU, after initialization, with
//! the rotor in contact with a catcher for part of the time; then the FMI 2.0 entry points.

mod common;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

use std::ffi::{c_void, CString};
use std::path::Path;

use amb_fmu::fmi3::*;
use amb_fmu::instance::{token, RIG_RESOURCE};
use amb_fmu::layout::{Layout, Slot};
use amb_rig::config::{Rig, Source};

unsafe extern "C" fn print_log(
    _env: *mut c_void,
    _status: i32,
    _category: *const std::ffi::c_char,
    message: *const std::ffi::c_char,
) {
    eprintln!(
        "{}",
        unsafe { std::ffi::CStr::from_ptr(message) }.to_string_lossy()
    );
}

#[test]
fn fmu_step_allocates_nothing() {
    let (text, _) = amb_fmu::package::rig_resource(Path::new("hil/rsm.toml")).unwrap();
    let layout = Layout::of(&Rig::from_source(&Source::inline("rig", &text)).unwrap()).unwrap();
    let dir = common::cli::fresh_dir("fmu-no-alloc", "resources");
    std::fs::write(dir.join(RIG_RESOURCE), &text).unwrap();
    let c = |s: &str| CString::new(s).unwrap();
    let (name, tok, res) = (
        c("rotor"),
        c(&token(&text)),
        c(&format!("{}/", dir.display())),
    );
    let fmu = unsafe {
        fmi3InstantiateCoSimulation(
            name.as_ptr(),
            tok.as_ptr(),
            res.as_ptr(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            Some(print_log),
            std::ptr::null(),
        )
    };
    assert!(!fmu.is_null());
    let vrs = |f: &dyn Fn(Slot) -> bool| -> Vec<u32> {
        (0..layout.variables.len() as u32)
            .filter(|&i| f(layout.variables[i as usize].slot))
            .collect()
    };
    let commands = vrs(&|s| matches!(s, Slot::Command(_)));
    let sensors = vrs(&|s| matches!(s, Slot::Sensor(_)));
    let outputs = vrs(&|s| {
        matches!(
            s,
            Slot::Coil(_)
                | Slot::AmbForce(_)
                | Slot::Speed
                | Slot::Angle
                | Slot::ContactFx(_)
                | Slot::ContactNormal(_)
        )
    });
    let contacts = vrs(&|s| matches!(s, Slot::Contact(_)));
    let enable = vrs(&|s| s == Slot::DriveEnable);
    let speed = vrs(&|s| s == Slot::SpeedCommand);
    let step_s = layout.step_s;
    unsafe {
        assert_eq!(
            fmi3EnterInitializationMode(fmu, false, 0.0, 0.0, false, 0.0),
            OK
        );
        assert_eq!(fmi3SetFloat64(fmu, speed.as_ptr(), 1, &20.0, 1), OK);
        assert_eq!(fmi3ExitInitializationMode(fmu), OK);
    }
    let mut x = vec![0.0; sensors.len()];
    let mut u = vec![0.0; commands.len()];
    let mut y = vec![0.0; outputs.len()];
    let mut touching = vec![false; contacts.len()];
    let mut t = 0.0;
    let mut ever_touched = false;
    let mut largest = 0.0f64;
    let mut x_last = vec![0.0; sensors.len()];
    // One period of the loop: read, a PD law (the example's gains, the velocity a backward
    // difference) with a push on one axis every other 500 periods that takes the rotor onto
    // its catcher, write, step.
    let mut period = |k: usize, n: usize, fmu: *mut c_void| unsafe {
        assert_eq!(
            fmi3GetFloat64(
                fmu,
                sensors.as_ptr(),
                sensors.len(),
                x.as_mut_ptr(),
                x.len()
            ),
            OK
        );
        for (a, ua) in u.iter_mut().enumerate() {
            let push = if a == 0 && (k / 500) % 2 == 1 {
                4.0
            } else {
                0.0
            };
            let v = (x[a] - x_last[a]) / step_s;
            *ua = (-8500.0 * x[a] - 36.0 * v).clamp(-5.0, 5.0) + push;
        }
        x_last.copy_from_slice(&x);
        assert_eq!(
            fmi3SetFloat64(fmu, commands.as_ptr(), u.len(), u.as_ptr(), u.len()),
            OK
        );
        assert_eq!(fmi3SetBoolean(fmu, enable.as_ptr(), 1, &true, 1), OK);
        let (mut e, mut term, mut early, mut last) = (false, false, false, 0.0);
        let h = n as f64 * step_s;
        let s = fmi3DoStep(fmu, t, h, false, &mut e, &mut term, &mut early, &mut last);
        assert_eq!(s, OK, "step {k}");
        t += h;
        assert_eq!(
            fmi3GetFloat64(
                fmu,
                outputs.as_ptr(),
                outputs.len(),
                y.as_mut_ptr(),
                y.len()
            ),
            OK
        );
        let n_contacts = contacts.len();
        assert_eq!(
            fmi3GetBoolean(
                fmu,
                contacts.as_ptr(),
                n_contacts,
                touching.as_mut_ptr(),
                n_contacts
            ),
            OK
        );
        ever_touched |= touching.iter().any(|&b| b);
        largest = largest.max(x[0].abs());
    };
    for k in 0..200 {
        period(k, 1, fmu);
    }
    counting_alloc::track_this_thread();
    let before = counting_alloc::allocations();
    for k in 200..6000 {
        period(k, 1 + k % 3, fmu);
    }
    let after = counting_alloc::allocations();
    unsafe { fmi3FreeInstance(fmu) };
    assert_eq!(after - before, 0, "the FMU's entry points allocated");
    assert!(
        ever_touched,
        "touchdown exercised (largest |x| {largest} m)"
    );
    fmi2_step_allocates_nothing();
}

/// The same for the FMI 2.0 entry points (`fmi2SetReal`, `fmi2DoStep`, `fmi2GetReal`,
/// `fmi2GetBoolean`) on the same plant and law. Called from the one test: the counter is one
/// for the process, so two counting tests must not run at once.
fn fmi2_step_allocates_nothing() {
    use amb_fmu::fmi2;
    let (text, _) = amb_fmu::package::rig_resource(Path::new("hil/rsm.toml")).unwrap();
    let layout = Layout::of(&Rig::from_source(&Source::inline("rig", &text)).unwrap()).unwrap();
    let dir = common::cli::fresh_dir("fmu-no-alloc", "fmi2");
    std::fs::write(dir.join(RIG_RESOURCE), &text).unwrap();
    let c = |s: &str| CString::new(s).unwrap();
    let uri = format!("file://{}/", dir.display());
    let (name, guid, res) = (c("rotor"), c(&token(&text)), c(&uri));
    let callbacks = fmi2::CallbackFunctions {
        logger: None,
        allocate_memory: std::ptr::null(),
        free_memory: std::ptr::null(),
        step_finished: std::ptr::null(),
        component_environment: std::ptr::null_mut(),
    };
    let vrs = |f: &dyn Fn(Slot) -> bool| -> Vec<u32> {
        (0..layout.variables.len() as u32)
            .filter(|&i| f(layout.variables[i as usize].slot))
            .collect()
    };
    let commands = vrs(&|s| matches!(s, Slot::Command(_)));
    let sensors = vrs(&|s| matches!(s, Slot::Sensor(_)));
    let outputs = vrs(&|s| matches!(s, Slot::Coil(_) | Slot::AmbForce(_) | Slot::Speed));
    let contacts = vrs(&|s| matches!(s, Slot::Contact(_)));
    let step_s = layout.step_s;
    let (mut x, mut x_last) = (vec![0.0; sensors.len()], vec![0.0; sensors.len()]);
    let mut u = vec![0.0; commands.len()];
    let mut y = vec![0.0; outputs.len()];
    let mut touching = vec![0; contacts.len()];
    let mut ever_touched = false;
    unsafe {
        let fmu = fmi2::fmi2Instantiate(
            name.as_ptr(),
            1,
            guid.as_ptr(),
            res.as_ptr(),
            &callbacks,
            0,
            0,
        );
        assert!(!fmu.is_null());
        assert_eq!(
            fmi2::fmi2SetupExperiment(fmu, 0, 0.0, 0.0, 0, 0.0),
            fmi2::OK
        );
        assert_eq!(fmi2::fmi2EnterInitializationMode(fmu), fmi2::OK);
        assert_eq!(fmi2::fmi2ExitInitializationMode(fmu), fmi2::OK);
        let mut t = 0.0;
        let mut period = |k: usize| {
            assert_eq!(
                fmi2::fmi2GetReal(fmu, sensors.as_ptr(), x.len(), x.as_mut_ptr()),
                fmi2::OK
            );
            for (a, ua) in u.iter_mut().enumerate() {
                let push = if a == 0 && (k / 500) % 2 == 1 {
                    4.0
                } else {
                    0.0
                };
                let v = (x[a] - x_last[a]) / step_s;
                *ua = (-8500.0 * x[a] - 36.0 * v).clamp(-5.0, 5.0) + push;
            }
            x_last.copy_from_slice(&x);
            assert_eq!(
                fmi2::fmi2SetReal(fmu, commands.as_ptr(), u.len(), u.as_ptr()),
                fmi2::OK
            );
            assert_eq!(fmi2::fmi2DoStep(fmu, t, step_s, 0), fmi2::OK, "step {k}");
            t += step_s;
            assert_eq!(
                fmi2::fmi2GetReal(fmu, outputs.as_ptr(), y.len(), y.as_mut_ptr()),
                fmi2::OK
            );
            let n = contacts.len();
            assert_eq!(
                fmi2::fmi2GetBoolean(fmu, contacts.as_ptr(), n, touching.as_mut_ptr()),
                fmi2::OK
            );
            ever_touched |= touching.iter().any(|&b| b != 0);
        };
        for k in 0..200 {
            period(k);
        }
        counting_alloc::track_this_thread();
        let before = counting_alloc::allocations();
        for k in 200..3000 {
            period(k);
        }
        let after = counting_alloc::allocations();
        fmi2::fmi2FreeInstance(fmu);
        assert_eq!(after - before, 0, "the FMI 2.0 entry points allocated");
    }
    assert!(ever_touched, "touchdown exercised");
}
