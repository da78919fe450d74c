//! Model Exchange through the exported C functions: one right-hand-side
//! evaluation (`fmi2GetDerivatives`) against the exact directional
//! derivative (`fmi2GetDirectionalDerivative` of the 6 state derivatives
//! with respect to all 6 states and 2 inputs, one seed) and the full
//! Jacobian `[A B]` (8 such calls). Prints figures; no timing assertions:
//!
//! ```text
//! cargo bench --locked -p tracked_vehicle --bench model_exchange
//! ```
//!
//! The functions are called through their C symbols linked from the crate
//! (the same code as in the cdylib); each call changes a state by one ulp
//! first (fmi2SetContinuousStates), so no cache answers it. Point: the 4/2
//! manoeuvre after 1 s, modes chosen there; lateral law 0 and 1.

use std::hint::black_box;
use std::time::Duration;

use criterion::Criterion;
use model_description::vr;
use tracked_vehicle::fmi2::types::*;
use tracked_vehicle::model::{LateralLaw, Options, Params, TrackedVehicle, DERIVATIVE_VRS};
use tracked_vehicle::slave::{CoSimulation, Model};

use tracked_vehicle::fmi2_exports::*;

unsafe extern "C" fn logger(
    _env: fmi2ComponentEnvironment,
    _name: fmi2String,
    _status: fmi2Status,
    _cat: fmi2String,
    _msg: fmi2String,
) {
}

fn instance(lateral: LateralLaw) -> fmi2Component {
    let mut m = TrackedVehicle::with(Params::default(), Options { lateral_law: lateral, ..Options::default() }).unwrap();
    m.simulate(0.01, 100, |_| [4.0, 2.0], |_| {}).unwrap();
    let cb = Box::leak(Box::new(fmi2CallbackFunctions {
        logger: Some(unsafe { std::mem::transmute::<*const (), fmi2CallbackLogger>(logger as *const ()) }),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }));
    let guid = std::ffi::CString::new(tracked_vehicle::GUID).unwrap();
    unsafe {
        let c = fmi2Instantiate(c"bench".as_ptr(), 0, guid.as_ptr(), c"file:///tmp".as_ptr(), cb, 0, 0);
        assert!(!c.is_null());
        let law = lateral as i32;
        assert_eq!(fmi2SetInteger(c, &vr::LATERAL_LAW, 1, &law), fmi2Status::fmi2OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2Status::fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2Status::fmi2OK);
        let u = [4.0, 2.0];
        assert_eq!(fmi2SetReal(c, [vr::OMEGA_L, vr::OMEGA_R].as_ptr(), 2, u.as_ptr()), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterContinuousTimeMode(c), fmi2Status::fmi2OK);
        assert_eq!(fmi2SetContinuousStates(c, m.state.as_ptr(), 6), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterEventMode(c), fmi2Status::fmi2OK);
        let mut info = std::mem::zeroed::<fmi2EventInfo>();
        assert_eq!(fmi2NewDiscreteStates(c, &mut info), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterContinuousTimeMode(c), fmi2Status::fmi2OK);
        c
    }
}

const KNOWNS: [u32; 8] = [vr::X, vr::Y, vr::PSI, vr::VX, vr::VY, vr::YAW_RATE, vr::OMEGA_L, vr::OMEGA_R];

fn main() {
    let mut crit = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    let mut rows = Vec::new();
    for (name, law) in [("law0", LateralLaw::Coulomb), ("law1", LateralLaw::ShearDisplacement)] {
        let c = instance(law);
        let mut x = [0.0; 6];
        unsafe { fmi2GetContinuousStates(c, x.as_mut_ptr(), 6) };
        let x0 = x;
        let mut flip = false;
        // A state one ulp off and back: the model's caches cannot answer.
        let mut touch = move || {
            flip = !flip;
            x[0] = if flip { f64::from_bits(x0[0].to_bits() + 1) } else { x0[0] };
            unsafe { fmi2SetContinuousStates(c, x.as_ptr(), 6) };
        };
        let mut dx = [0.0; 6];
        let seed = [0.3, -0.2, 0.1, 1.0, 0.5, -0.7, 0.9, -0.4];
        let mut out = [0.0; 6];
        let ids = [format!("set_states_only_{name}"), format!("get_derivatives_{name}"), format!("directional_one_seed_{name}"), format!("jacobian_AB_8_seeds_{name}")];
        crit.bench_function(&ids[0], |b| b.iter(|| touch()));
        crit.bench_function(&ids[1], |b| {
            b.iter(|| {
                touch();
                unsafe { fmi2GetDerivatives(c, dx.as_mut_ptr(), 6) };
                black_box(dx[3])
            })
        });
        crit.bench_function(&ids[2], |b| {
            b.iter(|| {
                touch();
                unsafe {
                    fmi2GetDirectionalDerivative(c, DERIVATIVE_VRS.as_ptr(), 6, KNOWNS.as_ptr(), 8, seed.as_ptr(), out.as_mut_ptr())
                };
                black_box(out[3])
            })
        });
        crit.bench_function(&ids[3], |b| {
            b.iter(|| {
                touch();
                let mut acc = 0.0;
                for j in 0..8 {
                    let mut e = [0.0; 8];
                    e[j] = 1.0;
                    unsafe {
                        fmi2GetDirectionalDerivative(c, DERIVATIVE_VRS.as_ptr(), 6, KNOWNS.as_ptr(), 8, e.as_ptr(), out.as_mut_ptr())
                    };
                    acc += out[3];
                }
                black_box(acc)
            })
        });
        rows.push((name, ids));
        unsafe { fmi2FreeInstance(c) };
    }
    crit.final_summary();
    // Medians from criterion's estimates.
    let dir = std::path::PathBuf::from(std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| {
        format!("{}/../target", env!("CARGO_MANIFEST_DIR"))
    }))
    .join("criterion");
    let median = |id: &str| -> Option<f64> {
        let s = std::fs::read_to_string(dir.join(id).join("new").join("estimates.json")).ok()?;
        let i = s.find("\"median\"")?;
        let rest = &s[i..];
        let j = rest.find("\"point_estimate\":")? + "\"point_estimate\":".len();
        rest[j..].split(|ch: char| ch == ',' || ch == '}').next()?.trim().parse().ok()
    };
    println!("\n| lateral law | set states (ns) | + fmi2GetDerivatives (ns) | + 1 directional derivative (ns) | + full [A B], 8 calls (ns) | directional / rhs | [A B] / rhs |");
    println!("|---|---|---|---|---|---|---|");
    for (name, ids) in rows {
        let m: Vec<f64> = ids.iter().map(|i| median(i).unwrap_or(f64::NAN)).collect();
        let (rhs, dd, ab) = (m[1] - m[0], m[2] - m[0], m[3] - m[0]);
        println!("| {name} | {:.0} | {:.0} | {:.0} | {:.0} | {:.2}x | {:.2}x |", m[0], m[1], m[2], m[3], dd / rhs, ab / rhs);
    }
    println!("(medians; the set-states cost is subtracted from each before the ratios)");
    let _ = <TrackedVehicle as Model>::new;
    let _ = <TrackedVehicle as CoSimulation>::do_step;
}
