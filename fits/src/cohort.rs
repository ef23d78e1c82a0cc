//! The cohort CSV: its schema, the reading of its header and the validation of each row.
//!
//! Names carry units. Column order is free; unknown columns are ignored (and noted).
//!
//! | column | required | allowed | default |
//! |---|---|---|---|
//! | `subject` | yes | non-empty text | — |
//! | `height_cm`, `weight_kg` | yes | [100, 230] cm, [20, 250] kg | — |
//! | `hip_exp_min`, `hip_exp_max`, `knee_exp_min`, `knee_exp_max` | yes | (0, 180] deg, min < max | — |
//! | `sex` | no | any text (not used) | — |
//! | `age` | no | [0, 130] years (not used) | — |
//! | `bmi` | no | [8, 100] kg/m², within 0.15 of weight / height² | derived |
//! | `thigh_mm`, `shank_mm`, `foot_mm` | no | [200, 800], [200, 700], [50, 300] mm | scaled from height |
//! | `n` | no | (0, 45] deg | 10 (the article's Table V) |
//! | `distance_mm` | no | [100, 2000] mm | the reference device's |
//! | `hip_sim_min` … `knee_sim_max` | no | (0, 180] deg, min < max | simulated with the model |
//! | `hip_err_pct`, `knee_err_pct` | no | [0, 1000] % (stated values: compared, never used) | — |
//!
//! A given `bmi` is only checked: the fits use weight / (height/100)², the same formula the
//! planner's predictions use.
//!
//! A row whose error, computed from its ranges, exceeds [`crate::metrics::MAX_ERROR_PCT`]
//! (1000 %: a simulated end near 0, or radians for degrees) is refused as well (see
//! [`crate::metrics::bounded_error_pct`]).

use std::collections::HashMap;

use rehabplan_model::cycle::{sampled_ranges, simulate_checked};
use rehabplan_model::kinematics::{Linkage, HIP, KNEE};
use rehabplan_model::{CycleParams, DeviceParams, SubjectParams};

use crate::csv_input::{Header, Interval, Record, UnknownColumn};
use crate::error::Result;
use crate::features::bmi;
use crate::number::show;

pub use crate::csv_input::RowError;

/// A BMI cell may differ from weight / height² by at most this [kg/m²] (Table IV rounds to 0.1).
pub const BMI_TOLERANCE: f64 = 0.15;
/// The hip swing amplitude of rows without an `n` column [deg] (Table V ran at n = 10).
pub const DEFAULT_N_DEG: f64 = 10.0;

/// A column the schema knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Column {
    Subject,
    Sex,
    Age,
    HeightCm,
    WeightKg,
    Bmi,
    ThighMm,
    ShankMm,
    FootMm,
    N,
    DistanceMm,
    HipSimMin,
    HipSimMax,
    HipExpMin,
    HipExpMax,
    KneeSimMin,
    KneeSimMax,
    KneeExpMin,
    KneeExpMax,
    HipErrPct,
    KneeErrPct,
}

const fn closed(min: f64, max: f64) -> Option<Interval> {
    Some(Interval::closed(min, max))
}
const ANGLE: Option<Interval> = Some(Interval::open_min(0.0, 180.0));

impl Column {
    /// Every column of the schema.
    pub const ALL: [Column; 21] = [
        Column::Subject,
        Column::Sex,
        Column::Age,
        Column::HeightCm,
        Column::WeightKg,
        Column::Bmi,
        Column::ThighMm,
        Column::ShankMm,
        Column::FootMm,
        Column::N,
        Column::DistanceMm,
        Column::HipSimMin,
        Column::HipSimMax,
        Column::HipExpMin,
        Column::HipExpMax,
        Column::KneeSimMin,
        Column::KneeSimMax,
        Column::KneeExpMin,
        Column::KneeExpMax,
        Column::HipErrPct,
        Column::KneeErrPct,
    ];

