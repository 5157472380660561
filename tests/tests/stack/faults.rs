//! Faults a real controller or plant has (issue 9): a controller that hangs, one that
//! exits "successfully" before the end, a plant that goes silent, and configurations
//! that would make a fault worse. Lockstep where the fault is not about time.

use super::*;

#[test]
fn a_stopped_controller_is_declared_failed_and_only_its_joint_falls_back() {
    // The fault is about time (a process that stops answering), so realtime.
    let run = StackRun::new("hung");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&[
            "--duration",
            "3",
            "--rms-from",
            "0",
            "--hold-periods",
            "200",
            "--record",
            dir.join("run.mcap").to_str().unwrap(),
        ])
        .spawn();
    let victim = pid_of(&dir, "controller-0");
    let others: Vec<u32> = ["plant", "controller-1"]
        .iter()
        .map(|n| pid_of(&dir, n))
        .collect();
    std::thread::sleep(Duration::from_millis(700));
    signal(victim, libc::SIGSTOP);
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_completed_with_faults(&out, &dir);
    assert!(
        err.contains("joint 0: FAULT: controller-0 has not answered for 200 periods"),
        "{err}"
    );
    let c = json(&dir.join("counters.json"));
    let r = &c["roles"];
    assert_eq!(numbers(&r["liveness_failures"]), vec![1.0, 0.0], "{r}");
    assert_eq!(numbers(&r["controller_deaths"]), vec![1.0, 0.0], "{r}");
    // The hold ran while it was silent; from its death on joint 0 gets the fallback,
    // joint 1 is never touched.
    let fallback = numbers(&r["fallback_periods"]);
    assert!(fallback[0] > 1000.0, "{r}");
    assert_eq!(fallback[1], 0.0, "{r}");
    assert_eq!(numbers(&r["held_periods"])[1], 0.0, "{r}");
    assert_eq!(c["periods_recorded"], 3000);
    // The stopped process was killed (SIGKILL reaches a stopped process), not left.
    let mut all = others;
    all.push(victim);
    assert_clean(&id, &all);
}

#[test]
fn an_exit_with_status_0_before_the_end_is_a_death() {
    // Not about time: lockstep, so the periods are exact.
    let run = StackRun::new("early");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&[
            "--mode",
            "lockstep",
            "--duration",
            "3",
            "--rms-from",
            "0",
            "--inject",
            "exit-early",
            "--hold-periods",
            "20",
        ])
        .spawn();
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_completed_with_faults(&out, &dir);
    assert!(
        err.contains("controller-0 exited (exit status: 0 before the end of the run)"),
        "{err}"
    );
    let c = json(&dir.join("counters.json"));
    let r = &c["roles"];
    assert_eq!(numbers(&r["controller_deaths"]), vec![1.0, 0.0], "{r}");
    // It answered 1000 states (0..999); 20 held; the rest on the fallback.
    assert_eq!(numbers(&r["held_periods"]), vec![20.0, 0.0], "{r}");
    assert_eq!(numbers(&r["fallback_periods"]), vec![1980.0, 0.0], "{r}");
    let faults = c["verdict"]["faults"].as_array().unwrap();
    assert!(
        faults.iter().any(|f| f
            .as_str()
            .unwrap()
            .starts_with("joint 0: 1 controller death")),
        "{faults:?}"
    );
    assert_clean(&id, &[]);
}

#[test]
fn a_controller_that_spins_under_sched_fifo_is_ended_by_the_kernel_and_failed_over() {
    // Under SCHED_FIFO (the default as root) a controller that never blocks would hold
    // the chain's core from the supervisor, at its priority on that core, for as long
    // as it spins. RLIMIT_RTTIME (`rt::RUNAWAY_RT_US`) ends it: SIGXCPU, a death like
    // any other, and the run goes on to its end on the failover (its hold here).
    if !edrm_os::host::is_root() {
        eprintln!("not root: the run would not be under SCHED_FIFO; not tried");
        return;
    }
    let run = StackRun::new("spinner");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&[
            "--duration",
            "2",
            "--rms-from",
            "0",
            "--inject",
            "spin",
            "--spares",
            "0",
        ])
        .spawn();
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_completed_with_faults(&out, &dir);
    assert!(
        err.contains("controller-0 exited") && err.contains("SIGXCPU"),
        "{err}"
    );
    let c = json(&dir.join("counters.json"));
    let r = &c["roles"];
    assert_eq!(numbers(&r["controller_deaths"]), vec![1.0, 0.0], "{r}");
    // Its last voltage held from then on (the hold outlasts this short run).
    assert!(numbers(&r["held_periods"])[0] > 0.0, "{r}");
    assert_clean(&id, &[]);
}

