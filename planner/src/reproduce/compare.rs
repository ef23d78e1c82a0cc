//! How a model number is compared with the article's: the tolerances and the shape of a
//! sequence.

/// Peaks and radii agree when `|model − article| ≤ FIGURE_TOLERANCE · |article|` (the
/// article's setup is not stated well enough to expect more). Relative, 0.10.
pub const FIGURE_TOLERANCE: f64 = 0.10;

/// A predicted effect restates the article's within this [%-points] (Fig. 16 prints it to 0.1).
pub const EFFECT_TOLERANCE_PCT: f64 = 0.05;

/// Simulated range ends agree within this [deg] (Fig. 6 prints two decimals; the model's knee
/// and ankle come from a 3-parameter calibration to 4 ends, so they cannot all be exact).
pub const RANGE_TOLERANCE_DEG: f64 = 0.5;

/// Whether every model value is within [`FIGURE_TOLERANCE`] of the article's, pairwise.
pub(super) fn near(model: &[f64], article: &[f64]) -> bool {
    debug_assert_eq!(model.len(), article.len());
    model
        .iter()
        .zip(article)
        .all(|(m, a)| (m - a).abs() <= FIGURE_TOLERANCE * a.abs())
}

/// The shape of three values in order: how they change from the first to the last.
pub(super) fn shape(v: [f64; 3]) -> &'static str {
    match (v[1] > v[0], v[2] > v[1]) {
        (true, true) => "rises steadily",
        (true, false) => "rises, then falls",
        (false, true) => "falls, then rises",
        (false, false) => "falls steadily",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_is_relative_to_the_articles_value() {
        assert!(near(&[110.0], &[100.0]));
        assert!(!near(&[110.1], &[100.0]));
        assert!(near(&[-95.0, 9.0], &[-100.0, 10.0]));
        assert!(!near(&[9.0, 135.2], &[10.0, 54.0]));
    }

    #[test]
    fn shapes_of_fig8() {
        // the article's 40 -> 93 -> 32 and the model's 60.2 -> 51.8 -> 48.8
        assert_eq!(shape([40.0, 93.0, 32.0]), "rises, then falls");
        assert_eq!(shape([60.2, 51.8, 48.8]), "falls steadily");
        assert_eq!(shape([1.0, 2.0, 3.0]), "rises steadily");
        assert_eq!(shape([3.0, 2.0, 3.0]), "falls, then rises");
    }
}
