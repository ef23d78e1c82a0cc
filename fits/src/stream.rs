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
}

/// Reads a CSV stream batch by batch, hashing every byte (SHA-256) as it is read.
pub struct Splitter<R> {
    reader: R,
    buf: Vec<u8>,
    batch_bytes: usize,
    piece_bytes: usize,
    consumed: usize,
    next_line: u64,
    eof: bool,
    hasher: Sha256,
    bytes_read: u64,
}

const BOM: &[u8] = b"\xEF\xBB\xBF";

impl<R: Read> Splitter<R> {
    /// A splitter reading batches of about `batch_bytes`, cut into pieces of about `piece_bytes`.
    pub fn new(reader: R, batch_bytes: usize, piece_bytes: usize) -> Splitter<R> {
        Splitter {
            reader,
            buf: Vec::new(),
            batch_bytes: batch_bytes.max(1),
            piece_bytes: piece_bytes.max(1),
            consumed: 0,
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

    fn fill(&mut self) -> std::io::Result<()> {
        self.buf.drain(..self.consumed);
        self.consumed = 0;
        while !self.eof && self.buf.len() < self.batch_bytes {
            let start = self.buf.len();
            self.buf.resize(self.batch_bytes.max(start + 1), 0);
            let got = loop {
                match self.reader.read(&mut self.buf[start..]) {
                    Ok(n) => break n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => {
                        self.buf.truncate(start);
                        return Err(e);
                    }
                }
            };
            self.buf.truncate(start + got);
            self.hasher.update(&self.buf[start..]);
            self.bytes_read += got as u64;
            if got == 0 {
                self.eof = true;
            }
        }
        Ok(())
    }

    /// The end (exclusive) of the record starting at `start`, i.e. one past its newline outside
    /// quotes, searching from `from` ≥ `start`; `None` if the buffer ends first.
    fn record_end(&self, start: usize, from: usize) -> Option<usize> {
        let mut open = self.buf[start..from].iter().filter(|&&c| c == b'"').count() % 2 == 1;
        for (i, &c) in self.buf[from..].iter().enumerate() {
            match c {
                b'"' => open = !open,
                b'\n' if !open => return Some(from + i + 1),
                _ => {}
            }
        }
        None
    }

    /// The header record's bytes (a leading UTF-8 BOM removed) and its line number (1);
    /// `None` if the input is empty. Must be called before [`Splitter::next_batch`].
    pub fn header(&mut self) -> std::io::Result<Option<(Vec<u8>, u64)>> {
        loop {
            self.fill()?;
            let skip = if self.buf.starts_with(BOM) {
                BOM.len()
            } else {
                0
            };
            let end = match self.record_end(skip, skip) {
                Some(e) => e,
                None if self.eof => self.buf.len(),
                None => {
                    self.batch_bytes *= 2;
                    continue;
                }
            };
            let header = self.buf[skip..end].to_vec();
            if header.iter().all(|c| c.is_ascii_whitespace()) && self.eof && end == self.buf.len() {
                return Ok(None);
            }
            self.consumed = end;
            self.next_line += header.iter().filter(|&&c| c == b'\n').count() as u64;
            return Ok(Some((header, 1)));
        }
    }

    /// The next batch: its bytes and its pieces; `None` at the end of the input.
    pub fn next_batch(&mut self) -> std::io::Result<Option<(&[u8], Vec<Piece>)>> {
        loop {
            self.fill()?;
            if self.buf.is_empty() {
                return Ok(None);
            }
            let mut pieces = Vec::new();
            let mut start = 0;
            let mut line = self.next_line;
            while start < self.buf.len() {
                let tentative = start + self.piece_bytes;
                let end = if tentative >= self.buf.len() {
                    if self.eof {
                        self.buf.len()
                    } else {
                        match self.record_end(start, start) {
                            // Keep the tail for the next batch unless it is all we have.
                            Some(e) if pieces.is_empty() => e,
                            _ => break,
                        }
                    }
                } else {
                    match self.record_end(start, tentative) {
                        Some(e) => e,
                        None if self.eof => self.buf.len(),
                        None => break,
                    }
                };
                pieces.push(Piece {
                    range: start..end,
                    first_line: line,
                });
                line += self.buf[start..end].iter().filter(|&&c| c == b'\n').count() as u64;
                start = end;
            }
            if pieces.is_empty() {
                // One record longer than the batch: read more.
                self.batch_bytes *= 2;
                continue;
            }
            self.consumed = start;
            self.next_line = line;
            return Ok(Some((&self.buf[..start], pieces)));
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
        while let Some((bytes, pieces)) = s.next_batch().unwrap() {
            for p in pieces {
                out.push((
                    String::from_utf8(bytes[p.range].to_vec()).unwrap(),
                    p.first_line,
                ));
            }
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
