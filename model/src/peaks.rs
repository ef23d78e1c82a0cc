//! Bracketed 1-D maximisation of a smooth function of time: the refinement step of the
//! continuous peaks in [`crate::smoothness`].
//!
//! Two methods, chosen by what the model gives at a time t:
//! - [`maximise_by_slope`]: f and its analytic slope f′ (and f″ where it is analytic). The
//!   maximiser is the root of f′ in a bracket [a, b] with f′(a) > 0 ≥ f′(b), found by Newton
//!   (with f″) or secant steps, falling back to bisection whenever a step would leave the
//!   bracket. The root is located to `xtol` in t.
//! - [`maximise_by_value`]: f only. Brent's method (parabolic interpolation safeguarded by
//!   golden sections, Brent 1973, ch. 5), seeded with three known points. From values alone a
//!   maximiser is located only to about √ε·|t|, but the value there is within f″·δt²/2 of the
//!   maximum: a relative error of order (ω δt)², ~1e-14 for δt ~ 1e-8·T. So once a parabolic
//!   step is shorter than that resolution the search probes the point's two sides at it and
//!   stops if neither is higher, where Brent's method probes one side and goes on until its
//!   bracket shrinks.
//!
//! Both return the largest value they evaluated with its time, never less than the seeds': a
//! refined peak is never below the sampled one. Both are free of allocation.

/// A function value with its analytic time derivatives, where known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slope {
    /// f(t).
    pub f: f64,
    /// f′(t).
    pub df: f64,
    /// f″(t), if analytic.
    pub d2f: Option<f64>,
}

/// Most evaluations either method spends on one bracket (a guard; both converge in far fewer).
const MAX_EVALUATIONS: usize = 80;

/// A slope this small relative to the bracket's end slopes is rounding, not a direction: the
/// slope search stops there (the value is then within ~f′²/f″ of the maximum, far below ε·f).
pub const SLOPE_FLOOR: f64 = 1e-12;

/// A predicted rise of f this small relative to f is rounding: the slope search stops there.
pub const RISE_RESOLUTION: f64 = 1e-15;

/// The largest value of f on [a, b], where f′(a) > 0 ≥ f′(b) (`fa`, `fb` the values at the
/// ends): the root of f′ by safeguarded Newton/secant steps to `xtol` [s], or until |f′| is
/// rounding's ([`SLOPE_FLOOR`] × the larger end slope), or until the next step's predicted
/// rise of f is at most [`RISE_RESOLUTION`]·|f|. `at` evaluates f at a time; an error stops
/// the search and is passed on. Returns (time [s], value).
pub fn maximise_by_slope<E>(
    mut at: impl FnMut(f64) -> Result<Slope, E>,
    (mut a, fa): (f64, Slope),
    (mut b, fb): (f64, Slope),
    xtol: f64,
) -> Result<(f64, f64), E> {
    debug_assert!(a < b && fa.df > 0.0 && fb.df <= 0.0);
    let mut best = if fb.f > fa.f { (b, fb.f) } else { (a, fa.f) };
    let floor = SLOPE_FLOOR * fa.df.max(-fb.df);
    let (mut da, mut db) = (fa.df, fb.df);
    // f′ between the ends' slopes: where its chord crosses 0 (regula falsi)
    let chord = |a: f64, b: f64, da: f64, db: f64| a + (b - a) * da / (da - db);
    // start from the chord; keep the last point for secant steps
    let (mut prev_t, mut prev_df) = (a, fa.df);
    let mut t = chord(a, b, da, db);
    for _ in 0..MAX_EVALUATIONS {
        let s = at(t)?;
        if s.f > best.1 {
            best = (t, s.f);
        }
        // at rounding's level f′ has no sign to follow: a step on it would wander the bracket
        if s.df.abs() <= floor {
            break;
        }
        if s.df > 0.0 {
            (a, da) = (t, s.df);
        } else {
            (b, db) = (t, s.df);
        }
        let step = match s.d2f {
            Some(d2f) if d2f < 0.0 => -s.df / d2f,
            _ if s.df - prev_df != 0.0 => -s.df * (t - prev_t) / (s.df - prev_df),
            _ => f64::NAN,
        };
        let mut next = t + step;
        // the model's predicted rise f′·step/2 is below the value's resolution: f(t) is the
        // maximum to ~1e-15 of f, and the step's evaluation could change it only in rounding
        if next > a && next < b && (0.5 * s.df * step).abs() <= RISE_RESOLUTION * s.f.abs() {
            break;
        }
        if !(next > a && next < b) {
            // the bracket's chord, or its middle where the chord hugs an end
            next = chord(a, b, da, db);
            let margin = 0.01 * (b - a);
            if !(next > a + margin && next < b - margin) {
                next = 0.5 * (a + b);
            }
        }
        if (next - t).abs() < xtol || b - a < xtol {
            break;
        }
        (prev_t, prev_df) = (t, s.df);
        t = next;
    }
    Ok(best)
}

