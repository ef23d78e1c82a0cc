//! Cutting a CSV stream into record-aligned pieces that can be parsed in parallel.
//!
//! The input is read in batches of about `batch_bytes`; each batch is cut into pieces of about
//! `piece_bytes` at record boundaries — a newline outside double quotes (CSV escapes a quote as
//! `""`, which leaves the quote parity unchanged, so the parity since the start of the file
//! tells whether a newline ends a record). A partial record at the end of a batch is carried
//! into the next one. Memory is bounded by the batch size, whatever the file's size. Each piece
//! knows the physical line it starts on, so errors name the line of the file.
//!
//! One record may be longer than a batch: the batch then grows until it holds the record's
//! end, but never beyond [`MAX_RECORD_BYTES`] past the record's start. A record longer than
//! that (a binary file, a file without line ends, an unclosed quote) is refused with
//! [`SplitError::RecordTooLong`] after reading about the limit, so memory stays bounded by
//! max(batch, limit) whatever the input.

use std::io::Read;
use std::ops::Range;

use sha2::{Digest, Sha256};

use crate::error::FitsError;

/// A piece of a batch: whole records only.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Piece {
    /// Byte range within the batch.
    pub range: Range<usize>,
    /// 1-based physical line of the file the piece starts on.
    pub first_line: u64,
    /// True when the piece has no double quote and no carriage return, so that its records
    /// are its lines and its fields are split at commas.
    pub plain: bool,
}

/// A batch of whole records, owning its bytes (so that the next batch can be read while this
/// one is parsed).
#[derive(Debug, Default)]
pub struct Batch {
    /// The bytes of the batch.
    pub bytes: Vec<u8>,
    /// Its pieces, in file order.
    pub pieces: Vec<Piece>,
}

/// The most bytes one record (one row, or the header) may take, its line end excluded:
/// 16 MiB. Far above any real cohort row, low enough that a file without line ends is refused
/// before it fills memory.
pub const MAX_RECORD_BYTES: usize = 16 * 1024 * 1024;

/// Why the splitter stopped.
#[derive(Debug)]
pub enum SplitError {
    /// The reader failed.
    Io(std::io::Error),
    /// More than `limit` bytes from the start of the record on physical line `line` hold no
    /// record end (a newline outside double quotes).
    RecordTooLong {
        /// 1-based physical line the record starts on.
        line: u64,
        /// The limit, in bytes: [`MAX_RECORD_BYTES`] unless set with [`Splitter::with_max_record`].
        limit: usize,
    },
}

impl From<std::io::Error> for SplitError {
    fn from(e: std::io::Error) -> Self {
        SplitError::Io(e)
    }
}

/// `16 MiB` for whole mebibytes, else `1234 bytes`.
fn size_words(bytes: usize) -> String {
    if bytes >= 1 << 20 && bytes % (1 << 20) == 0 {
        format!("{} MiB", bytes >> 20)
    } else {
        format!("{bytes} bytes")
    }
}

impl SplitError {
    /// The error as a one-line [`FitsError`] of the input named `source`: a [`FitsError::Csv`]
    /// at the record's line for a record that is too long, a [`FitsError::Io`] otherwise.
    pub fn into_fits(self, source: &str) -> FitsError {
        match self {
            SplitError::Io(e) => FitsError::Io {
                path: source.to_string(),
                source: e,
            },
            SplitError::RecordTooLong { line, limit } => FitsError::Csv {
                file: source.to_string(),
                line,
                column: None,
                reason: format!(
                    "a record longer than {} (the limit for one row): no line end in its first {} bytes; is this a CSV file (an unclosed double quote also makes one long record)?",
                    size_words(limit),
                    limit + 1
                ),
            },
        }
    }
}

/// Reads a CSV stream batch by batch, hashing every byte (SHA-256) as it is read.
pub struct Splitter<R> {
    reader: R,
    /// Bytes read but not yet handed out (a partial record, or the header's batch).
    carry: Vec<u8>,
    spare: Vec<u8>,
    batch_bytes: usize,
    piece_bytes: usize,
    max_record: usize,
    next_line: u64,
    eof: bool,
    hasher: Sha256,
    bytes_read: u64,
}

const BOM: &[u8] = b"\xEF\xBB\xBF";

