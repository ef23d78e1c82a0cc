//! The API and the pages in-process (tower `oneshot`): the same documents as the command
//! line, every bad input a 400 with one line, records that supersede and never change, and
//! sign-in, CSRF and the sign-in limit once accounts exist.

use std::sync::Arc;

use axum::body::Body;
use axum::http::{header, Request, StatusCode};
use axum::Router;
use http_body_util::BodyExt;
use rehabplan_planner::report::{EvaluateReport, PlanReport};
use serde_json::{json, Value};
use tower::ServiceExt;

use crate::server::{auth, model_in_use, records, router, AppState};

struct App {
    _dir: tempfile::TempDir,
    state: Arc<AppState>,
    router: Router,
}

fn app(accounts: bool) -> App {
    app_on(accounts, None)
}

fn app_on(accounts: bool, bound: Option<std::net::SocketAddr>) -> App {
    let dir = tempfile::tempdir().unwrap();
    let db = records::Db::open(&dir.path().join("records.sqlite")).unwrap();
    if accounts {
        let hash = auth::hash_password("a long enough password").unwrap();
        db.write(|c| records::add_user(c, "anna", &hash)).unwrap();
    }
    let state = Arc::new(AppState {
        db,
        model: model_in_use(None).unwrap(),
        accounts,
        limiter: auth::LoginLimiter::default(),
        bound,
    });
    App {
        _dir: dir,
        router: router(state.clone()),
        state,
    }
}

struct Reply {
    status: StatusCode,
    headers: axum::http::HeaderMap,
    text: String,
}

impl Reply {
    fn json(&self) -> Value {
        serde_json::from_str(&self.text).unwrap_or_else(|e| panic!("{e}: {}", self.text))
    }
    fn error(&self) -> String {
        self.json()["error"].as_str().unwrap().to_string()
    }
}

async fn send(app: &App, req: Request<Body>) -> Reply {
    let r = app.router.clone().oneshot(req).await.unwrap();
    let status = r.status();
    let headers = r.headers().clone();
    let bytes = r.into_body().collect().await.unwrap().to_bytes();
    Reply {
        status,
        headers,
        text: String::from_utf8(bytes.to_vec()).unwrap(),
    }
}

async fn post_json(app: &App, uri: &str, body: &str) -> Reply {
    let req = Request::post(uri)
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body.to_string()))
        .unwrap();
    send(app, req).await
}

async fn get(app: &App, uri: &str, cookie: Option<&str>) -> Reply {
    let mut req = Request::get(uri);
    if let Some(c) = cookie {
        req = req.header(header::COOKIE, c);
    }
    send(app, req.body(Body::empty()).unwrap()).await
}

async fn post_form(app: &App, uri: &str, cookie: &str, form: &str) -> Reply {
    let req = Request::post(uri)
        .header(header::CONTENT_TYPE, "application/x-www-form-urlencoded")
        .header(header::COOKIE, cookie)
        .body(Body::from(form.to_string()))
        .unwrap();
    send(app, req).await
}

/// The document without its timing (`solve_us` differs from run to run).
fn untimed(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("solve_us");
    v
}

/// The library's plan document for fields, as `plan --json` makes it.
fn library_plan(app: &App, fields: &[(&str, &str)]) -> Value {
    let fields: Vec<(String, String)> = fields
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let req = crate::server::compute::request(&app.state.model, &fields).unwrap();
    let p = rehabplan_planner::plan(&req).unwrap();
    let advice = rehabplan_planner::advice_for(&req, &p).unwrap();
    serde_json::to_value(PlanReport::of(&req, &p, &advice)).unwrap()
}

#[tokio::test]
async fn the_plan_document_is_the_command_lines() {
    let app = app(false);
    let r = post_json(
        &app,
        "/api/plan",
        r#"{"height_cm": 180, "weight_kg": 78, "focus": "knee"}"#,
    )
    .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    assert_eq!(r.headers[header::CONTENT_TYPE], "application/json");
    let expected = library_plan(
        &app,
        &[("height_cm", "180"), ("weight_kg", "78"), ("focus", "knee")],
    );
    assert_eq!(untimed(r.json()), untimed(expected));
    assert_eq!(r.json()["status"], "solved");
}

