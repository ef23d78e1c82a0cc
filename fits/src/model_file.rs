//! The fitted error models as a value ([`ErrorModel`]) and as a versioned JSON file.
//!
//! A model file holds, per joint, the posterior mean and covariance of the coefficients (raw
//! and centred at the cohort's feature means, the latter for accurate predictions), the
//! residual σ and its degrees of freedom, the prior of every coefficient, the diagnostics, and
//! for the whole file the feature names, the metric, the prior profile, the row counts, the
//! range of every feature over the cohort (so that a prediction can tell it extrapolates) and
//! the input's SHA-256. The embedded default model is the fit of the article's cohort with the
//! default settings (`data/paper_model.json`; a unit test checks it against a fresh fit).

use std::collections::BTreeMap;
use std::path::Path;

use faer::{Mat, Side};
use serde::{Deserialize, Serialize};

use crate::error::{FitsError, Result};
use crate::features::{Feature, Joint, PatientFeatures};
use crate::job::CohortFit;
use crate::metrics::{EndRule, Metric};
use crate::number::show;
use crate::prior::{PriorKind, PriorTerm};
use crate::regression::Posterior;
use crate::stats::feature_column;
use crate::student_t::two_sided_quantile;

/// The `format` field of every model file.
pub const MODEL_FORMAT: &str = "rehabplan-error-model";
/// The schema version this crate writes and reads.
/// Version 2 added `cohort_ranges`.
pub const MODEL_VERSION: u64 = 2;
/// The embedded default model: the fit of the article's cohort with the default settings.
pub const EMBEDDED_MODEL_JSON: &str = include_str!("../data/paper_model.json");

/// Largest magnitude of any number in a model file: far beyond any fitted value (errors are in
/// percent, features in clinical units), small enough that a prediction for any patient stays
/// finite.
pub const MAX_MODEL_MAGNITUDE: f64 = 1e100;

/// Relative tolerance of the consistency checks of a model file (symmetric covariances, the
/// same slopes raw and centred): far above rounding, far below any real edit.
const CONSISTENCY_TOLERANCE: f64 = 1e-6;

/// A slope's posterior variance above this fraction of its prior variance means the data
/// added less information than the prior: the effect is reported as coming from the prior.
pub const PRIOR_DOMINATED_FRACTION: f64 = 0.5;

/// Where a coefficient's value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EffectSource {
    /// The data determine it (the posterior is much narrower than the prior, or the prior is flat).
    Data,
    /// The data did not vary the feature: the posterior ≈ the prior.
    Prior,
    /// The feature is not in the model.
    Absent,
}

impl EffectSource {
    /// Stable word for reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            EffectSource::Data => "data",
            EffectSource::Prior => "prior",
            EffectSource::Absent => "absent",
        }
    }
}

