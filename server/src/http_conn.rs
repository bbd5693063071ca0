//! The HTTP listener's bounds on its clients. axum's `serve` keeps a
//! connection for as long as the client holds it, sending nothing
//! included, and accepts as many as arrive: a few hundred idle sockets then
//! take the process's file descriptors, and the next checkpoint fails
//! with "Too many open files". So the listener takes a connection only
//! while it has a free slot (the rest wait in the kernel's backlog), and a
//! connection that moves no byte either way for [`ConnLimits::idle`] is
//! closed, unless one of its requests is being handled: that silence is
//! the server's, not the client's ([`mark_busy`]). A client that
//! trickles a byte every few seconds is never silent for that long, so a
//! request must also reach its handler within [`ConnLimits::request`] of
//! its first byte (hyper's own header timeout needs a timer that
//! `axum::serve` does not give it).

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio::time::{Instant, Sleep};

/// HTTP connections served at once.
pub const MAX_CONNECTIONS: usize = 256;
/// A connection with no traffic for this long is closed (a keep-alive
/// client between requests included).
pub const IDLE: Duration = Duration::from_secs(30);
/// A request's bytes must all be in (up to its handler) within this
/// long of the first one, however steadily they trickle.
pub const REQUEST: Duration = Duration::from_secs(30);

/// How many connections at once, how long one may stay silent, and how
/// long a request may take to arrive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConnLimits {
    pub max: usize,
    pub idle: Duration,
    pub request: Duration,
}

impl Default for ConnLimits {
    fn default() -> Self {
        ConnLimits {
            max: MAX_CONNECTIONS,
            idle: IDLE,
            request: REQUEST,
        }
    }
}

/// A TCP listener that accepts only while a slot is free.
pub struct Bounded {
    inner: TcpListener,
    slots: Arc<Semaphore>,
    limits: ConnLimits,
}

impl Bounded {
    pub fn new(inner: TcpListener, limits: ConnLimits) -> Bounded {
        Bounded {
            inner,
            slots: Arc::new(Semaphore::new(limits.max.max(1))),
            limits,
        }
    }
}

impl axum::serve::Listener for Bounded {
    type Io = Guarded;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Guarded, SocketAddr) {
        let slot = match self.slots.clone().acquire_owned().await {
            Ok(slot) => slot,
            // The semaphore lives as long as the listener and is never
            // closed.
            Err(_) => unreachable!("the HTTP connection semaphore was closed"),
        };
        let (io, addr) = axum::serve::Listener::accept(&mut self.inner).await;
        (Guarded::new(io, slot, self.limits), addr)
    }

    fn local_addr(&self) -> io::Result<SocketAddr> {
        self.inner.local_addr()
    }
}

/// One accepted connection: its slot goes back when it is dropped, and a
/// read or write waiting longer than the idle time since the last byte
/// moved fails with `TimedOut`, which ends the connection, unless a
/// request of the connection is being handled; so does one waiting past
/// the request time since a request's first byte came in, if that
/// request has not reached its handler.
pub struct Guarded {
    io: TcpStream,
    limits: ConnLimits,
    /// Fires at the earlier of `idle_at` and the request's cut.
    deadline: Pin<Box<Sleep>>,
    idle_at: Instant,
    /// When the request now arriving is cut, and the count of requests
    /// started when its first byte came: once the count has moved, it
    /// reached its handler.
    arriving: Option<(Instant, u64)>,
    /// Requests of this connection in their handlers ([`mark_busy`]).
    /// hyper keeps a read pending while it handles a request (to see the
    /// client hang up), so without this a handler silent for the idle
    /// time, a checkpoint on a slow disk say, had its answer cut off.
    busy: Arc<AtomicUsize>,
    /// Requests of this connection that reached their handlers.
    started: Arc<AtomicU64>,
    _slot: OwnedSemaphorePermit,
}

impl Guarded {
    fn new(io: TcpStream, slot: OwnedSemaphorePermit, limits: ConnLimits) -> Guarded {
        let idle_at = Instant::now() + limits.idle;
        Guarded {
            io,
            limits,
            deadline: Box::pin(tokio::time::sleep_until(idle_at)),
            idle_at,
            arriving: None,
            busy: Arc::new(AtomicUsize::new(0)),
            started: Arc::new(AtomicU64::new(0)),
            _slot: slot,
        }
    }

