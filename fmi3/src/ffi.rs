//! The bodies of the exported FMI 3.0 functions, generic over the model, and
//! [`export_fmi3!`](crate::export_fmi3), which exports all 75 functions of
//! fmi3Functions.h as `fmi3*` C symbols for one model type.
//!
//! Each function: guards against unwinding, checks the instance pointer
//! against the live-instance set (NULL, freed, foreign → fmi3Error, nothing
//! logged: there is no callback to trust), turns C arrays into slices (NULL
//! with a length > 0 → fmi3Error, logged, after the state check), and calls
//! the generic [`Instance`], which checks the state and the arguments.
#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi2::ffi::{slice, slice_mut};
use fmi2::start_values as sv_file;
use fmi2::{registry, CoSimulation, Model, ModelExchange};

use crate::instance::{call_log, opt_str, DiscreteUpdate, Fail, Instance, InstanceKind, MeHooks, Sink, StepResult, Ty};
use crate::instance::{CAT_ALL, CAT_ERROR, CAT_EVENTS, CAT_WARNING};
use crate::resource;
use crate::state::{mask, Interface, Mask};
use crate::types::*;

use fmi3Status::{fmi3Error, fmi3OK};

/// The instance behind `c`, if `c` is a live instance of `M`.
unsafe fn instance<'a, M: Model>(c: fmi3Instance) -> Option<&'a mut Instance<M>> {
    registry::live_mut::<Instance<M>>(c).filter(|i| i.is_valid())
}

fn guard(f: impl FnOnce() -> fmi3Status) -> fmi3Status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(fmi3Error)
}

/// Run `f` on the live instance behind `c`, or return fmi3Error.
#[inline]
unsafe fn with<M: Model>(c: fmi3Instance, f: impl FnOnce(&mut Instance<M>) -> fmi3Status) -> fmi3Status {
    guard(|| match instance::<M>(c) {
        Some(i) => f(i),
        None => fmi3Error,
    })
}

/// Refuse a bad pointer argument, after the state check (so that an illegal
/// call sequence is still reported as such).
fn reject<M: Model>(i: &mut Instance<M>, func: &str, allowed: Mask, msg: &str) -> fmi3Status {
    i.api(func, allowed, |_| Err(Fail(msg.to_string())))
}

const NULL_ARRAYS: &str = "valueReferences[] or values[] is NULL with a length > 0";

// ---- version, logging -----------------------------------------------------------

pub fn get_version() -> *const c_char {
    fmi3Version.as_ptr()
}

pub unsafe fn set_debug_logging<M: Model>(c: fmi3Instance, on: fmi3Boolean, n: usize, categories: *const fmi3String) -> fmi3Status {
    with::<M>(c, |i| {
        let Some(cats) = slice(categories, n) else {
            return reject(i, "fmi3SetDebugLogging", mask::ANY, "categories[] is NULL with nCategories > 0");
        };
        if cats.iter().any(|p| p.is_null()) {
            return reject(i, "fmi3SetDebugLogging", mask::ANY, "a category is NULL");
        }
        let names: Vec<String> = cats.iter().map(|&p| CStr::from_ptr(p).to_string_lossy().into_owned()).collect();
        let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
        i.set_debug_logging(on != 0, &names)
    })
}

// ---- instantiation ----------------------------------------------------------------

/// The arguments of fmi3InstantiateModelExchange / fmi3InstantiateCoSimulation.
pub struct InstantiateArgs {
    pub interface: Interface,
    pub instance_name: fmi3String,
    pub token: fmi3String,
    pub resource_path: fmi3String,
    pub logging_on: fmi3Boolean,
    pub event_mode_used: fmi3Boolean,
    pub n_required_intermediate: usize,
    pub env: fmi3InstanceEnvironment,
    pub log: Option<fmi3LogMessageCallback>,
}

/// fmi3InstantiateModelExchange and fmi3InstantiateCoSimulation. `own_token`:
/// the instantiation token this binary was built with.
pub unsafe fn instantiate<M: CoSimulation + ModelExchange>(a: InstantiateArgs, own_token: &'static str) -> fmi3Instance {
    catch_unwind(AssertUnwindSafe(|| instantiate_inner::<M>(&a, own_token))).unwrap_or(std::ptr::null_mut())
}

