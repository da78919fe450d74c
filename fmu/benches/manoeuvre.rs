//! Criterion benchmarks of the model core and of FMU-state save/restore.
//! Prints figures; no timing assertions. Run:
//!
//! ```text
//! cargo bench --locked -p tracked_vehicle --bench manoeuvre
//! ```
//!
//! Groups (all at the Table 1 parameters, traction law 0, h = 1 ms):
//!
//! - `step`: cost per internal step. `*_1s`: one communication step of 1 s
//!   (one `do_step(1.0)`), from the state after 1 s of the paper's 4/2
//!   manoeuvre; the internal steps of that call (accepted + rejected, from the
//!   model's `last_stats`) are counted once before measuring, and the
//!   per-step figure is the criterion median divided by that count. `*_h`:
//!   one communication step of exactly h = 1 ms (one internal step for
//!   solver 0; the count is printed for the default solver), so it includes
//!   the per-call overhead of `do_step` (validation, constants).
//! - `manoeuvre_10s`: a whole 10-s run through `CoSimulation::do_step` as the FMU
//!   does (model created and initialized inside the timed loop), comm step
//!   10 ms: the paper's 4/4, 4/2, 2/4 rad/s (V0 = 0.228 m/s), a low-speed
//!   stop-and-go (0 <-> 1 rad/s every second, from rest), and the default
//!   solver with the cap h = 10 ms.
//! - `fmu_state`: save + restore. `model_clone`: `clone_from` into a kept
//!   copy and back; `model_serde`: `Model::serialize_state` into a reused buffer +
//!   `Model::deserialize_state`; `c_get_set`: the exported `fmi2GetFMUstate` (into
//!   the same, non-NULL state each time: overwritten in place, no allocation)
//!   and `fmi2SetFMUstate` on an instantiated, initialized instance after 1 s
//!   of simulation; `c_serialize_deserialize`: `fmi2SerializeFMUstate` into a
//!   preallocated buffer + `fmi2DeSerializeFMUstate` into a reused state.
//!
//! At the end a Markdown table is printed: the criterion median (from
//! criterion's `estimates.json`, under `target/tmp/criterion`), the fastest
//! sample's time per iteration (from `sample.json`; on a shared machine the
//! closest to the unloaded cost), and both divided by the internal steps.

use std::ffi::{c_void, CString};
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Duration;

use criterion::Criterion;
use model_description::vr;
use tracked_vehicle::fmi2::types::*;
use tracked_vehicle::fmi2_exports::*;
use tracked_vehicle::model::{Options, Params, SolverKind, TrackedVehicle};
use tracked_vehicle::slave::{CoSimulation, Model};

const H: f64 = 1e-3;
const COMM: f64 = 0.01;
const PAPER_V0: f64 = 0.228;

/// One measured benchmark: criterion id and how many internal steps one
/// iteration takes (0: not a stepping benchmark).
struct Entry {
    group: &'static str,
    id: String,
    steps: u64,
    note: String,
}

static RAN: Mutex<Vec<Entry>> = Mutex::new(Vec::new());

fn record(group: &'static str, id: &str, steps: u64, note: String) {
    let mut v = RAN.lock().unwrap();
    if !v.iter().any(|e| e.group == group && e.id == id) {
        v.push(Entry {
            group,
            id: id.to_string(),
            steps,
            note,
        });
    }
}

fn options(solver: SolverKind, h: f64) -> Options {
    // `h` is solver 0's fixed step and the default solver's largest step here.
    Options {
        solver,
        h,
        h_max: h,
        ..Options::default()
    }
}