    /// An operation's poll, watched: a finished one restarts the idle
    /// clock, and a read that brought bytes with no request in a handler
    /// starts a request's clock unless that request is still the one
    /// arriving; a waiting one fails once the connection has been silent
    /// too long with none of its requests being handled, or once the
    /// request arriving has taken too long.
    fn watch<T>(
        &mut self,
        cx: &mut Context<'_>,
        poll: Poll<io::Result<T>>,
        read_bytes: bool,
    ) -> Poll<io::Result<T>> {
        if poll.is_ready() {
            let now = Instant::now();
            self.idle_at = now + self.limits.idle;
            if read_bytes {
                let started = self.started.load(Ordering::Acquire);
                let same_request = matches!(self.arriving, Some((_, s)) if s == started);
                if self.busy.load(Ordering::Acquire) > 0 {
                    self.arriving = None;
                } else if !same_request {
                    self.arriving = Some((now + self.limits.request, started));
                }
            }
            self.rearm();
            return poll;
        }
        loop {
            match self.deadline.as_mut().poll(cx) {
                Poll::Pending => return Poll::Pending,
                Poll::Ready(()) => {
                    let now = Instant::now();
                    let busy = self.busy.load(Ordering::Acquire) > 0;
                    if let Some((at, s)) = self.arriving {
                        if busy || s != self.started.load(Ordering::Acquire) {
                            self.arriving = None;
                        } else if now >= at {
                            return Poll::Ready(Err(io::Error::new(
                                io::ErrorKind::TimedOut,
                                "HTTP request not in within the request time",
                            )));
                        }
                    }
                    if now >= self.idle_at {
                        if !busy {
                            return Poll::Ready(Err(io::Error::new(
                                io::ErrorKind::TimedOut,
                                "HTTP connection idle",
                            )));
                        }
                        // Look again one idle time later (the next poll of
                        // the new deadline registers the wake-up).
                        self.idle_at = now + self.limits.idle;
                    }
                    self.rearm();
                }
            }
        }
    }

    /// Both cuts are in the future here, so the next poll waits.
    fn rearm(&mut self) {
        let at = match self.arriving {
            Some((request_at, _)) => request_at.min(self.idle_at),
            None => self.idle_at,
        };
        self.deadline.as_mut().reset(at);
    }
}

/// What a handler knows of its connection: the client's address, and
/// the count of the connection's requests being handled. Given to the
/// router by `into_make_service_with_connect_info::<Conn>()`.
#[derive(Clone, Debug)]
pub struct Conn {
    pub addr: SocketAddr,
    busy: Arc<AtomicUsize>,
    started: Arc<AtomicU64>,
}

impl axum::extract::connect_info::Connected<axum::serve::IncomingStream<'_, Bounded>> for Conn {
    fn connect_info(stream: axum::serve::IncomingStream<'_, Bounded>) -> Conn {
        Conn {
            addr: *stream.remote_addr(),
            busy: stream.io().busy.clone(),
            started: stream.io().started.clone(),
        }
    }
}

/// Middleware: the connection counts as busy from the request's arrival
/// until its handler has made the response (or was dropped), so the idle
/// cut does not end it meanwhile. Writing the response moves bytes, which
/// restarts the idle clock as any traffic does.
pub async fn mark_busy(
    axum::extract::ConnectInfo(conn): axum::extract::ConnectInfo<Conn>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    struct Busy(Arc<AtomicUsize>);
    impl Drop for Busy {
        fn drop(&mut self) {
            self.0.fetch_sub(1, Ordering::AcqRel);
        }
    }
    conn.busy.fetch_add(1, Ordering::AcqRel);
    conn.started.fetch_add(1, Ordering::AcqRel);
    let _busy = Busy(conn.busy);
    next.run(req).await
}

/// `app` served on `listener` with the connection bounds: the slots, the
/// idle cut, and the busy mark that keeps the cut off a request being
/// handled.
pub fn serve(
    listener: Bounded,
    app: axum::Router,
) -> axum::serve::Serve<
    Bounded,
    axum::extract::connect_info::IntoMakeServiceWithConnectInfo<axum::Router, Conn>,
    axum::middleware::AddExtension<axum::Router, axum::extract::ConnectInfo<Conn>>,
