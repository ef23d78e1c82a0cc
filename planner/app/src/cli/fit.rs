//! `rehabplan fit`: the batch fitting job — cohort CSV in, error models and a report out.

use std::fs::File;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use rehabplan_fits::job::{PAPER_COHORT_CSV, PAPER_COHORT_NAME, UNIVARIATE_FEATURES};
use rehabplan_fits::regression::{Posterior, Univariate};
use rehabplan_fits::stats_file::StatsFile;
use rehabplan_fits::{
    fit_reader, BadRowPolicy, CohortFit, ErrorModel, Feature, FitObserver, FitOptions, FitsError,
    Joint, Metric, PriorKind, Reject,
};
use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::Value;

use super::output::{Files, PendingCsv};
use super::plots::draw_fit;
use super::report::json_document;

/// Flags of `rehabplan fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Cohort CSV (default: the article's cohort, embedded).
    file: Option<PathBuf>,
    /// Finish the fit from a fit-statistics file (written by the Spark job, fits/spark/)
    /// instead of reading a cohort: the same models as fitting the rows themselves.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["file", "on_bad_row", "rejects"])]
    stats: Option<PathBuf>,
    /// Error metric: paper (hip mean, knee max-end), mean, max-end, min-end, worst, or
    /// hip=RULE,knee=RULE [default: paper; with --stats, the file's].
    #[arg(long, value_name = "METRIC")]
    metric: Option<String>,
    /// Features of the multivariate model, comma-separated, from height_cm, weight_kg, bmi, n,
    /// distance_mm.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "height_cm,weight_kg,n,distance_mm"
    )]
    features: String,
    /// Prior of the multivariate model: paper (the article's distance effects, an assumed n
    /// effect, vague elsewhere) or none (ordinary least squares).
    #[arg(long, value_name = "paper|none", default_value = "paper")]
    prior: String,
    /// What to do with a row that fails validation: fail (stop with its error) or skip (write
    /// it to the rejects file with the reason).
    #[arg(long, value_name = "fail|skip", default_value = "fail")]
    on_bad_row: String,
    /// Rejects CSV for skipped rows (default: beside --out as NAME.rejects.csv, else
    /// INPUT.rejects.csv in the current folder). Written only if a row is skipped.
    #[arg(long, value_name = "FILE")]
    rejects: Option<PathBuf>,
    /// Write the fitted model to this JSON file (refused if it exists, unless --force).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also draw each joint's error against height, weight and BMI, with the fit line and its
    /// 95 % band, to this SVG file (refused if it exists, unless --force).
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// Replace the --out, --rejects and --svg files if they exist.
    #[arg(long)]
    force: bool,
    /// Print one JSON document instead of the report.
    #[arg(long)]
    json: bool,
}

/// A validated fitting request.
struct FitRequest {
    input: Option<PathBuf>,
    stats: Option<PathBuf>,
    options: FitOptions,
    out: Option<PathBuf>,
    rejects: Option<PathBuf>,
    svg: Option<PathBuf>,
    files: Files,
}

impl FitRequest {
    fn from_args(a: &FitArgs) -> anyhow::Result<FitRequest> {
        let options = FitOptions {
            metric: Metric::parse(a.metric.as_deref().unwrap_or("paper"))?,
            features: Feature::parse_list(&a.features)?,
            prior: PriorKind::parse(&a.prior)?,
            on_bad_row: BadRowPolicy::parse(&a.on_bad_row)?,
            ..FitOptions::default()
        };
        let rejects = (options.on_bad_row == BadRowPolicy::Skip).then(|| {
            a.rejects.clone().unwrap_or_else(|| {
                let (dir, stem) = match (&a.out, &a.file) {
                    (Some(out), _) => (out.parent().map(Path::to_path_buf), out.file_stem()),
                    (None, Some(input)) => (None, input.file_stem()),
                    (None, None) => (None, None),
                };
                let stem = stem.map_or("paper_cohort".into(), |s| s.to_string_lossy());
                let name = format!("{stem}.rejects.csv");
                match dir {
                    Some(d) => d.join(name),
                    None => PathBuf::from(name),
                }
            })
        });
        let mut files = Files::new(
            a.force,
            &[
                ("cohort", a.file.as_deref()),
                ("--stats", a.stats.as_deref()),
            ],
        );
        if let Some(path) = &a.out {
            files.output("--out", path)?;
        }
        if let Some(path) = &a.svg {
            files.output("--svg", path)?;
        }
        if let Some(path) = &rejects {
            let flag = if a.rejects.is_some() {
                "--rejects"
            } else {
                "--rejects (default)"
            };
            files.output_if_needed(flag, path)?;
        }
        Ok(FitRequest {
            input: a.file.clone(),
            stats: a.stats.clone(),
            options,
            out: a.out.clone(),
            rejects,
            svg: a.svg.clone(),
            files,
        })
    }
}

