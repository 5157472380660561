//! A run's life: Ctrl-C, a crashed predecessor, the control service (`swap`, `status`,
//! `list`). The supervisor's death is in `records`.

use super::*;

#[test]
fn ctrl_c_stops_every_child_and_leaves_no_shared_memory() {
    stopped_by(libc::SIGINT, "sigint");
}

#[test]
fn sigterm_stops_every_child_and_leaves_no_shared_memory() {
    // What systemd and `kill` send.
    stopped_by(libc::SIGTERM, "sigterm");
}

#[test]
fn a_hang_up_or_quit_ends_the_run_with_its_records() {
    // Issue 36 #2: `kill -HUP` (or the terminal closing) ended a run with "Hangup": no
    // closing line, no counters.json. SIGQUIT (Ctrl-\) likewise, with a core.
    stopped_by(libc::SIGHUP, "sighup");
    stopped_by(libc::SIGQUIT, "sigquit");
}

/// A realtime run stopped by `sig`: exit 130, every child gone, nothing left in shared
/// memory, the ending says so, and the trace holds every period recorded before.
fn stopped_by(sig: i32, tag: &str) {
    let run = StackRun::new(tag).duration(30.0);
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run.spawn();
    let kids = child_pids(&dir);
    wait_running(&id);
    std::thread::sleep(Duration::from_millis(300));
    signal(child.id(), sig);
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for pid in kids {
        assert!(!alive(pid), "child {pid} outlived the supervisor");
    }
    assert_no_leftovers(&id);
    let c = json(&dir.join("counters.json"));
    assert_eq!(
        c["ending"].as_str().unwrap(),
        format!(
            "interrupted by {} (signal {sig})",
            edrm_os::signals::name(sig)
        ),
        "{c}"
    );
    assert_eq!(c["verdict"]["ending"], "interrupted", "{c}");
    // The logs were flushed: the trace holds every period recorded before the stop.
    let rows = std::fs::read_to_string(dir.join("trace.csv"))
        .unwrap()
        .lines()
        .count() as u64
        - 1;
    assert_eq!(rows, c["periods_recorded"].as_u64().unwrap());
    assert!(rows > 0);
}

#[test]
fn a_crashed_predecessor_is_cleaned_up_by_the_next_run() {
    let first = StackRun::new("crash").duration(30.0);
    let id = first.id.clone();
    let child = first.spawn();
    let kids = first.child_pids();
    wait_running(&id);
    // Crash the whole stack at once: freeze the children (so they cannot clean up when
    // their parent dies), kill the supervisor, then kill the children.
    for &pid in &kids {
        signal(pid, libc::SIGSTOP);
    }
    signal(child.id(), libc::SIGKILL);
    let _ = child.wait_with_output();
    for &pid in &kids {
        signal(pid, libc::SIGKILL);
    }
    assert!(wait_for(Duration::from_secs(10), || kids
        .iter()
        .all(|&p| !alive(p))));
    // The crash left four dead nodes and the run's services, one of them with its only
    // publisher slot taken by the dead supervisor. (Not asserted: a node that any other
    // test creates meanwhile cleans up every dead node on the machine, ours included.)
    // The same run id starts again: the dead node and its services are removed.
    let second = StackRun::new("crash")
        .run_id(&id)
        .out(first.dir.join("second"))
        .lockstep()
        .duration(1.0);
    assert_ok(&second.output());
    assert_no_leftovers(&id);
}

