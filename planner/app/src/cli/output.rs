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

/// A new temporary file in the folder of `path` (so that the final rename is atomic), named
/// after it and hidden; removed when dropped unpersisted.
fn temp_beside(path: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    tempfile::Builder::new()
        .prefix(&format!(".{name}.tmp-"))
        .tempfile_in(folder_of(path))
}

/// Syncs `tmp` and moves it to `path`: over an existing file only if `replace` (the user's
/// `--force`), otherwise refusing to replace one that appeared since the check.
fn persist(tmp: tempfile::NamedTempFile, path: &Path, replace: bool) -> std::io::Result<()> {
    tmp.as_file().sync_all()?;
    let done = if replace {
        tmp.persist(path)
    } else {
        tmp.persist_noclobber(path)
    };
    done.map(drop).map_err(|e| e.error)
}

/// Writes `bytes` to a temporary file beside `path`, then moves it to `path` (replacing a file
/// there only if `replace`).
pub fn write_atomic(path: &Path, bytes: &[u8], replace: bool) -> anyhow::Result<()> {
    (|| {
        let mut tmp = temp_beside(path)?;
        tmp.write_all(bytes)?;
        persist(tmp, path, replace)
    })()
    .with_context(|| format!("cannot write {}", path.display()))
}

/// Degrees with two decimals, for tables.
pub fn deg(x: f64) -> String {
    format!("{:.2}", x.to_degrees())
}

/// A CSV file being written: rows go to a temporary file beside `path`, which becomes `path`
/// only on [`PendingCsv::commit`]; dropped uncommitted, the temporary file is removed.
pub struct PendingCsv {
    path: PathBuf,
    replace: bool,
    writer: csv::Writer<std::io::BufWriter<tempfile::NamedTempFile>>,
}

impl PendingCsv {
    /// Starts writing `path` (flexible: rows may differ in length); `replace` lets the commit
    /// replace an existing file (the user's `--force`).
    pub fn create(path: &Path, replace: bool) -> anyhow::Result<PendingCsv> {
        let tmp = temp_beside(path).with_context(|| format!("cannot write {}", path.display()))?;
        let writer = csv::WriterBuilder::new()
            .flexible(true)
            .from_writer(std::io::BufWriter::new(tmp));
        Ok(PendingCsv {
            path: path.to_path_buf(),
            replace,
            writer,
        })
    }

    /// Writes one record.
    pub fn write<I, T>(&mut self, record: I) -> anyhow::Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.writer
            .write_record(record)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Flushes, syncs and moves the temporary file to the final path.
    pub fn commit(self) -> anyhow::Result<()> {
        let (path, replace) = (self.path, self.replace);
        (|| -> std::io::Result<()> {
            let tmp = self
                .writer
                .into_inner()
                .map_err(|e| e.into_error())?
                .into_inner()
                .map_err(|e| e.into_error())?;
            persist(tmp, &path, replace)
        })()
        .with_context(|| format!("cannot write {}", path.display()))
    }
}
