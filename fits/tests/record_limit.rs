//! One record longer than [`MAX_RECORD_BYTES`] is refused after reading about the limit,
//! without buffering the whole record; long but reasonable records are read.
//!
//! The allocator of this test binary records the largest single allocation, so that "no
//! 100 MB buffer" is measured rather than assumed.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Read;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use rehabplan_fits::job::{Quiet, PAPER_COHORT_CSV};
use rehabplan_fits::{fit_reader, FitOptions, FitsError, MAX_RECORD_BYTES};

struct Largest;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: `ptr` was allocated by `System` with `layout`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Largest = Largest;

/// The tests measure the largest allocation one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// Counts the bytes the job takes from the input.
struct Counting<R> {
    inner: R,
    taken: u64,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.taken += n as u64;
        Ok(n)
    }
}

/// The same row over and over, without holding more than one.
struct Rows {
    row: &'static [u8],
    at: usize,
}

impl Read for Rows {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        for b in buf.iter_mut() {
            *b = self.row[self.at];
            self.at = (self.at + 1) % self.row.len();
        }
        Ok(buf.len())
    }
}

const HUNDRED_MB: u64 = 100 << 20;

/// Runs the job on `input`; the error, the bytes taken and the largest allocation.
fn refused(input: impl Read + Send, batch_bytes: usize) -> (String, u64, usize) {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    LARGEST.store(0, Ordering::Relaxed);
    let mut input = Counting {
        inner: input,
        taken: 0,
    };
    let opts = FitOptions {
        batch_bytes,
        ..FitOptions::default()
    };
    let e = fit_reader(&mut input, "cohort.csv", &opts, &mut Quiet).unwrap_err();
    assert!(matches!(e, FitsError::Csv { .. }), "{e:?}");
    assert!(e.is_bad_input());
    (e.to_string(), input.taken, LARGEST.load(Ordering::Relaxed))
}

fn message(line: u64) -> String {
    format!("cohort.csv: line {line}: a record longer than 16 MiB (the limit for one row): no line end in its first 16777217 bytes; is this a CSV file (an unclosed double quote also makes one long record)?")
}

fn assert_bounded(taken: u64, largest: usize, batch_bytes: usize) {
    let bound = 2 * MAX_RECORD_BYTES + batch_bytes;
    assert!(taken < bound as u64, "read {taken} bytes");
    assert!(taken > MAX_RECORD_BYTES as u64, "read {taken} bytes");
    assert!(largest < bound, "largest allocation {largest} bytes");
}

#[test]
fn a_100_mb_row_is_refused_after_about_the_limit() {
    let header = PAPER_COHORT_CSV.lines().next().unwrap().to_string() + "\n";
    for batch_bytes in [8 << 20, 1 << 20] {
        let input = header
            .as_bytes()
            .chain(std::io::repeat(b'a').take(HUNDRED_MB));
        let (e, taken, largest) = refused(input, batch_bytes);
        assert_eq!(e, message(2));
        assert_bounded(taken, largest, batch_bytes);
    }
}

#[test]
fn a_100_mb_header_is_refused_after_about_the_limit() {
    let (e, taken, largest) = refused(std::io::repeat(b'a').take(HUNDRED_MB), 8 << 20);
    assert_eq!(e, message(1));
    assert_bounded(taken, largest, 8 << 20);
}

#[test]
fn an_unclosed_quote_makes_one_long_record_that_is_refused() {
    // Line 4 opens a quote that never closes: the rest of the file is one record.
    let mut text = PAPER_COHORT_CSV
        .lines()
        .take(3)
        .collect::<Vec<_>>()
        .join("\n");
    text.push_str("\n\"4,");
    let row = b"4,,24,175,64,20.9,480,400,10,80.02\n";
    let rows = Rows { row, at: 0 }.take(row.len() as u64 * 600_000);
    let input = text.as_bytes().chain(rows);
    let (e, taken, largest) = refused(input, 8 << 20);
    assert_eq!(e, message(4));
    assert_bounded(taken, largest, 8 << 20);
}

#[test]
fn one_megabyte_cells_are_read() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let long = "z".repeat(1 << 20);
    let mut lines = PAPER_COHORT_CSV.lines();
    let mut text = format!("{},notes\n", lines.next().unwrap());
    for (i, l) in lines.enumerate() {
        match i {
            // A long cell in an ignored column, and a long subject identifier.
            1 => text.push_str(&format!("{l},{long}\n")),
            3 => text.push_str(&format!("{long}{},\n", &l[1..])),
            _ => text.push_str(&format!("{l},\n")),
        }
    }
    for batch_bytes in [8 << 20, 64 << 10] {
        let opts = FitOptions {
            batch_bytes,
            ..FitOptions::default()
        };
        let fit = fit_reader(text.as_bytes(), "long.csv", &opts, &mut Quiet).unwrap();
        assert_eq!(fit.rows, 6);
        assert_eq!(fit.subjects[3].subject.len(), 1 << 20);
        assert!(fit.notes.iter().any(|n| n.contains("\"notes\"")));
    }
}
