//! An output directory is claimed by one process at a time, before anything is written
//! into it: a run, a simulation, a replay or a bench holds an exclusive lock on
//! `DIR/.edrm-run` for as long as it lives, and a second one that names the same
//! directory is refused before it touches a file. The kernel drops the lock when the
//! holder exits, however it exits (`kill -9` too), so nothing stale is left to clean.
//!
//! A directory is accepted if it is new, empty, or holds an earlier claim's marker (or
//! an earlier run's `config.json`): a typo such as `--out /` or `--out ~` is refused
//! instead of filling a directory of other files with a run's fifteen.
//!
//! Once the lock is held, the files an earlier run left there ([`is_run_file`]) are
//! removed, and the claim says how many: a rerun into `out/run` used to keep the earlier
//! run's `periods.csv`, `misses.csv` and figures beside its new trace, and `plot` drew
//! them as the new run's (issue 36 #9). Nothing in the directory is opened that is not a
//! regular file: a FIFO named `config.json` (or `.edrm-run`) is refused, naming it,
//! where it used to block the run in `open` beyond SIGTERM (#8).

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

/// Whether `name`, at the top of a claimed directory, is a file some run, simulation,
/// replay, bench or soak writes there (its records, logs, figures): removed by the next
/// claim. A recording (`.mcap`, written where `--record` says) and a user's other files
/// stay.
pub fn is_run_file(name: &str) -> bool {
    const SUFFIXES: [&str; 9] = [
        ".json",
        ".csv",
        ".toml",
        ".log",
        ".hlog",
        ".svg",
        ".png",
        ".ready",
        ".txt.partial",
    ];
    name != MARKER && SUFFIXES.iter().any(|s| name.ends_with(s))
}

/// The directory of figures a run's `plot` draws into (removed with the run's files).
pub const FIGURES_DIR: &str = "figures";

/// Removes what an earlier run left in `dir` (the lock is held): its run files and its
/// figures. An entry of a run file's name that is not a regular file (a FIFO, a device,
/// a directory, a symlink) is refused, naming it. How many entries were removed.
fn remove_stale(dir: &Path) -> anyhow::Result<usize> {
    let mut removed = 0;
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("--out {}: cannot read it", dir.display()))?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        let kind = std::fs::symlink_metadata(&path)
            .with_context(|| format!("--out {}: {name}", dir.display()))?
            .file_type();
        if name == FIGURES_DIR && kind.is_dir() {
            std::fs::remove_dir_all(&path)
                .with_context(|| format!("removing the earlier run's {}", path.display()))?;
            removed += 1;
        } else if is_run_file(&name) {
            if !kind.is_file() {
                bail!(
                    "--out {}: {name} is {}, not a regular file: a run writes its own {name} there; remove it, or give another --out",
                    dir.display(),
                    kind_name(kind)
                );
            }
            std::fs::remove_file(&path)
                .with_context(|| format!("removing the earlier run's {}", path.display()))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// What kind of entry `t` is, in words.
fn kind_name(t: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt as _;
    if t.is_fifo() {
        "a FIFO"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a directory"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else {
        "not a regular file"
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
    // Any entry of those names (a FIFO too): the claim then refuses what is not a file.
    let named = |n: &str| std::fs::symlink_metadata(dir.join(n)).is_ok();
    if empty || named(MARKER) || named("config.json") {
        return Ok(());
    }
    bail!(
        "--out {}: the directory holds other files and no earlier run's ({MARKER} or config.json): give a new or empty directory, or an earlier run's",
        dir.display()
    )
}

/// Where a run keeps a copy of its `--latency-profile` (the profile travels with the
/// run's records, not only as a path that may be gone tomorrow).
pub const PROFILE_COPY: &str = "latency-profile.csv";

/// [`claim`], for a run that reads `inputs` (flag, path): one that lies in `dir` under a
/// run file's name would be removed with the earlier run's files (a lockstep rerun of
/// `out/periods.csv` into `out`), so it is refused before anything is touched.
pub fn claim_with_inputs(
    dir: &Path,
    what: &str,
    inputs: &[(&str, &Path)],
) -> anyhow::Result<Claim> {
    let here = std::fs::canonicalize(dir).ok();
    for (flag, p) in inputs {
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
        let parent = p
            .parent()
            .map(|d| {
                if d.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    d
                }
            })
            .and_then(|d| std::fs::canonicalize(d).ok());
        if let (Some(here), Some(parent), Some(name)) = (&here, parent, name) {
            if *here == parent && is_run_file(&name) {
                bail!(
                    "{flag} {} is in --out {}, whose earlier run's files ({name} among them) are removed when a run starts: move it out of that directory, or give another --out",
                    p.display(),
                    dir.display()
                );
            }
        }
    }
    claim(dir, what)
}

/// Claims `dir` (created if needed) for `what` (e.g. "run edrm-42"), or says who holds
/// it. Nothing is written into `dir` but the marker, and only once the lock is held.
pub fn claim(dir: &Path, what: &str) -> anyhow::Result<Claim> {
    let path = prepare(dir)?;
    let mut file = open_marker(dir, &path)?;
    lock_marker(&mut file, dir, &path)?;
    let note = format!("{what} (pid {})\n", std::process::id());
    let written = file
        .set_len(0)
        .and_then(|_| file.rewind())
        .and_then(|_| file.write_all(note.as_bytes()));
    written.with_context(|| format!("writing {}", path.display()))?;
    let removed = remove_stale(dir)?;
    if removed > 0 {
        edrm_os::say!(
            "{what}: --out {}: removed {removed} file(s) an earlier run left there",
            dir.display()
        );
    }
    Ok(Claim {
        dir: dir.to_path_buf(),
        _lock: file,
    })
}

/// `dir` checked (not empty, not a dangling link, a directory a run may use) and
/// created; the path of its marker, which is a regular file if it exists.
fn prepare(dir: &Path) -> anyhow::Result<PathBuf> {
    if dir.as_os_str().is_empty() {
        bail!("--out is empty: give a directory for the run's files");
    }
    if let Ok(m) = std::fs::symlink_metadata(dir) {
        if m.file_type().is_symlink() && std::fs::metadata(dir).is_err() {
            bail!(
                "--out {} is a symbolic link to {}, which does not exist: create that directory, or give another --out",
                dir.display(),
                std::fs::read_link(dir).map_or("?".into(), |t| t.display().to_string())
            );
        }
    }
    accepts(dir)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(MARKER);
    if let Ok(m) = std::fs::symlink_metadata(&path) {
        if !m.file_type().is_file() {
            bail!(
                "--out {}: {MARKER} is {}, not a regular file: remove it, or give another --out",
                dir.display(),
                kind_name(m.file_type())
            );
        }
    }
    Ok(path)
}

/// The marker at `path` in `dir`, opened (created if needed) without blocking on a FIFO
/// or following a link put there meanwhile, and still a regular file.
fn open_marker(dir: &Path, path: &Path) -> anyhow::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt as _;
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOFOLLOW)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))?;
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        bail!(
            "--out {}: {MARKER} is not a regular file: remove it, or give another --out",
            dir.display()
        );
    }
    Ok(file)
}

