//! `plan --svg`: the (n, d) plane of one request — the feasible region shaded by the objective,
//! objective contours, the binding limits' boundaries and the plan.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use rehabplan_planner::plane::PlaneGrid;
use rehabplan_planner::{Limit, Plan};

use super::contour::level_segments;
use super::{blend, box_key, legend, line_key, plot_error, render_svg, FONT, SERIES};

/// Number of objective contour levels drawn.
const CONTOURS: usize = 6;

/// The figure of the planning plane (SVG).
pub fn draw_plane(grid: &PlaneGrid, plan: &Plan, title: &str) -> anyhow::Result<String> {
    let objective = grid.map(|e| e.objective());
    let (ds, ns) = (&grid.ds, &grid.ns);
    // shade on a log scale over the feasible points (the region the plan chooses from)
    let feasible_f: Vec<f64> = objective
        .iter()
        .flatten()
        .zip(grid.feasible.iter().flatten())
        .filter(|(f, ok)| **ok && f.is_finite())
        .map(|(f, _)| f.max(1e-12).ln())
        .collect();
    let (lo, hi) = feasible_f
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let shade = move |f: f64| {
        let s = if hi > lo {
            (f.max(1e-12).ln() - lo) / (hi - lo)
        } else {
            0.0
        };
        // low objective = saturated blue, high = pale
        blend(RGBColor(66, 133, 244), RGBColor(232, 240, 250), s)
    };

    render_svg((1000, 700), |root| {
        let (d0, d1) = (half(ds, 0).0, half(ds, ds.len() - 1).1);
        let (n0, n1) = (half(ns, 0).0, half(ns, ns.len() - 1).1);
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(d0..d1, n0..n1)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("man-machine distance d [mm]")
            .y_desc("hip swing amplitude n [deg]")
            .disable_mesh()
            .draw()
            .map_err(plot_error)?;

        draw_cells(&mut chart, grid, &objective, &shade)?;
        draw_contours(&mut chart, grid, &objective)?;
        draw_limits(&mut chart, grid, plan)?;
        draw_plan(&mut chart, plan)?;
        legend(&mut chart)
    })
}

