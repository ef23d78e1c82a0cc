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

/// The folder of `path` (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Whether two paths name the same file, existing or not (`x.csv` and `./x.csv`, links).
pub fn same_file(a: &Path, b: &Path) -> bool {
    let resolve = |p: &Path| {
        p.canonicalize().ok().or_else(|| {
            let dir = folder_of(p).canonicalize().ok()?;
            Some(dir.join(p.file_name()?))
        })
    };
    match (resolve(a), resolve(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Removes a rejects file left by an earlier run when `force` let this run replace its
/// outputs and this run rejected nothing (without `force` it cannot exist: it was refused).
pub fn remove_stale(rejects: &Path, force: bool) -> anyhow::Result<()> {
    if force && rejects.exists() {
        std::fs::remove_file(rejects)
            .with_context(|| format!("cannot remove the stale {}", rejects.display()))?;
    }
    Ok(())
}

/// A fresh temporary path in the same folder as `path` (so that the final rename is atomic);
/// unique within the process, so that two outputs never share one.
fn temp_beside(path: &Path) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    folder_of(path).join(format!(".{name}.tmp-{}-{k}", std::process::id()))
}

/// Creates `tmp`, refusing to open a file that already exists.
fn create_new(tmp: &Path) -> std::io::Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)
}

/// Writes `bytes` to a temporary file beside `path`, then renames it over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = temp_beside(path);
    let result = (|| {
        let mut f = create_new(&tmp)?;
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
        let file = create_new(&tmp).with_context(|| format!("cannot write {}", path.display()))?;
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
