//! Prints every plan of the fixed 1,000-patient cohort, one line a patient: status, the
//! objective F at the dialled setting and at the continuous optimum, both settings and the
//! limit an infeasible plan names. Two runs' outputs, before and after a change to the
//! planner, are compared line by line (`--compare BEFORE AFTER`): status changes and the
//! largest objective regression.
//!
//! `cargo run --release -p rehabplan-benches --bin cohort_plans -- [--n N] > plans.txt`
//! `cargo run --release -p rehabplan-benches --bin cohort_plans -- --compare before.txt after.txt`
//! `cargo run --release -p rehabplan-benches --bin cohort_plans -- --csv [--n N] > patients.csv`
//! writes the cohort as a patients file for `rehabplan batch`.

use rehabplan_benches::cohort::{cohort, COHORT_SIZE};
use rehabplan_planner::{evaluate, plan, PlanStatus};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--compare") {
        compare(&args[i + 1], &args[i + 2]);
        return;
    }
    let n = args
        .iter()
        .position(|a| a == "--n")
        .and_then(|i| args.get(i + 1))
        .map_or(COHORT_SIZE, |v| v.parse().expect("a whole number"));
    if args.iter().any(|a| a == "--csv") {
        println!("patient,height_cm,weight_kg,focus");
        for p in cohort(n) {
            // the shortest decimal that reads back as the same double: the very same patients
            println!(
                "{},{},{},{}",
                p.id,
                p.height_cm,
                p.weight_kg,
                p.focus.as_str()
            );
        }
        return;
    }
    println!(
        "# id status F_dialled n_dialled d_dialled F_continuous n_continuous d_continuous limit"
    );
    for p in cohort(n) {
        let req = p.request();
        match plan(&req) {
            Ok(out) => {
                let limit = match &out.status {
                    PlanStatus::Infeasible { limit, .. } => limit.map_or("-", |l| l.name()),
                    _ => "-",
                };
                let (fc, nc, dc) = match out.continuous_optimum {
                    Some(s) => {
                        let (e, _) = evaluate(&req, s.n, s.distance_mm);
                        (e.objective(), s.n, s.distance_mm)
                    }
                    None => (f64::NAN, f64::NAN, f64::NAN),
                };
                let e = &out.evaluation;
                println!(
                    "{} {} {:.10e} {:.6} {:.6} {:.10e} {:.6} {:.6} {}",
                    p.id,
                    out.status.as_str(),
                    e.objective(),
                    e.x[0],
                    e.x[1],
                    fc,
                    nc,
                    dc,
                    limit
                );
            }
            Err(err) => println!("{} error {err}", p.id),
        }
    }
}

/// One line of a run's output.
struct Line {
    status: String,
    f_dialled: f64,
    f_continuous: f64,
    limit: String,
}

fn read(path: &str) -> Vec<Line> {
    std::fs::read_to_string(path)
        .expect("a readable file")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            let num = |i: usize| w.get(i).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
            Line {
                status: w[1].to_string(),
                f_dialled: num(2),
                f_continuous: num(5),
                limit: w.get(8).map_or(String::new(), |s| s.to_string()),
            }
        })
        .collect()
}

fn compare(before: &str, after: &str) {
    let (b, a) = (read(before), read(after));
    assert_eq!(b.len(), a.len(), "the runs plan different cohorts");
    let mut status_changes = 0;
    let mut limit_changes = 0;
    // (regression, patient) of the dialled and of the continuous objective
    let mut worst = [(f64::NEG_INFINITY, 0usize); 2];
    let mut best = [(f64::INFINITY, 0usize); 2];
    let mut compared = 0;
    for (i, (x, y)) in b.iter().zip(&a).enumerate() {
        if x.status != y.status {
            status_changes += 1;
            println!("patient {i}: status {} -> {}", x.status, y.status);
            continue;
        }
        if x.limit != y.limit {
            limit_changes += 1;
            println!("patient {i}: limit {} -> {}", x.limit, y.limit);
        }
        if x.status == "infeasible" {
            continue;
        }
        compared += 1;
        for (k, (fb, fa)) in [(x.f_dialled, y.f_dialled), (x.f_continuous, y.f_continuous)]
            .into_iter()
            .enumerate()
        {
            let d = fa - fb;
            if d > worst[k].0 {
                worst[k] = (d, i);
            }
            if d < best[k].0 {
                best[k] = (d, i);
            }
        }
    }
    println!(
        "{compared} plans compared; {status_changes} status changes, {limit_changes} named-limit changes"
    );
    for (k, name) in ["dialled", "continuous"].into_iter().enumerate() {
        println!(
            "F {name}: largest regression {:+.3e} (patient {}), largest improvement {:+.3e} (patient {})",
            worst[k].0, worst[k].1, best[k].0, best[k].1
        );
    }
}