unsafe fn instantiate_inner<M: CoSimulation + ModelExchange>(a: &InstantiateArgs, own_token: &'static str) -> fmi3Instance {
    let func = a.interface.instantiate_function();
    let refuse = |msg: &str| {
        if let Some(log) = a.log {
            call_log(log, a.env, fmi3Error, CAT_ERROR, &format!("{func}: {msg}"));
        }
        std::ptr::null_mut()
    };
    match opt_str(a.instance_name) {
        None if a.instance_name.is_null() => return refuse("instanceName is NULL"),
        None => return refuse("instanceName is not UTF-8"),
        Some(n) if n.trim().is_empty() => return refuse("instanceName is empty (FMI 3.0 requires a non-empty name)"),
        Some(_) => {}
    }
    let Some(token) = opt_str(a.token) else {
        return refuse("instantiationToken is NULL or not UTF-8");
    };
    if a.n_required_intermediate > 0 {
        return refuse(&format!(
            "nRequiredIntermediateVariables = {}, but no variable of this FMU has intermediateUpdate = true \
             (providesIntermediateUpdate = false)",
            a.n_required_intermediate
        ));
    }
    let (resource_dir, resource_warning) = match opt_str(a.resource_path) {
        None if a.resource_path.is_null() => (None, None),
        None => (None, Some("resourcePath is not UTF-8; resources are not used".to_string())),
        Some(p) => match resource::resource_dir(p) {
            Ok(d) => (Some(d), None),
            Err(e) => (None, Some(format!("{e}; resources are not used"))),
        },
    };
    let start_values = match resource_dir.as_deref().map(|d| sv_file::load_for::<M>(d, own_token)) {
        Some(Err(e)) => return refuse(&format!("resources/{}: {e}", sv_file::FILE_NAME)),
        Some(Ok(sv)) => sv,
        None => None,
    };
    match &start_values {
        Some(sv) if token != sv.guid => {
            return refuse(&format!(
                "instantiationToken {token:?} does not match the token {:?} of the calibrated modelDescription.xml \
                 that resources/{} belongs to (modelDescription.xml and resources out of step?)",
                sv.guid,
                sv_file::FILE_NAME
            ))
        }
        None if token != own_token => {
            return refuse(&format!(
                "instantiationToken {token:?} does not match the token {own_token:?} this binary was built with \
                 (modelDescription.xml and binary out of step?{})",
                if resource_dir.is_none() {
                    " A calibrated FMU also needs resourcePath, to read its start values."
                } else {
                    ""
                }
            ))
        }
        _ => {}
    }
    let sink = match a.log {
        Some(log) => Sink::Callback { log, env: a.env },
        None => Sink::Nowhere,
    };
    let kind = InstanceKind { interface: a.interface, event_mode_used: a.event_mode_used != 0 };
    let mut inst = Instance::<M>::new(sink, a.logging_on != 0, kind, own_token, Some(MeHooks::of()));
    if let Some(w) = resource_warning {
        inst.log(fmi3Status::fmi3Warning, CAT_WARNING, &format!("{func}: {w}"));
    }
    inst.resource_dir = resource_dir;
    if let Some(sv) = start_values {
        let n = sv.values.len();
        if let Err(e) = inst.use_start_values(sv.values) {
            return refuse(&format!("resources/{}: {e}", sv_file::FILE_NAME));
        }
        inst.log(
            fmi3OK,
            CAT_EVENTS,
            &format!("{func}: {n} start value(s) from resources/{} (calibrated FMU {token})", sv_file::FILE_NAME),
        );
    }
    let p = Box::into_raw(Box::new(inst));
    registry::insert(p as *const Instance<M>);
    p as fmi3Instance
}

/// fmi3InstantiateScheduledExecution: not provided (the modelDescription
/// has no `<ScheduledExecution>`).
pub unsafe fn instantiate_scheduled_execution(env: fmi3InstanceEnvironment, log: Option<fmi3LogMessageCallback>) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if let Some(log) = log {
            call_log(
                log,
                env,
                fmi3Error,
                CAT_ERROR,
                "fmi3InstantiateScheduledExecution: this FMU does not implement Scheduled Execution \
                 (its modelDescription.xml has Model Exchange and Co-Simulation only)",
            );
        }
    }));
    std::ptr::null_mut()
}

pub unsafe fn free_instance<M: Model>(c: fmi3Instance) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if let Some(i) = instance::<M>(c) {
            if i.log_enabled(CAT_ALL) {
                let msg = format!("fmi3FreeInstance (instance state {})", i.state);
                i.log(fmi3OK, CAT_ALL, &msg);
            }
            if registry::remove(c as *const Instance<M>) {
                i.invalidate();
                drop(Box::from_raw(c as *mut Instance<M>));
            }
        }
    }));
}

// ---- initialization, termination, reset ------------------------------------------

pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    tolerance_defined: fmi3Boolean,
    tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: fmi3Boolean,
    stop_time: fmi3Float64,
) -> fmi3Status {
    with::<M>(c, |i| {
        i.enter_initialization_mode(
            (tolerance_defined != 0).then_some(tolerance),
            start_time,
            (stop_time_defined != 0).then_some(stop_time),
        )
    })
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    with::<M>(c, |i| i.exit_initialization_mode())
}

pub unsafe fn enter_event_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    with::<M>(c, |i| i.enter_event_mode())
}

pub unsafe fn terminate<M: Model>(c: fmi3Instance) -> fmi3Status {
    with::<M>(c, |i| i.terminate())
}

pub unsafe fn reset<M: Model>(c: fmi3Instance) -> fmi3Status {
    with::<M>(c, |i| i.reset())
}

// ---- getting and setting values ----------------------------------------------------

macro_rules! getter {
    ($name:ident, $ty:ty, $method:ident, $cname:literal) => {
        pub unsafe fn $name<M: Model>(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *mut $ty,
            n_values: usize,
        ) -> fmi3Status {
            with::<M>(c, |i| {
                let (Some(vrs), Some(out)) = (slice(vr, nvr), slice_mut(values, n_values)) else {
                    return reject(i, $cname, mask::GET, NULL_ARRAYS);
                };
                i.$method(vrs, out)
            })
        }
    };
}

