//! A third importer nobody here wrote: the Rust `fmi` crate (0.8, FMI 2.0
//! import through bindgen'd headers and libloading) loads the packaged
//! dist/TrackedVehicle.fmu and must reproduce, to round-off, the trajectory
//! of the model's own Rust API for the same inputs.
//!
//! The FMU is $TV_FMU (default <repo>/dist/TrackedVehicle.fmu, built by
//! `make fmu`); the test fails if it is missing.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;
use model_description::vr;
use tracked_vehicle::model::TrackedVehicle;
use tracked_vehicle::slave::{CoSimulation as _, Model};

const OUTS: [u32; 13] =
    [vr::X, vr::Y, vr::PSI, vr::VX, vr::VY, vr::YAW_RATE, vr::AX, vr::AY, vr::SLIP_L, vr::SLIP_R, vr::F_TL, vr::F_TR, vr::D_S];
const DT: f64 = 0.0625;
const SCHEDULE: [(f64, f64); 8] =
    [(4.0, 4.0), (4.0, 2.0), (2.0, 4.0), (-3.0, 3.0), (20.0, 20.0), (-20.0, -5.0), (0.0, 0.0), (0.0, 0.0)];

fn fmu_path() -> std::path::PathBuf {
    let p = std::env::var_os("TV_FMU")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../dist/TrackedVehicle.fmu"));
    assert!(p.is_file(), "FMU not found: {} (build it with `make fmu` or set TV_FMU)", p.display());
    p
}

#[test]
fn fmi_crate_import_matches_the_model_api() {
    let import: Fmi2Import = fmi::import::from_path(fmu_path()).expect("fmi crate cannot import the FMU");
    assert_eq!(import.model_description().fmi_version, "2.0");
    assert_eq!(import.model_description().guid, tracked_vehicle::GUID, "packaged FMU is not this build's model");
    let mut inst = import.instantiate_cs("fmi-crate", false, true).expect("instantiate_cs");
    assert_eq!(Common::get_version(&inst), "2.0");
    Common::setup_experiment(&mut inst, None, 0.0, None).unwrap();
    Common::enter_initialization_mode(&mut inst).unwrap();
    Common::exit_initialization_mode(&mut inst).unwrap();

    let mut model = TrackedVehicle::new();
    model.setup_experiment(0.0, None, None);
    model.exit_initialization().unwrap();

    let mut t = 0.0;
    let mut max_rel = 0.0f64;
    let mut bitwise = true;
    for k in 0..SCHEDULE.len() * 4 {
        let (l, r) = SCHEDULE[k / 4];
        Common::set_real(&mut inst, &[vr::OMEGA_L, vr::OMEGA_R], &[l, r]).unwrap();
        CoSimulation::do_step(&inst, t, DT, true).unwrap();
        t += DT;
        model.set_real(vr::OMEGA_L, l).unwrap();
        model.set_real(vr::OMEGA_R, r).unwrap();
        model.do_step(DT).unwrap();
        let mut got = [0.0; 13];
        Common::get_real(&mut inst, &OUTS, &mut got).unwrap();
        for (i, &v) in OUTS.iter().enumerate() {
            let want = model.real(v).unwrap();
            assert!(got[i].is_finite(), "step {k}: output {v} = {}", got[i]);
            bitwise &= got[i].to_bits() == want.to_bits();
            let rel = (got[i] - want).abs() / want.abs().max(1e-12);
            max_rel = max_rel.max(if (got[i] - want).abs() <= 1e-15 { 0.0 } else { rel });
            assert!(
                (got[i] - want).abs() <= 1e-12 + 1e-9 * want.abs(),
                "step {k}: output {v}: fmi crate {} vs model API {want}",
                got[i]
            );
        }
    }
    let mut st = [0.0];
    Common::get_real(&mut inst, &[vr::X], &mut st).unwrap();
    assert!(st[0] != 0.0, "the vehicle did not move");
    fmi::traits::FmiInstance::terminate(&mut inst).unwrap();
    println!("fmi crate vs model API: {} steps, bitwise identical: {bitwise}, max relative difference {max_rel:e}", SCHEDULE.len() * 4);
}
