//! Print the TrackedVehicle's modelDescription.xml (or the Feedthrough's with
//! `feedthrough`): `cargo run -p model_description --features xml --example print_xml`.
fn main() {
    use model_description::xml::ModelDescription;
    let ft = std::env::args().nth(1).as_deref() == Some("feedthrough");
    let info = if ft { &model_description::feedthrough::INFO } else { &model_description::tracked_vehicle::INFO };
    let md = ModelDescription::new(info);
    let problems = model_description::xml::check_rules(&md);
    for p in &problems {
        eprintln!("rule: {p}");
    }
    print!("{}", md.xml());
}
