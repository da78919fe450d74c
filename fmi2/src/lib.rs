//! A generic FMI 2.0 layer (like Reference-FMUs' fmi2Functions.c +
//! cosimulation.c): written once, generic over the model traits of
//! [`model`]; a model crate exports the 34 `fmi2*` C functions of
//! Co-Simulation, or the 44 of Co-Simulation and Model Exchange, with one call
//! of [`export_fmi2!`]. Two models use it: the TrackedVehicle (crate
//! `tracked_vehicle`) and the trivial Feedthrough (crate `feedthrough`).
//!
//! - [`model`]: the traits a model implements ([`Model`], [`CoSimulation`]):
//!   its description (variable table, GUID, log categories) as associated
//!   items, values, initialization, FMU state (serde), the step.
//! - [`types`]: the C types of the standard, by hand.
//! - [`state`]: the state machine and the per-function masks of allowed states.
//! - [`instance`]: one instance: checks, logging, error policy, FMU states.
//! - [`registry`]: the live-instance set every component pointer is checked against.
//! - [`serial`]: the byte format of serialized FMU states (postcard payload
//!   in a versioned, checksummed envelope).
//! - [`uri`]: fmuResourceLocation parsing (the `url` crate).
//! - [`ffi`]: the bodies of the exported functions and [`export_fmi2!`].
//!
//! # Call flow of one fmi2DoStep
//!
//! `fmi2DoStep` (generated in the model's crate) → [`ffi::do_step::<M>`]:
//! catch_unwind, the component looked up in [`registry`] (read lock) →
//! [`instance::Instance::do_step`] through [`instance::Instance::api`] (state
//! mask, trace under `logAll` if on, panic guard, error policy) → checks of
//! the communication point, step and stop time → [`CoSimulation::do_step`] of
//! the model → fmi2OK (StepComplete), fmi2Discard (StepFailed, message under
//! `logStatusWarning`) or fmi2Error (Error state, message under
//! `logStatusError`). No allocation on this path when it succeeds.
//!
//! # Decisions
//!
//! **Allowed calls** follow the table of FMI 2.0 §4.2.4 (the same as
//! Reference-FMUs' `MASK_fmi2*`), see [`state::mask`]. Two deliberate
//! supersets: fmi2Get{Real,Integer,Boolean,String} are also allowed in
//! Instantiated (start values / values computed from them), and fmi2DoStep is
//! also allowed in StepFailed (see fmi2Discard below). A call in a state its
//! mask excludes returns fmi2Error and logs `"<fn>: Illegal call sequence
//! (instance state is <S>)."` under `logStatusError`.
//!
//! **Component pointers** are looked up in the live-instance set
//! ([`registry`]) before any dereference: NULL, freed or foreign pointers
//! (another FMU, another model type, garbage) return fmi2Error without
//! touching memory (nothing can be logged: there is no trustworthy logger).
//! FMU-state pointers are checked the same way against the instance's list.
//!
//! **fmi2Error** (any cause: call sequence, bad argument, model error, panic)
//! moves the instance to the Error state, as the standard says the simulation
//! cannot continue with it. In Error only these work: getters,
//! fmi2SetDebugLogging, fmi2Reset, fmi2FreeInstance and the six FMU-state
//! functions. fmi2SetFMUstate restores the machine state stored with the FMU
//! state, so a state taken before the error resumes the simulation.
//!
//! **fmi2Discard** (FMI 2.0 §4.2.2: "the slave computed successfully only a
//! subinterval of the communication step"): a model returns
//! `ModelError::Discard` when a step failed but a smaller one may succeed
//! (the TrackedVehicle: step-size underflow, too many internal steps, a
//! non-finite solver state). The model keeps exactly its state at the start
//! of the step; the instance goes to StepFailed and logs the reason under
//! `logStatusWarning`. fmi2GetRealStatus(fmi2LastSuccessfulTime) gives that
//! time (the start of the failed step), fmi2GetBooleanStatus(fmi2Terminated)
//! false. The instance then accepts: getters and status queries, the FMU-state
//! functions (fmi2SetFMUstate of a state saved before the step, the
//! standard's way to redo a step), fmi2Reset, fmi2Terminate, fmi2FreeInstance,
//! fmi2SetDebugLogging, and, a superset like Reference-FMUs', fmi2DoStep
//! again from the same communication point (with a smaller step): since
//! nothing of the failed step was kept, that is the same as restoring the
//! state saved just before it. Setters are not accepted in StepFailed (the
//! standard's table). A successful step returns to StepComplete.
//!
//! **No asynchronous steps**: fmi2DoStep never returns fmi2Pending, so the
//! instance is never in StepInProgress and fmi2CancelStep is always an illegal
//! call sequence (fmi2Error). Status kinds that do not apply (fmi2DoStepStatus,
//! fmi2PendingStatus, all of fmi2GetIntegerStatus) return fmi2Discard, as the
//! standard prescribes for a status the slave cannot give, with a message
//! under `logStatusWarning`; the instance state does not change.
//!
//! **Values**: every value reference is looked up in the model's table
//! (generated `match`), every value checked against its declaration before
//! any is applied (one call sets all or nothing): Reals finite, parameters
//! within their declared min/max (the message names the variable and its
//! range), fixed parameters only before initialization. Inputs outside their
//! declared min/max are accepted (FMI 2.0 leaves that to the importer; the
//! range is the validated envelope). No getter returns a non-finite Real with
//! fmi2OK: such a value (e.g. a signal that cannot be computed from invalid
//! parameters before initialization) is an fmi2Error naming the variable.
//!
//! **FMU states** carry the model, the experiment setup and the machine
//! state. A serialized state is refused unless its envelope (magic, version,
//! GUID, length, checksum) and payload are valid: the instance state must be
//! one an instance can be in when fmi2GetFMUstate is called (never Fatal,
//! StepInProgress or StepCanceled) and consistent with the model (initialized
//! exactly in StepComplete/StepFailed/Terminated), the setup as
//! fmi2SetupExperiment would accept it, the model's values finite and within
//! their ranges.
//!
//! **Panics** in the model are caught in every exported function and
//! reported as fmi2Error (not fmi2Fatal: they concern one instance; Reset or
//! SetFMUstate replace the model). fmi2Fatal is never returned.
//!
//! **Logging**: messages go to the logger only if their category is on. At
//! fmi2Instantiate every category follows `loggingOn`, except
//! `logStatusError`, which is on from the start, so that the reason of every
//! fmi2Error reaches the importer by default; fmi2SetDebugLogging switches any
//! category (errors included) on or off, `nCategories = 0` meaning all; an
//! unknown category is an error. Every message is passed as the argument of a
//! `"%s"` format. fmi2Reset keeps the logging settings. Failures of
//! fmi2Instantiate are always logged (no instance, no settings yet).
//!
//! **fmi2SetupExperiment**: start time must be finite, a defined stop time
//! finite and >= start (else fmi2Error); a defined tolerance that is not
//! finite and > 0 is ignored with fmi2Warning. fmi2DoStep refuses (fmi2Error)
//! a step that is not finite and > 0, a communication point more than
//! 1e-9·max(1, |t|) away from the instance time, and a step ending after a
//! defined stop time (same tolerance).
//!
//! **Memory**: the FMU allocates with Rust's allocator; `allocateMemory` and
//! `freeMemory` may be NULL (canNotUseMemoryManagementFunctions="true").
//! fmi2FreeInstance frees in any state, including the FMU states the
//! importer did not free.
//!
//! # Model Exchange
//!
//! A second mode of the layer, not a copy: [`model::ModelExchange`] (number of
//! states from the table's `derivative_of` rows, event indicators from
//! `ModelInfo.model_exchange`; set_time, continuous states, derivatives,
//! event indicators, nominals, the event update), the ME states EventMode and
//! ContinuousTimeMode in [`state::State`] with the standard's masks in
//! [`state::mask`], the interface type chosen at fmi2Instantiate
//! ([`state::Interface`]; exit of initialization goes to EventMode), the ME
//! functions in `impl<M: ModelExchange> Instance<M>`, and
//! `export_fmi2!(Type, model_exchange)`. Values, initialization, logging,
//! FMU states, the live-instance set and fmi2GetDirectionalDerivative are
//! shared. Decisions:
//!
//! - A function of the other interface type is refused: by its mask in the
//!   type's own states ("Illegal call sequence"), and in the common states
//!   (Instantiated, InitializationMode, Terminated, Error) with "<fn> is a
//!   Model Exchange function; this instance was instantiated with fmuType
//!   fmi2CoSimulation" (and vice versa).
//! - In ContinuousTimeMode only continuous inputs may be set; a superset (as
//!   Reference-FMUs): the continuous states may be set with fmi2SetReal in
//!   EventMode and ContinuousTimeMode, as fmi2SetContinuousStates does
//!   (CasADi's DaeBuilder sets states this way).
//! - Array lengths must equal the declared numbers (nx, ni); states, time and
//!   seeds must be finite; no non-finite derivative, indicator or directional
//!   derivative leaves with fmi2OK.
//! - fmi2NewDiscreteStates never asks for another iteration, never sets a
//!   time event; fmi2CompletedIntegratorStep never asks for event mode, but
//!   is needed (completedIntegratorStepNotNeeded="false"): it is passed to
//!   `ModelExchange::completed_integrator_step`, which tells the model that
//!   the current point is an integrator's step, not one the importer set.
//! - fmi2GetDirectionalDerivative (both interfaces): vUnknown outputs or
//!   state derivatives, vKnown inputs or continuous states.
//! - An FMU state restores the interface's own states only: a blob of the
//!   other interface type is refused.

pub mod ffi;
pub mod instance;
pub mod model;
pub mod registry;
pub mod serial;
pub mod snapshots;
pub mod start_values;
pub mod state;
pub mod types;
pub mod uri;

pub use fmi2_description;
pub use model::{CoSimulation, EventUpdate, Model, ModelError, ModelExchange, ModelResult};
pub use state::Interface;

#[cfg(test)]
mod tests;
