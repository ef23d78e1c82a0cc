//! Regression of a joint's error on patient features, from the sufficient statistics.
//!
//! **Multivariate (Bayesian linear model).** error % = α + Σ_f β_f x_f + ε, ε ~ N(0, σ²), with
//! the independent Gaussian priors of [`crate::prior`] on (α, β). With the design X = [1, x] the
//! posterior is Gaussian with precision A = XᵀX/σ² + Λ₀ and mean θ = A⁻¹(Xᵀy/σ² + Λ₀μ₀), and
//! covariance Σ = A⁻¹. A flat prior (Λ₀ = 0, `--prior none`) gives ordinary least squares.
//! We solve it in centred coordinates (the intercept taken at the feature means x̄, so XᵀX is
//! block diagonal diag(N, C)), Jacobi-scaled and by Cholesky (faer), then map back.
//!
//! **σ².** σ² is not known: it is estimated as the residual sum of squares of the posterior
//! mean divided by the effective residual degrees of freedom, σ² = RSS(θ) / max(N − p_eff, 1),
//! with p_eff = tr(Σ XᵀX)/σ² (the trace of the hat matrix: a feature informed only by its prior
//! counts for ≈ 0), floored at [`SIGMA_FLOOR_PCT`]; θ, Σ and σ² are iterated to a fixed point.
//!
//! **Prediction** for a new patient x̃ = [1, x]: mean x̃ᵀθ, predictive sd √(x̃ᵀΣx̃ + σ²), i.e.
//! the uncertainty of the coefficients plus the patient-to-patient scatter; the 95 % interval
//! is mean ± t₀.₉₇₅(N − p_eff) · sd.
//!
//! **Univariate fits** (the article's Figs 14–15): ordinary least squares of the error on one
//! feature, with R², the two-sided p-value of the slope (t test, N − 2 degrees of freedom) and
//! its 95 % confidence interval.
//!
//! **Diagnostics.** The condition number of the standardised design (features centred and
//! scaled to unit variance; the square root of the ratio of the extreme eigenvalues of their
//! correlation matrix), each feature's variance inflation factor (diagonal of the inverse
//! correlation matrix), features that do not vary, and the leave-one-out RMSE — exact
//! (e_i / (1 − h_ii)) when the rows were kept, otherwise the generalised cross-validation
//! approximation √(RSS/N) / (1 − p_eff/N), which is what LOO tends to for large N.

use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side};

use crate::error::{FitsError, Result};
use crate::features::{Feature, Joint};
use crate::prior::{intercept_prior, slope_prior, EffectSource, PriorKind, PriorTerm};
use crate::stats::{error_column, feature_column, Moments, DIM};
use crate::student_t::{two_sided_p, two_sided_quantile};

/// Lower bound of the residual sd σ [%]: the article states errors to 0.01, so a smaller
/// scatter is below the resolution of the data (and keeps the posterior proper on exact fits).
pub const SIGMA_FLOOR_PCT: f64 = 0.01;

/// Largest number of rows kept for the exact leave-one-out RMSE; above it, GCV is reported.
pub const LOO_EXACT_MAX_ROWS: usize = 100_000;

/// One univariate least-squares fit: error % = intercept + slope · feature.
#[derive(Debug, Clone, PartialEq)]
pub struct Univariate {
    /// The joint whose error is fitted.
    pub joint: Joint,
    /// The regressor.
    pub feature: Feature,
    /// Rows used.
    pub rows: u64,
    /// Slope [% per unit of the feature]; `None` when the feature does not vary.
    pub slope: Option<f64>,
    /// Intercept [%].
    pub intercept: Option<f64>,
    /// Coefficient of determination.
    pub r2: Option<f64>,
    /// Two-sided p-value of the slope (needs ≥ 3 rows).
    pub p_value: Option<f64>,
    /// 95 % confidence interval of the slope (needs ≥ 3 rows).
    pub ci95: Option<(f64, f64)>,
}

