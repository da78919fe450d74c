//! The derived constants of one parameter/option set ([`Consts`]): computed
//! once per set (validated and cached by [`super::TrackedVehicle`]), read by
//! every right-hand-side evaluation ([`super::rhs`], [`super::lateral`],
//! [`super::drivetrain`]).

use super::drivetrain::Drivetrain;
use super::params::{Contact, LateralLaw, Options, Params, TractionLaw};

/// Most wheels per side (`n_wheels`' declared max).
pub const MAX_WHEELS: usize = 8;

/// A contact patch `[x0, x1]` along the body x axis (forward from the centre
/// of gravity), `len = x1 − x0`: one track (`[−l, l]`) or one wheel's patch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Patch {
    pub x0: f64,
    pub x1: f64,
    pub len: f64,
}

/// Derived constants of one parameter/option set (computed once per step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consts {
    pub r: f64,
    pub b: f64,
    pub l: f64,
    pub m: f64,
    pub i_z: f64,
    /// Maximum traction per side: the track's, eq (5), `A (c + p tan φ)`,
    /// `p = m g / A`; the wheels', eq (29), `n F_max,w = A c + (m g/2) tan φ`.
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
    /// Law 0: `L/K` with the contact length `L` (`2 l`, wheels `a_w`). Law 1:
    /// `2K/L` (`K/l`).
    pub shear_coef: f64,
    pub contact: Contact,
    /// The lateral load per unit length of a patch in eq (19): `f_y` of the
    /// track (eq (10)), `μ_y N_w / a_w` of a wheel (eq (30)).
    pub q_y: f64,
    /// The contact patches of one side (the first `n_patches`; both sides alike).
    pub patches: [Patch; MAX_WHEELS],
    pub n_patches: usize,
    /// `d_s = ds_coef F_y`: `1/(4 f_y)` (eq (13)); wheels `l/(μ_y m g)` (eq (31)).
    pub ds_coef: f64,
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
        let mut patches = [Patch::default(); MAX_WHEELS];
        let (f_max, contact_len, q_y, n_patches, ds_coef) = match o.contact {
            Contact::Track => {
                patches[0] = Patch { x0: -p.l, x1: p.l, len: 2.0 * p.l };
                (p.a * (p.c + pressure * p.phi.tan()), 2.0 * p.l, f_y, 1, 1.0 / (4.0 * f_y))
            }
            Contact::Wheels => {
                // Eq (28): n wheels per side at x_i = l (n − 1 − 2i)/(n − 1) (x_0 = 0 for
                // n = 1; exactly symmetric), each carrying N_w = m g/(2n).
                let n = p.n_wheels.clamp(1, MAX_WHEELS as i32) as usize;
                for (i, pt) in patches.iter_mut().take(n).enumerate() {
                    let x = if n == 1 { 0.0 } else { p.l * ((n - 1) as f64 - 2.0 * i as f64) / (n - 1) as f64 };
                    *pt = Patch { x0: x - 0.5 * p.a_w, x1: x + 0.5 * p.a_w, len: p.a_w };
                }
                let weight = p.m * p.g;
                let n_w = weight / (2.0 * n as f64);
                // Eq (29): n F_max,w = n ((A/n) c + N_w tan φ).
                (p.a * p.c + 0.5 * weight * p.phi.tan(), p.a_w, p.mu_y * n_w / p.a_w, n, p.l / (p.mu_y * weight))
            }
        };
        Consts {
            r: p.r,
            b: p.b,
            l: p.l,
            m: p.m,
            i_z: p.i_z,
            f_max,
            r_roll2: 2.0 * (p.mu_x * p.m * p.g / 2.0),
            f_y,
            f_cap: 4.0 * f_y * p.l,
            law: o.traction_law,
            lateral: o.lateral_law,
            k_y: p.k_y,
            shear_coef: match (o.traction_law, o.contact) {
                (TractionLaw::JanosiHanamoto, _) => contact_len / p.k,
                (TractionLaw::AsPrinted, Contact::Track) => p.k / p.l,
                (TractionLaw::AsPrinted, Contact::Wheels) => 2.0 * p.k / p.a_w,
            },
            contact: o.contact,
            q_y,
            patches,
            n_patches,
            ds_coef,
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

    /// The contact patches of one side.
    #[inline(always)]
    pub fn patches(&self) -> &[Patch] {
        &self.patches[..self.n_patches]
    }
}