/// A prediction of one joint's error for one patient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Posterior mean x̃ᵀθ [%].
    pub mean_pct: f64,
    /// Predictive sd √(x̃ᵀΣx̃ + σ²) [%]: coefficient uncertainty plus residual scatter.
    pub sd_pct: f64,
    /// mean ± t₀.₉₇₅(dof) · sd [%].
    pub interval95_pct: (f64, f64),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct MetricJson {
    name: String,
    hip: String,
    knee: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct InputJson {
    source: String,
    sha256: String,
    bytes: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct DiagnosticsJson {
    condition_number: Option<f64>,
    vif: BTreeMap<String, Option<f64>>,
    constant_features: Vec<String>,
    rmse_pct: f64,
    loo_rmse_pct: Option<f64>,
    loo_method: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct JointJson {
    coefficients: BTreeMap<String, f64>,
    covariance_order: Vec<String>,
    covariance: Vec<Vec<f64>>,
    sigma_pct: f64,
    dof: f64,
    p_eff: f64,
    centre: BTreeMap<String, f64>,
    centred_coefficients: Vec<f64>,
    centred_covariance: Vec<Vec<f64>>,
    prior: BTreeMap<String, PriorTerm>,
    effect_source: BTreeMap<String, String>,
    diagnostics: DiagnosticsJson,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct JointsJson {
    hip: JointJson,
    knee: JointJson,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ModelFile {
    format: String,
    version: u64,
    created_by: String,
    features: Vec<String>,
    metric: MetricJson,
    prior: String,
    rows: u64,
    rejected: u64,
    input: InputJson,
    /// [min, max] of each feature over the rows fitted.
    cohort_ranges: BTreeMap<String, [f64; 2]>,
    joints: JointsJson,
}

#[derive(Debug, Clone, PartialEq)]
struct JointModel {
    centre: Vec<f64>,
    centred: Vec<f64>,
    centred_cov: Vec<Vec<f64>>,
    coefficients: Vec<f64>,
    sigma_pct: f64,
    t975: f64,
    prior_sd: Vec<Option<f64>>,
}

/// The error models of both joints: what the planner minimises. Immutable, `Send + Sync`.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorModel {
    file: ModelFile,
    features: Vec<Feature>,
    metric: Metric,
    prior: PriorKind,
    /// (min, max) of each feature over the cohort, in `features` order.
    ranges: Vec<(f64, f64)>,
    joints: [JointModel; 2],
}

const INTERCEPT: &str = "intercept";

fn term_names(features: &[Feature]) -> Vec<String> {
    std::iter::once(INTERCEPT.to_string())
        .chain(features.iter().map(|f| f.as_str().to_string()))
        .collect()
}

fn effect_source_of(prior_sd: Option<f64>, posterior_var: f64) -> EffectSource {
    match prior_sd {
        Some(sd) if posterior_var > PRIOR_DOMINATED_FRACTION * sd * sd => EffectSource::Prior,
        _ => EffectSource::Data,
    }
}

fn joint_json(p: &Posterior) -> JointJson {
    let names = term_names(&p.features);
    let d = &p.diagnostics;
    JointJson {
        coefficients: names
            .iter()
            .cloned()
            .zip(p.coefficients.iter().copied())
            .collect(),
        covariance_order: names.clone(),
        covariance: p.covariance.clone(),
        sigma_pct: p.sigma_pct,
        dof: p.dof,
        p_eff: p.p_eff,
        centre: p
            .features
            .iter()
            .map(|f| f.as_str().to_string())
            .zip(p.centre.iter().copied())
            .collect(),
        centred_coefficients: p.centred_coefficients.clone(),
        centred_covariance: p.centred_covariance.clone(),
        prior: names.iter().cloned().zip(p.prior.iter().cloned()).collect(),
        effect_source: p
            .features
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let s = effect_source_of(p.prior[i + 1].sd, p.covariance[i + 1][i + 1]);
                (f.as_str().to_string(), s.as_str().to_string())
            })
            .collect(),
        diagnostics: DiagnosticsJson {
            condition_number: d.condition_number.filter(|c| c.is_finite()),
            vif: p
                .features
                .iter()
                .map(|f| f.as_str().to_string())
                .zip(d.vif.iter().map(|v| v.filter(|x| x.is_finite())))
                .collect(),
            constant_features: d
                .constant_features
                .iter()
                .map(|f| f.as_str().to_string())
                .collect(),
            rmse_pct: d.rmse_pct,
            loo_rmse_pct: d.loo_rmse_pct,
            loo_method: d.loo_method.to_string(),
        },
    }
}

/// What [`validate`] finds in a model file: features, metric, prior, the features' cohort
/// ranges and both joints.
type Validated = (
    Vec<Feature>,
    Metric,
    PriorKind,
    Vec<(f64, f64)>,
    [JointModel; 2],
);

/// Checks a model file's content and builds the model; the error names the field (as a path
/// into the JSON: `joints.hip.sigma_pct`), its value and what is allowed.
fn validate(file: &ModelFile) -> std::result::Result<Validated, String> {
    if file.features.is_empty() {
        return Err("features = [] is not allowed: the model needs at least one feature".into());
    }
    let mut features = Vec::with_capacity(file.features.len());
    for (i, s) in file.features.iter().enumerate() {
        let f = s.parse::<Feature>().map_err(|_| {
            format!(
                "features[{i}] = {s:?} is not allowed: must be one of {}",
                Feature::names()
            )
        })?;
        if features.contains(&f) {
            return Err(format!(
                "features[{i}] = {s:?} is not allowed: each feature may be listed once"
            ));
        }
        features.push(f);
    }
    let rule = |which: &str, s: &str| {
        s.parse::<EndRule>().map_err(|_| {
            format!(
                "metric.{which} = {s:?} is not allowed: must be one of {}",
                EndRule::ALL.map(EndRule::as_str).join(", ")
            )
        })
    };
    let metric = Metric {
        hip: rule("hip", &file.metric.hip)?,
        knee: rule("knee", &file.metric.knee)?,
    };
    if file.metric.name != metric.name() {
        return Err(format!(
            "metric.name = {:?} is not allowed: the rules hip {}, knee {} are named {:?}",
            file.metric.name,
            metric.hip.as_str(),
            metric.knee.as_str(),
            metric.name()
        ));
    }
    let prior = PriorKind::parse(&file.prior).map_err(|e| e.to_string())?;
    if file.rows == 0 {
        return Err("rows = 0 is not allowed: a model is fitted on at least 1 row".into());
    }
    let sha = &file.input.sha256;
    if !(sha.len() == 64 && sha.bytes().all(|c| matches!(c, b'0'..=b'9' | b'a'..=b'f'))) {
        return Err(format!(
            "input.sha256 = {sha:?} is not allowed: must be 64 lowercase hexadecimal digits"
        ));
    }
    let feature_names: Vec<String> = features.iter().map(|f| f.as_str().to_string()).collect();
    let ranges = keyed(&file.cohort_ranges, "cohort_ranges", &feature_names)?
        .into_iter()
        .zip(&feature_names)
        .map(|([lo, hi], name)| {
            let path = format!("cohort_ranges.{name}");
            let (lo, hi) = (number(&path, lo)?, number(&path, hi)?);
            if lo > hi {
                return Err(format!(
                    "{path} = [{}, {}] is not allowed: the smallest value must not exceed the largest",
                    show(lo),
                    show(hi)
                ));
            }
            Ok((lo, hi))
        })
        .collect::<std::result::Result<Vec<_>, String>>()?;
    let names = term_names(&features);
    let joints = [
        validate_joint(&file.joints.hip, "joints.hip", &features, &names, file.rows)?,
        validate_joint(
            &file.joints.knee,
            "joints.knee",
            &features,
            &names,
            file.rows,
        )?,
    ];
    Ok((features, metric, prior, ranges, joints))
}

/// `v` if it is finite and at most [`MAX_MODEL_MAGNITUDE`] in magnitude.
fn number(path: &str, v: f64) -> std::result::Result<f64, String> {
    if v.is_finite() && v.abs() <= MAX_MODEL_MAGNITUDE {
        Ok(v)
    } else {
        Err(format!(
            "{path} = {} is not allowed: must be a finite number of magnitude at most {MAX_MODEL_MAGNITUDE:e}",
            show(v)
        ))
    }
}

/// The values of `map` in the order of `names`, which must be exactly its keys.
fn keyed<T: Clone>(
    map: &BTreeMap<String, T>,
    path: &str,
    names: &[String],
) -> std::result::Result<Vec<T>, String> {
    if let Some(extra) = map.keys().find(|k| !names.contains(k)) {
        return Err(format!(
            "{path}.{extra} is not allowed: the keys of {path} must be {}",
            names.join(", ")
        ));
    }
    names
        .iter()
        .map(|n| {
            map.get(n)
                .cloned()
                .ok_or_else(|| format!("{path}.{n} is missing"))
        })
        .collect()
}

/// A k × k covariance matrix: finite, symmetric, variances ≥ 0, correlations in [−1, 1], and
/// when `psd`, positive semi-definite (the smallest eigenvalue of its correlation matrix ≥ −1e-6).
fn covariance(path: &str, m: &[Vec<f64>], k: usize, psd: bool) -> std::result::Result<(), String> {
    if let Some(i) = (0..m.len()).find(|&i| m[i].len() != k) {
        return Err(format!(
            "{path}[{i}] has {} entries, which is not allowed: {path} must be {k} × {k} (a row and a column per coefficient)",
            m[i].len()
        ));
    }
    if m.len() != k {
        return Err(format!(
            "{path} has {} rows, which is not allowed: it must be {k} × {k} (a row and a column per coefficient)",
            m.len()
        ));
    }
    for (i, row) in m.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            number(&format!("{path}[{i}][{j}]"), v)?;
        }
        if row[i] < 0.0 {
            return Err(format!(
                "{path}[{i}][{i}] = {} is not allowed: a variance must be at least 0",
                show(row[i])
            ));
        }
    }
    for i in 0..k {
        for j in i + 1..k {
            let scale = (m[i][i] * m[j][j]).sqrt();
            if (m[i][j] - m[j][i]).abs() > CONSISTENCY_TOLERANCE * scale {
                return Err(format!(
                    "{path}[{i}][{j}] = {} is not allowed: must equal {path}[{j}][{i}] = {} (a covariance matrix is symmetric)",
                    show(m[i][j]),
                    show(m[j][i])
                ));
            }
            if m[i][j].abs() > (1.0 + CONSISTENCY_TOLERANCE) * scale {
                return Err(format!(
                    "{path}[{i}][{j}] = {} is not allowed: a covariance must be at most the square root of the product of the two variances, {}, in magnitude",
                    show(m[i][j]),
                    show(scale)
                ));
            }
        }
    }
    if psd {
        let s: Vec<f64> = (0..k)
            .map(|i| {
                if m[i][i] > 0.0 {
                    1.0 / m[i][i].sqrt()
                } else {
                    1.0
                }
            })
            .collect();
        let corr = Mat::from_fn(k, k, |i, j| 0.5 * (m[i][j] + m[j][i]) * s[i] * s[j]);
        let lowest = corr
            .self_adjoint_eigenvalues(Side::Lower)
            .ok()
            .and_then(|e| e.first().copied());
        if !lowest.is_some_and(|l| l >= -CONSISTENCY_TOLERANCE) {
            return Err(format!(
                "{path} is not allowed: a covariance matrix must be positive semi-definite, and the smallest eigenvalue of its correlation matrix is {}",
                show(lowest.unwrap_or(f64::NAN))
            ));
        }
    }
    Ok(())
}

