//! `rehabplan_native`: the cohort rows of the Spark job scored by rehabplan's own reader.
//!
//! The Spark job (`fits/spark/rehabplan_spark/job.py`) hands each Arrow batch of a
//! `mapInArrow` to [`Scorer::score`]: the batch's columns as Arrow string arrays (every cell
//! as text, as in a CSV file), read through the Python buffer protocol without a copy. Each
//! row goes through [`rehabplan_fits::job::score_record`], the function `rehabplan fit` runs on
//! every row: the same validation, the same simulation of missing ranges (rehabplan's model),
//! the same error metric, the same reject reasons. The result is, per row, z =
//! (height_cm, weight_kg, bmi, n, distance_mm, hip_err_pct, knee_err_pct) as little-endian
//! f64 (NaN for a rejected row), the number of stated errors that disagree, and the rejected
//! rows' column and reason.

use pyo3::buffer::PyBuffer;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use rehabplan_fits::cohort::{Defaults, Schema, SimCache};
use rehabplan_fits::csv_input::{Header, Record};
use rehabplan_fits::job::score_record;
use rehabplan_fits::metrics::disagrees;
use rehabplan_fits::stats::DIM;
use rehabplan_fits::Metric;

/// One Arrow string column: validity bitmap (None: no nulls), i32 offsets, UTF-8 data, the
/// array's offset into them.
struct Column {
    validity: Option<PyBuffer<u8>>,
    offsets: PyBuffer<u8>,
    data: PyBuffer<u8>,
    offset: usize,
}

/// One column as Python hands it over: `(validity or None, offsets, data, offset)`.
type ColumnArg<'py> = (
    Option<Bound<'py, PyAny>>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    usize,
);
/// What `score` returns: z, disagree, and the rejects `(row, column or 0, reason)`.
type Scores<'py> = (
    Bound<'py, PyBytes>,
    Bound<'py, PyBytes>,
    Vec<(usize, usize, String)>,
);
/// A column's offsets, data and validity bytes.
type View<'a> = (&'a [u8], &'a [u8], Option<&'a [u8]>);

/// The bytes of a buffer.
fn bytes(b: &PyBuffer<u8>) -> &[u8] {
    // SAFETY: `PyBuffer::get` checked that the buffer is C-contiguous bytes; it stays alive
    // (and pinned by the exporter) while `b` is borrowed; Arrow buffers are immutable, so no
    // one writes to it while we read.
    unsafe { std::slice::from_raw_parts(b.buf_ptr() as *const u8, b.len_bytes()) }
}

fn buffer(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<PyBuffer<u8>> {
    let b = PyBuffer::<u8>::get(obj)
        .map_err(|e| PyValueError::new_err(format!("{what}: not a byte buffer: {e}")))?;
    if !b.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{what}: not contiguous")));
    }
    Ok(b)
}

impl Column {
    /// Cell `row` (empty when null).
    fn cell<'a>(
        &self,
        offsets: &[u8],
        data: &'a [u8],
        validity: Option<&[u8]>,
        row: usize,
    ) -> &'a [u8] {
        let i = self.offset + row;
        if let Some(v) = validity {
            if v[i / 8] & (1 << (i % 8)) == 0 {
                return &[];
            }
        }
        let at = |k: usize| {
            i32::from_le_bytes(offsets[4 * k..4 * k + 4].try_into().expect("4 bytes")) as usize
        };
        &data[at(i)..at(i + 1)]
    }
}

/// Scores cohort rows with one header and one metric; keeps its cache of simulated ranges
/// across batches.
#[pyclass]
struct Scorer {
    schema: Schema,
    defaults: Defaults,
    metric: Metric,
    cache: SimCache,
}

