//! The box the stack runs on: `supervisor doctor` reads it and says what it costs
//! (never changing it, exit 0 however it is), and the systemd unit in `deploy/` is one
//! systemd accepts.

use super::*;

#[test]
fn doctor_reports_every_item_with_its_fix_and_a_timer_measurement_as_json() {
    // `--loop-us`: the measured loop runs the stack at 10 kHz under SCHED_FIFO for a
    // second, which starves the suite's idle-class standbys (found: a standby test
    // failed beside it); `doctor`'s own measurement is shown in OPERATIONS.md.
    let out = supervisor(&["doctor", "--json", "--seconds", "0.3", "--loop-us", "60"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let d: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let items: Vec<&str> = d["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["item"].as_str().unwrap())
        .collect();
    for want in [
        "kernel preemption",
        "cpuidle",
        "CPU frequency governor",
        "isolated CPUs",
        "RT throttling",
        "RLIMIT_RTPRIO",
        "RLIMIT_MEMLOCK",
        "cgroup cpu controller",
        "/dev/shm",
        "tracing tools",
        "CPUs and steal time",
    ] {
        assert!(items.contains(&want), "{want} missing: {items:?}");
    }
    // Whatever is not what a real-time loop wants says what it costs and how to change it.
    for f in d["findings"].as_array().unwrap() {
        assert!(!f["found"].as_str().unwrap().is_empty(), "{f}");
        if f["ok"] == false {
            assert!(f["cost"].as_str().is_some_and(|c| !c.is_empty()), "{f}");
            assert!(f["fix"].as_str().is_some_and(|c| !c.is_empty()), "{f}");
        }
    }
    // 0.3 s at 1 kHz: about 300 wake-ups measured, and a rate per candidate.
    let t = &d["timer"];
    let count = t["late_us"]["count"].as_u64().unwrap();
    assert!((250..=300).contains(&count), "{t}");
    let rates = t["miss_fraction_by_rate"].as_array().unwrap();
    assert_eq!(rates.len(), 6, "{t}");
    for r in rates {
        let f = r[1].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&f), "{t}");
    }
    // The loop time each rate leaves room for, and where it came from.
    assert_eq!(t["loop_source"], "--loop-us", "{t}");
    let loops = t["loop_us_by_rate"].as_array().unwrap();
    assert_eq!(loops.len(), 6, "{t}");
    for l in loops {
        assert_eq!(l[1].as_f64(), Some(60.0), "{t}");
    }
    // The table for people says what it measured, and that nothing was changed.
    let table = supervisor(&["doctor", "--seconds", "0"]);
    assert!(table.status.success());
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(
        text.contains("nothing was changed") && text.contains("RT throttling"),
        "{text}"
    );
    assert!(
        !text.contains("timer:"),
        "--seconds 0 skips the measurement: {text}"
    );
}

#[test]
fn the_systemd_unit_is_one_systemd_accepts() {
    let unit = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/edrm-stack.service"),
    )
    .unwrap();
    for key in [
        "ExecStart=/usr/local/lib/edrm/supervisor run --config /etc/edrm/stack.toml",
        "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK",
        "LimitRTPRIO=99",
        "LimitMEMLOCK=infinity",
        "Delegate=cpu",
    ] {
        assert!(unit.contains(key), "{key} missing");
    }
    let Ok(analyze) = which("systemd-analyze") else {
        eprintln!("no systemd-analyze on this machine: the unit's keys were checked, not systemd's verdict");
        return;
    };
    // Verified with the built supervisor in place of the installed one.
    let dir = scratch("unit");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("edrm-stack.service");
    let exe = bin("supervisor");
    std::fs::write(
        &path,
        unit.replace("/usr/local/lib/edrm/supervisor", exe.to_str().unwrap()),
    )
    .unwrap();
    let out = std::process::Command::new(analyze)
        .arg("verify")
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success() && out.stderr.is_empty(),
        "systemd-analyze verify: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Whether `nobody` can run the built supervisor: a clone in a directory other users
/// cannot enter (say under /root) keeps it out, and the test then says so and stops.
fn nobody_can_run(setpriv: &std::path::Path) -> bool {
    let exe = bin("supervisor");
    let ok = std::process::Command::new(setpriv)
        .args([
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            "test",
            "-x",
        ])
        .arg(&exe)
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!(
            "nobody cannot reach {}: not tried as another user",
            exe.display()
        );
    }
    ok
}

