//! Reading a CSV input (the cohort file, the patients file): the header, columns found by
//! name, records with their physical line, typed cells — with one message format.
//!
//! Every problem becomes a [`FitsError::Csv`], shown as `FILE: line N, column C: REASON`, or
//! `FILE: line N: REASON` when no one cell is at fault. N is the physical line of the file
//! (1-based; blank lines and CRLF line ends counted as an editor shows them), C the 1-based
//! column. A cell's reason names the field, the value and what is allowed
//! (`height_cm = "abc" is not allowed: must be a number`).
//!
//! The input is cut by [`crate::stream::Splitter`] (bounded memory, record-aligned pieces that
//! can be read in parallel); this module reads what it hands out:
//!
//! ```
//! use rehabplan_fits::csv_input::{each_record, Header, Interval};
//! use rehabplan_fits::stream::Splitter;
//!
//! let text = "\u{feff}patient,height_cm,colour\r\nP1, 172.5 ,red\r\nP2,abc,blue\r\n";
//! let mut split = Splitter::new(text.as_bytes(), 1 << 20, 1 << 20);
//! let (bytes, line) = split.header().map_err(|e| e.into_fits("p.csv"))?.unwrap();
//! let header = Header::read(&bytes, "p.csv", line)?;
//! header.require(&["height_cm"])?;
//! let cols = header.columns(&["patient", "height_cm"]);
//! assert_eq!(cols.unknown[0].name, "colour"); // reported as data: the caller decides
//! let height = cols.position(1).unwrap();
//! let mut seen = Vec::new();
//! while let Some(batch) = split.next_batch().map_err(|e| e.into_fits("p.csv"))? {
//!     for piece in &batch.pieces {
//!         each_record(&batch.bytes[piece.range.clone()], piece, "p.csv", |rec| {
//!             let rec = rec.expect("readable");
//!             let v = header.check_width(&rec).and_then(|()| {
//!                 rec.required_number(height, "height_cm", Interval::closed(100.0, 230.0))
//!             });
//!             seen.push(v.map_err(|e| e.at(header.file(), rec.line).to_string()));
//!             true // go on
//!         });
//!     }
//!     split.recycle(batch);
//! }
//! assert_eq!(seen[0], Ok(172.5));
//! assert_eq!(
//!     seen[1],
//!     Err("p.csv: line 3, column 2: height_cm = \"abc\" is not allowed: must be a number".into())
//! );
//! # Ok::<(), rehabplan_fits::FitsError>(())
//! ```

use csv::ByteRecord;

use crate::error::{FitsError, Result};
use crate::number::{parse_f64, show, trim};
use crate::stream::{count_byte, split_line, Piece};

const BOM: &[u8] = b"\xEF\xBB\xBF";

/// A problem in one record: the 1-based column (when one cell is at fault) and the reason.
/// It becomes a [`FitsError::Csv`] with [`RowError::at`].
#[derive(Debug, Clone, PartialEq)]
pub struct RowError {
    /// 1-based column of the file.
    pub column: Option<usize>,
    /// What is wrong, naming the field, the value and what is allowed.
    pub reason: String,
}

impl RowError {
    /// The error as a [`FitsError::Csv`] of `file` at `line`.
    pub fn at(self, file: &str, line: u64) -> FitsError {
        FitsError::Csv {
            file: file.to_string(),
            line,
            column: self.column,
            reason: self.reason,
        }
    }
}

/// The values a numeric cell may take: [min, max], or (min, max] when `open_min`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Smallest value (excluded when `open_min`).
    pub min: f64,
    /// Largest value (included).
    pub max: f64,
    /// Whether `min` itself is excluded.
    pub open_min: bool,
}

impl Interval {
    /// [min, max].
    pub const fn closed(min: f64, max: f64) -> Interval {
        Interval {
            min,
            max,
            open_min: false,
        }
    }

    /// (min, max].
    pub const fn open_min(min: f64, max: f64) -> Interval {
        Interval {
            min,
            max,
            open_min: true,
        }
    }

    /// True when `v` is finite and in the interval.
    pub fn contains(&self, v: f64) -> bool {
        let low_ok = if self.open_min {
            v > self.min
        } else {
            v >= self.min
        };
        v.is_finite() && low_ok && v <= self.max
    }
}

impl std::fmt::Display for Interval {
    /// `[20, 250]` or `(0, 180]`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let open = if self.open_min { '(' } else { '[' };
        write!(f, "{open}{}, {}]", self.min, self.max)
    }
}

