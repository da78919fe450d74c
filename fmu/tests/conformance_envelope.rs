//! Numerical envelope of the model: property tests over random input
//! sequences in |ω| ≤ 20 rad/s (steps, ramps, reversals, pivot turns, stops,
//! long standstills), through the model's own API (the `Model`/`CoSimulation` traits), so the physics
//! is tested without the FMI layer in between.
//!
//! Bounds, from the physics of docs/model.md:
//! - Every force on the body is either a tractive force F_Tk, which has the
//!   sign of (r·ω_k − v_k) and so pushes the track ground speed v_k towards
//!   the sprocket speed r·ω_k, or a friction that opposes motion (the stiction
//!   rule G). So nothing can push the vehicle faster than the tracks drive:
//!   with B = max(|V0|, r·max|ω|) (the largest track speed seen so far),
//!   |u| ≤ B and the kinetic energy E = ½m(u²+v²) + ½I r² stays below the
//!   largest energy a rigid body with both track speeds in [−B, B] can have,
//!   E_B = max(½mB², ½I(B/b)²) (corners of the square: straight run or pivot).
//!   Tolerance: 1e-9 m/s + 1e-6·B on u, 1e-6 relative on E (solver error).
//! - Mirror symmetry: swapping ω_L and ω_R mirrors Y, psi, vy, yaw_rate, ay,
//!   d_s and swaps the left/right outputs.
//! - At rest with zero inputs the vehicle stays exactly at rest.
//! - The default solver agrees with a fine fixed step (ode3, h = 1e-6 s):
//!   positions to 1e-5 (the contract's figure), velocities to 1e-4 relative. (h = 1e-5 s is not fine enough: where
//!   the stiction band switches, fixed-step ode3 loses its order, and at
//!   h = 1e-5 it is 4e-5 rad/s off the converged yaw rate while the default
//!   solver is within 6e-6.)
//!
//! Case counts: TV_ENVELOPE_CASES (default 24).

use model_description::{vr, Kind, VARIABLES};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use tracked_vehicle::model::TrackedVehicle;
use tracked_vehicle::slave::{CoSimulation, Model, ModelError};

/// Largest ratios seen, for the printed summary: |u|/B, E/E_B, |default − fine|.
static SEEN: std::sync::Mutex<[f64; 5]> = std::sync::Mutex::new([0.0; 5]);

fn seen(i: usize, x: f64) {
    let mut s = SEEN.lock().unwrap();
    s[i] = s[i].max(x);
}

const OUTS: [u32; 13] = [
    vr::X,
    vr::Y,
    vr::PSI,
    vr::VX,
    vr::VY,
    vr::YAW_RATE,
    vr::AX,
    vr::AY,
    vr::SLIP_L,
    vr::SLIP_R,
    vr::F_TL,
    vr::F_TR,
    vr::D_S,
];

/// One segment of an input sequence.
#[derive(Debug, Clone, Copy)]
enum Seg {
    Hold(f64, f64, f64),
    /// Linear ramp from the previous inputs to (l, r).
    Ramp(f64, f64, f64),
    /// Both sprockets reverse.
    Reverse(f64),
    /// Pivot turn: ω_L = −ω_R = w.
    Pivot(f64, f64),
    Stop(f64),
    /// A long standstill (several seconds of zero input).
    Standstill(f64),
}

fn omega() -> impl Strategy<Value = f64> {
    prop_oneof![4 => -20.0f64..=20.0, 1 => Just(20.0), 1 => Just(-20.0), 1 => Just(0.0), 1 => Just(4.0), 1 => Just(2.0)]
}

fn seg() -> impl Strategy<Value = Seg> {
    let dur = 0.1f64..2.0;
    prop_oneof![
        4 => (omega(), omega(), dur.clone()).prop_map(|(l, r, d)| Seg::Hold(l, r, d)),
        2 => (omega(), omega(), dur.clone()).prop_map(|(l, r, d)| Seg::Ramp(l, r, d)),
        1 => dur.clone().prop_map(Seg::Reverse),
        2 => (omega(), dur.clone()).prop_map(|(w, d)| Seg::Pivot(w, d)),
        1 => dur.prop_map(Seg::Stop),
        1 => (2.0f64..5.0).prop_map(Seg::Standstill),
    ]
}

