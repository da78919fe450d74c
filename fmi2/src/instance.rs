//! One FMU instance: the model, the state machine, logging, the checks of
//! value references, values and call sequences. Generic over the model
//! (`M: Model`); the Co-Simulation functions need `M: CoSimulation`, the
//! Model Exchange ones `M: ModelExchange`. The interface type is chosen at
//! creation ([`Instance::with_interface`]); a function of the other type is
//! refused (by its state mask, or in a common state by [`Instance::require`]).
//!
//! Every FMI call goes through [`Instance::api`]: it checks the state mask,
//! catches panics, logs errors and applies the error policy (see the crate
//! documentation for the decisions).

use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use fmi2_description::{check_set, BaseType, Causality, Value, Variability, Variable};

use crate::model::{CoSimulation, EventUpdate, Model, ModelError, ModelExchange, ModelResult};
use crate::serial::{self, Setup};
use crate::snapshots::{Snapshots, Tagged};
use crate::state::{mask, Interface, Mask, State};
use crate::types::*;

pub const CAT_EVENTS: &str = "logEvents";
pub const CAT_WARNING: &str = "logStatusWarning";
pub const CAT_ERROR: &str = "logStatusError";
pub const CAT_ALL: &str = "logAll";

/// The layer's own log categories, in the order of [`Instance::cats`].
pub const LAYER_CATEGORIES: [&str; 4] = [CAT_EVENTS, CAT_WARNING, CAT_ERROR, CAT_ALL];

/// Magic value in every live instance and FMU state (belt and braces on top
/// of the live lists).
const INSTANCE_MAGIC: u64 = 0x4649_4d32_494e_5354; // "FIM2INST"
const SNAPSHOT_MAGIC: u64 = 0x4649_4d32_534e_4150; // "FIM2SNAP"

/// Where log messages go.
pub enum Sink {
    /// The importer's logger.
    Callback { logger: fmi2CallbackLogger, env: fmi2ComponentEnvironment },
    /// Kept in memory (Rust tests).
    Capture(Vec<LogRecord>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    pub status: fmi2Status,
    pub category: String,
    pub message: String,
}

/// Turn any text into a C string (interior NULs replaced).
pub fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "\u{FFFD}")).unwrap_or_default()
}

/// Call a C logger with the message as the argument of a "%s" format.
///
/// # Safety
/// `logger` must be a valid fmi2CallbackLogger.
pub unsafe fn call_logger(
    logger: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    instance_name: &CStr,
    status: fmi2Status,
    category: &str,
    message: &str,
) {
    let cat = c_string(category);
    let msg = c_string(message);
    logger(env, instance_name.as_ptr(), status, cat.as_ptr(), c"%s".as_ptr(), msg.as_ptr());
}

/// An FMI failure: the message is logged under logStatusError and the call
/// returns fmi2Error.
#[derive(Debug)]
pub struct Fail(pub String);

pub type Res<T = fmi2Status> = Result<T, Fail>;

fn fail<T>(msg: impl Into<String>) -> Res<T> {
    Err(Fail(msg.into()))
}

fn model_fail(e: ModelError) -> Fail {
    match e {
        ModelError::Error(m) | ModelError::Discard(m) => Fail(m),
    }
}

/// An FMU state (fmi2FMUstate): a copy of everything that makes the instance.
pub struct Snapshot<M> {
    magic: u64,
    pub model: M,
    pub state: State,
    pub setup: Setup,
}

/// Index of a category in the model's list, as a bit of [`Instance::logging`].
fn category_bit<M: Model>(name: &str) -> Option<u32> {
    M::INFO.log_categories.iter().position(|(n, _)| *n == name).map(|i| i as u32)
}

pub struct Instance<M: Model> {
    magic: u64,
    pub model: M,
    pub state: State,
    /// Model Exchange or Co-Simulation (fmi2Instantiate's fmuType).
    pub interface: Interface,
    pub setup: Setup,
    pub name: CString,
    pub resource_dir: Option<PathBuf>,
    /// Start values over the model's defaults (a calibrated FMU's
    /// `resources/start_values.toml`, see [`crate::start_values`]), set at
    /// instantiation and again at every fmi2Reset.
    start_values: Vec<(&'static Variable, Value)>,
    sink: Sink,
    /// One bit per entry of the model's log categories: on/off.
    logging: u64,
    /// Bits of the layer's own categories ([`LAYER_CATEGORIES`]); a category
    /// the model does not declare is always on.
    cats: [Option<u32>; 4],
    /// Strings handed out by the last fmi2GetString (valid until the next one).
    strings: Vec<CString>,
    /// The live FMU states this instance allocated: a pointer is only
    /// dereferenced when it is one of them, and fmi2FreeInstance frees
    /// whatever the importer did not free itself ([`crate::snapshots`]).
    fmu_states: Snapshots<Snapshot<M>>,
    /// Reused buffer of fmi2SerializedFMUstateSize / fmi2SerializeFMUstate.
    blob: Vec<u8>,
}

/// A value slot of the C arrays, by base type (for the shared getter/setter
/// code).
pub trait CValue: Copy {
    const BASE: BaseType;
    fn to_value(self) -> Value;
}

impl CValue for fmi2Real {
    const BASE: BaseType = BaseType::Real;
    fn to_value(self) -> Value {
        Value::Real(self)
    }
}

impl CValue for fmi2Integer {
    const BASE: BaseType = BaseType::Integer;
    fn to_value(self) -> Value {
        Value::Integer(self)
    }
}

/// fmi2Boolean: 0 is false, anything else true.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct CBool(pub fmi2Boolean);

impl CValue for CBool {
    const BASE: BaseType = BaseType::Boolean;
    fn to_value(self) -> Value {
        Value::Boolean(self.0 != fmi2False)
    }
}

const CAT_I_EVENTS: usize = 0;
const CAT_I_WARNING: usize = 1;
const CAT_I_ERROR: usize = 2;
const CAT_I_ALL: usize = 3;

impl<M: Model> Instance<M> {
    /// A Co-Simulation instance.
    pub fn new(name: &str, sink: Sink, logging_on: bool) -> Self {
        Self::with_interface(name, sink, logging_on, Interface::CoSimulation)
    }