getter!(get_float64, fmi3Float64, get_float64, "fmi3GetFloat64");
getter!(get_int32, fmi3Int32, get_int32, "fmi3GetInt32");
getter!(get_int64, fmi3Int64, get_int64, "fmi3GetInt64");
getter!(get_boolean, fmi3Boolean, get_boolean, "fmi3GetBoolean");
getter!(get_string, fmi3String, get_string, "fmi3GetString");

macro_rules! setter {
    ($name:ident, $ty:ty, $method:ident, $cname:literal, $mask:expr) => {
        pub unsafe fn $name<M: Model>(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *const $ty,
            n_values: usize,
        ) -> fmi3Status {
            with::<M>(c, |i| {
                let (Some(vrs), Some(vals)) = (slice(vr, nvr), slice(values, n_values)) else {
                    return reject(i, $cname, $mask, NULL_ARRAYS);
                };
                i.$method(vrs, vals)
            })
        }
    };
}

setter!(set_float64, fmi3Float64, set_float64, "fmi3SetFloat64", mask::SET_FLOAT);
setter!(set_int32, fmi3Int32, set_int32, "fmi3SetInt32", mask::SET_OTHER);
setter!(set_int64, fmi3Int64, set_int64, "fmi3SetInt64", mask::SET_OTHER);
setter!(set_boolean, fmi3Boolean, set_boolean, "fmi3SetBoolean", mask::SET_OTHER);

pub unsafe fn set_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3String,
    n_values: usize,
) -> fmi3Status {
    with::<M>(c, |i| {
        let (Some(vrs), Some(vals)) = (slice(vr, nvr), slice(values, n_values)) else {
            return reject(i, "fmi3SetString", mask::SET_OTHER, NULL_ARRAYS);
        };
        let strs: Vec<Option<&str>> = vals.iter().map(|&p| opt_str(p)).collect();
        i.set_string(vrs, &strs)
    })
}

/// A getter or setter of a type no variable of this FMU has (Float32, the
/// other integer types, Binary, Clock): its value array is never touched.
pub unsafe fn get_none<M: Model>(c: fmi3Instance, ty: Ty, vr: *const fmi3ValueReference, nvr: usize, n_values: usize) -> fmi3Status {
    with::<M>(c, |i| match slice(vr, nvr) {
        Some(vrs) => i.get_none(ty, vrs, n_values),
        None => reject(i, &format!("fmi3Get{}", ty.name()), mask::GET, "valueReferences[] is NULL with nValueReferences > 0"),
    })
}

pub unsafe fn set_none<M: Model>(c: fmi3Instance, ty: Ty, vr: *const fmi3ValueReference, nvr: usize, n_values: usize) -> fmi3Status {
    with::<M>(c, |i| match slice(vr, nvr) {
        Some(vrs) => i.set_none(ty, vrs, n_values),
        None => reject(i, &format!("fmi3Set{}", ty.name()), mask::SET_OTHER, "valueReferences[] is NULL with nValueReferences > 0"),
    })
}

/// A function this FMU does not provide (fmi3Error with `why`, after the
/// pointer and state checks).
pub unsafe fn unsupported<M: Model>(c: fmi3Instance, func: &str, allowed: Mask, why: &str) -> fmi3Status {
    with::<M>(c, |i| i.unsupported(func, allowed, why))
}

pub const NO_CLOCKS: &str = "this FMU has no clocks";
pub const NO_PER_ELEMENT_DEPENDENCIES: &str = "this FMU does not provide per-element dependencies \
    (providesPerElementDependencies = false; every variable is a scalar: the dependencies are in \
    modelDescription.xml's <ModelStructure>)";

// ---- FMU state ------------------------------------------------------------------------

pub unsafe fn get_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    with::<M>(c, |i| i.get_fmu_state(state))
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    with::<M>(c, |i| i.set_fmu_state(state))
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    with::<M>(c, |i| i.free_fmu_state(state))
}

pub unsafe fn serialized_fmu_state_size<M: Model>(c: fmi3Instance, state: fmi3FMUState, size: *mut usize) -> fmi3Status {
    with::<M>(c, |i| i.serialized_fmu_state_size(state, size))
}

pub unsafe fn serialize_fmu_state<M: Model>(c: fmi3Instance, state: fmi3FMUState, out: *mut fmi3Byte, size: usize) -> fmi3Status {
    with::<M>(c, |i| i.serialize_fmu_state(state, out, size))
}

pub unsafe fn deserialize_fmu_state<M: Model>(c: fmi3Instance, bytes: *const fmi3Byte, size: usize, state: *mut fmi3FMUState) -> fmi3Status {
    with::<M>(c, |i| {
        let Some(b) = slice(bytes, size) else {
            return reject(i, "fmi3DeserializeFMUState", mask::ANY, "serializedState is NULL");
        };
        i.deserialize_fmu_state(b, state)
    })
}

// ---- partial derivatives ----------------------------------------------------------------

