//! Right-hand side of the tracked-vehicle model, docs/model.md "Right-hand side",
//! steps 1–10 (paper eqs (1)–(16) with the contract's readings).
//!
//! State `[X, Y, psi, u, v, r]`. The velocity subsystem `(u, v, r)` does not
//! depend on `X, Y, psi`; [`velocity_rhs`] evaluates it alone (the solvers use
//! it for the 3×3 Jacobian), [`kinematics`] gives eqs (14)–(15).
//!
//! The right-hand side is written once, generic over a [`Scalar`] (`f64` or
//! the forward-mode dual number [`Dual64`], module [`super::scalar`]):
//! [`vel_core`] and [`eval_g`]. The `f64` instantiation is the model; the
//! dual one gives exact derivatives ([`super::deriv`]). Branches (stiction
//! cases, `max`, series/closed form) are chosen on the real part, so the dual
//! part is the derivative of the active branch. Optionally the stiction cases
//! are frozen ([`Regime`], used by [`super::hybrid`] for Model Exchange).
//!
//! The default solver's 3×3 Jacobian comes from the same code
//! ([`eval_motion_jac`]: `vel_core_impl::<f64, true, false>`; [`velocity_rhs_jac`]
//! with the output-only signals): with `JAC` the pass
//! also accumulates the analytic derivatives of the active branches, in
//! `f64`, next to the values (both lateral laws; lateral law 1's from
//! [`lateral::side_jac`]). Without it that code is compiled out, so the
//! `f64` model path is the generic code alone. The tests check the Jacobian
//! against the dual numbers and the law-0 values and Jacobian bitwise
//! against the hand-written code this replaced (kept in the tests).

pub use super::consts::Consts;
pub use super::scalar::{abs_g, cst, sign, Dual64, DualNum, DualStruct, Scalar};

use super::drivetrain;
use super::lateral;
use super::params::{LateralLaw, Options, Params, TractionLaw};
use super::{Signals, SignalsOf, State};

/// Below this `x = i L / K` the Janosi–Hanamoto factor is evaluated by its
/// Taylor series (the closed form cancels).
pub const JH_SERIES_BELOW: f64 = 0.5;

/// Janosi–Hanamoto `g(x) = 1 − (1 − e^{−x})/x`, `x ≥ 0`, `g(0) = 0`.
/// Series `Σ_{n≥1} (−1)^{n+1} x^n/(n+1)!` for `x < 0.5` (14 terms, truncation
/// < 1e-17 relative), closed form above (loses < 2 bits at the switch).
#[inline]
pub fn jh_factor(x: f64) -> f64 {
    if x < JH_SERIES_BELOW {
        jh_series(x)
    } else {
        jh_closed(x)
    }
}

/// Above this `e^{−x} < 2e-18`: `g(x) = 1 − 1/x` to double precision.
pub const JH_EXP_NEGLIGIBLE: f64 = 40.0;

/// Closed form of [`jh_factor`] (accurate for x ≳ 0.5 only; there
/// `1 − e^{−x} ≥ 0.39`, so `exp` without `expm1` loses nothing).
#[inline]
pub fn jh_closed(x: f64) -> f64 {
    if x > JH_EXP_NEGLIGIBLE {
        1.0 - 1.0 / x
    } else {
        1.0 - (1.0 - (-x).exp()) / x
    }
}

/// Coefficients c_n = 1/(n+1)!, n = 1..14, of the series of [`jh_factor`].
const JH_SERIES_C: [f64; 14] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
    1.0 / 87178291200.0,
    1.0 / 1307674368000.0,
];

/// Series of [`jh_factor`] (accurate for x ≲ 0.5 only).
#[inline]
pub fn jh_series(x: f64) -> f64 {
    // Horner in alternating form.
    const C: [f64; 14] = JH_SERIES_C;
    let mut acc = C[13];
    for n in (0..13).rev() {
        acc = C[n] - x * acc;
    }
    x * acc
}

/// Shear factor `s(|i|)` of eq (4), `a = |i| ≥ 0`, `s(0) = 0`.
/// - law 0 (Janosi–Hanamoto, `L = 2l`): `s = 1 − K/(iL) (1 − e^{−iL/K})`;
/// - law 1 (as printed): `s = 1 − (K/l)/i · (1 − e^{−i})` (jumps to `1 − K/l` at 0+).
#[inline]
pub fn shear_factor(law: TractionLaw, coef: f64, a: f64) -> f64 {
    match law {
        TractionLaw::JanosiHanamoto => jh_factor(a * coef),
        TractionLaw::AsPrinted => {
            if a > 0.0 {
                1.0 + coef * (-a).exp_m1() / a
            } else {
                0.0
            }
        }
    }
}

/// Slip of eq (6) (sign fixed, safe denominator):
/// `i = (r ω − v_k) / max(|r ω|, |v_k|, v_eps)`.
#[inline]
pub fn slip(r: f64, omega: f64, v_track: f64, v_eps: f64) -> f64 {
    let rw = r * omega;
    (rw - v_track) / rw.abs().max(v_track.abs()).max(v_eps)
}

/// Which case of the stiction rule (eq (16), docs/model.md step 6) applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// `|w| ≥ eps`: `G = F − f sign(w)`.
    Sliding,
    /// `|w| < eps`, `|F + f w/eps| ≤ f`: `G = −f w/eps`.
    Sticking,
    /// `|w| < eps` otherwise: `G = F − f sign(F)`.
    BreakAway,
    /// No switching element on this velocity (v and r under lateral law 1).
    Smooth,
}

/// A stiction case with the sign it uses (`sign(w)` when sliding, `sign(F)`
/// at break-away, 0 otherwise): the discrete mode of one switching element.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Regime {
    pub mode: Mode,
    pub sign: i8,
}

impl Regime {
    pub const SMOOTH: Regime = Regime {
        mode: Mode::Smooth,
        sign: 0,
    };
    #[inline(always)]
    fn new(mode: Mode, sign: f64) -> Self {
        Regime {
            mode,
            sign: sign as i8,
        }
    }
}

/// Stiction rule (eq (16) as docs/model.md step 6): net generalised force on body
/// velocity `w` with applied force `f_app` and friction capacity `cap`.
#[inline]
pub fn stiction(f_app: f64, cap: f64, w: f64, eps: f64) -> (f64, Mode) {
    stiction_inv(f_app, cap, w, eps, 1.0 / eps)
}

/// [`stiction`] with `1/eps` given.
#[inline]
pub fn stiction_inv(f_app: f64, cap: f64, w: f64, eps: f64, inv_eps: f64) -> (f64, Mode) {
    if w.abs() >= eps {
        (f_app - cap * sign(w), Mode::Sliding)
    } else {
        let g = -cap * (w * inv_eps);
        if (f_app - g).abs() <= cap {
            (g, Mode::Sticking)
        } else {
            (f_app - cap * sign(f_app), Mode::BreakAway)
        }
    }
}

/// Janosi–Hanamoto factor of [`jh_factor`], generic (same operations: bitwise
/// equal for `f64`).
#[inline(always)]
pub fn jh_factor_g<D: Scalar>(x: D) -> D {
    if x.re() < JH_SERIES_BELOW {
        const C: [f64; 14] = JH_SERIES_C;
        let mut acc: D = cst(C[13]);
        for n in (0..13).rev() {
            acc = cst::<D>(C[n]) - x * acc;
        }
        x * acc
    } else if x.re() > JH_EXP_NEGLIGIBLE {
        cst::<D>(1.0) - cst::<D>(1.0) / x
    } else {
        cst::<D>(1.0) - (cst::<D>(1.0) - (-x).exp()) / x
    }
}

