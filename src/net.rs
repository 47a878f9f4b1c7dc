//! The HTTP/1.1 accept loop: a connection limit, header-read and idle timeouts, graceful
//! shutdown, and hyper's own automatic rejections rewritten into the API's error shape.
//!
//! hyper answers a request it cannot parse (bad header syntax: 400, a URI over 64 KiB: 414,
//! too many or too large headers: 431) by itself, with an empty body, before any service
//! runs. [`ShapedIo`] sits between hyper and the socket and replaces exactly those
//! responses (a bare head with `content-length: 0` and one of those three statuses: the
//! application never sends an error without a JSON body) by the same status with an
//! `Error` document. hyper closes the connection after them, so nothing follows on the wire.

use axum::body::Body;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::io;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Semaphore};
use tower::ServiceExt as _;

/// Most request headers hyper accepts (more is 431).
pub const MAX_HEADERS: usize = 100;
/// Largest request head (request line and headers) hyper buffers, bytes (more is 431).
pub const MAX_HEAD_BYTES: usize = 64 * 1024;

/// Connection-level limits (the `serve` flags `--header-read-timeout-secs`,
/// `--idle-timeout-secs` and `--max-connections`).
#[derive(Debug, Clone, Copy)]
pub struct ConnLimits {
    /// Time to receive a request's complete head, counted from when the connection is ready
    /// for a request (so it also bounds a keep-alive connection waiting for its next one).
    pub header_read_timeout: Duration,
    /// A connection with no bytes read or written for this long, and no request being
    /// handled, is closed.
    pub idle_timeout: Duration,
    /// Open connections at most; one more is answered 503 in the error shape and closed.
    pub max_connections: usize,
}

/// Serves `app` on `listener` until `stop` turns true, then stops accepting, lets in-flight
/// requests finish and closes idle connections.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnLimits,
    mut stop: watch::Receiver<bool>,
) -> io::Result<()> {
    let permits = Arc::new(Semaphore::new(limits.max_connections));
    let refusals = Arc::new(Semaphore::new(MAX_REFUSING));
    let graceful = hyper_util::server::graceful::GracefulShutdown::new();
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout)
        .max_headers(MAX_HEADERS)
        .max_header_size(MAX_HEAD_BYTES);
    loop {
        let accepted = tokio::select! {
            a = listener.accept() => a,
            _ = stop.wait_for(|s| *s) => break,
        };
        let (stream, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                // Out of file descriptors and the like: wait a little instead of spinning.
                tracing::warn!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Ok(permit) = permits.clone().try_acquire_owned() else {
            refuse(stream, limits.max_connections, &refusals);
            continue;
        };
        let _ = stream.set_nodelay(true);
        let activity = Arc::new(Activity::new());
        let io = TokioIo::new(ShapedIo::new(stream, activity.clone()));
        let service = {
            let activity = activity.clone();
            let app = app.clone();
            hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
                let busy = InFlight::enter(activity.clone());
                let call = app.clone().oneshot(req.map(Body::new));
                async move {
                    let response = call.await;
                    drop(busy);
                    response
                }
            })
        };
        let conn = graceful.watch(http.serve_connection(io, service));
        let idle = limits.idle_timeout;
        tokio::spawn(async move {
            let _permit = permit;
            tokio::select! {
                r = conn => {
                    if let Err(e) = r {
                        tracing::debug!(%peer, error = %e, "connection ended with an error");
                    }
                }
                _ = activity.idle_for(idle) => {
                    tracing::debug!(%peer, "idle connection closed");
                }
            }
        });
    }
    drop(listener);
    graceful.shutdown().await;
    Ok(())
}

/// Connections over the limit being answered at once; beyond this they are just closed.
const MAX_REFUSING: usize = 64;

