//! No one but the registered controller moves a joint (issue 11): a process of the same
//! user that speaks the stack's messages, claiming a registered instance (or replaying
//! and altering legitimate commands it reads off the shared memory), is refused on every
//! command, reported, and changes nothing — in lockstep the trace stays bit-identical.

use super::*;

#[test]
fn a_rogue_process_claiming_the_controllers_never_moves_a_joint() {
    let run = StackRun::new("rogue").lockstep().duration(10.0);
    let child = run.spawn();
    // The loop runs once a row is on disk.
    let trace = run.path("trace.csv");
    assert!(wait_for(Duration::from_secs(20), || {
        std::fs::read_to_string(&trace).is_ok_and(|t| t.lines().count() >= 2)
    }));
    // Claims instance 1 (joint 0's) and replays/alters what it reads; claims instance 2
    // (joint 1's) with 40 V; claims an id nobody has.
    let rogues: Vec<std::process::Child> = [
        vec!["--joint", "0", "--instance-id", "1", "--replay"],
        vec!["--joint", "1", "--instance-id", "2"],
        vec!["--joint", "0", "--instance-id", "99"],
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
    // Not one of them reached the plant: the trace is the in-process run's, bit for bit.
    let sim = scratch("rogue-sim");
    let reference = simulate_trace(&sim, &["--duration", "10", "--rms-from", "0"]);
    assert!(
        std::fs::read(&trace).unwrap() == reference,
        "a rogue command changed the trace"
    );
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
            .env_remove(ipc_types::auth::KEY_FD_ENV)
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
    std::fs::write(&long, "#!/bin/sh\n").unwrap();
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(&long, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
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
