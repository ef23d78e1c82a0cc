//! Why a request failed, as an HTTP status and one line: JSON `{"error"}` for the API, a page
//! for a browser. Input is never a 500; an internal failure is logged and shown without
//! its details (they may hold what a patient record holds).

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::records::RecordError;
use super::views;

/// Why a request failed.
#[derive(Debug)]
pub enum Failure {
    /// The input cannot be used (400): the message names the field, the value, what is allowed.
    BadInput(String),
    /// Sign-in needed or failed (401).
    Unauthorized(String),
    /// A form without its session's token (403).
    Forbidden(String),
    /// No such record (404).
    NotFound(String),
    /// The write breaks a rule of the records (409).
    Conflict(String),
    /// The request body is over the limit (413).
    TooLarge(String),
    /// Too many failed sign-ins (429).
    TooMany(String),
    /// Our failure (500); the message goes to the log only.
    Internal(String),
}

impl Failure {
    /// The HTTP status.
    pub fn status(&self) -> StatusCode {
        match self {
            Failure::BadInput(_) => StatusCode::BAD_REQUEST,
            Failure::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Failure::Forbidden(_) => StatusCode::FORBIDDEN,
            Failure::NotFound(_) => StatusCode::NOT_FOUND,
            Failure::Conflict(_) => StatusCode::CONFLICT,
            Failure::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            Failure::TooMany(_) => StatusCode::TOO_MANY_REQUESTS,
            Failure::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// What the user is told (an internal failure is logged, and named only vaguely).
    pub fn message(&self) -> String {
        match self {
            Failure::Internal(detail) => {
                tell!("rehabplan serve: internal error: {detail}");
                "internal error: the server could not finish the request; its log says why"
                    .to_string()
            }
            Failure::BadInput(m)
            | Failure::Unauthorized(m)
            | Failure::Forbidden(m)
            | Failure::NotFound(m)
            | Failure::Conflict(m)
            | Failure::TooLarge(m)
            | Failure::TooMany(m) => m.replace('\n', " "),
        }
    }
}

impl From<RecordError> for Failure {
    fn from(e: RecordError) -> Self {
        match e {
            RecordError::NotFound(m) => Failure::NotFound(m),
            RecordError::Conflict(m) => Failure::Conflict(m),
            RecordError::Sql(e) => Failure::Internal(e.to_string()),
        }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Internal(format!("{e:#}"))
    }
}

/// A failure of an API call: `{"error": "..."}` with its status.
pub struct ApiError(pub Failure);

impl<E: Into<Failure>> From<E> for ApiError {
    fn from(e: E) -> Self {
        ApiError(e.into())
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::json!({ "error": self.0.message() });
        (self.0.status(), Json(body)).into_response()
    }
}

/// A failure of a page: a page that says what went wrong and where to go back to.
pub struct PageError(pub Failure);

impl<E: Into<Failure>> From<E> for PageError {
    fn from(e: E) -> Self {
        PageError(e.into())
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        let status = self.0.status();
        (status, views::error_page(status, &self.0.message())).into_response()
    }
}

/// Runs blocking work (planning, SQLite) on tokio's blocking threads.
pub async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, Failure> + Send + 'static,
) -> Result<T, Failure> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| Failure::Internal(format!("a worker thread failed: {e}")))?
}
