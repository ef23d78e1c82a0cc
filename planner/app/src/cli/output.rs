//! The one output layer: every file a command writes goes through [`Files`]. It never replaces
//! an input (even with `--force`), refuses two outputs on one path, replaces only regular files
//! and only with `--force`, and writes each file whole (a temporary file beside it; all of a
//! run's files renamed together at the end). Temporary files are removed on SIGINT, SIGTERM
//! and SIGHUP ([`remove_temporaries_on_signals`]). Every CSV cell is [`spreadsheet_safe`].

use std::cell::RefCell;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;

use super::BadInput;

/// The temporary files not yet renamed into place: what a signal must remove.
static TEMPORARIES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// The files one command reads and writes, checked against each other before anything is
/// written. Inputs are named first ([`Files::new`]); each output is checked as it is named.
/// Outputs are written to temporary files and staged; [`Files::commit`] renames them all at
/// the end, so that a run that fails part-way leaves no output at all.
pub struct Files {
    force: bool,
    inputs: Vec<(String, PathBuf)>,
    outputs: Vec<(String, PathBuf)>,
    staged: RefCell<Vec<(Temporary, PathBuf)>>,
}

impl Files {
    /// The outputs of a command that reads `inputs` (flag, path); `force` is the user's
    /// `--force`: existing regular files may be replaced, inputs never.
    pub fn new(force: bool, inputs: &[(&str, Option<&Path>)]) -> Files {
        Files {
            force,
            inputs: inputs
                .iter()
                .filter_map(|(flag, p)| Some((flag.to_string(), (*p)?.to_path_buf())))
                .collect(),
            outputs: Vec::new(),
            staged: RefCell::new(Vec::new()),
        }
    }

    /// Names a file the command will write (`flag` names it in messages: the flag, or the
    /// file's role when it is a default path): refused if it is an input, another output, an
    /// existing file without `--force`, or anything but a regular file.
    pub fn output(&mut self, flag: &str, path: &Path) -> anyhow::Result<()> {
        self.claim(flag, path)?;
        replaceable(flag, path)?;
        if path.symlink_metadata().is_ok() && !self.force {
            return Err(BadInput(format!(
                "{flag} {} already exists: choose another path or pass --force to replace it",
                path.display()
            ))
            .into());
        }
        Ok(())
    }

    /// Names a file the command writes only if it has something to put in it (a rejects
    /// file): whatever is there blocks nothing now; when the run writes it, [`Files::csv`]
    /// refuses anything but a regular file, and the commit refuses an existing one without
    /// `--force`.
    pub fn output_if_needed(&mut self, flag: &str, path: &Path) -> anyhow::Result<()> {
        self.claim(flag, path)
    }

    /// The checks every output passes: not an input, not another output.
    fn claim(&mut self, flag: &str, path: &Path) -> anyhow::Result<()> {
        let shown = path.display();
        if let Some((input, _)) = self.inputs.iter().find(|(_, p)| same_file(p, path)) {
            return Err(BadInput(format!(
                "{flag} {shown} is the {input} file: choose another path (an input is never overwritten, even with --force)"
            ))
            .into());
        }
        if let Some((other, _)) = self.outputs.iter().find(|(_, p)| same_file(p, path)) {
            return Err(BadInput(format!(
                "{flag} {shown} is also the {other} file: choose another path"
            ))
            .into());
        }
        self.outputs.push((flag.to_string(), path.to_path_buf()));
        Ok(())
    }

    /// The flag that named `path` (for messages).
    fn flag_of(&self, path: &Path) -> &str {
        self.outputs
            .iter()
            .find(|(_, p)| p == path)
            .map_or("output", |(f, _)| f.as_str())
    }

    /// Writes `bytes` for the output `path` to a temporary file beside it, staged for
    /// [`Files::commit`].
    pub fn write(&self, path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
        let mut tmp = Temporary::beside(path).map_err(|e| self.write_error(path, e))?;
        tmp.write_all(bytes)
            .and_then(|_| tmp.sync())
            .map_err(|e| self.write_error(path, e))?;
        self.staged.borrow_mut().push((tmp, path.to_path_buf()));
        Ok(())
    }