> {
    let app = app.layer(axum::middleware::from_fn(mark_busy));
    axum::serve(listener, app.into_make_service_with_connect_info::<Conn>())
}

impl AsyncRead for Guarded {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let me = self.get_mut();
        let before = buf.filled().len();
        let poll = Pin::new(&mut me.io).poll_read(cx, buf);
        let read_bytes = matches!(poll, Poll::Ready(Ok(()))) && buf.filled().len() > before;
        me.watch(cx, poll, read_bytes)
    }
}

impl AsyncWrite for Guarded {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let me = self.get_mut();
        let poll = Pin::new(&mut me.io).poll_write(cx, buf);
        me.watch(cx, poll, false)
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().io).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().io).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let me = self.get_mut();
        let poll = Pin::new(&mut me.io).poll_write_vectored(cx, bufs);
        me.watch(cx, poll, false)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::routing::get;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    /// Bound on any wait here: far above the idle times used, so only a
    /// hang fails it.
    const HANG: Duration = Duration::from_secs(30);

    async fn serve(limits: ConnLimits) -> SocketAddr {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        let app = axum::Router::new()
            .route("/health", get(|| async { "ok" }))
            .route(
                "/slow",
                get(|| async {
                    // Silent for three idle times of the tests below.
                    tokio::time::sleep(Duration::from_millis(900)).await;
                    "done"
                }),
            );
        tokio::spawn(async move { super::serve(Bounded::new(l, limits), app).await });
        addr
    }

    async fn get_health(s: &mut TcpStream) -> String {
        s.write_all(b"GET /health HTTP/1.1\r\nhost: x\r\nconnection: close\r\n\r\n")
            .await
            .unwrap();
        let mut out = String::new();
        tokio::time::timeout(HANG, s.read_to_string(&mut out))
            .await
            .expect("an answer")
            .unwrap();
        out
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_silent_connection_is_closed() {
        let idle = Duration::from_millis(300);
        let addr = serve(ConnLimits {
            max: 4,
            idle,
            ..ConnLimits::default()
        })
        .await;
        // Half a request, then silence.
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.write_all(b"GET /health HTTP/1.1\r\n").await.unwrap();
        let mut buf = [0u8; 64];
        let n = tokio::time::timeout(HANG, s.read(&mut buf))
            .await
            .expect("the server closes it");
        assert!(matches!(n, Ok(0) | Err(_)), "{n:?}");
        // The server still answers others.
        let mut s = TcpStream::connect(addr).await.unwrap();
        assert!(get_health(&mut s).await.ends_with("ok"));
    }

    /// A handler silent for longer than the idle time still gets its
    /// answer out (hyper's pending read during it once timed out and cut
    /// the connection), and the connection is cut once idle after it.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_slow_handler_is_not_cut_as_idle() {
        let idle = Duration::from_millis(300);
        let addr = serve(ConnLimits {
            max: 4,
            idle,
            ..ConnLimits::default()
        })
        .await;
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.write_all(b"GET /slow HTTP/1.1\r\nhost: x\r\n\r\n")
            .await
            .unwrap();
        let mut seen = Vec::new();
        let mut buf = [0u8; 256];
        while !String::from_utf8_lossy(&seen).ends_with("done") {
            let n = tokio::time::timeout(HANG, s.read(&mut buf))
                .await
                .expect("no hang")
                .unwrap_or(0);
            assert!(n > 0, "cut before the answer: {seen:?}");
            seen.extend_from_slice(&buf[..n]);
        }
        // Kept alive, then idle: closed.
        let n = tokio::time::timeout(HANG, s.read(&mut buf))
            .await
            .expect("the server closes it");
        assert!(matches!(n, Ok(0) | Err(_)), "{n:?}");
    }

    /// Reads until `needle` has come (or the server closed: the text so
    /// far).
    async fn read_until(s: &mut TcpStream, needle: &str) -> String {
        let mut seen = Vec::new();
        let mut buf = [0u8; 256];
        while !String::from_utf8_lossy(&seen).contains(needle) {
            let n = tokio::time::timeout(HANG, s.read(&mut buf))
                .await
                .expect("no hang")
                .unwrap_or(0);
            if n == 0 {
                break;
            }
            seen.extend_from_slice(&buf[..n]);
        }
        String::from_utf8_lossy(&seen).into_owned()
    }

    /// A client that sends a header byte every 20 ms is never idle, yet
    /// would hold its slot for as long as it likes: its request is cut
    /// once the request time since its first byte has passed.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_trickled_request_is_cut_at_the_request_time() {
        let limits = ConnLimits {
            max: 4,
            idle: Duration::from_millis(500),
            request: Duration::from_millis(300),
        };
        let addr = serve(limits).await;
        let s = TcpStream::connect(addr).await.unwrap();
        let (mut rd, mut wr) = s.into_split();
        let reader = tokio::spawn(async move {
            let mut out = Vec::new();
            let _ = tokio::time::timeout(HANG, rd.read_to_end(&mut out)).await;
            String::from_utf8_lossy(&out).into_owned()
        });
        // 1000 bytes at one per 20 ms: 20 s, far past the request time.
        let total = 1000;
        let mut sent = 0;
        wr.write_all(b"GET /health HTTP/1.1\r\nhost: x\r\nx-pad: ")
            .await
            .unwrap();
        while sent < total && !reader.is_finished() {
            if wr.write_all(b"a").await.is_err() {
                break;
            }
            sent += 1;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        if sent == total {
            let _ = wr.write_all(b"\r\nconnection: close\r\n\r\n").await;
        }
        let answer = reader.await.unwrap();
        assert!(sent < total, "the whole trickled request went in");
        assert!(!answer.contains("200"), "answered: {answer}");
    }

    /// Each request of a kept-alive connection has its own request time,
    /// counted from its own first byte (an unrouted one, answered 404,
    /// included), so pauses between requests longer than the request
    /// time, but not the idle time, cut nothing.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn each_kept_alive_request_has_its_own_request_time() {
        let limits = ConnLimits {
            max: 4,
            idle: Duration::from_secs(20),
            request: Duration::from_millis(200),
        };
        let addr = serve(limits).await;
        let mut s = TcpStream::connect(addr).await.unwrap();
        for path in ["/health", "/missing", "/health"] {
            let req = format!("GET {path} HTTP/1.1\r\nhost: x\r\n\r\n");
            s.write_all(req.as_bytes()).await.unwrap();
            let want = if path == "/health" { "ok" } else { "404" };
            let answer = read_until(&mut s, want).await;
            assert!(answer.contains(want), "{path}: {answer:?}");
            // Twice the request time between requests.
            tokio::time::sleep(Duration::from_millis(400)).await;
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn connections_beyond_the_cap_wait_for_a_slot() {
        let idle = Duration::from_secs(600);
        let addr = serve(ConnLimits {
            max: 2,
            idle,
            ..ConnLimits::default()
        })
        .await;
        let mut held: Vec<TcpStream> = Vec::new();
        for _ in 0..2 {
            let mut s = TcpStream::connect(addr).await.unwrap();
            s.write_all(b"GET /health HTTP/1.1\r\nhost: x\r\n\r\n")
                .await
                .unwrap();
            // Answered, and kept alive: the slot stays taken.
            let mut buf = [0u8; 256];
            let n = tokio::time::timeout(HANG, s.read(&mut buf))
                .await
                .unwrap()
                .unwrap();
            assert!(n > 0);
            held.push(s);
        }
        let mut third = TcpStream::connect(addr).await.unwrap();
        third
            .write_all(b"GET /health HTTP/1.1\r\nhost: x\r\nconnection: close\r\n\r\n")
            .await
            .unwrap();
        let mut buf = [0u8; 256];
        let early = tokio::time::timeout(Duration::from_millis(500), third.read(&mut buf)).await;
        assert!(early.is_err(), "answered with every slot taken: {early:?}");
        drop(held.pop());
        let mut out = String::new();
        tokio::time::timeout(HANG, third.read_to_string(&mut out))
            .await
            .expect("answered once a slot is free")
            .unwrap();
        assert!(out.ends_with("ok"), "{out}");
    }
}
