//! Persistence (SPEC.md section 7): one versioned file per brain in the
//! state directory, `<brain>.brain.json`, written atomically (temporary
//! file, fsync, rename, fsync of the directory).
//!
//! Loading refuses a file it cannot read whole, with its path and reason,
//! and the daemon then does not start, so the file is never overwritten.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use topoq_proto::BrainId;

use crate::brain::{Brain, Registry, ServiceRecord};
use crate::metrics::Metrics;

use crate::learn::learner::AnyLearner;
use crate::learn::state::from_document_with;

/// File name suffix of a brain file.
pub const SUFFIX: &str = ".brain.json";

/// Reads a configuration file of at most [`MAX_CONFIG_BYTES`] (a pipe
/// too: it is read up to one byte past the cap, never whole).
pub fn read_config_file(path: &Path) -> anyhow::Result<Vec<u8>> {
    use topoq_proto::limits::{config_too_large, MAX_CONFIG_BYTES};
    match read_at_most(path, MAX_CONFIG_BYTES)
        .with_context(|| format!("cannot read {}", path.display()))?
    {
        Some(bytes) => Ok(bytes),
        None => bail!("{}", config_too_large(path)),
    }
}

/// `path`'s bytes if it holds at most `cap` of them, else `None`: it is
/// read up to one byte past the cap, never whole (a pipe, a device, a
/// huge file).
fn read_at_most(path: &Path, cap: u64) -> std::io::Result<Option<Vec<u8>>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    File::open(path)?.take(cap + 1).read_to_end(&mut bytes)?;
    Ok((bytes.len() as u64 <= cap).then_some(bytes))
}

/// Parses a configuration file's JSON, naming the key an error is at:
/// `sim.robot.motor_noise: invalid type: string "x", expected f64`,
/// where serde's own message gives only a line and a column, which say
/// little in a file written on one line.
pub fn parse_config<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    // serde would name the type it expected (`struct LearnerDocument`),
    // which means nothing to whoever wrote the file.
    if let Some(&first) = bytes.iter().find(|b| !b.is_ascii_whitespace()) {
        if first != b'{' {
            return Err(format!(
                "a configuration is a JSON object: the file must begin with `{{`, not `{}`",
                char::from(first).escape_default()
            ));
        }
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value = serde_path_to_error::deserialize(&mut de)
        .map_err(|e| crate::learn::config::keyed_error("", e))?;
    de.end().map_err(|e| e.to_string())?;
    Ok(value)
}

/// The file a brain is saved to.
pub fn path_of(dir: &Path, brain: &BrainId) -> PathBuf {
    dir.join(format!("{brain}{SUFFIX}"))
}

/// Writes `bytes` to the brain's file atomically.
pub fn save(dir: &Path, brain: &BrainId, bytes: &[u8]) -> anyhow::Result<()> {
    let path = path_of(dir, brain);
    let tmp = dir.join(format!(".{brain}{SUFFIX}.tmp"));
    let mut f = File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    if let Err(e) = f.write_all(bytes).and_then(|_| f.sync_all()) {
        // A partial file would only take more of a disk that is likely full.
        drop(f);
        let _ = fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("writing {}", tmp.display()));
    }
    drop(f);
    if let Err(e) = fs::rename(&tmp, &path) {
        // The whole file is in the temporary one, but the next try
        // writes it again; keeping it would only take space.
        let _ = fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("renaming to {}", path.display()));
    }
    // The rename is durable only once the directory entry is.
    File::open(dir)
        .and_then(|d| d.sync_all())
        .with_context(|| format!("syncing {}", dir.display()))?;
    Ok(())
}

/// The file whose lock marks a state directory as owned.
pub const LOCK_FILE: &str = ".lock";

