//! Accuracy figures (print only; the asserting versions are in
//! `model_solvers.rs`). Release mode:
//! `cargo test --release -p tracked_vehicle --test model_accuracy -- --ignored --nocapture --test-threads=1`
//!
//! - `paper`: final X, Y, psi of the three paper manoeuvres, both solvers;
//! - `envelope_errors`: max position error of the default solver (comm 1/10/100 ms)
//!   vs the reference (default solver, rtol 1e-11, atol 1e-14, h = 0.1 ms),
//!   and the differences between communication steps;
//! - `ref_vs_bs3_fine`: the reference vs fixed BS3 at h = 1e-6 s;
//! - `variants`: law 1, coupling off, larger h, looser rtol;
//! - `law1_floor`: law 1 with the default solver vs its step floor.

use tracked_vehicle::model::*;

mod common;
use common::{envelope, Inp};

/// The paper's Coulomb lateral law (`lateral_law = 0`): these tests were written for it and
/// keep testing it now that the default is law 1 (law 1 has its own in model_lateral.rs).
fn law0() -> Options {
    Options {
        lateral_law: LateralLaw::Coulomb,
        ..Options::default()
    }
}

/// The converged reference: the default solver at rtol 1e-11, atol 1e-14,
/// h_max = 0.1 ms.
fn reference(d: Options) -> Options {
    Options {
        rtol: 1e-11,
        atol: 1e-14,
        h_max: 1e-4,
        ..d
    }
}

fn run(o: Options, v0: f64, dt: f64, inp: Inp) -> (Vec<State>, u64) {
    let p = Params {
        v0,
        ..Params::default()
    };
    let mut m = TrackedVehicle::with(p, o).unwrap();
    let n = (10.0 / dt).round() as usize;
    let every = (0.1 / dt).round() as usize;
    let mut out = vec![];
    let mut k = 0;
    let mut steps = 0;
    m.simulate(dt, n, inp, |m| {
        k += 1;
        steps += m.last_stats.steps + m.last_stats.rejected;
        if k % every == 0 {
            out.push(m.state)
        }
    })
    .unwrap();
    (out, steps)
}

fn maxdiff(a: &[State], b: &[State]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x[0] - y[0]).abs().max((x[1] - y[1]).abs()))
        .fold(0.0, f64::max)
}

#[test]
#[ignore]
fn paper() {
    for (name, om) in [
        ("4/4", [4.0, 4.0]),
        ("4/2", [4.0, 2.0]),
        ("2/4", [2.0, 4.0]),
    ] {
        for (sname, o) in [
            (
                "solver 0",
                Options {
                    solver: SolverKind::FixedBs3,
                    ..law0()
                },
            ),
            ("solver 1", law0()),
            ("reference", reference(law0())),
        ] {
            let mut m = TrackedVehicle::with(Params::default(), o).unwrap();
            m.simulate(0.01, 1000, |_| om, |_| {}).unwrap();
            println!(
                "{name} {sname:9}: X = {:.6} m, Y = {:.6} m, psi = {:.6} rad",
                m.state[0], m.state[1], m.state[2]
            );
        }
    }
}

#[test]
#[ignore]
fn envelope_errors() {
    let d = law0();
    let reff = reference(d);
    for (name, v0, inp) in envelope() {
        let (r, rs) = run(reff, v0, 0.1, inp);
        let (a, s1) = run(d, v0, 0.001, inp);
        let (b, s2) = run(d, v0, 0.01, inp);
        let (c, s3) = run(d, v0, 0.1, inp);
        let last = r.last().unwrap();
        println!("{name:32} err(10ms) {:.2e}  err(1ms) {:.2e} err(100ms) {:.2e} | 1v10 {:.2e} 10v100 {:.2e} | steps {s1} {s2} {s3} ref {rs} | end X {:.4} Y {:.4} u {:.2e}",
            maxdiff(&b, &r), maxdiff(&a, &r), maxdiff(&c, &r), maxdiff(&a, &b), maxdiff(&b, &c), last[0], last[1], last[3]);
    }
}