    /// An instance of the given interface type.
    pub fn with_interface(name: &str, sink: Sink, logging_on: bool, interface: Interface) -> Self {
        let cats = LAYER_CATEGORIES.map(category_bit::<M>);
        let n = M::INFO.log_categories.len().min(64);
        let all = if n == 64 { u64::MAX } else { (1u64 << n) - 1 };
        let mut logging = if logging_on { all } else { 0 };
        if let Some(b) = cats[CAT_I_ERROR] {
            logging |= 1 << b;
        }
        Instance {
            magic: INSTANCE_MAGIC,
            model: M::new(),
            state: State::Instantiated,
            interface,
            setup: Setup::default(),
            name: c_string(name),
            resource_dir: None,
            start_values: Vec::new(),
            sink,
            logging,
            cats,
            strings: Vec::new(),
            fmu_states: Snapshots::new("FMUstate"),
            blob: Vec::new(),
        }
    }

    /// Number of FMU states allocated by this instance and not yet freed.
    pub fn fmu_states_live(&self) -> usize {
        self.fmu_states.len()
    }

    pub fn is_valid(&self) -> bool {
        self.magic == INSTANCE_MAGIC
    }

    /// Mark as freed (before drop), so a later use of the stale pointer is
    /// more likely to be caught.
    pub fn invalidate(&mut self) {
        // Volatile: the store must survive even though the memory is freed next.
        unsafe { std::ptr::write_volatile(&mut self.magic, 0) };
    }

    fn cat_on(&self, i: usize) -> bool {
        match self.cats[i] {
            Some(b) => self.logging & (1 << b) != 0,
            None => true,
        }
    }

    /// Is logging on for `category` (a name of the model's list; unknown
    /// names are always on)?
    pub fn log_enabled(&self, category: &str) -> bool {
        match LAYER_CATEGORIES.iter().position(|c| *c == category) {
            Some(i) => self.cat_on(i),
            None => match category_bit::<M>(category) {
                Some(b) => self.logging & (1 << b) != 0,
                None => true,
            },
        }
    }

    fn log_at(&mut self, cat: usize, status: fmi2Status, message: &str) {
        if self.cat_on(cat) {
            self.emit(status, LAYER_CATEGORIES[cat], message);
        }
    }

    pub fn log(&mut self, status: fmi2Status, category: &str, message: &str) {
        if self.log_enabled(category) {
            self.emit(status, category, message);
        }
    }

    fn emit(&mut self, status: fmi2Status, category: &str, message: &str) {
        match &mut self.sink {
            Sink::Callback { logger, env } => unsafe { call_logger(*logger, *env, &self.name, status, category, message) },
            Sink::Capture(v) => v.push(LogRecord { status, category: category.into(), message: message.into() }),
        }
    }

    /// Messages kept by a `Sink::Capture` (empty for a C logger).
    pub fn captured(&self) -> &[LogRecord] {
        match &self.sink {
            Sink::Capture(v) => v,
            Sink::Callback { .. } => &[],
        }
    }

    /// Run one FMI call: trace, state check, panic guard, error policy.
    pub fn api(&mut self, func: &str, allowed: Mask, body: impl FnOnce(&mut Self) -> Res) -> fmi2Status {
        if self.cat_on(CAT_I_ALL) {
            let msg = format!("{func} (instance state {})", self.state);
            self.log_at(CAT_I_ALL, fmi2Status::fmi2OK, &msg);
        }
        if !allowed.contains(self.state) {
            let msg = format!("{func}: Illegal call sequence (instance state is {}).", self.state);
            return self.error(&msg);
        }
        match catch_unwind(AssertUnwindSafe(|| body(self))) {
            Ok(Ok(status)) => status,
            Ok(Err(Fail(msg))) => self.error(&format!("{func}: {msg}")),
            Err(payload) => {
                let what = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                self.error(&format!("{func}: internal error (panic): {what}"))
            }
        }
    }

    /// Log an error, enter the Error state (Fatal stays Fatal).
    fn error(&mut self, message: &str) -> fmi2Status {
        if self.state != State::Fatal {
            self.state = State::Error;
        }
        // The logger is foreign code; a panic in our formatting must not escape.
        let _ = catch_unwind(AssertUnwindSafe(|| self.log_at(CAT_I_ERROR, fmi2Status::fmi2Error, message)));
        fmi2Status::fmi2Error
    }

