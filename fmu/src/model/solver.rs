//! Solvers: the paper's fixed-step Bogacki–Shampine ode3 (`solver = 0`) and
//! the default adaptive, L-stable Rosenbrock method (`solver = 1`).
//!
//! # Default solver: adaptive Rosenbrock 2(3), "ode23s"
//!
//! The modified Rosenbrock pair of Shampine & Reichelt (1997, MATLAB's
//! `ode23s`): the solution is advanced with a second-order L-stable
//! linearly implicit formula (`γ = 1/(2+√2)`), the local error is estimated
//! with the embedded third-order formula (which needs the exact Jacobian,
//! hence the analytic one below); three stages,
//! first-same-as-last, one 3×3 linear system (factored once per step) solved
//! three times.
//!
//! Why: the model is stiff exactly where the paper's explicit ode3 chatters.
//! Janosi–Hanamoto traction near zero slip gives eigenvalues ≈ −3000/s at
//! 4 rad/s and ≈ −31 000/s at low speed (slip denominator `v_eps`); the
//! sticking bands of eq (16) add −400 … −3800/s. An explicit pair would need
//! steps below ~0.1 ms there (10⁵ steps per 10 s); an L-stable method damps
//! those modes at any step, so the step is set by accuracy and by the cap
//! `h_max` (option `h_max`, 10 ms by default). The right-hand side is only
//! piecewise smooth (stiction band edges, `max` in the slip denominator); a
//! one-step method with error control restarts cleanly at every kink, and
//! low order is not a loss at these step sizes.
//!
//! Jacobian: the velocity subsystem `(u, v, r)` does not depend on
//! `(X, Y, ψ)`; its 3×3 block is analytic on the active branch of each
//! piecewise definition ([`super::rhs::velocity_rhs_jac`], checked against
//! finite differences in the tests) and comes with the first-same-as-last
//! evaluation; the kinematic rows (eqs (14)–(15)) are analytic and the
//! block-triangular system is solved by substitution. Cost per step: two
//! right-hand sides (one with Jacobian), one 3×3 inverse, three solves.
//!
//! Error control: max norm of `err_i / (atol + rtol·max(|y_i|, |y_new_i|))`
//! over all six states; step factor `0.8·err^(−1/3)` within [0.2, 5]; steps
//! never cross a communication point (the last one is trimmed, a remainder
//! smaller than 2 steps is split in halves); the last untrimmed step size is
//! kept between calls ([`SolverMemory`]) and serialized.
//!
//! Subnormals: a velocity that the stiction rule holds in its sticking case
//! decays exponentially to 0 and would pass through subnormal numbers (slow
//! on x86). After every accepted step a velocity that is sticking and smaller
//! than [`FLUSH_REL`]·eps (1e-22 m/s, rad/s with the default bands) is set to
//! exactly 0 (both solvers). The effect on positions is < 1e-24 m.
//!
//! Traction law 1 (as printed) jumps at zero slip (`s(0+) = 1 − K/l`,
//! `s(0) = 0`), a sliding mode that error control cannot resolve; for it the
//! solver accepts steps at a floor of 1e-5 s ([`LAW1_H_FLOOR`], independent
//! of solver 0's `h`; [`Tolerances::h_floor`]):
//! bounded cost (≈ 0.3 s per 10-s run, ~1e6 steps); the result converges to
//! first order in the floor (measured on 4/4 and 4/2 vs a 1e-7 s floor:
//! floor 1e-4 s → 2e-3 / 1.2e-2 m, 1e-5 s (default) → 2e-4 / 1.2e-3 m,
//! 1e-6 s → 1.7e-5 / 1.1e-4 m). The floor is 0 (pure error control) for
//! the default law 0.
//!
//! # Measured (release build, defaults rtol 1e-6, atol 1e-9, h_max = 10 ms)
//!
//! `cargo test --release -p tracked_vehicle --test model_accuracy -- --ignored --nocapture --test-threads=1`
//!
//! Reference: this solver at rtol 1e-11, atol 1e-14, h_max = 0.1 ms, itself
//! within 1.3e-8 m of fixed BS3 at h = 1e-6 s on the cases checked. Max
//! |ΔX|, |ΔY| over 10 s sampled every 0.1 s, communication step 10 ms:
//! paper 4/4 6e-9 m, paper 4/2 1.2e-7, step 20/10 3.2e-6, ramp 0→20 turning
//! 2e-7, reversals ≤ 4.8e-7, full stops ≤ 7.2e-8, stop-and-go 0↔1 rad/s
//! 6.9e-10, sine ±20 rad/s 8.8e-7, pivot and standing still 0 (exact).
//! Communication step 1 ms vs 10 ms vs 100 ms: ≤ 3.1e-6 m on all of them
//! (the contract asks 1e-5 m). With `h_max` = 1 ms (10x the steps): ≤ 6.5e-7
//! m from the reference and ≤ 9e-8 m between communication steps.
//! The paper's ode3 at h = 1 ms is 2.6e-4 m off on 4/4 and chatters.
//! Cost of a 10-s paper manoeuvre at comm step 10 ms: ≈ 0.35 ms (about 1100
//! steps; ≈ 2 ms with h_max = 1 ms), see `benches/manoeuvre.rs`
//! (`cargo bench -p tracked_vehicle`).

