//! The batch fitting job: stream a cohort file, validate and score every row, fit the models.
//!
//! The file is read in batches of whole records (see [`crate::stream`]); the pieces of a batch
//! are parsed, validated and summarised in parallel (rayon) into [`Moments`], which are merged
//! in file order, so the result does not depend on the number of threads and memory stays
//! bounded whatever the file's size.

use std::io::Read;

use rayon::prelude::*;

use crate::cohort::{resolve_ranges, Column, Defaults, RowError, Schema, SimCache};
use crate::csv_input::{each_record, Header, Record};
use crate::error::{FitsError, Result};
use crate::features::{Feature, Joint, PatientFeatures};
use crate::metrics::{bounded_error_pct, disagrees, Metric};
use crate::prior::PriorKind;
use crate::regression::{fit_joint, univariate, Posterior, Univariate, LOO_EXACT_MAX_ROWS};
use crate::stats::{Moments, DIM};
use crate::stream::{Piece, SplitError, Splitter};

/// The article's cohort (Tables IV and V) in the cohort schema: the embedded default input.
pub const PAPER_COHORT_CSV: &str = include_str!("../data/paper_cohort.csv");
/// How reports name the embedded cohort.
pub const PAPER_COHORT_NAME: &str = "paper_cohort.csv (embedded)";

/// What to do with a row that fails validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BadRowPolicy {
    /// Stop at the first bad row with its error (the default).
    Fail,
    /// Leave the row out of the fit and hand it to [`FitObserver::reject`].
    Skip,
}

impl BadRowPolicy {
    /// Parses `fail` or `skip`.
    pub fn parse(s: &str) -> Result<BadRowPolicy> {
        match s.trim() {
            "fail" => Ok(BadRowPolicy::Fail),
            "skip" => Ok(BadRowPolicy::Skip),
            _ => Err(FitsError::Invalid {
                field: "on-bad-row",
                value: s.to_string(),
                allowed: "must be fail or skip".to_string(),
            }),
        }
    }
}

/// Settings of the job.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Error metric. Default: the `paper` profile.
    pub metric: Metric,
    /// Features of the multivariate model: at least one, none twice. Default: height_cm,
    /// weight_kg, n, distance_mm.
    pub features: Vec<Feature>,
    /// Prior of the multivariate model. Default: `paper`.
    pub prior: PriorKind,
    /// Bad rows: fail (default) or skip.
    pub on_bad_row: BadRowPolicy,
    /// Bytes read per batch: must be at least 1; a larger value than
    /// [`crate::MAX_RECORD_BYTES`] is used as that. Default 8 MiB.
    pub batch_bytes: usize,
    /// Bytes per parallel piece: must be at least 1. Default 512 KiB.
    pub piece_bytes: usize,
    /// Most rows listed in [`CohortFit::subjects`] and [`CohortFit::disagreements`]; any
    /// value, 0 lists none. Default 1000.
    pub list_limit: usize,
}

impl FitOptions {
    /// Checks the settings against their documented ranges; the error names the field.
    /// [`fit_reader`] calls it first.
    pub fn validate(&self) -> Result<()> {
        if self.features.is_empty() {
            return Err(FitsError::Invalid {
                field: "features",
                value: String::new(),
                allowed: format!("must name at least one of {}", Feature::names()),
            });
        }
        if let Some((i, f)) = self
            .features
            .iter()
            .enumerate()
            .find(|(i, f)| self.features[..*i].contains(f))
        {
            return Err(FitsError::Invalid {
                field: "features",
                value: self
                    .features
                    .iter()
                    .map(|f| f.as_str())
                    .collect::<Vec<_>>()
                    .join(","),
                allowed: format!("{} is listed twice (entry {})", f.as_str(), i + 1),
            });
        }
        for (field, value) in [
            ("batch_bytes", self.batch_bytes),
            ("piece_bytes", self.piece_bytes),
        ] {
            if value < 1 {
                return Err(FitsError::OutOfRange {
                    field,
                    value: value as f64,
                    min: 1.0,
                    max: f64::INFINITY,
                });
            }
        }
        Ok(())
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            metric: Metric::PAPER,
            features: Feature::DEFAULT.to_vec(),
            prior: PriorKind::Paper,
            on_bad_row: BadRowPolicy::Fail,
            batch_bytes: 8 << 20,
            piece_bytes: 512 << 10,
            list_limit: 1000,
        }
    }
}