fn solvers() -> [(&'static str, Options); 2] {
    [
        ("bs3", options(SolverKind::FixedBs3, H)),
        ("rb23", options(SolverKind::Default, H)),
    ]
}

fn model(o: Options, v0: f64) -> TrackedVehicle {
    TrackedVehicle::with(
        Params {
            v0,
            ..Params::default()
        },
        o,
    )
    .unwrap()
}

fn stop_and_go(t: f64) -> [f64; 2] {
    if ((t + 1e-7).floor() as i64) % 2 == 0 {
        [1.0, 1.0]
    } else {
        [0.0, 0.0]
    }
}

type Inp = fn(f64) -> [f64; 2];

/// A 10-s run at comm step 10 ms; returns the final model and the internal
/// steps (accepted + rejected).
fn run_10s(o: Options, v0: f64, inp: Inp) -> (TrackedVehicle, u64) {
    let mut m = model(o, v0);
    let mut steps = 0;
    m.simulate(COMM, 1000, inp, |m| {
        steps += m.last_stats.steps + m.last_stats.rejected
    })
    .unwrap();
    (m, steps)
}

fn bench_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    for (name, o) in solvers() {
        // Start: after 1 s of the paper's 4/2 manoeuvre (turning).
        let mut m0 = model(o, PAPER_V0);
        m0.simulate(COMM, 100, |_| [4.0, 2.0], |_| {}).unwrap();
        for (suffix, step) in [("1s", 1.0), ("h", H)] {
            let id = format!("{name}_{suffix}");
            let mut m = m0.clone();
            m.do_step(step).unwrap();
            let n = m.last_stats.steps + m.last_stats.rejected;
            let note = format!(
                "{} accepted + {} rejected steps in one do_step({step})",
                m.last_stats.steps, m.last_stats.rejected
            );
            g.bench_function(&id, |b| {
                record("step", &id, n, note.clone());
                b.iter(|| {
                    let mut m = black_box(&m0).clone();
                    m.do_step(black_box(step)).unwrap();
                    black_box(m.state)
                })
            });
        }
    }
    g.finish();
}

fn bench_manoeuvre(c: &mut Criterion) {
    let mut g = c.benchmark_group("manoeuvre_10s");
    let cases: [(&str, f64, Inp); 4] = [
        ("4_4", PAPER_V0, |_| [4.0, 4.0]),
        ("4_2", PAPER_V0, |_| [4.0, 2.0]),
        ("2_4", PAPER_V0, |_| [2.0, 4.0]),
        ("stopgo", 0.0, stop_and_go),
    ];
    let mut runs: Vec<(String, Options, f64, Inp)> = Vec::new();
    for (cname, v0, inp) in cases {
        for (sname, o) in solvers() {
            runs.push((format!("{sname}_{cname}"), o, v0, inp));
        }
    }
    let h10 = options(SolverKind::Default, 0.01);
    runs.push(("rb23h10_4_4".into(), h10, PAPER_V0, cases[0].2));
    runs.push(("rb23h10_4_2".into(), h10, PAPER_V0, cases[1].2));
    for (id, o, v0, inp) in runs {
        let (m, n) = run_10s(o, v0, inp);
        let note = format!(
            "{n} internal steps; final X = {:.6} m, Y = {:.6} m",
            m.state[0], m.state[1]
        );
        g.bench_function(&id, |b| {
            record("manoeuvre_10s", &id, n, note.clone());
            b.iter(|| black_box(run_10s(black_box(o), v0, inp).0.state))
        });
    }
    g.finish();
}

/// No-op FMI logger. A C-variadic function cannot be *defined* in stable
/// Rust, so it is defined with the five fixed parameters and called through
/// the variadic pointer type: the fixed arguments are passed the same way
/// (System V x86-64, AAPCS64, Win64) and it never looks at the others. With
/// loggingOn = false and every call succeeding, the FMU does not call it.
unsafe extern "C" fn noop_logger(
    _env: fmi2ComponentEnvironment,
    _name: fmi2String,
    _status: fmi2Status,
    _category: fmi2String,
    _message: fmi2String,
) {
}

type FixedLogger =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);

fn callbacks() -> fmi2CallbackFunctions {
    let logger: fmi2CallbackLogger =
        unsafe { std::mem::transmute::<FixedLogger, fmi2CallbackLogger>(noop_logger) };
    fmi2CallbackFunctions {
        logger: Some(logger),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut::<c_void>(),
    }
}