use super::rhs::{eval_motion, eval_motion_jac, Consts, Jac3, Mode};
use super::State;

/// A sticking velocity below `FLUSH_REL · eps` is set to exactly 0.
pub const FLUSH_REL: f64 = 1e-20;

/// Safety cap on internal steps per communication step.
pub const MAX_STEPS_PER_CALL: u64 = 50_000_000;

/// Solver memory carried between communication steps (part of the FMU state).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolverMemory {
    /// Last proposed step size of the default solver; 0 = none yet.
    pub h_last: f64,
}

/// Counters of one call, for tests and benchmarks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    pub steps: u64,
    pub rejected: u64,
    pub evals: u64,
    /// Steps accepted at the floor `h_floor` with an error estimate > 1.
    pub forced: u64,
    /// Smallest accepted step (0 when none).
    pub h_min_used: f64,
}

/// Set sticking velocities below the flush threshold to exactly 0 (and, under
/// lateral law 1, `v` and `r`, which have no stiction case and decay
/// exponentially to 0 through the lateral shear stiffness); returns true when
/// the state changed.
#[inline]
fn flush(c: &Consts, y: &mut State, modes: &[Mode; 3]) -> bool {
    let eps = [c.v_eps, c.v_eps, c.r_eps];
    let mut changed = false;
    for k in 0..3 {
        let w = y[3 + k];
        let held = matches!(modes[k], Mode::Sticking | Mode::Smooth);
        if w != 0.0 && held && w.abs() < FLUSH_REL * eps[k] {
            y[3 + k] = 0.0;
            changed = true;
        }
    }
    changed
}

/// Cube root of a positive normal `x` by IEEE-754 arithmetic alone, without the C maths
/// library: the step-size factor must not depend on the platform (glibc's and mingw's
/// `cbrt` round differently on about half of all arguments, which made the win64 and
/// linux64 step sequences, and so their results, differ at 1e-12). A guess from the bit
/// pattern (the exponent divided by 3, within 3.3 %) and four Newton steps (error below
/// 3e-16 on the whole range used, 0.004 ... 64).
#[inline]
fn cbrt_ieee(x: f64) -> f64 {
    let mut y = f64::from_bits(x.to_bits() / 3 + 0x2A9F_7893_782D_A1CE);
    for _ in 0..4 {
        y -= (y * y * y - x) / (3.0 * y * y);
    }
    y
}

#[inline]
fn axpy(y: &State, a: f64, x: &State) -> State {
    let mut o = *y;
    for i in 0..6 {
        o[i] += a * x[i];
    }
    o
}

#[inline]
fn all_finite(y: &State) -> bool {
    y.iter().all(|v| v.is_finite())
}

/// Number and size of the fixed steps covering `step` with nominal `h`:
/// `n` equal steps when `step/h` is an integer up to rounding (1e-9
/// relative), else `floor(step/h)` steps of `h` and one shorter.
pub fn fixed_step_plan(step: f64, h: f64) -> (u64, f64, f64) {
    let n = step / h;
    let nr = n.round();
    if nr >= 1.0 && (n - nr).abs() <= 1e-9 * nr {
        (nr as u64, step / nr, 0.0)
    } else {
        let nf = n.floor();
        let rest = step - nf * h;
        (nf as u64, h, rest)
    }
}

