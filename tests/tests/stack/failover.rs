//! Failover when a controller dies: hold and fallback without a standby, the standby
//! taking over in lockstep and realtime.

use super::*;

#[test]
fn a_dead_controller_without_standby_is_reported_then_held_then_zeroed() {
    let run = StackRun::new("childdeath");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&[
            "--duration",
            "3",
            "--rms-from",
            "0",
            "--hold-periods",
            "200",
        ])
        .spawn();
    let victim = pid_of(&dir, "controller-1");
    std::thread::sleep(Duration::from_millis(500));
    signal(victim, libc::SIGKILL);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_completed_with_faults(&out, &dir);
    assert!(
        stderr.contains("FAULT") && stderr.contains("controller-1") && stderr.contains("signal: 9"),
        "{stderr}"
    );
    let c = json(&dir.join("counters.json"));
    let r = &c["roles"];
    assert_eq!(numbers(&r["controller_deaths"]), vec![0.0, 1.0], "{r}");
    assert_eq!(
        numbers(&r["held_periods"]),
        vec![0.0, 200.0],
        "the hold lasts --hold-periods: {r}"
    );
    let fallback = numbers(&r["fallback_periods"])[1] as usize;
    assert!(
        fallback > 1000,
        "the rest of the run gets the fallback: {r}"
    );
    // Nothing lost, and the fallback really is 0 V on joint 1 (the plant never keeps
    // driving a motor whose controller is gone).
    assert_eq!(c["periods_recorded"], 3000);
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let v1 = column(&trace, "v_applied1_v");
    // Once at 0 V the motor stays at 0 V to the end; the fallback starts at most a
    // couple of periods, plus the periods the plant missed (it holds its input then),
    // later than the supervisor counted it.
    let tail = v1.len() - v1.iter().rposition(|&v| v != 0.0).map_or(0, |i| i + 1);
    let misses = c["deadline_misses"].as_u64().unwrap() as usize;
    assert!(
        tail + misses + 2 >= fallback,
        "only the last {tail} rows are at 0 V; {fallback} fallback periods, {misses} misses"
    );
    assert_no_leftovers(&id);
}

#[test]
fn kill_9_with_a_standby_in_lockstep_changes_nothing() {
    let run = StackRun::new("sb-ls").lockstep().args(&["--standby"]);
    let reference = simulate_trace(&run.dir.join("sim"), &[]);
    let stack = run.dir.join("stack");
    let run = run.out(stack);
    let (stack, id) = (run.dir.clone(), run.id.clone());
    let child = run.spawn();
    kill_controller_when_running(&stack, &id, "controller-0", Duration::from_millis(200));
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_completed_with_faults(&out, &stack);
    let c = json(&stack.join("counters.json"));
    assert_eq!(numbers(&c["roles"]["failovers"]), vec![1.0, 0.0], "{c}");
    assert!(
        stderr.contains("standby") && stderr.contains("signal: 9"),
        "{stderr}"
    );
    let trace = std::fs::read(stack.join("trace.csv")).unwrap();
    assert!(
        trace == reference,
        "the standby's take-over changed the applied voltages"
    );
    assert_no_leftovers(&id);
}