    /// The header name.
    pub fn name(self) -> &'static str {
        match self {
            Column::Subject => "subject",
            Column::Sex => "sex",
            Column::Age => "age",
            Column::HeightCm => "height_cm",
            Column::WeightKg => "weight_kg",
            Column::Bmi => "bmi",
            Column::ThighMm => "thigh_mm",
            Column::ShankMm => "shank_mm",
            Column::FootMm => "foot_mm",
            Column::N => "n",
            Column::DistanceMm => "distance_mm",
            Column::HipSimMin => "hip_sim_min",
            Column::HipSimMax => "hip_sim_max",
            Column::HipExpMin => "hip_exp_min",
            Column::HipExpMax => "hip_exp_max",
            Column::KneeSimMin => "knee_sim_min",
            Column::KneeSimMax => "knee_sim_max",
            Column::KneeExpMin => "knee_exp_min",
            Column::KneeExpMax => "knee_exp_max",
            Column::HipErrPct => "hip_err_pct",
            Column::KneeErrPct => "knee_err_pct",
        }
    }

    /// True for the columns every file must have.
    pub fn required(self) -> bool {
        matches!(
            self,
            Column::Subject
                | Column::HeightCm
                | Column::WeightKg
                | Column::HipExpMin
                | Column::HipExpMax
                | Column::KneeExpMin
                | Column::KneeExpMax
        )
    }

    /// The values a numeric column allows (`None` for the text columns).
    pub fn range(self) -> Option<Interval> {
        match self {
            Column::Subject | Column::Sex => None,
            Column::Age => closed(0.0, 130.0),
            Column::HeightCm => closed(100.0, 230.0),
            Column::WeightKg => closed(20.0, 250.0),
            Column::Bmi => closed(8.0, 100.0),
            Column::ThighMm => closed(200.0, 800.0),
            Column::ShankMm => closed(200.0, 700.0),
            Column::FootMm => closed(50.0, 300.0),
            Column::N => Some(Interval::open_min(0.0, 45.0)),
            Column::DistanceMm => closed(100.0, 2000.0),
            Column::HipErrPct | Column::KneeErrPct => closed(0.0, 1000.0),
            _ => ANGLE,
        }
    }

    /// The required columns, comma-separated.
    pub fn required_names() -> String {
        Column::required_list().join(", ")
    }

    fn required_list() -> Vec<&'static str> {
        Column::ALL
            .into_iter()
            .filter(|c| c.required())
            .map(Column::name)
            .collect()
    }
}

/// Where each known column is in the file.
#[derive(Debug, Clone)]
pub struct Schema {
    /// Number of fields of the header (every row must have as many).
    pub fields: usize,
    index: [Option<usize>; Column::ALL.len()],
    /// The header names, in file order.
    pub names: Vec<String>,
    /// Columns that are not in the schema, in file order. Ignored.
    pub unknown: Vec<UnknownColumn>,
    header: Header,
}

impl Schema {
    /// The schema of a header: every required column present (each column once is checked by
    /// [`Header::read`]).
    pub fn from_header(header: &Header) -> Result<Schema> {
        header.require(&Column::required_list())?;
        let columns = header.columns(&Column::ALL.map(Column::name));
        let mut index = [None; Column::ALL.len()];
        for (k, slot) in index.iter_mut().enumerate() {
            *slot = columns.position(k);
        }
        Ok(Schema {
            fields: header.len(),
            index,
            names: header.names().to_vec(),
            unknown: columns.unknown,
            header: header.clone(),
        })
    }

    /// The 0-based field index of a column, if the file has it.
    pub fn position(&self, c: Column) -> Option<usize> {
        self.index[c as usize]
    }

