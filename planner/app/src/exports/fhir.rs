//! A stored plan as a FHIR R4B `Bundle` of type `collection`: a `CarePlan` and, when the plan
//! has a setting, the `ServiceRequest` that orders it.
//!
//! | element | holds |
//! |---|---|
//! | `Bundle.entry[].fullUrl` | `urn:uuid:` ids derived from the plan id ([`entry_uuid`]) |
//! | `CarePlan.status` | `active`; `revoked` once a newer plan superseded it |
//! | `CarePlan.intent` | `plan` |
//! | `CarePlan.identifier` | the plan id (system [`PLAN_SYSTEM`]) |
//! | `CarePlan.subject`, `ServiceRequest.subject` | the patient: a `Patient` reference by pseudonym identifier only ([`PATIENT_SYSTEM`]), no name, no resource |
//! | `CarePlan.created`, `ServiceRequest.authoredOn` | when the plan was made (RFC 3339, UTC) |
//! | `CarePlan.author`, `ServiceRequest.requester` | who made it: a `Practitioner` by the clinic server's user id ([`USER_SYSTEM`]) |
//! | `CarePlan.description` | the plan in one sentence (focus and setting, or that there is none) |
//! | `CarePlan.activity[0].reference` | the `ServiceRequest` (no `detail`: FHIR's cpl-3 allows one of the two) |
//! | `CarePlan.note` | the predicted joint-angle errors; for a plan with no setting, that no setting is safe and why; the binary's version and the model's hash |
//! | `ServiceRequest.status`, `.intent`, `.basedOn` | `active`/`revoked`, `order`, the `CarePlan` |
//! | `ServiceRequest.orderDetail[]` | the setting, one entry per dial: its name as text and its value as a UCUM `Quantity` (`deg` hip swing amplitude n, `mm` man-machine distance d, `s` cycle period T) in the extension [`SETTING_VALUE_URL`] |
//!
//! Why an extension: in R4B `ServiceRequest.orderDetail` is a `CodeableConcept` (R5 added
//! `orderDetail.parameter.valueQuantity`), and `CarePlan.activity.detail.quantity` holds one
//! amount, not three settings; an extension on each `orderDetail` keeps every dial a coded
//! quantity. A plan with no setting (infeasible, not converged) has no `ServiceRequest` and no
//! quantity anywhere: nothing that looks like a setting is exported, as in `plan --json`.
//!
//! The structs below carry only the elements used; `None` and empty lists are left out.

use serde::Serialize;
use sha2::{Digest, Sha256};

/// UCUM, the system of every `Quantity`.
pub const UCUM: &str = "http://unitsofmeasure.org";
/// The namespace of rehabplan's identifier systems and extension (no published definitions
/// yet: a deployment that publishes them changes this one prefix).
macro_rules! base {
    () => {
        "https://example.invalid/rehabplan/fhir"
    };
}
/// Identifier system of plan ids.
pub const PLAN_SYSTEM: &str = concat!(base!(), "/plan");
/// Identifier system of patient pseudonyms.
pub const PATIENT_SYSTEM: &str = concat!(base!(), "/patient-pseudonym");
/// Identifier system of the clinic server's users.
pub const USER_SYSTEM: &str = concat!(base!(), "/user");
/// Extension on a `ServiceRequest.orderDetail`: the value of that dial (`valueQuantity`).
pub const SETTING_VALUE_URL: &str = concat!(base!(), "/StructureDefinition/setting-value");

/// What the export needs of a stored plan, in clinical units.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanForExport {
    /// The plan's id in the records.
    pub plan_id: i64,
    /// The patient's pseudonymous id (never a name).
    pub patient: String,
    /// When the plan was made: RFC 3339 in UTC, e.g. `2026-12-15T09:30:00Z`.
    pub created: String,
    /// Who made it: the clinic server's user id.
    pub author: String,
    /// The plan's status as `plan --json` gives it: `solved`, `infeasible`, `not_converged`.
    /// Only a `solved` plan with both dials exports a setting.
    pub status: &'static str,
    /// A newer plan superseded this one (exported as `revoked`).
    pub superseded: bool,
    /// The training focus: `hip`, `knee` or `balanced`.
    pub focus: String,
    /// Hip swing amplitude n [deg] (absent: no setting).
    pub n_deg: Option<f64>,
    /// Man-machine distance d [mm] (absent: no setting).
    pub distance_mm: Option<f64>,
    /// Cycle period T [s].
    pub period_s: f64,
    /// Predicted joint-angle errors at the setting [%] (absent: no setting).
    pub predicted_error_pct: Option<PredictedError>,
    /// Why there is no setting, in words (the plan's reason sentence; absent: none given).
    pub reason: Option<String>,
    /// The version of the binary that made the plan.
    pub binary_version: String,
    /// The hash of the model the plan was made with.
    pub model_hash: String,
}