/// A row left out of the fit, with the reason; nothing is lost.
#[derive(Debug, Clone, PartialEq)]
pub struct Reject {
    /// 1-based line of the file.
    pub line: u64,
    /// 1-based column at fault, if one.
    pub column: Option<usize>,
    /// Why.
    pub reason: String,
    /// The row's fields as they were.
    pub fields: Vec<Vec<u8>>,
}

/// Callbacks of a running job. Every method has a do-nothing default.
pub trait FitObserver {
    /// The header's column names, before any row.
    fn header(&mut self, _names: &[String]) -> Result<()> {
        Ok(())
    }
    /// A row that was skipped (only with [`BadRowPolicy::Skip`]), in file order.
    fn reject(&mut self, _reject: &Reject) -> Result<()> {
        Ok(())
    }
    /// Bytes of the input read so far, after each batch.
    fn progress(&mut self, _bytes: u64) {}
}

/// A [`FitObserver`] that ignores everything.
pub struct Quiet;
impl FitObserver for Quiet {}

/// One row's computed errors (listed for the first rows of the file).
#[derive(Debug, Clone, PartialEq)]
pub struct SubjectErrors {
    /// 1-based line of the file.
    pub line: u64,
    /// The subject's identifier.
    pub subject: String,
    /// Computed error [%], hip then knee.
    pub err_pct: [f64; 2],
    /// Height [cm], weight [kg] and BMI [kg/m²] (the univariate fits' regressors).
    pub features: [f64; 3],
    /// Stated error [%], hip then knee, if the file gives them.
    pub stated_pct: [Option<f64>; 2],
    /// False when a stated value disagrees with the computed one.
    pub agrees: bool,
}

/// A stated error that disagrees with the computed one by more than 0.005.
#[derive(Debug, Clone, PartialEq)]
pub struct Disagreement {
    /// 1-based line of the file.
    pub line: u64,
    /// The subject's identifier.
    pub subject: String,
    /// The joint.
    pub joint: Joint,
    /// The file's value [%].
    pub stated_pct: f64,
    /// Ours [%].
    pub computed_pct: f64,
}

/// Everything the job found.
#[derive(Debug, Clone)]
pub struct CohortFit {
    /// The input's name.
    pub source: String,
    /// SHA-256 of the input's bytes (lowercase hex).
    pub sha256: String,
    /// Size of the input [bytes].
    pub bytes: u64,
    /// Rows used.
    pub rows: u64,
    /// Rows skipped (with [`BadRowPolicy::Skip`]).
    pub rejected: u64,
    /// The settings used.
    pub options: FitOptions,
    /// Remarks on the input (ignored columns, missing optional columns defaulted…).
    pub notes: Vec<String>,
    /// The first rows' errors (at most `list_limit`).
    pub subjects: Vec<SubjectErrors>,
    /// Stated values that disagree (at most `list_limit`).
    pub disagreements: Vec<Disagreement>,
    /// Number of stated values that disagree.
    pub disagreement_count: u64,
    /// The sufficient statistics of the rows used.
    pub moments: Moments,
    /// Univariate fits on height, weight and BMI, hip then knee.
    pub univariate: [[Univariate; 3]; 2],
    /// The multivariate models, hip then knee.
    pub posteriors: [Posterior; 2],
}

/// One joint's stated errors against the computed ones, over the listed subjects
/// ([`CohortFit::subjects`]): what the article check of Table V reports.
#[derive(Debug, Clone, PartialEq)]
pub struct StatedCheck {
    /// The joint.
    pub joint: Joint,
    /// Listed subjects with a stated value for the joint.
    pub compared: usize,
    /// Those whose stated value disagrees ([`disagrees`]), in file order.
    pub disagreeing: Vec<Disagreement>,
    /// Computed − stated of largest magnitude [percentage points] (the first of equals; 0
    /// when nothing is compared).
    pub largest_difference_pct: f64,
}

