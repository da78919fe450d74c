//! Criterion benchmarks of the right-hand side, its exact derivatives and
//! the lateral laws. Prints figures; no timing assertions. Run:
//!
//! ```text
//! cargo bench --locked -p tracked_vehicle --bench derivatives
//! ```
//!
//! Groups (Table 1 parameters, traction law 0, the state after 1 s of the
//! paper's 4/2 manoeuvre, a turning point where every element slides or
//! sticks as in normal driving):
//!
//! - `rhs`: one evaluation of the velocity subsystem: `generic_law0` and
//!   `generic_law1` the generic right-hand side instantiated for f64
//!   (`rhs::velocity_rhs`; the hand-written law-0 code it replaced is kept in
//!   the tests only); `eval_law0/1` the whole six-state `rhs::eval`;
//! - `directional`: `deriv::directional`, the directional derivative of all
//!   six state derivatives and the 13 outputs with respect to all states and
//!   inputs (one dual pass); `linearize`: the full A, B, C, D (eight passes);
//! - `jac3`: the default solver's 3×3 velocity Jacobian with the values:
//!   analytic in the same pass (`velocity_rhs_jac`, both laws) and by three
//!   dual passes (`velocity_rhs_jac_dual`);
//! - `manoeuvre_10s`: whole 10-s runs, default solver, comm step 10 ms, both
//!   lateral laws: the paper's 4/2 and a turning stop-and-go.
//!
//! At the end a Markdown table: criterion medians (from its estimates.json)
//! and the ratios the task asks for (derivative / one rhs, law 1 / law 0).

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Duration;

use criterion::Criterion;
use tracked_vehicle::model::rhs::{self, Consts};
use tracked_vehicle::model::*;