#[test]
fn a_silent_plant_ends_the_run_with_a_fault_and_stops_everything() {
    let run = StackRun::new("plantstop");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&["--duration", "5", "--rms-from", "0", "--miss-limit", "20"])
        .spawn();
    let plant = pid_of(&dir, "plant");
    let ctrls: Vec<u32> = ["controller-0", "controller-1"]
        .iter()
        .map(|n| pid_of(&dir, n))
        .collect();
    std::thread::sleep(Duration::from_millis(700));
    signal(plant, libc::SIGSTOP);
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("the plant published no state for"), "{err}");
    let c = json(&dir.join("counters.json"));
    assert_eq!(c["verdict"]["ending"], "aborted", "{c}");
    // The stopped plant was stopped for good (SIGKILL after the SIGTERM grace).
    let mut all = ctrls;
    all.push(plant);
    assert_clean(&id, &all);
}

#[test]
fn settings_that_would_make_a_fault_worse_are_refused_before_anything_starts() {
    for (args, says) in [
        (
            vec!["--fallback", "damping", "--damping=-200"],
            "failover.damping_v_s_per_rad (--damping) = -200 is invalid",
        ),
        (vec!["--swap", "1s:5:pbvc2"], "joint 5 does not exist"),
        (vec!["--swap", "99s:0:pbvc2"], "within the run"),
        (
            vec!["--miss-limit", "4294967295"],
            "a watchdog that never trips",
        ),
        (vec!["--hold-periods", "1000000"], "failover.hold_periods"),
        (vec!["--max-miss-fraction", "2"], "max_miss_fraction"),
    ] {
        let dir = scratch("refuse");
        let mut a = vec!["run", "--out", dir.to_str().unwrap()];
        a.extend_from_slice(&args);
        refused(&a, says, Some(&dir));
    }
}

#[test]
fn a_standby_answers_for_a_stopped_controller_from_the_first_missed_period() {
    let run = StackRun::new("sbstop");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&[
            "--duration",
            "4",
            "--rms-from",
            "0",
            "--standby",
            "--hold-periods",
            "200",
            "--record",
            dir.join("run.mcap").to_str().unwrap(),
        ])
        .spawn();
    let victim = pid_of(&dir, "controller-0");
    std::thread::sleep(Duration::from_millis(700));
    signal(victim, libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(2));
    signal(victim, libc::SIGCONT);
    let out = child.wait_with_output().unwrap();
    assert_completed_with_faults(&out, &dir);
    let c = json(&dir.join("counters.json"));
    let r = &c["roles"];
    // The joint was never left without an answer for longer than the hold limit, the
    // standby took over for good, and no run of misses that the plant's own timer does
    // not explain came near the plant's watchdog (20): the stopped controller never
    // cost the plant its input. (The watchdog itself may trip on a stall of the
    // plant's CPU under the parallel test load; that is the host, counted apart.)
    assert!(c["longest_burst_not_timer"].as_u64().unwrap() < 20, "{c}");
    assert_eq!(c["watchdog_fault_states"], 0, "{c}");
    // From the recording, period by period: joint 0's first period without its
    // controller's answer and every one after it until the standby was put in charge
    // were answered by the standby — a held last value (`held_late`) is a period the
    // standby was late itself, a few under the suite's load, never the rule.
    let m = read_mcap(&dir.join("run.mcap"));
    let fates: Vec<String> = m.topics["/command"]
        .iter()
        .map(|(_, c)| c["fate"][0].as_str().unwrap_or("?").to_string())
        .collect();
    // The stop is the longest stretch of periods without the controller's answer (a
    // lone late answer under load before it is not).
    let (mut gap, mut held, mut run, mut run_held) = (0usize, 0usize, 0usize, 0usize);
    for f in &fates {
        if f == "standby" || f == "held_late" {
            run += 1;
            run_held += (f == "held_late") as usize;
            if run > gap {
                (gap, held) = (run, run_held);
            }
        } else {
            (run, run_held) = (0, 0);
        }
    }
    assert!(gap >= 10, "the standby answered {gap} periods: {fates:?}");
    assert!(
        held * 10 <= gap,
        "{held} of {gap} periods held instead of the standby's answer"
    );
    assert!(
        numbers(&r["standby_substitutions"])[0] >= (gap - held) as f64,
        "{r}"
    );
    assert_eq!(numbers(&r["failovers"]), vec![1.0, 0.0], "{r}");
    assert_eq!(numbers(&r["liveness_failures"]), vec![1.0, 0.0], "{r}");
    assert_eq!(numbers(&r["fallback_periods"]), vec![0.0, 0.0], "{r}");
    assert_clean(&id, &[victim]);
}