/// An instantiated, initialized instance after 1 s (100 comm steps) of the
/// paper's 4/2 manoeuvre, through the exported C functions.
unsafe fn c_instance(cb: &fmi2CallbackFunctions) -> fmi2Component {
    use fmi2Status::fmi2OK;
    let guid = CString::new(tracked_vehicle::GUID).unwrap();
    let res = CString::new(format!("file://{}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let c = fmi2Instantiate(
        c"bench".as_ptr(),
        fmi2Type::fmi2CoSimulation as i32,
        guid.as_ptr(),
        res.as_ptr(),
        cb,
        fmi2False,
        fmi2False,
    );
    assert!(!c.is_null(), "fmi2Instantiate failed");
    assert_eq!(
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
        fmi2OK
    );
    assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
    assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
    let vrs = [vr::OMEGA_L, vr::OMEGA_R];
    assert_eq!(fmi2SetReal(c, vrs.as_ptr(), 2, [4.0, 2.0].as_ptr()), fmi2OK);
    for k in 0..100 {
        assert_eq!(fmi2DoStep(c, k as f64 * COMM, COMM, fmi2True), fmi2OK);
    }
    c
}

unsafe fn get_x(c: fmi2Component) -> f64 {
    let mut x = 0.0;
    assert_eq!(fmi2GetReal(c, &vr::X, 1, &mut x), fmi2Status::fmi2OK);
    x
}

fn bench_fmu_state(c: &mut Criterion) {
    use fmi2Status::fmi2OK;
    let mut g = c.benchmark_group("fmu_state");

    // (a) model level.
    let mut m = model(options(SolverKind::Default, H), PAPER_V0);
    m.simulate(COMM, 100, |_| [4.0, 2.0], |_| {}).unwrap();
    let m_ref = m.clone();
    let mut saved = m.clone();
    g.bench_function("model_clone", |b| {
        record(
            "fmu_state",
            "model_clone",
            0,
            "clone_from there and back".into(),
        );
        b.iter(|| {
            saved.clone_from(black_box(&m));
            m.clone_from(black_box(&saved));
        })
    });
    assert_eq!(m, m_ref);
    let mut buf: Vec<u8> = Vec::with_capacity(512);
    m.serialize_state(&mut buf);
    let nbytes = buf.len();
    g.bench_function("model_serde", |b| {
        record(
            "fmu_state",
            "model_serde",
            0,
            format!("{nbytes} bytes, reused Vec"),
        );
        b.iter(|| {
            buf.clear();
            black_box(&m).serialize_state(&mut buf);
            m.deserialize_state(black_box(&buf)).unwrap();
        })
    });
    assert_eq!(m.state, m_ref.state);

    // (b) through the exported C API.
    let cb = callbacks();
    unsafe {
        let inst = c_instance(&cb);
        let x_saved = get_x(inst);
        let mut st: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(inst, &mut st), fmi2OK);
        assert!(!st.is_null());
        let st_first = st;
        g.bench_function("c_get_set", |b| {
            record(
                "fmu_state",
                "c_get_set",
                0,
                "fmi2GetFMUstate into the same state + fmi2SetFMUstate".into(),
            );
            b.iter(|| {
                assert_eq!(fmi2GetFMUstate(black_box(inst), &mut st), fmi2OK);
                assert_eq!(fmi2SetFMUstate(black_box(inst), black_box(st)), fmi2OK);
            })
        });
        assert_eq!(st, st_first, "fmi2GetFMUstate did not reuse the state");

        let mut size = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(inst, st, &mut size), fmi2OK);
        let mut blob = vec![0 as fmi2Byte; size];
        let mut st2: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(
            fmi2SerializeFMUstate(inst, st, blob.as_mut_ptr(), size),
            fmi2OK
        );
        assert_eq!(
            fmi2DeSerializeFMUstate(inst, blob.as_ptr(), size, &mut st2),
            fmi2OK
        );
        g.bench_function("c_serialize_deserialize", |b| {
            record(
                "fmu_state",
                "c_serialize_deserialize",
                0,
                format!("{size} bytes, preallocated; deserialized into the same state"),
            );
            b.iter(|| {
                assert_eq!(
                    fmi2SerializeFMUstate(black_box(inst), st, blob.as_mut_ptr(), size),
                    fmi2OK
                );
                assert_eq!(
                    fmi2DeSerializeFMUstate(black_box(inst), blob.as_ptr(), size, &mut st2),
                    fmi2OK
                );
            })
        });
        // The round trip restores the instance exactly.
        assert_eq!(fmi2DoStep(inst, 1.0, COMM, fmi2True), fmi2OK);
        assert_eq!(fmi2SetFMUstate(inst, st2), fmi2OK);
        assert_eq!(get_x(inst), x_saved);
        assert_eq!(fmi2FreeFMUstate(inst, &mut st), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(inst, &mut st2), fmi2OK);
        fmi2FreeInstance(inst);
    }
    g.finish();
}