    /// Parses and validates one data record (not yet the simulated ranges: see
    /// [`resolve_ranges`]).
    pub fn parse_row<'r>(
        &self,
        rec: &Record<'r>,
        defaults: &Defaults,
    ) -> std::result::Result<CohortRow<'r>, RowError> {
        self.header.check_width(rec)?;
        let num = |c: Column| -> std::result::Result<Option<f64>, RowError> {
            let Some(i) = self.position(c) else {
                return Ok(None);
            };
            let allowed = c.range().expect("numeric column");
            if c.required() {
                rec.required_number(i, c.name(), allowed).map(Some)
            } else {
                rec.number(i, c.name(), allowed)
            }
        };
        let need = |c: Column| num(c).map(|v| v.expect("required columns are present"));
        let subject_i = self.position(Column::Subject).expect("required");
        let subject = rec.required_text(subject_i, Column::Subject.name())?;
        let height_cm = need(Column::HeightCm)?;
        let weight_kg = need(Column::WeightKg)?;
        let derived_bmi = bmi(height_cm, weight_kg);
        if let Some(b) = num(Column::Bmi)? {
            if (b - derived_bmi).abs() > BMI_TOLERANCE {
                return Err(RowError {
                    column: self.position(Column::Bmi).map(|i| i + 1),
                    reason: format!(
                        "bmi = {} is not allowed: must be within {BMI_TOLERANCE} of weight_kg / (height_cm/100)^2 = {derived_bmi:.2}",
                        show(b)
                    ),
                });
            }
        }
        num(Column::Age)?;
        let exp = [
            self.ordered(
                Column::HipExpMin,
                Column::HipExpMax,
                need(Column::HipExpMin)?,
                need(Column::HipExpMax)?,
            )?,
            self.ordered(
                Column::KneeExpMin,
                Column::KneeExpMax,
                need(Column::KneeExpMin)?,
                need(Column::KneeExpMax)?,
            )?,
        ];
        let sim = [
            (num(Column::HipSimMin)?, num(Column::HipSimMax)?),
            (num(Column::KneeSimMin)?, num(Column::KneeSimMax)?),
        ];
        Ok(CohortRow {
            subject,
            height_cm,
            weight_kg,
            bmi: derived_bmi,
            thigh_mm: num(Column::ThighMm)?,
            shank_mm: num(Column::ShankMm)?,
            foot_mm: num(Column::FootMm)?,
            n: num(Column::N)?.unwrap_or(DEFAULT_N_DEG),
            distance_mm: num(Column::DistanceMm)?.unwrap_or(defaults.distance_mm),
            exp,
            sim,
            stated: [num(Column::HipErrPct)?, num(Column::KneeErrPct)?],
        })
    }

    fn ordered(
        &self,
        lo_c: Column,
        hi_c: Column,
        lo: f64,
        hi: f64,
    ) -> std::result::Result<(f64, f64), RowError> {
        if lo < hi {
            Ok((lo, hi))
        } else {
            Err(RowError {
                column: self.position(hi_c).map(|i| i + 1),
                reason: format!(
                    "{} = {} is not allowed: must be greater than {} = {}",
                    hi_c.name(),
                    show(hi),
                    lo_c.name(),
                    show(lo)
                ),
            })
        }
    }
}

/// Values used where a row leaves an optional column empty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Defaults {
    /// Man-machine distance [mm]: the embedded reference device's.
    pub distance_mm: f64,
}

impl Default for Defaults {
    fn default() -> Self {
        Defaults {
            distance_mm: DeviceParams::default().distance_mm,
        }
    }
}

/// One validated row (borrowing the subject's name from the record).
#[derive(Debug, Clone, PartialEq)]
pub struct CohortRow<'r> {
    /// The subject's identifier, as in the file.
    pub subject: &'r [u8],
    /// Stature [cm].
    pub height_cm: f64,
    /// Weight [kg].
    pub weight_kg: f64,
    /// weight / (height/100)² [kg/m²].
    pub bmi: f64,
    /// Measured thigh length [mm], if given.
    pub thigh_mm: Option<f64>,
    /// Measured shank length [mm], if given.
    pub shank_mm: Option<f64>,
    /// Measured foot link [mm], if given.
    pub foot_mm: Option<f64>,
    /// Hip swing amplitude [deg].
    pub n: f64,
    /// Man-machine distance [mm].
    pub distance_mm: f64,
    /// Measured ranges (min, max) [deg], hip then knee.
    pub exp: [(f64, f64); 2],
    /// Simulated range ends given by the file [deg], hip then knee.
    pub sim: [(Option<f64>, Option<f64>); 2],
    /// Stated errors [%], hip then knee.
    pub stated: [Option<f64>; 2],
}

/// Simulated ranges already computed, keyed by the subject, n and distance (per worker).
pub type SimCache = HashMap<[u64; 7], [(f64, f64); 2]>;