impl CohortFit {
    /// The stated values of `joint` compared with the computed ones, over the listed subjects.
    pub fn stated_check(&self, joint: Joint) -> StatedCheck {
        let j = joint.index();
        let stated: Vec<(&SubjectErrors, f64)> = self
            .subjects
            .iter()
            .filter_map(|s| s.stated_pct[j].map(|st| (s, st)))
            .collect();
        StatedCheck {
            joint,
            compared: stated.len(),
            disagreeing: stated
                .iter()
                .filter(|(s, st)| disagrees(*st, s.err_pct[j]))
                .map(|(s, st)| Disagreement {
                    line: s.line,
                    subject: s.subject.clone(),
                    joint,
                    stated_pct: *st,
                    computed_pct: s.err_pct[j],
                })
                .collect(),
            largest_difference_pct: stated
                .iter()
                .map(|(s, st)| s.err_pct[j] - st)
                .fold(0.0_f64, |a, d| if d.abs() > a.abs() { d } else { a }),
        }
    }

    /// A patient at the cohort's mean height, weight, n and distance (the rows used).
    pub fn mean_patient(&self) -> PatientFeatures {
        let c = &self.moments.mean;
        PatientFeatures {
            height_cm: c[Feature::HeightCm.index()],
            weight_kg: c[Feature::WeightKg.index()],
            n: c[Feature::N.index()],
            distance_mm: c[Feature::DistanceMm.index()],
        }
    }
}

/// The regressors of the univariate fits (the article's Figs 14–15).
pub const UNIVARIATE_FEATURES: [Feature; 3] = [Feature::HeightCm, Feature::WeightKg, Feature::Bmi];

struct PieceOut {
    rows: Vec<[f64; DIM]>,
    moments: Moments,
    error: Option<FitsError>,
    rejects: Vec<Reject>,
    subjects: Vec<SubjectErrors>,
    disagreements: Vec<Disagreement>,
    disagreement_count: u64,
}

struct Ctx<'a> {
    schema: &'a Schema,
    defaults: Defaults,
    opts: &'a FitOptions,
    source: &'a str,
}

fn process_piece(ctx: &Ctx<'_>, bytes: &[u8], piece: &Piece, list: usize) -> PieceOut {
    let mut out = PieceOut {
        rows: Vec::with_capacity(bytes.len() / 100 + 1),
        moments: Moments::default(),
        error: None,
        rejects: Vec::new(),
        subjects: Vec::new(),
        disagreements: Vec::new(),
        disagreement_count: 0,
    };
    let mut cache = SimCache::new();
    each_record(bytes, piece, ctx.source, |rec| match rec {
        Ok(rec) => handle_row(ctx, &mut out, &mut cache, &rec, list),
        Err(e) => {
            out.error = Some(e);
            false
        }
    });
    out.moments = Moments::from_rows(&out.rows);
    out
}

/// Scores one record into `out`; false when the piece must stop (a bad row under `Fail`).
fn handle_row(
    ctx: &Ctx<'_>,
    out: &mut PieceOut,
    cache: &mut SimCache,
    rec: &Record<'_>,
    list: usize,
) -> bool {
    let line = rec.line;
    match score_row(ctx, rec, cache) {
        Ok((z, stated)) => {
            let subject = || rec.text(ctx.schema.position(Column::Subject).expect("required"));
            let mut agrees = true;
            for j in Joint::ALL {
                if let Some(s) = stated[j.index()] {
                    let computed = z[5 + j.index()];
                    if disagrees(s, computed) {
                        agrees = false;
                        out.disagreement_count += 1;
                        if out.disagreements.len() < ctx.opts.list_limit {
                            out.disagreements.push(Disagreement {
                                line,
                                subject: subject(),
                                joint: j,
                                stated_pct: s,
                                computed_pct: computed,
                            });
                        }
                    }
                }
            }
            if out.subjects.len() < list {
                out.subjects.push(SubjectErrors {
                    line,
                    subject: subject(),
                    err_pct: [z[5], z[6]],
                    features: [z[0], z[1], z[2]],
                    stated_pct: stated,
                    agrees,
                });
            }
            out.rows.push(z);
            true
        }
        Err(e) => match ctx.opts.on_bad_row {
            BadRowPolicy::Fail => {
                out.error = Some(e.at(ctx.source, line));
                false
            }
            BadRowPolicy::Skip => {
                out.rejects.push(Reject {
                    line,
                    column: e.column,
                    reason: e.reason,
                    fields: rec.fields.iter().map(|f| f.to_vec()).collect(),
                });
                true
            }
        },
    }
}

