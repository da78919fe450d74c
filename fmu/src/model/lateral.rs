//! Lateral law 1: lateral shear stress developing with the lateral shear
//! displacement along each track (docs/model.md eqs (18)–(23); not the paper's).
//!
//! After the skid-steering theory of Wong & Chiang (2001, "A general theory
//! for skid steering of tracked vehicles on firm ground", Proc. IMechE Part
//! D 215): a point of the track is laid on the ground where it enters the
//! contact (the front when the track runs rearward relative to the hull,
//! `r ω > 0`; the rear when `r ω < 0`) and is carried through the contact
//! at the track speed `|r ω|` relative to the hull. Its lateral sliding
//! velocity at body position `x` is `V(x) = v + r_z x` (`r_z` the yaw rate),
//! and its lateral shear displacement is the time integral of `V` since it
//! entered (eq (18)). The shear stress opposes the sliding velocity and its
//! magnitude develops with the displacement (eq (19)): per unit length of one
//! track `q(x) = −f_y sign(V(x)) min(|j(x)|/K_y, 1)` (elastic–perfectly
//! plastic, the same initial slope `f_y/K_y` and the same limit `f_y` as
//! Janosi–Hanamoto's `1 − e^{−j/K}`, and integrable in closed form). Lateral
//! force and moment about the centre of gravity: eqs (20)–(21); near a stopped
//! track (`|r ω| < v_eps`) the traversal speed is floored at `v_eps` and the
//! front- and rear-entry laws are blended linearly in `r ω` (eq (22)), which
//! makes the law continuous through `ω = 0`.
//!
//! Integration (exact, closed form): along the distance travelled
//! `s ∈ [0, 2l]` since entry (`[0, a_w]` on a wheel's patch), `V = V_e + κ s` is linear and
//! `J = j/K_y = a s + b s²` quadratic. `[0, 2l]` is split at the sliding zero
//! (the vertex of `J`), at the zero of `J` after it and at `|J| = 1`; each
//! piece's integrals are written in closed form from its ends and the values
//! of `J` there ([`moments`]). The branches are chosen on the real parts, so
//! dual numbers differentiate the closed form (the derivative is exact); the
//! default solver's Jacobian is the same integrals' analytic gradient
//! ([`side_jac`], Leibniz's rule, in the same pass).
//!
//! The wheel contact (`contact = 1`, docs/model.md eqs (28)–(31)): the same
//! law on each wheel's contact patch `[x_i − a_w/2, x_i + a_w/2]`, a tread
//! element entering at the patch's own leading edge, with the load per unit
//! length `μ_y N_w / a_w` ([`Consts::q_y`]); a side's force and moment are
//! the sums over its patches ([`Consts::patches`]; the track is the one
//! patch `[−l, l]`, with the operations written for it before, bit for bit).
//!
//! Mirror symmetry is exact: the integrals are odd in `(V_e, κ)` and are
//! evaluated in a canonical sign (`V_e > 0`, or `V_e = 0 < κ`) and negated
//! back, so `(v, r) → (−v, −r)` negates the force and moment bitwise.

use super::consts::{Consts, Patch};
use super::scalar::{cst, Scalar};

/// `∂(F, M)/∂(v, r)` of one side, from [`side_jac`] (the default solver's
/// Jacobian; exact on the active pieces, see [`moments`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackGrad {
    pub f_v: f64,
    pub f_r: f64,
    pub m_v: f64,
    pub m_r: f64,
}

/// Lateral force and yaw moment (about the CG, positive counter-clockwise)
/// of one side — its track, or its wheels' patches (`c.patches()`, eq (30)) —
/// with surface speed `rho = r ω` relative to the hull, lateral velocity `v`
/// and yaw rate `r` of the vehicle (eqs (20)–(22)).
#[inline]
pub fn side<D: Scalar>(c: &Consts, v: D, r: D, rho: D) -> (D, D) {
    let (f, m, _) = side_impl::<D, false>(c, v, r, rho);
    (f, m)
}

/// [`side`] and its gradient with respect to `(v, r)` (analytic, one pass).
#[inline]
pub fn side_jac(c: &Consts, v: f64, r: f64, rho: f64) -> (f64, f64, TrackGrad) {
    side_impl::<f64, true>(c, v, r, rho)
}

