//! Exact derivatives (issue 11 item 3, model side): the forward-mode
//! `A, B, C, D` and directional derivatives of `model::deriv` against
//! central differences at random points of the envelope |omega| <= 20 rad/s,
//! for both lateral laws, both traction laws, coupling on and off, the track
//! and the wheel contact (lateral law 1); and with
//! the stiction modes frozen (`model::hybrid`).
//!
//! Central differences are Richardson-extrapolated (steps h and h/2); an
//! entry is compared only where the right-hand side is smooth around the
//! point, detected by the two difference quotients agreeing (a kink or a
//! mode switch within 2h makes them disagree). Relative error <= 1e-6.

use tracked_vehicle::model::deriv::{self, N_INPUTS, N_OUTPUTS, N_STATES};
use tracked_vehicle::model::hybrid::{self, Modes};
use tracked_vehicle::model::rhs::{self, Consts};
use tracked_vehicle::model::*;

struct Rng(u64);
impl Rng {
    fn uni(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// A random point: state and inputs, velocities at several scales (inside
/// and outside the stiction bands and the slip-denominator floor).
fn point(g: &mut Rng) -> (State, [f64; 2]) {
    let sc = [1.0, 0.3, 0.03, 0.003][(g.uni().abs() * 4.0) as usize % 4];
    let x = [
        5.0 * g.uni(),
        5.0 * g.uni(),
        3.2 * g.uni(),
        0.5 * sc * g.uni(),
        0.05 * sc * g.uni(),
        2.0 * sc * g.uni(),
    ];
    (x, [20.0 * g.uni(), 20.0 * g.uni()])
}

/// The 6 derivatives and the outputs as one vector.
type Eval<'a> = dyn Fn(&State, [f64; 2]) -> [f64; N_STATES + N_OUTPUTS] + 'a;

fn full(c: &Consts, frozen: Option<Modes>) -> impl Fn(&State, [f64; 2]) -> [f64; N_STATES + N_OUTPUTS] + '_ {
    move |x, om| {
        let (d, s) = match frozen {
            None => rhs::eval(c, x, om).map_sig(),
            Some(m) => hybrid::rhs_frozen(c, x, om, &m),
        };
        let mut o = [0.0; N_STATES + N_OUTPUTS];
        o[..6].copy_from_slice(&d);
        o[6..].copy_from_slice(&deriv::outputs_of(x, &s));
        o
    }
}

trait MapSig {
    fn map_sig(self) -> (State, Signals);
}
impl MapSig for (State, rhs::VelRhs) {
    fn map_sig(self) -> (State, Signals) {
        (self.0, self.1.signals)
    }
}

/// Checks one point; returns (entries compared, entries skipped as not smooth).
fn check_point(f: &Eval<'_>, lin: &deriv::Linearization, x: &State, om: [f64; 2], what: &str) -> (usize, usize) {
    let steps = [1e-5, 1e-5, 1e-5, 1e-6, 1e-6, 1e-5, 1e-4, 1e-4];
    let (mut ok, mut skipped) = (0, 0);
    for j in 0..N_STATES + N_INPUTS {
        let at = |h: f64| {
            let (mut xp, mut xm, mut op, mut omm) = (*x, *x, om, om);
            if j < N_STATES {
                xp[j] += h;
                xm[j] -= h;
            } else {
                op[j - N_STATES] += h;
                omm[j - N_STATES] -= h;
            }
            let (a, b) = (f(&xp, op), f(&xm, omm));
            let mut d = [0.0; N_STATES + N_OUTPUTS];
            for i in 0..d.len() {
                d[i] = (a[i] - b[i]) / (2.0 * h);
            }
            d
        };
        let h = steps[j];
        let (d1, d2) = (at(h), at(0.5 * h));
        let an = |i: usize| match (i < N_STATES, j < N_STATES) {
            (true, true) => lin.a[i][j],
            (true, false) => lin.b[i][j - N_STATES],
            (false, true) => lin.c[i - N_STATES][j],
            (false, false) => lin.d[i - N_STATES][j - N_STATES],
        };
        // Scale of each row: its largest derivative.
        for i in 0..N_STATES + N_OUTPUTS {
            let row_max = (0..N_STATES + N_INPUTS)
                .map(|jj| match (i < N_STATES, jj < N_STATES) {
                    (true, true) => lin.a[i][jj].abs(),
                    (true, false) => lin.b[i][jj - N_STATES].abs(),
                    (false, true) => lin.c[i - N_STATES][jj].abs(),
                    (false, false) => lin.d[i - N_STATES][jj - N_STATES].abs(),
                })
                .fold(0.0, f64::max);
            let floor = 1e-3 * row_max + 1e-9;
            let fd = (4.0 * d2[i] - d1[i]) / 3.0;
            let smooth = (d1[i] - d2[i]).abs() <= 1e-7 * d2[i].abs().max(floor);
            if !smooth {
                skipped += 1;
                continue;
            }
            let a = an(i);
            // What central differences can resolve: rounding of f over 2h.
            let fmax = f(x, om)[i].abs().max(1.0);
            let rounding = 8.0 * f64::EPSILON * fmax / h;
            assert!(
                (a - fd).abs() <= 1e-6 * a.abs().max(floor) + rounding,
                "{what}: x {x:?} om {om:?}: d{}/d{} exact {a:e} central {fd:e}",
                if i < N_STATES { format!("({})'", deriv::STATE_NAMES[i]) } else { deriv::OUTPUT_NAMES[i - N_STATES].to_string() },
                if j < N_STATES { deriv::STATE_NAMES[j] } else { deriv::INPUT_NAMES[j - N_STATES] }
            );
            ok += 1;
        }
    }
    (ok, skipped)
}

fn configs() -> Vec<(String, Options)> {
    let mut v = vec![];
    let laws = [
        (LateralLaw::Coulomb, Contact::Track),
        (LateralLaw::ShearDisplacement, Contact::Track),
        (LateralLaw::ShearDisplacement, Contact::Wheels),
    ];
    for (lateral_law, contact) in laws {
        for traction_law in [TractionLaw::JanosiHanamoto, TractionLaw::AsPrinted] {
            for coupling in [true, false] {
                v.push((
                    format!("{lateral_law:?}/{contact:?}/{traction_law:?}/coupling {coupling}"),
                    Options { lateral_law, traction_law, coupling, contact, ..Options::default() },
                ));
            }
        }
    }
    v
}

#[test]
fn jacobians_match_central_differences_at_random_points() {
    let mut g = Rng(0x2545_F491_4F6C_DD1D);
    for (name, o) in configs() {
        let c = Consts::new(&Params::default(), &o);
        let (mut ok, mut skipped) = (0, 0);
        for _ in 0..250 {
            let (x, om) = point(&mut g);
            let lin = deriv::linearize(&c, &x, om, None);
            // The values are the model's.
            let (xdot, _) = rhs::eval(&c, &x, om);
            for i in 0..6 {
                assert!((lin.xdot[i] - xdot[i]).abs() <= 1e-13 * xdot[i].abs().max(1.0));
            }
            let f = full(&c, None);
            let (a, b) = check_point(&f, &lin, &x, om, &name);
            ok += a;
            skipped += b;
        }
        let frac = skipped as f64 / (ok + skipped) as f64;
        println!("{name}: {ok} entries within 1e-6, {skipped} skipped (not smooth at the point)");
        assert!(frac < 0.05, "{name}: {skipped} of {} entries not smooth", ok + skipped);
    }
}

#[test]
fn frozen_mode_jacobians_match_central_differences_of_the_frozen_rhs() {
    let mut g = Rng(0x9E37_79B9_7F4A_7C15);
    for (name, o) in configs() {
        if o.traction_law == TractionLaw::AsPrinted {
            continue; // jumps at zero slip: no frozen mode makes it smooth
        }
        let c = Consts::new(&Params::default(), &o);
        let (mut ok, mut skipped) = (0, 0);
        for _ in 0..250 {
            let (x, om) = point(&mut g);
            let m = hybrid::modes_at(&c, &x, om);
            let lin = deriv::linearize(&c, &x, om, Some(&m.0));
            let f = full(&c, Some(m));
            let (a, b) = check_point(&f, &lin, &x, om, &name);
            ok += a;
            skipped += b;
        }
        let frac = skipped as f64 / (ok + skipped) as f64;
        println!("{name} (frozen): {ok} entries within 1e-6, {skipped} skipped");
        assert!(frac < 0.05, "{name}: {skipped} of {} entries not smooth", ok + skipped);
    }
}

#[test]
fn directional_derivative_is_a_dx_plus_b_du() {
    let mut g = Rng(12345);
    for (name, o) in configs() {
        let c = Consts::new(&Params::default(), &o);
        for _ in 0..100 {
            let (x, om) = point(&mut g);
            let dx: State = [g.uni(), g.uni(), g.uni(), g.uni(), g.uni(), g.uni()];
            let du = [g.uni(), g.uni()];
            let lin = deriv::linearize(&c, &x, om, None);
            let d = deriv::directional(&c, &x, om, &dx, du, None);
            for i in 0..N_STATES {
                let s: f64 = (0..6).map(|j| lin.a[i][j] * dx[j]).sum::<f64>() + (0..2).map(|j| lin.b[i][j] * du[j]).sum::<f64>();
                let scale: f64 = (0..6).map(|j| (lin.a[i][j] * dx[j]).abs()).sum::<f64>() + (0..2).map(|j| (lin.b[i][j] * du[j]).abs()).sum::<f64>();
                assert!((d.dxdot[i] - s).abs() <= 1e-9 * scale.max(1e-300), "{name}: row {i}: {} vs {s} (x {x:?} om {om:?} A {:?} B {:?})", d.dxdot[i], lin.a[i], lin.b[i]);
            }
            for i in 0..N_OUTPUTS {
                let s: f64 = (0..6).map(|j| lin.c[i][j] * dx[j]).sum::<f64>() + (0..2).map(|j| lin.d[i][j] * du[j]).sum::<f64>();
                let scale: f64 = (0..6).map(|j| (lin.c[i][j] * dx[j]).abs()).sum::<f64>() + (0..2).map(|j| (lin.d[i][j] * du[j]).abs()).sum::<f64>();
                assert!((d.dy[i] - s).abs() <= 1e-9 * scale.max(1e-300), "{name}: output {i}");
            }
        }
    }
}

#[test]
fn structure_kinematic_rows_and_output_identities() {
    // Exact structure: X, Y do not enter; psi' = r; outputs X..yaw_rate are the states.
    let c = Consts::new(&Params::default(), &Options { lateral_law: LateralLaw::ShearDisplacement, ..Options::default() });
    let x = [1.0, 2.0, 0.3, 0.08, 0.001, 0.2];
    let lin = deriv::linearize(&c, &x, [4.0, 2.0], None);
    for i in 0..6 {
        assert_eq!(lin.a[i][0], 0.0);
        assert_eq!(lin.a[i][1], 0.0);
    }
    assert_eq!(lin.a[2], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert_eq!(lin.a[0][3], 0.3f64.cos());
    for i in 0..6 {
        for j in 0..6 {
            assert_eq!(lin.c[i][j], if i == j { 1.0 } else { 0.0 });
        }
        assert_eq!(lin.d[i], [0.0, 0.0]);
    }
    // The tracks drive: d(u')/d(omega) > 0, and the yaw rate follows omega_R - omega_L.
    assert!(lin.b[3][0] > 0.0 && lin.b[3][1] > 0.0);
    assert!(lin.b[5][1] > 0.0 && lin.b[5][0] < 0.0);
}
