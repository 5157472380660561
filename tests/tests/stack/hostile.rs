//! The hostile inputs of issue 24, each a regression test: the probe as a user typed it,
//! ending in a clear refusal or a correct run. Lockstep wherever the fault is not about
//! time.

use super::*;

#[test]
fn an_integration_step_too_long_for_the_motors_is_refused_with_the_substeps_that_would_do() {
    let dir = scratch("numerics");
    let d = dir.to_str().unwrap();
    // Any rate from 1 to 50 Hz at 10 sub-steps (1 kHz: 0.13 of the bound).
    for rate in ["1", "10", "50"] {
        let a = [
            "run",
            "--mode",
            "lockstep",
            "--rate-hz",
            rate,
            "--substeps",
            "10",
            "--out",
            d,
        ];
        refused(&a, "substeps (--substeps) = 10 is invalid", Some(&dir));
    }
    refused(
        &[
            "run",
            "--mode",
            "lockstep",
            "--rate-hz",
            "10",
            "--substeps",
            "10",
            "--out",
            d,
        ],
        "use --substeps 68 or more at 10 Hz",
        Some(&dir),
    );
    // A rate typed alone keeps the default sub-step length (100 µs): 1 000 sub-steps at
    // 10 Hz, 1 at 10 kHz (issue 37: a fixed 10 made a 10 kHz plant miss most periods).
    for (rate, substeps) in [("10", 1000), ("10000", 1)] {
        let out = supervisor(&["config", "--print", "--rate-hz", rate]);
        assert_ok(&out);
        let toml = String::from_utf8_lossy(&out.stdout);
        assert!(
            toml.lines()
                .any(|l| l.trim() == format!("substeps = {substeps}")),
            "{rate} Hz: {toml}"
        );
    }
    refused(
        &[
            "run",
            "--rate-hz",
            "1",
            "--substeps",
            "1",
            "--duration",
            "2",
            "--out",
            d,
        ],
        "use --substeps 675 or more at 1 Hz",
        Some(&dir),
    );
    // simulate is refused the same way (it used to panic: exit 101).
    refused(
        &[
            "simulate",
            "--rate-hz",
            "10",
            "--substeps",
            "10",
            "--out",
            d,
        ],
        "RK4 sub-step",
        Some(&dir),
    );
    // A motor with a fast electrical mode in a stack file.
    let file = dir.join("fast-motor.toml");
    std::fs::write(&file, "[[joints]]\nmotor.inductance_h = 5e-5\n[[joints]]\n").unwrap();
    let f = file.to_str().unwrap();
    refused(
        &["run", "--mode", "lockstep", "--config", f, "--out", d],
        "too long for joint 0's motor: its electrical time constant L/R is 0.0312 ms",
        Some(&dir),
    );
    // With the sub-steps it names, the same file runs.
    let ok = dir.join("ok");
    assert_ok(&supervisor(&[
        "simulate",
        "--config",
        f,
        "--substeps",
        "17",
        "--duration",
        "1",
        "--rms-from",
        "0",
        "--out",
        ok.to_str().unwrap(),
    ]));
}

#[test]
fn a_diverged_plant_state_ends_the_run_as_a_fault_never_a_panic_nor_completed() {
    // A disturbance far beyond the motors (1e9 V) drives the current past any physical
    // value within a period: the plant flags the state and stops integrating.
    let run = StackRun::new("diverge").lockstep().duration(2.0).args(&[
        "--disturbance",
        "chirp",
        "--chirp-amplitude",
        "1e9",
    ]);
    let out = run.output();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the plant's state diverged at period 1"),
        "{err}"
    );
    assert!(err.contains("I_a [A]"), "{err}");
    let c = run.counters();
    assert_eq!(c.str("verdict.ending"), "aborted", "{c}");
    assert_eq!(run.plant().u64("diverged_at_period"), 1);
    assert_no_leftovers(&run.id);
    // In process: the same refusal, exit 2 (not 101).
    let sim = scratch("diverge-sim");
    let out = supervisor(&[
        "simulate",
        "--disturbance",
        "chirp",
        "--chirp-amplitude",
        "1e9",
        "--duration",
        "1",
        "--rms-from",
        "0",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("diverged at period 1"));
}