#[tokio::test]
async fn the_what_if_document_is_the_command_lines() {
    let app = app(false);
    let r = post_json(
        &app,
        "/api/evaluate",
        r#"{"height_cm": 180, "weight_kg": 78, "n": 6, "distance_mm": 600}"#,
    )
    .await;
    assert_eq!(r.status, StatusCode::OK, "{}", r.text);
    let fields: Vec<(String, String)> = [("height_cm", "180"), ("weight_kg", "78")]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let req = crate::server::compute::request(&app.state.model, &fields).unwrap();
    let (e, violations) = rehabplan_planner::evaluate(&req, 6.0, 600.0);
    let expected = serde_json::to_value(EvaluateReport::of(&req, &e, &violations)).unwrap();
    assert_eq!(r.json(), expected);
    let r = post_json(
        &app,
        "/api/evaluate",
        r#"{"height_cm": 180, "weight_kg": 78, "n": 6}"#,
    )
    .await;
    assert_eq!(
        (r.status, r.error()),
        (
            StatusCode::BAD_REQUEST,
            "distance_mm: a value is required".to_string()
        )
    );
    let r = post_json(
        &app,
        "/api/evaluate",
        r#"{"height_cm": 180, "weight_kg": 78, "n": 60, "distance_mm": 600}"#,
    )
    .await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert!(
        r.error().starts_with("n = 60 is not allowed"),
        "{}",
        r.error()
    );
}