/// The end (exclusive) of the record starting at `start` — one past its newline outside
/// quotes — searching from `from` ≥ `start`; `None` if `buf` ends first.
fn record_end(buf: &[u8], start: usize, from: usize, quotes: bool) -> Option<usize> {
    if !quotes {
        return memchr::memchr(b'\n', &buf[from..]).map(|i| from + i + 1);
    }
    let mut open = count_byte(&buf[start..from], b'"') % 2 == 1;
    for i in memchr::memchr2_iter(b'"', b'\n', &buf[from..]) {
        match buf[from + i] {
            b'"' => open = !open,
            _ if !open => return Some(from + i + 1),
            _ => {}
        }
    }
    None
}

/// The end (exclusive) of the last whole record of `buf[start..]` — one past the last newline
/// outside quotes — or `None` if `buf[start..]` holds no record end.
fn last_record_end(buf: &[u8], start: usize, quotes: bool) -> Option<usize> {
    if !quotes {
        return memchr::memrchr(b'\n', &buf[start..]).map(|i| start + i + 1);
    }
    let (mut open, mut last) = (false, None);
    for i in memchr::memchr2_iter(b'"', b'\n', &buf[start..]) {
        match buf[start + i] {
            b'"' => open = !open,
            _ if !open => last = Some(start + i + 1),
            _ => {}
        }
    }
    last
}

const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;

/// The high bit of each byte of `x` that is zero (exact: no carry crosses a byte).
fn zero_bytes(x: u64) -> u64 {
    !(((x & LOW7).wrapping_add(LOW7) | x) | LOW7)
}

/// Splits the line of a plain piece (no quotes, no carriage returns) that starts at `start`
/// into its comma-separated fields, appended to `fields`; returns the index after the line's
/// newline (or the end of `bytes`). Eight bytes are searched at a time.
pub fn split_line<'a>(bytes: &'a [u8], start: usize, fields: &mut Vec<&'a [u8]>) -> usize {
    let (comma, nl) = (
        u64::from_ne_bytes([b','; 8]),
        u64::from_ne_bytes([b'\n'; 8]),
    );
    let mut field = start;
    let mut i = start;
    while i + 8 <= bytes.len() {
        let x = u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
        let mut hits = zero_bytes(x ^ comma) | zero_bytes(x ^ nl);
        while hits != 0 {
            let k = i + (hits.trailing_zeros() / 8) as usize;
            fields.push(&bytes[field..k]);
            if bytes[k] == b'\n' {
                return k + 1;
            }
            field = k + 1;
            hits &= hits - 1;
        }
        i += 8;
    }
    while i < bytes.len() {
        match bytes[i] {
            b'\n' => {
                fields.push(&bytes[field..i]);
                return i + 1;
            }
            b',' => {
                fields.push(&bytes[field..i]);
                field = i + 1;
            }
            _ => {}
        }
        i += 1;
    }
    fields.push(&bytes[field..]);
    bytes.len()
}

/// Newlines in `bytes`, and whether it holds a double quote or a carriage return (one pass).
fn scan(bytes: &[u8]) -> (u64, bool) {
    let (nl, quote, cr) = (
        u64::from_ne_bytes([b'\n'; 8]),
        u64::from_ne_bytes([b'"'; 8]),
        u64::from_ne_bytes([b'\r'; 8]),
    );
    let mut words = bytes.chunks_exact(8);
    let (mut lines, mut special) = (0u64, 0u64);
    for w in &mut words {
        let x = u64::from_ne_bytes(w.try_into().expect("8 bytes"));
        lines += u64::from(zero_bytes(x ^ nl).count_ones());
        special |= zero_bytes(x ^ quote) | zero_bytes(x ^ cr);
    }
    let rest = words.remainder();
    lines += rest.iter().filter(|&&c| c == b'\n').count() as u64;
    let plain = special == 0 && !rest.iter().any(|&c| c == b'"' || c == b'\r');
    (lines, plain)
}

fn count_lines(bytes: &[u8]) -> u64 {
    scan(bytes).0
}

/// How many bytes of `bytes` equal `c` (memchr's vectorised count).
pub fn count_byte(bytes: &[u8], c: u8) -> usize {
    memchr::memchr_iter(c, bytes).count()
}