/// One row's z = (height_cm, weight_kg, bmi, n, distance_mm, hip_err_pct, knee_err_pct) and its
/// stated errors (hip, knee), if the file gives them.
pub type Scored = ([f64; DIM], [Option<f64>; 2]);

fn score_row(
    ctx: &Ctx<'_>,
    rec: &Record<'_>,
    cache: &mut SimCache,
) -> std::result::Result<Scored, RowError> {
    score_record(ctx.schema, &ctx.defaults, &ctx.opts.metric, rec, cache)
}

/// Validates one record of a cohort with `schema` and scores it: its features and its errors
/// under `metric` (simulating the ranges the row lacks, through `cache`). This is the whole
/// per-row work of the job; the Spark job's native module calls it on its rows.
pub fn score_record(
    schema: &Schema,
    defaults: &Defaults,
    metric: &Metric,
    rec: &Record<'_>,
    cache: &mut SimCache,
) -> std::result::Result<Scored, RowError> {
    let row = schema.parse_row(rec, defaults)?;
    let sims = resolve_ranges(&row, schema, cache)?;
    let error = |rule, j: Joint| {
        bounded_error_pct(rule, j, sims[j.index()], row.exp[j.index()]).map_err(|reason| RowError {
            column: None,
            reason,
        })
    };
    let hip = error(metric.hip, Joint::Hip)?;
    let knee = error(metric.knee, Joint::Knee)?;
    Ok((
        [
            row.height_cm,
            row.weight_kg,
            row.bmi,
            row.n,
            row.distance_mm,
            hip,
            knee,
        ],
        row.stated,
    ))
}

/// Runs the job on a CSV stream named `source` (for messages).
///
/// The steps: the settings' check ([`FitOptions::validate`]), the header and its notes, the
/// rows streamed batch by batch into merged statistics, the fits.
pub fn fit_reader<R: Read + Send>(
    reader: R,
    source: &str,
    opts: &FitOptions,
    observer: &mut dyn FitObserver,
) -> Result<CohortFit> {
    let read = read_cohort(reader, source, opts, observer)?;
    let s = read.streamed;
    if s.moments.count == 0 {
        return Err(no_rows(source, read.header_line, s.rejected));
    }
    let univariate = Joint::ALL.map(|j| UNIVARIATE_FEATURES.map(|f| univariate(&s.moments, j, f)));
    let posteriors = fit_models(&s.moments, opts, s.kept.as_deref())?;
    Ok(CohortFit {
        source: source.to_string(),
        sha256: read.sha256,
        bytes: read.bytes,
        rows: s.moments.count,
        rejected: s.rejected,
        options: opts.clone(),
        notes: read.notes,
        subjects: s.subjects,
        disagreements: s.disagreements,
        disagreement_count: s.disagreement_count,
        moments: s.moments,
        univariate,
        posteriors,
    })
}

/// The sufficient statistics of a cohort file, without fitting them: what shards of a cohort
/// too small to fit on their own still contribute to a merged fit.
pub fn cohort_moments<R: Read + Send>(
    reader: R,
    source: &str,
    opts: &FitOptions,
    observer: &mut dyn FitObserver,
) -> Result<Moments> {
    Ok(read_cohort(reader, source, opts, observer)?
        .streamed
        .moments)
}

/// A cohort file read into its statistics, with what the report says about the input.
struct ReadCohort {
    streamed: Streamed,
    notes: Vec<String>,
    sha256: String,
    bytes: u64,
    header_line: u64,
}

