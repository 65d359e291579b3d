//! The console's HTTP side (docs/contracts.md §7), with axum on the
//! daemon's tokio runtime.
//!
//! | request | answer |
//! |---|---|
//! | `GET /` | the embedded page (`page.html`), self-contained |
//! | `GET /api/status` | the status object, JSON |
//! | `GET /api/stream` | server-sent events: `status` 5 times a second, `event` as recorded |
//! | `GET /api/history` | the whole run so far, 0.5 s apart, for the run-long charts |
//! | `POST /api/mark` | a `mark` event (`start`, `end`, body or `?kind=`); answers the event |
//!
//! Bound to a loopback address, anyone on the machine may mark. Bound to any
//! other address a token is needed for every request that changes anything
//! (`--live-token`, or one generated and printed): `Authorization: Bearer
//! TOKEN`, or `?token=TOKEN` (the page passes on the one in its own address).
//! Requests that only read need none.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::DefaultBodyLimit;
use axum::extract::{Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use tokio::sync::watch;

use super::Console;
use crate::acquire::error::AcquireError;

/// The page, embedded in the binary.
pub(super) const PAGE_HTML: &str = include_str!("page.html");

/// The largest mark body taken (`start` or `end` needs 5 bytes); a larger one is refused with 413.
pub(super) const MAX_MARK_BODY: usize = 1024;

/// How often the status goes to the SSE clients.
pub(super) const PUBLISH_EVERY: Duration = Duration::from_millis(200);

#[derive(Clone)]
struct AppState {
    console: Arc<Console>,
    token: Option<Arc<str>>,
    closed: watch::Receiver<bool>,
}

/// A running console server.
pub(crate) struct LiveServer {
    /// `http://HOST:PORT/`.
    pub url: String,
    /// The token marks need (`None` on loopback without `--live-token`).
    pub token: Option<String>,
    close: watch::Sender<bool>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl LiveServer {
    /// Stop serving: end the streams, close the listener.
    pub(crate) async fn stop(self) {
        let _ = self.close.send(true);
        for t in self.tasks {
            let _ = tokio::time::timeout(Duration::from_secs(2), t).await;
        }
    }
}

fn random_token() -> String {
    format!("{:016x}{:016x}", rand::random::<u64>(), rand::random::<u64>())
}

/// The longest `--live-token` taken, bytes.
pub(crate) const MAX_TOKEN_LEN: usize = 256;

/// Check a `--live-token`: printable, no spaces, at most [`MAX_TOKEN_LEN`] bytes.
pub(crate) fn check_token(t: &str) -> Result<(), AcquireError> {
    if t.is_empty() {
        return Err(AcquireError::EmptyToken);
    }
    if t.len() > MAX_TOKEN_LEN {
        return Err(AcquireError::Token {
            reason: format!("{} bytes long; expected at most {MAX_TOKEN_LEN}", t.len()),
        });
    }
    if let Some(c) = t.chars().find(|c| c.is_whitespace() || c.is_control()) {
        return Err(AcquireError::Token {
            reason: format!("holds {c:?}; expected printable characters without spaces"),
        });
    }
    Ok(())
}

/// The addresses `HOST:PORT` names (a host name is resolved); an error names
/// `--live` and what it expects.
pub(crate) fn resolve(addr: &str) -> Result<Vec<SocketAddr>, AcquireError> {
    use std::net::ToSocketAddrs;
    let refused = |reason: String| AcquireError::LiveResolve { addr: addr.to_owned(), reason };
    let found: Vec<SocketAddr> = addr.to_socket_addrs().map_err(|e| refused(e.to_string()))?.collect();
    if found.is_empty() {
        return Err(refused("the host name resolves to no address".into()));
    }
    Ok(found)
}

/// A console's listener, bound before the run folder is created (so that a
/// bad `--live` never leaves a run behind), and the token marks need.
pub(crate) struct Bound {
    listener: tokio::net::TcpListener,
    token: Option<String>,
    /// `--live` as given, for errors.
    addr: String,
}

/// Bind `addr` (`HOST:PORT`; a taken port falls back to a free one on the
/// same host) and settle the token.
pub(crate) async fn bind(addr: &str, token: Option<String>) -> Result<Bound, AcquireError> {
    if let Some(t) = &token {
        check_token(t)?;
    }
    let listen = |what| move |source| AcquireError::Listen { addr: addr.to_owned(), what, source };
    let mut last = None;
    let mut listener = None;
    for want in resolve(addr)? {
        match tokio::net::TcpListener::bind(want).await {
            Ok(l) => {
                listener = Some(l);
                break;
            }
            Err(e) if e.kind() == std::io::ErrorKind::AddrInUse => {
                let free = SocketAddr::new(want.ip(), 0);
                listener = Some(
                    tokio::net::TcpListener::bind(free)
                        .await
                        .map_err(listen("the port is taken and no free one could be had"))?,
                );
                break;
            }
            Err(e) => last = Some(e),
        }
    }
    let Some(listener) = listener else {
        let e =
            last.unwrap_or_else(|| std::io::Error::new(std::io::ErrorKind::AddrNotAvailable, "no address"));
        return Err(listen("cannot listen")(e));
    };
    let bound = listener.local_addr().map_err(listen("the bound address"))?;
    let token = match token {
        Some(t) => Some(t),
        None if !bound.ip().is_loopback() => Some(random_token()),
        None => None,
    };
    Ok(Bound { listener, token, addr: addr.to_owned() })
}

/// Start the publisher and serve on a [`bind`]'s listener until [`LiveServer::stop`].
pub(crate) async fn serve(console: Arc<Console>, bound: Bound) -> Result<LiveServer, AcquireError> {
    let Bound { listener, token, addr } = bound;
    let bound = listener.local_addr().map_err(|source| AcquireError::Listen {
        addr,
        what: "the bound address",
        source,
    })?;
    let (close, closed) = watch::channel(false);
    let state =
        AppState { console: console.clone(), token: token.clone().map(Into::into), closed: closed.clone() };
    let app = Router::new()
        .route("/", get(page))
        .route("/api/status", get(status))
        .route("/api/stream", get(stream))
        .route("/api/history", get(history))
        .route("/api/mark", post(mark).layer(DefaultBodyLimit::max(MAX_MARK_BODY)))
        .with_state(state);
    let mut done = closed.clone();
    let server = tokio::spawn(async move {
        let _ = axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                let _ = done.wait_for(|c| *c).await;
            })
            .await;
    });
    let mut done = closed.clone();
    let publisher = tokio::spawn(async move {
        let mut iv = tokio::time::interval(PUBLISH_EVERY);
        iv.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut k = 0u64;
        loop {
            tokio::select! {
                _ = done.wait_for(|c| *c) => return,
                _ = iv.tick() => {}
            }
            k += 1;
            if k.is_multiple_of(5) {
                let c = console.clone();
                let _ = tokio::task::spawn_blocking(move || c.recompute()).await;
            }
            console.publish();
        }
    });
    let host = if bound.ip().is_unspecified() { "127.0.0.1".to_owned() } else { bound.ip().to_string() };
    let host = if bound.is_ipv6() { format!("[{host}]") } else { host };
    Ok(LiveServer {
        url: format!("http://{host}:{}/", bound.port()),
        token,
        close,
        tasks: vec![server, publisher],
    })
}

