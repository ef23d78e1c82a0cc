//! The article's numbers, typed once from its text (`planner/data/article_claims.json`).
//!
//! Table IV/V values are not here: they are the embedded cohort
//! (`rehabplan_fits::job::PAPER_COHORT_CSV`).

use serde::Deserialize;

/// The claims file, embedded at build time.
pub const CLAIMS_JSON: &str = include_str!("../../data/article_claims.json");

/// Every checkable number of the article, one field per figure.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Claims {
    /// §4.2, Fig. 6: the reference cycle's ranges.
    pub fig6: Fig6,
    /// §4.3, Fig. 7: the hip's peaks against n.
    pub fig7: Fig7,
    /// §4.3, Fig. 8: the knee's peak acceleration at three n.
    pub fig8: Fig8,
    /// §4.3, Fig. 9: the segments' peaks at n = 7.
    pub fig9: Fig9,
    /// §5.2, Fig. 12: one subject's workspace ring.
    pub fig12: Fig12,
    /// §5.2, Figs 14–15: the error's direction against height and weight.
    pub figs14_15: Trends,
    /// §5.2, Fig. 16: the effect of moving the seat.
    pub fig16: Fig16,
}

impl Claims {
    /// The claims of the embedded file ([`CLAIMS_JSON`]).
    pub fn embedded() -> Claims {
        // the file is part of the build and a unit test parses it: failing here is a bug
        serde_json::from_str(CLAIMS_JSON).expect("the embedded article_claims.json is valid")
    }
}

/// A closed interval `[min, max]`, written `[min, max]` in the file; the unit is the field's.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(from = "[f64; 2]")]
pub struct Interval {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
}

impl From<[f64; 2]> for Interval {
    fn from([min, max]: [f64; 2]) -> Interval {
        Interval { min, max }
    }
}

impl Interval {
    /// `(min, max)`, the model's form of a range.
    pub fn pair(self) -> (f64, f64) {
        (self.min, self.max)
    }
}

/// §4.2, Fig. 6: the joint ranges of the reference cycle.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Fig6 {
    /// Where in the article (`§4.2, Fig. 6`).
    pub section: String,
    /// Hip swing amplitude n [deg].
    pub n_deg: f64,
    /// Cycle period T [s].
    pub period_s: f64,
    /// Steps the article samples the cycle at.
    pub steps: usize,
    /// Hip range [deg].
    pub hip_deg: Interval,
    /// Knee range [deg].
    pub knee_deg: Interval,
    /// Ankle range [deg].
    pub ankle_deg: Interval,
}

/// §4.3, Fig. 7: a trend of the hip's peaks, in words.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Fig7 {
    /// Where in the article.
    pub section: String,
    /// The claim as the article makes it.
    pub claim: String,
    /// The trend it states (`increase with n`).
    pub trend: String,
}

/// §4.3, Fig. 8: the knee's peak angular acceleration at three amplitudes.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Fig8 {
    /// Where in the article.
    pub section: String,
    /// The three amplitudes n [deg], increasing.
    pub n_deg: [f64; 3],
    /// The knee's peak angular acceleration at each [deg/s²].
    pub knee_acc_dps2: [f64; 3],
    /// The largest n the article calls smooth [deg].
    pub smooth_n_max_deg: f64,
}

/// §4.3, Fig. 9: the segments' peaks at one amplitude; arrays are [thigh, shank, foot].
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Fig9 {
    /// Where in the article.
    pub section: String,
    /// The amplitude n [deg].
    pub n_deg: f64,
    /// Panel (a)'s peak velocities (labelled deg/s; the panel plots speeds).
    pub max_velocity: [f64; 3],
    /// Panel (b)'s peak accelerations (labelled deg/s²).
    pub max_acceleration: [f64; 3],
    /// Panel (d)'s largest angular acceleration [deg/s²].
    pub max_angular_acceleration_dps2: f64,
}

/// §5.2, Fig. 12: the workspace ring of one cohort subject.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Fig12 {
    /// Where in the article.
    pub section: String,
    /// The cohort subject, as in the cohort CSV (`4`).
    pub subject: String,
    /// Inner and outer radius of the ring [mm].
    pub ring_mm: Interval,
}