#[test]
fn kill_9_with_a_standby_in_realtime_is_reported_and_loses_no_row() {
    let run = StackRun::new("sb-rt");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&["--duration", "3", "--rms-from", "0", "--standby"])
        .spawn();
    kill_controller_when_running(&dir, &id, "controller-1", Duration::from_millis(800));
    let out = child.wait_with_output().unwrap();
    assert_completed_with_faults(&out, &dir);
    let c = json(&dir.join("counters.json"));
    assert_eq!(numbers(&c["roles"]["failovers"]), vec![0.0, 1.0], "{c}");
    assert_eq!(
        numbers(&c["roles"]["fallback_periods"]),
        vec![0.0, 0.0],
        "no fallback with a standby"
    );
    assert_eq!(c["periods_recorded"], 3000);
    assert_eq!(c["lost_states"], 0);
    // The failover itself is the standby taking over at once: no stall of the loop.
    assert_stack_misses_below(&c, MAX_STACK_MISS_FRACTION);
    let rows = std::fs::read_to_string(dir.join("trace.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 3001);
    assert_no_leftovers(&id);
}

/// Starts lockstep run `run`, kills child `name` with SIGKILL once the loop runs, and
/// waits for the run's end: its output and the victim's pid.
fn kill_mid_lockstep_run(run: &StackRun, name: &str) -> (Output, u32) {
    let child = run.spawn();
    let victim = run.pid_of(name);
    wait_running_lockstep(run);
    signal(victim, libc::SIGKILL);
    (child.wait_with_output().unwrap(), victim)
}

#[test]
fn without_a_standby_the_damping_fallback_applies_minus_b_times_the_velocity() {
    // Lockstep, so every period's command and state are in the recording: after the
    // hold, each fallback period of joint 1 sends exactly −b q̇₁ of its state.
    // The paper's 15 s (≈ 2 s of wall time in lockstep): the kill lands mid-run.
    let run = StackRun::new("fbdamp").lockstep().args(&[
        "--rms-from",
        "0",
        "--hold-periods",
        "50",
        "--fallback",
        "damping",
        "--damping",
        "2.5",
        "--record",
    ]);
    let rec = run.path("run.mcap");
    let run = run.args(&[rec.to_str().unwrap()]);
    let (out, victim) = kill_mid_lockstep_run(&run, "controller-1");
    assert_completed_with_faults(&out, &run.dir);
    let c = run.counters();
    assert_eq!(c.per_joint("roles.held_periods"), vec![0, 50], "{c}");
    let fallback = c.per_joint("roles.fallback_periods")[1];
    assert!(fallback >= 100, "{c}");
    let m = read_mcap(&rec);
    let states = &m.topics["/state"];
    let commands = &m.topics["/command"];
    let mut checked = 0u64;
    for (_, cmd) in commands {
        if cmd["fate"][1] != "fallback" {
            continue;
        }
        let k = cmd["seq"].as_u64().unwrap() as usize;
        let (_, state) = &states[k];
        assert_eq!(state["seq"].as_u64(), Some(k as u64));
        let want = -2.5 * f(&state["qd_rad_s"][1]);
        assert_eq!(f(&cmd["sent"][1]).to_bits(), want.to_bits(), "period {k}");
        checked += 1;
    }
    assert_eq!(
        checked, fallback,
        "every fallback period is in the recording"
    );
    // The arm is moving, so the fallback is not 0 V in disguise.
    let moving = commands
        .iter()
        .filter(|(_, c)| c["fate"][1] == "fallback" && f(&c["sent"][1]).abs() > 1e-3)
        .count();
    assert!(moving > 10, "{moving} fallback periods with a voltage");
    run.assert_clean(&[victim]);
}

#[test]
fn with_restart_a_killed_controller_is_replaced_and_tracks_again() {
    let run = StackRun::new("restart")
        .lockstep()
        .args(&["--restart", "--rms-from", "0"]);
    let (out, victim) = kill_mid_lockstep_run(&run, "controller-1");
    // A death is a fault even when the restart mends it.
    assert_completed_with_faults(&out, &run.dir);
    let c = run.counters();
    assert_eq!(c.per_joint("roles.controller_deaths"), vec![0, 1], "{c}");
    let swaps = c.get("roles.swaps").as_array().unwrap().clone();
    assert_eq!(swaps.len(), 1, "{c}");
    assert_eq!(swaps[0]["joint"], 1);
    assert!(
        swaps[0]["reason"].as_str().unwrap().contains("restart"),
        "{c}"
    );
    let from = swaps[0]["active_from_seq"].as_u64().unwrap() as usize;
    assert!(from < 14_000, "the replacement took the joint at {from}");
    // The new process drives joint 1 to the end, and tracks: its error
    // over the last second within 1.5 × joint 0's, whose controller never died.
    let rms = |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    let (e0, e1) = (run.column("e0_rad"), run.column("e1_rad"));
    let n = e1.len();
    let (r0, r1) = (rms(&e0[n - 1000..]), rms(&e1[n - 1000..]));
    assert!(r1 <= 1.5 * r0.max(1e-4), "joint 1 RMS {r1} vs joint 0 {r0}");
    let v1 = run.column("v_applied1_v");
    assert!(
        v1[n - 1000..].iter().any(|&v| v != 0.0),
        "joint 1 driven again"
    );
    // Until it took over, the joint's last voltage was held (the suite's 1000-period
    // hold): it never reached the fallback.
    let held = c.per_joint("roles.held_periods")[1];
    assert!(held > 0 && held < 1000, "{c}");
    assert_eq!(c.per_joint("roles.fallback_periods"), vec![0, 0], "{c}");
    run.assert_clean(&[victim]);
}