    /// Starts writing the CSV output `path`; [`Files::finish_csv`] stages it.
    pub fn csv(&self, path: &Path) -> anyhow::Result<PendingCsv> {
        let flag = self.flag_of(path).to_string();
        replaceable(&flag, path)?;
        let tmp = Temporary::beside(path).map_err(|e| self.write_error(path, e))?;
        Ok(PendingCsv {
            flag,
            path: path.to_path_buf(),
            writer: csv::WriterBuilder::new()
                .flexible(true)
                .from_writer(std::io::BufWriter::new(tmp)),
        })
    }

    /// Flushes and syncs a CSV output and stages it for [`Files::commit`].
    pub fn finish_csv(&self, csv: PendingCsv) -> anyhow::Result<()> {
        let PendingCsv { flag, path, writer } = csv;
        let tmp = (|| -> std::io::Result<Temporary> {
            let tmp = writer
                .into_inner()
                .map_err(|e| e.into_error())?
                .into_inner()
                .map_err(|e| e.into_error())?;
            tmp.sync()?;
            Ok(tmp)
        })()
        .map_err(|e| write_error(&flag, &path, e))?;
        self.staged.borrow_mut().push((tmp, path));
        Ok(())
    }

    /// Renames every staged output into place, in the order staged: over an existing file
    /// only with `--force` (keeping that file's permissions), otherwise refusing one that
    /// appeared since the check.
    pub fn commit(&self) -> anyhow::Result<()> {
        for (tmp, path) in self.staged.borrow_mut().drain(..) {
            tmp.persist(&path, self.force)
                .map_err(|e| self.write_error(&path, e))?;
        }
        Ok(())
    }

    /// Removes a rejects file that an earlier run left when this run, with `--force`,
    /// replaced the other outputs and rejected nothing (it would now mislead); without
    /// `--force`, or when it is not a regular file, it is kept, with a note.
    pub fn stale(&self, path: &Path) -> anyhow::Result<()> {
        let Ok(meta) = path.symlink_metadata() else {
            return Ok(());
        };
        if self.force && meta.file_type().is_file() {
            std::fs::remove_file(path)
                .with_context(|| format!("cannot remove the stale {}", path.display()))
        } else {
            tell!(
                "note: {} is from an earlier run: this run rejected no rows",
                path.display()
            );
            Ok(())
        }
    }

    fn write_error(&self, path: &Path, e: std::io::Error) -> anyhow::Error {
        write_error(self.flag_of(path), path, e)
    }
}

/// Refuses an output path that exists and is not a regular file (a link, a folder, a device):
/// only regular files are ever replaced.
fn replaceable(flag: &str, path: &Path) -> anyhow::Result<()> {
    let Ok(meta) = path.symlink_metadata() else {
        return Ok(());
    };
    let kind = meta.file_type();
    if kind.is_file() {
        return Ok(());
    }
    let what = if kind.is_symlink() {
        "a symbolic link"
    } else if kind.is_dir() {
        "a folder"
    } else {
        "not a regular file (a device, a pipe or a socket)"
    };
    Err(BadInput(format!(
        "{flag} {} is {what}: only a regular file is ever replaced, choose another path",
        path.display()
    ))
    .into())
}

/// The message of a failed write: an existing file (it appeared since the check, or a
/// rejects file of an earlier run) is bad input; anything else (a full disk) is not.
fn write_error(flag: &str, path: &Path, e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::AlreadyExists {
        BadInput(format!(
            "{flag} {} already exists (from an earlier run?): choose another path or pass --force to replace it; nothing was written",
            path.display()
        ))
        .into()
    } else {
        // the operating system's words, without the temporary file's name
        let why = e.raw_os_error().map_or(e.to_string(), |code| {
            std::io::Error::from_raw_os_error(code).to_string()
        });
        anyhow::Error::msg(format!("cannot write {}: {why}", path.display()))
    }
}