/// Writes skipped rows to a temporary file beside the rejects path (renamed at the end) and
/// shows progress on stderr when it is a terminal.
struct Observer<'a> {
    files: &'a Files,
    rejects_path: Option<PathBuf>,
    pending: Option<PendingCsv>,
    /// The error of the rejects file that stopped the job, if one did.
    failed: Option<anyhow::Error>,
    names: Vec<String>,
    written: u64,
    bar: Option<indicatif::ProgressBar>,
}

impl<'a> Observer<'a> {
    fn new(files: &'a Files, rejects_path: Option<PathBuf>, total_bytes: Option<u64>) -> Self {
        let bar = total_bytes
            .filter(|_| std::io::stderr().is_terminal())
            .map(|total| {
                let bar = indicatif::ProgressBar::new(total);
                bar.set_style(
                    indicatif::ProgressStyle::with_template(
                        "fitting {bar:40} {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
                    )
                    .expect("valid template"),
                );
                bar
            });
        Observer {
            files,
            rejects_path,
            pending: None,
            names: Vec::new(),
            written: 0,
            bar,
            failed: None,
        }
    }

    /// Keeps the output layer's error (its message and exit code are the ones to report)
    /// and stops the job with a stand-in.
    fn output_failed(&mut self, e: anyhow::Error) -> FitsError {
        let stand_in = FitsError::Numerical(e.to_string());
        self.failed = Some(e);
        stand_in
    }

    /// Renames the temporary rejects file into place (if any row was skipped).
    fn finish(&mut self) -> anyhow::Result<Option<PathBuf>> {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        let Some(pending) = self.pending.take() else {
            return Ok(None);
        };
        self.files.finish_csv(pending)?;
        Ok(self.rejects_path.clone())
    }

    /// Drops the temporary rejects file (nothing was fitted).
    fn discard(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        self.pending = None;
    }
}

impl FitObserver for Observer<'_> {
    fn header(&mut self, names: &[String]) -> Result<(), FitsError> {
        self.names = names.to_vec();
        Ok(())
    }

    fn reject(&mut self, r: &Reject) -> Result<(), FitsError> {
        let path = self
            .rejects_path
            .clone()
            .expect("skip mode has a rejects path");
        if self.pending.is_none() {
            let mut w = self.files.csv(&path).map_err(|e| self.output_failed(e))?;
            let mut header = vec![
                "line".to_string(),
                "column".to_string(),
                "reason".to_string(),
            ];
            header.extend(self.names.iter().cloned());
            w.write(&header).map_err(|e| self.output_failed(e))?;
            self.pending = Some(w);
        }
        let w = self.pending.as_mut().expect("created above");
        let mut rec: Vec<Vec<u8>> = vec![
            r.line.to_string().into_bytes(),
            r.column
                .map(|c| c.to_string())
                .unwrap_or_default()
                .into_bytes(),
            r.reason.clone().into_bytes(),
        ];
        rec.extend(r.fields.iter().cloned());
        w.write(&rec).map_err(|e| self.output_failed(e))?;
        self.written += 1;
        Ok(())
    }

    fn progress(&mut self, bytes: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(bytes);
        }
    }
}

/// Runs `fit`.
pub fn run(a: &FitArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let mut req = FitRequest::from_args(a)?;
    if let Some(path) = req.stats.clone() {
        let stats = StatsFile::load(&path)?;
        if a.metric.is_none() {
            req.options.metric = stats.metric();
        }
        let fit = stats.fit(&req.options)?;
        return finish(a, &req, &fit, None, out);
    }
    let (result, mut observer) = match &req.input {
        Some(path) => {
            let file = File::open(path).map_err(|e| FitsError::Io {
                path: path.display().to_string(),
                source: e,
            })?;
            let size = file.metadata().ok().map(|m| m.len());
            let mut obs = Observer::new(&req.files, req.rejects.clone(), size);
            let name = path.display().to_string();
            (fit_reader(file, &name, &req.options, &mut obs), obs)
        }
        None => {
            let mut obs = Observer::new(&req.files, req.rejects.clone(), None);
            let r = fit_reader(
                PAPER_COHORT_CSV.as_bytes(),
                PAPER_COHORT_NAME,
                &req.options,
                &mut obs,
            );
            (r, obs)
        }
    };
    let fit = match result {
        Ok(fit) => fit,
        Err(_) if observer.failed.is_some() => {
            observer.discard();
            return Err(observer.failed.take().expect("checked"));
        }
        Err(e) => {
            // Skipped rows are kept even when nothing could be fitted.
            if matches!(e, FitsError::NoRows { .. }) {
                observer.finish()?;
                req.files.commit()?;
            } else {
                observer.discard();
            }
            // kept whole: its exit code and flag-worded message come from its kind
            return Err(e.into());
        }
    };
    let rejects_file = observer.finish()?;
    if let (None, Some(path)) = (&rejects_file, &req.rejects) {
        req.files.stale(path)?;
    }
    finish(a, &req, &fit, rejects_file, out)
}