/// Least squares of `joint`'s error on one feature.
pub fn univariate(m: &Moments, joint: Joint, feature: Feature) -> Univariate {
    let (x, y) = (feature_column(feature), error_column(joint));
    let mut u = Univariate {
        joint,
        feature,
        rows: m.count,
        slope: None,
        intercept: None,
        r2: None,
        p_value: None,
        ci95: None,
    };
    if m.count < 2 || is_constant(m, x) {
        return u;
    }
    let (cxx, cxy, cyy) = (m.comoment[x][x], m.comoment[x][y], m.comoment[y][y]);
    let slope = cxy / cxx;
    u.slope = Some(slope);
    u.intercept = Some(m.mean[y] - slope * m.mean[x]);
    u.r2 = Some(if cyy > 0.0 {
        cxy * cxy / (cxx * cyy)
    } else {
        1.0
    });
    if m.count >= 3 {
        let dof = m.count as f64 - 2.0;
        let rss = (cyy - slope * cxy).max(0.0);
        let se = (rss / dof / cxx).sqrt();
        let t = slope / se;
        u.p_value = Some(if se > 0.0 { two_sided_p(t, dof) } else { 0.0 });
        let half = two_sided_quantile(0.05, dof) * se;
        u.ci95 = Some((slope - half, slope + half));
    }
    u
}

impl Univariate {
    /// The fitted line at `x` (None if the feature did not vary).
    pub fn predict(&self, x: f64) -> Option<f64> {
        Some(self.intercept? + self.slope? * x)
    }

    /// The 95 % confidence band of the fitted line (the mean error, not one patient's) at `x`,
    /// ŷ ± t·s·√(1/n + (x − x̄)²/Sxx), from the moments the fit was made of (needs ≥ 3 rows).
    pub fn mean_band95(&self, m: &Moments, x: f64) -> Option<(f64, f64)> {
        let y = self.predict(x)?;
        if m.count < 3 {
            return None;
        }
        let (xc, yc) = (feature_column(self.feature), error_column(self.joint));
        let (cxx, cxy, cyy) = (m.comoment[xc][xc], m.comoment[xc][yc], m.comoment[yc][yc]);
        let dof = m.count as f64 - 2.0;
        let s2 = (cyy - cxy * cxy / cxx).max(0.0) / dof;
        let dx = x - m.mean[xc];
        let half =
            two_sided_quantile(0.05, dof) * (s2 * (1.0 / m.count as f64 + dx * dx / cxx)).sqrt();
        Some((y - half, y + half))
    }
}

/// True when column `k` does not vary (sd ≤ 1e-9 of its magnitude).
fn is_constant(m: &Moments, k: usize) -> bool {
    m.variance(k).sqrt() <= 1e-9 * m.mean[k].abs().max(1.0)
}

/// Collinearity and out-of-sample diagnostics of one multivariate fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Condition number of the standardised design of the varying features (`None` if fewer
    /// than one feature varies; infinite if they are exactly collinear).
    pub condition_number: Option<f64>,
    /// Variance inflation factor of each feature (`None` for a feature that does not vary).
    pub vif: Vec<Option<f64>>,
    /// Features that do not vary in the data (their slopes come from the prior alone).
    pub constant_features: Vec<Feature>,
    /// In-sample RMSE of the posterior mean [%].
    pub rmse_pct: f64,
    /// Leave-one-out RMSE [%] (`None` when a row has leverage 1).
    pub loo_rmse_pct: Option<f64>,
    /// `exact` or `gcv` (see the module doc).
    pub loo_method: &'static str,
}

/// The posterior of one joint's multivariate model.
#[derive(Debug, Clone, PartialEq)]
pub struct Posterior {
    /// The joint.
    pub joint: Joint,
    /// Features, in coefficient order after the intercept.
    pub features: Vec<Feature>,
    /// Posterior mean [intercept %, slopes % per unit].
    pub coefficients: Vec<f64>,
    /// Posterior covariance of the coefficients, same order.
    pub covariance: Vec<Vec<f64>>,
    /// Feature means x̄ of the data (the centring point).
    pub centre: Vec<f64>,
    /// Posterior mean with the intercept taken at x̄: [α + x̄ᵀβ, β…].
    pub centred_coefficients: Vec<f64>,
    /// Posterior covariance in the centred coordinates.
    pub centred_covariance: Vec<Vec<f64>>,
    /// Residual sd σ [%] (see the module doc for how it is estimated).
    pub sigma_pct: f64,
    /// Residual degrees of freedom max(N − p_eff, 1).
    pub dof: f64,
    /// Effective number of parameters the data determine.
    pub p_eff: f64,
    /// Rows used.
    pub rows: u64,
    /// Prior of each coefficient, same order.
    pub prior: Vec<PriorTerm>,
    /// Diagnostics.
    pub diagnostics: Diagnostics,
}

