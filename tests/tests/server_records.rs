//! The clinic server's records through the real binary: a restart keeps every record,
//! concurrent clients lose nothing, and a process killed (SIGKILL) in the middle of writes
//! leaves a file that passes SQLite's integrity check with every acknowledged plan in it.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rehabplan_tests::server::{request, try_request, Server};
use rehabplan_tests::{run, run_ok};
use serde_json::Value;

fn json(body: &str) -> Value {
    serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {body}"))
}

fn new_patient(s: &Server, id: &str) -> i64 {
    let (status, body) = s.request(
        "POST",
        "/api/patients",
        Some(&format!(
            r#"{{"patient": "{id}", "height_cm": 178, "weight_kg": 74}}"#
        )),
    );
    assert_eq!(status, 201, "{body}");
    json(&body)["id"].as_i64().unwrap()
}

fn plan_ids(s: &Server, patient: i64) -> Vec<i64> {
    let (status, body) = s.request("GET", &format!("/api/patients/{patient}/plans"), None);
    assert_eq!(status, 200, "{body}");
    json(&body)
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["plan_id"].as_i64().unwrap())
        .collect()
}

#[test]
fn a_restart_keeps_every_record() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("records.sqlite");
    let s = Server::start(&db);
    let id = new_patient(&s, "R-1");
    let (status, body) = s.request(
        "POST",
        &format!("/api/patients/{id}/plans"),
        Some(r#"{"focus": "hip"}"#),
    );
    assert_eq!(status, 201, "{body}");
    let stored = json(&body);
    drop(s);

    let s = Server::start(&db);
    let (status, body) = s.request("GET", &format!("/api/patients/{id}/plans"), None);
    assert_eq!(status, 200);
    let again = json(&body);
    assert_eq!(again.as_array().unwrap().len(), 1);
    assert_eq!(again[0], stored, "the stored plan comes back exactly");
    let (_, patient) = s.request("GET", &format!("/api/patients/{id}"), None);
    assert_eq!(json(&patient)["pseudonym"], "R-1");
    drop(s);
    let out = run_ok(&["db", "check", "--db", db.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stdout).contains(": ok (integrity and foreign keys)"));
}

/// Bounded loopback load: CLIENTS threads each store PLANS plans; every plan acknowledged
/// with a 201 is in the records, none is lost or duplicated.
#[test]
fn concurrent_clients_lose_no_plan() {
    const CLIENTS: usize = 50;
    const PLANS: usize = 20;
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(&dir.path().join("records.sqlite"));
    let patients: Vec<i64> = (0..CLIENTS)
        .map(|i| new_patient(&s, &format!("L-{i}")))
        .collect();
    let acknowledged: Vec<Vec<i64>> = std::thread::scope(|scope| {
        let errors = || s.errors().join("\n");
        let workers: Vec<_> = patients
            .iter()
            .map(|&p| {
                let addr = s.addr.clone();
                scope.spawn(move || {
                    (0..PLANS)
                        .map(|k| {
                            let focus = ["hip", "knee", "balanced"][k % 3];
                            let (status, body) = request(
                                &addr,
                                "POST",
                                &format!("/api/patients/{p}/plans"),
                                Some(&format!(r#"{{"focus": "{focus}"}}"#)),
                            );
                            assert_eq!(status, 201, "{body}: {}", errors());
                            json(&body)["plan_id"].as_i64().unwrap()
                        })
                        .collect()
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap()).collect()
    });
    let mut all: Vec<i64> = acknowledged.iter().flatten().copied().collect();
    all.sort_unstable();
    all.dedup();
    assert_eq!(all.len(), CLIENTS * PLANS, "every plan has its own id");
    for (p, acked) in patients.iter().zip(&acknowledged) {
        let mut stored = plan_ids(&s, *p);
        stored.reverse();
        assert_eq!(
            &stored, acked,
            "patient {p}: the stored plans are the acknowledged ones, in order"
        );
    }
}

#[test]
fn a_killed_server_leaves_consistent_records() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("records.sqlite");
    let s = Server::start(&db);
    let id = new_patient(&s, "K-1");
    let addr = s.addr.clone();
    let stored_so_far = Arc::new(AtomicUsize::new(0));
    // writers keep storing plans; the server is killed while they do
    let writers: Vec<_> = (0..4)
        .map(|_| {
            let (addr, count) = (addr.clone(), stored_so_far.clone());
            std::thread::spawn(move || {
                let mut acked = Vec::new();
                for _ in 0..500 {
                    let sent = try_request(
                        &addr,
                        "POST",
                        &format!("/api/patients/{id}/plans"),
                        Some("{}"),
                    );
                    match sent {
                        Ok((201, body)) => acked.push(json(&body)["plan_id"].as_i64().unwrap()),
                        _ => break,
                    }
                    count.fetch_add(1, Ordering::SeqCst);
                }
                acked
            })
        })
        .collect();
    let started = Instant::now();
    while stored_so_far.load(Ordering::SeqCst) < 12 {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the writers stored too few plans"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    s.kill();
    let acked: Vec<i64> = writers
        .into_iter()
        .flat_map(|w| w.join().unwrap())
        .collect();
    assert!(!acked.is_empty(), "some plans were stored before the kill");

    let out = run(&["db", "check", "--db", db.to_str().unwrap()]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let s = Server::start(&db);
    let stored = plan_ids(&s, id);
    for plan in &acked {
        assert!(
            stored.contains(plan),
            "acknowledged plan {plan} is in the records"
        );
    }
}

#[test]
fn backup_copies_the_records_and_never_replaces_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("records.sqlite");
    let s = Server::start(&db);
    new_patient(&s, "B-1");
    let copy = dir.path().join("copy.sqlite");
    let out = run_ok(&[
        "db",
        "backup",
        copy.to_str().unwrap(),
        "--db",
        db.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("(checked: ok)"));
    drop(s);
    let s = Server::start(&copy);
    let (_, body) = s.request("GET", "/api/patients/1", None);
    assert_eq!(json(&body)["pseudonym"], "B-1");
    let again = run(&[
        "db",
        "backup",
        copy.to_str().unwrap(),
        "--db",
        db.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("exists: a backup never replaces a file")
    );
}

#[test]
fn a_public_address_needs_accounts() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("records.sqlite");
    let out = run(&["serve", "--addr", "0.0.0.0:0", "--db", db.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: --addr 0.0.0.0:0 is not allowed without accounts"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    let bad = run(&["serve", "--addr", "localhost", "--db", db.to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--addr \"localhost\" is not allowed"));
}

#[test]
fn db_commands_need_an_existing_records_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.sqlite");
    let out = run(&["db", "check", "--db", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no records file there"));
    assert!(!missing.exists(), "checking creates nothing");
}
