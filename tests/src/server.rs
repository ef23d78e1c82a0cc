//! A `rehabplan serve` of the built binary on a free loopback port, and a small blocking
//! HTTP/1.1 client for it (one request per connection, as a browser form would).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A running server; killed when dropped.
pub struct Server {
    /// The server process.
    pub child: Child,
    /// `127.0.0.1:PORT`.
    pub addr: String,
    /// Its records file.
    pub db: PathBuf,
    errors: Arc<Mutex<Vec<String>>>,
}

impl Server {
    /// Starts `rehabplan serve --addr 127.0.0.1:0 --db DB` and waits for its address line.
    pub fn start(db: &Path) -> Server {
        let mut child = Command::new(crate::binary())
            .args(["serve", "--addr", "127.0.0.1:0", "--db"])
            .arg(db)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("rehabplan serve starts");
        let mut lines = BufReader::new(child.stderr.take().expect("stderr piped")).lines();
        let first = lines
            .next()
            .expect("serve prints its address")
            .expect("stderr is text");
        let addr = first
            .split("http://")
            .nth(1)
            .and_then(|rest| rest.split('/').next())
            .unwrap_or_else(|| panic!("no address in {first:?}"))
            .to_string();
        // keep draining the request log so the server never blocks on a full pipe; its
        // error lines are kept for a failing test to show
        let errors = Arc::new(Mutex::new(Vec::new()));
        let kept = errors.clone();
        std::thread::spawn(move || {
            for line in lines.map_while(Result::ok) {
                if line.contains("error") {
                    kept.lock().unwrap().push(line);
                }
            }
        });
        Server {
            child,
            addr,
            db: db.to_path_buf(),
            errors,
        }
    }

    /// The error lines the server logged so far.
    pub fn errors(&self) -> Vec<String> {
        self.errors.lock().unwrap().clone()
    }

    /// `http://127.0.0.1:PORT` + `path`.
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    /// Sends one request; returns the status and the body.
    pub fn request(&self, method: &str, path: &str, json_body: Option<&str>) -> (u16, String) {
        request(&self.addr, method, path, json_body)
    }

    /// Kills the server at once (SIGKILL) and reaps it.
    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One HTTP/1.1 request with `Connection: close`; the status and the body.
pub fn request(addr: &str, method: &str, path: &str, json_body: Option<&str>) -> (u16, String) {
    try_request(addr, method, path, json_body).unwrap_or_else(|e| panic!("{method} {path}: {e}"))
}

/// [`request`], with a refused or cut connection as an error (a server being killed).
pub fn try_request(
    addr: &str,
    method: &str,
    path: &str,
    json_body: Option<&str>,
) -> std::io::Result<(u16, String)> {
    let mut s = TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(120)))?;
    let body = json_body.unwrap_or("");
    let content = if json_body.is_some() {
        "Content-Type: application/json\r\n"
    } else {
        ""
    };
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n{content}Content-Length: {}\r\n\r\n{body}",
        body.len()
    )?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw)?;
    let text = String::from_utf8_lossy(&raw).into_owned();
    let status = text
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| std::io::Error::other(format!("no status line in {:?}", text)))?;
    let body = text.split_once("\r\n\r\n").map_or("", |(_, b)| b);
    Ok((status, body.to_string()))
}
