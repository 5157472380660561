//! The multi-process stack, driven through the real binaries: numbers, protocol,
//! validation, limits, process structure, shutdown and clean-up.

use ipc_types::services;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;
use tests::*;

/// `supervisor run` arguments for a test. Tests run in parallel, so their stacks are
/// placed by the OS (`--placement os`): with the default one-core placement every
/// concurrent stack would share the machine's last core and starve each other's
/// controllers past the liveness limit — a test-harness artefact, not what one stack
/// on a machine does. The default placement is measured by `supervisor bench`.
///
/// Unless a test sets it, the plant's watchdog gets a limit of 1 000 periods: under
/// the parallel load of the suite this VM stalls a CPU for tens of ms now and then,
/// which at the default 20 would trip the watchdog and turn the verdict into
/// "completed with faults" in tests about something else. The watchdog's own tests set
/// their limit.
fn run_args<'a>(out: &'a str, id: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["run", "--out", out, "--run-id", id, "--placement", "os"];
    if !extra.contains(&"--miss-limit") {
        v.extend_from_slice(&["--miss-limit", "1000"]);
    }
    v.extend_from_slice(extra);
    v
}

/// Waits until the run's services exist (the stack is up).
fn wait_running(id: &str) {
    assert!(
        wait_for(Duration::from_secs(20), || leftovers(id).services.len()
            >= 6),
        "the stack {id} did not come up"
    );
}

fn leftovers(id: &str) -> services::Leftovers {
    services::leftovers(id).expect("listing iceoryx2 resources")
}

#[test]
fn lockstep_trace_is_byte_identical_to_simulate_for_each_law() {
    for (law, dist) in [
        ("pbvc1", "none"),
        ("pbvc2", "none"),
        ("torque", "chirp"),
        ("pbvc2", "chirp"),
    ] {
        let dir = scratch(&format!("ls-{law}-{dist}"));
        let (sim, stack) = (dir.join("sim"), dir.join("stack"));
        let common = [
            "--law",
            law,
            "--disturbance",
            dist,
            "--duration",
            "3",
            "--rms-from",
            "1",
        ];
        let mut a = vec!["simulate", "--out", sim.to_str().unwrap()];
        a.extend_from_slice(&common);
        assert_ok(&supervisor(&a));
        let id = run_id(law);
        let stack_s = stack.to_str().unwrap();
        let mut b = run_args(stack_s, &id, &["--mode", "lockstep"]);
        b.extend_from_slice(&common);
        assert_ok(&supervisor(&b));
        let x = std::fs::read(sim.join("trace.csv")).unwrap();
        let y = std::fs::read(stack.join("trace.csv")).unwrap();
        assert_eq!(
            x.iter().filter(|&&c| c == b'\n').count(),
            3001,
            "{law}: header + 3000 periods"
        );
        assert!(
            x == y,
            "{law}/{dist}: the stack's lockstep trace differs from simulate's"
        );
        assert_eq!(
            json(&sim.join("metrics.json")),
            json(&stack.join("metrics.json"))
        );
        assert!(leftovers(&id).is_empty(), "{law}: {:?}", leftovers(&id));
    }
}

#[test]
fn stack_runs_as_separate_processes_and_only_the_supervisor_drives_the_plant() {
    let dir = scratch("procs");
    let id = run_id("procs");
    let out = dir.to_str().unwrap();
    let child = Command::new(bin("supervisor"))
        .args(run_args(out, &id, &["--duration", "4", "--rms-from", "1"]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let procs = dir.join("processes.json");
    assert!(
        wait_for(Duration::from_secs(20), || procs.is_file()),
        "no processes.json"
    );
    // Wait until the loop runs (the services exist and the plant publishes).
    wait_running(&id);
    let p = json(&procs);
    let sup = p["supervisor"]["pid"].as_u64().unwrap() as u32;
    assert_eq!(sup, child.id());
    let kids = p["children"].as_array().unwrap();
    let mut pids = vec![sup];
    let mut roles = Vec::new();
    for k in kids {
        let pid = k["pid"].as_u64().unwrap() as u32;
        let name = k["name"].as_str().unwrap().to_string();
        assert!(alive(pid), "{name} (pid {pid}) is not running");
        let exe = std::fs::read_link(format!("/proc/{pid}/exe")).unwrap();
        let exe_name = exe.file_name().unwrap().to_str().unwrap().to_string();
        let cmdline = std::fs::read_to_string(format!("/proc/{pid}/cmdline"))
            .unwrap()
            .replace('\0', " ");
        if name == "plant" {
            assert_eq!(exe_name, "plant");
        } else {
            assert_eq!(exe_name, "controller");
            let j = name.trim_start_matches("controller-");
            assert!(
                cmdline.contains(&format!("--joint {j}")),
                "{name}: {cmdline}"
            );
        }
        pids.push(pid);
        roles.push(name);
    }
    roles.sort();
    assert_eq!(roles, ["controller-0", "controller-1", "plant"]);
    let mut unique = pids.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), 4, "four distinct processes: {pids:?}");

    // A second publisher on the plant's command service is refused.
    {
        let node = services::node(&id, "intruder").unwrap();
        let svc = services::plant_command(&node, &id).unwrap();
        let second = svc.publisher_builder().create();
        assert!(
            second.is_err(),
            "a second plant-command publisher was admitted"
        );
    }
    let out = child.wait_with_output().unwrap();
    assert_ok(&out);
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
}