/// One joint's model: every number finite and of bounded magnitude, shapes and keys that match
/// the features, covariances that are covariances, σ > 0, 1 ≤ dof ≤ rows, and the centred
/// coefficients consistent with the raw ones.
fn validate_joint(
    j: &JointJson,
    path: &str,
    features: &[Feature],
    names: &[String],
    rows: u64,
) -> std::result::Result<JointModel, String> {
    let k = names.len();
    if j.covariance_order != names {
        return Err(format!(
            "{path}.covariance_order = {:?} is not allowed: must be {names:?} (the intercept, then the features)",
            j.covariance_order
        ));
    }
    let coefficients = keyed(&j.coefficients, &format!("{path}.coefficients"), names)?;
    for (n, &c) in names.iter().zip(&coefficients) {
        number(&format!("{path}.coefficients.{n}"), c)?;
    }
    let feature_names: Vec<String> = features.iter().map(|f| f.as_str().to_string()).collect();
    let centre = keyed(&j.centre, &format!("{path}.centre"), &feature_names)?;
    for (n, &c) in feature_names.iter().zip(&centre) {
        number(&format!("{path}.centre.{n}"), c)?;
    }
    if j.centred_coefficients.len() != k {
        return Err(format!(
            "{path}.centred_coefficients has {} entries, which is not allowed: it must have {k} (one per coefficient)",
            j.centred_coefficients.len()
        ));
    }
    for (i, &c) in j.centred_coefficients.iter().enumerate() {
        number(&format!("{path}.centred_coefficients[{i}]"), c)?;
    }
    // The slopes are the same in both coordinates; the centred intercept is the raw model at x̄.
    let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= CONSISTENCY_TOLERANCE * scale;
    for i in 1..k {
        let (c, r) = (j.centred_coefficients[i], coefficients[i]);
        if !close(c, r, c.abs().max(r.abs())) {
            return Err(format!(
                "{path}.centred_coefficients[{i}] = {} is not allowed: must equal {path}.coefficients.{} = {} (a slope does not depend on the centring)",
                show(c),
                names[i],
                show(r)
            ));
        }
    }
    let at_centre = coefficients[0] + (1..k).map(|i| coefficients[i] * centre[i - 1]).sum::<f64>();
    let scale = coefficients[0].abs()
        + (1..k)
            .map(|i| (coefficients[i] * centre[i - 1]).abs())
            .sum::<f64>();
    let c0 = j.centred_coefficients[0];
    if !close(c0, at_centre, scale.max(c0.abs()).max(f64::MIN_POSITIVE)) {
        return Err(format!(
            "{path}.centred_coefficients[0] = {} is not allowed: must equal the raw model at the centre, {}",
            show(c0),
            show(at_centre)
        ));
    }
    covariance(&format!("{path}.covariance"), &j.covariance, k, false)?;
    covariance(
        &format!("{path}.centred_covariance"),
        &j.centred_covariance,
        k,
        true,
    )?;
    let sigma = number(&format!("{path}.sigma_pct"), j.sigma_pct)?;
    if sigma <= 0.0 {
        return Err(format!(
            "{path}.sigma_pct = {} is not allowed: the residual sd must be positive",
            show(sigma)
        ));
    }
    let dof = number(&format!("{path}.dof"), j.dof)?;
    let max_dof = rows.max(1) as f64;
    if !(1.0..=max_dof * (1.0 + CONSISTENCY_TOLERANCE)).contains(&dof) {
        return Err(format!(
            "{path}.dof = {} is not allowed: must be in [1, {}] (at most the rows the model was fitted on)",
            show(dof),
            show(max_dof)
        ));
    }
    let p_eff = number(&format!("{path}.p_eff"), j.p_eff)?;
    if !(-CONSISTENCY_TOLERANCE..=k as f64 + CONSISTENCY_TOLERANCE).contains(&p_eff) {
        return Err(format!(
            "{path}.p_eff = {} is not allowed: must be in [0, {k}] (at most the number of coefficients)",
            show(p_eff)
        ));
    }
    let prior = keyed(&j.prior, &format!("{path}.prior"), names)?;
    for (n, p) in names.iter().zip(&prior) {
        number(&format!("{path}.prior.{n}.mean"), p.mean)?;
        if let Some(sd) = p.sd {
            let sd = number(&format!("{path}.prior.{n}.sd"), sd)?;
            if sd <= 0.0 {
                return Err(format!(
                    "{path}.prior.{n}.sd = {} is not allowed: must be positive, or null for a flat prior",
                    show(sd)
                ));
            }
        }
    }
    for (f, s) in keyed(
        &j.effect_source,
        &format!("{path}.effect_source"),
        &feature_names,
    )?
    .iter()
    .zip(&feature_names)
    {
        if f != "data" && f != "prior" {
            return Err(format!(
                "{path}.effect_source.{s} = {f:?} is not allowed: must be data or prior"
            ));
        }
    }
    let d = &j.diagnostics;
    let d_path = format!("{path}.diagnostics");
    number(&format!("{d_path}.rmse_pct"), d.rmse_pct)?;
    for (what, v) in [
        ("condition_number", d.condition_number),
        ("loo_rmse_pct", d.loo_rmse_pct),
    ] {
        if let Some(v) = v {
            number(&format!("{d_path}.{what}"), v)?;
        }
    }
    for (f, v) in &d.vif {
        if let Some(v) = v {
            number(&format!("{d_path}.vif.{f}"), *v)?;
        }
    }
    let t975 = two_sided_quantile(0.05, dof);
    debug_assert!(
        t975.is_finite() && t975 > 1.9,
        "t quantile {t975} at dof {dof}"
    );
    Ok(JointModel {
        centre,
        centred: j.centred_coefficients.clone(),
        centred_cov: j.centred_covariance.clone(),
        coefficients,
        sigma_pct: sigma,
        t975,
        prior_sd: prior.iter().map(|p| p.sd).collect(),
    })
}

