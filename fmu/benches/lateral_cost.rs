//! What the default lateral law costs against the paper's (issue 19 item 3):
//! ns per simulated ms through the C API with 1-ms `fmi2DoStep`s, lateral
//! law 1 (the default) against law 0, under solver 0 (the paper's ode3 at
//! h = 1 ms) and solver 1 (the default adaptive Rosenbrock 2(3)), all cases
//! interleaved in one run. Prints figures; no timing assertions. Run (after
//! `make fmu`):
//!
//! ```text
//! cargo bench --locked -p tracked_vehicle --bench lateral_cost
//! TV_FMU_BASE=/tmp/old/TrackedVehicle.fmu cargo bench --locked -p tracked_vehicle --bench lateral_cost
//! ```
//!
//! `TV_FMU` names the FMU measured (default `dist/TrackedVehicle.fmu`);
//! `TV_FMU_BASE` a second one measured in the same rounds (before/after in
//! one run). `TV_ROUNDS` (default 15): rounds; in each, every case runs once
//! (the order rotates from round to round), a case being one 10-s manoeuvre
//! from `fmi2Reset`: set `solver`, `lateral_law`, `V0`, initialize, then
//! 10,000 × (`fmi2SetReal` of the 2 inputs, `fmi2DoStep` of 1 ms). Figures:
//! the median over the rounds of the run's wall time / 10,000.
//!
//! Manoeuvres: `4_2` the paper's right turn (V0 = 0.228 m/s, 4/2 rad/s: the
//! sweep's `right_turn`); `stopgo` a turning stop-and-go from rest (1/0.6
//! rad/s and 0/0 every other second); `slalom` (V0 = 0.1 m/s, ω = 3 ± 1.5
//! sin(2π t / 4 s)).
//!
//! The internal solver steps per simulated ms come from the model's Rust API
//! (`last_stats`; the code of this checkout, not of `TV_FMU_BASE`).
//!
//! `TV_CALLGRIND=<law>_<solver>_<manoeuvre>:<n>` (e.g. `law1_rb23_4_2:3`)
//! runs that case `n` times on `TV_FMU` without timing (for callgrind:
//! `BENCH=lateral_cost fmu/benches/callgrind.sh`); `<law>` = `wheels` is
//! lateral law 1 on the wheel contact (`contact = 1`, 2 wheels per side).

#![cfg_attr(not(target_os = "linux"), allow(dead_code, unused_imports))]

use std::hint::black_box;
use std::time::Instant;

use model_description::vr;
use tracked_vehicle::model::{LateralLaw, Options, Params, SolverKind, TrackedVehicle};
use tracked_vehicle::slave::CoSimulation;

#[path = "common/importer.rs"]
mod importer;
use importer::*;

const H: f64 = 1e-3;
const N: usize = 10_000;

type Inputs = fn(f64) -> [f64; 2];

