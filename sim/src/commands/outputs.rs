//! A command's output files, moved into the output folder together.
//!
//! Each command writes several files that belong together (a CSV, its
//! charts, a summary). Written straight into the folder, a failure half
//! way (a full disk, a picture too large) would leave this run's first
//! files beside an earlier run's others, which read as one result. So the
//! files go into a staging folder inside the output folder, on the same
//! file system, and only once every one is written are they renamed into
//! place; a failure before that leaves the old outputs as they were. The
//! staging folder is made only once the results are computed, just before
//! they are written, so that an interrupted run (minutes of computing)
//! leaves none; one left by a process that is gone is removed.

use std::path::{Path, PathBuf};

/// The output folder of one command run and its staging folder.
#[derive(Debug)]
pub struct Outputs {
    dir: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl Outputs {
    /// Creates the output folder (and its parents) if missing, and an
    /// empty staging folder in it.
    pub fn new(dir: &Path) -> anyhow::Result<Self> {
        let dir = &super::out_dir(dir)?;
        let staging = dir.join(format!("{STAGING}{}", std::process::id()));
        remove_stale_staging(dir);
        // One left by a killed run of the same process id is stale.
        if staging.exists() {
            let _ = std::fs::remove_dir_all(&staging);
        }
        std::fs::create_dir(&staging)
            .map_err(|e| anyhow::anyhow!("cannot write into {}: {e}", dir.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            staging,
            committed: false,
        })
    }

    /// Where the command writes its files until [`commit`](Self::commit).
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// Moves every staged file into the output folder, replacing files of
    /// the same names, and removes the `stale` names that this run did not
    /// write: an earlier run's file of that name would pass for this one's.
    pub fn commit(mut self, stale: &[&str]) -> anyhow::Result<()> {
        let listing = std::fs::read_dir(&self.staging)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", self.staging.display()))?;
        let mut names = Vec::new();
        for entry in listing {
            let entry = entry
                .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", self.staging.display()))?;
            names.push(entry.file_name());
        }
        names.sort();
        for (i, name) in names.iter().enumerate() {
            let (from, to) = (self.staging.join(name), self.dir.join(name));
            if let Err(e) = std::fs::rename(&from, &to) {
                // Some new files are in place already: the rest stay in the
                // staging folder, for the user to see, not deleted.
                self.committed = true;
                anyhow::bail!(
                    "cannot move {} into place: {e}; {} of this run's files are in place, the \
                     other {} are left in {}",
                    to.display(),
                    i,
                    names.len() - i,
                    self.staging.display()
                );
            }
        }
        for name in stale {
            if names.iter().any(|n| n == *name) {
                continue;
            }
            let old = self.dir.join(name);
            match std::fs::remove_file(&old) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    anyhow::bail!("cannot remove the old {}: {e}", old.display())
                }
                _ => {}
            }
        }
        self.committed = true;
        std::fs::remove_dir(&self.staging)
            .map_err(|e| anyhow::anyhow!("cannot remove {}: {e}", self.staging.display()))
    }
}

/// The prefix of a staging folder's name; the process id follows.
const STAGING: &str = ".topoq-sim-staging-";

/// Removes the staging folders in `dir` whose process is gone (where
/// `/proc` tells): an interrupted commit, or a kill between staging and
/// commit.
fn remove_stale_staging(dir: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(listing) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in listing.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(|n| n.strip_prefix(STAGING)) else {
            continue;
        };
        let gone = pid
            .parse::<u32>()
            .is_ok_and(|p| p != std::process::id() && !Path::new(&format!("/proc/{p}")).exists());
        if gone {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

impl Drop for Outputs {
    /// A run that failed, or was never committed, leaves no staging folder.
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("topoq-outputs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn committed_files_replace_the_old_ones_and_stale_ones_go() {
        let dir = scratch("commit");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.csv"), "old").unwrap();
        std::fs::write(dir.join("pic.png"), "old").unwrap();
        std::fs::write(dir.join("mine.txt"), "user's").unwrap();
        let out = Outputs::new(&dir).unwrap();
        std::fs::write(out.staging().join("a.csv"), "new").unwrap();
        std::fs::write(out.staging().join("b.csv"), "new").unwrap();
        assert_eq!(std::fs::read_to_string(dir.join("a.csv")).unwrap(), "old");
        out.commit(&["pic.png", "b.csv"]).unwrap();
        assert_eq!(listing(&dir), ["a.csv", "b.csv", "mine.txt"]);
        assert_eq!(std::fs::read_to_string(dir.join("a.csv")).unwrap(), "new");
        assert_eq!(std::fs::read_to_string(dir.join("b.csv")).unwrap(), "new");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_run_that_fails_before_commit_leaves_the_old_outputs() {
        let dir = scratch("fail");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.csv"), "old").unwrap();
        {
            let out = Outputs::new(&dir).unwrap();
            std::fs::write(out.staging().join("a.csv"), "new").unwrap();
            // Dropped without commit, as by a `?` on a failed write.
        }
        assert_eq!(listing(&dir), ["a.csv"]);
        assert_eq!(std::fs::read_to_string(dir.join("a.csv")).unwrap(), "old");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_staging_folder_of_a_process_that_is_gone_is_removed() {
        let dir = scratch("stale");
        // No process has this id (above the kernel's largest).
        let stale = dir.join(format!("{STAGING}4294967294"));
        std::fs::create_dir_all(&stale).unwrap();
        std::fs::write(stale.join("a.csv"), "half").unwrap();
        let out = Outputs::new(&dir).unwrap();
        assert!(!stale.exists());
        out.commit(&[]).unwrap();
        assert!(listing(&dir).is_empty());
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn the_folder_and_its_parents_are_made() {
        let dir = scratch("deep").join("x").join("y");
        let out = Outputs::new(&dir).unwrap();
        assert!(out.staging().starts_with(&dir));
        out.commit(&[]).unwrap();
        assert!(listing(&dir).is_empty());
        let _ = std::fs::remove_dir_all(scratch("deep"));
    }
}