impl ErrorModel {
    /// The model of a finished job.
    pub fn from_fit(fit: &CohortFit) -> ErrorModel {
        let o = &fit.options;
        let file = ModelFile {
            format: MODEL_FORMAT.to_string(),
            version: MODEL_VERSION,
            created_by: format!("rehabplan-fits {}", env!("CARGO_PKG_VERSION")),
            features: o.features.iter().map(|f| f.as_str().to_string()).collect(),
            metric: MetricJson {
                name: o.metric.name(),
                hip: o.metric.hip.as_str().to_string(),
                knee: o.metric.knee.as_str().to_string(),
            },
            prior: o.prior.as_str().to_string(),
            rows: fit.rows,
            rejected: fit.rejected,
            input: InputJson {
                source: fit.source.clone(),
                sha256: fit.sha256.clone(),
                bytes: fit.bytes,
            },
            cohort_ranges: o
                .features
                .iter()
                .map(|&f| {
                    let k = feature_column(f);
                    (
                        f.as_str().to_string(),
                        [fit.moments.min[k], fit.moments.max[k]],
                    )
                })
                .collect(),
            joints: JointsJson {
                hip: joint_json(&fit.posteriors[0]),
                knee: joint_json(&fit.posteriors[1]),
            },
        };
        ErrorModel::from_file(file, "fit").expect("a fresh fit is a valid model")
    }

