//! The amplitude sweep of the reference setup that Figs 7–9 are checked on: Table I's subject on
//! the stored (calibrated) device, one cycle of period T per hip amplitude n.

use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::smoothness::{analyse, CycleAnalysis};
use rehabplan_model::{CycleParams, Device, Subject};

use crate::Result;

/// Samples per cycle of every analysis of the sweep.
const SAMPLES: usize = 200;

/// One amplitude of the sweep.
#[derive(Debug, Clone)]
pub(super) struct SweepPoint {
    /// Hip swing amplitude n [deg].
    pub n_deg: f64,
    /// The cycle at `n_deg`; `None` where the loop cannot close.
    pub analysis: Option<CycleAnalysis>,
}

/// The reference setup and its cycles at n = 1, 1.5, …, 12 deg.
#[derive(Debug, Clone)]
pub(super) struct Sweep {
    /// The reference subject on the stored device.
    pub model: DynamicModel,
    /// Cycle period T [s] of every cycle.
    pub period_s: f64,
    /// The amplitudes in increasing order, every 0.5 deg.
    pub points: Vec<SweepPoint>,
}

impl Sweep {
    /// Sweeps the reference setup at period `period_s` [s]; an amplitude whose loop cannot
    /// close is kept, without an analysis (that is a finding of the sweep, not an error).
    pub(super) fn reference(period_s: f64) -> Sweep {
        let model = DynamicModel::new(&Subject::reference(), &Device::reference());
        let points = (2..=24)
            .map(|k| {
                let n_deg = f64::from(k) * 0.5;
                SweepPoint {
                    n_deg,
                    analysis: cycle_at(&model, n_deg, period_s).ok(),
                }
            })
            .collect();
        Sweep {
            model,
            period_s,
            points,
        }
    }

    /// The cycle at amplitude `n_deg` [deg] (any n, not only the sweep's).
    pub(super) fn analyse(&self, n_deg: f64) -> Result<CycleAnalysis> {
        cycle_at(&self.model, n_deg, self.period_s)
    }
}

/// The cycle of `model` at amplitude `n_deg` [deg] and period `period_s` [s].
fn cycle_at(model: &DynamicModel, n_deg: f64, period_s: f64) -> Result<CycleAnalysis> {
    let cycle = CycleParams {
        n_deg,
        period_s,
        samples: SAMPLES,
    }
    .build()?;
    Ok(analyse(model, &cycle)?)
}
