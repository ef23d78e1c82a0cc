//! The planner against a brute-force grid, the clinical cap, re-checks at the plan, outcomes.

use proptest::prelude::*;
use rehabplan_model::smoothness::{CycleAnalysis, PeakQuantity, Segment, CLINICAL_N_CAP_DEG};
use rehabplan_planner::check::violations;
use rehabplan_planner::problem::Problem;
use rehabplan_planner::{evaluate, plan, Bounds, Focus, Limit, PlanParams, PlanStatus};

fn request(height_cm: f64, weight_kg: f64, focus: Focus) -> rehabplan_planner::PlanRequest {
    let mut p = PlanParams {
        focus,
        ..PlanParams::default()
    };
    p.subject.height_cm = height_cm;
    p.subject.weight_kg = weight_kg;
    p.build().expect("valid request")
}

/// The best feasible objective on a grid of 0.1° × 5 mm over the request's box.
fn grid_best(req: &rehabplan_planner::PlanRequest) -> Option<(f64, [f64; 2])> {
    let problem = Problem::new(req);
    let bx = Bounds::of(req);
    let mut scratch = CycleAnalysis::default();
    let mut best: Option<(f64, [f64; 2])> = None;
    let nn = ((bx.n.hi - bx.n.lo) / 0.1).round() as usize;
    let nd = ((bx.distance_mm.hi - bx.distance_mm.lo) / 5.0).round() as usize;
    for i in 0..=nn {
        for k in 0..=nd {
            let x = [bx.n.lo + 0.1 * i as f64, bx.distance_mm.lo + 5.0 * k as f64];
            let e = problem.evaluate(x, &mut scratch);
            if e.closes()
                && violations(&e, &bx).is_empty()
                && best.is_none_or(|(f, _)| e.objective() < f)
            {
                best = Some((e.objective(), x));
            }
        }
    }
    best
}

/// A setting on the 0.1° × 5 mm lattice whose whole tolerance box (checked at the same 3 × 3
/// points as the planner) is feasible and whose objective is below `objective`, if any.
fn dialable_better_than(req: &rehabplan_planner::PlanRequest, objective: f64) -> Option<[f64; 2]> {
    use rehabplan_planner::dial::{box_points, tolerance_box};
    let problem = Problem::new(req);
    let bx = Bounds::of(req);
    let mut scratch = CycleAnalysis::default();
    let lo = [
        (bx.n.lo / 0.1).ceil() as i64,
        (bx.distance_mm.lo / 5.0).ceil() as i64,
    ];
    let hi = [
        (bx.n.hi / 0.1).floor() as i64,
        (bx.distance_mm.hi / 5.0).floor() as i64,
    ];
    for i in lo[0]..=hi[0] {
        for k in lo[1]..=hi[1] {
            let x = [i as f64 * 0.1, k as f64 * 5.0];
            let t = tolerance_box(x, [0.1, 5.0]);
            let inside = t.n.lo >= bx.n.lo - 1e-9
                && t.n.hi <= bx.n.hi + 1e-9
                && t.distance_mm.lo >= bx.distance_mm.lo - 1e-9
                && t.distance_mm.hi <= bx.distance_mm.hi + 1e-9;
            let e = problem.evaluate(x, &mut scratch);
            if !inside || e.objective() >= objective - 1e-9 * (1.0 + objective) {
                continue;
            }
            let feasible = |y: [f64; 2]| {
                let e = problem.evaluate(y, &mut scratch);
                e.closes() && violations(&e, &t).is_empty()
            };
            if box_points(&t).collect::<Vec<_>>().into_iter().all(feasible) {
                return Some(x);
            }
        }
    }
    None
}

