//! The bodies of the exported FMI 2.0 functions (common, Co-Simulation and
//! Model Exchange), generic over the model, and
//! [`export_fmi2!`](crate::export_fmi2), which exports them as the `fmi2*` C
//! symbols for one model type (one call in the model's crate): the 34
//! functions of Co-Simulation, or with `model_exchange` the 44 of both
//! interfaces.
//!
//! Each function: guards against unwinding, checks the component pointer
//! against the live-instance set (NULL, freed, foreign → fmi2Error, nothing
//! logged: there is no logger to trust), turns C arrays into slices (NULL
//! with n > 0 → fmi2Error, logged), and calls the generic [`Instance`],
//! which checks the state and the arguments. Nothing here allocates on the
//! paths of Get/Set/DoStep.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::instance::{call_logger, opt_str, Fail, Instance, Sink, CAT_ALL, CAT_ERROR, CAT_WARNING};
use crate::model::{CoSimulation, Model, ModelExchange};
use crate::registry;
use crate::state::{mask, Interface, Mask};
use crate::types::*;
use crate::start_values as sv_file;
use crate::uri;

use fmi2Status::{fmi2Error, fmi2OK};

/// The instance behind `c`, if `c` is a live instance of `M`.
unsafe fn instance<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    registry::live_mut::<Instance<M>>(c).filter(|i| i.is_valid())
}

/// Outer guard of every exported function returning fmi2Status.
fn guard(f: impl FnOnce() -> fmi2Status) -> fmi2Status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(fmi2Error)
}

/// Run `f` on the live instance behind `c`, or return fmi2Error.
#[inline]
unsafe fn with<M: Model>(c: fmi2Component, f: impl FnOnce(&mut Instance<M>) -> fmi2Status) -> fmi2Status {
    guard(|| match instance::<M>(c) {
        Some(i) => f(i),
        None => fmi2Error,
    })
}

/// Reject a call for a bad pointer argument, after the state check (so an
/// illegal call sequence is still reported as such).
fn reject<M: Model>(i: &mut Instance<M>, func: &str, allowed: Mask, msg: &str) -> fmi2Status {
    i.api(func, allowed, |_| Err(Fail(msg.to_string())))
}

/// `n` elements at `p`; `None` if `p` is NULL and `n > 0` (also the FMI 3.0
/// layer's).
///
/// # Safety
/// `p` NULL or valid for `n` reads.
pub unsafe fn slice<'a, X>(p: *const X, n: usize) -> Option<&'a [X]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts(p, n))
    }
}

/// [`slice`] for writing.
///
/// # Safety
/// `p` NULL or valid for `n` writes.
pub unsafe fn slice_mut<'a, X>(p: *mut X, n: usize) -> Option<&'a mut [X]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts_mut(p, n))
    }
}

// ---- inquire version numbers and platform ---------------------------------

pub fn get_types_platform() -> *const c_char {
    fmi2TypesPlatform.as_ptr()
}

pub fn get_version() -> *const c_char {
    fmi2Version.as_ptr()
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    with::<M>(c, |i| {
        let Some(cats) = slice(categories, n) else {
            return reject(i, "fmi2SetDebugLogging", mask::SET_DEBUG_LOGGING, "categories[] is NULL");
        };
        if cats.iter().any(|p| p.is_null()) {
            return reject(i, "fmi2SetDebugLogging", mask::SET_DEBUG_LOGGING, "a category is NULL");
        }
        let names: Vec<String> = cats.iter().map(|&p| CStr::from_ptr(p).to_string_lossy().into_owned()).collect();
        let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
        i.set_debug_logging(logging_on != fmi2False, &names)
    })
}

// ---- creation and destruction of instances ---------------------------------

/// fmi2Instantiate. `model_exchange`: the binary exports the Model Exchange
/// functions too (the `model_exchange` form of [`export_fmi2!`]); otherwise
/// fmuType fmi2ModelExchange is refused.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: CoSimulation>(
    instance_name: fmi2String,
    fmu_type: c_int,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
    model_exchange: bool,
) -> fmi2Component {
    catch_unwind(AssertUnwindSafe(|| {
        instantiate_inner::<M>(instance_name, fmu_type, guid, resource_location, functions, logging_on, model_exchange)
    }))
    .unwrap_or(std::ptr::null_mut())
}

