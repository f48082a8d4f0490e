//! The FMI 3.0 C entry points of the shared library (`binaries/x86_64-linux/amb_fmu.so`).
//!
//! Written by hand from the standard's `fmi3FunctionTypes.h` (the signatures below follow it
//! one for one; `fmi3Boolean` is C's `bool`, `fmi3ValueReference` `uint32_t`, `fmi3Status`
//! an `int`): the crates on crates.io that export FMUs wrap a different model style (an ODE
//! with continuous states for model exchange) and would still leave the co-simulation state
//! machine and the plant's dispatch to be written here, which is most of this file.
//!
//! Every entry point catches panics (`catch_unwind`): a bug becomes `fmi3Error` with a logged
//! message and never unwinds into, or aborts, the importer. Errors are always logged (category
//! `logStatusError`); the FMU has nothing else to log. Functions of interfaces this FMU does
//! not provide (model exchange, scheduled execution, clocks, FMU state, derivatives) are
//! exported, as the standard asks, and refuse with a message.

// The safety contract of every entry point is the standard's: pointers and array lengths as
// fmi3FunctionTypes.h declares them, one instance called from one thread at a time.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::instance::{token, Instance, RIG_RESOURCE};

/// `fmi3Status`.
pub type Status = i32;
/// `fmi3OK`.
pub const OK: Status = 0;
/// `fmi3Error`.
pub const ERROR: Status = 3;

/// `fmi3LogMessageCallback`.
pub type LogMessage =
    Option<unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char)>;

/// What an `fmi3Instance` points to.
pub struct Fmu {
    name: String,
    environment: *mut c_void,
    log: LogMessage,
    instance: Instance,
}

impl Fmu {
    fn log_error(&self, message: &str) {
        log(self.log, self.environment, &self.name, message);
    }
}

fn log(cb: LogMessage, env: *mut c_void, name: &str, message: &str) {
    let Some(cb) = cb else { return };
    let text = CString::new(format!("{name}: {message}").replace('\0', " "))
        .unwrap_or_else(|_| c"amb_fmu: (message not printable)".into());
    // SAFETY: the importer's callback, called as fmi3FunctionTypes.h declares it, with two
    // NUL-terminated strings that live across the call.
    unsafe { cb(env, ERROR, c"logStatusError".as_ptr(), text.as_ptr()) };
}

/// Runs `f` on the instance behind `instance`, catching panics; an `Err` is logged.
fn with(instance: *mut c_void, f: impl FnOnce(&mut Instance) -> Result<(), String>) -> Status {
    if instance.is_null() {
        return ERROR;
    }
    // SAFETY: a non-null fmi3Instance is a pointer from fmi3InstantiateCoSimulation
    // (Box::into_raw) not yet freed; the importer calls one instance from one thread at a time.
    let fmu = unsafe { &mut *(instance as *mut Fmu) };
    let result = catch_unwind(AssertUnwindSafe(|| f(&mut fmu.instance)));
    match result {
        Ok(Ok(())) => OK,
        Ok(Err(message)) => {
            fmu.log_error(&message);
            ERROR
        }
        Err(_) => {
            fmu.log_error("internal error (a panic in the FMU); the instance must be reset");
            ERROR
        }
    }
}

/// A slice from a C array that may be null when empty.
///
/// # Safety
/// `ptr` points to `n` valid values, or `n == 0`.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> &'a [T] {
    if n == 0 || ptr.is_null() {
        &[]
    } else {
        unsafe { std::slice::from_raw_parts(ptr, n) }
    }
}

/// A mutable slice from a C array that may be null when empty.
///
/// # Safety
/// `ptr` points to `n` valid, writable values, or `n == 0`.
pub(crate) unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> &'a mut [T] {
    if n == 0 || ptr.is_null() {
        &mut []
    } else {
        unsafe { std::slice::from_raw_parts_mut(ptr, n) }
    }
}