/// The simulated (min, max) ranges [deg] of hip and knee: the file's where it gives them, else
/// simulated with the model (sampled at the article's 50 steps of a 5 s cycle, DESIGN.md §4.2).
pub fn resolve_ranges(
    row: &CohortRow<'_>,
    schema: &Schema,
    cache: &mut SimCache,
) -> std::result::Result<[(f64, f64); 2], RowError> {
    let complete = row.sim.iter().all(|(a, b)| a.is_some() && b.is_some());
    let simulated = if complete {
        None
    } else {
        Some(simulate_row(row, cache)?)
    };
    let mut out = [(0.0, 0.0); 2];
    let cols = [
        (Column::HipSimMin, Column::HipSimMax),
        (Column::KneeSimMin, Column::KneeSimMax),
    ];
    for j in 0..2 {
        let (lo, hi) = row.sim[j];
        let s = simulated.map(|s| s[j]).unwrap_or((f64::NAN, f64::NAN));
        let (lo, hi) = (lo.unwrap_or(s.0), hi.unwrap_or(s.1));
        out[j] = schema.ordered(cols[j].0, cols[j].1, lo, hi)?;
    }
    Ok(out)
}

fn simulate_row(
    row: &CohortRow<'_>,
    cache: &mut SimCache,
) -> std::result::Result<[(f64, f64); 2], RowError> {
    let bits = |v: Option<f64>| v.map_or(u64::MAX, f64::to_bits);
    let key = [
        row.height_cm.to_bits(),
        row.weight_kg.to_bits(),
        bits(row.thigh_mm),
        bits(row.shank_mm),
        bits(row.foot_mm),
        row.n.to_bits(),
        row.distance_mm.to_bits(),
    ];
    if let Some(r) = cache.get(&key) {
        return Ok(*r);
    }
    let fail = |e: rehabplan_model::ModelError| RowError {
        column: None,
        reason: format!(
            "the simulated ranges are missing and the model cannot simulate this row: {e}"
        ),
    };
    let subject = SubjectParams {
        height_cm: row.height_cm,
        weight_kg: row.weight_kg,
        thigh_mm: row.thigh_mm,
        shank_mm: row.shank_mm,
        foot_mm: row.foot_mm,
    }
    .build()
    .map_err(fail)?;
    let device = DeviceParams {
        distance_mm: row.distance_mm,
        ..DeviceParams::default()
    }
    .build()
    .map_err(fail)?;
    let cycle = CycleParams {
        n_deg: row.n,
        ..CycleParams::default()
    }
    .build()
    .map_err(fail)?;
    let link = Linkage::new(&subject, &device);
    // `simulate_checked` also names the distances that would close the loop, if any.
    let r = sampled_ranges(&simulate_checked(&link, &cycle, device.travel_m).map_err(fail)?);
    let out = [
        (r.min[HIP].to_degrees(), r.max[HIP].to_degrees()),
        (r.min[KNEE].to_degrees(), r.max[KNEE].to_degrees()),
    ];
    cache.insert(key, out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str =
        "subject,height_cm,weight_kg,hip_exp_min,hip_exp_max,knee_exp_min,knee_exp_max";

    fn schema(h: &str) -> Result<Schema> {
        Schema::from_header(&Header::read(h.as_bytes(), "c.csv", 1)?)
    }

    fn fields(r: &str) -> Vec<&[u8]> {
        r.split(',').map(str::as_bytes).collect()
    }

    fn row_err(h: &str, r: &str) -> String {
        let s = schema(h).unwrap();
        let fields = fields(r);
        let rec = Record {
            line: 2,
            fields: &fields,
        };
        s.parse_row(&rec, &Defaults::default())
            .unwrap_err()
            .at("c.csv", 2)
            .to_string()
    }

    #[test]
    fn header_errors() {
        assert_eq!(
            schema("subject,height_cm,weight_kg,hip_exp_min,hip_exp_max,knee_exp_min")
                .unwrap_err()
                .to_string(),
            "c.csv: line 1: missing required column knee_exp_max (required: subject, height_cm, weight_kg, hip_exp_min, hip_exp_max, knee_exp_min, knee_exp_max)"
        );
        assert_eq!(
            schema(&format!("{HEADER},height_cm"))
                .unwrap_err()
                .to_string(),
            "c.csv: line 1, column 8: duplicate column \"height_cm\" (also column 2)"
        );
        let s = schema(&format!("{HEADER},colour")).unwrap();
        assert_eq!(
            s.unknown,
            vec![UnknownColumn {
                column: 8,
                name: "colour".to_string()
            }]
        );
    }

    #[test]
    fn a_valid_row_with_defaults() {
        let s = schema(HEADER).unwrap();
        let fields = fields("7,170,65,72.44,110.19,56.30,113.97");
        let rec = Record {
            line: 2,
            fields: &fields,
        };
        let row = s.parse_row(&rec, &Defaults { distance_mm: 580.0 }).unwrap();
        assert_eq!(row.subject, b"7");
        assert!((row.n - 10.0).abs() < 1e-12 && (row.distance_mm - 580.0).abs() < 1e-12);
        assert!((row.bmi - 22.49134948096886).abs() < 1e-12);
        assert_eq!(row.sim, [(None, None), (None, None)]);
    }

    #[test]
    fn cell_errors_name_line_column_field_value_and_range() {
        assert_eq!(
            row_err(HEADER, "1,abc,65,72,110,56,113"),
            "c.csv: line 2, column 2: height_cm = \"abc\" is not allowed: must be a number"
        );
        assert_eq!(
            row_err(HEADER, "1,170,NaN,72,110,56,113"),
            "c.csv: line 2, column 3: weight_kg = NaN is not allowed: must be a finite number in [20, 250]"
        );
        assert_eq!(
            row_err(HEADER, "1,170,65,0,110,56,113"),
            "c.csv: line 2, column 4: hip_exp_min = 0 is not allowed: must be a finite number in (0, 180]"
        );
        assert_eq!(
            row_err(HEADER, "1,170,65,120,110,56,113"),
            "c.csv: line 2, column 5: hip_exp_max = 110 is not allowed: must be greater than hip_exp_min = 120"
        );
        assert_eq!(
            row_err(HEADER, "1,170,65,72,110,56"),
            "c.csv: line 2, column 7: the row has 6 fields but the header has 7 (knee_exp_max is missing)"
        );
        assert_eq!(
            row_err(HEADER, "1,170,65,72,110,56,113,9"),
            "c.csv: line 2, column 8: the row has 8 fields but the header has 7"
        );
        assert_eq!(
            row_err(HEADER, ",170,65,72,110,56,113"),
            "c.csv: line 2, column 1: subject is empty: a value is required"
        );
        assert_eq!(
            row_err(HEADER, "1,170,,72,110,56,113"),
            "c.csv: line 2, column 3: weight_kg is empty: a value is required"
        );
        assert_eq!(
            row_err(&format!("{HEADER},bmi"), "1,170,65,72,110,56,113,25"),
            "c.csv: line 2, column 8: bmi = 25 is not allowed: must be within 0.15 of weight_kg / (height_cm/100)^2 = 22.49"
        );
        assert_eq!(
            row_err(&format!("{HEADER},n"), "1,170,65,72,110,56,113,0"),
            "c.csv: line 2, column 8: n = 0 is not allowed: must be a finite number in (0, 45]"
        );
    }

    #[test]
    fn missing_ranges_are_simulated_at_n_10_like_table_v() {
        let s = schema(&format!("{HEADER},thigh_mm,shank_mm,knee_sim_max")).unwrap();
        let fields = fields("1,167,54,78.25,112.26,76.35,110.86,480,390,109.01");
        let rec = Record {
            line: 2,
            fields: &fields,
        };
        let row = s.parse_row(&rec, &Defaults::default()).unwrap();
        let mut cache = SimCache::new();
        let sims = resolve_ranges(&row, &s, &mut cache).unwrap();
        // Table V: the simulated hip range at n = 10 is 80.02–99.98 (sampled).
        assert!((sims[0].0 - 80.02).abs() < 0.005 && (sims[0].1 - 99.98).abs() < 0.005);
        // The given knee_sim_max is kept.
        assert!((sims[1].1 - 109.01).abs() < 1e-12);
        assert_eq!(cache.len(), 1);
    }
}