static RAN: Mutex<Vec<(&'static str, String)>> = Mutex::new(Vec::new());

fn record(group: &'static str, id: &str) {
    let mut v = RAN.lock().unwrap();
    if !v.iter().any(|e| e.0 == group && e.1 == id) {
        v.push((group, id.to_string()));
    }
}

fn opts(lateral_law: LateralLaw) -> Options {
    Options {
        lateral_law,
        ..Options::default()
    }
}

/// The state after 1 s of the paper's 4/2 manoeuvre under the given law.
fn turning_state(o: Options) -> State {
    let mut m = TrackedVehicle::with(Params::default(), o).unwrap();
    m.simulate(0.01, 100, |_| [4.0, 2.0], |_| {}).unwrap();
    m.state
}

const OM: [f64; 2] = [4.0, 2.0];

fn bench_rhs(c: &mut Criterion) {
    let mut g = c.benchmark_group("rhs");
    for (law, name) in [(LateralLaw::Coulomb, "law0"), (LateralLaw::ShearDisplacement, "law1")] {
        let o = opts(law);
        let k = Consts::new(&Params::default(), &o);
        let y = turning_state(o);
        let id = format!("generic_{name}");
        record("rhs", &id);
        g.bench_function(&id, |b| {
            b.iter(|| rhs::velocity_rhs(black_box(&k), black_box(y[3]), y[4], y[5], OM).dvel)
        });
        let id = format!("eval_{name}");
        record("rhs", &id);
        g.bench_function(&id, |b| b.iter(|| rhs::eval(black_box(&k), black_box(&y), OM).0));
    }
    g.finish();
}

fn bench_derivatives(c: &mut Criterion) {
    let mut g = c.benchmark_group("directional");
    for (law, name) in [(LateralLaw::Coulomb, "law0"), (LateralLaw::ShearDisplacement, "law1")] {
        let o = opts(law);
        let k = Consts::new(&Params::default(), &o);
        let y = turning_state(o);
        let dx = [0.3, -0.2, 0.1, 0.05, -0.01, 0.2];
        let du = [0.7, -0.4];
        let id = format!("directional_{name}");
        record("directional", &id);
        g.bench_function(&id, |b| {
            b.iter(|| deriv::directional(black_box(&k), black_box(&y), OM, black_box(&dx), du, None).dxdot)
        });
        let id = format!("linearize_{name}");
        record("directional", &id);
        g.bench_function(&id, |b| {
            b.iter(|| deriv::linearize(black_box(&k), black_box(&y), OM, None).a)
        });
    }
    g.finish();
    let mut g = c.benchmark_group("jac3");
    for (law, name) in [(LateralLaw::Coulomb, "law0"), (LateralLaw::ShearDisplacement, "law1")] {
        let o = opts(law);
        let k = Consts::new(&Params::default(), &o);
        let y = turning_state(o);
        let id = format!("analytic_{name}");
        record("jac3", &id);
        g.bench_function(&id, |b| {
            b.iter(|| rhs::velocity_rhs_jac(black_box(&k), black_box(y[3]), y[4], y[5], OM).1)
        });
        let id = format!("dual_{name}");
        record("jac3", &id);
        g.bench_function(&id, |b| {
            b.iter(|| rhs::velocity_rhs_jac_dual(black_box(&k), black_box(y[3]), y[4], y[5], OM).1)
        });
    }
    g.finish();
}

fn stop_and_go_turning(t: f64) -> [f64; 2] {
    if ((t + 1e-7).floor() as i64) % 2 == 0 {
        [1.0, 0.6]
    } else {
        [0.0, 0.0]
    }
}

fn bench_manoeuvre(c: &mut Criterion) {
    let mut g = c.benchmark_group("manoeuvre_10s");
    type Inp = fn(f64) -> [f64; 2];
    let cases: [(&str, f64, Inp); 2] = [("4_2", 0.228, |_| [4.0, 2.0]), ("stopgo", 0.0, stop_and_go_turning)];
    for (cname, v0, inp) in cases {
        for (law, name) in [(LateralLaw::Coulomb, "law0"), (LateralLaw::ShearDisplacement, "law1")] {
            let o = opts(law);
            let p = Params { v0, ..Params::default() };
            let id = format!("{cname}_{name}");
            record("manoeuvre_10s", &id);
            g.bench_function(&id, |b| {
                b.iter(|| {
                    let mut m = TrackedVehicle::with(p, o).unwrap();
                    m.simulate(0.01, 1000, inp, |_| {}).unwrap();
                    black_box(m.state)
                })
            });
        }
    }
    g.finish();
}

fn criterion_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("criterion")
}

/// Median point estimate (ns) from criterion's estimates.json.
fn median_ns(group: &str, id: &str) -> Option<f64> {
    let p = criterion_dir().join(group).join(id).join("new").join("estimates.json");
    let s = std::fs::read_to_string(p).ok()?;
    let rest = &s[s.find("\"median\"")?..];
    let rest = &rest[rest.find("\"point_estimate\":")? + "\"point_estimate\":".len()..];
    let end = rest.find([',', '}'])?;
    rest[..end].trim().parse().ok()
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
    let get = |g: &str, id: &str| median_ns(g, id).unwrap_or(f64::NAN);
    println!();
    println!("| benchmark | median | ratio | to |");
    println!("| --- | ---: | ---: | --- |");
    for (g, id) in v.iter() {
        let ns = get(g, id);
        let law = if id.ends_with("law1") { "law1" } else { "law0" };
        let (base_g, base_id) = match *g {
            "rhs" => ("rhs", "generic_law0".to_string()),
            "directional" | "jac3" => ("rhs", format!("eval_{law}")),
            _ => ("manoeuvre_10s", id.replace("law1", "law0")),
        };
        let base = get(base_g, &base_id);
        println!("| {g}/{id} | {} | {:.2} | {base_g}/{base_id} |", fmt_ns(ns), ns / base);
    }
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .output_directory(&criterion_dir())
        .configure_from_args();
    bench_rhs(&mut c);
    bench_derivatives(&mut c);
    bench_manoeuvre(&mut c);
    c.final_summary();
    if !std::env::args().any(|a| a == "--test" || a == "--list") {
        summary();
    }
}