#[pymethods]
impl Scorer {
    /// `names`: the columns, in the order `score` gets them; `metric`: as `rehabplan fit
    /// --metric` takes it. A header without a required column, or a bad metric, raises
    /// ValueError with rehabplan's message.
    #[new]
    fn new(names: Vec<String>, metric: &str) -> PyResult<Scorer> {
        let line: Vec<String> = names
            .iter()
            .map(|n| format!("\"{}\"", n.replace('"', "\"\"")))
            .collect();
        let header = Header::read(line.join(",").as_bytes(), "input", 1)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let schema =
            Schema::from_header(&header).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let metric = Metric::parse(metric).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Scorer {
            schema,
            defaults: Defaults::default(),
            metric,
            cache: SimCache::new(),
        })
    }

    /// Scores `rows` rows. `columns`: one `(validity or None, offsets, data, offset)` per
    /// header column, the buffers of an Arrow `string` array. Returns `(z, disagree,
    /// rejects)`: z as bytes of rows × 7 little-endian f64 (NaN for a rejected row),
    /// disagree as bytes of one u8 per row, and rejects as a list of `(row, column or 0,
    /// reason)`.
    fn score<'py>(
        &mut self,
        py: Python<'py>,
        columns: Vec<ColumnArg<'py>>,
        rows: usize,
    ) -> PyResult<Scores<'py>> {
        // per batch, as `rehabplan fit` keeps one per piece: memory stays bounded
        self.cache.clear();
        if columns.len() != self.schema.fields {
            return Err(PyValueError::new_err(format!(
                "{} columns given, the header has {}",
                columns.len(),
                self.schema.fields
            )));
        }
        let mut cols = Vec::with_capacity(columns.len());
        for (k, (validity, offsets, data, offset)) in columns.iter().enumerate() {
            let what = format!("column {}", k + 1);
            let c = Column {
                validity: validity.as_ref().map(|v| buffer(v, &what)).transpose()?,
                offsets: buffer(offsets, &what)?,
                data: buffer(data, &what)?,
                offset: *offset,
            };
            let need_offsets = 4 * (c.offset + rows + 1);
            let valid_len = c
                .validity
                .as_ref()
                .map_or(usize::MAX, |v| v.len_bytes() * 8);
            if c.offsets.len_bytes() < need_offsets || valid_len < c.offset + rows {
                return Err(PyValueError::new_err(format!(
                    "{what}: shorter than {rows} rows"
                )));
            }
            let offs = bytes(&c.offsets);
            let last =
                i32::from_le_bytes(offs[need_offsets - 4..need_offsets].try_into().expect("4"));
            if last < 0 || last as usize > c.data.len_bytes() {
                return Err(PyValueError::new_err(format!(
                    "{what}: offsets beyond the data"
                )));
            }
            cols.push(c);
        }
        let views: Vec<View<'_>> = cols
            .iter()
            .map(|c| {
                (
                    bytes(&c.offsets),
                    bytes(&c.data),
                    c.validity.as_ref().map(bytes),
                )
            })
            .collect();
        let mut z = Vec::with_capacity(rows * DIM * 8);
        let mut disagree = Vec::with_capacity(rows);
        let mut rejects = Vec::new();
        let mut fields: Vec<&[u8]> = Vec::with_capacity(cols.len());
        for row in 0..rows {
            fields.clear();
            for (c, (offs, data, valid)) in cols.iter().zip(&views) {
                fields.push(c.cell(offs, data, *valid, row));
            }
            let rec = Record {
                line: 0,
                fields: &fields,
            };
            match score_record(
                &self.schema,
                &self.defaults,
                &self.metric,
                &rec,
                &mut self.cache,
            ) {
                Ok((v, stated)) => {
                    for x in v {
                        z.extend_from_slice(&x.to_le_bytes());
                    }
                    let d = (0..2)
                        .filter(|&j| stated[j].is_some_and(|s| disagrees(s, v[5 + j])))
                        .count();
                    disagree.push(d as u8);
                }
                Err(e) => {
                    for _ in 0..DIM {
                        z.extend_from_slice(&f64::NAN.to_le_bytes());
                    }
                    disagree.push(0);
                    rejects.push((row, e.column.unwrap_or(0), e.reason));
                }
            }
        }
        Ok((PyBytes::new(py, &z), PyBytes::new(py, &disagree), rejects))
    }
}

/// The version of this module (the same as rehabplan's).
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// The man-machine distance of rows without one [mm]: the reference device's.
#[pyfunction]
fn default_distance_mm() -> f64 {
    Defaults::default().distance_mm
}

/// `(hip rule, knee rule, name)` of a metric as `rehabplan fit --metric` takes it; ValueError
/// with rehabplan's message if it is not one.
#[pyfunction]
fn metric_rules(metric: &str) -> PyResult<(&'static str, &'static str, String)> {
    let m = Metric::parse(metric).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((m.hip.as_str(), m.knee.as_str(), m.name()))
}

/// The module.
#[pymodule]
fn rehabplan_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scorer>()?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_function(wrap_pyfunction!(default_distance_mm, m)?)?;
    m.add_function(wrap_pyfunction!(metric_rules, m)?)?;
    Ok(())
}
