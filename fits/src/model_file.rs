//! The fitted error models as a value ([`ErrorModel`]) and as a versioned JSON file.
//!
//! A model file holds, per joint, the posterior mean and covariance of the coefficients (raw
//! and centred at the cohort's feature means, the latter for accurate predictions), the
//! residual σ and its degrees of freedom, the prior of every coefficient, the diagnostics, and
//! for the whole file the feature names, the metric, the prior profile, the row counts and the
//! input's SHA-256. The embedded default model is the fit of the article's cohort with the
//! default settings (`data/paper_model.json`; a unit test checks it against a fresh fit).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{FitsError, Result};
use crate::features::{Feature, Joint, PatientFeatures};
use crate::job::CohortFit;
use crate::metrics::{EndRule, Metric};
use crate::prior::{PriorKind, PriorTerm};
use crate::regression::Posterior;
use crate::student_t::two_sided_quantile;

/// The `format` field of every model file.
pub const MODEL_FORMAT: &str = "rehabplan-error-model";
/// The schema version this crate writes and reads.
pub const MODEL_VERSION: u64 = 1;
/// The embedded default model: the fit of the article's cohort with the default settings.
pub const EMBEDDED_MODEL_JSON: &str = include_str!("../data/paper_model.json");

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
        let file: ModelFile = serde_json::from_value(value)
            .map_err(|e| bad(format!("not a valid version {MODEL_VERSION} model: {e}")))?;
        ErrorModel::from_file(file, name)
    }

    fn from_file(file: ModelFile, name: &str) -> Result<ErrorModel> {
        let bad = |reason: String| FitsError::ModelFile {
            path: name.to_string(),
            reason,
        };
        let features = file
            .features
            .iter()
            .map(|s| s.parse::<Feature>().map_err(|e| bad(e.to_string())))
            .collect::<Result<Vec<_>>>()?;
        if features.is_empty() {
            return Err(bad("the model has no features".to_string()));
        }
        let rule = |s: &str| {
            s.parse::<EndRule>()
                .map_err(|_| bad(format!("unknown metric rule {s:?}")))
        };
        let metric = Metric {
            hip: rule(&file.metric.hip)?,
            knee: rule(&file.metric.knee)?,
        };
        let prior = PriorKind::parse(&file.prior).map_err(|e| bad(e.to_string()))?;
        let names = term_names(&features);
        let k = names.len();
        let joint = |j: &JointJson, which: &str| -> Result<JointModel> {
            let bad = |what: &str| bad(format!("{which}: {what}"));
            let square = |m: &Vec<Vec<f64>>| m.len() == k && m.iter().all(|r| r.len() == k);
            if j.covariance_order != names {
                return Err(bad("covariance_order does not match the features"));
            }
            if !square(&j.covariance)
                || !square(&j.centred_covariance)
                || j.centred_coefficients.len() != k
            {
                return Err(bad(&format!(
                    "the coefficients and covariances must have {k} entries per side"
                )));
            }
            let coefficients = names
                .iter()
                .map(|n| {
                    j.coefficients
                        .get(n)
                        .copied()
                        .ok_or_else(|| bad(&format!("coefficient {n} is missing")))
                })
                .collect::<Result<Vec<f64>>>()?;
            let centre = features
                .iter()
                .map(|f| {
                    j.centre
                        .get(f.as_str())
                        .copied()
                        .ok_or_else(|| bad(&format!("centre of {} is missing", f.as_str())))
                })
                .collect::<Result<Vec<f64>>>()?;
            let prior_sd = names
                .iter()
                .map(|n| {
                    j.prior
                        .get(n)
                        .map(|p| p.sd)
                        .ok_or_else(|| bad(&format!("prior of {n} is missing")))
                })
                .collect::<Result<Vec<_>>>()?;
            let finite = coefficients
                .iter()
                .chain(&centre)
                .chain(&j.centred_coefficients)
                .all(|v| v.is_finite())
                && j.centred_covariance.iter().flatten().all(|v| v.is_finite());
            if !finite {
                return Err(bad("a coefficient or covariance is not a finite number"));
            }
            if !(j.sigma_pct.is_finite() && j.sigma_pct > 0.0 && j.dof >= 1.0) {
                return Err(bad("sigma_pct must be positive and dof at least 1"));
            }
            Ok(JointModel {
                centre,
                centred: j.centred_coefficients.clone(),
                centred_cov: j.centred_covariance.clone(),
                coefficients,
                sigma_pct: j.sigma_pct,
                t975: two_sided_quantile(0.05, j.dof),
                prior_sd,
            })
        };
        let joints = [
            joint(&file.joints.hip, "hip")?,
            joint(&file.joints.knee, "knee")?,
        ];
        Ok(ErrorModel {
            file,
            features,
            metric,
            prior,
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
        let mut var = m.sigma_pct * m.sigma_pct;
        for a in 0..k {
            for b in 0..k {
                var += v[a] * m.centred_cov[a][b] * v[b];
            }
        }
        let sd = var.max(0.0).sqrt();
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
        v["version"] = serde_json::json!(2);
        let e = ErrorModel::from_json(&v.to_string(), "m.json").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.json: model version 2 is not supported: this rehabplan reads version 1; refit with `rehabplan fit --out`"
        );
        let mut v = ErrorModel::embedded().to_value();
        v["joints"]["knee"]
            .as_object_mut()
            .unwrap()
            .remove("covariance");
        let e = ErrorModel::from_json(&v.to_string(), "m.json").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("m.json: not a valid version 1 model: missing field `covariance`"),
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
}
