//! The JSON API: the same documents as the command line's `--json` (`POST /api/plan` prints
//! what `plan --json` prints), patients and their stored plans. Bodies are JSON objects in
//! the patients file's field names.

use std::sync::Arc;

use axum::extract::rejection::JsonRejection;
use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};
use serde_json::{json, Map, Value};

use super::compute::{field, fields_of_json, plan_of, short, what_if_of, Fields, SETTING_FIELDS};
use super::failure::{blocking, ApiError, Failure};
use super::records::{self, Measurements};
use super::session::Visitor;
use super::AppState;
use crate::cli::report::json_document;

/// The measurement fields of a patient record.
pub const MEASUREMENT_FIELDS: [&str; 5] =
    ["height_cm", "weight_kg", "thigh_mm", "shank_mm", "foot_mm"];

/// Why a plan of a stored patient refuses its measurement fields.
const MEASURED_ON_RECORD: &str =
    "the measurements come from the patient's record: record new ones there first";

/// The body as a JSON object, or the one-line reason it is not.
fn object(body: Result<Json<Value>, JsonRejection>) -> Result<Map<String, Value>, Failure> {
    match body {
        Ok(Json(Value::Object(m))) => Ok(m),
        Ok(Json(other)) => Err(Failure::BadInput(format!(
            "the body is {}: a JSON object of fields is required",
            short(&other.to_string())
        ))),
        Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => Err(Failure::TooLarge(format!(
            "the body is larger than the {} KiB allowed",
            super::MAX_BODY_BYTES / 1024
        ))),
        Err(e) => Err(Failure::BadInput(format!(
            "the body is not usable: {}",
            e.body_text().replace('\n', " ")
        ))),
    }
}

/// A record id in a path (`/patients/7`): a positive whole number.
pub fn record_id(text: &str, what: &str) -> Result<i64, Failure> {
    text.parse::<i64>()
        .ok()
        .filter(|id| *id > 0)
        .ok_or_else(|| {
            Failure::NotFound(format!(
                "no {what} record {:?}: record ids are whole numbers from 1",
                short(text)
            ))
        })
}

/// A document as `--json` prints it.
fn document(value: &Value) -> Result<Response, Failure> {
    let text = json_document(value).map_err(|e| Failure::Internal(e.to_string()))?;
    Ok(([(header::CONTENT_TYPE, "application/json")], text + "\n").into_response())
}

/// `GET /healthz`: the records answer.
pub async fn healthz(State(state): State<Arc<AppState>>) -> Result<Json<Value>, ApiError> {
    let version = blocking(move || {
        Ok(state
            .db
            .with(|c| Ok(c.query_row("PRAGMA user_version", [], |r| r.get::<_, i64>(0))?))?)
    })
    .await?;
    Ok(Json(
        json!({ "status": "ok", "schema_version": version, "version": env!("CARGO_PKG_VERSION") }),
    ))
}

/// `POST /api/plan`: the plan document of the fields.
pub async fn plan(
    State(state): State<Arc<AppState>>,
    body: Result<Json<Value>, JsonRejection>,
) -> Result<Response, ApiError> {
    let fields = fields_of_json(&object(body)?, &[], &[])?;
    let doc = blocking(move || Ok(plan_of(&state.model, &fields)?.document)).await?;
    Ok(document(&doc)?)
}

/// `POST /api/evaluate`: the what-if document of the fields and `n`, `distance_mm`.
pub async fn evaluate(
    State(state): State<Arc<AppState>>,
    body: Result<Json<Value>, JsonRejection>,
) -> Result<Response, ApiError> {
    let fields = fields_of_json(&object(body)?, &SETTING_FIELDS, &[])?;
    let doc = blocking(move || Ok(what_if_of(&state.model, &fields)?.1)).await?;
    Ok(document(&doc)?)
}

/// The measurements of a patient record's fields (required: height and weight), checked
/// against the same ranges as a plan.
pub fn measurements_of(state: &AppState, fields: &Fields) -> Result<Measurements, Failure> {
    let req = super::compute::request(
        &state.model,
        &fields
            .iter()
            .filter(|(k, _)| MEASUREMENT_FIELDS.contains(&k.as_str()))
            .cloned()
            .collect(),
    )?;
    let s = req.params.subject;
    Ok(Measurements {
        height_cm: s.height_cm,
        weight_kg: s.weight_kg,
        thigh_mm: s.thigh_mm,
        shank_mm: s.shank_mm,
        foot_mm: s.foot_mm,
    })
}

/// A pseudonymous id: 1 to 64 ASCII letters, digits, spaces and `- _ . : / #`. Plain ASCII
/// so that two ids that look alike are alike (no invisible, look-alike or reordering
/// characters); ids that differ only in case are one id (the records check).
pub fn check_pseudonym(id: Option<&str>) -> Result<String, Failure> {
    let id = id.map(str::trim).unwrap_or("");
    if id.is_empty() {
        return Err(Failure::BadInput(
            "patient: a pseudonymous id is required (no names: the clinic's own code for the patient)".to_string(),
        ));
    }
    let allowed = |c: char| c.is_ascii_alphanumeric() || " -_.:/#".contains(c);
    if id.len() > 64 || !id.chars().all(allowed) {
        return Err(Failure::BadInput(format!(
            "patient = {:?} is not allowed: 1 to 64 letters A-Z, digits, spaces and - _ . : / #",
            short(id)
        )));
    }
    Ok(id.to_string())
}

