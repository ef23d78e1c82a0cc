//! The fit-statistics file: a cohort's sufficient statistics computed elsewhere (the Spark job
//! in `fits/spark/`), finished into the error models by `rehabplan fit --stats FILE`.
//!
//! The contract is the [`Moments`] of the rows used, over
//! z = (height_cm, weight_kg, bmi, n, distance_mm, hip_err_pct, knee_err_pct) with the errors
//! computed under `metric`: the count N, the mean z̄, the centred co-moments
//! C = Σ (z − z̄)(z − z̄)ᵀ, and each column's min and max. They are the fit's
//! (N, XᵀX, Xᵀy, yᵀy) of any feature set with an intercept, in centred form:
//! XᵀX = [[N, N x̄ᵀ], [N x̄, C_xx + N x̄ x̄ᵀ]], Xᵀy = [N ȳ, c_xy + N x̄ ȳ], yᵀy = c_yy + N ȳ² —
//! centred, because raw sums of products of distance_mm ≈ 580 lose the digits a 1e-9 fit needs.
//! Spark computes C with its one-pass, mergeable `covar_pop` (C = N · covar_pop), the same
//! pairwise rule as [`Moments::merge`].
//!
//! ```json
//! {
//!   "format": "rehabplan-fit-stats",
//!   "version": 1,
//!   "created_by": "rehabplan-spark 0.1.0 (Spark 4.0.1)",
//!   "input": { "source": "cohort.parquet", "sha256": "…64 hex…", "bytes": 123456 },
//!   "metric": "paper",
//!   "columns": ["height_cm", "weight_kg", "bmi", "n", "distance_mm", "hip_err_pct", "knee_err_pct"],
//!   "rows": 1000000, "rejected": 12, "disagreements": 0,
//!   "mean": [7 numbers], "comoment": [7 rows of 7 numbers], "min": [7 numbers], "max": [7 numbers]
//! }
//! ```
//!
//! Other keys (the job's `tiers`, `spark`, `rejects_file`) are information and ignored here.
//! [`StatsFile::parse`] refuses a file whose `format` or `version` is not this one, a
//! missing or mistyped field, and content a fit cannot use, naming the field
//! (`comoment[2][4] = NaN is not allowed: must be a finite number`).

use serde::{Deserialize, Serialize};

use crate::error::{FitsError, Result};
use crate::job::{fit_models, CohortFit, FitOptions, UNIVARIATE_FEATURES};
use crate::metrics::Metric;
use crate::number::show;
use crate::regression::univariate;
use crate::stats::{Moments, DIM};
use crate::Joint;

/// The `format` field of every fit-statistics file.
pub const STATS_FORMAT: &str = "rehabplan-fit-stats";
/// The schema version this crate reads and writes.
pub const STATS_VERSION: u64 = 1;
/// The names of z's columns, in the order of every array of the file.
pub const STATS_COLUMNS: [&str; DIM] = [
    "height_cm",
    "weight_kg",
    "bmi",
    "n",
    "distance_mm",
    "hip_err_pct",
    "knee_err_pct",
];
/// Largest fit-statistics file read [bytes] (a real one is about 3 KB).
pub const MAX_STATS_FILE_BYTES: u64 = 1 << 20;

/// `input`: what the statistics were computed from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatsInput {
    /// The input as the job was given it (a file, a folder, a URI).
    pub source: String,
    /// SHA-256 (lowercase hex) of the input: of its bytes for one file, else of the
    /// `sha256sum`-style listing of its files (see the Spark job's README section).
    pub sha256: String,
    /// Size of the input [bytes].
    pub bytes: u64,
}

