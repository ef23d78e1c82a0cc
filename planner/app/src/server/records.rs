//! Patient records in one SQLite file: patients, their measurements, stored plans, the error
//! models they used, accounts, sessions and the audit trail (schema: [`super::migrations`]).
//!
//! The file is opened in WAL mode (readers never wait for the writer), with foreign keys on
//! and a busy timeout, so concurrent requests queue for the write lock instead of failing.
//! Every write is one transaction: a killed process leaves the last committed state.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use rusqlite::{params, Connection, OptionalExtension, TransactionBehavior};
use serde::Serialize;

use super::migrations::MIGRATIONS;

/// A failure of the records.
#[derive(Debug)]
pub enum RecordError {
    /// Nothing with that id.
    NotFound(String),
    /// The write would break a rule of the records (a pseudonym used twice).
    Conflict(String),
    /// SQLite failed.
    Sql(rusqlite::Error),
}

impl std::fmt::Display for RecordError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RecordError::NotFound(s) | RecordError::Conflict(s) => f.write_str(s),
            RecordError::Sql(e) => write!(f, "the records failed: {e}"),
        }
    }
}

impl std::error::Error for RecordError {}

impl From<rusqlite::Error> for RecordError {
    fn from(e: rusqlite::Error) -> Self {
        RecordError::Sql(e)
    }
}

/// Result of a records operation.
pub type Result<T> = std::result::Result<T, RecordError>;

/// The records file: one connection that writes, behind a lock (SQLite has one writer at a
/// time, and its busy handler polls: under load a writer can starve, a queue cannot), and a
/// few idle connections that read.
pub struct Db {
    path: PathBuf,
    writer: Mutex<Connection>,
    idle: Mutex<Vec<Connection>>,
}

/// SQL for "now" as an RFC 3339 UTC time with milliseconds.
const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

/// The schema version this binary writes.
pub fn schema_version() -> i64 {
    MIGRATIONS.len() as i64
}

fn connect(path: &Path) -> Result<Connection> {
    let conn = Connection::open(path)?;
    conn.busy_timeout(Duration::from_secs(10))?;
    conn.pragma_update(None, "foreign_keys", true)?;
    conn.pragma_update(None, "synchronous", "FULL")?;
    Ok(conn)
}

impl Db {
    /// Opens (creating it if missing) the records file at `path` and brings its schema up to
    /// date; a file written by a newer rehabplan is refused, never downgraded.
    pub fn open(path: &Path) -> Result<Db> {
        let mut conn = connect(path)?;
        let mode: String = conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(RecordError::Conflict(format!(
                "{}: cannot use write-ahead logging (journal mode {mode})",
                path.display()
            )));
        }
        let tx = conn.transaction_with_behavior(TransactionBehavior::Exclusive)?;
        let version: i64 = tx.query_row("PRAGMA user_version", [], |r| r.get(0))?;
        if version > schema_version() {
            return Err(RecordError::Conflict(format!(
                "{}: the records are of schema version {version}, made by a newer rehabplan (this one knows {})",
                path.display(),
                schema_version()
            )));
        }
        for (i, sql) in MIGRATIONS.iter().enumerate().skip(version as usize) {
            tx.execute_batch(sql)?;
            tx.pragma_update(None, "user_version", i as i64 + 1)?;
        }
        tx.commit()?;
        Ok(Db {
            path: path.to_path_buf(),
            writer: Mutex::new(conn),
            idle: Mutex::new(Vec::new()),
        })
    }

    /// The records file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Runs `f`, which writes, on the writing connection (blocking: call from a blocking
    /// thread). Writers wait for each other here, in turn.
    pub fn write<T>(&self, f: impl FnOnce(&mut Connection) -> Result<T>) -> Result<T> {
        let mut conn = self
            .writer
            .lock()
            .map_err(|_| RecordError::Conflict("a writer of the records failed".to_string()))?;
        f(&mut conn)
    }

    /// Runs `f`, which only reads, on a connection of the pool (blocking: call from a
    /// blocking thread).
    pub fn with<T>(&self, f: impl FnOnce(&mut Connection) -> Result<T>) -> Result<T> {
        let conn = self.idle.lock().map_or(None, |mut idle| idle.pop());
        let mut conn = match conn {
            Some(c) => c,
            None => connect(&self.path)?,
        };
        let out = f(&mut conn);
        if let Ok(mut idle) = self.idle.lock() {
            if idle.len() < 8 {
                idle.push(conn);
            }
        }
        out
    }

    /// Copies the records to `dest` with SQLite's online backup (consistent while the server
    /// writes). `dest` must not exist.
    pub fn backup(&self, dest: &Path) -> Result<()> {
        self.with(|conn| {
            let mut out = Connection::open(dest)?;
            let backup = rusqlite::backup::Backup::new(conn, &mut out)?;
            backup.run_to_completion(256, Duration::from_millis(5), None)?;
            Ok(())
        })
    }

    /// SQLite's integrity and foreign-key checks: an empty list when all is well.
    pub fn check(&self) -> Result<Vec<String>> {
        self.with(|conn| {
            let mut problems = Vec::new();
            let mut st = conn.prepare("PRAGMA integrity_check")?;
            for row in st.query_map([], |r| r.get::<_, String>(0))? {
                let row = row?;
                if row != "ok" {
                    problems.push(row);
                }
            }
            let mut st = conn.prepare("PRAGMA foreign_key_check")?;
            let rows = st.query_map([], |r| {
                Ok(format!(
                    "{} row {} refers to a missing {}",
                    r.get::<_, String>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, String>(2)?
                ))
            })?;
            for row in rows {
                problems.push(row?);
            }
            Ok(problems)
        })
    }
}

