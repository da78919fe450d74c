//! The variables of this project's FMUs, each declared once (with
//! `fmi2_description::declare_variables!`): [`tracked_vehicle`] (re-exported
//! at the crate root, the FMU this project is about) and [`feedthrough`] (the
//! trivial FMU built from the same FMI layer). A crate of its own because the
//! model crates' build scripts derive the GUID from these tables.
//!
//! With the `xml` feature, [`xml`] writes the TrackedVehicle's
//! modelDescription.xml (the generator itself is `fmi2_description::xml`).

pub mod feedthrough;
pub mod tracked_vehicle;

pub use fmi2_description::{
    check_set, check_value, BaseType, Causality, DefaultExperiment, FmiEnum, FmiType, Initial, Kind,
    ModelInfo, Unit, Value, Variability, Variable,
};
pub use tracked_vehicle::*;

/// The TrackedVehicle's modelDescription.xml and GUID (the generator is
/// `fmi2_description::xml`, re-exported here).
#[cfg(feature = "xml")]
pub mod xml {
    pub use fmi2_description::xml::*;

    /// The TrackedVehicle's model description.
    pub fn from_table() -> ModelDescription {
        ModelDescription::new(&crate::tracked_vehicle::INFO)
    }

    /// The TrackedVehicle FMU's GUID: a UUID v5 (braced) of its
    /// modelDescription.xml rendered with a placeholder GUID.
    pub fn guid() -> String {
        from_table().guid()
    }

    /// The TrackedVehicle FMU's complete modelDescription.xml.
    pub fn model_description_xml() -> String {
        from_table().xml()
    }
}
