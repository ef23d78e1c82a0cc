//! The closure margin (DESIGN §6, loop closure over the whole cycle with a margin): how far the
//! knee–pedal distance |K − P| stays inside [|a₂ − a₃|, a₂ + a₃], the distances at which the
//! shank and the foot can close the loop [mm]; negative where they cannot. K and P follow from
//! the inputs alone, so the margin is defined at every instant, also where the loop fails.
//!
//! A full evaluation takes the margin's continuous minimum: the samples' smallest, refined
//! between them by Brent's method around every sampled local minimum that the parabola through
//! it and its neighbours could take below the best found (the value rule of the peaks'
//! refinement), so that the limit holds between the samples too. Screens and coarse evaluations
//! take the samples' smallest, never below it: they err only towards feasible.

use std::convert::Infallible;

use rehabplan_model::cycle::Sample;
use rehabplan_model::kinematics::{unit, Linkage};
use rehabplan_model::peaks::maximise_by_value;
use rehabplan_model::smoothness::VALUE_XTOL;
use rehabplan_model::Cycle;

/// The margin at time t [s], from the inputs [mm].
pub fn at_time(link: &Linkage, cycle: &Cycle, t: f64) -> f64 {
    let a1 = link.lengths[0];
    let a4 = link.lengths[3];
    let i = cycle.input(link, t);
    let kp = (link.crank_axis + a4 * unit(i.crank[0]) - a1 * unit(i.thigh[0])).norm();
    of_distance(link, kp)
}

/// The margin at a simulated sample, from its pose's knee and pedal (the same points as the
/// inputs give, no trigonometry) [mm].
fn of_sample(link: &Linkage, s: &Sample) -> f64 {
    of_distance(link, (s.pose.pedal - s.pose.knee).norm())
}

/// The margin of a knee–pedal distance `kp` [m], in mm.
fn of_distance(link: &Linkage, kp: f64) -> f64 {
    let (lo, hi) = link.closable_interval();
    (kp - lo).min(hi - kp) * 1000.0
}

/// The smallest margin of a simulated cycle's samples ([`of_sample`]) and the time [s] of the
/// first sample that reaches it.
pub fn sampled(link: &Linkage, samples: &[Sample]) -> (f64, f64) {
    samples
        .iter()
        .map(|s| (of_sample(link, s), s.t_s))
        .fold((f64::INFINITY, 0.0), first_smallest)
}

/// [`sampled`] at the sample times of a cycle that was not simulated (it does not close).
pub fn sampled_from_inputs(link: &Linkage, cycle: &Cycle) -> (f64, f64) {
    (0..=cycle.steps)
        .map(|k| {
            let t = cycle.time(k);
            (at_time(link, cycle, t), t)
        })
        .fold((f64::INFINITY, 0.0), first_smallest)
}

/// The continuous minimum over the cycle and its time [s]: the samples' (`samples`, the
/// simulated cycle's N + 1, where given; else at the cycle's sample times), refined between
/// them.
pub fn refined(link: &Linkage, cycle: &Cycle, samples: Option<&[Sample]>) -> (f64, f64) {
    // the cycle is periodic: point N is point 0, so the N distinct points wrap around
    let n = cycle.steps;
    let values: Vec<f64> = match samples {
        Some(s) => s[..n].iter().map(|s| of_sample(link, s)).collect(),
        None => (0..n)
            .map(|k| at_time(link, cycle, cycle.time(k)))
            .collect(),
    };
    periodic_minimum(&values, cycle.period_s, |t| at_time(link, cycle, t))
}

/// The smallest value of a smooth periodic function of period `period` [s] and its time,
/// given its `values` at N equally spaced times from 0 (wrapping around: the point after the
/// last is the first) and `f` at any time: every sampled local minimum that the parabola
/// through it and its neighbours could take below the best found (8 times its dip) is refined
/// by Brent's method within its neighbours, the lowest bound first.
fn periodic_minimum(values: &[f64], period: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let n = values.len();
    let time = |k: isize| period * k as f64 / n as f64;
    let at = |k: isize| values[k.rem_euclid(n as isize) as usize];
    let (mut best, mut t_best) = (0..n as isize)
        .map(|k| (at(k), time(k)))
        .fold((f64::INFINITY, 0.0), first_smallest);
    let mut candidates: Vec<(f64, isize)> = (0..n as isize)
        .filter_map(|k| {
            let (m, z, p) = (at(k - 1), at(k), at(k + 1));
            (z <= m && z <= p).then_some((z - (m + p - 2.0 * z), k))
        })
        .collect();
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (bound, k) in candidates {
        if bound >= best {
            break;
        }
        // Brent maximises: the negated function, the best seed first
        let mut seeds = [k, k + 1, k - 1].map(|j| (time(j), -at(j)));
        seeds.sort_by(|a, b| b.1.total_cmp(&a.1));
        let Ok((t, v)) = maximise_by_value(
            |t| Ok::<f64, Infallible>(-f(t)),
            (time(k - 1), time(k + 1)),
            seeds[0],
            seeds[1],
            seeds[2],
            VALUE_XTOL * period,
        );
        if -v < best {
            (best, t_best) = (-v, t);
        }
    }
    (best, t_best)
}