#[inline(always)]
fn side_impl<D: Scalar, const JAC: bool>(c: &Consts, v: D, r: D, rho: D) -> (D, D, TrackGrad) {
    let ps = c.patches();
    let (sf, sm, g) = if rho.re().abs() >= c.v_eps {
        let inv = (abs_g(rho) * c.k_y).recip();
        sum_patches::<D, JAC>(ps, inv, v, r, rho.re() > 0.0)
    } else {
        // Eq (22): |r ω| < v_eps, traversal speed v_eps, both entries blended.
        let inv: D = cst(1.0 / (c.v_eps * c.k_y));
        let w_f = (rho + c.v_eps) * (0.5 / c.v_eps);
        let w_r = cst::<D>(1.0) - w_f;
        let (ff, mf, gf) = sum_patches::<D, JAC>(ps, inv, v, r, true);
        let (fr, mr, gr) = sum_patches::<D, JAC>(ps, inv, v, r, false);
        let g = if JAC {
            let (a, b) = (w_f.re(), w_r.re());
            TrackGrad {
                f_v: gf.f_v * a + gr.f_v * b,
                f_r: gf.f_r * a + gr.f_r * b,
                m_v: gf.m_v * a + gr.m_v * b,
                m_r: gf.m_r * a + gr.m_r * b,
            }
        } else {
            TrackGrad::default()
        };
        (ff * w_f + fr * w_r, mf * w_f + mr * w_r, g)
    };
    let k = -c.q_y;
    let g = if JAC {
        TrackGrad { f_v: g.f_v * k, f_r: g.f_r * k, m_v: g.m_v * k, m_r: g.m_r * k }
    } else {
        g
    };
    (sf * k, sm * k, g)
}

use super::scalar::abs_g;

/// [`one_direction`] summed over the patches of one side, in their order
/// (the first patch's values as they are: one patch, the track, is exactly
/// its [`one_direction`]).
#[inline(always)]
fn sum_patches<D: Scalar, const JAC: bool>(ps: &[Patch], inv: D, v: D, r: D, front: bool) -> (D, D, TrackGrad) {
    let (mut f, mut m, mut g) = one_direction::<D, JAC>(&ps[0], inv, v, r, front);
    for p in &ps[1..] {
        let (fp, mp, gp) = one_direction::<D, JAC>(p, inv, v, r, front);
        f += fp;
        m += mp;
        if JAC {
            g = TrackGrad { f_v: g.f_v + gp.f_v, f_r: g.f_r + gp.f_r, m_v: g.m_v + gp.m_v, m_r: g.m_r + gp.m_r };
        }
    }
    (f, m, g)
}

/// `∫ g ds` and `∫ x(s) g ds` over the patch `[x0, x1]`, `g = sign(V)
/// min(|J|, 1)`, for entry at the front (`front`, `x = x1 − s`) or the rear
/// (`x = x0 + s`); `inv = 1/(ρ̂ K_y)`. With `JAC`, also their gradient in
/// `(v, r)`. (The track is `[−l, l]`: the same operations as written for it.)
#[inline]
fn one_direction<D: Scalar, const JAC: bool>(p: &Patch, inv: D, v: D, r: D, front: bool) -> (D, D, TrackGrad) {
    // V(s) = ve + kappa s (eq (18)'s integrand along the travelled distance).
    let (ve, kappa) = if front { (v + r * p.x1, -r) } else { (v + r * p.x0, r) };
    if ve.re() == 0.0 && kappa.re() == 0.0 {
        return no_sliding::<D, JAC>(p, inv.re(), v.dir(), r.dir(), front);
    }
    // The integrals are odd in (ve, kappa): evaluate them at ve > 0 (or ve = 0
    // < kappa) and negate back (exact: mirror symmetry is bitwise).
    let neg = ve.re() < 0.0 || (ve.re() == 0.0 && kappa.re() < 0.0);
    let (ve, kappa) = if neg { (-ve, -kappa) } else { (ve, kappa) };
    let a = ve * inv;
    let b = kappa * inv * 0.5;
    let mo = moments::<D, JAC>(a, b, p.len);
    let (f, g) = (mo.f, mo.g);
    let m = if front { f * p.x1 - g } else { g + f * p.x0 };
    let grad = if JAC {
        // a = ve/(ρ̂ K_y), b = kappa/(2 ρ̂ K_y); the gradient of an odd
        // function is even: no sign to undo.
        let iv = inv.re();
        let (da_dr, db_dr) = if front { (p.x1 * iv, -0.5 * iv) } else { (p.x0 * iv, 0.5 * iv) };
        let f_v = mo.df[0] * iv;
        let f_r = mo.df[0] * da_dr + mo.df[1] * db_dr;
        let g_v = mo.dg[0] * iv;
        let g_r = mo.dg[0] * da_dr + mo.dg[1] * db_dr;
        if front {
            TrackGrad { f_v, f_r, m_v: f_v * p.x1 - g_v, m_r: f_r * p.x1 - g_r }
        } else {
            TrackGrad { f_v, f_r, m_v: g_v + f_v * p.x0, m_r: g_r + f_r * p.x0 }
        }
    } else {
        TrackGrad::default()
    };
    if neg {
        (-f, -m, grad)
    } else {
        (f, m, grad)
    }
}