/// A patient's measurements (the patients file's names and units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measurements {
    /// Stature [cm].
    pub height_cm: f64,
    /// Body weight [kg].
    pub weight_kg: f64,
    /// Measured thigh length [mm], if measured.
    pub thigh_mm: Option<f64>,
    /// Measured shank length [mm], if measured.
    pub shank_mm: Option<f64>,
    /// Measured foot link [mm], if measured.
    pub foot_mm: Option<f64>,
}

impl Measurements {
    /// The measurements as `(name, text)` fields of a plan.
    pub fn fields(&self) -> Vec<(&'static str, String)> {
        let mut out = vec![
            ("height_cm", self.height_cm.to_string()),
            ("weight_kg", self.weight_kg.to_string()),
        ];
        for (name, v) in [
            ("thigh_mm", self.thigh_mm),
            ("shank_mm", self.shank_mm),
            ("foot_mm", self.foot_mm),
        ] {
            if let Some(v) = v {
                out.push((name, v.to_string()));
            }
        }
        out
    }
}

/// A patient with the latest measurements.
#[derive(Debug, Clone, Serialize)]
pub struct Patient {
    /// Row id.
    pub id: i64,
    /// The pseudonymous id the clinic uses.
    pub pseudonym: String,
    /// When and by whom the record was created.
    pub created_at: String,
    /// Who created it.
    pub created_by: String,
    /// Id of the latest measurements.
    pub measurement_id: i64,
    /// The latest measurements.
    pub measurements: Measurements,
    /// When they were recorded.
    pub measured_at: String,
    /// Number of stored plans.
    pub plans: i64,
}

/// A stored plan: what was asked, what was recommended, with what, by whom and when.
#[derive(Debug, Clone, Serialize)]
pub struct StoredPlan {
    /// Row id.
    pub plan_id: i64,
    /// The patient's row id.
    pub patient_id: i64,
    /// The measurements it was made with.
    pub measurement_id: i64,
    /// The plan it superseded, if any.
    pub supersedes: Option<i64>,
    /// Every input field (patients-file names) the plan was made from.
    pub inputs: serde_json::Map<String, serde_json::Value>,
    /// `solved`, `infeasible` or `not converged`.
    pub status: String,
    /// The dialled hip swing amplitude [deg] (none without a setting).
    pub n_deg: Option<f64>,
    /// The dialled seat distance [mm] (none without a setting).
    pub distance_mm: Option<f64>,
    /// The cycle period [s].
    pub period_s: f64,
    /// The limit set.
    pub limit_set: String,
    /// SHA-256 of the error model file.
    pub model_sha256: String,
    /// The rehabplan version that made it.
    pub binary_version: String,
    /// The plan document (as `plan --json` prints it).
    pub plan: serde_json::Value,
    /// When it was saved (RFC 3339, UTC).
    pub created_at: String,
    /// Who saved it.
    pub created_by: String,
}

