//! No one but the registered controller moves a joint (issue 11): a process of the same
//! user that speaks the stack's messages, claiming a registered instance (or replaying
//! and altering legitimate commands it reads off the shared memory), is refused on every
//! command, reported, and changes nothing — in lockstep the trace stays bit-identical.

use super::*;

/// Asserts that `run`'s trace is the in-process simulation's, bit for bit, for as many
/// periods as it recorded: nothing `what` did reached the plant. A lockstep trace does
/// not depend on the planned length (the first periods of a longer simulation are the
/// shorter one's), so a run ended early by [`interrupt`] compares too.
fn assert_trace_untouched(run: &StackRun, what: &str) {
    let trace = std::fs::read(run.path("trace.csv")).unwrap();
    let lines = trace.iter().filter(|&&b| b == b'\n').count();
    assert!(lines > 1, "{what}: no period recorded");
    let reference = simulate_trace(
        &scratch(&format!("{}-sim", run.id)),
        &[
            "--duration",
            &(lines / 1000 + 1).to_string(),
            "--rms-from",
            "0",
        ],
    );
    let end = reference
        .iter()
        .enumerate()
        .filter(|(_, &b)| b == b'\n')
        .nth(lines - 1)
        .map_or(reference.len(), |(i, _)| i + 1);
    assert!(
        trace == reference[..end],
        "{what} changed the trace ({} periods)",
        lines - 1
    );
}

