//! Every input path of the crate, fed arbitrary and mutated data: the cohort CSV reader
//! ([`fit_reader`]) and the model-file loader ([`ErrorModel::from_json`]).
//!
//! Properties: nothing panics; an error is one non-empty line (a cohort error names its line);
//! a result holds only finite numbers, and a loaded model predicts a finite mean and interval
//! for any reasonable patient.

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::FileFailurePersistence;
use rehabplan_fits::job::{Quiet, PAPER_COHORT_CSV};
use rehabplan_fits::model_file::EMBEDDED_MODEL_JSON;
use rehabplan_fits::{
    fit_reader, BadRowPolicy, CohortFit, ErrorModel, Feature, FitOptions, FitsError, Joint,
    PatientFeatures, PriorKind,
};
use serde_json::Value;

const CASES: u32 = 256;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: CASES,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/fuzz_inputs.proptest-regressions",
        ))),
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------- checks

/// An error is one non-empty line that names what it is about: a cohort error its file and
/// line, a model error its file, an unidentifiable model its joint.
fn check_error(e: &FitsError, name: &str) -> std::result::Result<(), TestCaseError> {
    let s = e.to_string();
    prop_assert!(!s.trim().is_empty(), "empty message: {e:?}");
    prop_assert!(!s.contains(['\n', '\r']), "not one line: {s:?}");
    match e {
        FitsError::Csv { line, .. } => {
            prop_assert!(*line >= 1);
            prop_assert!(s.starts_with(&format!("{name}: line {line}")), "{s}");
        }
        FitsError::NotIdentifiable { .. } => {
            prop_assert!(s.starts_with("hip error model: ") || s.starts_with("knee error model: "));
        }
        FitsError::Numerical(_) => {
            prop_assert!(false, "bad input reported as a numerical failure: {s}")
        }
        _ => prop_assert!(
            s.starts_with(&format!("{name}: ")),
            "does not name {name}: {s}"
        ),
    }
    prop_assert!(e.is_bad_input());
    Ok(())
}

fn finite(what: &str, v: f64) -> std::result::Result<(), TestCaseError> {
    prop_assert!(v.is_finite(), "{what} = {v}");
    Ok(())
}

fn finite_all<'a>(
    what: &str,
    vs: impl IntoIterator<Item = &'a f64>,
) -> std::result::Result<(), TestCaseError> {
    for v in vs {
        finite(what, *v)?;
    }
    Ok(())
}

/// Reasonable patients: the article's cohort and the device's range, at their corners.
fn patients() -> Vec<PatientFeatures> {
    let mut out = Vec::new();
    for height_cm in [150.0, 175.0, 200.0] {
        for weight_kg in [45.0, 110.0] {
            for (n, distance_mm) in [(5.0, 480.0), (10.0, 680.0), (7.0, 582.0)] {
                out.push(PatientFeatures {
                    height_cm,
                    weight_kg,
                    n,
                    distance_mm,
                });
            }
        }
    }
    out
}

/// A loaded model predicts finite means and intervals, with σ > 0, and reads back its own file.
fn check_model(m: &ErrorModel) -> std::result::Result<(), TestCaseError> {
    for j in Joint::ALL {
        let s = m.sigma_pct(j);
        prop_assert!(s.is_finite() && s > 0.0, "sigma {s}");
        for x in patients() {
            let p = m.predict(j, &x);
            finite("mean", p.mean_pct)?;
            finite("sd", p.sd_pct)?;
            finite("interval low", p.interval95_pct.0)?;
            finite("interval high", p.interval95_pct.1)?;
            prop_assert!(
                p.sd_pct >= s * (1.0 - 1e-9),
                "sd {} below sigma {s}",
                p.sd_pct
            );
            prop_assert!(p.interval95_pct.0 <= p.mean_pct && p.mean_pct <= p.interval95_pct.1);
        }
        for f in Feature::ALL {
            if let Some(c) = m.coefficient(j, f) {
                finite("coefficient", c)?;
                finite("coefficient sd", m.coefficient_sd(j, f).unwrap())?;
            }
            m.effect_source(j, f);
        }
    }
    let back = ErrorModel::from_json(&m.to_json(), "again.json");
    prop_assert!(
        back.is_ok(),
        "its own file is refused: {}",
        back.unwrap_err()
    );
    Ok(())
}