/// [`shear_factor`], generic.
#[inline(always)]
pub fn shear_factor_g<D: Scalar>(law: TractionLaw, coef: f64, a: D) -> D {
    match law {
        TractionLaw::JanosiHanamoto => jh_factor_g(a * coef),
        TractionLaw::AsPrinted => {
            if a.re() > 0.0 {
                (-a).exp_m1() * coef / a + 1.0
            } else {
                D::zero()
            }
        }
    }
}

/// Tractive force of eq (4), `F_max s(|i|) sign(i)`, generic. At `i = 0`
/// exactly: the value +0 (as the `f64` formula gives) and the derivative
/// `F_max s'(0+) di` (law 0's `s(|i|) sign(i)` is C¹ there, `s'(0) = coef/2`
/// for both laws), where `sign(0) = 0` would lose it.
#[inline(always)]
pub fn traction_g<D: Scalar>(c: &Consts, i: D) -> D {
    if i.re() == 0.0 {
        return i * (c.f_max * (0.5 * c.shear_coef)) + 0.0;
    }
    shear_factor_g(c.law, c.shear_coef, abs_g(i)) * c.f_max * sign(i.re())
}

/// [`slip`], generic: `max` chosen on the real parts.
#[inline(always)]
pub fn slip_g<D: Scalar>(r: f64, omega: D, v_track: D, v_eps: f64) -> D {
    let rw = omega * r;
    let (ar, av) = (rw.re().abs(), v_track.re().abs());
    let den = if ar >= av {
        if ar >= v_eps {
            abs_g(rw)
        } else {
            cst(v_eps)
        }
    } else if av >= v_eps {
        abs_g(v_track)
    } else {
        cst(v_eps)
    };
    (rw - v_track) / den
}

/// [`stiction_inv`], generic, and with the case optionally frozen
/// (`frozen = Some(..)`: evaluate that case's formula whatever `w` and `F`;
/// Model Exchange between events).
#[inline(always)]
pub fn stiction_g<D: Scalar>(
    f_app: D,
    cap: D,
    w: D,
    eps: f64,
    inv_eps: f64,
    frozen: Option<Regime>,
) -> (D, Regime) {
    match frozen {
        Some(z) if z.mode != Mode::Smooth => match z.mode {
            Mode::Sticking => (-cap * (w * inv_eps), z),
            _ => (f_app - cap * f64::from(z.sign), z),
        },
        _ => {
            if w.re().abs() >= eps {
                let s = sign(w.re());
                (f_app - cap * s, Regime::new(Mode::Sliding, s))
            } else {
                let g = -cap * (w * inv_eps);
                if (f_app - g).re().abs() <= cap.re() {
                    (g, Regime::new(Mode::Sticking, 0.0))
                } else {
                    let s = sign(f_app.re());
                    (f_app - cap * s, Regime::new(Mode::BreakAway, s))
                }
            }
        }
    }
}

/// Event-indicator pair of one stiction element in its regime: both stay
/// > 0 while the regime is the one [`stiction_g`] would choose (up to the
/// boundary itself), and one of them reaches ≤ 0 when it no longer is.
/// Sliding(s): `s w − eps`, 1. Sticking: `eps − |w|`, `f − |F + f w/eps|`.
/// Break-away(s): `eps − |w|`, `s (F + f w/eps) − f`. Smooth: 1, 1.
#[inline]
pub fn stiction_indicators(f_app: f64, cap: f64, w: f64, eps: f64, z: Regime) -> [f64; 2] {
    let s = f64::from(z.sign);
    match z.mode {
        Mode::Sliding => [s * w - eps, 1.0],
        Mode::Sticking => [eps - w.abs(), cap - (f_app + cap * w / eps).abs()],
        Mode::BreakAway => [eps - w.abs(), s * (f_app + cap * w / eps) - cap],
        Mode::Smooth => [1.0, 1.0],
    }
}

/// Result of [`vel_core`]: `[u̇, v̇, ṙ]`, the signals (the declared
/// `signals` group, generic over the scalar), the regimes used, and the applied forces and
/// capacities of the three stiction elements (for the event indicators).
#[derive(Debug, Clone, Copy)]
pub struct VelG<D> {
    pub dvel: [D; 3],
    pub sig: SignalsOf<D>,
    pub regimes: [Regime; 3],
    /// `(F, f)` of the stiction rule on u, v, r (lateral law 1: v, r unused).
    pub stiction_forces: [(D, D); 3],
}

/// The velocity subsystem (docs/model.md steps 1–9; lateral law 1: eqs (18)–(23) of
/// docs/model.md), generic over the scalar. `frozen`: stiction cases to use
/// instead of choosing them (Model Exchange between events).
#[inline(always)]
pub fn vel_core<D: Scalar>(
    c: &Consts,
    u: D,
    v: D,
    r: D,
    omega: [D; 2],
    frozen: Option<&[Regime; 3]>,
) -> VelG<D> {
    vel_core_impl::<D, false, true>(c, u, v, r, omega, frozen).0
}

