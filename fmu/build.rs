// Derive the GUID from the generated modelDescription.xml and compile it in,
// so that a stale binary and a new XML can never be zipped together unnoticed
// (package-fmu refuses a binary that does not contain the XML's GUID). A
// table that breaks the FMI 2.0 rules fails the build, not the importer.
fn main() {
    fmi2_description::xml::build_script_guid(&model_description::tracked_vehicle::INFO);
    // The table and the generator are build-dependencies, so any change there
    // already reruns this script; these lines say so explicitly.
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=../modelDescription/src");
    println!("cargo:rerun-if-changed=../fmi2-description/src");
}