#[test]
fn a_supervisor_whose_stderr_cannot_be_written_still_runs_fails_over_and_records() {
    let dir = scratch("devfull");
    let id = run_id("devfull");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let child = Command::new(bin("supervisor"))
        .args(["run", "--out", dir.to_str().unwrap(), "--run-id", &id])
        .args(["--placement", "os", "--duration", "3", "--rms-from", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::from(full))
        .spawn()
        .unwrap();
    let victim = pid_of(&dir, "controller-1");
    std::thread::sleep(Duration::from_millis(600));
    signal(victim, libc::SIGKILL);
    let out = child.wait_with_output().unwrap();
    // No panic (exit 101): the fault is handled and the verdict says so.
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let c = json(&dir.join("counters.json"));
    assert_eq!(
        numbers(&c["roles"]["controller_deaths"]),
        vec![0.0, 1.0],
        "{c}"
    );
    assert!(!c["roles"]["events"].as_array().unwrap().is_empty());
    assert_clean(&id, &[victim]);
}

#[test]
fn states_lost_while_the_supervisor_was_stopped_are_left_out_never_zeros() {
    let run = StackRun::new("supstop");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&["--duration", "4", "--rms-from", "0", "--miss-limit", "20"])
        .spawn();
    let _ = pid_of(&dir, "plant");
    std::thread::sleep(Duration::from_millis(700));
    signal(child.id(), libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(1));
    signal(child.id(), libc::SIGCONT);
    let out = child.wait_with_output().unwrap();
    assert_completed_with_faults(&out, &dir);
    let c = json(&dir.join("counters.json"));
    let lost = c["lost_states"].as_u64().unwrap();
    let left_out = c["rows_left_out"].as_u64().unwrap();
    // A 1-s stop overflows the 256-state buffer; the plant's watchdog cut the motors.
    assert!(lost > 0, "{c}");
    assert!(c["watchdog_fault_states"].as_u64().unwrap() > 0, "{c}");
    assert!(left_out >= lost && left_out <= lost + 2, "{c}");
    // No command came for 1 s (1 000 periods): the plant counted them missed (half of
    // them at least, whatever the machine did around the stop), and every one of them
    // is a bad period, those whose outcome the lost states hide among them.
    let misses = c["deadline_misses"].as_u64().unwrap();
    assert!(misses >= 500, "{c}");
    let bad = &c["bad_periods"];
    assert!(bad["total"].as_u64().unwrap() >= misses, "{bad}");
    assert!(
        bad["lost"].as_u64().unwrap() > 0 && bad["watchdog"].as_u64().unwrap() > 0,
        "{bad}"
    );
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let t: Vec<f64> = trace
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        t.len() as u64,
        c["periods_recorded"].as_u64().unwrap() - left_out
    );
    // Strictly increasing sample times: no all-zero row stands in for a lost state.
    assert!(
        t.windows(2).all(|w| w[1] > w[0]),
        "a row out of order or zeroed"
    );
    let m = json(&dir.join("metrics.json"));
    assert!(numbers(&m["rms_error_rad"]).iter().all(|v| v.is_finite()));
    assert_clean(&id, &[]);
}