    /// The fit of the article's cohort with the default settings (compiled in).
    pub fn embedded() -> ErrorModel {
        ErrorModel::from_json(EMBEDDED_MODEL_JSON, "embedded model")
            .expect("the embedded model is valid")
    }

    /// Reads a model file written by `rehabplan fit --out`.
    pub fn load(path: &Path) -> Result<ErrorModel> {
        let text = std::fs::read_to_string(path).map_err(|e| FitsError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        ErrorModel::from_json(&text, &path.display().to_string())
    }

    /// Parses a model from JSON text; `name` is used in messages.
    pub fn from_json(text: &str, name: &str) -> Result<ErrorModel> {
        let bad = |reason: String| FitsError::ModelFile {
            path: name.to_string(),
            reason,
        };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(format!("not JSON: {e}")))?;
        let format = value.get("format").and_then(|v| v.as_str());
        if format != Some(MODEL_FORMAT) {
            return Err(bad(format!(
                "not a rehabplan error model (expected \"format\": \"{MODEL_FORMAT}\")"
            )));
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(MODEL_VERSION) => {}
            Some(v) => {
                return Err(bad(format!(
                    "model version {v} is not supported: this rehabplan reads version {MODEL_VERSION}; refit with `rehabplan fit --out`"
                )))
            }
            None => return Err(bad("the \"version\" field is missing or not a whole number".to_string())),
        }
        // Read from the text rather than the value, so that an error names its line and column.
        drop(value);
        let file: ModelFile = serde_json::from_str(text)
            .map_err(|e| bad(format!("not a valid version {MODEL_VERSION} model: {e}")))?;
        ErrorModel::from_file(file, name)
    }

    fn from_file(file: ModelFile, name: &str) -> Result<ErrorModel> {
        let (features, metric, prior, ranges, joints) =
            validate(&file).map_err(|reason| FitsError::ModelFile {
                path: name.to_string(),
                reason,
            })?;
        Ok(ErrorModel {
            file,
            features,
            metric,
            prior,
            ranges,
            joints,
        })
    }