/// The supervisor run by `setpriv` as `nobody`, with the capabilities `caps` (setpriv's
/// `--inh-caps`/`--ambient-caps` arguments; none: `--inh-caps=-all`).
fn supervisor_as_nobody(setpriv: &std::path::Path, caps: &[&str]) -> std::process::Command {
    let mut cmd = std::process::Command::new(setpriv);
    cmd.args(["--reuid=65534", "--regid=65534", "--clear-groups"]);
    if caps.is_empty() {
        cmd.arg("--inh-caps=-all");
    }
    cmd.args(caps).arg(bin("supervisor"));
    cmd
}

/// The executable `name` on `PATH`.
fn which(name: &str) -> Result<std::path::PathBuf, ()> {
    let path = std::env::var_os("PATH").ok_or(())?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
        .ok_or(())
}

#[test]
fn as_an_ordinary_user_rt_priority_and_mlockall_without_their_permission_are_refused() {
    let root = edrm_os::host::is_root();
    let Ok(setpriv) = which("setpriv") else {
        eprintln!("no setpriv here: the refusal is not tried as another user");
        return;
    };
    if !root {
        eprintln!("not root: cannot become another user to try the refusal");
        return;
    }
    if !nobody_can_run(&setpriv) {
        return;
    }
    let dir = scratch("unprivileged");
    // As `nobody`, with no capability and the default limits of 0.
    let as_nobody = |args: &[&str]| {
        supervisor_as_nobody(&setpriv, &[])
            .args(args)
            .env_remove("RUST_LOG")
            .output()
            .unwrap()
    };
    let out_dir = dir.join("run");
    let out = out_dir.to_str().unwrap();
    for (flags, says) in [
        (
            vec!["--rt-priority", "10"],
            "SCHED_FIFO priority 11 (the plant's: the rest run at 10) needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least 11",
        ),
        (
            vec!["--mlockall"],
            "locking every process's memory needs CAP_IPC_LOCK or an unlimited RLIMIT_MEMLOCK",
        ),
    ] {
        let mut args = vec!["run", "--out", out, "--duration", "1"];
        args.extend(flags);
        let r = as_nobody(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(err.contains("deploy/edrm-stack.service"), "the fix: {err}");
        assert!(!out_dir.join("processes.json").exists(), "nothing started");
    }
}

/// A scratch directory `nobody` runs in, with an iceoryx2 root of its own (iceoryx2
/// reads ./config/iceoryx2.toml; docs/OPERATIONS.md, "Running as another user").
fn nobody_dir(name: &str) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = scratch(name);
    std::fs::create_dir_all(dir.join("config")).unwrap();
    std::fs::write(
        dir.join("config/iceoryx2.toml"),
        "[global]\nroot-path = \"/tmp/iceoryx2-edrm-tests-65534/\"\nprefix = \"iox2t65534_\"\n",
    )
    .unwrap();
    for p in [
        dir.clone(),
        dir.join("config"),
        dir.join("config/iceoryx2.toml"),
    ] {
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o777)).unwrap();
    }
    dir
}