#[test]
fn plans_are_at_least_as_good_as_a_brute_force_grid() {
    for (h, w, focus) in [
        (177.5, 75.0, Focus::Balanced),
        (160.0, 52.0, Focus::Hip),
        (190.0, 85.0, Focus::Knee),
    ] {
        let req = request(h, w, focus);
        let p = plan(&req).unwrap();
        match grid_best(&req) {
            Some((f, x)) => {
                assert_eq!(p.status, PlanStatus::Solved, "{h} cm");
                // the continuous optimum is no worse than any feasible grid point
                let opt = p.continuous_optimum.expect("a solved plan has one");
                let (at_opt, v) = evaluate(&req, opt.n, opt.distance_mm);
                assert!(v.is_empty(), "{h} cm: {v:?}");
                let got = at_opt.objective();
                assert!(
                    got <= f + 1e-6 * (1.0 + f),
                    "{h} cm: optimum {got} at {opt:?}, grid {f} at {x:?}"
                );
                // and no lattice point with a feasible tolerance box beats the dialled one
                if let Some(better) = dialable_better_than(&req, p.evaluation.objective()) {
                    panic!(
                        "{h} cm: dialled {:?} is beaten by {better:?}",
                        p.evaluation.x
                    );
                }
            }
            None => assert!(
                matches!(p.status, PlanStatus::Infeasible { .. }),
                "{h} cm: {:?}",
                p.status
            ),
        }
    }
}

#[test]
fn the_default_hip_target_is_the_swing_at_the_cap_whatever_n_max() {
    let p = PlanParams {
        n_max: 4.0,
        ..PlanParams::default()
    };
    assert!((p.build().unwrap().target_hip_rom_deg - 14.0).abs() < 1e-12);
}

#[test]
fn a_box_of_one_n_reports_one_net_bound_multiplier() {
    let p = PlanParams {
        n_min: 7.0,
        n_max: 7.0,
        ..PlanParams::default()
    };
    let plan = plan(&p.build().unwrap()).unwrap();
    let bounds: Vec<Limit> = plan
        .binding
        .iter()
        .map(|b| b.limit)
        .filter(|c| matches!(c, Limit::NMin | Limit::NMax))
        .collect();
    assert!(bounds.len() <= 1, "{bounds:?}");
}

#[test]
fn evaluate_reports_the_same_objective_as_the_plan() {
    let req = request(180.0, 78.0, Focus::Balanced);
    let p = plan(&req).unwrap();
    let [n, d] = p.evaluation.x;
    let (e, v) = evaluate(&req, n, d);
    assert!((e.objective() - p.evaluation.objective()).abs() <= 1e-12 * (1.0 + e.objective()));
    assert!(v.is_empty(), "{v:?}");
}

#[test]
fn evaluate_names_the_broken_limits() {
    let req = request(177.5, 75.0, Focus::Balanced);
    let (_, v) = evaluate(&req, 8.0, 950.0);
    let names: Vec<&str> = v.iter().map(|v| v.limit.name()).collect();
    assert!(names.contains(&"n_max"), "{names:?}");
    assert!(names.contains(&"distance_max_mm"), "{names:?}");
    let n_max = v.iter().find(|v| v.limit == Limit::NMax).unwrap().amount;
    assert!((n_max - 1.0).abs() < 1e-12);
}