/// Answers a connection over the limit with 503 in the error shape and closes it. The
/// request is read and discarded for up to a second first, so that closing a socket with
/// unread data (which sends a reset) does not destroy the answer before the client reads it.
fn refuse(stream: TcpStream, limit: usize, refusals: &Arc<Semaphore>) {
    tracing::warn!(limit, "connection refused: too many open connections");
    let Ok(slot) = refusals.clone().try_acquire_owned() else {
        return;
    };
    tokio::spawn(async move {
        use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
        let _slot = slot;
        let mut stream = stream;
        let body = error_body(
            "too_many_connections",
            &format!("the server has its limit of {limit} open connections (--max-connections); retry later"),
        );
        let response = format!(
            "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\ncontent-length: {}\r\nretry-after: 1\r\nconnection: close\r\n\r\n{body}",
            body.len()
        );
        let linger = async {
            stream.write_all(response.as_bytes()).await?;
            stream.shutdown().await?;
            let mut sink = [0u8; 4096];
            while stream.read(&mut sink).await? > 0 {}
            Ok::<(), io::Error>(())
        };
        let _ = tokio::time::timeout(Duration::from_secs(1), linger).await;
    });
}

/// `{"error": {"code", "message", "path": null}}` as text.
fn error_body(code: &str, message: &str) -> String {
    serde_json::json!({"error": {"code": code, "message": message, "path": null}}).to_string()
}

/// When a connection last moved a byte, and how many of its requests are being handled.
struct Activity {
    start: Instant,
    /// Milliseconds since `start` of the last read or write.
    last_ms: AtomicU64,
    in_flight: AtomicUsize,
}

impl Activity {
    fn new() -> Activity {
        Activity {
            start: Instant::now(),
            last_ms: AtomicU64::new(0),
            in_flight: AtomicUsize::new(0),
        }
    }

    fn touch(&self) {
        let ms = self.start.elapsed().as_millis() as u64;
        self.last_ms.store(ms, Ordering::Relaxed);
    }

    /// Resolves once the connection has been idle (no bytes, no request in a handler) for
    /// `limit`.
    async fn idle_for(&self, limit: Duration) {
        loop {
            let last = self.start + Duration::from_millis(self.last_ms.load(Ordering::Relaxed));
            let deadline = last + limit;
            if Instant::now() >= deadline {
                if self.in_flight.load(Ordering::Acquire) == 0 {
                    return;
                }
                // A handler is working: look again later.
                tokio::time::sleep(limit.min(Duration::from_secs(1))).await;
                continue;
            }
            tokio::time::sleep_until(deadline.into()).await;
        }
    }
}

/// Counts a request as in flight while it lives; touches the activity clock at both ends.
struct InFlight(Arc<Activity>);

