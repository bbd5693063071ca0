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

/// A loopback port that was free a moment ago.
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// A zenoh endpoint on a [`free_port`].
pub fn free_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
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
