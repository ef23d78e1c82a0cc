//! A limit of a plan: its stable name, unit, sense, the words a therapist reads, and how it is
//! relaxed by one of its units. Constraints, violations, statuses, explanations and figures
//! carry a [`Limit`], never its name as text.

use rehabplan_model::smoothness::{PeakQuantity, CLINICAL_N_CAP_DEG};

use crate::request::{PlanParams, PlanRequest};

/// Whether a value must stay at most or at least its limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sense {
    /// value ≤ limit.
    AtMost,
    /// value ≥ limit.
    AtLeast,
}

impl Sense {
    /// `max` or `min`: the JSON word of a constraint's kind.
    pub fn kind(self) -> &'static str {
        match self {
            Sense::AtMost => "max",
            Sense::AtLeast => "min",
        }
    }
}

/// Every limit a plan is held to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Limit {
    /// A smoothness limit on a peak of the cycle.
    Peak(PeakQuantity),
    /// The knee–pedal distance stays this far inside the closable interval [mm].
    ClosureMargin,
    /// Smallest knee interior angle [deg].
    KneeMin,
    /// Largest knee interior angle [deg].
    KneeMax,
    /// Largest ankle excursion over the cycle [deg].
    AnkleRom,
    /// Smallest hip swing amplitude [deg] (a bound of the box).
    NMin,
    /// Largest hip swing amplitude [deg] (a bound of the box; never above the clinical cap).
    NMax,
    /// Near end of the seat travel [mm] (a bound of the box).
    DistanceMin,
    /// Far end of the seat travel [mm] (a bound of the box).
    DistanceMax,
}

impl Limit {
    /// Stable name with unit, as in reports, JSON and `limit NAME=VALUE`.
    pub fn name(self) -> &'static str {
        match self {
            Limit::Peak(q) => q.name(),
            Limit::ClosureMargin => "closure_margin_mm",
            Limit::KneeMin => "knee_min_deg",
            Limit::KneeMax => "knee_max_deg",
            Limit::AnkleRom => "ankle_rom_deg",
            Limit::NMin => "n_min",
            Limit::NMax => "n_max",
            Limit::DistanceMin => "distance_min_mm",
            Limit::DistanceMax => "distance_max_mm",
        }
    }

    /// The unit as printed.
    pub fn unit(self) -> &'static str {
        match self {
            Limit::Peak(q) => q.unit(),
            Limit::ClosureMargin | Limit::DistanceMin | Limit::DistanceMax => "mm",
            _ => "deg",
        }
    }

    /// value ≤ limit or value ≥ limit.
    pub fn sense(self) -> Sense {
        let lower = match self {
            Limit::Peak(q) => q.is_lower_limit(),
            Limit::ClosureMargin | Limit::KneeMin | Limit::NMin | Limit::DistanceMin => true,
            Limit::KneeMax | Limit::AnkleRom | Limit::NMax | Limit::DistanceMax => false,
        };
        if lower {
            Sense::AtLeast
        } else {
            Sense::AtMost
        }
    }

    /// What a therapist reads.
    pub fn words(self) -> &'static str {
        match self {
            Limit::Peak(q) => q.words(),
            Limit::ClosureMargin => "the closure margin of the leg-crank loop",
            Limit::KneeMin => "the knee flexion limit (smallest knee angle)",
            Limit::KneeMax => "the knee extension limit (largest knee angle)",
            Limit::AnkleRom => "the ankle's range of motion",
            Limit::NMax => "the largest hip swing amplitude n",
            Limit::NMin => "the smallest hip swing amplitude n",
            Limit::DistanceMax => "the far end of the seat travel",
            Limit::DistanceMin => "the near end of the seat travel",
        }
    }

    /// The limits `limit NAME=VALUE` may set: the smoothness limits and the closure margin.
    pub fn settable() -> impl Iterator<Item = Limit> {
        PeakQuantity::all()
            .map(Limit::Peak)
            .chain([Limit::ClosureMargin])
    }

    /// Sets this limit in `params` to `value` (validated when the params are built). `None`
    /// for a limit that `limit NAME=VALUE` does not set (ROM limits and bounds have fields).
    pub fn set(self, params: &mut PlanParams, value: f64) -> Option<()> {
        match self {
            Limit::Peak(q) => params.limit_overrides.push((q, value)),
            Limit::ClosureMargin => params.closure_margin_mm = value,
            _ => return None,
        }
        Some(())
    }

    /// The request's parameters with this limit relaxed by one of its units; `None` if it
    /// cannot be (no such limit in the request, or the clinical cap). Bounds move the box.
    pub fn relaxed(self, req: &PlanRequest) -> Option<PlanParams> {
        let mut p = req.params.clone();
        match self {
            Limit::Peak(q @ PeakQuantity::SingularityMargin) => {
                let v = (req.smoothness.get(q)? - 1.0).max(0.0);
                p.limit_overrides.push((q, v))
            }
            Limit::Peak(q) => p.limit_overrides.push((q, req.smoothness.get(q)? + 1.0)),
            Limit::ClosureMargin => p.closure_margin_mm = (p.closure_margin_mm - 1.0).max(0.0),
            Limit::KneeMin => p.rom.knee_min_deg = (p.rom.knee_min_deg - 1.0).max(0.0),
            Limit::KneeMax => p.rom.knee_max_deg = (p.rom.knee_max_deg + 1.0).min(180.0),
            Limit::AnkleRom => p.rom.ankle_excursion_deg = Some(req.ankle_rom_deg? + 1.0),
            Limit::NMax if p.n_max < CLINICAL_N_CAP_DEG => {
                p.n_max = (p.n_max + 1.0).min(CLINICAL_N_CAP_DEG)
            }
            Limit::NMax => return None,
            Limit::NMin => p.n_min = (p.n_min - 1.0).max(0.5),
            Limit::DistanceMax => p.distance_mm.1 += 1.0,
            Limit::DistanceMin => p.distance_mm.0 -= 1.0,
        }
        Some(p)
    }
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for Limit {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// Every limit, for lookups by name.
fn all() -> impl Iterator<Item = Limit> {
    Limit::settable().chain([
        Limit::KneeMin,
        Limit::KneeMax,
        Limit::AnkleRom,
        Limit::NMin,
        Limit::NMax,
        Limit::DistanceMin,
        Limit::DistanceMax,
    ])
}

impl std::str::FromStr for Limit {
    type Err = UnknownLimit;
    /// The limit of a stable name (`foot_acc_dps2`, `knee_min_deg`, …).
    fn from_str(s: &str) -> std::result::Result<Limit, UnknownLimit> {
        all().find(|l| l.name() == s).ok_or(UnknownLimit)
    }
}

/// A name that is no limit's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownLimit;

/// One `NAME=VALUE` override of a settable limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitOverride {
    /// The limit set.
    pub limit: Limit,
    /// Its new value, in the limit's unit.
    pub value: f64,
}

