//! Prints the TrackedVehicle's FMI 3.0 modelDescription.xml (for reading).
fn main() {
    print!("{}", fmi3::xml::ModelDescription::new(&model_description::tracked_vehicle::INFO).xml());
}
