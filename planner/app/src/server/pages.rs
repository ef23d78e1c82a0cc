//! The pages: patients, a patient with the plan form and history, a plan (computed or
//! stored), a what-if, the printable setup sheet, the audit trail, sign-in. Forms post with
//! the session's CSRF token; a bad value comes back on the same form, next to its field.

use std::sync::Arc;

use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::{Extension, Form};
use maud::{html, Markup};
use rehabplan_planner::plane::PlaneGrid;
use rehabplan_planner::PlanStatus;
use serde::Deserialize;
use serde_json::{Map, Value};

use super::api::{check_pseudonym, measurements_of, plan_and_store, record_id, MEASUREMENT_FIELDS};
use super::auth;
use super::compute::{
    cycle_at, field, is_plan_field, plan_with_plane, what_if_of, Computed, Fields, SETTING_FIELDS,
};
use super::failure::{blocking, Failure, PageError};
use super::records::{self, StoredPlan};
use super::session::Visitor;
use super::views::{self, dialled, layout};
use super::AppState;
use crate::cli::plots::{draw_cycle, draw_plane};

/// Grid of the page's (n, d) figure: coarser than `plan --svg`'s, so a plan page answers
/// within ~50 ms (each point is a full simulation).
const PAGE_PLANE_POINTS: (usize, usize) = (15, 21);

/// The search box.
#[derive(Deserialize)]
pub struct Search {
    #[serde(default)]
    q: String,
}

/// A form's CSRF token must be the session's (a form posted from another site has none).
fn check_csrf(v: &Visitor, form: &Fields) -> Result<(), Failure> {
    let sent = field(form, "csrf").unwrap_or("");
    if v.csrf.is_empty() || !auth::same_token(sent, &v.csrf) {
        return Err(Failure::Forbidden(
            "the form has expired or did not come from this server: reload the page and send it again".to_string(),
        ));
    }
    Ok(())
}

/// The field a one-line message is about (`height_cm: …`, `height_cm = 5 is …`), if any.
fn field_of(message: &str) -> Option<String> {
    let end = message.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))?;
    let field = &message[..end];
    let rest = &message[end..];
    (is_plan_field(field) || SETTING_FIELDS.contains(&field) || field == "patient")
        .then(|| rest.starts_with(": ") || rest.starts_with(" = "))
        .filter(|b| *b)
        .map(|_| field.to_string())
}

/// A bad input as (field, message) for the form; other failures stay failures.
fn form_error(f: Failure) -> Result<(String, String), Failure> {
    match f {
        Failure::BadInput(m) => Ok((field_of(&m).unwrap_or_default(), m)),
        Failure::Conflict(m) => Ok(("patient".to_string(), m)),
        other => Err(other),
    }
}

/// `GET /`: the patients, searched by pseudonymous id.
pub async fn patients(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Query(s): Query<Search>,
) -> Result<Markup, PageError> {
    let q = s.q.trim().to_string();
    let query = q.clone();
    let list = blocking(move || {
        Ok(state
            .db
            .with(|c| records::search_patients(c, &query, 200))?)
    })
    .await?;
    Ok(views::patients(&v, &q, &list, &[], None))
}

/// `POST /patients`: a new patient.
pub async fn create_patient(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Form(form): Form<Fields>,
) -> Result<Response, PageError> {
    check_csrf(&v, &form)?;
    let (st, who, fields) = (state.clone(), v.user.clone(), form.clone());
    let made = blocking(move || {
        let pseudonym = check_pseudonym(field(&fields, "patient"))?;
        let m = measurements_of(&st, &fields)?;
        Ok(st
            .db
            .write(|c| records::create_patient(c, &pseudonym, &m, &who))?)
    })
    .await;
    match made {
        Ok(id) => Ok(Redirect::to(&format!("/patients/{id}")).into_response()),
        Err(f) => {
            let error = form_error(f)?;
            let list =
                blocking(move || Ok(state.db.with(|c| records::search_patients(c, "", 200))?))
                    .await?;
            Ok((
                StatusCode::BAD_REQUEST,
                views::patients(&v, "", &list, &form, Some(&error)),
            )
                .into_response())
        }
    }
}