/// [`vel_core`]; with `JAC`, also the analytic 3×3 Jacobian `∂(u̇, v̇, ṙ)/∂(u,
/// v, r)` on the active branches (in `f64`, from the real parts: meant for
/// `D = f64`). Without `JAC` the Jacobian's code is compiled out. Without
/// `OUT` so are the output-only signals, which never feed back into the
/// motion (the motor currents and power, eqs (24)–(27): 0 then); the
/// solvers' [`eval_motion`] and [`eval_motion_jac`].
///
/// Lateral law 0 performs exactly the operations of the hand-written code
/// this replaced, values and Jacobian (bitwise equal, checked in the tests).
#[inline(always)]
fn vel_core_impl<D: Scalar, const JAC: bool, const OUT: bool>(
    c: &Consts,
    u: D,
    v: D,
    r: D,
    omega: [D; 2],
    frozen: Option<&[Regime; 3]>,
) -> (VelG<D>, Jac3) {
    let fz = |k: usize| frozen.map(|f| f[k]);
    // Eqs (7)–(8): track ground speeds.
    let v_l = u - r * c.b;
    let v_r = u + r * c.b;
    // Eq (6): slips.
    let i_l = slip_g(c.r, omega[0], v_l, c.v_eps);
    let i_r = slip_g(c.r, omega[1], v_r, c.v_eps);
    // Eqs (4)–(5): tractive forces.
    let f_tl = traction_g(c, i_l);
    let f_tr = traction_g(c, i_r);
    // Eqs (1), (9), (16): longitudinal.
    let f_t = f_tl + f_tr;
    let cap_u: D = cst(c.r_roll2);
    let (f_x, reg_u) = stiction_g(f_t, cap_u, u, c.v_eps, c.inv_v_eps, fz(0));
    // Jacobian: the tractive forces' gradients (u, v, r) and the longitudinal row.
    let (g_tl, g_tr, g_fx) = if JAC {
        let dfl = c.f_max
            * shear_factor_deriv(c.law, c.shear_coef, i_l.re().abs())
            * slip_deriv(c.r, omega[0].re(), v_l.re(), c.v_eps, i_l.re());
        let dfr = c.f_max
            * shear_factor_deriv(c.law, c.shear_coef, i_r.re().abs())
            * slip_deriv(c.r, omega[1].re(), v_r.re(), c.v_eps, i_r.re());
        let g_tl = [dfl, 0.0, -c.b * dfl];
        let g_tr = [dfr, 0.0, c.b * dfr];
        let g_sum = [g_tl[0] + g_tr[0], 0.0, g_tl[2] + g_tr[2]];
        (g_tl, g_tr, stiction_grad(reg_u, g_sum, c.r_roll2, [0.0; 3], u.re(), 0, c.v_eps))
    } else {
        ([0.0; 3], [0.0; 3], [0.0; 3])
    };
    let (f_y, m_z, reg_v, reg_r, st_v, st_r, g_fy, g_mz) = match c.lateral {
        LateralLaw::Coulomb => {
            // Eqs (2), (10)–(13), (16): lateral; the body frame feels −m u r with coupling on.
            let f_app = if c.coupling {
                u * (-c.m) * r
            } else {
                D::zero()
            };
            let cap_v: D = cst(c.f_cap);
            let (g_y, reg_v) = stiction_g(f_app, cap_v, v, c.v_eps, c.inv_v_eps, fz(1));
            let f_y = g_y - f_app;
            let d_s = f_y * c.inv_4fy; // eq (13)
            // Eq (3): yaw, resisting moment M_r = 2 f_y (l² − d_s²) opposing rotation.
            let m_r_raw = (cst::<D>(c.l * c.l) - d_s * d_s) * (2.0 * c.f_y);
            let m_r = if m_r_raw.re() >= 0.0 {
                m_r_raw
            } else {
                D::zero()
            };
            let f_z = (f_tr - f_tl) * c.b;
            let (m_z, reg_r) = stiction_g(f_z, m_r, r, c.r_eps, c.inv_r_eps, fz(2));
            let (g_fy, g_mz) = if JAC {
                let g_app = if c.coupling {
                    [-c.m * r.re(), 0.0, -c.m * u.re()]
                } else {
                    [0.0; 3]
                };
                let g_gy = stiction_grad(reg_v, g_app, c.f_cap, [0.0; 3], v.re(), 1, c.v_eps);
                let g_fy = axpy3(-1.0, g_app, g_gy);
                let g_ds = scale3(1.0 / (4.0 * c.f_y), g_fy);
                let g_mr = if m_r_raw.re() > 0.0 {
                    scale3(-4.0 * c.f_y * d_s.re(), g_ds)
                } else {
                    [0.0; 3]
                };
                let g_fz = scale3(c.b, axpy3(-1.0, g_tl, g_tr));
                (g_fy, stiction_grad(reg_r, g_fz, m_r.re(), g_mr, r.re(), 2, c.r_eps))
            } else {
                ([0.0; 3], [0.0; 3])
            };
            (f_y, m_z, reg_v, reg_r, (f_app, cap_v), (f_z, m_r), g_fy, g_mz)
        }
        LateralLaw::ShearDisplacement => {
            // Eqs (18)–(23): lateral force and moment of the shear stresses of
            // both tracks, no stiction.
            let (rho_l, rho_r) = (omega[0] * c.r, omega[1] * c.r);
            let (fl, ml, fr, mr, g_fy, g_mz) = if JAC {
                let (fl, ml, gl) = lateral::side_jac(c, v.re(), r.re(), rho_l.re());
                let (fr, mr, gr) = lateral::side_jac(c, v.re(), r.re(), rho_r.re());
                let g_fz = scale3(c.b, axpy3(-1.0, g_tl, g_tr));
                let g_fy = [0.0, gl.f_v + gr.f_v, gl.f_r + gr.f_r];
                let g_mz = [g_fz[0], g_fz[1] + (gl.m_v + gr.m_v), g_fz[2] + (gl.m_r + gr.m_r)];
                (D::from(fl), D::from(ml), D::from(fr), D::from(mr), g_fy, g_mz)
            } else {
                let (fl, ml) = lateral::side(c, v, r, rho_l);
                let (fr, mr) = lateral::side(c, v, r, rho_r);
                (fl, ml, fr, mr, [0.0; 3], [0.0; 3])
            };
            let f_y = fl + fr;
            let m_z = (f_tr - f_tl) * c.b + (ml + mr);
            let z = D::zero();
            (f_y, m_z, Regime::SMOOTH, Regime::SMOOTH, (z, z), (z, z), g_fy, g_mz)
        }
    };
    let d_s = f_y * c.ds_coef; // eq (13); wheels eq (31)
    let ax = f_x * c.inv_m;
    let ay = f_y * c.inv_m;
    let (du, dv) = if c.coupling {
        (ax + v * r, ay - u * r)
    } else {
        (ax, ay)
    };
    let dr = m_z * c.inv_i;
    // Eqs (24)–(27): motor currents and electrical power (outputs only).
    let ((current_l, power_l), (current_r, power_r)) = if OUT {
        (drivetrain::motor(&c.drive, f_tl, omega[0]), drivetrain::motor(&c.drive, f_tr, omega[1]))
    } else {
        let z = D::zero();
        ((z, z), (z, z))
    };
    let jac = if JAC {
        let mut j_u = scale3(1.0 / c.m, g_fx);
        let mut j_v = scale3(1.0 / c.m, g_fy);
        if c.coupling {
            j_u[1] += r.re();
            j_u[2] += v.re();
            j_v[0] -= r.re();
            j_v[2] -= u.re();
        }
        [j_u, j_v, scale3(1.0 / c.i_z, g_mz)]
    } else {
        [[0.0; 3]; 3]
    };
    let g = VelG {
        dvel: [du, dv, dr],
        sig: SignalsOf {
            ax,
            ay,
            slip_l: i_l,
            slip_r: i_r,
            f_tl,
            f_tr,
            d_s,
            current_l,
            current_r,
            power_l,
            power_r,
        },
        regimes: [reg_u, reg_v, reg_r],
        stiction_forces: [(f_t, cap_u), st_v, st_r],
    };
    (g, jac)
}

/// The whole right-hand side, generic: `[Ẋ, Ẏ, ψ̇, u̇, v̇, ṙ]` and the
/// [`VelG`] of the velocity subsystem.
#[inline(always)]
pub fn eval_g<D: Scalar>(
    c: &Consts,
    y: &[D; 6],
    omega: [D; 2],
    frozen: Option<&[Regime; 3]>,
) -> ([D; 6], VelG<D>) {
    let vg = vel_core(c, y[3], y[4], y[5], omega, frozen);
    let (s, co) = y[2].sin_cos();
    let (u, v, r) = (y[3], y[4], y[5]);
    (
        [
            u * co - v * s,
            u * s + v * co,
            r,
            vg.dvel[0],
            vg.dvel[1],
            vg.dvel[2],
        ],
        vg,
    )
}

/// The signals of [`VelG`] (real parts).
#[inline(always)]
pub fn signals_re<D: Scalar>(s: &SignalsOf<D>) -> Signals {
    s.map(|x| x.re())
}

