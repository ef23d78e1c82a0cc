//! SVG figures of `simulate`, `plan` and `fit`, drawn with plotters' SVG backend.
//!
//! Text is written as SVG `<text>` and laid out by plotters' estimate, so no system font and no
//! C library is needed. Every series has a legend entry: the legend is what a reader (and the
//! tests) use to tell the series apart.

mod cohort;
mod contour;
mod cycle;
mod plane;

use plotters::coord::Shift;
use plotters::prelude::*;

pub use cohort::draw_fit;
pub use cycle::draw_cycle;
pub use plane::draw_plane;

/// The drawing area of one figure.
pub type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Colours of the hip, knee and ankle (and other first, second, third series).
pub const SERIES: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

/// The colour a fraction `s` (0 to 1) of the way from `a` to `b`.
pub fn blend(a: RGBColor, b: RGBColor, s: f64) -> RGBColor {
    let s = s.clamp(0.0, 1.0);
    let mix = |p: u8, q: u8| (f64::from(p) + (f64::from(q) - f64::from(p)) * s).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Font of titles and labels.
pub const FONT: &str = "sans-serif";

/// Draws a figure of `size` pixels with `draw`: the SVG document.
pub fn render_svg(
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> anyhow::Result<()>,
) -> anyhow::Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        draw(&root)?;
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

/// plotters' errors borrow the backend's type; the message is what matters here.
pub fn plot_error<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("cannot draw the figure: {e}")
}

/// The legend sample of a line drawn with `style`: a short stroke.
pub fn line_key(style: ShapeStyle) -> impl Fn(Px) -> PathElement<Px> {
    move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style)
}

/// The legend sample of an area filled with `style`: a small box.
pub fn box_key(style: ShapeStyle) -> impl Fn(Px) -> Rectangle<Px> {
    move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], style)
}

/// A point of the drawing in pixels (where legend samples are drawn).
type Px = (i32, i32);

/// One named line of a line panel.
pub struct Line<'a> {
    /// Legend text.
    pub name: String,
    /// Colour.
    pub colour: RGBColor,
    /// Points (x, y).
    pub points: &'a [(f64, f64)],
}

/// A panel of lines against a shared x axis, with a legend.
pub fn line_panel(
    area: &Area,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    lines: &[Line],
) -> anyhow::Result<()> {
    let all = lines.iter().flat_map(|l| l.points.iter());
    let (x, y) = bounds(all.clone().map(|p| p.0), all.map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .light_line_style(WHITE)
        .draw()
        .map_err(plot_error)?;
    for l in lines {
        let colour = l.colour;
        chart
            .draw_series(LineSeries::new(
                l.points.iter().copied(),
                colour.stroke_width(2),
            ))
            .map_err(plot_error)?
            .label(l.name.as_str())
            .legend(line_key(colour.stroke_width(2)));
    }
    legend(&mut chart)
}

/// Draws the legend of a chart in its upper right corner.
pub fn legend<'a, 'b: 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, CT>,
) -> anyhow::Result<()> {
    legend_at(chart, SeriesLabelPosition::UpperRight)
}

/// Draws the legend of a chart at `position`.
pub fn legend_at<'a, 'b: 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 13))
        .draw()
        .map_err(plot_error)
}

/// The finite range of `xs` and of `ys`, padded by 5 % (and widened if it is a point).
pub fn bounds(
    xs: impl Iterator<Item = f64>,
    ys: impl Iterator<Item = f64>,
) -> ((f64, f64), (f64, f64)) {
    (padded(xs), padded(ys))
}

fn padded(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6 * lo.abs().max(1.0));
    (lo - pad, hi + pad)
}
