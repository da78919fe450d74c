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
//! Integration (exact): along the distance travelled `s ∈ [0, 2l]` since
//! entry, `V = V_e + κ s` is linear and `J = j/K_y = a s + b s²` quadratic.
//! `[0, 2l]` is split at the sliding zero `s_s = −V_e/κ`, at the zero of `J`
//! (`2 s_s`) and at `|J| = 1`; on each piece the integrand is `±1` or `±|J|`,
//! a polynomial of degree ≤ 2 (≤ 3 with the moment arm), which Simpson's
//! rule integrates exactly. The breakpoints are computed in the scalar type,
//! so dual numbers get the boundary terms of the moving breakpoints
//! (Leibniz rule) for free: the derivative is exact.
//!
//! Mirror symmetry is exact: `(v, r) → (−v, −r)` negates every intermediate
//! (the quadratic's coefficients are put in a canonical sign before the root
//! formula), so the force and moment are negated bitwise.

use super::rhs::{abs_g, cst, sign, Consts, Scalar};

/// Most breakpoints inside one contact: the sliding zero, the zero of `J`,
/// two roots each of `J = ±1`.
const MAX_BREAKS: usize = 6;

/// Lateral force and yaw moment (about the CG, positive counter-clockwise)
/// of one track with surface speed `rho = r ω` relative to the hull, lateral
/// velocity `v` and yaw rate `r` of the vehicle (eqs (20)–(22)).
#[inline]
pub fn track<D: Scalar>(c: &Consts, v: D, r: D, rho: D) -> (D, D) {
    let (sf, sm) = if rho.re().abs() >= c.v_eps {
        let inv = (abs_g(rho) * c.k_y).recip();
        one_direction(c.l, inv, v, r, rho.re() > 0.0)
    } else {
        // Eq (22): |r ω| < v_eps, traversal speed v_eps, both entries blended.
        let inv: D = cst(1.0 / (c.v_eps * c.k_y));
        let w_f = (rho + c.v_eps) * (0.5 / c.v_eps);
        let w_r = cst::<D>(1.0) - w_f;
        let (ff, mf) = one_direction(c.l, inv, v, r, true);
        let (fr, mr) = one_direction(c.l, inv, v, r, false);
        (ff * w_f + fr * w_r, mf * w_f + mr * w_r)
    };
    (sf * (-c.f_y), sm * (-c.f_y))
}

/// `∫ g ds` and `∫ x(s) g ds` over the contact, `g = sign(V) min(|J|, 1)`,
/// for entry at the front (`front`, `x = l − s`) or the rear (`x = s − l`);
/// `inv = 1/(ρ̂ K_y)`.
#[inline]
fn one_direction<D: Scalar>(l: f64, inv: D, v: D, r: D, front: bool) -> (D, D) {
    let rl = r * l;
    // V(s) = ve + kappa s (eq (18)'s integrand along the travelled distance).
    let (ve, kappa) = if front { (v + rl, -r) } else { (v - rl, r) };
    if ve.re() == 0.0 && kappa.re() == 0.0 && (ve.dir() != 0.0 || kappa.dir() != 0.0) {
        return no_sliding_derivative(l, inv.re(), v.dir(), r.dir(), front);
    }
    let a = ve * inv;
    let b = kappa * inv * 0.5;
    let len = 2.0 * l;
    let mut pts = [D::zero(); MAX_BREAKS];
    let mut n = 0;
    let mut push = |x: D| {
        if x.re() > 0.0 && x.re() < len && n < MAX_BREAKS {
            pts[n] = x;
            n += 1;
        }
    };
    if kappa.re() != 0.0 {
        let s_s = -ve / kappa;
        push(s_s);
        push(s_s * 2.0);
    }
    for level in [1.0, -1.0] {
        // b s² + a s − level = 0 in a canonical sign (mirror symmetry).
        let (mut qa, mut qb, mut qc) = (b, a, cst::<D>(-level));
        if qa.re() < 0.0 || (qa.re() == 0.0 && qb.re() < 0.0) {
            qa = -qa;
            qb = -qb;
            qc = -qc;
        }
        let disc = qb * qb - qa * qc * 4.0;
        if disc.re() <= 0.0 {
            continue; // no crossing, or a tangency (a piece of zero width)
        }
        let sq = disc.sqrt();
        let q = if qb.re() >= 0.0 {
            (qb + sq) * (-0.5)
        } else {
            (qb - sq) * (-0.5)
        };
        if q.re() != 0.0 {
            push(qc / q);
        }
        if qa.re() != 0.0 {
            push(q / qa);
        }
    }
    // Insertion sort on the real parts (at most 6 points).
    for i in 1..n {
        let mut j = i;
        while j > 0 && pts[j - 1].re() > pts[j].re() {
            pts.swap(j - 1, j);
            j -= 1;
        }
    }
    let x_of = |s: D| if front { -s + l } else { s - l };
    let j_of = |s: D| (a + b * s) * s;
    let mut f = D::zero();
    let mut m = D::zero();
    let mut lo = D::zero();
    for k in 0..=n {
        let hi = if k < n { pts[k] } else { cst(len) };
        let h = hi - lo;
        let mid = (lo + hi) * 0.5;
        let sv = sign((ve + kappa * mid).re());
        if sv != 0.0 {
            let jm = j_of(mid);
            if jm.re().abs() < 1.0 {
                // Elastic: |J| = sJ J is a quadratic on the piece (J keeps
                // its sign between breakpoints; sJ from the midpoint, also at
                // an end where J = 0); Simpson is exact for it and for x |J|
                // (a cubic).
                let sj = sign(jm.re());
                let (ja, jb, jm) = (j_of(lo) * sj, j_of(hi) * sj, jm * sj);
                let (xa, xb, xm) = (x_of(lo), x_of(hi), x_of(mid));
                let w = h * (sv / 6.0);
                f += (ja + jm * 4.0 + jb) * w;
                m += (xa * ja + xm * jm * 4.0 + xb * jb) * w;
            } else {
                // Fully developed: the stress is f_y.
                f += h * sv;
                m += (x_of(lo) + x_of(hi)) * (h * (0.5 * sv));
            }
        }
        lo = hi;
    }
    (f, m)
}