/// Predicted joint-angle errors [%].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictedError {
    /// Hip [%].
    pub hip_pct: f64,
    /// Knee [%].
    pub knee_pct: f64,
}

/// The dials of a plan with a setting.
struct Setting {
    n_deg: f64,
    distance_mm: f64,
}

impl PlanForExport {
    fn setting(&self) -> Option<Setting> {
        match (self.status, self.n_deg, self.distance_mm) {
            ("solved", Some(n_deg), Some(distance_mm)) => Some(Setting { n_deg, distance_mm }),
            _ => None,
        }
    }
}

/// A FHIR `Bundle`.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Bundle {
    resource_type: &'static str,
    id: String,
    #[serde(rename = "type")]
    kind: &'static str,
    entry: Vec<Entry>,
}

/// One entry of a bundle.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Entry {
    full_url: String,
    resource: Resource,
}

/// The resources a plan's bundle holds.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Resource {
    /// The plan.
    CarePlan(CarePlan),
    /// The order of its setting.
    ServiceRequest(ServiceRequest),
}

/// A FHIR `CarePlan`.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct CarePlan {
    resource_type: &'static str,
    id: String,
    identifier: Vec<Identifier>,
    status: &'static str,
    intent: &'static str,
    title: String,
    description: String,
    subject: Reference,
    created: String,
    author: Reference,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    activity: Vec<Activity>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    note: Vec<Annotation>,
}

/// A FHIR `ServiceRequest`.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct ServiceRequest {
    resource_type: &'static str,
    id: String,
    identifier: Vec<Identifier>,
    based_on: Vec<Reference>,
    status: &'static str,
    intent: &'static str,
    code: CodeableConcept,
    order_detail: Vec<CodeableConcept>,
    subject: Reference,
    authored_on: String,
    requester: Reference,
}

/// `CarePlan.activity` by reference.
#[derive(Debug, Clone, Serialize)]
pub struct Activity {
    reference: Reference,
}

/// A FHIR `Identifier`.
#[derive(Debug, Clone, Serialize)]
pub struct Identifier {
    system: &'static str,
    value: String,
}

/// A FHIR `Reference`: to a bundle entry, or to a resource type by identifier.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Reference {
    #[serde(skip_serializing_if = "Option::is_none")]
    reference: Option<String>,
    #[serde(rename = "type", skip_serializing_if = "Option::is_none")]
    kind: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    identifier: Option<Identifier>,
}

/// A FHIR `CodeableConcept` with text only, and extensions.
#[derive(Debug, Clone, Serialize)]
pub struct CodeableConcept {
    #[serde(skip_serializing_if = "Vec::is_empty")]
    extension: Vec<Extension>,
    text: String,
}

/// A FHIR `Extension` with a `Quantity` value.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Extension {
    url: &'static str,
    value_quantity: Quantity,
}

/// A FHIR `Quantity` in UCUM.
#[derive(Debug, Clone, Serialize)]
pub struct Quantity {
    value: f64,
    unit: &'static str,
    system: &'static str,
    code: &'static str,
}

/// A FHIR `Annotation` (text only).
#[derive(Debug, Clone, Serialize)]
pub struct Annotation {
    text: String,
}

/// The `urn:uuid:` of a plan's entry of type `kind`: a name-based UUIDv8 (RFC 9562 §5.8 and its
/// appendix B.2: the first 128 bits of SHA-256 of the name, version and variant bits set) of
/// `rehabplan/{kind}/{plan_id}`, so one plan always exports the same ids and no two plans share
/// one.
pub fn entry_uuid(kind: &str, plan_id: i64) -> String {
    let digest = Sha256::digest(format!("rehabplan/{kind}/{plan_id}").as_bytes());
    let mut b = [0u8; 16];
    b.copy_from_slice(&digest[..16]);
    b[6] = (b[6] & 0x0f) | 0x80;
    b[8] = (b[8] & 0x3f) | 0x80;
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &hex[..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..]
    )
}

fn quantity(value: f64, ucum: &'static str) -> Quantity {
    Quantity {
        value,
        unit: ucum,
        system: UCUM,
        code: ucum,
    }
}

fn dial(text: &str, value: f64, ucum: &'static str) -> CodeableConcept {
    CodeableConcept {
        extension: vec![Extension {
            url: SETTING_VALUE_URL,
            value_quantity: quantity(value, ucum),
        }],
        text: text.to_string(),
    }
}

/// What is trained: the `ServiceRequest`'s code and the plan's description start with it.
const TRAINING: &str = "Active lower-limb training on the seated pedal (crank) trainer";

