//! The boundary between the generic FMI 2.0 layer and a model.
//!
//! Like Reference-FMUs' `model.c`, a model only fills in values and steps; it
//! knows nothing about C types, instance states or loggers. The layer knows
//! nothing about physics: it checks call sequences, pointers, value
//! references (against the model's table), causality/variability and declared
//! ranges, and forwards to these traits.
//!
//! - [`Model`]: what every FMU provides whatever its interface type: the
//!   description (table, GUID, log categories) as associated items, start
//!   values, initialization, get/set, the FMU state (serde).
//! - [`CoSimulation`]: one communication step.
//! - [`ModelExchange`]: continuous states, their derivatives, event
//!   indicators, the event update (fmi2NewDiscreteStates); the importer
//!   integrates. The common part (values, initialization, FMU state,
//!   directional derivatives) is the same [`Model`] for both.

use fmi2_description::{check_set, BaseType, ModelInfo, Value, Variable};
use serde::{de::DeserializeOwned, Serialize};

/// What a model reports when a call cannot be honoured. The FMI layer logs
/// the message and returns `fmi2Error` (or `fmi2Discard` for `Discard`).
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// The call is refused; the model state is unchanged.
    Error(String),
    /// The step could not be completed; the state is unchanged (fmi2Discard).
    Discard(String),
}

impl ModelError {
    pub fn message(&self) -> &str {
        match self {
            ModelError::Error(m) | ModelError::Discard(m) => m,
        }
    }
}

pub type ModelResult<T> = Result<T, ModelError>;

/// The error a model's getter returns for a value reference it does not
/// have with that base type (the generated `Vars::get` returns `None`).
pub fn unknown_value_reference(base: BaseType, vr: u32) -> ModelError {
    ModelError::Error(format!("unknown value reference {vr}: no {base:?} variable has it"))
}

