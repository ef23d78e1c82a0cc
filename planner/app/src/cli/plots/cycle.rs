//! `simulate --svg`: joint angles, rates and accelerations over the cycle, and the linkage drawn
//! at 8 poses.

use plotters::prelude::*;
use rehabplan_model::cycle::Sample;
use rehabplan_model::kinematics::{Linkage, ANKLE, HIP, KNEE};

use super::{legend, line_key, line_panel, plot_error, render_svg, Area, Line, FONT, SERIES};

/// Poses of the linkage drawn, evenly spaced over the cycle.
pub const POSES: usize = 8;

/// One line of points per joint.
type Series = Vec<Vec<(f64, f64)>>;

const JOINTS: [(usize, &str); 3] = [(HIP, "hip"), (KNEE, "knee"), (ANKLE, "ankle")];

/// The figure of one simulated cycle (SVG).
pub fn draw_cycle(link: &Linkage, samples: &[Sample], title: &str) -> anyhow::Result<String> {
    render_svg((1200, 900), |root| {
        let root = root.titled(title, (FONT, 20)).map_err(plot_error)?;
        let panels = root.split_evenly((2, 2));
        let series = |f: &dyn Fn(&Sample, usize) -> f64| -> Series {
            JOINTS
                .iter()
                .map(|&(j, _)| samples.iter().map(|s| (s.t_s, f(s, j))).collect())
                .collect()
        };
        let quantities: [(&str, &str, Series); 3] = [
            (
                "Joint angles",
                "angle [deg]",
                series(&|s, j| s.joints.angle[j].to_degrees()),
            ),
            (
                "Joint angular velocities",
                "velocity [deg/s]",
                series(&|s, j| s.joints.rate[j].to_degrees()),
            ),
            (
                "Joint angular accelerations",
                "acceleration [deg/s²]",
                series(&|s, j| s.joints.acc[j].to_degrees()),
            ),
        ];
        for (area, (title, y_desc, data)) in panels.iter().zip(&quantities) {
            let lines: Vec<Line> = JOINTS
                .iter()
                .zip(data)
                .zip(SERIES)
                .map(|((&(_, name), points), colour)| Line {
                    name: name.to_string(),
                    colour,
                    points,
                })
                .collect();
            line_panel(area, title, ("t [s]", y_desc), &lines)?;
        }
        poses(&panels[3], link, samples)
    })
}

/// The linkage (hip, knee, ankle, pedal, crank axis) at [`POSES`] instants, to scale, in mm.
fn poses(area: &Area, link: &Linkage, samples: &[Sample]) -> anyhow::Result<()> {
    let axis = (link.crank_axis.x * 1000.0, link.crank_axis.y * 1000.0);
    let crank_mm = link.lengths[3] * 1000.0;
    // the cycle's last point repeats its first: spread the poses over the others
    let period_points = samples.len().saturating_sub(1).max(1);
    let picked: Vec<&Sample> = (0..POSES)
        .map(|k| &samples[k * period_points / POSES])
        .collect();
    let chains: Vec<[(f64, f64); 5]> = picked
        .iter()
        .map(|s| {
            let p = &s.pose;
            let mm = |x: f64, y: f64| (x * 1000.0, y * 1000.0);
            [
                (0.0, 0.0),
                mm(p.knee.x, p.knee.y),
                mm(p.ankle.x, p.ankle.y),
                mm(p.pedal.x, p.pedal.y),
                axis,
            ]
        })
        .collect();
    // equal scales on both axes: the panel's pixel aspect decides the wider range
    let xs = chains
        .iter()
        .flatten()
        .map(|p| p.0)
        .chain([axis.0 - crank_mm, axis.0 + crank_mm]);
    let ys = chains
        .iter()
        .flatten()
        .map(|p| p.1)
        .chain([axis.1 - crank_mm, axis.1 + crank_mm]);
    let ((x0, x1), (y0, y1)) = super::bounds(xs, ys);
    let (w, h) = area.dim_in_pixel();
    let per_px = ((x1 - x0) / f64::from(w.saturating_sub(80).max(1)))
        .max((y1 - y0) / f64::from(h.saturating_sub(80).max(1)));
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hw, hh) = (
        per_px * f64::from(w.saturating_sub(80)) / 2.0,
        per_px * f64::from(h.saturating_sub(80)) / 2.0,
    );
    let mut chart = ChartBuilder::on(area)
        .caption("Linkage at 8 poses of the cycle", (FONT, 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(cx - hw..cx + hw, cy - hh..cy + hh)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc("x from the hip [mm]")
        .y_desc("y [mm]")
        .light_line_style(WHITE)
        .draw()
        .map_err(plot_error)?;
    let circle: Vec<(f64, f64)> = (0..=72)
        .map(|k| {
            let a = f64::from(k) * std::f64::consts::TAU / 72.0;
            (axis.0 + crank_mm * a.cos(), axis.1 + crank_mm * a.sin())
        })
        .collect();
    let grey = BLACK.mix(0.35);
    chart
        .draw_series(LineSeries::new(circle, grey.stroke_width(1)))
        .map_err(plot_error)?
        .label("pedal circle")
        .legend(line_key(grey.stroke_width(1)));
    for (k, (s, chain)) in picked.iter().zip(&chains).enumerate() {
        let colour = super::blend(SERIES[0], SERIES[1], k as f64 / (POSES - 1) as f64);
        chart
            .draw_series(
                LineSeries::new(chain.iter().copied(), colour.stroke_width(2)).point_size(3),
            )
            .map_err(plot_error)?
            .label(format!("t = {:.2} s", s.t_s))
            .legend(line_key(colour.stroke_width(2)));
    }
    legend(&mut chart)
}
