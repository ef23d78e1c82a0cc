//! `fit --svg`: each joint's error against height, weight and BMI, with the least-squares line
//! and its 95 % confidence band (the article's Figs 14–15, panels c–e).

use plotters::prelude::*;
use rehabplan_fits::stats::feature_column;
use rehabplan_fits::CohortFit;

use super::{bounds, box_key, legend_at, line_key, plot_error, render_svg, FONT, SERIES};

const JOINTS: [&str; 2] = ["hip", "knee"];
/// Each regressor's name and unit.
const FEATURES: [(&str, &str); 3] = [("height", "cm"), ("weight", "kg"), ("BMI", "kg/m²")];

/// Points of the band and the line.
const LINE_POINTS: usize = 60;

/// Writes the figure of a cohort fit to `path`.
pub fn draw_fit(fit: &CohortFit, title: &str) -> anyhow::Result<String> {
    render_svg((1200, 760), |root| {
        let root = root.titled(title, (FONT, 20)).map_err(plot_error)?;
        let panels = root.split_evenly((2, 3));
        for (j, joint) in JOINTS.iter().enumerate() {
            for (k, &(feature, unit)) in FEATURES.iter().enumerate() {
                let points: Vec<(f64, f64)> = fit
                    .subjects
                    .iter()
                    .map(|s| (s.features[k], s.err_pct[j]))
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect();
                let u = &fit.univariate[j][k];
                // the whole cohort's range, not only the subjects listed
                let col = feature_column(u.feature);
                let whole = [fit.moments.min[col], fit.moments.max[col]];
                let (x, _) = bounds(points.iter().map(|p| p.0).chain(whole), std::iter::empty());
                let xs: Vec<f64> = (0..LINE_POINTS)
                    .map(|i| x.0 + (x.1 - x.0) * i as f64 / (LINE_POINTS - 1) as f64)
                    .collect();
                let line: Vec<(f64, f64)> = xs
                    .iter()
                    .filter_map(|&x| u.predict(x).map(|y| (x, y)))
                    .collect();
                let band: Vec<(f64, (f64, f64))> = xs
                    .iter()
                    .filter_map(|&x| u.mean_band95(&fit.moments, x).map(|b| (x, b)))
                    .collect();
                let ys = points
                    .iter()
                    .map(|p| p.1)
                    .chain(band.iter().flat_map(|b| [b.1 .0, b.1 .1]))
                    .chain(line.iter().map(|p| p.1));
                let (_, y) = bounds(std::iter::empty(), ys);
                let colour = SERIES[j];
                let mut chart = ChartBuilder::on(&panels[j * 3 + k])
                    .caption(format!("{joint} error vs {feature}"), (FONT, 16))
                    .margin(8)
                    .x_label_area_size(35)
                    .y_label_area_size(50)
                    .build_cartesian_2d(x.0..x.1, y.0..y.1)
                    .map_err(plot_error)?;
                chart
                    .configure_mesh()
                    .x_desc(format!("{feature} [{unit}]"))
                    .y_desc(format!("{joint} error [%]"))
                    .light_line_style(WHITE)
                    .draw()
                    .map_err(plot_error)?;
                if band.len() >= 2 {
                    let outline: Vec<(f64, f64)> = band
                        .iter()
                        .map(|(x, b)| (*x, b.1))
                        .chain(band.iter().rev().map(|(x, b)| (*x, b.0)))
                        .collect();
                    chart
                        .draw_series([Polygon::new(outline, colour.mix(0.18).filled())])
                        .map_err(plot_error)?
                        .label("95 % band of the line")
                        .legend(box_key(colour.mix(0.18).filled()));
                }
                if !line.is_empty() {
                    let r2 = u.r2.map_or(String::new(), |r| format!(", R² = {r:.2}"));
                    chart
                        .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                        .map_err(plot_error)?
                        .label(format!(
                            "fit {:+.3} %/{unit}{r2}",
                            u.slope.unwrap_or(f64::NAN)
                        ))
                        .legend(line_key(colour.stroke_width(2)));
                }
                chart
                    .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                    .map_err(plot_error)?
                    .label(if (points.len() as u64) < fit.rows {
                        format!("subjects (first {} of {})", points.len(), fit.rows)
                    } else {
                        format!("subjects ({})", points.len())
                    })
                    .legend(move |(x, y)| Circle::new((x + 9, y), 4, colour.filled()));
                // a rising line leaves the upper left free, a falling one the upper right
                let corner = if u.slope.is_some_and(|b| b > 0.0) {
                    SeriesLabelPosition::UpperLeft
                } else {
                    SeriesLabelPosition::UpperRight
                };
                legend_at(&mut chart, corner)?;
            }
        }
        Ok(())
    })
}
