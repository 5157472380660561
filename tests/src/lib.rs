//! Helpers for the integration tests: find the built binaries, give each test its own
//! scratch directory and run id (so tests run in parallel without sharing services),
//! and read a run's files.
//!
//! The binaries are the workspace's, next to the test executable (`target/<profile>/`),
//! and cargo builds them before any test runs: `cargo test --workspace` builds a
//! package's binaries for its integration tests, and `supervisor`, `plant`,
//! `controller`, `custom-law` and `edrm-c` (whose `libedrm.a` the C laws link,
//! [`c_sdk_lib`]) each have some. A test never builds them; [`bin`] refuses one older than a source file it
//! was built from (its dep-info file, `target/<profile>/NAME.d`), so a `cargo test -p
//! tests` after an edit elsewhere says what to build instead of testing stale code.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// The command that builds what the tests drive, as a stale or missing binary's panic
/// names it.
const BUILD_THEM: &str = "`cargo test --workspace` builds them (or `cargo build --workspace --bins --tests` for a partial run)";

/// The directory of the profile under test: `target/<profile>/`, the test executable's
/// `deps/`'s parent.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("the test executable is under target/<profile>/deps/")
        .to_path_buf()
}

/// The artifact `file` of the profile under test (a binary, `libedrm.a`), checked: it
/// exists and no source file its dep-info lists is newer. Panics naming the file and
/// the command that builds it otherwise.
fn built(file: &str, dep_info: &str) -> PathBuf {
    let dir = profile_dir();
    let path = dir.join(file);
    if !path.exists() {
        panic!("{} is missing: {BUILD_THEM}", path.display());
    }
    if let Some(src) = edrm_os::fs::newer_sources(&path, &dir.join(dep_info)).first() {
        panic!(
            "{} is older than {}, which it is built from: {BUILD_THEM}",
            path.display(),
            src.display()
        );
    }
    path
}

/// The C SDK's `libedrm.a` of the profile under test, built by cargo before the tests
/// (for `edrm-c`'s own test) and not older than its sources. Cargo leaves a library
/// built for tests under `deps/` with its hash (`libedrm-HASH.a`, one per feature set);
/// the newest is the last build's.
pub fn c_sdk_lib() -> PathBuf {
    let deps = profile_dir().join("deps");
    let newest = std::fs::read_dir(&deps)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let stem = name
                .strip_prefix("libedrm-")?
                .strip_suffix(".a")?
                .to_string();
            Some((e.metadata().ok()?.modified().ok()?, stem))
        })
        .max();
    let Some((_, hash)) = newest else {
        panic!("no libedrm-*.a under {}: {BUILD_THEM}", deps.display());
    };
    built(
        &format!("deps/libedrm-{hash}.a"),
        &format!("deps/edrm-{hash}.d"),
    )
}

/// The path of workspace binary `name` (`supervisor`, `plant`, `controller`,
/// `custom-law`), built by cargo before the tests and not older than its sources.
pub fn bin(name: &str) -> PathBuf {
    built(name, &format!("{name}.d"))
}

/// The controller of the out-of-tree example `examples/custom-law/` (a package built
/// against the controller SDK alone; its own integration test makes cargo build it).
pub fn custom_law_bin() -> PathBuf {
    bin("custom-law")
}

