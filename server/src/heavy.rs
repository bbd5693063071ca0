//! Turns for heavy work: nesting and serialising a large brain's maps,
//! drawing its picture, projecting its state map or writing its file.
//! Each holds a copy of a brain's maps (a few hundred MB for the largest
//! brain the limits allow), so HTTP and zenoh requests share one bound
//! rather than each side taking its own.

use std::sync::Arc;
use std::time::Duration;

/// How many heavy jobs run at once; the others wait their turn. 256 HTTP
/// connections, or one `*/maps` query reaching 64 brains, could otherwise
/// take tens of GB.
pub const HEAVY_JOBS: usize = 4;

/// How long a heavy request waits for its turn before it is refused as
/// busy: as long as an HTTP connection may stay silent by default.
/// Without a bound, jobs that never end (checkpoints on a stalled disk)
/// would leave every later snapshot waiting, each holding a connection
/// slot, until none is left.
pub const HEAVY_WAIT: Duration = Duration::from_secs(30);

/// The permits of [`HEAVY_JOBS`], shared by every request of one daemon,
/// and how long a request waits for one.
#[derive(Clone, Debug)]
pub struct HeavyWork {
    pub(crate) permits: Arc<tokio::sync::Semaphore>,
    jobs: usize,
    wait: Duration,
}

impl HeavyWork {
    pub fn new(jobs: usize, wait: Duration) -> Self {
        HeavyWork {
            permits: Arc::new(tokio::sync::Semaphore::new(jobs)),
            jobs,
            wait,
        }
    }

    /// The same turns, waited for at most `wait`: zenoh's `maps` queries
    /// wait [`ZENOH_HEAVY_WAIT`], since a client gives up after its own
    /// timeout (2 s by default) and each brain answers them one by one.
    pub fn waiting(&self, wait: Duration) -> Self {
        HeavyWork {
            wait,
            ..self.clone()
        }
    }
}

/// How long a zenoh `maps` query waits for a turn before its `limit` reply.
pub const ZENOH_HEAVY_WAIT: Duration = Duration::from_secs(1);

impl Default for HeavyWork {
    fn default() -> Self {
        HeavyWork::new(HEAVY_JOBS, HEAVY_WAIT)
    }
}

/// Why heavy work gave no result.
#[derive(Debug, PartialEq, Eq)]
pub enum HeavyError<E> {
    /// No turn came within the wait: the request may be tried again.
    Busy(String),
    /// The work did not finish (it panicked on the blocking pool).
    Lost(String),
    /// The work's own error.
    Failed(E),
}

/// Runs `work` on tokio's blocking pool, off the async workers that also
/// serve the robots' steps, once it has a turn. `work` holds its permit
/// until it ends, even if its client has gone: the blocking pool cannot
/// stop it, and its memory is what the bound is for.
pub async fn run<T: Send + 'static, E: Send + 'static>(
    heavy: &HeavyWork,
    work: impl FnOnce() -> Result<T, E> + Send + 'static,
) -> Result<T, HeavyError<E>> {
    let turn = tokio::time::timeout(heavy.wait, heavy.permits.clone().acquire_owned());
    let permit = turn
        .await
        .map_err(|_| {
            HeavyError::Busy(format!(
                "busy: this request waited {} s while {} snapshot, picture or checkpoint \
                 requests ran; try again later",
                heavy.wait.as_secs_f64(),
                heavy.jobs
            ))
        })?
        .map_err(|e| HeavyError::Lost(e.to_string()))?;
    tokio::task::spawn_blocking(move || {
        let _permit = permit;
        work()
    })
    .await
    .map_err(|e| HeavyError::Lost(e.to_string()))?
    .map_err(HeavyError::Failed)
}
