//! One FMI 3.0 instance: the model, the state machine, logging, the checks
//! of value references, values and call sequences. Generic over the model
//! (`M: Model`); the Co-Simulation functions need `M: CoSimulation`, the
//! Model Exchange ones `M: ModelExchange`. The interface type is chosen by
//! the instantiation function; a function of the other type is refused (by
//! its state mask, or in a shared state by [`Instance::require`]).
//!
//! Every FMI call goes through [`Instance::api`]: trace under `logAll`, the
//! state mask ("Illegal call sequence"), panic guard, error policy (an
//! fmi3Error leaves the instance in Terminated, FMI 3.0 §2.3.1).

use std::ffi::{CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use fmi2::serial::Setup;
use fmi2::snapshots::{Snapshots, Tagged};
use fmi2::{CoSimulation, Model, ModelError, ModelExchange, ModelResult};
use fmi2_description::{check_set, check_value, BaseType, Causality, Kind, Value, Variability, Variable};

use crate::serial;
use crate::state::{mask, Interface, Mask, State};
use crate::types::*;
use crate::vr::{self, Special};

pub const CAT_EVENTS: &str = "logEvents";
pub const CAT_WARNING: &str = "logStatusWarning";
pub const CAT_ERROR: &str = "logStatusError";
pub const CAT_ALL: &str = "logAll";

/// The layer's own log categories, in the order of `Instance::cats`.
pub const LAYER_CATEGORIES: [&str; 4] = [CAT_EVENTS, CAT_WARNING, CAT_ERROR, CAT_ALL];
const I_EVENTS: usize = 0;
const I_WARNING: usize = 1;
const I_ERROR: usize = 2;
const I_ALL: usize = 3;

const INSTANCE_MAGIC: u64 = 0x4649_4d33_494e_5354; // "FIM3INST"
const SNAPSHOT_MAGIC: u64 = 0x4649_4d33_534e_4150; // "FIM3SNAP"

/// Where log messages go.
pub enum Sink {
    /// The importer's logMessage callback.
    Callback { log: fmi3LogMessageCallback, env: fmi3InstanceEnvironment },
    /// logMessage was NULL: nothing can be reported.
    Nowhere,
    /// Kept in memory (Rust tests).
    Capture(Vec<LogRecord>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    pub status: fmi3Status,
    pub category: String,
    pub message: String,
}

/// Any text as a C string (interior NULs replaced).
pub fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "\u{FFFD}")).unwrap_or_default()
}

/// FMI 3.0 log messages reference variables as `#<vr>#`; a literal `#` is
/// written `##`.
pub fn escape_hashes(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains('#') {
        s.replace('#', "##").into()
    } else {
        s.into()
    }
}

/// Call a logMessage callback.
///
/// # Safety
/// `log` must be a valid fmi3LogMessageCallback.
pub unsafe fn call_log(log: fmi3LogMessageCallback, env: fmi3InstanceEnvironment, status: fmi3Status, category: &str, message: &str) {
    let cat = c_string(category);
    let msg = c_string(&escape_hashes(message));
    log(env, status, cat.as_ptr(), msg.as_ptr());
}

/// An FMI failure: logged under logStatusError, fmi3Error returned.
#[derive(Debug)]
pub struct Fail(pub String);

pub type Res<T = fmi3Status> = Result<T, Fail>;

pub(crate) fn fail<T>(msg: impl Into<String>) -> Res<T> {
    Err(Fail(msg.into()))
}

fn model_fail(e: ModelError) -> Fail {
    match e {
        ModelError::Error(m) | ModelError::Discard(m) => Fail(m),
    }
}

/// The Model Exchange side of a model, for the code generic over `Model`
/// (fmi3ExitInitializationMode, the event-indicator variables): present when
/// the model implements [`ModelExchange`].
pub struct MeHooks<M> {
    pub start: fn(&mut M) -> ModelResult<()>,
    pub event_indicators: fn(&mut M, &mut [f64]) -> ModelResult<()>,
}

impl<M> Clone for MeHooks<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for MeHooks<M> {}

impl<M: ModelExchange> MeHooks<M> {
    pub fn of() -> Self {
        MeHooks { start: M::start_model_exchange, event_indicators: M::event_indicators }
    }
}

/// An FMU state (fmi3FMUState): a copy of what makes the instance.
pub struct Snapshot<M> {
    magic: u64,
    pub model: M,
    pub state: State,
    pub setup: Setup,
}

/// How an instance was created (the arguments of fmi3Instantiate* that
/// matter after it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InstanceKind {
    pub interface: Interface,
    /// fmi3InstantiateCoSimulation's eventModeUsed (false for Model Exchange).
    pub event_mode_used: bool,
}

pub struct Instance<M: Model> {
    magic: u64,
    pub model: M,
    pub state: State,
    pub interface: Interface,
    pub event_mode_used: bool,
    /// The binary's own instantiation token (the FMU-state envelope's identity).
    token: &'static str,
    pub setup: Setup,
    pub resource_dir: Option<PathBuf>,
    /// A calibrated FMU's start values (`resources/start_values.toml`), set
    /// at instantiation and at every fmi3Reset.
    start_values: Vec<(&'static Variable, Value)>,
    sink: Sink,
    /// One bit per entry of the model's log categories.
    logging: u64,
    /// The layer's categories the model does not declare follow this.
    logging_rest: bool,
    cats: [Option<u32>; 4],
    me: Option<MeHooks<M>>,
    /// Strings of the last fmi3GetString (valid until the next one).
    strings: Vec<CString>,
    /// This instance's live FMU states (the FMI 2.0 layer's bookkeeping).
    fmu_states: Snapshots<Snapshot<M>>,
    /// Reused: serialized FMU states.
    blob: Vec<u8>,
    /// Reused: the event indicators behind their variables.
    indicators: Vec<f64>,
}

fn category_bit<M: Model>(name: &str) -> Option<u32> {
    M::INFO.log_categories.iter().position(|(n, _)| *n == name).map(|i| i as u32)
}

/// The FMI 3.0 type name of a table variable.
pub fn type_name(v: &Variable) -> &'static str {
    match v.kind {
        Kind::Real { .. } => "Float64",
        Kind::Integer { .. } if v.enumeration.is_some() => "Enumeration",
        Kind::Integer { .. } => "Int32",
        Kind::Boolean { .. } => "Boolean",
        Kind::String { .. } => "String",
    }
}