/// [`one_direction`] of a dual number at no sliding (`V ≡ 0`: straight
/// driving, or rest): the value is 0 and the derivative along the seed
/// direction `(dv, dr)` is the law's response to that direction. Near
/// `V ≡ 0` the whole contact is elastic and the integrals are positively
/// homogeneous of degree 1 in `(v, r)` (and odd), so the derivative is the
/// integral at `t (dv, dr)` divided by `t`, for any `t` small enough to keep
/// `|J| < 1` (a power of 2: exact). The real parts' signs, which are all 0
/// here, would drop it.
#[cold]
fn no_sliding_derivative<D: Scalar>(l: f64, inv: f64, dv: f64, dr: f64, front: bool) -> (D, D) {
    // |J| <= |inv| (|dv| + |dr| l) 2l + |inv| |dr| 2 l^2 along the contact.
    let bound = inv.abs() * (dv.abs() * 2.0 * l + dr.abs() * 4.0 * l * l);
    // The largest power of 2 (exact scaling) that keeps |J| <= 0.25.
    let t = if bound > 0.25 { 2f64.powi((0.25 / bound).log2().floor() as i32) } else { 1.0 };
    let (f, m) = one_direction::<f64>(l, inv, dv * t, dr * t, front);
    (D::from_parts(0.0, f / t), D::from_parts(0.0, m / t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::rhs::Dual64;
    use crate::model::{LateralLaw, Options, Params};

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

    /// Midpoint rule on a fine grid of the stress of eq (19) (independent of
    /// the piecewise integration).
    fn brute(c: &Consts, v: f64, r: f64, rho: f64) -> (f64, f64) {
        // Split only at the sliding zero -v/r (where the stress jumps); the
        // kinks at |J| = 1 and J = 0 cost the midpoint rule O(dx²) only.
        let n = 100_000;
        let xs = if r != 0.0 { -v / r } else { f64::INFINITY };
        let mut edges = vec![-c.l];
        if xs > -c.l && xs < c.l {
            edges.push(xs);
        }
        edges.push(c.l);
        let one = |front: bool, rh: f64| {
            let (mut f, mut m) = (0.0, 0.0);
            for e in edges.windows(2) {
                let dx = (e[1] - e[0]) / n as f64;
                for k in 0..n {
                    let x = e[0] + (k as f64 + 0.5) * dx;
                    let vel = v + r * (0.5 * (e[0] + e[1]));
                    // displacement since entry (eq (18))
                    let j = if front {
                        (v * (c.l - x) + r * (c.l * c.l - x * x) / 2.0) / rh
                    } else {
                        (v * (x + c.l) + r * (x * x - c.l * c.l) / 2.0) / rh
                    };
                    let q = -c.f_y * sign(vel) * (j.abs() / c.k_y).min(1.0);
                    f += q * dx;
                    m += q * x * dx;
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
            let (f, m) = track(&c, v, r, rho);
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
        assert_eq!(track(&c, 0.0, 0.0, 0.1), (0.0, 0.0));
        assert_eq!(track(&c, 0.0, 0.0, 0.0), (0.0, 0.0));
        // K_y -> 0: Coulomb, F_cap = 4 f_y l for both tracks, M_r = 2 f_y l²
        // in a pivot (d_s = 0).
        let c = consts(1e-9);
        let (f, _) = track(&c, 0.05, 0.0, 0.1);
        assert!((2.0 * f + 4.0 * c.f_y * c.l).abs() < 1e-6 * c.f_cap, "{f}");
        let (f, m): (f64, f64) = track(&c, 0.0, 0.5, 0.1);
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
            let (f, m) = track(&c, v, r, rho);
            let (g, n) = track(&c, -v, -r, rho);
            assert_eq!((f.to_bits(), m.to_bits()), ((-g).to_bits(), (-n).to_bits()));
        }
        let e = c.v_eps;
        for (v, r) in [(0.01, 0.3), (-0.002, 0.05)] {
            for rho in [e, -e] {
                let a = track(&c, v, r, rho * (1.0 - 1e-12));
                let b = track(&c, v, r, rho * (1.0 + 1e-12));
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
                let (f, m) = track(&c, Dual64::new(0.0, dv), Dual64::new(0.0, dr), Dual64::from(rho));
                let h = 1e-7;
                let (fp, mp) = track(&c, h * dv, h * dr, rho);
                let (fm, mm) = track(&c, -h * dv, -h * dr, rho);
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