pub(crate) fn string(s: *const c_char) -> String {
    if s.is_null() {
        String::new()
    } else {
        // SAFETY: FMI strings are NUL-terminated.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

/// `fmi3GetVersion`.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3SetDebugLogging`: accepted; errors are logged whatever it says.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: *mut c_void,
    _logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    with(instance, |_| Ok(()))
}

/// `fmi3InstantiateCoSimulation`: reads `resources/rig.toml` and checks the token.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const u32,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: LogMessage,
    _intermediate_update: *const c_void,
) -> *mut c_void {
    let made = catch_unwind(AssertUnwindSafe(|| {
        let name = string(instance_name);
        let fail = |m: String| {
            log(log_message, instance_environment, &name, &m);
            std::ptr::null_mut()
        };
        if event_mode_used {
            return fail("this FMU has no event mode (hasEventMode=\"false\")".into());
        }
        if resource_path.is_null() {
            return fail("no resource path: the rig is in the FMU's resources/".into());
        }
        // FMI 3.0 passes a path; a `file:` URI (FMI 2.0's form, which some importers keep)
        // is taken too.
        let mut dir = string(resource_path);
        if dir.starts_with("file:") {
            dir = match crate::fmi2::uri_path(&dir) {
                Ok(d) => d,
                Err(m) => return fail(m),
            };
        }
        let path = std::path::Path::new(&dir).join(RIG_RESOURCE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) => return fail(format!("{}: {e}", path.display())),
        };
        let given = string(instantiation_token);
        if given != token(&text) {
            return fail(format!(
                "instantiation token {given} does not match this FMU's {}",
                token(&text)
            ));
        }
        match Instance::new(&text) {
            Ok(instance) => Box::into_raw(Box::new(Fmu {
                name,
                environment: instance_environment,
                log: log_message,
                instance,
            })) as *mut c_void,
            Err(m) => fail(m),
        }
    }));
    made.unwrap_or(std::ptr::null_mut())
}

/// `fmi3FreeInstance`.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: *mut c_void) {
    if instance.is_null() {
        return;
    }
    // SAFETY: the pointer came from Box::into_raw in fmi3InstantiateCoSimulation and the
    // importer frees it once. A panic in a destructor is caught and the memory leaked.
    let _ = catch_unwind(AssertUnwindSafe(|| unsafe {
        drop(Box::from_raw(instance as *mut Fmu));
    }));
}

/// `fmi3EnterInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    with(instance, |i| i.enter_initialization_mode(start_time))
}

/// `fmi3ExitInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: *mut c_void) -> Status {
    with(instance, |i| i.exit_initialization_mode())
}

/// `fmi3Terminate`.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: *mut c_void) -> Status {
    with(instance, |i| i.terminate())
}

/// `fmi3Reset`.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: *mut c_void) -> Status {
    with(instance, |i| {
        i.reset();
        Ok(())
    })
}

/// `fmi3DoStep`. Allocation-free unless it fails.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: *mut c_void,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    with(instance, |i| {
        let r = i.do_step(current_communication_point, communication_step_size);
        // SAFETY: the out-arguments are valid pointers or null (then left alone).
        unsafe {
            for p in [event_handling_needed, terminate_simulation, early_return] {
                if !p.is_null() {
                    *p = false;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = i.plant().map_or(0.0, |p| p.time_s());
            }
        }
        r
    })
}

/// `fmi3GetFloat64`. Allocation-free unless it fails.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut f64,
    n_values: usize,
) -> Status {
    with(instance, |i| {
        // SAFETY: arrays of the lengths FMI says.
        let (vr, out) = unsafe {
            (
                slice(value_references, n_value_references),
                slice_mut(values, n_values),
            )
        };
        i.get_f64(vr, out)
    })
}

/// `fmi3SetFloat64`. Allocation-free unless it fails.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *const f64,
    n_values: usize,
) -> Status {
    with(instance, |i| {
        // SAFETY: arrays of the lengths FMI says.
        let (vr, v) = unsafe {
            (
                slice(value_references, n_value_references),
                slice(values, n_values),
            )
        };
        i.set_f64(vr, v)
    })
}

/// `fmi3GetUInt64`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetUInt64(
    instance: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut u64,
    n_values: usize,
) -> Status {
    with(instance, |i| {
        // SAFETY: arrays of the lengths FMI says.
        let (vr, out) = unsafe {
            (
                slice(value_references, n_value_references),
                slice_mut(values, n_values),
            )
        };
        i.get_u64(vr, out)
    })
}

