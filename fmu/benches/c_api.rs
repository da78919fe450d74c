//! The C API's cost against the same model without FFI, and against the
//! trivial FMU built from the same FMI layer. Prints figures; no timing
//! assertions. Run (after `make fmu`, which also builds dist/Feedthrough.fmu):
//!
//! ```text
//! cargo bench --locked -p tracked_vehicle --bench c_api
//! ```
//!
//! The FMUs are loaded as an importer loads them: the binary for this
//! platform is unzipped from `dist/<Model>.fmu` (`TV_FMU` overrides the
//! TrackedVehicle FMU, `TV_FEEDTHROUGH_FMU` the trivial one) and opened with
//! `dlopen`; the GUID is read from the packaged modelDescription.xml.
//!
//! Cases (TrackedVehicle at the Table 1 parameters, 4/2 rad/s after 1 s of
//! simulation; `bs3` = solver 0, the paper's ode3 at h = 1 ms; `rb23` = the
//! default solver):
//!
//! - `rust_step_1ms_*`: `do_step(1 ms)` through the model's Rust API: the same
//!   model stepped without FFI (the baseline of the first target);
//! - `rust_step_1s_*`: one `do_step(1 s)` through the Rust API, reported per
//!   internal step (/1000 for solver 0): the solver's own cost per 1 ms with
//!   no per-call overhead at all (the "plain" figure of issue 9);
//! - `c_step_1ms_*`: `fmi2DoStep(t, 1 ms)` through the C API;
//! - `rust_loop_1ms_*`: the control loop without FFI: set the 2 inputs, one
//!   1-ms step, read the 13 outputs;
//! - `c_loop_1ms_*`: the same loop through the C API (one `fmi2SetReal` of 2
//!   values, `fmi2DoStep`, one `fmi2GetReal` of 13 values);
//! - `trivial_loop_1ms`: the same loop on the trivial FMU (2 inputs, 13
//!   outputs, no physics), the baseline of the second target.
//!
//! `TV_CALLGRIND=<case>:<n>` runs one case `n` times without criterion (for
//! `valgrind --tool=callgrind`, see fmu/benches/callgrind.sh).

#![cfg_attr(not(target_os = "linux"), allow(dead_code, unused_imports))]

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::Criterion;
use model_description::vr;
use tracked_vehicle::model::{Options, Params, SolverKind, TrackedVehicle};
use tracked_vehicle::slave::{CoSimulation, Model};

const H: f64 = 1e-3;
const OUTS: [u32; N_OUT] = tracked_vehicle::model::OUTPUT_VRS;
const N_OUT: usize = tracked_vehicle::model::deriv::N_OUTPUTS;

#[path = "common/importer.rs"]
mod importer;
use importer::*;

// ---- the cases ----------------------------------------------------------------

fn model(solver: SolverKind) -> TrackedVehicle {
    let o = Options { solver, ..Options::default() };
    let mut m = TrackedVehicle::with(Params::default(), o).unwrap();
    m.set_real(vr::OMEGA_L, 4.0).unwrap();
    m.set_real(vr::OMEGA_R, 2.0).unwrap();
    for _ in 0..1000 {
        m.do_step(H).unwrap();
    }
    m
}

/// Inputs of the control loop: 4/2 rad/s with a small wobble, so no step
/// sees exactly the inputs of the last one.
fn inputs(k: u64) -> [f64; 2] {
    [4.0, 2.0 + 1e-3 * (k % 7) as f64]
}

struct Rust {
    m: TrackedVehicle,
    k: u64,
}

impl Rust {
    fn step(&mut self) {
        self.m.do_step(black_box(H)).unwrap();
    }
    fn control_loop(&mut self, out: &mut [f64; N_OUT]) {
        let [l, r] = inputs(self.k);
        self.k += 1;
        self.m.set_real(vr::OMEGA_L, l).unwrap();
        self.m.set_real(vr::OMEGA_R, r).unwrap();
        self.m.do_step(H).unwrap();
        Model::get_real(&mut self.m, &OUTS, out).unwrap();
    }
}

struct C<'a> {
    fmu: &'a Fmu,
    c: Component,
    t: f64,
    k: u64,
    vrs_in: [u32; 2],
    vrs_out: [u32; N_OUT],
}

impl C<'_> {
    unsafe fn step(&mut self) {
        assert_eq!((self.fmu.do_step)(self.c, self.t, black_box(H), 1), OK);
        self.t += H;
    }
    unsafe fn control_loop(&mut self, out: &mut [f64; N_OUT]) {
        let u = inputs(self.k);
        self.k += 1;
        assert_eq!((self.fmu.set_real)(self.c, self.vrs_in.as_ptr(), 2, u.as_ptr()), OK);
        assert_eq!((self.fmu.do_step)(self.c, self.t, H, 1), OK);
        self.t += H;
        assert_eq!((self.fmu.get_real)(self.c, self.vrs_out.as_ptr(), N_OUT, out.as_mut_ptr()), OK);
    }
}

