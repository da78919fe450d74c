//! Motor and drivetrain (issue 16 item 1, docs/model.md eqs (24)–(27)): the
//! armature current and the electrical input power of each side's motor, from
//! that side's tractive force and sprocket speed. Outputs only: no state, no
//! effect on the motion (the inputs are the sprocket speeds, as before).
//!
//! After the motor model of Yu, Chuy, Collins, Hollis (IEEE T-RO 26(2), 2010):
//! one DC motor per side drives the sprocket (or the wheels) through a gearbox
//! of ratio `G` and efficiency `η`; the sprocket must deliver the ground's
//! tractive force times the radius plus the drivetrain's Coulomb and viscous
//! losses:
//!
//! - (24) `τ_k = F_Tk r + τ_c tanh(ω_k/ω_c) + b_v ω_k`, `ω_c = v_eps/r` (the
//!   sprocket speed whose rim speed is the model's "zero" speed band);
//! - (25) `τ_m = τ_k/(G η)` motoring (`τ_k ω_k > 0`), `τ_k η/G` when the wheel
//!   drives the motor, written as one continuous expression
//!   `τ_m = (τ_k ē + |τ_k| ẽ tanh(ω_k/ω_c))/G`, `ē = (1/η + η)/2`,
//!   `ẽ = (1/η − η)/2`: the two branches for `|ω_k| ≫ ω_c` (to
//!   `e^{−2|ω_k|/ω_c}`), their mean at `ω_k = 0`, where the branch
//!   rule itself would jump with `ω_k` under load;
//! - (26) `I_k = τ_m/k_t + I_0 tanh(ω_k/ω_c)`;
//! - (27) `U_k = R_a I_k + k_t G ω_k`, `P_k = U_k I_k`.
//!
//! Generic over the [`Scalar`] (exact derivatives by dual numbers), one
//! `tanh` per side ([`tanh_g`]: the real part is `f64::tanh`, bitwise).

use super::params::{Options, Params};
use super::scalar::{abs_g, tanh_g, Scalar};

/// The drivetrain's constants of one parameter set (part of
/// [`super::consts::Consts`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drivetrain {
    /// Sprocket radius `r`.
    pub r: f64,
    /// `1/ω_c = r/v_eps`.
    pub inv_omega_c: f64,
    pub tau_c: f64,
    pub b_v: f64,
    /// `ē/G = (1/η + η)/(2G)`.
    pub mean_over_g: f64,
    /// `ẽ/G = (1/η − η)/(2G)`.
    pub half_over_g: f64,
    /// `1/k_t`.
    pub inv_k_t: f64,
    pub i_0: f64,
    pub r_a: f64,
    /// `k_t G` (the back-EMF per sprocket speed, V·s/rad).
    pub k_t_g: f64,
}

impl Drivetrain {
    pub fn new(p: &Params, o: &Options) -> Self {
        let (g, eta) = (p.gear_ratio, p.eta_gear);
        Drivetrain {
            r: p.r,
            inv_omega_c: p.r / o.v_eps,
            tau_c: p.tau_c,
            b_v: p.b_v,
            mean_over_g: (1.0 / eta + eta) / (2.0 * g),
            half_over_g: (1.0 / eta - eta) / (2.0 * g),
            inv_k_t: 1.0 / p.k_t,
            i_0: p.i_0,
            r_a: p.r_a,
            k_t_g: p.k_t * g,
        }
    }
}