/// A state directory taken for this process: two daemons on one directory
/// would each serve its brains and overwrite each other's checkpoints. The
/// lock is the OS's (flock on [`LOCK_FILE`]), so it goes with the process,
/// even on kill -9; the file stays and means nothing by itself.
#[derive(Debug)]
pub struct StateLock {
    file: File,
    dir: PathBuf,
    /// The outermost directory of `dir`'s path that this process created
    /// (`dir` itself, or one of its parents), if any.
    made: Option<PathBuf>,
}

impl StateLock {
    /// Takes `dir`, creating it if missing; refused while another process
    /// holds it.
    pub fn take(dir: &Path) -> anyhow::Result<StateLock> {
        let made = dir
            .ancestors()
            .take_while(|p| !p.as_os_str().is_empty() && !p.exists())
            .last()
            .map(Path::to_owned);
        fs::create_dir_all(dir).with_context(|| format!("creating state dir {}", dir.display()))?;
        let path = dir.join(LOCK_FILE);
        let file = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => bail!(
                "state directory {} is in use by another topoq-server: give each daemon its \
                 own --state-dir",
                dir.display()
            ),
            Err(fs::TryLockError::Error(e)) => {
                return Err(anyhow!(e).context(format!("locking {}", path.display())))
            }
        }
        // A start that failed may have removed the file we opened before we
        // locked it: then our lock guards nothing, and the path is free for
        // a third daemon.
        if !same_file(&file, &path) {
            bail!(
                "state directory {} changed while this daemon started: start it again",
                dir.display()
            );
        }
        Ok(StateLock {
            file,
            dir: dir.to_owned(),
            made,
        })
    }

    /// For a start that failed: if this process made the directory, it is
    /// removed again, with its lock file and the parents it made, so a
    /// mistyped flag leaves nothing behind. They go while the lock is
    /// still held, so no other daemon can have taken the directory in
    /// between. A directory that holds anything else stays.
    pub fn give_back(self) {
        if let Some(top) = &self.made {
            let _ = fs::remove_file(self.dir.join(LOCK_FILE));
            for d in self.dir.ancestors() {
                // Only empty directories go; the first that stays ends it.
                if fs::remove_dir(d).is_err() || d == top {
                    break;
                }
            }
        }
        drop(self.file);
    }
}

#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &File, path: &Path) -> bool {
    path.exists()
}

/// Every brain file in `dir` (created if missing), loaded. Any file that
/// does not load is an error naming it: the caller must not start.
/// A file saved before the episodes were kept has none: an empty record.
pub fn load_all(dir: &Path) -> anyhow::Result<Vec<(BrainId, AnyLearner, ServiceRecord)>> {
    fs::create_dir_all(dir).with_context(|| format!("creating state dir {}", dir.display()))?;
    let mut out = Vec::new();
    let mut entries: Vec<_> = fs::read_dir(dir)
        .with_context(|| format!("reading state dir {}", dir.display()))?
        .collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(stem) = name.strip_suffix(SUFFIX) else {
            continue;
        };
        if stem.starts_with('.') {
            continue; // a temporary file left by a crash mid-write
        }
        let path = e.path();
        let id = BrainId::new(stem)
            .map_err(|err| anyhow!("{}: not a valid brain name: {err}", path.display()))?;
        let refuse = |err: &dyn std::fmt::Display| {
            anyhow!(
                "refusing to start: brain file {} cannot be loaded: {err}; \
                 it is left untouched (move it away to start without it)",
                path.display()
            )
        };
        let bytes = read_brain_file(&path).map_err(|e| refuse(&e))?;
        let (learner, record) =
            from_document_with::<ServiceRecord>(&bytes).map_err(|e| refuse(&e))?;
        let record = record.unwrap_or_default().check().map_err(|e| refuse(&e))?;
        out.push((id, learner, record));
    }
    Ok(out)
}

/// The largest brain file read at start: the biggest brain the
/// configuration limits allow (two maps of `MAX_MAP_VALUES` numbers, at
/// about 25 bytes each in JSON, and its traces) stays well below it, and
/// a file beyond it (or a link to `/dev/zero`) is not read into memory.
pub const MAX_BRAIN_FILE_BYTES: u64 = 1 << 30;