fn criterion_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("criterion")
}

/// Median point estimate (ns) from criterion's estimates.json.
fn median_ns(group: &str, id: &str) -> Option<f64> {
    let p = criterion_dir()
        .join(group)
        .join(id)
        .join("new")
        .join("estimates.json");
    let s = std::fs::read_to_string(p).ok()?;
    let rest = &s[s.find("\"median\"")?..];
    let rest = &rest[rest.find("\"point_estimate\":")? + "\"point_estimate\":".len()..];
    let end = rest.find([',', '}'])?;
    rest[..end].trim().parse().ok()
}

/// The fastest sample's time per iteration (ns) from criterion's
/// sample.json: on a shared machine, the closest to the unloaded cost.
fn fastest_ns(group: &str, id: &str) -> Option<f64> {
    let p = criterion_dir()
        .join(group)
        .join(id)
        .join("new")
        .join("sample.json");
    let s = std::fs::read_to_string(p).ok()?;
    let array = |key: &str| -> Option<Vec<f64>> {
        let rest = &s[s.find(key)? + key.len()..];
        let rest = &rest[rest.find('[')? + 1..];
        let body = &rest[..rest.find(']')?];
        body.split(',').map(|x| x.trim().parse().ok()).collect()
    };
    let iters = array("\"iters\"")?;
    let times = array("\"times\"")?;
    iters
        .iter()
        .zip(&times)
        .map(|(n, t)| t / n)
        .min_by(|a, b| a.total_cmp(b))
}

fn fmt_ns(ns: f64) -> String {
    if ns >= 1e6 {
        format!("{:.3} ms", ns / 1e6)
    } else if ns >= 1e3 {
        format!("{:.2} µs", ns / 1e3)
    } else {
        format!("{ns:.1} ns")
    }
}

fn summary() {
    let v = RAN.lock().unwrap();
    if v.is_empty() {
        return;
    }
    println!();
    println!(
        "| benchmark | median | fastest sample | internal steps | per step (median) | per step (fastest) | notes |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | --- |");
    for e in v.iter() {
        let Some(ns) = median_ns(e.group, &e.id) else {
            continue;
        };
        let fast = fastest_ns(e.group, &e.id).unwrap_or(f64::NAN);
        let (steps, per, per_fast) = if e.steps > 0 {
            let n = e.steps as f64;
            (e.steps.to_string(), fmt_ns(ns / n), fmt_ns(fast / n))
        } else {
            (String::new(), String::new(), String::new())
        };
        println!(
            "| {}/{} | {} | {} | {steps} | {per} | {per_fast} | {} |",
            e.group,
            e.id,
            fmt_ns(ns),
            fmt_ns(fast),
            e.note
        );
    }
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .output_directory(&criterion_dir())
        .configure_from_args();
    bench_step(&mut c);
    bench_manoeuvre(&mut c);
    bench_fmu_state(&mut c);
    c.final_summary();
    // In --test / --list modes nothing is measured.
    if !std::env::args().any(|a| a == "--test" || a == "--list") {
        summary();
    }
}