/// A fit holds only finite numbers and makes a valid model.
fn check_fit(fit: &CohortFit) -> std::result::Result<(), TestCaseError> {
    prop_assert!(fit.rows >= 1);
    for s in &fit.subjects {
        finite_all("subject error", &s.err_pct)?;
    }
    finite_all("mean", &fit.moments.mean)?;
    finite_all("co-moment", fit.moments.comoment.iter().flatten())?;
    for u in fit.univariate.iter().flatten() {
        let ci = u.ci95.map(|(a, b)| [a, b]);
        finite_all(
            "univariate",
            u.slope
                .iter()
                .chain(&u.intercept)
                .chain(&u.r2)
                .chain(&u.p_value)
                .chain(ci.iter().flatten()),
        )?;
        if let Some(p) = u.p_value {
            prop_assert!((0.0..=1.0).contains(&p), "p = {p}");
        }
    }
    for p in &fit.posteriors {
        finite_all("coefficient", &p.coefficients)?;
        finite_all("covariance", p.covariance.iter().flatten())?;
        finite_all("centre", &p.centre)?;
        finite_all("centred coefficient", &p.centred_coefficients)?;
        finite_all("centred covariance", p.centred_covariance.iter().flatten())?;
        finite("p_eff", p.p_eff)?;
        finite("dof", p.dof)?;
        prop_assert!(p.sigma_pct.is_finite() && p.sigma_pct > 0.0);
        finite("rmse", p.diagnostics.rmse_pct)?;
    }
    check_model(&ErrorModel::from_fit(fit))
}

fn options() -> impl Strategy<Value = FitOptions> {
    (
        prop::sample::select(vec![1usize, 7, 64, 8 << 20]),
        prop::sample::select(vec![1usize, 13, 512 << 10]),
        prop::sample::select(vec![BadRowPolicy::Fail, BadRowPolicy::Skip]),
        prop::sample::select(vec![
            Feature::DEFAULT.to_vec(),
            vec![Feature::HeightCm],
            vec![Feature::HeightCm, Feature::WeightKg, Feature::Bmi],
            Feature::ALL.to_vec(),
        ]),
        prop::sample::select(vec![PriorKind::Paper, PriorKind::None]),
    )
        .prop_map(
            |(batch_bytes, piece_bytes, on_bad_row, features, prior)| FitOptions {
                batch_bytes,
                piece_bytes,
                on_bad_row,
                features,
                prior,
                ..FitOptions::default()
            },
        )
}

fn run_csv(bytes: &[u8], opts: &FitOptions) -> std::result::Result<(), TestCaseError> {
    let name = "fuzz.csv";
    match fit_reader(bytes, name, opts, &mut Quiet) {
        Ok(fit) => check_fit(&fit),
        Err(e) => check_error(&e, name),
    }
}

// ---------------------------------------------------------------- cohort mutations

/// Cell values that have broken readers before: empty, not-a-number, overflowing, tiny,
/// negative, unicode digits, quotes, separators.
const ODD_CELLS: &[&str] = &[
    "",
    " ",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "Infinity",
    "-1e308",
    "1e308",
    "1e400",
    "-1e400",
    "1e-400",
    "4.9e-324",
    "1e-300",
    "0",
    "-0",
    "-1",
    "+5",
    ".",
    "1.",
    "0x10",
    "1_000",
    "170cm",
    "١٧٠",
    "🦀",
    "ü",
    "\"",
    "\"\"",
    "\"170\"",
    "\"1,2\"",
    ",",
    "\n",
    "\r\n",
    "\r",
    "\t170\t",
    "\u{0}",
    "\u{feff}",
    "179.99999999999999",
    "180.00000000000003",
    "100000000000000000000000000",
];

fn cell_value() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => prop::sample::select(ODD_CELLS).prop_map(str::to_string),
        2 => any::<String>(),
        2 => any::<f64>().prop_map(|v| v.to_string()),
        1 => (0.0..250.0f64).prop_map(|v| format!("{v:.2}")),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    /// One cell (row 0 is the header) replaced.
    Cell(Index, Index, String),
    /// The text cut at a byte.
    Truncate(Index),
    /// A byte inserted.
    Insert(Index, u8),
    /// Up to 8 bytes deleted.
    Delete(Index, usize),
    /// A header field repeated at the end of the header.
    DuplicateHeader(Index),
    /// A header field removed from the header only.
    RemoveHeaderField(Index),
    /// A column removed from every line.
    RemoveColumn(Index),
    /// Every line end made CRLF.
    Crlf,
    /// A UTF-8 byte-order mark in front.
    Bom,
    /// A line repeated.
    DuplicateLine(Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        6 => (any::<Index>(), any::<Index>(), cell_value()).prop_map(|(r, c, v)| Mutation::Cell(r, c, v)),
        1 => any::<Index>().prop_map(Mutation::Truncate),
        2 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::Insert(i, b)),
        2 => (any::<Index>(), 1usize..8).prop_map(|(i, n)| Mutation::Delete(i, n)),
        1 => any::<Index>().prop_map(Mutation::DuplicateHeader),
        1 => any::<Index>().prop_map(Mutation::RemoveHeaderField),
        2 => any::<Index>().prop_map(Mutation::RemoveColumn),
        1 => Just(Mutation::Crlf),
        1 => Just(Mutation::Bom),
        1 => any::<Index>().prop_map(Mutation::DuplicateLine),
    ]
}

