//! Records that survive (issue 9): what a run recorded is on disk when its supervisor is
//! killed, and a disk that refuses writes degrades recording without stopping the loop.

use super::*;

/// Every line of a trace has the header's number of fields and parses; the sample times
/// increase strictly. Returns the sample times. After the last newline there may be the
/// start of one more row, cut short (a SIGKILL that lands inside the writer's
/// `write(2)` ends it part way: the kernel looks for a fatal signal before each page it
/// copies, so no write of more than a page is whole or nothing); what is there must be
/// the beginning of a row: no more fields than the header's, each but the last a number.
fn whole_rows(trace: &str, ctx: &str) -> Vec<f64> {
    let cut = trace.rfind('\n').map_or(0, |i| i + 1);
    let (trace, torn) = trace.split_at(cut);
    let mut lines = trace.lines();
    let fields = lines.next().expect("a header").split(',').count();
    let t: Vec<f64> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect(l)).collect();
            assert_eq!(v.len(), fields, "{l}");
            v[0]
        })
        .collect();
    assert!(
        t.windows(2).all(|w| w[1] > w[0]),
        "{ctx}: rows out of order"
    );
    if !torn.is_empty() {
        let f: Vec<&str> = torn.split(',').collect();
        assert!(
            f.len() <= fields && f[..f.len() - 1].iter().all(|x| x.parse::<f64>().is_ok()),
            "{ctx}: the last line is not the beginning of a row: {torn:?}"
        );
    }
    t
}

#[test]
fn a_supervisor_killed_at_any_period_leaves_0_v_nothing_running_and_its_records() {
    // Kill moments from a seeded generator (printed on failure), 150–900 ms into the run.
    let seed = std::process::id() as u64 ^ 0x9e37_79b9_7f4a_7c15;
    let mut x = seed;
    let mut next = move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        150 + (x >> 33) % 750
    };
    let delays: Vec<u64> = (0..20).map(|_| next()).collect();
    // Two stacks at a time, each its own run: 20 kills in half the time.
    std::thread::scope(|s| {
        for half in delays.chunks(10).enumerate() {
            s.spawn(move || {
                for (k, &delay_ms) in half.1.iter().enumerate() {
                    kill_the_supervisor_once(half.0 * 10 + k, seed, delay_ms);
                }
            });
        }
    });
}

/// One round of [`a_supervisor_killed_at_any_period_leaves_0_v_nothing_running_and_its_records`]:
/// a run whose supervisor is killed `delay_ms` after its first row.
fn kill_the_supervisor_once(round: usize, seed: u64, delay_ms: u64) {
    let ctx = format!("round {round}, seed {seed:#x}, kill after {delay_ms} ms");
    let run = StackRun::new("supkill")
        .duration(30.0)
        .args(&["--miss-limit", "20"]);
    let mut sup = run
        .command()
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let (dir, id) = (&run.dir, &run.id);
    let kids = run.child_pids();
    // The loop runs once a row is on disk.
    let trace_path = dir.join("trace.csv");
    assert!(
        wait_for(Duration::from_secs(20), || std::fs::read_to_string(
            &trace_path
        )
        .is_ok_and(|t| t.lines().count() >= 2)),
        "{ctx}: the run did not start"
    );
    std::thread::sleep(Duration::from_millis(delay_ms));
    signal(sup.id(), libc::SIGKILL);
    let _ = sup.wait();
    let killed_at = Instant::now();
    assert!(
        wait_for(Duration::from_secs(10), || kids.iter().all(|&p| !alive(p))),
        "{ctx}: a child outlived the supervisor"
    );
    // The plant's watchdog cut the motors to 0 V after --miss-limit periods without a
    // command (at the period it found the supervisor gone — or, when a stall of the
    // host had tripped it just before the kill, already then), and the plant left.
    let plant = run.plant();
    assert!(
        plant.get("supervisor_lost").as_bool().unwrap(),
        "{ctx}: {plant}"
    );
    let gone = plant.u64("supervisor_lost_at_period");
    assert!(
        plant.u64("last_watchdog_trip_period") <= gone && plant.u64("fault_periods") >= 1,
        "{ctx}: {plant}"
    );
    // The trace on disk: whole rows only, in order, up to shortly before the death
    // (the supervisor's last command answered period gone − 21; the writer hands its
    // rows to the kernel every 50 ms; 500 periods = 0.5 s of margin for a loaded host).
    let t = whole_rows(&std::fs::read_to_string(&trace_path).unwrap(), &ctx);
    let last_k = (t.last().copied().unwrap_or(0.0) * 1e3).round() as u64;
    assert!(
        last_k + 21 + 500 >= gone && last_k < gone,
        "{ctx}: trace ends at period {last_k}, the supervisor died near {}",
        gone - 21
    );
    // The counters as of the last snapshot, and the mark of an unfinished run.
    let p = json(&dir.join("progress.json"));
    assert!(
        p["periods_recorded"].as_u64().unwrap() <= gone,
        "{ctx}: {p}"
    );
    assert!(!dir.join("counters.json").exists(), "{ctx}");
    assert_no_leftovers(id);
    assert!(killed_at.elapsed() < Duration::from_secs(10));
}