/// A plan to store.
pub struct NewPlan<'a> {
    /// The patient's row id.
    pub patient_id: i64,
    /// The measurements it was made with.
    pub measurement_id: i64,
    /// Every input field.
    pub inputs: &'a serde_json::Map<String, serde_json::Value>,
    /// Status word.
    pub status: &'a str,
    /// The dialled setting, if any: n [deg], distance [mm].
    pub setting: Option<[f64; 2]>,
    /// The cycle period [s].
    pub period_s: f64,
    /// The limit set.
    pub limit_set: &'a str,
    /// SHA-256 and text of the error model file.
    pub model: (&'a str, &'a str),
    /// The plan document.
    pub report: &'a str,
    /// Who saves it.
    pub who: &'a str,
}

fn patient_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<Patient> {
    Ok(Patient {
        id: r.get(0)?,
        pseudonym: r.get(1)?,
        created_at: r.get(2)?,
        created_by: r.get(3)?,
        measurement_id: r.get(4)?,
        measurements: Measurements {
            height_cm: r.get(5)?,
            weight_kg: r.get(6)?,
            thigh_mm: r.get(7)?,
            shank_mm: r.get(8)?,
            foot_mm: r.get(9)?,
        },
        measured_at: r.get(10)?,
        plans: r.get(11)?,
    })
}

const PATIENT_SELECT: &str =
    "SELECT p.id, p.pseudonym, p.created_at, p.created_by, m.id, m.height_cm,
    m.weight_kg, m.thigh_mm, m.shank_mm, m.foot_mm, m.recorded_at,
    (SELECT count(*) FROM plans WHERE patient_id = p.id)
    FROM patients p JOIN measurements m
    ON m.id = (SELECT max(id) FROM measurements WHERE patient_id = p.id)";

fn plan_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<StoredPlan> {
    let json = |i: usize| -> rusqlite::Result<serde_json::Value> {
        let text: String = r.get(i)?;
        serde_json::from_str(&text).map_err(|e| {
            rusqlite::Error::FromSqlConversionFailure(i, rusqlite::types::Type::Text, e.into())
        })
    };
    let inputs = match json(5)? {
        serde_json::Value::Object(m) => m,
        _ => serde_json::Map::new(),
    };
    Ok(StoredPlan {
        plan_id: r.get(0)?,
        patient_id: r.get(1)?,
        measurement_id: r.get(2)?,
        supersedes: r.get(3)?,
        status: r.get(4)?,
        inputs,
        n_deg: r.get(6)?,
        distance_mm: r.get(7)?,
        period_s: r.get(8)?,
        limit_set: r.get(9)?,
        model_sha256: r.get(10)?,
        binary_version: r.get(11)?,
        plan: json(12)?,
        created_at: r.get(13)?,
        created_by: r.get(14)?,
    })
}

const PLAN_SELECT: &str = "SELECT id, patient_id, measurement_id, supersedes, status, inputs,
    n_deg, distance_mm, period_s, limit_set, model_sha256, binary_version, report, created_at,
    created_by FROM plans";

fn audit(
    conn: &Connection,
    who: &str,
    action: &str,
    patient: Option<i64>,
    plan: Option<i64>,
) -> Result<()> {
    conn.execute(
        &format!("INSERT INTO audit (at, who, action, patient_id, plan_id) VALUES ({NOW}, ?1, ?2, ?3, ?4)"),
        params![who, action, patient, plan],
    )?;
    Ok(())
}

