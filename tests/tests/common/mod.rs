//! Shared helpers: a daemon on a free loopback port, a client, raw queries.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use topoq_client::Client;
use topoq_proto::BrainId;
use topoq_proto::{ErrorReply, Limits};
use topoq_server::daemon::{self, BrainSpec, Daemon, Options};
use topoq_server::learn::config::LearnerConfig;

mod support;
#[allow(unused_imports)] // each test binary uses its own subset
pub use support::{example_config, free_endpoint, free_port, listening_peer, t, HANG};

#[derive(Default)]
pub struct Setup {
    pub limits: Limits,
    pub state_dir: Option<PathBuf>,
    pub http_token: Option<String>,
    /// The brains served; none means `default` alone.
    pub brains: Vec<BrainSpec>,
}

/// A daemon listening on a free loopback port, HTTP on 127.0.0.1:0.
pub async fn daemon(s: Setup) -> (Daemon, String) {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = t(daemon::start(Options {
        listen: vec![ep.clone()],
        http: Some("127.0.0.1:0".parse().unwrap()),
        state_dir: s.state_dir,
        http_token: s.http_token,
        limits: s.limits,
        brains: s.brains,
        ..Options::default()
    }))
    .await
    .expect("daemon starts");
    (d, ep)
}

/// A runtime for a daemon that blocking callers (the simulator's remote
/// mode) reach from outside it: the test thread stays outside both.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// Writes `cfg` to `dir/dock.config.json`, for `--brain dock=FILE`.
pub fn brain_file(dir: &Path, cfg: &LearnerConfig) -> PathBuf {
    let f = dir.join("dock.config.json");
    std::fs::write(&f, serde_json::to_vec_pretty(cfg).unwrap()).unwrap();
    f
}

/// A daemon on `rt` listening on `ep`, HTTP on 127.0.0.1:0, serving brain
/// `dock` from the configuration file `config`, with `state` as its state
/// directory if given.
pub fn dock_daemon(
    rt: &tokio::runtime::Runtime,
    ep: &str,
    state: Option<&Path>,
    config: &Path,
) -> Daemon {
    let dock = BrainSpec {
        name: BrainId::new("dock").unwrap(),
        config: Some(config.to_path_buf()),
    };
    serving(
        rt,
        ep,
        vec![dock],
        Some("127.0.0.1:0".parse().unwrap()),
        state,
    )
}

/// A daemon serving brain `dock` from `lcfg`, without a state directory,
/// on a free loopback port and its own runtime (see [`dock_daemon`]).
pub struct DockServed {
    pub rt: tokio::runtime::Runtime,
    pub ep: String,
    pub d: Daemon,
    /// Holds the configuration file for as long as the daemon runs.
    pub config_dir: tempfile::TempDir,
}

pub fn dock_served(lcfg: &LearnerConfig) -> DockServed {
    let config_dir = tempfile::tempdir().unwrap();
    let config = brain_file(config_dir.path(), lcfg);
    let rt = runtime();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = dock_daemon(&rt, &ep, None, &config);
    DockServed {
        rt,
        ep,
        d,
        config_dir,
    }
}

/// A daemon on `rt` listening on `ep`, serving `brains`, with HTTP on
/// `http` and `state` as its state directory if given.
pub fn serving(
    rt: &tokio::runtime::Runtime,
    ep: &str,
    brains: Vec<BrainSpec>,
    http: Option<std::net::SocketAddr>,
    state: Option<&Path>,
) -> Daemon {
    rt.block_on(t(daemon::start(Options {
        listen: vec![ep.to_owned()],
        http,
        state_dir: state.map(Path::to_path_buf),
        brains,
        ..Options::default()
    })))
    .expect("daemon starts")
}

/// A client connected to `ep`, once the daemon's queryables are routed to
/// it: a query for a brain no daemon serves is answered (by the daemon's
/// catch-all, declared after every brain's queryables, so those are known
/// too). Single raw queries, which do not ask again, can go at once.
pub async fn client(ep: &str) -> Client {
    let c = t(Client::connect(ep)).await.expect("client connects");
    t(async {
        loop {
            let replies = c
                .session()
                .get("topoq/v1/probe-not-served/info")
                .timeout(Duration::from_secs(5))
                .await
                .unwrap();
            if replies.recv_async().await.is_ok() {
                return;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    c
}

/// Waits until the daemon's session sees a subscriber matching `key` (or,
/// with `want` false, none): its puts on `key` then reach the subscriber,
/// which a fixed sleep only hoped for.
pub async fn subscribed(d: &Daemon, key: &str, want: bool) {
    let p = t(d.session().declare_publisher(key.to_owned()))
        .await
        .unwrap();
    t(async {
        while t(p.matching_status()).await.unwrap().matching() != want {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    t(p.undeclare()).await.unwrap();
}

/// One raw query: the reply bytes, or the error reply.
pub async fn raw(c: &Client, key: &str, body: Vec<u8>) -> Result<Vec<u8>, ErrorReply> {
    let replies = t(c
        .session()
        .get(key)
        .payload(body)
        // Only a hang reaches this; the guard below fires just after.
        .timeout(HANG - Duration::from_secs(1)))
    .await
    .unwrap();
    let mut err = None;
    while let Ok(r) = t(replies.recv_async()).await {
        match r.result() {
            Ok(s) => return Ok(s.payload().to_bytes().into_owned()),
            Err(e) => {
                err = Some(serde_json::from_slice(&e.payload().to_bytes()).expect("error JSON"))
            }
        }
    }
    Err(err.expect("some reply"))
}

/// A tiny HTTP/1.1 client: (status, body).
pub async fn http(
    addr: std::net::SocketAddr,
    method: &str,
    path: &str,
    auth: Option<&str>,
) -> (u16, Vec<u8>) {
    let mut s = t(tokio::net::TcpStream::connect(addr)).await.unwrap();
    let auth = auth
        .map(|a| format!("Authorization: Bearer {a}\r\n"))
        .unwrap_or_default();
    let req = format!("{method} {path} HTTP/1.1\r\nHost: x\r\n{auth}Content-Length: 0\r\nConnection: close\r\n\r\n");
    t(s.write_all(req.as_bytes())).await.unwrap();
    let mut buf = Vec::new();
    t(s.read_to_end(&mut buf)).await.unwrap();
    let head_end = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("headers")
        + 4;
    let head = String::from_utf8_lossy(&buf[..head_end]).to_string();
    let status: u16 = head.split(' ').nth(1).unwrap().parse().unwrap();
    let mut body = buf[head_end..].to_vec();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        body = dechunk(&body);
    }
    (status, body)
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let nl = b.windows(2).position(|w| w == b"\r\n").unwrap();
        let n = usize::from_str_radix(std::str::from_utf8(&b[..nl]).unwrap().trim(), 16).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&b[nl + 2..nl + 2 + n]);
        b = &b[nl + 2 + n + 2..];
    }
}