/// `fmi3SetUInt64`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetUInt64(
    instance: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *const u64,
    n_values: usize,
) -> Status {
    with(instance, |i| {
        // SAFETY: arrays of the lengths FMI says.
        let (vr, v) = unsafe {
            (
                slice(value_references, n_value_references),
                slice(values, n_values),
            )
        };
        i.set_u64(vr, v)
    })
}

/// `fmi3GetBoolean`. Allocation-free unless it fails.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetBoolean(
    instance: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut bool,
    n_values: usize,
) -> Status {
    with(instance, |i| {
        // SAFETY: arrays of the lengths FMI says.
        let (vr, out) = unsafe {
            (
                slice(value_references, n_value_references),
                slice_mut(values, n_values),
            )
        };
        i.get_bool(vr, out)
    })
}

/// `fmi3SetBoolean`. Allocation-free unless it fails.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBoolean(
    instance: *mut c_void,
    value_references: *const u32,
    n_value_references: usize,
    values: *const bool,
    n_values: usize,
) -> Status {
    with(instance, |i| {
        // SAFETY: arrays of the lengths FMI says.
        let (vr, v) = unsafe {
            (
                slice(value_references, n_value_references),
                slice(values, n_values),
            )
        };
        i.set_bool(vr, v)
    })
}

/// Get/Set of a type this FMU has no variable of: fine for no references, else refused.
macro_rules! no_variables_of_type {
    ($($name:ident($($arg:ident: $ty:ty),*) $what:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: this FMU has no ", $what, " variables.")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: *mut c_void,
            _value_references: *const u32,
            n_value_references: usize,
            $($arg: $ty),*
        ) -> Status {
            $(let _ = $arg;)*
            with(instance, |_| {
                if n_value_references == 0 {
                    Ok(())
                } else {
                    Err(format!("this FMU has no {} variables", $what))
                }
            })
        }
    )*};
}

no_variables_of_type! {
    fmi3GetFloat32(v: *mut f32, n: usize) "Float32";
    fmi3GetInt8(v: *mut i8, n: usize) "Int8";
    fmi3GetUInt8(v: *mut u8, n: usize) "UInt8";
    fmi3GetInt16(v: *mut i16, n: usize) "Int16";
    fmi3GetUInt16(v: *mut u16, n: usize) "UInt16";
    fmi3GetInt32(v: *mut i32, n: usize) "Int32";
    fmi3GetUInt32(v: *mut u32, n: usize) "UInt32";
    fmi3GetInt64(v: *mut i64, n: usize) "Int64";
    fmi3GetString(v: *mut *const c_char, n: usize) "String";
    fmi3GetBinary(sizes: *mut usize, v: *mut *const u8, n: usize) "Binary";
    fmi3GetClock(v: *mut bool) "Clock";
    fmi3SetFloat32(v: *const f32, n: usize) "Float32";
    fmi3SetInt8(v: *const i8, n: usize) "Int8";
    fmi3SetUInt8(v: *const u8, n: usize) "UInt8";
    fmi3SetInt16(v: *const i16, n: usize) "Int16";
    fmi3SetUInt16(v: *const u16, n: usize) "UInt16";
    fmi3SetInt32(v: *const i32, n: usize) "Int32";
    fmi3SetUInt32(v: *const u32, n: usize) "UInt32";
    fmi3SetInt64(v: *const i64, n: usize) "Int64";
    fmi3SetString(v: *const *const c_char, n: usize) "String";
    fmi3SetBinary(sizes: *const usize, v: *const *const u8, n: usize) "Binary";
    fmi3SetClock(v: *const bool) "Clock";
    fmi3GetIntervalDecimal(intervals: *mut f64, qualifiers: *mut i32) "Clock";
    fmi3GetIntervalFraction(counters: *mut u64, resolutions: *mut u64, qualifiers: *mut i32) "Clock";
    fmi3GetShiftDecimal(shifts: *mut f64) "Clock";
    fmi3GetShiftFraction(counters: *mut u64, resolutions: *mut u64) "Clock";
    fmi3SetIntervalDecimal(intervals: *const f64) "Clock";
    fmi3SetIntervalFraction(counters: *const u64, resolutions: *const u64) "Clock";
    fmi3SetShiftDecimal(shifts: *const f64) "Clock";
    fmi3SetShiftFraction(counters: *const u64, resolutions: *const u64) "Clock";
}

