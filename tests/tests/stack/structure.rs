//! The stack's structure: separate processes, one writer to the plant, commands judged
//! by the gate, the voltage limit.

use super::*;

#[test]
fn stack_runs_as_separate_processes_and_only_the_supervisor_drives_the_plant() {
    let run = StackRun::new("procs");
    let (dir, id) = (run.dir.clone(), run.id.clone());
    let child = run.args(&["--duration", "4", "--rms-from", "1"]).spawn();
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
        } else if let Some(id) = name.strip_prefix("controller-spare") {
            // A warm spare: no joint until a swap assigns one.
            assert_eq!(exe_name, "controller");
            assert!(
                cmdline.contains(&format!("--spare --instance-id {id}")),
                "{name}: {cmdline}"
            );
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
    // One warm spare per joint by default (instances 3 and 4, after the first two).
    assert_eq!(
        roles,
        [
            "controller-0",
            "controller-1",
            "controller-spare3",
            "controller-spare4",
            "plant"
        ]
    );
    let mut unique = pids.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), 6, "six distinct processes: {pids:?}");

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
    assert_no_leftovers(&id);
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
        let run = StackRun::new(&format!("bad-{kind}"))
            .lockstep()
            .args(&["--inject", kind])
            .args(&common);
        let (dir, id) = (&run.dir, &run.id);
        assert_ok(&run.output());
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
        assert_no_leftovers(id);
    }
}

#[test]
fn v_max_10_bounds_every_applied_voltage_and_clamp_counts_match_the_trace() {
    let run = StackRun::new("vmax").lockstep().args(&[
        "--v-max",
        "10",
        "--duration",
        "3",
        "--rms-from",
        "1",
    ]);
    let dir = run.dir.clone();
    assert_ok(&run.output());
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
            // NaN: no command was forwarded for the period (the plant held its input).
            if !f[cmd[j]].is_nan() && f[app[j]] != f[cmd[j]] {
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
fn quiet_and_verbose_set_what_every_process_says_and_the_events_stay_on_disk() {
    let said = |tag: &str, level: &[&str]| {
        let run = StackRun::new(tag)
            .lockstep()
            .duration(2.0)
            .args(&["--swap", "1s:0:pbvc1"])
            .args(level);
        let o = run.output();
        assert_ok(&o);
        let events = std::fs::read_to_string(run.path("events.log")).unwrap();
        assert!(events.contains("scripted swap at state 1000"), "{events}");
        let plant_log = std::fs::read_to_string(run.path("plant.log")).unwrap();
        (String::from_utf8_lossy(&o.stderr).into_owned(), plant_log)
    };
    let (normal, plant) = said("lognormal", &[]);
    assert!(
        normal.contains("supervisor: joint 0: scripted swap"),
        "{normal}"
    );
    assert!(!normal.contains("supervisor: started plant"), "{normal}");
    assert!(plant.contains("plant: 2000 periods"), "{plant}");
    let (quiet, plant) = said("logquiet", &["-q"]);
    assert!(quiet.trim().is_empty(), "-q: {quiet}");
    assert!(
        !plant.contains("plant: 2000 periods"),
        "-q reaches the children: {plant}"
    );
    let (verbose, _) = said("logverbose", &["--verbose"]);
    assert!(
        verbose.contains("supervisor: started plant (pid "),
        "{verbose}"
    );
    assert!(
        verbose.contains("supervisor: joint 0: scripted swap"),
        "{verbose}"
    );
}
