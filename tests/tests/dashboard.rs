//! The dashboard in a real browser: a daemon (real HTTP on 127.0.0.1,
//! zenoh on a loopback port, multicast off) trained for a few docking
//! episodes by the simulator's remote mode, one more agent whose field is
//! watched, and headless Chromium driven over the DevTools protocol. The
//! test checks that the page drew the data the API serves (the learning
//! curve, a Q-map, the state map's highlight, the field of the latest
//! decision), that clicking a neuron changes the heatmap, and takes a
//! screenshot.
//!
//! Without Chromium the test says why and passes, unless
//! `TOPOQ_REQUIRE_CHROMIUM=1` (as `.ci/run` sets): then it fails.
//! `TOPOQ_DASHBOARD_PNG=path` writes the screenshot there (the README's
//! docs/dashboard.png is made that way).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{dock_served, http, t, DockServed};
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;
use topoq_server::learn::config::LearnerConfig;
use topoq_sim::experiment::{train_policy, ExperimentConfig};
use topoq_sim::remote::Remote;

const SEED: u64 = 5;
/// Learning episodes; `TOPOQ_DASHBOARD_TRIALS` asks for more (a longer
/// curve for the README's screenshot).
const TRIALS: u32 = 6;
const EVAL: u32 = 1;

fn trials() -> u32 {
    std::env::var("TOPOQ_DASHBOARD_TRIALS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(TRIALS)
}

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("TOPOQ_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// Kills the browser (our child, by its handle) however the test ends.
struct Browser {
    child: Child,
    _profile: tempfile::TempDir,
    ws_url: String,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn launch(bin: &PathBuf) -> Browser {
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
            "--hide-scrollbars",
            "--remote-debugging-port=0",
            "--window-size=1400,1500",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg("about:blank")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", bin.display()));
    let mut b = Browser {
        child,
        _profile: profile,
        ws_url: String::new(),
    };
    // Chromium writes the port it picked, then the browser target's path.
    let file = b._profile.path().join("DevToolsActivePort");
    let deadline = Instant::now() + common::HANG;
    loop {
        if let Ok(s) = std::fs::read_to_string(&file) {
            let mut lines = s.lines();
            if let (Some(port), Some(path)) = (lines.next(), lines.next()) {
                b.ws_url = format!("ws://127.0.0.1:{port}{path}");
                return b;
            }
        }
        if let Ok(Some(status)) = b.child.try_wait() {
            panic!("chromium exited early: {status}");
        }
        assert!(Instant::now() < deadline, "chromium did not open DevTools");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A DevTools protocol client: one websocket to the browser, commands to
/// one page through a flattened session; events are skipped.
struct Cdp {
    ws: tokio_tungstenite::WebSocketStream<
        tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>,
    >,
    next: u64,
    session: Option<String>,
}

impl Cdp {
    async fn connect(url: &str) -> Cdp {
        let (ws, _) = t(tokio_tungstenite::connect_async(url))
            .await
            .expect("DevTools websocket");
        Cdp {
            ws,
            next: 0,
            session: None,
        }
    }

    async fn call(&mut self, method: &str, params: Value) -> Value {
        self.next += 1;
        let id = self.next;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = &self.session {
            msg["sessionId"] = json!(s);
        }
        t(self.ws.send(Message::text(msg.to_string())))
            .await
            .unwrap();
        loop {
            let m = t(self.ws.next()).await.expect("DevTools closed").unwrap();
            let Ok(text) = m.to_text() else { continue };
            let v: Value = serde_json::from_str(text).unwrap();
            if v["id"] != json!(id) {
                continue;
            }
            if let Some(e) = v.get("error") {
                panic!("{method}: {e}");
            }
            return v["result"].clone();
        }
    }

    /// Opens a page and directs every later command to it.
    async fn open(&mut self, url: &str) {
        let target = self
            .call("Target.createTarget", json!({ "url": "about:blank" }))
            .await;
        let s = self
            .call(
                "Target.attachToTarget",
                json!({ "targetId": target["targetId"], "flatten": true }),
            )
            .await;
        self.session = Some(s["sessionId"].as_str().unwrap().to_owned());
        self.call(
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": 1400, "height": 1500, "deviceScaleFactor": 1, "mobile": false }),
        )
        .await;
        self.call("Page.enable", json!({})).await;
        self.call("Page.navigate", json!({ "url": url })).await;
    }

    async fn eval(&mut self, expr: &str) -> Value {
        let r = self
            .call(
                "Runtime.evaluate",
                json!({ "expression": expr, "returnByValue": true, "awaitPromise": true }),
            )
            .await;
        if let Some(e) = r.get("exceptionDetails") {
            panic!("{expr}: {e}");
        }
        r["result"]["value"].clone()
    }

    /// Polls `expr` until it is true (an exception, as while the page
    /// loads, counts as not yet); its last value is in the panic if never.
    async fn wait_for(&mut self, expr: &str) {
        let deadline = Instant::now() + common::HANG;
        let guarded =
            format!("(() => {{ try {{ return ({expr}); }} catch (e) {{ return String(e); }} }})()");
        loop {
            let v = self.eval(&guarded).await;
            if v == json!(true) {
                return;
            }
            if Instant::now() > deadline {
                let status = self
                    .eval("String(document.getElementById('status')?.textContent)")
                    .await;
                panic!("page never satisfied {expr}: last {v} (status: {status})");
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// A real mouse click (press and release) at the centre of an element.
    async fn click(&mut self, selector: &str) {
        let r = self
            .eval(&format!(
                "(() => {{ const e = document.querySelector('{selector}'); \
                 e.scrollIntoView({{block: 'center'}}); const r = e.getBoundingClientRect(); \
                 return [r.x + r.width / 2, r.y + r.height / 2]; }})()"
            ))
            .await;
        let (x, y) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
        for kind in ["mousePressed", "mouseReleased"] {
            self.call(
                "Input.dispatchMouseEvent",
                json!({ "type": kind, "x": x, "y": y, "button": "left", "clickCount": 1 }),
            )
            .await;
        }
    }
}

/// The Q-map's cell image decoded back into RGBA: [width, height, bytes].
const PIXELS: &str = "(async () => { \
    const im = new Image(); \
    im.src = document.querySelector('#qmap image.cells').getAttribute('href'); \
    await im.decode(); \
    const c = document.createElement('canvas'); c.width = im.width; c.height = im.height; \
    const x = c.getContext('2d'); x.drawImage(im, 0, 0); \
    return [c.width, c.height, Array.from(x.getImageData(0, 0, c.width, c.height).data)]; })()";

fn data(sel: &str, attr: &str) -> String {
    format!("document.querySelector('{sel}').dataset.{attr}")
}

fn get_json(v: (u16, Vec<u8>), what: &str) -> Value {
    assert_eq!(v.0, 200, "{what}: {}", String::from_utf8_lossy(&v.1));
    serde_json::from_slice(&v.1).unwrap()
}

fn q_flat(neuron: &Value) -> Vec<f64> {
    fn walk(v: &Value, out: &mut Vec<f64>) {
        match v {
            Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            x => out.push(x.as_f64().unwrap()),
        }
    }
    let mut out = Vec::new();
    walk(&neuron["q"], &mut out);
    out
}

/// Added left to right like the page's `reduce`, so the sums agree exactly.
fn sum(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, b| a + b)
}

fn sensors(i: usize) -> Vec<f64> {
    (0..8).map(|k| ((i * 3 + k) % 10) as f64 / 10.0).collect()
}

/// Chromium, or `None` after saying why the test is skipped (a failure
/// instead where `TOPOQ_REQUIRE_CHROMIUM=1`).
fn chromium_or_skip() -> Option<PathBuf> {
    let bin = chromium();
    if bin.is_none() {
        if std::env::var("TOPOQ_REQUIRE_CHROMIUM").as_deref() == Ok("1") {
            panic!("TOPOQ_REQUIRE_CHROMIUM=1 but no chromium on PATH (apt-get install chromium)");
        }
        eprintln!("skipped: no chromium on PATH (set TOPOQ_REQUIRE_CHROMIUM=1 to fail instead)");
    }
    bin
}

/// A deep link to a neuron the map does not have (mistyped, or from
/// before a reset shrank a growing map) falls back to the winner's map
/// instead of failing every refresh.
#[test]
fn a_link_to_a_missing_neuron_falls_back_to_a_real_one() {
    let Some(bin) = chromium_or_skip() else {
        return;
    };
    let mut lcfg = LearnerConfig::default();
    lcfg.state_map.neurons = 4;
    let DockServed {
        rt,
        ep: _,
        d,
        config_dir: _config_dir,
    } = dock_served(&lcfg);
    let addr = d.http_addr.unwrap();
    rt.block_on(async {
        let browser = launch(&bin);
        let mut cdp = Cdp::connect(&browser.ws_url).await;
        for neuron in ["999", "abc", "-1"] {
            cdp.open(&format!(
                "http://{addr}/?brain=dock&interval=300&neuron={neuron}"
            ))
            .await;
            cdp.wait_for(&format!(
                "Number(document.body.dataset.updates) >= 2 && {} === '0' && {} === '441'",
                data("#qmap", "neuron"),
                data("#qmap", "n")
            ))
            .await;
        }
        drop(cdp);
        drop(browser);
        t(d.shutdown()).await.unwrap();
    });
}

/// A brain with more sensors than the projection takes: the page says so
/// in the state map's note and still draws its Q-maps (a refused
/// projection used to stop the whole refresh).
#[test]
fn a_brain_too_wide_to_project_still_gets_its_q_maps() {
    let Some(bin) = chromium_or_skip() else {
        return;
    };
    let mut lcfg = LearnerConfig {
        sensor_dim: 300,
        ..LearnerConfig::default()
    };
    lcfg.state_map.scale.clear();
    lcfg.state_map.neurons = 4;
    let DockServed {
        rt,
        ep: _,
        d,
        config_dir: _config_dir,
    } = dock_served(&lcfg);
    let addr = d.http_addr.unwrap();
    rt.block_on(async {
        let browser = launch(&bin);
        let mut cdp = Cdp::connect(&browser.ws_url).await;
        cdp.open(&format!("http://{addr}/?brain=dock&interval=300"))
            .await;
        cdp.wait_for(&format!(
            "Number(document.body.dataset.updates) >= 1 && {} === '0' && {} === '441'",
            data("#qmap", "neuron"),
            data("#qmap", "n")
        ))
        .await;
        let note = cdp
            .eval("document.getElementById('proj-note').textContent")
            .await;
        assert!(
            note.as_str().is_some_and(|n| n.contains("at most 256")),
            "{note}"
        );
        // The refusal holds for this brain: later refreshes do not ask
        // again (each fetch leaves a resource timing entry).
        cdp.wait_for("Number(document.body.dataset.updates) >= 5")
            .await;
        let asked = cdp
            .eval(
                "performance.getEntriesByType('resource')\
                 .filter((e) => e.name.endsWith('/projection')).length",
            )
            .await;
        assert_eq!(asked, json!(1), "projection requests in 5 refreshes");
        let note = cdp
            .eval("document.getElementById('proj-note').textContent")
            .await;
        assert!(note.as_str().is_some_and(|n| n.contains("at most 256")));
        drop(cdp);
        drop(browser);
        t(d.shutdown()).await.unwrap();
    });
}

#[test]
fn the_dashboard_draws_what_the_api_serves() {
    let Some(bin) = chromium_or_skip() else {
        return;
    };

    let cfg = ExperimentConfig::default();
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = SEED;
    let DockServed {
        rt,
        ep,
        d,
        config_dir: _config_dir,
    } = dock_served(&lcfg);
    let addr = d.http_addr.unwrap();

    // A few docking episodes through the simulator's remote mode.
    let mut remote = Remote::connect(&ep, "dock", "sim-1", &lcfg).expect("brain accepted");
    train_policy(&mut remote, &cfg.sim, SEED, trials(), EVAL, |_, _| {}).unwrap();
    remote.close().unwrap();

    rt.block_on(async {
        let c = common::client(&ep).await;
        let mut agent = t(c.brain("dock").unwrap().agent("watcher")).await.unwrap();
        t(agent.step(&sensors(0), None)).await.unwrap();

        // Bad input to the new endpoints: clear errors, never a crash.
        for (path, status) in [
            ("/brains/nope/agents/watcher/field", 404),
            ("/brains/dock/agents/nobody/field", 404),
            ("/brains/nope/curve", 404),
            ("/brains/nope/projection", 404),
            ("/brains/dock/curve?window=0", 400),
            ("/brains/dock/curve?window=x", 400),
        ] {
            assert_eq!(http(addr, "GET", path, None).await.0, status, "{path}");
        }
        // The first look turns tracing on; the agent's next decision fills it.
        let field = "/brains/dock/agents/watcher/field";
        let (st, body) = http(addr, "GET", field, None).await;
        assert_eq!(st, 404);
        assert!(String::from_utf8_lossy(&body).contains("next"), "{body:?}");
        for i in 1..6 {
            t(agent.step(&sensors(i), Some(-0.1))).await.unwrap();
        }
        let f = get_json(http(addr, "GET", field, None).await, "field");
        assert_eq!(f["seq"].as_u64(), Some(5), "the latest decision");
        let cells = 21 * 21;
        for part in ["q", "exploration", "suggestions", "input", "settled"] {
            assert_eq!(f["parts"][part].as_array().unwrap().len(), cells, "{part}");
        }

        let curve = get_json(http(addr, "GET", "/brains/dock/curve", None).await, "curve");
        let episodes = curve["steps"].as_array().unwrap().len();
        assert_eq!(episodes as u32, trials() + 4 * EVAL);
        let last_mean = curve["mean_steps"][episodes - 1].as_f64().unwrap();
        let agents = get_json(
            http(addr, "GET", "/brains/dock/agents", None).await,
            "agents",
        );
        // By name: the simulator's agent may still be listed (its session
        // goes when the daemon sees its liveliness token go).
        let watcher = agents["agents"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["agent"] == "watcher")
            .expect("the watcher is listed");
        let winner = watcher["winner_neuron"].as_u64().unwrap();
        assert_eq!(Some(winner), f["winner_neuron"].as_u64());
        let maps = get_json(http(addr, "GET", "/brains/dock/maps", None).await, "maps");
        let neurons = maps["neurons"].as_array().unwrap();
        let sums: Vec<f64> = neurons.iter().map(|n| sum(&q_flat(n))).collect();
        // Another neuron to click: the one whose map differs most.
        // Candidates to click: the neurons whose maps differ most from it.
        let mut candidates: Vec<usize> = (0..sums.len())
            .filter(|n| sums[*n] != sums[winner as usize])
            .collect();
        candidates.sort_by(|a, b| {
            let d = |n: usize| (sums[n] - sums[winner as usize]).abs();
            d(*b).total_cmp(&d(*a))
        });
        assert!(!candidates.is_empty(), "the maps differ at all");

        let browser = launch(&bin);
        let mut cdp = Cdp::connect(&browser.ws_url).await;
        let url = format!("http://{addr}/?brain=dock&agent=watcher&interval=300");
        cdp.open(&url).await;

        // The first refresh selects the agent's most activated neuron.
        cdp.wait_for(&format!(
            "Number(document.body.dataset.updates) >= 1 && {} === '{winner}' && {} === '5'",
            data("#qmap", "neuron"),
            data("#field", "seq")
        ))
        .await;

        // The learning curve: one dot per episode and the API's average.
        assert_eq!(
            cdp.eval(&data("#curve", "points")).await,
            json!(episodes.to_string())
        );
        let dots = "[...document.querySelectorAll('#curve path.raw')]\
                    .reduce((n, p) => n + Number(p.dataset.count), 0)";
        assert_eq!(cdp.eval(dots).await, json!(episodes));
        let drawn: f64 = cdp
            .eval(&data("#curve", "lastMeanSteps"))
            .await
            .as_str()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(drawn, last_mean);
        assert!(
            cdp.eval(
                "document.querySelector('#curve path.mean-steps').getAttribute('d').length > 10"
            )
            .await
                == json!(true)
        );

        // The state map: every neuron, the agent's winner highlighted.
        assert_eq!(
            cdp.eval("document.querySelectorAll('#statemap circle.neuron').length")
                .await,
            json!(neurons.len())
        );
        assert_eq!(
            cdp.eval(&data("#statemap", "highlighted")).await,
            json!(winner.to_string())
        );

        // The Q-map of that neuron: every cell, the served values.
        let qmap_sum = || data("#qmap", "sum");
        assert_eq!(
            cdp.eval(&data("#qmap", "n")).await,
            json!(cells.to_string())
        );
        let img = "document.querySelector('#qmap image.cells').getAttribute('href')";
        assert_eq!(
            cdp.eval(&format!("{img}.startsWith('data:image/png')"))
                .await,
            json!(true)
        );
        let drawn: f64 = cdp
            .eval(&qmap_sum())
            .await
            .as_str()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(drawn, sums[winner as usize]);
        // And the pixels: the map's highest cell is the scale's top colour,
        // its lowest the bottom one (steering across, speed up).
        let px = cdp.eval(PIXELS).await;
        let q = q_flat(&neurons[winner as usize]);
        let at = |cell: usize| {
            let (i0, i1) = (cell / 21, cell % 21);
            let p = ((20 - i1) * 21 + i0) * 4;
            let rgb = |k: usize| px[2][p + k].as_u64().unwrap();
            [rgb(0), rgb(1), rgb(2)]
        };
        let arg = |better: fn(f64, f64) -> bool| {
            (0..q.len()).fold(0, |b, i| if better(q[i], q[b]) { i } else { b })
        };
        assert_eq!((px[0].as_u64(), px[1].as_u64()), (Some(21), Some(21)));
        assert_eq!(at(arg(|a, b| a > b)), [253, 231, 37], "viridis top");
        assert_eq!(at(arg(|a, b| a < b)), [68, 1, 84], "viridis bottom");

        // Clicking another neuron shows its map instead. Dots may overlap:
        // take the first candidate whose dot is on top at its own centre.
        let other = cdp
            .eval(&format!(
                "{candidates:?}.find((n) => {{ \
                   const e = document.querySelector(`#statemap circle[data-neuron=\"${{n}}\"]`); \
                   e.scrollIntoView({{block: 'center'}}); const r = e.getBoundingClientRect(); \
                   return document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2) === e; }})"
            ))
            .await
            .as_u64()
            .expect("some neuron's dot can be clicked") as usize;
        cdp.click(&format!("#statemap circle[data-neuron=\"{other}\"]"))
            .await;
        cdp.wait_for(&format!("{} === '{other}'", data("#qmap", "neuron")))
            .await;
        let drawn: f64 = cdp
            .eval(&qmap_sum())
            .await
            .as_str()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(drawn, sums[other]);
        assert_eq!(
            cdp.eval(&data("#statemap", "selected")).await,
            json!(other.to_string())
        );

        // The field: four input maps and the settled one, its winner blob
        // outlined, the iterations the API reports.
        assert_eq!(
            cdp.eval("document.querySelectorAll('#field svg').length")
                .await,
            json!(5)
        );
        assert_eq!(
            cdp.eval(&data("#field", "iterations")).await,
            json!(f["iterations"].as_u64().unwrap().to_string())
        );
        assert_eq!(
            cdp.eval(
                "document.querySelectorAll('#field svg[data-part=settled] .winner-cell').length"
            )
            .await,
            json!(f["winner"].as_array().unwrap().len())
        );
        // Each axis limit inside its axis is a dashed line (docking's
        // speed axis runs to 6 and the robot's top speed is 4: one line).
        let limit_lines = f["axes"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|a| {
                let (lo, hi) = (a["min"].as_f64().unwrap(), a["max"].as_f64().unwrap());
                let ends: Vec<f64> = a["limit"]
                    .as_array()
                    .map(|l| l.iter().map(|v| v.as_f64().unwrap()).collect())
                    .unwrap_or_default();
                ends.into_iter().filter(move |v| *v > lo && *v < hi)
            })
            .count();
        assert_eq!(limit_lines, 1, "the docking axes' limits: {}", f["axes"]);
        assert_eq!(
            cdp.eval("document.querySelectorAll('#field svg[data-part=settled] .limit-line').length")
                .await,
            json!(limit_lines)
        );
        let input_sum: f64 = cdp
            .eval(&data("#field svg[data-part=input]", "sum"))
            .await
            .as_str()
            .unwrap()
            .parse()
            .unwrap();
        let served: Vec<f64> = f["parts"]["input"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(input_sum, sum(&served));

        let shot = cdp
            .call(
                "Page.captureScreenshot",
                json!({ "format": "png", "captureBeyondViewport": true }),
            )
            .await;
        let png = base64_decode(shot["data"].as_str().unwrap());
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
        assert!(width >= 1000, "screenshot width {width}");
        // cargo runs the test in tests/, so a relative path (the
        // README's docs/dashboard.png) is the workspace's.
        let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let out = std::env::var_os("TOPOQ_DASHBOARD_PNG")
            .map(|p| workspace.join(p))
            .unwrap_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("dashboard.png"));
        std::fs::write(&out, &png)
            .unwrap_or_else(|e| panic!("cannot write the screenshot to {}: {e}", out.display()));
        eprintln!("screenshot: {}", out.display());

        drop(cdp);
        drop(browser);
        drop(agent);
        t(d.shutdown()).await.unwrap();
    });
}

/// Standard base64 (the screenshot's encoding), so as not to add a crate
/// for eight lines.
fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| *c != b'=').map(val).collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, v) in chunk.iter().enumerate() {
            acc |= (*v as u32) << (18 - 6 * i);
        }
        out.extend_from_slice(&acc.to_be_bytes()[1..chunk.len()]);
    }
    out
}
