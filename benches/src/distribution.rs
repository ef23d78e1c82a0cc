//! The distribution of time per plan over a cohort: each patient's median, then the cohort's
//! nearest-rank percentiles of those medians (shared by `plan_cohort` and the criterion
//! benchmark over the cohort).

/// Nearest-rank percentile `p` ∈ (0, 1] of sorted `xs`.
pub fn percentile(xs: &[f64], p: f64) -> f64 {
    xs[((p * xs.len() as f64).ceil() as usize).clamp(1, xs.len()) - 1]
}

/// The median of `xs` (sorted in place).
pub fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Each patient's median time (patients with no time left out), sorted.
pub fn patient_medians(times: &mut [Vec<f64>]) -> Vec<f64> {
    let mut out: Vec<f64> = times
        .iter_mut()
        .filter(|t| !t.is_empty())
        .map(|t| median(t))
        .collect();
    out.sort_by(f64::total_cmp);
    out
}