#[test]
fn as_an_ordinary_user_a_default_real_time_run_takes_the_normal_class_and_says_what_it_costs() {
    // Issue 37: the fastest safe settings are the default. Root takes SCHED_FIFO (the
    // closing line names it); a user without the permission still runs, in the normal
    // class, warned of what SCHED_FIFO would give.
    let (Ok(setpriv), true) = (which("setpriv"), edrm_os::host::is_root()) else {
        eprintln!("needs root and setpriv to become another user: not tried");
        return;
    };
    if !nobody_can_run(&setpriv) {
        return;
    }
    let dir = nobody_dir("normal-class");
    let out = dir.join("run");
    let id = run_id("normal-class");
    let r = supervisor_as_nobody(&setpriv, &[])
        .args(["run", "--duration", "0.5", "--spares", "0", "--run-id", &id])
        .arg("--out")
        .arg(&out)
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    let said = String::from_utf8_lossy(&r.stdout);
    // Completed, with or without faults: in the normal class beside the suite's other
    // runs (some under SCHED_FIFO on the same core) the watchdog may fire; the choice
    // of class is what is tested here.
    assert!(matches!(r.status.code(), Some(0 | 3)), "{err}");
    assert!(
        err.contains("scheduler SCHED_OTHER") && err.contains("CAP_SYS_NICE"),
        "the warning of what the normal class costs: {err}"
    );
    assert!(
        said.contains("; SCHED_OTHER nice") && said.contains(", idle states the OS's;"),
        "the closing line: {said}"
    );
    assert!(
        err.contains("idle states the OS's") && err.contains("/dev/cpu_dma_latency"),
        "the warning of what halting cores cost: {err}"
    );
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        (&cfg["rt"]["scheduler"], &cfg["rt"]["idle_states"]),
        (&serde_json::json!("normal"), &serde_json::json!("os")),
        "config.json records the choices"
    );
    // Asked for, shallow idle states are refused before anything starts, naming why.
    let r = supervisor_as_nobody(&setpriv, &[])
        .args([
            "run",
            "--duration",
            "0.5",
            "--spares",
            "0",
            "--idle-states",
            "shallow",
        ])
        .args(["--run-id", &run_id("shallow-refused"), "--out"])
        .arg(dir.join("shallow"))
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("rt.idle_states = shallow is invalid") && err.contains("needs root"),
        "{err}"
    );
    assert!(!dir.join("shallow").join("config.json").exists());
    // Root, the same run: SCHED_FIFO, named in the closing line and config.json.
    let out = scratch("fifo-class").join("run");
    let r = std::process::Command::new(bin("supervisor"))
        .args(["run", "--duration", "0.5", "--spares", "0"])
        .args(["--run-id", &run_id("fifo-class"), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&r.stdout);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(matches!(r.status.code(), Some(0 | 3)), "{err}");
    // Root holds the CPU-latency request where the kernel has the device (a container
    // may not give it: then the OS's idle states, as for another user).
    let (idle_words, idle_value) = if edrm_os::idle::permitted() {
        ("cores kept from halting (cpu_dma_latency 0)", "shallow")
    } else {
        ("idle states the OS's", "os")
    };
    assert!(
        said.contains(&format!("; SCHED_FIFO 50 (plant 51), {idle_words};")),
        "{said}"
    );
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        (
            &cfg["rt"]["scheduler"],
            &cfg["rt"]["fifo_priority"],
            &cfg["rt"]["idle_states"]
        ),
        (
            &serde_json::json!("fifo"),
            &serde_json::json!(50),
            &serde_json::json!(idle_value)
        )
    );
}

#[test]
fn as_an_ordinary_user_given_the_two_capabilities_a_real_time_run_works() {
    let root = edrm_os::host::is_root();
    let (Ok(setpriv), true) = (which("setpriv"), root) else {
        eprintln!("needs root and setpriv to become another user: not tried");
        return;
    };
    if !nobody_can_run(&setpriv) {
        return;
    }
    let dir = nobody_dir("capable");
    let out = dir.join("run");
    let id = run_id("capable");
    let r = supervisor_as_nobody(
        &setpriv,
        &[
            "--inh-caps=+sys_nice,+ipc_lock",
            "--ambient-caps=+sys_nice,+ipc_lock",
        ],
    )
    .args([
        "run",
        "--mode",
        "lockstep",
        "--duration",
        "1",
        "--rt-priority",
        "10",
    ])
    .args([
        "--mlockall",
        "--run-id",
        &id,
        "--out",
        out.to_str().unwrap(),
    ])
    .current_dir(&dir)
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    // No process was refused its priority or its locked memory.
    for entry in std::fs::read_dir(&out).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "log") {
            let log = std::fs::read_to_string(&p).unwrap();
            // The warnings `rt::apply` gives when the kernel refuses either.
            let refused = log.contains("SCHED_FIFO priority") || log.contains("mlockall refused");
            assert!(!refused, "{}: {log}", p.display());
        }
    }
    assert!(
        !err.contains("SCHED_FIFO priority") && !err.contains("mlockall refused"),
        "{err}"
    );
}