/// The settings' check, the header and its notes, the rows streamed batch by batch.
fn read_cohort<R: Read + Send>(
    reader: R,
    source: &str,
    opts: &FitOptions,
    observer: &mut dyn FitObserver,
) -> Result<ReadCohort> {
    opts.validate()?;
    let mut splitter = Splitter::new(reader, opts.batch_bytes, opts.piece_bytes);
    let (schema, header_line) = read_schema(&mut splitter, source)?;
    observer.header(&schema.names)?;
    let defaults = Defaults::default();
    let notes = input_notes(&schema, &defaults);
    let ctx = Ctx {
        schema: &schema,
        defaults,
        opts,
        source,
    };
    let streamed = stream_rows(&ctx, &mut splitter, observer)?;
    Ok(ReadCohort {
        streamed,
        notes,
        sha256: splitter.sha256_hex(),
        bytes: splitter.bytes_read(),
        header_line,
    })
}

/// The header's schema and line; an empty input is refused naming the required columns.
fn read_schema<R: Read>(splitter: &mut Splitter<R>, source: &str) -> Result<(Schema, u64)> {
    let Some((header, header_line)) = splitter.header().map_err(|e| e.into_fits(source))? else {
        return Err(FitsError::Csv {
            file: source.to_string(),
            line: 1,
            column: None,
            reason: format!(
                "the file is empty: expected a header naming the columns {}",
                Column::required_names()
            ),
        });
    };
    let schema = Schema::from_header(&Header::read(&header, source, header_line)?)?;
    Ok((schema, header_line))
}

/// Remarks on the input: ignored columns, and the optional columns every row defaults.
fn input_notes(schema: &Schema, defaults: &Defaults) -> Vec<String> {
    use crate::cohort::Column as C;
    let mut notes = Vec::new();
    if !schema.unknown.is_empty() {
        let names: Vec<String> = schema
            .unknown
            .iter()
            .map(|u| format!("{:?} (column {})", u.name, u.column))
            .collect();
        notes.push(format!(
            "ignored unknown columns: {}",
            crate::csv_input::first_names(&names)
        ));
    }
    if schema.position(C::N).is_none() {
        notes.push(format!(
            "no n column: every row uses n = {} deg",
            crate::cohort::DEFAULT_N_DEG
        ));
    }
    if schema.position(C::DistanceMm).is_none() {
        notes.push(format!(
            "no distance_mm column: every row uses the reference device's {:.1} mm",
            defaults.distance_mm
        ));
    }
    let sims = [C::HipSimMin, C::HipSimMax, C::KneeSimMin, C::KneeSimMax];
    if sims.iter().any(|c| schema.position(*c).is_none()) {
        notes.push("simulated ranges missing from the file are simulated with the model (n, distance and subject of each row; 50 steps of a 5 s cycle)".to_string());
    }
    notes
}

/// What the rows of the whole file add up to.
struct Streamed {
    moments: Moments,
    /// Every row used, while there are at most [`LOO_EXACT_MAX_ROWS`].
    kept: Option<Vec<[f64; DIM]>>,
    rejected: u64,
    subjects: Vec<SubjectErrors>,
    disagreements: Vec<Disagreement>,
    disagreement_count: u64,
}

/// Reads, scores and summarises every batch (batch k is parsed while batch k + 1 is read and
/// hashed), merging the pieces in file order; stops at the first error.
fn stream_rows<R: Read + Send>(
    ctx: &Ctx<'_>,
    splitter: &mut Splitter<R>,
    observer: &mut dyn FitObserver,
) -> Result<Streamed> {
    let io = |e: SplitError| e.into_fits(ctx.source);
    let limit = ctx.opts.list_limit;
    let mut s = Streamed {
        moments: Moments::default(),
        kept: Some(Vec::new()),
        rejected: 0,
        subjects: Vec::new(),
        disagreements: Vec::new(),
        disagreement_count: 0,
    };
    let mut current = splitter.next_batch().map_err(io)?;
    while let Some(batch) = current {
        let list = limit.saturating_sub(s.subjects.len());
        let (outs, next) = rayon::join(
            || {
                batch
                    .pieces
                    .par_iter()
                    .map(|p| process_piece(ctx, &batch.bytes[p.range.clone()], p, list))
                    .collect::<Vec<PieceOut>>()
            },
            || splitter.next_batch(),
        );
        for out in outs {
            for r in &out.rejects {
                observer.reject(r)?;
            }
            s.rejected += out.rejects.len() as u64;
            s.moments.merge(&out.moments);
            if let Some(k) = s.kept.as_mut() {
                if k.len() + out.rows.len() <= LOO_EXACT_MAX_ROWS {
                    k.extend_from_slice(&out.rows);
                } else {
                    s.kept = None;
                }
            }
            let room = limit.saturating_sub(s.subjects.len());
            s.subjects.extend(out.subjects.into_iter().take(room));
            let room = limit.saturating_sub(s.disagreements.len());
            s.disagreements
                .extend(out.disagreements.into_iter().take(room));
            s.disagreement_count += out.disagreement_count;
            if let Some(e) = out.error {
                return Err(e);
            }
        }
        observer.progress(splitter.bytes_read());
        splitter.recycle(batch);
        current = next.map_err(io)?;
    }
    Ok(s)
}