#[test]
fn an_impossible_limit_is_an_infeasible_outcome_naming_it() {
    let mut p = PlanParams::default();
    p.limit_overrides
        .push((PeakQuantity::SegmentAcc(Segment::Foot), 20.0));
    let req = p.build().unwrap();
    let plan = plan(&req).unwrap();
    match &plan.status {
        PlanStatus::Infeasible {
            limit, sentence, ..
        } => {
            assert_eq!(limit.map(Limit::name), Some("foot_acc_dps2"));
            assert!(
                sentence.contains("the foot's peak angular acceleration"),
                "{sentence}"
            );
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
    assert!(!plan.violations.is_empty());
}

#[test]
fn binding_limits_come_with_multipliers_and_explanations() {
    // the article's subject 6 (190 cm, thigh 550, shank 480 mm) under the article's Fig. 9
    // limits: the foot's acceleration binds
    let mut p = PlanParams {
        limit_set: Some(rehabplan_planner::LimitSetName::Article),
        ..PlanParams::default()
    };
    p.subject.height_cm = 190.0;
    p.subject.weight_kg = 77.0;
    p.subject.thigh_mm = Some(550.0);
    p.subject.shank_mm = Some(480.0);
    let plan = plan(&p.build().unwrap()).unwrap();
    assert_eq!(plan.status, PlanStatus::Solved);
    let names: Vec<&str> = plan.binding.iter().map(|b| b.limit.name()).collect();
    assert!(names.contains(&"foot_acc_dps2"), "{names:?}");
    for b in &plan.binding {
        assert!(b.multiplier > 0.0, "{b:?}");
        assert!(
            b.explanation.contains("binds") || b.explanation.contains("clinical cap"),
            "{b:?}"
        );
    }
    let foot = plan
        .binding
        .iter()
        .find(|b| b.limit.name() == "foot_acc_dps2")
        .unwrap();
    assert!(
        foot.explanation.contains("relaxing it by 1 deg/s2 would"),
        "{}",
        foot.explanation
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn every_plan_respects_the_clinical_cap_and_is_rechecked(
        h in 150.0..200.0f64,
        w in 45.0..110.0f64,
        f in 0..3usize,
    ) {
        let req = request(h, w, [Focus::Hip, Focus::Knee, Focus::Balanced][f]);
        let p = plan(&req).unwrap();
        let [n, d] = p.evaluation.x;
        prop_assert!(n <= CLINICAL_N_CAP_DEG + 1e-12);
        let bx = Bounds::of(&req);
        prop_assert!(n >= bx.n.lo - 1e-12 && d >= bx.distance_mm.lo - 1e-9 && d <= bx.distance_mm.hi + 1e-9);
        if p.status == PlanStatus::Solved {
            // re-simulate independently of the planner's own evaluation
            let (again, v) = evaluate(&req, n, d);
            prop_assert!(v.is_empty(), "{h} cm: {v:?}");
            prop_assert!((again.objective() - p.evaluation.objective()).abs() < 1e-9);
        }
    }
}

/// The "objective X lower" number of an explanation.
fn objective_lower(explanation: &str) -> Option<f64> {
    let after = explanation.split("(objective ").nth(1)?;
    after.split(' ').next()?.parse().ok()
}

#[test]
fn relaxing_a_limit_from_the_plan_finds_what_a_whole_new_plan_finds() {
    use rehabplan_planner::LimitSetName::{Article, Reference};
    // the article's subject 6 (thigh 550, shank 480 mm) under both sets, and two cohort
    // patients whose ankle arc binds: each binding limit's objective decrease and the
    // direction of each predicted error's change, from the plan (the default) and from a
    // whole new plan
    let subject6 = Some((550.0, 480.0));
    let mut checked = 0;
    for (height, weight, legs, set, focus) in [
        (190.0, 77.0, subject6, Article, Focus::Balanced),
        (190.0, 77.0, subject6, Reference, Focus::Balanced),
        (170.94, 83.04, None, Reference, Focus::Knee),
        (165.18, 82.68, None, Reference, Focus::Balanced),
    ] {
        let mut p = PlanParams {
            limit_set: Some(set),
            focus,
            ..PlanParams::default()
        };
        p.subject.height_cm = height;
        p.subject.weight_kg = weight;
        p.subject.thigh_mm = legs.map(|l| l.0);
        p.subject.shank_mm = legs.map(|l| l.1);
        let nearby = plan(&p.clone().build().unwrap()).unwrap();
        p.explain = rehabplan_planner::Explain::Exact;
        let exact = plan(&p.build().unwrap()).unwrap();
        // the same plan: only its explanations are found otherwise
        assert_eq!(
            nearby.evaluation.x.map(f64::to_bits),
            exact.evaluation.x.map(f64::to_bits)
        );
        assert_eq!(nearby.binding.len(), exact.binding.len());
        for (b, x) in nearby.binding.iter().zip(&exact.binding) {
            assert_eq!(b.limit, x.limit);
            // both say what relaxing does, or neither (a limit that cannot be relaxed)
            let (fb, fx) = match (
                objective_lower(&b.explanation),
                objective_lower(&x.explanation),
            ) {
                (Some(fb), Some(fx)) => (fb, fx),
                (None, None) => continue,
                other => panic!("{}: {other:?}", b.limit.name()),
            };
            let direction = |s: &str| {
                ["knee", "hip"].map(|j| {
                    ["lower", "raise", "leave"]
                        .into_iter()
                        .find(|w| s.contains(&format!("{w} the predicted {j} error")))
                })
            };
            assert_eq!(direction(&b.explanation), direction(&x.explanation));
            // both are SQP ends from the plan (the new plan's polished too): within 1 %
            assert!(
                fx > 0.0 && (fb - fx).abs() <= 0.01 * fx,
                "{}: from the plan {fb}, a new plan {fx}",
                b.limit.name()
            );
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} binding limits were compared");
}
