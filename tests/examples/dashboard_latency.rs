//! Step latency over zenoh with and without the dashboard open (issue 7:
//! the page must not make steps more than 5 % slower).
//!
//! An in-process daemon (its own tokio runtime, HTTP on 127.0.0.1, zenoh on
//! a loopback port) and one agent stepping as fast as it can on another
//! runtime. Rounds alternate: no page, then headless Chromium showing the
//! dashboard for that agent (so its field is traced and every view is
//! polled), and so on, so that drift in the machine's load hits both
//! alike. Each round times `--steps` round trips after the page has begun
//! polling.
//!
//! `--page poll` replaces the browser by a thread making the page's
//! requests (the same endpoints, as often): the daemon's share of the cost
//! alone, without the browser's rendering competing for the same cores.
//!
//! ```sh
//! cargo run --profile test -p topoq-tests --example dashboard_latency -- \
//!   [--rounds 6] [--steps 3000] [--interval 1000] [--page browser|poll] \
//!   [--chromium /usr/bin/chromium]
//! ```

use std::io::{Read, Write};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use topoq_server::daemon::{self, Options};

struct Args {
    rounds: usize,
    steps: usize,
    interval: u64,
    chromium: String,
    poll: bool,
    /// For `--page poll`: `all` the page's requests, `field` only the
    /// field's (tracing on, little HTTP), `nofield` all but the field's,
    /// `none` nothing (a control: on and off rounds then differ only by
    /// their place in the sequence).
    paths: String,
}

fn args() -> Args {
    let mut a = Args {
        rounds: 6,
        steps: 3000,
        interval: 1000,
        chromium: "chromium".into(),
        poll: false,
        paths: "all".into(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().unwrap_or_else(|| panic!("{k} needs a value"));
        match k.as_str() {
            "--rounds" => a.rounds = v.parse().expect("--rounds N"),
            "--steps" => a.steps = v.parse().expect("--steps N"),
            "--interval" => a.interval = v.parse().expect("--interval MS"),
            "--chromium" => a.chromium = v,
            "--page" => a.poll = v == "poll",
            "--paths" => a.paths = v,
            _ => panic!("unknown option {k}"),
        }
    }
    a
}

#[path = "../tests/common/support.rs"]
mod support;
use support::free_port;

fn sensors(i: usize) -> Vec<f64> {
    (0..8)
        .map(|k| (((i * 7919 + k * 104729) % 1000) as f64) / 1000.0)
        .collect()
}

/// The browser, killed (by its own handle) when dropped; then its
/// profile directory goes. Or the polling thread, stopped.
enum Page {
    Browser {
        child: Child,
        _profile: tempfile::TempDir,
    },
    Poller(Arc<AtomicBool>, Option<std::thread::JoinHandle<()>>),
}

impl Drop for Page {
    fn drop(&mut self) {
        match self {
            Page::Browser { child, .. } => {
                let _ = child.kill();
                let _ = child.wait();
            }
            Page::Poller(stop, t) => {
                stop.store(true, Ordering::Relaxed);
                if let Some(t) = t.take() {
                    let _ = t.join();
                }
            }
        }
    }
}

fn get(addr: std::net::SocketAddr, path: &str) -> usize {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    buf.len()
}

/// The page's requests per refresh (dashboard.js `refresh`), every
/// `interval`; six thumbnails every fifth time.
fn poller(addr: std::net::SocketAddr, interval: u64, paths: String) -> Page {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    let t = std::thread::spawn(move || {
        let mut tick = 0;
        while !s.load(Ordering::Relaxed) {
            for p in [
                "/brains",
                "/brains/default/stats",
                "/brains/default/curve",
                "/brains/default/agents",
                "/learners",
                "/brains/default/projection",
                "/brains/default/maps/0",
                "/brains/default/agents/bench-1/field",
            ] {
                let field = p.ends_with("/field");
                let wanted = match paths.as_str() {
                    "all" => true,
                    "field" => field,
                    "nofield" => !field,
                    _ => false,
                };
                if wanted {
                    get(addr, p);
                }
            }
            if tick % 5 == 0 && (paths == "all" || paths == "nofield") {
                for n in 0..6 {
                    get(addr, &format!("/brains/default/maps/{n}"));
                }
            }
            tick += 1;
            std::thread::sleep(Duration::from_millis(interval));
        }
    });
    Page::Poller(stop, Some(t))
}

fn open_page(bin: &str, url: &str) -> Page {
    let profile = tempfile::tempdir().unwrap();
    let child = Command::new(bin)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1400,1500",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(url)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {bin}: {e}"));
    Page::Browser {
        child,
        _profile: profile,
    }
}

