//! Requests in the patients file's field names (JSON keys, form fields) → the library's plan
//! and what-if, and their documents: the same calls and reports as `plan --json` and
//! `evaluate --json`.

use rehabplan_model::input_range::{check_distance_mm, AMPLITUDE_DEG};
use rehabplan_model::kinematics::Linkage;
use rehabplan_planner::batch::{plan_fields, NUMERIC_COLUMNS, WORD_COLUMNS};
use rehabplan_planner::plane::PlaneGrid;
use rehabplan_planner::report::{EvaluateReport, PlanReport};
use rehabplan_planner::Bounds;
use rehabplan_planner::{advice_for, evaluate, plan, Plan, PlanRequest};
use serde_json::{Map, Value};

use super::failure::Failure;
use super::ModelInUse;

/// The fields of a plan request, name → text, in the patients file's names.
pub type Fields = Vec<(String, String)>;

/// The two extra fields of a what-if: the setting.
pub const SETTING_FIELDS: [&str; 2] = ["n", "distance_mm"];

/// The text of field `name`, if given.
pub fn field<'a>(fields: &'a Fields, name: &str) -> Option<&'a str> {
    fields
        .iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.as_str())
}

/// The training cycle of `req`'s patient at n [deg] and distance d [mm], 200 steps.
pub fn cycle_at(
    req: &PlanRequest,
    n: f64,
    d: f64,
) -> Result<(Linkage, Vec<rehabplan_model::cycle::Sample>), Failure> {
    let link = Linkage::new(&req.subject, &req.device.at_distance(d / 1000.0));
    let cycle = rehabplan_model::Cycle {
        amplitude_rad: n.to_radians(),
        period_s: req.params.period_s,
        steps: 200,
    };
    let samples = rehabplan_model::cycle::simulate(&link, &cycle)
        .map_err(|e| Failure::Internal(format!("the cycle at the stored setting: {e}")))?;
    Ok((link, samples))
}

/// Whether `name` is a field of a plan request.
pub fn is_plan_field(name: &str) -> bool {
    NUMERIC_COLUMNS.contains(&name) || WORD_COLUMNS.contains(&name)
}

/// The fields of a JSON object: numbers and text; null is "not given". Unknown keys are
/// refused (a misspelt key would silently take the default), as is any key in `refused`.
pub fn fields_of_json(
    body: &Map<String, Value>,
    extra: &[&str],
    refused: &[(&str, &str)],
) -> Result<Fields, Failure> {
    let mut out = Fields::new();
    for (key, value) in body {
        if let Some((_, why)) = refused.iter().find(|(k, _)| k == key) {
            return Err(Failure::BadInput(format!("{key}: {why}")));
        }
        if !is_plan_field(key) && !extra.contains(&key.as_str()) {
            let mut allowed: Vec<&str> = NUMERIC_COLUMNS
                .iter()
                .chain(&WORD_COLUMNS)
                .copied()
                .collect();
            allowed.extend(extra);
            allowed.retain(|k| !refused.iter().any(|(r, _)| r == k));
            return Err(Failure::BadInput(format!(
                "{:?} is no field: allowed are {}",
                short(key),
                allowed.join(", ")
            )));
        }
        let text = match value {
            Value::Null => continue,
            Value::Number(n) => n.to_string(),
            Value::String(s) => s.clone(),
            other => {
                return Err(Failure::BadInput(format!(
                    "{key}: {} is not allowed: a number or text",
                    short(&other.to_string())
                )))
            }
        };
        out.push((key.clone(), text));
    }
    Ok(out)
}

/// At most 40 characters of a value, for a message.
pub fn short(s: &str) -> String {
    if s.chars().count() <= 40 {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(40).collect::<String>())
    }
}

/// The validated plan request of `fields`.
pub fn request(model: &ModelInUse, fields: &Fields) -> Result<PlanRequest, Failure> {
    let plan_fields = plan_fields(
        fields
            .iter()
            .filter(|(k, _)| is_plan_field(k))
            .map(|(k, v)| (k.as_str(), v.as_str())),
    )
    .map_err(|e| Failure::BadInput(format!("{}: {}", e.field, e.reason)))?;
    plan_fields
        .request(model.model.clone())
        .map_err(|e| Failure::BadInput(e.to_string()))
}

/// A computed plan and its document.
pub struct Computed {
    /// The request.
    pub req: PlanRequest,
    /// The plan.
    pub plan: Plan,
    /// The plan document, as `plan --json` prints it.
    pub document: Value,
}

/// Plans `fields` (blocking: CPU work).
pub fn plan_of(model: &ModelInUse, fields: &Fields) -> Result<Computed, Failure> {
    planned(request(model, fields)?)
}

/// The plan of `fields` and the (n, d) plane of its request on a `points` grid, computed
/// side by side (the plane needs only the request's box, not the plan).
pub fn plan_with_plane(
    model: &ModelInUse,
    fields: &Fields,
    points: (usize, usize),
) -> Result<(Computed, PlaneGrid), Failure> {
    let req = request(model, fields)?;
    let (computed, grid) = rayon::join(
        || planned(req.clone()),
        || PlaneGrid::sample(&req, &Bounds::of(&req), points),
    );
    Ok((computed?, grid))
}

fn planned(req: PlanRequest) -> Result<Computed, Failure> {
    let p = plan(&req).map_err(|e| Failure::BadInput(e.to_string()))?;
    let advice = advice_for(&req, &p).map_err(|e| Failure::BadInput(e.to_string()))?;
    let document = serde_json::to_value(PlanReport::of(&req, &p, &advice))
        .map_err(|e| Failure::Internal(e.to_string()))?;
    Ok(Computed {
        req,
        plan: p,
        document,
    })
}

/// The what-if document of `fields` with their `n` and `distance_mm` (blocking: CPU work).
pub fn what_if_of(model: &ModelInUse, fields: &Fields) -> Result<(PlanRequest, Value), Failure> {
    let req = request(model, fields)?;
    let value = |name: &str| -> Result<f64, Failure> {
        let text = field(fields, name)
            .map(str::trim)
            .filter(|v| !v.is_empty())
            .ok_or_else(|| Failure::BadInput(format!("{name}: a value is required")))?;
        text.parse()
            .map_err(|_| Failure::BadInput(format!("{name}: {:?} is not a number", short(text))))
    };
    let (n, d) = (value(SETTING_FIELDS[0])?, value(SETTING_FIELDS[1])?);
    AMPLITUDE_DEG
        .check(n)
        .map_err(|e| Failure::BadInput(e.to_string()))?;
    check_distance_mm(d, req.params.distance_mm).map_err(|e| Failure::BadInput(e.to_string()))?;
    let (e, violations) = evaluate(&req, n, d);
    let doc = serde_json::to_value(EvaluateReport::of(&req, &e, &violations))
        .map_err(|e| Failure::Internal(e.to_string()))?;
    Ok((req, doc))
}

/// The fields as a JSON object (what a stored plan keeps as its inputs).
pub fn fields_json(fields: &Fields) -> Map<String, Value> {
    fields
        .iter()
        .filter(|(_, v)| !v.trim().is_empty())
        .map(|(k, v)| (k.clone(), Value::String(v.trim().to_string())))
        .collect()
}