async fn page() -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
            // Nothing from the network: scripts and styles are inline.
            (
                header::CONTENT_SECURITY_POLICY,
                "default-src 'self'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src 'self' data:",
            ),
        ],
        PAGE_HTML,
    )
}

fn json_response(v: serde_json::Value) -> Response {
    ([(header::CONTENT_TYPE, "application/json"), (header::CACHE_CONTROL, "no-store")], v.to_string())
        .into_response()
}

async fn status(State(s): State<AppState>) -> Response {
    json_response(s.console.status())
}

async fn history(State(s): State<AppState>) -> Response {
    json_response(s.console.history(5))
}

async fn stream(State(s): State<AppState>) -> Response {
    let first: Arc<str> = format!("retry: 1000\nevent: status\ndata: {}\n\n", s.console.status()).into();
    let rx = s.console.subscribe();
    let closed = s.closed.clone();
    let body = futures_util::stream::unfold(
        (Some(first), rx, closed),
        |(mut first, mut rx, mut closed)| async move {
            if let Some(f) = first.take() {
                return Some((
                    Ok::<_, std::convert::Infallible>(Bytes::from(f.to_string())),
                    (None, rx, closed),
                ));
            }
            loop {
                let r = tokio::select! {
                    _ = closed.wait_for(|c| *c) => return None,
                    r = rx.recv() => r,
                };
                match r {
                    Ok(f) => return Some((Ok(Bytes::from(f.to_string())), (None, rx, closed))),
                    // A slow client skips frames; the next status makes it whole.
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => return None,
                }
            }
        },
    );
    Response::builder()
        .header(header::CONTENT_TYPE, "text/event-stream")
        .header(header::CACHE_CONTROL, "no-store")
        .body(Body::from_stream(body))
        .unwrap_or_else(|_| StatusCode::INTERNAL_SERVER_ERROR.into_response())
}

#[derive(serde::Deserialize)]
struct MarkQuery {
    kind: Option<String>,
    token: Option<String>,
}

fn error(code: StatusCode, message: &str) -> Response {
    (code, [(header::CONTENT_TYPE, "application/json")], serde_json::json!({ "error": message }).to_string())
        .into_response()
}

async fn mark(
    State(s): State<AppState>,
    Query(q): Query<MarkQuery>,
    headers: HeaderMap,
    body: Bytes,
) -> Response {
    if let Some(want) = &s.token {
        let bearer = headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim);
        let given = bearer.or(q.token.as_deref());
        if given != Some(want.as_ref()) {
            return error(
                StatusCode::UNAUTHORIZED,
                "this console is reachable beyond this machine, so a mark needs the token printed by wtdaq acquire (Authorization: Bearer TOKEN, or ?token=TOKEN)",
            );
        }
    }
    let text = String::from_utf8_lossy(&body);
    let kind = q.kind.as_deref().unwrap_or(text.trim());
    match s.console.mark(kind) {
        Ok(ev) => json_response(serde_json::to_value(ev).unwrap_or_default()),
        Err(e) => error(StatusCode::BAD_REQUEST, &e.to_string()),
    }
}
