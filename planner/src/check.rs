//! Which limits a setting breaks, checked on its own simulation (never on a linearisation).

use crate::bounds::Bounds;
use crate::limit::Limit;
use crate::problem::{Constraint, Evaluation};

/// Largest violation of a scaled constraint that still counts as met at the plan.
pub const FEASIBILITY_TOL: f64 = 1e-6;

/// Largest excess over a bound of the box (in its unit) that still counts as within it.
pub const BOUND_TOL: f64 = 1e-9;

/// A limit broken at a setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// The limit.
    pub limit: Limit,
    /// How far past it, in its unit; infinite when it could not be evaluated (the loop does
    /// not close).
    pub amount: f64,
}

/// Every limit broken at an evaluation, the bounds of `bounds` included.
pub fn violations(e: &Evaluation, bounds: &Bounds) -> Vec<Violation> {
    let mut out: Vec<Violation> = e
        .constraints
        .iter()
        .filter(|c| breaks(c))
        .map(|c| Violation {
            limit: c.limit,
            amount: if c.value.is_finite() {
                c.g()
            } else {
                f64::INFINITY
            },
        })
        .collect();
    out.extend(
        bounds
            .excesses(e.x)
            .into_iter()
            .filter(|(_, v)| past_bound(*v))
            .map(|(limit, amount)| Violation { limit, amount }),
    );
    if !e.closes() && !out.iter().any(|v| v.limit == Limit::ClosureMargin) {
        out.push(Violation {
            limit: Limit::ClosureMargin,
            amount: f64::INFINITY,
        });
    }
    out
}

/// Whether the loop closes and every limit and bound holds at `e`: [`violations`] is empty
/// (without building it; the solver and the dial ask for every point they look at).
pub fn is_feasible(e: &Evaluation, bounds: &Bounds) -> bool {
    holds(e, bounds, |_| true)
}

/// [`is_feasible`] for an evaluation of part of the constraints (the others NaN): whether the
/// loop closes and every bound and every limit with a value hold. False where `is_feasible`
/// would be false for any values of the others.
pub fn holds_where_known(e: &Evaluation, bounds: &Bounds) -> bool {
    holds(e, bounds, |c| c.value.is_finite())
}

/// Whether the loop closes and every bound and every limit `checked` picks hold at `e`.
fn holds(e: &Evaluation, bounds: &Bounds, checked: impl Fn(&Constraint) -> bool) -> bool {
    e.closes()
        && !e.constraints.iter().any(|c| checked(c) && breaks(c))
        && !bounds.excesses(e.x).iter().any(|(_, v)| past_bound(*v))
}

/// Whether a constraint is broken at the plan: past its tolerance, or not evaluated.
fn breaks(c: &Constraint) -> bool {
    !c.value.is_finite() || c.g() > FEASIBILITY_TOL * c.scale()
}

/// Whether an excess over a bound of the box is past its tolerance.
fn past_bound(excess: f64) -> bool {
    excess > BOUND_TOL
}