/// The marker locked for this process, or who holds it (its note).
fn lock_marker(file: &mut std::fs::File, dir: &Path, path: &Path) -> anyhow::Result<()> {
    match file.try_lock() {
        Ok(()) => Ok(()),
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

    #[test]
    fn an_earlier_runs_files_are_removed_and_a_fifo_refused() {
        // Issue 36 #9: a rerun kept the earlier run's periods.csv and figures.
        let d = scratch("stale");
        drop(claim(&d, "run a").unwrap());
        for f in [
            "periods.csv",
            "misses.csv",
            "controller.7.json",
            "controller-0.r9.log",
        ] {
            std::fs::write(d.join(f), "old").unwrap();
        }
        std::fs::create_dir_all(d.join(FIGURES_DIR)).unwrap();
        std::fs::write(d.join(FIGURES_DIR).join("latency.svg"), "old").unwrap();
        std::fs::write(d.join("notes.md"), "mine").unwrap();
        std::fs::write(d.join("rec.mcap"), "a recording").unwrap();
        let c = claim(&d, "run b").unwrap();
        let mut left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, [MARKER, "notes.md", "rec.mcap"]);
        drop(c);
        // #8: a FIFO named like a run's file (or the marker) is refused, never opened.
        let fifo = |p: &Path| {
            use rustix::fs::{FileType, Mode, CWD};
            rustix::fs::mknodat(CWD, p, FileType::Fifo, Mode::from_raw_mode(0o600), 0).unwrap();
        };
        fifo(&d.join("config.json"));
        let e = claim(&d, "run c").unwrap_err().to_string();
        assert!(
            e.contains("config.json is a FIFO, not a regular file"),
            "{e}"
        );
        std::fs::remove_file(d.join("config.json")).unwrap();
        std::fs::remove_file(d.join(MARKER)).unwrap();
        fifo(&d.join(MARKER));
        let e = claim(&d, "run d").unwrap_err().to_string();
        assert!(e.contains(".edrm-run is a FIFO"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_input_inside_the_directory_is_refused_before_it_is_removed() {
        // Issue 36 #20: a lockstep rerun of out/periods.csv into out.
        let d = scratch("input");
        drop(claim(&d, "run a").unwrap());
        std::fs::write(d.join("periods.csv"), "seq,arrival_us\n").unwrap();
        let input = d.join("periods.csv");
        let e = claim_with_inputs(&d, "run b", &[("--latency-profile", &input)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--latency-profile") && e.contains("move it out"),
            "{e}"
        );
        assert!(input.is_file(), "the input was removed");
        // Elsewhere, it is read as usual.
        let other = scratch("input-elsewhere");
        drop(claim_with_inputs(&other, "run c", &[("--latency-profile", &input)]).unwrap());
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_dir_all(&other);
    }
}
