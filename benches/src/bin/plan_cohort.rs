//! Times the planner on every patient of the fixed 1,000-patient cohort and prints the
//! distribution of the time per plan: each patient is planned `--reps` times (default 5, in
//! an order shuffled per repetition so no patient always runs after the same one) and keeps
//! its median; the cohort's median, p90, p99 and max (nearest rank) are of those medians.
//!
//! `cargo run --release -p rehabplan-benches --bin plan_cohort -- [--reps R] [--n N]`

use rehabplan_benches::args::whole_number;
use rehabplan_benches::cohort::{cohort, Patient, COHORT_SIZE};
use rehabplan_benches::distribution::{median, percentile};
use rehabplan_planner::{plan, PlanStatus};
use std::time::Instant;

/// Plans run untimed first (caches, allocator).
const WARM_UP: usize = 20;

fn main() {
    let (reps, n) = (whole_number("--reps", 5), whole_number("--n", COHORT_SIZE));
    let patients = cohort(n);
    let requests: Vec<_> = patients.iter().map(Patient::request).collect();
    for req in requests.iter().take(WARM_UP) {
        std::hint::black_box(plan(req)).ok();
    }
    let (mut solved, mut infeasible, mut other, mut errors) = (0, 0, 0, 0);
    let mut times = vec![Vec::with_capacity(reps); n];
    let mut order: Vec<usize> = (0..n).collect();
    let mut state = 0x0DDB_1A5E_5BAD_5EEDu64;
    for rep in 1..=reps {
        // Fisher–Yates with a xorshift64: a new order each repetition, the same every run
        for i in (1..n).rev() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            order.swap(i, (state % (i as u64 + 1)) as usize);
        }
        for &i in &order {
            let t0 = Instant::now();
            let out = plan(&requests[i]);
            let us = t0.elapsed().as_secs_f64() * 1e6;
            if times[i].is_empty() {
                // plans are deterministic: the first repetition tallies the outcomes
                match &out {
                    Ok(p) => match p.status {
                        PlanStatus::Solved => solved += 1,
                        PlanStatus::Infeasible { .. } => infeasible += 1,
                        _ => other += 1,
                    },
                    Err(_) => errors += 1,
                }
            }
            std::hint::black_box(out).ok();
            times[i].push(us);
        }
        eprintln!("repetition {rep}/{reps} done");
    }
    let mut per_patient: Vec<(f64, usize)> = times
        .iter_mut()
        .enumerate()
        .map(|(i, t)| (median(t), i))
        .collect();
    per_patient.sort_by(|a, b| a.0.total_cmp(&b.0));
    let sorted: Vec<f64> = per_patient.iter().map(|p| p.0).collect();
    let mean = sorted.iter().sum::<f64>() / n as f64;
    println!(
        "cohort: {n} patients (seeded), {reps} plans each, median per patient; \
         outcomes: {solved} solved, {infeasible} infeasible, {other} other, {errors} errors"
    );
    println!(
        "per plan [µs]: median {:.0}  p90 {:.0}  p99 {:.0}  max {:.0}  (mean {:.0}, min {:.0})",
        percentile(&sorted, 0.5),
        percentile(&sorted, 0.9),
        percentile(&sorted, 0.99),
        sorted[n - 1],
        mean,
        sorted[0],
    );
    println!("slowest patients:");
    for &(us, i) in per_patient.iter().rev().take(5) {
        let p = &patients[i];
        println!(
            "  #{:<4} {:>6.1} cm {:>6.1} kg {:<8} {:>8.0} µs",
            p.id,
            p.height_cm,
            p.weight_kg,
            p.focus.as_str(),
            us
        );
    }
}
