//! What the tests that run the real `topoq-server` binary share.

use std::path::Path;
use std::process::{Child, Command, Stdio};

#[path = "../../../tests/tests/common/support.rs"]
mod support;
#[allow(unused_imports)] // each test binary uses its own subset
pub use support::{free_port, t, HANG};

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
