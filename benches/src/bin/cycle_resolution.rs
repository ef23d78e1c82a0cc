//! How well a full evaluation's cycle of `--samples` steps resolves what the limits bound,
//! against a dense cycle of `--dense` steps: the continuous peaks, the refined joint ranges,
//! the refined closure margin. Over the seeded cohort, each patient at a random setting of
//! the box under a random change of the protocol (a period of 0.5–60 s, a crank length from
//! 90 to 150 mm, the crank height ±100 mm), where the loop closes and the ankle keeps 10° from
//! its singular poses (the limit of every set; `--margin M` sets another). Prints each
//! quantity's worst relative gap in the unsafe sense (a peak or a range's top below the dense
//! one, a margin or a range's bottom above it), how many settings had a gap beyond 1e-9, and
//! at how many the coarse cycle closes where the dense one does not. `--bisect M` moves each
//! setting's distance onto a margin of M° (just above it), where a step count kept to margins
//! of M or more is most likely to miss.
//!
//! `cargo run --release -p rehabplan-benches --bin cycle_resolution -- [--samples S]
//! [--dense D] [--n N] [--margin M | --bisect M]`

use rehabplan_benches::args::{number, whole_number};
use rehabplan_benches::cohort::cohort;
use rehabplan_model::cycle::refined_extremes;
use rehabplan_model::dynamics::DynamicModel;
use rehabplan_model::smoothness::{analyse_into, CycleAnalysis, PeakQuantity};
use rehabplan_model::CycleParams;
use rehabplan_planner::closure_margin;
use rehabplan_planner::PlanParams;

/// What one cycle resolution gives: every peak, then the ranges' ends, then the margin.
fn measures(
    model: &DynamicModel,
    params: CycleParams,
    scratch: &mut CycleAnalysis,
) -> Option<Vec<f64>> {
    let cycle = params.build().ok()?;
    analyse_into(model, &cycle, scratch).ok()?;
    let e = refined_extremes(&model.link, &cycle, &scratch.samples);
    let mut v = scratch.peaks.to_array().to_vec();
    v.extend(e.ranges.min);
    v.extend(e.ranges.max);
    v.push(closure_margin::refined(&model.link, &cycle, Some(&scratch.samples)).0);
    Some(v)
}

/// A distance [mm] in the request's travel at which the ankle comes within `target_deg` of its
/// singular poses at n [deg], the margin just at or above it: bisected to 1e-6 mm on a 400-step
/// cycle (which resolves the margin itself) between `d_mm` and the end of the travel on the
/// other side of the target (a failing loop counts as below: its edge is the singular pose);
/// `None` where neither end is.
fn onto_margin(
    req: &rehabplan_planner::PlanRequest,
    n_deg: f64,
    d_mm: f64,
    target_deg: f64,
    scratch: &mut CycleAnalysis,
) -> Option<f64> {
    let mut above = |d_mm: f64| {
        let model = DynamicModel::new(&req.subject, &req.device.at_distance(d_mm / 1000.0));
        let cycle = CycleParams {
            n_deg,
            period_s: req.params.period_s,
            samples: 400,
        }
        .build()
        .expect("a valid cycle");
        analyse_into(&model, &cycle, scratch).is_ok()
            && scratch.peaks.singularity_margin_deg >= target_deg
    };
    let here = above(d_mm);
    let (travel_lo, travel_hi) = req.params.distance_mm;
    let end = [travel_lo, travel_hi]
        .into_iter()
        .find(|&e| above(e) != here)?;
    let (mut a, mut b) = (d_mm, end);
    while (b - a).abs() > 1e-6 {
        let mid = 0.5 * (a + b);
        if above(mid) == here {
            a = mid;
        } else {
            b = mid;
        }
    }
    Some(if here { a } else { b })
}

fn main() {
    let (samples, dense, n) = (
        whole_number("--samples", 100),
        whole_number("--dense", 4000),
        whole_number("--n", 1000),
    );
    let bisect_deg = number("--bisect", 0.0);
    let margin_deg = if bisect_deg > 0.0 {
        bisect_deg
    } else {
        number("--margin", 10.0)
    };
    let names: Vec<String> = PeakQuantity::all()
        .map(|q| q.name().to_string())
        .chain(["hip", "knee", "ankle"].map(|j| format!("{j}_min")))
        .chain(["hip", "knee", "ankle"].map(|j| format!("{j}_max")))
        .chain(["closure_margin_mm".to_string()])
        .collect();
    // a quantity whose limit is a lower one: too high is unsafe (the margins, the ranges' low ends)
    let lower: Vec<bool> = PeakQuantity::all()
        .map(|q| q.is_lower_limit())
        .chain([true; 3])
        .chain([false; 3])
        .chain([true])
        .collect();
    let mut worst = vec![0.0_f64; names.len()];
    let mut beyond = vec![0usize; names.len()];
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = |lo: f64, hi: f64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    let (mut a, mut b) = (CycleAnalysis::default(), CycleAnalysis::default());
    let (mut compared, mut missed_failures) = (0, 0);
    for patient in cohort(n) {
        let mut p: PlanParams = patient.request().params;
        p.period_s =
            [0.5, 1.0, 2.0, 3.0, 5.0, 5.0, 6.0, 8.0, 12.0, 60.0][uniform(0.0, 10.0) as usize];
        p.device.crank_mm = [90.0, 110.0, 131.0, 131.0, 150.0][uniform(0.0, 5.0) as usize];
        p.device.crank_height_mm += uniform(-100.0, 100.0);
        let Ok(req) = p.build() else { continue };
        let (n_deg, d_mm) = (
            uniform(0.5, 7.0),
            uniform(req.params.distance_mm.0, req.params.distance_mm.1),
        );
        let d_mm = if bisect_deg > 0.0 {
            match onto_margin(&req, n_deg, d_mm, bisect_deg, &mut a) {
                Some(d) => d,
                None => continue,
            }
        } else {
            d_mm
        };
        let model = DynamicModel::new(&req.subject, &req.device.at_distance(d_mm / 1000.0));
        let at = |steps| CycleParams {
            n_deg,
            period_s: req.params.period_s,
            samples: steps,
        };
        let (coarse, fine) = (
            measures(&model, at(samples), &mut a),
            measures(&model, at(dense), &mut b),
        );
        let (coarse, fine) = match (coarse, fine) {
            (Some(c), Some(f)) => (c, f),
            // the coarse cycle closes where the dense one finds the loop failing: unsafe
            (Some(_), None) if a.peaks.singularity_margin_deg >= margin_deg => {
                missed_failures += 1;
                continue;
            }
            _ => continue,
        };
        if b.peaks.singularity_margin_deg < margin_deg || fine[fine.len() - 1] < 0.0 {
            continue;
        }
        compared += 1;
        for i in 0..names.len() {
            let gap = (coarse[i] - fine[i]) / fine[i].abs().max(1e-9);
            let unsafe_gap = if lower[i] { gap } else { -gap };
            if unsafe_gap > 1e-9 {
                beyond[i] += 1;
            }
            worst[i] = worst[i].max(unsafe_gap);
        }
    }
    println!(
        "{compared} settings (singularity margin at least {margin_deg} deg), {samples} steps against {dense}: worst gap in the unsafe sense, settings beyond 1e-9; {missed_failures} settings where {samples} steps close the loop and {dense} do not"
    );
    for i in 0..names.len() {
        println!("{:28} {:+.2e} {:5}", names[i], worst[i], beyond[i]);
    }
}