fn insert_measurements(
    conn: &Connection,
    patient: i64,
    m: &Measurements,
    who: &str,
) -> Result<i64> {
    conn.execute(
        &format!(
            "INSERT INTO measurements (patient_id, height_cm, weight_kg, thigh_mm, shank_mm, foot_mm,
             recorded_at, recorded_by) VALUES (?1, ?2, ?3, ?4, ?5, ?6, {NOW}, ?7)"
        ),
        params![patient, m.height_cm, m.weight_kg, m.thigh_mm, m.shank_mm, m.foot_mm, who],
    )?;
    Ok(conn.last_insert_rowid())
}

/// Creates a patient with its first measurements; a pseudonym in use is a conflict.
pub fn create_patient(
    conn: &mut Connection,
    pseudonym: &str,
    m: &Measurements,
    who: &str,
) -> Result<i64> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    let taken: Option<i64> = tx
        .query_row(
            "SELECT id FROM patients WHERE lower(pseudonym) = lower(?1)",
            [pseudonym],
            |r| r.get(0),
        )
        .optional()?;
    if let Some(id) = taken {
        return Err(RecordError::Conflict(format!(
            "patient = {pseudonym:?} is taken (patient record {id}): give another pseudonymous id"
        )));
    }
    tx.execute(
        &format!("INSERT INTO patients (pseudonym, created_at, created_by) VALUES (?1, {NOW}, ?2)"),
        params![pseudonym, who],
    )?;
    let id = tx.last_insert_rowid();
    insert_measurements(&tx, id, m, who)?;
    audit(&tx, who, "created the patient", Some(id), None)?;
    tx.commit()?;
    Ok(id)
}

/// Records new measurements of a patient (the old ones stay, for the plans made with them).
pub fn record_measurements(
    conn: &mut Connection,
    patient: i64,
    m: &Measurements,
    who: &str,
) -> Result<i64> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    find_patient(&tx, patient)?;
    let id = insert_measurements(&tx, patient, m, who)?;
    audit(&tx, who, "recorded measurements", Some(patient), None)?;
    tx.commit()?;
    Ok(id)
}

fn find_patient(conn: &Connection, id: i64) -> Result<Patient> {
    conn.query_row(
        &format!("{PATIENT_SELECT} WHERE p.id = ?1"),
        [id],
        patient_row,
    )
    .optional()?
    .ok_or_else(|| RecordError::NotFound(format!("no patient record {id}")))
}

/// The patient with row id `id`.
pub fn patient(conn: &mut Connection, id: i64) -> Result<Patient> {
    find_patient(conn, id)
}

/// Patients whose pseudonym contains `query` (all when empty), by pseudonym; at most `limit`.
pub fn search_patients(conn: &mut Connection, query: &str, limit: usize) -> Result<Vec<Patient>> {
    let pattern = format!(
        "%{}%",
        query
            .replace('\\', "\\\\")
            .replace('%', "\\%")
            .replace('_', "\\_")
    );
    let mut st = conn.prepare(&format!(
        "{PATIENT_SELECT} WHERE p.pseudonym LIKE ?1 ESCAPE '\\' ORDER BY p.pseudonym LIMIT ?2"
    ))?;
    let rows = st.query_map(params![pattern, limit as i64], patient_row)?;
    Ok(rows.collect::<rusqlite::Result<_>>()?)
}