/// The paper's ode3: fixed-step Bogacki–Shampine over one communication step.
/// Inputs are held. On error `y` is unchanged.
pub fn fixed_bs3(
    c: &Consts,
    y: &mut State,
    omega: [f64; 2],
    step: f64,
    h: f64,
) -> Result<Stats, String> {
    if step / h > MAX_STEPS_PER_CALL as f64 {
        return Err(format!(
            "fixed-step ode3: step {step} / h {h} is more than {MAX_STEPS_PER_CALL} steps in one communication step"
        ));
    }
    let (n, hf, rest) = fixed_step_plan(step, h);
    let mut st = Stats::default();
    let mut z = *y;
    let (mut k1, _) = eval_motion(c, &z, omega);
    st.evals += 1;
    let total = n + u64::from(rest > 0.0);
    for j in 0..total {
        let hh = if j < n { hf } else { rest };
        let (k2, _) = eval_motion(c, &axpy(&z, 0.5 * hh, &k1), omega);
        let (k3, _) = eval_motion(c, &axpy(&z, 0.75 * hh, &k2), omega);
        let mut zn = z;
        for i in 0..6 {
            zn[i] += hh * (2.0 / 9.0 * k1[i] + 1.0 / 3.0 * k2[i] + 4.0 / 9.0 * k3[i]);
        }
        if !all_finite(&zn) {
            return Err(format!(
                "fixed-step ode3 produced a non-finite state at step {j} (h = {hh})"
            ));
        }
        let (mut k4, modes) = eval_motion(c, &zn, omega);
        st.evals += 3;
        if flush(c, &mut zn, &modes) {
            k4 = eval_motion(c, &zn, omega).0;
            st.evals += 1;
        }
        z = zn;
        k1 = k4;
        st.steps += 1;
    }
    *y = z;
    Ok(st)
}

/// Tolerances and step cap of the default solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    pub rtol: f64,
    pub atol: f64,
    pub h_max: f64,
    /// Steps this small are accepted whatever the error estimate (0 = never):
    /// only for right-hand sides with sliding-mode discontinuities (traction
    /// law 1, whose shear factor jumps at zero slip), where error control
    /// alone would shrink the step without end.
    pub h_floor: f64,
}

/// Step floor of the default solver under traction law 1 (s): a constant,
/// independent of solver 0's step `h` (issue 8: it used to be `1e-2·h`, so a
/// small `h` made law 1 ~1000x slower with the default solver).
pub const LAW1_H_FLOOR: f64 = 1e-5;

impl Tolerances {
    /// Tolerances of the options: `h_floor = 0` for traction law 0 (pure
    /// error control), [`LAW1_H_FLOOR`] (at most `h_max`) for traction law 1.
    /// Solver 0's `h` plays no part.
    pub fn of(o: &super::Options) -> Self {
        let h_floor = match o.traction_law {
            super::TractionLaw::JanosiHanamoto => 0.0,
            super::TractionLaw::AsPrinted => LAW1_H_FLOOR.min(o.h_max),
        };
        Tolerances {
            rtol: o.rtol,
            atol: o.atol,
            h_max: o.h_max,
            h_floor,
        }
    }
}

/// `(I − γ h J)⁻¹` applied by block substitution: 3×3 velocity block by its
/// explicit inverse, kinematic rows (eqs (14)–(15)) analytic.
struct WSolve {
    inv: [[f64; 3]; 3],
    gh: f64,
    cos: f64,
    sin: f64,
    xdot: f64,
    ydot: f64,
}