/// The patient page, with `form` in the plan form and the errors next to their fields.
async fn patient_page(
    state: Arc<AppState>,
    v: &Visitor,
    id: i64,
    form: Fields,
    error: Option<(String, String)>,
    measurement_retry: Option<(Fields, (String, String))>,
) -> Result<Markup, PageError> {
    let (p, history) = blocking(move || {
        let p = state.db.with(|c| records::patient(c, id))?;
        let history = state.db.with(|c| records::plans_of(c, id))?;
        Ok((p, history))
    })
    .await?;
    Ok(views::patient(
        v,
        &p,
        &history,
        &form,
        error.as_ref(),
        measurement_retry
            .as_ref()
            .map(|(typed, e)| (typed.as_slice(), e)),
    ))
}

/// `GET /patients/{id}`.
pub async fn patient(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
) -> Result<Markup, PageError> {
    let id = record_id(&id, "patient")?;
    patient_page(state, &v, id, Fields::new(), None, None).await
}

/// `POST /patients/{id}/measurements`: new measurements (the old ones are kept).
pub async fn record_measurements(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
    Form(form): Form<Fields>,
) -> Result<Response, PageError> {
    let id = record_id(&id, "patient")?;
    check_csrf(&v, &form)?;
    let (st, who) = (state.clone(), v.user.clone());
    // measurements_of reads only the measurement fields; the form comes back as typed
    let typed = form.clone();
    let done = blocking(move || {
        let m = measurements_of(&st, &form)?;
        Ok(st
            .db
            .write(|c| records::record_measurements(c, id, &m, &who))?)
    })
    .await;
    match done {
        Ok(_) => Ok(Redirect::to(&format!("/patients/{id}")).into_response()),
        Err(f) => {
            let error = form_error(f)?;
            let page =
                patient_page(state, &v, id, Fields::new(), None, Some((typed, error))).await?;
            Ok((StatusCode::BAD_REQUEST, page).into_response())
        }
    }
}

/// The plan fields of a form (no measurements: they come from the record), with the record's
/// measurements added.
fn with_measurements(form: &Fields, p: &records::Patient) -> Fields {
    let mut fields: Fields = form
        .iter()
        .filter(|(k, v)| {
            is_plan_field(k)
                && !MEASUREMENT_FIELDS.contains(&k.as_str())
                && k != "patient"
                && !v.trim().is_empty()
        })
        .cloned()
        .collect();
    for (k, v) in p.measurements.fields() {
        fields.push((k.to_string(), v));
    }
    fields
}

/// The form's own fields (what the plan form shows and the links carry).
fn form_fields(fields: &Fields) -> Fields {
    fields
        .iter()
        .filter(|(k, _)| !MEASUREMENT_FIELDS.contains(&k.as_str()))
        .cloned()
        .collect()
}

/// The figures of a computed plan: the (n, d) plane and, with a setting, the cycle.
fn figures_of(c: &Computed, grid: &PlaneGrid) -> Result<(Option<String>, Option<String>), Failure> {
    let plane = draw_plane(grid, &c.plan, "the (n, distance) plane of this plan")?;
    let cycle = match c.plan.status {
        PlanStatus::Solved => {
            let [n, d] = c.plan.evaluation.x;
            let (link, samples) = cycle_at(&c.req, n, d)?;
            let title = format!("n = {} deg, seat {} mm", dialled(n), dialled(d));
            Some(draw_cycle(&link, &samples, &title)?)
        }
        _ => None,
    };
    Ok((Some(plane), cycle))
}

/// A link that plans with `fields` and `changes` applied.
fn plan_link(patient: i64, fields: &Fields, changes: &Map<String, Value>) -> String {
    let mut f: Fields = fields
        .iter()
        .filter(|(k, _)| !changes.contains_key(k))
        .cloned()
        .collect();
    for (k, v) in changes {
        f.push((k.clone(), v.as_f64().map_or_else(|| v.to_string(), dialled)));
    }
    format!("/patients/{patient}/plan?{}", query_string(&f))
}

