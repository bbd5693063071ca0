//! What the tests of every crate share, without a crate of their own:
//! the hang bound, free loopback ports and the example zenoh configs.
//! Included by path from `server/tests`, `client/tests` and here.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::time::Duration;

/// Generous: only there so a broken test fails instead of hanging, never a
/// speed target.
pub const HANG: Duration = Duration::from_secs(60);

pub async fn t<F: std::future::IntoFuture>(f: F) -> F::Output {
    tokio::time::timeout(HANG, f.into_future())
        .await
        .expect("timed out")
}

/// A loopback port that was free a moment ago, never the same one twice
/// in a test binary. It is taken below the kernel's ephemeral range where
/// that leaves room: a port from `bind(0)` comes from that range, and
/// between its release here and the daemon's bind any outgoing
/// connection (every test opens many) could take it.
pub fn free_port() -> u16 {
    use std::hash::{BuildHasher, Hasher};
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Mutex;
    static GIVEN: Mutex<Vec<u16>> = Mutex::new(Vec::new());
    static DRAW: AtomicU64 = AtomicU64::new(0);
    let ephemeral_start = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u16>().ok());
    let mut given = GIVEN.lock().unwrap_or_else(|p| p.into_inner());
    let seed = std::collections::hash_map::RandomState::new();
    for _ in 0..1000 {
        let port = match ephemeral_start {
            Some(start) if start > 12_000 => {
                let mut h = seed.build_hasher();
                h.write_u64(DRAW.fetch_add(1, Ordering::Relaxed));
                10_000 + (h.finish() % u64::from(start - 10_000)) as u16
            }
            _ => {
                let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
                l.local_addr().unwrap().port()
            }
        };
        if !given.contains(&port) && std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
            given.push(port);
            return port;
        }
    }
    panic!("no free loopback port found in 1000 draws");
}

/// A zenoh endpoint on a [`free_port`].
pub fn free_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

/// A zenoh peer of the test's own listening on `ep`, multicast off: the
/// stand-in for a daemon that misbehaves on purpose, which the real one
/// cannot be made to.
pub async fn listening_peer(ep: &str) -> zenoh::Session {
    let mut cfg = zenoh::Config::default();
    cfg.insert_json5("listen/endpoints", &format!("[\"{ep}\"]"))
        .unwrap();
    cfg.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    t(zenoh::open(cfg)).await.unwrap()
}

/// `file` from server/config/ with every `"server/config/..."` path made
/// absolute, written to `dir`: the examples are relative to a daemon
/// started from the repository's root, the tests run elsewhere. (Every
/// crate that includes this sits one level below the root.)
pub fn example_config(file: &str, dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("server/config").join(file)).unwrap();
    let abs = root.join("server/config/");
    let text = text.replace("\"server/config/", &format!("\"{}", abs.to_string_lossy()));
    let out = dir.join(file);
    std::fs::write(&out, text).unwrap();
    out
}