/// The model file, the figure and the report of a finished fit.
fn finish(
    a: &FitArgs,
    req: &FitRequest,
    fit: &CohortFit,
    rejects_file: Option<PathBuf>,
    out: &mut String,
) -> anyhow::Result<ExitCode> {
    let model = ErrorModel::from_fit(fit);
    if let Some(path) = &req.out {
        req.files.write(path, model.to_json().as_bytes())?;
    }
    if let Some(path) = &req.svg {
        let title = format!("error models of {} ({} rows)", fit.source, fit.rows);
        req.files.write(path, draw_fit(fit, &title)?.as_bytes())?;
    }
    req.files.commit()?;
    if a.json {
        let doc = report_json(fit, &model, req.out.as_deref(), rejects_file.as_deref());
        say!(out, "{}", json_document(&doc)?);
    } else {
        report_text(
            out,
            fit,
            &model,
            req.out.as_deref(),
            rejects_file.as_deref(),
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn univariate_key(f: Feature) -> &'static str {
    match f {
        Feature::HeightCm => "height",
        Feature::WeightKg => "weight",
        Feature::Bmi => "bmi",
        Feature::N => "n",
        Feature::DistanceMm => "distance",
    }
}

/// One univariate fit: error % = intercept + slope × feature.
#[derive(Serialize)]
struct UnivariateReport {
    slope: Option<f64>,
    intercept: Option<f64>,
    r2: Option<f64>,
    p_value: Option<f64>,
    ci95: Option<[f64; 2]>,
    rows: u64,
}

impl UnivariateReport {
    fn of(u: &Univariate) -> UnivariateReport {
        UnivariateReport {
            slope: u.slope,
            intercept: u.intercept,
            r2: u.r2,
            p_value: u.p_value,
            ci95: u.ci95.map(|(lo, hi)| [lo, hi]),
            rows: u.rows,
        }
    }
}

/// One subject's computed errors against the stated ones.
#[derive(Serialize)]
struct SubjectReport<'a> {
    line: u64,
    subject: &'a str,
    hip_err_pct: f64,
    knee_err_pct: f64,
    stated_hip_err_pct: Option<f64>,
    stated_knee_err_pct: Option<f64>,
    agrees: bool,
}

/// A stated error that the ranges do not give.
#[derive(Serialize)]
struct DisagreementReport<'a> {
    line: u64,
    subject: &'a str,
    joint: &'static str,
    stated_pct: f64,
    computed_pct: f64,
}

/// The metric: its name and each joint's rule.
#[derive(Serialize)]
struct MetricReport {
    name: String,
    hip: &'static str,
    knee: &'static str,
}

/// The document of `fit --json`.
#[derive(Serialize)]
struct FitReport<'a> {
    source: &'a str,
    sha256: &'a str,
    rows: u64,
    rejected: u64,
    metric: MetricReport,
    features: Vec<&'static str>,
    prior: &'static str,
    notes: &'a [String],
    subjects: Vec<SubjectReport<'a>>,
    disagreement_count: u64,
    disagreements: Vec<DisagreementReport<'a>>,
    univariate: BTreeMap<&'static str, BTreeMap<&'static str, UnivariateReport>>,
    /// The model file's joints, in the model file's own schema.
    model: Value,
    out: Option<String>,
    rejects_file: Option<String>,
}