fn query_string(fields: &Fields) -> String {
    fields
        .iter()
        .map(|(k, v)| format!("{}={}", encode(k), encode(v)))
        .collect::<Vec<_>>()
        .join("&")
}

/// Percent-encoding of a query component.
fn encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// The body of a plan: the setting, advice, save and what-if, the numbers and the figures.
fn plan_body(
    v: &Visitor,
    patient: &records::Patient,
    fields: &Fields,
    doc: &Value,
    period_s: f64,
    figures: (Option<String>, Option<String>),
    stored: Option<&StoredPlan>,
) -> Markup {
    let own = form_fields(fields);
    let solved = doc["status"] == "solved";
    html! {
        (views::setting_panel(doc, period_s))
        (views::advice_list(doc, &|changes| plan_link(patient.id, &own, changes)))
        div.actions {
            @if let Some(s) = stored {
                a.button href={ "/plans/" (s.plan_id) "/sheet" } { "Printable setup sheet" }
                a.button.secondary href={ "/plans/" (s.plan_id) "/fhir.json" } { "FHIR R4B export" }
                @if solved { a.button.secondary href={ "/plans/" (s.plan_id) "/cycle.mot" } { "Cycle for OpenSim (.mot)" } }
            } @else {
                form method="post" action={ "/patients/" (patient.id) "/plans" } {
                    (views::csrf_field(v))
                    input type="hidden" name="measurement_id" value=(patient.measurement_id);
                    @for (k, val) in &own { input type="hidden" name=(k) value=(val); }
                    button type="submit" { @if solved { "Save this plan to the history" } @else { "Save to the history (no setting)" } }
                }
            }
            a.button.secondary href={ "/patients/" (patient.id) } { "Back to " (patient.pseudonym) }
        }
        @if solved {
            (views::what_if_form(patient.id, &own, &dialled(doc["n"].as_f64().unwrap_or(5.0)), &dialled(doc["distance_mm"].as_f64().unwrap_or(600.0)), None))
        }
        (views::setting_details(doc))
        (views::figures(figures.0.as_deref(), figures.1.as_deref()))
    }
}

/// `GET /patients/{id}/plan?…`: plans the patient with the form's fields (nothing stored).
pub async fn plan(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
    Query(form): Query<Fields>,
) -> Result<Response, PageError> {
    let id = record_id(&id, "patient")?;
    let st = state.clone();
    let (form2, who) = (form.clone(), v.user.clone());
    let done = blocking(move || {
        let p = st.db.with(|c| records::patient(c, id))?;
        let fields = with_measurements(&form2, &p);
        let (c, grid) = plan_with_plane(&st.model, &fields, PAGE_PLANE_POINTS)?;
        st.db
            .write(|c| records::note(c, &who, "planned (not saved)", Some(id), None))?;
        let figures = figures_of(&c, &grid)?;
        Ok((p, fields, c.document, c.req.params.period_s, figures))
    })
    .await;
    match done {
        Ok((p, fields, doc, period, figures)) => {
            let title = format!("Plan for {}", p.pseudonym);
            Ok(layout(
                &title,
                Some(&v),
                html! {
                    h1 { "Plan for " (p.pseudonym) }
                    p.muted { (patient_line(&p)) " Not saved yet." }
                    (plan_body(&v, &p, &fields, &doc, period, figures, None))
                    h2 { "Change the plan" }
                    (views::plan_form(p.id, &form_fields(&fields), None))
                },
            )
            .into_response())
        }
        Err(f) => {
            let error = form_error(f)?;
            let page = patient_page(state, &v, id, form, Some(error), None).await?;
            Ok((StatusCode::BAD_REQUEST, page).into_response())
        }
    }
}

fn patient_line(p: &records::Patient) -> String {
    let m = &p.measurements;
    format!(
        "Patient {}: {} cm, {} kg.",
        p.pseudonym,
        dialled(m.height_cm),
        dialled(m.weight_kg)
    )
}