fn lines_of(text: &[u8]) -> Vec<Vec<u8>> {
    text.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect()
}

fn cells_of(line: &[u8]) -> Vec<Vec<u8>> {
    line.split(|&c| c == b',').map(<[u8]>::to_vec).collect()
}

fn join(parts: &[Vec<u8>], sep: u8) -> Vec<u8> {
    parts.join(&sep)
}

fn apply(text: &mut Vec<u8>, m: &Mutation) {
    let mut lines = lines_of(text);
    match m {
        Mutation::Cell(r, c, v) => {
            let r = r.index(lines.len());
            let mut cells = cells_of(&lines[r]);
            let c = c.index(cells.len());
            cells[c] = v.as_bytes().to_vec();
            lines[r] = join(&cells, b',');
        }
        Mutation::Truncate(i) => {
            text.truncate(i.index(text.len() + 1));
            return;
        }
        Mutation::Insert(i, b) => {
            text.insert(i.index(text.len() + 1), *b);
            return;
        }
        Mutation::Delete(i, n) => {
            if !text.is_empty() {
                let at = i.index(text.len());
                text.drain(at..(at + n).min(text.len()));
            }
            return;
        }
        Mutation::DuplicateHeader(i) => {
            let mut cells = cells_of(&lines[0]);
            let c = cells[i.index(cells.len())].clone();
            cells.push(c);
            lines[0] = join(&cells, b',');
        }
        Mutation::RemoveHeaderField(i) => {
            let mut cells = cells_of(&lines[0]);
            cells.remove(i.index(cells.len()));
            lines[0] = join(&cells, b',');
        }
        Mutation::RemoveColumn(i) => {
            let c = i.index(cells_of(&lines[0]).len());
            for line in &mut lines {
                let mut cells = cells_of(line);
                if c < cells.len() {
                    cells.remove(c);
                }
                *line = join(&cells, b',');
            }
        }
        Mutation::Crlf => {
            for line in &mut lines {
                line.push(b'\r');
            }
            if let Some(last) = lines.last_mut() {
                last.pop();
            }
        }
        Mutation::Bom => {
            text.splice(0..0, *b"\xEF\xBB\xBF");
            return;
        }
        Mutation::DuplicateLine(i) => {
            let l = lines[i.index(lines.len())].clone();
            lines.push(l);
        }
    }
    *text = join(&lines, b'\n');
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn cohort_reader_survives_arbitrary_bytes(
        bytes in prop::collection::vec(any::<u8>(), 0..600),
        after_header in any::<bool>(),
        opts in options(),
    ) {
        let mut text = Vec::new();
        if after_header {
            text.extend_from_slice(PAPER_COHORT_CSV.lines().next().unwrap().as_bytes());
            text.push(b'\n');
        }
        text.extend_from_slice(&bytes);
        run_csv(&text, &opts)?;
    }

    #[test]
    fn cohort_reader_survives_csv_like_noise(
        noise in "[0-9a-z_.,\"\r\n +-]{0,400}",
        opts in options(),
    ) {
        let text = format!("{}\n{noise}", PAPER_COHORT_CSV.lines().next().unwrap());
        run_csv(text.as_bytes(), &opts)?;
    }

    #[test]
    fn cohort_reader_survives_mutations_of_the_article_cohort(
        mutations in prop::collection::vec(mutation(), 1..5),
        opts in options(),
    ) {
        let mut text = PAPER_COHORT_CSV.as_bytes().to_vec();
        for m in &mutations {
            apply(&mut text, m);
        }
        run_csv(&text, &opts)?;
    }
}

// ---------------------------------------------------------------- valid but extreme cohorts

/// A value of an allowed range, often at its ends or just inside them.
fn edgy(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        2 => lo..=hi,
        1 => prop::sample::select(vec![lo, hi, lo + (hi - lo) * 1e-9, hi - (hi - lo) * 1e-9]),
    ]
}

