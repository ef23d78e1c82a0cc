//! The on-disk schema of an error-model file: versioned JSON.
//!
//! A model file holds, per joint, the posterior mean and covariance of the coefficients (raw
//! and centred at the cohort's feature means, the latter for accurate predictions), the
//! residual σ and its degrees of freedom, the prior of every coefficient, the diagnostics, and
//! for the whole file the feature names, the metric, the prior profile, the row counts, the
//! range of every feature over the cohort (so that a prediction can tell it extrapolates) and
//! the input's SHA-256. `format` is always [`MODEL_FORMAT`]; `version` is [`MODEL_VERSION`].
//!
//! This file only reads and writes the JSON; [`crate::model_check`] checks its content and
//! [`crate::error_model`] is the model as a value.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{FitsError, Result};
use crate::features::Feature;
use crate::job::CohortFit;
use crate::prior::PriorTerm;
use crate::regression::Posterior;
use crate::stats::feature_column;

/// The `format` field of every model file.
pub const MODEL_FORMAT: &str = "rehabplan-error-model";
/// The schema version this crate writes and reads.
/// Version 2 added `cohort_ranges`.
pub const MODEL_VERSION: u64 = 2;
/// The embedded default model: the fit of the article's cohort with the default settings
/// (`data/paper_model.json`; a unit test of [`crate::error_model`] checks it against a fresh fit).
pub const EMBEDDED_MODEL_JSON: &str = include_str!("../data/paper_model.json");

/// The name of the intercept among the coefficients.
pub(crate) const INTERCEPT: &str = "intercept";

/// `metric`: the name and the rule of each joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct MetricJson {
    pub(crate) name: String,
    pub(crate) hip: String,
    pub(crate) knee: String,
}

/// `input`: what the model was fitted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct InputJson {
    pub(crate) source: String,
    pub(crate) sha256: String,
    pub(crate) bytes: u64,
}

/// `joints.*.diagnostics`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct DiagnosticsJson {
    pub(crate) condition_number: Option<f64>,
    pub(crate) vif: BTreeMap<String, Option<f64>>,
    pub(crate) constant_features: Vec<String>,
    pub(crate) rmse_pct: f64,
    pub(crate) loo_rmse_pct: Option<f64>,
    pub(crate) loo_method: String,
}

/// `joints.hip`, `joints.knee`: one joint's posterior.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct JointJson {
    pub(crate) coefficients: BTreeMap<String, f64>,
    pub(crate) covariance_order: Vec<String>,
    pub(crate) covariance: Vec<Vec<f64>>,
    pub(crate) sigma_pct: f64,
    pub(crate) dof: f64,
    pub(crate) p_eff: f64,
    pub(crate) centre: BTreeMap<String, f64>,
    pub(crate) centred_coefficients: Vec<f64>,
    pub(crate) centred_covariance: Vec<Vec<f64>>,
    pub(crate) prior: BTreeMap<String, PriorTerm>,
    pub(crate) effect_source: BTreeMap<String, String>,
    pub(crate) diagnostics: DiagnosticsJson,
}

/// `joints`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct JointsJson {
    pub(crate) hip: JointJson,
    pub(crate) knee: JointJson,
}

/// The whole file, field for field (key order as written).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct ModelFile {
    pub(crate) format: String,
    pub(crate) version: u64,
    pub(crate) created_by: String,
    pub(crate) features: Vec<String>,
    pub(crate) metric: MetricJson,
    pub(crate) prior: String,
    pub(crate) rows: u64,
    pub(crate) rejected: u64,
    pub(crate) input: InputJson,
    /// [min, max] of each feature over the rows fitted.
    pub(crate) cohort_ranges: BTreeMap<String, [f64; 2]>,
    pub(crate) joints: JointsJson,
}

/// `intercept`, then the features' names: the coefficients' keys and order.
pub(crate) fn term_names(features: &[Feature]) -> Vec<String> {
    std::iter::once(INTERCEPT.to_string())
        .chain(features.iter().map(|f| f.as_str().to_string()))
        .collect()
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
            .map(|&f| {
                let s = p.effect_source(f);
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

impl ModelFile {
    /// The file of a finished job.
    pub(crate) fn from_fit(fit: &CohortFit) -> ModelFile {
        let o = &fit.options;
        ModelFile {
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
        }
    }

    /// Reads the JSON text of a model file named `name` (for messages): JSON, the right
    /// `format` and `version`, every field of the right type. The content is not checked here.
    pub(crate) fn parse(text: &str, name: &str) -> Result<ModelFile> {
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
        serde_json::from_str(text)
            .map_err(|e| bad(format!("not a valid version {MODEL_VERSION} model: {e}")))
    }

    /// The file as pretty JSON, with a final newline.
    pub(crate) fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("serialisable");
        s.push('\n');
        s
    }

    /// The file as a JSON value.
    pub(crate) fn to_value(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("serialisable")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_err(text: &str) -> String {
        ModelFile::parse(text, "m.json").unwrap_err().to_string()
    }

    fn embedded() -> serde_json::Value {
        serde_json::from_str(EMBEDDED_MODEL_JSON).unwrap()
    }

    #[test]
    fn reading_checks_the_format_the_version_and_the_types() {
        assert_eq!(
            parse_err("[1]"),
            "m.json: not a rehabplan error model (expected \"format\": \"rehabplan-error-model\")"
        );
        let mut v = embedded();
        v["version"] = serde_json::json!(1);
        assert_eq!(
            parse_err(&v.to_string()),
            "m.json: model version 1 is not supported: this rehabplan reads version 2; refit with `rehabplan fit --out`"
        );
        let mut v = embedded();
        v["joints"]["knee"]
            .as_object_mut()
            .unwrap()
            .remove("covariance");
        let e = parse_err(&v.to_string());
        assert!(
            e.starts_with("m.json: not a valid version 2 model: missing field `covariance`"),
            "{e}"
        );
        assert!(parse_err("{").starts_with("m.json: not JSON: "));
        // A type error names its place in the file.
        let mut v = embedded();
        v["joints"]["hip"]["sigma_pct"] = serde_json::json!("big");
        let e = parse_err(&v.to_string());
        assert!(
            e.starts_with("m.json: not a valid version 2 model: invalid type: string \"big\", expected f64 at line 1 column "),
            "{e}"
        );
    }

    #[test]
    fn the_embedded_file_reads_back_to_the_same_value() {
        // Same value as serde_json reads it; not the same text: serde_json's default float
        // parser is not correctly rounded, so the last digit of a few numbers moves.
        let file = ModelFile::parse(EMBEDDED_MODEL_JSON, "embedded").unwrap();
        assert_eq!(file.to_value(), embedded());
    }
}