#[test]
#[ignore]
fn ref_vs_bs3_fine() {
    let d = law0();
    let reff = reference(d);
    let bs = Options {
        solver: SolverKind::FixedBs3,
        h: 1e-6,
        ..d
    };
    for (name, v0, inp) in envelope() {
        if ![
            "paper 4/2",
            "stop-and-go 0<->1 every 1 s",
            "turn reversal 6/2 -> -2/-6",
            "step 20/-20 pivot",
        ]
        .contains(&name)
        {
            continue;
        }
        let (r, _) = run(reff, v0, 0.1, inp);
        let (b, _) = run(bs, v0, 0.1, inp);
        let (dd, _) = run(d, v0, 0.01, inp);
        println!(
            "{name:32} ref vs bs3(1e-6) {:.2e}   default vs bs3(1e-6) {:.2e}",
            maxdiff(&r, &b),
            maxdiff(&dd, &b)
        );
    }
}

#[test]
#[ignore]
fn variants() {
    use std::time::Instant;
    for (name, o) in [
        (
            "law 1",
            Options {
                traction_law: TractionLaw::AsPrinted,
                ..law0()
            },
        ),
        (
            "law 1 bs3",
            Options {
                traction_law: TractionLaw::AsPrinted,
                solver: SolverKind::FixedBs3,
                ..law0()
            },
        ),
        (
            "coupling off",
            Options {
                coupling: false,
                ..law0()
            },
        ),
        (
            "h=10ms",
            Options {
                h_max: 0.01,
                ..law0()
            },
        ),
        (
            "h=100ms",
            Options {
                h_max: 0.1,
                ..law0()
            },
        ),
        (
            "rtol 1e-4",
            Options {
                rtol: 1e-4,
                ..law0()
            },
        ),
    ] {
        for om in [[4.0, 4.0], [4.0, 2.0]] {
            let t0 = Instant::now();
            let mut m = TrackedVehicle::with(Params::default(), o).unwrap();
            let mut steps = 0;
            let mut rej = 0;
            let mut forced = 0;
            let mut hmin = 1.0f64;
            m.simulate(
                0.01,
                1000,
                |_| om,
                |m| {
                    steps += m.last_stats.steps;
                    rej += m.last_stats.rejected;
                    forced += m.last_stats.forced;
                    hmin = hmin.min(m.last_stats.h_min_used);
                },
            )
            .unwrap();
            println!("{name:14} {om:?}: X={:.9} Y={:.9} psi={:.9} steps {steps} rej {rej} forced {forced} hmin {hmin:.1e} {:.2} ms", m.state[0], m.state[1], m.state[2], t0.elapsed().as_secs_f64() * 1e3);
        }
    }
}

#[test]
#[ignore]
fn law1_floor() {
    use std::time::Instant;
    let o = Options {
        traction_law: TractionLaw::AsPrinted,
        ..law0()
    };
    let c = rhs::Consts::new(&Params::default(), &o);
    for om in [[4.0, 4.0], [4.0, 2.0]] {
        for floor in [1e-4, 1e-5, 1e-6] {
            let tol = solver::Tolerances {
                rtol: 1e-6,
                atol: 1e-9,
                h_max: 1e-3,
                h_floor: floor,
            };
            let mut y = TrackedVehicle::initial_state(&Params::default());
            let mut mem = solver::SolverMemory::default();
            let t0 = Instant::now();
            let mut steps = 0;
            for _ in 0..1000 {
                steps += solver::rosenbrock23(&c, &mut y, om, 0.01, &tol, &mut mem)
                    .unwrap()
                    .steps;
            }
            println!(
                "{om:?} floor {floor:e}: X {:.6} Y {:.6} psi {:.6} steps {steps} {:.1} ms",
                y[0],
                y[1],
                y[2],
                t0.elapsed().as_secs_f64() * 1e3
            );
        }
    }
}