#[test]
fn realtime_run_counts_and_reports_deadline_misses() {
    let dir = scratch("rt");
    let id = run_id("rt");
    let o = supervisor(&run_args(
        dir.to_str().unwrap(),
        &id,
        &["--duration", "2", "--rms-from", "1"],
    ));
    assert_ok(&o);
    let c = json(&dir.join("counters.json"));
    assert_eq!(c["periods_recorded"], 2000);
    assert_eq!(c["ending"], "completed");
    let misses = c["deadline_misses"].as_u64().unwrap();
    let frac = c["deadline_miss_fraction"].as_f64().unwrap();
    assert!((frac - misses as f64 / 2000.0).abs() < 1e-12);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!("deadline misses {misses} (")),
        "{stdout}"
    );
    // The plant's own count agrees with the supervisor's.
    let plant_log = std::fs::read_to_string(dir.join("plant.log")).unwrap();
    assert!(
        plant_log.contains(&format!("{misses} deadline misses")),
        "{plant_log}"
    );
    // Every period is in the trace: nothing lost, even with misses.
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 2001);
    assert_eq!(c["lost_states"], 0);
    assert!(leftovers(&id).is_empty());
}

#[test]
fn v_max_10_bounds_every_applied_voltage_and_clamp_counts_match_the_trace() {
    let dir = scratch("vmax");
    let id = run_id("vmax");
    let o = supervisor(&run_args(
        dir.to_str().unwrap(),
        &id,
        &[
            "--mode",
            "lockstep",
            "--v-max",
            "10",
            "--duration",
            "3",
            "--rms-from",
            "1",
        ],
    ));
    assert_ok(&o);
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (cmd, app) = (
        [col("v_cmd0_v"), col("v_cmd1_v")],
        [col("v_applied0_v"), col("v_applied1_v")],
    );
    let mut clamped = [0u64; 2];
    for line in lines {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        for j in 0..2 {
            assert!(f[app[j]].abs() <= 10.0, "{line}");
            if f[app[j]] != f[cmd[j]] {
                clamped[j] += 1;
            }
        }
    }
    assert!(clamped[0] > 0, "the start-up transient exceeds 10 V");
    let c = json(&dir.join("counters.json"));
    let m = json(&dir.join("metrics.json"));
    assert_eq!(
        numbers(&c["clamped_samples"]),
        clamped.map(|x| x as f64).to_vec()
    );
    assert_eq!(
        numbers(&m["clamped_samples"]),
        clamped.map(|x| x as f64).to_vec()
    );
}

#[test]
fn bad_commands_are_rejected_counted_and_never_reach_the_plant() {
    let clean = scratch("bad-clean");
    let common = ["--duration", "1", "--rms-from", "0.5"];
    let mut a = vec!["simulate", "--out", clean.to_str().unwrap()];
    a.extend_from_slice(&common);
    assert_ok(&supervisor(&a));
    let reference = std::fs::read(clean.join("trace.csv")).unwrap();
    for (kind, counter) in [
        ("nan", "rejected_non_finite"),
        ("inf", "rejected_non_finite"),
        ("wrong-joint", "rejected_wrong_joint"),
        ("stale", "rejected_stale"),
        ("impostor", "rejected_unknown_instance"),
    ] {
        let dir = scratch(&format!("bad-{kind}"));
        let id = run_id(kind);
        let mut b = run_args(
            dir.to_str().unwrap(),
            &id,
            &["--mode", "lockstep", "--inject", kind],
        );
        b.extend_from_slice(&common);
        assert_ok(&supervisor(&b));
        let c = json(&dir.join("counters.json"));
        let per_joint = numbers(&c["gate"][counter]);
        // Joint 0's controller sent one bad command per period. A stale command for the
        // very first state (sequence −1) is counted too, so every period counts once.
        assert_eq!(per_joint, vec![1000.0, 0.0], "{kind}: {c}");
        assert_eq!(c["rejected_commands"], 1000, "{kind}");
        assert_eq!(
            numbers(&c["gate"]["accepted"]),
            vec![1000.0, 1000.0],
            "{kind}"
        );
        let trace = std::fs::read(dir.join("trace.csv")).unwrap();
        assert!(
            trace == reference,
            "{kind}: a bad command changed the trace"
        );
        assert!(leftovers(&id).is_empty(), "{kind}");
    }
}