fn report_json<'a>(
    fit: &'a CohortFit,
    model: &ErrorModel,
    out: Option<&Path>,
    rejects: Option<&Path>,
) -> FitReport<'a> {
    let subjects = fit
        .subjects
        .iter()
        .map(|s| SubjectReport {
            line: s.line,
            subject: &s.subject,
            hip_err_pct: s.err_pct[0],
            knee_err_pct: s.err_pct[1],
            stated_hip_err_pct: s.stated_pct[0],
            stated_knee_err_pct: s.stated_pct[1],
            agrees: s.agrees,
        })
        .collect();
    let disagreements = fit
        .disagreements
        .iter()
        .map(|d| DisagreementReport {
            line: d.line,
            subject: &d.subject,
            joint: d.joint.as_str(),
            stated_pct: d.stated_pct,
            computed_pct: d.computed_pct,
        })
        .collect();
    let univariate = Joint::ALL
        .iter()
        .map(|j| {
            let per = fit.univariate[j.index()]
                .iter()
                .map(|u| (univariate_key(u.feature), UnivariateReport::of(u)))
                .collect();
            (j.as_str(), per)
        })
        .collect();
    let m = fit.options.metric;
    FitReport {
        source: &fit.source,
        sha256: &fit.sha256,
        rows: fit.rows,
        rejected: fit.rejected,
        metric: MetricReport {
            name: m.name().to_string(),
            hip: m.hip.as_str(),
            knee: m.knee.as_str(),
        },
        features: fit.options.features.iter().map(|f| f.as_str()).collect(),
        prior: fit.options.prior.as_str(),
        notes: &fit.notes,
        subjects,
        disagreement_count: fit.disagreement_count,
        disagreements,
        univariate,
        model: model.to_value()["joints"].clone(),
        out: out.map(|p| p.display().to_string()),
        rejects_file: rejects.map(|p| p.display().to_string()),
    }
}

fn opt(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.prec$}"),
        Some(_) => "inf".to_string(),
        None => "-".to_string(),
    }
}

fn p_text(p: Option<f64>) -> String {
    match p {
        Some(p) if p < 1e-4 => format!("{p:.1e}"),
        other => opt(other, 4),
    }
}

fn report_text(
    out: &mut String,
    fit: &CohortFit,
    model: &ErrorModel,
    model_out: Option<&Path>,
    rejects: Option<&Path>,
) {
    cohort_text(out, fit);
    subjects_text(out, fit);
    disagreements_text(out, fit);
    univariate_text(out, fit);
    say!(
        out,
        "multivariate model (Bayesian linear, prior {}): error % = intercept + sum of slope x feature",
        fit.options.prior.as_str()
    );
    for p in &fit.posteriors {
        posterior_text(out, p);
    }
    prediction_text(out, fit, model);
    match model_out {
        Some(path) => say!(out, "model written to {}", path.display()),
        None => say!(
            out,
            "(--out FILE writes the model; --json prints everything)"
        ),
    }
    if let Some(r) = rejects {
        say!(
            out,
            "{} skipped rows written to {}",
            fit.rejected,
            r.display()
        );
    }
}

/// Where the cohort came from, how many rows, the metric, the notes.
fn cohort_text(out: &mut String, fit: &CohortFit) {
    let o = &fit.options;
    say!(
        out,
        "cohort    {} ({} bytes, sha256 {})",
        fit.source,
        fit.bytes,
        fit.sha256
    );
    say!(
        out,
        "rows      {} used, {} rejected",
        fit.rows,
        fit.rejected
    );
    say!(
        out,
        "metric    {} ({})",
        o.metric.name(),
        o.metric.describe()
    );
    // remarks on the input go to stderr, beside the errors: the report stays the fit's
    for n in &fit.notes {
        tell!("note: {n}");
    }
    say!(out);
}

/// Each subject's computed errors against the stated ones (the first 50).
fn subjects_text(out: &mut String, fit: &CohortFit) {
    let shown = fit.subjects.len().min(50);
    say!(
        out,
        "{:<10} {:>9} {:>8} {:>10} {:>8}  agrees",
        "subject",
        "hip err%",
        "stated",
        "knee err%",
        "stated"
    );
    for s in &fit.subjects[..shown] {
        say!(
            out,
            "{:<10} {:>9.2} {:>8} {:>10.2} {:>8}  {}",
            s.subject,
            s.err_pct[0],
            opt(s.stated_pct[0], 2),
            s.err_pct[1],
            opt(s.stated_pct[1], 2),
            if s.agrees { "yes" } else { "NO" }
        );
    }
    if fit.subjects.is_empty() && fit.rows > 0 {
        say!(out, "(fitted from statistics: no row is listed)");
    } else if (fit.rows as usize) > shown {
        say!(
            out,
            "... {} more rows (--json lists the first 1000)",
            fit.rows as usize - shown
        );
    }
    say!(out);
}

