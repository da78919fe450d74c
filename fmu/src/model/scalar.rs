//! The scalar the right-hand side is written in: `f64` for the model, the
//! forward-mode dual number [`Dual64`] for exact derivatives (see
//! [`super::rhs`]). Branches are chosen on the real part ([`DualNum::re`]),
//! so the dual part is the derivative of the active branch.

pub use num_dual::{Dual64, DualNum, DualStruct};

/// A real number the right-hand side can be evaluated in: `f64` or a
/// forward-mode dual number (`num_dual::Dual64`).
pub trait Scalar: DualNum<Primitive = f64> + Copy {
    /// The first-order part (the derivative along the seed direction); 0 for `f64`.
    fn dir(self) -> f64;
    /// A number with real part `re` and first-order part `dir` (`f64`: `re`).
    fn from_parts(re: f64, dir: f64) -> Self;
}
impl Scalar for f64 {
    #[inline(always)]
    fn dir(self) -> f64 {
        0.0
    }
    #[inline(always)]
    fn from_parts(re: f64, _dir: f64) -> Self {
        re
    }
}
impl Scalar for Dual64 {
    #[inline(always)]
    fn dir(self) -> f64 {
        self.eps
    }
    #[inline(always)]
    fn from_parts(re: f64, dir: f64) -> Self {
        Dual64::new(re, dir)
    }
}

/// A constant as a [`Scalar`].
#[inline(always)]
pub fn cst<D: Scalar>(x: f64) -> D {
    D::from(x)
}

/// `|x|` on the real part's sign, bitwise `f64::abs` for `f64` (−0 → +0).
#[inline(always)]
pub fn abs_g<D: Scalar>(x: D) -> D {
    if x.re().is_sign_negative() {
        -x
    } else {
        x
    }
}

/// `sign` with `sign(0) = 0` (Rust's `signum(0.0)` is 1).
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `tanh x` and its derivative `(1 − tanh² x) dx`. The value is the `libm`
/// crate's (pure Rust): the same bits on every platform, where `f64::tanh`
/// calls the platform's C library (glibc and mingw-w64 round differently,
/// docs/win64.md), and for `f64` and dual numbers alike.
#[inline(always)]
pub fn tanh_g<D: Scalar>(x: D) -> D {
    let t = libm::tanh(x.re());
    D::from_parts(t, (1.0 - t * t) * x.dir())
}
