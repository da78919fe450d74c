//! Parameters and options of the model, with Table 1 start values: declared
//! (with their FMI names, ranges and descriptions) in the crate
//! `model_description` (modelDescription/src/tracked_vehicle.rs), generated
//! from that declaration and re-exported here.

pub use model_description::{
    Contact, Derivatives, DerivativesOf, Inputs, InputsOf, LateralLaw, ModeSelection, Options, Params, Pose, PoseOf, Signals,
    SignalsOf, SolverKind, TractionLaw,
};