/// `POST /patients/{id}/plans`: plans again from the fields (the page's numbers are never
/// trusted) and stores the plan.
pub async fn save_plan(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
    Form(form): Form<Fields>,
) -> Result<Response, PageError> {
    let id = record_id(&id, "patient")?;
    check_csrf(&v, &form)?;
    let shown = field(&form, "measurement_id").and_then(|m| m.parse::<i64>().ok());
    let fields: Fields = form.into_iter().filter(|(k, _)| is_plan_field(k)).collect();
    let who = v.user.clone();
    let stored = blocking(move || plan_and_store(&state, id, fields, shown, &who)).await?;
    Ok(Redirect::to(&format!("/plans/{}", stored.plan_id)).into_response())
}

/// `GET /patients/{id}/whatif?…&n=&distance_mm=`: every number at a setting the therapist
/// picks, and which limits it breaks.
pub async fn what_if(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
    Query(form): Query<Fields>,
) -> Result<Response, PageError> {
    let id = record_id(&id, "patient")?;
    let st = state.clone();
    let form2 = form.clone();
    let done = blocking(move || {
        let p = st.db.with(|c| records::patient(c, id))?;
        let mut fields = with_measurements(&form2, &p);
        fields.extend(
            form2
                .iter()
                .filter(|(k, _)| SETTING_FIELDS.contains(&k.as_str()))
                .cloned(),
        );
        let r = what_if_of(&st.model, &fields);
        Ok((p, fields, r))
    })
    .await?;
    let (p, fields, result) = done;
    let own: Fields = form_fields(&fields)
        .into_iter()
        .filter(|(k, _)| !SETTING_FIELDS.contains(&k.as_str()))
        .collect();
    let value = |k: &str| field(&form, k).unwrap_or("").to_string();
    let (status, body) = match result {
        Ok((_, doc)) => {
            let feasible = doc["feasible"].as_bool().unwrap_or(false);
            (
                StatusCode::OK,
                html! {
                    div.panel.(if feasible { "setting" } else { "nothing" }) {
                        div.big { @if feasible { "This setting keeps every limit" } @else { "This setting breaks a limit: do not use it" } }
                        p { "Seat " (value("distance_mm")) " mm, hip swing n " (value("n")) "°." }
                    }
                    (views::what_if_form(p.id, &own, &value("n"), &value("distance_mm"), None))
                    (views::setting_details(&doc["setting"].as_object().map_or(doc.clone(), |s| {
                        let mut merged = s.clone();
                        for k in ["warnings", "violations"] { merged.insert(k.to_string(), doc[k].clone()); }
                        merged.insert("status".to_string(), Value::String(if feasible { "what-if" } else { "not feasible" }.to_string()));
                        Value::Object(merged)
                    })))
                },
            )
        }
        Err(f) => {
            let error = form_error(f)?;
            (
                StatusCode::BAD_REQUEST,
                html! {
                    (views::what_if_form(p.id, &own, &value("n"), &value("distance_mm"), Some(&error)))
                    @if !SETTING_FIELDS.contains(&error.0.as_str()) { p.error role="alert" { (error.1) } }
                },
            )
        }
    };
    let page = layout(
        &format!("What if, {}", p.pseudonym),
        Some(&v),
        html! {
            h1 { "What if: " (p.pseudonym) }
            p.muted { (patient_line(&p)) " A what-if is not a plan and is not stored." }
            (body)
            p { a href={ "/patients/" (p.id) "/plan?" (query_string(&own)) } { "Back to the plan" } }
        },
    );
    Ok((status, page).into_response())
}

/// A stored plan with its patient and the plan that superseded it.
async fn stored(
    state: &Arc<AppState>,
    id: &str,
) -> Result<(StoredPlan, records::Patient, Option<i64>), Failure> {
    let id = record_id(id, "plan")?;
    let st = state.clone();
    blocking(move || {
        let plan = st.db.with(|c| records::plan(c, id))?;
        let patient = st.db.with(|c| records::patient(c, plan.patient_id))?;
        let newer = st.db.with(|c| records::superseded_by(c, id))?;
        Ok((plan, patient, newer))
    })
    .await
}

