//! The hostile inputs of issue 36 (the third round), each a regression test at the
//! process boundary: the probe as a user typed it, ending in a clear refusal or a
//! correct run. Lockstep wherever the fault is not about time. (The pure rules behind
//! them have unit tests where they live: the bump bound in `gate`, the declared-failed
//! joint in `roles`, the profile in `plant::actuation`, the output directory in
//! `outdir`, the bounded capture in `edrm_os::capture`.)

use super::*;

/// A shell command line for `sh -c`, with `args` quoted.
fn sh_line(program: &Path, args: &[String]) -> String {
    let q = |s: &str| format!("'{}'", s.replace('\'', "'\\''"));
    std::iter::once(q(program.to_str().unwrap()))
        .chain(args.iter().map(|a| q(a)))
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn a_low_address_space_limit_refuses_the_run_with_the_limit_it_needs() {
    // #14: `ulimit -v 50000` ended a run in a segfault or an allocation abort.
    let run = StackRun::new("ulimit-v").lockstep().duration(1.0);
    let line = format!(
        "ulimit -v 50000 && exec {}",
        sh_line(&bin("supervisor"), &run.command_line())
    );
    let out = Command::new("sh").args(["-c", &line]).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the address-space limit (ulimit -v) = 50000 KiB is invalid")
            && err.contains("raise it to at least"),
        "{err}"
    );
    assert!(!run.path("config.json").exists(), "files written: {err}");
}

#[test]
fn a_small_or_read_only_dev_shm_refuses_the_run_before_anything_is_written() {
    // #3: a 1 MiB /dev/shm killed the run with SIGBUS; a read-only one gave iceoryx2's
    // raw error after config.json was written. A private mount namespace needs root.
    if !edrm_os::host::is_root() {
        eprintln!("skipped: mounting a private /dev/shm needs root");
        return;
    }
    for (mount, says) in [
        ("size=1M", "of shared memory for 2 joint(s)"),
        ("size=64M,ro", "/dev/shm = not writable is invalid"),
    ] {
        let run = StackRun::new("small-shm").lockstep().duration(1.0);
        let line = format!(
            "mount -t tmpfs -o {mount} tmpfs /dev/shm && exec {}",
            sh_line(&bin("supervisor"), &run.command_line())
        );
        let out = Command::new("unshare")
            .args(["-m", "--propagation", "private", "sh", "-c", &line])
            .output()
            .unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{mount}: {err}");
        assert!(err.contains(says), "{mount}: {err}");
        assert!(!run.path("config.json").exists(), "{mount}: files written");
    }
}

/// `run` with joint 1 on the custom law (pid-bemf) run by `exec` (a path as typed).
fn custom_on_joint_1(run: StackRun, exec: &str) -> StackRun {
    run.args(&[
        "--set",
        "joints[1].law=\"pid-bemf\"",
        "--set",
        &format!("joints[1].exec={exec:?}"),
    ])
}

/// An executable at `dir/name` that describes itself as the custom law does, but runs
/// `then` after the description (`--describe`), and the law otherwise (`run`: what it
/// runs instead of the law, if anything).
fn wrapped_law(dir: &Path, name: &str, then: &str, run: Option<&str>) -> std::path::PathBuf {
    let exe = custom_law_bin();
    let exe = exe.to_str().unwrap();
    let path = dir.join(name);
    let body = run.map_or(format!("exec '{exe}' \"$@\""), str::to_string);
    script(
        &path,
        &format!(
            "if [ \"$1\" = --describe ]; then\n'{exe}' --describe\n{then}\nexit 0\nfi\n{body}\n"
        ),
    );
    path
}

#[test]
fn a_description_that_leaves_a_child_on_its_output_is_bounded_and_the_child_killed() {
    // #4: `sleep 30 &` after a valid description held the pipe: a launch or a swap
    // blocked 30 s (forever with `sleep infinity`), and the child was left running.
    let dir = scratch("describe-child");
    let marker = "300.4159";
    let exe = wrapped_law(&dir, "lingering", &format!("sleep {marker} &"), None);
    let run = custom_on_joint_1(
        StackRun::new("describe-child").lockstep().duration(1.0),
        exe.to_str().unwrap(),
    );
    let t0 = Instant::now();
    let out = run.output();
    // A bound on a hang (the child sleeps 300 s), not a timing claim.
    assert!(
        t0.elapsed() < Duration::from_secs(120),
        "the run waited for the description's child: {:?}",
        t0.elapsed()
    );
    assert_ok(&out);
    assert!(
        wait_for(Duration::from_secs(5), || pids_naming(marker).is_empty()),
        "the description's child is still running: {:?}",
        pids_naming(marker)
    );
}