/// A fit-statistics file, read and checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatsFile {
    /// Always [`STATS_FORMAT`].
    pub format: String,
    /// Always [`STATS_VERSION`].
    pub version: u64,
    /// The program that wrote the file.
    pub created_by: String,
    /// The input.
    pub input: StatsInput,
    /// The error metric the errors were computed with (`paper`, `worst`, `hip=mean,knee=worst`).
    pub metric: String,
    /// Always [`STATS_COLUMNS`].
    pub columns: Vec<String>,
    /// Rows used, N ≥ 1.
    pub rows: u64,
    /// Rows rejected (written by the job to its rejects file with the reason).
    pub rejected: u64,
    /// Stated errors (`hip_err_pct`, `knee_err_pct`) that disagree with the computed ones.
    pub disagreements: u64,
    /// z̄.
    pub mean: Vec<f64>,
    /// C = Σ (z − z̄)(z − z̄)ᵀ, 7 rows of 7, symmetric.
    pub comoment: Vec<Vec<f64>>,
    /// Smallest value of each column.
    pub min: Vec<f64>,
    /// Largest value of each column.
    pub max: Vec<f64>,
}

impl StatsFile {
    /// The file of statistics `m` (computed with `metric`) of `input`.
    pub fn from_moments(
        m: &Moments,
        metric: Metric,
        input: StatsInput,
        rejected: u64,
        disagreements: u64,
    ) -> StatsFile {
        StatsFile {
            format: STATS_FORMAT.to_string(),
            version: STATS_VERSION,
            created_by: format!("rehabplan-fits {}", env!("CARGO_PKG_VERSION")),
            input,
            metric: metric.name(),
            columns: STATS_COLUMNS.map(str::to_string).to_vec(),
            rows: m.count,
            rejected,
            disagreements,
            mean: m.mean.to_vec(),
            comoment: m.comoment.iter().map(|r| r.to_vec()).collect(),
            min: m.min.to_vec(),
            max: m.max.to_vec(),
        }
    }

