//! An output directory is claimed by one process at a time, before anything is written
//! into it: a run, a simulation, a replay or a bench holds an exclusive lock on
//! `DIR/.edrm-run` for as long as it lives, and a second one that names the same
//! directory is refused before it touches a file. The kernel drops the lock when the
//! holder exits, however it exits (`kill -9` too), so nothing stale is left to clean.
//!
//! A directory is accepted if it is new, empty, or holds an earlier claim's marker (or
//! an earlier run's `config.json`): a typo such as `--out /` or `--out ~` is refused
//! instead of filling a directory of other files with a run's fifteen.

use anyhow::{bail, Context};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The marker and lock file in a claimed directory.
pub const MARKER: &str = ".edrm-run";

/// A directory claimed for this process; the claim lasts as long as this value.
#[derive(Debug)]
pub struct Claim {
    dir: PathBuf,
    _lock: File,
}

impl Claim {
    /// The claimed directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// Whether `dir` may receive a run's files: it is new or empty, or an earlier run's.
fn accepts(dir: &Path) -> anyhow::Result<()> {
    let mut entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => bail!("--out {}: cannot read it: {e}", dir.display()),
    };
    let empty = entries.next().is_none();
    if empty || dir.join(MARKER).is_file() || dir.join("config.json").is_file() {
        return Ok(());
    }
    bail!(
        "--out {}: the directory holds other files and no earlier run's ({MARKER} or config.json): give a new or empty directory, or an earlier run's",
        dir.display()
    )
}

/// Claims `dir` (created if needed) for `what` (e.g. "run edrm-42"), or says who holds
/// it. Nothing is written into `dir` but the marker, and only once the lock is held.
pub fn claim(dir: &Path, what: &str) -> anyhow::Result<Claim> {
    if dir.as_os_str().is_empty() {
        bail!("--out is empty: give a directory for the run's files");
    }
    accepts(dir)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(MARKER);
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            bail!(
                "--out {} is in use by {}: a live run's files are never touched; give another --out, or wait for it to end",
                dir.display(),
                if holder.is_empty() {
                    "another process".to_string()
                } else {
                    holder.to_string()
                }
            );
        }
        Err(TryLockError::Error(e)) => {
            bail!(
                "--out {}: cannot lock {}: {e}",
                dir.display(),
                path.display()
            )
        }
    }
    let note = format!("{what} (pid {})\n", std::process::id());
    let written = file
        .set_len(0)
        .and_then(|_| file.rewind())
        .and_then(|_| file.write_all(note.as_bytes()));
    written.with_context(|| format!("writing {}", path.display()))?;
    Ok(Claim {
        dir: dir.to_path_buf(),
        _lock: file,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "edrm-outdir-{tag}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_directory_is_claimed_by_one_holder_at_a_time() {
        let d = scratch("one");
        let first = claim(&d, "run a").unwrap();
        let e = claim(&d, "run b").unwrap_err().to_string();
        assert!(e.contains("in use by run a (pid"), "{e}");
        // The refused claim wrote nothing: the marker still names the holder.
        let marker = std::fs::read_to_string(d.join(MARKER)).unwrap();
        assert!(marker.starts_with("run a"), "{marker}");
        drop(first);
        let again = claim(&d, "run c").unwrap();
        assert_eq!(again.dir(), d);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_directory_of_other_files_is_refused_and_an_earlier_runs_accepted() {
        let d = scratch("other");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let e = claim(&d, "run a").unwrap_err().to_string();
        assert!(e.contains("holds other files"), "{e}");
        assert!(!d.join(MARKER).exists(), "nothing written into it");
        // An earlier run (before markers existed) left its config.json.
        std::fs::write(d.join("config.json"), "{}").unwrap();
        claim(&d, "run a").unwrap();
        let _ = std::fs::remove_dir_all(&d);
        assert!(claim(Path::new(""), "run").is_err());
    }
}