/// The plane's chart: x the distance [mm], y n [deg].
type Plane<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The grid point's cell half a step either side of `v[k]`.
fn half(v: &[f64], k: usize) -> (f64, f64) {
    let step = if v.len() > 1 {
        (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64
    } else {
        1.0
    };
    (v[k] - step / 2.0, v[k] + step / 2.0)
}

/// Feasible cells shaded by the objective, infeasible ones grey.
fn draw_cells(
    chart: &mut Plane<'_, '_>,
    grid: &PlaneGrid,
    objective: &[Vec<f64>],
    shade: &dyn Fn(f64) -> RGBColor,
) -> anyhow::Result<()> {
    let (ds, ns) = (&grid.ds, &grid.ns);
    let infeasible = RGBColor(205, 205, 205);
    let cells = |want: bool| {
        let objective = &objective;
        (0..ns.len()).flat_map(move |i| {
            (0..ds.len())
                .filter(move |&j| grid.feasible[i][j] == want)
                .map(move |j| {
                    let (x0, x1) = half(ds, j);
                    let (y0, y1) = half(ns, i);
                    let colour = if want {
                        shade(objective[i][j])
                    } else {
                        infeasible
                    };
                    Rectangle::new([(x0, y0), (x1, y1)], colour.filled())
                })
        })
    };
    chart
        .draw_series(cells(true))
        .map_err(plot_error)?
        .label("feasible (darker: lower objective)")
        .legend(box_key(shade(f64::MIN_POSITIVE).filled()));
    chart
        .draw_series(cells(false))
        .map_err(plot_error)?
        .label("infeasible (a limit broken or the loop open)")
        .legend(box_key(infeasible.filled()));

    Ok(())
}

/// Objective contours at quantiles of the feasible values (all values if none is).
fn draw_contours(
    chart: &mut Plane<'_, '_>,
    grid: &PlaneGrid,
    objective: &[Vec<f64>],
) -> anyhow::Result<()> {
    let (ds, ns) = (&grid.ds, &grid.ns);
    let mut levels: Vec<f64> = objective
        .iter()
        .flatten()
        .zip(grid.feasible.iter().flatten())
        .filter(|(f, ok)| **ok && f.is_finite())
        .map(|(f, _)| *f)
        .collect();
    if levels.is_empty() {
        levels = objective
            .iter()
            .flatten()
            .copied()
            .filter(|f| f.is_finite())
            .collect();
    }
    levels.sort_by(f64::total_cmp);
    let ink = BLACK.mix(0.55);
    let objective_t = transpose(objective);
    let mut labelled = false;
    for k in 1..=CONTOURS {
        let Some(&level) = levels.get(k * levels.len() / (CONTOURS + 1)) else {
            continue;
        };
        let segs = level_segments(ds, ns, &objective_t, level);
        let series = chart
            .draw_series(
                segs.into_iter()
                    .map(|s| PathElement::new(s.to_vec(), ink.stroke_width(1))),
            )
            .map_err(plot_error)?;
        if !labelled {
            series
                .label("objective contours")
                .legend(line_key(ink.stroke_width(1)));
            labelled = true;
        }
    }

    Ok(())
}

/// Every limit's boundary that crosses the box (the binding ones thick), and binding bounds.
fn draw_limits(chart: &mut Plane<'_, '_>, grid: &PlaneGrid, plan: &Plan) -> anyhow::Result<()> {
    let (ds, ns) = (&grid.ds, &grid.ns);
    let mut colours = LIMIT_COLOURS.iter().cycle();
    for name in plan.evaluation.constraints.iter().map(|c| c.limit) {
        let binding = plan.binding.iter().any(|b| b.limit == name);
        let segs = level_segments(ds, ns, &transpose(&grid.margin(name)), 0.0);
        if segs.is_empty() {
            continue;
        }
        let (colour, width) = (
            *colours.next().unwrap_or(&SERIES[1]),
            if binding { 4 } else { 2 },
        );
        chart
            .draw_series(
                segs.into_iter()
                    .map(|s| PathElement::new(s.to_vec(), colour.stroke_width(width))),
            )
            .map_err(plot_error)?
            .label(format!(
                "{}: {name}",
                if binding { "binding limit" } else { "limit" }
            ))
            .legend(line_key(colour.stroke_width(width)));
    }
    for b in &plan.binding {
        let segs = bound_line(b.limit, plan);
        if segs.is_empty() {
            continue;
        }
        let colour = SERIES[1];
        chart
            .draw_series(
                segs.into_iter()
                    .map(|s| PathElement::new(s.to_vec(), colour.stroke_width(4))),
            )
            .map_err(plot_error)?
            .label(format!("binding limit: {}", b.limit))
            .legend(line_key(colour.stroke_width(4)));
    }

    Ok(())
}

/// The plan's cross; a plan with no setting gets none (its last iterate is no setting, and
/// a cross with numbers would look like one).
fn draw_plan(chart: &mut Plane<'_, '_>, plan: &Plan) -> anyhow::Result<()> {
    if !matches!(plan.status, rehabplan_planner::PlanStatus::Solved) {
        return Ok(());
    }
    let [n, d] = plan.evaluation.x;
    let mark = SERIES[0];
    chart
        .draw_series([
            Cross::new((d, n), 8, BLACK.stroke_width(3)),
            Cross::new((d, n), 7, mark.stroke_width(2)),
        ])
        .map_err(plot_error)?
        .label(format!(
            "plan ({}): n = {n:.2} deg, d = {d:.1} mm",
            plan.status.as_str()
        ))
        .legend(move |(x, y)| Cross::new((x + 9, y), 5, mark.stroke_width(2)));
    Ok(())
}

/// Colours of the limits' boundaries.
const LIMIT_COLOURS: [RGBColor; 6] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// `m[i][j]` as `[j][i]`: the grid is indexed [n][d] and the figure's x is d.
fn transpose(m: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let cols = m.first().map_or(0, Vec::len);
    (0..cols)
        .map(|j| m.iter().map(|row| row[j]).collect())
        .collect()
}

/// A bound of the box that binds (n_max, distance_min_mm…) as a line through the plan.
fn bound_line(limit: Limit, plan: &Plan) -> Vec<[(f64, f64); 2]> {
    let (n, d) = (plan.bounds.n, plan.bounds.distance_mm);
    match limit {
        Limit::NMax => vec![[(d.lo, n.hi), (d.hi, n.hi)]],
        Limit::NMin => vec![[(d.lo, n.lo), (d.hi, n.lo)]],
        Limit::DistanceMax => vec![[(d.hi, n.lo), (d.hi, n.hi)]],
        Limit::DistanceMin => vec![[(d.lo, n.lo), (d.lo, n.hi)]],
        _ => Vec::new(),
    }
}