/// Velocity derivatives, output signals and stiction modes at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelRhs {
    /// `[u̇, v̇, ṙ]`.
    pub dvel: [f64; 3],
    pub signals: Signals,
    /// Stiction modes of `[u, v, r]`.
    pub modes: [Mode; 3],
}

/// 3×3 Jacobian of the velocity subsystem, `jac[i][j] = ∂ẇ_i/∂w_j`, `w = (u, v, r)`.
pub type Jac3 = [[f64; 3]; 3];

/// `g'(x)` of [`jh_factor`]: `(1 − e^{−x} − x e^{−x})/x²`, series below 0.5.
#[inline]
pub fn jh_factor_deriv(x: f64) -> f64 {
    if x < JH_SERIES_BELOW {
        // Σ_{n≥1} (−1)^{n+1} n x^{n−1}/(n+1)!, n = 1..15.
        const C: [f64; 15] = [
            1.0 / 2.0,
            2.0 / 6.0,
            3.0 / 24.0,
            4.0 / 120.0,
            5.0 / 720.0,
            6.0 / 5040.0,
            7.0 / 40320.0,
            8.0 / 362880.0,
            9.0 / 3628800.0,
            10.0 / 39916800.0,
            11.0 / 479001600.0,
            12.0 / 6227020800.0,
            13.0 / 87178291200.0,
            14.0 / 1307674368000.0,
            15.0 / 20922789888000.0,
        ];
        let mut acc = C[14];
        for n in (0..14).rev() {
            acc = C[n] - x * acc;
        }
        acc
    } else if x > JH_EXP_NEGLIGIBLE {
        1.0 / (x * x)
    } else {
        let e = (-x).exp();
        (1.0 - e - x * e) / (x * x)
    }
}

/// `ds/da` of [`shear_factor`] (for the Jacobian; at `a = 0` the right limit).
#[inline]
pub fn shear_factor_deriv(law: TractionLaw, coef: f64, a: f64) -> f64 {
    match law {
        TractionLaw::JanosiHanamoto => coef * jh_factor_deriv(a * coef),
        TractionLaw::AsPrinted => coef * jh_factor_deriv(a),
    }
}

#[inline]
fn axpy3(a: f64, x: [f64; 3], y: [f64; 3]) -> [f64; 3] {
    [a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2]]
}

#[inline]
fn scale3(a: f64, x: [f64; 3]) -> [f64; 3] {
    [a * x[0], a * x[1], a * x[2]]
}

/// `∂i/∂v_k` of [`slip`] on the active branch of the `max`.
#[inline]
fn slip_deriv(r: f64, omega: f64, v_track: f64, v_eps: f64, i: f64) -> f64 {
    let rw = (r * omega).abs();
    let av = v_track.abs();
    if av >= rw && av >= v_eps {
        -(1.0 + i * sign(v_track)) / av
    } else {
        -1.0 / rw.max(v_eps)
    }
}

/// Gradient of [`stiction_g`]'s result with respect to `(u, v, r)` in the
/// regime `z` (its sign: `sign(w)` when sliding, `sign(F)` at break-away);
/// `d_f`, `d_cap` the gradients of the applied force and the capacity `cap`,
/// `k` the index of `w`.
#[inline(always)]
fn stiction_grad(z: Regime, d_f: [f64; 3], cap: f64, d_cap: [f64; 3], w: f64, k: usize, eps: f64) -> [f64; 3] {
    match z.mode {
        Mode::Sliding | Mode::BreakAway => axpy3(-f64::from(z.sign), d_cap, d_f),
        Mode::Smooth => d_f,
        Mode::Sticking => {
            let mut g = scale3(-w / eps, d_cap);
            g[k] -= cap / eps;
            g
        }
    }
}

/// Right-hand side of the velocity subsystem (docs/model.md steps 1–9; lateral
/// law 1: docs/model.md eqs (18)–(23)): the `f64` instantiation of [`vel_core`].
#[inline(always)]
pub fn velocity_rhs(c: &Consts, u: f64, v: f64, r: f64, omega: [f64; 2]) -> VelRhs {
    vel_rhs_of(&vel_core(c, u, v, r, omega, None))
}

#[inline(always)]
fn vel_rhs_of(g: &VelG<f64>) -> VelRhs {
    VelRhs {
        dvel: g.dvel,
        signals: signals_re(&g.sig),
        modes: g.regimes.map(|z| z.mode),
    }
}

/// [`velocity_rhs`] and its exact 3×3 Jacobian (on the active branches of
/// the piecewise definitions), analytic, in one pass of the generic code
/// (both lateral laws).
#[inline(always)]
pub fn velocity_rhs_jac(c: &Consts, u: f64, v: f64, r: f64, omega: [f64; 2]) -> (VelRhs, Jac3) {
    let (g, jac) = vel_core_impl::<f64, true, true>(c, u, v, r, omega, None);
    (vel_rhs_of(&g), jac)
}

/// [`velocity_rhs`] and its 3×3 Jacobian by forward-mode dual numbers (any
/// law): one pass per column.
pub fn velocity_rhs_jac_dual(
    c: &Consts,
    u: f64,
    v: f64,
    r: f64,
    omega: [f64; 2],
) -> (VelRhs, Jac3) {
    // The values from the f64 path (a dual division rounds its real part
    // differently in the last bit), the derivatives from the dual parts.
    let om = omega.map(Dual64::from);
    let mut jac = [[0.0; 3]; 3];
    for j in 0..3 {
        let mut w = [Dual64::from(u), Dual64::from(v), Dual64::from(r)];
        w[j].eps = 1.0;
        let g = vel_core(c, w[0], w[1], w[2], om, None);
        for i in 0..3 {
            jac[i][j] = g.dvel[i].eps;
        }
    }
    (velocity_rhs(c, u, v, r, omega), jac)
}

/// Kinematics, eqs (14)–(15): `[Ẋ, Ẏ, ψ̇]`.
#[inline]
pub fn kinematics(psi: f64, u: f64, v: f64, r: f64) -> [f64; 3] {
    let (s, co) = psi.sin_cos();
    [u * co - v * s, u * s + v * co, r]
}

/// Full derivative of the state and the signals at `(state, omega)`.
#[inline(always)]
pub fn eval(c: &Consts, y: &State, omega: [f64; 2]) -> (State, VelRhs) {
    let vr = velocity_rhs(c, y[3], y[4], y[5], omega);
    let k = kinematics(y[2], y[3], y[4], y[5]);
    ([k[0], k[1], k[2], vr.dvel[0], vr.dvel[1], vr.dvel[2]], vr)
}

/// The solvers' right-hand side: [`eval`]'s state derivatives and stiction
/// modes, without the output-only signals (bitwise the same derivatives).
#[inline(always)]
pub fn eval_motion(c: &Consts, y: &State, omega: [f64; 2]) -> (State, [Mode; 3]) {
    let (g, _) = vel_core_impl::<f64, false, false>(c, y[3], y[4], y[5], omega, None);
    let k = kinematics(y[2], y[3], y[4], y[5]);
    ([k[0], k[1], k[2], g.dvel[0], g.dvel[1], g.dvel[2]], g.regimes.map(|z| z.mode))
}