pub unsafe fn partial_derivative<M: Model>(
    c: fmi3Instance,
    adjoint: bool,
    unknowns: *const fmi3ValueReference,
    n_unknowns: usize,
    knowns: *const fmi3ValueReference,
    n_knowns: usize,
    seed: *const fmi3Float64,
    n_seed: usize,
    sensitivity: *mut fmi3Float64,
    n_sensitivity: usize,
) -> fmi3Status {
    with::<M>(c, |i| {
        let (f, m) = if adjoint {
            ("fmi3GetAdjointDerivative", mask::GET_ADJOINT_DERIVATIVE)
        } else {
            ("fmi3GetDirectionalDerivative", mask::GET_DIRECTIONAL_DERIVATIVE)
        };
        let (Some(u), Some(k)) = (slice(unknowns, n_unknowns), slice(knowns, n_knowns)) else {
            return reject(i, f, m, "unknowns[] or knowns[] is NULL with a length > 0");
        };
        let (Some(s), Some(out)) = (slice(seed, n_seed), slice_mut(sensitivity, n_sensitivity)) else {
            return reject(i, f, m, "seed[] or sensitivity[] is NULL with a length > 0");
        };
        if adjoint {
            i.get_adjoint_derivative(u, k, s, out)
        } else {
            i.get_directional_derivative(u, k, s, out)
        }
    })
}

// ---- event mode ----------------------------------------------------------------------------

pub unsafe fn update_discrete_states<M: ModelExchange>(
    c: fmi3Instance,
    need_update: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    nominals_changed: *mut fmi3Boolean,
    values_changed: *mut fmi3Boolean,
    next_defined: *mut fmi3Boolean,
    next_time: *mut fmi3Float64,
) -> fmi3Status {
    with::<M>(c, |i| {
        let mut u = DiscreteUpdate::default();
        let s = i.update_discrete_states(&mut u);
        if s == fmi3OK {
            let b = |x: bool| if x { fmi3True } else { fmi3False };
            // Each output is optional here (a NULL one is skipped).
            for (p, v) in [
                (need_update, u.discrete_states_need_update),
                (terminate, u.terminate_simulation),
                (nominals_changed, u.nominals_of_continuous_states_changed),
                (values_changed, u.values_of_continuous_states_changed),
                (next_defined, u.next_event_time.is_some()),
            ] {
                if !p.is_null() {
                    *p = b(v);
                }
            }
            if !next_time.is_null() {
                *next_time = u.next_event_time.unwrap_or(0.0);
            }
        }
        s
    })
}

// ---- Model Exchange ---------------------------------------------------------------------------

pub unsafe fn enter_continuous_time_mode<M: ModelExchange>(c: fmi3Instance) -> fmi3Status {
    with::<M>(c, |i| i.enter_continuous_time_mode())
}

pub unsafe fn completed_integrator_step<M: ModelExchange>(
    c: fmi3Instance,
    _no_set_fmu_state_prior: fmi3Boolean,
    enter_event_mode: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
) -> fmi3Status {
    with::<M>(c, |i| {
        if enter_event_mode.is_null() || terminate.is_null() {
            return reject(
                i,
                "fmi3CompletedIntegratorStep",
                mask::COMPLETED_INTEGRATOR_STEP,
                "enterEventMode or terminateSimulation is NULL",
            );
        }
        i.completed_integrator_step(&mut *enter_event_mode, &mut *terminate)
    })
}

pub unsafe fn set_time<M: ModelExchange>(c: fmi3Instance, time: fmi3Float64) -> fmi3Status {
    with::<M>(c, |i| i.set_time(time))
}

pub unsafe fn set_continuous_states<M: ModelExchange>(c: fmi3Instance, x: *const fmi3Float64, n: usize) -> fmi3Status {
    with::<M>(c, |i| match slice(x, n) {
        Some(x) => i.set_continuous_states(x),
        None => reject(i, "fmi3SetContinuousStates", mask::SET_CONTINUOUS_STATES, "continuousStates[] is NULL with a length > 0"),
    })
}

macro_rules! me_getter {
    ($name:ident, $method:ident, $cname:literal, $arg:literal) => {
        pub unsafe fn $name<M: ModelExchange>(c: fmi3Instance, out: *mut fmi3Float64, n: usize) -> fmi3Status {
            with::<M>(c, |i| match slice_mut(out, n) {
                Some(out) => i.$method(out),
                None => reject(i, $cname, mask::GET_ME_VALUES, concat!($arg, "[] is NULL with a length > 0")),
            })
        }
    };
}

me_getter!(get_continuous_state_derivatives, get_continuous_state_derivatives, "fmi3GetContinuousStateDerivatives", "derivatives");
me_getter!(get_event_indicators, get_event_indicators, "fmi3GetEventIndicators", "eventIndicators");
me_getter!(get_continuous_states, get_continuous_states, "fmi3GetContinuousStates", "continuousStates");
me_getter!(get_nominals_of_continuous_states, get_nominals_of_continuous_states, "fmi3GetNominalsOfContinuousStates", "nominals");

pub unsafe fn get_number_of<M: ModelExchange>(c: fmi3Instance, func: &'static str, out: *mut usize) -> fmi3Status {
    with::<M>(c, |i| {
        if out.is_null() {
            return reject(i, func, mask::ANY, "the output argument is NULL");
        }
        i.get_number_of(func, &mut *out)
    })
}

