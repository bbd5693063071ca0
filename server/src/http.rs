//! HTTP API (SPEC.md section 6), axum 0.8. Read-only JSON endpoints, a PNG
//! heatmap, Prometheus metrics, two token-protected mutating endpoints
//! that are off when no token is configured, and the dashboard
//! ([`crate::dashboard`]).

use std::io::Cursor;
use std::sync::Arc;

use axum::extract::{FromRequestParts, Path, State};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::de::DeserializeOwned;
use serde_json::json;
use topoq_proto::keyexpr;

use crate::brain::{Brain, Registry};
use crate::dashboard::{self, Presence};
use crate::heavy::{self, HeavyError};
pub use crate::heavy::{HeavyWork, HEAVY_JOBS, HEAVY_WAIT};
use crate::metrics::Metrics;
use crate::persist::Persister;

/// What the handlers share.
#[derive(Clone)]
pub struct AppState {
    pub registry: Arc<Registry>,
    pub metrics: Arc<Metrics>,
    /// `None`: checkpoint and reset are disabled.
    pub token: Option<String>,
    /// `None`: no state directory, so checkpoint has nothing to write to.
    pub persister: Option<Arc<Persister>>,
    pub presence: Arc<Presence>,
    pub heavy: HeavyWork,
}

/// A JSON error `{"error": message}` with a status.
pub struct HttpError(pub StatusCode, pub String);

impl IntoResponse for HttpError {
    fn into_response(self) -> Response {
        (self.0, Json(json!({ "error": self.1 }))).into_response()
    }
}

pub type HttpResult<T> = Result<T, HttpError>;

/// The path's segments, like axum's `Path`, but a segment that cannot be
/// read (invalid UTF-8 after percent-decoding) is refused as JSON like
/// every other error, not as axum's plain text.
pub struct PathParams<T>(pub T);

impl<T, S> FromRequestParts<S> for PathParams<T>
where
    T: DeserializeOwned + Send,
    S: Send + Sync,
{
    type Rejection = HttpError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, HttpError> {
        match Path::<T>::from_request_parts(parts, state).await {
            Ok(Path(t)) => Ok(PathParams(t)),
            Err(e) => Err(HttpError(e.status(), e.body_text())),
        }
    }
}

fn not_found(what: String) -> HttpError {
    HttpError(StatusCode::NOT_FOUND, what)
}

pub fn brain<'a>(st: &'a AppState, name: &str) -> HttpResult<&'a Arc<Brain>> {
    st.registry
        .get(name)
        .ok_or_else(|| not_found(format!("no brain named {:?}", keyexpr::shown(name))))
}

pub fn router(state: AppState) -> Router {
    Router::new()
        .route("/health", get(|| async { Json(json!({ "status": "ok" })) }))
        .route("/brains", get(brains))
        .route("/maps", get(default_maps))
        .route("/brains/{brain}/maps", get(maps))
        .route("/brains/{brain}/maps/{neuron}", get(neuron))
        .route("/brains/{brain}/stats", get(stats))
        .route("/brains/{brain}/checkpoint", post(checkpoint))
        .route("/brains/{brain}/reset", post(reset))
        .route("/metrics", get(metrics))
        .merge(dashboard::routes())
        // Errors are JSON everywhere, also for paths and methods that have
        // no route (axum's own answers have an empty body).
        .fallback(|| async { HttpError(StatusCode::NOT_FOUND, "no such endpoint".into()) })
        .method_not_allowed_fallback(|| async {
            HttpError(
                StatusCode::METHOD_NOT_ALLOWED,
                "this endpoint does not take that method".into(),
            )
        })
        .with_state(state)
}

async fn brains(State(st): State<AppState>) -> Json<serde_json::Value> {
    let list: Vec<_> = st
        .registry
        .brains()
        .map(|b| {
            let i = b.info();
            json!({
                "brain": i.brain, "method": i.method, "sensor_dim": i.sensor_dim,
                "axes": i.axes, "neurons": i.neurons, "learner_steps": i.learner_steps,
                "episodes": i.episodes, "decisions": i.decisions, "agents": b.agents(),
            })
        })
        .collect();
    Json(json!({ "brains": list }))
}