impl Posterior {
    /// Whether the slope of `f` comes from the data or from its prior (see
    /// [`EffectSource::of`]); [`EffectSource::Absent`] if `f` is not in the model.
    pub fn effect_source(&self, f: Feature) -> EffectSource {
        match self.features.iter().position(|&g| g == f) {
            None => EffectSource::Absent,
            Some(i) => EffectSource::of(self.prior[i + 1].sd, self.covariance[i + 1][i + 1]),
        }
    }
}

fn mat(rows: &[Vec<f64>]) -> Mat<f64> {
    Mat::from_fn(rows.len(), rows.len(), |i, j| rows[i][j])
}

/// Inverse of a symmetric positive definite matrix by Jacobi-scaled Cholesky; `None` if the
/// scaled matrix is numerically singular (reciprocal condition below 1e-14).
fn spd_inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let k = a.len();
    if a.iter()
        .enumerate()
        .any(|(i, r)| !r[i].is_finite() || r[i] <= 0.0)
    {
        return None;
    }
    let s: Vec<f64> = (0..k).map(|i| 1.0 / a[i][i].sqrt()).collect();
    let scaled = Mat::from_fn(k, k, |i, j| a[i][j] * s[i] * s[j]);
    let eig = scaled.self_adjoint_eigenvalues(Side::Lower).ok()?;
    let (lo, hi) = (eig[0], eig[k - 1]);
    if lo.is_nan() || lo <= 1e-14 * hi {
        return None;
    }
    let inv = scaled.llt(Side::Lower).ok()?.inverse();
    Some(
        (0..k)
            .map(|i| (0..k).map(|j| inv[(i, j)] * s[i] * s[j]).collect())
            .collect(),
    )
}

/// Fits `joint`'s multivariate model on `features` with the `prior` profile. `rows`, when
/// given, are all the rows the statistics came from (for the exact leave-one-out RMSE).
///
/// The steps: the data's centred statistics ([`CentredData`]), the prior moved to centred
/// coordinates ([`CentredPrior`]), the identifiability checks of a flat prior, the fixed point
/// of θ, Σ and σ² ([`solve`]), the map back to raw coordinates, the diagnostics.
pub fn fit_joint(
    m: &Moments,
    joint: Joint,
    features: &[Feature],
    prior: PriorKind,
    rows: Option<&[[f64; DIM]]>,
) -> Result<Posterior> {
    if m.count == 0 {
        return Err(not_identifiable(joint, "no rows to fit".to_string()));
    }
    let data = CentredData::new(m, joint, features);
    let prior_c = CentredPrior::new(prior, joint, features, &data.centre);
    if prior == PriorKind::None {
        check_flat_prior_identifiable(m, joint, features, &data)?;
    }
    let s = solve(&data, &prior_c, joint, features)?;
    check_scatter_estimable(m.count, joint, s.p_eff, features.len() + 1)?;
    let (coefficients, covariance) = to_raw(&data.centre, &s.theta_c, &s.cov_c);
    let diagnostics = diagnose(
        m,
        features,
        &data.cols,
        &data.constant,
        Residuals {
            theta_c: &s.theta_c,
            cov_c: &s.cov_c,
            centre: &data.centre,
            sigma2: s.sigma2,
            rss: s.rss,
            p_eff: s.p_eff,
            yc: data.yc,
        },
        rows,
    );
    Ok(Posterior {
        joint,
        features: features.to_vec(),
        coefficients,
        covariance,
        centre: data.centre,
        centred_coefficients: s.theta_c,
        centred_covariance: s.cov_c,
        sigma_pct: s.sigma2.sqrt(),
        dof: s.dof,
        p_eff: s.p_eff,
        rows: m.count,
        prior: prior_c.terms,
        diagnostics,
    })
}