    /// Reads and checks the JSON text of a fit-statistics file named `name` (for messages).
    pub fn parse(text: &str, name: &str) -> Result<StatsFile> {
        let bad = |reason: String| FitsError::StatsFile {
            path: name.to_string(),
            reason,
        };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(format!("not JSON: {e}")))?;
        if value.get("format").and_then(|v| v.as_str()) != Some(STATS_FORMAT) {
            return Err(bad(format!(
                "not a rehabplan fit-statistics file (expected \"format\": \"{STATS_FORMAT}\")"
            )));
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(STATS_VERSION) => {}
            Some(v) => {
                return Err(bad(format!(
                    "version = {v} is not supported: this rehabplan reads version {STATS_VERSION}"
                )))
            }
            None => return Err(bad("version is missing or not a whole number".to_string())),
        }
        drop(value);
        let file: StatsFile = serde_json::from_str(text)
            .map_err(|e| bad(format!("not a valid version {STATS_VERSION} file: {e}")))?;
        file.check().map_err(bad)?;
        Ok(file)
    }

    /// Reads and checks the fit-statistics file at `path`.
    pub fn load(path: &std::path::Path) -> Result<StatsFile> {
        use crate::text_file::{read_text_file, TextFileError};
        let name = path.display().to_string();
        let bad = |reason: String| FitsError::StatsFile {
            path: name.clone(),
            reason,
        };
        let text = read_text_file(path, MAX_STATS_FILE_BYTES).map_err(|e| match e {
            TextFileError::Io(e) => e,
            TextFileError::TooLarge => bad(format!(
                "larger than {MAX_STATS_FILE_BYTES} bytes: not a fit-statistics file"
            )),
            TextFileError::NotText => bad("not UTF-8 text: not a fit-statistics file".to_string()),
        })?;
        StatsFile::parse(&text, &name)
    }

    /// The content checks; the reason names the field.
    fn check(&self) -> std::result::Result<(), String> {
        if self.columns != STATS_COLUMNS {
            return Err(format!(
                "columns = {:?} is not allowed: must be {:?}",
                self.columns, STATS_COLUMNS
            ));
        }
        Metric::parse(&self.metric).map_err(|e| e.to_string())?;
        let sha = &self.input.sha256;
        if !(sha.len() == 64 && sha.bytes().all(|c| matches!(c, b'0'..=b'9' | b'a'..=b'f'))) {
            return Err(format!(
                "input.sha256 = {sha:?} is not allowed: must be 64 lowercase hexadecimal digits"
            ));
        }
        if self.rows == 0 {
            return Err(
                "rows = 0 is not allowed: must be at least 1 (the job found no usable row)"
                    .to_string(),
            );
        }
        for (field, v) in [("mean", &self.mean), ("min", &self.min), ("max", &self.max)] {
            vector(field, v)?;
        }
        if self.comoment.len() != DIM {
            return Err(format!(
                "comoment has {} rows: must have {DIM}",
                self.comoment.len()
            ));
        }
        for (a, row) in self.comoment.iter().enumerate() {
            if row.len() != DIM {
                return Err(format!(
                    "comoment[{a}] has {} numbers: must have {DIM}",
                    row.len()
                ));
            }
            for (b, &v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(format!(
                        "comoment[{a}][{b}] = {} is not allowed: must be a finite number",
                        show(v)
                    ));
                }
            }
        }
        for a in 0..DIM {
            let name = STATS_COLUMNS[a];
            if self.min[a] > self.max[a] {
                return Err(format!(
                    "min[{a}] = {} is not allowed: must be at most max[{a}] = {} ({name})",
                    show(self.min[a]),
                    show(self.max[a])
                ));
            }
            let slack = 1e-9 * self.max[a].abs().max(self.min[a].abs()).max(1.0);
            if self.mean[a] < self.min[a] - slack || self.mean[a] > self.max[a] + slack {
                return Err(format!(
                    "mean[{a}] = {} is not allowed: must be within min[{a}]..max[{a}] = {}..{} ({name})",
                    show(self.mean[a]),
                    show(self.min[a]),
                    show(self.max[a])
                ));
            }
            let c = self.comoment[a][a];
            if c < 0.0 {
                return Err(format!(
                    "comoment[{a}][{a}] = {} is not allowed: must be at least 0 (a sum of squares, {name})",
                    show(c)
                ));
            }
            for b in 0..a {
                let (x, y) = (self.comoment[a][b], self.comoment[b][a]);
                let scale = (self.comoment[a][a] * self.comoment[b][b]).sqrt();
                if (x - y).abs() > 1e-9 * scale.max(f64::MIN_POSITIVE) {
                    return Err(format!(
                        "comoment[{a}][{b}] = {} is not allowed: must equal comoment[{b}][{a}] = {} (the matrix is symmetric)",
                        show(x),
                        show(y)
                    ));
                }
                // Cauchy–Schwarz: a co-moment is at most the geometric mean of the two sums of
                // squares (with room for rounding).
                if x.abs() > scale * (1.0 + 1e-9) + 1e-300 {
                    return Err(format!(
                        "comoment[{a}][{b}] = {} is not allowed: must be at most sqrt(comoment[{a}][{a}] * comoment[{b}][{b}]) = {} in size",
                        show(x),
                        show(scale)
                    ));
                }
            }
        }
        Ok(())
    }

    /// The error metric of the file.
    pub fn metric(&self) -> Metric {
        Metric::parse(&self.metric).expect("checked when read")
    }

    /// The statistics as [`Moments`].
    pub fn moments(&self) -> Moments {
        let mut m = Moments {
            count: self.rows,
            ..Moments::default()
        };
        for a in 0..DIM {
            m.mean[a] = self.mean[a];
            m.min[a] = self.min[a];
            m.max[a] = self.max[a];
            for b in 0..DIM {
                m.comoment[a][b] = self.comoment[a][b];
            }
        }
        m
    }

    /// Finishes the fit: the univariate fits and the multivariate models with `opts`' features
    /// and prior, as [`crate::fit_reader`] fits the same rows. `opts.metric` must be the
    /// file's (the errors were computed with it); [`StatsFile::metric`] gives it. The result
    /// lists no subjects (the rows are not in the file), and its leave-one-out RMSE is the
    /// GCV approximation whatever the row count.
    pub fn fit(&self, opts: &FitOptions) -> Result<CohortFit> {
        opts.validate()?;
        let metric = self.metric();
        if opts.metric != metric {
            return Err(FitsError::Invalid {
                field: "metric",
                value: opts.metric.name(),
                allowed: format!(
                    "must be the statistics' own metric, {}: the errors were computed with it",
                    metric.name()
                ),
            });
        }
        let moments = self.moments();
        let univariate =
            Joint::ALL.map(|j| UNIVARIATE_FEATURES.map(|f| univariate(&moments, j, f)));
        let posteriors = fit_models(&moments, opts, None)?;
        Ok(CohortFit {
            source: self.input.source.clone(),
            sha256: self.input.sha256.clone(),
            bytes: self.input.bytes,
            rows: self.rows,
            rejected: self.rejected,
            options: opts.clone(),
            notes: vec![format!(
                "statistics computed by {} (no per-row listing)",
                self.created_by
            )],
            subjects: Vec::new(),
            disagreements: Vec::new(),
            disagreement_count: self.disagreements,
            moments,
            univariate,
            posteriors,
        })
    }

    /// The file as pretty JSON, with a final newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("serialisable");
        s.push('\n');
        s
    }
}