/// `∫ g ds`, `∫ s g ds` over `[0, len]` and (with `JAC`) their gradients in
/// `(a, b)`.
struct Moments<D> {
    f: D,
    g: D,
    df: [f64; 2],
    dg: [f64; 2],
}

/// The piecewise integrals in closed form, `J(s) = a s + b s²` (`a > 0`, or
/// `a = 0 < b`), `g = sign(J') min(|J|, 1)`. `J` rises to its vertex
/// `s_v = −a/(2b)` (where the sliding velocity changes sign, `b < 0`), comes
/// back to 0 at `2 s_v` and is negative after, so `g` is `min(J, 1)` up to
/// `s_v`, `−min(J, 1)` up to `2 s_v` and `max(J, −1)` after; the pieces end
/// where `|J| = 1`. On an elastic piece `[p, q]`, `Δ = q − p`, with the
/// values of `J` at its ends (0, ±1 where it ends at a zero or a level, so
/// nothing cancels): `∫ J = Δ (J_p + J_q)/2 − b Δ³/6` and `∫ s J` by
/// Simpson's rule (exact for the cubic), `J` at the midpoint being
/// `(J_p + J_q)/2 − b Δ²/4`; on a plastic piece `Δ` and `Δ (p + q)/2`.
///
/// Gradient (`JAC`, Leibniz's rule): `g` is continuous where `|J| = 1` and
/// at `J = 0`, so the moving ends of those pieces add nothing; on the
/// elastic pieces `∂g/∂a = σ s`, `∂g/∂b = σ s²`, so `∂/∂(a, b)` of the
/// integrals are `(e_2, e_3)` and `(e_3, e_4)` with `e_k = Σ σ [s^k/k]`
/// (in product form); at the vertex `g` jumps by `2 min(J(s_v), 1)`, which
/// adds that jump times `∂s_v/∂(a, b)` (times `s_v` for `∫ s g`).
#[inline(always)]
fn moments<D: Scalar, const JAC: bool>(a: D, b: D, len: f64) -> Moments<D> {
    let z = D::zero();
    let mut acc = Acc::<D, JAC> { f: z, g: z, e: [0.0; 3], b };
    let one = cst::<D>(1.0);
    let l_d = cst::<D>(len);
    let j_len = (a + b * len) * len;
    // Vertex s_v = −a/(2b) inside the contact: the sliding velocity changes sign.
    let s_v = if b.re() < 0.0 { -a / (b * 2.0) } else { cst(f64::INFINITY) };
    let mut jump = [0.0; 3];
    if s_v.re() >= len {
        // J increasing on the whole contact.
        if j_len.re() <= 1.0 {
            acc.elastic(1.0, z, l_d, z, j_len);
        } else {
            let s_1 = root_plus_one(a, b);
            acc.elastic(1.0, z, s_1, z, one);
            acc.plastic(1.0, s_1, l_d);
        }
    } else {
        let j_v = a * s_v * 0.5;
        let s_0 = s_v * 2.0; // J = 0 again
        // From where on the way down J is elastic (|J| < 1), if before len.
        let down = if j_v.re() > 1.0 {
            // |J| = 1 before and after the vertex (symmetric about it).
            let s_1 = root_plus_one(a, b);
            acc.elastic(1.0, z, s_1, z, one);
            acc.plastic(1.0, s_1, s_v);
            let s_1b = s_0 - s_1;
            if s_1b.re() >= len {
                acc.plastic(-1.0, s_v, l_d);
                None
            } else {
                acc.plastic(-1.0, s_v, s_1b);
                Some((s_1b, one))
            }
        } else {
            acc.elastic(1.0, z, s_v, z, j_v);
            Some((s_v, j_v))
        };
        if let Some((p, jp)) = down {
            if s_0.re() >= len {
                acc.elastic(-1.0, p, l_d, jp, j_len);
            } else {
                acc.elastic(-1.0, p, s_0, jp, z);
                if j_len.re() >= -1.0 {
                    acc.elastic(1.0, s_0, l_d, z, j_len);
                } else {
                    // J = −1: b s² + a s + 1 = 0, the root after 2 s_v.
                    let s_3 = (a + (a * a - b * 4.0).sqrt()) / (b * (-2.0));
                    acc.elastic(1.0, s_0, s_3, z, -one);
                    acc.plastic(-1.0, s_3, l_d);
                }
            }
        }
        if JAC {
            // g jumps by 2 min(J(s_v), 1) at s_v; ∂s_v/∂a = −1/(2b), ∂s_v/∂b = −s_v/b.
            let k = 2.0 * j_v.re().min(1.0);
            let (bb, sv) = (b.re(), s_v.re());
            jump = [k * (-0.5 / bb), k * (-sv / bb), sv];
        }
    }
    let e = acc.e;
    Moments {
        f: acc.f,
        g: acc.g,
        df: if JAC { [e[0] + jump[0], e[1] + jump[1]] } else { [0.0; 2] },
        dg: if JAC { [e[1] + jump[0] * jump[2], e[2] + jump[1] * jump[2]] } else { [0.0; 2] },
    }
}