fn solvers() -> [(&'static str, SolverKind); 2] {
    [("bs3", SolverKind::FixedBs3), ("rb23", SolverKind::Default)]
}

/// A C instance of the TrackedVehicle after 1 s of 4/2 rad/s.
unsafe fn tv_instance<'a>(fmu: &'a Fmu, cb: &Callbacks, solver: SolverKind) -> C<'a> {
    let c = instance(fmu, cb, &[(vr::SOLVER, solver as i32)]);
    let mut i = C { fmu, c, t: 0.0, k: 0, vrs_in: [vr::OMEGA_L, vr::OMEGA_R], vrs_out: OUTS };
    assert_eq!((fmu.set_real)(c, i.vrs_in.as_ptr(), 2, [4.0, 2.0].as_ptr()), OK);
    for _ in 0..1000 {
        i.step();
    }
    i
}

/// The trivial FMU's instance: inputs are the first two Real variables of
/// its table, outputs the next 13 (the packaged modelDescription says which:
/// value references 0, 1 and 10..=22).
unsafe fn trivial_instance<'a>(fmu: &'a Fmu, cb: &Callbacks) -> C<'a> {
    let c = instance(fmu, cb, &[]);
    let mut vrs_out = [0u32; N_OUT];
    for (i, v) in vrs_out.iter_mut().enumerate() {
        *v = 10 + i as u32;
    }
    C { fmu, c, t: 0.0, k: 0, vrs_in: [0, 1], vrs_out }
}

fn criterion_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("criterion")
}

/// Median (ns) from criterion's estimates.json.
fn median_ns(id: &str) -> Option<f64> {
    let p = criterion_dir().join("c_api").join(id).join("new").join("estimates.json");
    let s = std::fs::read_to_string(p).ok()?;
    let rest = &s[s.find("\"median\"")?..];
    let rest = &rest[rest.find("\"point_estimate\":")? + "\"point_estimate\":".len()..];
    let end = rest.find([',', '}'])?;
    rest[..end].trim().parse().ok()
}

/// Run one case `n` times, for callgrind.
fn callgrind(case: &str, n: u64, tv: &Fmu, ft: Option<&Fmu>) {
    let cb = callbacks();
    let mut out = [0.0; N_OUT];
    let (kind, solver) = case.rsplit_once('_').unwrap_or((case, "bs3"));
    let solver = if solver == "rb23" { SolverKind::Default } else { SolverKind::FixedBs3 };
    unsafe {
        match kind {
            "rust_step_1ms" => {
                let mut r = Rust { m: model(solver), k: 0 };
                (0..n).for_each(|_| r.step());
            }
            "rust_step_1s" => {
                let m0 = model(solver);
                (0..n).for_each(|_| {
                    let mut m = black_box(&m0).clone();
                    m.do_step(black_box(1.0)).unwrap();
                    black_box(m.state);
                });
            }
            "rust_loop_1ms" => {
                let mut r = Rust { m: model(solver), k: 0 };
                (0..n).for_each(|_| r.control_loop(&mut out));
            }
            "c_step_1ms" => {
                let mut c = tv_instance(tv, &cb, solver);
                (0..n).for_each(|_| c.step());
            }
            "c_loop_1ms" => {
                let mut c = tv_instance(tv, &cb, solver);
                (0..n).for_each(|_| c.control_loop(&mut out));
            }
            "trivial_loop" | "trivial_loop_1ms" => {
                let mut c = trivial_instance(ft.expect("no trivial FMU"), &cb);
                (0..n).for_each(|_| c.control_loop(&mut out));
            }
            other => panic!("unknown case {other}"),
        }
    }
    black_box(out);
}

#[cfg(not(target_os = "linux"))]
fn main() {
    eprintln!("c_api: Linux only (dlopen of the packaged linux64 binaries)");
}

