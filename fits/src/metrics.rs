//! The article's joint-angle error metric and its variants (DESIGN.md §5).
//!
//! For one joint with simulated range [s_min, s_max] and measured (experimental) range
//! [e_min, e_max], the relative errors of the two ends are
//! δ_min = |e_min − s_min| / s_min and δ_max = |e_max − s_max| / s_max, and the joint's error in
//! percent is, by rule:
//!
//! | rule | error % | article |
//! |---|---|---|
//! | `mean` | 50 (δ_min + δ_max) | Table V's hip column (all six to 0.01) |
//! | `max-end` | 100 δ_max | Table V's knee column (five of six; subject 5 states 5.60, its ranges give 5.98) |
//! | `min-end` | 100 δ_min | — |
//! | `worst` | 100 max(δ_min, δ_max) | — (the strict rule) |
//!
//! The `paper` profile is hip `mean`, knee `max-end`.

use crate::error::{FitsError, Result};
use crate::features::Joint;
use crate::number::show;

/// A stated error that differs from the computed one by more than this is reported [%-points].
/// Table V states its errors to 0.01, so a correct value rounds to within 0.005.
pub const STATED_TOLERANCE_PCT: f64 = 0.005;

/// How the two range ends combine into one joint error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndRule {
    /// Mean of the relative errors at both ends.
    Mean,
    /// Relative error at the maximum end only.
    MaxEnd,
    /// Relative error at the minimum end only.
    MinEnd,
    /// The larger of the two ends' relative errors.
    Worst,
}

impl EndRule {
    /// Every rule.
    pub const ALL: [EndRule; 4] = [
        EndRule::Mean,
        EndRule::MaxEnd,
        EndRule::MinEnd,
        EndRule::Worst,
    ];

    /// Stable word for flags, reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            EndRule::Mean => "mean",
            EndRule::MaxEnd => "max-end",
            EndRule::MinEnd => "min-end",
            EndRule::Worst => "worst",
        }
    }

    /// The error [%] of a joint with simulated range `sim` and measured range `exp` [deg],
    /// both as (min, max); `sim` ends must be positive.
    pub fn error_pct(self, sim: (f64, f64), exp: (f64, f64)) -> f64 {
        let d_min = (exp.0 - sim.0).abs() / sim.0;
        let d_max = (exp.1 - sim.1).abs() / sim.1;
        match self {
            EndRule::Mean => 50.0 * (d_min + d_max),
            EndRule::MaxEnd => 100.0 * d_max,
            EndRule::MinEnd => 100.0 * d_min,
            EndRule::Worst => 100.0 * d_min.max(d_max),
        }
    }
}

impl std::str::FromStr for EndRule {
    type Err = ();
    fn from_str(s: &str) -> std::result::Result<EndRule, ()> {
        EndRule::ALL.into_iter().find(|r| r.as_str() == s).ok_or(())
    }
}

/// The rule used for each joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Metric {
    /// Rule for the hip.
    pub hip: EndRule,
    /// Rule for the knee.
    pub knee: EndRule,
}

impl Default for Metric {
    /// The `paper` profile.
    fn default() -> Self {
        Metric::PAPER
    }
}

const METRIC_ALLOWED: &str =
    "must be paper, one of mean, max-end, min-end, worst (both joints), or hip=RULE,knee=RULE";

impl Metric {
    /// The article's rules: hip `mean`, knee `max-end`.
    pub const PAPER: Metric = Metric {
        hip: EndRule::Mean,
        knee: EndRule::MaxEnd,
    };

    /// The rule of one joint.
    pub fn rule(&self, joint: Joint) -> EndRule {
        match joint {
            Joint::Hip => self.hip,
            Joint::Knee => self.knee,
        }
    }

    /// `paper`, a single rule when both joints use it, else `hip=RULE,knee=RULE`.
    pub fn name(&self) -> String {
        if *self == Metric::PAPER {
            "paper".to_string()
        } else if self.hip == self.knee {
            self.hip.as_str().to_string()
        } else {
            format!("hip={},knee={}", self.hip.as_str(), self.knee.as_str())
        }
    }