#[test]
fn set_on_the_default_arm_edits_a_joint_and_never_shrinks_or_grows_it() {
    let run = StackRun::new("setarm")
        .lockstep()
        .duration(1.0)
        .args(&["--set", "joints[0].gains.pbvc1.k=70"]);
    assert_ok(&run.output());
    let cfg = Json::read(&run.path("config.json"));
    assert_eq!(cfg.get("joints").as_array().unwrap().len(), 2, "{cfg}");
    // Joint 0 edited, joint 1 keeps Table 5's gain.
    let joints = cfg.get("joints").as_array().unwrap();
    assert_eq!(joints[0]["gains"]["pbvc1"]["k"], 70.0);
    assert_eq!(joints[1]["gains"]["pbvc1"]["k"], 150.0);
    assert_eq!(run.counters().per_joint("clamped_samples").len(), 2);
    let dir = scratch("setarm-grow");
    refused(
        &[
            "run",
            "--set",
            "joints[3].law=pbvc2",
            "--out",
            dir.to_str().unwrap(),
        ],
        "the arm has 2 joints (0 to 1); --joints N",
        Some(&dir),
    );
}

#[test]
fn a_live_runs_directory_is_never_touched_by_another_run() {
    let run = StackRun::new("sharedout").duration(4.0);
    let child = run.spawn();
    let _ = run.child_pids();
    let config = std::fs::read(run.path("config.json")).unwrap();
    let toml = std::fs::read(run.path("config.toml")).unwrap();
    let d = run.dir.to_str().unwrap();
    // Another run id, and the same one: both refused before writing anything.
    for id in [run_id("sharedout2"), run.id.clone()] {
        let out = supervisor(&["run", "--out", d, "--run-id", &id, "--mode", "lockstep"]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("is in use by run {}", run.id)),
            "{err}"
        );
    }
    let out = supervisor(&["simulate", "--out", d]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(std::fs::read(run.path("config.json")).unwrap(), config);
    assert_eq!(std::fs::read(run.path("config.toml")).unwrap(), toml);
    let out = child.wait_with_output().unwrap();
    assert_ok(&out);
    // Its trace is whole: one header and 4000 rows, every row of the same length.
    let trace = run.trace();
    assert_eq!(trace.lines().count(), 4001);
    let fields = trace.lines().next().unwrap().split(',').count();
    assert!(trace.lines().all(|l| l.split(',').count() == fields));
    // A directory of other files (`--out /`, `--out ~`) is refused; an earlier run's
    // directory is taken again.
    let other = scratch("otherfiles");
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    refused(
        &[
            "run",
            "--mode",
            "lockstep",
            "--out",
            other.to_str().unwrap(),
        ],
        "holds other files and no earlier run's",
        Some(&other),
    );
    assert_ok(&supervisor(&[
        "simulate",
        "--duration",
        "1",
        "--rms-from",
        "0",
        "--out",
        d,
    ]));
}

/// `supervisor swap` of joint 0 of `run` to a candidate that never answers (`exec sleep
/// 30`), waiting at most `timeout_s`; started, not waited for.
fn swap_to_a_silent_candidate(run: &StackRun, timeout_s: &str) -> std::process::Child {
    let silent = run.dir.join("silent.sh");
    script(&silent, "exec sleep 30\n");
    let mut cmd = Command::new(bin("supervisor"));
    cmd.args([
        "swap", "--run-id", &run.id, "--joint", "0", "--law", "pbvc2",
    ])
    .args(["--exec", silent.to_str().unwrap(), "--timeout", timeout_s]);
    spawn_captured(cmd)
}

/// The nice value and CPU mask of process `pid` (from /proc).
fn nice_and_cpus(pid: u32) -> (i64, String) {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let nice = stat
        .rsplit(')')
        .next()
        .and_then(|r| r.split_whitespace().nth(16))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let cpus = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .unwrap_or("")
        .trim()
        .to_string();
    (nice, cpus)
}

