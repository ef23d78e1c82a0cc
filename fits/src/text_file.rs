//! Small text inputs (a model file, a statistics file) read with a size limit: at most one
//! byte past the limit is read, so a device or a huge file is refused, not read whole.

use std::io::Read;
use std::path::Path;

use crate::error::FitsError;

/// Why a small text file cannot be read.
#[derive(Debug)]
pub enum TextFileError {
    /// Opening or reading failed.
    Io(FitsError),
    /// It is larger than the limit.
    TooLarge,
    /// It is not UTF-8 text.
    NotText,
}

/// The text of the file at `path`, of at most `max_bytes` bytes.
pub fn read_text_file(path: &Path, max_bytes: u64) -> Result<String, TextFileError> {
    let io = |e| {
        TextFileError::Io(FitsError::Io {
            path: path.display().to_string(),
            source: e,
        })
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(io)?
        .take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(TextFileError::TooLarge);
    }
    String::from_utf8(bytes).map_err(|_| TextFileError::NotText)
}