impl<R: Read> Splitter<R> {
    /// A splitter reading batches of about `batch_bytes`, cut into pieces of about `piece_bytes`
    /// (both at least 1; a batch is at most [`MAX_RECORD_BYTES`]).
    pub fn new(reader: R, batch_bytes: usize, piece_bytes: usize) -> Splitter<R> {
        Splitter {
            reader,
            carry: Vec::new(),
            spare: Vec::new(),
            batch_bytes: batch_bytes.clamp(1, MAX_RECORD_BYTES),
            piece_bytes: piece_bytes.max(1),
            max_record: MAX_RECORD_BYTES,
            next_line: 1,
            eof: false,
            hasher: Sha256::new(),
            bytes_read: 0,
        }
    }

    /// The same splitter with another record limit [bytes, line end excluded]; must be ≥ 1,
    /// default [`MAX_RECORD_BYTES`]. Batches are cut to at most the limit, so that every
    /// record longer than it is refused, wherever it starts.
    pub fn with_max_record(mut self, max_record: usize) -> Splitter<R> {
        self.max_record = max_record.max(1);
        self.batch_bytes = self.batch_bytes.min(self.max_record);
        self
    }

    /// Bytes read from the input so far.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// The SHA-256 of everything read, as lowercase hex (call after the last batch).
    pub fn sha256_hex(&self) -> String {
        let digest = self.hasher.clone().finalize();
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Gives back a batch's buffer for reuse.
    pub fn recycle(&mut self, batch: Batch) {
        self.spare = batch.bytes;
    }

    /// The next read target after `target` when the record starting at `start` of the buffer
    /// has no end yet: twice as much, but no more than is needed to tell that the record is
    /// longer than the limit.
    fn grow(&self, target: usize, start: usize) -> usize {
        target
            .saturating_mul(2)
            .min(start.saturating_add(self.max_record).saturating_add(1))
    }

    /// Reads until `buf` holds at least `target` bytes or the input ends.
    fn fill(&mut self, buf: &mut Vec<u8>, target: usize) -> std::io::Result<()> {
        if buf.capacity() < target {
            // Exactly what is asked for, never a doubling past it.
            buf.reserve_exact(target - buf.len());
        }
        while !self.eof && buf.len() < target {
            let start = buf.len();
            let want = (target - start) as u64;
            let got = loop {
                match (&mut self.reader).take(want).read_to_end(buf) {
                    Ok(n) => break n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => return Err(e),
                }
            };
            self.hasher.update(&buf[start..]);
            self.bytes_read += got as u64;
            if got == 0 {
                self.eof = true;
            }
        }
        Ok(())
    }

    fn too_long(&self, line: u64) -> SplitError {
        SplitError::RecordTooLong {
            line,
            limit: self.max_record,
        }
    }

    /// The header record's bytes (a leading UTF-8 BOM removed) and its line number (1);
    /// `None` if the input is empty. Must be called before [`Splitter::next_batch`].
    pub fn header(&mut self) -> Result<Option<(Vec<u8>, u64)>, SplitError> {
        let mut buf = std::mem::take(&mut self.carry);
        let mut target = self.batch_bytes;
        loop {
            self.fill(&mut buf, target)?;
            let skip = if buf.starts_with(BOM) { BOM.len() } else { 0 };
            let end = match record_end(&buf, skip, skip, true) {
                Some(e) => e,
                None if buf.len() - skip > self.max_record => return Err(self.too_long(1)),
                None if self.eof => buf.len(),
                None => {
                    target = self.grow(target, skip);
                    continue;
                }
            };
            let header = buf[skip..end].to_vec();
            if header.iter().all(|c| c.is_ascii_whitespace()) && self.eof && end == buf.len() {
                return Ok(None);
            }
            self.next_line += count_lines(&header);
            buf.drain(..end);
            self.carry = buf;
            return Ok(Some((header, 1)));
        }
    }

    /// The next batch of whole records; `None` at the end of the input.
    pub fn next_batch(&mut self) -> Result<Option<Batch>, SplitError> {
        let mut buf = std::mem::take(&mut self.spare);
        buf.clear();
        buf.extend_from_slice(&self.carry);
        self.carry.clear();
        let mut target = self.batch_bytes;
        loop {
            self.fill(&mut buf, target)?;
            if buf.is_empty() {
                return Ok(None);
            }
            let mut pieces = Vec::new();
            let mut start = 0;
            let quotes = buf.contains(&b'"');
            let mut line = self.next_line;
            while start < buf.len() {
                let tentative = start + self.piece_bytes;
                let found = if tentative < buf.len() {
                    record_end(&buf, start, tentative, quotes)
                } else {
                    None
                };
                let end = match found {
                    Some(e) => e,
                    None if self.eof => {
                        // The rest is the last piece; only a grown buffer can hold a last
                        // record longer than the limit.
                        if buf.len() - start > self.max_record {
                            let last = last_record_end(&buf, start, quotes).unwrap_or(start);
                            if buf.len() - last > self.max_record {
                                return Err(self.too_long(line + count_lines(&buf[start..last])));
                            }
                        }
                        buf.len()
                    }
                    // The first piece takes the whole records there are; the tail of a
                    // later one waits for the next batch.
                    None if pieces.is_empty() => match last_record_end(&buf, start, quotes) {
                        Some(e) => e,
                        None => break,
                    },
                    None => break,
                };
                let (lines, plain) = scan(&buf[start..end]);
                pieces.push(Piece {
                    range: start..end,
                    first_line: line,
                    plain,
                });
                line += lines;
                start = end;
            }
            if pieces.is_empty() {
                // Not one record end: the record starting the batch is longer than the batch.
                if buf.len() > self.max_record {
                    return Err(self.too_long(self.next_line));
                }
                target = self.grow(target, 0);
                continue;
            }
            self.carry.extend_from_slice(&buf[start..]);
            buf.truncate(start);
            self.next_line = line;
            return Ok(Some(Batch { bytes: buf, pieces }));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(text: &str, batch: usize, piece: usize) -> (Vec<u8>, Vec<(String, u64)>) {
        let mut s = Splitter::new(text.as_bytes(), batch, piece);
        let (h, _) = s.header().unwrap().unwrap();
        let mut out = Vec::new();
        while let Some(b) = s.next_batch().unwrap() {
            for p in &b.pieces {
                out.push((
                    String::from_utf8(b.bytes[p.range.clone()].to_vec()).unwrap(),
                    p.first_line,
                ));
            }
            s.recycle(b);
        }
        (h, out)
    }

    #[test]
    fn pieces_are_whole_records_with_their_lines() {
        let text = "a,b\n1,2\n3,\"x\ny\"\n5,6\n7,8";
        for batch in 1..30 {
            for piece in 1..12 {
                let (h, pieces) = split(text, batch, piece);
                assert_eq!(h, b"a,b\n");
                let joined: String = pieces.iter().map(|p| p.0.as_str()).collect();
                assert_eq!(
                    joined, "1,2\n3,\"x\ny\"\n5,6\n7,8",
                    "batch {batch} piece {piece}"
                );
                for (p, line) in &pieces {
                    let before = text.find(p.as_str()).unwrap();
                    assert_eq!(*line, 1 + text[..before].matches('\n').count() as u64);
                    assert!(p.ends_with('\n') || p.ends_with('8'));
                    assert_eq!(p.matches('"').count() % 2, 0, "{p:?}");
                }
            }
        }
    }

    #[test]
    fn scan_counts_lines_and_finds_quotes_and_carriage_returns() {
        for n in [0usize, 5, 8, 9, 64, 100] {
            let text: Vec<u8> = (0..n)
                .map(|i| if i % 3 == 0 { b'\n' } else { b'7' })
                .collect();
            assert_eq!(
                scan(&text),
                (text.iter().filter(|&&c| c == b'\n').count() as u64, true)
            );
            for special in [b'"', b'\r'] {
                for at in 0..n {
                    let mut t = text.clone();
                    t[at] = special;
                    assert!(!scan(&t).1, "{n} {at}");
                }
            }
        }
    }

    #[test]
    fn split_line_equals_split_at_commas() {
        let text = b"a,bb,,ccc,dddddddddd,e\n\n1,22,333\nlast,x";
        let mut start = 0;
        let mut lines = Vec::new();
        while start < text.len() {
            let mut f = Vec::new();
            start = split_line(text, start, &mut f);
            lines.push(
                f.iter()
                    .map(|x| String::from_utf8(x.to_vec()).unwrap())
                    .collect::<Vec<_>>()
                    .join("|"),
            );
        }
        assert_eq!(lines, ["a|bb||ccc|dddddddddd|e", "", "1|22|333", "last|x"]);
    }

    #[test]
    fn byte_counts() {
        let text: Vec<u8> = (0..20_000u32)
            .map(|i| if i % 7 == 0 { b'\n' } else { b'x' })
            .collect();
        for end in [0, 1, 31, 32, 33, 8160, 8161, 20_000] {
            let want = text[..end].iter().filter(|&&c| c == b'\n').count();
            assert_eq!(count_byte(&text[..end], b'\n'), want);
        }
    }

    #[test]
    fn bom_and_empty_input() {
        let (h, _) = split("\u{feff}a,b\r\n1,2\r\n", 64, 64);
        assert_eq!(h, b"a,b\r\n");
        assert!(Splitter::new(&b""[..], 8, 8).header().unwrap().is_none());
        let mut s = Splitter::new(&b"a,b"[..], 8, 8);
        assert_eq!(s.header().unwrap().unwrap().0, b"a,b");
        assert!(s.next_batch().unwrap().is_none());
        // printf 'a,b' | sha256sum
        assert_eq!(
            s.sha256_hex(),
            "1eb7c54d52831bbfe8942af0b1c56b7409523a59ed6ca99c1174fef7eb32c1b5"
        );
    }
    /// The bytes handed out (header and batches) when `text` is split with the given limit,
    /// or the line of the record that is too long.
    fn split_limited(text: &[u8], batch: usize, piece: usize, limit: usize) -> Result<usize, u64> {
        let mut s = Splitter::new(text, batch, piece).with_max_record(limit);
        let check = |r: SplitError| match r {
            SplitError::RecordTooLong { line, limit: l } => {
                assert_eq!(l, limit);
                line
            }
            SplitError::Io(e) => panic!("{e}"),
        };
        let Some((header, _)) = s.header().map_err(check)? else {
            return Ok(0);
        };
        let mut bytes = header.len();
        while let Some(b) = s.next_batch().map_err(check)? {
            bytes += b.bytes.len();
            assert!(b.bytes.len() <= limit + 1, "{}", b.bytes.len());
            s.recycle(b);
        }
        Ok(bytes)
    }

    #[test]
    fn records_up_to_the_limit_pass_and_longer_ones_name_their_line() {
        let limit = 16;
        let x = |n: usize| "x".repeat(n);
        for batch in [1, 3, 8, 16, 64] {
            for piece in [1, 5, 100] {
                for (last, want) in [
                    // (line 3 and what follows it, the line refused)
                    (format!("{}\n3,4\n", x(16)), None),
                    (format!("{}\n3,4\n", x(17)), Some(3)),
                    (x(16), None),
                    (x(17), Some(3)),
                    (format!("\"{}\"\n3,4\n", x(14)), None),
                    (format!("\"{}\nab\n3,4\n", x(12)), Some(3)),
                ] {
                    let text = format!("a,b\n1,2\n{last}");
                    let got = split_limited(text.as_bytes(), batch, piece, limit);
                    assert_eq!(
                        got,
                        want.map_or(Ok(text.len()), Err),
                        "{text:?} batch {batch} piece {piece}"
                    );
                }
                let header = format!("{}\n1,2\n", x(17));
                assert_eq!(
                    split_limited(header.as_bytes(), batch, piece, limit),
                    Err(1)
                );
                let bom = format!("\u{feff}{}\n1,2\n", x(16));
                assert_eq!(
                    split_limited(bom.as_bytes(), batch, piece, limit),
                    Ok(bom.len() - BOM.len())
                );
            }
        }
    }

    #[test]
    fn the_limit_is_per_record_not_per_file() {
        let text: String = (0..5000).map(|i| format!("{i},{}\n", i * 7)).collect();
        for (batch, piece) in [(16, 4), (64, 16), (1000, 1000)] {
            assert_eq!(
                split_limited(text.as_bytes(), batch, piece, 16),
                Ok(text.len())
            );
        }
    }

    #[test]
    fn too_long_records_are_one_line_errors() {
        let e = SplitError::RecordTooLong {
            line: 2,
            limit: MAX_RECORD_BYTES,
        }
        .into_fits("cohort.csv");
        assert_eq!(
            e.to_string(),
            "cohort.csv: line 2: a record longer than 16 MiB (the limit for one row): no line end in its first 16777217 bytes; is this a CSV file (an unclosed double quote also makes one long record)?"
        );
        assert!(e.is_bad_input());
        let e = SplitError::RecordTooLong {
            line: 1,
            limit: 100,
        }
        .into_fits("c.csv");
        assert!(e
            .to_string()
            .starts_with("c.csv: line 1: a record longer than 100 bytes "));
    }
}