fn inputs_of(plan: &StoredPlan) -> Fields {
    plan.inputs
        .iter()
        .map(|(k, v)| {
            (
                k.clone(),
                v.as_str().map_or_else(|| v.to_string(), str::to_string),
            )
        })
        .collect()
}

/// `GET /plans/{id}`: a stored plan as it was saved; the figures are drawn anew from its
/// inputs (and say so if this version plans them differently).
pub async fn stored_plan(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
) -> Result<Markup, PageError> {
    let (plan, patient, newer) = stored(&state, &id).await?;
    let fields = inputs_of(&plan);
    let st = state.clone();
    let f2 = fields.clone();
    let same_model = plan.model_sha256 == state.model.sha256;
    let redrawn = blocking(move || {
        if !same_model {
            return Ok(None);
        }
        let (c, grid) = plan_with_plane(&st.model, &f2, PAGE_PLANE_POINTS)?;
        let again = matches!(c.plan.status, PlanStatus::Solved).then_some(c.plan.evaluation.x);
        Ok(Some((figures_of(&c, &grid)?, again)))
    })
    .await
    .ok()
    .flatten();
    let stored_setting = plan.n_deg.zip(plan.distance_mm).map(|(n, d)| [n, d]);
    let (figures, differs) = match redrawn {
        Some((f, again)) => (f, again != stored_setting),
        None => ((None, None), false),
    };
    let title = format!("Plan #{} for {}", plan.plan_id, patient.pseudonym);
    Ok(layout(
        &title,
        Some(&v),
        html! {
            h1 { "Plan #" (plan.plan_id) " for " (patient.pseudonym) }
            p.muted { "Saved " (plan.created_at.replace('T', " ").trim_end_matches('Z')) " UTC by " (plan.created_by) " for " (measured_with(&plan)) ", with rehabplan " (plan.binary_version) ", limit set " (plan.limit_set) ", error model " (plan.model_sha256.get(..12).unwrap_or("")) "." }
            @if let Some(n) = newer { p.note { "Superseded by " a href={ "/plans/" (n) } { "plan #" (n) } ": do not set up the machine from this one." } }
            @if differs { p.note { "This version of rehabplan plans these inputs differently now; the figures show today's plan, the numbers below are the stored ones." } }
            @if !same_model { p.note { "Planned with another error model than the server's: the figures are not drawn again." } }
            (plan_body(&v, &patient, &fields, &plan.plan, plan.period_s, figures, Some(&plan)))
        },
    ))
}

/// `GET /plans/{id}/sheet`: the printable setup sheet.
pub async fn setup_sheet(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
) -> Result<Markup, PageError> {
    let (plan, patient, newer) = stored(&state, &id).await?;
    let doc = &plan.plan;
    Ok(layout(
        &format!("Setup sheet, plan #{}", plan.plan_id),
        Some(&v),
        html! {
            div.sheet {
                h1 { "Pedal trainer setup — patient " (patient.pseudonym) }
                p { "Plan #" (plan.plan_id) ", saved " (plan.created_at.get(..10).unwrap_or("")) " by " (plan.created_by) ". Measurements this plan was made with: " (measured_with(&plan)) "." }
                @if let Some(n) = newer { p.note { "Superseded by plan #" (n) ": do not use this sheet." } }
                (views::setting_panel(doc, plan.period_s))
                @if doc["status"] == "solved" {
                    h2 { "Before the session" }
                    ol {
                        li { "Set the seat so the crank axis is " strong { (dialled(plan.distance_mm.unwrap_or(f64::NAN))) " mm" } " ahead of the hip joint, horizontally." }
                        li { "Set the hip swing amplitude to " strong { "n = " (dialled(plan.n_deg.unwrap_or(f64::NAN))) "°" } " (never above 7°)." }
                        li { "Set the cadence to one pedal revolution every " strong { (dialled(plan.period_s)) " s" } "." }
                        li { "Stop if the motion is not smooth or the patient reports pain." }
                    }
                    h2 { "Predicted errors" }
                p { @for (i, joint) in ["hip", "knee"].iter().enumerate() {
                    @if i > 0 { "; " }
                    (joint) " " (format!("{:.1}", doc["predicted_error_pct"][joint].as_f64().unwrap_or(f64::NAN))) " % (95 % prediction interval "
                    (format!("{:.1}", doc["prediction_interval_pct"][joint][0].as_f64().unwrap_or(f64::NAN))) "–"
                    (format!("{:.1}", doc["prediction_interval_pct"][joint][1].as_f64().unwrap_or(f64::NAN))) " %)"
                } "." }
            }
            @if doc["status"] == "solved" { div.sign { div { "Set up by (name, date)" } div { "Checked by (name, date)" } } }
                p.noprint { a.button href={ "/plans/" (plan.plan_id) } { "Back to the plan" } " " span.muted { "Print with the browser's print command: the navigation is left out." } }
            }
        },
    ))
}

