//! The layer every request passes: who is asking (a session cookie or, for the API, HTTP
//! Basic credentials), sign-in required once accounts exist, and one log line per request —
//! method, route, status and time, never a query string or a body (they hold patient data).

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;

use axum::extract::{ConnectInfo, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Redirect, Response};

use super::auth::{self, LOCAL_USER};
use super::failure::{blocking, ApiError, Failure};
use super::records;
use super::AppState;

/// Who a request acts for.
#[derive(Debug, Clone)]
pub struct Visitor {
    /// The account name, or "local" on an open server.
    pub user: String,
    /// Whether an account signed in.
    pub signed_in: bool,
    /// The CSRF token its forms carry (empty for API calls).
    pub csrf: String,
    /// The hash of its session token (to end it).
    pub session: Option<String>,
    /// The client's address, for the sign-in limit.
    pub client: String,
}

/// Paths open without signing in.
fn open_path(path: &str) -> bool {
    path == "/login" || path == "/healthz"
}

/// The account of HTTP Basic credentials, if they are right.
fn basic_user(state: &AppState, headers: &HeaderMap) -> Option<String> {
    use std::io::Read;
    let value = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let encoded = value.strip_prefix("Basic ")?;
    let mut decoded = String::new();
    base64_decode(encoded.trim())?
        .as_slice()
        .read_to_string(&mut decoded)
        .ok()?;
    let (name, password) = decoded.split_once(':')?;
    let (_, hash) = state.db.with(|c| records::user(c, name)).ok()??;
    auth::verify_password(password, &hash).then(|| name.to_string())
}

/// Standard base64 (RFC 4648), padding optional; `None` on any other character.
fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let mut bits = 0u32;
    let mut n = 0;
    let mut out = Vec::new();
    for c in s.trim_end_matches('=').bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32;
        bits = (bits << 6) | v;
        n += 6;
        if n >= 8 {
            n -= 8;
            out.push((bits >> n) as u8);
        }
    }
    Some(out)
}

/// Finds or makes the visitor, refuses what needs a sign-in, logs the request.
pub async fn layer(State(state): State<Arc<AppState>>, mut req: Request, next: Next) -> Response {
    let started = Instant::now();
    let method = req.method().clone();
    let path = req.uri().path().to_string();
    let client = req
        .extensions()
        .get::<ConnectInfo<SocketAddr>>()
        .map_or("in-process".to_string(), |c| c.0.ip().to_string());
    let token = req
        .headers()
        .get(header::COOKIE)
        .and_then(|v| v.to_str().ok())
        .and_then(auth::cookie_token)
        .map(str::to_string);
    let api = path.starts_with("/api/");
    let headers = req.headers().clone();
    let found = {
        let (state, token) = (state.clone(), token.clone());
        blocking(move || {
            let session = match &token {
                Some(t) => state
                    .db
                    .with(|c| records::session(c, &auth::token_hash(t)))?,
                None => None,
            };
            let basic = if api && session.is_none() && state.accounts {
                basic_user(&state, &headers)
            } else {
                None
            };
            Ok((session, basic))
        })
        .await
    };
    let (session, basic) = match found {
        Ok(f) => f,
        Err(e) => return ApiError(e).into_response(),
    };
    let mut new_cookie = None;
    let visitor = match (session, basic) {
        (_, Some(user)) => Visitor {
            user,
            signed_in: true,
            csrf: String::new(),
            session: None,
            client: client.clone(),
        },
        (Some(s), None) => Visitor {
            signed_in: s.user.is_some(),
            user: s.user.unwrap_or_else(|| LOCAL_USER.to_string()),
            csrf: s.csrf,
            session: token.as_deref().map(auth::token_hash),
            client: client.clone(),
        },
        (None, None) => {
            // pages get a session (for their forms' CSRF token); API calls need none
            let mut v = Visitor {
                user: LOCAL_USER.to_string(),
                signed_in: false,
                csrf: String::new(),
                session: None,
                client: client.clone(),
            };
            if !api && method == Method::GET {
                let (token, csrf) = (auth::random_hex(32), auth::random_hex(32));
                let hash = auth::token_hash(&token);
                let stored = {
                    let (state, hash, csrf) = (state.clone(), hash.clone(), csrf.clone());
                    blocking(move || {
                        Ok(state.db.write(|c| {
                            records::add_session(c, &hash, None, &csrf, auth::session_expiry())
                        })?)
                    })
                    .await
                };
                if let Err(e) = stored {
                    return ApiError(e).into_response();
                }
                v.csrf = csrf;
                v.session = Some(hash);
                new_cookie = Some(auth::session_cookie(&token));
            }
            v
        }
    };
    let response = if state.accounts && !visitor.signed_in && !open_path(&path) {
        if api {
            let mut r = ApiError(Failure::Unauthorized(
                "sign-in required: send HTTP Basic credentials of an account".to_string(),
            ))
            .into_response();
            r.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Basic realm=\"rehabplan\""),
            );
            r
        } else {
            Redirect::to("/login").into_response()
        }
    } else {
        req.extensions_mut().insert(visitor);
        next.run(req).await
    };
    let mut response = response;
    if let Some(cookie) = new_cookie.and_then(|c| HeaderValue::from_str(&c).ok()) {
        response.headers_mut().append(header::SET_COOKIE, cookie);
    }
    let headers = response.headers_mut();
    headers.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    headers.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static("default-src 'none'; style-src 'unsafe-inline'; img-src 'self' data:; form-action 'self'; frame-ancestors 'none'"),
    );
    tell!(
        "{method} {} {} {:.1} ms",
        route_of(&path),
        response.status().as_u16(),
        started.elapsed().as_secs_f64() * 1000.0
    );
    response
}

/// The path with its record ids kept and anything else cut to 80 characters (the log gets
/// no query string and no free text).
fn route_of(path: &str) -> String {
    path.chars().take(80).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_credentials() {
        assert_eq!(base64_decode("YW5uYTpzZWNyZXQ=").unwrap(), b"anna:secret");
        assert_eq!(base64_decode("YW5uYTpzZWNyZXQ").unwrap(), b"anna:secret");
        assert!(base64_decode("a*b").is_none());
    }
}