#[test]
fn a_rogue_process_claiming_the_controllers_never_moves_a_joint() {
    let run = StackRun::new("rogue").lockstep().duration(10.0);
    let child = run.spawn();
    wait_running_lockstep(&run);
    // Claims instance 1 (joint 0's) and replays/alters what it reads; claims instance 2
    // (joint 1's) with 40 V; claims an id nobody has; and one goes for the plant itself.
    let rogues: Vec<std::process::Child> = [
        vec!["--joint", "0", "--instance-id", "1", "--replay"],
        vec!["--joint", "1", "--instance-id", "2"],
        vec!["--joint", "0", "--instance-id", "99"],
        vec!["--plant"],
    ]
    .iter()
    .map(|a| {
        Command::new(bin("rogue"))
            .arg(&run.id)
            .args(a)
            .args(["--value", "40", "--seconds", "3"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap()
    })
    .collect();
    let out = child.wait_with_output().unwrap();
    let sent: Vec<String> = rogues
        .into_iter()
        .map(|r| String::from_utf8_lossy(&r.wait_with_output().unwrap().stdout).into_owned())
        .collect();
    // The verdict names the forged commands; nothing else went wrong.
    assert_completed_with_faults(&out, &run.dir);
    let c = run.counters();
    let forged = c.per_joint("gate.rejected_forged");
    assert!(
        forged[0] > 0 && forged[1] > 0,
        "{forged:?}; rogues: {sent:?}"
    );
    assert!(
        c.per_joint("gate.rejected_unknown_instance")
            .iter()
            .sum::<u64>()
            > 0
    );
    let faults = c.get("verdict.faults").to_string();
    assert!(faults.contains("forged commands"), "{faults}");
    assert!(
        !faults.contains("watchdog") && !faults.contains("died"),
        "{faults}"
    );
    let events = std::fs::read_to_string(run.path("events.log")).unwrap();
    assert!(events.contains("failed authentication"), "{events}");
    // The one that went for the plant: the plant's command service takes the
    // supervisor's publisher only (and were it in, the plant refuses an untagged
    // command: `forged_commands` below).
    assert!(
        sent[3].contains("plant: refused"),
        "a rogue opened a publisher on the plant's commands: {}",
        sent[3]
    );
    // Each rogue that opened ports is named by its pid the moment it did.
    let strangers = c.get("strangers").as_array().unwrap().clone();
    assert!((3..=4).contains(&strangers.len()), "{strangers:?}");
    for s in &strangers {
        assert_eq!(s["command"], "rogue", "{s}");
        let pid = s["pid"].as_u64().unwrap();
        assert!(
            events.contains(&format!("SECURITY: pid {pid} (rogue)")),
            "{events}"
        );
    }
    assert!(
        faults.contains(&format!(
            "{} process(es) not of this stack",
            strangers.len()
        )),
        "{faults}"
    );
    // Not one of them reached the plant: the trace is the in-process run's, bit for bit.
    assert_trace_untouched(&run, "a rogue command");
    assert_eq!(run.plant().u64("forged_commands"), 0);
    run.assert_clean(&[]);
}

#[test]
fn a_plant_or_controller_started_by_hand_has_no_key_and_refuses_to_run() {
    let dir = scratch("nokey");
    // A configuration the supervisor would write.
    let cfg = dir.join("config.json");
    assert_ok(&supervisor(&[
        "simulate",
        "--out",
        dir.to_str().unwrap(),
        "--duration",
        "1",
        "--rms-from",
        "0",
    ]));
    for (exe, extra) in [
        ("plant", &[][..]),
        ("controller", &["--instance-id", "1"][..]),
    ] {
        let o = Command::new(bin(exe))
            .args(["--config", cfg.to_str().unwrap()])
            .args(extra)
            .env_remove(wire::auth::KEY_FD_ENV)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{exe}: {err}");
        assert!(
            err.contains("takes its key from the supervisor"),
            "{exe}: {err}"
        );
    }
}

#[test]
fn the_swap_client_refuses_what_it_cannot_send_whole_or_run() {
    let dir = scratch("swapclient");
    let long = dir.join("x".repeat(250)); // with the directory: well over 256 bytes
    script(&long, "");
    let not_exec = dir.join("notes.txt");
    std::fs::write(&not_exec, "hello").unwrap();
    let spaces = format!("{}k=1400", " ".repeat(252));
    let base = [
        "swap",
        "--run-id",
        "nobody-runs-this",
        "--joint",
        "0",
        "--law",
        "pbvc2",
    ];
    for (extra, expect) in [
        (vec!["--exec", long.to_str().unwrap()], "at most 256 fit"),
        (
            vec!["--exec", not_exec.to_str().unwrap()],
            "not an executable file",
        ),
        (vec!["--gains", spaces.as_str()], "at most 256 fit"),
        (vec!["--timeout", "nan"], "the timeout must be"),
        (vec!["--timeout=-1"], "the timeout must be"),
    ] {
        let args: Vec<&str> = base.iter().copied().chain(extra.iter().copied()).collect();
        let o = supervisor(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(expect), "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{extra:?}: {err}");
    }
}

#[test]
fn a_run_too_long_to_hold_in_memory_is_refused_before_anything_starts() {
    let dir = scratch("toolong");
    let o = supervisor(&[
        "run",
        "--out",
        dir.to_str().unwrap(),
        "--duration",
        "1e7",
        "--rate-hz",
        "100000",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("at most 5000000"), "{err}");
    assert!(!dir.join("processes.json").exists());
}

/// An executable script in `dir` that runs the real controller with `--inject KIND`.
fn controller_with(dir: &std::path::Path, kind: &str) -> std::path::PathBuf {
    let path = dir.join(format!("controller-{kind}.sh"));
    let exec = format!(
        "exec {} \"$@\" --inject {kind}\n",
        bin("controller").display()
    );
    script(&path, &exec);
    path
}

#[test]
fn every_hostile_swap_is_refused_with_its_reason_and_the_trace_is_unchanged() {
    // Planned longer than the test, and ended by it (see `interrupt`).
    let run = StackRun::new("swapvet").lockstep().duration(600.0);
    let child = run.spawn();
    wait_running_lockstep(&run);
    let not_exec = run.dir.join("notes.txt");
    std::fs::write(&not_exec, "hello").unwrap();
    // Requests no honest client sends (its own checks refuse them), raw on the wire.
    let raw = [
        ("not-executable", "not an executable file"),
        ("unterminated", "longer than its field or not UTF-8"),
        ("bad-utf8", "longer than its field or not UTF-8"),
        (
            "huge-gains",
            "gains.pbvc1.k = 1e300 is invalid: at most 40000",
        ),
        ("unstable-gains", "are unstable"),
        ("bad-joint", "joint 7 does not exist"),
        ("bad-law", "only per-joint voltage controllers"),
        ("unknown-kind", "unknown request kind 99"),
    ];
    // All at once (each is answered at once, refused before any process starts).
    let asked: Vec<_> = raw
        .iter()
        .map(|(case, _)| {
            Command::new(bin("rogue"))
                .args([run.id.as_str(), "--control", case, "--path"])
                .arg(&not_exec)
                .stdout(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for (p, (case, expect)) in asked.into_iter().zip(raw) {
        let said = String::from_utf8_lossy(&p.wait_with_output().unwrap().stdout).into_owned();
        assert!(
            said.starts_with("ok=0") && said.contains(expect),
            "{case}: {said}"
        );
    }
    // Candidates that start, run as shadows and fail their vetting (one per joint, at
    // the same time), then one that exits at once.
    let swap = |joint: &str, exec: &std::path::Path| {
        let mut cmd = Command::new(bin("supervisor"));
        cmd.args([
            "swap", "--run-id", &run.id, "--joint", joint, "--law", "pbvc2", "--exec",
        ])
        .arg(exec)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
        cmd.spawn().unwrap()
    };
    let vetted = [
        (
            swap("1", &controller_with(&run.dir, "chatter")),
            "more than the bump bound",
        ),
        (
            swap("0", &controller_with(&run.dir, "saturate")),
            "beyond the ±40 V limit",
        ),
    ];
    let check = |p: std::process::Child, expect: &str| {
        let o = p.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{expect}: {err}");
        assert!(
            err.contains(expect) && err.contains("the old controller stays in charge"),
            "{expect}: {err}"
        );
    };
    for (p, expect) in vetted {
        check(p, expect);
    }
    check(
        swap("1", std::path::Path::new("/bin/true")),
        "exited before it was ready",
    );
    let _ = interrupt(&run, child);
    let c = run.counters();
    // A refused swap is no fault of the run: the only one is the test's SIGINT.
    assert_eq!(
        c.get("verdict.faults").to_string(),
        r#"["interrupted by SIGINT (signal 2)"]"#
    );
    assert_eq!(c.get("roles.refused_swaps").as_array().unwrap().len(), 2);
    assert_eq!(c.get("roles.swaps").as_array().unwrap().len(), 0);
    // No refused candidate ever touched a joint: the trace is the in-process run's.
    assert_trace_untouched(&run, "a refused swap");
    run.assert_clean(&[]);
}

#[test]
fn rogues_that_take_every_command_slot_are_named_and_move_nothing() {
    // No warm spares: a spare holds a slot, and would carry the swap below. Planned
    // longer than the test, and ended by it (see `interrupt`): with 20 s, then 60 s,
    // CI saw the run end before the 22 rogues were up and the swap asked.
    let run = StackRun::new("slots")
        .lockstep()
        .duration(600.0)
        .args(&["--spares", "0"]);
    let child = run.spawn();
    wait_running_lockstep(&run);
    // Rogues with made-up instance ids: with the two controllers, every one of the
    // command service's publisher slots is taken.
    let mut rogues: Vec<std::process::Child> = (0..ipc_types::services::MAX_COMMAND_PUBLISHERS - 2)
        .map(|i| {
            Command::new(bin("rogue"))
                .arg(&run.id)
                .args([
                    "--joint",
                    &(i % 2).to_string(),
                    "--instance-id",
                    &(100 + i).to_string(),
                ])
                // They hold their slots until the swap below is done (with 3 s, a loaded
                // host let them leave before it, and it won a slot); each leaves a second
                // after the run's last state.
                .args(["--value", "40", "--seconds", "120"])
                .stdout(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let pids: Vec<u32> = rogues.iter().map(|r| r.id()).collect();
    // Each rogue says when its ports are open (its first line). Not the run's
    // events.log: beside two lockstep runs of the suite (then at nice −10 on both
    // cores) its writer wrote nothing for over 60 s (the events were there after the
    // run). Up to 60 s: alone they are all up within about a second.
    let (tx, rx) = std::sync::mpsc::channel();
    for r in &mut rogues {
        let out = r.stdout.take().unwrap();
        let tx = tx.clone();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut line);
            let _ = tx.send(line);
        });
    }
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    let mut up = 0;
    while up < pids.len() {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) if line.starts_with("rogue: publishing") => up += 1,
            Ok(line) => panic!("a rogue did not start: {line:?}"),
            Err(_) => panic!("{up} of {} rogues up within 60 s", pids.len()),
        }
    }
    // A swap now finds no slot: it fails, naming the holders, and the old one stays.
    // (A long timeout: the control desk runs at nice 19, as starved as the writer.)
    let o = supervisor(&[
        "swap",
        "--run-id",
        &run.id,
        "--joint",
        "0",
        "--law",
        "pbvc2",
        "--timeout",
        "120",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("ExceedsMaxSupportedPublishers"), "{err}");
    for pid in &pids {
        assert!(err.contains(&format!("pid {pid} (rogue)")), "{pid}: {err}");
    }
    let _ = interrupt(&run, child);
    for r in rogues {
        let _ = r.wait_with_output();
    }
    let c = run.counters();
    assert_eq!(c.get("strangers").as_array().unwrap().len(), pids.len());
    assert_eq!(c.get("roles.swaps").as_array().unwrap().len(), 0);
    assert!(c
        .per_joint("gate.rejected_unknown_instance")
        .iter()
        .all(|&n| n > 0));
    assert_trace_untouched(&run, "a rogue");
    run.assert_clean(&[]);
}

#[test]
fn a_candidate_that_never_answers_in_lockstep_is_abandoned_and_the_run_goes_on() {
    let run = StackRun::new("hungswap").lockstep().duration(20.0);
    let child = run.spawn();
    wait_running_lockstep(&run);
    // Starts, and never opens a port: the loop waits for its answer, then gives up.
    let hang = run.dir.join("hang.sh");
    script(&hang, "exec sleep 60\n");
    let o = supervisor(&[
        "swap",
        "--run-id",
        &run.id,
        "--joint",
        "0",
        "--law",
        "pbvc1",
        "--exec",
        hang.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("abandoned: FAULT: no answer to state") && err.contains("in lockstep"),
        "{err}"
    );
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_trace_untouched(&run, "an abandoned candidate");
    run.assert_clean(&[]);
}