/// [`heavy::run`] for a handler: no turn within [`HEAVY_WAIT`] is a 503,
/// an error of `work` a 500.
pub async fn off_the_workers<T: Send + 'static>(
    heavy: &HeavyWork,
    work: impl FnOnce() -> Result<T, String> + Send + 'static,
) -> HttpResult<T> {
    heavy::run(heavy, work).await.map_err(|e| match e {
        HeavyError::Busy(m) => HttpError(StatusCode::SERVICE_UNAVAILABLE, m),
        HeavyError::Lost(m) | HeavyError::Failed(m) => {
            HttpError(StatusCode::INTERNAL_SERVER_ERROR, m)
        }
    })
}

async fn snapshot_response(st: &AppState, b: Arc<Brain>) -> HttpResult<Response> {
    let body = off_the_workers(&st.heavy, move || {
        let snap = b.snapshot().map_err(|e| e.to_string())?;
        serde_json::to_vec(&snap).map_err(|e| e.to_string())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

/// `/maps` is the `default` brain's; a daemon that serves none says
/// which it serves, since the README's first `curl` is this one.
async fn default_maps(State(st): State<AppState>) -> HttpResult<Response> {
    let b = st.registry.get("default").ok_or_else(|| {
        not_found(format!(
            "no brain named \"default\": this daemon serves {}; use /brains/{{brain}}/maps",
            st.registry.names(8)
        ))
    })?;
    snapshot_response(&st, b.clone()).await
}

async fn maps(
    State(st): State<AppState>,
    PathParams(name): PathParams<String>,
) -> HttpResult<Response> {
    snapshot_response(&st, brain(&st, &name)?.clone()).await
}

async fn neuron(
    State(st): State<AppState>,
    PathParams((name, neuron)): PathParams<(String, String)>,
) -> HttpResult<Response> {
    let b = brain(&st, &name)?;
    let (num, png) = match neuron.strip_suffix(".png") {
        Some(n) => (n, true),
        None => (neuron.as_str(), false),
    };
    // Digits only: `+1` or ` 1` name no neuron, though usize parses `+1`.
    let s: usize = Some(num)
        .filter(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        .and_then(|n| n.parse().ok())
        .ok_or_else(|| {
            not_found(format!(
                "{:?} is not a neuron number",
                keyexpr::shown(&neuron)
            ))
        })?;
    let (prototype, q, cells) = b
        .neuron(s)
        .ok_or_else(|| not_found(format!("brain {name} has no neuron {s}")))?;
    if png {
        // The neuron exists; only its picture may not be drawable (400).
        let drawn = off_the_workers(&st.heavy, move || Ok(heatmap(&q, &cells))).await?;
        let bytes = drawn.map_err(|e| HttpError(StatusCode::BAD_REQUEST, e))?;
        return Ok(([(header::CONTENT_TYPE, "image/png")], bytes).into_response());
    }
    let n = topoq_proto::NeuronSnapshot::new(s, prototype, &q, &cells)
        .map_err(|e| HttpError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
    Ok(Json(n).into_response())
}

/// Pixels per cell side in the heatmap, for fields up to
/// [`MAX_HEATMAP_PX`] / 12 cells a side.
pub const CELL_PX: u32 = 12;

/// The longest side of a heatmap: a field of 1024 x 1024 cells at 12 px a
/// cell would be a 450 MB image per request. Larger fields get fewer
/// pixels per cell (at least one).
pub const MAX_HEATMAP_PX: u32 = 2048;

/// Pixels per cell side for a field of `nx` x `ny` cells.
pub fn cell_px(nx: u32, ny: u32) -> u32 {
    (MAX_HEATMAP_PX / nx.max(ny).max(1)).clamp(1, CELL_PX)
}

/// A 2-D Q-map as a PNG: first axis (steering) across, second (speed) up,
/// low values blue, high values red.
pub fn heatmap(q: &[f64], cells: &[usize]) -> Result<Vec<u8>, String> {
    let [nx, ny] = cells else {
        return Err(format!(
            "a heatmap needs a 2-D action field; this one has {} axes",
            cells.len()
        ));
    };
    let (nx, ny) = (*nx as u32, *ny as u32);
    let px = cell_px(nx, ny);
    let lo = q.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = q.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let img = image::RgbImage::from_fn(nx * px, ny * px, |x, y| {
        let i0 = (x / px) as usize;
        let i1 = (ny - 1 - y / px) as usize;
        let t = ((q[i0 * ny as usize + i1] - lo) / span).clamp(0.0, 1.0);
        image::Rgb([
            (255.0 * t) as u8,
            (64.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8,
            (255.0 * (1.0 - t)) as u8,
        ])
    });
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(out.into_inner())
}

async fn stats(
    State(st): State<AppState>,
    PathParams(name): PathParams<String>,
) -> HttpResult<Response> {
    Ok(Json(brain(&st, &name)?.stats()).into_response())
}

async fn metrics(State(st): State<AppState>) -> Response {
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        st.metrics.render(&st.registry),
    )
        .into_response()
}

fn authorize(st: &AppState, headers: &HeaderMap) -> HttpResult<()> {
    let Some(token) = &st.token else {
        return Err(HttpError(
            StatusCode::FORBIDDEN,
            "mutating endpoints are off: start the daemon with --http-token".into(),
        ));
    };
    // The scheme is case-insensitive (RFC 9110, section 11.1).
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split_once(' '))
        .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
        .map(|(_, t)| t.trim());
    if !given.is_some_and(|given| same_token(given.as_bytes(), token.as_bytes())) {
        return Err(HttpError(
            StatusCode::UNAUTHORIZED,
            "missing or wrong bearer token".into(),
        ));
    }
    Ok(())
}

/// Compares a presented token with ours without stopping at the first
/// byte that differs, so that how long a refusal takes does not tell a
/// guesser how much of the guess was right (`==` on strings returns at
/// the first difference). Only the length shows, which says little.
fn same_token(given: &[u8], token: &[u8]) -> bool {
    let diff = given
        .iter()
        .zip(token)
        .fold(0u8, |acc, (a, b)| acc | (a ^ b));
    given.len() == token.len() && std::hint::black_box(diff) == 0
}

async fn checkpoint(
    State(st): State<AppState>,
    PathParams(name): PathParams<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    authorize(&st, &headers)?;
    let b = brain(&st, &name)?.clone();
    let p = st.persister.clone().ok_or_else(|| {
        HttpError(
            StatusCode::CONFLICT,
            "the daemon runs without a state directory".into(),
        )
    })?;
    let path = off_the_workers(&st.heavy, move || p.save(&b).map_err(|e| format!("{e:#}"))).await?;
    Ok(Json(json!({ "brain": name, "saved": path.display().to_string() })).into_response())
}

async fn reset(
    State(st): State<AppState>,
    PathParams(name): PathParams<String>,
    headers: HeaderMap,
) -> HttpResult<Response> {
    authorize(&st, &headers)?;
    brain(&st, &name)?
        .reset()
        .map_err(|e| HttpError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
    tracing::warn!(brain = %name, "brain reset over HTTP");
    Ok(Json(json!({ "brain": name, "reset": true })).into_response())
}

#[cfg(test)]
mod tests {
    use axum::body::Body;
    use axum::http::Request;
    use http_body_util::BodyExt;
    use tower::ServiceExt;

    use super::*;
    use crate::learn::config::LearnerConfig;
    use crate::learn::learner::AnyLearner;

    /// The default brain, with `token` for the mutating endpoints.
    fn app(token: Option<&str>) -> Router {
        serving_with("default", LearnerConfig::default(), token)
    }

    async fn call(
        app: Router,
        method: &str,
        uri: &str,
        auth: Option<&str>,
    ) -> (StatusCode, Vec<u8>) {
        let mut req = Request::builder().method(method).uri(uri);
        if let Some(a) = auth {
            req = req.header("authorization", format!("Bearer {a}"));
        }
        let res = app.oneshot(req.body(Body::empty()).unwrap()).await.unwrap();
        let status = res.status();
        let body = res.into_body().collect().await.unwrap().to_bytes().to_vec();
        (status, body)
    }

    /// `/maps` on a daemon without a `default` brain names the brains it
    /// serves and the route that reaches them.
    #[tokio::test]
    async fn maps_without_a_default_brain_says_where_to_look() {
        let dock = serving_with("dock", LearnerConfig::default(), None);
        let (st, body) = call(dock, "GET", "/maps", None).await;
        assert_eq!(st, StatusCode::NOT_FOUND);
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        let msg = v["error"].as_str().unwrap();
        assert!(msg.contains("serves dock;"), "{msg}");
        assert!(msg.contains("/brains/{brain}/maps"), "{msg}");
    }

    #[tokio::test]
    async fn routes() {
        assert_eq!(
            call(app(None), "GET", "/health", None).await.0,
            StatusCode::OK
        );
        let (st, body) = call(app(None), "GET", "/maps", None).await;
        assert_eq!(st, StatusCode::OK);
        let s: topoq_proto::Snapshot = serde_json::from_slice(&body).unwrap();
        let neurons = crate::learn::config::LearnerConfig::default()
            .state_map
            .neurons;
        assert_eq!(
            (s.sensor_dim, s.neurons.len(), s.axes.len()),
            (8, neurons, 2)
        );
        let (st, png) = call(app(None), "GET", "/brains/default/maps/0.png", None).await;
        assert_eq!(st, StatusCode::OK);
        let img = image::load_from_memory(&png).unwrap();
        assert_eq!((img.width(), img.height()), (21 * CELL_PX, 21 * CELL_PX));
        // A large field gets fewer pixels per cell, not a huge image.
        let big = heatmap(&vec![0.5; 1000 * 20], &[1000, 20]).unwrap();
        let img = image::load_from_memory(&big).unwrap();
        assert_eq!((img.width(), img.height()), (2000, 40));
        assert_eq!(cell_px(4096, 1), 1);
        for uri in [
            "/brains/x/maps",
            "/brains/default/maps/x",
            "/brains/default/maps/9999.png",
        ] {
            assert_eq!(
                call(app(None), "GET", uri, None).await.0,
                StatusCode::NOT_FOUND,
                "{uri}"
            );
        }
        let (st, body) = call(app(None), "GET", "/metrics", None).await;
        assert_eq!(st, StatusCode::OK);
        assert!(String::from_utf8(body)
            .unwrap()
            .contains("topoq_agents{brain=\"default\"} 0"));
    }

    /// Every error, also from axum's own routing and extractors, is a
    /// JSON `{"error": ...}` a client can show.
    #[tokio::test]
    async fn errors_are_json_with_the_right_status() {
        for (method, uri, status) in [
            ("GET", "/nope", StatusCode::NOT_FOUND),
            ("GET", "/brains/", StatusCode::NOT_FOUND),
            (
                "GET",
                "/brains/default/checkpoint",
                StatusCode::METHOD_NOT_ALLOWED,
            ),
            (
                "GET",
                "/brains/default/curve?window=abc",
                StatusCode::BAD_REQUEST,
            ),
            (
                "GET",
                "/brains/default/curve?window=-3",
                StatusCode::BAD_REQUEST,
            ),
            (
                "GET",
                "/brains/default/curve?window=0",
                StatusCode::BAD_REQUEST,
            ),
            (
                "GET",
                "/brains/default/curve?windw=5",
                StatusCode::BAD_REQUEST,
            ),
            ("GET", "/brains/default/curve?%zz", StatusCode::BAD_REQUEST),
            // Segments that are not UTF-8 once decoded, on every kind of route.
            ("GET", "/brains/%FF/maps", StatusCode::BAD_REQUEST),
            ("GET", "/brains/default/maps/%C3", StatusCode::BAD_REQUEST),
            ("GET", "/brains/%FF/stats", StatusCode::BAD_REQUEST),
            ("POST", "/brains/%FF/reset", StatusCode::BAD_REQUEST),
            ("GET", "/brains/%FF/agents", StatusCode::BAD_REQUEST),
            (
                "GET",
                "/brains/default/agents/%C3/field",
                StatusCode::BAD_REQUEST,
            ),
            ("GET", "/brains/%FF/projection", StatusCode::BAD_REQUEST),
            ("GET", "/brains/%FF/curve", StatusCode::BAD_REQUEST),
        ] {
            let (st, body) = call(app(None), method, uri, None).await;
            assert_eq!(st, status, "{method} {uri}");
            let v: serde_json::Value = serde_json::from_slice(&body)
                .unwrap_or_else(|e| panic!("{method} {uri}: not JSON ({e}): {body:?}"));
            assert!(v["error"].as_str().is_some_and(|m| !m.is_empty()), "{v}");
        }
    }

    /// At most [`HEAVY_JOBS`] heavy jobs hold a permit, and a job whose
    /// request is dropped keeps its permit until the job itself ends (the
    /// blocking pool still runs it, with its memory); then the next waiting
    /// job starts.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn heavy_jobs_are_bounded_and_an_abandoned_one_keeps_its_permit() {
        use std::sync::mpsc;
        // Only a bound on a hang: every wait below ends as soon as its
        // event happens.
        const HANG: std::time::Duration = std::time::Duration::from_secs(60);
        let heavy = HeavyWork::default();
        let job = |i: usize| {
            let (started, started_rx) = mpsc::channel();
            let (release, release_rx) = mpsc::channel::<()>();
            let h = heavy.clone();
            let task = tokio::spawn(async move {
                off_the_workers(&h, move || {
                    started.send(()).unwrap();
                    release_rx.recv().map_err(|e| e.to_string())?;
                    Ok(i)
                })
                .await
                .map_err(|e| e.1)
            });
            (task, started_rx, release)
        };
        let mut jobs: Vec<_> = (0..HEAVY_JOBS).map(job).collect();
        for (_, started, _) in &jobs {
            started
                .recv_timeout(HANG)
                .expect("a job within the bound starts");
        }
        assert_eq!(heavy.permits.available_permits(), 0);

        // The first job's request goes away; its work still runs.
        let (first, _first_started, first_release) = jobs.remove(0);
        first.abort();
        assert!(first.await.unwrap_err().is_cancelled());
        assert_eq!(
            heavy.permits.available_permits(),
            0,
            "the abandoned job's permit was freed"
        );

        let (extra, extra_started, extra_release) = job(HEAVY_JOBS);
        first_release.send(()).unwrap();
        extra_started
            .recv_timeout(HANG)
            .expect("the waiting job starts once the abandoned one ends");
        extra_release.send(()).unwrap();
        assert_eq!(extra.await.unwrap(), Ok(HEAVY_JOBS));
        for (i, (task, _, release)) in jobs.into_iter().enumerate() {
            release.send(()).unwrap();
            assert_eq!(task.await.unwrap(), Ok(i + 1));
        }
    }

    /// A heavy request that gets no turn within its wait is answered 503
    /// and runs nothing; the jobs that hold the permits are not disturbed.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_heavy_request_without_a_turn_is_answered_busy() {
        let heavy = HeavyWork::new(1, std::time::Duration::from_millis(50));
        let (started, started_rx) = std::sync::mpsc::channel();
        let (release, release_rx) = std::sync::mpsc::channel::<()>();
        let h = heavy.clone();
        let holder = tokio::spawn(async move {
            off_the_workers(&h, move || {
                started.send(()).unwrap();
                release_rx.recv().map_err(|e| e.to_string())
            })
            .await
            .map_err(|e| e.1)
        });
        started_rx
            .recv_timeout(std::time::Duration::from_secs(60))
            .unwrap();
        let ran = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let r = ran.clone();
        let busy = off_the_workers(&heavy, move || {
            r.store(true, std::sync::atomic::Ordering::SeqCst);
            Ok(())
        })
        .await
        .map(|_| ())
        .expect_err("no permit within the wait");
        assert_eq!(busy.0, StatusCode::SERVICE_UNAVAILABLE);
        assert!(
            busy.1
                .starts_with("busy: this request waited 0.05 s while 1 "),
            "{}",
            busy.1
        );
        assert!(!ran.load(std::sync::atomic::Ordering::SeqCst));
        release.send(()).unwrap();
        assert_eq!(holder.await.unwrap(), Ok(()));
        assert_eq!(heavy.permits.available_permits(), 1);
    }

    /// The router over one brain `name` built from `cfg`.
    fn serving(name: &str, cfg: LearnerConfig) -> Router {
        serving_with(name, cfg, None)
    }

    fn serving_with(name: &str, cfg: LearnerConfig, token: Option<&str>) -> Router {
        let limits = topoq_proto::Limits::default();
        let mut reg = Registry::new(limits);
        let id = topoq_proto::BrainId::new(name).unwrap();
        reg.insert(Brain::new(id, AnyLearner::new(cfg).unwrap(), &limits))
            .unwrap();
        router(AppState {
            registry: Arc::new(reg),
            metrics: Arc::default(),
            token: token.map(str::to_owned),
            persister: None,
            presence: Arc::default(),
            heavy: HeavyWork::default(),
        })
    }

    /// A neuron of a 3-D brain exists; only its heatmap cannot be drawn.
    #[tokio::test]
    async fn a_heatmap_of_a_3d_field_is_a_bad_request_not_a_missing_neuron() {
        let mut cfg = LearnerConfig::default();
        cfg.axes.push(crate::learn::config::AxisConfig {
            name: "z".into(),
            unit: "".into(),
            min: 0.0,
            max: 1.0,
            cells: 3,
            limit: None,
        });
        cfg.field = crate::learn::config::FieldConfig::for_dims(3);
        cfg.state_map.neurons = 4;
        let app = serving("ax3", cfg);
        let (st, body) = call(app.clone(), "GET", "/brains/ax3/maps/0.png", None).await;
        assert_eq!(st, StatusCode::BAD_REQUEST);
        assert!(String::from_utf8_lossy(&body).contains("3 axes"));
        assert_eq!(
            call(app, "GET", "/brains/ax3/maps/0", None).await.0,
            StatusCode::OK
        );
    }

    /// The projection's eigen-decomposition grows as the cube of the
    /// sensor count: a brain with too many sensors is told so, not served
    /// by a request that holds a thread for minutes.
    #[tokio::test]
    async fn a_projection_of_too_many_sensors_is_refused() {
        let cfg = |sensor_dim| {
            let mut c = LearnerConfig {
                sensor_dim,
                ..LearnerConfig::default()
            };
            c.state_map.scale.clear();
            c.state_map.neurons = 4;
            c
        };
        let max = crate::dashboard::MAX_PROJECTION_DIM;
        let (st, body) = call(
            serving("wide", cfg(max + 1)),
            "GET",
            "/brains/wide/projection",
            None,
        )
        .await;
        assert_eq!(st, StatusCode::CONFLICT);
        assert!(String::from_utf8_lossy(&body).contains(&format!("at most {max}")));
        let (st, body) = call(
            serving("fit", cfg(max)),
            "GET",
            "/brains/fit/projection",
            None,
        )
        .await;
        assert_eq!(st, StatusCode::OK, "{}", String::from_utf8_lossy(&body));
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(v["axes"][0].as_array().unwrap().len(), max);
    }

    #[test]
    fn tokens_are_equal_only_when_every_byte_is() {
        assert!(same_token(b"s3cret", b"s3cret"));
        assert!(same_token(b"", b""));
        for wrong in [&b"s3creT"[..], b"S3cret", b"s3cre", b"s3crets", b""] {
            assert!(!same_token(wrong, b"s3cret"), "{wrong:?}");
        }
    }

    #[tokio::test]
    async fn mutating_endpoints_need_the_token() {
        let reset = "/brains/default/reset";
        assert_eq!(
            call(app(None), "POST", reset, Some("t")).await.0,
            StatusCode::FORBIDDEN
        );
        assert_eq!(
            call(app(Some("t")), "POST", reset, None).await.0,
            StatusCode::UNAUTHORIZED
        );
        assert_eq!(
            call(app(Some("t")), "POST", reset, Some("u")).await.0,
            StatusCode::UNAUTHORIZED
        );
        assert_eq!(
            call(app(Some("t")), "POST", reset, Some("t")).await.0,
            StatusCode::OK
        );
        // The scheme's case does not matter (RFC 9110); the token's does.
        for (header, status) in [
            ("bearer t", StatusCode::OK),
            ("BEARER t", StatusCode::OK),
            ("Bearer T", StatusCode::UNAUTHORIZED),
            ("Basic t", StatusCode::UNAUTHORIZED),
        ] {
            let req = Request::builder()
                .method("POST")
                .uri(reset)
                .header("authorization", header)
                .body(Body::empty())
                .unwrap();
            let res = app(Some("t")).oneshot(req).await.unwrap();
            assert_eq!(res.status(), status, "{header}");
        }
        // No state directory: nothing to checkpoint to.
        let cp = "/brains/default/checkpoint";
        assert_eq!(
            call(app(Some("t")), "POST", cp, Some("t")).await.0,
            StatusCode::CONFLICT
        );
    }

    #[test]
    fn heatmap_needs_two_axes() {
        assert!(heatmap(&[0.0; 3], &[3]).is_err());
        assert!(heatmap(&[0.0, 1.0, 2.0, 3.0], &[2, 2]).is_ok());
    }
}