    /// Parses `paper`, `worst` (both joints) or `hip=mean,knee=worst` (a joint left out keeps
    /// its `paper` rule).
    pub fn parse(s: &str) -> Result<Metric> {
        let bad = || FitsError::Invalid {
            field: "metric",
            value: s.to_string(),
            allowed: METRIC_ALLOWED.to_string(),
        };
        let t = s.trim();
        if t == "paper" {
            return Ok(Metric::PAPER);
        }
        if let Ok(r) = t.parse::<EndRule>() {
            return Ok(Metric { hip: r, knee: r });
        }
        let mut m = Metric::PAPER;
        let mut seen = [false; 2];
        for part in t.split(',') {
            let (joint, rule) = part.split_once('=').ok_or_else(bad)?;
            let rule = rule.trim().parse::<EndRule>().map_err(|_| bad())?;
            let j = match joint.trim() {
                "hip" => Joint::Hip,
                "knee" => Joint::Knee,
                _ => return Err(bad()),
            };
            if std::mem::replace(&mut seen[j.index()], true) {
                return Err(bad());
            }
            match j {
                Joint::Hip => m.hip = rule,
                Joint::Knee => m.knee = rule,
            }
        }
        Ok(m)
    }

    /// In words, for reports (`hip: mean of both ends; knee: maximum end`).
    pub fn describe(&self) -> String {
        let words = |r: EndRule| match r {
            EndRule::Mean => "mean of both ends",
            EndRule::MaxEnd => "maximum end",
            EndRule::MinEnd => "minimum end",
            EndRule::Worst => "worst end",
        };
        format!("hip: {}; knee: {}", words(self.hip), words(self.knee))
    }
}

/// Largest joint error a row may have [%], the bound of the stated errors (`hip_err_pct`,
/// `knee_err_pct`): a larger one means a range end is wrong (a simulated end near 0, radians
/// for degrees), and it would dominate any fit.
pub const MAX_ERROR_PCT: f64 = 1000.0;

/// The error [%] of `joint` by `rule`, refused (with the reason) when it is not a finite number
/// in [0, [`MAX_ERROR_PCT`]]; `sim` and `exp` are the (min, max) ranges in degrees.
pub fn bounded_error_pct(
    rule: EndRule,
    joint: Joint,
    sim: (f64, f64),
    exp: (f64, f64),
) -> std::result::Result<f64, String> {
    let e = rule.error_pct(sim, exp);
    if (0.0..=MAX_ERROR_PCT).contains(&e) {
        Ok(e)
    } else {
        Err(format!(
            "the {j} error ({rule}) of simulated {j} range {}..{} deg against measured {}..{} deg is {} %, which is not allowed: must be at most {MAX_ERROR_PCT} % (is a range end near 0, or in radians?)",
            show(sim.0),
            show(sim.1),
            show(exp.0),
            show(exp.1),
            if e.abs() < 1e15 {
                format!("{e:.2}")
            } else {
                format!("{e:.3e}")
            },
            j = joint.as_str(),
            rule = rule.as_str(),
        ))
    }
}