#[cfg(target_os = "linux")]
fn main() {
    let tv = load(&fmu_path("TV_FMU", "TrackedVehicle.fmu")).expect("dist/TrackedVehicle.fmu missing: make fmu");
    let ft = load(&fmu_path("TV_FEEDTHROUGH_FMU", "Feedthrough.fmu"));
    if let Ok(spec) = std::env::var("TV_CALLGRIND") {
        let (case, n) = spec.split_once(':').expect("TV_CALLGRIND=<case>:<n>");
        callgrind(case, n.parse().unwrap(), &tv, ft.as_ref());
        return;
    }
    let mut crit = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .output_directory(&criterion_dir())
        .configure_from_args();
    let cb = callbacks();
    let mut g = crit.benchmark_group("c_api");
    let mut out = [0.0; N_OUT];
    let mut ids = Vec::new();
    for (name, solver) in solvers() {
        let mut r = Rust { m: model(solver), k: 0 };
        let id = format!("rust_step_1ms_{name}");
        g.bench_function(&id, |b| b.iter(|| r.step()));
        ids.push(id);
        let m0 = model(solver);
        let id = format!("rust_step_1s_{name}");
        g.bench_function(&id, |b| {
            b.iter(|| {
                let mut m = black_box(&m0).clone();
                m.do_step(black_box(1.0)).unwrap();
                black_box(m.state)
            })
        });
        ids.push(id);
        let mut r = Rust { m: model(solver), k: 0 };
        let id = format!("rust_loop_1ms_{name}");
        g.bench_function(&id, |b| b.iter(|| r.control_loop(&mut out)));
        ids.push(id);
        unsafe {
            let mut c = tv_instance(&tv, &cb, solver);
            let id = format!("c_step_1ms_{name}");
            g.bench_function(&id, |b| b.iter(|| c.step()));
            ids.push(id);
            (tv.free)(c.c);
            let mut c = tv_instance(&tv, &cb, solver);
            let id = format!("c_loop_1ms_{name}");
            g.bench_function(&id, |b| b.iter(|| c.control_loop(&mut out)));
            ids.push(id);
            (tv.free)(c.c);
        }
    }
    if let Some(ft) = &ft {
        unsafe {
            let mut c = trivial_instance(ft, &cb);
            g.bench_function("trivial_loop_1ms", |b| b.iter(|| c.control_loop(&mut out)));
            ids.push("trivial_loop_1ms".into());
            (ft.free)(c.c);
        }
    } else {
        eprintln!("c_api: dist/Feedthrough.fmu not found, trivial-FMU baseline skipped");
    }
    g.finish();
    black_box(out);
    crit.final_summary();
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let m = |id: &str| median_ns(id).unwrap_or(f64::NAN);
    println!("\n| case | median |\n| --- | ---: |");
    for id in &ids {
        println!("| c_api/{id} | {:.1} ns |", m(id));
    }
    let mut probe = model(SolverKind::FixedBs3);
    probe.do_step(1.0).unwrap();
    let inner_bs3 = probe.last_stats.steps as f64;
    let mut probe = model(SolverKind::Default);
    probe.do_step(1.0).unwrap();
    let inner_rb23 = (probe.last_stats.steps + probe.last_stats.rejected) as f64;
    println!(
        "\nrust_step_1s per internal step: bs3 {:.1} ns ({inner_bs3} steps), rb23 {:.1} ns ({inner_rb23} steps)",
        m("rust_step_1s_bs3") / inner_bs3,
        m("rust_step_1s_rb23") / inner_rb23
    );
    let mut r = Rust { m: model(SolverKind::Default), k: 0 };
    let mut steps = 0;
    for _ in 0..1000 {
        r.control_loop(&mut out);
        steps += r.m.last_stats.steps + r.m.last_stats.rejected;
    }
    println!(
        "rust_loop_1ms_rb23: {:.2} internal steps per 1-ms loop (the inputs change every loop)",
        steps as f64 / 1000.0
    );
    println!("\n| ratio (medians, this run) | bs3 | rb23 |\n| --- | ---: | ---: |");
    let row = |what: &str, f: &dyn Fn(&str) -> f64| {
        println!("| {what} | {:.3} | {:.3} |", f("bs3"), f("rb23"));
    };
    row("C API step / Rust step (target <= 1.2)", &|s| m(&format!("c_step_1ms_{s}")) / m(&format!("rust_step_1ms_{s}")));
    println!(
        "| C API step / Rust 1-s step per 1 ms (solver 0: 1000 internal steps) | {:.3} | – |",
        m("c_step_1ms_bs3") / (m("rust_step_1s_bs3") / 1000.0)
    );
    row("C loop / Rust loop", &|s| m(&format!("c_loop_1ms_{s}")) / m(&format!("rust_loop_1ms_{s}")));
    row("C loop / trivial FMU loop (target <= 1.5)", &|s| m(&format!("c_loop_1ms_{s}")) / m("trivial_loop_1ms"));
    row("C loop - Rust loop (ns): what the C API adds to one loop", &|s| {
        m(&format!("c_loop_1ms_{s}")) - m(&format!("rust_loop_1ms_{s}"))
    });
    println!("\ntrivial FMU loop (the layer with no physics): {:.1} ns", m("trivial_loop_1ms"));
}