/// A column of the header that the reader does not know: reported, not printed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownColumn {
    /// 1-based column.
    pub column: usize,
    /// Its name, as in the header (trimmed).
    pub name: String,
}

/// Where each known column is in the file ([`Header::columns`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    index: Vec<Option<usize>>,
    /// The header's columns that are not among the known names, in file order.
    pub unknown: Vec<UnknownColumn>,
}

impl Columns {
    /// The 0-based field index of the `k`-th known name, if the file has that column.
    pub fn position(&self, k: usize) -> Option<usize> {
        self.index.get(k).copied().flatten()
    }
}

/// The header of a CSV input: its column names (a UTF-8 BOM removed, spaces and tabs
/// trimmed, each name once), its file name and its line, for messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    file: String,
    line: u64,
    names: Vec<String>,
}

impl Header {
    /// Reads the header record `bytes` (one CSV record, with or without its line end, CRLF or
    /// LF, quoted names allowed) at physical line `line` of `file`. Refused: a record the CSV
    /// reader cannot read (`cannot read the header: …`) and a name given twice
    /// (`line 1, column 8: duplicate column "height_cm" (also column 2)`).
    pub fn read(bytes: &[u8], file: &str, line: u64) -> Result<Header> {
        let bytes = bytes.strip_prefix(BOM).unwrap_or(bytes);
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(bytes);
        let mut rec = ByteRecord::new();
        let err = |column: Option<usize>, reason: String| FitsError::Csv {
            file: file.to_string(),
            line,
            column,
            reason,
        };
        if let Some(at) = unclosed_quote(bytes) {
            return Err(FitsError::Csv {
                file: file.to_string(),
                line: line + count_byte(&bytes[..at], b'\n') as u64,
                column: None,
                reason: UNCLOSED_QUOTE.to_string(),
            });
        }
        rdr.read_byte_record(&mut rec)
            .map_err(|e| err(None, format!("cannot read the header: {e}")))?;
        let mut names: Vec<String> = Vec::with_capacity(rec.len());
        for (i, raw) in rec.iter().enumerate() {
            let name = String::from_utf8_lossy(trim(raw)).into_owned();
            if let Some(first) = names.iter().position(|n| *n == name) {
                return Err(err(
                    Some(i + 1),
                    format!("duplicate column {name:?} (also column {})", first + 1),
                ));
            }
            names.push(name);
        }
        Ok(Header {
            file: file.to_string(),
            line,
            names,
        })
    }

    /// The file's name, as messages give it.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The header's physical line.
    pub fn line(&self) -> u64 {
        self.line
    }

    /// The column names, in file order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of columns (every record must have as many fields).
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when the header has no column.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The 0-based field index of the column `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Finds each of the `known` names (use [`Columns::position`] with its index in `known`)
    /// and lists the header's other columns.
    pub fn columns(&self, known: &[&str]) -> Columns {
        Columns {
            index: known.iter().map(|k| self.position(k)).collect(),
            unknown: self
                .names
                .iter()
                .enumerate()
                .filter(|(_, n)| !known.contains(&n.as_str()))
                .map(|(i, n)| UnknownColumn {
                    column: i + 1,
                    name: n.clone(),
                })
                .collect(),
        }
    }

    /// Checks that every one of `required` is a column; the first missing one is refused as
    /// `FILE: line L: missing required column NAME (required: A, B, C)`.
    pub fn require(&self, required: &[&str]) -> Result<()> {
        match required.iter().find(|r| self.position(r).is_none()) {
            None => Ok(()),
            Some(missing) => Err(FitsError::Csv {
                file: self.file.clone(),
                line: self.line,
                column: None,
                reason: format!(
                    "missing required column {missing} (required: {})",
                    required.join(", ")
                ),
            }),
        }
    }

    /// A record must have as many fields as the header: else `the row has 6 fields but the
    /// header has 7 (knee_exp_max is missing)`, at the first column missing or extra.
    pub fn check_width(&self, rec: &Record<'_>) -> std::result::Result<(), RowError> {
        let (got, want) = (rec.fields.len(), self.names.len());
        if got == want {
            return Ok(());
        }
        let missing = if got < want {
            format!(" ({} is missing)", self.names[got])
        } else {
            String::new()
        };
        Err(RowError {
            column: Some(got.min(want) + 1),
            reason: format!("the row has {got} fields but the header has {want}{missing}"),
        })
    }
}

/// One data record: its physical line and its fields (raw bytes, quotes removed).
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    /// 1-based physical line of the file the record starts on.
    pub line: u64,
    /// The fields, in file order.
    pub fields: &'a [&'a [u8]],
}

