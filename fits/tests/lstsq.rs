//! `--prior none` is ordinary least squares: it equals NumPy's `lstsq` on a synthetic cohort.
//!
//! Fixture and reference numbers (NumPy 2.4.6, pandas 3.1.2), from the repository root:
//!
//! ```text
//! python3 make_cohort.py 300 fits/tests/data/synthetic_300.csv   # the team's synthetic-cohort generator
//! python3 - fits/tests/data/synthetic_300.csv <<'PY'
//! import sys, numpy as np, pandas as pd
//! df = pd.read_csv(sys.argv[1], float_precision="round_trip")
//! hip = 50 * ((df.hip_exp_min - df.hip_sim_min).abs() / df.hip_sim_min + (df.hip_exp_max - df.hip_sim_max).abs() / df.hip_sim_max)
//! knee = 100 * (df.knee_exp_max - df.knee_sim_max).abs() / df.knee_sim_max
//! X = np.c_[np.ones(len(df)), df.height_cm, df.weight_kg, df.n, df.distance_mm]
//! for y in (hip, knee):
//!     print([float(v) for v in np.linalg.lstsq(X, y.to_numpy(), rcond=None)[0]])
//! PY
//! ```

use rehabplan_fits::job::Quiet;
use rehabplan_fits::{fit_reader, Feature, FitOptions, PriorKind};

const SYNTHETIC: &str = include_str!("data/synthetic_300.csv");

/// [intercept, height_cm, weight_kg, n, distance_mm] for hip, then knee.
const NUMPY_LSTSQ: [[f64; 5]; 2] = [
    [
        19.004353746018257,
        -0.07590615784916566,
        0.03265738563616451,
        0.38533668921530073,
        0.00042878374046228216,
    ],
    [
        -7.242079641783439,
        0.06015238638960144,
        0.015054158565214219,
        0.25299770865746407,
        -0.0001569464595963402,
    ],
];

#[test]
fn prior_none_equals_numpy_lstsq() {
    let opts = FitOptions {
        prior: PriorKind::None,
        features: vec![
            Feature::HeightCm,
            Feature::WeightKg,
            Feature::N,
            Feature::DistanceMm,
        ],
        ..FitOptions::default()
    };
    let fit = fit_reader(SYNTHETIC.as_bytes(), "synthetic_300.csv", &opts, &mut Quiet).unwrap();
    assert_eq!(fit.rows, 300);
    for (post, want) in fit.posteriors.iter().zip(NUMPY_LSTSQ) {
        for (i, (got, want)) in post.coefficients.iter().zip(want).enumerate() {
            let rel = (got - want).abs() / want.abs();
            assert!(
                rel < 1e-8,
                "{} coefficient {i}: {got} vs numpy {want} (relative {rel:e})",
                post.joint.as_str()
            );
        }
    }
}
