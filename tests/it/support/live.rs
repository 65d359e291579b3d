//! Talking to a running `wtdaq acquire` and its live console
//! (docs/contracts.md §7) from a test: start it and wait for the `live:` line
//! that names the console's URL, then plain HTTP/1.1 over a fresh loopback
//! connection per request. Written by hand on `std::net` so that the tests
//! check the bytes the server sends, with no HTTP client in between.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use serde_json::Value;

/// One HTTP/1.1 request over a fresh connection: (status, headers in lower
/// case, body).
pub fn http(
    url: &str,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> (u16, String, String) {
    let host = url.trim_start_matches("http://").trim_end_matches('/');
    let mut s = TcpStream::connect(host).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    req.push_str(body);
    s.write_all(req.as_bytes()).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8_lossy(&raw).into_owned();
    let (head, rest) = text.split_once("\r\n\r\n").unwrap();
    let code = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    (code, head.to_ascii_lowercase(), rest.to_owned())
}

/// GET `path` and parse the JSON body; the response must be 200 and JSON.
pub fn json_of(url: &str, path: &str) -> Value {
    let (code, head, body) = http(url, "GET", path, &[], "");
    assert_eq!(code, 200, "{path}: {body}");
    assert!(head.contains("application/json"), "{head}");
    serde_json::from_str(&body).unwrap_or_else(|e| panic!("{path}: {e}: {body}"))
}

/// A running `wtdaq acquire` whose console is up.
pub struct Acquire {
    /// The child process (stdout as asked for, stderr read by a thread).
    pub child: Child,
    /// The console's URL as the `live:` line prints it (with any token).
    pub url: String,
    /// The rest of stderr, line by line, as it comes.
    pub stderr: mpsc::Receiver<String>,
    /// The stderr lines before the `live:` line.
    pub before: Vec<String>,
}

/// Start `wtdaq acquire ARGS` with this stdout and wait (at most 20 s) for
/// its `live:` line.
pub fn start_acquire(args: &[&str], stdout: Stdio) -> Acquire {
    let mut child = Command::new(super::cli::bin())
        .arg("acquire")
        .args(args)
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = super::cli::stderr_lines(&mut child);
    let mut seen = Vec::new();
    match super::cli::wait_for_line(&rx, Duration::from_secs(20), &mut seen, |l| l.starts_with("live: ")) {
        Some(l) => {
            let url = l["live: ".len()..].split_whitespace().next().unwrap().to_owned();
            Acquire { child, url, stderr: rx, before: seen }
        }
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("no `live:` line on stderr: {seen:?}");
        }
    }
}