#[test]
fn a_realtime_candidate_that_never_answers_is_abandoned_and_frees_its_joint() {
    // Planned long enough for the 3-s silence and both swaps on a loaded host; ended
    // with SIGINT once they are done.
    let run = StackRun::new("silentrt").duration(30.0);
    let child = run.spawn();
    wait_running(&run.id);
    let t0 = Instant::now();
    let client = swap_to_a_silent_candidate(&run, "30");
    // A client of the stack runs as a viewer: nice 10, off the chain's core.
    std::thread::sleep(Duration::from_millis(300));
    let (nice, cpus) = nice_and_cpus(client.id());
    assert_eq!(nice, 10, "the swap client's nice value");
    let chain = edrm_os::rt::chain_core().to_string();
    assert!(
        !cpus.split(',').any(|c| c == chain),
        "{cpus} holds the chain's core {chain}"
    );
    let out = client.wait_with_output().unwrap();
    let waited = t0.elapsed();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("abandoned: FAULT: no answer to any of"),
        "{err}"
    );
    assert!(
        waited < Duration::from_secs(25),
        "answered after {waited:?}"
    );
    // The joint's swap slot is free again: a swap right after succeeds.
    assert_ok(&supervisor(&[
        "swap", "--run-id", &run.id, "--joint", "0", "--law", "pbvc2",
    ]));
    interrupt(&run, child);
    assert_eq!(
        run.counters().get("roles.swaps").as_array().unwrap().len(),
        1
    );
}

#[test]
fn a_swap_client_gives_up_soon_after_its_supervisor_ends() {
    let run = StackRun::new("deadsup").duration(30.0);
    let mut child = run.spawn();
    wait_running(&run.id);
    let _ = run.child_pids();
    let client = swap_to_a_silent_candidate(&run, "45");
    std::thread::sleep(Duration::from_millis(10));
    signal(child.id(), libc::SIGINT);
    let t0 = Instant::now();
    let out = client.wait_with_output().unwrap();
    let waited = t0.elapsed();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        waited < Duration::from_secs(10),
        "the client waited {waited:?}"
    );
    assert_eq!(child.wait().unwrap().code(), Some(130));
}

#[test]
fn unbounded_settings_are_refused_before_anything_starts() {
    let dir = scratch("bounds");
    let d = dir.to_str().unwrap();
    for (args, says) in [
        (
            vec!["--fallback", "damping", "--damping", "1e300"],
            "at most K_b/r = 26 V·s/rad",
        ),
        (
            vec!["--fallback", "damping", "--damping", "1000"],
            "failover.damping_v_s_per_rad (--damping) = 1000 is invalid",
        ),
        (vec!["--hold-periods", "0"], "at least 10 periods"),
        (
            vec!["--v-max", "1e300"],
            "v_max_v (--v-max) = 1e300 is invalid",
        ),
    ] {
        let mut a = vec!["run", "--out", d];
        a.extend(args);
        refused(&a, says, Some(&dir));
    }
    refused(
        &["top", "--run-id", "x", "--once", "--size", "60000", "60000"],
        "--size 60000 60000 is invalid",
        None,
    );
    refused(
        &["config", "--print", "--config", "/dev/zero"],
        "--config /dev/zero: longer than 1024 KiB",
        None,
    );
}

