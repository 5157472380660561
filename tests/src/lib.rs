//! Helpers for the integration tests: find the built binaries, give each test its own
//! scratch directory and run id (so tests run in parallel without sharing services),
//! and read a run's files.
//!
//! The binaries are those `cargo test --workspace` builds next to the test executable
//! (`target/<profile>/`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// The path of workspace binary `name` (`supervisor`, `plant`, `controller`).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target directory");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} is missing: run the tests with `cargo test --workspace`, which builds every binary",
        path.display()
    );
    path
}

/// A unique run id for test `tag` (at most 32 characters).
pub fn run_id(tag: &str) -> String {
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let mut t: String = tag
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(12)
        .collect();
    if t.is_empty() {
        t.push('t');
    }
    format!("{t}-{}-{n}", std::process::id())
}

/// A fresh scratch directory for test `tag`.
pub fn scratch(tag: &str) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir = std::env::temp_dir().join(format!(
        "edrm-tests/{tag}-{}-{n}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Runs the supervisor with `args` to completion.
pub fn supervisor(args: &[&str]) -> Output {
    Command::new(bin("supervisor"))
        .args(args)
        .output()
        .expect("running the supervisor")
}

/// Asserts the command succeeded, printing its output otherwise.
pub fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Asserts a run ran every period but ended "completed with faults": exit status 3, the
/// closing line says so, and `counters.json` carries the verdict with its faults.
pub fn assert_completed_with_faults(out: &Output, dir: &std::path::Path) {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(3),
        "exit {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    assert!(stdout.contains("COMPLETED WITH FAULTS"), "{stdout}");
    let c = json(&dir.join("counters.json"));
    assert_eq!(c["verdict"]["ending"], "completed_with_faults", "{c}");
    assert!(
        !c["verdict"]["faults"].as_array().unwrap().is_empty(),
        "{c}"
    );
}

/// The children (name, pid) of the run writing into `dir`, from its `processes.json`
/// (waited for: it is written once every process is connected).
pub fn children(dir: &Path) -> Vec<(String, u32)> {
    let procs = dir.join("processes.json");
    assert!(wait_for(Duration::from_secs(20), || procs.is_file()));
    json(&procs)["children"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| {
            (
                k["name"].as_str().unwrap().to_string(),
                k["pid"].as_u64().unwrap() as u32,
            )
        })
        .collect()
}

/// The pid of child `name` of the run writing into `dir` (see [`children`]).
pub fn pid_of(dir: &Path, name: &str) -> u32 {
    children(dir)
        .into_iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no child {name}"))
        .1
}

/// Reads a JSON file of a run.
pub fn json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// The numbers of a JSON array.
pub fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Waits up to `timeout` for `cond`, polling every 10 ms; true if it held.
pub fn wait_for(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    cond()
}

/// True while process `pid` exists and is not a zombie.
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            // The state follows the parenthesised command name.
            let state = stat
                .rsplit(')')
                .next()
                .unwrap_or("")
                .trim_start()
                .chars()
                .next();
            state != Some('Z')
        }
        Err(_) => false,
    }
}

/// Sends `sig` to `pid`.
pub fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) with a pid and a signal number.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}