impl<'a> Record<'a> {
    /// Field `i` without surrounding spaces and tabs (empty if the record is shorter).
    pub fn cell(&self, i: usize) -> &'a [u8] {
        self.fields.get(i).map_or(&[][..], |f| trim(f))
    }

    /// Field `i`, trimmed, as text (invalid UTF-8 replaced).
    pub fn text(&self, i: usize) -> String {
        String::from_utf8_lossy(self.cell(i)).into_owned()
    }

    /// Field `i` (column `name`), trimmed: refused when empty (`subject is empty: a value is
    /// required`).
    pub fn required_text(&self, i: usize, name: &str) -> std::result::Result<&'a [u8], RowError> {
        let cell = self.cell(i);
        if cell.is_empty() {
            return Err(empty(i, name));
        }
        Ok(cell)
    }

    /// Field `i` (column `name`) as a number in `allowed`; `None` when the cell is empty.
    /// Refused: `NAME = "abc" is not allowed: must be a number` and `NAME = 0 is not allowed:
    /// must be a finite number in (0, 180]`.
    pub fn number(
        &self,
        i: usize,
        name: &str,
        allowed: Interval,
    ) -> std::result::Result<Option<f64>, RowError> {
        let raw = self.fields.get(i).copied().unwrap_or(&[]);
        let parsed = parse_f64(raw);
        if parsed.is_none() && trim(raw).is_empty() {
            return Ok(None);
        }
        let Some(v) = parsed else {
            return Err(RowError {
                column: Some(i + 1),
                reason: format!(
                    "{name} = {:?} is not allowed: must be a number",
                    String::from_utf8_lossy(trim(raw))
                ),
            });
        };
        if !allowed.contains(v) {
            return Err(RowError {
                column: Some(i + 1),
                reason: format!(
                    "{name} = {} is not allowed: must be a finite number in {allowed}",
                    show(v)
                ),
            });
        }
        Ok(Some(v))
    }

    /// Like [`Record::number`], but an empty cell is refused (`NAME is empty: a value is
    /// required`).
    pub fn required_number(
        &self,
        i: usize,
        name: &str,
        allowed: Interval,
    ) -> std::result::Result<f64, RowError> {
        self.number(i, name, allowed)?.ok_or_else(|| empty(i, name))
    }
}

fn empty(i: usize, name: &str) -> RowError {
    RowError {
        column: Some(i + 1),
        reason: format!("{name} is empty: a value is required"),
    }
}