/// What every FMU built from this layer provides.
///
/// Setting: the layer looks the variable up ([`Model::lookup`]), checks that
/// it may be set in the instance's state and that the value passes the
/// declaration (`fmi2_description::check_set`: finite, within min/max for
/// parameters), for every value of the call, and only then calls
/// [`Model::store`] for each. The provided `set_*` methods are the same
/// checks for Rust callers.
///
/// Getting: the getters receive the importer's value references as they are
/// and answer [`unknown_value_reference`] for one the model does not have
/// with that base type (the generated `Vars::get` gives `None`): one lookup
/// per value, in the model's own dispatch.
///
/// A model still returns `ModelError` for what only it can judge (a
/// combination of parameters, an output that cannot be computed).
///
/// The model's serde form is the FMU-state payload. A blob may come from
/// anywhere: after deserializing, the layer calls [`Model::check_restored`]
/// before the model is used (serde's own errors carry no message through
/// postcard, so the checks with messages belong there).
pub trait Model: Clone + Send + Serialize + DeserializeOwned + 'static {
    /// The model description: variables, units, log categories, names.
    const INFO: &'static ModelInfo;
    /// GUID of the modelDescription.xml this binary was built with
    /// (`fmi2_description::xml::build_script_guid`).
    const GUID: &'static str;

    /// The variable of a base type and value reference (the generated
    /// `lookup` of the model's declaration: one `match`).
    fn lookup(base: BaseType, vr: u32) -> Option<&'static Variable> {
        Self::INFO
            .variables
            .iter()
            .find(|v| v.value_reference == vr && v.kind.base_type() == base)
    }

    /// A model with every variable at its start value, time 0.
    fn new() -> Self;

    /// fmi2SetupExperiment (checked by the layer: finite start, stop >= start,
    /// tolerance finite and > 0 or absent).
    fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>, tolerance: Option<f64>);

    /// fmi2ExitInitializationMode: validate the parameters, compute the
    /// initial state from them. On error the model stays uninitialized.
    fn exit_initialization(&mut self) -> ModelResult<()>;

    /// True once `exit_initialization` succeeded.
    fn initialized(&self) -> bool;

    /// Current model time.
    fn time(&self) -> f64;

    /// Reals of `vrs` into `values` (same length). Computed values are
    /// brought up to date once per call (behind the model's own dirty
    /// check). The layer refuses any non-finite value the model returns.
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> ModelResult<()>;
    fn get_integer(&mut self, vr: u32) -> ModelResult<i32>;
    fn get_boolean(&mut self, vr: u32) -> ModelResult<bool>;
    fn get_string(&mut self, vr: u32) -> ModelResult<&str> {
        Err(ModelError::Error(format!("String value reference {vr} cannot be read")))
    }

    /// Store a value the layer (or [`Model::set_value`]) has checked
    /// against the declaration of `var`.
    fn store(&mut self, var: &'static Variable, value: Value) -> ModelResult<()>;

    /// Look up, check and store: the Rust form of fmi2Set* (without the
    /// instance-state rules, which belong to the layer).
    fn set_value(&mut self, base: BaseType, vr: u32, value: Value) -> ModelResult<()> {
        let var = Self::lookup(base, vr).ok_or_else(|| unknown_value_reference(base, vr))?;
        check_set(var, value).map_err(ModelError::Error)?;
        self.store(var, value)
    }
    fn set_real(&mut self, vr: u32, value: f64) -> ModelResult<()> {
        self.set_value(BaseType::Real, vr, Value::Real(value))
    }
    fn set_integer(&mut self, vr: u32, value: i32) -> ModelResult<()> {
        self.set_value(BaseType::Integer, vr, Value::Integer(value))
    }
    fn set_boolean(&mut self, vr: u32, value: bool) -> ModelResult<()> {
        self.set_value(BaseType::Boolean, vr, Value::Boolean(value))
    }
    fn set_string(&mut self, vr: u32, _value: &str) -> ModelResult<()> {
        Err(ModelError::Error(format!("String value reference {vr} cannot be set")))
    }

    /// fmi2GetDirectionalDerivative: `out[i] = Σ_j ∂unknowns[i]/∂knowns[j]
    /// seed[j]` at the current point, for `unknowns` outputs or state
    /// derivatives and `knowns` inputs or continuous states (the layer has
    /// checked the value references against the table, the lengths, and that
    /// the seeds are finite). Only called when the model's `INFO` says
    /// `provides_directional_derivative`.
    fn directional_derivative(
        &mut self,
        _unknowns: &[u32],
        _knowns: &[u32],
        _seed: &[f64],
        _out: &mut [f64],
    ) -> ModelResult<()> {
        Err(ModelError::Error("this FMU does not provide directional derivatives".into()))
    }

    /// fmi3GetAdjointDerivative: `out[j] = Σ_i seed[i] ∂unknowns[i]/∂knowns[j]`
    /// (the row vector `seedᵀ J`), for the same unknowns and knowns as
    /// [`Model::directional_derivative`] (checked by the layer likewise;
    /// `seed` has one entry per unknown, `out` one per known).
    ///
    /// Provided: exact, from the model's own directional derivatives, one
    /// column of `J` per known (a model with reverse-mode derivatives may
    /// override it).
    fn adjoint_derivative(&mut self, unknowns: &[u32], knowns: &[u32], seed: &[f64], out: &mut [f64]) -> ModelResult<()> {
        let mut column = vec![0.0; unknowns.len()];
        for (o, &known) in out.iter_mut().zip(knowns) {
            self.directional_derivative(unknowns, &[known], &[1.0], &mut column)?;
            *o = seed.iter().zip(&column).map(|(s, c)| s * c).sum();
        }
        Ok(())
    }

    /// Check a model just deserialized from an FMU state: every value
    /// against its declaration, whatever only the model knows. The message
    /// names what is wrong.
    fn check_restored(&self) -> ModelResult<()> {
        Ok(())
    }

    /// The complete model as a self-checking blob (the layer's envelope
    /// around the model's serde form), e.g. for tests and tools; the FMI
    /// functions use [`crate::serial`] directly.
    fn serialize_state(&self, out: &mut Vec<u8>) {
        crate::serial::seal(crate::serial::MODEL_MAGIC, Self::GUID, self, out);
    }

    /// Restore from [`Model::serialize_state`]'s bytes. On error the model is
    /// unchanged.
    fn deserialize_state(&mut self, bytes: &[u8]) -> ModelResult<()> {
        let m = crate::serial::open_as::<Self>(crate::serial::MODEL_MAGIC, Self::GUID, bytes)
            .map_err(|e| ModelError::Error(format!("cannot restore the model state: {e}")))?;
        m.check_restored()
            .map_err(|e| ModelError::Error(format!("cannot restore the model state: {}", e.message())))?;
        *self = m;
        Ok(())
    }
}

