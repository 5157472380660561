//! The chaos run (issue 25): a soak with a fixed seed must hold every invariant, and its
//! checker must fail on a recording altered to break them.
//!
//! A test binary of its own: cargo runs test binaries one after another, so a soak never
//! runs beside the `stack` binary's realtime tests (its faults and its stack's processes
//! made theirs miss on this 2-core machine), and the soaks here run one at a time.

use std::borrow::Cow;
use std::path::Path;
use std::process::Output;
use tests::*;

/// The soaks of this file run one at a time: two side by side are some 20 processes on
/// this machine's 2 cores.
static ONE_SOAK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `supervisor soak --out OUT EXTRA…` with `env` set for the soak and the stack it runs,
/// and a plant watch of 100 periods: two soaks
/// side by side once starved both plants for 63 ms, which a run with the default watch
/// (20 periods, then still silent at the next look) takes for a hung plant and ends
/// (RELIABILITY.md, the chaos soak). The plant's stalls stay 3–8 ms whatever the watch.
fn soak_with(out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let _one = ONE_SOAK.lock().unwrap_or_else(|e| e.into_inner());
    let mut a = vec![
        "soak",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "miss_limit=100",
    ];
    a.extend_from_slice(extra);
    std::process::Command::new(bin("supervisor"))
        .args(&a)
        .envs(env.iter().copied())
        .output()
        .expect("running the soak")
}

fn text(out: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        stderr(out)
    )
}

/// The soak's rows by kind: (name, injected, skipped, survived, declared: none for a
/// CPU hog).
fn kinds(report: &serde_json::Value) -> Vec<(String, u64, u64, u64, Option<u64>)> {
    report["kinds"]
        .as_array()
        .expect("kinds")
        .iter()
        .map(|k| {
            let r = &k["row"];
            let n = |f: &str| r[f].as_u64().unwrap();
            (
                k["name"].as_str().unwrap().to_string(),
                n("injected"),
                n("skipped"),
                n("survived"),
                r["declared"].as_u64(),
            )
        })
        .collect()
}

/// The suite's one soak, run once for the tests that read it: its directory and the
/// soak's output. The checker's test alters a copy. 30 s at 80 faults a minute (issue
/// 39): the same 33 faults in half the time as 60 s at 40 (its 64 s were a fifth of the
/// test command's run), every kind three times over (the kinds are dealt from a deck,
/// each once in every 11 faults), 0.75 s apart on average instead of 1.5 s.
///
/// Its events are reworded (`EDRM_REWORD_EVENTS=1`: each text becomes `event N,
/// reworded`), so every invariant it holds — every fault declared among them — is
/// judged by the events' severities and tags alone, never their wording (issue 40).
fn the_soak() -> &'static (std::path::PathBuf, Output) {
    static SOAK: std::sync::OnceLock<(std::path::PathBuf, Output)> = std::sync::OnceLock::new();
    SOAK.get_or_init(|| {
        let dir = scratch("soak30");
        let out = soak_with(
            &dir,
            &[
                "--duration",
                "30",
                "--seed",
                "25",
                "--faults-per-minute",
                "80",
            ],
            &[("EDRM_REWORD_EVENTS", "1")],
        );
        (dir, out)
    })
}

#[test]
fn a_soak_with_a_fixed_seed_holds_every_invariant() {
    let (dir, out) = the_soak();
    let all = text(out);
    assert!(out.status.success(), "{all}");
    let report = json(&dir.join("soak.json"));
    assert_eq!(report["ok"], true, "{all}");
    for inv in report["invariants"].as_array().unwrap() {
        assert_eq!(inv["broken"], 0, "{inv}\n{all}");
    }
    let rows = kinds(&report);
    assert_eq!(rows.len(), 11);
    // Faults from 1 s to 28 s at 80 a minute, gaps of ½–1½ the 0.75-s mean: 24 to 73
    // planned (the seed's plan is fixed: 33; plan::tests checks plans); each is
    // injected or says why not (a stop or kill of a standby finds none only while one
    // is being replaced).
    let planned = report["planned"].as_u64().unwrap();
    assert!((24..=73).contains(&planned), "{all}");
    let injected: u64 = rows.iter().map(|r| r.1).sum();
    let skipped: u64 = rows.iter().map(|r| r.2).sum();
    assert_eq!(injected + skipped, planned, "{all}");
    assert!(skipped <= 3, "{all}");
    for (name, injected, _, survived, declared) in &rows {
        assert!(*injected >= 1, "{name} never injected\n{all}");
        let expected = (name != "CPU hog").then_some(*injected);
        assert_eq!(*declared, expected, "{name}\n{all}");
        assert_eq!(survived, injected, "{name}\n{all}");
    }
    assert!(all.contains("every invariant held"), "{all}");
    // ... with every event reworded: nothing read their wording.
    let events = std::fs::read_to_string(dir.join("run/events.log")).unwrap();
    let lines: Vec<&str> = events.lines().collect();
    assert!(lines.len() >= 20, "{events}");
    for l in &lines {
        assert!(l.ends_with(", reworded"), "an event not reworded: {l}");
    }
    // Nothing left: the checker looked, and so does the test.
    let id = report["run_id"].as_str().unwrap();
    assert!(leftovers(id).is_empty(), "{:?}", leftovers(id));
}