/// The bundle of plan `p`.
pub fn bundle(p: &PlanForExport) -> Bundle {
    let ids = ["CarePlan", "ServiceRequest"].map(|k| entry_uuid(k, p.plan_id));
    let urn = |i: usize| format!("urn:uuid:{}", ids[i]);
    let status = if p.superseded { "revoked" } else { "active" };
    let patient = Reference {
        kind: Some("Patient"),
        identifier: Some(Identifier {
            system: PATIENT_SYSTEM,
            value: p.patient.clone(),
        }),
        ..Reference::default()
    };
    let author = Reference {
        kind: Some("Practitioner"),
        identifier: Some(Identifier {
            system: USER_SYSTEM,
            value: p.author.clone(),
        }),
        ..Reference::default()
    };
    let setting = p.setting();
    let mut note = Vec::new();
    let description = match &setting {
        Some(s) => {
            if let Some(e) = p.predicted_error_pct {
                note.push(format!(
                    "Predicted joint-angle error at this setting: hip {:.1} %, knee {:.1} %.",
                    e.hip_pct, e.knee_pct
                ));
            }
            format!(
                "{TRAINING}, {} focus: hip swing amplitude n = {} deg, man-machine distance d = {} mm, cycle period T = {} s.",
                p.focus, s.n_deg, s.distance_mm, p.period_s
            )
        }
        None => {
            note.push(match p.status {
                "infeasible" => "No setting is safe: no setting of the trainer keeps this patient within the plan's limits. Do not train with this plan.".to_string(),
                other => format!("No setting is safe: the planner found none it could verify (status {other}). Do not train with this plan."),
            });
            if let Some(r) = &p.reason {
                note.push(format!("Reason: {r}"));
            }
            format!("{TRAINING}, {} focus: no safe setting.", p.focus)
        }
    };
    note.push(format!(
        "Computed by rehabplan {}, model {}.",
        p.binary_version, p.model_hash
    ));
    let care_plan = CarePlan {
        resource_type: "CarePlan",
        id: ids[0].clone(),
        identifier: vec![Identifier {
            system: PLAN_SYSTEM,
            value: p.plan_id.to_string(),
        }],
        status,
        intent: "plan",
        title: format!("Lower-limb training plan {}", p.plan_id),
        description,
        subject: patient.clone(),
        created: p.created.clone(),
        author: author.clone(),
        activity: match setting {
            Some(_) => vec![Activity {
                reference: Reference {
                    reference: Some(urn(1)),
                    kind: Some("ServiceRequest"),
                    ..Reference::default()
                },
            }],
            None => Vec::new(),
        },
        note: note.into_iter().map(|text| Annotation { text }).collect(),
    };
    let mut entry = vec![Entry {
        full_url: urn(0),
        resource: Resource::CarePlan(care_plan),
    }];
    if let Some(s) = setting {
        entry.push(Entry {
            full_url: urn(1),
            resource: Resource::ServiceRequest(ServiceRequest {
                resource_type: "ServiceRequest",
                id: ids[1].clone(),
                identifier: vec![Identifier {
                    system: PLAN_SYSTEM,
                    value: p.plan_id.to_string(),
                }],
                based_on: vec![Reference {
                    reference: Some(urn(0)),
                    kind: Some("CarePlan"),
                    ..Reference::default()
                }],
                status,
                intent: "order",
                code: CodeableConcept {
                    extension: Vec::new(),
                    text: TRAINING.to_string(),
                },
                order_detail: vec![
                    dial("hip swing amplitude n", s.n_deg, "deg"),
                    dial(
                        "man-machine distance d (hip to crank axis, horizontal)",
                        s.distance_mm,
                        "mm",
                    ),
                    dial("cycle period T", p.period_s, "s"),
                ],
                subject: patient,
                authored_on: p.created.clone(),
                requester: author,
            }),
        });
    }
    Bundle {
        resource_type: "Bundle",
        id: entry_uuid("Bundle", p.plan_id),
        kind: "collection",
        entry,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn solved() -> PlanForExport {
        PlanForExport {
            plan_id: 42,
            patient: "P-7F3A2C".to_string(),
            created: "2026-12-15T09:30:00Z".to_string(),
            author: "therapist-01".to_string(),
            status: "solved",
            superseded: false,
            focus: "knee".to_string(),
            n_deg: Some(10.0),
            distance_mm: Some(600.0),
            period_s: 5.0,
            predicted_error_pct: Some(PredictedError {
                hip_pct: 3.2,
                knee_pct: 4.1,
            }),
            reason: None,
            binary_version: "0.1.0".to_string(),
            model_hash: "sha256:2f1c0d9e8b7a6f5e".to_string(),
        }
    }

    fn infeasible() -> PlanForExport {
        PlanForExport {
            plan_id: 43,
            status: "infeasible",
            n_deg: None,
            distance_mm: None,
            predicted_error_pct: None,
            reason: Some(
                "the knee range of motion cannot reach its target within the seat travel"
                    .to_string(),
            ),
            ..solved()
        }
    }

    /// Compares the bundle's JSON with the committed golden file (REHABPLAN_BLESS=1 rewrites
    /// it), showing both sides on a difference.
    fn golden(p: &PlanForExport, file: &str) {
        let got = serde_json::to_string_pretty(&bundle(p)).unwrap() + "\n";
        let path: PathBuf = [env!("CARGO_MANIFEST_DIR"), "tests", "fixtures", file]
            .iter()
            .collect();
        if std::env::var_os("REHABPLAN_BLESS").is_some_and(|v| v == "1") {
            std::fs::write(&path, &got).unwrap();
        }
        let want = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (REHABPLAN_BLESS=1 writes it)", path.display()));
        assert!(
            got == want,
            "{} differs (REHABPLAN_BLESS=1 rewrites it)\n--- got\n{got}\n--- want\n{want}",
            path.display()
        );
    }

    #[test]
    fn a_solved_plan_matches_its_golden_file() {
        golden(&solved(), "fhir_bundle.json");
    }

    #[test]
    fn an_infeasible_plan_matches_its_golden_file() {
        golden(&infeasible(), "fhir_bundle_infeasible.json");
    }

    #[test]
    fn the_setting_is_three_ucum_quantities_in_the_service_request() {
        let doc = serde_json::to_value(bundle(&solved())).unwrap();
        let entries = doc["entry"].as_array().unwrap();
        assert_eq!(entries.len(), 2);
        let sr = &entries[1]["resource"];
        assert_eq!(sr["resourceType"], "ServiceRequest");
        let got: Vec<(f64, &str)> = sr["orderDetail"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| {
                let q = &d["extension"][0]["valueQuantity"];
                assert_eq!(q["system"], UCUM);
                assert_eq!(q["unit"], q["code"]);
                (q["value"].as_f64().unwrap(), q["code"].as_str().unwrap())
            })
            .collect();
        assert_eq!(got, vec![(10.0, "deg"), (600.0, "mm"), (5.0, "s")]);
        // the plan points at the order and the order at the plan
        let cp = &entries[0]["resource"];
        assert_eq!(
            cp["activity"][0]["reference"]["reference"],
            entries[1]["fullUrl"]
        );
        assert_eq!(sr["basedOn"][0]["reference"], entries[0]["fullUrl"]);
        // the patient by pseudonym only
        assert_eq!(
            cp["subject"],
            serde_json::json!({"type": "Patient", "identifier": {"system": PATIENT_SYSTEM, "value": "P-7F3A2C"}})
        );
        assert_eq!(
            (cp["status"].as_str(), cp["intent"].as_str()),
            (Some("active"), Some("plan"))
        );
        assert_eq!(sr["intent"], "order");
    }

    #[test]
    fn a_plan_without_a_setting_exports_no_quantity() {
        for p in [
            infeasible(),
            PlanForExport {
                status: "not_converged",
                ..solved()
            },
        ] {
            let text = serde_json::to_string(&bundle(&p)).unwrap();
            assert!(!text.contains("Quantity") && !text.contains("ServiceRequest\""));
            let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(doc["entry"].as_array().unwrap().len(), 1);
            let notes = doc["entry"][0]["resource"]["note"][0]["text"]
                .as_str()
                .unwrap();
            assert!(notes.starts_with("No setting is safe"), "{notes}");
        }
    }

    #[test]
    fn a_superseded_plan_is_revoked() {
        let doc = serde_json::to_value(bundle(&PlanForExport {
            superseded: true,
            ..solved()
        }))
        .unwrap();
        for e in doc["entry"].as_array().unwrap() {
            assert_eq!(e["resource"]["status"], "revoked");
        }
    }

    #[test]
    fn entry_ids_are_deterministic_version_8_uuids() {
        let a = entry_uuid("CarePlan", 42);
        assert_eq!(a, entry_uuid("CarePlan", 42));
        assert_ne!(a, entry_uuid("CarePlan", 43));
        assert_ne!(a, entry_uuid("ServiceRequest", 42));
        let parts: Vec<&str> = a.split('-').collect();
        assert_eq!(
            parts.iter().map(|p| p.len()).collect::<Vec<_>>(),
            [8, 4, 4, 4, 12]
        );
        assert!(a
            .chars()
            .all(|c| c == '-' || (c.is_ascii_hexdigit() && !c.is_ascii_uppercase())));
        assert!(parts[2].starts_with('8'), "version 8: {a}");
        assert!("89ab".contains(&parts[3][..1]), "RFC 9562 variant: {a}");
    }
}