/// The FMI 3.0 variable types, as the getters and setters name them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    Float32,
    Float64,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
    String,
    Binary,
    Clock,
}

impl Ty {
    pub fn name(self) -> &'static str {
        match self {
            Ty::Float32 => "Float32",
            Ty::Float64 => "Float64",
            Ty::Int8 => "Int8",
            Ty::UInt8 => "UInt8",
            Ty::Int16 => "Int16",
            Ty::UInt16 => "UInt16",
            Ty::Int32 => "Int32",
            Ty::UInt32 => "UInt32",
            Ty::Int64 => "Int64",
            Ty::UInt64 => "UInt64",
            Ty::Boolean => "Boolean",
            Ty::String => "String",
            Ty::Binary => "Binary",
            Ty::Clock => "Clock",
        }
    }
}

impl<M: Model> Instance<M> {
    /// A new instance (start values, state Instantiated). `me`: the model's
    /// Model Exchange side (required for a Model Exchange instance).
    pub fn new(sink: Sink, logging_on: bool, kind: InstanceKind, token: &'static str, me: Option<MeHooks<M>>) -> Self {
        let n = M::INFO.log_categories.len().min(64);
        let all = if n == 64 { u64::MAX } else { (1u64 << n) - 1 };
        Instance {
            magic: INSTANCE_MAGIC,
            model: M::new(),
            state: State::Instantiated,
            interface: kind.interface,
            event_mode_used: kind.event_mode_used && kind.interface == Interface::CoSimulation,
            token,
            setup: Setup::default(),
            resource_dir: None,
            start_values: Vec::new(),
            sink,
            logging: if logging_on { all } else { 0 },
            logging_rest: logging_on,
            cats: LAYER_CATEGORIES.map(category_bit::<M>),
            me,
            strings: Vec::new(),
            fmu_states: Snapshots::new("FMUState"),
            blob: Vec::new(),
            indicators: vec![0.0; M::INFO.number_of_event_indicators()],
        }
    }

    pub fn is_valid(&self) -> bool {
        self.magic == INSTANCE_MAGIC
    }

    /// Mark as freed (before drop).
    pub fn invalidate(&mut self) {
        // Volatile: the store must survive even though the memory is freed next.
        unsafe { std::ptr::write_volatile(&mut self.magic, 0) };
    }

