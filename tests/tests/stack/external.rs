//! Controllers written outside this tree: the out-of-tree Rust example
//! (`examples/custom-law/`, built here against the SDK) described, vetted, swapped into
//! a running stack and named by its own law everywhere.

use super::*;

#[test]
fn an_external_controller_describes_its_law() {
    let exe = custom_law_bin();
    let out = Command::new(&exe).arg("--describe").output().unwrap();
    assert_ok(&out);
    let d: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(d["protocol"], 1);
    assert_eq!(d["name"], "pid-bemf");
    let gains: Vec<&str> = d["gains"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["name"].as_str().unwrap())
        .collect();
    assert_eq!(gains, ["kp", "kd", "ki"]);
    // Started by hand, without the supervisor's key: refused with the reason.
    let run = StackRun::new("ext-cfg").lockstep().duration(0.05);
    assert_ok(&run.output());
    let cfg = run.path("config.json");
    let out = Command::new(&exe)
        .args(["--config", cfg.to_str().unwrap(), "--law", "pbvc1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("started for law \"pbvc1\", but this controller runs law \"pid-bemf\""),
        "{err}"
    );
    let out = Command::new(&exe)
        .args(["--config", cfg.to_str().unwrap(), "--gains", "kp=-1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("outside its range [0, 10000]"), "{err}");
}

#[test]
fn an_out_of_tree_rust_controller_is_swapped_in_and_named_everywhere() {
    let exe = custom_law_bin();
    let exe_s = exe.to_str().unwrap();
    let run = StackRun::new("ext-swap").duration(6.0);
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run.spawn();
    // Running, not only connected (`processes.json` comes a moment before the loop
    // runs, and a swap then is refused as "starting").
    wait_running(&id);
    fn swap_args<'a>(id: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
        let mut a = vec!["swap", "--run-id", id, "--joint", "0"];
        a.extend_from_slice(extra);
        a
    }
    let swap = |extra: &[&str]| supervisor(&swap_args(&id, extra));
    // Refused before anything starts: gains outside the law's own ranges, an external
    // law without its executable.
    refused(
        &swap_args(&id, &["--exec", exe_s, "--gains", "kp=-1"]),
        "gain kp = -1 of law pid-bemf is outside its range",
        None,
    );
    refused(
        &swap_args(&id, &["--law", "pid-bemf"]),
        "law pid-bemf is not built into the stack",
        None,
    );
    // Started for a built-in law it does not run: it refuses at its start, the old
    // controller stays in charge.
    let bad = swap(&["--exec", exe_s, "--law", "pbvc2"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        stderr(&bad)
            .contains("started for law \"pbvc2\", but this controller runs law \"pid-bemf\"")
            && stderr(&bad).contains("the old controller stays in charge"),
        "{}",
        stderr(&bad)
    );
    let ok = swap(&["--exec", exe_s, "--gains", "kp=250"]);
    assert_ok(&ok);
    let said = String::from_utf8_lossy(&ok.stdout);
    assert!(
        said.contains("joint 0: instance 6 (pid-bemf) in charge from state"),
        "{said}"
    );
    let st = supervisor(&["status", "--run-id", &id, "--json"]);
    assert_ok(&st);
    let status: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(active_laws(&status), vec![(0, "pid-bemf"), (1, "pbvc1")]);
    assert_eq!(status["last_swap"]["to_law"], "pid-bemf");
    // The header and the closing line name the laws in charge, not the first ones.
    assert_eq!(status["laws"], "pid-bemf+pbvc1");
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("healthy: pbvc1 tracking")
            && said.contains(", ending on pid-bemf+pbvc1 after 1 swap(s): "),
        "{said}"
    );
    let c = json(&dir.join("counters.json"));
    let swaps = c["roles"]["swaps"].as_array().unwrap();
    assert_eq!(swaps.len(), 1);
    assert_eq!(
        (&swaps[0]["from_law"], &swaps[0]["to_law"]),
        (&"pbvc1".into(), &"pid-bemf".into())
    );
    // (Instances 3 and 4 are the warm spares, 5 the refused one.) The external
    // controller ran the stack's loop: it took over, allocated nothing in its loop, and
    // its commands (tagged under its key) were accepted.
    let ctl = json(&dir.join("controller.6.json"));
    assert_eq!(ctl["took_over"], true);
    assert_eq!(ctl["loop_allocations"], 0);
    assert!(ctl["answered"].as_u64().unwrap() > 1000, "{ctl}");
    assert_eq!(c["gate"]["rejected_forged"][0], 0);
    let events = std::fs::read_to_string(dir.join("events.log")).unwrap();
    assert!(
        events.contains("controller-0.r6 (pid-bemf) as a shadow at state")
            && events.contains("(a new process: no warm spare runs its executable)"),
        "{events}"
    );
    assert_no_leftovers(&id);
}

#[test]
fn an_executable_a_joint_starts_with_keeps_warm_spares_and_a_swap_to_it_takes_one() {
    // Joint 1 runs the out-of-tree Rust law from the start; the run keeps a warm spare
    // of it beside the stack's own (issue 38). Realtime: `supervisor swap` needs a
    // running loop; 6 s holds two swaps and their windows with room.
    let exe = custom_law_bin();
    let exe_s = exe.to_str().unwrap();
    let exec = format!("joints[1].exec={exe_s:?}");
    let run = StackRun::new("ext-spare");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&[
            "--duration",
            "6",
            "--set",
            "joints[1].law=\"pid-bemf\"",
            "--set",
            &exec,
        ])
        .spawn();
    wait_running(&id);
    let swap = |extra: &[&str]| {
        let mut a = vec!["swap", "--run-id", id.as_str(), "--joint", "0"];
        a.extend_from_slice(extra);
        supervisor(&a)
    };
    // Joint 0 to the executable: its warm spare, not a new process; and back to a
    // built-in law: the stack's own spare.
    for (args, law) in [
        (vec!["--exec", exe_s], "pid-bemf"),
        (vec!["--law", "pbvc1"], "pbvc1"),
    ] {
        let ok = swap(&args);
        assert_ok(&ok);
        let said = String::from_utf8_lossy(&ok.stdout);
        assert!(
            said.contains(&format!("({law}) in charge from state"))
                && said.contains("(a warm spare"),
            "{said}"
        );
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let events = std::fs::read_to_string(dir.join("events.log")).unwrap();
    let warm = events
        .lines()
        .filter(|l| l.contains("as a shadow at state") && l.contains("(a warm spare)"))
        .count();
    assert_eq!(warm, 2, "{events}");
    assert!(
        !events.contains("no warm spare runs its executable"),
        "{events}"
    );
    // The executable's spare ran the loop once in charge: it took over and its
    // commands were accepted. (Its loop's allocations are not asserted: the next spare
    // of the executable starts while it is in charge, and iceoryx2 connects that
    // process's ports inside this one's receive, which allocates — issue 38's "joining
    // off the loop", still open; a swap that starts no process, as in
    // `an_out_of_tree_rust_controller_is_swapped_in_and_named_everywhere`, shows 0.)
    let c = json(&dir.join("counters.json"));
    let swaps = c["roles"]["swaps"].as_array().unwrap();
    assert_eq!(swaps[0]["to_law"], "pid-bemf");
    assert_eq!(swaps[0]["from_spare"], true);
    let took = swaps[0]["to_instance"].as_u64().unwrap();
    let ctl = json(&dir.join(format!("controller.{took}.json")));
    assert_eq!(ctl["took_over"], true);
    // (The swaps follow each other at once: some 60 states in charge.)
    assert!(ctl["answered"].as_u64().unwrap() > 10, "{ctl}");
    assert_eq!(c["gate"]["rejected_forged"][0], 0);
    assert_no_leftovers(&id);
}

/// `supervisor swap --joint JOINT --exec EXE` (the example) on run `id`: asserts that a
/// warm spare of it took charge.
fn swap_to_a_warm_spare(id: &str, joint: &str, exe: &str) {
    let ok = supervisor(&["swap", "--run-id", id, "--joint", joint, "--exec", exe]);
    assert_ok(&ok);
    let said = String::from_utf8_lossy(&ok.stdout);
    assert!(
        said.contains("(pid-bemf) in charge from state") && said.contains("(a warm spare"),
        "{said}"
    );
}

/// The run's counters: one swap, from a warm spare.
fn assert_one_swap_from_a_spare(run: &StackRun) {
    let c = run.counters();
    let swaps = c.get("roles.swaps").as_array().unwrap();
    assert_eq!(swaps.len(), 1);
    assert_eq!(swaps[0]["from_spare"], true);
}

#[test]
fn spares_of_an_executable_prepared_into_a_running_stack_carry_its_next_swap() {
    // `swap --exec EXE --prepare N` (issue 38): warm spares of an executable the run
    // did not start with, started off the loop, and a later swap to it takes one. In
    // lockstep, planned longer than the test and ended by it (see `interrupt`).
    let exe = custom_law_bin();
    let exe_s = exe.to_str().unwrap();
    let run = StackRun::new("ext-prepare").lockstep().duration(600.0);
    let child = run.spawn();
    wait_running_lockstep(&run);
    let client = |extra: &[&str]| {
        let mut a = vec!["swap", "--run-id", run.id.as_str()];
        a.extend_from_slice(extra);
        supervisor(&a)
    };
    let ok = client(&["--exec", exe_s, "--prepare", "2"]);
    assert_ok(&ok);
    let said = String::from_utf8_lossy(&ok.stdout);
    assert!(
        said.starts_with(&format!("2 warm spares of {exe_s} (law pid-bemf) ready")),
        "{said}"
    );
    let st = supervisor(&["status", "--run-id", &run.id, "--json"]);
    assert_ok(&st);
    let status: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let of_exe: Vec<_> = status["spares"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["exe"] == exe_s)
        .collect();
    assert_eq!(of_exe.len(), 2, "{status}");
    assert!(of_exe.iter().all(|s| s["ready"] == true), "{status}");
    // Refused, each with its reason, and nothing changed: more spares than a run keeps,
    // an executable whose SDK has no spare mode, a law the executable does not run.
    let no_spares = run.dir.join("no-spares.sh");
    script(
        &no_spares,
        &format!(
            "if [ \"$1\" = --describe ]; then {exe_s} --describe | sed 's/\"spares\": *true/\"spares\":false/'; exit 0; fi\nexit 2\n"
        ),
    );
    for (args, says) in [
        (
            vec!["--exec", exe_s, "--prepare", "9"],
            "exceed the 8 warm spares a run keeps",
        ),
        (
            vec!["--exec", no_spares.to_str().unwrap(), "--prepare"],
            "does not say `\"spares\": true`",
        ),
        (
            vec!["--exec", exe_s, "--law", "pbvc2", "--prepare"],
            "runs law pid-bemf, not pbvc2",
        ),
    ] {
        let o = client(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(says) && err.contains("nothing was changed"),
            "{args:?}: {err}"
        );
    }
    swap_to_a_warm_spare(&run.id, "0", exe_s);
    let _ = interrupt(&run, child);
    assert_one_swap_from_a_spare(&run);
    let events = std::fs::read_to_string(run.path("events.log")).unwrap();
    assert!(
        events.contains(&format!(
            "keeping 2 warm spares of {exe_s} (law pid-bemf): asked by `supervisor swap --prepare`"
        )),
        "{events}"
    );
    assert!(!events.contains("no warm spare"), "{events}");
    run.assert_clean(&[]);
}

#[test]
fn spares_of_an_executable_no_joint_starts_with_are_kept_from_the_launch() {
    // `failover.spares_exec` (issue 38): the first swap to such an executable takes a
    // warm spare too. Lockstep, ended by the test (see `interrupt`).
    let exe = custom_law_bin();
    let exe_s = exe.to_str().unwrap();
    let list = format!("failover.spares_exec=[{exe_s:?}]");
    let run = StackRun::new("ext-spares-exec")
        .lockstep()
        .duration(600.0)
        .args(&["--set", &list]);
    let child = run.spawn();
    wait_running_lockstep(&run);
    swap_to_a_warm_spare(&run.id, "1", exe_s);
    let _ = interrupt(&run, child);
    assert_one_swap_from_a_spare(&run);
    run.assert_clean(&[]);
    // One that is no SDK controller is refused before anything starts, named.
    let bad = StackRun::new("ext-spares-bad")
        .lockstep()
        .duration(0.05)
        .args(&["--set", "failover.spares_exec=[\"/bin/true\"]"]);
    let o = bad.output();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("failover.spares_exec[0]; nothing was started: /bin/true --describe"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_joint_given_only_an_executable_runs_the_law_it_describes() {
    // `joints[1].exec` alone (issue 41): the joint's law is taken from `--describe`,
    // said, written into the run's configuration, and the run completes on it.
    let exe = custom_law_bin();
    let exec = format!("joints[1].exec={:?}", exe.to_str().unwrap());
    let run = StackRun::new("ext-alone")
        .lockstep()
        .duration(0.5)
        .args(&["--set", &exec]);
    let out = run.output();
    assert_ok(&out);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("joints[1].law = \"pid-bemf\", the law joints[1].exec runs (its --describe), in place of pbvc1")
            && said.contains("healthy: pbvc1+pid-bemf tracking"),
        "{said}"
    );
    let cfg = json(&run.path("config.json"));
    assert_eq!(cfg["joints"][1]["law"], "pid-bemf", "{cfg}");
    assert_eq!(cfg["joints"][0]["law"], "pbvc1", "{cfg}");
    // Its commands drove joint 1: every period answered by its controller.
    let c = run.counters();
    assert!(c.per_joint("gate.accepted")[1] >= 500, "{}", c.get("gate"));
}

#[test]
fn a_joint_starts_on_an_external_law_named_in_the_stack_file_and_bad_ones_are_refused() {
    let exe = custom_law_bin();
    let exec = format!("joints[1].exec={:?}", exe.to_str().unwrap());
    let run = StackRun::new("ext-start").lockstep().args(&[
        "--standby",
        "--set",
        "joints[1].law=\"pid-bemf\"",
        "--set",
        &exec,
        "--set",
        "joints[1].exec_gains=\"kp=300\"",
    ]);
    let out = run.output();
    assert_ok(&out);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("healthy: pbvc1+pid-bemf tracking"), "{said}");
    // Joint 1's first controller and its standby both ran the external executable, with
    // its gains: instance 2 in charge all along, instance 4 its standby.
    let active = run.controller(2);
    assert_eq!(active.u64("answered"), 15_000);
    assert_eq!(active.u64("loop_allocations"), 0);
    let standby = run.controller(4);
    assert!(
        standby.u64("answered") > 14_000,
        "{}",
        standby.get("answered")
    );
    let log = std::fs::read_to_string(run.path("controller-1.log")).unwrap();
    assert!(
        log.contains("controller pid-bemf (joint 1, instance 2)"),
        "{log}"
    );
    let dir = scratch("ext-bad");
    let d = dir.to_str().unwrap();
    for (sets, says) in [
        (
            vec!["joints[1].law=\"pid-bemf\""],
            "pid-bemf is not a law of this stack (pbvc1, pbvc2, torque): name the executable of its controller in joints[1].exec",
        ),
        (
            vec!["joints[1].law=\"pd\"", exec.as_str()],
            "runs law pid-bemf, not joints[1].law = pd; nothing was started",
        ),
        (
            vec![
                "joints[1].law=\"pid-bemf\"",
                exec.as_str(),
                "joints[1].exec_gains=\"kp=-3\"",
            ],
            "joints[1].exec_gains: gain kp = -3 of law pid-bemf is outside its range",
        ),
        (
            vec!["joints[1].exec_gains=\"kp=1\""],
            "exec_gains are passed to joints[1].exec, which is not set",
        ),
    ] {
        let mut a = vec!["run", "--mode", "lockstep", "--out", d];
        for s in &sets {
            a.extend(["--set", s]);
        }
        refused(&a, says, None);
    }
    // Nothing in-process runs an external law.
    let sim = supervisor(&[
        "simulate",
        "--out",
        d,
        "--set",
        "joints[1].law=\"pid-bemf\"",
        "--set",
        &exec,
    ]);
    assert_eq!(sim.status.code(), Some(2), "{}", stderr(&sim));
    assert!(
        stderr(&sim)
            .contains("joint 1 runs the external law pid-bemf: only its own executable runs it"),
        "{}",
        stderr(&sim)
    );
}