/// The error of a file without a usable row.
fn no_rows(source: &str, header_line: u64, rejected: u64) -> FitsError {
    if rejected == 0 {
        return FitsError::Csv {
            file: source.to_string(),
            line: header_line + 1,
            column: None,
            reason: "no data rows after the header".to_string(),
        };
    }
    FitsError::NoRows {
        file: source.to_string(),
        reason: format!("all {rejected} rows were rejected (see the rejects file)"),
    }
}

/// The multivariate models of both joints from merged statistics (and, when every row was
/// kept, the rows themselves for the exact leave-one-out RMSE).
pub fn fit_models(
    m: &Moments,
    opts: &FitOptions,
    rows: Option<&[[f64; DIM]]>,
) -> Result<[Posterior; 2]> {
    let hip = fit_joint(m, Joint::Hip, &opts.features, opts.prior, rows)?;
    let knee = fit_joint(m, Joint::Knee, &opts.features, opts.prior, rows)?;
    Ok([hip, knee])
}

/// Runs the job on the embedded article cohort.
pub fn fit_paper_cohort(opts: &FitOptions) -> Result<CohortFit> {
    fit_reader(
        PAPER_COHORT_CSV.as_bytes(),
        PAPER_COHORT_NAME,
        opts,
        &mut Quiet,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE_V_HIP: [f64; 6] = [7.25, 9.84, 8.20, 6.59, 2.13, 2.35];
    const TABLE_V_KNEE: [f64; 6] = [1.70, 4.51, 5.79, 3.07, 5.60, 8.17];

    #[test]
    fn default_options_are_valid_and_each_bad_setting_is_named() {
        assert!(FitOptions::default().validate().is_ok());
        let bad = |o: FitOptions| o.validate().unwrap_err().to_string();
        assert_eq!(
            bad(FitOptions {
                features: vec![],
                ..FitOptions::default()
            }),
            "features = \"\" is not allowed: must name at least one of height_cm, weight_kg, bmi, n, distance_mm"
        );
        assert_eq!(
            bad(FitOptions {
                features: vec![Feature::N, Feature::HeightCm, Feature::N],
                ..FitOptions::default()
            }),
            "features = \"n,height_cm,n\" is not allowed: n is listed twice (entry 3)"
        );
        assert_eq!(
            bad(FitOptions {
                batch_bytes: 0,
                ..FitOptions::default()
            }),
            "batch_bytes = 0 is not allowed: must be at least 1"
        );
        assert_eq!(
            bad(FitOptions {
                piece_bytes: 0,
                ..FitOptions::default()
            }),
            "piece_bytes = 0 is not allowed: must be at least 1"
        );
        // The job refuses them before reading anything.
        let e = run(
            "",
            &FitOptions {
                piece_bytes: 0,
                ..FitOptions::default()
            },
        )
        .unwrap_err();
        assert!(matches!(
            e,
            FitsError::OutOfRange {
                field: "piece_bytes",
                ..
            }
        ));
    }

    #[test]
    fn the_paper_cohort_reproduces_table_v() {
        let fit = fit_paper_cohort(&FitOptions::default()).unwrap();
        assert_eq!((fit.rows, fit.rejected), (6, 0));
        for (i, s) in fit.subjects.iter().enumerate() {
            assert!((s.err_pct[0] - TABLE_V_HIP[i]).abs() <= 0.01, "hip {i}");
            if i == 4 {
                assert!((s.err_pct[1] - 5.98).abs() < 0.005);
                assert!(!s.agrees);
            } else {
                assert!((s.err_pct[1] - TABLE_V_KNEE[i]).abs() <= 0.01, "knee {i}");
                assert!(s.agrees);
            }
        }
        assert_eq!(fit.disagreement_count, 1);
        let d = &fit.disagreements[0];
        assert_eq!((d.line, d.subject.as_str(), d.joint), (6, "5", Joint::Knee));
        let hip = fit.stated_check(Joint::Hip);
        assert_eq!((hip.compared, hip.disagreeing.len()), (6, 0));
        assert!(hip.largest_difference_pct.abs() <= 0.005 + 1e-9);
        let knee = fit.stated_check(Joint::Knee);
        assert_eq!(knee.compared, 6);
        assert_eq!(knee.disagreeing, vec![d.clone()]);
        assert!((knee.largest_difference_pct - (d.computed_pct - d.stated_pct)).abs() < 1e-15);
        let p = fit.mean_patient();
        assert!((p.n - 10.0).abs() < 1e-12 && p.height_cm > 160.0 && p.height_cm < 190.0);
        // Figs 14–15: hip error falls with height and weight, knee error rises.
        for f in 0..2 {
            assert!(fit.univariate[0][f].slope.unwrap() < 0.0);
            assert!(fit.univariate[1][f].slope.unwrap() > 0.0);
        }
        assert_eq!(fit.sha256.len(), 64);
        assert!(fit
            .notes
            .iter()
            .any(|n| n.starts_with("no distance_mm column")));
    }

    fn run(text: &str, opts: &FitOptions) -> Result<CohortFit> {
        fit_reader(text.as_bytes(), "c.csv", opts, &mut Quiet)
    }

    const H: &str = "subject,height_cm,weight_kg,hip_exp_min,hip_exp_max,knee_exp_min,knee_exp_max,hip_sim_min,hip_sim_max,knee_sim_min,knee_sim_max";

    #[test]
    fn bad_files_name_line_and_column() {
        let o = FitOptions::default();
        assert_eq!(
            run("", &o).unwrap_err().to_string(),
            "c.csv: line 1: the file is empty: expected a header naming the columns subject, height_cm, weight_kg, hip_exp_min, hip_exp_max, knee_exp_min, knee_exp_max"
        );
        assert_eq!(
            run(&format!("{H}\n"), &o).unwrap_err().to_string(),
            "c.csv: line 2: no data rows after the header"
        );
        let bad = format!(
            "{H}\n1,170,65,78,112,76,110,80,100,70,109\n2,170,65,78,112,76,110,80,100,70,x\n"
        );
        assert_eq!(
            run(&bad, &o).unwrap_err().to_string(),
            "c.csv: line 3, column 11: knee_sim_max = \"x\" is not allowed: must be a number"
        );
    }

    #[test]
    fn missing_simulated_ranges_are_simulated_per_row() {
        // The article's cohort without its sim columns: the model simulates each subject at
        // n = 10 and the reference distance.
        let text: String = PAPER_COHORT_CSV
            .lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                let keep: Vec<&str> = [0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 12, 13, 16, 17, 18]
                    .iter()
                    .map(|&i| f[i])
                    .collect();
                keep.join(",") + "\n"
            })
            .collect();
        assert!(!text.contains("sim"));
        struct Count(Vec<String>);
        impl FitObserver for Count {
            fn reject(&mut self, r: &Reject) -> Result<()> {
                self.0.push(r.reason.clone());
                Ok(())
            }
        }
        let o = FitOptions {
            on_bad_row: BadRowPolicy::Skip,
            features: vec![Feature::HeightCm],
            ..FitOptions::default()
        };
        let mut rejects = Count(Vec::new());
        let fit = fit_reader(text.as_bytes(), "nosim.csv", &o, &mut rejects).unwrap();
        // Subjects 1–4 close the loop; their simulated hip range is Table V's 80.02–99.98.
        assert_eq!(fit.rows, 4);
        for (s, want) in fit.subjects.iter().zip(TABLE_V_HIP) {
            assert!(
                (s.err_pct[0] - want).abs() < 0.015,
                "{} vs {want}",
                s.err_pct[0]
            );
        }
        // The two tallest subjects cannot close the loop at the reference device (DESIGN §4.4).
        assert_eq!(rejects.0.len(), 2);
        assert!(rejects.0[0].starts_with("the simulated ranges are missing and the model cannot simulate this row: the loop cannot close"));
    }

    #[test]
    fn crlf_and_blank_lines_keep_physical_line_numbers() {
        let o = FitOptions::default();
        let row = "1,170,65,78,112,76,110,80,100,70,109";
        let bad = "2,170,65,78,112,76,110,80,100,70,x";
        for (text, line) in [
            (format!("{H}\r\n{row}\r\n{row}\r\n{bad}\r\n"), 4),
            (format!("{H}\n{row}\n\n{row}\n{bad}\n"), 5),
            (
                format!("{H}\n\"a,\"\"b\"\"\",170,65,78,112,76,110,80,100,70,109\n{row}\n{bad}\n"),
                4,
            ),
        ] {
            for piece_bytes in [1, 30, 1000] {
                let tiny = FitOptions {
                    piece_bytes,
                    ..o.clone()
                };
                let e = run(&text, &tiny).unwrap_err().to_string();
                assert_eq!(
                    e,
                    format!("c.csv: line {line}, column 11: knee_sim_max = \"x\" is not allowed: must be a number")
                );
            }
        }
    }

    #[test]
    fn skipped_rows_are_handed_over_with_the_reason() {
        struct Collect(Vec<Reject>);
        impl FitObserver for Collect {
            fn reject(&mut self, r: &Reject) -> Result<()> {
                self.0.push(r.clone());
                Ok(())
            }
        }
        let text = format!("{H}\n1,170,65,78,112,76,110,80,100,70,109\n2,170,65,78,112,76,110,80,100,70,x\n3,180,75,78,112,76,110,80,100,70,109\n4,175,70,79,111,75,108,80,100,70,109\n5,165,60,77,113,75,109,80,100,70,109\n");
        let o = FitOptions {
            on_bad_row: BadRowPolicy::Skip,
            features: vec![Feature::HeightCm],
            ..FitOptions::default()
        };
        let mut c = Collect(Vec::new());
        let fit = fit_reader(text.as_bytes(), "c.csv", &o, &mut c).unwrap();
        assert_eq!((fit.rows, fit.rejected), (4, 1));
        assert_eq!(c.0.len(), 1);
        assert_eq!((c.0[0].line, c.0[0].column), (3, Some(11)));
        assert_eq!(c.0[0].fields[10], b"x");
    }

    #[test]
    fn the_result_does_not_depend_on_how_the_file_is_cut() {
        let whole = fit_paper_cohort(&FitOptions::default()).unwrap();
        let tiny = FitOptions {
            batch_bytes: 200,
            piece_bytes: 50,
            ..FitOptions::default()
        };
        let cut = fit_paper_cohort(&tiny).unwrap();
        assert_eq!(whole.sha256, cut.sha256);
        assert_eq!(whole.subjects, cut.subjects);
        for j in 0..2 {
            for (a, b) in whole.posteriors[j]
                .coefficients
                .iter()
                .zip(&cut.posteriors[j].coefficients)
            {
                assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0));
            }
        }
    }
    #[test]
    fn a_row_whose_error_is_beyond_the_limit_is_refused_at_its_line() {
        let o = FitOptions::default();
        let text = format!(
            "{H}\n1,170,65,78,112,76,110,80,100,70,109\n2,170,65,78,112,76,110,1e-300,100,70,109\n"
        );
        assert_eq!(
            run(&text, &o).unwrap_err().to_string(),
            "c.csv: line 3: the hip error (mean) of simulated hip range 1e-300..100 deg against measured 78..112 deg is 3.900e303 %, which is not allowed: must be at most 1000 % (is a range end near 0, or in radians?)"
        );
        let text = format!("{H}\n1,1e308,65,78,112,76,110,80,100,70,109\n");
        assert_eq!(
            run(&text, &o).unwrap_err().to_string(),
            "c.csv: line 2, column 2: height_cm = 1e308 is not allowed: must be a finite number in [100, 230]"
        );
    }
}