/// `examples/c/SOURCE.c` compiled against the C SDK (`csdk/include/edrm.h`, the
/// workspace's `libedrm.a` of the profile under test) by the system's C compiler (`cc`,
/// or `$CC`), once per test process per source, into a scratch directory.
pub fn c_law_bin(source: &Path) -> PathBuf {
    static BUILT: std::sync::Mutex<Vec<(PathBuf, PathBuf)>> = std::sync::Mutex::new(Vec::new());
    let mut built = BUILT.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, out)) = built.iter().find(|(s, _)| s == source) {
        return out.clone();
    }
    let lib = c_sdk_lib();
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let stem = source.file_stem().and_then(|s| s.to_str()).unwrap_or("law");
    let out = scratch(&format!("c-{stem}")).join(stem);
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let o = Command::new(&cc)
        .args(["-O2", "-ffp-contract=off", "-Wall", "-Werror", "-I"])
        .arg(root.join("csdk/include"))
        .arg(source)
        .arg(&lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&out)
        .output()
        .unwrap_or_else(|e| panic!("running the C compiler {cc}: {e}"));
    assert!(
        o.status.success(),
        "{cc} {}: {}",
        source.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    built.push((source.to_path_buf(), out.clone()));
    out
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

/// A fresh scratch directory for test `tag`: `$TMPDIR/edrm-tests/TAG-PID-N-NANOS`. The
/// first one of a test process removes those of test processes that are gone, so a
/// failed test's files stay until the suite runs again and the suite does not fill the
/// disk run after run (a run of the suite writes some 350 MB there).
pub fn scratch(tag: &str) -> PathBuf {
    static PRUNED: std::sync::Once = std::sync::Once::new();
    let root = std::env::temp_dir().join("edrm-tests");
    PRUNED.call_once(|| prune_scratch(&root));
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir = root.join(format!("{tag}-{}-{n}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Removes the scratch directories under `root` whose test process (the PID in
/// `TAG-PID-N-NANOS`) no longer exists.
fn prune_scratch(root: &Path) {
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.rsplit('-').nth(2))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Runs the supervisor with `args` to completion.
pub fn supervisor<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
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
    assert!(stdout.contains("degraded ("), "{stdout}");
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
    let _ = edrm_os::signals::send(edrm_os::signals::Target::Process(pid), sig);
}

/// A JSON file of a run, read by dotted path (`"roles.failovers"`): a missing key or a
/// wrong type fails the test with the path and the file's content.
#[derive(Debug, Clone)]
pub struct Json(pub serde_json::Value);

impl Json {
    /// Reads `path`.
    pub fn read(path: &Path) -> Json {
        Json(json(path))
    }

    /// The value at `path` (dot-separated keys).
    pub fn get(&self, path: &str) -> &serde_json::Value {
        path.split('.').fold(&self.0, |v, k| {
            v.get(k)
                .unwrap_or_else(|| panic!("no {path:?} (at {k:?}) in {}", self.0))
        })
    }

    /// An unsigned integer at `path`.
    pub fn u64(&self, path: &str) -> u64 {
        self.get(path)
            .as_u64()
            .unwrap_or_else(|| panic!("{path:?} is not an unsigned integer in {}", self.0))
    }

    /// A number at `path`.
    pub fn f64(&self, path: &str) -> f64 {
        self.get(path)
            .as_f64()
            .unwrap_or_else(|| panic!("{path:?} is not a number in {}", self.0))
    }

    /// A string at `path`.
    pub fn str(&self, path: &str) -> String {
        self.get(path)
            .as_str()
            .unwrap_or_else(|| panic!("{path:?} is not a string in {}", self.0))
            .to_string()
    }

    /// A per-joint array of counts at `path`.
    pub fn per_joint(&self, path: &str) -> Vec<u64> {
        numbers(self.get(path)).iter().map(|&x| x as u64).collect()
    }
}

impl std::fmt::Display for Json {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The suite's `--max-miss-fraction`: a realtime run that misses more than this is
/// "completed with faults" and fails every test that expects it to complete. Under the
/// suite's parallel load this VM misses 1–10 % of 1 kHz periods (its timer, stalls of
/// a vCPU); a loop that misses a third of its periods — a stall of a third of the run,
/// swaps that each cost hundreds of periods — is broken, whatever the machine.
pub const MAX_MISS_FRACTION: &str = "0.3";

/// The suite's bound on the misses a realtime run's own processes made: missed periods
/// whose cause is a hop of the stack (every cause but `plant_wake` — the machine's
/// timer or host, no stack stamp in the window — and `unknown`). Measured over the
/// suite's realtime runs under its own parallel load (9–18 runs of each test): at most
/// 2.8 % for plain runs, 4.8 % for the busiest (`procs`). A tenth of the periods is a
/// stack that lost the loop: a hop that stalls, swaps that cost dozens of periods each.
pub const MAX_STACK_MISS_FRACTION: f64 = 0.1;

/// Asserts that the stack itself (not the machine's timer) made at most `fraction` of
/// the run's periods miss, from `counters.json` `miss_causes`; returns that count.
pub fn assert_stack_misses_below(counters: &serde_json::Value, fraction: f64) -> u64 {
    let causes = counters["miss_causes"]
        .as_object()
        .unwrap_or_else(|| panic!("no miss_causes in {counters}"));
    let stack: u64 = causes
        .iter()
        .filter(|(k, _)| !matches!(k.as_str(), "plant_wake" | "unknown"))
        .map(|(_, v)| v.as_u64().unwrap_or(0))
        .sum();
    let periods = counters["periods_recorded"].as_u64().unwrap_or(0);
    assert!(periods > 0, "no periods in {counters}");
    assert!(
        stack as f64 <= fraction * periods as f64,
        "the stack's own processes made {stack} of {periods} periods miss (bound {:.1} %): {causes:?}",
        100.0 * fraction
    );
    stack
}

/// `supervisor run` arguments for a test writing into `dir` with run id `id`, with the
/// suite's defaults (see [`StackRun`]) and `extra` after them.
fn run_line(dir: &Path, id: &str, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ["run", "--out"]
        .iter()
        .map(|s| s.to_string())
        .chain([dir.display().to_string(), "--run-id".into(), id.to_string()])
        .chain(["--placement".into(), "os".into()])
        .collect();
    if !extra.contains(&"--miss-limit") {
        v.extend(["--miss-limit".into(), "1000".into()]);
    }
    if !extra.contains(&"--hold-periods") {
        v.extend(["--hold-periods".into(), "1000".into()]);
    }
    if !extra.contains(&"--max-miss-fraction") {
        v.extend(["--max-miss-fraction".into(), MAX_MISS_FRACTION.into()]);
    }
    v.extend(extra.iter().map(|a| a.to_string()));
    v
}

/// One `supervisor run` of a test: its own scratch directory and run id, the suite's
/// defaults, and typed access to what the run wrote.
///
/// Defaults: `--placement os` — tests run in parallel, and with the default one-core
/// placement every concurrent stack would share the machine's last core and starve each
/// other's controllers past the liveness limit (a harness artefact; the default placement
/// is measured by `supervisor bench`); and, unless the test sets it, `--miss-limit 1000`
/// — under the suite's parallel load this VM stalls a CPU for tens of ms now and then,
/// which at the default 20 would trip the plant's watchdog and turn the verdict into
/// "completed with faults" in tests about something else (the watchdog's own tests set
/// their limit); for the same reason `--hold-periods 1000` unless set (a controller
/// starved for 20 ms by the suite's load would be declared failed; the liveness tests
/// set their hold).
#[derive(Debug, Clone)]
pub struct StackRun {
    /// The run's `--out` directory
    pub dir: PathBuf,
    /// Its `--run-id`
    pub id: String,
    args: Vec<String>,
}

impl StackRun {
    /// A run for test `tag` with the defaults above.
    pub fn new(tag: &str) -> StackRun {
        StackRun {
            dir: scratch(tag),
            id: run_id(tag),
            args: Vec::new(),
        }
    }

    /// The same run (its id and flags) with its `--out` directory at `dir`: a second run
    /// under a run id still in use, or the stack's files beside a reference's.
    pub fn out(mut self, dir: PathBuf) -> StackRun {
        std::fs::create_dir_all(&dir).expect("out dir");
        self.dir = dir;
        self
    }

    /// The run under run id `id` (another run's, to start again under it).
    pub fn run_id(mut self, id: &str) -> StackRun {
        self.id = id.to_string();
        self
    }

    /// Adds flags.
    pub fn args(mut self, a: &[&str]) -> StackRun {
        self.args.extend(a.iter().map(|s| s.to_string()));
        self
    }

    /// `--mode lockstep`.
    pub fn lockstep(self) -> StackRun {
        self.args(&["--mode", "lockstep"])
    }

    /// `--duration S --rms-from 0` (the RMS window starts with the run, so a short run
    /// is valid).
    pub fn duration(self, seconds: f64) -> StackRun {
        let s = seconds.to_string();
        self.args(&["--duration", &s, "--rms-from", "0"])
    }

    /// The whole command line after `supervisor`.
    pub fn command_line(&self) -> Vec<String> {
        let extra: Vec<&str> = self.args.iter().map(String::as_str).collect();
        run_line(&self.dir, &self.id, &extra)
    }

    /// The supervisor command, not started.
    pub fn command(&self) -> Command {
        let mut c = Command::new(bin("supervisor"));
        c.args(self.command_line());
        c
    }

    /// Starts it (stdout and stderr captured).
    pub fn spawn(&self) -> std::process::Child {
        spawn_captured(self.command())
    }

    /// Runs it to its end.
    pub fn output(&self) -> Output {
        self.command().output().expect("running the supervisor")
    }

    /// A file of the run.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// `counters.json`.
    pub fn counters(&self) -> Json {
        Json::read(&self.path("counters.json"))
    }

    /// `metrics.json`.
    pub fn metrics(&self) -> Json {
        Json::read(&self.path("metrics.json"))
    }

    /// The plant's counters (`plant.json`).
    pub fn plant(&self) -> Json {
        Json::read(&self.path("plant.json"))
    }

    /// Controller instance `id`'s counters (`controller.ID.json`).
    pub fn controller(&self, id: u64) -> Json {
        Json::read(&self.path(&format!("controller.{id}.json")))
    }

    /// `trace.csv`.
    pub fn trace(&self) -> String {
        std::fs::read_to_string(self.path("trace.csv")).expect("trace.csv")
    }

    /// Column `name` of the trace.
    pub fn column(&self, name: &str) -> Vec<f64> {
        column(&self.trace(), name)
    }

    /// The pid of child `name` (waits for `processes.json`).
    pub fn pid_of(&self, name: &str) -> u32 {
        pid_of(&self.dir, name)
    }

    /// Every child's pid (waits for `processes.json`).
    pub fn child_pids(&self) -> Vec<u32> {
        children(&self.dir).into_iter().map(|(_, p)| p).collect()
    }

    /// Asserts the run left nothing in shared memory and `pids` are gone.
    pub fn assert_clean(&self, pids: &[u32]) {
        assert_clean(&self.id, pids);
    }
}

/// `supervisor replay RECORDING --joint J ARGS… --out OUT` run to its end and
/// successful: its output and `OUT/replay.json`.
pub fn replay(recording: &Path, joint: usize, args: &[&str], out: &Path) -> (Output, Json) {
    let j = joint.to_string();
    let mut a = vec!["replay", recording.to_str().unwrap(), "--joint", &j];
    a.extend_from_slice(args);
    a.extend(["--out", out.to_str().unwrap()]);
    let o = supervisor(&a);
    assert_ok(&o);
    let report = Json::read(&out.join("replay.json"));
    (o, report)
}

/// Starts `cmd` with stdout and stderr captured.
pub fn spawn_captured(mut cmd: Command) -> std::process::Child {
    cmd.stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starting the supervisor")
}

/// Asserts run `id` left nothing in shared memory and `pids` are gone.
pub fn assert_clean(id: &str, pids: &[u32]) {
    assert_no_leftovers(id);
    for &p in pids {
        assert!(
            wait_for(Duration::from_secs(5), || !alive(p)),
            "pid {p} still runs"
        );
    }
}

/// Asserts that run `id` left nothing in iceoryx2 (services, nodes). iceoryx2 removes a
/// dead process's node from any process that starts a node on the machine, so under
/// the suite's parallel runs another test's process may be half-way through removing
/// this run's dead nodes when we look: the condition is waited for (at most 5 s), then
/// asserted with what is left.
pub fn assert_no_leftovers(id: &str) {
    wait_for(Duration::from_secs(5), || leftovers(id).is_empty());
    let left = leftovers(id);
    assert!(left.is_empty(), "run {id} left {left:?}");
}

/// What run `id` has in iceoryx2 now (its services and nodes).
pub fn leftovers(id: &str) -> ipc_types::services::Leftovers {
    ipc_types::services::leftovers(id).expect("listing iceoryx2 resources")
}

/// The processes (this one aside) whose command line contains `needle`.
pub fn pids_naming(needle: &str) -> Vec<u32> {
    let needle = needle.as_bytes();
    edrm_os::host::command_lines()
        .into_iter()
        .filter(|(_, cmd)| cmd.windows(needle.len()).any(|w| w == needle))
        .map(|(pid, _)| pid)
        .collect()
}

/// A command's standard error, as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Column `name` of a trace's CSV text.
pub fn column(trace: &str, name: &str) -> Vec<f64> {
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

/// The point counts of the polylines of an SVG file that plotters drew (each data
/// series is one polyline; axis ticks and legend marks are polylines of 2–3 points).
/// Panics if the file is not an SVG document.
pub fn svg_polylines(path: &Path) -> Vec<usize> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.trim_start().starts_with("<svg") && text.trim_end().ends_with("</svg>"),
        "{}: not an SVG document",
        path.display()
    );
    text.split("<polyline")
        .skip(1)
        .map(|p| {
            let points = p
                .split("points=\"")
                .nth(1)
                .and_then(|r| r.split('"').next())
                .unwrap_or("");
            points.split_whitespace().count()
        })
        .collect()
}

/// Waits until the stack of run `id` runs: its services exist, then its supervisor
/// answers `status` (during the launch, while its processes connect, it answers
/// "starting" and refuses swaps).
pub fn wait_running(id: &str) {
    assert!(
        wait_for(Duration::from_secs(20), || leftovers(id).services.len()
            >= 6),
        "the stack {id} did not come up"
    );
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        let out = supervisor(&["status", "--run-id", id]);
        if out.status.success() {
            return;
        }
        assert!(
            Instant::now() < until,
            "the stack {id} did not start running: {}",
            stderr(&out)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}