/// A (min, max) pair of angles in (0, 180] deg, min < max.
fn range_pair() -> impl Strategy<Value = (f64, f64)> {
    (edgy(1.0, 170.0), edgy(1e-6, 9.0)).prop_map(|(lo, w)| (lo, (lo + w).min(180.0)))
}

fn valid_row() -> impl Strategy<Value = String> {
    (
        edgy(100.0, 230.0),
        edgy(20.0, 250.0),
        edgy(1e-6, 45.0),
        edgy(100.0, 2000.0),
        [range_pair(), range_pair(), range_pair(), range_pair()],
    )
        .prop_map(|(h, w, n, d, r)| {
            // Measured ranges near the simulated ones, so that the errors stay below the limit.
            let near = |(a, b): (f64, f64), (x, y): (f64, f64)| {
                let lo = a * (0.5 + x / 360.0);
                (lo, lo.max(b * (0.5 + y / 360.0)) + 1e-3)
            };
            let (hs, ks) = (r[0], r[1]);
            let (he, ke) = (near(hs, r[2]), near(ks, r[3]));
            format!(
                "{h},{w},{n},{d},{},{},{},{},{},{},{},{}",
                hs.0, hs.1, he.0, he.1, ks.0, ks.1, ke.0, ke.1
            )
        })
}

proptest! {
    #![proptest_config(config())]

    /// Whatever valid rows a cohort has (one row, constant or nearly constant features, values
    /// at the ends of their ranges), its fit is finite and makes a model the loader accepts.
    #[test]
    fn extreme_valid_cohorts_fit_to_loadable_models(
        rows in prop::collection::vec(valid_row(), 1..30),
        copies in 1usize..4,
        opts in options(),
    ) {
        let mut text = String::from("subject,height_cm,weight_kg,n,distance_mm,hip_sim_min,hip_sim_max,hip_exp_min,hip_exp_max,knee_sim_min,knee_sim_max,knee_exp_min,knee_exp_max\n");
        for (i, r) in rows.iter().cycle().take(rows.len() * copies).enumerate() {
            text.push_str(&format!("{i},{r}\n"));
        }
        run_csv(text.as_bytes(), &opts)?;
    }
}

// ---------------------------------------------------------------- model-file mutations

fn odd_value() -> impl Strategy<Value = Value> {
    prop::sample::select(vec![
        serde_json::json!(0),
        serde_json::json!(-1),
        serde_json::json!(-0.0),
        serde_json::json!(1e-300),
        serde_json::json!(-1e-300),
        serde_json::json!(1e300),
        serde_json::json!(-1e300),
        serde_json::json!(f64::MAX),
        serde_json::json!(u64::MAX),
        serde_json::json!(i64::MIN),
        serde_json::json!(2.5),
        serde_json::json!(1e15),
        serde_json::json!("NaN"),
        serde_json::json!(""),
        serde_json::json!("hip"),
        serde_json::json!(null),
        serde_json::json!(true),
        serde_json::json!([]),
        serde_json::json!([1.0, 2.0]),
        serde_json::json!({}),
        serde_json::json!({"mean": 0.0, "sd": 1.0, "source": "x"}),
        serde_json::json!("bmi"),
        serde_json::json!("worst"),
        serde_json::json!("none"),
        serde_json::json!(["height_cm"]),
        serde_json::json!(["bmi", "n"]),
    ])
}

#[derive(Debug, Clone)]
enum Edit {
    /// A node replaced by an odd value.
    Replace(Index, Value),
    /// A number scaled.
    Scale(Index, f64),
    /// An object key (or array element) removed.
    Remove(Index),
    /// An array's last element repeated.
    Lengthen(Index),
    /// The version changed.
    Version(u64),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (any::<Index>(), odd_value()).prop_map(|(i, v)| Edit::Replace(i, v)),
        3 => (any::<Index>(), prop::sample::select(vec![-1.0, 0.0, 1e-200, 1e200, 1e308, 2.0, -1e308]))
            .prop_map(|(i, s)| Edit::Scale(i, s)),
        2 => any::<Index>().prop_map(Edit::Remove),
        2 => any::<Index>().prop_map(Edit::Lengthen),
        1 => prop::sample::select(vec![0u64, 2, u64::MAX]).prop_map(Edit::Version),
    ]
}

/// JSON pointers of every node under `v` (not the root).
fn pointers(v: &Value, at: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                let p = format!("{at}/{}", k.replace('~', "~0").replace('/', "~1"));
                out.push(p.clone());
                pointers(child, &p, out);
            }
        }
        Value::Array(items) => {
            for (i, child) in items.iter().enumerate() {
                let p = format!("{at}/{i}");
                out.push(p.clone());
                pointers(child, &p, out);
            }
        }
        _ => {}
    }
}

