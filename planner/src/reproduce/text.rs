//! How numbers are written in a check's cells (the report's fixed decimals).

/// A range `min-max` to 0.01 (`62.62-109.05`).
pub(super) fn range((min, max): (f64, f64)) -> String {
    format!("{min:.2}-{max:.2}")
}

/// Thigh / shank / foot values to 0.1 (`8.8 / 32.6 / 61.3`).
pub(super) fn triple(v: [f64; 3]) -> String {
    format!("{:.1} / {:.1} / {:.1}", v[0], v[1], v[2])
}

/// Model over article, pairwise, to 0.01 (`x0.17 / x0.25 / x0.41`).
pub(super) fn ratios(model: [f64; 3], article: [f64; 3]) -> String {
    format!(
        "x{:.2} / x{:.2} / x{:.2}",
        model[0] / article[0],
        model[1] / article[1],
        model[2] / article[2]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_have_fixed_decimals() {
        assert_eq!(range((62.954, 108.8461)), "62.95-108.85");
        assert_eq!(triple([8.83, 32.6, 61.26]), "8.8 / 32.6 / 61.3");
        assert_eq!(
            ratios([26.0, 65.0, 150.0], [52.0, 130.0, 150.0]),
            "x0.50 / x0.50 / x1.00"
        );
    }
}
