//! The pages' HTML (maud): one layout, and a view per page. Plans are drawn from their JSON
//! document, the same one `plan --json` prints and the records store, so a stored plan looks
//! as it did when it was saved. No JavaScript: plain forms and links.

use axum::http::StatusCode;
use maud::{html, Markup, PreEscaped, DOCTYPE};
use rehabplan_planner::{Limit, Sense};
use serde_json::Value;

use super::records::{AuditEntry, Measurements, Patient, StoredPlan};
use super::session::Visitor;

const CSS: &str = r#"
:root { --ink:#1d2733; --muted:#5b6775; --line:#d5dbe2; --ok:#1f7a3f; --bad:#b3261e; --accent:#1f5fa8; --panel:#f5f7fa; }
* { box-sizing: border-box; }
body { font: 16px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: var(--ink); margin: 0; }
header { background: #1f3b57; color: #fff; padding: .6rem 1.5rem; display: flex; gap: 1.5rem; align-items: center; }
header a { color: #fff; text-decoration: none; } header .brand { font-weight: 700; font-size: 1.1rem; }
header .who { margin-left: auto; font-size: .9rem; opacity: .9; display: flex; gap: .8rem; align-items: center; }
header form { margin: 0; } header button { background: transparent; color: #fff; border: 1px solid #fff8; padding: .15rem .6rem; }
main { max-width: 1100px; margin: 0 auto; padding: 1rem 1.5rem 3rem; }
h1 { font-size: 1.5rem; margin: .8rem 0; } h2 { font-size: 1.15rem; margin: 1.6rem 0 .5rem; border-bottom: 1px solid var(--line); padding-bottom: .2rem; }
table { border-collapse: collapse; width: 100%; margin: .3rem 0; } th, td { text-align: left; padding: .3rem .5rem; border-bottom: 1px solid var(--line); vertical-align: top; }
th { font-weight: 600; color: var(--muted); font-size: .9rem; } td.num { font-variant-numeric: tabular-nums; white-space: nowrap; }
.panel { background: var(--panel); border: 1px solid var(--line); border-radius: 6px; padding: 1rem 1.2rem; margin: .8rem 0; }
.setting { border-left: 6px solid var(--ok); } .setting .big { font-size: 1.6rem; font-weight: 700; }
.setting dl { display: grid; grid-template-columns: max-content 1fr; gap: .4rem 1.2rem; margin: .4rem 0; } .setting dt { font-weight: 600; }
.nothing { border-left: 6px solid var(--bad); } .nothing .big { font-size: 1.3rem; font-weight: 700; color: var(--bad); }
.ok { color: var(--ok); font-weight: 600; } .broken { color: var(--bad); font-weight: 700; }
.muted { color: var(--muted); font-size: .92rem; } .note { background: #fff8e1; border: 1px solid #f0d98a; padding: .4rem .7rem; border-radius: 4px; margin: .3rem 0; }
form.grid, .fields { display: grid; grid-template-columns: repeat(auto-fill, minmax(220px, 1fr)); gap: .6rem 1rem; align-items: start; }
form.grid > div:last-child { align-self: end; }
label { display: flex; flex-direction: column; font-size: .9rem; color: var(--muted); gap: .15rem; }
input, select { font: inherit; padding: .35rem .45rem; border: 1px solid #aab4bf; border-radius: 4px; color: var(--ink); }
button, .button { font: inherit; background: var(--accent); color: #fff; border: 0; border-radius: 4px; padding: .45rem 1rem; cursor: pointer; text-decoration: none; display: inline-block; }
.button.secondary, button.secondary { background: #e3e8ee; color: var(--ink); }
.error { background: #fdecea; border: 1px solid #f5c2bd; color: var(--bad); padding: .6rem .9rem; border-radius: 4px; margin: .6rem 0; font-weight: 600; }
.field-error { color: var(--bad); font-size: .85rem; font-weight: 600; }
.figures { display: grid; grid-template-columns: 1fr; gap: 1rem; } .figures svg { width: 100%; height: auto; border: 1px solid var(--line); border-radius: 4px; }
details summary { cursor: pointer; color: var(--accent); margin: .4rem 0; }
.history td .changed { color: var(--muted); font-size: .9rem; }
.tag { display: inline-block; padding: 0 .45rem; border-radius: 3px; font-size: .8rem; font-weight: 600; }
.tag.current { background: #e2f3e7; color: var(--ok); } .tag.old { background: #eceff3; color: var(--muted); } .tag.none { background: #fdecea; color: var(--bad); }
.actions { display: flex; gap: .6rem; flex-wrap: wrap; margin: .8rem 0; align-items: center; } .actions form { margin: 0; }
@media print {
  header, .actions, .noprint, form { display: none !important; }
  main { max-width: none; padding: 0; } body { font-size: 12pt; } .panel { border: 1px solid #000; background: none; }
  .sheet .big { font-size: 20pt; } a { color: inherit; text-decoration: none; }
}
.sheet .sign { margin-top: 2.5rem; display: grid; grid-template-columns: 1fr 1fr; gap: 2rem; } .sheet .sign div { border-top: 1px solid #000; padding-top: .2rem; }
"#;

/// A bad value's field and its message.
pub type FieldMessage = (String, String);

/// The page around `body`, with the navigation and who is signed in.
pub fn layout(title: &str, visitor: Option<&Visitor>, body: Markup) -> Markup {
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (title) " — rehabplan" }
                style { (PreEscaped(CSS)) }
            }
            body {
                header {
                    a.brand href="/" { "rehabplan" }
                    a href="/" { "Patients" }
                    a href="/audit" { "Audit trail" }
                    @if let Some(v) = visitor {
                        span.who {
                            @if v.signed_in {
                                "signed in as " (v.user)
                                form method="post" action="/logout" {
                                    (csrf_field(v))
                                    button type="submit" { "Sign out" }
                                }
                            } @else {
                                "open on this workstation (no accounts)"
                            }
                        }
                    }
                }
                main { (body) }
            }
        }
    }
}

/// The hidden CSRF field every form carries.
pub fn csrf_field(v: &Visitor) -> Markup {
    html! { input type="hidden" name="csrf" value=(v.csrf); }
}

/// A page that says what went wrong.
pub fn error_page(status: StatusCode, message: &str) -> Markup {
    layout(
        status.canonical_reason().unwrap_or("Error"),
        None,
        html! {
            h1 { (status.canonical_reason().unwrap_or("Error")) }
            p.error { (message) }
            p { "Use the browser's back button to correct the input, or go to " a href="/" { "the patients" } "." }
        },
    )
}

/// A number as dialled (a setting is on its step's grid, so a short form is exact).
pub fn dialled(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn num(v: &Value, decimals: usize) -> String {
    v.as_f64()
        .map_or("—".to_string(), |x| format!("{x:.decimals$}"))
}

/// A form field for a number with its label, unit and current value; the error, if it is
/// this field's, shown next to it.
pub fn number_input(
    name: &str,
    label: &str,
    value: &str,
    error: Option<&(String, String)>,
) -> Markup {
    let err = error.filter(|(f, _)| f == name);
    html! {
        label {
            (label)
            input type="text" inputmode="decimal" name=(name) value=(value) aria-invalid=[err.map(|_| "true")];
            @if let Some((field, msg)) = err { span.field-error role="alert" { (at_field(field, msg)) } }
        }
    }
}

/// A message shown at its field, without the field's name (`height_cm = 1780 is not
/// allowed: …` → `1780 is not allowed: …`).
fn at_field(field: &str, message: &str) -> String {
    message
        .strip_prefix(field)
        .and_then(|rest| rest.strip_prefix(" = ").or_else(|| rest.strip_prefix(": ")))
        .unwrap_or(message)
        .to_string()
}

/// The patients page: search, the list, a new patient.
pub fn patients(
    v: &Visitor,
    query: &str,
    list: &[Patient],
    form: &[(String, String)],
    error: Option<&(String, String)>,
) -> Markup {
    let value = |k: &str| {
        form.iter()
            .find(|(n, _)| n == k)
            .map_or("", |(_, v)| v.as_str())
            .to_string()
    };
    layout(
        "Patients",
        Some(v),
        html! {
            h1 { "Patients" }
            form.actions method="get" action="/" {
                label { "Search by pseudonymous id" input type="search" name="q" value=(query) placeholder="e.g. P-0042"; }
                button type="submit" { "Search" }
                @if !query.is_empty() { a.button.secondary href="/" { "Show all" } }
            }
            @if list.is_empty() {
                p.muted { @if query.is_empty() { "No patients yet: add the first one below." } @else { "No patient id contains \u{201c}" (query) "\u{201d}." } }
            } @else {
                table {
                    thead { tr { th { "Patient" } th { "Height" } th { "Weight" } th { "Plans" } th { "Measured" } } }
                    tbody {
                        @for p in list {
                            tr {
                                td { a href={ "/patients/" (p.id) } { (p.pseudonym) } }
                                td.num { (dialled(p.measurements.height_cm)) " cm" }
                                td.num { (dialled(p.measurements.weight_kg)) " kg" }
                                td.num { (p.plans) }
                                td.muted { (day(&p.measured_at)) }
                            }
                        }
                    }
                }
            }
            h2 #new { "New patient" }
            @if let Some((field, msg)) = error.filter(|(f, _)| !f.is_empty() && !is_measurement(f) && f != "patient") {
                p.error role="alert" { (field) ": " (msg) }
            }
            @if let Some((f, msg)) = error.filter(|(f, _)| f.is_empty()) { p.error role="alert" { (msg) (f) } }
            form.grid method="post" action="/patients" {
                (csrf_field(v))
                label {
                    "Pseudonymous id (no names)"
                    input type="text" name="patient" value=(value("patient")) required aria-invalid=[error.filter(|(f, _)| f == "patient").map(|_| "true")];
                    @if let Some((f, msg)) = error.filter(|(f, _)| f == "patient") { span.field-error role="alert" { (at_field(f, msg)) } }
                }
                (measurement_inputs(&|k| value(k), error))
                div { button type="submit" { "Add patient" } }
            }
        },
    )
}

fn is_measurement(field: &str) -> bool {
    super::api::MEASUREMENT_FIELDS.contains(&field)
}

fn measurement_inputs(value: &dyn Fn(&str) -> String, error: Option<&(String, String)>) -> Markup {
    html! {
        (number_input("height_cm", "Height [cm], 100–230", &value("height_cm"), error))
        (number_input("weight_kg", "Weight [kg], 20–250", &value("weight_kg"), error))
        (number_input("thigh_mm", "Thigh hip→knee [mm], optional", &value("thigh_mm"), error))
        (number_input("shank_mm", "Shank knee→ankle [mm], optional", &value("shank_mm"), error))
        (number_input("foot_mm", "Foot ankle→pedal [mm], optional", &value("foot_mm"), error))
    }
}

/// The date part of an RFC 3339 time, and the minute.
fn day(t: &str) -> String {
    t.get(..16).unwrap_or(t).replace('T', " ")
}

/// The plan form's fields: name, label (with unit and range), and the select options.
const PLAN_FORM: [(&str, &str); 7] = [
    (
        "target_hip_rom_deg",
        "Target hip range [deg], 1–14 (default 14)",
    ),
    ("target_knee_rom_deg", "Target knee range [deg], optional"),
    ("period_s", "Seconds per pedal revolution (default 5)"),
    ("crank_mm", "Crank length [mm] (default 131)"),
    (
        "crank_height_mm",
        "Crank height to hip [mm] (default: calibrated)",
    ),
    ("distance_min_mm", "Seat travel from [mm] (default 400)"),
    ("distance_max_mm", "Seat travel to [mm] (default 900)"),
];

/// The advanced fields, folded away.
const PLAN_FORM_MORE: [(&str, &str); 8] = [
    ("n_min", "Smallest hip swing n [deg] (default 3)"),
    ("n_max", "Largest hip swing n [deg], at most 7 (default 7)"),
    ("knee_min_deg", "Smallest knee angle [deg]"),
    ("knee_max_deg", "Largest knee angle [deg]"),
    ("ankle_rom_max_deg", "Largest ankle arc [deg]"),
    ("crank_phase_deg", "Crank phase [deg] (default: calibrated)"),
    ("distance_step_mm", "Seat scale step [mm] (default 5)"),
    ("n_step_deg", "Hip swing step [deg] (default 0.1)"),
];

fn select(name: &str, label: &str, options: &[(&str, &str)], value: &str) -> Markup {
    html! {
        label { (label)
            select name=(name) {
                @for (v, words) in options {
                    option value=(v) selected[*v == value] { (words) }
                }
            }
        }
    }
}

/// The plan form of a patient, filled with `fields`.
pub fn plan_form(
    patient_id: i64,
    fields: &[(String, String)],
    error: Option<&(String, String)>,
) -> Markup {
    let value = |k: &str| {
        fields
            .iter()
            .find(|(n, _)| n == k)
            .map_or("", |(_, v)| v.as_str())
            .to_string()
    };
    let advanced_error = error.is_some_and(|(f, _)| PLAN_FORM_MORE.iter().any(|(n, _)| n == f));
    html! {
        @if let Some((f, msg)) = error.filter(|(f, _)| !PLAN_FORM.iter().chain(&PLAN_FORM_MORE).any(|(n, _)| n == f)) {
            p.error role="alert" { @if !f.is_empty() { (f) ": " } (msg) }
        }
        form method="get" action={ "/patients/" (patient_id) "/plan" } {
            div.fields {
                (select("focus", "Training focus", &[("balanced", "balanced: hip and knee"), ("hip", "hip: lowest hip error"), ("knee", "knee: lowest knee error")], &value("focus")))
                (select("limits", "Smoothness limits", &[("reference", "reference: the model at the article's motion (default)"), ("article", "article: Fig. 9 peaks as segment rates"), ("article-linear", "article-linear: Fig. 9 as centre-of-mass motion")], &value("limits")))
                (select("crank_direction", "Crank turns", &[("ccw", "counter-clockwise (default)"), ("cw", "clockwise")], &value("crank_direction")))
                @for (name, label) in PLAN_FORM { (number_input(name, label, &value(name), error)) }
            }
            details open[advanced_error] {
                summary { "More limits and device settings" }
                div.fields {
                    @for (name, label) in PLAN_FORM_MORE { (number_input(name, label, &value(name), error)) }
                }
            }
            div.actions { button type="submit" { "Plan" } }
        }
    }
}

/// A patient's page: measurements, the plan form, the history.
pub fn patient(
    v: &Visitor,
    p: &Patient,
    history: &[StoredPlan],
    form: &[(String, String)],
    error: Option<&(String, String)>,
    measurement_retry: Option<(&[(String, String)], &FieldMessage)>,
) -> Markup {
    let m = &p.measurements;
    let measurement_error = measurement_retry.map(|(_, e)| e);
    // after a bad value the form shows what was typed, never the stored values
    let current = |k: &str| -> String {
        if let Some((typed, _)) = measurement_retry {
            return typed
                .iter()
                .find(|(n, _)| n == k)
                .map_or(String::new(), |(_, v)| v.clone());
        }
        match k {
            "height_cm" => dialled(m.height_cm),
            "weight_kg" => dialled(m.weight_kg),
            "thigh_mm" => m.thigh_mm.map(dialled).unwrap_or_default(),
            "shank_mm" => m.shank_mm.map(dialled).unwrap_or_default(),
            _ => m.foot_mm.map(dialled).unwrap_or_default(),
        }
    };
    layout(
        &p.pseudonym,
        Some(v),
        html! {
            h1 { "Patient " (p.pseudonym) }
            p.muted { "Record " (p.id) ", created " (day(&p.created_at)) " by " (p.created_by) ". Measurements of " (day(&p.measured_at)) ": " (measurement_words(m)) "." }
            h2 { "Plan a training setting" }
            (plan_form(p.id, form, error))
            h2 { "Plan history" }
            (history_table(history))
            h2 { "Measurements" }
            details open[measurement_error.is_some()] {
                summary { "Record new measurements (the old ones are kept with the plans made from them)" }
                form.grid method="post" action={ "/patients/" (p.id) "/measurements" } {
                    (csrf_field(v))
                    (measurement_inputs(&current, measurement_error))
                    div { button type="submit" { "Record measurements" } }
                }
            }
        },
    )
}

fn measurement_words(m: &Measurements) -> String {
    let mut s = format!("{} cm, {} kg", dialled(m.height_cm), dialled(m.weight_kg));
    for (name, v) in [
        ("thigh", m.thigh_mm),
        ("shank", m.shank_mm),
        ("foot", m.foot_mm),
    ] {
        match v {
            Some(v) => s.push_str(&format!(", {name} {} mm", dialled(v))),
            None => s.push_str(&format!(", {name} scaled from height")),
        }
    }
    s
}

/// The setting of a stored plan in words ("n 6.9°, seat 620 mm") or "no setting".
fn setting_words(p: &StoredPlan) -> String {
    match (p.n_deg, p.distance_mm) {
        (Some(n), Some(d)) => format!(
            "seat {} mm, hip swing n {}°, {} s per revolution",
            dialled(d),
            dialled(n),
            dialled(p.period_s)
        ),
        _ => "no setting: nothing safe to set".to_string(),
    }
}

/// What changed from the plan before (inputs and the setting), in words.
pub fn changes(newer: &StoredPlan, older: Option<&StoredPlan>) -> Vec<String> {
    let Some(older) = older else {
        return vec!["first plan".to_string()];
    };
    let mut out = Vec::new();
    let mut keys: Vec<&String> = newer.inputs.keys().chain(older.inputs.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let (a, b) = (older.inputs.get(k), newer.inputs.get(k));
        if a != b {
            let text = |v: Option<&Value>| {
                v.and_then(Value::as_str)
                    .map_or("default".to_string(), str::to_string)
            };
            out.push(format!("{k} {} → {}", text(a), text(b)));
        }
    }
    if (newer.n_deg, newer.distance_mm) != (older.n_deg, older.distance_mm) {
        out.push(format!(
            "setting: {} → {}",
            setting_words(older),
            setting_words(newer)
        ));
    }
    if newer.model_sha256 != older.model_sha256 {
        out.push("another error model".to_string());
    }
    if out.is_empty() {
        out.push("nothing changed".to_string());
    }
    out
}

fn history_table(history: &[StoredPlan]) -> Markup {
    html! {
        @if history.is_empty() {
            p.muted { "No stored plans yet: plan above, then save the plan." }
        } @else {
            table.history {
                thead { tr { th { "Plan" } th { "Saved" } th { "Setting" } th { "What changed" } } }
                tbody {
                    @let current = history.iter().find(|p| p.n_deg.is_some()).map(|p| p.plan_id);
                    @for (i, p) in history.iter().enumerate() {
                        tr {
                            td { a href={ "/plans/" (p.plan_id) } { "#" (p.plan_id) } " "
                                @if p.n_deg.is_none() { span.tag.none { (p.status) ": no setting" } }
                                @else if Some(p.plan_id) == current { span.tag.current { "current" } } @else { span.tag.old { "superseded" } } }
                            td.muted { (day(&p.created_at)) br; "by " (p.created_by) }
                            td { (setting_words(p)) }
                            td { @for c in changes(p, history.get(i + 1)) { span.changed { (c) } br; } }
                        }
                    }
                }
            }
        }
    }
}

/// The words of a limit's name (the name itself if it is none we know).
fn limit_words(name: &str) -> String {
    name.parse::<Limit>()
        .map_or(name.to_string(), |l| l.words().to_string())
}

/// Whether a limit is an upper bound (`≤`); a lower bound is `≥`.
fn at_most(name: &str) -> bool {
    name.parse::<Limit>()
        .map_or(true, |l| l.sense() == Sense::AtMost)
}

/// Whether a constraint of a document holds (as the planner checks it: within 1e-6 of its
/// scale); one whose loop does not close does not.
fn holds(c: &Value) -> bool {
    let name = c["constraint"].as_str().unwrap_or("");
    let (Some(v), Some(limit)) = (c["value"].as_f64(), c["limit"].as_f64()) else {
        return false;
    };
    let slack = 1e-6 * limit.abs().max(1.0);
    if at_most(name) {
        v <= limit + slack
    } else {
        v >= limit - slack
    }
}

fn limit_unit(name: &str) -> String {
    name.parse::<Limit>()
        .map_or(String::new(), |l| l.unit().to_string())
}

/// What to set on the machine (or why nothing can be set): the opening of a plan.
pub fn setting_panel(doc: &Value, period_s: f64) -> Markup {
    let solved = doc["status"] == "solved";
    html! {
        @if solved {
            div.panel.setting {
                div.big { "Set on the machine" }
                dl {
                    dt { "Seat distance" } dd { span.big { (dialled(doc["distance_mm"].as_f64().unwrap_or(f64::NAN))) " mm" } br; span.muted { "crank axis ahead of the hip joint, horizontally" } }
                    dt { "Hip swing n" } dd { span.big { (dialled(doc["n"].as_f64().unwrap_or(f64::NAN))) "°" } br; span.muted { "the thigh swings this far either way: a " (dialled(2.0 * doc["n"].as_f64().unwrap_or(f64::NAN))) "° hip range" } }
                    dt { "Cadence" } dd { "one pedal revolution every " (dialled(period_s)) " s (" (format!("{:.1}", 60.0 / period_s)) " per minute)" }
                }
                @if let Some(t) = doc.get("tolerance").filter(|t| !t.is_null()) {
                    p.muted { "Safe as dialled: every limit holds for n " (num(&t["n"][0], 2)) "–" (num(&t["n"][1], 2)) "° and seat " (num(&t["distance_mm"][0], 1)) "–" (num(&t["distance_mm"][1], 1)) " mm (half a scale step either way)." }
                }
            }
        } @else {
            div.panel.nothing {
                div.big { "Nothing to set" }
                p { @if doc["status"] == "infeasible" { "No setting of this device keeps every limit for this patient." } @else { "The planner did not converge: no setting is recommended." } }
                @if let Some(s) = doc.pointer("/reason/sentence").and_then(Value::as_str) { p { strong { "Why: " } (s) } }
            }
        }
    }
}

/// Advice for a patient with no safe setting, each with a link that plans with the change.
pub fn advice_list(
    doc: &Value,
    replan: &dyn Fn(&serde_json::Map<String, Value>) -> String,
) -> Markup {
    let advice = doc["advice"].as_array().cloned().unwrap_or_default();
    html! {
        @if doc["status"] != "solved" {
            h2 { "What would make a plan possible" }
            @if advice.is_empty() {
                p { "None found: no single change of crank height, crank length, period or smallest n plans this patient." }
            }
            ul {
                @for a in &advice {
                    li { (a["sentence"].as_str().unwrap_or("")) " "
                        @if let Some(flags) = a["flags"].as_object() { a href=(replan(flags)) { "Plan with this change" } } }
                }
            }
        }
    }
}

/// The numbers of a setting: predicted errors, targets, ranges, every limit, why, notes.
pub fn setting_details(doc: &Value) -> Markup {
    let has_setting = doc.get("constraints").is_some_and(|c| c.is_array());
    html! {
        @if has_setting {
            h2 { "Predicted joint-angle errors" }
            table {
                thead { tr { th { "Joint" } th { "Predicted error" } th { "95 % prediction interval" } } }
                tbody {
                    @for joint in ["hip", "knee"] {
                        tr { td { (joint) } td.num { (num(&doc["predicted_error_pct"][joint], 2)) " %" }
                             td.num { (num(&doc["prediction_interval_pct"][joint][0], 2)) " to " (num(&doc["prediction_interval_pct"][joint][1], 2)) " %" } }
                    }
                }
            }
            h2 { "Range of motion" }
            table {
                thead { tr { th { "Joint" } th { "Range" } th { "Target" } th { "From – to" } } }
                tbody {
                    @for (joint, target) in [("hip", "hip_rom_deg"), ("knee", "knee_rom_deg"), ("ankle", "")] {
                        tr {
                            td { (joint) }
                            td.num { @if let (Some(lo), Some(hi)) = (doc["ranges"][joint]["min_deg"].as_f64(), doc["ranges"][joint]["max_deg"].as_f64()) { (format!("{:.1}", hi - lo)) "°" } }
                            td.num { @if !target.is_empty() { @match doc["targets"][target]["requested"].as_f64() { Some(t) => { "asked " (format!("{t:.1}")) "°" }, None => { "no target" } } } }
                            td.num { (num(&doc["ranges"][joint]["min_deg"], 1)) "° – " (num(&doc["ranges"][joint]["max_deg"], 1)) "°" }
                        }
                    }
                }
            }
            p.muted { "Hip: thigh to the downward vertical (90° = thigh horizontal). Knee: between thigh and shank (180° = straight). Ankle: the model's angle between the shank and the ankle-to-pedal link, not the anatomical foot angle." }
        }
        @let binding = doc["binding"].as_array().cloned().unwrap_or_default();
        @if doc["status"] == "solved" {
            h2 { "Why the plan is what it is" }
            @if binding.is_empty() { p { "No limit binds: the plan balances the predicted errors against the target range of motion." } }
            ul { @for b in &binding { li { (b["explanation"].as_str().unwrap_or("")) } } }
        }
        @if has_setting {
            @let constraints = doc["constraints"].as_array().cloned().unwrap_or_default();
            @let broken = constraints.iter().filter(|c| !holds(c)).count();
            @let outside = doc["violations"].as_array().cloned().unwrap_or_default();
            @if !outside.is_empty() {
                h2 { "What this setting breaks" }
                ul { @for v in &outside {
                    @let name = v["constraint"].as_str().unwrap_or("");
                    li.broken { (limit_words(name)) ": "
                        @match v["amount"].as_f64() { Some(a) => { "by " (format!("{a:.2}")) " " (limit_unit(name)) }, None => { "the loop does not close" } } }
                } }
            }
            h2 { "Every limit at this setting" }
            p { @if broken == 0 && outside.is_empty() { span.ok { "All " (constraints.len()) " limits hold." } }
                @else if broken == 0 { "The " (constraints.len()) " limits below hold; the setting breaks what is listed above." }
                @else { span.broken { (broken) " of " (constraints.len()) " limits are broken." } } }
            details open[broken > 0] {
                summary { "Show every limit" }
            table {
                thead { tr { th { "" } th { "Limit" } th { "Value" } th { "Allowed" } } }
                tbody {
                    @for c in doc["constraints"].as_array().into_iter().flatten() {
                        @let name = c["constraint"].as_str().unwrap_or("");
                        @let (value, limit) = (c["value"].as_f64(), c["limit"].as_f64().unwrap_or(f64::NAN));
                        @let at_most = at_most(name);
                        tr {
                            td { @if holds(c) { span.ok { "ok" } } @else { span.broken { "BROKEN" } } }
                            td { (limit_words(name)) }
                            td.num { @match value { Some(v) => { (format!("{v:.2}")) " " (limit_unit(name)) }, None => { "the loop does not close" } } }
                            td.num { (if at_most { "≤ " } else { "≥ " }) (format!("{limit:.2}")) " " (limit_unit(name)) }
                        }
                    }
                }
            }
            }
        }
        @for w in doc["warnings"].as_array().into_iter().flatten() { p.note { "Note: " (w.as_str().unwrap_or("")) } }
    }
}

/// The figures: the (n, d) plane and the cycle at the setting.
pub fn figures(plane: Option<&str>, cycle: Option<&str>) -> Markup {
    html! {
        @if plane.is_some() || cycle.is_some() {
            h2 { "Figures" }
            div.figures {
                @if let Some(svg) = plane { figure { (PreEscaped(svg)) figcaption.muted { "The (n, distance) plane: the safe region, the objective's contours, the limits that bind, and the plan." } } }
                @if let Some(svg) = cycle { figure { (PreEscaped(svg)) figcaption.muted { "One training cycle at this setting: the joint angles over a pedal revolution." } } }
            }
        }
    }
}

/// The what-if form: another n and distance for the same patient and fields.
pub fn what_if_form(
    patient_id: i64,
    fields: &[(String, String)],
    n: &str,
    d: &str,
    error: Option<&(String, String)>,
) -> Markup {
    html! {
        form.actions method="get" action={ "/patients/" (patient_id) "/whatif" } {
            @for (k, v) in fields.iter().filter(|(k, _)| k != "n" && k != "distance_mm") { input type="hidden" name=(k) value=(v); }
            (number_input("n", "What if hip swing n [deg]", n, error))
            (number_input("distance_mm", "and seat distance [mm]", d, error))
            button.secondary type="submit" { "Check this setting" }
        }
    }
}

/// An audit trail page.
pub fn audit(v: &Visitor, entries: &[AuditEntry]) -> Markup {
    layout(
        "Audit trail",
        Some(v),
        html! {
            h1 { "Audit trail" }
            p.muted { "Who did what, newest first (the latest 200). The trail is append-only." }
            table {
                thead { tr { th { "When (UTC)" } th { "Who" } th { "What" } th { "Patient" } th { "Plan" } } }
                tbody {
                    @for e in entries {
                        tr { td.muted { (day(&e.at)) } td { (e.who) } td { (e.action) }
                             td { @if let Some((id, name)) = &e.patient { a href={ "/patients/" (id) } { (name) } } }
                             td { @if let Some(id) = e.plan_id { a href={ "/plans/" (id) } { "#" (id) } } } }
                    }
                }
            }
        },
    )
}

/// The sign-in page.
pub fn login(v: &Visitor, error: Option<&str>) -> Markup {
    layout(
        "Sign in",
        Some(v),
        html! {
            h1 { "Sign in" }
            @if let Some(e) = error { p.error role="alert" { (e) } }
            form.grid method="post" action="/login" style="max-width:480px" {
                (csrf_field(v))
                label { "User name" input type="text" name="name" autocomplete="username" required; }
                label { "Password" input type="password" name="password" autocomplete="current-password" required; }
                div { button type="submit" { "Sign in" } }
            }
        },
    )
}