    fn warn(&mut self, status: fmi2Status, message: &str) {
        self.log_at(CAT_I_WARNING, status, message);
    }

    /// Refuse a function of the other interface type (called inside a
    /// function's body, after its state mask).
    pub fn require(&self, interface: Interface, func: &str) -> Res<()> {
        if self.interface == interface {
            Ok(())
        } else {
            fail(format!(
                "{func} is a {interface} function; this instance was instantiated with fmuType {}",
                self.interface.fmi_name()
            ))
        }
    }

    // ---- common functions -------------------------------------------------

    pub fn set_debug_logging(&mut self, logging_on: bool, categories: &[&str]) -> fmi2Status {
        self.api("fmi2SetDebugLogging", mask::SET_DEBUG_LOGGING, |i| {
            let mut bits = 0u64;
            for c in categories {
                match category_bit::<M>(c) {
                    Some(b) => bits |= 1 << b,
                    None => {
                        let known: Vec<&str> = M::INFO.log_categories.iter().map(|(n, _)| *n).collect();
                        return fail(format!("unknown log category {c:?}; this FMU declares {}", known.join(", ")));
                    }
                }
            }
            if categories.is_empty() {
                bits = u64::MAX;
            }
            if logging_on {
                i.logging |= bits;
            } else {
                i.logging &= !bits;
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> fmi2Status {
        let tolerance_given = tolerance.is_some();
        self.api("fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |i| {
            if !start.is_finite() {
                return fail(format!("startTime = {start} is not finite"));
            }
            if let Some(stop) = stop {
                if !(stop.is_finite() && stop >= start) {
                    return fail(format!("stopTime = {stop} must be finite and >= startTime = {start}"));
                }
            }
            // A meaningless tolerance is ignored (some importers send
            // toleranceDefined with 0), the model keeps its own.
            let tolerance = match tolerance {
                Some(tol) if !(tol.is_finite() && tol > 0.0) => {
                    let msg = format!("fmi2SetupExperiment: tolerance = {tol} is not finite and > 0, ignored");
                    i.warn(fmi2Status::fmi2Warning, &msg);
                    None
                }
                t => t,
            };
            i.setup = Setup { start_time: start, stop_time: stop, tolerance };
            i.model.setup_experiment(start, stop, tolerance);
            if tolerance_given && tolerance.is_none() {
                Ok(fmi2Status::fmi2Warning)
            } else {
                Ok(fmi2Status::fmi2OK)
            }
        })
    }

    pub fn enter_initialization_mode(&mut self) -> fmi2Status {
        self.api("fmi2EnterInitializationMode", mask::ENTER_INITIALIZATION_MODE, |i| {
            i.state = State::InitializationMode;
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// Co-Simulation: to StepComplete. (A Model Exchange instance goes to
    /// EventMode through [`Instance::exit_initialization_mode_me`].)
    pub fn exit_initialization_mode(&mut self) -> fmi2Status {
        self.exit_initialization_with(None)
    }

    fn exit_initialization_with(&mut self, me_start: Option<fn(&mut M) -> ModelResult<()>>) -> fmi2Status {
        self.api("fmi2ExitInitializationMode", mask::EXIT_INITIALIZATION_MODE, |i| {
            if i.interface == Interface::ModelExchange && me_start.is_none() {
                return fail("internal error: a Model Exchange instance of a model without Model Exchange");
            }
            i.model.exit_initialization().map_err(model_fail)?;
            match me_start {
                Some(start) if i.interface == Interface::ModelExchange => {
                    start(&mut i.model).map_err(model_fail)?;
                    i.state = State::EventMode;
                }
                _ => i.state = State::StepComplete,
            }
            if i.cat_on(CAT_I_EVENTS) {
                let msg = format!("initialized at t = {}", i.model.time());
                i.log_at(CAT_I_EVENTS, fmi2Status::fmi2OK, &msg);
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn terminate(&mut self) -> fmi2Status {
        self.api("fmi2Terminate", mask::TERMINATE, |i| {
            i.state = State::Terminated;
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// Back to the state after fmi2Instantiate: a fresh model (start values,
    /// time 0), no experiment setup. Logging settings are kept.
    /// Make `values` this instance's start values (checked by
    /// [`crate::start_values::parse`]) and set them now.
    pub fn use_start_values(&mut self, values: Vec<(&'static Variable, Value)>) -> Result<(), String> {
        self.start_values = values;
        self.apply_start_values()
    }

    fn apply_start_values(&mut self) -> Result<(), String> {
        for &(var, value) in &self.start_values {
            self.model.store(var, value).map_err(|e| format!("start value of {}: {}", var.name, e.message()))?;
        }
        Ok(())
    }

    /// The start values that override the model's defaults (empty for a plain FMU).
    pub fn start_values(&self) -> &[(&'static Variable, Value)] {
        &self.start_values
    }

    pub fn reset(&mut self) -> fmi2Status {
        self.api("fmi2Reset", mask::FREE_RESET_FMUSTATE, |i| {
            i.model = M::new();
            i.apply_start_values().map_err(Fail)?;
            i.setup = Setup::default();
            i.strings.clear();
            i.state = State::Instantiated;
            Ok(fmi2Status::fmi2OK)
        })
    }

    // ---- getters and setters ---------------------------------------------

    #[inline]
    fn lookup(base: BaseType, vr: fmi2ValueReference) -> Res<&'static Variable> {
        M::lookup(base, vr).ok_or_else(|| Fail(format!("unknown value reference {vr}: no {base:?} variable has it")))
    }


    /// May `v` be set to `x` in the current state? Causality (standard §4.2.4
    /// footnotes; inputs also before initialization, as their start values),
    /// variability (fixed parameters only before initialization) and the
    /// declaration (finite, parameters within min/max).
    fn check_set_value(&self, v: &Variable, x: Value) -> Res<()> {
        if matches!(self.state, State::EventMode | State::ContinuousTimeMode) {
            // Model Exchange after initialization. A superset of the
            // standard (as Reference-FMUs): a continuous state may be set
            // with fmi2SetReal too (what fmi2SetContinuousStates does for all
            // of them; CasADi's DaeBuilder sets states this way).
            if matches!(v.causality, Causality::Output | Causality::Local) && M::INFO.is_state(v.value_reference) {
                return fmi2_description::check_value(v, x).map_err(Fail);
            }
            if self.state == State::ContinuousTimeMode
                && !(v.causality == Causality::Input && v.variability == Variability::Continuous)
                && v.causality != Causality::Output
            {
                return fail(format!(
                    "Illegal call sequence: variable {} (value reference {}) cannot be set in ContinuousTimeMode \
                     (only continuous inputs and continuous states; parameters before initialization)",
                    v.name, v.value_reference
                ));
            }
        }
        if v.causality == Causality::Parameter
            && v.variability != Variability::Tunable
            && !matches!(self.state, State::Instantiated | State::InitializationMode)
        {
            return fail(format!(
                "Illegal call sequence: variable {} (value reference {}) is a fixed parameter and cannot be \
                 set after initialization",
                v.name, v.value_reference
            ));
        }
        check_set(v, x).map_err(Fail)
    }

    /// Shared body of fmi2Set{Real,Integer,Boolean}: every reference and
    /// value is checked before any is applied.
    fn set_values<X: CValue>(&mut self, vrs: &[fmi2ValueReference], values: &[X]) -> Res {
        for (&vr, &x) in vrs.iter().zip(values) {
            let v = Self::lookup(X::BASE, vr)?;
            self.check_set_value(v, x.to_value())?;
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            let v = Self::lookup(X::BASE, vr)?;
            self.model.store(v, x.to_value()).map_err(model_fail)?;
        }
        Ok(fmi2Status::fmi2OK)
    }

    pub fn get_real(&mut self, vrs: &[fmi2ValueReference], out: &mut [fmi2Real]) -> fmi2Status {
        self.api("fmi2GetReal", mask::GET, |i| {
            i.model.get_real(vrs, out).map_err(model_fail)?;
            // No non-finite value ever leaves with fmi2OK.
            if let Some(k) = out.iter().position(|x| !x.is_finite()) {
                let name = M::lookup(BaseType::Real, vrs[k]).map_or("?", |v| v.name);
                return fail(format!("{name} = {} is not finite (not computable in this state)", out[k]));
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn get_integer(&mut self, vrs: &[fmi2ValueReference], out: &mut [fmi2Integer]) -> fmi2Status {
        self.api("fmi2GetInteger", mask::GET, |i| {
            for (o, &vr) in out.iter_mut().zip(vrs) {
                *o = i.model.get_integer(vr).map_err(model_fail)?;
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn get_boolean(&mut self, vrs: &[fmi2ValueReference], out: &mut [fmi2Boolean]) -> fmi2Status {
        self.api("fmi2GetBoolean", mask::GET, |i| {
            for (o, &vr) in out.iter_mut().zip(vrs) {
                *o = if i.model.get_boolean(vr).map_err(model_fail)? { fmi2True } else { fmi2False };
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// The returned pointers stay valid until the next fmi2GetString, Reset or
    /// FreeInstance of this instance.
    pub fn get_string(&mut self, vrs: &[fmi2ValueReference], out: &mut [fmi2String]) -> fmi2Status {
        self.api("fmi2GetString", mask::GET, |i| {
            for &vr in vrs {
                Self::lookup(BaseType::String, vr)?;
            }
            i.strings.clear();
            for &vr in vrs {
                let s = c_string(i.model.get_string(vr).map_err(model_fail)?);
                i.strings.push(s);
            }
            for (o, s) in out.iter_mut().zip(&i.strings) {
                *o = s.as_ptr();
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn set_real(&mut self, vrs: &[fmi2ValueReference], values: &[fmi2Real]) -> fmi2Status {
        self.api("fmi2SetReal", mask::SET, |i| i.set_values(vrs, values))
    }

    pub fn set_integer(&mut self, vrs: &[fmi2ValueReference], values: &[fmi2Integer]) -> fmi2Status {
        self.api("fmi2SetInteger", mask::SET_NON_REAL, |i| i.set_values(vrs, values))
    }

    pub fn set_boolean(&mut self, vrs: &[fmi2ValueReference], values: &[fmi2Boolean]) -> fmi2Status {
        // SAFETY: CBool is repr(transparent) over fmi2Boolean.
        let values = unsafe { std::slice::from_raw_parts(values.as_ptr() as *const CBool, values.len()) };
        self.api("fmi2SetBoolean", mask::SET_NON_REAL, |i| i.set_values(vrs, values))
    }

    /// `values` are already-checked C strings (None for a NULL entry).
    pub fn set_string(&mut self, vrs: &[fmi2ValueReference], values: &[Option<&str>]) -> fmi2Status {
        self.api("fmi2SetString", mask::SET_NON_REAL, |i| {
            for &vr in vrs {
                let v = Self::lookup(BaseType::String, vr)?;
                if let Err(e) = fmi2_description::check_settable(v) {
                    return fail(e);
                }
            }
            for (&vr, x) in vrs.iter().zip(values) {
                let Some(x) = x else {
                    let name = M::lookup(BaseType::String, vr).map_or("?", |v| v.name);
                    return fail(format!("value[] for {name} is NULL or not UTF-8"));
                };
                i.model.set_string(vr, x).map_err(model_fail)?;
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    // ---- directional derivatives -------------------------------------------

    /// fmi2GetDirectionalDerivative (both interface types): `dv_unknown =
    /// J dv_known` with `J` the partial derivatives of the unknowns (outputs
    /// or state derivatives) with respect to the knowns (inputs or
    /// continuous states) at the current point, from the model (exact; see
    /// [`Model::directional_derivative`]).
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[fmi2ValueReference],
        knowns: &[fmi2ValueReference],
        dv_known: &[fmi2Real],
        dv_unknown: &mut [fmi2Real],
    ) -> fmi2Status {
        self.api("fmi2GetDirectionalDerivative", mask::GET_DIRECTIONAL_DERIVATIVE, |i| {
            if !M::INFO.provides_directional_derivative {
                return fail("this FMU does not provide directional derivatives (providesDirectionalDerivative=\"false\")");
            }
            for &vr in unknowns {
                let v = Self::lookup(BaseType::Real, vr)?;
                if !(v.causality == Causality::Output || v.derivative_of.is_some()) {
                    return fail(format!(
                        "vUnknown_ref: {} (value reference {vr}) is not an output or a state derivative",
                        v.name
                    ));
                }
            }
            for &vr in knowns {
                let v = Self::lookup(BaseType::Real, vr)?;
                if !(v.causality == Causality::Input || M::INFO.is_state(vr)) {
                    return fail(format!(
                        "vKnown_ref: {} (value reference {vr}) is not an input or a continuous state",
                        v.name
                    ));
                }
            }
            if let Some(k) = dv_known.iter().position(|x| !x.is_finite()) {
                return fail(format!("dvKnown[{k}] = {} is not finite", dv_known[k]));
            }
            i.model.directional_derivative(unknowns, knowns, dv_known, dv_unknown).map_err(model_fail)?;
            if let Some(k) = dv_unknown.iter().position(|x| !x.is_finite()) {
                let name = M::lookup(BaseType::Real, unknowns[k]).map_or("?", |v| v.name);
                return fail(format!("the derivative of {name} is not finite ({})", dv_unknown[k]));
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    // ---- FMU state ---------------------------------------------------------

    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot { magic: SNAPSHOT_MAGIC, model: self.model.clone(), state: self.state, setup: self.setup }
    }

    /// fmi2GetFMUstate. `*slot` NULL: a new state; otherwise a state of this
    /// instance, overwritten in place (no allocation).
    ///
    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn get_fmu_state(&mut self, slot: *mut fmi2FMUstate) -> fmi2Status {
        self.api("fmi2GetFMUstate", mask::FREE_RESET_FMUSTATE, |i| {
            let (model, state, setup) = (&i.model, i.state, i.setup);
            let make = || Snapshot { magic: SNAPSHOT_MAGIC, model: model.clone(), state, setup };
            let update = |snap: &mut Snapshot<M>| {
                snap.model.clone_from(model);
                snap.state = state;
                snap.setup = setup;
            };
            i.fmu_states.save(slot, make, update).map_err(Fail)?;
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// # Safety
    /// `state` is only dereferenced if it is a live state of this instance.
    pub unsafe fn set_fmu_state(&mut self, state: fmi2FMUstate) -> fmi2Status {
        self.api("fmi2SetFMUstate", mask::FREE_RESET_FMUSTATE, |i| {
            let snap = i.fmu_states.get(state).map_err(Fail)?;
            i.model.clone_from(&snap.model);
            i.state = snap.state;
            i.setup = snap.setup;
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn free_fmu_state(&mut self, slot: *mut fmi2FMUstate) -> fmi2Status {
        self.api("fmi2FreeFMUstate", mask::FREE_RESET_FMUSTATE, |i| {
            i.fmu_states.release(slot).map_err(Fail)?;
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// Serialize the state behind `state` into the reused buffer.
    unsafe fn encode(&mut self, state: fmi2FMUstate) -> Res<()> {
        let snap = self.fmu_states.get(state).map_err(Fail)?;
        serial::encode_instance(M::GUID, snap.state, self.interface, &snap.setup, &snap.model, &mut self.blob);
        Ok(())
    }

    /// # Safety
    /// `size` must be NULL or valid for writes.
    pub unsafe fn serialized_fmu_state_size(&mut self, state: fmi2FMUstate, size: *mut usize) -> fmi2Status {
        self.api("fmi2SerializedFMUstateSize", mask::FREE_RESET_FMUSTATE, |i| {
            i.encode(state)?;
            if size.is_null() {
                return fail("size is NULL");
            }
            *size = i.blob.len();
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// # Safety
    /// `out` must be NULL or valid for `size` bytes of writes.
    pub unsafe fn serialize_fmu_state(&mut self, state: fmi2FMUstate, out: *mut fmi2Byte, size: usize) -> fmi2Status {
        self.api("fmi2SerializeFMUstate", mask::FREE_RESET_FMUSTATE, |i| {
            i.encode(state)?;
            let n = i.blob.len();
            if size < n {
                return fail(format!("buffer of {size} bytes is too small, fmi2SerializedFMUstateSize says {n}"));
            }
            if out.is_null() {
                return fail("serializedState is NULL");
            }
            std::ptr::copy_nonoverlapping(i.blob.as_ptr(), out as *mut u8, n);
            Ok(fmi2Status::fmi2OK)
        })
    }

    /// Decode a blob into a new FMU state (or overwrite `*slot`). A bad blob
    /// leaves `*slot` and the model untouched.
    ///
    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn deserialize_fmu_state(&mut self, bytes: &[u8], slot: *mut fmi2FMUstate) -> fmi2Status {
        self.api("fmi2DeSerializeFMUstate", mask::FREE_RESET_FMUSTATE, |i| {
            if slot.is_null() {
                return fail("FMUstate is NULL");
            }
            let (state, interface, setup, model) =
                serial::decode_instance::<M>(M::GUID, bytes, M::initialized).map_err(Fail)?;
            if interface != i.interface {
                return fail(format!(
                    "serialized FMU state is of a {interface} instance, this instance is {}",
                    i.interface.fmi_name()
                ));
            }
            model
                .check_restored()
                .map_err(|e| Fail(format!("serialized FMU state is not valid: {}", e.message())))?;
            if (*slot).is_null() {
                i.fmu_states.store(slot, Snapshot { magic: SNAPSHOT_MAGIC, model, state, setup });
            } else {
                let snap = i.fmu_states.get(*slot).map_err(Fail)?;
                snap.model = model;
                snap.state = state;
                snap.setup = setup;
            }
            Ok(fmi2Status::fmi2OK)
        })
    }
}

// ---- co-simulation ------------------------------------------------------------

impl<M: CoSimulation> Instance<M> {
    /// Tolerance when comparing communication points with the instance time:
    /// the master and the FMU may sum the steps in a different order.
    pub fn time_tolerance(t: f64) -> f64 {
        1e-9 * t.abs().max(1.0)
    }

    pub fn do_step(&mut self, current: f64, step: f64, _no_set_fmu_state_prior: bool) -> fmi2Status {
        self.api("fmi2DoStep", mask::DO_STEP, |i| {
            i.require(Interface::CoSimulation, "fmi2DoStep")?;
            if !current.is_finite() {
                return fail(format!("currentCommunicationPoint = {current} is not finite"));
            }
            if !(step.is_finite() && step > 0.0) {
                return fail(format!("communicationStepSize = {step} must be finite and > 0"));
            }
            let t = i.model.time();
            if (current - t).abs() > Self::time_tolerance(t) {
                return fail(format!(
                    "currentCommunicationPoint = {current} differs from the instance time {t} \
                     (use fmi2SetFMUstate to go back in time)"
                ));
            }
            if let Some(stop) = i.setup.stop_time {
                if current + step > stop + Self::time_tolerance(stop) {
                    return fail(format!(
                        "step from {current} by {step} ends after stopTime = {stop} set in fmi2SetupExperiment"
                    ));
                }
            }
            match i.model.do_step(step) {
                Ok(()) => {
                    i.state = State::StepComplete;
                    Ok(fmi2Status::fmi2OK)
                }
                Err(ModelError::Error(m)) => fail(m),
                Err(ModelError::Discard(m)) => {
                    i.state = State::StepFailed;
                    let msg = format!(
                        "fmi2DoStep: step from {current} by {step} discarded, the instance stays at t = {t} \
                         (retry with a smaller step, or fmi2SetFMUstate/fmi2Reset): {m}"
                    );
                    i.warn(fmi2Status::fmi2Discard, &msg);
                    Ok(fmi2Status::fmi2Discard)
                }
            }
        })
    }

    /// No asynchronous steps: the instance is never in StepInProgress, so by
    /// the standard's table every call is an illegal call sequence.
    pub fn cancel_step(&mut self) -> fmi2Status {
        self.api("fmi2CancelStep", mask::CANCEL_STEP, |_| {
            fail("fmi2DoStep never returns fmi2Pending in this FMU; there is no step to cancel")
        })
    }

    fn status_not_available(&mut self, func: &str, kind: fmi2StatusKind) -> Res {
        let msg = format!(
            "{func}: status {kind:?} is not available from this function: this FMU has no asynchronous \
             steps (fmi2DoStep never returns fmi2Pending)"
        );
        self.warn(fmi2Status::fmi2Discard, &msg);
        Ok(fmi2Status::fmi2Discard)
    }

    fn status_kind(kind: i32) -> Res<fmi2StatusKind> {
        fmi2StatusKind::from_raw(kind).ok_or_else(|| Fail(format!("unknown fmi2StatusKind {kind}")))
    }

    /// Per the standard, a status the slave cannot give returns fmi2Discard.
    pub fn get_status(&mut self, kind: i32, _value: &mut std::ffi::c_int) -> fmi2Status {
        self.api("fmi2GetStatus", mask::GET_STATUS, |i| {
            i.require(Interface::CoSimulation, "fmi2GetStatus")?;
            let k = Self::status_kind(kind)?;
            i.status_not_available("fmi2GetStatus", k)
        })
    }

    /// fmi2LastSuccessfulTime: the end of the last completed step (after a
    /// discarded step: where the instance stayed).
    pub fn get_real_status(&mut self, kind: i32, value: &mut fmi2Real) -> fmi2Status {
        self.api("fmi2GetRealStatus", mask::GET_STATUS, |i| match (i.require(Interface::CoSimulation, "fmi2GetRealStatus")?, Self::status_kind(kind)?).1 {
            fmi2StatusKind::fmi2LastSuccessfulTime => {
                *value = i.model.time();
                Ok(fmi2Status::fmi2OK)
            }
            k => i.status_not_available("fmi2GetRealStatus", k),
        })
    }

    pub fn get_integer_status(&mut self, kind: i32, _value: &mut fmi2Integer) -> fmi2Status {
        self.api("fmi2GetIntegerStatus", mask::GET_STATUS, |i| {
            i.require(Interface::CoSimulation, "fmi2GetIntegerStatus")?;
            let k = Self::status_kind(kind)?;
            i.status_not_available("fmi2GetIntegerStatus", k)
        })
    }

    /// fmi2Terminated: false, these models never ask to end the simulation.
    pub fn get_boolean_status(&mut self, kind: i32, value: &mut fmi2Boolean) -> fmi2Status {
        self.api("fmi2GetBooleanStatus", mask::GET_STATUS, |i| match (i.require(Interface::CoSimulation, "fmi2GetBooleanStatus")?, Self::status_kind(kind)?).1 {
            fmi2StatusKind::fmi2Terminated => {
                *value = fmi2False;
                Ok(fmi2Status::fmi2OK)
            }
            k => i.status_not_available("fmi2GetBooleanStatus", k),
        })
    }

    pub fn get_string_status(&mut self, kind: i32, _value: &mut fmi2String) -> fmi2Status {
        self.api("fmi2GetStringStatus", mask::GET_STATUS, |i| {
            i.require(Interface::CoSimulation, "fmi2GetStringStatus")?;
            let k = Self::status_kind(kind)?;
            i.status_not_available("fmi2GetStringStatus", k)
        })
    }

    pub fn set_real_input_derivatives(&mut self) -> fmi2Status {
        self.api("fmi2SetRealInputDerivatives", mask::SET_REAL_INPUT_DERIVATIVES, |i| {
            i.require(Interface::CoSimulation, "fmi2SetRealInputDerivatives")?;
            fail("this FMU cannot interpolate inputs (canInterpolateInputs=\"false\")")
        })
    }

    pub fn get_real_output_derivatives(&mut self) -> fmi2Status {
        self.api("fmi2GetRealOutputDerivatives", mask::GET_REAL_OUTPUT_DERIVATIVES, |i| {
            i.require(Interface::CoSimulation, "fmi2GetRealOutputDerivatives")?;
            fail("this FMU does not provide output derivatives (maxOutputDerivativeOrder=\"0\")")
        })
    }

}

// ---- model exchange -----------------------------------------------------------

impl<M: ModelExchange> Instance<M> {
    /// fmi2ExitInitializationMode of an instance of a model that has both
    /// interfaces: Co-Simulation to StepComplete, Model Exchange (after
    /// [`ModelExchange::start_model_exchange`]) to EventMode.
    pub fn exit_initialization_mode_me(&mut self) -> fmi2Status {
        self.exit_initialization_with(Some(M::start_model_exchange))
    }

    fn check_len(what: &str, n: usize, expected: usize, kind: &str) -> Res<()> {
        if n == expected {
            Ok(())
        } else {
            fail(format!("{what} = {n}, but this FMU has {expected} {kind}"))
        }
    }

    pub fn enter_event_mode(&mut self) -> fmi2Status {
        self.api("fmi2EnterEventMode", mask::ENTER_EVENT_MODE, |i| {
            i.require(Interface::ModelExchange, "fmi2EnterEventMode")?;
            i.state = State::EventMode;
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn new_discrete_states(&mut self, info: &mut fmi2EventInfo) -> fmi2Status {
        self.api("fmi2NewDiscreteStates", mask::NEW_DISCRETE_STATES, |i| {
            i.require(Interface::ModelExchange, "fmi2NewDiscreteStates")?;
            let before = i.cat_on(CAT_I_EVENTS).then(|| i.model.describe_discrete_state());
            let u: EventUpdate = i.model.new_discrete_states().map_err(model_fail)?;
            let b = |x: bool| if x { fmi2True } else { fmi2False };
            *info = fmi2EventInfo {
                newDiscreteStatesNeeded: b(u.new_discrete_states_needed),
                terminateSimulation: b(u.terminate_simulation),
                nominalsOfContinuousStatesChanged: b(u.nominals_of_continuous_states_changed),
                valuesOfContinuousStatesChanged: b(u.values_of_continuous_states_changed),
                nextEventTimeDefined: b(u.next_event_time.is_some()),
                nextEventTime: u.next_event_time.unwrap_or(0.0),
            };
            if let Some(before) = before {
                let after = i.model.describe_discrete_state();
                let msg = if before == after {
                    format!("fmi2NewDiscreteStates at t = {}: discrete state unchanged ({after})", i.model.time())
                } else {
                    format!("fmi2NewDiscreteStates at t = {}: {before} -> {after}", i.model.time())
                };
                i.log_at(CAT_I_EVENTS, fmi2Status::fmi2OK, &msg);
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn enter_continuous_time_mode(&mut self) -> fmi2Status {
        self.api("fmi2EnterContinuousTimeMode", mask::ENTER_CONTINUOUS_TIME_MODE, |i| {
            i.require(Interface::ModelExchange, "fmi2EnterContinuousTimeMode")?;
            i.state = State::ContinuousTimeMode;
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn completed_integrator_step(
        &mut self,
        _no_set_fmu_state_prior: bool,
        enter_event_mode: &mut fmi2Boolean,
        terminate_simulation: &mut fmi2Boolean,
    ) -> fmi2Status {
        self.api("fmi2CompletedIntegratorStep", mask::COMPLETED_INTEGRATOR_STEP, |i| {
            i.require(Interface::ModelExchange, "fmi2CompletedIntegratorStep")?;
            let enter = i.model.completed_integrator_step().map_err(model_fail)?;
            *enter_event_mode = if enter { fmi2True } else { fmi2False };
            *terminate_simulation = fmi2False;
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn set_time(&mut self, time: fmi2Real) -> fmi2Status {
        self.api("fmi2SetTime", mask::SET_TIME, |i| {
            i.require(Interface::ModelExchange, "fmi2SetTime")?;
            if !time.is_finite() {
                return fail(format!("time = {time} is not finite"));
            }
            i.model.set_time(time);
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn set_continuous_states(&mut self, x: &[fmi2Real]) -> fmi2Status {
        self.api("fmi2SetContinuousStates", mask::SET_CONTINUOUS_STATES, |i| {
            i.require(Interface::ModelExchange, "fmi2SetContinuousStates")?;
            Self::check_len("nx", x.len(), M::INFO.number_of_states(), "continuous states")?;
            if let Some(k) = x.iter().position(|v| !v.is_finite()) {
                return fail(format!("x[{k}] = {} is not finite", x[k]));
            }
            i.model.set_continuous_states(x).map_err(model_fail)?;
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn get_derivatives(&mut self, dx: &mut [fmi2Real]) -> fmi2Status {
        self.api("fmi2GetDerivatives", mask::GET_DERIVATIVES, |i| {
            i.require(Interface::ModelExchange, "fmi2GetDerivatives")?;
            Self::check_len("nx", dx.len(), M::INFO.number_of_states(), "continuous states")?;
            i.model.derivatives(dx).map_err(model_fail)?;
            if let Some(k) = dx.iter().position(|v| !v.is_finite()) {
                return fail(format!("derivative {k} = {} is not finite", dx[k]));
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn get_event_indicators(&mut self, z: &mut [fmi2Real]) -> fmi2Status {
        self.api("fmi2GetEventIndicators", mask::GET_EVENT_INDICATORS, |i| {
            i.require(Interface::ModelExchange, "fmi2GetEventIndicators")?;
            Self::check_len("ni", z.len(), M::INFO.number_of_event_indicators(), "event indicators")?;
            i.model.event_indicators(z).map_err(model_fail)?;
            if let Some(k) = z.iter().position(|v| !v.is_finite()) {
                return fail(format!("event indicator {k} = {} is not finite", z[k]));
            }
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn get_continuous_states(&mut self, x: &mut [fmi2Real]) -> fmi2Status {
        self.api("fmi2GetContinuousStates", mask::GET_CONTINUOUS_STATES, |i| {
            i.require(Interface::ModelExchange, "fmi2GetContinuousStates")?;
            Self::check_len("nx", x.len(), M::INFO.number_of_states(), "continuous states")?;
            i.model.continuous_states(x);
            Ok(fmi2Status::fmi2OK)
        })
    }

    pub fn get_nominals_of_continuous_states(&mut self, x: &mut [fmi2Real]) -> fmi2Status {
        self.api("fmi2GetNominalsOfContinuousStates", mask::GET_NOMINALS_OF_CONTINUOUS_STATES, |i| {
            i.require(Interface::ModelExchange, "fmi2GetNominalsOfContinuousStates")?;
            Self::check_len("nx", x.len(), M::INFO.number_of_states(), "continuous states")?;
            i.model.nominals(x);
            Ok(fmi2Status::fmi2OK)
        })
    }
}

impl<M> Tagged for Snapshot<M> {
    fn is_tagged(&self) -> bool {
        self.magic == SNAPSHOT_MAGIC
    }
    fn untag(&mut self) {
        // Volatile: the store must survive even though the memory is freed next.
        unsafe { std::ptr::write_volatile(&mut self.magic, 0) };
    }
}

/// A C string argument as `&str` (None for NULL or non-UTF-8).
///
/// # Safety
/// `p` NULL or a NUL-terminated string.
pub unsafe fn opt_str<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        CStr::from_ptr(p).to_str().ok()
    }
}
