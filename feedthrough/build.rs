// The GUID of the generated modelDescription.xml, compiled in (as for the
// TrackedVehicle).
fn main() {
    fmi2_description::xml::build_script_guid(&model_description::feedthrough::INFO);
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=../modelDescription/src");
    println!("cargo:rerun-if-changed=../fmi2-description/src");
}