/// A saved brain's bytes, if it is a regular file of at most
/// [`MAX_BRAIN_FILE_BYTES`]: opening a FIFO would wait for a writer
/// forever, before any log line or the HTTP server is up.
fn read_brain_file(path: &Path) -> anyhow::Result<Vec<u8>> {
    let meta = fs::metadata(path).with_context(|| format!("reading {}", path.display()))?;
    if !meta.is_file() {
        bail!("not a regular file");
    }
    match read_at_most(path, MAX_BRAIN_FILE_BYTES)
        .with_context(|| format!("reading {}", path.display()))?
    {
        Some(bytes) => Ok(bytes),
        None => bail!(
            "more than {} GiB, larger than any brain",
            MAX_BRAIN_FILE_BYTES >> 30
        ),
    }
}

/// Shortest time between two saves of one brain after episodes end.
pub const MIN_INTERVAL: Duration = Duration::from_millis(800);
/// A brain that learned but ended no episode is saved this often.
pub const PERIODIC: Duration = Duration::from_secs(30);
/// How often the saver thread looks at the brains.
pub const TICK: Duration = Duration::from_millis(50);

/// The wait before the next save of a brain whose last `failures + 1`
/// saves in a row failed: [`MIN_INTERVAL`], doubled per further failure
/// up to [`PERIODIC`],
/// so a full disk gets an error line (and a rebuilt document) every 30 s
/// per brain, not every 0.8 s.
pub fn retry_after(failures: u32) -> Duration {
    MIN_INTERVAL
        .checked_mul(1 << failures.min(16))
        .map_or(PERIODIC, |d| d.min(PERIODIC))
}

/// Whether the saver writes a brain now, `since` its last try began:
/// once an episode has ended, after [`retry_after`] its failures in a row;
/// with only steps unsaved, after [`PERIODIC`]. Counted from the start of
/// the last try, not its end, so that the time a write takes does not add
/// to the next wait: an episode that ends just after a save has read the
/// brain is in the next one, begun within [`MIN_INTERVAL`] + [`TICK`].
pub fn due(episode_ended: bool, dirty: bool, since: Duration, failures: u32) -> bool {
    let wait = retry_after(failures.saturating_sub(1));
    (episode_ended && since >= wait) || (dirty && since >= PERIODIC)
}

/// Saves brains to the state directory: on demand, from a background
/// thread after episodes end (at most every [`MIN_INTERVAL`], so an
/// episode that ended more than a second ago is on disk) and every
/// [`PERIODIC`] otherwise. File I/O runs on its own thread, never on the
/// async runtime.
pub struct Persister {
    dir: PathBuf,
    registry: Arc<Registry>,
    metrics: Arc<Metrics>,
    stop: AtomicBool,
    /// One writer at a time: the thread, HTTP checkpoint and shutdown
    /// share the temporary file names.
    io: Mutex<()>,
}

impl Persister {
    pub fn new(dir: PathBuf, registry: Arc<Registry>, metrics: Arc<Metrics>) -> Persister {
        Persister {
            dir,
            registry,
            metrics,
            stop: AtomicBool::new(false),
            io: Mutex::new(()),
        }
    }

    /// Checkpoints one brain now; returns the file written.
    pub fn save(&self, b: &Brain) -> anyhow::Result<PathBuf> {
        let _g = self.io.lock().unwrap_or_else(|p| p.into_inner());
        let doc = b.checkpoint_document();
        match save(&self.dir, &b.id, &doc) {
            Ok(()) => {
                self.metrics.save(true);
                tracing::debug!(brain = %b.id, bytes = doc.len(), "checkpoint written");
                Ok(path_of(&self.dir, &b.id))
            }
            Err(e) => {
                b.mark_dirty();
                self.metrics.save(false);
                tracing::error!(brain = %b.id, "checkpoint failed: {e:#}");
                Err(e)
            }
        }
    }