/// Runs the supervisor with `args`, its `--out` directory `disk` on a tmpfs of `size`
/// (e.g. "512k") mounted for it alone (a private mount namespace: as root, else in a user
/// namespace), and copies what it wrote to `copy` before the namespace goes away.
fn supervisor_on_small_disk(
    args: &[&str],
    disk: &std::path::Path,
    copy: &std::path::Path,
    size: &str,
) -> std::process::Output {
    std::fs::create_dir_all(disk).unwrap();
    std::fs::create_dir_all(copy).unwrap();
    let quote = |a: &dyn std::fmt::Display| format!("'{a}'");
    let quoted: Vec<String> = std::iter::once(quote(&bin("supervisor").display()))
        .chain(args.iter().map(|a| quote(a)))
        .collect();
    let script = format!(
        "mount -t tmpfs -o size={size},mode=0755 tmpfs {disk} || exit 97; {run}; rc=$?; cp -a {disk}/. {copy}/; exit $rc",
        disk = quote(&disk.display()),
        copy = quote(&copy.display()),
        run = quoted.join(" "),
    );
    // unshare(1) makes the namespace, with the mounts private to it: as root a mount
    // namespace, else also a user namespace in which this user is root.
    let mut cmd = Command::new("unshare");
    if !rustix::process::geteuid().is_root() {
        cmd.args(["--user", "--map-root-user"]);
    }
    cmd.args([
        "--mount",
        "--propagation",
        "private",
        "/bin/sh",
        "-c",
        &script,
    ]);
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("starting unshare(1) (util-linux): {e}"));
    assert_ne!(
        out.status.code(),
        Some(97),
        "a private tmpfs needs root or unprivileged user namespaces: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn a_full_disk_degrades_recording_reports_once_and_keeps_what_fitted() {
    let dir = scratch("fulldisk");
    let id = run_id("fulldisk");
    let (disk, copy) = (dir.join("disk"), dir.join("copy"));
    let out = supervisor_on_small_disk(
        &[
            "run",
            "--out",
            disk.to_str().unwrap(),
            "--run-id",
            &id,
            "--mode",
            "lockstep",
            "--duration",
            "6",
            "--rms-from",
            "0",
        ],
        &disk,
        &copy,
        "512k",
    );
    // The loop ran every period; the verdict names the incomplete records.
    assert_completed_with_faults(&out, &copy);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        stderr.matches("recording degraded: trace.csv").count(),
        1,
        "{stderr}"
    );
    let c = json(&copy.join("counters.json"));
    assert_eq!(c["periods_recorded"], 6000, "{c}");
    let faults = c["verdict"]["faults"].to_string();
    assert!(
        faults.contains("records are incomplete") && faults.contains("No space left"),
        "{faults}"
    );
    let r = &c["records"];
    let written = r["rows_written"].as_u64().unwrap();
    assert_eq!(written + r["rows_lost"].as_u64().unwrap(), 6000, "{r}");
    assert!(written > 100, "{r}");
    // What fitted is kept: whole rows, the start of the very trace an unlimited run
    // writes (lockstep is deterministic).
    let trace = std::fs::read(copy.join("trace.csv")).unwrap();
    let full_dir = scratch("fulldisk-full");
    assert_ok(&supervisor(&[
        "simulate",
        "--out",
        full_dir.to_str().unwrap(),
        "--duration",
        "6",
        "--rms-from",
        "0",
    ]));
    let full = std::fs::read(full_dir.join("trace.csv")).unwrap();
    assert!(full.starts_with(&trace), "not a prefix of the full trace");
    // A write the disk refused is cut back to its last whole line (the writer's doing,
    // unlike a kill): nothing after the last newline.
    assert!(trace.ends_with(b"\n"), "a partly written last line");
    let rows = whole_rows(&String::from_utf8(trace).unwrap(), "a full disk").len() as u64;
    assert_eq!(rows, written);
    // The files of the end fitted in the space kept for them, and what is computed from
    // memory is complete: the metrics equal the full run's.
    assert_eq!(
        json(&copy.join("metrics.json")),
        json(&full_dir.join("metrics.json"))
    );
    assert!(copy.join("latency.json").is_file());
    assert!(!copy.join("progress.json").exists());
    assert_no_leftovers(&id);
}
