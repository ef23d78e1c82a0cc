//! The box a plan searches: the hip swing amplitude n and the man-machine distance d.

use rehabplan_model::smoothness::CLINICAL_N_CAP_DEG;

use crate::limit::Limit;
use crate::request::PlanRequest;

/// A closed interval [lo, hi]; serialised as `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl serde::Serialize for Interval {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        [self.lo, self.hi].serialize(s)
    }
}

/// The box of a plan: n [deg] and d [mm].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Bounds {
    /// Hip swing amplitude [deg]: n_min to n_max (never above the clinical cap).
    pub n: Interval,
    /// Man-machine distance [mm]: the seat travel.
    pub distance_mm: Interval,
}

impl Bounds {
    /// The box of a request.
    pub fn of(req: &PlanRequest) -> Bounds {
        let (lo, hi) = req.params.distance_mm;
        Bounds {
            n: Interval {
                lo: req.params.n_min,
                hi: req.params.n_max.min(CLINICAL_N_CAP_DEG),
            },
            distance_mm: Interval { lo, hi },
        }
    }

    /// The lower corner (n, d), for the numerical kernels.
    pub fn lo(&self) -> [f64; 2] {
        [self.n.lo, self.distance_mm.lo]
    }

    /// The upper corner (n, d).
    pub fn hi(&self) -> [f64; 2] {
        [self.n.hi, self.distance_mm.hi]
    }

    /// The bounds as limits, each with how far (n, d) lies past it (> 0: outside).
    pub fn excesses(&self, x: [f64; 2]) -> [(Limit, f64); 4] {
        let [n, d] = x;
        [
            (Limit::NMax, n - self.n.hi),
            (Limit::NMin, self.n.lo - n),
            (Limit::DistanceMax, d - self.distance_mm.hi),
            (Limit::DistanceMin, self.distance_mm.lo - d),
        ]
    }
}