/// A Co-Simulation model: one communication step.
pub trait CoSimulation: Model {
    /// fmi2DoStep from `self.time()` to `self.time() + step` (the layer has
    /// checked that `step` is finite and > 0 and the communication point).
    /// On any error the state must be exactly as before the call;
    /// `ModelError::Discard` when the step failed but a smaller one may
    /// succeed (the instance stays usable).
    fn do_step(&mut self, step: f64) -> ModelResult<()>;
}

/// What fmi2NewDiscreteStates reports (fmi2EventInfo).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EventUpdate {
    /// Call fmi2NewDiscreteStates again (an event iteration).
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_of_continuous_states_changed: bool,
    /// The event changed the continuous states (the importer must read them).
    pub values_of_continuous_states_changed: bool,
    /// The next time event, if any.
    pub next_event_time: Option<f64>,
}

/// A Model Exchange model: the importer integrates the continuous states
/// (`INFO.number_of_states()` of them, in the order of the table's
/// derivative rows) and handles the events signalled by the
/// `INFO.number_of_event_indicators()` event indicators. The layer checks
/// the instance state, array lengths and finiteness before each call.
///
/// The right-hand side must be smooth between events: discrete modes are
/// changed only in [`ModelExchange::new_discrete_states`] (event mode).
pub trait ModelExchange: Model {
    /// fmi2ExitInitializationMode of a Model Exchange instance, after
    /// [`Model::exit_initialization`] succeeded: choose the discrete state at
    /// the initial point, refuse what Model Exchange cannot do.
    fn start_model_exchange(&mut self) -> ModelResult<()>;
    /// fmi2SetTime (finite).
    fn set_time(&mut self, time: f64);
    /// fmi2GetContinuousStates.
    fn continuous_states(&self, x: &mut [f64]);
    /// fmi2SetContinuousStates (finite values).
    fn set_continuous_states(&mut self, x: &[f64]) -> ModelResult<()>;
    /// fmi2GetDerivatives at the current time, states and inputs, with the
    /// current discrete state.
    fn derivatives(&mut self, dx: &mut [f64]) -> ModelResult<()>;
    /// fmi2GetEventIndicators: an event when one changes sign.
    fn event_indicators(&mut self, z: &mut [f64]) -> ModelResult<()>;
    /// fmi2GetNominalsOfContinuousStates (default 1).
    fn nominals(&self, x: &mut [f64]) {
        x.fill(1.0);
    }
    /// fmi2NewDiscreteStates: update the discrete state at the current point.
    fn new_discrete_states(&mut self) -> ModelResult<EventUpdate>;
    /// The discrete state in words (logged under `logEvents` by
    /// fmi2NewDiscreteStates when that category is on).
    fn describe_discrete_state(&self) -> String {
        String::new()
    }
    /// fmi2CompletedIntegratorStep: `Ok(true)` asks for event mode (step
    /// events). Default: never.
    fn completed_integrator_step(&mut self) -> ModelResult<bool> {
        Ok(false)
    }
}