/// True when a stated error [%] disagrees with the computed one by more than
/// [`STATED_TOLERANCE_PCT`] (a small allowance for the binary representation of decimals).
pub fn disagrees(stated_pct: f64, computed_pct: f64) -> bool {
    (stated_pct - computed_pct).abs() > STATED_TOLERANCE_PCT + 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table V (article) rows: hip sim, hip exp, hip stated, knee sim, knee exp, knee stated.
    type TableVRow = ((f64, f64), (f64, f64), f64, (f64, f64), (f64, f64), f64);
    const TABLE_V: [TableVRow; 6] = [
        (
            (80.02, 99.98),
            (78.25, 112.26),
            7.25,
            (70.54, 109.01),
            (76.35, 110.86),
            1.70,
        ),
        (
            (80.02, 99.98),
            (72.44, 110.19),
            9.84,
            (62.62, 109.05),
            (56.30, 113.97),
            4.51,
        ),
        (
            (80.02, 99.98),
            (74.54, 109.52),
            8.20,
            (72.33, 110.80),
            (76.31, 104.38),
            5.79,
        ),
        (
            (80.02, 99.98),
            (76.32, 108.54),
            6.59,
            (67.14, 105.61),
            (79.61, 102.37),
            3.07,
        ),
        (
            (80.02, 99.98),
            (81.34, 102.59),
            2.13,
            (71.24, 109.71),
            (83.57, 103.15),
            5.60,
        ),
        (
            (80.02, 99.98),
            (80.25, 104.39),
            2.35,
            (70.91, 110.38),
            (81.64, 101.36),
            8.17,
        ),
    ];

    #[test]
    fn paper_rules_reproduce_table_v_except_subject_5_knee() {
        for (i, (hs, he, hst, ks, ke, kst)) in TABLE_V.iter().enumerate() {
            let hip = Metric::PAPER.hip.error_pct(*hs, *he);
            let knee = Metric::PAPER.knee.error_pct(*ks, *ke);
            assert!(!disagrees(*hst, hip), "subject {}: hip {hip}", i + 1);
            assert!((hip - hst).abs() <= 0.01);
            if i == 4 {
                assert!(disagrees(*kst, knee));
                assert!((knee - 5.98).abs() < 0.005, "{knee}");
            } else {
                assert!(!disagrees(*kst, knee), "subject {}: knee {knee}", i + 1);
            }
        }
    }

    #[test]
    fn rules_on_a_simple_range() {
        let (s, e) = ((80.0, 100.0), (76.0, 101.0));
        assert!((EndRule::Mean.error_pct(s, e) - 3.0).abs() < 1e-12);
        assert!((EndRule::MaxEnd.error_pct(s, e) - 1.0).abs() < 1e-12);
        assert!((EndRule::MinEnd.error_pct(s, e) - 5.0).abs() < 1e-12);
        assert!((EndRule::Worst.error_pct(s, e) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn metric_flags_parse_and_name() {
        assert_eq!(Metric::parse("paper").unwrap(), Metric::PAPER);
        assert_eq!(Metric::default().name(), "paper");
        let w = Metric::parse("worst").unwrap();
        assert_eq!((w.hip, w.knee), (EndRule::Worst, EndRule::Worst));
        assert_eq!(w.name(), "worst");
        let m = Metric::parse("hip=max-end,knee=mean").unwrap();
        assert_eq!(m.name(), "hip=max-end,knee=mean");
        assert_eq!(Metric::parse("knee=worst").unwrap().hip, EndRule::Mean);
        assert_eq!(
            Metric::parse("best").unwrap_err().to_string(),
            "metric = \"best\" is not allowed: must be paper, one of mean, max-end, min-end, worst (both joints), or hip=RULE,knee=RULE"
        );
        assert!(Metric::parse("hip=mean,hip=worst").is_err());
        assert!(Metric::parse("ankle=mean").is_err());
    }
    #[test]
    fn errors_beyond_the_limit_are_refused_with_the_ranges() {
        let ok = bounded_error_pct(EndRule::Mean, Joint::Hip, (80.02, 99.98), (78.25, 112.26));
        assert!((ok.unwrap() - 7.25).abs() < 0.01);
        assert_eq!(
            bounded_error_pct(EndRule::Mean, Joint::Hip, (1e-300, 99.98), (78.25, 112.26))
                .unwrap_err(),
            "the hip error (mean) of simulated hip range 1e-300..99.98 deg against measured 78.25..112.26 deg is 3.913e303 %, which is not allowed: must be at most 1000 % (is a range end near 0, or in radians?)"
        );
        assert!(
            bounded_error_pct(EndRule::MaxEnd, Joint::Knee, (1.0, 1.9), (50.0, 110.0)).is_err()
        );
    }
}
