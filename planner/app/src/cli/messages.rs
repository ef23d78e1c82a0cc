//! Library errors in the words of the command line: the libraries name a field (`n_max`, the
//! patients file's and the server's word), the command line names the flag the user typed
//! (`--n-max`), with the value shown short.

use rehabplan_fits::FitsError;
use rehabplan_model::error::short_number;
use rehabplan_model::ModelError;
use rehabplan_planner::{Limit, PlanError};

/// The flag that sets `field`: `--limit NAME=` for a settable limit, else `--` and the field
/// with dashes (`distance_min_mm` → `--distance-min-mm`).
pub fn flag_of(field: &str) -> String {
    if Limit::settable().any(|l| l.name() == field) {
        format!("--limit {field}=")
    } else {
        format!("--{}", field.replace('_', "-"))
    }
}

/// `--flag VALUE` (or `--limit NAME=VALUE`).
fn flag_with(field: &str, value: &str) -> String {
    let flag = flag_of(field);
    if flag.ends_with('=') {
        format!("{flag}{value}")
    } else {
        format!("{flag} {value}")
    }
}

/// `text` with every `FIELD = VALUE` (a bound that names another field) in flag form.
fn flagged(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find(" = ") {
        let start = rest[..at]
            .rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .map_or(0, |i| i + 1);
        let field = &rest[start..at];
        let value_end = rest[at + 3..]
            .find(|c: char| c.is_whitespace() || c == ',' || c == ';' || c == ')')
            .map_or(rest.len(), |i| at + 3 + i);
        if field.contains('_') || field == "n" {
            out.push_str(&rest[..start]);
            out.push_str(&flag_with(field, &rest[at + 3..value_end]));
        } else {
            out.push_str(&rest[..value_end]);
        }
        rest = &rest[value_end..];
    }
    out.push_str(rest);
    out
}

/// A model error in flag form, or `None` when it names no field.
fn model_in_flags(e: &ModelError) -> Option<String> {
    match e {
        ModelError::OutOfRange {
            field,
            value,
            allowed,
        } => Some(format!(
            "{} is not allowed: {}",
            flag_with(field, &short_number(*value)),
            flagged(allowed)
        )),
        ModelError::Invalid {
            field,
            value,
            allowed,
        } => Some(invalid_in_flags(field, value, allowed)),
        _ => None,
    }
}

/// A word that is not one of the allowed ones, in flag form: `--focus "sideways" is …`.
fn invalid_in_flags(field: &str, value: &str, allowed: &str) -> String {
    format!(
        "{} is not allowed: {}",
        flag_with(field, &format!("{:?}", shortened(value))),
        flagged(allowed)
    )
}

/// What a number flag allows, from the input-range tables (`--n-max` → `n_max`'s range).
pub fn allowed_for(flag: &str) -> String {
    let field = flag.trim_start_matches('-').replace('-', "_");
    let tables = rehabplan_model::input_range::ALL
        .iter()
        .chain(rehabplan_planner::input_range::ALL.iter());
    match (tables.clone().find(|r| r.field == field), field.as_str()) {
        (Some(range), _) => range.describe(),
        (None, "distance_mm") => {
            "a finite number within the seat travel (--distance-min-mm, --distance-max-mm) [mm]"
                .to_string()
        }
        (None, "samples") => "a whole number in [1, 1000000]".to_string(),
        (None, "starts") => "a whole number in [1, 200]".to_string(),
        (None, "tolerance_deg") => "a finite number in (0, 180] deg".to_string(),
        _ => "a number".to_string(),
    }
}

/// A flag's value that does not parse, in flag form: `--n-max "abc" is not allowed: must be a
/// finite number in [0.5, 7] deg`.
pub fn unparsed_in_flags(flag: &str, value: &str) -> String {
    format!(
        "{flag} {:?} is not allowed: must be {}",
        shortened(value),
        allowed_for(flag)
    )
}

/// A value as typed, cut to 40 characters.
fn shortened(value: &str) -> String {
    match value.char_indices().nth(40) {
        Some((i, _)) => format!("{}…", &value[..i]),
        None => value.to_string(),
    }
}

/// A fitting setting's error in flag form, or `None` when it names no setting.
fn fits_in_flags(e: &FitsError) -> Option<String> {
    match e {
        FitsError::Invalid {
            field,
            value,
            allowed,
        } => Some(invalid_in_flags(field, value, allowed)),
        _ => None,
    }
}

/// One cause of an error in the words of the command line: a model or fitting error
/// (itself or inside a planner error) names the flag; any other cause as it reads.
pub fn in_flags(cause: &(dyn std::error::Error + 'static)) -> String {
    let plan = cause.downcast_ref::<PlanError>();
    let model = cause.downcast_ref::<ModelError>().or(match plan {
        Some(PlanError::Model(e)) => Some(e),
        _ => None,
    });
    let fits = cause.downcast_ref::<FitsError>().or(match plan {
        Some(PlanError::Fits(e)) => Some(e),
        _ => None,
    });
    model
        .and_then(model_in_flags)
        .or_else(|| fits.and_then(fits_in_flags))
        .unwrap_or_else(|| cause.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_become_the_flags_the_user_typed() {
        let e = ModelError::OutOfRange {
            field: "n_max",
            value: 0.3,
            allowed: "must be at least n_min = 3".to_string(),
        };
        assert_eq!(
            in_flags(&e),
            "--n-max 0.3 is not allowed: must be at least --n-min 3"
        );
        let e = ModelError::OutOfRange {
            field: "thigh_vel_dps",
            value: -1.0,
            allowed: "must be a finite number > 0".to_string(),
        };
        assert_eq!(
            in_flags(&e),
            "--limit thigh_vel_dps=-1 is not allowed: must be a finite number > 0"
        );
        let e = ModelError::OutOfRange {
            field: "height_cm",
            value: 1e300,
            allowed: "must be a finite number in [100, 230] cm".to_string(),
        };
        assert_eq!(
            in_flags(&e),
            "--height-cm 1e300 is not allowed: must be a finite number in [100, 230] cm"
        );
        let e = ModelError::OutOfRange {
            field: "distance_mm",
            value: 950.0,
            allowed: "must be within the seat travel, from distance_min_mm = 400 to distance_max_mm = 900".to_string(),
        };
        assert_eq!(
            in_flags(&e),
            "--distance-mm 950 is not allowed: must be within the seat travel, from --distance-min-mm 400 to --distance-max-mm 900"
        );
        let e = PlanError::Model(ModelError::Invalid {
            field: "focus",
            value: "x".repeat(50),
            allowed: "must be hip, knee or balanced".to_string(),
        });
        assert_eq!(
            in_flags(&e),
            format!(
                "--focus \"{}…\" is not allowed: must be hip, knee or balanced",
                "x".repeat(40)
            )
        );
    }
}
