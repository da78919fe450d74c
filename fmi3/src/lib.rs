//! A generic FMI 3.0 layer (like Reference-FMUs' fmi3Functions.c), written
//! once and generic over the same model traits as the FMI 2.0 layer
//! ([`fmi2::Model`], [`fmi2::CoSimulation`], [`fmi2::ModelExchange`]): the
//! same model code exports both standards. A model crate exports the 75
//! functions of fmi3Functions.h with one call of [`export_fmi3!`].
//!
//! Shared with the FMI 2.0 layer, not copied: the traits, the live-instance
//! set ([`fmi2::registry`]: every instance pointer is checked before it is
//! dereferenced), the FMU-state envelope ([`fmi2::serial`]; here with its
//! own magic and payload, [`serial`]), the start values of calibrated FMUs
//! ([`fmi2::start_values`]), the declaration and its checks
//! ([`fmi2_description`]). Of FMI 3.0's own: the C types ([`types`]), the
//! states and masks ([`state`]), one instance ([`instance`]), the exported
//! bodies ([`ffi`]), the layer's variables `time` and the event indicators
//! ([`vr`]), the resource path ([`resource`]) and, with the `xml` feature,
//! the FMI 3.0 modelDescription.xml ([`xml`]).
//!
//! # Decisions
//!
//! **Allowed calls** follow FMI 3.0 §2.3 (common states), §3.2 (Model
//! Exchange) and §4.2 (Co-Simulation), one mask per function
//! ([`state::mask`]); a call in a state its mask excludes returns fmi3Error
//! and logs `"<fn>: Illegal call sequence (instance state is <S>)."`.
//! fmi3Get{VariableType} is allowed in every state (start values in
//! Instantiated, final values in Terminated).
//!
//! **fmi3Error** (any cause) leaves the instance in Terminated, as §2.3.1
//! prescribes: then getters, the FMU-state functions (fmi3SetFMUState of a
//! state taken before the error resumes the simulation), fmi3Reset,
//! fmi3FreeInstance and fmi3SetDebugLogging work. **fmi3Discard** of
//! fmi3DoStep (step-size underflow, too many internal steps): the model is
//! exactly at the start of the step, the instance stays in Step Mode,
//! `lastSuccessfulTime` says where; a retry with a smaller step, or
//! fmi3SetFMUState, may follow. fmi3Fatal is never returned: panics of the
//! model are caught in every function and reported as fmi3Error.
//!
//! **Instance pointers** are looked up in the live-instance set before any
//! dereference: NULL, freed or foreign pointers return fmi3Error without
//! touching memory (nothing is logged: there is no trustworthy callback);
//! fmi3FreeInstance ignores them. FMU-state pointers are checked against
//! the instance's own list.
//!
//! **Values** follow the FMI 2.0 layer's rules: every value reference
//! looked up in the model's table with its FMI 3.0 type (Float64 = Real,
//! Int32 = Integer, Enumeration = an enum-typed Integer, read and written
//! with fmi3GetInt64/fmi3SetInt64 as FMI 3.0 wants, Boolean, String), every
//! value of a setter checked before any is applied, parameters within their
//! declared min/max, inputs may leave it, nothing non-finite in or out,
//! `nValues` equal to the number of value references (every variable is a
//! scalar). The getters and setters of the types no variable has (Float32,
//! the other integer types, Binary) accept only empty calls. `time` and the
//! event indicators can be read, not set.
//!
//! **Logging**: with `loggingOn = false` the FMU never calls `logMessage`
//! (FMI 3.0 §2.3.1 is explicit; the FMI 2.0 layer keeps logStatusError on);
//! `loggingOn = true` enables every category; fmi3SetDebugLogging switches
//! them (`nCategories = 0`: all). Failures of fmi3Instantiate* are always
//! reported (when logMessage is not NULL). A `#` in a message is written
//! `##` (§2.3.1: `#<vr>#` references a variable).
//!
//! **Interfaces**: Model Exchange (event mode for the stiction events of
//! the model, fmi3UpdateDiscreteStates, the event indicators) and
//! Co-Simulation, with or without Event Mode (`hasEventMode = true`: with
//! `eventModeUsed`, fmi3ExitInitializationMode and fmi3EnterEventMode lead
//! to Event Mode, where the model has no discrete state to update, and
//! fmi3EnterStepMode back; fmi3DoStep never asks for event handling, never
//! returns early). Not provided (fmi3Error with a message): Scheduled
//! Execution, Configuration Mode (no structural parameters), clocks,
//! fmi3EvaluateDiscreteStates, output derivatives, intermediate updates,
//! per-element dependencies. Partial derivatives: directional (the model's
//! exact ones) and adjoint (exact, [`fmi2::Model::adjoint_derivative`]),
//! unknowns outputs or state derivatives, knowns inputs or continuous
//! states.
//!
//! **FMU states** carry the model, the machine state and the experiment;
//! serialized, the FMI 2.0 envelope with magic `FMI3STAT` and the hash of
//! the instantiation token; a blob of the other interface type, or of a
//! Co-Simulation instance with the other eventModeUsed, is refused.
//!
//! **Resources**: `resourcePath` is a file path (FMI 3.0), not a URI;
//! `resources/start_values.toml` of a calibrated FMU is read as the FMI 2.0
//! layer reads it, its `base_guid` being this binary's instantiation token.

pub mod ffi;
pub mod instance;
pub mod resource;
pub mod serial;
pub mod state;
pub mod types;
pub mod vr;
#[cfg(feature = "xml")]
pub mod xml;

pub use fmi2;
pub use fmi2::{CoSimulation, Model, ModelError, ModelExchange, ModelResult};
pub use state::Interface;

#[cfg(test)]
mod tests;
