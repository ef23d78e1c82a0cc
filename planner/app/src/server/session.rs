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

/// What HTTP Basic credentials say.
enum Basic {
    /// None were sent (or they cannot be read).
    Absent,
    /// The account they sign in.
    User(String),
    /// Wrong: counted against the sign-in limit.
    Wrong,
    /// Too many failures for the name or the address: wait this many seconds.
    Limited(u64),
}

/// Checks HTTP Basic credentials under the same failure limit as the sign-in form.
fn basic_user(state: &AppState, authorization: Option<&str>, client: &str) -> Basic {
    use std::io::Read;
    let Some(encoded) = authorization.and_then(|v| v.strip_prefix("Basic ")) else {
        return Basic::Absent;
    };
    let mut decoded = String::new();
    let readable = base64_decode(encoded.trim())
        .is_some_and(|b| b.as_slice().read_to_string(&mut decoded).is_ok());
    let Some((name, password)) = decoded.split_once(':').filter(|_| readable) else {
        return Basic::Wrong;
    };
    let keys = auth::sign_in_keys(name, client);
    let keys = [keys[0].as_str(), keys[1].as_str()];
    if let Some(wait) = state.limiter.wait_s(&keys) {
        return Basic::Limited(wait);
    }
    let hash = state.db.with(|c| records::user(c, name)).ok().flatten();
    match hash {
        Some((_, h)) if auth::verify_password(password, &h) => Basic::User(name.to_string()),
        _ => {
            state.limiter.failed(&keys);
            Basic::Wrong
        }
    }
}

/// Whether the `Host` a browser sent names this server: on a loopback address only a
/// loopback name or `localhost` (a page elsewhere that rebinds its own name to 127.0.0.1
/// would otherwise be same-origin with the records).
fn host_allowed(state: &AppState, headers: &HeaderMap) -> bool {
    let Some(bound) = state.bound else {
        return true;
    };
    if !bound.ip().is_loopback() {
        return true;
    }
    let Some(host) = headers.get(header::HOST).and_then(|h| h.to_str().ok()) else {
        return false;
    };
    let name = host
        .rsplit_once(':')
        .filter(|(_, port)| port.bytes().all(|b| b.is_ascii_digit()))
        .map_or(host, |(name, _)| name);
    let name = name.trim_start_matches('[').trim_end_matches(']');
    name.eq_ignore_ascii_case("localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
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
    let authorization = (api && state.accounts)
        .then(|| req.headers().get(header::AUTHORIZATION))
        .flatten()
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    if !host_allowed(&state, req.headers()) {
        return ApiError(Failure::Forbidden(
            "the Host header names no address of this server".to_string(),
        ))
        .into_response();
    }
    let found = {
        let (state, token, client_ip) = (state.clone(), token.clone(), client.clone());
        blocking(move || {
            let session = match &token {
                Some(t) => state
                    .db
                    .with(|c| records::session(c, &auth::token_hash(t)))?,
                None => None,
            };
            let basic = if api && session.is_none() && state.accounts {
                basic_user(&state, authorization.as_deref(), &client_ip)
            } else {
                Basic::Absent
            };
            Ok((session, basic))
        })
        .await
    };
    let (session, basic) = match found {
        Ok(f) => f,
        Err(e) => return ApiError(e).into_response(),
    };
    if let Basic::Limited(wait) = basic {
        return ApiError(Failure::TooMany(format!(
            "too many failed sign-ins: wait {wait} s and try again"
        )))
        .into_response();
    }
    let mut new_cookie = None;
    let visitor = match (session, basic) {
        (_, Basic::User(user)) => Visitor {
            user,
            signed_in: true,
            csrf: String::new(),
            session: None,
            client: client.clone(),
        },
        (Some(s), _) => Visitor {
            signed_in: s.user.is_some(),
            user: s.user.unwrap_or_else(|| LOCAL_USER.to_string()),
            csrf: s.csrf,
            session: token.as_deref().map(auth::token_hash),
            client: client.clone(),
        },
        (None, _) => {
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