/// `GET /audit`: the audit trail.
pub async fn audit(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
) -> Result<Markup, PageError> {
    let entries = blocking(move || Ok(state.db.with(|c| records::audit_trail(c, 200))?)).await?;
    Ok(views::audit(&v, &entries))
}

/// `GET /login`.
pub async fn login_form(Extension(v): Extension<Visitor>) -> Markup {
    views::login(&v, None)
}

/// `POST /login`: checks the password, at most [`auth::LOGIN_ATTEMPTS`] failures per name
/// and per address in [`auth::LOGIN_WINDOW`].
pub async fn login(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Form(form): Form<Fields>,
) -> Result<Response, PageError> {
    check_csrf(&v, &form)?;
    let get = |k: &str| field(&form, k).unwrap_or("").to_string();
    let (name, password) = (get("name"), get("password"));
    let keys = auth::sign_in_keys(&name, &v.client);
    let key_refs = [keys[0].as_str(), keys[1].as_str()];
    if let Some(wait) = state.limiter.wait_s(&key_refs) {
        let page = views::login(
            &v,
            Some(&format!(
                "Too many failed sign-ins: wait {wait} s and try again."
            )),
        );
        return Ok((StatusCode::TOO_MANY_REQUESTS, page).into_response());
    }
    let st = state.clone();
    let n2 = name.clone();
    let user = blocking(move || {
        let found = st.db.with(|c| records::user(c, &n2))?;
        Ok(found
            .filter(|(_, hash)| auth::verify_password(&password, hash))
            .map(|(id, _)| id))
    })
    .await?;
    let Some(user_id) = user else {
        state.limiter.failed(&key_refs);
        let page = views::login(&v, Some("The user name or the password is wrong."));
        return Ok((StatusCode::UNAUTHORIZED, page).into_response());
    };
    // a new session on sign-in (the old token could have been seen before)
    let (token, csrf) = (auth::random_hex(32), auth::random_hex(32));
    let old = v.session.clone();
    let hash = auth::token_hash(&token);
    blocking(move || {
        state.db.write(|c| {
            if let Some(old) = &old {
                records::end_session(c, old)?;
            }
            records::add_session(c, &hash, Some(user_id), &csrf, auth::session_expiry())?;
            records::note(c, &name, "signed in", None, None)
        })?;
        Ok(())
    })
    .await?;
    let mut r = Redirect::to("/").into_response();
    if let Ok(cookie) = axum::http::HeaderValue::from_str(&auth::session_cookie(&token)) {
        r.headers_mut()
            .append(axum::http::header::SET_COOKIE, cookie);
    }
    Ok(r)
}

/// `POST /logout`: ends the session.
pub async fn logout(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Form(form): Form<Fields>,
) -> Result<Response, PageError> {
    check_csrf(&v, &form)?;
    if let Some(hash) = v.session.clone() {
        blocking(move || Ok(state.db.write(|c| records::end_session(c, &hash))?)).await?;
    }
    Ok(Redirect::to("/login").into_response())
}