#[test]
fn a_controller_that_floods_its_output_is_stopped_at_the_cap_and_the_cap_is_said() {
    // #5: `yes garbage` grew its log to 2.1 GB in 3 s.
    let dir = scratch("flood");
    let exe = wrapped_law(&dir, "flood", "true", Some("exec yes garbage"));
    let run = custom_on_joint_1(
        StackRun::new("flood").lockstep().duration(1.0),
        exe.to_str().unwrap(),
    );
    let out = run.output();
    let err = stderr(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    // runtime::stack::children::LOG_CAP_BYTES, which the message names as 16 MiB.
    let cap: u64 = 16 << 20;
    let mut logs = 0;
    for e in std::fs::read_dir(&run.dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("controller-1") && name.ends_with(".log") {
            logs += 1;
            let len = e.metadata().unwrap().len();
            assert!(len <= cap, "{name}: {len} bytes, over the {cap}-byte cap");
        }
    }
    assert!(logs > 0, "no log of joint 1's controller in {:?}", run.dir);
    assert!(err.contains("16 MiB"), "the cap is not said: {err}");
}

#[test]
fn a_fifo_in_the_output_directory_is_refused_never_opened() {
    // #8: `mkfifo F/config.json; touch F/.edrm-run` blocked the run in open() beyond
    // SIGTERM.
    let dir = scratch("fifo-out");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(".edrm-run"), "").unwrap();
    use rustix::fs::{FileType, Mode, CWD};
    let fifo = dir.join("config.json");
    rustix::fs::mknodat(CWD, &fifo, FileType::Fifo, Mode::from_raw_mode(0o600), 0).unwrap();
    let d = dir.to_str().unwrap();
    let t0 = Instant::now();
    refused(
        &[
            "run",
            "--mode",
            "lockstep",
            "--duration",
            "1",
            "--rms-from",
            "0",
            "--out",
            d,
        ],
        "config.json is a FIFO, not a regular file",
        None,
    );
    assert!(t0.elapsed() < Duration::from_secs(30), "{:?}", t0.elapsed());
}

/// A `periods.csv`-like profile of `rows` periods, each with `arrival_us`.
fn profile(path: &Path, rows: usize, arrival_us: &str) {
    let mut s = String::from("seq,arrival_us\n");
    for k in 0..rows {
        s.push_str(&format!("{k},{arrival_us}\n"));
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_latency_profile_short_far_out_of_range_or_inside_the_output_is_refused() {
    // #11: 100 rows for 1 000 periods wrapped silently; 1e300 µs dropped every command
    // without a word. #20: a profile in --out would be removed with the earlier run's
    // files.
    let dir = scratch("profile");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let short = dir.join("short.csv");
    profile(&short, 100, "200");
    let far = dir.join("far.csv");
    profile(&far, 1000, "1e300");
    let args = |p: &Path| {
        vec![
            "run".to_string(),
            "--mode".into(),
            "lockstep".into(),
            "--duration".into(),
            "1".into(),
            "--rms-from".into(),
            "0".into(),
            "--latency-profile".into(),
            p.to_str().unwrap().into(),
            "--out".into(),
            o.into(),
        ]
    };
    let run = |p: &Path| supervisor(&args(p));
    let refused_with = |p: &Path, says: &str| {
        let a = args(p);
        refused(
            &a.iter().map(String::as_str).collect::<Vec<_>>(),
            says,
            None,
        );
    };
    refused_with(
        &short,
        "the latency profile has 100 periods and this run 1000",
    );
    refused_with(&far, "more than");
    // A good one runs, and the run keeps a copy of it.
    let good = dir.join("good.csv");
    profile(&good, 1000, "200");
    assert_ok(&run(&good));
    assert_eq!(
        std::fs::read(out.join("latency-profile.csv")).unwrap(),
        std::fs::read(&good).unwrap()
    );
    // A profile inside --out is refused, and stays.
    std::fs::copy(&good, out.join("periods.csv")).unwrap();
    let inside = out.join("periods.csv");
    refused_with(&inside, "move it out of that directory");
    assert!(inside.is_file());
}

#[test]
fn float_flags_out_of_range_are_refused_before_any_work() {
    // #13, #16, #17, #21.
    let dir = scratch("float-flags");
    let d = dir.to_str().unwrap();
    for (args, says) in [
        (
            vec!["budget", "--resolution-us", "1e-300", "--out", d],
            "--resolution-us",
        ),
        (
            vec!["doctor", "--miss-fraction", "2"],
            "--miss-fraction 2 is invalid",
        ),
        (
            vec!["doctor", "--miss-fraction", "nan"],
            "--miss-fraction NaN is invalid",
        ),
        (
            vec!["doctor", "--seconds", "nan"],
            "--seconds NaN is invalid",
        ),
        (
            vec!["doctor", "--loop-us", "1e12"],
            "--loop-us 1000000000000 is invalid",
        ),
        (
            vec![
                "run",
                "--duration",
                "3",
                "--swap",
                "2.999s:1:pbvc2",
                "--out",
                d,
            ],
            "swap",
        ),
    ] {
        let t0 = Instant::now();
        refused(&args, says, None);
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "{args:?}: {:?}",
            t0.elapsed()
        );
    }
}

#[test]
fn a_joint_whose_controller_died_shows_in_status_with_what_drives_it() {
    // #19: after both controllers died, status showed "controllers": [] and nothing of
    // the joints' fallback.
    let run = StackRun::new("status-dead")
        .duration(8.0)
        .args(&["--hold-periods", "20"]);
    let mut child = run.spawn();
    wait_running(&run.id);
    for name in ["controller-0", "controller-1"] {
        signal(run.pid_of(name), libc::SIGKILL);
    }
    let on_fallback = wait_for(Duration::from_secs(5), || {
        let out = supervisor(&["status", "--run-id", &run.id, "--json"]);
        let Ok(v) = serde_json::from_slice::<serde_json::Value>(&out.stdout) else {
            return false;
        };
        v["without_controller"]
            .as_array()
            .is_some_and(|a| a.len() == 2 && a.iter().all(|u| u["driven_by"] == "fallback"))
    });
    let table = supervisor(&["status", "--run-id", &run.id]);
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        on_fallback,
        "status never showed both joints on the fallback"
    );
    let said = String::from_utf8_lossy(&table.stdout);
    assert!(
        said.contains("joint 0: no controller in charge; on the fallback"),
        "{said}"
    );
}