/// [`eval_motion`] plus the velocity Jacobian and `(sin ψ, cos ψ)` (for the
/// kinematic rows of the full Jacobian).
#[inline(always)]
pub fn eval_motion_jac(c: &Consts, y: &State, omega: [f64; 2]) -> (State, [Mode; 3], Jac3, (f64, f64)) {
    let (g, jac) = vel_core_impl::<f64, true, false>(c, y[3], y[4], y[5], omega, None);
    let (s, co) = y[2].sin_cos();
    let (u, v, r) = (y[3], y[4], y[5]);
    (
        [
            u * co - v * s,
            u * s + v * co,
            r,
            g.dvel[0],
            g.dvel[1],
            g.dvel[2],
        ],
        g.regimes.map(|z| z.mode),
        jac,
        (s, co),
    )
}

/// Public convenience: derivatives `[Ẋ, Ẏ, ψ̇, u̇, v̇, ṙ]` and output signals.
pub fn derivatives(p: &Params, o: &Options, state: &State, omega: [f64; 2]) -> (State, Signals) {
    let c = Consts::new(p, o);
    let (d, vr) = eval(&c, state, omega);
    (d, vr.signals)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written law-0 right-hand side and analytic Jacobian that the
    /// generic code replaced (frozen here as the reference: the model's
    /// `f64` path, values and Jacobian, must stay bitwise equal to it).
    mod reference {
        use super::super::*;

        /// Gradient of [`stiction`]'s result with respect to `(u, v, r)`; `k` is the
        /// index of `w`.
        #[inline]
        #[allow(clippy::too_many_arguments)]
        fn stiction_grad(
            mode: Mode,
            f_app: f64,
            d_f: [f64; 3],
            cap: f64,
            d_cap: [f64; 3],
            w: f64,
            k: usize,
            eps: f64,
        ) -> [f64; 3] {
            match mode {
                Mode::Sliding => axpy3(-sign(w), d_cap, d_f),
                Mode::BreakAway => axpy3(-sign(f_app), d_cap, d_f),
                Mode::Smooth => d_f,
                Mode::Sticking => {
                    let mut g = scale3(-w / eps, d_cap);
                    g[k] -= cap / eps;
                    g
                }
            }
        }
        
        #[inline(always)]
        fn vel_impl<const JAC: bool>(
            c: &Consts,
            u: f64,
            v: f64,
            r: f64,
            omega: [f64; 2],
        ) -> (VelRhs, Jac3) {
            // Eqs (7)–(8): track ground speeds.
            let v_l = u - c.b * r;
            let v_r = u + c.b * r;
            // Eq (6): slips.
            let i_l = slip(c.r, omega[0], v_l, c.v_eps);
            let i_r = slip(c.r, omega[1], v_r, c.v_eps);
            // Eqs (4)–(5): tractive forces.
            let f_tl = c.f_max * shear_factor(c.law, c.shear_coef, i_l.abs()) * sign(i_l);
            let f_tr = c.f_max * shear_factor(c.law, c.shear_coef, i_r.abs()) * sign(i_r);
            // Eqs (1), (9), (16): longitudinal.
            let (f_x, mode_u) = stiction_inv(f_tl + f_tr, c.r_roll2, u, c.v_eps, c.inv_v_eps);
            // Eqs (2), (10)–(13), (16): lateral; the body frame feels −m u r with coupling on.
            let f_app = if c.coupling { -c.m * u * r } else { 0.0 };
            let (g_y, mode_v) = stiction_inv(f_app, c.f_cap, v, c.v_eps, c.inv_v_eps);
            let f_y = g_y - f_app;
            let d_s = f_y * c.inv_4fy; // eq (13)
                                       // Eq (3): yaw, resisting moment M_r = 2 f_y (l² − d_s²) opposing rotation.
            let m_r_raw = 2.0 * c.f_y * (c.l * c.l - d_s * d_s);
            let m_r = m_r_raw.max(0.0);
            let f_z = c.b * (f_tr - f_tl);
            let (m_z, mode_r) = stiction_inv(f_z, m_r, r, c.r_eps, c.inv_r_eps);
            let ax = f_x * c.inv_m;
            let ay = f_y * c.inv_m;
            let (du, dv) = if c.coupling {
                (ax + v * r, ay - u * r)
            } else {
                (ax, ay)
            };
            let dr = m_z * c.inv_i;
            let (current_l, power_l) = drivetrain::motor(&c.drive, f_tl, omega[0]);
            let (current_r, power_r) = drivetrain::motor(&c.drive, f_tr, omega[1]);
            let modes = [mode_u, mode_v, mode_r];
            let out = VelRhs {
                dvel: [du, dv, dr],
                signals: Signals {
                    ax,
                    ay,
                    slip_l: i_l,
                    slip_r: i_r,
                    f_tl,
                    f_tr,
                    d_s,
                    current_l,
                    current_r,
                    power_l,
                    power_r,
                },
                modes,
            };
            if !JAC {
                return (out, [[0.0; 3]; 3]);
            }
            // Analytic Jacobian on the active branches.
            let dfl = c.f_max
                * shear_factor_deriv(c.law, c.shear_coef, i_l.abs())
                * slip_deriv(c.r, omega[0], v_l, c.v_eps, i_l);
            let dfr = c.f_max
                * shear_factor_deriv(c.law, c.shear_coef, i_r.abs())
                * slip_deriv(c.r, omega[1], v_r, c.v_eps, i_r);
            let g_tl = [dfl, 0.0, -c.b * dfl];
            let g_tr = [dfr, 0.0, c.b * dfr];
            let g_sum = [g_tl[0] + g_tr[0], 0.0, g_tl[2] + g_tr[2]];
            let g_fx = stiction_grad(
                mode_u,
                f_tl + f_tr,
                g_sum,
                c.r_roll2,
                [0.0; 3],
                u,
                0,
                c.v_eps,
            );
            let g_app = if c.coupling {
                [-c.m * r, 0.0, -c.m * u]
            } else {
                [0.0; 3]
            };
            let g_gy = stiction_grad(mode_v, f_app, g_app, c.f_cap, [0.0; 3], v, 1, c.v_eps);
            let g_fy = axpy3(-1.0, g_app, g_gy);
            let g_ds = scale3(1.0 / (4.0 * c.f_y), g_fy);
            let g_mr = if m_r_raw > 0.0 {
                scale3(-4.0 * c.f_y * d_s, g_ds)
            } else {
                [0.0; 3]
            };
            let g_fz = scale3(c.b, axpy3(-1.0, g_tl, g_tr));
            let g_mz = stiction_grad(mode_r, f_z, g_fz, m_r, g_mr, r, 2, c.r_eps);
            let mut j_u = scale3(1.0 / c.m, g_fx);
            let mut j_v = scale3(1.0 / c.m, g_fy);
            if c.coupling {
                j_u[1] += r;
                j_u[2] += v;
                j_v[0] -= r;
                j_v[2] -= u;
            }
            let j_r = scale3(1.0 / c.i_z, g_mz);
            (out, [j_u, j_v, j_r])
        }

        pub fn velocity_rhs_hand_jac(c: &Consts, u: f64, v: f64, r: f64, omega: [f64; 2]) -> (VelRhs, Jac3) {
            vel_impl::<true>(c, u, v, r, omega)
        }
    }

    /// These tests were written for the paper's Coulomb lateral law (law 0) and keep testing
    /// it now that the default is law 1 (law 1's own tests are in lateral.rs and model_lateral.rs).
    fn law0() -> Options {
        Options {
            lateral_law: LateralLaw::Coulomb,
            ..Options::default()
        }
    }

    fn consts() -> Consts {
        Consts::new(&Params::default(), &law0())
    }

    #[test]
    fn f_max_is_about_11_25_n() {
        let c = consts();
        assert!((c.f_max - 11.25).abs() < 0.01, "F_max = {}", c.f_max);
        assert!((c.r_roll2 - 0.2 * 1.7 * 9.81).abs() < 1e-12);
        assert!((c.f_cap - 2.0 * 0.55 * 1.7 * 9.81).abs() < 1e-12);
    }

    #[test]
    fn jh_limits_and_monotone() {
        assert_eq!(jh_factor(0.0), 0.0);
        assert!((jh_factor(1e3) - (1.0 - 1e-3)).abs() < 1e-15);
        assert!(jh_factor(1e6) > 0.999_998);
        let mut prev = 0.0;
        let mut x = 1e-12;
        while x < 1e4 {
            let s = jh_factor(x);
            assert!(s > prev, "not increasing at x={x}: {s} <= {prev}");
            assert!(s < 1.0);
            prev = s;
            x *= 1.07;
        }
        // Around the series/closed switch: continuous and increasing.
        let below = jh_factor(JH_SERIES_BELOW * (1.0 - 1e-15));
        let above = jh_factor(JH_SERIES_BELOW);
        assert!(above >= below && above - below < 1e-15);
    }

    #[test]
    fn jh_series_matches_closed_form_and_has_no_cancellation() {
        // Where both are accurate (0.2 .. 0.6: the closed form loses < 4 bits).
        for k in 0..=40 {
            let x = 0.2 + 0.01 * k as f64;
            let (s, cl) = (jh_series(x), jh_closed(x));
            assert!(
                ((s - cl) / s).abs() < 1e-14,
                "x={x}: series {s} closed {cl}"
            );
        }
        // Near 0 the value is x/2 − x²/6 to full relative precision; the
        // closed form has lost most of its digits there.
        for &x in &[1e-3f64, 1e-6, 1e-9, 1e-12, 1e-300] {
            let expect = x / 2.0 - x * x / 6.0 + x * x * x / 24.0 - x * x * x * x / 120.0
                + x.powi(5) / 720.0;
            let s = jh_factor(x);
            assert!(
                ((s - expect) / expect).abs() < 1e-15,
                "x={x}: {s} vs {expect}"
            );
        }
        let x = 1e-9;
        let closed_err = ((jh_closed(x) - jh_factor(x)) / jh_factor(x)).abs();
        assert!(
            closed_err > 1e-9,
            "closed form should cancel at 1e-9 (rel err {closed_err})"
        );
    }

    #[test]
    fn as_printed_law_limits() {
        let c = Consts::new(
            &Params::default(),
            &Options {
                traction_law: TractionLaw::AsPrinted,
                ..law0()
            },
        );
        assert_eq!(shear_factor(c.law, c.shear_coef, 0.0), 0.0);
        let kl = 0.006 / 0.1425;
        let near0 = shear_factor(c.law, c.shear_coef, 1e-12);
        assert!(
            (near0 - (1.0 - kl)).abs() < 1e-12,
            "as printed, s(0+) = 1 - K/l, got {near0}"
        );
        assert!((shear_factor(c.law, c.shear_coef, 50.0) - (1.0 - kl / 50.0)).abs() < 1e-15);
        let mut prev = 0.0;
        for k in 1..200 {
            let s = shear_factor(c.law, c.shear_coef, k as f64 * 0.01);
            assert!(s > prev);
            prev = s;
        }
    }

    #[test]
    fn slip_stopped_track_and_signs() {
        let (r, eps) = (0.025, 0.01);
        // Stopped track, vehicle rolling forward: finite, braking (negative), -1 when sliding.
        assert_eq!(slip(r, 0.0, 0.2, eps), -1.0);
        assert_eq!(slip(r, 0.0, -0.2, eps), 1.0);
        // Stopped track, vehicle almost at rest: bounded by the v_eps denominator.
        let i = slip(r, 0.0, 1e-4, eps);
        assert!(i.is_finite() && i < 0.0 && (i + 0.01).abs() < 1e-15);
        assert_eq!(slip(r, 0.0, 0.0, eps), 0.0);
        // Driving: positive; track faster than the ground.
        assert!(slip(r, 4.0, 0.05, eps) > 0.0);
        assert!((slip(r, 4.0, 0.0, eps) - 1.0).abs() < 1e-15);
        // Braking: negative.
        assert!(slip(r, 4.0, 0.2, eps) < 0.0);
        // Reverse driving: negative slip, negative force.
        assert!(slip(r, -4.0, 0.0, eps) < 0.0);
        let c = consts();
        let vr = velocity_rhs(&c, 0.0, 0.0, 0.0, [-4.0, -4.0]);
        assert!(vr.signals.f_tl < 0.0 && vr.dvel[0] < 0.0);
    }

    #[test]
    fn stiction_cases() {
        let (cap, eps) = (2.0, 0.01);
        // Sliding: |w| >= eps.
        assert_eq!(stiction(5.0, cap, 0.02, eps), (3.0, Mode::Sliding));
        assert_eq!(stiction(5.0, cap, -0.01, eps), (7.0, Mode::Sliding));
        assert_eq!(stiction(-1.0, cap, 0.5, eps), (-3.0, Mode::Sliding));
        // Sticking at rest: eq (16)'s 0 (|F| <= f).
        assert_eq!(stiction(1.5, cap, 0.0, eps), (0.0, Mode::Sticking));
        assert_eq!(stiction(-2.0, cap, 0.0, eps), (0.0, Mode::Sticking));
        // Sticking inside the band: friction pulls w back to zero.
        let (g, m) = stiction(0.0, cap, 0.005, eps);
        assert_eq!(m, Mode::Sticking);
        assert!((g + 1.0).abs() < 1e-15);
        let (g, m) = stiction(0.5, cap, -0.005, eps);
        assert_eq!(m, Mode::Sticking);
        assert!((g - 1.0).abs() < 1e-15);
        // Break-away: the applied force exceeds the capacity.
        assert_eq!(stiction(2.5, cap, 0.0, eps), (0.5, Mode::BreakAway));
        assert_eq!(stiction(-3.0, cap, 0.0, eps), (-1.0, Mode::BreakAway));
        // Inside the band F + f w/eps beyond f.
        let (g, m) = stiction(1.5, cap, 0.005, eps);
        assert_eq!(m, Mode::BreakAway);
        assert!((g + 0.5).abs() < 1e-15);
        // Continuous across the sticking / break-away boundary.
        let w = 0.004;
        let f_edge = cap - cap * w / eps;
        let (g1, m1) = stiction(f_edge, cap, w, eps);
        let (g2, m2) = stiction(f_edge + 1e-9, cap, w, eps);
        assert_eq!((m1, m2), (Mode::Sticking, Mode::BreakAway));
        assert!((g1 - g2).abs() < 1e-8);
    }

    #[test]
    fn at_rest_with_zero_input_everything_is_zero() {
        let c = consts();
        let (d, vr) = eval(&c, &[0.3, -0.2, 0.1, 0.0, 0.0, 0.0], [0.0, 0.0]);
        assert!(d.iter().all(|&x| x == 0.0), "{d:?}");
        assert_eq!(vr.modes, [Mode::Sticking; 3]);
        let s = vr.signals;
        for x in [s.ax, s.ay, s.slip_l, s.slip_r, s.f_tl, s.f_tr, s.d_s] {
            assert_eq!(x, 0.0);
        }
    }

    #[test]
    fn steady_turn_icr_offset() {
        // Any point with v sticking and v̇ = 0 has F_y = m u r: d_s = m u r / (4 f_y).
        let c = consts();
        let (u, r) = (0.08, 0.3);
        // v with Gy = 0 in the sticking band: G = -F_cap v/eps = 0 -> v = 0.
        let vr = velocity_rhs(&c, u, 0.0, r, [4.0, 2.0]);
        assert_eq!(vr.modes[1], Mode::Sticking);
        let expect = c.m * u * r / (4.0 * c.f_y);
        assert!(
            (vr.signals.d_s - expect).abs() < 1e-15,
            "{} vs {expect}",
            vr.signals.d_s
        );
        assert!(vr.dvel[1].abs() < 1e-15);
    }

    #[test]
    fn jh_derivative_matches_difference_quotient() {
        for &x in &[1e-6f64, 0.01, 0.3, 0.499, 0.5, 0.7, 3.0, 40.0] {
            let h = 1e-6 * x.max(1e-3);
            let fd = (jh_factor(x + h) - jh_factor(x - h)) / (2.0 * h);
            let an = jh_factor_deriv(x);
            assert!(
                (fd - an).abs() < 1e-6 * an.abs().max(1e-3),
                "x={x}: fd {fd} an {an}"
            );
        }
        assert_eq!(jh_factor_deriv(0.0), 0.5);
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let o = law0();
        let pts: [([f64; 3], [f64; 2]); 7] = [
            ([0.09, 0.004, 0.05], [4.0, 4.0]), // near-zero slip, v and r sticking
            ([0.2, 0.02, 0.3], [4.0, 2.0]),    // braking, all sliding
            ([0.07, -0.003, -0.25], [4.0, 2.0]), // turn, v sticking, r sliding
            ([0.005, 0.002, 0.004], [1.0, -1.0]), // low speed pivot
            ([0.03, 0.0, 0.02], [0.0, 0.0]),   // stopped tracks
            ([-0.05, 0.001, 0.5], [-3.0, 2.0]),
            ([0.004, 0.0, 0.0], [20.0, 20.0]), // break-away from rest
        ];
        for law in [TractionLaw::JanosiHanamoto, TractionLaw::AsPrinted] {
            for coupling in [true, false] {
                let c = Consts::new(
                    &Params::default(),
                    &Options {
                        traction_law: law,
                        coupling,
                        ..o
                    },
                );
                for (w, om) in pts {
                    let (f0, jac) = velocity_rhs_jac(&c, w[0], w[1], w[2], om);
                    assert_eq!(f0, velocity_rhs(&c, w[0], w[1], w[2], om));
                    for j in 0..3 {
                        let h = 1e-6 * w[j].abs().max(1e-2);
                        let mut wp = w;
                        let mut wm = w;
                        wp[j] += h;
                        wm[j] -= h;
                        let fp = velocity_rhs(&c, wp[0], wp[1], wp[2], om).dvel;
                        let fm = velocity_rhs(&c, wm[0], wm[1], wm[2], om).dvel;
                        for i in 0..3 {
                            let fd = (fp[i] - fm[i]) / (2.0 * h);
                            let tol = 1e-5 * jac[i][j].abs().max(1.0);
                            assert!((fd - jac[i][j]).abs() < tol, "{law:?} coupling={coupling} w={w:?} om={om:?} J[{i}][{j}]: analytic {} fd {fd}", jac[i][j]);
                        }
                    }
                }
            }
        }
    }

    /// Points of the envelope, deterministic (xorshift), including ones in
    /// the stiction bands and at rest.
    fn points(n: usize) -> Vec<([f64; 3], [f64; 2])> {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut out = vec![];
        for k in 0..n {
            let sc = [1.0, 0.1, 0.01, 0.001][k % 4];
            let w = [0.6 * sc * rnd(), 0.1 * sc * rnd(), 3.0 * sc * rnd()];
            let om = [20.0 * rnd(), 20.0 * rnd()];
            out.push((w, om));
        }
        out.push(([0.0; 3], [0.0; 2]));
        out.push(([0.0, 0.0, 0.0], [4.0, 4.0]));
        out.push(([0.1, 0.0, 0.0], [4.0, 4.0]));
        out
    }

    #[test]
    fn generic_rhs_and_jacobian_are_bitwise_the_hand_written_ones_for_law_0() {
        for law in [TractionLaw::JanosiHanamoto, TractionLaw::AsPrinted] {
            for coupling in [true, false] {
                let c = Consts::new(
                    &Params::default(),
                    &Options {
                        traction_law: law,
                        coupling,
                        ..law0()
                    },
                );
                for (w, om) in points(4000) {
                    let g = velocity_rhs(&c, w[0], w[1], w[2], om);
                    let (gj, jac) = velocity_rhs_jac(&c, w[0], w[1], w[2], om);
                    let (h, jh) = reference::velocity_rhs_hand_jac(&c, w[0], w[1], w[2], om);
                    assert_eq!(g.modes, h.modes);
                    let bits = |r: &VelRhs| {
                        let mut v: Vec<u64> = r.dvel.iter().map(|x| x.to_bits()).collect();
                        v.extend(r.signals.to_array().map(f64::to_bits));
                        v
                    };
                    assert_eq!(bits(&g), bits(&h), "{law:?} {coupling} {w:?} {om:?}");
                    assert_eq!(bits(&gj), bits(&h), "{law:?} {coupling} {w:?} {om:?}");
                    let jb = |j: &Jac3| j.map(|row| row.map(f64::to_bits));
                    assert_eq!(jb(&jac), jb(&jh), "{law:?} {coupling} {w:?} {om:?}");
                }
            }
        }
    }

    #[test]
    fn analytic_jacobian_agrees_with_dual_numbers() {
        use crate::model::Contact;
        let configs = [
            (LateralLaw::Coulomb, Contact::Track),
            (LateralLaw::ShearDisplacement, Contact::Track),
            (LateralLaw::ShearDisplacement, Contact::Wheels),
        ];
        for (lateral, contact) in configs {
            for law in [TractionLaw::JanosiHanamoto, TractionLaw::AsPrinted] {
                for coupling in [true, false] {
                    let c = Consts::new(
                        &Params::default(),
                        &Options {
                            traction_law: law,
                            coupling,
                            lateral_law: lateral,
                            contact,
                            ..law0()
                        },
                    );
                    for (w, om) in points(2000) {
                        let (a, ja) = velocity_rhs_jac(&c, w[0], w[1], w[2], om);
                        let (b, jb) = velocity_rhs_jac_dual(&c, w[0], w[1], w[2], om);
                        assert_eq!(a, b);
                        for i in 0..3 {
                            for j in 0..3 {
                                // Law 1: relative to the row (its moment is l F - G, which
                                // cancels where the sliding zero is near the centre) and
                                // looser: near a tangency of |J| = 1 the dual numbers
                                // differentiate breakpoints of large derivative (whose
                                // terms cancel), the analytic form has none.
                                let row = ja[i].iter().fold(1.0f64, |m, x| m.max(x.abs()));
                                let tol = match lateral {
                                    LateralLaw::Coulomb => 1e-12 * ja[i][j].abs().max(1.0),
                                    LateralLaw::ShearDisplacement => 1e-10 * row,
                                };
                                assert!(
                                    (ja[i][j] - jb[i][j]).abs() <= tol,
                                    "{lateral:?} {contact:?} {law:?} {coupling} {w:?} {om:?} J[{i}][{j}]: analytic {} dual {}",
                                    ja[i][j],
                                    jb[i][j]
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn the_solvers_rhs_is_the_models_without_the_output_only_signals() {
        for lateral in [LateralLaw::Coulomb, LateralLaw::ShearDisplacement] {
            let c = Consts::new(&Params::default(), &Options { lateral_law: lateral, ..law0() });
            for (w, om) in points(1000) {
                let y = [0.1, -0.2, 0.7, w[0], w[1], w[2]];
                let (d, vr) = eval(&c, &y, om);
                let (dm, modes) = eval_motion(&c, &y, om);
                let (dj, modes_j, jac, _) = eval_motion_jac(&c, &y, om);
                let (_, jac_ref) = velocity_rhs_jac(&c, w[0], w[1], w[2], om);
                assert_eq!(d.map(f64::to_bits), dm.map(f64::to_bits));
                assert_eq!(d.map(f64::to_bits), dj.map(f64::to_bits));
                assert_eq!((vr.modes, vr.modes), (modes, modes_j));
                assert_eq!(jac.map(|r| r.map(f64::to_bits)), jac_ref.map(|r| r.map(f64::to_bits)));
                // The outputs' path has the currents.
                let (i, p) = drivetrain::motor(&c.drive, vr.signals.f_tl, om[0]);
                assert_eq!((vr.signals.current_l, vr.signals.power_l), (i, p));
            }
        }
    }

    #[test]
    fn wheels_traction_uses_the_patch_length_and_the_physical_load() {
        use crate::model::Contact;
        let p = Params::default();
        for law in [TractionLaw::JanosiHanamoto, TractionLaw::AsPrinted] {
            let track = Consts::new(&p, &Options { traction_law: law, ..Options::default() });
            // n = 1, a_w = 2l: the track's traction factor (eq (29) with a_w for 2l), and
            // the side's capacity A c + (m g/2) tan phi (N_w = m g/(2n) per wheel).
            let w = Consts::new(
                &Params { n_wheels: 1, a_w: 2.0 * p.l, ..p },
                &Options { traction_law: law, contact: Contact::Wheels, ..Options::default() },
            );
            assert_eq!(w.shear_coef, track.shear_coef, "{law:?}");
            assert_eq!(w.f_max, p.a * p.c + 0.5 * p.m * p.g * p.phi.tan());
            for (om, u) in [(4.0, 0.05), (4.0, 0.2), (-3.0, 0.01), (1.0, 0.0)] {
                let a = velocity_rhs(&track, u, 0.0, 0.0, [om, om]).signals;
                let b = velocity_rhs(&w, u, 0.0, 0.0, [om, om]).signals;
                assert_eq!(a.slip_l, b.slip_l);
                assert!((a.f_tl / track.f_max - b.f_tl / w.f_max).abs() < 1e-15, "{law:?} {om} {u}");
            }
            // Any n: the side's force does not depend on n (n wheels of F_max/n each).
            let a_w = 0.05;
            let f = |n: i32| {
                let c = Consts::new(&Params { n_wheels: n, a_w, ..p }, &Options { traction_law: law, contact: Contact::Wheels, ..Options::default() });
                assert_eq!(c.shear_coef, match law { TractionLaw::JanosiHanamoto => a_w / p.k, TractionLaw::AsPrinted => 2.0 * p.k / a_w });
                velocity_rhs(&c, 0.1, 0.0, 0.0, [5.0, 5.0]).signals.f_tl
            };
            assert!((1..=8).all(|n| f(n) == f(2)));
            // Eq (31): d_s = l F_y/(mu_y m g), the fraction of the lateral capacity times l.
            let c = Consts::new(&p, &Options { traction_law: law, contact: Contact::Wheels, ..Options::default() });
            let s = velocity_rhs(&c, 0.08, 0.003, 0.3, [4.0, 2.0]).signals;
            let d_s = p.l * s.ay * p.m / (p.mu_y * p.m * p.g);
            assert!(s.ay != 0.0 && (s.d_s - d_s).abs() < 1e-15 * p.l, "{} vs {d_s}", s.d_s);
            // Hand value, Janosi-Hanamoto: i = (0.125 - 0.1)/0.125 = 0.2, x = i a_w / K = 5/3.
            if law == TractionLaw::JanosiHanamoto {
                let x: f64 = 0.2 * a_w / p.k;
                let s = 1.0 - (1.0 - (-x).exp()) / x;
                let fw = (p.a * p.c + 0.5 * p.m * p.g * p.phi.tan()) * s;
                assert!((f(2) - fw).abs() < 1e-13 * fw, "{} vs {fw}", f(2));
            }
        }
    }

    #[test]
    fn mirror_symmetry_of_rhs() {
        let c = consts();
        let (d1, a) = eval(&c, &[0.1, 0.2, 0.3, 0.07, 0.003, 0.2], [4.0, 2.0]);
        let (d2, b) = eval(&c, &[0.1, -0.2, -0.3, 0.07, -0.003, -0.2], [2.0, 4.0]);
        assert_eq!(d1[0], d2[0]);
        assert_eq!(d1[1], -d2[1]);
        assert_eq!(d1[2], -d2[2]);
        assert_eq!(d1[3], d2[3]);
        assert_eq!(d1[4], -d2[4]);
        assert_eq!(d1[5], -d2[5]);
        assert_eq!(a.signals.d_s, -b.signals.d_s);
        assert_eq!(a.signals.f_tl, b.signals.f_tr);
        // Under the wheel contact too (n = 1, 2, 3), bitwise, the motors swapping sides.
        for n in 1..=3 {
            let c = Consts::new(&Params { n_wheels: n, ..Params::default() }, &Options { contact: crate::model::Contact::Wheels, ..Options::default() });
            for (w, om) in points(500) {
                let (d1, a) = eval(&c, &[0.1, 0.2, 0.3, w[0], w[1], w[2]], om);
                let (d2, b) = eval(&c, &[0.1, -0.2, -0.3, w[0], -w[1], -w[2]], [om[1], om[0]]);
                let bits = |x: f64| x.to_bits();
                assert_eq!([d1[0], d1[3]].map(bits), [d2[0], d2[3]].map(bits));
                for k in [1, 2, 4, 5] {
                    assert!(d1[k] == -d2[k] && (d1[k] == 0.0 || bits(d1[k]) == bits(-d2[k])), "n {n} {w:?} {om:?} {k}");
                }
                let (sa, sb) = (a.signals, b.signals);
                assert!(sa.d_s == -sb.d_s && sa.ay == -sb.ay);
                assert_eq!([sa.f_tl, sa.current_l, sa.power_l].map(bits), [sb.f_tr, sb.current_r, sb.power_r].map(bits));
            }
        }
    }
}
