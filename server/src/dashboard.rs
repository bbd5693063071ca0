//! The live web dashboard (issue 7): the page and its JSON views.
//!
//! The page is plain HTML, CSS and JavaScript compiled into the binary
//! (`server/assets/`), because the machines that run the daemon are
//! offline: no CDN, no bundler, nothing to install. It polls the JSON
//! views below; each takes a brain's lock for one copy, like `/stats`, so
//! an open page costs the learner a few short lock holds per second.

use std::collections::BTreeSet;
use std::sync::Mutex;
use std::time::Instant;

use axum::extract::rejection::QueryRejection;
use axum::extract::{Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::brain::ViewError;
use crate::http::{brain, off_the_workers, AppState, HttpError, HttpResult, PathParams};

const INDEX_HTML: &str = include_str!("../assets/index.html");
const DASHBOARD_JS: &str = include_str!("../assets/dashboard.js");
const DASHBOARD_CSS: &str = include_str!("../assets/dashboard.css");

/// Default moving-average window of the learning curve, in episodes.
pub const CURVE_WINDOW: usize = 20;
/// Bounds the window so a query cannot ask for silly work.
const MAX_CURVE_WINDOW: usize = crate::brain::CURVE_KEPT;

/// The most learner processes the dashboard lists.
pub const MAX_LEARNERS: usize = 1024;

/// The learner processes (daemons) whose liveliness tokens this daemon
/// sees, itself included: the dashboard's "learners present".
#[derive(Debug, Default)]
pub struct Presence {
    learners: Mutex<BTreeSet<String>>,
}

impl Presence {
    /// Records a learner's token. Any peer can declare one, so only valid
    /// ids are kept, and at most [`MAX_LEARNERS`] of them.
    pub fn join(&self, id: &str) {
        if topoq_proto::Id::new(id.to_owned()).is_err() {
            return;
        }
        let mut set = self.lock();
        if set.len() < MAX_LEARNERS {
            set.insert(id.to_owned());
        }
    }

    pub fn leave(&self, id: &str) {
        self.lock().remove(id);
    }

    pub fn learners(&self) -> Vec<String> {
        self.lock().iter().cloned().collect()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeSet<String>> {
        self.learners.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The page's routes, merged into the HTTP API's router (so the same bind
/// address and the same rules apply).
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/", get(|| asset("text/html; charset=utf-8", INDEX_HTML)))
        .route(
            "/dashboard.js",
            get(|| asset("text/javascript; charset=utf-8", DASHBOARD_JS)),
        )
        .route(
            "/dashboard.css",
            get(|| asset("text/css; charset=utf-8", DASHBOARD_CSS)),
        )
        .route("/learners", get(learners))
        .route("/brains/{brain}/curve", get(curve))
        .route("/brains/{brain}/agents", get(agents))
        .route("/brains/{brain}/agents/{agent}/field", get(field))
        .route("/brains/{brain}/projection", get(projection))
}

async fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            // A new daemon may serve a new page: never keep an old one.
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

async fn learners(State(st): State<AppState>) -> Json<serde_json::Value> {
    Json(json!({ "learners": st.presence.learners() }))
}

/// Unknown parameters are refused: `?windw=5` would otherwise quietly
/// answer with the default window.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CurveQuery {
    window: Option<usize>,
}

async fn curve(
    State(st): State<AppState>,
    PathParams(name): PathParams<String>,
    q: Result<Query<CurveQuery>, QueryRejection>,
) -> HttpResult<Response> {
    // axum's own rejection is plain text; the API answers JSON.
    let Query(q) = q.map_err(|e| HttpError(StatusCode::BAD_REQUEST, e.body_text()))?;
    let b = brain(&st, &name)?;
    let window = q.window.unwrap_or(CURVE_WINDOW);
    if window == 0 || window > MAX_CURVE_WINDOW {
        return Err(HttpError(
            StatusCode::BAD_REQUEST,
            format!("window must be in 1..={MAX_CURVE_WINDOW} episodes, got {window}"),
        ));
    }
    Ok(Json(b.curve(window)).into_response())
}

async fn agents(
    State(st): State<AppState>,
    PathParams(name): PathParams<String>,
) -> HttpResult<Response> {
    let b = brain(&st, &name)?;
    Ok(Json(json!({ "brain": b.id, "agents": b.agent_views(Instant::now()) })).into_response())
}

async fn field(
    State(st): State<AppState>,
    PathParams((name, agent)): PathParams<(String, String)>,
) -> HttpResult<Response> {
    let b = brain(&st, &name)?;
    match b.field(&agent, Instant::now()) {
        Ok(v) => Ok(Json(v).into_response()),
        Err(ViewError::NotFound(m)) => Err(HttpError(StatusCode::NOT_FOUND, m)),
        Err(ViewError::Conflict(m)) => Err(HttpError(StatusCode::CONFLICT, m)),
    }
}

async fn projection(
    State(st): State<AppState>,
    PathParams(name): PathParams<String>,
) -> HttpResult<Response> {
    let b = brain(&st, &name)?;
    // Refused before the state map is copied under the brain's lock: the
    // page asks again every second.
    let d = b.info().sensor_dim;
    if d > MAX_PROJECTION_DIM {
        return Err(HttpError(
            StatusCode::CONFLICT,
            format!(
                "brain {name} has {d} sensors: the projection is drawn for at most \
                 {MAX_PROJECTION_DIM} (its cost grows as the cube)"
            ),
        ));
    }
    // The reference vectors are copied, and the eigen-decomposition runs,
    // in a heavy job: off the threads that serve zenoh and the other
    // requests, and with the brain's lock held only for the copy.
    let state_map = b.clone();
    let p = off_the_workers(&st.heavy, move || {
        Ok(state_map.weighted_prototypes().map(|rows| pca2(&rows)))
    })
    .await?
    .ok_or_else(|| {
        HttpError(
            StatusCode::CONFLICT,
            format!("brain {name} is a random learner: it has no state map"),
        )
    })?
    .ok_or_else(|| {
        HttpError(
            StatusCode::CONFLICT,
            format!(
                "brain {name}: the principal axes of its state map did not converge \
                 (the eigen-decomposition gave up after its iteration limit)"
            ),
        )
    })?;
    Ok(Json(json!({
        "brain": b.id,
        "method": "pca",
        "description": "principal component analysis of the reference vectors, each sensor \
                        weighted by the state map's distance weight; axes are the first two \
                        principal axes, centred on the mean",
        "explained": p.explained,
        "axes": p.axes,
        "points": p.points,
    }))
    .into_response())
}

/// The most sensors the projection accepts: the covariance is d x d and
/// its eigen-decomposition O(d^3), tens of milliseconds at 256 where 4096
/// would hold a thread for minutes (and an unbounded d, the memory).
pub const MAX_PROJECTION_DIM: usize = 256;

/// The first two principal axes of a point set and the points on them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pca {
    /// Unit vectors in input space (zero when there is no such direction).
    pub axes: [Vec<f64>; 2],
    /// Fraction of the total variance along each axis.
    pub explained: [f64; 2],
    /// Each input point's coordinates on the two axes.
    pub points: Vec<[f64; 2]>,
}

/// PCA by the eigen-decomposition of the covariance matrix (dimension
/// d x d, small: the sensors). Each axis's sign is chosen so its largest
/// component is positive; eigenvectors have no sign of their own, and
/// without the rule the picture could flip between two refreshes. None if
/// the decomposition does not converge within [`eigen_iterations`].
pub fn pca2(rows: &[Vec<f64>]) -> Option<Pca> {
    let d = rows.first().map_or(0, Vec::len);
    pca2_within(rows, eigen_iterations(d))
}

/// The most QR iterations the projection's eigen-decomposition may take
/// for `d` sensors, in all. nalgebra's `SymmetricEigen::new` has no limit,
/// and on some matrices with zero rows and columns (a constant sensor
/// gives one) it can loop for ever (dimforge/nalgebra#1025), holding a
/// thread at full speed while the page asks again every second. A few
/// iterations per eigenvalue is usual; this allows a hundred each.
pub fn eigen_iterations(d: usize) -> usize {
    d.saturating_mul(100).saturating_add(1000)
}

/// [`pca2`] with at most `max_iterations` QR iterations.
fn pca2_within(rows: &[Vec<f64>], max_iterations: usize) -> Option<Pca> {
    let n = rows.len();
    let d = rows.first().map_or(0, Vec::len);
    let empty = Pca {
        axes: [vec![0.0; d], vec![0.0; d]],
        explained: [0.0, 0.0],
        points: vec![[0.0, 0.0]; n],
    };
    if n < 2 || d == 0 || rows.iter().any(|r| r.len() != d) {
        return Some(empty);
    }
    let x = DMatrix::from_fn(n, d, |i, j| rows[i][j]);
    let mean = x.row_mean();
    let centred = DMatrix::from_fn(n, d, |i, j| x[(i, j)] - mean[j]);
    let cov = centred.transpose() * &centred / (n as f64 - 1.0);
    // eps as SymmetricEigen::new uses; 0 iterations would mean no limit.
    let eig = SymmetricEigen::try_new(cov, f64::EPSILON, max_iterations.max(1))?;
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|a, b| eig.eigenvalues[*b].total_cmp(&eig.eigenvalues[*a]));
    let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
    if total <= 0.0 || !total.is_finite() {
        return Some(empty);
    }
    let axis = |k: usize| -> (Vec<f64>, f64) {
        let Some(&j) = order.get(k) else {
            return (vec![0.0; d], 0.0);
        };
        let mut v: Vec<f64> = eig.eigenvectors.column(j).iter().copied().collect();
        let big = v
            .iter()
            .copied()
            .fold(0.0f64, |m, c| if c.abs() > m.abs() { c } else { m });
        if big < 0.0 {
            v.iter_mut().for_each(|c| *c = -*c);
        }
        (v, eig.eigenvalues[j].max(0.0) / total)
    };
    let (a0, e0) = axis(0);
    let (a1, e1) = axis(1);
    let points = (0..n)
        .map(|i| {
            let row = centred.row(i);
            let dot = |a: &[f64]| row.iter().zip(a).map(|(x, y)| x * y).sum::<f64>();
            [dot(&a0), dot(&a1)]
        })
        .collect();
    Some(Pca {
        axes: [a0, a1],
        explained: [e0, e1],
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pca_finds_the_long_axis_first() {
        // Points on a line along (1, 1, 0), each twice, 0.1 above and
        // below it in z (so z is uncorrelated with the line).
        let rows: Vec<Vec<f64>> = (0..20)
            .map(|i| {
                let t = (i / 2) as f64 - 4.5;
                let z = if i % 2 == 0 { 0.1 } else { -0.1 };
                vec![t + 3.0, t - 1.0, z]
            })
            .collect();
        let p = pca2(&rows).unwrap();
        let s = std::f64::consts::FRAC_1_SQRT_2;
        for (got, want) in p.axes[0].iter().zip([s, s, 0.0]) {
            assert!((got - want).abs() < 1e-9, "{:?}", p.axes[0]);
        }
        assert!(p.explained[0] > 0.99 && p.explained[1] > 0.0);
        assert!((p.explained[0] + p.explained[1] - 1.0).abs() < 1e-9);
        // Coordinates are centred and spaced like the points.
        let mean0: f64 = p.points.iter().map(|q| q[0]).sum::<f64>() / 20.0;
        assert!(mean0.abs() < 1e-9);
        assert!(((p.points[2][0] - p.points[0][0]) - 2f64.sqrt()).abs() < 1e-9);
        assert!(((p.points[0][1] - p.points[1][1]).abs() - 0.2).abs() < 1e-9);
    }

    #[test]
    fn pca_of_degenerate_input_is_zeros_not_nan() {
        for rows in [vec![], vec![vec![1.0, 2.0]], vec![vec![1.0, 2.0]; 5]] {
            let p = pca2(&rows).unwrap();
            assert_eq!(p.points.len(), rows.len());
            assert!(p.points.iter().flatten().all(|v| *v == 0.0));
        }
    }

    /// A decomposition that does not converge within its limit is None
    /// (the handler's 409), not a loop without end; the default limit
    /// leaves room for sensors the iterations usually need.
    #[test]
    fn a_projection_that_does_not_converge_gives_up() {
        let rows: Vec<Vec<f64>> = (0..30)
            .map(|i| {
                let t = f64::from(i);
                vec![t.sin(), (0.7 * t).cos(), 0.5, (1.3 * t).sin() * t]
            })
            .collect();
        assert_eq!(pca2_within(&rows, 1), None);
        let p = pca2(&rows).expect("converges within the default limit");
        assert!(p.explained[0] >= p.explained[1] && p.explained[1] > 0.0);
        // A limit of 0 means none to nalgebra: it is taken as 1.
        assert_eq!(pca2_within(&rows, 0), None);
    }
}