fn start_realtime(dir: &Path, id: &str, seconds: &str) -> std::process::Child {
    Command::new(bin("supervisor"))
        .args(run_args(
            dir.to_str().unwrap(),
            id,
            &["--duration", seconds, "--rms-from", "0"],
        ))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn child_pids(dir: &Path) -> Vec<u32> {
    children(dir).into_iter().map(|(_, pid)| pid).collect()
}

#[test]
fn ctrl_c_stops_every_child_and_leaves_no_shared_memory() {
    let dir = scratch("sigint");
    let id = run_id("sigint");
    let child = start_realtime(&dir, &id, "30");
    let kids = child_pids(&dir);
    wait_running(&id);
    std::thread::sleep(Duration::from_millis(300));
    signal(child.id(), libc::SIGINT);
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
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
    let c = json(&dir.join("counters.json"));
    assert!(
        c["ending"].as_str().unwrap().starts_with("interrupted"),
        "{c}"
    );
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
fn a_dead_controller_without_standby_is_reported_then_held_then_zeroed() {
    let dir = scratch("childdeath");
    let id = run_id("childdeath");
    let child = start_realtime(&dir, &id, "3");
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
        vec![0.0, 20.0],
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
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
}

#[test]
fn a_crashed_predecessor_is_cleaned_up_by_the_next_run() {
    let dir = scratch("crash");
    let id = run_id("crash");
    let child = start_realtime(&dir.join("first"), &id, "30");
    let kids = child_pids(&dir.join("first"));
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
    let second = dir.join("second");
    let o = supervisor(&run_args(
        second.to_str().unwrap(),
        &id,
        &["--mode", "lockstep", "--duration", "1", "--rms-from", "0"],
    ));
    assert_ok(&o);
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
}

fn log_number(log: &str, after: &str) -> u64 {
    // "… N <after>" → N
    let i = log
        .find(after)
        .unwrap_or_else(|| panic!("{after:?} not in {log}"));
    log[..i]
        .split_whitespace()
        .last()
        .unwrap()
        .trim_start_matches('(')
        .parse()
        .unwrap()
}

#[test]
fn steady_state_loops_allocate_nothing_of_their_own() {
    let dir = scratch("alloc");
    let id = run_id("alloc");
    let o = supervisor(&run_args(
        dir.to_str().unwrap(),
        &id,
        &["--mode", "lockstep", "--duration", "2", "--rms-from", "0"],
    ));
    assert_ok(&o);
    for (log, sent) in [
        ("plant.log", 2000),
        ("controller-0.log", 1999),
        ("controller-1.log", 1999),
    ] {
        let text = std::fs::read_to_string(dir.join(log)).unwrap();
        assert_eq!(
            log_number(&text, "allocations in the loop"),
            0,
            "{log}: {text}"
        );
        // iceoryx2 0.10 allocates one Rc per loaned sample; nothing else allocates.
        assert_eq!(
            log_number(&text, "more inside iceoryx2"),
            sent,
            "{log}: {text}"
        );
    }
    let c = json(&dir.join("counters.json"));
    assert_eq!(c["supervisor_loop_allocations"], 0, "{c}");
    assert!(c["supervisor_iceoryx2_loan_allocations"].as_u64().unwrap() <= 2000);
}

#[test]
fn every_wake_mode_gives_the_same_lockstep_trace() {
    let common = ["--mode", "lockstep", "--duration", "1", "--rms-from", "0"];
    let mut traces = Vec::new();
    for wake in ["blocking", "spin", "poll"] {
        let dir = scratch(&format!("wake-{wake}"));
        let id = run_id(wake);
        let mut a = run_args(dir.to_str().unwrap(), &id, &["--wake", wake]);
        a.extend_from_slice(&common);
        assert_ok(&supervisor(&a));
        traces.push(std::fs::read(dir.join("trace.csv")).unwrap());
        assert!(leftovers(&id).is_empty(), "{wake}");
    }
    assert!(
        traces[0] == traces[1] && traces[1] == traces[2],
        "the wake mode changed the numbers"
    );
}

#[test]
fn realtime_run_writes_every_hop_histogram() {
    let dir = scratch("hist");
    let id = run_id("hist");
    let o = supervisor(&run_args(
        dir.to_str().unwrap(),
        &id,
        &["--duration", "1", "--rms-from", "0"],
    ));
    assert_ok(&o);
    let rows = json(&dir.join("latency.json"));
    let names: Vec<&str> = rows
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["hop"].as_str().unwrap())
        .collect();
    for hop in [
        "plant_wake_late",
        "plant_period",
        "state_to_controller[0]",
        "state_to_controller[1]",
        "controller_compute[1]",
        "controller_to_supervisor[0]",
        "supervisor_to_plant",
        "loop",
    ] {
        assert!(names.contains(&hop), "{hop} missing from {names:?}");
    }
    let wake = rows
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["hop"] == "plant_wake_late")
        .unwrap();
    assert_eq!(
        wake["count"], 1001,
        "one wake-up per state, the final one included"
    );
    for r in rows.as_array().unwrap() {
        let (p50, p99, max) = (
            r["p50_us"].as_f64().unwrap(),
            r["p99_us"].as_f64().unwrap(),
            r["max_us"].as_f64().unwrap(),
        );
        assert!(p50 <= p99 && p99 <= max * 1.001, "{r}");
    }
    let hlog = std::fs::read_to_string(dir.join("latency.hlog")).unwrap();
    assert!(
        hlog.contains("Tag=loop,"),
        "interval log lacks the loop histogram"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("p99.9") && stdout.contains("loop"),
        "{stdout}"
    );
}