/// Armature current `I_k` and electrical input power `P_k` of one side's
/// motor, eqs (24)–(27), from its tractive force `f_t` and sprocket speed
/// `omega`.
#[inline(always)]
pub fn motor<D: Scalar>(d: &Drivetrain, f_t: D, omega: D) -> (D, D) {
    let th = tanh_g(omega * d.inv_omega_c);
    let tau = f_t * d.r + th * d.tau_c + omega * d.b_v; // (24)
    let tau_m = tau * d.mean_over_g + abs_g(tau) * th * d.half_over_g; // (25)
    let i = tau_m * d.inv_k_t + th * d.i_0; // (26)
    let u = i * d.r_a + omega * d.k_t_g; // (27)
    (i, u * i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scalar::Dual64;

    fn dt(p: Params) -> Drivetrain {
        Drivetrain::new(&p, &Options::default())
    }

    #[test]
    fn hand_computed_values() {
        // Start values: r = 0.025, v_eps = 0.01 (ω_c = 0.4 rad/s), G = 30,
        // η = 0.7, k_t = 0.01, R_a = 2, I_0 = 0.1, τ_c = 0.01, b_v = 1e-4.
        let d = dt(Params::default());
        assert_eq!(d.inv_omega_c, 2.5);
        // Motoring: F_T = 1.6677 N at ω = 4 rad/s (tanh(10) = 1 − 4.1e-9).
        let (f, w) = (1.6677, 4.0);
        let th = 10f64.tanh();
        let tau = f * 0.025 + 0.01 * th + 1e-4 * w; // 0.0520925 N·m
        let i_exact = tau / (30.0 * 0.7) / 0.01 + 0.1 * th;
        let (i, p) = motor(&d, f, w);
        // The smoothed branch differs from 1/(Gη) by ẽ(1 − tanh) ~ 4e-9 relative.
        assert!((i - i_exact).abs() < 1e-8 * i_exact, "{i} vs {i_exact}");
        assert!((i - 0.348059).abs() < 1e-6, "{i}");
        let u = 2.0 * i + 0.01 * 30.0 * w;
        assert!((p - u * i).abs() < 1e-12, "{p} vs {}", u * i);
        // Regenerating: the wheel drives the motor (braking force, forward speed).
        let (i, p) = motor(&d, -3.0, w);
        let tau = -3.0 * 0.025 + 0.01 * th + 1e-4 * w;
        let i_exact = tau * 0.7 / 30.0 / 0.01 + 0.1 * th;
        assert!((i - i_exact).abs() < 1e-8 * i_exact.abs(), "{i} vs {i_exact}");
        assert!(i < 0.0 && p < 0.0, "regeneration: {i} A, {p} W");
        // At rest nothing flows; reversed, everything is odd.
        assert_eq!(motor(&d, 0.0, 0.0), (0.0, 0.0));
        let (a, b) = motor(&d, 1.3, 2.0);
        let (c, e) = motor(&d, -1.3, -2.0);
        assert_eq!((a.to_bits(), b.to_bits()), ((-c).to_bits(), e.to_bits()));
        // A stalled motor holding a torque: the mean of the two branches, I² R_a.
        let (i, p) = motor(&d, 2.0, 0.0);
        let i_mean = 2.0 * 0.025 * (1.0 / 0.7 + 0.7) / 2.0 / 30.0 / 0.01;
        assert!((i - i_mean).abs() < 1e-12 && (p - 2.0 * i * i).abs() < 1e-12, "{i} {p}");
    }

    #[test]
    fn continuous_through_zero_speed_and_zero_torque() {
        let d = dt(Params::default());
        let wc = 1.0 / d.inv_omega_c;
        for f in [-5.0, -0.3, 0.0, 0.4, 6.0] {
            for w0 in [0.0, 0.5 * wc] {
                let (a, _) = motor(&d, f, w0 - 1e-12);
                let (b, _) = motor(&d, f, w0 + 1e-12);
                assert!((a - b).abs() < 1e-9, "F {f} ω {w0}: {a} vs {b}");
            }
        }
        // τ_k through 0 at a fixed speed (|τ| has a kink, no jump).
        let f0 = -(0.01 * (2.0f64 * d.inv_omega_c).tanh() + 1e-4 * 2.0) / 0.025;
        let (a, _) = motor(&d, f0 - 1e-12, 2.0);
        let (b, _) = motor(&d, f0 + 1e-12, 2.0);
        assert!((a - b).abs() < 1e-9);
    }

    #[test]
    fn efficiency_one_is_the_torque_constant_alone() {
        let d = dt(Params { eta_gear: 1.0, tau_c: 0.0, b_v: 0.0, i_0: 0.0, r_a: 0.0, ..Params::default() });
        let (i, p) = motor(&d, 2.0, -3.0);
        assert!((i - 2.0 * 0.025 / 30.0 / 0.01).abs() < 1e-15);
        // No losses: the electrical power is the mechanical F_T r ω.
        assert!((p - 2.0 * 0.025 * -3.0).abs() < 1e-14, "{p}");
    }

    #[test]
    fn dual_numbers_are_the_derivative() {
        let d = dt(Params::default());
        for (f, w) in [(1.6677, 4.0), (-3.0, 4.0), (2.0, 0.1), (-0.7, -0.2), (0.5, -6.0)] {
            let (i, p) = motor(&d, Dual64::new(f, 1.0), Dual64::from(w));
            let (j, q) = motor(&d, Dual64::from(f), Dual64::new(w, 1.0));
            let h = 1e-6;
            let cd = |g: &dyn Fn(f64, f64) -> f64, df: f64, dw: f64| (g(f + h * df, w + h * dw) - g(f - h * df, w - h * dw)) / (2.0 * h);
            let ci = |a: f64, b: f64| motor(&d, a, b).0;
            let cp = |a: f64, b: f64| motor(&d, a, b).1;
            for (an, fd) in [(i.eps, cd(&ci, 1.0, 0.0)), (p.eps, cd(&cp, 1.0, 0.0)), (j.eps, cd(&ci, 0.0, 1.0)), (q.eps, cd(&cp, 0.0, 1.0))] {
                assert!((an - fd).abs() < 1e-6 * an.abs().max(1.0), "F {f} ω {w}: dual {an} central {fd}");
            }
            assert_eq!((i.re, p.re), motor(&d, f, w));
        }
    }
}