impl WSolve {
    fn new(jac: &Jac3, gh: f64, (sin, cos): (f64, f64), dy: &State) -> Option<Self> {
        let mut a = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] = if i == j { 1.0 } else { 0.0 } - gh * jac[i][j];
            }
        }
        let c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
        let c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
        let c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
        let det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
        if !det.is_finite() || det.abs() < 1e-300 {
            return None;
        }
        let id = 1.0 / det;
        let inv = [
            [
                c00 * id,
                (a[0][2] * a[2][1] - a[0][1] * a[2][2]) * id,
                (a[0][1] * a[1][2] - a[0][2] * a[1][1]) * id,
            ],
            [
                c01 * id,
                (a[0][0] * a[2][2] - a[0][2] * a[2][0]) * id,
                (a[0][2] * a[1][0] - a[0][0] * a[1][2]) * id,
            ],
            [
                c02 * id,
                (a[0][1] * a[2][0] - a[0][0] * a[2][1]) * id,
                (a[0][0] * a[1][1] - a[0][1] * a[1][0]) * id,
            ],
        ];
        Some(WSolve {
            inv,
            gh,
            cos,
            sin,
            xdot: dy[0],
            ydot: dy[1],
        })
    }

    #[inline]
    fn solve(&self, b: &State) -> State {
        let m = &self.inv;
        let xu = m[0][0] * b[3] + m[0][1] * b[4] + m[0][2] * b[5];
        let xv = m[1][0] * b[3] + m[1][1] * b[4] + m[1][2] * b[5];
        let xr = m[2][0] * b[3] + m[2][1] * b[4] + m[2][2] * b[5];
        let g = self.gh;
        // Rows X, Y, psi of (I − γhJ) x = b, with ∂Ẋ/∂ψ = −Ẏ, ∂Ẏ/∂ψ = Ẋ.
        let xpsi = b[2] + g * xr;
        let xx = b[0] + g * (-self.ydot * xpsi + self.cos * xu - self.sin * xv);
        let xy = b[1] + g * (self.xdot * xpsi + self.sin * xu + self.cos * xv);
        [xx, xy, xpsi, xu, xv, xr]
    }
}