#[test]
fn bench_checks_its_cases_before_measuring_and_stops_on_sigterm() {
    let dir = scratch("bench");
    let d = dir.join("b");
    let ds = d.to_str().unwrap();
    for (args, says) in [
        (vec!["--duration", "0"], "--duration 0 is invalid"),
        (vec!["--joints", "9"], "joints (--joints) = 9 is invalid"),
        (
            vec!["--rates", "3000"],
            "rate_hz (--rate-hz) = 3000 is invalid",
        ),
        (vec!["--rounds", "0"], "--rounds 0 is invalid"),
        // `--set` without a stack file sets the default run (it was ignored).
        (
            vec!["--set", "failover.spares=99"],
            "failover.spares (--spares) = 99 is invalid",
        ),
        (vec!["--swaps", "--rounds", "0"], "--rounds 0 is invalid"),
    ] {
        let mut a = vec!["bench", "--out", ds];
        a.extend(args.iter().copied());
        let out = supervisor(&a);
        let (e, o) = (
            stderr(&out),
            String::from_utf8_lossy(&out.stdout).to_string(),
        );
        assert_eq!(out.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(says), "{args:?}: {e}");
        assert!(
            !e.contains("bench: IPC floor") && !o.contains("IPC floor"),
            "{args:?} measured"
        );
        assert!(!d.exists(), "{args:?} wrote {ds}");
    }
    // SIGTERM in the middle of a measurement: it stops, its children with it.
    let mut bench = Command::new(bin("supervisor"))
        .args(["bench", "--quick", "--out", ds])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    signal(bench.id(), libc::SIGTERM);
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = bench.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(20) {
            let _ = bench.kill();
            panic!("bench still runs 20 s after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130), "{status:?}");
}

#[test]
fn a_lost_standby_is_a_fault_and_is_replaced() {
    let run = StackRun::new("sblost").duration(6.0).args(&["--standby"]);
    let child = run.spawn();
    let victim = run.pid_of("controller-0.standby3");
    std::thread::sleep(Duration::from_millis(500));
    signal(victim, libc::SIGKILL);
    let out = child.wait_with_output().unwrap();
    assert_completed_with_faults(&out, &run.dir);
    let c = run.counters();
    assert_eq!(c.per_joint("roles.standby_losses"), vec![1, 0], "{c}");
    let faults = c.get("verdict.faults").to_string();
    assert!(
        faults.contains("joint 0: its standby was lost 1 time(s)"),
        "{faults}"
    );
    let events = c.get("roles.events").to_string();
    assert!(events.contains("started again"), "a new standby: {events}");
    // Nothing else went wrong: the controller in charge was never touched.
    assert_eq!(c.per_joint("roles.failovers"), vec![0, 0]);
    assert_eq!(c.per_joint("roles.controller_deaths"), vec![0, 0]);
}

#[test]
fn a_low_open_file_limit_is_named_with_its_fix() {
    let dir = scratch("nofile");
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "ulimit -n 32 && exec {} run --mode lockstep --out {}",
            bin("supervisor").display(),
            dir.display()
        ))
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("ulimit -n 32") && err.contains("ulimit -n 1024"),
        "{err}"
    );
}

#[test]
fn a_trace_that_no_run_wrote_is_refused_by_plot() {
    let run = StackRun::new("plotbad").lockstep().duration(0.5);
    assert_ok(&run.output());
    let trace = run.trace();
    let mut lines: Vec<String> = trace.lines().map(str::to_string).collect();
    let good = lines.clone();
    for (k, edit, says) in [
        (5usize, "1e308", "is beyond any value a run writes"),
        (5, "extra", "fields, the header"),
        (5, "backwards", "does not increase"),
    ] {
        lines.clone_from(&good);
        match edit {
            "1e308" => {
                let mut f: Vec<&str> = good[k].split(',').collect();
                f[2] = "1e308";
                lines[k] = f.join(",");
            }
            "extra" => lines[k].push_str(",1"),
            _ => lines[k] = lines[k - 2].clone(),
        }
        std::fs::write(run.path("trace.csv"), lines.join("\n") + "\n").unwrap();
        let out = supervisor(&["plot", run.dir.to_str().unwrap()]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{edit}: {err}");
        assert!(
            err.contains(says) && err.contains(&format!("line {}", k + 1)),
            "{edit}: {err}"
        );
    }
    std::fs::write(run.path("trace.csv"), good.join("\n") + "\n").unwrap();
    assert_ok(&supervisor(&["plot", run.dir.to_str().unwrap()]));
}