/// The input sequence sampled at communication points: (ω_L, ω_R) per step.
fn sample(segs: &[Seg], h: f64, t_max: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut prev = (0.0, 0.0);
    let mut t = 0.0;
    for s in segs {
        let (dur, f): (f64, Box<dyn Fn(f64) -> (f64, f64)>) = match *s {
            Seg::Hold(l, r, d) => (d, Box::new(move |_| (l, r))),
            Seg::Ramp(l, r, d) => {
                let p = prev;
                (d, Box::new(move |x: f64| (p.0 + (l - p.0) * x / d, p.1 + (r - p.1) * x / d)))
            }
            Seg::Reverse(d) => {
                let p = prev;
                (d, Box::new(move |_| (-p.0, -p.1)))
            }
            Seg::Pivot(w, d) => (d, Box::new(move |_| (w, -w))),
            Seg::Stop(d) | Seg::Standstill(d) => (d, Box::new(|_| (0.0, 0.0))),
        };
        let n = (dur / h).round().max(1.0) as usize;
        for k in 0..n {
            if t >= t_max {
                return out;
            }
            let w = f(k as f64 * h);
            out.push(w);
            prev = w;
            t += h;
        }
    }
    out
}

fn vehicle(params: &[(u32, f64)], ints: &[(u32, i32)]) -> Result<TrackedVehicle, ModelError> {
    let mut m = TrackedVehicle::new();
    m.setup_experiment(0.0, None, None);
    for &(v, x) in params {
        m.set_real(v, x)?;
    }
    for &(v, x) in ints {
        m.set_integer(v, x)?;
    }
    m.exit_initialization()?;
    Ok(m)
}

/// The parameters the bounds need, read back through the variable interface.
struct Phys {
    r: f64,
    m: f64,
    i_z: f64,
    b: f64,
}

impl Phys {
    fn of(m: &TrackedVehicle) -> Phys {
        Phys { r: m.params.r, m: m.params.m, i_z: m.params.i_z, b: m.params.b }
    }
}

fn outputs(m: &mut TrackedVehicle) -> [f64; 13] {
    let mut out = [0.0; 13];
    Model::get_real(m, &OUTS, &mut out).unwrap();
    out
}

/// Simulate; returns the outputs after every communication step.
fn simulate(m: &mut TrackedVehicle, inputs: &[(f64, f64)], h: f64) -> Vec<[f64; 13]> {
    inputs
        .iter()
        .enumerate()
        .map(|(k, &(l, r))| {
            m.set_real(vr::OMEGA_L, l).unwrap();
            m.set_real(vr::OMEGA_R, r).unwrap();
            m.do_step(h).unwrap_or_else(|e| panic!("step {k} at t = {}: {e:?}", m.time()));
            outputs(m)
        })
        .collect()
}

