//! What the tests that run the real `topoq-server` binary share.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A bound for hangs only, never a speed target.
pub const HANG: Duration = Duration::from_secs(60);

pub async fn t<F: std::future::IntoFuture>(f: F) -> F::Output {
    tokio::time::timeout(HANG, f.into_future())
        .await
        .expect("timed out")
}

pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// The daemon on zenoh endpoint `ep` with its state in `dir`, plus `args`.
pub fn spawn(ep: &str, dir: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_topoq-server"))
        .args(["--listen", ep, "--state-dir"])
        .arg(dir)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn topoq-server")
}