/// The folder of `path` (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Whether two paths name the same file, existing or not: `x.csv` and `./x.csv`, symbolic and
/// hard links, bind mounts (files and folders are compared by device and inode).
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    let id = |m: std::fs::Metadata| (m.dev(), m.ino());
    if let (Ok(x), Ok(y)) = (a.metadata(), b.metadata()) {
        return id(x) == id(y);
    }
    // not both there yet: the same folder and the same name
    let place = |p: &Path| Some((id(folder_of(p).metadata().ok()?), p.file_name()?.to_owned()));
    match (place(a), place(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// A hidden temporary file beside its final path (so that the rename is atomic), listed in
/// [`TEMPORARIES`] until it is renamed, or dropped (and then removed).
struct Temporary {
    path: PathBuf,
    /// `None` only once renamed.
    file: Option<tempfile::NamedTempFile>,
}

impl Temporary {
    fn beside(path: &Path) -> std::io::Result<Temporary> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        // as a file the user creates: 0666 less the umask (tempfile's default is 0600)
        let file = tempfile::Builder::new()
            .prefix(&format!(".{name}.tmp-"))
            .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
            .tempfile_in(folder_of(path))?;
        let path = file.path().to_path_buf();
        lock_temporaries().push(path.clone());
        Ok(Temporary {
            path,
            file: Some(file),
        })
    }

    fn file(&mut self) -> &mut tempfile::NamedTempFile {
        self.file
            .as_mut()
            .expect("a temporary is used only until it is renamed")
    }

    fn sync(&self) -> std::io::Result<()> {
        self.file
            .as_ref()
            .expect("a temporary is used only until it is renamed")
            .as_file()
            .sync_all()
    }

    /// Renames the (synced) file to `path`: over an existing file only if `replace`, taking
    /// over its permissions (a private file stays private), otherwise refusing one that
    /// appeared since the check. The list stays locked across the rename so that a signal
    /// cannot remove the file half-way.
    fn persist(mut self, path: &Path, replace: bool) -> std::io::Result<()> {
        let tmp = self.file.take().expect("renamed once");
        if replace {
            if let Some(old) = path
                .symlink_metadata()
                .ok()
                .filter(|m| m.file_type().is_file())
            {
                tmp.as_file().set_permissions(old.permissions())?;
            }
        }
        let mut pending = lock_temporaries();
        pending.retain(|p| *p != self.path);
        let done = if replace {
            tmp.persist(path)
        } else {
            tmp.persist_noclobber(path)
        };
        drop(pending);
        done.map(drop).map_err(|e| e.error)
    }
}

impl Write for Temporary {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file().flush()
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        lock_temporaries().retain(|p| *p != self.path);
    }
}

/// The list of temporaries, usable even if a thread panicked holding it.
fn lock_temporaries() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    TEMPORARIES.lock().unwrap_or_else(|e| e.into_inner())
}

/// On SIGINT, SIGTERM or SIGHUP: removes every temporary file not yet renamed, then exits
/// with 128 + the signal (130, 143, 129), as a shell reports a process the signal ended.
pub fn remove_temporaries_on_signals() -> std::io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            // held until exit: no rename can start after the removal
            let pending = lock_temporaries();
            for path in pending.iter() {
                let _ = std::fs::remove_file(path);
            }
            std::process::exit(128 + signal);
        }
    });
    Ok(())
}

/// A cell as a spreadsheet may safely open it: text that starts like a formula (`=`, `+`,
/// `-`, `@`, tab or carriage return, after any spaces: OWASP's CSV-injection rule) gets a
/// leading `'`; decimal numbers (`-1.5`, `+3e2`) are left as they are, but not `-inf`.
pub fn spreadsheet_safe(cell: &[u8]) -> std::borrow::Cow<'_, [u8]> {
    let start = cell.iter().position(|&b| b != b' ').unwrap_or(cell.len());
    let formula_like = matches!(
        cell.get(start),
        Some(b'=' | b'+' | b'-' | b'@' | b'\t' | b'\r')
    );
    let decimal = |s: &str| {
        let digits = s.trim_start_matches(['+', '-']);
        digits.starts_with(|c: char| c.is_ascii_digit() || c == '.') && s.parse::<f64>().is_ok()
    };
    let number = std::str::from_utf8(cell).is_ok_and(|s| decimal(s.trim()));
    if formula_like && !number {
        let mut safe = Vec::with_capacity(cell.len() + 1);
        safe.push(b'\'');
        safe.extend_from_slice(cell);
        safe.into()
    } else {
        cell.into()
    }
}

/// Degrees with two decimals, for tables.
pub fn deg(x: f64) -> String {
    format!("{:.2}", x.to_degrees())
}