fn not_identifiable(joint: Joint, reason: String) -> FitsError {
    FitsError::NotIdentifiable {
        joint: joint.as_str(),
        reason,
    }
}

/// The data part of the model in centred coordinates: XᵀX = diag(N, C), Xᵀy = (N ȳ, c_xy).
struct CentredData {
    /// N.
    n: f64,
    /// Columns of z of the features, in coefficient order.
    cols: Vec<usize>,
    /// Column of z of the joint's error.
    yc: usize,
    /// Feature means x̄ (the centring point).
    centre: Vec<f64>,
    /// ȳ.
    y_mean: f64,
    /// Σ (y − ȳ)².
    cyy: f64,
    /// The features' co-moments C.
    cxx: Vec<Vec<f64>>,
    /// The features' co-moments with y.
    cxy: Vec<f64>,
    /// Features that do not vary.
    constant: Vec<Feature>,
}

impl CentredData {
    fn new(m: &Moments, joint: Joint, features: &[Feature]) -> CentredData {
        let cols: Vec<usize> = features.iter().map(|&f| feature_column(f)).collect();
        let yc = error_column(joint);
        CentredData {
            n: m.count as f64,
            centre: cols.iter().map(|&c| m.mean[c]).collect(),
            y_mean: m.mean[yc],
            cyy: m.comoment[yc][yc],
            cxx: cols
                .iter()
                .map(|&a| cols.iter().map(|&b| m.comoment[a][b]).collect())
                .collect(),
            cxy: cols.iter().map(|&a| m.comoment[a][yc]).collect(),
            constant: features
                .iter()
                .zip(&cols)
                .filter(|(_, &c)| is_constant(m, c))
                .map(|(&f, _)| f)
                .collect(),
            cols,
            yc,
        }
    }

    /// Number of coefficients k = features + 1.
    fn k(&self) -> usize {
        self.cols.len() + 1
    }

    /// Entry (a, b) of XᵀX in centred coordinates.
    fn xtx(&self, a: usize, b: usize) -> f64 {
        match (a, b) {
            (0, 0) => self.n,
            (0, _) | (_, 0) => 0.0,
            _ => self.cxx[a - 1][b - 1],
        }
    }

    /// Entry a of Xᵀy in centred coordinates.
    fn xty(&self, a: usize) -> f64 {
        if a == 0 {
            self.n * self.y_mean
        } else {
            self.cxy[a - 1]
        }
    }

    /// Residual sum of squares of centred coefficients θ' (at least 0).
    fn rss(&self, theta: &[f64]) -> f64 {
        let p = self.cols.len();
        let b = &theta[1..];
        let mut rss = self.n * (self.y_mean - theta[0]).powi(2) + self.cyy;
        for i in 0..p {
            rss -= 2.0 * b[i] * self.cxy[i];
            for j in 0..p {
                rss += b[i] * self.cxx[i][j] * b[j];
            }
        }
        rss.max(0.0)
    }
}

/// Entry (r, c) of T⁻¹ = [[1, −x̄ᵀ], [0, I]], the map from centred to raw coordinates.
fn tinv(centre: &[f64], r: usize, c: usize) -> f64 {
    if r == c {
        1.0
    } else if r == 0 {
        -centre[c - 1]
    } else {
        0.0
    }
}

/// The prior in centred coordinates: precision T⁻ᵀΛ₀T⁻¹ and right-hand side T⁻ᵀΛ₀μ₀.
struct CentredPrior {
    /// The prior of each raw coefficient (intercept, then the features).
    terms: Vec<PriorTerm>,
    /// Precision matrix.
    precision: Vec<Vec<f64>>,
    /// Λ₀μ₀ in centred coordinates.
    rhs: Vec<f64>,
}