unsafe fn instantiate_inner<M: CoSimulation>(
    instance_name: fmi2String,
    fmu_type: c_int,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    logging_on: fmi2Boolean,
    model_exchange: bool,
) -> fmi2Component {
    // Without callbacks or a logger nothing can be reported.
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    let functions = &*functions;
    let Some(logger) = functions.logger else {
        return std::ptr::null_mut();
    };
    let env = functions.componentEnvironment;
    let name_c: &CStr = if instance_name.is_null() { c"?" } else { CStr::from_ptr(instance_name) };
    let refuse = |msg: &str| {
        call_logger(logger, env, name_c, fmi2Error, CAT_ERROR, &format!("fmi2Instantiate: {msg}"));
        std::ptr::null_mut()
    };
    if instance_name.is_null() {
        return refuse("instanceName is NULL");
    }
    let interface = match fmi2Type::from_raw(fmu_type) {
        Some(fmi2Type::fmi2CoSimulation) => Interface::CoSimulation,
        Some(fmi2Type::fmi2ModelExchange) if model_exchange => Interface::ModelExchange,
        Some(fmi2Type::fmi2ModelExchange) => {
            return refuse("this FMU implements Co-Simulation only, fmuType fmi2ModelExchange is not supported")
        }
        None => return refuse(&format!("unknown fmuType {fmu_type}")),
    };
    let Some(guid) = opt_str(guid) else {
        return refuse("fmuGUID is NULL or not UTF-8");
    };
    // The resources folder first: a calibrated FMU keeps its start values
    // there, and they decide which GUID is right (crate::start_values).
    let (resource_dir, resource_warning) = match opt_str(resource_location) {
        None if resource_location.is_null() => (None, Some("fmuResourceLocation is NULL".to_string())),
        None => (None, Some("fmuResourceLocation is not UTF-8".to_string())),
        Some(loc) => match uri::resource_path(loc) {
            Ok(p) => (Some(p), None),
            Err(e) => (None, Some(e.to_string())),
        },
    };
    let start_values = match resource_dir.as_deref().map(sv_file::load::<M>) {
        Some(Err(e)) => return refuse(&format!("resources/{}: {e}", sv_file::FILE_NAME)),
        Some(Ok(sv)) => sv,
        None => None,
    };
    match &start_values {
        Some(sv) if guid != sv.guid => {
            return refuse(&format!(
                "fmuGUID {guid:?} does not match the GUID {:?} of the calibrated modelDescription.xml that \
                 resources/{} belongs to (modelDescription.xml and resources out of step?)",
                sv.guid,
                sv_file::FILE_NAME
            ))
        }
        None if guid != M::GUID => {
            return refuse(&format!(
                "fmuGUID {guid:?} does not match the GUID {:?} this binary was built with \
                 (modelDescription.xml and binary out of step?{})",
                M::GUID,
                if resource_dir.is_none() {
                    " A calibrated FMU also needs fmuResourceLocation, to read its start values."
                } else {
                    ""
                }
            ))
        }
        _ => {}
    }
    let mut inst = Instance::<M>::with_interface(
        &name_c.to_string_lossy(),
        Sink::Callback { logger, env },
        logging_on != fmi2False,
        interface,
    );
    if let Some(w) = resource_warning {
        inst.log(fmi2Status::fmi2Warning, CAT_WARNING, &format!("fmi2Instantiate: {w}"));
    }
    inst.resource_dir = resource_dir;
    if let Some(sv) = start_values {
        let n = sv.values.len();
        if let Err(e) = inst.use_start_values(sv.values) {
            return refuse(&format!("resources/{}: {e}", sv_file::FILE_NAME));
        }
        inst.log(
            fmi2Status::fmi2OK,
            "logEvents",
            &format!("fmi2Instantiate: {n} start value(s) from resources/{} (calibrated FMU {guid})", sv_file::FILE_NAME),
        );
    }
    let p = Box::into_raw(Box::new(inst));
    registry::insert(p as *const Instance<M>);
    p as fmi2Component
}

pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if let Some(i) = instance::<M>(c) {
            if i.log_enabled(CAT_ALL) {
                let msg = format!("fmi2FreeInstance (instance state {})", i.state);
                i.log(fmi2OK, CAT_ALL, &msg);
            }
            if registry::remove(c as *const Instance<M>) {
                i.invalidate();
                drop(Box::from_raw(c as *mut Instance<M>));
            }
        }
    }));
}

// ---- enter and exit initialization mode, terminate and reset ---------------

pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    with::<M>(c, |i| {
        i.setup_experiment(
            (tolerance_defined != fmi2False).then_some(tolerance),
            start_time,
            (stop_time_defined != fmi2False).then_some(stop_time),
        )
    })
}

pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.enter_initialization_mode())
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.exit_initialization_mode())
}

/// fmi2ExitInitializationMode of a model with both interfaces.
pub unsafe fn exit_initialization_mode_me<M: ModelExchange>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.exit_initialization_mode_me())
}

pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.terminate())
}

pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.reset())
}

// ---- getting and setting variable values ------------------------------------

macro_rules! getter {
    ($name:ident, $ty:ty, $method:ident, $cname:literal) => {
        pub unsafe fn $name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $ty,
        ) -> fmi2Status {
            with::<M>(c, |i| {
                let (Some(vrs), Some(out)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
                    return reject(i, $cname, mask::GET, "vr[] or value[] is NULL with nvr > 0");
                };
                i.$method(vrs, out)
            })
        }
    };
}

getter!(get_real, fmi2Real, get_real, "fmi2GetReal");
getter!(get_integer, fmi2Integer, get_integer, "fmi2GetInteger");
getter!(get_boolean, fmi2Boolean, get_boolean, "fmi2GetBoolean");
getter!(get_string, fmi2String, get_string, "fmi2GetString");

macro_rules! setter {
    ($name:ident, $ty:ty, $method:ident, $cname:literal) => {
        pub unsafe fn $name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $ty,
        ) -> fmi2Status {
            with::<M>(c, |i| {
                let (Some(vrs), Some(values)) = (slice(vr, nvr), slice(value, nvr)) else {
                    return reject(i, $cname, mask::SET, "vr[] or value[] is NULL with nvr > 0");
                };
                i.$method(vrs, values)
            })
        }
    };
}

setter!(set_real, fmi2Real, set_real, "fmi2SetReal");
setter!(set_integer, fmi2Integer, set_integer, "fmi2SetInteger");
setter!(set_boolean, fmi2Boolean, set_boolean, "fmi2SetBoolean");

pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    with::<M>(c, |i| {
        let (Some(vrs), Some(values)) = (slice(vr, nvr), slice(value, nvr)) else {
            return reject(i, "fmi2SetString", mask::SET, "vr[] or value[] is NULL with nvr > 0");
        };
        let strs: Vec<Option<&str>> = values.iter().map(|&p| opt_str(p)).collect();
        i.set_string(vrs, &strs)
    })
}

// ---- FMU state ------------------------------------------------------------------

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    with::<M>(c, |i| i.get_fmu_state(state))
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    with::<M>(c, |i| i.set_fmu_state(state))
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    with::<M>(c, |i| i.free_fmu_state(state))
}

pub unsafe fn serialized_fmu_state_size<M: Model>(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    with::<M>(c, |i| i.serialized_fmu_state_size(state, size))
}

pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    serialized: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    with::<M>(c, |i| i.serialize_fmu_state(state, serialized, size))
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    serialized: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    with::<M>(c, |i| {
        let Some(bytes) = slice(serialized as *const u8, size) else {
            return reject(i, "fmi2DeSerializeFMUstate", mask::FREE_RESET_FMUSTATE, "serializedState is NULL");
        };
        i.deserialize_fmu_state(bytes, state)
    })
}

// ---- derivatives --------------------------------------------------------------

pub unsafe fn get_directional_derivative<M: Model>(
    c: fmi2Component,
    v_unknown: *const fmi2ValueReference,
    n_unknown: usize,
    v_known: *const fmi2ValueReference,
    n_known: usize,
    dv_known: *const fmi2Real,
    dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    with::<M>(c, |i| {
        let f = "fmi2GetDirectionalDerivative";
        let m = mask::GET_DIRECTIONAL_DERIVATIVE;
        let (Some(unknowns), Some(knowns)) = (slice(v_unknown, n_unknown), slice(v_known, n_known)) else {
            return reject(i, f, m, "vUnknown_ref[] or vKnown_ref[] is NULL with a length > 0");
        };
        let (Some(seed), Some(out)) = (slice(dv_known, n_known), slice_mut(dv_unknown, n_unknown)) else {
            return reject(i, f, m, "dvKnown[] or dvUnknown[] is NULL with a length > 0");
        };
        i.get_directional_derivative(unknowns, knowns, seed, out)
    })
}