/// The sums of [`moments`]: `∫ g`, `∫ s g`, the elastic `e_k` (with `JAC`).
struct Acc<D, const JAC: bool> {
    f: D,
    g: D,
    e: [f64; 3],
    b: D,
}

impl<D: Scalar, const JAC: bool> Acc<D, JAC> {
    /// An elastic piece `[p, q]` with `J(p) = jp`, `J(q) = jq`, `g = σ J`.
    #[inline(always)]
    fn elastic(&mut self, sg: f64, p: D, q: D, jp: D, jq: D) {
        let (b, d) = (self.b, q - p);
        let js = jp + jq;
        self.f += (d * js * 0.5 - b * d * d * d * (1.0 / 6.0)) * sg;
        let jm = js * 0.5 - b * d * d * 0.25;
        self.g += (p * jp + (p + q) * jm * 2.0 + q * jq) * d * (sg / 6.0);
        if JAC {
            let (p, q, d) = (p.re(), q.re(), d.re());
            let (p2, q2) = (p * p, q * q);
            self.e[0] += sg * d * (p + q) * 0.5;
            self.e[1] += sg * d * (p2 + p * q + q2) * (1.0 / 3.0);
            self.e[2] += sg * d * (p + q) * (p2 + q2) * 0.25;
        }
    }

    /// A plastic piece `[p, q]`, `g = σ`.
    #[inline(always)]
    fn plastic(&mut self, sg: f64, p: D, q: D) {
        let d = q - p;
        self.f += d * sg;
        self.g += d * (p + q) * (0.5 * sg);
    }
}

/// The first root of `J = a s + b s² = 1` (`a > 0` or `b > 0`; it exists):
/// `2/(a + √(a² + 4b))`, without cancellation.
#[inline(always)]
fn root_plus_one<D: Scalar>(a: D, b: D) -> D {
    let mut d = a * a + b * 4.0;
    if d.re() < 0.0 {
        d = D::zero(); // a tangency rounded below 0
    }
    (a + d.sqrt()).recip() * 2.0
}