/// The pid of the CPU hog a controller started with `--inject fork-hog|escape-hog`.
fn hog_pid(log: &Path) -> u32 {
    let text = std::fs::read_to_string(log).unwrap();
    let i = text
        .find("started a CPU hog (pid ")
        .unwrap_or_else(|| panic!("no hog in {text}"))
        + "started a CPU hog (pid ".len();
    text[i..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .unwrap()
}

#[test]
fn what_a_controller_started_ends_with_it_even_out_of_its_process_group() {
    // The hog calls setsid: a process-group kill misses it; the supervisor, as the
    // subreaper of its children's descendants, does not.
    let run = StackRun::new("escape")
        .lockstep()
        .duration(3.0)
        .args(&["--inject", "escape-hog"]);
    let out = run.output();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let hog = hog_pid(&run.path("controller-0.log"));
    assert!(!alive(hog), "the hog (pid {hog}) outlived the run");
    assert_eq!(run.counters().u64("orphans_killed"), 1);
    run.assert_clean(&[hog]);
}

#[test]
fn a_cpu_quota_throttles_a_runaway_controller_and_its_cgroup_ends_with_it() {
    // A quota of 5 ms per 100 ms: the hog, spinning, runs into it even when the
    // suite's load leaves it little CPU. The controller shares it, so everything it
    // does runs at that pace: at 1 ms per 100 ms this test took 20–30 s whether the
    // run was 1 000 periods long or 50 (its start-up is throttled too); at 5 ms, 4–5 s.
    // 200 periods span many quota periods.
    let run = StackRun::new("quota").lockstep().duration(0.2).args(&[
        "--inject",
        "fork-hog",
        "--controller-cpu-quota",
        "0.05",
    ]);
    let out = run.output();
    let err = stderr(&out);
    if err.contains("--controller-cpu-quota needs cgroups") {
        // A machine without a writable cgroup cpu controller: refused before anything
        // started, saying what to do. Said, not skipped in silence; and CI, which runs
        // as root on a machine with cgroup v2, must have it.
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains("Run as root, or delegate a cgroup"), "{err}");
        assert!(!run.path("processes.json").exists());
        let root = edrm_os::host::uid() == 0;
        assert!(
            !(std::env::var_os("CI").is_some() && root),
            "CI runs as root, where the cgroup cpu controller must be writable: {err}"
        );
        eprintln!("SKIPPED the throttling half of this test: no writable cgroup cpu controller here ({err})");
        return;
    }
    assert_eq!(out.status.code(), Some(0), "{err}");
    let c = run.counters();
    let groups = c.get("controller_cgroups").as_array().unwrap();
    // The two controllers and the two warm spares, each in its own.
    assert_eq!(groups.len(), 4, "{c}");
    let g0 = Json(
        groups
            .iter()
            .find(|g| g["name"] == "controller-0")
            .unwrap()
            .clone(),
    );
    // The hog shares controller 0's quota: it ran into it, and was still in the cgroup
    // when the controller ended (killed there, not left to the subreaper).
    assert!(g0.u64("throttled_periods") >= 1, "{g0}");
    assert_eq!(g0.u64("killed_leftovers"), 1, "{g0}");
    assert_eq!(c.u64("orphans_killed"), 0, "{c}");
    let hog = hog_pid(&run.path("controller-0.log"));
    assert!(!alive(hog));
    // No cgroup of this run is left.
    let sup_pid = Json::read(&run.path("processes.json")).u64("supervisor.pid");
    for root in ["/sys/fs/cgroup", "/sys/fs/cgroup/cpu"] {
        let left = Path::new(root).join(format!("edrm-{sup_pid}"));
        assert!(!left.exists(), "{} is left", left.display());
    }
    run.assert_clean(&[hog]);
}

#[test]
fn a_cpu_quota_out_of_range_is_refused_naming_the_flag() {
    let dir = scratch("quotabad");
    for q in ["0", "1.5", "nan"] {
        let out = supervisor(&[
            "run",
            "--out",
            dir.to_str().unwrap(),
            "--controller-cpu-quota",
            q,
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{q}: {err}");
        assert!(err.contains("controller-cpu-quota"), "{q}: {err}");
        assert!(!dir.join("processes.json").exists());
    }
}

#[test]
fn a_run_that_misses_more_than_max_miss_fraction_completes_with_that_fault() {
    let run = StackRun::new("missfrac");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run
        .args(&[
            "--duration",
            "3",
            "--rms-from",
            "0",
            "--max-miss-fraction",
            "0.05",
        ])
        .spawn();
    let plant = pid_of(&dir, "plant");
    std::thread::sleep(Duration::from_millis(1000));
    // 300 ms stopped: every one of those periods is missed (10 % of the run, whatever
    // else the host does), less than the watchdog's 1 000 periods.
    signal(plant, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300));
    signal(plant, libc::SIGCONT);
    let out = child.wait_with_output().unwrap();
    assert_completed_with_faults(&out, &dir);
    let c = json(&dir.join("counters.json"));
    assert!(c["deadline_miss_fraction"].as_f64().unwrap() > 0.05, "{c}");
    let faults = c["verdict"]["faults"].to_string();
    assert!(
        faults.contains("missed their deadline (limit 5.000 %)"),
        "{faults}"
    );
    assert_clean(&id, &[plant]);
}