impl CentredPrior {
    fn new(prior: PriorKind, joint: Joint, features: &[Feature], centre: &[f64]) -> CentredPrior {
        let k = features.len() + 1;
        let mut terms = vec![intercept_prior(prior, joint)];
        terms.extend(features.iter().map(|&f| slope_prior(prior, joint, f)));
        let lambda: Vec<f64> = terms.iter().map(PriorTerm::precision).collect();
        let t = |r: usize, c: usize| tinv(centre, r, c);
        let precision = (0..k)
            .map(|a| {
                (0..k)
                    .map(|b| (0..k).map(|c| t(c, a) * lambda[c] * t(c, b)).sum())
                    .collect()
            })
            .collect();
        let rhs = (0..k)
            .map(|a| (0..k).map(|c| t(c, a) * lambda[c] * terms[c].mean).sum())
            .collect();
        CentredPrior {
            terms,
            precision,
            rhs,
        }
    }
}

/// The residual scatter σ needs at least two degrees of freedom beyond the coefficients the
/// data determine (p_eff): with none the cohort fits itself exactly and claims a scatter of
/// the floor (a one-row cohort planned with a ±23,000 % interval); with one, the interval's
/// t quantile is 12.7 and the scatter an estimate from a single residual.
fn check_scatter_estimable(rows: u64, joint: Joint, p_eff: f64, coefficients: usize) -> Result<()> {
    const SPARE_ROWS: f64 = 2.0;
    if (rows as f64) - p_eff < SPARE_ROWS - 1e-6 {
        let what = if rows == 1 {
            "1 row".to_string()
        } else {
            format!("{rows} rows")
        };
        // p_eff grows with the rows (more data determine more of the coefficients), so the
        // rows that suffice are bounded by the coefficients, not by today's p_eff
        let enough = coefficients + SPARE_ROWS as usize;
        return Err(not_identifiable(
            joint,
            format!(
                "{what} cannot estimate the residual scatter: the data determine {p_eff:.2} of the {coefficients} coefficients and the scatter needs {SPARE_ROWS} rows more than that; add rows ({enough} always suffice) or fit fewer features"
            ),
        ));
    }
    Ok(())
}

/// With a flat prior every feature must vary and the rows must outnumber the coefficients.
fn check_flat_prior_identifiable(
    m: &Moments,
    joint: Joint,
    features: &[Feature],
    data: &CentredData,
) -> Result<()> {
    if let Some(f) = data.constant.first() {
        return Err(not_identifiable(joint, format!(
            "{} does not vary in the data (every row has {} = {}), so with --prior none its effect cannot be estimated: use --prior paper or leave it out of --features",
            f.as_str(),
            f.as_str(),
            m.mean[feature_column(*f)]
        )));
    }
    let k = features.len() + 1;
    if m.count < k as u64 {
        return Err(not_identifiable(joint, format!(
            "{} rows cannot determine {k} coefficients with --prior none: use --prior paper or fewer --features",
            m.count
        )));
    }
    Ok(())
}

/// The fixed point of θ, Σ and σ² in centred coordinates (see the module doc).
struct Solution {
    theta_c: Vec<f64>,
    cov_c: Vec<Vec<f64>>,
    p_eff: f64,
    dof: f64,
    rss: f64,
    sigma2: f64,
}

/// Iterates θ = A⁻¹(Xᵀy/σ² + Λ₀μ₀), Σ = A⁻¹, σ² = RSS / max(N − p_eff, 1) (at most 500 times,
/// until σ² moves by at most 1e-13 of itself).
fn solve(
    data: &CentredData,
    prior: &CentredPrior,
    joint: Joint,
    features: &[Feature],
) -> Result<Solution> {
    let (k, n) = (data.k(), data.n);
    let floor2 = SIGMA_FLOOR_PCT * SIGMA_FLOOR_PCT;
    let mut sigma2 = (data.cyy / n).max(floor2);
    let mut result = None;
    for _ in 0..500 {
        let a: Vec<Vec<f64>> = (0..k)
            .map(|i| {
                (0..k)
                    .map(|j| data.xtx(i, j) / sigma2 + prior.precision[i][j])
                    .collect()
            })
            .collect();
        let cov = spd_inverse(&a).ok_or_else(|| {
            not_identifiable(joint, format!(
                "the features {} are collinear in the data, so with --prior none their effects cannot be separated: use --prior paper or fewer --features",
                features.iter().map(|f| f.as_str()).collect::<Vec<_>>().join(", ")
            ))
        })?;
        let rhs: Vec<f64> = (0..k)
            .map(|i| data.xty(i) / sigma2 + prior.rhs[i])
            .collect();
        let theta: Vec<f64> = (0..k)
            .map(|i| (0..k).map(|j| cov[i][j] * rhs[j]).sum())
            .collect();
        let p_eff: f64 = (0..k)
            .map(|i| (0..k).map(|j| cov[i][j] * data.xtx(j, i)).sum::<f64>())
            .sum::<f64>()
            / sigma2;
        let rss = data.rss(&theta);
        let dof = (n - p_eff).max(1.0);
        let next = (rss / dof).max(floor2);
        let done = (next - sigma2).abs() <= 1e-13 * sigma2;
        result = Some(Solution {
            theta_c: theta,
            cov_c: cov,
            p_eff,
            dof,
            rss,
            sigma2: next,
        });
        sigma2 = next;
        if done {
            break;
        }
    }
    let s = result.expect("at least one iteration");
    if s.theta_c.iter().any(|v| !v.is_finite()) {
        return Err(FitsError::Numerical(format!(
            "{} model: non-finite coefficients",
            joint.as_str()
        )));
    }
    Ok(s)
}