/// Stores a plan; one with a setting supersedes the patient's latest plan with a setting.
pub fn save_plan(conn: &mut Connection, p: &NewPlan<'_>) -> Result<StoredPlan> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    find_patient(&tx, p.patient_id)?;
    tx.execute(
        &format!(
            "INSERT OR IGNORE INTO error_models (sha256, body, first_used) VALUES (?1, ?2, {NOW})"
        ),
        params![p.model.0, p.model.1],
    )?;
    // a plan with no setting is kept for the record but supersedes nothing: the patient's
    // current plan stays the latest one with a setting
    let latest: Option<i64> = if p.setting.is_some() {
        tx.query_row(
            "SELECT max(id) FROM plans WHERE patient_id = ?1 AND n_deg IS NOT NULL",
            [p.patient_id],
            |r| r.get(0),
        )?
    } else {
        None
    };
    let inputs = serde_json::Value::Object(p.inputs.clone()).to_string();
    tx.execute(
        &format!(
            "INSERT INTO plans (patient_id, measurement_id, supersedes, inputs, status, n_deg,
             distance_mm, period_s, limit_set, model_sha256, binary_version, report, created_at,
             created_by) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, {NOW}, ?13)"
        ),
        params![
            p.patient_id,
            p.measurement_id,
            latest,
            inputs,
            p.status,
            p.setting.map(|s| s[0]),
            p.setting.map(|s| s[1]),
            p.period_s,
            p.limit_set,
            p.model.0,
            env!("CARGO_PKG_VERSION"),
            p.report,
            p.who
        ],
    )?;
    let id = tx.last_insert_rowid();
    audit(&tx, p.who, "saved a plan", Some(p.patient_id), Some(id))?;
    let stored = find_plan(&tx, id)?;
    tx.commit()?;
    Ok(stored)
}

fn find_plan(conn: &Connection, id: i64) -> Result<StoredPlan> {
    conn.query_row(&format!("{PLAN_SELECT} WHERE id = ?1"), [id], plan_row)
        .optional()?
        .ok_or_else(|| RecordError::NotFound(format!("no stored plan {id}")))
}

/// The stored plan `id`.
pub fn plan(conn: &mut Connection, id: i64) -> Result<StoredPlan> {
    find_plan(conn, id)
}

/// A patient's stored plans, newest first.
pub fn plans_of(conn: &mut Connection, patient: i64) -> Result<Vec<StoredPlan>> {
    find_patient(conn, patient)?;
    let mut st = conn.prepare(&format!(
        "{PLAN_SELECT} WHERE patient_id = ?1 ORDER BY id DESC"
    ))?;
    let rows = st.query_map([patient], plan_row)?;
    Ok(rows.collect::<rusqlite::Result<_>>()?)
}

/// The id of the plan that superseded plan `id`, if any.
pub fn superseded_by(conn: &mut Connection, id: i64) -> Result<Option<i64>> {
    Ok(conn.query_row(
        "SELECT min(id) FROM plans WHERE supersedes = ?1",
        [id],
        |r| r.get(0),
    )?)
}

/// One line of the audit trail.
#[derive(Debug, Clone, Serialize)]
pub struct AuditEntry {
    /// When (RFC 3339, UTC).
    pub at: String,
    /// Who.
    pub who: String,
    /// What.
    pub action: String,
    /// The patient's row id and pseudonym.
    pub patient: Option<(i64, String)>,
    /// The plan's row id.
    pub plan_id: Option<i64>,
}

/// Records an action that changed nothing (a plan computed, a plan exported).
pub fn note(
    conn: &mut Connection,
    who: &str,
    action: &str,
    patient: Option<i64>,
    plan: Option<i64>,
) -> Result<()> {
    audit(conn, who, action, patient, plan)
}

/// The latest `limit` lines of the audit trail, newest first.
pub fn audit_trail(conn: &mut Connection, limit: usize) -> Result<Vec<AuditEntry>> {
    let mut st = conn.prepare(
        "SELECT a.at, a.who, a.action, a.patient_id, p.pseudonym, a.plan_id FROM audit a
         LEFT JOIN patients p ON p.id = a.patient_id ORDER BY a.id DESC LIMIT ?1",
    )?;
    let rows = st.query_map([limit as i64], |r| {
        let id: Option<i64> = r.get(3)?;
        let name: Option<String> = r.get(4)?;
        Ok(AuditEntry {
            at: r.get(0)?,
            who: r.get(1)?,
            action: r.get(2)?,
            patient: id.zip(name),
            plan_id: r.get(5)?,
        })
    })?;
    Ok(rows.collect::<rusqlite::Result<_>>()?)
}