fn cases(default: u32) -> u32 {
    std::env::var("TV_ENVELOPE_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// A test runner: a fixed seed by default, so `make test` is reproducible;
/// `TV_FUZZ_RANDOM=1` draws a fresh seed every run (the long target).
fn runner(config: Config) -> TestRunner {
    if std::env::var_os("TV_FUZZ_RANDOM").is_some() {
        TestRunner::new(config)
    } else {
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
    }
}

fn config(n: u32) -> Config {
    Config { cases: n, failure_persistence: None, max_shrink_iters: 200, ..Config::default() }
}

#[test]
fn random_inputs_stay_finite_and_within_the_drive_bounds() {
    let mut runner = runner(config(cases(24)));
    let strat = (prop::collection::vec(seg(), 1..8), prop_oneof![Just(0.228), -2.0f64..2.0, Just(0.0)], any::<bool>());
    let res = runner.run(&strat, |(segs, v0, coupling)| {
        let mut m = TrackedVehicle::new();
        m.set_real(vr::V0, v0).unwrap();
        m.set_boolean(vr::COUPLING, coupling).unwrap();
        m.exit_initialization().map_err(|e| TestCaseError::fail(format!("{e:?}")))?;
        let p = Phys::of(&m);
        let h = 0.05;
        let inputs = sample(&segs, h, 10.0);
        let traj = simulate(&mut m, &inputs, h);
        let mut w_max = 0.0f64;
        for (k, (y, &(l, r))) in traj.iter().zip(&inputs).enumerate() {
            w_max = w_max.max(l.abs()).max(r.abs());
            prop_assert!(y.iter().all(|x| x.is_finite()), "step {k}: non-finite output {y:?}");
            let b = v0.abs().max(p.r * w_max);
            let (u, v, yaw) = (y[3], y[4], y[5]);
            prop_assert!(u.abs() <= b + 1e-9 + 1e-6 * b, "step {k}: |u| = {} exceeds B = {b}", u.abs());
            let e = 0.5 * p.m * (u * u + v * v) + 0.5 * p.i_z * yaw * yaw;
            let e_b = (0.5 * p.m * b * b).max(0.5 * p.i_z * (b / p.b).powi(2));
            if b > 0.0 {
                seen(0, u.abs() / b);
                seen(1, e / e_b);
            }
            prop_assert!(e <= e_b * (1.0 + 1e-6) + 1e-15, "step {k}: kinetic energy {e} exceeds E_B = {e_b}");
        }
        Ok(())
    });
    let s = *SEEN.lock().unwrap();
    println!("envelope: largest |u|/B = {:.6}, largest E/E_B = {:.6}", s[0], s[1]);
    if let Err(e) = res {
        panic!("{e}");
    }
}

#[test]
fn swapping_the_tracks_mirrors_the_motion() {
    let mut runner = runner(config(cases(16)));
    let strat = (prop::collection::vec(seg(), 1..6), prop_oneof![Just(0.228), -1.0f64..1.0]);
    let res = runner.run(&strat, |(segs, v0)| {
        let h = 0.05;
        let inputs = sample(&segs, h, 6.0);
        let swapped: Vec<_> = inputs.iter().map(|&(l, r)| (r, l)).collect();
        let a = simulate(&mut vehicle(&[(vr::V0, v0)], &[]).unwrap(), &inputs, h);
        let b = simulate(&mut vehicle(&[(vr::V0, v0)], &[]).unwrap(), &swapped, h);
        // index map and sign of the mirror image of each output
        const MAP: [(usize, f64); 13] =
            [(0, 1.0), (1, -1.0), (2, -1.0), (3, 1.0), (4, -1.0), (5, -1.0), (6, 1.0), (7, -1.0), (9, 1.0), (8, 1.0), (11, 1.0), (10, 1.0), (12, -1.0)];
        for (k, (ya, yb)) in a.iter().zip(&b).enumerate() {
            for (i, &(j, sign)) in MAP.iter().enumerate() {
                let (x, y) = (ya[i], sign * yb[j]);
                prop_assert!(
                    (x - y).abs() <= 1e-12 + 1e-9 * x.abs().max(y.abs()),
                    "step {k}: output {} = {x}, mirror image {y}",
                    OUTS[i]
                );
            }
        }
        Ok(())
    });
    if let Err(e) = res {
        panic!("{e}");
    }
}

#[test]
fn at_rest_with_zero_inputs_nothing_moves() {
    let mut runner = runner(config(cases(8)));
    let strat = (-100.0f64..100.0, -100.0f64..100.0, -7.0f64..7.0, 0i32..2);
    let res = runner.run(&strat, |(x0, y0, psi0, solver)| {
        let mut m = vehicle(&[(vr::V0, 0.0), (vr::X0, x0), (vr::Y0, y0), (vr::PSI0, psi0)], &[(vr::SOLVER, solver)]).unwrap();
        let inputs = vec![(0.0, 0.0); 100];
        let traj = simulate(&mut m, &inputs, 0.1);
        for (k, y) in traj.iter().enumerate() {
            prop_assert_eq!(y[0], x0, "X moved at step {}", k);
            prop_assert_eq!(y[1], y0, "Y moved at step {}", k);
            prop_assert_eq!(y[2], psi0, "psi moved at step {}", k);
            prop_assert!(y[3] == 0.0 && y[4] == 0.0 && y[5] == 0.0, "velocity not exactly zero at step {k}: {y:?}");
        }
        Ok(())
    });
    if let Err(e) = res {
        panic!("{e}");
    }
}

#[test]
fn braking_with_zero_inputs_comes_to_rest() {
    let mut runner = runner(config(cases(8)));
    let res = runner.run(&(-3.0f64..3.0, 0.0f64..6.0), |(v0, w)| {
        let mut m = vehicle(&[(vr::V0, v0)], &[]).unwrap();
        // a turn first, so that u, v and r are all non-zero, then zero input
        let mut inputs = vec![(w, -w / 2.0); 20];
        inputs.extend(vec![(0.0, 0.0); 190]);
        let traj = simulate(&mut m, &inputs, 0.05);
        let y = traj.last().unwrap();
        prop_assert!(y[3].abs() < 1e-9 && y[4].abs() < 1e-9 && y[5].abs() < 1e-9, "still moving after 9.5 s of zero input: {y:?}");
        Ok(())
    });
    if let Err(e) = res {
        panic!("{e}");
    }
}

#[test]
fn default_solver_agrees_with_a_fine_fixed_step() {
    let mut runner = runner(config(cases(3)));
    let res = runner.run(&prop::collection::vec(seg(), 1..4), |segs| {
        let h = 0.05;
        let inputs = sample(&segs, h, 1.0);
        let coarse = simulate(&mut vehicle(&[], &[(vr::SOLVER, 1)]).unwrap(), &inputs, h);
        let fine = simulate(&mut vehicle(&[(vr::H, 1e-6)], &[(vr::SOLVER, 0)]).unwrap(), &inputs, h);
        for (k, (a, b)) in coarse.iter().zip(&fine).enumerate() {
            for i in 0..6 {
                let d = (a[i] - b[i]).abs();
                if i < 3 {
                    // positions: the contract's 1e-5 m (rad for psi)
                    seen(2, d);
                    prop_assert!(d <= 1e-5, "step {k}: position {i}: default {} vs fine ode3 {}", a[i], b[i]);
                } else {
                    // velocities: global error of an rtol = 1e-6 controller, with margin
                    seen(4, d / (1e-2 + b[i].abs()));
                    prop_assert!(d <= 1e-6 + 1e-4 * b[i].abs(), "step {k}: velocity {i}: default {} vs fine ode3 {}", a[i], b[i]);
                }
            }
        }
        Ok(())
    });
    let s = *SEEN.lock().unwrap();
    println!("default solver vs ode3 h = 1e-6: largest position difference {:e}, largest relative velocity difference {:e}", s[2], s[4]);
    if let Err(e) = res {
        panic!("{e}");
    }
}

#[test]
fn default_solver_does_not_depend_on_the_communication_step() {
    let mut runner = runner(config(cases(4)));
    let res = runner.run(&prop::collection::vec((omega(), omega()), 1..5), |holds| {
        // each hold lasts 1 s; sample at 0.2 s and at 0.01 s
        let coarse_in: Vec<_> = holds.iter().flat_map(|&w| vec![w; 5]).collect();
        let fine_in: Vec<_> = holds.iter().flat_map(|&w| vec![w; 100]).collect();
        let a = simulate(&mut vehicle(&[], &[]).unwrap(), &coarse_in, 0.2);
        let b = simulate(&mut vehicle(&[], &[]).unwrap(), &fine_in, 0.01);
        for (k, ya) in a.iter().enumerate() {
            let yb = &b[(k + 1) * 20 - 1];
            for i in 0..3 {
                seen(3, (ya[i] - yb[i]).abs());
                prop_assert!((ya[i] - yb[i]).abs() <= 1e-5, "t = {}: state {i}: {} (0.2 s steps) vs {} (0.01 s steps)", 0.2 * (k + 1) as f64, ya[i], yb[i]);
            }
        }
        Ok(())
    });
    println!("communication step 0.2 s vs 0.01 s: largest position difference {:e}", SEEN.lock().unwrap()[3]);
    if let Err(e) = res {
        panic!("{e}");
    }
}

/// Each parameter at its table min and max (the others at their start
/// values): initialisation either fails with a message naming the parameter,
/// or the model simulates sanely (finite outputs, drive bounds).
#[test]
fn parameters_at_the_edges_simulate_or_are_rejected_by_name() {
    let mut failures = Vec::new();
    let mut rejected = Vec::new();
    for var in VARIABLES {
        if var.causality != model_description::Causality::Parameter {
            continue;
        }
        let Kind::Real { min: Some(lo), max: Some(hi), .. } = var.kind else { continue };
        for x in [lo, hi] {
            let mut m = TrackedVehicle::new();
            if let Err(e) = m.set_real(var.value_reference, x) {
                failures.push(format!("{} = {x}: set_real refused a value inside [min, max]: {e:?}", var.name));
                continue;
            }
            match m.exit_initialization() {
                Err(ModelError::Error(msg) | ModelError::Discard(msg)) => {
                    let named = msg
                        .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                        .any(|w| w == var.name);
                    if !named {
                        failures.push(format!("{} = {x}: rejected, but the message does not name it: {msg:?}", var.name));
                    } else {
                        rejected.push(format!("{} = {x}", var.name));
                    }
                }
                Ok(()) => {
                    // 0.5 s, but never more than 20 000 of the solver's largest steps
                    let h_max = m.real(vr::H).unwrap().min(m.real(vr::H_MAX).unwrap());
                    let t_end = 0.5f64.min(2e4 * h_max);
                    let steps = 10;
                    let h = t_end / steps as f64;
                    let p = Phys::of(&m);
                    let v0 = m.real(vr::V0).unwrap();
                    for k in 0..steps {
                        m.set_real(vr::OMEGA_L, 20.0).unwrap();
                        m.set_real(vr::OMEGA_R, -10.0).unwrap();
                        if let Err(e) = m.do_step(h) {
                            failures.push(format!("{} = {x}: accepted, then step {k} failed: {e:?}", var.name));
                            break;
                        }
                        let y = outputs(&mut m);
                        let b = v0.abs().max(p.r * 20.0);
                        if !y.iter().all(|v| v.is_finite()) || y[3].abs() > b * (1.0 + 1e-6) + 1e-9 {
                            failures.push(format!("{} = {x}: accepted, then at t = {} outputs {y:?} (bound {b})", var.name, m.time()));
                            break;
                        }
                    }
                }
            }
        }
    }
    println!("parameters rejected at initialisation (by name): {rejected:?}");
    assert!(failures.is_empty(), "{} problems:\n{}", failures.len(), failures.join("\n"));
}

/// The integer and boolean options at both ends: every combination of
/// traction law, solver and coupling simulates a stop, the paper's forward
/// run and a turn without error, finite and within the drive bounds.
#[test]
fn every_option_combination_simulates() {
    let mut failures = Vec::new();
    for law in [0, 1] {
        for solver in [0, 1] {
            for coupling in [false, true] {
                let mut m = TrackedVehicle::new();
                m.set_integer(vr::TRACTION_LAW, law).unwrap();
                m.set_integer(vr::SOLVER, solver).unwrap();
                m.set_boolean(vr::COUPLING, coupling).unwrap();
                m.exit_initialization().unwrap();
                let p = Phys::of(&m);
                let v0 = m.real(vr::V0).unwrap();
                let mut inputs = vec![(0.0, 0.0); 4];
                inputs.extend(vec![(4.0, 4.0); 20]);
                inputs.extend(vec![(4.0, 2.0); 20]);
                let t0 = std::time::Instant::now();
                for (k, &(l, r)) in inputs.iter().enumerate() {
                    m.set_real(vr::OMEGA_L, l).unwrap();
                    m.set_real(vr::OMEGA_R, r).unwrap();
                    if let Err(e) = m.do_step(0.05) {
                        failures.push(format!("law {law}, solver {solver}, coupling {coupling}: step {k} at t = {}: {e:?} (after {:.1} s)", m.time(), t0.elapsed().as_secs_f64()));
                        break;
                    }
                    let y = outputs(&mut m);
                    let b = v0.abs().max(p.r * 4.0);
                    if !y.iter().all(|x| x.is_finite()) || y[3].abs() > b * (1.0 + 1e-6) + 1e-9 {
                        failures.push(format!("law {law}, solver {solver}, coupling {coupling}: step {k}: {y:?}"));
                        break;
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