// ---- Co-Simulation ------------------------------------------------------------------------------

pub unsafe fn enter_step_mode<M: CoSimulation>(c: fmi3Instance) -> fmi3Status {
    with::<M>(c, |i| i.enter_step_mode())
}

pub unsafe fn do_step<M: CoSimulation>(
    c: fmi3Instance,
    current: fmi3Float64,
    step: fmi3Float64,
    _no_set_fmu_state_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    with::<M>(c, |i| {
        if event_handling_needed.is_null() || terminate.is_null() || early_return.is_null() || last_successful_time.is_null() {
            return reject(
                i,
                "fmi3DoStep",
                mask::DO_STEP,
                "eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime is NULL",
            );
        }
        let mut r = StepResult::default();
        let s = i.do_step(current, step, &mut r);
        if s != fmi3Error {
            let b = |x: bool| if x { fmi3True } else { fmi3False };
            *event_handling_needed = b(r.event_handling_needed);
            *terminate = b(r.terminate_simulation);
            *early_return = b(r.early_return);
            *last_successful_time = r.last_successful_time;
        }
        s
    })
}

/// Exports the 75 functions of the FMI 3.0 API (fmi3Functions.h) as
/// `#[no_mangle] extern "C"` symbols for the model type `$M` (a
/// [`CoSimulation`] and [`ModelExchange`] model) whose FMI 3.0
/// modelDescription.xml has the instantiation token `$token` (a `&'static
/// str`, compiled in by the crate's build script, see `fmi3::xml`). Call it
/// once, at the root of the model's cdylib crate:
///
/// ```ignore
/// fmi3::export_fmi3!(tracked_vehicle::model::TrackedVehicle, crate::INSTANTIATION_TOKEN);
/// ```
///
/// The functions of what this FMU does not provide (Scheduled Execution,
/// Configuration Mode, clocks, output derivatives, ...) are exported too and
/// return fmi3Error with a message (or NULL from the instantiation).
#[macro_export]
macro_rules! export_fmi3 {
    ($M:ty, $token:expr) => {
        const _: () = assert!(
            $crate::vr::reserved_value_references_free(<$M as $crate::Model>::INFO),
            "export_fmi3!: a variable of the model uses a value reference of the FMI 3.0 layer (fmi3::vr)"
        );
        const _: () = assert!(
            <$M as $crate::Model>::INFO.model_exchange.is_some(),
            "export_fmi3!: the model's INFO declares no Model Exchange"
        );

        /// The exported FMI 3.0 functions of this FMU (generated by `fmi3::export_fmi3!`).
        #[allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
        pub mod fmi3_exports {
            use super::*;
            use std::ffi::c_char;
            use $crate::ffi;
            use $crate::instance::Ty;
            use $crate::state::mask;
            use $crate::types::*;

            type M = $M;

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                ffi::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                instance: fmi3Instance,
                loggingOn: fmi3Boolean,
                nCategories: usize,
                categories: *const fmi3String,
            ) -> fmi3Status {
                ffi::set_debug_logging::<M>(instance, loggingOn, nCategories, categories)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                instanceName: fmi3String,
                instantiationToken: fmi3String,
                resourcePath: fmi3String,
                _visible: fmi3Boolean,
                loggingOn: fmi3Boolean,
                instanceEnvironment: fmi3InstanceEnvironment,
                logMessage: Option<fmi3LogMessageCallback>,
            ) -> fmi3Instance {
                ffi::instantiate::<M>(
                    ffi::InstantiateArgs {
                        interface: $crate::Interface::ModelExchange,
                        instance_name: instanceName,
                        token: instantiationToken,
                        resource_path: resourcePath,
                        logging_on: loggingOn,
                        event_mode_used: fmi3False,
                        n_required_intermediate: 0,
                        env: instanceEnvironment,
                        log: logMessage,
                    },
                    $token,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                instanceName: fmi3String,
                instantiationToken: fmi3String,
                resourcePath: fmi3String,
                _visible: fmi3Boolean,
                loggingOn: fmi3Boolean,
                eventModeUsed: fmi3Boolean,
                _earlyReturnAllowed: fmi3Boolean,
                _requiredIntermediateVariables: *const fmi3ValueReference,
                nRequiredIntermediateVariables: usize,
                instanceEnvironment: fmi3InstanceEnvironment,
                logMessage: Option<fmi3LogMessageCallback>,
                _intermediateUpdate: Option<fmi3IntermediateUpdateCallback>,
            ) -> fmi3Instance {
                ffi::instantiate::<M>(
                    ffi::InstantiateArgs {
                        interface: $crate::Interface::CoSimulation,
                        instance_name: instanceName,
                        token: instantiationToken,
                        resource_path: resourcePath,
                        logging_on: loggingOn,
                        event_mode_used: eventModeUsed,
                        n_required_intermediate: nRequiredIntermediateVariables,
                        env: instanceEnvironment,
                        log: logMessage,
                    },
                    $token,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _instanceName: fmi3String,
                _instantiationToken: fmi3String,
                _resourcePath: fmi3String,
                _visible: fmi3Boolean,
                _loggingOn: fmi3Boolean,
                instanceEnvironment: fmi3InstanceEnvironment,
                logMessage: Option<fmi3LogMessageCallback>,
                _clockUpdate: Option<fmi3ClockUpdateCallback>,
                _lockPreemption: Option<fmi3LockPreemptionCallback>,
                _unlockPreemption: Option<fmi3UnlockPreemptionCallback>,
            ) -> fmi3Instance {
                ffi::instantiate_scheduled_execution(instanceEnvironment, logMessage)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
                ffi::free_instance::<M>(instance)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                instance: fmi3Instance,
                toleranceDefined: fmi3Boolean,
                tolerance: fmi3Float64,
                startTime: fmi3Float64,
                stopTimeDefined: fmi3Boolean,
                stopTime: fmi3Float64,
            ) -> fmi3Status {
                ffi::enter_initialization_mode::<M>(instance, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
                ffi::exit_initialization_mode::<M>(instance)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(instance: fmi3Instance) -> fmi3Status {
                ffi::enter_event_mode::<M>(instance)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
                ffi::terminate::<M>(instance)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
                ffi::reset::<M>(instance)
            }

            $crate::export_fmi3!(@get fmi3GetFloat64, fmi3Float64, get_float64);
            $crate::export_fmi3!(@get fmi3GetInt32, fmi3Int32, get_int32);
            $crate::export_fmi3!(@get fmi3GetInt64, fmi3Int64, get_int64);
            $crate::export_fmi3!(@get fmi3GetBoolean, fmi3Boolean, get_boolean);
            $crate::export_fmi3!(@get fmi3GetString, fmi3String, get_string);
            $crate::export_fmi3!(@get_none fmi3GetFloat32, fmi3Float32, Float32);
            $crate::export_fmi3!(@get_none fmi3GetInt8, fmi3Int8, Int8);
            $crate::export_fmi3!(@get_none fmi3GetUInt8, fmi3UInt8, UInt8);
            $crate::export_fmi3!(@get_none fmi3GetInt16, fmi3Int16, Int16);
            $crate::export_fmi3!(@get_none fmi3GetUInt16, fmi3UInt16, UInt16);
            $crate::export_fmi3!(@get_none fmi3GetUInt32, fmi3UInt32, UInt32);
            $crate::export_fmi3!(@get_none fmi3GetUInt64, fmi3UInt64, UInt64);
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                instance: fmi3Instance,
                valueReferences: *const fmi3ValueReference,
                nValueReferences: usize,
                _valueSizes: *mut usize,
                _values: *mut fmi3Binary,
                nValues: usize,
            ) -> fmi3Status {
                ffi::get_none::<M>(instance, Ty::Binary, valueReferences, nValueReferences, nValues)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(
                instance: fmi3Instance,
                valueReferences: *const fmi3ValueReference,
                nValueReferences: usize,
                _values: *mut fmi3Clock,
            ) -> fmi3Status {
                ffi::get_none::<M>(instance, Ty::Clock, valueReferences, nValueReferences, nValueReferences)
            }

            $crate::export_fmi3!(@set fmi3SetFloat64, fmi3Float64, set_float64);
            $crate::export_fmi3!(@set fmi3SetInt32, fmi3Int32, set_int32);
            $crate::export_fmi3!(@set fmi3SetInt64, fmi3Int64, set_int64);
            $crate::export_fmi3!(@set fmi3SetBoolean, fmi3Boolean, set_boolean);
            $crate::export_fmi3!(@set fmi3SetString, fmi3String, set_string);
            $crate::export_fmi3!(@set_none fmi3SetFloat32, fmi3Float32, Float32);
            $crate::export_fmi3!(@set_none fmi3SetInt8, fmi3Int8, Int8);
            $crate::export_fmi3!(@set_none fmi3SetUInt8, fmi3UInt8, UInt8);
            $crate::export_fmi3!(@set_none fmi3SetInt16, fmi3Int16, Int16);
            $crate::export_fmi3!(@set_none fmi3SetUInt16, fmi3UInt16, UInt16);
            $crate::export_fmi3!(@set_none fmi3SetUInt32, fmi3UInt32, UInt32);
            $crate::export_fmi3!(@set_none fmi3SetUInt64, fmi3UInt64, UInt64);
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                instance: fmi3Instance,
                valueReferences: *const fmi3ValueReference,
                nValueReferences: usize,
                _valueSizes: *const usize,
                _values: *const fmi3Binary,
                nValues: usize,
            ) -> fmi3Status {
                ffi::set_none::<M>(instance, Ty::Binary, valueReferences, nValueReferences, nValues)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                instance: fmi3Instance,
                valueReferences: *const fmi3ValueReference,
                nValueReferences: usize,
                _values: *const fmi3Clock,
            ) -> fmi3Status {
                ffi::set_none::<M>(instance, Ty::Clock, valueReferences, nValueReferences, nValueReferences)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
                instance: fmi3Instance,
                _valueReference: fmi3ValueReference,
                _nDependencies: *mut usize,
            ) -> fmi3Status {
                ffi::unsupported::<M>(instance, "fmi3GetNumberOfVariableDependencies", mask::ANY, ffi::NO_PER_ELEMENT_DEPENDENCIES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(
                instance: fmi3Instance,
                _dependent: fmi3ValueReference,
                _elementIndicesOfDependent: *mut usize,
                _independents: *mut fmi3ValueReference,
                _elementIndicesOfIndependents: *mut usize,
                _dependencyKinds: *mut fmi3DependencyKind,
                _nDependencies: usize,
            ) -> fmi3Status {
                ffi::unsupported::<M>(instance, "fmi3GetVariableDependencies", mask::ANY, ffi::NO_PER_ELEMENT_DEPENDENCIES)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(instance: fmi3Instance, FMUState: *mut fmi3FMUState) -> fmi3Status {
                ffi::get_fmu_state::<M>(instance, FMUState)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(instance: fmi3Instance, FMUState: fmi3FMUState) -> fmi3Status {
                ffi::set_fmu_state::<M>(instance, FMUState)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(instance: fmi3Instance, FMUState: *mut fmi3FMUState) -> fmi3Status {
                ffi::free_fmu_state::<M>(instance, FMUState)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                instance: fmi3Instance,
                FMUState: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                ffi::serialized_fmu_state_size::<M>(instance, FMUState, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                instance: fmi3Instance,
                FMUState: fmi3FMUState,
                serializedState: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                ffi::serialize_fmu_state::<M>(instance, FMUState, serializedState, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                instance: fmi3Instance,
                serializedState: *const fmi3Byte,
                size: usize,
                FMUState: *mut fmi3FMUState,
            ) -> fmi3Status {
                ffi::deserialize_fmu_state::<M>(instance, serializedState, size, FMUState)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                instance: fmi3Instance,
                unknowns: *const fmi3ValueReference,
                nUnknowns: usize,
                knowns: *const fmi3ValueReference,
                nKnowns: usize,
                seed: *const fmi3Float64,
                nSeed: usize,
                sensitivity: *mut fmi3Float64,
                nSensitivity: usize,
            ) -> fmi3Status {
                ffi::partial_derivative::<M>(instance, false, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(
                instance: fmi3Instance,
                unknowns: *const fmi3ValueReference,
                nUnknowns: usize,
                knowns: *const fmi3ValueReference,
                nKnowns: usize,
                seed: *const fmi3Float64,
                nSeed: usize,
                sensitivity: *mut fmi3Float64,
                nSensitivity: usize,
            ) -> fmi3Status {
                ffi::partial_derivative::<M>(instance, true, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterConfigurationMode(instance: fmi3Instance) -> fmi3Status {
                ffi::unsupported::<M>(
                    instance,
                    "fmi3EnterConfigurationMode",
                    mask::ENTER_CONFIGURATION_MODE,
                    "this FMU has no structural parameters (there is no Configuration Mode to enter)",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitConfigurationMode(instance: fmi3Instance) -> fmi3Status {
                ffi::unsupported::<M>(instance, "fmi3ExitConfigurationMode", mask::EXIT_CONFIGURATION_MODE, "no Configuration Mode")
            }
            $crate::export_fmi3!(@clock fmi3GetIntervalDecimal, *mut fmi3Float64, *mut fmi3IntervalQualifier);
            $crate::export_fmi3!(@clock fmi3GetIntervalFraction, *mut fmi3UInt64, *mut fmi3UInt64, *mut fmi3IntervalQualifier);
            $crate::export_fmi3!(@clock fmi3GetShiftDecimal, *mut fmi3Float64);
            $crate::export_fmi3!(@clock fmi3GetShiftFraction, *mut fmi3UInt64, *mut fmi3UInt64);
            $crate::export_fmi3!(@clock fmi3SetIntervalDecimal, *const fmi3Float64);
            $crate::export_fmi3!(@clock fmi3SetIntervalFraction, *const fmi3UInt64, *const fmi3UInt64);
            $crate::export_fmi3!(@clock fmi3SetShiftDecimal, *const fmi3Float64);
            $crate::export_fmi3!(@clock fmi3SetShiftFraction, *const fmi3UInt64, *const fmi3UInt64);
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(instance: fmi3Instance) -> fmi3Status {
                ffi::unsupported::<M>(
                    instance,
                    "fmi3EvaluateDiscreteStates",
                    mask::EVALUATE_DISCRETE_STATES,
                    "this FMU does not provide fmi3EvaluateDiscreteStates (providesEvaluateDiscreteStates = false)",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                instance: fmi3Instance,
                discreteStatesNeedUpdate: *mut fmi3Boolean,
                terminateSimulation: *mut fmi3Boolean,
                nominalsOfContinuousStatesChanged: *mut fmi3Boolean,
                valuesOfContinuousStatesChanged: *mut fmi3Boolean,
                nextEventTimeDefined: *mut fmi3Boolean,
                nextEventTime: *mut fmi3Float64,
            ) -> fmi3Status {
                ffi::update_discrete_states::<M>(
                    instance,
                    discreteStatesNeedUpdate,
                    terminateSimulation,
                    nominalsOfContinuousStatesChanged,
                    valuesOfContinuousStatesChanged,
                    nextEventTimeDefined,
                    nextEventTime,
                )
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(instance: fmi3Instance) -> fmi3Status {
                ffi::enter_continuous_time_mode::<M>(instance)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                instance: fmi3Instance,
                noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
                enterEventMode: *mut fmi3Boolean,
                terminateSimulation: *mut fmi3Boolean,
            ) -> fmi3Status {
                ffi::completed_integrator_step::<M>(instance, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(instance: fmi3Instance, time: fmi3Float64) -> fmi3Status {
                ffi::set_time::<M>(instance, time)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                instance: fmi3Instance,
                continuousStates: *const fmi3Float64,
                nContinuousStates: usize,
            ) -> fmi3Status {
                ffi::set_continuous_states::<M>(instance, continuousStates, nContinuousStates)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                instance: fmi3Instance,
                derivatives: *mut fmi3Float64,
                nContinuousStates: usize,
            ) -> fmi3Status {
                ffi::get_continuous_state_derivatives::<M>(instance, derivatives, nContinuousStates)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(
                instance: fmi3Instance,
                eventIndicators: *mut fmi3Float64,
                nEventIndicators: usize,
            ) -> fmi3Status {
                ffi::get_event_indicators::<M>(instance, eventIndicators, nEventIndicators)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(
                instance: fmi3Instance,
                continuousStates: *mut fmi3Float64,
                nContinuousStates: usize,
            ) -> fmi3Status {
                ffi::get_continuous_states::<M>(instance, continuousStates, nContinuousStates)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                instance: fmi3Instance,
                nominals: *mut fmi3Float64,
                nContinuousStates: usize,
            ) -> fmi3Status {
                ffi::get_nominals_of_continuous_states::<M>(instance, nominals, nContinuousStates)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(instance: fmi3Instance, nEventIndicators: *mut usize) -> fmi3Status {
                ffi::get_number_of::<M>(instance, "fmi3GetNumberOfEventIndicators", nEventIndicators)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(instance: fmi3Instance, nContinuousStates: *mut usize) -> fmi3Status {
                ffi::get_number_of::<M>(instance, "fmi3GetNumberOfContinuousStates", nContinuousStates)
            }

            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(instance: fmi3Instance) -> fmi3Status {
                ffi::enter_step_mode::<M>(instance)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(
                instance: fmi3Instance,
                _valueReferences: *const fmi3ValueReference,
                _nValueReferences: usize,
                _orders: *const fmi3Int32,
                _values: *mut fmi3Float64,
                _nValues: usize,
            ) -> fmi3Status {
                ffi::unsupported::<M>(
                    instance,
                    "fmi3GetOutputDerivatives",
                    mask::GET_OUTPUT_DERIVATIVES,
                    "this FMU does not provide output derivatives (maxOutputDerivativeOrder = 0)",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                instance: fmi3Instance,
                currentCommunicationPoint: fmi3Float64,
                communicationStepSize: fmi3Float64,
                noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
                eventHandlingNeeded: *mut fmi3Boolean,
                terminateSimulation: *mut fmi3Boolean,
                earlyReturn: *mut fmi3Boolean,
                lastSuccessfulTime: *mut fmi3Float64,
            ) -> fmi3Status {
                ffi::do_step::<M>(
                    instance,
                    currentCommunicationPoint,
                    communicationStepSize,
                    noSetFMUStatePriorToCurrentPoint,
                    eventHandlingNeeded,
                    terminateSimulation,
                    earlyReturn,
                    lastSuccessfulTime,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(
                instance: fmi3Instance,
                _clockReference: fmi3ValueReference,
                _activationTime: fmi3Float64,
            ) -> fmi3Status {
                ffi::unsupported::<M>(
                    instance,
                    "fmi3ActivateModelPartition",
                    mask::ACTIVATE_MODEL_PARTITION,
                    "Scheduled Execution is not implemented",
                )
            }
        }
    };
    (@get $name:ident, $ty:ty, $f:ident) => {
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *mut $ty,
            nValues: usize,
        ) -> fmi3Status {
            ffi::$f::<M>(instance, valueReferences, nValueReferences, values, nValues)
        }
    };
    (@set $name:ident, $ty:ty, $f:ident) => {
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *const $ty,
            nValues: usize,
        ) -> fmi3Status {
            ffi::$f::<M>(instance, valueReferences, nValueReferences, values, nValues)
        }
    };
    (@get_none $name:ident, $ty:ty, $t:ident) => {
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            _values: *mut $ty,
            nValues: usize,
        ) -> fmi3Status {
            ffi::get_none::<M>(instance, Ty::$t, valueReferences, nValueReferences, nValues)
        }
    };
    (@set_none $name:ident, $ty:ty, $t:ident) => {
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            _values: *const $ty,
            nValues: usize,
        ) -> fmi3Status {
            ffi::set_none::<M>(instance, Ty::$t, valueReferences, nValueReferences, nValues)
        }
    };
    (@clock $name:ident, $($arg:ty),+) => {
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            _valueReferences: *const fmi3ValueReference,
            _nValueReferences: usize,
            $(_: $arg),+
        ) -> fmi3Status {
            ffi::unsupported::<M>(instance, stringify!($name), mask::CLOCKS, ffi::NO_CLOCKS)
        }
    };
}