#[test]
fn an_executable_is_resolved_once_the_path_checked_is_the_one_run_and_written() {
    // #6: `exec = "myctl"` was checked as ./myctl and run from PATH; #20: a relative
    // exec was written cwd-relative into OUT/config.toml.
    let dir = scratch("exec-path");
    std::fs::create_dir_all(&dir).unwrap();
    std::os::unix::fs::symlink(custom_law_bin(), dir.join("myctl")).unwrap();
    let run = custom_on_joint_1(StackRun::new("exec-path").lockstep().duration(1.0), "myctl");
    // PATH holds another `myctl` that fails: it must never be the one that runs.
    let decoy = dir.join("decoy");
    std::fs::create_dir_all(&decoy).unwrap();
    script(&decoy.join("myctl"), "echo decoy >&2; exit 7\n");
    let out = run
        .command()
        .current_dir(&dir)
        .env("PATH", format!("{}:/usr/bin:/bin", decoy.display()))
        .output()
        .unwrap();
    assert_ok(&out);
    let toml = std::fs::read_to_string(run.path("config.toml")).unwrap();
    let abs = dir.join("myctl");
    assert!(
        toml.contains(&format!("exec = {:?}", abs.to_str().unwrap())),
        "{toml}"
    );
    // A name that is no file in the current directory is refused (PATH not searched).
    let out = run
        .clone()
        .args(&["--set", "joints[1].exec=\"nosuch\""])
        .command()
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("PATH is not searched"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn a_recording_cut_short_is_replayed_up_to_its_last_whole_record() {
    // #22: the recording of a `kill -9`'d run was refused ("Bad magic number").
    let run = StackRun::new("cut-rec").lockstep().duration(2.0);
    let file = run.path("run.mcap");
    let run = run.args(&["--record", file.to_str().unwrap()]);
    assert_ok(&run.output());
    let bytes = std::fs::read(&file).unwrap();
    let cut = run.path("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = supervisor(&[
        "replay",
        cut.to_str().unwrap(),
        "--joint",
        "0",
        "--tolerance",
        "0",
        "--out",
        run.path("replayed").to_str().unwrap(),
    ]);
    assert_ok(&out);
    assert!(
        stderr(&out).contains("was not finished by its writer"),
        "{}",
        stderr(&out)
    );
    let j = Json::read(&run.path("replayed/replay.json"));
    let compared = j.u64("comparison.compared");
    assert!(compared > 0 && compared < 2000, "compared {compared}");
    assert_eq!(j.f64("comparison.max_abs_diff"), 0.0);
}

#[test]
fn simulate_says_its_disturbance_in_words() {
    // #23: "pbvc1 tracking (None)", "(Chirp { amplitude: 3.0, … })".
    let dir = scratch("sim-words");
    for (extra, says) in [
        (&[][..], "(no disturbance)"),
        (&["--disturbance", "chirp"][..], "chirp"),
    ] {
        let mut a = vec!["simulate", "--duration", "1", "--rms-from", "0", "--out"];
        a.push(dir.to_str().unwrap());
        a.extend_from_slice(extra);
        let out = supervisor(&a);
        assert_ok(&out);
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(
            said.contains(says) && !said.contains("None") && !said.contains('{'),
            "{said}"
        );
    }
}
