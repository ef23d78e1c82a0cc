//! Small dense convex QPs solved with clarabel, reusing the solver while the shape holds.
//!
//! minimise ½xᵀPx + qᵀx subject to Ax ≤ b   (clarabel: Ax + s = b, s ≥ 0).
//!
//! P is passed as its upper triangle. A QP of the same sparsity pattern is solved again by
//! updating the data of the existing solver.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};

use crate::error::{PlanError, Result};

/// A QP's solution: primal x and the multipliers z ≥ 0 of the rows of Ax ≤ b.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// Primal solution.
    pub x: Vec<f64>,
    /// Multipliers of the inequality rows.
    pub z: Vec<f64>,
}

/// A reusable QP solver. The matrices are sparse: a problem of the same shape and pattern as
/// one of the last [`KEPT_SOLVERS`] (the SQP's subproblems alternate between a few) updates
/// that solver's data.
#[derive(Default)]
pub struct QpSolver {
    /// The solvers kept, the most recently used last.
    solvers: Vec<(DefaultSolver<f64>, Pattern)>,
    /// How many solves reused an existing solver (for tests and reports).
    pub reused: usize,
    /// How many solves clarabel reported as `AlmostSolved` (reduced accuracy: a warning).
    pub reduced_accuracy: usize,
}

/// Solvers a [`QpSolver`] keeps for reuse.
const KEPT_SOLVERS: usize = 4;

/// The sparsity pattern of P and A, with A's row count (a row without an entry does not show
/// in the pattern): equal patterns let a solver be reused.
#[derive(PartialEq)]
struct Pattern {
    p: (Vec<usize>, Vec<usize>),
    a: (usize, Vec<usize>, Vec<usize>),
}

impl Pattern {
    fn of(p: &CscMatrix<f64>, a: &CscMatrix<f64>) -> Pattern {
        Pattern {
            p: (p.colptr.clone(), p.rowval.clone()),
            a: (a.m, a.colptr.clone(), a.rowval.clone()),
        }
    }
}

impl QpSolver {
    /// Solves the QP with `p` (n×n, its upper triangle), `q` (n), `a` (m×n) and `b` (m).
    pub fn solve(
        &mut self,
        p: &CscMatrix<f64>,
        q: &[f64],
        a: &CscMatrix<f64>,
        b: &[f64],
    ) -> Result<QpSolution> {
        let m = b.len();
        debug_assert!(p.n == q.len() && a.n == q.len() && a.m == m);
        let pattern = Pattern::of(p, a);
        let found = self
            .solvers
            .iter()
            .position(|(s, old)| *old == pattern && s.is_data_update_allowed());
        if let Some(i) = found {
            let entry = self.solvers.remove(i);
            self.solvers.push(entry);
            let (s, _) = self.solvers.last_mut().expect("pushed");
            s.update_data(&p.nzval, &q.to_vec(), &a.nzval, &b.to_vec())
                .map_err(|e| PlanError::Qp(format!("data update: {e:?}")))?;
            self.reused += 1;
        } else {
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .presolve_enable(false)
                .build()
                .map_err(|e| PlanError::Qp(format!("settings: {e:?}")))?;
            let s = DefaultSolver::new(p, q, a, b, &[NonnegativeConeT(m)], settings)
                .map_err(|e| PlanError::Qp(format!("setup: {e:?}")))?;
            if self.solvers.len() == KEPT_SOLVERS {
                self.solvers.remove(0);
            }
            self.solvers.push((s, pattern));
        }
        let (s, _) = self.solvers.last_mut().expect("set above");
        s.solve();
        let sol = &s.solution;
        if sol.status == SolverStatus::AlmostSolved {
            self.reduced_accuracy += 1;
        }
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(QpSolution {
                x: sol.x.clone(),
                z: sol.z.clone(),
            }),
            other => Err(PlanError::Qp(format!("clarabel status {other:?}"))),
        }
    }
}

/// A CSC matrix from its columns, each a list of (row, value).
pub fn csc_from_columns(rows: usize, columns: &[Vec<(usize, f64)>]) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for col in columns {
        for &(i, v) in col {
            debug_assert!(i < rows);
            rowval.push(i);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, columns.len(), colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_constrained_qp_and_reuse() {
        // min (x-2)² + (y+1)² s.t. x ≤ 1, y ≥ 0  → x = 1, y = 0, multipliers 2 and 2
        let p = csc_from_columns(2, &[vec![(0, 2.0)], vec![(1, 2.0)]]);
        let a = csc_from_columns(2, &[vec![(0, 1.0)], vec![(1, -1.0)]]);
        let mut qp = QpSolver::default();
        let s = qp.solve(&p, &[-4.0, 2.0], &a, &[1.0, 0.0]).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-7 && s.x[1].abs() < 1e-7,
            "{:?}",
            s.x
        );
        assert!(
            (s.z[0] - 2.0).abs() < 1e-6 && (s.z[1] - 2.0).abs() < 1e-6,
            "{:?}",
            s.z
        );
        let s = qp.solve(&p, &[-4.0, 2.0], &a, &[3.0, 0.0]).unwrap();
        assert!((s.x[0] - 2.0).abs() < 1e-7, "{:?}", s.x);
        assert_eq!(qp.reused, 1);
    }

    #[test]
    fn kept_solvers_answer_each_pattern_as_a_fresh_solver_does() {
        // three shapes in turn: the box QP above, the same with a third row y ≤ 5, and with a
        // third row that has no entry (0 ≤ 1: only the row count tells it apart), each
        // solved again with other data once all three are kept
        let p = csc_from_columns(2, &[vec![(0, 2.0)], vec![(1, 2.0)]]);
        let two = csc_from_columns(2, &[vec![(0, 1.0)], vec![(1, -1.0)]]);
        let three = csc_from_columns(3, &[vec![(0, 1.0)], vec![(1, -1.0), (2, 1.0)]]);
        let empty_row = csc_from_columns(3, &[vec![(0, 1.0)], vec![(1, -1.0)]]);
        let problems: [(&CscMatrix<f64>, Vec<f64>); 3] = [
            (&two, vec![1.0, 0.0]),
            (&three, vec![1.0, 0.0, 5.0]),
            (&empty_row, vec![1.0, 0.0, 1.0]),
        ];
        let mut kept = QpSolver::default();
        for shift in [0.0, 2.0] {
            for (a, b) in &problems {
                let b: Vec<f64> = b.iter().map(|v| v + shift).collect();
                let got = kept.solve(&p, &[-4.0, 2.0], a, &b).unwrap();
                let fresh = QpSolver::default().solve(&p, &[-4.0, 2.0], a, &b).unwrap();
                assert_eq!(got.z.len(), b.len());
                for (x, y) in got
                    .x
                    .iter()
                    .chain(&got.z)
                    .zip(fresh.x.iter().chain(&fresh.z))
                {
                    assert!((x - y).abs() < 1e-7, "{:?} vs {:?}", got, fresh);
                }
            }
        }
        // the second round reused each of the three
        assert_eq!(kept.reused, 3);
    }
}
