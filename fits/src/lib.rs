//! Cohort data, error metrics and error models (see issue 4).
