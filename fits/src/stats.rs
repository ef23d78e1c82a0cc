//! Mergeable sufficient statistics of the cohort: count, means and centred co-moments.
//!
//! Each used row contributes the vector z = (height_cm, weight_kg, bmi, n, distance_mm,
//! hip_err_pct, knee_err_pct). The statistics are the count N, the mean z̄ and the co-moment
//! matrix C = Σ (z − z̄)(z − z̄)ᵀ. They are equivalent to (XᵀX, Xᵀy, yᵀy, N) of DESIGN.md §5 for
//! any choice of features with an intercept, but centring keeps them accurate when a column's
//! mean is large against its spread (distance_mm ≈ 580 ± 60). Two sets merge exactly (up to
//! rounding) by the pairwise rule of Chan, Golub & LeVeque (1979):
//! N = Nₐ + N_b, δ = z̄_b − z̄ₐ, z̄ = z̄ₐ + δ N_b / N, C = Cₐ + C_b + δ δᵀ Nₐ N_b / N.

// Index loops over the fixed-size vectors read like the formulas above.
#![allow(clippy::needless_range_loop)]

use crate::features::{Feature, Joint};

/// Length of the per-row vector z.
pub const DIM: usize = 7;

/// Index in z of a feature.
pub fn feature_column(f: Feature) -> usize {
    f.index()
}

/// Index in z of a joint's error.
pub fn error_column(j: Joint) -> usize {
    5 + j.index()
}

/// Count, mean and centred co-moments of the rows seen.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    /// Number of rows N.
    pub count: u64,
    /// Mean of z.
    pub mean: [f64; DIM],
    /// Co-moment matrix Σ (z − z̄)(z − z̄)ᵀ (symmetric, stored in full).
    pub comoment: [[f64; DIM]; DIM],
    /// Smallest value of each column (+∞ with no rows).
    pub min: [f64; DIM],
    /// Largest value of each column (−∞ with no rows).
    pub max: [f64; DIM],
}

impl Default for Moments {
    fn default() -> Self {
        Moments {
            count: 0,
            mean: [0.0; DIM],
            comoment: [[0.0; DIM]; DIM],
            min: [f64::INFINITY; DIM],
            max: [f64::NEG_INFINITY; DIM],
        }
    }
}

impl Moments {
    /// The statistics of a block of rows, computed in two passes (mean, then centred sums).
    pub fn from_rows(rows: &[[f64; DIM]]) -> Moments {
        let mut m = Moments::default();
        if rows.is_empty() {
            return m;
        }
        let n = rows.len() as f64;
        for r in rows {
            for k in 0..DIM {
                m.mean[k] += r[k];
                m.min[k] = m.min[k].min(r[k]);
                m.max[k] = m.max[k].max(r[k]);
            }
        }
        for s in &mut m.mean {
            *s /= n;
        }
        // A third pass removes the rounding error of the mean (corrected two-pass algorithm).
        let mut corr = [0.0; DIM];
        for r in rows {
            for k in 0..DIM {
                corr[k] += r[k] - m.mean[k];
            }
        }
        for k in 0..DIM {
            m.mean[k] += corr[k] / n;
        }
        for r in rows {
            let mut d = [0.0; DIM];
            for k in 0..DIM {
                d[k] = r[k] - m.mean[k];
            }
            for a in 0..DIM {
                for b in a..DIM {
                    m.comoment[a][b] += d[a] * d[b];
                }
            }
        }
        for a in 0..DIM {
            for b in 0..a {
                m.comoment[a][b] = m.comoment[b][a];
            }
        }
        m.count = rows.len() as u64;
        m
    }

    /// Adds the rows summarised by `other` (pairwise merge).
    pub fn merge(&mut self, other: &Moments) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = other.clone();
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let mut delta = [0.0; DIM];
        for k in 0..DIM {
            delta[k] = other.mean[k] - self.mean[k];
            self.mean[k] += delta[k] * nb / n;
        }
        let w = na * nb / n;
        for a in 0..DIM {
            for b in 0..DIM {
                self.comoment[a][b] += other.comoment[a][b] + delta[a] * delta[b] * w;
            }
        }
        for k in 0..DIM {
            self.min[k] = self.min[k].min(other.min[k]);
            self.max[k] = self.max[k].max(other.max[k]);
        }
        self.count += other.count;
    }

    /// The sample variance Σ (z_k − z̄_k)² / N of column `k` (population form).
    pub fn variance(&self, k: usize) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.comoment[k][k] / self.count as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn row(i: usize) -> [f64; DIM] {
        let x = i as f64;
        [
            150.0 + (x * 7.3) % 45.0,
            50.0 + (x * 3.1) % 40.0,
            20.0 + (x * 0.37) % 5.0,
            10.0,
            580.0 + (x * 11.0) % 60.0,
            5.0 + (x * 0.9) % 3.0,
            4.0 + (x * 1.3) % 2.0,
        ]
    }

    #[test]
    fn moments_of_a_known_block() {
        let rows = [[1.0; DIM], [3.0; DIM]];
        let m = Moments::from_rows(&rows);
        assert_eq!(m.count, 2);
        assert!((m.mean[0] - 2.0).abs() < 1e-15);
        assert!((m.comoment[0][6] - 2.0).abs() < 1e-15);
        assert!((m.variance(3) - 1.0).abs() < 1e-15);
        assert!(m.min.iter().all(|&v| v.to_bits() == 1.0f64.to_bits()));
        assert!(m.max.iter().all(|&v| v.to_bits() == 3.0f64.to_bits()));
        assert_eq!(Moments::from_rows(&[]).count, 0);
    }

    proptest! {
        #[test]
        fn merging_shards_equals_the_whole(n in 2usize..300, cuts in proptest::collection::vec(0usize..300, 0..5)) {
            let rows: Vec<_> = (0..n).map(row).collect();
            let whole = Moments::from_rows(&rows);
            let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c % n).collect();
            cuts.push(0);
            cuts.push(n);
            cuts.sort_unstable();
            let mut merged = Moments::default();
            for w in cuts.windows(2) {
                merged.merge(&Moments::from_rows(&rows[w[0]..w[1]]));
            }
            prop_assert_eq!(merged.count, whole.count);
            // min and max merge exactly
            prop_assert_eq!(merged.min.map(f64::to_bits), whole.min.map(f64::to_bits));
            prop_assert_eq!(merged.max.map(f64::to_bits), whole.max.map(f64::to_bits));
            for a in 0..DIM {
                prop_assert!((merged.mean[a] - whole.mean[a]).abs() <= 1e-12 * whole.mean[a].abs());
                for b in 0..DIM {
                    let scale = (whole.comoment[a][a] * whole.comoment[b][b]).sqrt().max(1e-300);
                    prop_assert!((merged.comoment[a][b] - whole.comoment[a][b]).abs() <= 1e-10 * scale + 1e-9);
                }
            }
        }
    }
}
