//! The checks of a model file's content, and the model's numbers they yield.
//!
//! Loading checks the content, not only the format: every number finite and at most
//! [`MAX_MODEL_MAGNITUDE`] in magnitude, keys and shapes matching the features, covariances
//! symmetric and positive semi-definite, σ > 0, 1 ≤ dof ≤ rows, raw and centred coefficients
//! consistent. A refusal names the field as a path into the JSON, its value and what is
//! allowed (`joints.hip.sigma_pct = 0 is not allowed: the residual sd must be positive`).

use std::collections::BTreeMap;

use faer::{Mat, Side};

use crate::error::{FitsError, Result};
use crate::features::Feature;
use crate::metrics::{EndRule, Metric};
use crate::model_file::{term_names, JointJson, ModelFile};
use crate::number::show;
use crate::prior::{PriorKind, PriorTerm};
use crate::student_t::two_sided_quantile;

/// Largest magnitude of any number in a model file: far beyond any fitted value (errors are in
/// percent, features in clinical units), small enough that a prediction for any patient stays
/// finite.
pub const MAX_MODEL_MAGNITUDE: f64 = 1e100;

/// Relative tolerance of the consistency checks of a model file (symmetric covariances, the
/// same slopes raw and centred): far above rounding, far below any real edit.
const CONSISTENCY_TOLERANCE: f64 = 1e-6;

/// What a check refuses: the reason, naming the JSON path (the file's name is added by the caller).
type Refusal = std::result::Result<(), String>;

/// What one joint's model needs to predict, as checked.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct JointModel {
    /// Feature means x̄, in feature order.
    pub(crate) centre: Vec<f64>,
    /// Centred coefficients [α + x̄ᵀβ, β…].
    pub(crate) centred: Vec<f64>,
    /// Centred covariance.
    pub(crate) centred_cov: Vec<Vec<f64>>,
    /// Raw coefficients [intercept, slopes…].
    pub(crate) coefficients: Vec<f64>,
    /// Residual sd σ [%].
    pub(crate) sigma_pct: f64,
    /// t₀.₉₇₅ at the model's degrees of freedom.
    pub(crate) t975: f64,
    /// Prior sd of each coefficient (`None`: flat).
    pub(crate) prior_sd: Vec<Option<f64>>,
}

/// A model file's content, checked.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CheckedModel {
    pub(crate) features: Vec<Feature>,
    pub(crate) metric: Metric,
    pub(crate) prior: PriorKind,
    /// (min, max) of each feature over the cohort, in `features` order.
    pub(crate) ranges: Vec<(f64, f64)>,
    /// Hip, then knee.
    pub(crate) joints: [JointModel; 2],
}

/// Reads and checks the model file `text` named `name`.
pub(crate) fn read(text: &str, name: &str) -> Result<(ModelFile, CheckedModel)> {
    let file = ModelFile::parse(text, name)?;
    let checked = check(&file).map_err(|reason| FitsError::ModelFile {
        path: name.to_string(),
        reason,
    })?;
    Ok((file, checked))
}

/// Checks a model file's content; the error names the field (as a path into the JSON:
/// `joints.hip.sigma_pct`), its value and what is allowed.
pub(crate) fn check(file: &ModelFile) -> std::result::Result<CheckedModel, String> {
    let features = check_features(&file.features)?;
    let metric = check_metric(file)?;
    let prior = PriorKind::parse(&file.prior).map_err(|e| e.to_string())?;
    check_input(file)?;
    let feature_names: Vec<String> = features.iter().map(|f| f.as_str().to_string()).collect();
    let ranges = check_ranges(&file.cohort_ranges, &feature_names)?;
    let names = term_names(&features);
    let joint = |j: &JointJson, path: &str| check_joint(j, path, &feature_names, &names, file.rows);
    let joints = [
        joint(&file.joints.hip, "joints.hip")?,
        joint(&file.joints.knee, "joints.knee")?,
    ];
    Ok(CheckedModel {
        features,
        metric,
        prior,
        ranges,
        joints,
    })
}