/// Of two (margin, time) pairs the smaller margin, the first of equals.
fn first_smallest(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    if b.0 < a.0 {
        b
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rehabplan_model::cycle::simulate;
    use rehabplan_model::{CycleParams, Device, Subject};

    /// The reference patient's cycle of `samples` steps at n [deg], the device `dd_m` from its
    /// distance.
    fn cycle_of(n_deg: f64, samples: usize, dd_m: f64) -> (Linkage, Cycle) {
        let device = Device::reference();
        let device = device.at_distance(device.distance_m + dd_m);
        let link = Linkage::new(&Subject::reference(), &device);
        let cycle = CycleParams {
            n_deg,
            period_s: 5.0,
            samples,
        }
        .build()
        .unwrap();
        (link, cycle)
    }

    /// The smallest margin on a grid of 200,000 steps.
    fn dense(link: &Linkage, cycle: &Cycle) -> f64 {
        (0..=200_000)
            .map(|k| at_time(link, cycle, cycle.period_s * k as f64 / 200_000.0))
            .fold(f64::INFINITY, f64::min)
    }

    /// Never above the dense grid's smallest (the refinement is exact at its instants), and
    /// below it by at most the grid's own error, f″·(T/200,000)²/8: ~1e-8 mm for |K − P|
    /// swinging by ~0.1 m.
    fn assert_dense(continuous: f64, dense: f64) {
        assert!(
            continuous <= dense + 1e-12,
            "{continuous} above the dense {dense}"
        );
        assert!(
            continuous >= dense - 1e-7,
            "{continuous} below the dense {dense}"
        );
    }

    #[test]
    fn the_refined_minimum_is_the_dense_one_and_below_the_samples() {
        for (n_deg, dd_m) in [(7.0, 0.0), (3.0, 0.05), (5.5, -0.05), (2.0, 0.08)] {
            let (link, cycle) = cycle_of(n_deg, 50, dd_m);
            let samples = simulate(&link, &cycle).unwrap();
            let (continuous, t) = refined(&link, &cycle, Some(&samples));
            let (smallest, _) = sampled(&link, &samples);
            assert!(
                continuous <= smallest,
                "{continuous} above the samples' {smallest}"
            );
            assert_dense(continuous, dense(&link, &cycle));
            assert!((at_time(&link, &cycle, t) - continuous).abs() <= 1e-9);
            let (from_inputs, _) = refined(&link, &cycle, None);
            assert!(
                (from_inputs - continuous).abs() <= 1e-9,
                "{from_inputs} vs {continuous}"
            );
        }
    }

    #[test]
    fn where_the_loop_fails_the_refined_minimum_is_the_dense_negative_one() {
        let (link, cycle) = cycle_of(1.0, 50, 0.1);
        assert!(simulate(&link, &cycle).is_err(), "the loop closes");
        let (continuous, _) = refined(&link, &cycle, None);
        assert!(continuous < 0.0);
        assert!(continuous <= sampled_from_inputs(&link, &cycle).0);
        assert_dense(continuous, dense(&link, &cycle));
    }

    /// A minimum between the last sample and the period's end, and one just after 0, are
    /// found through the wrap-around (a periodic function sampled at 20 points).
    #[test]
    fn a_minimum_across_the_period_s_end_is_found() {
        let period = 5.0;
        let n = 20;
        for t_min in [period * 19.6 / 20.0, period * 0.3 / 20.0] {
            let f = |t: f64| 3.0 - (std::f64::consts::TAU * (t - t_min) / period).cos();
            let values: Vec<f64> = (0..n).map(|k| f(period * k as f64 / n as f64)).collect();
            let smallest = values.iter().copied().fold(f64::INFINITY, f64::min);
            let (v, t) = periodic_minimum(&values, period, f);
            assert!(
                v < smallest - 1e-3,
                "{v}: not below the samples' {smallest}"
            );
            assert!((v - 2.0).abs() <= 1e-14, "{v}");
            let dt = (t - t_min).rem_euclid(period);
            assert!(dt.min(period - dt) <= 1e-6, "at {t}, not {t_min}");
        }
    }

    #[test]
    fn the_samples_minimum_is_the_inputs_one() {
        let (link, cycle) = cycle_of(7.0, 40, 0.0);
        let samples = simulate(&link, &cycle).unwrap();
        let (a, ta) = sampled(&link, &samples);
        let (b, tb) = sampled_from_inputs(&link, &cycle);
        assert!((a - b).abs() <= 1e-9, "{a} vs {b}");
        assert!((ta - tb).abs() <= 1e-12);
    }
}