/// The default solver over one communication step of length `step`, inputs
/// held. On error `y` and `mem` are unchanged.
pub fn rosenbrock23(
    c: &Consts,
    y: &mut State,
    omega: [f64; 2],
    step: f64,
    tol: &Tolerances,
    mem: &mut SolverMemory,
) -> Result<Stats, String> {
    const D: f64 = 0.292_893_218_813_452_5; // 1/(2+√2)
    const E32: f64 = 7.414_213_562_373_095; // 6+√2
    let mut st = Stats::default();
    let mut z = *y;
    let mut t = 0.0;
    let mut h = if mem.h_last > 0.0 {
        mem.h_last.min(tol.h_max)
    } else {
        tol.h_max
    };
    let (mut f0, _, mut jac, mut sc) = eval_motion_jac(c, &z, omega);
    st.evals += 1;
    let h_min = 1e-14 * step.max(1e-3);
    loop {
        let rem = step - t;
        let (hh, last) = if h >= rem * (1.0 - 1e-9) {
            (rem, true)
        } else if 2.0 * h > rem {
            (0.5 * rem, false)
        } else {
            (h, false)
        };
        if st.steps + st.rejected >= MAX_STEPS_PER_CALL {
            return Err(format!("default solver: more than {MAX_STEPS_PER_CALL} internal steps in one communication step"));
        }
        if hh < h_min {
            return Err(format!(
                "default solver: step size underflow (h = {hh:e} at t + {t:e})"
            ));
        }
        let gh = D * hh;
        let w = match WSolve::new(&jac, gh, sc, &f0) {
            Some(w) => w,
            None => {
                h = 0.25 * hh;
                st.rejected += 1;
                continue;
            }
        };
        let k1 = w.solve(&f0);
        let (f1, _) = eval_motion(c, &axpy(&z, 0.5 * hh, &k1), omega);
        let mut b = [0.0; 6];
        for i in 0..6 {
            b[i] = f1[i] - k1[i];
        }
        let mut k2 = w.solve(&b);
        for i in 0..6 {
            k2[i] += k1[i];
        }
        let zn = axpy(&z, hh, &k2);
        let (f2, modes2, jac2, sc2) = eval_motion_jac(c, &zn, omega);
        st.evals += 2;
        for i in 0..6 {
            b[i] = f2[i] - E32 * (k2[i] - f1[i]) - 2.0 * (k1[i] - f0[i]);
        }
        let k3 = w.solve(&b);
        let mut err = 0.0f64;
        for i in 0..6 {
            let e = hh / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i]);
            let sc = tol.atol + tol.rtol * z[i].abs().max(zn[i].abs());
            err = err.max((e / sc).abs());
        }
        if !(err.is_finite() && all_finite(&zn) && all_finite(&f2)) {
            h = 0.25 * hh;
            st.rejected += 1;
            continue;
        }
        // (0.8/5)³: below it the factor is clamped at 5; (0.8/0.2)³ = 64: above it at 0.2.
        let fac = if err <= 0.004_096 {
            5.0
        } else if err >= 64.0 {
            0.2
        } else {
            (0.8 / cbrt_ieee(err)).clamp(0.2, 5.0)
        };
        if err > 1.0 {
            // (a trimmed last step may exceed the floor by rounding)
            if hh > tol.h_floor * (1.0 + 1e-6) {
                h = (hh * fac.min(0.9)).max(tol.h_floor);
                st.rejected += 1;
                continue;
            }
            st.forced += 1;
        }
        // Accepted.
        st.steps += 1;
        st.h_min_used = if st.h_min_used == 0.0 {
            hh
        } else {
            st.h_min_used.min(hh)
        };
        let mut zn = zn;
        (f0, jac, sc) = (f2, jac2, sc2);
        if flush(c, &mut zn, &modes2) {
            (f0, _, jac, sc) = eval_motion_jac(c, &zn, omega);
            st.evals += 1;
        }
        z = zn;
        let h_new = (hh * fac).max(tol.h_floor).min(tol.h_max);
        h = if hh < h {
            h_new.max(h).min(tol.h_max)
        } else {
            h_new
        };
        if last {
            break;
        }
        t += hh;
    }
    *y = z;
    mem.h_last = h;
    Ok(st)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Options, Params};

    #[test]
    fn cbrt_without_libm_is_the_cube_root() {
        let mut x = 0.004_096f64;
        while x < 64.0 {
            let y = cbrt_ieee(x);
            assert!((y / x.cbrt() - 1.0).abs() < 4e-16, "x = {x}: {y} vs {}", x.cbrt());
            x *= 1.000_37;
        }
    }

    #[test]
    fn fixed_plan_counts() {
        assert_eq!(fixed_step_plan(0.01, 0.001), (10, 0.01 / 10.0, 0.0));
        assert_eq!(fixed_step_plan(0.1, 0.001).0, 100);
        assert_eq!(fixed_step_plan(0.3, 0.1).0, 3);
        assert_eq!(fixed_step_plan(0.001, 0.001), (1, 0.001, 0.0));
        let (n, hf, rest) = fixed_step_plan(0.0105, 0.001);
        assert_eq!((n, hf), (10, 0.001));
        assert!((rest - 0.0005).abs() < 1e-15);
        let (n, _, rest) = fixed_step_plan(0.0004, 0.001);
        assert_eq!(n, 0);
        assert_eq!(rest, 0.0004);
    }

    #[test]
    fn fixed_bs3_takes_exactly_ten_steps() {
        let c = Consts::new(&Params::default(), &Options::default());
        let mut y = [0.0, 0.0, 0.0, 0.228, 0.0, 0.0];
        let st = fixed_bs3(&c, &mut y, [4.0, 4.0], 0.01, 0.001).unwrap();
        assert_eq!(st.steps, 10);
        let st = fixed_bs3(&c, &mut y, [4.0, 4.0], 0.0105, 0.001).unwrap();
        assert_eq!(st.steps, 11);
    }

    #[test]
    fn w_solve_inverts() {
        let jac = [
            [-3000.0, 2.0, 0.5],
            [0.1, -1000.0, 3.0],
            [0.7, -0.2, -4000.0],
        ];
        let y: State = [0.1, 0.2, 0.3, 0.05, 0.001, 0.2];
        let dy: State = [0.05, 0.01, 0.2, 0.0, 0.0, 0.0];
        let w = WSolve::new(&jac, 1e-3, y[2].sin_cos(), &dy).unwrap();
        let b = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let x = w.solve(&b);
        // Residual of (I - gh J) x = b on the velocity block.
        for i in 0..3 {
            let mut s = x[3 + i];
            for j in 0..3 {
                s -= 1e-3 * jac[i][j] * x[3 + j];
            }
            assert!((s - b[3 + i]).abs() < 1e-12, "row {i}: {s}");
        }
        let (sn, cs) = y[2].sin_cos();
        assert!((x[2] - 1e-3 * x[5] - b[2]).abs() < 1e-14);
        assert!((x[0] - 1e-3 * (-dy[1] * x[2] + cs * x[3] - sn * x[4]) - b[0]).abs() < 1e-14);
        assert!((x[1] - 1e-3 * (dy[0] * x[2] + sn * x[3] + cs * x[4]) - b[1]).abs() < 1e-14);
    }
}