    pub fn token(&self) -> &'static str {
        self.token
    }

    /// Number of live FMU states of this instance.
    pub fn fmu_states_live(&self) -> usize {
        self.fmu_states.len()
    }

    fn cat_on(&self, i: usize) -> bool {
        match self.cats[i] {
            Some(b) => self.logging & (1 << b) != 0,
            None => self.logging_rest,
        }
    }

    /// Is logging on for `category`?
    pub fn log_enabled(&self, category: &str) -> bool {
        match LAYER_CATEGORIES.iter().position(|c| *c == category) {
            Some(i) => self.cat_on(i),
            None => match category_bit::<M>(category) {
                Some(b) => self.logging & (1 << b) != 0,
                None => self.logging_rest,
            },
        }
    }

    fn log_at(&mut self, cat: usize, status: fmi3Status, message: &str) {
        if self.cat_on(cat) {
            self.emit(status, LAYER_CATEGORIES[cat], message);
        }
    }

    pub fn log(&mut self, status: fmi3Status, category: &str, message: &str) {
        if self.log_enabled(category) {
            self.emit(status, category, message);
        }
    }

    fn emit(&mut self, status: fmi3Status, category: &str, message: &str) {
        match &mut self.sink {
            Sink::Callback { log, env } => unsafe { call_log(*log, *env, status, category, message) },
            Sink::Nowhere => {}
            Sink::Capture(v) => v.push(LogRecord { status, category: category.into(), message: message.into() }),
        }
    }

    /// Messages kept by a `Sink::Capture`.
    pub fn captured(&self) -> &[LogRecord] {
        match &self.sink {
            Sink::Capture(v) => v,
            _ => &[],
        }
    }

    /// Run one FMI call: trace, state check, panic guard, error policy.
    pub fn api(&mut self, func: &str, allowed: Mask, body: impl FnOnce(&mut Self) -> Res) -> fmi3Status {
        if self.cat_on(I_ALL) {
            let msg = format!("{func} (instance state {})", self.state);
            self.log_at(I_ALL, fmi3Status::fmi3OK, &msg);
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

    /// Log an error; the instance goes to Terminated (FMI 3.0 §2.3.1).
    fn error(&mut self, message: &str) -> fmi3Status {
        self.state = State::Terminated;
        // The logger is foreign code; a panic in our formatting must not escape.
        let _ = catch_unwind(AssertUnwindSafe(|| self.log_at(I_ERROR, fmi3Status::fmi3Error, message)));
        fmi3Status::fmi3Error
    }

    fn warn(&mut self, status: fmi3Status, message: &str) {
        self.log_at(I_WARNING, status, message);
    }

    /// Refuse a function of the other interface type (inside a function's
    /// body, after its state mask).
    pub fn require(&self, interface: Interface, func: &str) -> Res<()> {
        if self.interface == interface {
            Ok(())
        } else {
            fail(format!(
                "{func} is a {interface} function; this instance was created with {}",
                self.interface.instantiate_function()
            ))
        }
    }

    /// A function this FMU does not provide: fmi3Error with `why` (after the
    /// state mask, so that a wrong state is still reported as such).
    pub fn unsupported(&mut self, func: &str, allowed: Mask, why: &str) -> fmi3Status {
        self.api(func, allowed, |_| fail(why.to_string()))
    }

    // ---- common functions -------------------------------------------------

    pub fn set_debug_logging(&mut self, logging_on: bool, categories: &[&str]) -> fmi3Status {
        self.api("fmi3SetDebugLogging", mask::ANY, |i| {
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
                i.logging_rest = logging_on;
            }
            if logging_on {
                i.logging |= bits;
            } else {
                i.logging &= !bits;
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// Make `values` this instance's start values (already checked) and set them.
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

    /// The start values over the model's defaults (empty for a plain FMU).
    pub fn start_values(&self) -> &[(&'static Variable, Value)] {
        &self.start_values
    }

    /// fmi3EnterInitializationMode: the experiment (checked as FMI 2.0's
    /// fmi2SetupExperiment was) and the state change.
    pub fn enter_initialization_mode(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> fmi3Status {
        self.api("fmi3EnterInitializationMode", mask::ENTER_INITIALIZATION_MODE, |i| {
            if !start.is_finite() {
                return fail(format!("startTime = {start} is not finite"));
            }
            if let Some(stop) = stop {
                if !(stop.is_finite() && stop >= start) {
                    return fail(format!("stopTime = {stop} must be finite and >= startTime = {start}"));
                }
            }
            let mut status = fmi3Status::fmi3OK;
            let tolerance = match tolerance {
                Some(tol) if !(tol.is_finite() && tol > 0.0) => {
                    let msg = format!("fmi3EnterInitializationMode: tolerance = {tol} is not finite and > 0, ignored");
                    i.warn(fmi3Status::fmi3Warning, &msg);
                    status = fmi3Status::fmi3Warning;
                    None
                }
                t => t,
            };
            i.setup = Setup { start_time: start, stop_time: stop, tolerance };
            i.model.setup_experiment(start, stop, tolerance);
            i.state = State::InitializationMode;
            Ok(status)
        })
    }

    /// fmi3ExitInitializationMode: Model Exchange to EventMode (after the
    /// model's `start_model_exchange`), Co-Simulation to EventMode when the
    /// importer uses it, else StepMode.
    pub fn exit_initialization_mode(&mut self) -> fmi3Status {
        self.api("fmi3ExitInitializationMode", mask::EXIT_INITIALIZATION_MODE, |i| {
            let start = match (i.interface, i.me) {
                (Interface::ModelExchange, None) => {
                    return fail("internal error: a Model Exchange instance of a model without Model Exchange")
                }
                (Interface::ModelExchange, Some(h)) => Some(h.start),
                (Interface::CoSimulation, _) => None,
            };
            i.model.exit_initialization().map_err(model_fail)?;
            if let Some(start) = start {
                start(&mut i.model).map_err(model_fail)?;
            }
            i.state = match i.interface {
                Interface::ModelExchange => State::EventMode,
                Interface::CoSimulation if i.event_mode_used => State::EventMode,
                Interface::CoSimulation => State::StepMode,
            };
            if i.cat_on(I_EVENTS) {
                let msg = format!("initialized at t = {} ({})", i.model.time(), i.state);
                i.log_at(I_EVENTS, fmi3Status::fmi3OK, &msg);
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// fmi3EnterEventMode: Model Exchange from ContinuousTimeMode,
    /// Co-Simulation (with eventModeUsed) from StepMode.
    pub fn enter_event_mode(&mut self) -> fmi3Status {
        self.api("fmi3EnterEventMode", mask::ENTER_EVENT_MODE, |i| {
            if i.interface == Interface::CoSimulation && !i.event_mode_used {
                return fail(
                    "this instance does not use Event Mode (fmi3InstantiateCoSimulation was called with \
                     eventModeUsed = false)",
                );
            }
            i.state = State::EventMode;
            Ok(fmi3Status::fmi3OK)
        })
    }

    pub fn terminate(&mut self) -> fmi3Status {
        self.api("fmi3Terminate", mask::TERMINATE, |i| {
            i.state = State::Terminated;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// Back to the state after instantiation: a fresh model with the start
    /// values, no experiment. Logging settings are kept.
    pub fn reset(&mut self) -> fmi3Status {
        self.api("fmi3Reset", mask::ANY, |i| {
            i.model = M::new();
            i.apply_start_values().map_err(Fail)?;
            i.setup = Setup::default();
            i.strings.clear();
            i.state = State::Instantiated;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// fmi3EnterConfigurationMode: this FMU has no structural parameters.
    pub fn enter_configuration_mode(&mut self) -> fmi3Status {
        self.unsupported(
            "fmi3EnterConfigurationMode",
            mask::ENTER_CONFIGURATION_MODE,
            "this FMU has no structural parameters (there is no Configuration Mode to enter)",
        )
    }

    /// fmi3UpdateDiscreteStates of a Co-Simulation instance in Event Mode:
    /// the model has no discrete state the importer can see there.
    fn update_discrete_states_cs(&mut self, out: &mut DiscreteUpdate) -> Res {
        *out = DiscreteUpdate::default();
        Ok(fmi3Status::fmi3OK)
    }

    // ---- getters and setters ----------------------------------------------

    /// What `vr` is, for messages ("the Float64 X", "not a variable").
    pub fn describe(vr: fmi3ValueReference) -> String {
        if let Some(s) = vr::special::<M>(vr) {
            return match s {
                Special::Time => format!("value reference {vr} is the Float64 time (the independent variable)"),
                Special::EventIndicator(k) => format!("value reference {vr} is the Float64 event indicator {}", k + 1),
            };
        }
        match M::INFO.variables.iter().find(|v| v.value_reference == vr) {
            Some(v) => format!("value reference {vr} is the {} {}", type_name(v), v.name),
            None => format!("value reference {vr} is not a variable of this FMU"),
        }
    }

    fn no_such(ty: Ty, vr: fmi3ValueReference) -> Fail {
        Fail(format!("{}: no {} variable has value reference {vr}", Self::describe(vr), ty.name()))
    }

    /// The table variable of `vr` if it has the FMI 3.0 type `ty`.
    fn lookup(ty: Ty, vr: fmi3ValueReference) -> Res<&'static Variable> {
        let base = match ty {
            Ty::Float64 => BaseType::Real,
            Ty::Int32 | Ty::Int64 => BaseType::Integer,
            Ty::Boolean => BaseType::Boolean,
            Ty::String => BaseType::String,
            _ => return Err(Self::no_such(ty, vr)),
        };
        match M::lookup(base, vr) {
            Some(v) if base != BaseType::Integer || (ty == Ty::Int64) == v.enumeration.is_some() => Ok(v),
            _ => Err(Self::no_such(ty, vr)),
        }
    }

    fn check_n_values(n_vr: usize, n_values: usize) -> Res<()> {
        if n_vr == n_values {
            Ok(())
        } else {
            fail(format!(
                "nValues = {n_values}, but the {n_vr} value references are scalars: {n_vr} values expected"
            ))
        }
    }

    /// The value of a layer variable (time, an event indicator).
    fn get_special(&mut self, s: Special, fresh: &mut bool) -> Res<f64> {
        match s {
            Special::Time => Ok(self.model.time()),
            Special::EventIndicator(k) => {
                let Some(h) = self.me else {
                    return fail("this model has no event indicators");
                };
                if !*fresh {
                    (h.event_indicators)(&mut self.model, &mut self.indicators).map_err(model_fail)?;
                    *fresh = true;
                }
                Ok(self.indicators[k])
            }
        }
    }

    /// fmi3GetFloat64: the table's Reals through the model (one refresh of
    /// what it computes per call), time and the event indicators through the
    /// layer. No non-finite value leaves with fmi3OK.
    pub fn get_float64(&mut self, vrs: &[fmi3ValueReference], out: &mut [fmi3Float64]) -> fmi3Status {
        self.api("fmi3GetFloat64", mask::GET, |i| {
            Self::check_n_values(vrs.len(), out.len())?;
            let mut fresh = false;
            let mut run = 0;
            for k in 0..=vrs.len() {
                let special = vrs.get(k).and_then(|&r| vr::special::<M>(r));
                if k < vrs.len() && special.is_none() {
                    Self::lookup(Ty::Float64, vrs[k])?;
                    continue;
                }
                if run < k {
                    i.model.get_real(&vrs[run..k], &mut out[run..k]).map_err(model_fail)?;
                }
                if let Some(s) = special {
                    out[k] = i.get_special(s, &mut fresh)?;
                }
                run = k + 1;
            }
            if let Some(k) = out.iter().position(|x| !x.is_finite()) {
                let name = M::lookup(BaseType::Real, vrs[k]).map_or("?", |v| v.name);
                return fail(format!("{name} = {} is not finite (not computable in this state)", out[k]));
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// The scalar getters' one pattern: nValues checked, every value reference
    /// looked up as `ty` before any is read, then each read by `read`.
    fn get_each<T>(
        &mut self,
        func: &str,
        ty: Ty,
        vrs: &[fmi3ValueReference],
        out: &mut [T],
        read: impl Fn(&mut M, fmi3ValueReference) -> ModelResult<T>,
    ) -> fmi3Status {
        self.api(func, mask::GET, |i| {
            Self::check_n_values(vrs.len(), out.len())?;
            for &r in vrs {
                Self::lookup(ty, r)?;
            }
            for (o, &r) in out.iter_mut().zip(vrs) {
                *o = read(&mut i.model, r).map_err(model_fail)?;
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    pub fn get_int32(&mut self, vrs: &[fmi3ValueReference], out: &mut [fmi3Int32]) -> fmi3Status {
        self.get_each("fmi3GetInt32", Ty::Int32, vrs, out, |m, r| m.get_integer(r))
    }

    /// fmi3GetInt64: the enumerations (FMI 3.0 reads and writes them as Int64).
    pub fn get_int64(&mut self, vrs: &[fmi3ValueReference], out: &mut [fmi3Int64]) -> fmi3Status {
        self.get_each("fmi3GetInt64", Ty::Int64, vrs, out, |m, r| m.get_integer(r).map(i64::from))
    }

    pub fn get_boolean(&mut self, vrs: &[fmi3ValueReference], out: &mut [fmi3Boolean]) -> fmi3Status {
        self.get_each("fmi3GetBoolean", Ty::Boolean, vrs, out, |m, r| {
            m.get_boolean(r).map(|b| if b { fmi3True } else { fmi3False })
        })
    }

    /// The returned pointers stay valid until the next fmi3GetString, Reset
    /// or FreeInstance of this instance.
    pub fn get_string(&mut self, vrs: &[fmi3ValueReference], out: &mut [fmi3String]) -> fmi3Status {
        self.api("fmi3GetString", mask::GET, |i| {
            Self::check_n_values(vrs.len(), out.len())?;
            for &r in vrs {
                Self::lookup(Ty::String, r)?;
            }
            i.strings.clear();
            for &r in vrs {
                let s = c_string(i.model.get_string(r).map_err(model_fail)?);
                i.strings.push(s);
            }
            for (o, s) in out.iter_mut().zip(&i.strings) {
                *o = s.as_ptr();
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// A getter of a type no variable of this FMU has (Float32, the other
    /// integer types, Binary): only an empty call succeeds.
    pub fn get_none(&mut self, ty: Ty, vrs: &[fmi3ValueReference], n_values: usize) -> fmi3Status {
        let func = format!("fmi3Get{}", ty.name());
        self.api(&func, mask::GET, |_| {
            if let Some(&r) = vrs.first() {
                return Err(Self::no_such(ty, r));
            }
            Self::check_n_values(0, n_values)?;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// May `v` be set to `x` now? The state's rules (FMI 3.0 §2.3, §3.2,
    /// §4.2): before initialization inputs and parameters; in Event Mode and
    /// Step Mode inputs and tunable parameters; in Continuous-Time Mode
    /// continuous inputs; a Model Exchange instance's continuous states in
    /// Event Mode and Continuous-Time Mode (what fmi3SetContinuousStates
    /// does; a superset in Event Mode, as the FMI 2.0 layer). Then the
    /// declaration (finite, parameters within min/max).
    fn check_set_value(&self, v: &Variable, x: Value) -> Res<()> {
        let initialized = !matches!(self.state, State::Instantiated | State::InitializationMode);
        if initialized && self.interface == Interface::ModelExchange && M::INFO.is_state(v.value_reference) {
            return check_value(v, x).map_err(Fail);
        }
        if self.state == State::ContinuousTimeMode
            && !(v.causality == Causality::Input && v.variability == Variability::Continuous)
        {
            return fail(format!(
                "Illegal call sequence: {} (value reference {}) cannot be set in ContinuousTimeMode \
                 (only continuous inputs and continuous states)",
                v.name, v.value_reference
            ));
        }
        if initialized && v.causality == Causality::Parameter && v.variability != Variability::Tunable {
            return fail(format!(
                "Illegal call sequence: {} (value reference {}) is a fixed parameter and cannot be set after \
                 initialization",
                v.name, v.value_reference
            ));
        }
        check_set(v, x).map_err(Fail)
    }

    /// A setter's value references, checked before anything is applied: a
    /// layer variable (time, event indicators) cannot be set.
    fn settable(ty: Ty, r: fmi3ValueReference) -> Res<&'static Variable> {
        if let Some(s) = vr::special::<M>(r) {
            return fail(match s {
                Special::Time => format!("time (value reference {r}) is the independent variable and cannot be set"),
                Special::EventIndicator(k) => {
                    format!("event indicator {} (value reference {r}) is computed by the FMU and cannot be set", k + 1)
                }
            });
        }
        Self::lookup(ty, r)
    }

    /// Values converted one at a time (no allocation for the usual short calls).
    fn set_with<X: Copy>(
        &mut self,
        func: &str,
        allowed: Mask,
        ty: Ty,
        vrs: &[fmi3ValueReference],
        values: &[X],
        conv: impl Fn(&'static Variable, X) -> Res<Value>,
    ) -> fmi3Status {
        self.api(func, allowed, |i| {
            Self::check_n_values(vrs.len(), values.len())?;
            for (&r, &x) in vrs.iter().zip(values) {
                let v = Self::settable(ty, r)?;
                i.check_set_value(v, conv(v, x)?)?;
            }
            for (&r, &x) in vrs.iter().zip(values) {
                let v = Self::settable(ty, r)?;
                i.model.store(v, conv(v, x)?).map_err(model_fail)?;
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    pub fn set_float64(&mut self, vrs: &[fmi3ValueReference], values: &[fmi3Float64]) -> fmi3Status {
        self.set_with("fmi3SetFloat64", mask::SET_FLOAT, Ty::Float64, vrs, values, |_, x| Ok(Value::Real(x)))
    }

    pub fn set_int32(&mut self, vrs: &[fmi3ValueReference], values: &[fmi3Int32]) -> fmi3Status {
        self.set_with("fmi3SetInt32", mask::SET_OTHER, Ty::Int32, vrs, values, |_, x| Ok(Value::Integer(x)))
    }

    /// fmi3SetInt64: the enumerations; a value outside Int32 cannot be one
    /// of their items.
    pub fn set_int64(&mut self, vrs: &[fmi3ValueReference], values: &[fmi3Int64]) -> fmi3Status {
        self.set_with("fmi3SetInt64", mask::SET_OTHER, Ty::Int64, vrs, values, |v, x| {
            i32::try_from(x).map(Value::Integer).map_err(|_| {
                Fail(format!("{} = {x} is not one of its declared values", v.name))
            })
        })
    }

    pub fn set_boolean(&mut self, vrs: &[fmi3ValueReference], values: &[fmi3Boolean]) -> fmi3Status {
        self.set_with("fmi3SetBoolean", mask::SET_OTHER, Ty::Boolean, vrs, values, |_, x| Ok(Value::Boolean(x != 0)))
    }

    /// `values`: the C strings, already read (None for NULL or not UTF-8).
    pub fn set_string(&mut self, vrs: &[fmi3ValueReference], values: &[Option<&str>]) -> fmi3Status {
        self.api("fmi3SetString", mask::SET_OTHER, |i| {
            Self::check_n_values(vrs.len(), values.len())?;
            for &r in vrs {
                let v = Self::settable(Ty::String, r)?;
                fmi2_description::check_settable(v).map_err(Fail)?;
            }
            for (&r, x) in vrs.iter().zip(values) {
                let Some(x) = x else {
                    return fail(format!("values[] for value reference {r} is NULL or not UTF-8"));
                };
                i.model.set_string(r, x).map_err(model_fail)?;
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// A setter of a type no variable of this FMU has.
    pub fn set_none(&mut self, ty: Ty, vrs: &[fmi3ValueReference], n_values: usize) -> fmi3Status {
        let func = format!("fmi3Set{}", ty.name());
        let allowed = if ty == Ty::Float32 { mask::SET_FLOAT } else { mask::SET_OTHER };
        self.api(&func, allowed, |_| {
            if let Some(&r) = vrs.first() {
                if vr::special::<M>(r).is_some() {
                    return Self::settable(ty, r).map(|_| fmi3Status::fmi3OK);
                }
                return Err(Self::no_such(ty, r));
            }
            Self::check_n_values(0, n_values)?;
            Ok(fmi3Status::fmi3OK)
        })
    }

    // ---- partial derivatives ------------------------------------------------

    /// The unknowns and knowns of a partial-derivative call: unknowns are
    /// outputs or state derivatives, knowns inputs or continuous states
    /// (what can be changed in the current state), all Float64.
    fn check_partials(unknowns: &[fmi3ValueReference], knowns: &[fmi3ValueReference], seed: &[f64]) -> Res<()> {
        if !M::INFO.provides_directional_derivative {
            return fail("this FMU does not provide partial derivatives");
        }
        for &r in unknowns {
            let v = Self::lookup(Ty::Float64, r)?;
            if !(v.causality == Causality::Output || v.derivative_of.is_some()) {
                return fail(format!("unknowns: {} (value reference {r}) is not an output or a state derivative", v.name));
            }
        }
        for &r in knowns {
            let v = Self::lookup(Ty::Float64, r)?;
            if !(v.causality == Causality::Input || M::INFO.is_state(r)) {
                return fail(format!("knowns: {} (value reference {r}) is not an input or a continuous state", v.name));
            }
        }
        if let Some(k) = seed.iter().position(|x| !x.is_finite()) {
            return fail(format!("seed[{k}] = {} is not finite", seed[k]));
        }
        Ok(())
    }

    fn check_sensitivity(what: &[fmi3ValueReference], sensitivity: &[f64]) -> Res<()> {
        if let Some(k) = sensitivity.iter().position(|x| !x.is_finite()) {
            let name = M::lookup(BaseType::Real, what[k]).map_or("?", |v| v.name);
            return fail(format!("the derivative for {name} is not finite ({})", sensitivity[k]));
        }
        Ok(())
    }

    fn check_len(what: &str, n: usize, expected: usize, of: &str) -> Res<()> {
        if n == expected {
            Ok(())
        } else {
            fail(format!("{what} = {n}, but it must equal {of} = {expected} (every variable is a scalar)"))
        }
    }

    /// fmi3GetDirectionalDerivative: `sensitivity = J seed` (exact, the
    /// model's [`Model::directional_derivative`]).
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[fmi3ValueReference],
        knowns: &[fmi3ValueReference],
        seed: &[f64],
        sensitivity: &mut [f64],
    ) -> fmi3Status {
        self.api("fmi3GetDirectionalDerivative", mask::GET_DIRECTIONAL_DERIVATIVE, |i| {
            Self::check_len("nSeed", seed.len(), knowns.len(), "nKnowns")?;
            Self::check_len("nSensitivity", sensitivity.len(), unknowns.len(), "nUnknowns")?;
            Self::check_partials(unknowns, knowns, seed)?;
            i.model.directional_derivative(unknowns, knowns, seed, sensitivity).map_err(model_fail)?;
            Self::check_sensitivity(unknowns, sensitivity)?;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// fmi3GetAdjointDerivative: `sensitivityᵀ = seedᵀ J` (exact, the
    /// model's [`Model::adjoint_derivative`]).
    pub fn get_adjoint_derivative(
        &mut self,
        unknowns: &[fmi3ValueReference],
        knowns: &[fmi3ValueReference],
        seed: &[f64],
        sensitivity: &mut [f64],
    ) -> fmi3Status {
        self.api("fmi3GetAdjointDerivative", mask::GET_ADJOINT_DERIVATIVE, |i| {
            Self::check_len("nSeed", seed.len(), unknowns.len(), "nUnknowns")?;
            Self::check_len("nSensitivity", sensitivity.len(), knowns.len(), "nKnowns")?;
            Self::check_partials(unknowns, knowns, seed)?;
            i.model.adjoint_derivative(unknowns, knowns, seed, sensitivity).map_err(model_fail)?;
            Self::check_sensitivity(knowns, sensitivity)?;
            Ok(fmi3Status::fmi3OK)
        })
    }

    // ---- FMU state ----------------------------------------------------------

    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot { magic: SNAPSHOT_MAGIC, model: self.model.clone(), state: self.state, setup: self.setup }
    }

    /// fmi3GetFMUState. `*slot` NULL: a new state; else one of this
    /// instance's, overwritten in place.
    ///
    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn get_fmu_state(&mut self, slot: *mut fmi3FMUState) -> fmi3Status {
        self.api("fmi3GetFMUState", mask::ANY, |i| {
            let (model, state, setup) = (&i.model, i.state, i.setup);
            let make = || Snapshot { magic: SNAPSHOT_MAGIC, model: model.clone(), state, setup };
            let update = |snap: &mut Snapshot<M>| {
                snap.model.clone_from(model);
                snap.state = state;
                snap.setup = setup;
            };
            i.fmu_states.save(slot, make, update).map_err(Fail)?;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// # Safety
    /// `state` is only dereferenced if it is a live state of this instance.
    pub unsafe fn set_fmu_state(&mut self, state: fmi3FMUState) -> fmi3Status {
        self.api("fmi3SetFMUState", mask::ANY, |i| {
            let snap = i.fmu_states.get(state).map_err(Fail)?;
            i.model.clone_from(&snap.model);
            i.state = snap.state;
            i.setup = snap.setup;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn free_fmu_state(&mut self, slot: *mut fmi3FMUState) -> fmi3Status {
        self.api("fmi3FreeFMUState", mask::ANY, |i| {
            i.fmu_states.release(slot).map_err(Fail)?;
            Ok(fmi3Status::fmi3OK)
        })
    }

    unsafe fn encode(&mut self, state: fmi3FMUState) -> Res<()> {
        let snap = self.fmu_states.get(state).map_err(Fail)?;
        let (interface, emu) = (self.interface, self.event_mode_used);
        serial::encode(self.token, snap.state, interface, emu, &snap.setup, &snap.model, &mut self.blob);
        Ok(())
    }

    /// # Safety
    /// `size` must be NULL or valid for writes.
    pub unsafe fn serialized_fmu_state_size(&mut self, state: fmi3FMUState, size: *mut usize) -> fmi3Status {
        self.api("fmi3SerializedFMUStateSize", mask::ANY, |i| {
            if size.is_null() {
                return fail("size is NULL");
            }
            i.encode(state)?;
            *size = i.blob.len();
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// # Safety
    /// `out` must be NULL or valid for `size` bytes of writes.
    pub unsafe fn serialize_fmu_state(&mut self, state: fmi3FMUState, out: *mut fmi3Byte, size: usize) -> fmi3Status {
        self.api("fmi3SerializeFMUState", mask::ANY, |i| {
            i.encode(state)?;
            let n = i.blob.len();
            if size != n {
                return fail(format!("size = {size}, but fmi3SerializedFMUStateSize says {n}"));
            }
            if out.is_null() {
                return fail("serializedState is NULL");
            }
            std::ptr::copy_nonoverlapping(i.blob.as_ptr(), out, n);
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// A blob into a new FMU state (or into `*slot`). A bad blob leaves
    /// `*slot` and the instance as they were.
    ///
    /// # Safety
    /// `slot` must be NULL or valid for reads and writes.
    pub unsafe fn deserialize_fmu_state(&mut self, bytes: &[u8], slot: *mut fmi3FMUState) -> fmi3Status {
        self.api("fmi3DeserializeFMUState", mask::ANY, |i| {
            if slot.is_null() {
                return fail("FMUState is NULL");
            }
            let d = serial::decode::<M>(i.token, bytes, M::initialized).map_err(Fail)?;
            if (d.interface, d.event_mode_used) != (i.interface, i.event_mode_used) {
                return fail(format!(
                    "serialized FMU state is of a {} instance{}, this instance is {}{}",
                    d.interface,
                    if d.event_mode_used { " with Event Mode" } else { "" },
                    i.interface,
                    if i.event_mode_used { " with Event Mode" } else { "" }
                ));
            }
            d.model.check_restored().map_err(|e| Fail(format!("serialized FMU state is not valid: {}", e.message())))?;
            if (*slot).is_null() {
                let snap = Snapshot { magic: SNAPSHOT_MAGIC, model: d.model, state: d.state, setup: d.setup };
                i.fmu_states.store(slot, snap);
            } else {
                let snap = i.fmu_states.get(*slot).map_err(Fail)?;
                snap.model = d.model;
                snap.state = d.state;
                snap.setup = d.setup;
            }
            Ok(fmi3Status::fmi3OK)
        })
    }
}

/// What fmi3UpdateDiscreteStates reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DiscreteUpdate {
    pub discrete_states_need_update: bool,
    pub terminate_simulation: bool,
    pub nominals_of_continuous_states_changed: bool,
    pub values_of_continuous_states_changed: bool,
    pub next_event_time: Option<f64>,
}

// ---- co-simulation --------------------------------------------------------------

/// What fmi3DoStep reports besides its status.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepResult {
    pub event_handling_needed: bool,
    pub terminate_simulation: bool,
    pub early_return: bool,
    pub last_successful_time: f64,
}

impl<M: CoSimulation> Instance<M> {
    /// Tolerance when comparing a communication point with the instance time.
    pub fn time_tolerance(t: f64) -> f64 {
        1e-9 * t.abs().max(1.0)
    }

    /// fmi3DoStep. A failed step that a smaller one may get through returns
    /// fmi3Discard, the instance stays in Step Mode at the start of the step
    /// (`last_successful_time`), FMI 3.0 §2.2.3 ("the FMU is in the same state
    /// as before the call"). This FMU never returns early nor asks for event
    /// handling.
    pub fn do_step(&mut self, current: f64, step: f64, out: &mut StepResult) -> fmi3Status {
        self.api("fmi3DoStep", mask::DO_STEP, |i| {
            i.require(Interface::CoSimulation, "fmi3DoStep")?;
            let t = i.model.time();
            *out = StepResult { last_successful_time: t, ..StepResult::default() };
            if !current.is_finite() {
                return fail(format!("currentCommunicationPoint = {current} is not finite"));
            }
            if !(step.is_finite() && step > 0.0) {
                return fail(format!("communicationStepSize = {step} must be finite and > 0"));
            }
            if (current - t).abs() > Self::time_tolerance(t) {
                return fail(format!(
                    "currentCommunicationPoint = {current} differs from the instance time {t} \
                     (use fmi3SetFMUState to go back in time)"
                ));
            }
            if let Some(stop) = i.setup.stop_time {
                if current + step > stop + Self::time_tolerance(stop) {
                    return fail(format!(
                        "step from {current} by {step} ends after stopTime = {stop} of fmi3EnterInitializationMode"
                    ));
                }
            }
            match i.model.do_step(step) {
                Ok(()) => {
                    out.last_successful_time = i.model.time();
                    Ok(fmi3Status::fmi3OK)
                }
                Err(ModelError::Error(m)) => fail(m),
                Err(ModelError::Discard(m)) => {
                    let msg = format!(
                        "fmi3DoStep: step from {current} by {step} discarded, the instance stays at t = {t} \
                         (retry with a smaller step, or fmi3SetFMUState/fmi3Reset): {m}"
                    );
                    i.warn(fmi3Status::fmi3Discard, &msg);
                    Ok(fmi3Status::fmi3Discard)
                }
            }
        })
    }

    /// fmi3EnterStepMode (Co-Simulation with Event Mode).
    pub fn enter_step_mode(&mut self) -> fmi3Status {
        self.api("fmi3EnterStepMode", mask::ENTER_STEP_MODE, |i| {
            i.require(Interface::CoSimulation, "fmi3EnterStepMode")?;
            i.state = State::StepMode;
            Ok(fmi3Status::fmi3OK)
        })
    }
}

// ---- model exchange -------------------------------------------------------------

impl<M: ModelExchange> Instance<M> {
    fn check_count(what: &str, n: usize, expected: usize, kind: &str) -> Res<()> {
        if n == expected {
            Ok(())
        } else {
            fail(format!("{what} = {n}, but this FMU has {expected} {kind}"))
        }
    }

    /// fmi3UpdateDiscreteStates: Model Exchange through the model's
    /// `new_discrete_states`; Co-Simulation in Event Mode: nothing to update.
    pub fn update_discrete_states(&mut self, out: &mut DiscreteUpdate) -> fmi3Status {
        self.api("fmi3UpdateDiscreteStates", mask::UPDATE_DISCRETE_STATES, |i| {
            if i.interface == Interface::CoSimulation {
                return i.update_discrete_states_cs(out);
            }
            let before = i.cat_on(I_EVENTS).then(|| i.model.describe_discrete_state());
            let u = i.model.new_discrete_states().map_err(model_fail)?;
            *out = DiscreteUpdate {
                discrete_states_need_update: u.new_discrete_states_needed,
                terminate_simulation: u.terminate_simulation,
                nominals_of_continuous_states_changed: u.nominals_of_continuous_states_changed,
                values_of_continuous_states_changed: u.values_of_continuous_states_changed,
                next_event_time: u.next_event_time,
            };
            if let Some(before) = before {
                let after = i.model.describe_discrete_state();
                let t = i.model.time();
                let msg = if before == after {
                    format!("fmi3UpdateDiscreteStates at t = {t}: discrete state unchanged ({after})")
                } else {
                    format!("fmi3UpdateDiscreteStates at t = {t}: {before} -> {after}")
                };
                i.log_at(I_EVENTS, fmi3Status::fmi3OK, &msg);
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    pub fn enter_continuous_time_mode(&mut self) -> fmi3Status {
        self.api("fmi3EnterContinuousTimeMode", mask::ENTER_CONTINUOUS_TIME_MODE, |i| {
            i.require(Interface::ModelExchange, "fmi3EnterContinuousTimeMode")?;
            i.state = State::ContinuousTimeMode;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// fmi3CompletedIntegratorStep (needsCompletedIntegratorStep="true"):
    /// passed to `ModelExchange::completed_integrator_step`, as the FMI 2.0
    /// layer passes fmi2CompletedIntegratorStep (the model marks the point as
    /// an integrator's step).
    pub fn completed_integrator_step(&mut self, enter_event_mode: &mut fmi3Boolean, terminate: &mut fmi3Boolean) -> fmi3Status {
        self.api("fmi3CompletedIntegratorStep", mask::COMPLETED_INTEGRATOR_STEP, |i| {
            i.require(Interface::ModelExchange, "fmi3CompletedIntegratorStep")?;
            let enter = i.model.completed_integrator_step().map_err(model_fail)?;
            *enter_event_mode = if enter { fmi3True } else { fmi3False };
            *terminate = fmi3False;
            Ok(fmi3Status::fmi3OK)
        })
    }

    pub fn set_time(&mut self, time: f64) -> fmi3Status {
        self.api("fmi3SetTime", mask::SET_TIME, |i| {
            i.require(Interface::ModelExchange, "fmi3SetTime")?;
            if !time.is_finite() {
                return fail(format!("time = {time} is not finite"));
            }
            i.model.set_time(time);
            Ok(fmi3Status::fmi3OK)
        })
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> fmi3Status {
        self.api("fmi3SetContinuousStates", mask::SET_CONTINUOUS_STATES, |i| {
            i.require(Interface::ModelExchange, "fmi3SetContinuousStates")?;
            Self::check_count("nContinuousStates", x.len(), M::INFO.number_of_states(), "continuous states")?;
            if let Some(k) = x.iter().position(|v| !v.is_finite()) {
                return fail(format!("continuousStates[{k}] = {} is not finite", x[k]));
            }
            i.model.set_continuous_states(x).map_err(model_fail)?;
            Ok(fmi3Status::fmi3OK)
        })
    }

    /// The four array getters of Model Exchange (derivatives, event
    /// indicators, states, nominals): the interface, the length, the model,
    /// no non-finite value with fmi3OK.
    fn me_array(
        &mut self,
        func: &'static str,
        out: &mut [f64],
        expected: usize,
        kind: &'static str,
        fill: impl FnOnce(&mut M, &mut [f64]) -> ModelResult<()>,
    ) -> fmi3Status {
        self.api(func, mask::GET_ME_VALUES, |i| {
            i.require(Interface::ModelExchange, func)?;
            Self::check_count("the array's length", out.len(), expected, kind)?;
            fill(&mut i.model, out).map_err(model_fail)?;
            if let Some(k) = out.iter().position(|v| !v.is_finite()) {
                return fail(format!("{kind}[{k}] = {} is not finite", out[k]));
            }
            Ok(fmi3Status::fmi3OK)
        })
    }

    pub fn get_continuous_state_derivatives(&mut self, dx: &mut [f64]) -> fmi3Status {
        let n = M::INFO.number_of_states();
        self.me_array("fmi3GetContinuousStateDerivatives", dx, n, "continuous states", |m, o| m.derivatives(o))
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> fmi3Status {
        let n = M::INFO.number_of_event_indicators();
        self.me_array("fmi3GetEventIndicators", z, n, "event indicators", |m, o| m.event_indicators(o))
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> fmi3Status {
        let n = M::INFO.number_of_states();
        self.me_array("fmi3GetContinuousStates", x, n, "continuous states", |m, o| {
            m.continuous_states(o);
            Ok(())
        })
    }

    pub fn get_nominals_of_continuous_states(&mut self, x: &mut [f64]) -> fmi3Status {
        let n = M::INFO.number_of_states();
        self.me_array("fmi3GetNominalsOfContinuousStates", x, n, "continuous states", |m, o| {
            m.nominals(o);
            Ok(())
        })
    }

    /// fmi3GetNumberOfContinuousStates / fmi3GetNumberOfEventIndicators.
    pub fn get_number_of(&mut self, func: &'static str, out: &mut usize) -> fmi3Status {
        self.api(func, mask::ANY, |i| {
            i.require(Interface::ModelExchange, func)?;
            *out = if func.ends_with("EventIndicators") {
                M::INFO.number_of_event_indicators()
            } else {
                M::INFO.number_of_states()
            };
            Ok(fmi3Status::fmi3OK)
        })
    }
}

// ---- FMU-state bookkeeping ------------------------------------------------------

impl<M> Tagged for Snapshot<M> {
    fn is_tagged(&self) -> bool {
        self.magic == SNAPSHOT_MAGIC
    }
    fn untag(&mut self) {
        // Volatile: the store must survive even though the memory is freed next.
        unsafe { std::ptr::write_volatile(&mut self.magic, 0) };
    }
}

/// A C string argument as `&str` (None for NULL or not UTF-8).
///
/// # Safety
/// `p` NULL or a NUL-terminated string.
pub unsafe fn opt_str<'a>(p: *const std::ffi::c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        CStr::from_ptr(p).to_str().ok()
    }
}
