//! Student's t distribution: two-sided p-values and quantiles, for the fits' tests and intervals.
//!
//! P(|T| > t) = I_{ν/(ν+t²)}(ν/2, 1/2), with I the regularised incomplete beta function
//! (continued fraction, Numerical Recipes §6.4) and ln Γ by Lanczos' approximation (g = 7, 9
//! terms, relative error below 1e-14).

use std::f64::consts::PI;

const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// ln Γ(x) for x > 0.
pub fn ln_gamma(x: f64) -> f64 {
    if x < 0.5 {
        (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x)
    } else {
        let x = x - 1.0;
        let mut a = LANCZOS[0];
        for (i, c) in LANCZOS.iter().enumerate().skip(1) {
            a += c / (x + i as f64);
        }
        let t = x + 7.5;
        0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
    }
}

/// The regularised incomplete beta function I_x(a, b), for a, b > 0 and x in [0, 1].
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// Continued fraction of the incomplete beta function (modified Lentz).
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    // one modified-Lentz step for the partial numerator aa: updates c and d, returns the factor
    let step = |aa: f64, c: &mut f64, d: &mut f64| {
        *d = 1.0 + aa * *d;
        if d.abs() < TINY {
            *d = TINY;
        }
        *c = 1.0 + aa / *c;
        if c.abs() < TINY {
            *c = TINY;
        }
        *d = 1.0 / *d;
        *d * *c
    };
    for m in 1..100_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        h *= step(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = step(
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
            &mut c,
            &mut d,
        );
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// Two-sided p-value P(|T| ≥ |t|) of Student's t with `dof` > 0 degrees of freedom.
pub fn two_sided_p(t: f64, dof: f64) -> f64 {
    // Beyond MAX_DOF, dof / (dof + t²) is so close to 1 that the incomplete beta function
    // loses its accuracy (the 97.5 % quantile was 2e-7 off at 1e9, 1.75 at 1e15, 0 at
    // infinity), while the t distribution there is its normal limit to 1.3e-7.
    let dof = dof.min(MAX_DOF);
    if t.is_nan() {
        return f64::NAN;
    }
    if t.is_infinite() {
        return 0.0;
    }
    incomplete_beta(0.5 * dof, 0.5, dof / (dof + t * t))
}

/// Degrees of freedom above which the t distribution is taken at this value: its 97.5 %
/// quantile is then within 1.3e-7 (relative) of the normal one, 1.959964.
pub const MAX_DOF: f64 = 1e7;

/// The t with P(|T| ≥ t) = `alpha` (e.g. alpha = 0.05 gives the 97.5 % quantile), `dof` > 0.
pub fn two_sided_quantile(alpha: f64, dof: f64) -> f64 {
    let mut hi = 1.0;
    while two_sided_p(hi, dof) > alpha {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if two_sided_p(mid, dof) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference values from SciPy 1.17 (numpy 2):
    // python3 -c "from scipy import stats; print([repr(stats.t.ppf(0.975, v)) for v in (1,3,4,10,30,1e6)]); print(repr(2*stats.t.sf(2.0, 4)), repr(2*stats.t.sf(0.5, 3)), repr(2*stats.t.sf(3.0, 100)))"
    #[test]
    fn quantiles_match_scipy() {
        let cases = [
            (1.0, 12.706_204_736_174_694),
            (3.0, 3.182_446_305_283_707_8),
            (4.0, 2.776_445_105_197_793_4),
            (10.0, 2.228_138_851_986_274),
            (30.0, 2.042_272_456_301_237_8),
            (1e6, 1.959_966_356_814_107),
        ];
        for (dof, want) in cases {
            let got = two_sided_quantile(0.05, dof);
            assert!(
                (got - want).abs() < 1e-9 * want,
                "dof {dof}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn huge_degrees_of_freedom_give_the_normal_quantile() {
        // 1.959963984540054 = scipy.stats.norm.ppf(0.975)
        for dof in [1e7, 1e9, 1e15, 1e300, f64::INFINITY] {
            let got = two_sided_quantile(0.05, dof);
            assert!((got - 1.959963984540054).abs() < 3e-7, "dof {dof}: {got}");
        }
    }

    #[test]
    fn p_values_match_scipy() {
        let cases = [
            (2.0, 4.0, 0.116_116_523_516_815_56),
            (0.5, 3.0, 0.651_447_964_848_151),
            (3.0, 100.0, 0.003_407_915_343_329_446_5),
        ];
        for (t, dof, want) in cases {
            let got = two_sided_p(t, dof);
            assert!(
                (got - want).abs() < 1e-10 * want.max(1e-3),
                "t {t}, dof {dof}: {got} vs {want}"
            );
        }
        assert!((two_sided_p(0.0, 5.0) - 1.0).abs() < 1e-15);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
    }
}