/// `features`: at least one, each a known feature, none twice.
fn check_features(names: &[String]) -> std::result::Result<Vec<Feature>, String> {
    if names.is_empty() {
        return Err("features = [] is not allowed: the model needs at least one feature".into());
    }
    let mut features = Vec::with_capacity(names.len());
    for (i, s) in names.iter().enumerate() {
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
    Ok(features)
}

/// `metric`: known rules, and the name those rules have.
fn check_metric(file: &ModelFile) -> std::result::Result<Metric, String> {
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
    Ok(metric)
}

/// `rows` ≥ 1 and `input.sha256` a SHA-256 in lowercase hex.
fn check_input(file: &ModelFile) -> Refusal {
    if file.rows == 0 {
        return Err("rows = 0 is not allowed: a model is fitted on at least 1 row".into());
    }
    let sha = &file.input.sha256;
    if !(sha.len() == 64 && sha.bytes().all(|c| matches!(c, b'0'..=b'9' | b'a'..=b'f'))) {
        return Err(format!(
            "input.sha256 = {sha:?} is not allowed: must be 64 lowercase hexadecimal digits"
        ));
    }
    Ok(())
}

/// `cohort_ranges`: one [min, max] per feature, smallest first.
fn check_ranges(
    ranges: &BTreeMap<String, [f64; 2]>,
    feature_names: &[String],
) -> std::result::Result<Vec<(f64, f64)>, String> {
    keyed(ranges, "cohort_ranges", feature_names)?
        .into_iter()
        .zip(feature_names)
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
        .collect()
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

/// The values of `map` in the order of `names` (exactly its keys), each a bounded number.
fn keyed_numbers(
    map: &BTreeMap<String, f64>,
    path: &str,
    names: &[String],
) -> std::result::Result<Vec<f64>, String> {
    let values = keyed(map, path, names)?;
    for (n, &v) in names.iter().zip(&values) {
        number(&format!("{path}.{n}"), v)?;
    }
    Ok(values)
}

/// A k × k covariance matrix: finite, symmetric, variances ≥ 0, correlations in [−1, 1], and
/// when `psd`, positive semi-definite (the smallest eigenvalue of its correlation matrix ≥ −1e-6).
fn covariance(path: &str, m: &[Vec<f64>], k: usize, psd: bool) -> Refusal {
    covariance_shape(path, m, k)?;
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
    covariance_pairs(path, m, k)?;
    if psd {
        positive_semi_definite(path, m, k)?;
    }
    Ok(())
}

/// k rows of k entries.
fn covariance_shape(path: &str, m: &[Vec<f64>], k: usize) -> Refusal {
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
    Ok(())
}

/// Symmetric, and each covariance at most the geometric mean of its two variances.
fn covariance_pairs(path: &str, m: &[Vec<f64>], k: usize) -> Refusal {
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
    Ok(())
}

/// The smallest eigenvalue of the correlation matrix is at least −[`CONSISTENCY_TOLERANCE`].
fn positive_semi_definite(path: &str, m: &[Vec<f64>], k: usize) -> Refusal {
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
    Ok(())
}

/// One joint's model: every number finite and of bounded magnitude, shapes and keys that match
/// the features, covariances that are covariances, σ > 0, 1 ≤ dof ≤ rows, and the centred
/// coefficients consistent with the raw ones.
fn check_joint(
    j: &JointJson,
    path: &str,
    feature_names: &[String],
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
    let coefficients = keyed_numbers(&j.coefficients, &format!("{path}.coefficients"), names)?;
    let centre = keyed_numbers(&j.centre, &format!("{path}.centre"), feature_names)?;
    check_centred_coefficients(j, path, names, &coefficients, &centre)?;
    covariance(&format!("{path}.covariance"), &j.covariance, k, false)?;
    covariance(
        &format!("{path}.centred_covariance"),
        &j.centred_covariance,
        k,
        true,
    )?;
    let (sigma, dof) = check_residuals(j, path, k, rows)?;
    let prior = check_priors(j, path, feature_names, names)?;
    check_diagnostics(j, path)?;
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

/// `centred_coefficients`: one per coefficient, the same slopes as the raw ones, and the
/// intercept the raw model at the centre.
fn check_centred_coefficients(
    j: &JointJson,
    path: &str,
    names: &[String],
    coefficients: &[f64],
    centre: &[f64],
) -> Refusal {
    let k = names.len();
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
    Ok(())
}

/// `sigma_pct` > 0, `dof` in [1, rows], `p_eff` in [0, k]; returns (σ, dof).
fn check_residuals(
    j: &JointJson,
    path: &str,
    k: usize,
    rows: u64,
) -> std::result::Result<(f64, f64), String> {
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
    Ok((sigma, dof))
}

/// `prior`: one term per coefficient with a bounded mean and a positive sd (or null);
/// `effect_source`: `data` or `prior` per feature.
fn check_priors(
    j: &JointJson,
    path: &str,
    feature_names: &[String],
    names: &[String],
) -> std::result::Result<Vec<PriorTerm>, String> {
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
    let sources = keyed(
        &j.effect_source,
        &format!("{path}.effect_source"),
        feature_names,
    )?;
    for (f, s) in sources.iter().zip(feature_names) {
        if f != "data" && f != "prior" {
            return Err(format!(
                "{path}.effect_source.{s} = {f:?} is not allowed: must be data or prior"
            ));
        }
    }
    Ok(prior)
}

/// `diagnostics`: every number bounded (null where a diagnostic does not exist).
fn check_diagnostics(j: &JointJson, path: &str) -> Refusal {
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model_file::EMBEDDED_MODEL_JSON;

    /// The embedded model with one edit, read: the error message.
    fn refused(edit: impl FnOnce(&mut serde_json::Value)) -> String {
        let mut v: serde_json::Value = serde_json::from_str(EMBEDDED_MODEL_JSON).unwrap();
        edit(&mut v);
        read(&v.to_string(), "m.json").unwrap_err().to_string()
    }

    #[test]
    fn the_embedded_model_passes() {
        let (_, m) = read(EMBEDDED_MODEL_JSON, "embedded").unwrap();
        assert_eq!(m.features, Feature::DEFAULT.to_vec());
        assert_eq!(m.metric, Metric::PAPER);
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
    }
}