impl std::str::FromStr for LimitOverride {
    type Err = crate::PlanError;
    fn from_str(spec: &str) -> crate::Result<LimitOverride> {
        let bad = || -> crate::PlanError {
            let names: Vec<&str> = Limit::settable().map(Limit::name).collect();
            rehabplan_model::ModelError::Invalid {
                field: "limit",
                value: spec.to_string(),
                allowed: format!("must be NAME=VALUE with NAME one of {}", names.join(", ")),
            }
            .into()
        };
        let (name, value) = spec.split_once('=').ok_or_else(bad)?;
        let limit: Limit = name.parse().map_err(|_| bad())?;
        let value: f64 = value.trim().parse().map_err(|_| bad())?;
        if !Limit::settable().any(|l| l == limit) {
            return Err(bad());
        }
        Ok(LimitOverride { limit, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rehabplan_model::smoothness::Segment;

    #[test]
    fn names_round_trip_and_are_unique() {
        let names: Vec<&str> = all().map(Limit::name).collect();
        for l in all() {
            assert_eq!(l.name().parse::<Limit>(), Ok(l));
        }
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len());
        assert_eq!("foot".parse::<Limit>(), Err(UnknownLimit));
    }

    #[test]
    fn senses_and_words() {
        let foot_acc = Limit::Peak(PeakQuantity::SegmentAcc(Segment::Foot));
        assert_eq!(foot_acc.name(), "foot_acc_dps2");
        assert_eq!(foot_acc.sense(), Sense::AtMost);
        assert_eq!(foot_acc.words(), "the foot's peak angular acceleration");
        assert_eq!(Limit::ClosureMargin.sense(), Sense::AtLeast);
        assert_eq!(
            Limit::Peak(PeakQuantity::SingularityMargin).sense().kind(),
            "min"
        );
    }

    #[test]
    fn overrides_parse_only_settable_limits() {
        let o: LimitOverride = "foot_acc_dps2=20".parse().unwrap();
        assert_eq!(o.limit.name(), "foot_acc_dps2");
        assert!((o.value - 20.0).abs() < 1e-12);
        for bad in [
            "knee_min_deg=40",
            "foot_acc_dps2",
            "nope=1",
            "foot_acc_dps2=x",
        ] {
            let err = bad.parse::<LimitOverride>().unwrap_err().to_string();
            assert!(
                err.starts_with(&format!(
                    "limit = \"{bad}\" is not allowed: must be NAME=VALUE"
                )),
                "{err}"
            );
        }
    }

    #[test]
    fn relaxing_moves_each_limit_by_one_unit_the_right_way() {
        let p = PlanParams {
            limit_set: Some(crate::LimitSetName::Article),
            ..PlanParams::default()
        };
        let req = p.build().unwrap();
        let foot_acc_q = PeakQuantity::SegmentAcc(Segment::Foot);
        let r = Limit::Peak(foot_acc_q)
            .relaxed(&req)
            .unwrap()
            .build()
            .unwrap();
        assert_eq!(r.smoothness.get(foot_acc_q), Some(220.0));
        let r = Limit::KneeMin.relaxed(&req).unwrap();
        assert!((r.rom.knee_min_deg - 44.0).abs() < 1e-12);
        let ankle = req.ankle_rom_deg.unwrap();
        let r = Limit::AnkleRom.relaxed(&req).unwrap();
        assert_eq!(r.rom.ankle_excursion_deg, Some(ankle + 1.0));
        // the cap is never relaxed; a limit the request does not have cannot be
        assert!(Limit::NMax.relaxed(&req).is_none());
        assert!(Limit::Peak(PeakQuantity::HipTorque).relaxed(&req).is_none());
    }
}