impl InFlight {
    fn enter(a: Arc<Activity>) -> InFlight {
        a.in_flight.fetch_add(1, Ordering::AcqRel);
        a.touch();
        InFlight(a)
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        self.0.touch();
        self.0.in_flight.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A replacement response being written in place of hyper's bare one.
struct Replacement {
    bytes: Vec<u8>,
    written: usize,
    /// What to report to hyper as written once done: the length of its original buffer.
    report: usize,
}

/// The socket as hyper sees it: counts activity and rewrites hyper's bare parse-error
/// responses (see the module doc).
pub struct ShapedIo {
    inner: TcpStream,
    activity: Arc<Activity>,
    replacing: Option<Replacement>,
}

impl ShapedIo {
    fn new(inner: TcpStream, activity: Arc<Activity>) -> ShapedIo {
        ShapedIo {
            inner,
            activity,
            replacing: None,
        }
    }

    fn drive_replacement(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<usize>> {
        loop {
            let Some(r) = self.replacing.as_mut() else {
                return Poll::Ready(Ok(0));
            };
            if r.written == r.bytes.len() {
                let report = r.report;
                self.replacing = None;
                return Poll::Ready(Ok(report));
            }
            match Pin::new(&mut self.inner).poll_write(cx, &r.bytes[r.written..]) {
                Poll::Ready(Ok(0)) => return Poll::Ready(Err(io::ErrorKind::WriteZero.into())),
                Poll::Ready(Ok(n)) => {
                    r.written += n;
                    self.activity.touch();
                }
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Pending => return Poll::Pending,
            }
        }
    }
}

/// hyper's automatic response to a request it could not parse, rewritten with an `Error`
/// body; None for anything else.
pub fn shape_bare_error(head: &[u8]) -> Option<Vec<u8>> {
    let (code, message) = if head.starts_with(b"HTTP/1.1 400 ") {
        (
            "malformed_request",
            "the request could not be parsed as HTTP/1.1 (request line or header syntax)",
        )
    } else if head.starts_with(b"HTTP/1.1 414 ") {
        (
            "uri_too_long",
            "the request URI is longer than the server accepts",
        )
    } else if head.starts_with(b"HTTP/1.1 431 ") {
        (
            "headers_too_large",
            "the request has more than 100 headers or a head over 64 KiB",
        )
    } else {
        return None;
    };
    let text = std::str::from_utf8(head).ok()?;
    let end = text.find("\r\n\r\n")?;
    if end + 4 != text.len() {
        return None;
    }
    let mut lines = text[..end].split("\r\n");
    let status_line = lines.next()?;
    let mut kept = Vec::new();
    let mut empty = false;
    for line in lines {
        let (name, value) = line.split_once(':')?;
        if name.eq_ignore_ascii_case("content-length") {
            empty = value.trim() == "0";
        } else if !name.eq_ignore_ascii_case("connection") {
            kept.push(line);
        }
    }
    if !empty {
        return None;
    }
    let body = error_body(code, message);
    let mut out = format!("{status_line}\r\n");
    for line in kept {
        out.push_str(line);
        out.push_str("\r\n");
    }
    out.push_str(&format!(
        "content-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n{body}",
        body.len()
    ));
    Some(out.into_bytes())
}

impl AsyncRead for ShapedIo {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let r = Pin::new(&mut this.inner).poll_read(cx, buf);
        if matches!(r, Poll::Ready(Ok(()))) && buf.filled().len() > before {
            this.activity.touch();
        }
        r
    }
}

impl AsyncWrite for ShapedIo {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        if this.replacing.is_none() {
            if let Some(bytes) = shape_bare_error(buf) {
                this.replacing = Some(Replacement {
                    bytes,
                    written: 0,
                    report: buf.len(),
                });
            }
        }
        if this.replacing.is_some() {
            return this.drive_replacement(cx);
        }
        let r = Pin::new(&mut this.inner).poll_write(cx, buf);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            this.activity.touch();
        }
        r
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        // A bare error head is always one buffer on its own.
        let live: Vec<&io::IoSlice<'_>> = bufs.iter().filter(|b| !b.is_empty()).collect();
        if this.replacing.is_some() || (live.len() == 1 && shape_bare_error(live[0]).is_some()) {
            let first: &[u8] = live.first().map_or(&[], |b| b);
            return Pin::new(this).poll_write(cx, first);
        }
        let r = Pin::new(&mut this.inner).poll_write_vectored(cx, bufs);
        if matches!(r, Poll::Ready(Ok(n)) if n > 0) {
            this.activity.touch();
        }
        r
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        if this.replacing.is_some() {
            match this.drive_replacement(cx) {
                Poll::Ready(Ok(_)) => {}
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Pending => return Poll::Pending,
            }
        }
        Pin::new(&mut this.inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::shape_bare_error;

    #[test]
    fn only_bare_parse_error_heads_are_rewritten() {
        let bare = b"HTTP/1.1 431 Request Header Fields Too Large\r\ncontent-length: 0\r\ndate: Fri, 18 Dec 2026 06:00:00 GMT\r\n\r\n";
        let shaped = String::from_utf8(shape_bare_error(bare).expect("rewritten")).unwrap();
        assert!(shaped.starts_with("HTTP/1.1 431 "), "{shaped}");
        let (head, body) = shaped.split_once("\r\n\r\n").unwrap();
        assert!(head.contains(&format!("content-length: {}", body.len())));
        assert!(head.contains("date: "));
        let v: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(v["error"]["code"], "headers_too_large");
        // An application response with a body, or another status, passes through.
        assert!(
            shape_bare_error(b"HTTP/1.1 400 Bad Request\r\ncontent-length: 12\r\n\r\n").is_none()
        );
        assert!(shape_bare_error(b"HTTP/1.1 404 Not Found\r\ncontent-length: 0\r\n\r\n").is_none());
        assert!(
            shape_bare_error(b"HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\n\r\n{}").is_none()
        );
    }
}