fn pick(v: &Value, i: &Index, keep: impl Fn(&Value) -> bool) -> Option<String> {
    let mut all = Vec::new();
    pointers(v, "", &mut all);
    all.retain(|p| keep(v.pointer(p).expect("listed")));
    (!all.is_empty()).then(|| all[i.index(all.len())].clone())
}

fn edit_model(v: &mut Value, e: &Edit) {
    match e {
        Edit::Replace(i, new) => {
            if let Some(p) = pick(v, i, |_| true) {
                *v.pointer_mut(&p).unwrap() = new.clone();
            }
        }
        Edit::Scale(i, s) => {
            if let Some(p) = pick(v, i, Value::is_number) {
                let node = v.pointer_mut(&p).unwrap();
                let x = node.as_f64().unwrap() * s;
                // Infinite products stay as they were: JSON has no infinity (see `numbers`).
                if let Some(n) = serde_json::Number::from_f64(x) {
                    *node = Value::Number(n);
                }
            }
        }
        Edit::Remove(i) => {
            if let Some(p) = pick(v, i, |_| true) {
                let (parent, last) = p.rsplit_once('/').unwrap();
                let last = last.replace("~1", "/").replace("~0", "~");
                match v.pointer_mut(parent).unwrap() {
                    Value::Object(map) => {
                        map.remove(&last);
                    }
                    Value::Array(items) => {
                        items.remove(last.parse::<usize>().unwrap());
                    }
                    _ => unreachable!("a parent"),
                }
            }
        }
        Edit::Lengthen(i) => {
            if let Some(p) = pick(v, i, |n| n.as_array().is_some_and(|a| !a.is_empty())) {
                let items = v.pointer_mut(&p).unwrap().as_array_mut().unwrap();
                items.push(items.last().unwrap().clone());
            }
        }
        Edit::Version(n) => v["version"] = Value::from(*n),
    }
}

/// Number tokens JSON can write but `f64` cannot hold, or that are not JSON at all.
const ODD_NUMBERS: &[&str] = &[
    "1e400",
    "-1e400",
    "1e-400",
    "NaN",
    "Infinity",
    "-Infinity",
    "1e999999999",
    "0e0",
    "-0",
    "00",
    "1.",
    "+1",
    "0x1",
];

/// Replaces the `i`-th number token of `text` by `token`.
fn replace_number(text: &str, i: &Index, token: &str) -> String {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut k = 0;
    while k < bytes.len() {
        let c = bytes[k];
        let in_string = bytes[..k].iter().filter(|&&b| b == b'"').count() % 2 == 1;
        if !in_string && (c.is_ascii_digit() || c == b'-') {
            let start = k;
            while k < bytes.len()
                && matches!(bytes[k], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E')
            {
                k += 1;
            }
            spans.push(start..k);
        } else {
            k += 1;
        }
    }
    if spans.is_empty() {
        return text.to_string();
    }
    let span = spans[i.index(spans.len())].clone();
    format!("{}{token}{}", &text[..span.start], &text[span.end..])
}

fn run_model(text: &str) -> std::result::Result<(), TestCaseError> {
    let name = "fuzz_model.json";
    match ErrorModel::from_json(text, name) {
        Ok(m) => check_model(&m),
        Err(e) => check_error(&e, name),
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn model_loader_survives_arbitrary_text(
        text in prop_oneof![any::<String>(), "[\\[\\]{}\":, 0-9a-z.eE+-]{0,200}"],
    ) {
        run_model(&text)?;
    }

    #[test]
    fn model_loader_survives_edits_of_the_embedded_model(
        edits in prop::collection::vec(edit(), 1..4),
        token in prop::option::weighted(0.3, (any::<Index>(), prop::sample::select(ODD_NUMBERS))),
    ) {
        let mut v: Value = serde_json::from_str(EMBEDDED_MODEL_JSON).unwrap();
        for e in &edits {
            edit_model(&mut v, e);
        }
        let mut text = serde_json::to_string_pretty(&v).unwrap();
        if let Some((i, t)) = token {
            text = replace_number(&text, &i, t);
        }
        run_model(&text)?;
    }
}

#[test]
fn the_embedded_inputs_pass_the_checks() {
    run_csv(PAPER_COHORT_CSV.as_bytes(), &FitOptions::default()).unwrap();
    run_model(EMBEDDED_MODEL_JSON).unwrap();
}
