// The instantiation token of the generated FMI 3.0 modelDescription.xml,
// compiled in (as fmu/build.rs does with the FMI 2.0 GUID): the packager
// refuses a binary without it, fmi3Instantiate* refuses another token. A
// table that breaks an FMI 3.0 rule fails the build.
fn main() {
    fmi3::xml::build_script_token(&model_description::tracked_vehicle::INFO);
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=../modelDescription/src");
    println!("cargo:rerun-if-changed=../fmi2-description/src");
    println!("cargo:rerun-if-changed=../fmi3/src");
}