    /// The model as pretty JSON (the model file's content).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(&self.file).expect("serialisable");
        s.push('\n');
        s
    }

    /// The model as a JSON value.
    pub fn to_value(&self) -> serde_json::Value {
        serde_json::to_value(&self.file).expect("serialisable")
    }

    /// The features of the multivariate model, in coefficient order.
    pub fn features(&self) -> &[Feature] {
        &self.features
    }

    /// The metric the model's errors were computed with.
    pub fn metric(&self) -> Metric {
        self.metric
    }

    /// The prior profile.
    pub fn prior(&self) -> PriorKind {
        self.prior
    }

    /// The smallest and largest value of feature `f` over the cohort the model was fitted on
    /// (None if the model does not use it).
    pub fn cohort_range(&self, f: Feature) -> Option<(f64, f64)> {
        let i = self.features.iter().position(|&g| g == f)?;
        Some(self.ranges[i])
    }

    /// Rows the model was fitted on.
    pub fn rows(&self) -> u64 {
        self.file.rows
    }

    /// SHA-256 of the input the model was fitted on.
    pub fn input_sha256(&self) -> &str {
        &self.file.input.sha256
    }

    /// Residual sd σ of a joint's model [%].
    pub fn sigma_pct(&self, joint: Joint) -> f64 {
        self.joints[joint.index()].sigma_pct
    }

    /// The predicted error of `joint` for patient `x`.
    pub fn predict(&self, joint: Joint, x: &PatientFeatures) -> Prediction {
        let m = &self.joints[joint.index()];
        let k = self.features.len() + 1;
        let mut v = Vec::with_capacity(k);
        v.push(1.0);
        v.extend(
            self.features
                .iter()
                .zip(&m.centre)
                .map(|(f, c)| x.value(*f) - c),
        );
        let mean: f64 = v.iter().zip(&m.centred).map(|(a, b)| a * b).sum();
        let mut coef_var = 0.0;
        for a in 0..k {
            for b in 0..k {
                coef_var += v[a] * m.centred_cov[a][b] * v[b];
            }
        }
        // Rounding must not take the coefficients' share below 0 (Σ is semi-definite).
        let sd = (m.sigma_pct * m.sigma_pct + coef_var.max(0.0)).sqrt();
        Prediction {
            mean_pct: mean,
            sd_pct: sd,
            interval95_pct: (mean - m.t975 * sd, mean + m.t975 * sd),
        }
    }

    fn slot(&self, f: Feature) -> Option<usize> {
        self.features.iter().position(|&g| g == f).map(|i| i + 1)
    }

    /// Posterior mean slope of `f` in `joint`'s model [% per unit]; `None` if `f` is not in it.
    pub fn coefficient(&self, joint: Joint, f: Feature) -> Option<f64> {
        self.slot(f)
            .map(|i| self.joints[joint.index()].coefficients[i])
    }

    /// Posterior sd of the slope of `f` [% per unit]; `None` if `f` is not in the model.
    pub fn coefficient_sd(&self, joint: Joint, f: Feature) -> Option<f64> {
        self.slot(f)
            .map(|i| self.joints[joint.index()].centred_cov[i][i].max(0.0).sqrt())
    }

    /// Whether the slope of `f` comes from the data or from its prior: `Prior` when the
    /// posterior variance exceeds [`PRIOR_DOMINATED_FRACTION`] of the prior variance.
    pub fn effect_source(&self, joint: Joint, f: Feature) -> EffectSource {
        match self.slot(f) {
            None => EffectSource::Absent,
            Some(i) => {
                let m = &self.joints[joint.index()];
                effect_source_of(m.prior_sd[i], m.centred_cov[i][i])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::{fit_paper_cohort, FitOptions};

    /// `REHABPLAN_BLESS=1 cargo test -p rehabplan-fits embedded` rewrites data/paper_model.json.
    #[test]
    fn embedded_model_is_the_fit_of_the_paper_cohort() {
        let fresh = ErrorModel::from_fit(&fit_paper_cohort(&FitOptions::default()).unwrap());
        if std::env::var_os("REHABPLAN_BLESS").is_some() {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/paper_model.json");
            std::fs::write(path, fresh.to_json()).unwrap();
            return;
        }
        let embedded = ErrorModel::embedded();
        assert_eq!(embedded.features(), fresh.features());
        assert_eq!(embedded.input_sha256(), fresh.input_sha256());
        for j in Joint::ALL {
            let (a, b) = (&embedded.joints[j.index()], &fresh.joints[j.index()]);
            for (x, y) in a.coefficients.iter().zip(&b.coefficients) {
                assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{x} vs {y}");
            }
            assert!((a.sigma_pct - b.sigma_pct).abs() <= 1e-9 * a.sigma_pct);
        }
    }

    #[test]
    fn n_and_distance_come_from_the_prior_in_the_paper_cohort() {
        let m = ErrorModel::embedded();
        for j in Joint::ALL {
            assert_eq!(m.effect_source(j, Feature::N), EffectSource::Prior);
            assert_eq!(m.effect_source(j, Feature::DistanceMm), EffectSource::Prior);
            assert_eq!(m.effect_source(j, Feature::HeightCm), EffectSource::Data);
            assert_eq!(m.effect_source(j, Feature::Bmi), EffectSource::Absent);
            assert!(m.coefficient(j, Feature::Bmi).is_none());
        }
        let d = m.coefficient(Joint::Knee, Feature::DistanceMm).unwrap();
        assert!((d + 0.092).abs() < 1e-4, "{d}");
        let x = PatientFeatures {
            height_cm: 175.0,
            weight_kg: 64.0,
            n: 10.0,
            distance_mm: 581.9656,
        };
        let p = m.predict(Joint::Hip, &x);
        assert!(p.sd_pct > m.sigma_pct(Joint::Hip));
        assert!(p.interval95_pct.0 < p.mean_pct && p.mean_pct < p.interval95_pct.1);
        // Moving 50 mm closer changes the hip prediction by the prior's 1.2 points.
        let closer = m.predict(
            Joint::Hip,
            &PatientFeatures {
                distance_mm: 531.9656,
                ..x
            },
        );
        assert!((p.mean_pct - closer.mean_pct - 1.2).abs() < 1e-3);
        fn is_send_sync<T: Send + Sync>() {}
        is_send_sync::<ErrorModel>();
    }

    #[test]
    fn loading_checks_the_format_and_version() {
        let e = ErrorModel::from_json("[1]", "m.json").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.json: not a rehabplan error model (expected \"format\": \"rehabplan-error-model\")"
        );
        let mut v = ErrorModel::embedded().to_value();
        v["version"] = serde_json::json!(1);
        let e = ErrorModel::from_json(&v.to_string(), "m.json").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.json: model version 1 is not supported: this rehabplan reads version 2; refit with `rehabplan fit --out`"
        );
        let mut v = ErrorModel::embedded().to_value();
        v["joints"]["knee"]
            .as_object_mut()
            .unwrap()
            .remove("covariance");
        let e = ErrorModel::from_json(&v.to_string(), "m.json").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("m.json: not a valid version 2 model: missing field `covariance`"),
            "{e}"
        );
        let e = ErrorModel::from_json("{", "m.json").unwrap_err();
        assert!(e.to_string().starts_with("m.json: not JSON: "), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.json");
        std::fs::write(&path, ErrorModel::embedded().to_json()).unwrap();
        let (loaded, embedded) = (ErrorModel::load(&path).unwrap(), ErrorModel::embedded());
        let x = PatientFeatures {
            height_cm: 160.0,
            weight_kg: 80.0,
            n: 7.0,
            distance_mm: 600.0,
        };
        for j in Joint::ALL {
            let (a, b) = (loaded.predict(j, &x), embedded.predict(j, &x));
            assert!((a.mean_pct - b.mean_pct).abs() < 1e-12 && (a.sd_pct - b.sd_pct).abs() < 1e-12);
        }
        assert!(matches!(
            ErrorModel::load(&dir.path().join("none.json")),
            Err(FitsError::Io { .. })
        ));
    }
    /// The embedded model with one edit, loaded: the error message.
    fn refused(edit: impl FnOnce(&mut serde_json::Value)) -> String {
        let mut v = ErrorModel::embedded().to_value();
        edit(&mut v);
        ErrorModel::from_json(&v.to_string(), "m.json")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn inconsistent_content_is_refused_naming_the_field_the_value_and_what_is_allowed() {
        use serde_json::json;
        type Edit = Box<dyn FnOnce(&mut serde_json::Value)>;
        let cases: [(&str, Edit); 12] = [
            (
                "m.json: joints.hip.sigma_pct = 0 is not allowed: the residual sd must be positive",
                Box::new(|v| v["joints"]["hip"]["sigma_pct"] = json!(0.0)),
            ),
            (
                "m.json: joints.knee.sigma_pct = 1e300 is not allowed: must be a finite number of magnitude at most 1e100",
                Box::new(|v| v["joints"]["knee"]["sigma_pct"] = json!(1e300)),
            ),
            (
                "m.json: joints.hip.centred_covariance[2][2] = -1 is not allowed: a variance must be at least 0",
                Box::new(|v| v["joints"]["hip"]["centred_covariance"][2][2] = json!(-1.0)),
            ),
            (
                "m.json: joints.hip.covariance[0][1] = 2 is not allowed: must equal joints.hip.covariance[1][0] = -6.671064386216047 (a covariance matrix is symmetric)",
                Box::new(|v| v["joints"]["hip"]["covariance"][0][1] = json!(2.0)),
            ),
            (
                "m.json: joints.knee.covariance has 4 rows, which is not allowed: it must be 5 × 5 (a row and a column per coefficient)",
                Box::new(|v| {
                    v["joints"]["knee"]["covariance"].as_array_mut().unwrap().pop();
                }),
            ),
            (
                "m.json: joints.hip.centred_covariance[3] has 6 entries, which is not allowed: joints.hip.centred_covariance must be 5 × 5 (a row and a column per coefficient)",
                Box::new(|v| {
                    v["joints"]["hip"]["centred_covariance"][3]
                        .as_array_mut()
                        .unwrap()
                        .push(json!(0.0))
                }),
            ),
            (
                "m.json: joints.hip.dof = 7 is not allowed: must be in [1, 6] (at most the rows the model was fitted on)",
                Box::new(|v| v["joints"]["hip"]["dof"] = json!(7.0)),
            ),
            (
                "m.json: joints.knee.prior.n.sd = -0.5 is not allowed: must be positive, or null for a flat prior",
                Box::new(|v| v["joints"]["knee"]["prior"]["n"]["sd"] = json!(-0.5)),
            ),
            (
                "m.json: joints.hip.centred_coefficients[1] = 1 is not allowed: must equal joints.hip.coefficients.height_cm = -0.526646578832779 (a slope does not depend on the centring)",
                Box::new(|v| v["joints"]["hip"]["centred_coefficients"][1] = json!(1.0)),
            ),
            (
                "m.json: joints.hip.coefficients.bmi is not allowed: the keys of joints.hip.coefficients must be intercept, height_cm, weight_kg, n, distance_mm",
                Box::new(|v| v["joints"]["hip"]["coefficients"]["bmi"] = json!(1.0)),
            ),
            (
                "m.json: features[1] = \"height_cm\" is not allowed: each feature may be listed once",
                Box::new(|v| v["features"][1] = json!("height_cm")),
            ),
            (
                "m.json: rows = 0 is not allowed: a model is fitted on at least 1 row",
                Box::new(|v| v["rows"] = json!(0)),
            ),
        ];
        for (want, edit) in cases {
            assert_eq!(refused(edit), want);
        }
        // Symmetric, variances ≥ 0 and correlations in [−1, 1], yet not a covariance matrix.
        let e = refused(|v| {
            let c = &mut v["joints"]["knee"]["centred_covariance"];
            let (a, b) = (c[1][1].as_f64().unwrap(), c[2][2].as_f64().unwrap());
            let r = 0.99 * (a * b).sqrt();
            for (i, j, x) in [(1, 2, r), (2, 1, r), (1, 3, 0.0), (3, 1, 0.0)] {
                c[i][j] = json!(x);
            }
            let (n, h) = (
                c[3][3].as_f64().unwrap(),
                (a * c[3][3].as_f64().unwrap()).sqrt(),
            );
            let w = (b * n).sqrt();
            for (i, j, x) in [
                (1, 3, 0.99 * h),
                (3, 1, 0.99 * h),
                (2, 3, -0.99 * w),
                (3, 2, -0.99 * w),
            ] {
                c[i][j] = json!(x);
            }
        });
        assert!(
            e.starts_with("m.json: joints.knee.centred_covariance is not allowed: a covariance matrix must be positive semi-definite, and the smallest eigenvalue of its correlation matrix is -"),
            "{e}"
        );
        // The cohort ranges: one per feature, smallest first.
        let e = refused(|v| v["cohort_ranges"]["height_cm"] = json!([190.0, 167.0]));
        assert_eq!(
            e,
            "m.json: cohort_ranges.height_cm = [190, 167] is not allowed: the smallest value must not exceed the largest"
        );
        let e = refused(|v| {
            v["cohort_ranges"]
                .as_object_mut()
                .unwrap()
                .remove("weight_kg");
        });
        assert_eq!(e, "m.json: cohort_ranges.weight_kg is missing");
        // A type error names its place in the file.
        let e = refused(|v| v["joints"]["hip"]["sigma_pct"] = json!("big"));
        assert!(
            e.starts_with("m.json: not a valid version 2 model: invalid type: string \"big\", expected f64 at line 1 column "),
            "{e}"
        );
    }

    #[test]
    fn predictions_never_fall_below_the_residual_scatter() {
        let m = ErrorModel::embedded();
        for j in Joint::ALL {
            for h in [100.0, 175.0, 230.0] {
                let x = PatientFeatures {
                    height_cm: h,
                    weight_kg: 64.0,
                    n: 7.0,
                    distance_mm: 600.0,
                };
                assert!(m.predict(j, &x).sd_pct >= m.sigma_pct(j));
            }
        }
    }
}