/// `GET /plans/{id}/fhir.json`: the stored plan as a FHIR R4B Bundle (CarePlan and
/// ServiceRequest, the setting as UCUM quantities, the patient by pseudonym only).
pub async fn fhir_export(
    State(state): State<Arc<AppState>>,
    Extension(v): Extension<Visitor>,
    Path(id): Path<String>,
) -> Result<Response, PageError> {
    use crate::exports::fhir::{bundle, PlanForExport, PredictedError};
    let (plan, patient, newer) = stored(&state, &id).await?;
    let doc = &plan.plan;
    let predicted = doc["predicted_error_pct"]["hip"]
        .as_f64()
        .zip(doc["predicted_error_pct"]["knee"].as_f64())
        .map(|(hip_pct, knee_pct)| PredictedError { hip_pct, knee_pct });
    let export = PlanForExport {
        plan_id: plan.plan_id,
        patient: patient.pseudonym.clone(),
        created: plan.created_at.clone(),
        author: plan.created_by.clone(),
        status: match plan.status.as_str() {
            "solved" => "solved",
            "infeasible" => "infeasible",
            _ => "not_converged",
        },
        superseded: newer.is_some(),
        focus: plan
            .inputs
            .get("focus")
            .and_then(Value::as_str)
            .unwrap_or("balanced")
            .to_string(),
        n_deg: plan.n_deg,
        distance_mm: plan.distance_mm,
        period_s: plan.period_s,
        predicted_error_pct: predicted,
        reason: doc
            .pointer("/reason/sentence")
            .and_then(Value::as_str)
            .map(str::to_string),
        binary_version: plan.binary_version.clone(),
        model_hash: plan.model_sha256.clone(),
    };
    let body = serde_json::to_string_pretty(&bundle(&export))
        .map_err(|e| Failure::Internal(e.to_string()))?;
    let (st, who, plan_id, patient_id) = (state.clone(), v.user.clone(), plan.plan_id, patient.id);
    blocking(move || {
        Ok(st.db.write(|c| {
            records::note(
                c,
                &who,
                "exported the plan (FHIR)",
                Some(patient_id),
                Some(plan_id),
            )
        })?)
    })
    .await?;
    Ok(attachment(
        "application/fhir+json",
        &format!("rehabplan-plan-{plan_id}.fhir.json"),
        body,
    ))
}

/// `GET /plans/{id}/cycle.mot`: the stored plan's training cycle as an OpenSim motion file.
pub async fn mot_export(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Response, PageError> {
    let (plan, _patient, _) = stored(&state, &id).await?;
    let (Some(n), Some(d)) = (plan.n_deg, plan.distance_mm) else {
        return Err(Failure::NotFound(format!(
            "plan #{} has no setting, so no cycle",
            plan.plan_id
        ))
        .into());
    };
    let fields = inputs_of(&plan);
    let st = state.clone();
    let plan_id = plan.plan_id;
    let text = blocking(move || {
        let req = super::compute::request(&st.model, &fields)?;
        let (_, samples) = cycle_at(&req, n, d)?;
        Ok(crate::exports::mot::mot_file(
            &format!("rehabplan plan {plan_id}"),
            &samples,
        ))
    })
    .await?;
    Ok(attachment(
        "text/plain; charset=utf-8",
        &format!("rehabplan-plan-{plan_id}.mot"),
        text,
    ))
}

/// A download: `body` as `content_type`, saved as `file_name`.
fn attachment(content_type: &'static str, file_name: &str, body: String) -> Response {
    use axum::http::header::{CONTENT_DISPOSITION, CONTENT_TYPE};
    let disposition = format!("attachment; filename=\"{file_name}\"");
    (
        [
            (CONTENT_TYPE, content_type.to_string()),
            (CONTENT_DISPOSITION, disposition),
        ],
        body,
    )
        .into_response()
}

/// The measurements a stored plan was made with (its own inputs, not the patient's latest).
fn measured_with(plan: &StoredPlan) -> String {
    let get = |k: &str| plan.inputs.get(k).and_then(Value::as_str);
    let mut words = format!(
        "{} cm, {} kg",
        get("height_cm").unwrap_or("?"),
        get("weight_kg").unwrap_or("?")
    );
    for (k, name) in [
        ("thigh_mm", "thigh"),
        ("shank_mm", "shank"),
        ("foot_mm", "foot"),
    ] {
        if let Some(v) = get(k) {
            words.push_str(&format!(", {name} {v} mm"));
        }
    }
    words
}
