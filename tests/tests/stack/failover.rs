//! Failover when a controller dies: hold and fallback without a standby, the standby
//! taking over in lockstep and realtime.

use super::*;

#[test]
fn a_dead_controller_without_standby_is_reported_then_held_then_zeroed() {
    let dir = scratch("childdeath");
    let id = run_id("childdeath");
    let child = spawn_run(
        &dir,
        &id,
        &[
            "--duration",
            "3",
            "--rms-from",
            "0",
            "--hold-periods",
            "200",
        ],
    );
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
    let dir = scratch("sb-ls");
    let reference = simulate_trace(&dir.join("sim"), &[]);
    let id = run_id("sbls");
    let stack = dir.join("stack");
    let child = spawn_run(&stack, &id, &["--mode", "lockstep", "--standby"]);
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
    let dir = scratch("sb-rt");
    let id = run_id("sbrt");
    let child = spawn_run(
        &dir,
        &id,
        &["--duration", "3", "--rms-from", "0", "--standby"],
    );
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
    let rows = std::fs::read_to_string(dir.join("trace.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 3001);
    assert_no_leftovers(&id);
}