#[tokio::test]
async fn bad_input_is_a_400_with_one_line() {
    let app = app(false);
    let cases = [
        (
            r#"{"height_cm": 5, "weight_kg": 70}"#,
            "height_cm = 5 is not allowed: must be a finite number in [100, 230] cm",
        ),
        (
            r#"{"height_cm": "tall", "weight_kg": 70}"#,
            "height_cm: \"tall\" is not a number",
        ),
        (r#"{"weight_kg": 70}"#, "height_cm: a value is required"),
        (
            r#"{"height_cm": true, "weight_kg": 70}"#,
            "height_cm: true is not allowed: a number or text",
        ),
        (
            r#"{"height_cm": 170, "weight_kg": 70, "focus": "sideways"}"#,
            "focus = \"sideways\" is not allowed",
        ),
        (
            r#"[1, 2]"#,
            "the body is [1,2]: a JSON object of fields is required",
        ),
        (r#"{"height_cm": 170,"#, "the body is not usable"),
        (
            r#"{"heigth_cm": 170}"#,
            "\"heigth_cm\" is no field: allowed are height_cm, weight_kg",
        ),
    ];
    for (body, message) in cases {
        let r = post_json(&app, "/api/plan", body).await;
        assert_eq!(r.status, StatusCode::BAD_REQUEST, "{body}: {}", r.text);
        let e = r.error();
        assert!(e.starts_with(message), "{body}: {e}");
        assert!(!e.contains('\n'), "{e}");
    }
    let plain = Request::post("/api/plan").body(Body::from("{}")).unwrap();
    let r = send(&app, plain).await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert!(
        r.error().contains("Content-Type: application/json"),
        "{}",
        r.error()
    );
    let huge = format!(
        r#"{{"patient": "{}"}}"#,
        "x".repeat(crate::server::MAX_BODY_BYTES)
    );
    let r = post_json(&app, "/api/plan", &huge).await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE, "{}", r.text);
    assert_eq!(r.error(), "the body is larger than the 64 KiB allowed");
}

#[tokio::test]
async fn stored_plans_supersede_and_keep_their_inputs() {
    let app = app(false);
    let r = post_json(
        &app,
        "/api/patients",
        r#"{"patient": "P-7", "height_cm": 176, "weight_kg": 72}"#,
    )
    .await;
    assert_eq!(
        (r.status, r.json()),
        (StatusCode::CREATED, json!({"id": 1}))
    );
    let r = post_json(
        &app,
        "/api/patients",
        r#"{"patient": "P-7", "height_cm": 176, "weight_kg": 72}"#,
    )
    .await;
    assert_eq!(r.status, StatusCode::CONFLICT);
    assert_eq!(
        r.error(),
        "patient = \"P-7\" is taken (patient record 1): give another pseudonymous id"
    );
    let r = post_json(
        &app,
        "/api/patients",
        r#"{"height_cm": 176, "weight_kg": 72}"#,
    )
    .await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert!(
        r.error()
            .starts_with("patient: a pseudonymous id is required"),
        "{}",
        r.error()
    );

    let first = post_json(&app, "/api/patients/1/plans", r#"{"focus": "hip"}"#).await;
    assert_eq!(first.status, StatusCode::CREATED, "{}", first.text);
    let second = post_json(&app, "/api/patients/1/plans", r#"{"focus": "knee"}"#).await;
    let (first, second) = (first.json(), second.json());
    assert_eq!(second["supersedes"], first["plan_id"]);
    assert_eq!(
        second["inputs"],
        json!({"focus": "knee", "height_cm": "176", "weight_kg": "72"})
    );
    assert_eq!(second["binary_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(
        second["model_sha256"].as_str().unwrap(),
        app.state.model.sha256
    );
    let expected = library_plan(
        &app,
        &[("focus", "knee"), ("height_cm", "176"), ("weight_kg", "72")],
    );
    assert_eq!(untimed(second["plan"].clone()), untimed(expected));
    assert_eq!(second["n_deg"], second["plan"]["n"]);

    let listed = get(&app, "/api/patients/1/plans", None).await.json();
    let ids: Vec<&Value> = listed
        .as_array()
        .unwrap()
        .iter()
        .map(|p| &p["plan_id"])
        .collect();
    assert_eq!(ids, [&second["plan_id"], &first["plan_id"]]);

    let r = post_json(&app, "/api/patients/1/plans", r#"{"height_cm": 150}"#).await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert!(
        r.error()
            .starts_with("height_cm: the measurements come from the patient's record"),
        "{}",
        r.error()
    );
    let r = post_json(&app, "/api/patients/9/plans", r#"{}"#).await;
    assert_eq!(
        (r.status, r.error()),
        (StatusCode::NOT_FOUND, "no patient record 9".to_string())
    );
    let r = get(&app, "/api/patients/abc/plans", None).await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
    assert_eq!(get(&app, "/healthz", None).await.json()["status"], "ok");
}

/// The session cookie and CSRF token of a page.
async fn session_of(app: &App, uri: &str) -> (String, String) {
    let r = get(app, uri, None).await;
    let cookie = r.headers[header::SET_COOKIE].to_str().unwrap();
    assert!(cookie.contains("HttpOnly; SameSite=Strict"), "{cookie}");
    let cookie = cookie.split(';').next().unwrap().to_string();
    let at = r
        .text
        .find("name=\"csrf\" value=\"")
        .expect("a form with a CSRF token")
        + 19;
    (cookie, r.text[at..at + 64].to_string())
}

#[tokio::test]
async fn forms_need_their_csrf_token_and_show_errors_at_the_field() {
    let app = app(false);
    let (cookie, csrf) = session_of(&app, "/").await;
    let r = post_form(
        &app,
        "/patients",
        &cookie,
        "patient=P-1&height_cm=172&weight_kg=70",
    )
    .await;
    assert_eq!(r.status, StatusCode::FORBIDDEN, "{}", r.text);
    let r = post_form(
        &app,
        "/patients",
        &cookie,
        &format!("csrf={csrf}&patient=P-1&height_cm=1720&weight_kg=70"),
    )
    .await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert!(
        r.text
            .contains(r#"name="height_cm" value="1720" aria-invalid="true">"#),
        "the bad value stays in its field"
    );
    assert!(
        r.text.contains(r#"<span class="field-error" role="alert">1720 is not allowed: must be a finite number in [100, 230] cm</span>"#),
        "the message is next to it, without the field's name"
    );
    let r = post_form(
        &app,
        "/patients",
        &cookie,
        &format!("csrf={csrf}&patient=P-1&height_cm=172&weight_kg=70"),
    )
    .await;
    assert_eq!(r.status, StatusCode::SEE_OTHER);
    assert_eq!(r.headers[header::LOCATION], "/patients/1");
    let page = get(&app, "/patients/1", Some(&cookie)).await;
    assert!(page.text.contains("Patient P-1"), "{}", page.text);
    let listed = get(&app, "/?q=P-", Some(&cookie)).await;
    assert!(listed.text.contains(r#"<a href="/patients/1">P-1</a>"#));
}

#[tokio::test]
async fn accounts_make_everyone_sign_in() {
    let app = app(true);
    let r = post_json(&app, "/api/plan", r#"{"height_cm": 180, "weight_kg": 78}"#).await;
    assert_eq!(r.status, StatusCode::UNAUTHORIZED);
    assert!(r.headers.contains_key(header::WWW_AUTHENTICATE));
    let basic = |pw: &str| format!("Basic {}", base64(format!("anna:{pw}").as_bytes()));
    let req = |auth: String| {
        Request::post("/api/plan")
            .header(header::CONTENT_TYPE, "application/json")
            .header(header::AUTHORIZATION, auth)
            .body(Body::from(r#"{"height_cm": 180, "weight_kg": 78}"#))
            .unwrap()
    };
    assert_eq!(
        send(&app, req(basic("a long enough password")))
            .await
            .status,
        StatusCode::OK
    );
    assert_eq!(
        send(&app, req(basic("wrong"))).await.status,
        StatusCode::UNAUTHORIZED
    );

    let r = get(&app, "/", None).await;
    assert_eq!(
        (r.status, r.headers[header::LOCATION].to_str().unwrap()),
        (StatusCode::SEE_OTHER, "/login")
    );
    let (cookie, csrf) = session_of(&app, "/login").await;
    let r = post_form(
        &app,
        "/login",
        &cookie,
        &format!("csrf={csrf}&name=anna&password=wrong"),
    )
    .await;
    assert_eq!(r.status, StatusCode::UNAUTHORIZED);
    let r = post_form(
        &app,
        "/login",
        &cookie,
        &format!("csrf={csrf}&name=anna&password=a+long+enough+password"),
    )
    .await;
    assert_eq!(r.status, StatusCode::SEE_OTHER, "{}", r.text);
    let signed = r.headers[header::SET_COOKIE]
        .to_str()
        .unwrap()
        .split(';')
        .next()
        .unwrap()
        .to_string();
    assert_ne!(signed, cookie, "signing in starts a new session");
    let page = get(&app, "/", Some(&signed)).await;
    assert_eq!(page.status, StatusCode::OK);
    assert!(page.text.contains("signed in as anna"));
    assert_eq!(
        get(&app, "/", Some(&cookie)).await.status,
        StatusCode::SEE_OTHER,
        "the old session is ended"
    );

    let (cookie, csrf) = session_of(&app, "/login").await;
    // one wrong Basic password and one wrong form count already: the limit is per name
    for _ in 2..auth::LOGIN_ATTEMPTS {
        let r = post_form(
            &app,
            "/login",
            &cookie,
            &format!("csrf={csrf}&name=anna&password=guess"),
        )
        .await;
        assert_eq!(r.status, StatusCode::UNAUTHORIZED);
    }
    let r = post_form(
        &app,
        "/login",
        &cookie,
        &format!("csrf={csrf}&name=anna&password=a+long+enough+password"),
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::TOO_MANY_REQUESTS,
        "even the right password waits"
    );
    assert!(r.text.contains("Too many failed sign-ins: wait"));
}

#[tokio::test]
async fn a_loopback_server_answers_only_its_own_names() {
    let app = app_on(false, Some("127.0.0.1:8080".parse().unwrap()));
    let with_host = |host: &str| {
        Request::get("/healthz")
            .header(header::HOST, host)
            .body(Body::empty())
            .unwrap()
    };
    for host in [
        "127.0.0.1:8080",
        "localhost:8080",
        "[::1]:8080",
        "LOCALHOST",
    ] {
        assert_eq!(
            send(&app, with_host(host)).await.status,
            StatusCode::OK,
            "{host}"
        );
    }
    for host in ["attacker.example", "attacker.example:8080", "10.0.0.7:8080"] {
        let r = send(&app, with_host(host)).await;
        assert_eq!(
            r.status,
            StatusCode::FORBIDDEN,
            "{host}: a rebound name is refused"
        );
    }
}

#[tokio::test]
async fn wrong_basic_credentials_are_limited_like_the_form() {
    let app = app(true);
    let with = |pw: &str| {
        let raw = format!("anna:{pw}");
        Request::get("/api/patients/1")
            .header(
                header::AUTHORIZATION,
                format!("Basic {}", base64(raw.as_bytes())),
            )
            .body(Body::empty())
            .unwrap()
    };
    for i in 0..auth::LOGIN_ATTEMPTS {
        let r = send(&app, with(&format!("guess {i}"))).await;
        assert_eq!(r.status, StatusCode::UNAUTHORIZED);
    }
    let r = send(&app, with("a long enough password")).await;
    assert_eq!(
        r.status,
        StatusCode::TOO_MANY_REQUESTS,
        "even the right password waits"
    );
    assert!(
        r.error().starts_with("too many failed sign-ins: wait"),
        "{}",
        r.error()
    );
}

fn base64(bytes: &[u8]) -> String {
    const TABLE: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            out.push(if i <= chunk.len() {
                TABLE[(n >> (18 - 6 * i) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    out
}

#[tokio::test]
async fn records_keep_what_was_typed_and_what_was_shown() {
    let app = app(false);
    let r = post_json(
        &app,
        "/api/patients",
        "{\"patient\": \"P-0042\\u200b\", \"height_cm\": 170, \"weight_kg\": 70}",
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::BAD_REQUEST,
        "an invisible character is refused"
    );
    assert!(r.error().contains("letters A-Z, digits"), "{}", r.error());
    post_json(
        &app,
        "/api/patients",
        r#"{"patient": "P-0042", "height_cm": 170, "weight_kg": 70}"#,
    )
    .await;
    let r = post_json(
        &app,
        "/api/patients",
        r#"{"patient": "p-0042", "height_cm": 170, "weight_kg": 70}"#,
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::CONFLICT,
        "ids that differ in case are one id"
    );

    let (cookie, csrf) = session_of(&app, "/patients/1").await;
    let r = post_form(
        &app,
        "/patients/1/measurements",
        &cookie,
        &format!("csrf={csrf}&height_cm=180&weight_kg=82&thigh_mm=9999"),
    )
    .await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    for typed in [
        r#"name="height_cm" value="180""#,
        r#"name="weight_kg" value="82""#,
        r#"name="thigh_mm" value="9999""#,
    ] {
        assert!(
            r.text.contains(typed),
            "the form keeps {typed}, not the stored values"
        );
    }
    let r = post_form(
        &app,
        "/patients/1/plans",
        &cookie,
        &format!("csrf={csrf}&measurement_id=7&focus=hip"),
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::CONFLICT,
        "a plan shown for other measurements is not saved"
    );
    assert!(r
        .text
        .contains("measurements changed since this plan was shown"));
    let r = post_form(
        &app,
        "/patients/1/plans",
        &cookie,
        &format!("csrf={csrf}&measurement_id=1&focus=hip"),
    )
    .await;
    assert_eq!(r.status, StatusCode::SEE_OTHER, "{}", r.text);
}
