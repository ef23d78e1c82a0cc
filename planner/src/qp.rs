//! Small dense convex QPs solved with clarabel, reusing the solver while the shape holds.
//!
//! minimise ½xᵀPx + qᵀx subject to Ax ≤ b   (clarabel: Ax + s = b, s ≥ 0).
//!
//! P is passed as its upper triangle with every entry stored (zeros included), so that a QP of
//! the same shape can be solved again by updating the data of the existing solver.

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

/// A reusable QP solver for dense data.
#[derive(Default)]
pub struct QpSolver {
    solver: Option<(DefaultSolver<f64>, usize, usize)>,
    /// How many solves reused an existing solver (for tests and reports).
    pub reused: usize,
    /// How many solves clarabel reported as `AlmostSolved` (reduced accuracy: a warning).
    pub reduced_accuracy: usize,
}

fn upper_csc(p: &[Vec<f64>]) -> CscMatrix<f64> {
    let n = p.len();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for (i, row) in p.iter().enumerate().take(j + 1) {
            rowval.push(i);
            nzval.push(row[j]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

fn dense_csc(a: &[Vec<f64>], n: usize) -> CscMatrix<f64> {
    let m = a.len();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for (i, row) in a.iter().enumerate() {
            rowval.push(i);
            nzval.push(row[j]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

impl QpSolver {
    /// Solves the QP with dense symmetric `p` (n×n), `q` (n), `a` (m×n) and `b` (m).
    pub fn solve(
        &mut self,
        p: &[Vec<f64>],
        q: &[f64],
        a: &[Vec<f64>],
        b: &[f64],
    ) -> Result<QpSolution> {
        let (n, m) = (q.len(), b.len());
        debug_assert!(p.len() == n && a.len() == m);
        let pm = upper_csc(p);
        let am = dense_csc(a, n);
        let reuse = matches!(&self.solver, Some((s, sn, sm)) if *sn == n && *sm == m && s.is_data_update_allowed());
        if reuse {
            let (s, _, _) = self.solver.as_mut().expect("checked");
            s.update_data(&pm.nzval, &q.to_vec(), &am.nzval, &b.to_vec())
                .map_err(|e| PlanError::Qp(format!("data update: {e:?}")))?;
            self.reused += 1;
        } else {
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .presolve_enable(false)
                .build()
                .map_err(|e| PlanError::Qp(format!("settings: {e:?}")))?;
            let s = DefaultSolver::new(&pm, q, &am, b, &[NonnegativeConeT(m)], settings)
                .map_err(|e| PlanError::Qp(format!("setup: {e:?}")))?;
            self.solver = Some((s, n, m));
        }
        let (s, _, _) = self.solver.as_mut().expect("set above");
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_constrained_qp_and_reuse() {
        // min (x-2)² + (y+1)² s.t. x ≤ 1, y ≥ 0  → x = 1, y = 0, multipliers 2 and 2
        let p = vec![vec![2.0, 0.0], vec![0.0, 2.0]];
        let a = vec![vec![1.0, 0.0], vec![0.0, -1.0]];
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
}