#[derive(Default)]
struct Phase {
    lat: Vec<f64>,
}

impl Phase {
    fn report(&mut self, name: &str) -> f64 {
        self.lat.sort_by(f64::total_cmp);
        let n = self.lat.len();
        let q = |p: f64| self.lat[((n - 1) as f64 * p).round() as usize];
        let mean = self.lat.iter().sum::<f64>() / n as f64;
        println!(
            "{name:>10}: {n} steps, mean {:.1} us, median {:.1} us, p90 {:.1} us, p99 {:.1} us",
            mean,
            q(0.5),
            q(0.9),
            q(0.99)
        );
        q(0.5)
    }
}

fn main() {
    let a = args();
    let daemon_rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = daemon_rt
        .block_on(daemon::start(Options {
            listen: vec![ep.clone()],
            http: Some("127.0.0.1:0".parse().unwrap()),
            ..Options::default()
        }))
        .expect("daemon starts");
    let addr = d.http_addr.unwrap();
    let brain = d.registry.get("default").unwrap().clone();

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let c = topoq_client::Client::connect(&ep).await.unwrap();
        tokio::time::sleep(Duration::from_secs(1)).await;
        let mut agent = c.brain("default").unwrap().agent("bench-1").await.unwrap();
        tokio::time::sleep(Duration::from_millis(500)).await;
        let mut i = 0usize;
        let mut step = async |n: usize, out: &mut Vec<f64>| {
            for _ in 0..n {
                let t0 = Instant::now();
                match i % 50 {
                    0 => agent.step(&sensors(i), None).await.unwrap(),
                    49 => agent
                        .end(&sensors(i), 1.0, topoq_client::Done::Terminated)
                        .await
                        .unwrap(),
                    _ => agent.step(&sensors(i), Some(-0.01)).await.unwrap(),
                };
                out.push(t0.elapsed().as_secs_f64() * 1e6);
                i += 1;
            }
        };
        step(1000, &mut Vec::new()).await; // warm-up
        let url = format!(
            "http://{addr}/?brain=default&agent=bench-1&interval={}",
            a.interval
        );
        let (mut off, mut on) = (Phase::default(), Phase::default());
        for r in 0..a.rounds {
            if r % 2 == 0 {
                step(a.steps, &mut off.lat).await;
            } else {
                let page = if a.poll {
                    poller(addr, a.interval, a.paths.clone())
                } else {
                    open_page(&a.chromium, &url)
                };
                // Step until the page polls the field (the agent is
                // watched), then let the browser's start-up settle.
                let t0 = Instant::now();
                let watches = !a.poll || a.paths == "all" || a.paths == "field";
                while watches && !brain.agent_views(Instant::now()).iter().any(|v| v.watched) {
                    assert!(t0.elapsed() < Duration::from_secs(60), "page never polled");
                    step(10, &mut Vec::new()).await;
                }
                let settle = Instant::now();
                while settle.elapsed() < Duration::from_secs(3) {
                    step(10, &mut Vec::new()).await;
                }
                step(a.steps, &mut on.lat).await;
                drop(page);
                // The watch outlives the page by up to 30 s; end it so the
                // next "off" round is really off (and, unlike waiting, keeps
                // every round's history alike).
                brain.unwatch(&topoq_proto::AgentId::new("bench-1").unwrap());
            }
        }
        println!(
            "step latency over zenoh (loopback), {} rounds of {} steps, {} every {} ms:",
            a.rounds,
            a.steps,
            if a.poll {
                "HTTP poller"
            } else {
                "Chromium page"
            },
            a.interval
        );
        let m_off = off.report("no page");
        let m_on = on.report("page open");
        println!(
            "median with the page open / without: {:.3} ({:+.1} %)",
            m_on / m_off,
            100.0 * (m_on / m_off - 1.0)
        );
    });
    daemon_rt.block_on(d.shutdown()).unwrap();
}