/// `(name, V0, inputs)`.
fn manoeuvres() -> [(&'static str, f64, Inputs); 3] {
    [
        ("4_2", 0.228, |_| [4.0, 2.0]),
        ("stopgo", 0.0, |t| if ((t + 1e-7).floor() as i64) % 2 == 0 { [1.0, 0.6] } else { [0.0, 0.0] }),
        ("slalom", 0.1, |t| {
            let s = 1.5 * (2.0 * std::f64::consts::PI * t / 4.0).sin();
            [3.0 + s, 3.0 - s]
        }),
    ]
}

fn laws() -> [(&'static str, LateralLaw); 2] {
    [("law0", LateralLaw::Coulomb), ("law1", LateralLaw::ShearDisplacement)]
}

fn solvers() -> [(&'static str, SolverKind); 2] {
    [("bs3", SolverKind::FixedBs3), ("rb23", SolverKind::Default)]
}

/// The inputs of each of the N steps (computed once: the timed loop only
/// calls the FMU).
fn input_table(inp: Inputs) -> Vec<[f64; 2]> {
    (0..N).map(|k| inp(k as f64 * H)).collect()
}

/// One 10-s run from fmi2Reset; returns X at the end (checked against the
/// Rust API's result).
unsafe fn run(fmu: &Fmu, c: Component, law: LateralLaw, solver: SolverKind, v0: f64, u: &[[f64; 2]]) -> f64 {
    run_contact(fmu, c, law, 0, solver, v0, u)
}

/// [`run`] with the `contact` option (1: the wheel contact, its start values
/// n_wheels = 2, a_w = 5 cm; not set when 0, so that an older FMU runs too).
unsafe fn run_contact(fmu: &Fmu, c: Component, law: LateralLaw, contact: i32, solver: SolverKind, v0: f64, u: &[[f64; 2]]) -> f64 {
    assert_eq!((fmu.reset)(c), OK);
    let mut ints = vec![(vr::SOLVER, solver as i32), (vr::LATERAL_LAW, law as i32)];
    if contact != 0 {
        ints.push((vr::CONTACT, contact));
    }
    initialize(fmu, c, &ints, &[(vr::V0, v0)]);
    let vin = [vr::OMEGA_L, vr::OMEGA_R];
    let mut t = 0.0;
    for ui in u {
        assert_eq!((fmu.set_real)(c, vin.as_ptr(), 2, ui.as_ptr()), OK);
        assert_eq!((fmu.do_step)(c, t, black_box(H), 1), OK);
        t += H;
    }
    let mut x = 0.0;
    assert_eq!((fmu.get_real)(c, &vr::X, 1, &mut x), OK);
    x
}

/// Internal steps (accepted + rejected) and right-hand-side evaluations per
/// simulated ms, and the final X, through the Rust API of this checkout.
fn rust_counts(law: LateralLaw, solver: SolverKind, v0: f64, u: &[[f64; 2]]) -> (f64, f64, f64) {
    let o = Options { lateral_law: law, solver, ..Options::default() };
    let mut m = TrackedVehicle::with(Params { v0, ..Params::default() }, o).unwrap();
    let (mut steps, mut evals) = (0u64, 0u64);
    for ui in u {
        m.omega = *ui;
        m.do_step(H).unwrap();
        steps += m.last_stats.steps + m.last_stats.rejected;
        evals += m.last_stats.evals;
    }
    (steps as f64 / N as f64, evals as f64 / N as f64, m.state[0])
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(not(target_os = "linux"))]
fn main() {
    eprintln!("lateral_cost: Linux only (dlopen of the packaged linux64 binary)");
}

#[cfg(target_os = "linux")]
fn main() {
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return; // cargo test --benches: nothing to check here
    }
    let path = fmu_path("TV_FMU", "TrackedVehicle.fmu");
    let tv = load(&path).expect("dist/TrackedVehicle.fmu missing: make fmu");
    let cb = callbacks();
    if let Ok(spec) = std::env::var("TV_CALLGRIND") {
        let (case, n) = spec.split_once(':').expect("TV_CALLGRIND=<law>_<solver>_<manoeuvre>:<n>");
        let n: usize = n.parse().unwrap();
        let mut it = case.splitn(3, '_');
        let (l, s, man) = (it.next().unwrap(), it.next().unwrap(), it.next().expect("manoeuvre"));
        // "wheels": lateral law 1 on the wheel contact (contact = 1).
        let (law, contact) = if l == "wheels" {
            (LateralLaw::ShearDisplacement, 1)
        } else {
            (laws().into_iter().find(|x| x.0 == l).expect("law0, law1 or wheels").1, 0)
        };
        let solver = solvers().into_iter().find(|x| x.0 == s).expect("bs3 or rb23").1;
        let (_, v0, inp) = manoeuvres().into_iter().find(|x| x.0 == man).expect("4_2, stopgo or slalom");
        let u = input_table(inp);
        unsafe {
            let c = instantiate(&tv, &cb);
            for _ in 0..n {
                black_box(run_contact(&tv, c, law, contact, solver, v0, &u));
            }
            (tv.free)(c);
        }
        return;
    }
    let base_path = std::env::var_os("TV_FMU_BASE").map(std::path::PathBuf::from);
    let base = base_path.as_ref().map(|p| load(p).unwrap_or_else(|| panic!("{} not found", p.display())));
    let rounds: usize = std::env::var("TV_ROUNDS").ok().map_or(15, |s| s.parse().expect("TV_ROUNDS"));
    let mut fmus: Vec<(&str, &Fmu)> = vec![("this", &tv)];
    if let Some(b) = &base {
        fmus.push(("base", b));
    }
    println!("lateral_cost: TV_FMU = {}", path.display());
    if let Some(p) = &base_path {
        println!("lateral_cost: TV_FMU_BASE = {}", p.display());
    }
    // Every case: (fmu index, manoeuvre index, law, solver).
    let mut cases = Vec::new();
    for f in 0..fmus.len() {
        for m in 0..manoeuvres().len() {
            for (_, law) in laws() {
                for (_, solver) in solvers() {
                    cases.push((f, m, law, solver));
                }
            }
        }
    }
    let tables: Vec<Vec<[f64; 2]>> = manoeuvres().iter().map(|m| input_table(m.2)).collect();
    let instances: Vec<Component> = fmus.iter().map(|(_, f)| unsafe { instantiate(f, &cb) }).collect();
    let mut times = vec![Vec::with_capacity(rounds); cases.len()];
    let mut finals = vec![0.0; cases.len()];
    // One warm-up round, then the measured ones; the order rotates.
    for round in 0..=rounds {
        for j in 0..cases.len() {
            let k = (j + round) % cases.len();
            let (f, m, law, solver) = cases[k];
            let (_, v0, _) = manoeuvres()[m];
            let t0 = Instant::now();
            let x = unsafe { run(fmus[f].1, instances[f], law, solver, v0, &tables[m]) };
            let dt = t0.elapsed().as_secs_f64() * 1e9 / N as f64;
            finals[k] = x;
            if round > 0 {
                times[k].push(dt);
            }
        }
    }
    for (i, (_, f)) in fmus.iter().enumerate() {
        unsafe { (f.free)(instances[i]) };
    }
    let med: Vec<f64> = times.iter().map(|t| median(&mut t.clone())).collect();
    let find = |f: usize, m: usize, law: LateralLaw, s: SolverKind| {
        cases.iter().position(|&c| c == (f, m, law, s)).unwrap()
    };
    println!(
        "\n{rounds} rounds of {} interleaved 10-s runs (1-ms fmi2DoStep through the C API); medians, ns per simulated ms\n",
        cases.len()
    );
    println!("| FMU | manoeuvre | solver | law 0 | law 1 | law 1 / law 0 | steps/ms law 0 | law 1 | evals/ms law 0 | law 1 |");
    println!("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for (f, (fname, _)) in fmus.iter().enumerate() {
        for (m, (mname, v0, _)) in manoeuvres().iter().enumerate() {
            for (sname, s) in solvers() {
                let a = find(f, m, LateralLaw::Coulomb, s);
                let b = find(f, m, LateralLaw::ShearDisplacement, s);
                let (sa, ea, xa) = rust_counts(LateralLaw::Coulomb, s, *v0, &tables[m]);
                let (sb, eb, xb) = rust_counts(LateralLaw::ShearDisplacement, s, *v0, &tables[m]);
                if f == 0 {
                    // The Rust API and the C API run the same code.
                    assert_eq!((xa.to_bits(), xb.to_bits()), (finals[a].to_bits(), finals[b].to_bits()));
                }
                let (steps, evals) = if f == 0 {
                    (format!("{sa:.3} | {sb:.3}"), format!("{ea:.2} | {eb:.2}"))
                } else {
                    ("– | –".into(), "– | –".into())
                };
                println!(
                    "| {fname} | {mname} | {sname} | {:.0} | {:.0} | **{:.2}** | {steps} | {evals} |",
                    med[a],
                    med[b],
                    med[b] / med[a]
                );
            }
        }
    }
    println!("\n| FMU | solver | law 1 / law 0, all three manoeuvres (sum of medians) |\n| --- | --- | ---: |");
    for (f, (fname, _)) in fmus.iter().enumerate() {
        for (sname, s) in solvers() {
            let sum = |law| (0..manoeuvres().len()).map(|m| med[find(f, m, law, s)]).sum::<f64>();
            println!("| {fname} | {sname} | **{:.2}** |", sum(LateralLaw::ShearDisplacement) / sum(LateralLaw::Coulomb));
        }
    }
    if fmus.len() == 2 {
        println!("\n| manoeuvre | solver | law | this / base |\n| --- | --- | --- | ---: |");
        for (m, (mname, _, _)) in manoeuvres().iter().enumerate() {
            for (sname, s) in solvers() {
                for (lname, law) in laws() {
                    println!("| {mname} | {sname} | {lname} | {:.3} |", med[find(0, m, law, s)] / med[find(1, m, law, s)]);
                }
            }
        }
    }
}
