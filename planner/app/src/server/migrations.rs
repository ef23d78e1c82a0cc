//! The records' schema as numbered migrations. `PRAGMA user_version` is the number applied;
//! a migration is never edited once released, a change is a new one at the end.
//!
//! What is stored is never changed or removed: measurements and plans are append-only (a
//! trigger refuses UPDATE and DELETE), a new measurement or plan supersedes the one before.

/// The migrations, in order: migration `i` brings the schema from version `i` to `i + 1`.
pub const MIGRATIONS: &[&str] = &[r#"
CREATE TABLE patients (
    id          INTEGER PRIMARY KEY,
    pseudonym   TEXT NOT NULL UNIQUE,
    created_at  TEXT NOT NULL,
    created_by  TEXT NOT NULL
);
CREATE TABLE measurements (
    id           INTEGER PRIMARY KEY,
    patient_id   INTEGER NOT NULL REFERENCES patients(id),
    height_cm    REAL NOT NULL,
    weight_kg    REAL NOT NULL,
    thigh_mm     REAL,
    shank_mm     REAL,
    foot_mm      REAL,
    recorded_at  TEXT NOT NULL,
    recorded_by  TEXT NOT NULL
);
CREATE INDEX measurements_of_patient ON measurements(patient_id, id);
CREATE TABLE error_models (
    sha256      TEXT PRIMARY KEY,
    body        TEXT NOT NULL,
    first_used  TEXT NOT NULL
);
CREATE TABLE plans (
    id              INTEGER PRIMARY KEY,
    patient_id      INTEGER NOT NULL REFERENCES patients(id),
    measurement_id  INTEGER NOT NULL REFERENCES measurements(id),
    supersedes      INTEGER REFERENCES plans(id),
    inputs          TEXT NOT NULL,
    status          TEXT NOT NULL,
    n_deg           REAL,
    distance_mm     REAL,
    period_s        REAL NOT NULL,
    limit_set       TEXT NOT NULL,
    model_sha256    TEXT NOT NULL REFERENCES error_models(sha256),
    binary_version  TEXT NOT NULL,
    report          TEXT NOT NULL,
    created_at      TEXT NOT NULL,
    created_by      TEXT NOT NULL
);
CREATE INDEX plans_of_patient ON plans(patient_id, id);
CREATE TABLE users (
    id             INTEGER PRIMARY KEY,
    name           TEXT NOT NULL UNIQUE,
    password_hash  TEXT NOT NULL,
    created_at     TEXT NOT NULL
);
CREATE TABLE sessions (
    token_sha256  TEXT PRIMARY KEY,
    user_id       INTEGER REFERENCES users(id),
    csrf          TEXT NOT NULL,
    expires_at    INTEGER NOT NULL
);
CREATE TABLE audit (
    id          INTEGER PRIMARY KEY,
    at          TEXT NOT NULL,
    who         TEXT NOT NULL,
    action      TEXT NOT NULL,
    patient_id  INTEGER REFERENCES patients(id),
    plan_id     INTEGER REFERENCES plans(id)
);
CREATE TRIGGER measurements_kept_u BEFORE UPDATE ON measurements
    BEGIN SELECT RAISE(ABORT, 'measurements are kept: record new ones'); END;
CREATE TRIGGER measurements_kept_d BEFORE DELETE ON measurements
    BEGIN SELECT RAISE(ABORT, 'measurements are kept: record new ones'); END;
CREATE TRIGGER plans_kept_u BEFORE UPDATE ON plans
    BEGIN SELECT RAISE(ABORT, 'plans are immutable: save a new plan'); END;
CREATE TRIGGER plans_kept_d BEFORE DELETE ON plans
    BEGIN SELECT RAISE(ABORT, 'plans are immutable: save a new plan'); END;
CREATE TRIGGER audit_kept_u BEFORE UPDATE ON audit
    BEGIN SELECT RAISE(ABORT, 'the audit trail is append-only'); END;
CREATE TRIGGER audit_kept_d BEFORE DELETE ON audit
    BEGIN SELECT RAISE(ABORT, 'the audit trail is append-only'); END;
"#];
