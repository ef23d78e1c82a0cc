//! Four values at a time through `wide::f64x4`: the arithmetic and the atan2 of batched
//! kinematics.
//!
//! wide's atan2 (Agner Fog's vector-class polynomial) is not correctly rounded, nor exactly
//! the platform libm's behind `f64::atan2`, so its results may differ from the scalar ones in
//! the last bits; the test bounds by how much.

use std::ops::{Add, Div, Mul, Neg, Sub};
use wide::f64x4;

/// Width of a batch.
pub(crate) const LANES: usize = 4;

/// Four f64 lanes.
pub(crate) type X4 = f64x4;

/// The arithmetic of one lane (f64) or four ([`X4`]), so that a formula written once serves
/// both; +, −, ×, ÷ and √ are correctly rounded in both, so they agree bit for bit.
pub(crate) trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// The larger of the two (neither is NaN where it is used).
    fn max(self, other: Self) -> Self;
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
}

impl Lane for X4 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        f64x4::splat(x)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64x4::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64x4::max(self, other)
    }
}

/// The four values f(0) … f(3).
#[inline(always)]
pub(crate) fn gather(f: impl FnMut(usize) -> f64) -> X4 {
    X4::new(std::array::from_fn(f))
}

/// atan2(yᵢ, xᵢ) of four points, in [−π, π].
#[inline(always)]
pub(crate) fn atan2(y: X4, x: X4) -> X4 {
    y.atan2(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Allowed distance from std's result [ulp]. Measured over 2²⁰ directions at each radius
    /// below: 2 ulp (4.4e-16 rad near ±π); twice that leaves room for builds with FMA, where
    /// wide fuses its multiply-adds and rounds differently.
    const MAX_ULPS: f64 = 4.0;

    /// Distance of `a` from `b` in units in the last place of `b`.
    fn ulps(a: f64, b: f64) -> f64 {
        let ulp = f64::from_bits(b.abs().to_bits() + 1) - b.abs();
        (a - b).abs() / ulp
    }

    /// Largest distance [ulp] of wide's results from std's over 2²⁰ evenly spaced x in
    /// [−lim, lim]; `f` gives four (wide, std) pairs.
    fn worst_ulps(lim: f64, f: impl Fn([f64; LANES]) -> [(f64, f64); LANES]) -> f64 {
        let n = 1 << 20;
        let mut worst = 0.0f64;
        for k in (0..n).step_by(LANES) {
            let x = std::array::from_fn(|l| -lim + 2.0 * lim * (k + l) as f64 / n as f64);
            for (v, v0) in f(x) {
                worst = worst.max(ulps(v, v0));
            }
        }
        worst
    }

    #[test]
    fn atan2_is_within_a_few_ulps_of_std_around_the_circle() {
        for r in [1.0, 0.37, 2.5] {
            let w = worst_ulps(PI, |a| {
                let (y, x) = (a.map(|v| r * v.sin()), a.map(|v| r * v.cos()));
                let w = atan2(X4::new(y), X4::new(x)).to_array();
                std::array::from_fn(|l| (w[l], y[l].atan2(x[l])))
            });
            assert!(w <= MAX_ULPS, "atan2 at radius {r}: {w} ulp");
        }
    }
}