    /// Checkpoints every brain (shutdown); the first failure is returned
    /// after trying them all.
    pub fn save_all(&self) -> anyhow::Result<()> {
        let mut first = None;
        for b in self.registry.brains() {
            if let Err(e) = self.save(b) {
                first.get_or_insert(e);
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Starts the saver thread; [`Persister::stop`] ends it.
    pub fn spawn(self: &Arc<Self>) -> std::thread::JoinHandle<()> {
        let me = self.clone();
        std::thread::spawn(move || {
            // Per brain: when it was last written (or tried), and how
            // many tries in a row failed.
            let mut last: HashMap<BrainId, (Instant, u32)> = HashMap::new();
            while !me.stop.load(Ordering::Acquire) {
                std::thread::sleep(TICK);
                for b in me.registry.brains() {
                    let (since, failures) = last
                        .get(&b.id)
                        .map_or((Duration::MAX, 0), |(t, f)| (t.elapsed(), *f));
                    if due(b.episode_ended_since_save(), b.is_dirty(), since, failures) {
                        let started = Instant::now();
                        let failures = match me.save(b) {
                            Ok(_) => 0,
                            Err(_) => failures.saturating_add(1),
                        };
                        last.insert(b.id.clone(), (started, failures));
                    }
                }
            }
        })
    }

    pub fn stop(&self) {
        self.stop.store(true, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::LearnerConfig;
    use crate::learn::learner::Learner;
    use crate::learn::state::to_document;

    /// SPEC.md section 7: an episode that ended more than a second before
    /// a kill -9 is on disk. The rule starts its save within
    /// MIN_INTERVAL plus a TICK of the episode's end, which leaves the
    /// write itself the rest of the second.
    #[test]
    fn an_ended_episode_is_saved_within_the_second() {
        let ms = Duration::from_millis;
        assert!(due(true, true, Duration::MAX, 0), "the first save");
        assert!(due(true, true, MIN_INTERVAL, 0));
        assert!(!due(true, true, MIN_INTERVAL - ms(1), 0));
        assert!(MIN_INTERVAL + TICK <= ms(850), "{:?}", MIN_INTERVAL + TICK);
        // Steps alone wait for the periodic save; nothing unsaved, never.
        assert!(!due(false, true, PERIODIC - ms(1), 0));
        assert!(due(false, true, PERIODIC, 0));
        assert!(!due(false, false, Duration::MAX, 0));
        // After failures the episode's save backs off, to at most PERIODIC.
        assert!(!due(true, true, MIN_INTERVAL, 2));
        assert!(due(true, true, 2 * MIN_INTERVAL, 2));
        assert!(due(true, true, PERIODIC, u32::MAX));
        assert_eq!(PERIODIC, Duration::from_secs(30));
    }

    /// A FIFO named like a brain would block the start forever in open(2);
    /// it is refused, and left where it is.
    #[test]
    fn a_brain_file_that_is_not_a_regular_file_stops_the_start() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("x.brain.json");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            // Directory entries that are not files are refused the same way.
            fs::create_dir(&fifo).unwrap();
        }
        let err = format!("{:#}", load_all(dir.path()).expect_err("refused"));
        assert!(
            err.contains("x.brain.json") && err.contains("not a regular file"),
            "{err}"
        );
        assert!(fifo.exists());
    }

    #[test]
    fn failed_saves_back_off_to_the_periodic_save() {
        assert_eq!(retry_after(0), MIN_INTERVAL);
        assert_eq!(retry_after(1), 2 * MIN_INTERVAL);
        assert_eq!(retry_after(5), 32 * MIN_INTERVAL);
        assert_eq!(retry_after(6), PERIODIC);
        assert_eq!(retry_after(u32::MAX), PERIODIC);
    }

    /// A write that fails (here: the temporary file is a link to
    /// /dev/full, a disk with no space) leaves no partial file behind and
    /// the brain's file as it was.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_failed_write_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let id = BrainId::new("b1").unwrap();
        save(dir.path(), &id, b"old").unwrap();
        let tmp = dir.path().join(".b1.brain.json.tmp");
        std::os::unix::fs::symlink("/dev/full", &tmp).unwrap();
        let e = save(dir.path(), &id, b"new").unwrap_err();
        assert!(format!("{e:#}").contains("writing"), "{e:#}");
        assert!(
            fs::symlink_metadata(&tmp).is_err(),
            "the temporary file stayed"
        );
        assert_eq!(fs::read(path_of(dir.path(), &id)).unwrap(), b"old");
    }

    /// Giving a state directory back removes what taking it created, the
    /// parents of a deep path too, and nothing that was there before.
    #[test]
    fn giving_a_directory_back_removes_only_what_taking_it_made() {
        let root = tempfile::tempdir().unwrap();
        let deep = root.path().join("a/b/c");
        StateLock::take(&deep).unwrap().give_back();
        assert!(!root.path().join("a").exists(), "a made parent stayed");
        assert!(root.path().exists());
        // An existing parent stays, and so does a directory with a file in it.
        fs::create_dir(root.path().join("kept")).unwrap();
        let under = root.path().join("kept/new");
        StateLock::take(&under).unwrap().give_back();
        assert!(!under.exists());
        assert!(root.path().join("kept").exists());
        let l = StateLock::take(&deep).unwrap();
        fs::write(root.path().join("a/b/other"), b"x").unwrap();
        l.give_back();
        assert!(!deep.exists());
        assert!(root.path().join("a/b/other").exists(), "a file was removed");
        // A directory it did not make is left as it was, lock file and all.
        let l = StateLock::take(root.path()).unwrap();
        l.give_back();
        assert!(root.path().join(LOCK_FILE).exists());
    }

    /// A rename that fails (here, a directory in the brain file's place)
    /// leaves no temporary file either.
    #[test]
    fn a_failed_rename_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let id = BrainId::new("b1").unwrap();
        let blocker = path_of(dir.path(), &id);
        fs::create_dir(&blocker).unwrap();
        fs::write(blocker.join("inside"), b"x").unwrap();
        let e = save(dir.path(), &id, b"new").unwrap_err();
        assert!(format!("{e:#}").contains("renaming"), "{e:#}");
        let tmp = dir.path().join(".b1.brain.json.tmp");
        assert!(
            fs::symlink_metadata(&tmp).is_err(),
            "the temporary file stayed"
        );
        assert!(blocker.join("inside").exists());
    }

    /// A crash mid-save leaves the temporary file, garbage and all, beside
    /// the brain's last good file: the next start loads the good one and
    /// ignores the rest.
    #[test]
    fn a_temporary_file_left_by_a_crash_is_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let l = AnyLearner::new(LearnerConfig::default()).unwrap();
        let id = BrainId::new("b1").unwrap();
        save(dir.path(), &id, &to_document(&l)).unwrap();
        fs::write(dir.path().join(".b1.brain.json.tmp"), b"{\"version\":1,").unwrap();
        fs::write(dir.path().join(".b2.brain.json"), b"{\"vers").unwrap();
        let back = load_all(dir.path()).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].0, id);
        assert_eq!(to_document(&back[0].1), to_document(&l));
    }

    /// A configuration file is read whole up to its cap and refused
    /// beyond it, and an endless one (a device) is refused, not read
    /// until memory runs out.
    #[test]
    fn a_configuration_file_is_read_up_to_its_cap() {
        use topoq_proto::limits::MAX_CONFIG_BYTES;
        let dir = tempfile::tempdir().unwrap();
        let at_cap = dir.path().join("at_cap.json");
        fs::write(&at_cap, vec![b' '; MAX_CONFIG_BYTES as usize]).unwrap();
        assert_eq!(
            read_config_file(&at_cap).unwrap().len() as u64,
            MAX_CONFIG_BYTES
        );
        let over = dir.path().join("over.json");
        fs::write(&over, vec![b' '; MAX_CONFIG_BYTES as usize + 1]).unwrap();
        let err = format!("{:#}", read_config_file(&over).unwrap_err());
        assert!(err.contains("too large for a configuration file"), "{err}");
        assert!(err.contains("over.json"), "{err}");
        #[cfg(target_os = "linux")]
        {
            let err = format!(
                "{:#}",
                read_config_file(Path::new("/dev/zero")).unwrap_err()
            );
            assert!(err.contains("too large"), "{err}");
        }
        let missing = dir.path().join("missing.json");
        let err = format!("{:#}", read_config_file(&missing).unwrap_err());
        assert!(
            err.contains("cannot read") && err.contains("missing.json"),
            "{err}"
        );
    }

    #[test]
    fn save_load_and_refuse_corrupt() {
        let dir = tempfile::tempdir().unwrap();
        let l = AnyLearner::new(LearnerConfig::default()).unwrap();
        let id = BrainId::new("b1").unwrap();
        save(dir.path(), &id, &to_document(&l)).unwrap();
        let back = load_all(dir.path()).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].0, id);
        assert_eq!(to_document(&back[0].1), to_document(&l));
        assert_eq!(back[0].1.counters(), l.counters());
        let bad = path_of(dir.path(), &BrainId::new("b2").unwrap());
        fs::write(&bad, b"{\"version\":1,").unwrap();
        let err = load_all(dir.path()).unwrap_err().to_string();
        assert!(err.contains("b2.brain.json"), "{err}");
        assert_eq!(fs::read(&bad).unwrap(), b"{\"version\":1,");
    }

    #[test]
    fn the_reported_episodes_survive_a_restart() {
        use topoq_proto::{AgentId, Done, Limits, StepRequest};
        let dir = tempfile::tempdir().unwrap();
        let id = BrainId::new("b").unwrap();
        let l = AnyLearner::new(LearnerConfig::default()).unwrap();
        let b = Brain::new(id.clone(), l, &Limits::default());
        let a = AgentId::new("a").unwrap();
        for (e, reward) in [(1u64, 1.0), (2, -1.0), (3, 1.0)] {
            b.step(&a, &StepRequest::start(e, vec![0.5; 8])).unwrap();
            let mut end = StepRequest::next(e, 1, vec![0.4; 8], reward);
            end.done = Some(Done::Terminated);
            b.step(&a, &end).unwrap();
        }
        save(dir.path(), &id, &b.checkpoint_document()).unwrap();
        let mut back = load_all(dir.path()).unwrap();
        let (_, learner, record) = back.pop().unwrap();
        let again = Brain::new(id.clone(), learner, &Limits::default());
        again.restore(record);
        let (before, after) = (b.curve(2), again.curve(2));
        assert_eq!(after.success, vec![true, false, true]);
        assert_eq!(
            (after.steps, after.success_rate, after.first, after.episodes),
            (before.steps, before.success_rate, before.first, 3)
        );
        assert_eq!(again.stats().learning_curve, vec![1, 1, 1]);

        // Columns that do not pair up refuse the file, which stays as it was.
        let path = path_of(dir.path(), &id);
        let mut doc: serde_json::Value = serde_json::from_slice(&fs::read(&path).unwrap()).unwrap();
        doc["service"]["episodes"]["success"] = serde_json::json!([true]);
        let text = serde_json::to_vec(&doc).unwrap();
        fs::write(&path, &text).unwrap();
        let err = load_all(dir.path()).unwrap_err().to_string();
        assert!(err.contains("3 steps but 1 successes"), "{err}");
        assert_eq!(fs::read(&path).unwrap(), text);
    }
}