/// Centred coefficients and covariance back in raw coordinates: θ = T⁻¹θ', Σ = T⁻¹ Σ' T⁻ᵀ.
fn to_raw(centre: &[f64], theta_c: &[f64], cov_c: &[Vec<f64>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let k = theta_c.len();
    let t = |r: usize, c: usize| tinv(centre, r, c);
    let coefficients = (0..k)
        .map(|r| (0..k).map(|c| t(r, c) * theta_c[c]).sum())
        .collect();
    let covariance = (0..k)
        .map(|r| {
            (0..k)
                .map(|s| {
                    (0..k)
                        .map(|a| (0..k).map(|b| t(r, a) * cov_c[a][b] * t(s, b)).sum::<f64>())
                        .sum()
                })
                .collect()
        })
        .collect();
    (coefficients, covariance)
}

struct Residuals<'a> {
    theta_c: &'a [f64],
    cov_c: &'a [Vec<f64>],
    centre: &'a [f64],
    sigma2: f64,
    rss: f64,
    p_eff: f64,
    yc: usize,
}

fn diagnose(
    m: &Moments,
    features: &[Feature],
    cols: &[usize],
    constant: &[Feature],
    r: Residuals<'_>,
    rows: Option<&[[f64; DIM]]>,
) -> Diagnostics {
    let n = m.count as f64;
    let (condition_number, vif) = collinearity(m, features, cols, constant);
    let rmse_pct = (r.rss / n).sqrt();
    let (loo_rmse_pct, loo_method) = match rows {
        Some(rows) if !rows.is_empty() => (exact_loo_rmse(rows, cols, &r), "exact"),
        _ => {
            let shrink = 1.0 - r.p_eff / n;
            ((shrink > 0.0).then(|| rmse_pct / shrink), "gcv")
        }
    };
    Diagnostics {
        condition_number,
        vif,
        constant_features: constant.to_vec(),
        rmse_pct,
        loo_rmse_pct,
        loo_method,
    }
}

/// The condition number of the varying features' correlation matrix and each feature's VIF
/// (see [`Diagnostics`]).
fn collinearity(
    m: &Moments,
    features: &[Feature],
    cols: &[usize],
    constant: &[Feature],
) -> (Option<f64>, Vec<Option<f64>>) {
    let varying: Vec<usize> = (0..features.len())
        .filter(|&i| !constant.contains(&features[i]))
        .collect();
    let q = varying.len();
    let corr: Vec<Vec<f64>> = varying
        .iter()
        .map(|&i| {
            varying
                .iter()
                .map(|&j| {
                    let (a, b) = (cols[i], cols[j]);
                    m.comoment[a][b] / (m.comoment[a][a] * m.comoment[b][b]).sqrt()
                })
                .collect()
        })
        .collect();
    let mut vif = vec![None; features.len()];
    let mut condition_number = None;
    if q > 0 {
        let eig = mat(&corr).self_adjoint_eigenvalues(Side::Lower).ok();
        condition_number = eig.map(|e| {
            if e[0] > 0.0 {
                (e[q - 1] / e[0]).sqrt()
            } else {
                f64::INFINITY
            }
        });
        let inv = spd_inverse(&corr);
        for (slot, &i) in varying.iter().enumerate() {
            vif[i] = Some(inv.as_ref().map_or(f64::INFINITY, |v| v[slot][slot]));
        }
    }
    (condition_number, vif)
}

