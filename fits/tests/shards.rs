//! Fitting shards of a file apart and merging their statistics equals fitting the whole file.

use proptest::prelude::*;
use rehabplan_fits::job::{cohort_moments, fit_models, Quiet};
use rehabplan_fits::stats::Moments;
use rehabplan_fits::{fit_reader, FitOptions, FitsError, PriorKind};

const HEADER: &str = "subject,height_cm,weight_kg,n,distance_mm,hip_sim_min,hip_sim_max,hip_exp_min,hip_exp_max,knee_sim_min,knee_sim_max,knee_exp_min,knee_exp_max,hip_err_pct";

fn row_strategy() -> impl Strategy<Value = String> {
    (
        150.0..200.0f64,
        45.0..110.0f64,
        prop::sample::select(vec![5.0, 6.0, 7.0, 10.0]),
        480.0..680.0f64,
        -0.04..0.04f64,
        -0.04..0.04f64,
        60.0..72.0f64,
        104.0..111.0f64,
        -0.08..0.0f64,
    )
        .prop_map(|(h, w, n, d, e1, e2, k0, k1, e3)| {
            let (s0, s1) = (90.0 - n, 90.0 + n);
            format!(
                "{h:.3},{w:.3},{n},{d:.2},{s0},{s1},{:.4},{:.4},{k0:.3},{k1:.3},{:.4},{:.4},5.0",
                s0 * (1.0 + e1),
                s1 * (1.0 + e2),
                k0 * 1.05,
                k1 * (1.0 + e3)
            )
        })
}

fn csv(rows: &[String]) -> String {
    let mut s = String::from(HEADER);
    s.push('\n');
    for (i, r) in rows.iter().enumerate() {
        s.push_str(&format!("{},{r}\n", i + 1));
    }
    s
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-6)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 48,
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::Direct("tests/shards.proptest-regressions"),
        )),
        ..ProptestConfig::default()
    })]
    #[test]
    fn shards_merge_to_the_whole(
        rows in prop::collection::vec(row_strategy(), 8..120),
        cuts in prop::collection::vec(0usize..120, 0..4),
        prior in prop::sample::select(vec![PriorKind::Paper, PriorKind::None]),
    ) {
        let opts = FitOptions { prior, ..FitOptions::default() };
        let whole = match fit_reader(csv(&rows).as_bytes(), "whole.csv", &opts, &mut Quiet) {
            Ok(w) => w,
            // A draw where every row has the same n cannot be fitted by OLS at all.
            Err(FitsError::NotIdentifiable { .. }) => return Ok(()),
            Err(e) => panic!("{e}"),
        };
        let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c % rows.len()).collect();
        cuts.extend([0, rows.len()]);
        cuts.sort_unstable();
        cuts.dedup();
        let mut merged = Moments::default();
        for w in cuts.windows(2) {
            // a shard too small to fit on its own still has valid statistics
            let m = cohort_moments(csv(&rows[w[0]..w[1]]).as_bytes(), "shard.csv", &opts, &mut Quiet).unwrap();
            merged.merge(&m);
        }
        prop_assert_eq!(merged.count, whole.rows);
        let from_shards = fit_models(&merged, &opts, None).unwrap();
        for (a, b) in whole.posteriors.iter().zip(&from_shards) {
            for (x, y) in a.coefficients.iter().zip(&b.coefficients) {
                prop_assert!(close(*x, *y), "{} vs {}", x, y);
            }
            for (ra, rb) in a.covariance.iter().zip(&b.covariance) {
                for (x, y) in ra.iter().zip(rb) {
                    prop_assert!((x - y).abs() <= 1e-8 * x.abs().max(1e-6), "{} vs {}", x, y);
                }
            }
            prop_assert!(close(a.sigma_pct, b.sigma_pct));
        }
    }
}