/// Calls `visit` with each record of `bytes`, in order: whole records starting on the
/// physical line `piece.first_line`, as a [`crate::stream::Splitter`] batch holds them at
/// `piece.range`. Blank lines are skipped. A record the CSV reader cannot read (a stray quote)
/// is handed over as an error (`FILE: line N: cannot read the row: …`). Stops when `visit`
/// returns false.
pub fn each_record(
    bytes: &[u8],
    piece: &Piece,
    file: &str,
    mut visit: impl FnMut(std::result::Result<Record<'_>, FitsError>) -> bool,
) {
    if piece.plain {
        // Fast path: without quotes or carriage returns, records are lines and fields are
        // split at commas; csv skips empty lines, and so do we.
        let mut fields: Vec<&[u8]> = Vec::new();
        let (mut start, mut line) = (0, piece.first_line);
        while start < bytes.len() {
            fields.clear();
            start = split_line(bytes, start, &mut fields);
            let empty = fields.len() == 1 && fields[0].is_empty();
            if !empty
                && !visit(Ok(Record {
                    line,
                    fields: &fields,
                }))
            {
                return;
            }
            line += 1;
        }
    } else {
        each_quoted_record(bytes, piece.first_line, file, visit);
    }
}

/// Where, in `bytes` (one or more whole records), a quoted field opens that is never closed:
/// the byte offset of its quote. The CSV reader takes such a field to the end of the input,
/// swallowing every row after it into one cell, so a reader asks this of its last record.
pub fn unclosed_quote(bytes: &[u8]) -> Option<usize> {
    let (mut i, mut field_start) = (0, true);
    while i < bytes.len() {
        if field_start && bytes[i] == b'"' {
            let open = i;
            i += 1;
            // a quoted field ends at a quote not doubled (`""` is a quote inside it)
            loop {
                let Some(k) = memchr::memchr(b'"', &bytes[i..]) else {
                    return Some(open);
                };
                i += k + 1;
                if bytes.get(i) != Some(&b'"') {
                    break;
                }
                i += 1;
            }
            field_start = false;
            continue;
        }
        field_start = matches!(bytes[i], b',' | b'\n' | b'\r');
        i += 1;
    }
    None
}

/// The first few of `names` and how many more (`a, b, c, d, e and 4995 more`): a note that
/// stays one short line for a file of 5,000 unknown columns.
pub fn first_names(names: &[String]) -> String {
    const SHOWN: usize = 5;
    const LONGEST: usize = 40;
    // each name on one line and short: control characters escaped, long names cut
    let tidy = |name: &String| {
        let mut t = String::new();
        for c in name.chars().take(LONGEST + 1) {
            if c.is_control() {
                t.extend(c.escape_default());
            } else {
                t.push(c);
            }
        }
        if t.chars().count() > LONGEST {
            t = t.chars().take(LONGEST).collect::<String>() + "…";
        }
        t
    };
    let head = names[..names.len().min(SHOWN)]
        .iter()
        .map(tidy)
        .collect::<Vec<_>>()
        .join(", ");
    match names.len().saturating_sub(SHOWN) {
        0 => head,
        more => format!("{head} and {more} more"),
    }
}

/// What is wrong with the line where an unclosed quote opens.
pub const UNCLOSED_QUOTE: &str = "a quote opens on this line and is never closed, so every row after it would be read as one cell: close the quote or remove it";

/// The general path (quoted fields, CRLF): the csv reader, with physical lines counted here
/// rather than taken from the reader (whose count lags by one after a CRLF): the line of a
/// record is 1 + the newlines before its first byte.
fn each_quoted_record(
    bytes: &[u8],
    first_line: u64,
    file: &str,
    mut visit: impl FnMut(std::result::Result<Record<'_>, FitsError>) -> bool,
) {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes);
    let mut rec = ByteRecord::new();
    let (mut counted_to, mut line) = (0usize, first_line);
    let mut at = |byte: usize| -> u64 {
        let mut b = byte.min(bytes.len());
        while b < bytes.len() && (bytes[b] == b'\r' || bytes[b] == b'\n') {
            b += 1;
        }
        if b > counted_to {
            line += count_byte(&bytes[counted_to..b], b'\n') as u64;
            counted_to = b;
        }
        line
    };
    loop {
        let start_byte = rdr.position().byte() as usize;
        match rdr.read_byte_record(&mut rec) {
            Ok(false) => return,
            Ok(true) => {}
            Err(e) => {
                let error = FitsError::Csv {
                    file: file.to_string(),
                    line: at(start_byte),
                    column: None,
                    reason: format!("cannot read the row: {e}"),
                };
                if visit(Err(error)) {
                    continue;
                }
                return;
            }
        }
        let open_quote = (rdr.position().byte() as usize >= bytes.len())
            .then(|| unclosed_quote(&bytes[start_byte.min(bytes.len())..]))
            .flatten();
        if let Some(offset) = open_quote {
            let line = at(start_byte + offset);
            visit(Err(FitsError::Csv {
                file: file.to_string(),
                line,
                column: None,
                reason: UNCLOSED_QUOTE.to_string(),
            }));
            return;
        }
        let line = at(rec.position().map_or(start_byte, |p| p.byte() as usize));
        let fields: Vec<&[u8]> = rec.iter().collect();
        if !visit(Ok(Record {
            line,
            fields: &fields,
        })) {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(text: &str) -> Result<Header> {
        Header::read(text.as_bytes(), "c.csv", 1)
    }

    /// Every record of `text` (a whole file body starting on line 2) as (line, fields) or the
    /// error message.
    fn records(text: &str, plain: bool) -> Vec<std::result::Result<(u64, Vec<String>), String>> {
        let piece = Piece {
            range: 0..text.len(),
            first_line: 2,
            plain,
        };
        let mut out = Vec::new();
        each_record(text.as_bytes(), &piece, "c.csv", |r| {
            out.push(
                r.map(|r| (r.line, (0..r.fields.len()).map(|i| r.text(i)).collect()))
                    .map_err(|e| e.to_string()),
            );
            true
        });
        out
    }

    #[test]
    fn headers_lose_the_bom_and_crlf_and_refuse_duplicates() {
        let h = header("\u{feff} a ,\"b,c\",d\r\n").unwrap();
        assert_eq!(h.names(), ["a", "b,c", "d"]);
        assert_eq!((h.file(), h.line(), h.len()), ("c.csv", 1, 3));
        assert_eq!(
            header("a,b,a\n").unwrap_err().to_string(),
            "c.csv: line 1, column 3: duplicate column \"a\" (also column 1)"
        );
        let cols = h.columns(&["d", "a", "zz"]);
        assert_eq!(
            (cols.position(0), cols.position(1), cols.position(2)),
            (Some(2), Some(0), None)
        );
        assert_eq!(
            cols.unknown,
            [UnknownColumn {
                column: 2,
                name: "b,c".into()
            }]
        );
        assert_eq!(
            h.require(&["a", "x", "y"]).unwrap_err().to_string(),
            "c.csv: line 1: missing required column x (required: a, x, y)"
        );
        assert!(h.require(&["a", "d"]).is_ok());
    }

    #[test]
    fn records_keep_their_physical_lines_on_both_paths() {
        let lf = "1,2\n\n3,4\n";
        let want = vec![
            Ok((2, vec!["1".into(), "2".into()])),
            Ok((4, vec!["3".into(), "4".into()])),
        ];
        assert_eq!(records(lf, true), want);
        assert_eq!(records(lf, false), want);
        let quoted = "\"x\ny\",2\r\n3,4\r\n";
        assert_eq!(
            records(quoted, false),
            vec![
                Ok((2, vec!["x\ny".into(), "2".into()])),
                Ok((4, vec!["3".into(), "4".into()])),
            ]
        );
    }

    #[test]
    fn cells_are_typed_with_the_one_message_format() {
        let h = header("subject,height_cm,hip_exp_min").unwrap();
        let fields: [&[u8]; 3] = [b" ", b"abc", b"0"];
        let rec = Record {
            line: 7,
            fields: &fields,
        };
        let msg = |e: RowError| e.at("c.csv", rec.line).to_string();
        assert_eq!(
            msg(rec.required_text(0, "subject").unwrap_err()),
            "c.csv: line 7, column 1: subject is empty: a value is required"
        );
        assert_eq!(
            msg(rec
                .number(1, "height_cm", Interval::closed(100.0, 230.0))
                .unwrap_err()),
            "c.csv: line 7, column 2: height_cm = \"abc\" is not allowed: must be a number"
        );
        assert_eq!(
            msg(rec
                .number(2, "hip_exp_min", Interval::open_min(0.0, 180.0))
                .unwrap_err()),
            "c.csv: line 7, column 3: hip_exp_min = 0 is not allowed: must be a finite number in (0, 180]"
        );
        assert_eq!(rec.number(0, "bmi", Interval::closed(8.0, 100.0)), Ok(None));
        assert_eq!(
            msg(rec
                .required_number(0, "weight_kg", Interval::closed(20.0, 250.0))
                .unwrap_err()),
            "c.csv: line 7, column 1: weight_kg is empty: a value is required"
        );
        let short: [&[u8]; 2] = [b"1", b"2"];
        let e = h
            .check_width(&Record {
                line: 7,
                fields: &short,
            })
            .unwrap_err();
        assert_eq!(
            msg(e),
            "c.csv: line 7, column 3: the row has 2 fields but the header has 3 (hip_exp_min is missing)"
        );
    }

    #[test]
    fn an_unclosed_quote_is_found_where_it_opens() {
        assert_eq!(unclosed_quote(b"a,b\n\"c,d\ne,f\n"), Some(4));
        assert_eq!(unclosed_quote(b"a,\"b\"\"\n"), Some(2));
        assert_eq!(unclosed_quote(b"a,\"b\"\"\"\n"), None);
        assert_eq!(unclosed_quote(b"5\"11,x\n"), None); // a quote inside a field is text
        assert_eq!(unclosed_quote(b"\"a\nb\",c\n"), None);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// The csv reader's own verdict: a quote is left open exactly when a line appended
        /// after the bytes is swallowed instead of read as a record of its own.
        #[test]
        fn unclosed_quote_agrees_with_the_csv_reader(
            text in proptest::collection::vec(
                proptest::sample::select(vec![b'a', b',', b'"', b'\n', b'\r']), 0..40)
        ) {
            let mut probe = text.clone();
            probe.extend_from_slice(b"\nzz\n");
            let mut rdr = csv::ReaderBuilder::new()
                .has_headers(false)
                .flexible(true)
                .from_reader(&probe[..]);
            let last = rdr.byte_records().filter_map(|r| r.ok()).last();
            let swallowed = last.is_none_or(|r| r.iter().collect::<Vec<_>>() != [b"zz"]);
            proptest::prop_assert_eq!(unclosed_quote(&text).is_some(), swallowed, "{:?}", String::from_utf8_lossy(&text));
        }
    }
}