/// The exact leave-one-out RMSE √(Σ (e_i / (1 − h_ii))² / N) over all `rows`; `None` when a
/// row has leverage 1.
fn exact_loo_rmse(rows: &[[f64; DIM]], cols: &[usize], r: &Residuals<'_>) -> Option<f64> {
    let mut sum = 0.0;
    let k = cols.len() + 1;
    let mut x = vec![0.0; k];
    for row in rows {
        x[0] = 1.0;
        for (i, &c) in cols.iter().enumerate() {
            x[i + 1] = row[c] - r.centre[i];
        }
        let fit: f64 = x.iter().zip(r.theta_c).map(|(a, b)| a * b).sum();
        let mut h = 0.0;
        for a in 0..k {
            for b in 0..k {
                h += x[a] * r.cov_c[a][b] * x[b];
            }
        }
        h /= r.sigma2;
        if h >= 1.0 - 1e-12 {
            return None;
        }
        let e = (row[r.yc] - fit) / (1.0 - h);
        sum += e * e;
    }
    Some((sum / rows.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = 2 + 0.5 h − 0.1 w (+ a small deterministic wobble), n = 10 and d = 580 for all.
    fn cohort(wobble: f64) -> Vec<[f64; DIM]> {
        (0..20)
            .map(|i| {
                let x = i as f64;
                let h = 160.0 + 2.0 * x;
                let w = 55.0 + (x * 7.0) % 30.0;
                let e = wobble * ((x * 1.7).sin());
                let y = 2.0 + 0.05 * h - 0.1 * w + e;
                [h, w, crate::features::bmi(h, w), 10.0, 580.0, y, 10.0 - y]
            })
            .collect()
    }

    #[test]
    fn the_line_band_is_the_textbook_one() {
        let rows = cohort(0.3);
        let m = Moments::from_rows(&rows);
        let u = univariate(&m, Joint::Hip, Feature::HeightCm);
        // the band from plain sums over the rows, not from the moments
        let n = rows.len() as f64;
        let xm = rows.iter().map(|r| r[0]).sum::<f64>() / n;
        let sxx: f64 = rows.iter().map(|r| (r[0] - xm).powi(2)).sum();
        let rss: f64 = rows
            .iter()
            .map(|r| (r[5] - u.predict(r[0]).unwrap()).powi(2))
            .sum();
        let t = two_sided_quantile(0.05, n - 2.0);
        for x in [150.0, xm, 200.0] {
            let half = t * (rss / (n - 2.0) * (1.0 / n + (x - xm).powi(2) / sxx)).sqrt();
            let (lo, hi) = u.mean_band95(&m, x).unwrap();
            let y = u.predict(x).unwrap();
            assert!((lo - (y - half)).abs() < 1e-9 && (hi - (y + half)).abs() < 1e-9);
        }
        // narrowest at the mean of x
        let width = |x: f64| {
            let (lo, hi) = u.mean_band95(&m, x).unwrap();
            hi - lo
        };
        assert!(width(xm) < width(xm + 10.0) && width(xm) < width(xm - 10.0));
    }

    #[test]
    fn exact_data_are_recovered_by_ols() {
        let rows = cohort(0.0);
        let m = Moments::from_rows(&rows);
        let f = [Feature::HeightCm, Feature::WeightKg];
        let post = fit_joint(&m, Joint::Hip, &f, PriorKind::None, Some(&rows)).unwrap();
        let want = [2.0, 0.05, -0.1];
        for (g, w) in post.coefficients.iter().zip(want) {
            assert!((g - w).abs() < 1e-10, "{g} vs {w}");
        }
        assert!((post.sigma_pct - SIGMA_FLOOR_PCT).abs() < 1e-15);
        assert!((post.p_eff - 3.0).abs() < 1e-9);
        assert_eq!(post.diagnostics.loo_method, "exact");
        assert!(post.diagnostics.loo_rmse_pct.unwrap() < 1e-9);
    }

    #[test]
    fn a_constant_feature_takes_its_prior_or_is_refused() {
        let rows = cohort(0.3);
        let m = Moments::from_rows(&rows);
        let f = [
            Feature::HeightCm,
            Feature::WeightKg,
            Feature::N,
            Feature::DistanceMm,
        ];
        let post = fit_joint(&m, Joint::Knee, &f, PriorKind::Paper, None).unwrap();
        let n_prior = slope_prior(PriorKind::Paper, Joint::Knee, Feature::N);
        let d_prior = slope_prior(PriorKind::Paper, Joint::Knee, Feature::DistanceMm);
        // Equal to the prior up to the pull of the vague intercept prior (~1e-6).
        assert!(
            (post.coefficients[3] - n_prior.mean).abs() < 1e-5,
            "{:?}",
            post.coefficients
        );
        assert!((post.covariance[3][3].sqrt() - n_prior.sd.unwrap()).abs() < 1e-5);
        assert!((post.coefficients[4] - d_prior.mean).abs() < 1e-5);
        assert_eq!(
            post.diagnostics.constant_features,
            vec![Feature::N, Feature::DistanceMm]
        );
        assert!((post.p_eff - 3.0).abs() < 1e-3, "{}", post.p_eff);
        assert_eq!(post.diagnostics.loo_method, "gcv");
        let err = fit_joint(&m, Joint::Knee, &f, PriorKind::None, None).unwrap_err();
        assert_eq!(
            err.to_string(),
            "knee error model: n does not vary in the data (every row has n = 10), so with --prior none its effect cannot be estimated: use --prior paper or leave it out of --features"
        );
    }

    #[test]
    fn bayes_with_vague_priors_equals_ols_where_the_data_vary() {
        let rows = cohort(0.3);
        let m = Moments::from_rows(&rows);
        let f = [Feature::HeightCm, Feature::WeightKg];
        let ols = fit_joint(&m, Joint::Hip, &f, PriorKind::None, None).unwrap();
        let bayes = fit_joint(&m, Joint::Hip, &f, PriorKind::Paper, None).unwrap();
        for (a, b) in ols.coefficients.iter().zip(&bayes.coefficients) {
            assert!((a - b).abs() < 1e-5 * a.abs().max(1.0), "{a} vs {b}");
        }
        assert!(
            (ols.diagnostics.vif[0].unwrap() - bayes.diagnostics.vif[0].unwrap()).abs() < 1e-12
        );
        assert!(ols.diagnostics.condition_number.unwrap() >= 1.0);
    }

    #[test]
    fn univariate_fit_of_a_line() {
        let rows = cohort(0.0);
        let m = Moments::from_rows(&rows);
        let u = univariate(&m, Joint::Hip, Feature::N);
        assert!(u.slope.is_none() && u.p_value.is_none());
        let rows: Vec<[f64; DIM]> = (0..5)
            .map(|i| {
                let h = 160.0 + 5.0 * i as f64;
                let y = [1.0, 2.0, 2.5, 4.5, 5.0][i];
                [h, 60.0, 20.0, 10.0, 580.0, y, y]
            })
            .collect();
        let m = Moments::from_rows(&rows);
        let u = univariate(&m, Joint::Hip, Feature::HeightCm);
        // numpy: np.polyfit([160,165,170,175,180],[1,2,2.5,4.5,5],1) -> slope 0.21, intercept -32.7;
        // scipy.stats.linregress: rvalue**2 = 0.9608..., pvalue = 0.003391...
        assert!((u.slope.unwrap() - 0.21).abs() < 1e-12);
        assert!((u.intercept.unwrap() + 32.7).abs() < 1e-9);
        let r2 = 0.21f64.powi(2) * 250.0 / 11.5;
        assert!((u.r2.unwrap() - r2).abs() < 1e-12);
        let (lo, hi) = u.ci95.unwrap();
        assert!(lo < 0.21 && 0.21 < hi);
    }
}