pub unsafe fn set_real_input_derivatives<M: CoSimulation>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.set_real_input_derivatives())
}

pub unsafe fn get_real_output_derivatives<M: CoSimulation>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.get_real_output_derivatives())
}

// ---- Co-Simulation: stepping and status ---------------------------------------

pub unsafe fn do_step<M: CoSimulation>(
    c: fmi2Component,
    current: fmi2Real,
    step: fmi2Real,
    no_set_fmu_state_prior: fmi2Boolean,
) -> fmi2Status {
    with::<M>(c, |i| i.do_step(current, step, no_set_fmu_state_prior != fmi2False))
}

pub unsafe fn cancel_step<M: CoSimulation>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.cancel_step())
}

macro_rules! status_getter {
    ($name:ident, $ty:ty, $method:ident, $cname:literal) => {
        pub unsafe fn $name<M: CoSimulation>(c: fmi2Component, s: c_int, value: *mut $ty) -> fmi2Status {
            with::<M>(c, |i| {
                if value.is_null() {
                    return reject(i, $cname, mask::GET_STATUS, "value is NULL");
                }
                i.$method(s, &mut *value)
            })
        }
    };
}

status_getter!(get_status, c_int, get_status, "fmi2GetStatus");
status_getter!(get_real_status, fmi2Real, get_real_status, "fmi2GetRealStatus");
status_getter!(get_integer_status, fmi2Integer, get_integer_status, "fmi2GetIntegerStatus");
status_getter!(get_boolean_status, fmi2Boolean, get_boolean_status, "fmi2GetBooleanStatus");
status_getter!(get_string_status, fmi2String, get_string_status, "fmi2GetStringStatus");

// ---- Model Exchange -------------------------------------------------------------

pub unsafe fn enter_event_mode<M: ModelExchange>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.enter_event_mode())
}

pub unsafe fn new_discrete_states<M: ModelExchange>(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
    with::<M>(c, |i| {
        if info.is_null() {
            return reject(i, "fmi2NewDiscreteStates", mask::NEW_DISCRETE_STATES, "eventInfo is NULL");
        }
        i.new_discrete_states(&mut *info)
    })
}

pub unsafe fn enter_continuous_time_mode<M: ModelExchange>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, |i| i.enter_continuous_time_mode())
}

pub unsafe fn completed_integrator_step<M: ModelExchange>(
    c: fmi2Component,
    no_set_fmu_state_prior: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate_simulation: *mut fmi2Boolean,
) -> fmi2Status {
    with::<M>(c, |i| {
        if enter_event_mode.is_null() || terminate_simulation.is_null() {
            return reject(
                i,
                "fmi2CompletedIntegratorStep",
                mask::COMPLETED_INTEGRATOR_STEP,
                "enterEventMode or terminateSimulation is NULL",
            );
        }
        i.completed_integrator_step(no_set_fmu_state_prior != fmi2False, &mut *enter_event_mode, &mut *terminate_simulation)
    })
}

pub unsafe fn set_time<M: ModelExchange>(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    with::<M>(c, |i| i.set_time(time))
}

