//! Who is asking: accounts (argon2id password hashes), browser sessions (a random token in
//! an HttpOnly, SameSite=Strict cookie, stored only as its SHA-256), a CSRF token per session
//! that every form carries, and a limit on failed sign-ins.
//!
//! A server on a loopback address with no accounts is open to whoever can reach it on this
//! machine (the clinic's own workstation); its sessions carry no account, only the CSRF
//! token, and records name the user "local". Once an account exists, every page and API call
//! needs a signed-in session (the API also takes HTTP Basic credentials).

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use argon2::password_hash::{PasswordHash, PasswordHasher, PasswordVerifier, SaltString};
use argon2::Argon2;
use sha2::{Digest, Sha256};

/// The session cookie's name.
pub const SESSION_COOKIE: &str = "rehabplan_session";

/// How long a session lasts.
pub const SESSION_LIFETIME: Duration = Duration::from_secs(12 * 3600);

/// Failed sign-ins allowed per account name and per address within [`LOGIN_WINDOW`].
pub const LOGIN_ATTEMPTS: usize = 5;

/// The window of the sign-in limit.
pub const LOGIN_WINDOW: Duration = Duration::from_secs(300);

/// Who a request acts for, as written into the records.
pub const LOCAL_USER: &str = "local";

/// `n` random bytes as hex, from the operating system's generator.
pub fn random_hex(n: usize) -> String {
    let mut bytes = vec![0u8; n];
    getrandom::fill(&mut bytes).expect("the operating system's random generator failed");
    hex(&bytes)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of a text, hex.
pub fn sha256_hex(text: &str) -> String {
    hex(&Sha256::digest(text.as_bytes()))
}

/// The sign-in limit's keys of a try: the account name and the client's address.
pub fn sign_in_keys(name: &str, client: &str) -> [String; 2] {
    [format!("user:{name}"), format!("addr:{client}")]
}

/// SHA-256 of a token, hex: what the records keep instead of the token.
pub fn token_hash(token: &str) -> String {
    sha256_hex(token)
}

/// The argon2id hash (PHC string) of a password, with a fresh salt.
pub fn hash_password(password: &str) -> anyhow::Result<String> {
    let mut salt = [0u8; 16];
    getrandom::fill(&mut salt)?;
    let salt = SaltString::encode_b64(&salt).map_err(|e| anyhow::anyhow!("salt: {e}"))?;
    Ok(Argon2::default()
        .hash_password(password.as_bytes(), &salt)
        .map_err(|e| anyhow::anyhow!("cannot hash the password: {e}"))?
        .to_string())
}

/// Whether `password` matches the stored PHC string.
pub fn verify_password(password: &str, stored: &str) -> bool {
    PasswordHash::new(stored).is_ok_and(|h| {
        Argon2::default()
            .verify_password(password.as_bytes(), &h)
            .is_ok()
    })
}

/// A password an account may have: 12 to 256 characters.
pub fn check_new_password(password: &str) -> Result<(), String> {
    let n = password.chars().count();
    if password.trim().is_empty() && n > 0 {
        return Err(
            "the password is only spaces: allowed 12 to 256 characters, not all spaces".to_string(),
        );
    }
    if !(12..=256).contains(&n) {
        return Err(format!(
            "the password has {n} characters: allowed 12 to 256"
        ));
    }
    Ok(())
}

/// An account name: 1 to 64 letters, digits, `.`, `-` or `_`.
pub fn check_user_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "user name {:?} is not allowed: 1 to 64 letters, digits, '.', '-' or '_'",
            name.chars().take(64).collect::<String>()
        ))
    }
}

/// Unix time [s] when a session made now expires.
pub fn session_expiry() -> i64 {
    (SystemTime::now() + SESSION_LIFETIME)
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64)
}

/// The `Set-Cookie` value of a session token.
pub fn session_cookie(token: &str) -> String {
    format!(
        "{SESSION_COOKIE}={token}; HttpOnly; SameSite=Strict; Path=/; Max-Age={}",
        SESSION_LIFETIME.as_secs()
    )
}

/// The session token in a `Cookie` header, if any.
pub fn cookie_token(cookie_header: &str) -> Option<&str> {
    cookie_header
        .split(';')
        .filter_map(|c| c.trim().split_once('='))
        .find(|(k, _)| *k == SESSION_COOKIE)
        .map(|(_, v)| v)
        .filter(|v| v.len() == 64 && v.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// Whether two tokens are equal, in time independent of where they differ.
pub fn same_token(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// Failed sign-ins per key (an account name, an address) within the window.
#[derive(Default)]
pub struct LoginLimiter {
    failures: Mutex<HashMap<String, Vec<Instant>>>,
}

impl LoginLimiter {
    /// Seconds to wait before `keys` may try again, if any of them is over the limit.
    pub fn wait_s(&self, keys: &[&str]) -> Option<u64> {
        let now = Instant::now();
        let mut map = self.failures.lock().ok()?;
        map.retain(|_, times| {
            times.retain(|t| now.duration_since(*t) < LOGIN_WINDOW);
            !times.is_empty()
        });
        keys.iter()
            .filter_map(|k| map.get(*k))
            .filter(|times| times.len() >= LOGIN_ATTEMPTS)
            .map(|times| (LOGIN_WINDOW - now.duration_since(times[0])).as_secs() + 1)
            .max()
    }

    /// Counts a failed sign-in against `keys`.
    pub fn failed(&self, keys: &[&str]) {
        if let Ok(mut map) = self.failures.lock() {
            for k in keys {
                map.entry(k.to_string()).or_default().push(Instant::now());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passwords_verify_only_themselves() {
        let h = hash_password("correct horse battery").unwrap();
        assert!(h.starts_with("$argon2id$"), "{h}");
        assert!(verify_password("correct horse battery", &h));
        assert!(!verify_password("correct horse batterY", &h));
        assert!(!verify_password("anything", "not a hash"));
    }

    #[test]
    fn names_and_passwords_are_checked() {
        assert!(check_user_name("anna.k").is_ok());
        assert_eq!(
            check_user_name("a b").unwrap_err(),
            "user name \"a b\" is not allowed: 1 to 64 letters, digits, '.', '-' or '_'"
        );
        assert_eq!(
            check_new_password("short").unwrap_err(),
            "the password has 5 characters: allowed 12 to 256"
        );
    }

    #[test]
    fn the_cookie_token_is_found_and_checked() {
        let t = random_hex(32);
        assert_eq!(t.len(), 64);
        let header = format!("a=1; {SESSION_COOKIE}={t}; b=2");
        assert_eq!(cookie_token(&header), Some(t.as_str()));
        assert_eq!(cookie_token(&format!("{SESSION_COOKIE}=../etc")), None);
        assert!(session_cookie(&t).contains("HttpOnly; SameSite=Strict"));
        assert!(same_token(&t, &t.clone()));
        assert!(!same_token(&t, &random_hex(32)));
    }

    #[test]
    fn the_limiter_blocks_after_the_allowed_failures() {
        let l = LoginLimiter::default();
        for _ in 0..LOGIN_ATTEMPTS - 1 {
            l.failed(&["anna"]);
        }
        assert_eq!(l.wait_s(&["anna"]), None);
        l.failed(&["anna"]);
        let wait = l.wait_s(&["anna", "127.0.0.1"]).unwrap();
        assert!(wait > 0 && wait <= LOGIN_WINDOW.as_secs() + 1, "{wait}");
        assert_eq!(l.wait_s(&["bert"]), None);
    }
}
