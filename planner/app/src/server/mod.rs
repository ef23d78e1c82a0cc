//! `rehabplan serve`: the clinic server (DESIGN §8). Pages for therapists and a JSON API over
//! the same library calls and typed reports as the command line, with patient records in
//! SQLite. Planning is CPU work and the records block on SQLite, so both run on tokio's
//! blocking threads; the async side only moves requests.

mod api;
mod auth;
mod compute;
mod failure;
mod migrations;
mod pages;
pub mod records;
mod session;
mod views;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use axum::extract::DefaultBodyLimit;
use axum::routing::{get, post};
use axum::Router;
use clap::Args;
use rehabplan_fits::ErrorModel;

use crate::cli::BadInput;
pub use auth::{check_new_password, check_user_name, hash_password};
use records::Db;

/// Largest request body: a plan's fields are a few hundred bytes.
pub const MAX_BODY_BYTES: usize = 64 * 1024;

/// Flags of `rehabplan serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Address to listen on. Only loopback addresses unless accounts exist (`rehabplan user add`).
    #[arg(long, default_value = "127.0.0.1:8080", value_name = "HOST:PORT")]
    addr: String,
    #[command(flatten)]
    db: DbArg,
    /// Error model file (from `rehabplan fit --out`; default: the embedded fit of the article's cohort).
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
}

/// The records file flag, shared by `serve`, `db` and `user`.
#[derive(Debug, Clone, Args)]
pub struct DbArg {
    /// The records file (SQLite), created on first use [default: rehabplan.sqlite in
    /// $XDG_DATA_HOME/rehabplan, else ~/.local/share/rehabplan].
    #[arg(long, value_name = "FILE", global = true)]
    db: Option<PathBuf>,
}

impl DbArg {
    /// The records file: `--db`, else the default path (its folder created).
    pub fn path(&self) -> anyhow::Result<PathBuf> {
        if let Some(p) = &self.db {
            return Ok(p.clone());
        }
        let base = std::env::var_os("XDG_DATA_HOME")
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .or_else(|| {
                std::env::var_os("HOME")
                    .filter(|v| !v.is_empty())
                    .map(|h| Path::new(&h).join(".local/share"))
            })
            .ok_or_else(|| {
                BadInput("--db is required: neither XDG_DATA_HOME nor HOME is set".to_string())
            })?;
        let dir = base.join("rehabplan");
        std::fs::create_dir_all(&dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
        Ok(dir.join("rehabplan.sqlite"))
    }

    /// Opens the records (bad path or newer schema: bad input).
    pub fn open(&self) -> anyhow::Result<Db> {
        let path = self.path()?;
        Db::open(&path).map_err(|e| BadInput(format!("--db {}: {e}", path.display())).into())
    }
}

/// The error model a server plans with, and its file's identity in the records.
pub struct ModelInUse {
    /// The model.
    pub model: ErrorModel,
    /// Its JSON text, stored once in the records.
    pub json: String,
    /// SHA-256 of `json`.
    pub sha256: String,
}

/// What every request shares.
pub struct AppState {
    /// The records.
    pub db: Db,
    /// The error model.
    pub model: ModelInUse,
    /// Whether accounts exist: then every request must be signed in.
    pub accounts: bool,
    /// Failed sign-ins.
    pub limiter: auth::LoginLimiter,
    /// The address the server listens on (none in-process): requests must name it.
    pub bound: Option<SocketAddr>,
}

/// The application: every route, the body limit and the session layer.
pub fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(pages::patients))
        .route("/patients", post(pages::create_patient))
        .route("/patients/{id}", get(pages::patient))
        .route(
            "/patients/{id}/measurements",
            post(pages::record_measurements),
        )
        .route("/patients/{id}/plan", get(pages::plan))
        .route("/patients/{id}/plans", post(pages::save_plan))
        .route("/patients/{id}/whatif", get(pages::what_if))
        .route("/plans/{id}", get(pages::stored_plan))
        .route("/plans/{id}/sheet", get(pages::setup_sheet))
        .route("/plans/{id}/fhir.json", get(pages::fhir_export))
        .route("/plans/{id}/cycle.mot", get(pages::mot_export))
        .route("/audit", get(pages::audit))
        .route("/login", get(pages::login_form).post(pages::login))
        .route("/logout", post(pages::logout))
        .route("/healthz", get(api::healthz))
        .route("/api/plan", post(api::plan))
        .route("/api/evaluate", post(api::evaluate))
        .route("/api/patients", post(api::create_patient))
        .route("/api/patients/{id}", get(api::patient))
        .route(
            "/api/patients/{id}/plans",
            post(api::save_plan).get(api::plans),
        )
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            session::layer,
        ))
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .with_state(state)
}

/// The error model of `--model` (or the embedded one) with its hash.
pub fn model_in_use(path: Option<&Path>) -> anyhow::Result<ModelInUse> {
    let model = match path {
        Some(p) => ErrorModel::load(p)
            .map_err(|e| anyhow::Error::from(BadInput(format!("--model {e}"))))?,
        None => ErrorModel::embedded(),
    };
    let json = model.to_json();
    let sha256 = auth::sha256_hex(&json);
    Ok(ModelInUse {
        model,
        json,
        sha256,
    })
}

/// Runs `serve` until SIGINT or SIGTERM.
pub fn run(a: &ServeArgs) -> anyhow::Result<ExitCode> {
    let addr: SocketAddr = a.addr.parse().map_err(|_| {
        BadInput(format!(
            "--addr {:?} is not allowed: an address and port, e.g. 127.0.0.1:8080",
            a.addr
        ))
    })?;
    let model = model_in_use(a.model.as_deref())?;
    let db = a.db.open()?;
    let accounts = db.with(records::user_count)? > 0;
    if !addr.ip().is_loopback() && !accounts {
        return Err(BadInput(format!(
            "--addr {addr} is not allowed without accounts: patient records are open to whoever can reach the server; add one with `rehabplan user add NAME` or use a loopback address such as 127.0.0.1"
        ))
        .into());
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|e| BadInput(format!("--addr {addr}: cannot listen: {e}")))?;
        let local = listener.local_addr()?;
        let state = Arc::new(AppState {
            db,
            model,
            accounts,
            limiter: auth::LoginLimiter::default(),
            bound: Some(local),
        });
        tell!(
            "rehabplan {} serving http://{local}/ (records {}, {})",
            env!("CARGO_PKG_VERSION"),
            state.db.path().display(),
            if state.accounts {
                "sign-in required"
            } else {
                "open on this machine: no accounts"
            }
        );
        let app = router(state).into_make_service_with_connect_info::<SocketAddr>();
        axum::serve(listener, app)
            .with_graceful_shutdown(shutdown())
            .await?;
        tell!("rehabplan serve: stopped");
        anyhow::Ok(())
    })?;
    Ok(ExitCode::SUCCESS)
}

/// Resolves on SIGINT or SIGTERM: the server stops taking connections and finishes the
/// requests in flight (every write is a transaction, so none is half-stored).
async fn shutdown() {
    use tokio::signal::unix::{signal, SignalKind};
    let (Ok(mut term), Ok(mut int)) = (
        signal(SignalKind::terminate()),
        signal(SignalKind::interrupt()),
    ) else {
        return std::future::pending().await;
    };
    tokio::select! {
        _ = term.recv() => {}
        _ = int.recv() => {}
    }
}