pub unsafe fn set_continuous_states<M: ModelExchange>(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status {
    with::<M>(c, |i| {
        let Some(x) = slice(x, nx) else {
            return reject(i, "fmi2SetContinuousStates", mask::SET_CONTINUOUS_STATES, "x[] is NULL with nx > 0");
        };
        i.set_continuous_states(x)
    })
}

macro_rules! me_getter {
    ($name:ident, $method:ident, $mask:expr, $cname:literal, $arg:literal) => {
        pub unsafe fn $name<M: ModelExchange>(c: fmi2Component, out: *mut fmi2Real, n: usize) -> fmi2Status {
            with::<M>(c, |i| {
                let Some(out) = slice_mut(out, n) else {
                    return reject(i, $cname, $mask, concat!($arg, "[] is NULL with a length > 0"));
                };
                i.$method(out)
            })
        }
    };
}

me_getter!(get_derivatives, get_derivatives, mask::GET_DERIVATIVES, "fmi2GetDerivatives", "derivatives");
me_getter!(get_event_indicators, get_event_indicators, mask::GET_EVENT_INDICATORS, "fmi2GetEventIndicators", "eventIndicators");
me_getter!(get_continuous_states, get_continuous_states, mask::GET_CONTINUOUS_STATES, "fmi2GetContinuousStates", "x");
me_getter!(
    get_nominals_of_continuous_states,
    get_nominals_of_continuous_states,
    mask::GET_NOMINALS_OF_CONTINUOUS_STATES,
    "fmi2GetNominalsOfContinuousStates",
    "x_nominal"
);

/// Exports the 34 functions of the FMI 2.0 API (common + Co-Simulation) as
/// `#[no_mangle] extern "C"` symbols for the model type `$M` (a
/// [`CoSimulation`]). Call it once, at the root of the model's cdylib crate:
///
/// ```ignore
/// fmi2::export_fmi2!(crate::model::TrackedVehicle);
/// ```
///
/// With `model_exchange` (`$M` also a [`ModelExchange`], its `INFO`
/// declaring Model Exchange) it exports the 10 Model Exchange functions too,
/// and fmi2Instantiate accepts both fmuTypes:
///
/// ```ignore
/// fmi2::export_fmi2!(crate::model::TrackedVehicle, model_exchange);
/// ```
#[macro_export]
macro_rules! export_fmi2 {
    ($M:ty) => {
        $crate::export_fmi2!(@all $M, cs);
    };
    ($M:ty, model_exchange) => {
        const _: () = assert!(
            <$M as $crate::Model>::INFO.model_exchange.is_some(),
            "export_fmi2!(.., model_exchange): the model's INFO declares no Model Exchange"
        );
        $crate::export_fmi2!(@all $M, me);
    };
    (@flag cs) => { false };
    (@flag me) => { true };
    (@exit $M:ty, cs, $c:expr) => { $crate::ffi::exit_initialization_mode::<$M>($c) };
    (@exit $M:ty, me, $c:expr) => { $crate::ffi::exit_initialization_mode_me::<$M>($c) };
    (@me_functions $M:ty, cs) => {};
    (@me_functions $M:ty, me) => {
        #[no_mangle]
        pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
            ffi::enter_event_mode::<$M>(c)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2NewDiscreteStates(c: fmi2Component, eventInfo: *mut fmi2EventInfo) -> fmi2Status {
            ffi::new_discrete_states::<$M>(c, eventInfo)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
            ffi::enter_continuous_time_mode::<$M>(c)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
            c: fmi2Component,
            noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
            enterEventMode: *mut fmi2Boolean,
            terminateSimulation: *mut fmi2Boolean,
        ) -> fmi2Status {
            ffi::completed_integrator_step::<$M>(c, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
            ffi::set_time::<$M>(c, time)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2SetContinuousStates(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status {
            ffi::set_continuous_states::<$M>(c, x, nx)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetDerivatives(c: fmi2Component, derivatives: *mut fmi2Real, nx: usize) -> fmi2Status {
            ffi::get_derivatives::<$M>(c, derivatives, nx)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetEventIndicators(
            c: fmi2Component,
            eventIndicators: *mut fmi2Real,
            ni: usize,
        ) -> fmi2Status {
            ffi::get_event_indicators::<$M>(c, eventIndicators, ni)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetContinuousStates(c: fmi2Component, x: *mut fmi2Real, nx: usize) -> fmi2Status {
            ffi::get_continuous_states::<$M>(c, x, nx)
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
            c: fmi2Component,
            x_nominal: *mut fmi2Real,
            nx: usize,
        ) -> fmi2Status {
            ffi::get_nominals_of_continuous_states::<$M>(c, x_nominal, nx)
        }
    };
    (@all $M:ty, $kind:ident) => {
        /// The exported FMI 2.0 functions of this FMU (generated by `fmi2::export_fmi2!`).
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        pub mod fmi2_exports {
            use super::*;
            use std::ffi::{c_char, c_int};
            use $crate::ffi;
            use $crate::types::*;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                ffi::get_types_platform()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                ffi::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                loggingOn: fmi2Boolean,
                nCategories: usize,
                categories: *const fmi2String,
            ) -> fmi2Status {
                ffi::set_debug_logging::<$M>(c, loggingOn, nCategories, categories)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                instanceName: fmi2String,
                fmuType: c_int,
                fmuGUID: fmi2String,
                fmuResourceLocation: fmi2String,
                functions: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                loggingOn: fmi2Boolean,
            ) -> fmi2Component {
                ffi::instantiate::<$M>(
                    instanceName,
                    fmuType,
                    fmuGUID,
                    fmuResourceLocation,
                    functions,
                    visible,
                    loggingOn,
                    $crate::export_fmi2!(@flag $kind),
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                ffi::free_instance::<$M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                toleranceDefined: fmi2Boolean,
                tolerance: fmi2Real,
                startTime: fmi2Real,
                stopTimeDefined: fmi2Boolean,
                stopTime: fmi2Real,
            ) -> fmi2Status {
                ffi::setup_experiment::<$M>(c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                ffi::enter_initialization_mode::<$M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                $crate::export_fmi2!(@exit $M, $kind, c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                ffi::terminate::<$M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                ffi::reset::<$M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2Real,
            ) -> fmi2Status {
                ffi::get_real::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2Integer,
            ) -> fmi2Status {
                ffi::get_integer::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                ffi::get_boolean::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *mut fmi2String,
            ) -> fmi2Status {
                ffi::get_string::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2Real,
            ) -> fmi2Status {
                ffi::set_real::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2Integer,
            ) -> fmi2Status {
                ffi::set_integer::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2Boolean,
            ) -> fmi2Status {
                ffi::set_boolean::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: *const fmi2String,
            ) -> fmi2Status {
                ffi::set_string::<$M>(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
                ffi::get_fmu_state::<$M>(c, FMUstate)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
                ffi::set_fmu_state::<$M>(c, FMUstate)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
                ffi::free_fmu_state::<$M>(c, FMUstate)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                FMUstate: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                ffi::serialized_fmu_state_size::<$M>(c, FMUstate, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                FMUstate: fmi2FMUstate,
                serializedState: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                ffi::serialize_fmu_state::<$M>(c, FMUstate, serializedState, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                serializedState: *const fmi2Byte,
                size: usize,
                FMUstate: *mut fmi2FMUstate,
            ) -> fmi2Status {
                ffi::deserialize_fmu_state::<$M>(c, serializedState, size, FMUstate)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                vUnknown_ref: *const fmi2ValueReference,
                nUnknown: usize,
                vKnown_ref: *const fmi2ValueReference,
                nKnown: usize,
                dvKnown: *const fmi2Real,
                dvUnknown: *mut fmi2Real,
            ) -> fmi2Status {
                ffi::get_directional_derivative::<$M>(c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _nvr: usize,
                _order: *const fmi2Integer,
                _value: *const fmi2Real,
            ) -> fmi2Status {
                ffi::set_real_input_derivatives::<$M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _nvr: usize,
                _order: *const fmi2Integer,
                _value: *mut fmi2Real,
            ) -> fmi2Status {
                ffi::get_real_output_derivatives::<$M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                currentCommunicationPoint: fmi2Real,
                communicationStepSize: fmi2Real,
                noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
            ) -> fmi2Status {
                ffi::do_step::<$M>(c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                ffi::cancel_step::<$M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, s: c_int, value: *mut fmi2Status) -> fmi2Status {
                ffi::get_status::<$M>(c, s, value as *mut c_int)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, s: c_int, value: *mut fmi2Real) -> fmi2Status {
                ffi::get_real_status::<$M>(c, s, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                s: c_int,
                value: *mut fmi2Integer,
            ) -> fmi2Status {
                ffi::get_integer_status::<$M>(c, s, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                s: c_int,
                value: *mut fmi2Boolean,
            ) -> fmi2Status {
                ffi::get_boolean_status::<$M>(c, s, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                s: c_int,
                value: *mut fmi2String,
            ) -> fmi2Status {
                ffi::get_string_status::<$M>(c, s, value)
            }

            $crate::export_fmi2!(@me_functions $M, $kind);
        }
    };
}
