//! What the tests that run the real `topoq-server` binary share.

use std::path::Path;
use std::process::{Child, Command, Stdio};

#[path = "../../../tests/tests/common/support.rs"]
mod support;
#[allow(unused_imports)] // each test binary uses its own subset
pub use support::{free_port, t, HANG};

/// The daemon's command line on zenoh endpoint `ep` with its state in
/// `dir`, plus `args`, for a test that sets more before it spawns.
pub fn command(ep: &str, dir: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_topoq-server"));
    cmd.args(["--listen", ep, "--state-dir"])
        .arg(dir)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    cmd
}

/// The daemon of [`command`], started.
pub fn spawn(ep: &str, dir: &Path, args: &[&str]) -> Child {
    command(ep, dir, args).spawn().expect("spawn topoq-server")
}

/// Waits until the daemon answers `info` for its default brain (it is
/// starting up), within [`HANG`].
pub async fn ready(c: &topoq_client::Client) -> topoq_client::Info {
    let b = c.brain("default").unwrap();
    t(async {
        loop {
            if let Ok(i) = b.info().await {
                return i;
            }
            tokio::time::sleep(std::time::Duration::from_millis(200)).await;
        }
    })
    .await
}