/// `POST /api/patients`: creates a patient → `{"id"}`.
pub async fn create_patient(
    State(state): State<Arc<AppState>>,
    Extension(who): Extension<Visitor>,
    body: Result<Json<Value>, JsonRejection>,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let body = object(body)?;
    let mut allowed: Vec<&str> = MEASUREMENT_FIELDS.to_vec();
    allowed.push("patient");
    if let Some(k) = body.keys().find(|k| !allowed.contains(&k.as_str())) {
        return Err(Failure::BadInput(format!(
            "{:?} is no field of a patient: allowed are {}",
            short(k),
            allowed.join(", ")
        ))
        .into());
    }
    let fields = fields_of_json(&body, &[], &[])?;
    let pseudonym = check_pseudonym(field(&fields, "patient"))?;
    let id = blocking(move || {
        let m = measurements_of(&state, &fields)?;
        Ok(state
            .db
            .write(|c| records::create_patient(c, &pseudonym, &m, &who.user))?)
    })
    .await?;
    Ok((StatusCode::CREATED, Json(json!({ "id": id }))))
}

/// `GET /api/patients/{id}`: the patient with the latest measurements.
pub async fn patient(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<records::Patient>, ApiError> {
    let id = record_id(&id, "patient")?;
    Ok(Json(
        blocking(move || Ok(state.db.with(|c| records::patient(c, id))?)).await?,
    ))
}

/// Plans a stored patient with the plan fields and stores the plan (blocking). A form that
/// showed the plan for other measurements than the record's latest is refused.
pub fn plan_and_store(
    state: &AppState,
    patient_id: i64,
    mut fields: Fields,
    shown_measurements: Option<i64>,
    who: &str,
) -> Result<records::StoredPlan, Failure> {
    let patient = state.db.with(|c| records::patient(c, patient_id))?;
    if let Some(shown) = shown_measurements.filter(|m| *m != patient.measurement_id) {
        return Err(Failure::Conflict(format!(
            "the patient's measurements changed since this plan was shown (record {shown}, now {}): plan again before saving",
            patient.measurement_id
        )));
    }
    fields.retain(|(k, _)| !MEASUREMENT_FIELDS.contains(&k.as_str()) && k != "patient");
    for (k, v) in patient.measurements.fields() {
        fields.push((k.to_string(), v));
    }
    let computed = plan_of(&state.model, &fields)?;
    let report = json_document(&computed.document).map_err(|e| Failure::Internal(e.to_string()))?;
    let setting = matches!(computed.plan.status, rehabplan_planner::PlanStatus::Solved)
        .then_some(computed.plan.evaluation.x);
    let limit_set = computed.document["request"]["limit_set"]
        .as_str()
        .unwrap_or("reference")
        .to_string();
    let inputs = super::compute::fields_json(&fields);
    let stored = state.db.write(|c| {
        records::save_plan(
            c,
            &records::NewPlan {
                patient_id,
                measurement_id: patient.measurement_id,
                inputs: &inputs,
                status: computed.plan.status.as_str(),
                setting,
                period_s: computed.req.params.period_s,
                limit_set: &limit_set,
                model: (&state.model.sha256, &state.model.json),
                report: &report,
                who,
            },
        )
    })?;
    Ok(stored)
}

/// `POST /api/patients/{id}/plans`: plans the patient with the body's plan fields (the
/// measurements come from the record) and stores it → the stored plan with its document.
pub async fn save_plan(
    State(state): State<Arc<AppState>>,
    Extension(who): Extension<Visitor>,
    Path(id): Path<String>,
    body: Result<Json<Value>, JsonRejection>,
) -> Result<(StatusCode, Json<records::StoredPlan>), ApiError> {
    let id = record_id(&id, "patient")?;
    let refused: Vec<(&str, &str)> = MEASUREMENT_FIELDS
        .iter()
        .map(|k| (*k, MEASURED_ON_RECORD))
        .chain([("patient", "the patient is the one in the path")])
        .collect();
    let fields = fields_of_json(&object(body)?, &[], &refused)?;
    let stored = blocking(move || plan_and_store(&state, id, fields, None, &who.user)).await?;
    Ok((StatusCode::CREATED, Json(stored)))
}

/// `GET /api/patients/{id}/plans`: the patient's stored plans, newest first.
pub async fn plans(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<Vec<records::StoredPlan>>, ApiError> {
    let id = record_id(&id, "patient")?;
    Ok(Json(
        blocking(move || Ok(state.db.with(|c| records::plans_of(c, id))?)).await?,
    ))
}

#[cfg(test)]
mod tests;
