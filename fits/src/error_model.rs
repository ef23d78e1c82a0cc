//! The fitted error models of both joints as a value ([`ErrorModel`]): predictions, where each
//! effect comes from, the cohort's ranges.
//!
//! A model is built from a finished job ([`ErrorModel::from_fit`]) or read from a model file
//! ([`crate::model_file`], checked by [`crate::model_check`]). The embedded default model is
//! the fit of the article's cohort with the default settings; a unit test checks it against a
//! fresh fit.

use std::path::Path;

use crate::error::{FitsError, Result};
use crate::features::{Feature, Joint, PatientFeatures};
use crate::job::CohortFit;
use crate::metrics::Metric;
use crate::model_check::{check, read, JointModel};
use crate::model_file::{ModelFile, EMBEDDED_MODEL_JSON};
use crate::prior::{EffectSource, PriorKind};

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

/// The largest model file read (a fitted model is a few kB).
pub const MAX_MODEL_FILE_BYTES: u64 = 1 << 20;

impl ErrorModel {
    /// The model of a finished job.
    pub fn from_fit(fit: &CohortFit) -> ErrorModel {
        let file = ModelFile::from_fit(fit);
        let checked = check(&file).expect("a fresh fit is a valid model");
        ErrorModel::new(file, checked)
    }

    fn new(file: ModelFile, c: crate::model_check::CheckedModel) -> ErrorModel {
        ErrorModel {
            file,
            features: c.features,
            metric: c.metric,
            prior: c.prior,
            ranges: c.ranges,
            joints: c.joints,
        }
    }

    /// The fit of the article's cohort with the default settings (compiled in), read once: every
    /// default request holds it (a batch row's parse of the JSON was 3.7 % of its plan).
    pub fn embedded() -> ErrorModel {
        static EMBEDDED: std::sync::OnceLock<ErrorModel> = std::sync::OnceLock::new();
        EMBEDDED
            .get_or_init(|| {
                ErrorModel::from_json(EMBEDDED_MODEL_JSON, "embedded model")
                    .expect("the embedded model is valid")
            })
            .clone()
    }

    /// Reads a model file written by `rehabplan fit --out`.
    pub fn load(path: &Path) -> Result<ErrorModel> {
        use crate::text_file::{read_text_file, TextFileError};
        let name = path.display().to_string();
        let bad = |reason: String| FitsError::ModelFile {
            path: name.clone(),
            reason,
        };
        let text = read_text_file(path, MAX_MODEL_FILE_BYTES).map_err(|e| match e {
            TextFileError::Io(e) => e,
            TextFileError::TooLarge => bad(format!(
                "larger than {} MiB: not a model file written by rehabplan fit (those are a few kB)",
                MAX_MODEL_FILE_BYTES >> 20
            )),
            TextFileError::NotText => {
                bad("not UTF-8 text: not a model file written by rehabplan fit".to_string())
            }
        })?;
        ErrorModel::from_json(&text, &name)
    }

    /// Parses a model from JSON text; `name` is used in messages.
    pub fn from_json(text: &str, name: &str) -> Result<ErrorModel> {
        let (file, checked) = read(text, name)?;
        Ok(ErrorModel::new(file, checked))
    }

    /// The model as pretty JSON (the model file's content).
    pub fn to_json(&self) -> String {
        self.file.to_json()
    }

    /// The model as a JSON value.
    pub fn to_value(&self) -> serde_json::Value {
        self.file.to_value()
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

    /// The predicted mean error of `joint` for patient `x` [%]: [`ErrorModel::predict`]'s, to
    /// the bit, without its spread (for a planner that ranks many settings by it).
    pub fn predict_mean(&self, joint: Joint, x: &PatientFeatures) -> f64 {
        let m = &self.joints[joint.index()];
        self.design_row(joint, x)
            .zip(&m.centred)
            .map(|(a, b)| a * b)
            .sum()
    }

    /// `x`'s row of `joint`'s centred design: 1, then each feature less its centre.
    fn design_row<'a>(
        &'a self,
        joint: Joint,
        x: &'a PatientFeatures,
    ) -> impl Iterator<Item = f64> + 'a {
        let m = &self.joints[joint.index()];
        std::iter::once(1.0).chain(
            self.features
                .iter()
                .zip(&m.centre)
                .map(|(f, c)| x.value(*f) - c),
        )
    }

    /// The predicted error of `joint` for patient `x`.
    pub fn predict(&self, joint: Joint, x: &PatientFeatures) -> Prediction {
        let m = &self.joints[joint.index()];
        let k = self.features.len() + 1;
        let v: Vec<f64> = self.design_row(joint, x).collect();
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

    /// How much `joint`'s predicted mean error [percentage points] changes when feature `f` of
    /// patient `x` moves by `delta` (in `f`'s unit): predict(x with f + delta) − predict(x).
    /// `None` for [`Feature::Bmi`], which follows from height and weight and cannot move alone.
    pub fn mean_change_pct(
        &self,
        joint: Joint,
        x: &PatientFeatures,
        f: Feature,
        delta: f64,
    ) -> Option<f64> {
        let moved = x.with_value(f, x.value(f) + delta)?;
        Some(self.predict(joint, &moved).mean_pct - self.predict(joint, x).mean_pct)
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

    /// Whether the slope of `f` comes from the data or from its prior (see
    /// [`EffectSource::of`]).
    pub fn effect_source(&self, joint: Joint, f: Feature) -> EffectSource {
        match self.slot(f) {
            None => EffectSource::Absent,
            Some(i) => {
                let m = &self.joints[joint.index()];
                EffectSource::of(m.prior_sd[i], m.centred_cov[i][i])
            }
        }
    }

    /// True when the data taught the effect of `f` in at least one joint's model (so that a
    /// patient outside the cohort's range of `f` extrapolates the fit).
    pub fn learnt_from_data(&self, f: Feature) -> bool {
        Joint::ALL
            .iter()
            .any(|&j| self.effect_source(j, f) == EffectSource::Data)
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
        assert!(m.learnt_from_data(Feature::HeightCm));
        assert!(!m.learnt_from_data(Feature::DistanceMm));
        assert!(!m.learnt_from_data(Feature::Bmi));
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
        let change = m
            .mean_change_pct(Joint::Hip, &x, Feature::DistanceMm, -50.0)
            .unwrap();
        assert_eq!(
            change.to_bits(),
            (closer.mean_pct - p.mean_pct).to_bits(),
            "the same two predictions"
        );
        assert!(m
            .mean_change_pct(Joint::Hip, &x, Feature::Bmi, 1.0)
            .is_none());
        fn is_send_sync<T: Send + Sync>() {}
        is_send_sync::<ErrorModel>();
    }

    #[test]
    fn a_loaded_file_predicts_like_the_embedded_model() {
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