/// The stated errors the ranges do not give (the first 20).
fn disagreements_text(out: &mut String, fit: &CohortFit) {
    say!(
        out,
        "stated values that disagree with the computed ones by more than 0.005: {}",
        fit.disagreement_count
    );
    for d in fit.disagreements.iter().take(20) {
        say!(
            out,
            "  line {} subject {} {}: stated {:.2}, computed {:.2}",
            d.line,
            d.subject,
            d.joint.as_str(),
            d.stated_pct,
            d.computed_pct
        );
    }
    if fit.disagreement_count > 20 {
        say!(out, "  ... and {} more", fit.disagreement_count - 20);
    }
    say!(out);
}

/// The univariate fits of each joint (Figs 14-15).
fn univariate_text(out: &mut String, fit: &CohortFit) {
    say!(
        out,
        "univariate fits: error % = intercept + slope x (least squares; Figs 14-15)"
    );
    say!(
        out,
        "{:<6} {:<10} {:>10} {:>10} {:>7} {:>9}  {}",
        "joint",
        "on",
        "slope",
        "intercept",
        "R2",
        "p",
        "95% CI of slope"
    );
    for j in Joint::ALL {
        for (u, f) in fit.univariate[j.index()].iter().zip(UNIVARIATE_FEATURES) {
            let ci = u
                .ci95
                .map_or("-".to_string(), |(lo, hi)| format!("[{lo:.4}, {hi:.4}]"));
            say!(
                out,
                "{:<6} {:<10} {:>10} {:>10} {:>7} {:>9}  {}",
                j.as_str(),
                f.as_str(),
                opt(u.slope, 4),
                opt(u.intercept, 3),
                opt(u.r2, 3),
                p_text(u.p_value),
                ci
            );
        }
    }
    say!(out);
}

/// The predictive interval of a new patient at the cohort's mean features.
fn prediction_text(out: &mut String, fit: &CohortFit, model: &ErrorModel) {
    // A new patient at the cohort's mean features, as an example of the predictive interval.
    let patient = fit.mean_patient();
    say!(
        out,
        "prediction for a new patient of {:.1} cm, {:.1} kg at n = {:.1} deg, d = {:.1} mm (95% interval includes the residual scatter):",
        patient.height_cm,
        patient.weight_kg,
        patient.n,
        patient.distance_mm
    );
    for j in Joint::ALL {
        let p = model.predict(j, &patient);
        say!(
            out,
            "  {:<5} {:.2} % (sd {:.2}, 95% {:.2} to {:.2})",
            j.as_str(),
            p.mean_pct,
            p.sd_pct,
            p.interval95_pct.0,
            p.interval95_pct.1
        );
    }
}

fn posterior_text(out: &mut String, p: &Posterior) {
    say!(
        out,
        "{:<6} {:<12} {:>11} {:>10} {:>12} {:>10}  source",
        p.joint.as_str(),
        "term",
        "mean",
        "sd",
        "prior mean",
        "prior sd"
    );
    let names: Vec<&str> = std::iter::once("intercept")
        .chain(p.features.iter().map(|f| f.as_str()))
        .collect();
    for (i, name) in names.iter().enumerate() {
        let prior = &p.prior[i];
        let post_var = p.covariance[i][i];
        let source = if i == 0 {
            ""
        } else {
            p.effect_source(p.features[i - 1]).as_str()
        };
        say!(
            out,
            "{:<6} {:<12} {:>11.5} {:>10.5} {:>12} {:>10}  {}",
            "",
            name,
            p.coefficients[i],
            post_var.max(0.0).sqrt(),
            format!("{}", prior.mean),
            prior.sd.map_or("flat".to_string(), |s| format!("{s}")),
            source
        );
    }
    let d = &p.diagnostics;
    let vif: Vec<String> = p
        .features
        .iter()
        .zip(&d.vif)
        .filter_map(|(f, v)| v.map(|v| format!("{} {}", f.as_str(), opt(Some(v), 2))))
        .collect();
    say!(
        out,
        "{:<6} sigma {:.3} %, dof {:.2}, rmse {:.3} %, loo rmse {} % ({}), condition number {}, VIF {}",
        "",
        p.sigma_pct,
        p.dof,
        d.rmse_pct,
        opt(d.loo_rmse_pct, 3),
        d.loo_method,
        opt(d.condition_number, 2),
        if vif.is_empty() { "-".to_string() } else { vif.join(", ") }
    );
    if !d.constant_features.is_empty() {
        say!(
            out,
            "{:<6} not varied by the data (slope = prior): {}",
            "",
            d.constant_features
                .iter()
                .map(|f| f.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}