/// The largest value of f on [a, b] by Brent's method, seeded with the best known point `x`
/// and two others `w`, `v` in [a, b] (pairs of time [s] and value), none higher than `x` and
/// `a`, `b` no higher than it either. Stops when the maximiser is bracketed to
/// 2·(√ε·|x| + `xtol`). Returns (time [s], value) of the best point.
// `w == x`, `v == w`: Brent's tests of whether two of the points are one and the same
#[allow(clippy::float_cmp)]
pub fn maximise_by_value<E>(
    mut at: impl FnMut(f64) -> Result<f64, E>,
    (mut a, mut b): (f64, f64),
    (mut x, fx): (f64, f64),
    (mut w, fw): (f64, f64),
    (mut v, fv): (f64, f64),
    xtol: f64,
) -> Result<(f64, f64), E> {
    debug_assert!(a <= x && x <= b && fx >= fw && fx >= fv);
    // minimise g = −f, in Brent's notation
    let (mut gx, mut gw, mut gv) = (-fx, -fw, -fv);
    const GOLD: f64 = 0.381_966_011_250_105_1; // (3 − √5)/2
    let sqrt_eps = f64::EPSILON.sqrt();
    // the seeds make a parabola at once: allow it as the first step, and the second (as if
    // the two steps before had spanned the bracket)
    let (mut d, mut e) = (b - a, b - a);
    for _ in 0..MAX_EVALUATIONS {
        let m = 0.5 * (a + b);
        let tol = sqrt_eps * x.abs() + xtol;
        let tol2 = 2.0 * tol;
        if (x - m).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut parabolic = false;
        if e.abs() > tol {
            let r = (x - w) * (gx - gv);
            let q = (x - v) * (gx - gw);
            let mut p = (x - v) * q - (x - w) * r;
            let mut q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            let e_old = e;
            if p.abs() < (0.5 * q * e_old).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                if d.abs() < tol {
                    // the parabola's vertex is x itself, but a parabola through points a
                    // sample step apart may miss a skewed peak's maximum: probe x − tol, then
                    // x + tol. The bracket's ends are points no higher than x, so a side whose
                    // end is within tol needs no probe; with both, Brent's own stop holds, and
                    // f(x) is within f″·tol²/2 of the maximum (~1e-14 of f). Brent probes the
                    // side of d's sign only, and often goes on with golden sections
                    d = if x - tol > a { -tol } else { tol };
                } else if x + d - a < tol2 || b - (x + d) < tol2 {
                    d = if x < m { tol } else { -tol };
                }
                parabolic = true;
            }
        }
        if !parabolic {
            e = if x < m { b - x } else { a - x };
            d = GOLD * e;
        }
        let u = x + if d.abs() >= tol { d } else { tol.copysign(d) };
        let gu = -at(u)?;
        if gu <= gx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            (v, gv) = (w, gw);
            (w, gw) = (x, gx);
            (x, gx) = (u, gu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if gu <= gw || w == x {
                (v, gv) = (w, gw);
                (w, gw) = (u, gu);
            } else if gu <= gv || v == x || v == w {
                (v, gv) = (u, gu);
            }
        }
    }
    Ok((x, -gx))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn never(_: f64) -> Result<f64, ()> {
        unreachable!()
    }

    #[test]
    fn slope_search_finds_the_top_of_a_cosine_bump() {
        // f = cos(t − 0.3): maximum 1 at t = 0.3
        let mut calls = 0;
        let f = |t: f64| {
            calls += 1;
            Ok::<_, ()>(Slope {
                f: (t - 0.3).cos(),
                df: -(t - 0.3).sin(),
                d2f: Some(-(t - 0.3).cos()),
            })
        };
        let s = |t: f64| Slope {
            f: (t - 0.3).cos(),
            df: -(t - 0.3).sin(),
            d2f: None,
        };
        let (t, best) = maximise_by_slope(f, (0.0, s(0.0)), (1.0, s(1.0)), 1e-12).unwrap();
        assert!((best - 1.0).abs() < 1e-15, "{best}");
        assert!((t - 0.3).abs() < 1e-9, "{t}");
        assert!(calls <= 6, "{calls} evaluations");
    }

    #[test]
    fn slope_search_stopped_by_its_predicted_rise_has_the_maximum_to_rounding() {
        // a skewed peak (two harmonics, as the cycle's are), secant steps on f′ (no f″) from a
        // bracket of one sample step: the search may stop where the predicted rise is below
        // RISE_RESOLUTION, and must then still hold the maximum to rounding
        let f = |t: f64| 2.0 + (4.0 * t).cos() + 0.3 * (12.0 * t + 0.5).cos();
        let bump = |t: f64| Slope {
            f: f(t),
            df: -4.0 * (4.0 * t).sin() - 3.6 * (12.0 * t + 0.5).sin(),
            d2f: None,
        };
        let mut calls = 0;
        let at = |t: f64| {
            calls += 1;
            Ok::<_, ()>(bump(t))
        };
        let (a, b) = (-0.05, -0.025);
        let (_, best) = maximise_by_slope(at, (a, bump(a)), (b, bump(b)), 5e-12).unwrap();
        // the maximum over a fine grid of the bracket, within a point of the true one
        let dense = (0..=200_000)
            .map(|k| f(a + (b - a) * k as f64 / 200_000.0))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            best >= dense - 4.0 * f64::EPSILON * dense,
            "{best} vs {dense}"
        );
        assert!(calls <= 3, "{calls} evaluations");
    }

    #[test]
    fn slope_search_stops_at_a_maximum_on_the_bracket_end() {
        // the maximum at a sample, as the cycle's symmetric peaks are: f′(a) is rounding (the
        // search bisected towards it, one halving per evaluation, before the slope floor)
        let mut calls = 0;
        let bump = |t: f64| Slope {
            f: (t - 0.3).cos(),
            df: -(t - 0.3).sin() + 1e-17,
            d2f: None,
        };
        let f = |t: f64| {
            calls += 1;
            Ok::<_, ()>(bump(t))
        };
        let (t, best) =
            maximise_by_slope(f, (0.3, bump(0.3)), (0.325, bump(0.325)), 5e-10).unwrap();
        assert!(
            (best - 1.0).abs() < 1e-15 && (t - 0.3).abs() < 1e-9,
            "{t} {best}"
        );
        assert!(calls <= 2, "{calls} evaluations");
    }

    #[test]
    fn value_search_finds_the_top_of_a_cosine_bump() {
        let mut calls = 0;
        let f = |t: f64| {
            calls += 1;
            Ok::<_, ()>((t - 0.3).cos())
        };
        let c = |t: f64| (t, (t - 0.3).cos());
        let (t, best) = maximise_by_value(f, (0.0, 0.5), c(0.25), c(0.5), c(0.0), 1e-9).unwrap();
        assert!((best - 1.0).abs() < 1e-15, "{best}");
        // from values alone the maximiser is found to about √ε
        assert!((t - 0.3).abs() < 1e-6, "{t}");
        // the seeds' parabola, a second parabolic step (no golden section between), and the
        // probes of t ± tol once a step is shorter than the resolution (Brent's finish: 7)
        assert!(calls <= 6, "{calls} evaluations");
        // a seed already at the maximum of a tiny bracket needs nothing more
        let (t, best) = maximise_by_value(never, (0.3, 0.3), c(0.3), c(0.3), c(0.3), 1e-9).unwrap();
        assert!((best - 1.0).abs() < 1e-15 && (t - 0.3).abs() < 1e-15);
    }

    #[test]
    fn value_search_from_seeds_of_equal_sides_finds_a_skewed_peaks_maximum() {
        // seeds k − 1, k, k + 1 a sample step h apart with f(t − h) = f(t + h) on a skewed
        // peak: the seeds' parabola has its vertex at t, but the maximum is elsewhere
        let f = |t: f64| 2.0 + (4.0 * t).cos() + 0.3 * (12.0 * t + 0.5).cos();
        for h in [0.01, 0.025, 0.05] {
            // t with f(t + h) = f(t − h), by bisection on their difference
            let side = |t: f64| f(t + h) - f(t - h);
            let (mut lo, mut hi) = (-0.1, 0.05);
            assert!(side(lo) * side(hi) < 0.0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if (side(mid) > 0.0) == (side(lo) > 0.0) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let t = 0.5 * (lo + hi);
            let at = |t: f64| Ok::<_, ()>(f(t));
            let (_, best) = maximise_by_value(
                at,
                (t - h, t + h),
                (t, f(t)),
                (t + h, f(t + h)),
                (t - h, f(t - h)),
                1e-9,
            )
            .unwrap();
            let dense = (0..=200_000)
                .map(|k| f(t - h + 2.0 * h * k as f64 / 200_000.0))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(best >= dense - 1e-14 * dense, "h = {h}: {best} vs {dense}");
        }
    }
}