/// Rewrites the recording at `path` through `edit` (a message's topic and JSON → the
/// JSON to keep, or none to drop it), as a hand (or a bug) could alter it.
fn alter_recording(
    path: &Path,
    mut edit: impl FnMut(&str, serde_json::Value) -> Option<serde_json::Value>,
) {
    let bytes = std::fs::read(path).unwrap();
    let tmp = path.with_extension("altered");
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&tmp).unwrap());
        let mut w = mcap::Writer::new(file).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        for index in &summary.metadata_indexes {
            let m = mcap::read::metadata(&bytes, index).unwrap();
            w.write_metadata(&m).unwrap();
        }
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            if let Some(v) = edit(&m.channel.topic, v) {
                let data = serde_json::to_vec(&v).unwrap();
                w.write(&mcap::Message {
                    data: Cow::Owned(data),
                    ..m
                })
                .unwrap();
            }
        }
        w.finish().unwrap();
    }
    std::fs::rename(&tmp, path).unwrap();
}

#[test]
fn the_soak_check_fails_on_a_voltage_past_the_limit_an_unexplained_period_and_an_undeclared_fault()
{
    // The soak's directory, copied: the original stays for the other test. (This test
    // ran a 15-s soak of its own before; the suite's one has every kind of fault too.)
    let (soaked, out) = the_soak();
    assert!(out.status.success(), "{}", text(out));
    let dir = scratch("soakbad");
    let copied = std::process::Command::new("cp")
        .args(["-a", "--"])
        .arg(soaked.join("."))
        .arg(&dir)
        .status()
        .unwrap();
    assert!(copied.success(), "copying {}", soaked.display());
    let again = supervisor(&["soak", "--check", dir.to_str().unwrap()]);
    assert!(
        again.status.success(),
        "unchanged, it passes: {}",
        text(&again)
    );

    // A period that ran on time (not in misses.csv) for each alteration.
    let misses = std::fs::read_to_string(dir.join("run/misses.csv")).unwrap();
    let missed = ipc_types::run_files::read_misses_csv(&misses).unwrap();
    let on_time = |from: u64| {
        (from..)
            .find(|k| !missed.contains_key(k) && !missed.contains_key(&(k + 1)))
            .unwrap()
    };
    let (hot, gone) = (on_time(5000), on_time(9000));
    // The first rogue's window [ns]: a value of its forged 40 V forwarded in it.
    let report = json(&dir.join("soak.json"));
    let rogue = report["injected"]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["fault"]["kind"] == "rogue")
        .expect("a rogue among the soak's faults");
    let window = rogue["at_ns"].as_u64().unwrap()..rogue["end_ns"].as_u64().unwrap();
    let mut forged = None;
    alter_recording(&dir.join("run/recording.mcap"), |topic, mut v| {
        match topic {
            "/command"
                if forged.is_none()
                    && window.contains(&v["publish_ns"].as_u64().unwrap())
                    && v["fate"][1] == "accepted"
                    && on_time(v["seq"].as_u64().unwrap()) == v["seq"]
                    && v["seq"] != gone =>
            {
                forged = v["seq"].as_u64();
                v["sent"][1] = 40.0.into();
            }
            // The plant "applied" 45 V (limit 40) over period hot.
            "/state" if v["seq"] == hot + 1 => v["applied"][0] = 45.0.into(),
            // Nothing forwarded for period gone.
            "/command" if v["seq"] == gone => return None,
            // The rogue's declaration lost (found by its tag: the texts are reworded).
            "/events"
                if v["tags"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|t| t["kind"] == "stranger") =>
            {
                return None
            }
            _ => {}
        }
        Some(v)
    });
    let bad = supervisor(&["soak", "--check", dir.to_str().unwrap()]);
    let all = text(&bad);
    assert_eq!(bad.status.code(), Some(1), "{all}");
    for line in [
        format!("BROKEN voltage within ±v_max at period {hot}: joint 0: 45 V applied by the plant"),
        format!("BROKEN every period's input accounted for at period {hot}: joint 0: the plant applied 45 V"),
        format!("BROKEN every period's input accounted for at period {gone}: nothing was forwarded for the period and misses.csv does not list it"),
        format!("BROKEN every period's input accounted for at period {gone}: the plant applied"),
        "BROKEN every fault declared at period".to_string(),
        format!(
            "BROKEN forged commands never forwarded at period {}: joint 1: 40 V forwarded as accepted",
            forged.expect("a forwarded period in the rogue's window")
        ),
    ] {
        assert!(all.contains(&line), "{line:?} not in\n{all}");
    }
    assert!(all.contains("rogue publisher on joint"), "{all}");
    assert!(all.contains("broke"), "the closing line says so: {all}");
}

#[test]
fn a_soak_refuses_what_it_cannot_run_and_says_why() {
    let dir = scratch("soakrefuse");
    let d = dir.to_str().unwrap();
    for (args, says) in [
        (vec!["--duration", "5"], "--duration 5: from 10 to 86400 s"),
        (
            vec!["--faults-per-minute", "nan"],
            "--faults-per-minute NaN: from 0.1 to 600",
        ),
        (
            vec!["--config", "/nonexistent.toml"],
            "--config /nonexistent.toml: no such file",
        ),
    ] {
        let mut a = vec!["soak", "--out", d];
        a.extend_from_slice(&args);
        let out = supervisor(&a);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        assert!(stderr(&out).contains(says), "{args:?}: {}", text(&out));
    }
    // A stack file the run refuses: the run's own error comes back.
    let bad = scratch("soakrefuse-config").join("bad.toml");
    std::fs::write(&bad, "v_max_v = -1.0\n").unwrap();
    let out = supervisor(&["soak", "--out", d, "--config", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = stderr(&out);
    assert!(
        err.contains("before it answered") && err.contains("v_max_v"),
        "{err}"
    );
    let again = supervisor(&["soak", "--check", "/nonexistent"]);
    assert_eq!(again.status.code(), Some(2), "{}", text(&again));
    assert!(
        stderr(&again).contains("is /nonexistent a soak's --out?"),
        "{}",
        text(&again)
    );
}