/// Functions of capabilities the model description does not claim: refused with a message.
macro_rules! not_provided {
    ($($name:ident($($arg:ident: $ty:ty),*) $what:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not provided (", $what, ").")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            with(instance, |_| Err(format!("{} is not provided: {}", stringify!($name), $what)))
        }
    )*};
}

not_provided! {
    fmi3EnterEventMode() "no event mode";
    fmi3EnterConfigurationMode() "no structural parameters";
    fmi3ExitConfigurationMode() "no structural parameters";
    fmi3EvaluateDiscreteStates() "no event mode";
    fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c: *mut bool, d: *mut bool, e: *mut bool, t: *mut f64) "no event mode";
    fmi3EnterStepMode() "no event mode (step mode follows initialization)";
    fmi3GetOutputDerivatives(vr: *const u32, nvr: usize, orders: *const i32, v: *mut f64, n: usize) "maxOutputDerivativeOrder is 0";
    fmi3ActivateModelPartition(clock: u32, t: f64) "no scheduled execution";
    fmi3GetNumberOfVariableDependencies(vr: u32, n: *mut usize) "dependencies are in modelDescription.xml";
    fmi3GetVariableDependencies(vr: u32, e: *mut usize, i: *mut u32, ei: *mut usize, k: *mut i32, n: usize) "dependencies are in modelDescription.xml";
    fmi3GetFMUState(s: *mut *mut c_void) "canGetAndSetFMUState is false";
    fmi3SetFMUState(s: *mut c_void) "canGetAndSetFMUState is false";
    fmi3FreeFMUState(s: *mut *mut c_void) "canGetAndSetFMUState is false";
    fmi3SerializedFMUStateSize(s: *mut c_void, n: *mut usize) "canSerializeFMUState is false";
    fmi3SerializeFMUState(s: *mut c_void, b: *mut u8, n: usize) "canSerializeFMUState is false";
    fmi3DeserializeFMUState(b: *const u8, n: usize, s: *mut *mut c_void) "canSerializeFMUState is false";
    fmi3GetDirectionalDerivative(u: *const u32, nu: usize, k: *const u32, nk: usize, s: *const f64, ns: usize, o: *mut f64, no: usize) "providesDirectionalDerivatives is false";
    fmi3GetAdjointDerivative(u: *const u32, nu: usize, k: *const u32, nk: usize, s: *const f64, ns: usize, o: *mut f64, no: usize) "providesAdjointDerivatives is false";
    fmi3EnterContinuousTimeMode() "co-simulation only";
    fmi3CompletedIntegratorStep(no_set: bool, event: *mut bool, terminate: *mut bool) "co-simulation only";
    fmi3SetTime(t: f64) "co-simulation only";
    fmi3SetContinuousStates(x: *const f64, n: usize) "co-simulation only";
    fmi3GetContinuousStateDerivatives(x: *mut f64, n: usize) "co-simulation only";
    fmi3GetEventIndicators(x: *mut f64, n: usize) "co-simulation only";
    fmi3GetContinuousStates(x: *mut f64, n: usize) "co-simulation only";
    fmi3GetNominalsOfContinuousStates(x: *mut f64, n: usize) "co-simulation only";
    fmi3GetNumberOfEventIndicators(n: *mut usize) "co-simulation only";
    fmi3GetNumberOfContinuousStates(n: *mut usize) "co-simulation only";
}

/// `fmi3InstantiateModelExchange`: this FMU is co-simulation only.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: LogMessage,
) -> *mut c_void {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        log(
            log_message,
            instance_environment,
            &string(instance_name),
            "model exchange is not provided: this FMU is co-simulation only",
        )
    }));
    std::ptr::null_mut()
}

/// `fmi3InstantiateScheduledExecution`: this FMU is co-simulation only.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: LogMessage,
    _clock_update: *const c_void,
    _lock_preemption: *const c_void,
    _unlock_preemption: *const c_void,
) -> *mut c_void {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        log(
            log_message,
            instance_environment,
            &string(instance_name),
            "scheduled execution is not provided: this FMU is co-simulation only",
        )
    }));
    std::ptr::null_mut()
}
