//! The clinic server's pages over loopback: the released binary (`cargo build --release`
//! first), one patient, each page requested as a browser would (a new connection each).
//!
//! `cargo build --release && cargo bench -p rehabplan-benches --bench server_pages`
#![allow(missing_docs)] // criterion_group! generates undocumented public items

use criterion::{criterion_group, criterion_main, Criterion};
use rehabplan_tests::server::Server;

fn pages(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("records.sqlite"));
    let (status, _) = server.request(
        "POST",
        "/api/patients",
        Some(r#"{"patient": "BENCH-1", "height_cm": 178, "weight_kg": 74}"#),
    );
    assert_eq!(status, 201);
    let server = &server;
    let mut g = c.benchmark_group("server_pages");
    g.sample_size(30);
    let get = |path: &'static str| {
        move || {
            let (status, body) = server.request("GET", path, None);
            assert_eq!(status, 200);
            body.len()
        }
    };
    g.bench_function("plan_page_with_figures", |b| {
        b.iter(get("/patients/1/plan?focus=balanced"))
    });
    g.bench_function("what_if_page", |b| {
        b.iter(get("/patients/1/whatif?n=6&distance_mm=600"))
    });
    g.bench_function("patient_page", |b| b.iter(get("/patients/1")));
    g.bench_function("api_plan", |b| {
        b.iter(|| {
            let (status, body) = server.request(
                "POST",
                "/api/plan",
                Some(r#"{"height_cm": 178, "weight_kg": 74}"#),
            );
            assert_eq!(status, 200);
            body.len()
        })
    });
    g.finish();
}

criterion_group!(benches, pages);
criterion_main!(benches);