/// A 7-number array of finite numbers.
fn vector(field: &str, v: &[f64]) -> std::result::Result<(), String> {
    if v.len() != DIM {
        return Err(format!("{field} has {} numbers: must have {DIM}", v.len()));
    }
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(format!(
            "{field}[{i}] = {} is not allowed: must be a finite number",
            show(v[i])
        )),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::{fit_reader, Quiet};

    const H: &str = "subject,height_cm,weight_kg,n,distance_mm,hip_exp_min,hip_exp_max,knee_exp_min,knee_exp_max,hip_sim_min,hip_sim_max,knee_sim_min,knee_sim_max";

    fn cohort() -> String {
        let mut s = format!("{H}\n");
        for i in 0..400 {
            let x = i as f64;
            s += &format!(
                "{i},{},{},{},{},{},{},{},{},80.02,99.98,70.5,109.0\n",
                150.0 + (x * 7.3) % 45.0,
                50.0 + (x * 3.1) % 40.0,
                3.0 + (x * 0.7) % 4.0,
                540.0 + (x * 11.0) % 80.0,
                76.0 + (x * 0.37) % 5.0,
                104.0 + (x * 1.3) % 9.0,
                70.0 + (x * 0.9) % 12.0,
                102.0 + (x * 0.53) % 9.0,
            );
        }
        s
    }

    fn input() -> StatsInput {
        StatsInput {
            source: "c.csv".into(),
            sha256: "0".repeat(64),
            bytes: 1,
        }
    }

    fn file_of(fit: &CohortFit) -> StatsFile {
        StatsFile::from_moments(&fit.moments, fit.options.metric, input(), fit.rejected, 0)
    }

    #[test]
    fn a_file_round_trips_and_fits_like_the_rows() {
        let fit = cohort_fit();
        let file = file_of(&fit);
        let back = StatsFile::parse(&file.to_json(), "s.json").unwrap();
        // the same numbers, but for the last bit serde_json's float parser may move
        let m = back.moments();
        assert_eq!(m.count, fit.moments.count);
        for a in 0..DIM {
            assert!((m.mean[a] - fit.moments.mean[a]).abs() <= 1e-15 * m.mean[a].abs());
            for b in 0..DIM {
                let (x, y) = (m.comoment[a][b], fit.moments.comoment[a][b]);
                assert!((x - y).abs() <= 1e-15 * x.abs(), "{x} vs {y}");
            }
        }
        let again = back.fit(&FitOptions::default()).unwrap();
        assert_eq!(again.rows, fit.rows);
        for j in 0..2 {
            let (a, b) = (&fit.posteriors[j], &again.posteriors[j]);
            for (x, y) in a.coefficients.iter().zip(&b.coefficients) {
                assert!((x - y).abs() <= 1e-12 * x.abs().max(1e-300), "{x} vs {y}");
            }
            assert!((a.sigma_pct - b.sigma_pct).abs() <= 1e-12 * a.sigma_pct);
        }
        assert_eq!(again.posteriors[0].diagnostics.loo_method, "gcv");
        assert_eq!(again.univariate, fit.univariate);
        let worst = FitOptions {
            metric: Metric::parse("worst").unwrap(),
            ..FitOptions::default()
        };
        assert_eq!(
            back.fit(&worst).unwrap_err().to_string(),
            "metric = \"worst\" is not allowed: must be the statistics' own metric, paper: the errors were computed with it"
        );
    }

    fn err_with(edit: impl Fn(&mut serde_json::Value)) -> String {
        let fit = cohort_fit();
        let mut v = serde_json::to_value(file_of(&fit)).unwrap();
        edit(&mut v);
        StatsFile::parse(&v.to_string(), "s.json")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn each_bad_field_is_named() {
        use serde_json::json;
        assert_eq!(
            StatsFile::parse("{", "s.json").unwrap_err().to_string(),
            "s.json: not JSON: EOF while parsing an object at line 1 column 1"
        );
        assert_eq!(
            err_with(|v| v["format"] = json!("rehabplan-error-model")),
            "s.json: not a rehabplan fit-statistics file (expected \"format\": \"rehabplan-fit-stats\")"
        );
        assert_eq!(
            err_with(|v| v["version"] = json!(2)),
            "s.json: version = 2 is not supported: this rehabplan reads version 1"
        );
        assert_eq!(
            err_with(|v| v["version"] = json!("1")),
            "s.json: version is missing or not a whole number"
        );
        assert!(err_with(|v| {
            v.as_object_mut().unwrap().remove("comoment");
        })
        .starts_with("s.json: not a valid version 1 file: missing field `comoment`"));
        assert_eq!(
            err_with(|v| v["rows"] = json!(0)),
            "s.json: rows = 0 is not allowed: must be at least 1 (the job found no usable row)"
        );
        assert_eq!(
            err_with(|v| v["metric"] = json!("best")),
            "s.json: metric = \"best\" is not allowed: must be paper, one of mean, max-end, min-end, worst (both joints), or hip=RULE,knee=RULE"
        );
        assert_eq!(
            err_with(|v| v["input"]["sha256"] = json!("abc")),
            "s.json: input.sha256 = \"abc\" is not allowed: must be 64 lowercase hexadecimal digits"
        );
        assert_eq!(
            err_with(|v| v["columns"][0] = json!("height")),
            "s.json: columns = [\"height\", \"weight_kg\", \"bmi\", \"n\", \"distance_mm\", \"hip_err_pct\", \"knee_err_pct\"] is not allowed: must be [\"height_cm\", \"weight_kg\", \"bmi\", \"n\", \"distance_mm\", \"hip_err_pct\", \"knee_err_pct\"]"
        );
        assert_eq!(
            err_with(|v| {
                v["mean"].as_array_mut().unwrap().pop();
            }),
            "s.json: mean has 6 numbers: must have 7"
        );
        let m = moments();
        assert_eq!(
            err_with(|v| v["comoment"][2][4] = json!(1e300)),
            format!("s.json: comoment[4][2] = {} is not allowed: must equal comoment[2][4] = 1e300 (the matrix is symmetric)", show(m.comoment[4][2]))
        );
        assert_eq!(
            err_with(|v| v["comoment"][3][3] = json!(-1.0)),
            "s.json: comoment[3][3] = -1 is not allowed: must be at least 0 (a sum of squares, n)"
        );
        assert_eq!(
            err_with(|v| v["min"][0] = json!(500.0)),
            format!(
                "s.json: min[0] = 500 is not allowed: must be at most max[0] = {} (height_cm)",
                show(m.max[0])
            )
        );
        assert!(err_with(|v| v["mean"][4] = json!(2000.0)).starts_with(
            "s.json: mean[4] = 2000 is not allowed: must be within min[4]..max[4] = "
        ));
    }

    /// The fit of the test cohort's rows.
    fn cohort_fit() -> CohortFit {
        fit_reader(
            cohort().as_bytes(),
            "c.csv",
            &FitOptions::default(),
            &mut Quiet,
        )
        .unwrap()
    }

    fn moments() -> Moments {
        cohort_fit().moments
    }
}
