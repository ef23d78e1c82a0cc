//! Cutting a CSV stream into record-aligned pieces that can be parsed in parallel.
//!
//! The input is read in batches of about `batch_bytes`; each batch is cut into pieces of about
//! `piece_bytes` at record boundaries — a newline outside double quotes (CSV escapes a quote as
//! `""`, which leaves the quote parity unchanged, so the parity since the start of the file
//! tells whether a newline ends a record). A partial record at the end of a batch is carried
//! into the next one. Memory is bounded by the batch size, whatever the file's size. Each piece
//! knows the physical line it starts on, so errors name the line of the file.

use std::io::Read;
use std::ops::Range;

use sha2::{Digest, Sha256};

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

/// Reads a CSV stream batch by batch, hashing every byte (SHA-256) as it is read.
pub struct Splitter<R> {
    reader: R,
    /// Bytes read but not yet handed out (a partial record, or the header's batch).
    carry: Vec<u8>,
    spare: Vec<u8>,
    batch_bytes: usize,
    piece_bytes: usize,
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
        return buf[from..]
            .iter()
            .position(|&c| c == b'\n')
            .map(|i| from + i + 1);
    }
    let mut open = count_byte(&buf[start..from], b'"') % 2 == 1;
    for (i, &c) in buf[from..].iter().enumerate() {
        match c {
            b'"' => open = !open,
            b'\n' if !open => return Some(from + i + 1),
            _ => {}
        }
    }
    None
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

/// How many bytes of `bytes` equal `c` (eight at a time: SWAR zero-byte count).
pub fn count_byte(bytes: &[u8], c: u8) -> usize {
    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    let pattern = u64::from_ne_bytes([c; 8]);
    let mut words = bytes.chunks_exact(8);
    let mut total = 0usize;
    for w in &mut words {
        let x = u64::from_ne_bytes(w.try_into().expect("8 bytes")) ^ pattern;
        // High bit of each byte set iff that byte of x is non-zero, i.e. differs from c.
        let nonzero = ((x & LOW7).wrapping_add(LOW7) | x) & !LOW7;
        total += 8 - nonzero.count_ones() as usize;
    }
    total + words.remainder().iter().filter(|&&b| b == c).count()
}

impl<R: Read> Splitter<R> {
    /// A splitter reading batches of about `batch_bytes`, cut into pieces of about `piece_bytes`.
    pub fn new(reader: R, batch_bytes: usize, piece_bytes: usize) -> Splitter<R> {
        Splitter {
            reader,
            carry: Vec::new(),
            spare: Vec::new(),
            batch_bytes: batch_bytes.max(1),
            piece_bytes: piece_bytes.max(1),
            next_line: 1,
            eof: false,
            hasher: Sha256::new(),
            bytes_read: 0,
        }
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

    /// Reads until `buf` holds at least `target` bytes or the input ends.
    fn fill(&mut self, buf: &mut Vec<u8>, target: usize) -> std::io::Result<()> {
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

    /// The header record's bytes (a leading UTF-8 BOM removed) and its line number (1);
    /// `None` if the input is empty. Must be called before [`Splitter::next_batch`].
    pub fn header(&mut self) -> std::io::Result<Option<(Vec<u8>, u64)>> {
        let mut buf = std::mem::take(&mut self.carry);
        let mut target = self.batch_bytes;
        loop {
            self.fill(&mut buf, target)?;
            let skip = if buf.starts_with(BOM) { BOM.len() } else { 0 };
            let end = match record_end(&buf, skip, skip, true) {
                Some(e) => e,
                None if self.eof => buf.len(),
                None => {
                    target *= 2;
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
    pub fn next_batch(&mut self) -> std::io::Result<Option<Batch>> {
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
                let end = if tentative >= buf.len() {
                    if self.eof {
                        buf.len()
                    } else {
                        match record_end(&buf, start, start, quotes) {
                            // Keep the tail for the next batch unless it is all we have.
                            Some(e) if pieces.is_empty() => e,
                            _ => break,
                        }
                    }
                } else {
                    match record_end(&buf, start, tentative, quotes) {
                        Some(e) => e,
                        None if self.eof => buf.len(),
                        None => break,
                    }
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
                // One record longer than the batch: read more.
                target *= 2;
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
}
