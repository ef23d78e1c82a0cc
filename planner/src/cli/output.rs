//! Writing outputs safely: never over a file the user has, always whole (temporary + rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use super::BadInput;

/// Refuses an output path that already exists, unless `force`.
pub fn check_new_output(flag: &str, path: &Path, force: bool) -> anyhow::Result<()> {
    if path.exists() && !force {
        return Err(BadInput(format!(
            "{flag} = {} already exists: choose another path or pass --force to replace it",
            path.display()
        ))
        .into());
    }
    Ok(())
}

/// A temporary path in the same folder as `path` (so that the final rename is atomic).
pub fn temp_beside(path: &Path) -> PathBuf {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `bytes` to a temporary file beside `path`, then renames it over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = temp_beside(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Degrees with two decimals, for tables.
pub fn deg(x: f64) -> String {
    format!("{:.2}", x.to_degrees())
}

/// A CSV file being written: rows go to a temporary file beside `path`, which replaces `path`
/// only on [`PendingCsv::commit`]; dropped uncommitted, the temporary file is removed.
pub struct PendingCsv {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<csv::Writer<std::io::BufWriter<std::fs::File>>>,
}

impl PendingCsv {
    /// Starts writing `path` (flexible: rows may differ in length).
    pub fn create(path: &Path) -> anyhow::Result<PendingCsv> {
        let tmp = temp_beside(path);
        let file = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot write {}", path.display()))?;
        let writer = csv::WriterBuilder::new()
            .flexible(true)
            .from_writer(std::io::BufWriter::new(file));
        Ok(PendingCsv {
            path: path.to_path_buf(),
            tmp,
            writer: Some(writer),
        })
    }

    /// Writes one record.
    pub fn write<I, T>(&mut self, record: I) -> anyhow::Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let w = self
            .writer
            .as_mut()
            .expect("a pending file is written until committed");
        w.write_record(record)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Flushes, syncs and renames the temporary file over the final path.
    pub fn commit(mut self) -> anyhow::Result<()> {
        let w = self.writer.take().expect("committed once");
        let result = (|| -> std::io::Result<()> {
            let file = w
                .into_inner()
                .map_err(|e| e.into_error())?
                .into_inner()
                .map_err(|e| e.into_error())?;
            file.sync_all()?;
            std::fs::rename(&self.tmp, &self.path)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        result.with_context(|| format!("cannot write {}", self.path.display()))
    }
}

impl Drop for PendingCsv {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