/// A CSV output being written: rows go to a temporary file beside `path`, staged by
/// [`Files::finish_csv`]; dropped unfinished, the temporary file is removed. Every cell is
/// written [`spreadsheet_safe`]; rows may differ in length.
pub struct PendingCsv {
    flag: String,
    path: PathBuf,
    writer: csv::Writer<std::io::BufWriter<Temporary>>,
}

impl PendingCsv {
    /// Writes one record.
    pub fn write<I, T>(&mut self, record: I) -> anyhow::Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        let cells: Vec<T> = record.into_iter().collect();
        self.writer
            .write_record(cells.iter().map(|c| spreadsheet_safe(c.as_ref())))
            .map_err(|e| write_error(&self.flag, &self.path, e.into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formula_cells_are_quoted_and_numbers_are_not() {
        for (cell, safe) in [
            ("=1+2", "'=1+2"),
            ("+cmd", "'+cmd"),
            ("-x", "'-x"),
            ("@SUM(A1)", "'@SUM(A1)"),
            ("\tx", "'\tx"),
            ("-1.5", "-1.5"),
            ("+3", "+3"),
            ("-inf", "'-inf"),
            ("+infinity", "'+infinity"),
            (" @x", "' @x"),
            (" -1", " -1"),
            ("p-07", "p-07"),
            ("", ""),
        ] {
            assert_eq!(spreadsheet_safe(cell.as_bytes()).as_ref(), safe.as_bytes());
        }
    }

    #[test]
    fn an_input_a_twice_named_path_and_a_link_are_refused_even_with_force() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("m.json");
        std::fs::write(&input, "{}").unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        let mut files = Files::new(true, &[("--model", Some(&input))]);
        let dotted = dir.path().join(".").join("m.json");
        let err = files.output("--svg", &dotted).unwrap_err().to_string();
        assert!(err.contains("is the --model file"), "{err}");
        let err = files.output("--out", &link).unwrap_err().to_string();
        assert!(err.contains("is the --model file"), "{err}");
        let out = dir.path().join("a.svg");
        files.output("--svg", &out).unwrap();
        let err = files.output("--csv", &out).unwrap_err().to_string();
        assert!(err.contains("is also the --svg file"), "{err}");
        let other_link = dir.path().join("other");
        std::os::unix::fs::symlink(dir.path().join("nowhere"), &other_link).unwrap();
        let err = files.output("--out", &other_link).unwrap_err().to_string();
        assert!(err.contains("a symbolic link"), "{err}");
        let err = files
            .output("--out", Path::new("/dev/null"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("not a regular file"), "{err}");
    }

    #[test]
    fn a_write_leaves_no_temporary_and_a_dropped_csv_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let mut files = Files::new(false, &[]);
        let a = dir.path().join("a.txt");
        let b = dir.path().join("b.csv");
        files.output("--a", &a).unwrap();
        files.output("--b", &b).unwrap();
        files.write(&a, b"x").unwrap();
        let mut csv = files.csv(&b).unwrap();
        csv.write(["=1+2", "-3"]).unwrap();
        drop(csv);
        // nothing appears before the commit
        assert!(!a.exists());
        files.commit().unwrap();
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.txt")]);
        let mut csv = files.csv(&b).unwrap();
        csv.write(["=1+2", "-3"]).unwrap();
        files.finish_csv(csv).unwrap();
        files.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "'=1+2,-3\n");
        files.write(&a, b"y").unwrap();
        let err = files.commit().unwrap_err().to_string();
        assert!(
            err.contains("--a") && err.contains("already exists"),
            "{err}"
        );
        assert!(lock_temporaries().is_empty());
    }

    #[test]
    fn files_not_yet_written_are_one_when_their_folders_are() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("same-folder");
        std::os::unix::fs::symlink(dir.path(), &link).unwrap();
        assert!(same_file(&dir.path().join("x.csv"), &link.join("x.csv")));
        assert!(!same_file(&dir.path().join("x.csv"), &link.join("y.csv")));
    }

    #[test]
    fn a_replaced_file_keeps_its_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("private.csv");
        std::fs::write(&a, "old").unwrap();
        std::fs::set_permissions(&a, std::fs::Permissions::from_mode(0o600)).unwrap();
        let mut files = Files::new(true, &[]);
        files.output("--out", &a).unwrap();
        files.write(&a, b"new").unwrap();
        files.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new");
        let mode = std::fs::metadata(&a).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
    }
}
