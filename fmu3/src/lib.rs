//! TrackedVehicle as an FMI 3.0 FMU (Co-Simulation and Model Exchange): the
//! model of crate `tracked_vehicle` (its physics, solvers and its side of
//! the FMI traits, unchanged), the generic FMI 3.0 layer of crate [`fmi3`],
//! and the one `export_fmi3!` call below, which exports the 75 `fmi3*` C
//! functions of this library ([`fmi3_exports`]).

pub use fmi3;
pub use tracked_vehicle::model::TrackedVehicle;

/// The instantiation token of the FMI 3.0 modelDescription.xml this binary
/// was built with (a UUID v5 of the XML, derived by build.rs).
pub const INSTANTIATION_TOKEN: &str = include!(concat!(env!("OUT_DIR"), "/instantiation_token.rs"));

fmi3::export_fmi3!(tracked_vehicle::model::TrackedVehicle, crate::INSTANTIATION_TOKEN);
