//! The real binary under SIGTERM while an HTTP client has sent half a
//! request and stalls: graceful HTTP shutdown would wait for that
//! connection for ever, so the daemon must cut it after its grace period
//! and still write the final checkpoint of what was learned. A second
//! signal during that wait ends it at once; SIGHUP shuts down like SIGTERM.

use std::io::Write;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use topoq_client::Client;
use topoq_server::learn::learner::Learner;

mod common;
use common::{command, free_port, ready, spawn, t, HANG};

/// Waits for the child to exit, failing (and killing it) after [`HANG`].
fn wait_bounded(child: &mut Child) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > HANG {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("the daemon did not exit within {HANG:?} of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Sends `sig` (`TERM`, `HUP`) to the child.
fn signal(child: &Child, sig: &str) {
    let pid = child.id().to_string();
    let sent = Command::new("kill")
        .args([format!("-{sig}"), pid])
        .status()
        .unwrap();
    assert!(sent.success());
}

/// A daemon with 9 learning steps of one unfinished episode, which only
/// the final checkpoint can save.
async fn trained(dir: &std::path::Path, extra: &[&str]) -> (Child, Client, topoq_client::Agent) {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let child = spawn(&ep, dir, extra);
    let c = t(Client::connect(&ep)).await.unwrap();
    ready(&c).await;
    let b = c.brain("default").unwrap();
    let mut agent = t(b.agent("r")).await.unwrap();
    let x = |i: usize| -> Vec<f64> { (0..8).map(|k| ((i + k) % 5) as f64 / 5.0).collect() };
    t(agent.step(&x(0), None)).await.unwrap();
    for i in 1..10 {
        t(agent.step(&x(i), Some(0.1))).await.unwrap();
    }
    assert_eq!(t(b.info()).await.unwrap().learner_steps, 9);
    (child, c, agent)
}

/// Half an HTTP request, then silence: graceful shutdown would wait for
/// it for ever. (It must be the connection's first request: with a whole
/// request answered first, to know the connection was taken, the daemon
/// closed it at shutdown like an idle kept-alive one, half request and
/// all.) Returns once the daemon has read the half request, as the
/// kernel's socket table shows: before that, a shutdown would find the
/// connection idle and not wait for it.
fn stall(http: &str) -> std::net::TcpStream {
    let mut stalled = std::net::TcpStream::connect(http).unwrap();
    stalled.write_all(b"GET /brains HTTP/1.1\r\n").unwrap();
    let ours = stalled.local_addr().unwrap().port();
    let theirs = stalled.peer_addr().unwrap().port();
    let start = Instant::now();
    while !read_by_the_daemon(ours, theirs) {
        assert!(
            start.elapsed() < HANG,
            "the daemon never read the half request"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    stalled
}

/// Whether everything sent on the loopback connection from port `ours`
/// to port `theirs` was read: in /proc/net/tcp our end has nothing left
/// unacknowledged (tx_queue) and the daemon's end nothing unread
/// (rx_queue).
fn read_by_the_daemon(ours: u16, theirs: u16) -> bool {
    let table = std::fs::read_to_string("/proc/net/tcp").expect("/proc/net/tcp");
    let port = |address: &str| {
        let hex = address.rsplit(':').next()?;
        u16::from_str_radix(hex, 16).ok()
    };
    // (tx_queue, rx_queue) of the socket from `local` to `remote`.
    let queues = |local: u16, remote: u16| {
        table.lines().skip(1).find_map(|line| {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() < 5 || port(f[1]) != Some(local) || port(f[2]) != Some(remote) {
                return None;
            }
            let (tx, rx) = f[4].split_once(':')?;
            Some((
                usize::from_str_radix(tx, 16).ok()?,
                usize::from_str_radix(rx, 16).ok()?,
            ))
        })
    };
    matches!(
        (queues(ours, theirs), queues(theirs, ours)),
        (Some((0, _)), Some((_, 0)))
    )
}

fn saved_steps(dir: &std::path::Path) -> u64 {
    let file = std::fs::read(dir.join("default.brain.json")).expect("a final checkpoint");
    let saved = topoq_server::learn::state::from_document(&file).unwrap();
    saved.counters().learner_steps
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sighup_checkpoints_and_exits() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, c, agent) = trained(dir.path(), &["--no-http"]).await;
    signal(&child, "HUP");
    let status = wait_bounded(&mut child);
    assert!(status.success(), "exit status {status}");
    assert_eq!(saved_steps(dir.path()), 9);
    drop(agent);
    t(c.close()).await.unwrap();
}

/// Under `nohup` (SIGHUP inherited as ignored) a hangup must not stop the
/// daemon: it is meant to outlive its terminal.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn an_inherited_ignored_sighup_stays_ignored() {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut cmd = command(&ep, dir.path(), &["--no-http"]);
    // SAFETY: signal() is async-signal-safe, as pre_exec requires.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGHUP, libc::SIG_IGN);
            Ok(())
        });
    }
    let mut child = cmd.spawn().unwrap();
    let c = t(Client::connect(&ep)).await.unwrap();
    ready(&c).await;
    // Ignored, not caught: the kernel discards a hangup before it reaches
    // the daemon (SIGHUP is bit 0 of the masks).
    let status = std::fs::read_to_string(format!("/proc/{}/status", child.id())).unwrap();
    let mask = |name: &str| {
        let line = status.lines().find(|l| l.starts_with(name)).unwrap();
        u64::from_str_radix(line[name.len()..].trim(), 16).unwrap()
    };
    assert_eq!(mask("SigIgn:") & 1, 1, "SIGHUP is not ignored");
    assert_eq!(mask("SigCgt:") & 1, 0, "SIGHUP is caught");
    signal(&child, "HUP");
    assert!(t(c.brain("default").unwrap().info()).await.is_ok());
    assert!(child.try_wait().unwrap().is_none(), "the hangup stopped it");
    signal(&child, "TERM");
    let status = wait_bounded(&mut child);
    assert!(status.success(), "exit status {status}");
    t(c.close()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_second_signal_during_the_http_grace_exits_at_once() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let http = format!("127.0.0.1:{}", free_port());
    let (mut child, c, agent) = trained(dir.path(), &["--http", &http]).await;
    // A stalled request holds the shutdown in its 5 s grace.
    let stalled = stall(&http);
    signal(&child, "TERM");
    // The daemon listens for the second signal from a task it starts on
    // the first, so one sent before that could go unheard: send it again
    // until the daemon has exited.
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(start.elapsed() < HANG, "the daemon did not exit");
        std::thread::sleep(Duration::from_millis(100));
        signal(&child, "TERM");
    };
    assert_eq!(
        status.code(),
        Some(130),
        "exit status {status} ({:?})",
        status.signal()
    );
    drop(stalled);
    drop(agent);
    t(c.close()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sigterm_with_a_stalled_http_client_still_checkpoints_and_exits() {
    let dir = tempfile::tempdir().unwrap();
    let http = format!("127.0.0.1:{}", free_port());
    let (mut child, c, agent) = trained(dir.path(), &["--http", &http]).await;
    let stalled = stall(&http);
    signal(&child, "TERM");
    let status = wait_bounded(&mut child);
    assert!(status.success(), "exit status {status}");
    drop(stalled);
    assert_eq!(saved_steps(dir.path()), 9);
    drop(agent);
    t(c.close()).await.unwrap();
}
