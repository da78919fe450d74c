//! The derived constants of one parameter/option set ([`Consts`]): computed
//! once per set (validated and cached by [`super::TrackedVehicle`]), read by
//! every right-hand-side evaluation ([`super::rhs`], [`super::lateral`],
//! [`super::drivetrain`]).

use super::drivetrain::Drivetrain;
use super::params::{LateralLaw, Options, Params, TractionLaw};

/// Derived constants of one parameter/option set (computed once per step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consts {
    pub r: f64,
    pub b: f64,
    pub l: f64,
    pub m: f64,
    pub i_z: f64,
    /// Maximum traction per track, eq (5): `A (c + p tan φ)`, `p = m g / A`.
    pub f_max: f64,
    /// Rolling resistance of both tracks, eq (9): `2 R = mu_x m g`.
    pub r_roll2: f64,
    /// Lateral resistance per unit length, eq (10): `f_y = mu_y m g / (2 l)`.
    pub f_y: f64,
    /// Lateral capacity `F_cap = 4 f_y l`.
    pub f_cap: f64,
    pub law: TractionLaw,
    pub lateral: LateralLaw,
    /// Lateral shear deformation modulus `K_y` (lateral law 1).
    pub k_y: f64,
    /// Law 0: `L/K` with `L = 2 l`. Law 1: `K/l`.
    pub shear_coef: f64,
    pub coupling: bool,
    pub v_eps: f64,
    pub r_eps: f64,
    // Reciprocals (multiplications in the hot path instead of divisions).
    pub inv_m: f64,
    pub inv_i: f64,
    pub inv_4fy: f64,
    pub inv_v_eps: f64,
    pub inv_r_eps: f64,
    /// Motor and drivetrain, eqs (24)–(27).
    pub drive: Drivetrain,
}

impl Consts {
    pub fn new(p: &Params, o: &Options) -> Self {
        let pressure = p.m * p.g / p.a;
        let f_y = p.mu_y * p.m * p.g / (2.0 * p.l);
        Consts {
            r: p.r,
            b: p.b,
            l: p.l,
            m: p.m,
            i_z: p.i_z,
            f_max: p.a * (p.c + pressure * p.phi.tan()),
            r_roll2: 2.0 * (p.mu_x * p.m * p.g / 2.0),
            f_y,
            f_cap: 4.0 * f_y * p.l,
            law: o.traction_law,
            lateral: o.lateral_law,
            k_y: p.k_y,
            shear_coef: match o.traction_law {
                TractionLaw::JanosiHanamoto => 2.0 * p.l / p.k,
                TractionLaw::AsPrinted => p.k / p.l,
            },
            coupling: o.coupling,
            v_eps: o.v_eps,
            r_eps: o.r_eps,
            inv_m: 1.0 / p.m,
            inv_i: 1.0 / p.i_z,
            inv_4fy: 1.0 / (4.0 * f_y),
            inv_v_eps: 1.0 / o.v_eps,
            inv_r_eps: 1.0 / o.r_eps,
            drive: Drivetrain::new(p, o),
        }
    }
}