/// [`one_direction`] at no sliding (`V ≡ 0`: straight driving, or rest):
/// the value is 0; a dual number's derivative along its seed direction
/// `(dv, dr)`, and with `JAC` the gradient's columns, are the law's response
/// to that direction. Near `V ≡ 0` the whole contact is elastic and the
/// integrals are positively homogeneous of degree 1 in `(v, r)` (and odd),
/// so the derivative is the integral at `t (dv, dr)` divided by `t`, for any
/// `t` small enough to keep `|J| < 1` (a power of 2: exact). The real parts'
/// signs, which are all 0 here, would drop it.
#[cold]
fn no_sliding<D: Scalar, const JAC: bool>(p: &Patch, inv: f64, dv: f64, dr: f64, front: bool) -> (D, D, TrackGrad) {
    let xm = p.x0.abs().max(p.x1.abs());
    let resp = |dv: f64, dr: f64| -> (f64, f64) {
        if dv == 0.0 && dr == 0.0 {
            return (0.0, 0.0);
        }
        // |J| <= |inv| (|dv| + |dr| x_m) len along the patch (x_m = max |x|); twice that in dr.
        let bound = inv.abs() * (dv.abs() * p.len + dr.abs() * 2.0 * xm * p.len);
        // The largest power of 2 (exact scaling) that keeps |J| <= 0.25.
        let t = if bound > 0.25 { 2f64.powi((0.25 / bound).log2().floor() as i32) } else { 1.0 };
        let (f, m, _) = one_direction::<f64, false>(p, inv, dv * t, dr * t, front);
        (f / t, m / t)
    };
    let (f, m) = resp(dv, dr);
    let grad = if JAC && p.x0 == -p.x1 {
        // A centred patch (the track, l = x1): the responses to the axes in
        // closed form (all elastic): along v, J = t inv s, so ∫ g = 2 l² inv,
        // ∫ x g = ∓(2/3) l³ inv (front −); along r, J = t inv (l s − s²/2) is
        // symmetric about the centre, where the sliding velocity changes sign:
        // ∫ g = 0, ∫ x g = l⁴ inv / 4.
        let l = p.x1;
        let l2 = l * l;
        let m_v = (2.0 / 3.0) * l2 * l * inv;
        TrackGrad { f_v: 2.0 * l2 * inv, f_r: 0.0, m_v: if front { -m_v } else { m_v }, m_r: 0.25 * l2 * l2 * inv }
    } else if JAC {
        // Another patch (a wheel's off the centre): the responses to the axes, evaluated.
        let ((f_v, m_v), (f_r, m_r)) = (resp(1.0, 0.0), resp(0.0, 1.0));
        TrackGrad { f_v, f_r, m_v, m_r }
    } else {
        TrackGrad::default()
    };
    (D::from_parts(0.0, f), D::from_parts(0.0, m), grad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scalar::{sign, Dual64};
    use crate::model::{LateralLaw, Options, Params};

    fn wheels(k_y: f64, n: i32, a_w: f64) -> Consts {
        Consts::new(
            &Params { k_y, n_wheels: n, a_w, ..Params::default() },
            &Options { lateral_law: LateralLaw::ShearDisplacement, contact: crate::model::Contact::Wheels, ..Options::default() },
        )
    }

    /// Cases (v, r, rho): patches with and without the sliding zero, elastic
    /// and plastic, blended (stopped wheels), pure yaw, pure sideslip.
    const CASES: [(f64, f64, f64); 11] = [
        (0.0, 0.3, 0.1),
        (0.01, 0.3, 0.1),
        (-0.02, 0.1, -0.1),
        (0.001, -0.05, 0.5),
        (0.05, 0.0, 0.1),
        (0.0, 0.0, 0.1),
        (0.003, 0.02, 0.004),
        (-0.01, 1.0, 0.0),
        (1e-5, 1e-4, 0.1),
        (0.02, -0.14, 0.3), // sliding zero at x = 0.143, inside the front wheels' patch
        (-0.004, 0.7, -0.006),
    ];

    #[test]
    fn wheel_patches_match_a_fine_midpoint_sum() {
        for (n, a_w) in [(1, 0.05), (2, 0.05), (2, 0.3), (3, 0.02), (4, 0.1), (8, 0.01)] {
            let c = wheels(0.006, n, a_w);
            assert_eq!(c.patches().len(), n as usize);
            for (v, r, rho) in CASES {
                let (f, m) = side(&c, v, r, rho);
                let (fb, mb) = brute(&c, v, r, rho);
                let scale = c.q_y * a_w * n as f64;
                assert!(
                    (f - fb).abs() < 1e-8 * scale && (m - mb).abs() < 1e-8 * scale * c.l,
                    "n {n} a_w {a_w} v={v} r={r} rho={rho}: exact ({f}, {m}) vs midpoint ({fb}, {mb})"
                );
            }
        }
    }

    #[test]
    fn wheel_positions_loads_and_capacity() {
        let l = Params::default().l;
        let c = wheels(0.006, 2, 0.05);
        assert_eq!(c.patches()[0], Patch { x0: l - 0.025, x1: l + 0.025, len: 0.05 });
        assert_eq!(c.patches()[1], Patch { x0: -l - 0.025, x1: -l + 0.025, len: 0.05 });
        let c = wheels(0.006, 3, 0.05);
        assert_eq!(c.patches().iter().map(|p| p.x0 + 0.025).collect::<Vec<_>>(), [l, 0.0, -l]);
        let c = wheels(0.006, 1, 0.05);
        assert_eq!(c.patches(), [Patch { x0: -0.025, x1: 0.025, len: 0.05 }]);
        // N_w = m g/(2n) on a patch of length a_w: q_y = mu_y N_w / a_w; both sides'
        // capacity mu_y m g.
        let p = Params::default();
        for n in 1..=8 {
            let c = wheels(0.006, n, 0.04);
            let cap = 2.0 * n as f64 * c.q_y * 0.04;
            assert!((cap - p.mu_y * p.m * p.g).abs() < 1e-14 * cap, "n {n}: {cap}");
            // Symmetric fore and aft, bitwise.
            let ps = c.patches();
            for i in 0..ps.len() {
                assert_eq!(ps[i].x0, -ps[ps.len() - 1 - i].x1);
            }
        }
    }

    #[test]
    fn wheel_patches_tend_to_the_coulomb_patch_distribution() {
        // K_y -> 0: q = -mu_y N_w/a_w sign(v + r x) on every patch (eq (30) in the limit).
        for (n, a_w) in [(2, 0.05), (3, 0.2), (1, 0.1)] {
            let c = wheels(1e-10, n, a_w);
            for (v, r) in [(0.05f64, 0.0f64), (0.0, 0.5), (0.02, -0.14), (-0.01, 0.3), (0.004, 0.7)] {
                let (mut fc, mut mc) = (0.0, 0.0);
                for p in c.patches() {
                    // ∫ sign(v + r x) dx and ∫ x sign(v + r x) dx over [x0, x1], split at -v/r.
                    let xs = if r != 0.0 { (-v / r).clamp(p.x0, p.x1) } else { p.x1 };
                    let s_lo = sign(v + r * 0.5 * (p.x0 + xs));
                    let s_hi = sign(v + r * 0.5 * (xs + p.x1));
                    fc += s_lo * (xs - p.x0) + s_hi * (p.x1 - xs);
                    mc += s_lo * (xs * xs - p.x0 * p.x0) / 2.0 + s_hi * (p.x1 * p.x1 - xs * xs) / 2.0;
                }
                let (fc, mc) = (-c.q_y * fc, -c.q_y * mc);
                let (f, m) = side(&c, v, r, 0.2);
                let cap = c.q_y * a_w * n as f64;
                assert!((f - fc).abs() < 1e-6 * cap && (m - mc).abs() < 1e-6 * cap * c.l, "n {n} ({v}, {r}): ({f}, {m}) vs Coulomb ({fc}, {mc})");
            }
        }
    }

    #[test]
    fn one_wheel_spanning_the_track_is_the_track_at_half_the_load() {
        // n = 1, a_w = 2l: the track's patch, with the physical load m g/2 per side
        // instead of eq (10)'s m g per track.
        let t = consts(0.006);
        let w = wheels(0.006, 1, 2.0 * Params::default().l);
        assert_eq!(w.patches(), t.patches());
        for (v, r, rho) in CASES {
            let (ft, mt) = side(&t, v, r, rho);
            let (fw, mw) = side(&w, v, r, rho);
            assert!((fw - 0.5 * ft).abs() <= 1e-15 * ft.abs() && (mw - 0.5 * mt).abs() <= 1e-15 * mt.abs(), "({v}, {r}, {rho})");
        }
    }

    #[test]
    fn wheels_odd_bitwise_and_exact_derivatives() {
        for (n, a_w) in [(2, 0.05), (3, 0.3), (1, 0.08)] {
            let c = wheels(0.006, n, a_w);
            for (v, r, rho) in CASES {
                let (f, m) = side(&c, v, r, rho);
                let (g, h) = side(&c, -v, -r, rho);
                if v != 0.0 || r != 0.0 {
                    assert_eq!((f.to_bits(), m.to_bits()), ((-g).to_bits(), (-h).to_bits()));
                }
                // Analytic gradient (the solver's) against dual numbers, and the values.
                let (fj, mj, gr) = side_jac(&c, v, r, rho);
                assert_eq!((fj, mj), (f, m));
                let (dfv, dmv) = side(&c, Dual64::new(v, 1.0), Dual64::from(r), Dual64::from(rho));
                let (dfr, dmr) = side(&c, Dual64::from(v), Dual64::new(r, 1.0), Dual64::from(rho));
                let row = gr.f_v.abs().max(gr.f_r.abs()).max(gr.m_v.abs()).max(gr.m_r.abs()).max(1e-300);
                for (an, du) in [(gr.f_v, dfv.eps), (gr.f_r, dfr.eps), (gr.m_v, dmv.eps), (gr.m_r, dmr.eps)] {
                    assert!((an - du).abs() <= 1e-10 * row, "n {n} ({v}, {r}, {rho}): analytic {an} dual {du}");
                }
            }
            // At no sliding: the dual number's derivative along any direction is the
            // central difference (homogeneous of degree 1), the analytic columns the axes'.
            for rho in [0.4, -0.25, 0.003] {
                for (dv, dr) in [(1.0, 0.0), (0.0, 1.0), (0.3, -2.0)] {
                    let (f, m) = side(&c, Dual64::new(0.0, dv), Dual64::new(0.0, dr), Dual64::from(rho));
                    let hh = 1e-7;
                    let (fp, mp) = side(&c, hh * dv, hh * dr, rho);
                    let (fm, mm) = side(&c, -hh * dv, -hh * dr, rho);
                    let (cf, cm) = ((fp - fm) / (2.0 * hh), (mp - mm) / (2.0 * hh));
                    let scale = cf.abs().max(cm.abs());
                    assert!(scale > 0.0 && (f.eps - cf).abs() <= 1e-6 * scale && (m.eps - cm).abs() <= 1e-6 * scale, "n {n} rho {rho} ({dv}, {dr}): ({}, {}) vs ({cf}, {cm})", f.eps, m.eps);
                }
                let (_, _, g) = side_jac(&c, 0.0, 0.0, rho);
                let (fv, mv) = side(&c, Dual64::new(0.0, 1.0), Dual64::from(0.0), Dual64::from(rho));
                let (fr, mr) = side(&c, Dual64::from(0.0), Dual64::new(0.0, 1.0), Dual64::from(rho));
                let sc = g.f_v.abs().max(g.m_r.abs());
                for (a, b) in [(g.f_v, fv.eps), (g.m_v, mv.eps), (g.f_r, fr.eps), (g.m_r, mr.eps)] {
                    assert!((a - b).abs() <= 1e-12 * sc, "n {n} rho {rho}: {a} vs {b}");
                }
            }
        }
    }

    fn consts(k_y: f64) -> Consts {
        Consts::new(
            &Params {
                k_y,
                ..Params::default()
            },
            &Options {
                lateral_law: LateralLaw::ShearDisplacement,
                ..Options::default()
            },
        )
    }

    /// Midpoint rule on a fine grid of the stress of eq (19) over each patch
    /// of a side (independent of the piecewise integration).
    fn brute(c: &Consts, v: f64, r: f64, rho: f64) -> (f64, f64) {
        // Split only at the sliding zero -v/r (where the stress jumps); the
        // kinks at |J| = 1 and J = 0 cost the midpoint rule O(dx²) only.
        let n = 100_000;
        let xs = if r != 0.0 { -v / r } else { f64::INFINITY };
        let one = |front: bool, rh: f64| {
            let (mut f, mut m) = (0.0, 0.0);
            for p in c.patches() {
                let (x0, x1) = (p.x0, p.x1);
                let mut edges = vec![x0];
                if xs > x0 && xs < x1 {
                    edges.push(xs);
                }
                edges.push(x1);
                for e in edges.windows(2) {
                    let dx = (e[1] - e[0]) / n as f64;
                    for k in 0..n {
                        let x = e[0] + (k as f64 + 0.5) * dx;
                        let vel = v + r * (0.5 * (e[0] + e[1]));
                        // displacement since the patch's entry edge (eq (18))
                        let j = if front {
                            (v * (x1 - x) + r * (x1 * x1 - x * x) / 2.0) / rh
                        } else {
                            (v * (x - x0) + r * (x * x - x0 * x0) / 2.0) / rh
                        };
                        let q = -c.q_y * sign(vel) * (j.abs() / c.k_y).min(1.0);
                        f += q * dx;
                        m += q * x * dx;
                    }
                }
            }
            (f, m)
        };
        if rho.abs() >= c.v_eps {
            one(rho > 0.0, rho.abs())
        } else {
            let wf = (rho + c.v_eps) / (2.0 * c.v_eps);
            let (a, b) = one(true, c.v_eps);
            let (cc, d) = one(false, c.v_eps);
            (wf * a + (1.0 - wf) * cc, wf * b + (1.0 - wf) * d)
        }
    }

    #[test]
    fn exact_integration_matches_a_fine_midpoint_sum() {
        let c = consts(0.006);
        let cases = [
            (0.0, 0.3, 0.1),
            (0.01, 0.3, 0.1),
            (-0.02, 0.1, -0.1),
            (0.001, -0.05, 0.5),
            (0.05, 0.0, 0.1),
            (0.0, 0.0, 0.1),
            (0.003, 0.02, 0.004), // blended, stopped-ish track
            (-0.01, 1.0, 0.0),
            (1e-5, 1e-4, 0.1), // fully elastic
        ];
        for (v, r, rho) in cases {
            let (f, m) = side(&c, v, r, rho);
            let (fb, mb) = brute(&c, v, r, rho);
            let scale = c.f_y * 2.0 * c.l;
            assert!(
                (f - fb).abs() < 1e-8 * scale && (m - mb).abs() < 1e-8 * scale * c.l,
                "v={v} r={r} rho={rho}: exact ({f}, {m}) vs midpoint ({fb}, {mb})"
            );
        }
    }

    #[test]
    fn vanishes_without_sliding_and_tends_to_the_paper_capacities() {
        let c = consts(0.006);
        assert_eq!(side(&c, 0.0, 0.0, 0.1), (0.0, 0.0));
        assert_eq!(side(&c, 0.0, 0.0, 0.0), (0.0, 0.0));
        // K_y -> 0: Coulomb, F_cap = 4 f_y l for both tracks, M_r = 2 f_y l²
        // in a pivot (d_s = 0).
        let c = consts(1e-9);
        let (f, _) = side(&c, 0.05, 0.0, 0.1);
        assert!((2.0 * f + 4.0 * c.f_y * c.l).abs() < 1e-6 * c.f_cap, "{f}");
        let (f, m): (f64, f64) = side(&c, 0.0, 0.5, 0.1);
        assert!(f.abs() < 1e-9, "{f}");
        assert!((2.0 * m + 2.0 * c.f_y * c.l * c.l).abs() < 1e-6 * c.f_y * c.l * c.l);
    }

    #[test]
    fn odd_bitwise_and_continuous_through_a_stopped_track() {
        let c = consts(0.006);
        for (v, r, rho) in [
            (0.01f64, 0.3f64, 0.1f64),
            (0.003, -0.2, -0.004),
            (0.0, 0.4, 0.3),
        ] {
            let (f, m) = side(&c, v, r, rho);
            let (g, n) = side(&c, -v, -r, rho);
            assert_eq!((f.to_bits(), m.to_bits()), ((-g).to_bits(), (-n).to_bits()));
        }
        let e = c.v_eps;
        for (v, r) in [(0.01, 0.3), (-0.002, 0.05)] {
            for rho in [e, -e] {
                let a = side(&c, v, r, rho * (1.0 - 1e-12));
                let b = side(&c, v, r, rho * (1.0 + 1e-12));
                assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn derivative_at_no_sliding_is_the_response_to_the_seed_direction() {
        // Straight driving (v = r = 0): the force is 0 and odd, homogeneous
        // of degree 1, so its central difference along any direction is
        // exact once the step keeps the contact elastic; the dual number must
        // give it (the real parts' signs are all 0 there).
        let c = consts(0.006);
        for rho in [0.4, -0.25, 0.3 * c.v_eps, -0.7 * c.v_eps] {
            for (dv, dr) in [(1.0, 0.0), (0.0, 1.0), (0.3, -2.0), (-1.5, 0.7)] {
                let (f, m) = side(&c, Dual64::new(0.0, dv), Dual64::new(0.0, dr), Dual64::from(rho));
                let h = 1e-7;
                let (fp, mp) = side(&c, h * dv, h * dr, rho);
                let (fm, mm) = side(&c, -h * dv, -h * dr, rho);
                let (cf, cm) = ((fp - fm) / (2.0 * h), (mp - mm) / (2.0 * h));
                assert_eq!((f.re, m.re), (0.0, 0.0));
                let scale = cf.abs().max(cm.abs());
                assert!(scale > 1.0, "the direction ({dv}, {dr}) is felt: {cf}, {cm}");
                assert!((f.eps - cf).abs() <= 1e-6 * scale, "force {} vs {cf} at ({dv}, {dr}, {rho})", f.eps);
                assert!((m.eps - cm).abs() <= 1e-6 * scale, "moment {} vs {cm} at ({dv}, {dr}, {rho})", m.eps);
            }
        }
    }
}