#[test]
fn live_swap_status_and_list_talk_to_the_running_supervisor() {
    let run = StackRun::new("live").duration(6.0);
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run.spawn();
    // Running, not starting: `list` answers "starting" until the loop runs (its status
    // socket answers within microseconds of the launch).
    wait_running(&id);
    let list = supervisor(&["list"]);
    assert_ok(&list);
    let listed = String::from_utf8_lossy(&list.stdout).into_owned();
    let row = listed
        .lines()
        .find(|l| l.split_whitespace().next() == Some(id.as_str()))
        .unwrap_or_else(|| panic!("list lacks {id}: {listed}"));
    let cols: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(&cols[1..5], &["realtime", "1000", "2", "pbvc1"], "{listed}");
    let ok = supervisor(&["swap", "--run-id", &id, "--joint", "0", "--law", "pbvc2"]);
    assert_ok(&ok);
    let said = String::from_utf8_lossy(&ok.stdout);
    assert!(
        said.contains("joint 0: instance 3 (pbvc2) in charge from state"),
        "{said}"
    );
    // Gains that violate the stability test: the supervisor refuses them before any
    // process starts (the rules of a run's start), says why, and the old controller
    // keeps the joint.
    let bad = supervisor(&[
        "swap",
        "--run-id",
        &id,
        "--joint",
        "1",
        "--law",
        "pbvc2",
        "--gains",
        "k1=1,k2=1,k3=2",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("refused: --gains") && err.contains("unstable"),
        "{err}"
    );
    // For people: a table, one line per controller process.
    let st = supervisor(&["status", "--run-id", &id]);
    assert_ok(&st);
    let table = String::from_utf8_lossy(&st.stdout).into_owned();
    // The header names the laws in charge now: joint 0 was swapped to pbvc2 above.
    assert!(
        table.starts_with(&format!(
            "run {id}: realtime pbvc2+pbvc1 at 1000 Hz, 2 joints"
        )),
        "{table}"
    );
    let line = |name: &str| {
        table
            .lines()
            .find(|l| l.split_whitespace().nth(1) == Some(name))
            .unwrap_or_else(|| panic!("no {name} in {table}"))
            .split_whitespace()
            .collect::<Vec<_>>()
    };
    assert_eq!(
        &line("controller-0.r3")[..4],
        &["0", "controller-0.r3", "pbvc2", "active"]
    );
    assert_eq!(
        &line("controller-1")[..4],
        &["1", "controller-1", "pbvc1", "active"]
    );
    assert!(table.contains("last: joint 0 to pbvc2 at state"), "{table}");
    // For scripts: the JSON.
    let st = supervisor(&["status", "--run-id", &id, "--json"]);
    assert_ok(&st);
    let status: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(status["joints"], 2);
    assert_eq!(active_laws(&status), vec![(0, "pbvc2"), (1, "pbvc1")]);
    // That status came over the run's status socket (no iceoryx2 node in the client);
    // the control service answers the same.
    let socket = ipc_types::status_socket::path(&id).expect("a socket path");
    assert!(socket.exists(), "{} while the run goes", socket.display());
    let via = supervisor(&["status", "--via-service", "--run-id", &id, "--json"]);
    assert_ok(&via);
    let via: serde_json::Value = serde_json::from_slice(&via.stdout).unwrap();
    assert_eq!(
        (&via["run_id"], &via["joints"]),
        (&status["run_id"], &status["joints"])
    );
    assert_eq!(active_laws(&via), active_laws(&status));
    // The swaps above went over the run's control socket; a request that is not one is
    // refused there, naming why, and the run goes on.
    let control = ipc_types::status_socket::control_path(&id).expect("a control socket path");
    assert!(control.exists(), "{} while the run goes", control.display());
    {
        use std::io::{Read as _, Write as _};
        let mut s = std::os::unix::net::UnixStream::connect(&control).unwrap();
        s.write_all(b"swap everything").unwrap();
        s.shutdown(std::net::Shutdown::Write).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut answer = String::new();
        s.read_to_string(&mut answer).unwrap();
        assert!(
            answer.starts_with("no\nrefused: not a control request"),
            "{answer}"
        );
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c = json(&dir.join("counters.json"));
    assert_eq!(c["roles"]["swaps"].as_array().unwrap().len(), 1);
    assert_no_leftovers(&id);
    let none = supervisor(&["status", "--run-id", &id]);
    assert!(String::from_utf8_lossy(&none.stderr).contains("supervisor list"));
}

/// A stack still starting (joint 1's controller is a script that never connects) says
/// so to `status`, `list` and `swap` instead of leaving them to their timeouts, and the
/// swap changes nothing; a SIGTERM then stops the start, and every child with it.
#[test]
fn a_stack_still_starting_says_so_and_a_swap_then_changes_nothing() {
    let dir = scratch("never-connects");
    let exe = dir.join("never-connects");
    // The shell stays, its arguments on its command line (`--config DIR/config.json`).
    script(&exe, "sleep 60\n");
    let exec = format!("joints[1].exec={:?}", exe.to_str().unwrap());
    let run = StackRun::new("starting").args(&["--set", &exec]);
    let child = run.spawn();
    let starting = format!("run {} is starting (", run.id);
    // Its control service is up from the launch's first moments.
    let mut said = String::new();
    let up = wait_for(Duration::from_secs(20), || {
        let out = supervisor(&["status", "--run-id", &run.id]);
        said = stderr(&out);
        said.contains(&starting)
    });
    assert!(up, "status never said the stack is starting: {said}");
    let out = supervisor(&["status", "--run-id", &run.id, "--json"]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(stderr(&out).contains("ask again in a moment"), "{out:?}");
    let out = supervisor(&[
        "swap", "--run-id", &run.id, "--joint", "0", "--law", "pbvc2",
    ]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let said = stderr(&out);
    assert!(
        said.contains(&starting)
            && said.contains("refused")
            && said.contains("nothing was changed"),
        "{said}"
    );
    let out = supervisor(&["list"]);
    assert_ok(&out);
    let listed = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        listed
            .lines()
            .any(|l| l.starts_with(&run.id) && l.contains(&format!("({starting}"))),
        "{listed}"
    );
    // The children so far (processes.json comes with the loop): each names the run's
    // directory on its command line. The control desk answers from before the first
    // child starts, so they may still be coming.
    let mut kids = Vec::new();
    let started = wait_for(Duration::from_secs(20), || {
        kids = pids_naming(run.dir.to_str().unwrap());
        kids.len() >= 3
    });
    assert!(started, "plant and controllers: {kids:?}");
    signal(child.id(), libc::SIGTERM);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{out:?}");
    assert!(
        stderr(&out).contains("interrupted during start-up"),
        "{out:?}"
    );
    for pid in kids {
        assert!(!alive(pid), "child {pid} outlived the supervisor");
    }
    assert!(
        !run.path("processes.json").exists(),
        "the loop's records began"
    );
    assert_no_leftovers(&run.id);
}