/// Adds an account; a name in use is a conflict.
pub fn add_user(conn: &mut Connection, name: &str, password_hash: &str) -> Result<()> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    let taken: Option<i64> = tx
        .query_row("SELECT id FROM users WHERE name = ?1", [name], |r| r.get(0))
        .optional()?;
    if taken.is_some() {
        return Err(RecordError::Conflict(format!("user {name:?} exists")));
    }
    tx.execute(
        &format!("INSERT INTO users (name, password_hash, created_at) VALUES (?1, ?2, {NOW})"),
        params![name, password_hash],
    )?;
    audit(&tx, name, "account created", None, None)?;
    tx.commit()?;
    Ok(())
}

/// Number of accounts.
pub fn user_count(conn: &mut Connection) -> Result<i64> {
    Ok(conn.query_row("SELECT count(*) FROM users", [], |r| r.get(0))?)
}

/// An account's id and password hash.
pub fn user(conn: &mut Connection, name: &str) -> Result<Option<(i64, String)>> {
    Ok(conn
        .query_row(
            "SELECT id, password_hash FROM users WHERE name = ?1",
            [name],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?)
}

/// A browser session: its account (none on an open loopback server) and CSRF token.
#[derive(Debug, Clone)]
pub struct Session {
    /// The account's name, if signed in.
    pub user: Option<String>,
    /// The token every form of this session carries.
    pub csrf: String,
}

/// Stores a session under the SHA-256 of its token; it expires at `expires_at` (Unix s).
pub fn add_session(
    conn: &mut Connection,
    token_sha256: &str,
    user: Option<i64>,
    csrf: &str,
    expires_at: i64,
) -> Result<()> {
    conn.execute(
        "DELETE FROM sessions WHERE expires_at < strftime('%s', 'now')",
        [],
    )?;
    conn.execute(
        "INSERT INTO sessions (token_sha256, user_id, csrf, expires_at) VALUES (?1, ?2, ?3, ?4)",
        params![token_sha256, user, csrf, expires_at],
    )?;
    Ok(())
}

/// The live session with this token hash.
pub fn session(conn: &mut Connection, token_sha256: &str) -> Result<Option<Session>> {
    Ok(conn
        .query_row(
            "SELECT u.name, s.csrf FROM sessions s LEFT JOIN users u ON u.id = s.user_id
             WHERE s.token_sha256 = ?1 AND s.expires_at >= strftime('%s', 'now')",
            [token_sha256],
            |r| {
                Ok(Session {
                    user: r.get(0)?,
                    csrf: r.get(1)?,
                })
            },
        )
        .optional()?)
}

/// Ends a session.
pub fn end_session(conn: &mut Connection, token_sha256: &str) -> Result<()> {
    conn.execute(
        "DELETE FROM sessions WHERE token_sha256 = ?1",
        [token_sha256],
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_db() -> (tempfile::TempDir, Db) {
        let dir = tempfile::tempdir().unwrap();
        let db = Db::open(&dir.path().join("records.sqlite")).unwrap();
        (dir, db)
    }

    const M: Measurements = Measurements {
        height_cm: 172.0,
        weight_kg: 70.0,
        thigh_mm: None,
        shank_mm: Some(430.0),
        foot_mm: None,
    };

    #[test]
    fn a_new_file_has_the_latest_schema_and_reopens() {
        let (dir, db) = temp_db();
        let v: i64 = db
            .with(|c| Ok(c.query_row("PRAGMA user_version", [], |r| r.get(0))?))
            .unwrap();
        assert_eq!(v, schema_version());
        drop(db);
        let again = Db::open(&dir.path().join("records.sqlite")).unwrap();
        assert!(again.check().unwrap().is_empty());
    }

    #[test]
    fn a_newer_schema_is_refused() {
        let (dir, db) = temp_db();
        db.with(|c| Ok(c.pragma_update(None, "user_version", 99)?))
            .unwrap();
        drop(db);
        let e = Db::open(&dir.path().join("records.sqlite")).err().unwrap();
        assert!(
            e.to_string()
                .contains("schema version 99, made by a newer rehabplan"),
            "{e}"
        );
    }

    #[test]
    fn pseudonyms_are_unique_and_measurements_append() {
        let (_dir, db) = temp_db();
        let id = db.write(|c| create_patient(c, "P-1", &M, "local")).unwrap();
        let e = db
            .write(|c| create_patient(c, "P-1", &M, "local"))
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "patient = \"P-1\" is taken (patient record 1): give another pseudonymous id"
        );
        let e = db
            .write(|c| create_patient(c, "p-1", &M, "local"))
            .unwrap_err();
        assert!(
            e.to_string().contains("is taken"),
            "ids differing in case are one id: {e}"
        );
        let newer = Measurements {
            weight_kg: 72.5,
            ..M
        };
        db.write(|c| record_measurements(c, id, &newer, "local"))
            .unwrap();
        let p = db.with(|c| patient(c, id)).unwrap();
        assert_eq!(p.measurements, newer);
        let kept: i64 = db
            .with(|c| Ok(c.query_row("SELECT count(*) FROM measurements", [], |r| r.get(0))?))
            .unwrap();
        assert_eq!(kept, 2);
    }

    #[test]
    fn plans_are_immutable_and_supersede() {
        let (_dir, db) = temp_db();
        let id = db.write(|c| create_patient(c, "P-2", &M, "local")).unwrap();
        let inputs = serde_json::Map::new();
        let new = |status| NewPlan {
            patient_id: id,
            measurement_id: 1,
            inputs: &inputs,
            status,
            setting: Some([5.0, 580.0]),
            period_s: 6.0,
            limit_set: "reference",
            model: ("abc", "{}"),
            report: "{}",
            who: "local",
        };
        let first = db.write(|c| save_plan(c, &new("solved"))).unwrap();
        let second = db.write(|c| save_plan(c, &new("solved"))).unwrap();
        assert_eq!(first.supersedes, None);
        assert_eq!(second.supersedes, Some(first.plan_id));
        assert_eq!(
            db.with(|c| superseded_by(c, first.plan_id)).unwrap(),
            Some(second.plan_id)
        );
        let listed = db.with(|c| plans_of(c, id)).unwrap();
        assert_eq!(
            listed.iter().map(|p| p.plan_id).collect::<Vec<_>>(),
            [second.plan_id, first.plan_id]
        );
        let none = db
            .write(|c| {
                save_plan(
                    c,
                    &NewPlan {
                        setting: None,
                        ..new("infeasible")
                    },
                )
            })
            .unwrap();
        assert_eq!(
            none.supersedes, None,
            "a plan with no setting supersedes nothing"
        );
        let third = db.write(|c| save_plan(c, &new("solved"))).unwrap();
        assert_eq!(third.supersedes, Some(second.plan_id));
        for sql in ["UPDATE plans SET n_deg = 7", "DELETE FROM plans"] {
            let e = db.with(|c| Ok(c.execute(sql, [])?)).unwrap_err();
            assert!(e.to_string().contains("plans are immutable"), "{e}");
        }
        let e = db
            .with(|c| Ok(c.execute("DELETE FROM audit", [])?))
            .unwrap_err();
        assert!(e.to_string().contains("append-only"), "{e}");
    }

    #[test]
    fn search_escapes_wildcards() {
        let (_dir, db) = temp_db();
        for name in ["A_1", "AB1", "x%y"] {
            db.write(|c| create_patient(c, name, &M, "local")).unwrap();
        }
        let names = |q: &str| -> Vec<String> {
            db.with(|c| search_patients(c, q, 50))
                .unwrap()
                .into_iter()
                .map(|p| p.pseudonym)
                .collect()
        };
        assert_eq!(names("A_"), ["A_1"]);
        assert_eq!(names("%"), ["x%y"]);
        assert_eq!(names(""), ["AB1", "A_1", "x%y"]);
    }

    #[test]
    fn backup_copies_everything() {
        let (dir, db) = temp_db();
        db.write(|c| create_patient(c, "P-3", &M, "local")).unwrap();
        let copy = dir.path().join("copy.sqlite");
        db.backup(&copy).unwrap();
        let other = Db::open(&copy).unwrap();
        assert_eq!(other.with(|c| search_patients(c, "", 10)).unwrap().len(), 1);
    }
}