/// Which way a quantity goes as another grows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// It decreases.
    Falls,
    /// It increases.
    Rises,
}

impl Direction {
    /// The direction of a slope (a zero slope counts as rising, as in the article's figures).
    pub fn of_slope(slope: f64) -> Direction {
        if slope < 0.0 {
            Direction::Falls
        } else {
            Direction::Rises
        }
    }

    /// The direction in words (`falls`).
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Falls => "falls",
            Direction::Rises => "rises",
        }
    }
}

/// One joint's error directions against the features the article plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub struct Directions {
    /// Against height [cm].
    pub height_cm: Direction,
    /// Against weight [kg].
    pub weight_kg: Direction,
}

/// §5.2, Figs 14–15: the error's directions, hip and knee.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Trends {
    /// Where in the article.
    pub section: String,
    /// The hip error's directions.
    pub hip: Directions,
    /// The knee error's directions.
    pub knee: Directions,
}

/// Which way the seat moves relative to the crank.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeatMove {
    /// Towards the crank: the man-machine distance shrinks.
    Closer,
    /// Away from it: the distance grows.
    Farther,
}

impl SeatMove {
    /// The signed change of the man-machine distance for a move of `mm` [mm].
    pub fn signed(self, mm: f64) -> f64 {
        match self {
            SeatMove::Closer => -mm,
            SeatMove::Farther => mm,
        }
    }

    /// The move in words (`closer`).
    pub fn as_str(self) -> &'static str {
        match self {
            SeatMove::Closer => "closer",
            SeatMove::Farther => "farther",
        }
    }
}

/// §5.2, Fig. 16: each joint's error reduction when the seat moves.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Fig16 {
    /// Where in the article.
    pub section: String,
    /// How far the seat moves [mm].
    pub distance_change_mm: f64,
    /// The hip error's reduction [%-points].
    pub hip_reduction_pct: f64,
    /// The knee error's reduction [%-points].
    pub knee_reduction_pct: f64,
    /// The move that reduces the hip error.
    pub hip_moves: SeatMove,
    /// The move that reduces the knee error.
    pub knee_moves: SeatMove,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_file_parses_with_the_articles_numbers() {
        let c = Claims::embedded();
        assert_eq!(c.fig6.section, "§4.2, Fig. 6");
        assert_eq!(c.fig6.steps, 50);
        assert!((c.fig6.knee_deg.min - 62.62).abs() < 1e-12);
        assert!((c.fig6.ankle_deg.max - 101.47).abs() < 1e-12);
        assert_eq!(c.fig8.n_deg.map(|n| n as i64), [6, 9, 11]);
        assert!((c.fig9.max_angular_acceleration_dps2 - 54.0).abs() < 1e-12);
        assert_eq!(c.fig12.subject, "4");
        assert!((c.fig12.ring_mm.max - 612.0).abs() < 1e-12);
        assert_eq!(c.figs14_15.hip.height_cm, Direction::Falls);
        assert_eq!(c.figs14_15.knee.weight_kg, Direction::Rises);
        assert_eq!(c.fig16.hip_moves, SeatMove::Closer);
        assert_eq!(c.fig16.knee_moves, SeatMove::Farther);
    }

    #[test]
    fn a_direction_other_than_falls_or_rises_is_refused() {
        let e = serde_json::from_str::<Directions>(r#"{"height_cm": "up", "weight_kg": "falls"}"#)
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("unknown variant `up`, expected `falls` or `rises`"),
            "{e}"
        );
    }

    #[test]
    fn seat_moves_sign_the_distance_change() {
        assert!((SeatMove::Closer.signed(50.0) + 50.0).abs() < 1e-12);
        assert!((SeatMove::Farther.signed(50.0) - 50.0).abs() < 1e-12);
        assert_eq!(Direction::of_slope(-0.3), Direction::Falls);
        assert_eq!(Direction::of_slope(0.0), Direction::Rises);
    }
}