#[test]
fn bench_measures_floors_and_stack_and_writes_its_report() {
    let dir = scratch("bench");
    let o = supervisor(&[
        "bench",
        "--rates",
        "1000",
        "--joints",
        "2",
        "--wakes",
        "blocking",
        "--duration",
        "1",
        "--ipc-samples",
        "200",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&o);
    let r = json(&dir.join("bench.json"));
    let floors: Vec<&str> = r["floors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert!(floors.contains(&"ipc one-way (blocking)"), "{floors:?}");
    assert!(
        floors
            .iter()
            .any(|f| f.starts_with("timer wake-up lateness (")),
        "{floors:?}"
    );
    let ipc = &r["floors"][0]["summary"];
    assert_eq!(ipc["count"], 200, "one one-way sample per round trip");
    let cases = r["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 1);
    assert_eq!(cases[0]["periods"], 1000);
    assert!(r["throughput"]["stack_periods_per_s"].as_f64().unwrap() > 0.0);
    let svg = std::fs::read_to_string(dir.join("bench.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("ipc one-way (blocking)"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("Floors of this machine") && stdout.contains("Lockstep, 2 joints"),
        "{stdout}"
    );
}

fn simulate_trace(dir: &Path, extra: &[&str]) -> Vec<u8> {
    let mut a = vec!["simulate", "--out", dir.to_str().unwrap()];
    a.extend_from_slice(extra);
    assert_ok(&supervisor(&a));
    std::fs::read(dir.join("trace.csv")).unwrap()
}

fn column(trace: &str, name: &str) -> Vec<f64> {
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn same_law_swaps_leave_the_lockstep_trace_bit_identical() {
    let dir = scratch("swap-same");
    let common = ["--duration", "6", "--rms-from", "1"];
    let reference = simulate_trace(&dir.join("sim"), &common);
    let id = run_id("swapsame");
    let stack = dir.join("stack");
    let mut a = run_args(stack.to_str().unwrap(), &id, &["--mode", "lockstep"]);
    a.extend_from_slice(&common);
    a.extend_from_slice(&[
        "--swap",
        "2s:0:pbvc1",
        "--swap",
        "3s:1:pbvc1",
        "--swap",
        "4s:0:pbvc1",
    ]);
    assert_ok(&supervisor(&a));
    let c = json(&stack.join("counters.json"));
    assert_eq!(c["roles"]["swaps"].as_array().unwrap().len(), 3, "{c}");
    // Nothing bad was sent. A new controller that lagged as a shadow may still answer a
    // state from before its take-over once it is in charge: that late answer is turned
    // away as stale (at most one per swap) and changes nothing, as the trace shows.
    let g = &c["gate"];
    for k in [
        "rejected_non_finite",
        "rejected_wrong_joint",
        "rejected_unknown_instance",
        "rejected_duplicate",
    ] {
        assert_eq!(numbers(&g[k]), vec![0.0, 0.0], "{k}: {g}");
    }
    assert!(
        numbers(&g["rejected_stale"]).iter().sum::<f64>() <= 3.0,
        "{g}"
    );
    let trace = std::fs::read(stack.join("trace.csv")).unwrap();
    assert!(
        trace == reference,
        "a same-law swap changed the applied voltages"
    );
    assert!(leftovers(&id).is_empty());
}

#[test]
fn swap_between_laws_is_bumpless_and_keeps_tracking() {
    let dir = scratch("swap-cross");
    let plain = String::from_utf8(simulate_trace(&dir.join("sim"), &[])).unwrap();
    let pbvc2 = json(&{
        simulate_trace(&dir.join("sim2"), &["--law", "pbvc2"]);
        dir.join("sim2/metrics.json")
    });
    let id = run_id("swapcross");
    let stack = dir.join("stack");
    let a = run_args(
        stack.to_str().unwrap(),
        &id,
        &[
            "--mode",
            "lockstep",
            "--swap",
            "8s:0:pbvc2",
            "--swap",
            "10s:1:pbvc2",
        ],
    );
    assert_ok(&supervisor(&a));
    let c = json(&stack.join("counters.json"));
    let swaps = c["roles"]["swaps"].as_array().unwrap().clone();
    assert_eq!(swaps.len(), 2, "{c}");
    let trace = std::fs::read_to_string(stack.join("trace.csv")).unwrap();
    for s in &swaps {
        let j = s["joint"].as_u64().unwrap() as usize;
        let k = s["active_from_seq"].as_u64().unwrap() as usize;
        let v = column(&trace, &format!("v_applied{j}_v"));
        let jump = (v[k] - v[k - 1]).abs();
        // The largest period-to-period change of the same run without a swap, after the
        // start-up transient.
        let w = column(&plain, &format!("v_applied{j}_v"));
        let largest = w[1000..]
            .windows(2)
            .map(|p| (p[1] - p[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            jump <= largest,
            "joint {j}: jump {jump} V at the swap > {largest} V"
        );
        // After the swap, joint j tracks within 1.25 × law (33)'s own tracking RMS.
        let e = column(&trace, &format!("e{j}_rad"));
        let after = &e[k + 500..];
        let rms = (after.iter().map(|x| x * x).sum::<f64>() / after.len() as f64).sqrt();
        let law = numbers(&pbvc2["rms_error_rad"])[j];
        assert!(
            rms <= 1.25 * law,
            "joint {j}: RMS e {rms} after the swap vs {law}"
        );
    }
    assert!(leftovers(&id).is_empty());
}

fn kill_controller_when_running(dir: &Path, id: &str, name: &str, after: Duration) {
    let pid = pid_of(dir, name);
    wait_running(id);
    std::thread::sleep(after);
    signal(pid, libc::SIGKILL);
}

#[test]
fn kill_9_with_a_standby_in_lockstep_changes_nothing() {
    let dir = scratch("sb-ls");
    let reference = simulate_trace(&dir.join("sim"), &[]);
    let id = run_id("sbls");
    let stack = dir.join("stack");
    let child = Command::new(bin("supervisor"))
        .args(run_args(
            stack.to_str().unwrap(),
            &id,
            &["--mode", "lockstep", "--standby"],
        ))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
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
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
}

#[test]
fn kill_9_with_a_standby_in_realtime_is_reported_and_loses_no_row() {
    let dir = scratch("sb-rt");
    let id = run_id("sbrt");
    let child = Command::new(bin("supervisor"))
        .args(run_args(
            dir.to_str().unwrap(),
            &id,
            &["--duration", "3", "--rms-from", "0", "--standby"],
        ))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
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
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
}

#[test]
fn a_hundred_swaps_in_one_realtime_run_leave_no_process_or_shared_memory_behind() {
    let dir = scratch("swap100");
    let id = run_id("swap100");
    let swaps: Vec<String> = (0..100)
        .map(|i| format!("{}ms:{}:pbvc1", 200 + 150 * i, i % 2))
        .collect();
    let mut args = run_args(
        dir.to_str().unwrap(),
        &id,
        &["--duration", "15.5", "--rms-from", "0"],
    );
    for s in &swaps {
        args.push("--swap");
        args.push(s);
    }
    let o = supervisor(&args);
    assert_ok(&o);
    let c = json(&dir.join("counters.json"));
    let done = c["roles"]["swaps"].as_array().unwrap();
    assert_eq!(done.len(), 100, "{} swaps completed", done.len());
    // The hand-overs themselves cause no rejection: retired controllers' late answers
    // are filed as retired, the new ones' as accepted. (Stale answers that missed the
    // supervisor's deadline are timing, counted elsewhere, and not asserted here.)
    for reason in [
        "rejected_unknown_instance",
        "rejected_wrong_joint",
        "rejected_duplicate",
    ] {
        assert_eq!(numbers(&c["gate"][reason]), vec![0.0, 0.0], "{reason}");
    }
    assert_eq!(c["periods_recorded"], 15500);
    // No controller process survives the run: none has this run's config on its
    // command line any more.
    let needle = dir.join("config.json").display().to_string();
    let alive_with_cfg = std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .chars()
                .all(|c| c.is_ascii_digit())
        })
        .filter(|e| {
            let pid: u32 = e.file_name().to_string_lossy().parse().unwrap();
            alive(pid)
                && std::fs::read_to_string(e.path().join("cmdline"))
                    .map(|c| c.contains(&needle))
                    .unwrap_or(false)
        })
        .count();
    assert_eq!(alive_with_cfg, 0, "controller processes leaked");
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
}

#[test]
fn live_swap_status_and_list_talk_to_the_running_supervisor() {
    let dir = scratch("live");
    let id = run_id("live");
    let child = start_realtime(&dir, &id, "6");
    child_pids(&dir);
    let list = supervisor(&["list"]);
    assert_ok(&list);
    assert!(
        String::from_utf8_lossy(&list.stdout)
            .lines()
            .any(|l| l == id),
        "list lacks {id}"
    );
    let ok = supervisor(&["swap", "--run-id", &id, "--joint", "0", "--law", "pbvc2"]);
    assert_ok(&ok);
    let said = String::from_utf8_lossy(&ok.stdout);
    assert!(
        said.contains("joint 0: instance 3 (pbvc2) in charge from state"),
        "{said}"
    );
    // Gains that violate the stability test: the new controller refuses to start, the
    // command fails and says why, and the old controller keeps the joint.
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
        err.contains("exited before it was ready") && err.contains("unstable"),
        "{err}"
    );
    let st = supervisor(&["status", "--run-id", &id]);
    assert_ok(&st);
    let status: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let joints: Vec<&str> = status["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j.as_str().unwrap())
        .collect();
    assert!(
        joints[0].contains("(pbvc2) active")
            && joints[1].starts_with("joint 1: controller-1 (pbvc1) active"),
        "{joints:?}"
    );
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c = json(&dir.join("counters.json"));
    assert_eq!(c["roles"]["swaps"].as_array().unwrap().len(), 1);
    assert!(leftovers(&id).is_empty(), "{:?}", leftovers(&id));
    let none = supervisor(&["status", "--run-id", &id]);
    assert!(String::from_utf8_lossy(&none.stderr).contains("supervisor list"));
}

#[test]
fn when_the_supervisor_dies_the_plant_watchdog_applies_0_v_and_says_so() {
    let dir = scratch("supdeath");
    let id = run_id("supdeath");
    let child = Command::new(bin("supervisor"))
        .args(run_args(
            dir.to_str().unwrap(),
            &id,
            &["--duration", "30", "--rms-from", "0", "--miss-limit", "20"],
        ))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let kids = child_pids(&dir);
    wait_running(&id);
    std::thread::sleep(Duration::from_millis(300));
    signal(child.id(), libc::SIGKILL);
    let _ = child.wait_with_output();
    assert!(
        wait_for(Duration::from_secs(10), || kids.iter().all(|&p| !alive(p))),
        "the plant and the controllers outlived the supervisor"
    );
    let log = std::fs::read_to_string(dir.join("plant.log")).unwrap();
    assert!(
        log.contains("plant: watchdog: 20 consecutive deadline misses"),
        "{log}"
    );
    assert!(
        log.contains("the supervisor is gone") && log.contains("0 V"),
        "{log}"
    );
}
