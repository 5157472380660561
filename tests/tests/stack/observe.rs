//! Seeing a run: the MCAP recording read back with the `mcap` crate, replay against a
//! candidate controller, and the live view (`supervisor top`) of the telemetry.

use super::*;

#[test]
fn a_recorded_run_reads_back_whole_with_schemas_and_its_commands_match_the_trace() {
    // The paper's 15 s: in lockstep the loop outruns the writer (it encodes every
    // message), so it must wait for room rather than drop (see `writer::ROOM_WAIT`).
    let run = StackRun::new("rec-whole").lockstep();
    let file = run.path("run.mcap");
    let run = run.args(&["--record", file.to_str().unwrap(), "--swap", "5s:1:pbvc2"]);
    assert_ok(&run.output());
    let m = read_mcap(&file);
    // Schemas: JSON Schema for every topic, with their fields.
    for (topic, name, field) in [
        ("/state", "edrm.JointState", "qd_rad_s"),
        ("/command", "edrm.PlantCommand", "fate"),
        ("/roster", "edrm.Roster", "active"),
        ("/events", "edrm.Event", "text"),
        ("/telemetry", "edrm.Telemetry", "hops"),
    ] {
        let (n, enc, schema) = &m.schemas[topic];
        assert_eq!((n.as_str(), enc.as_str()), (name, "jsonschema"), "{topic}");
        assert!(schema["properties"][field].is_object(), "{topic}: {schema}");
    }
    // Nothing lost: every channel's sequence numbers run from 0 without a gap, and
    // every state 0..=15000 (15000 is the final one) is there once, in order.
    for (topic, msgs) in &m.topics {
        let seqs: Vec<u32> = msgs.iter().map(|(s, _)| *s).collect();
        let want: Vec<u32> = (0..msgs.len() as u32).collect();
        assert_eq!(seqs, want, "{topic}: a gap in the sequence numbers");
    }
    let states: Vec<u64> = m.topics["/state"]
        .iter()
        .map(|(_, v)| v["seq"].as_u64().unwrap())
        .collect();
    assert_eq!(states, (0..=15_000).collect::<Vec<u64>>());
    // The commands, per period and joint, are the trace's commanded inputs bit for
    // bit; in lockstep every one came from its controller in charge.
    let commands = &m.topics["/command"];
    assert_eq!(commands.len(), 15_000);
    for j in 0..2 {
        let trace = run.column(&format!("v_cmd{j}_v"));
        let applied = run.column(&format!("v_applied{j}_v"));
        assert_eq!(trace.len(), 15_000);
        for (k, (_, c)) in commands.iter().enumerate() {
            assert_eq!(c["seq"].as_u64(), Some(k as u64));
            assert_eq!(
                f(&c["commanded"][j]).to_bits(),
                trace[k].to_bits(),
                "joint {j} period {k}"
            );
            assert_eq!(
                f(&c["sent"][j]).to_bits(),
                applied[k].to_bits(),
                "joint {j} period {k}: forwarded = applied in lockstep"
            );
            assert_eq!(c["fate"][j], "accepted", "joint {j} period {k}");
        }
    }
    // The roster: the start and the swap's hand-over; the events name the swap.
    let rosters = &m.topics["/roster"];
    assert!(rosters.len() >= 2, "{rosters:?}");
    assert_ne!(
        rosters[0].1["active"][1],
        rosters.last().unwrap().1["active"][1],
        "joint 1 changed hands"
    );
    assert!(
        m.topics["/events"]
            .iter()
            .any(|(_, e)| e["text"].as_str().unwrap().contains("swap")),
        "{:?}",
        m.topics["/events"]
    );
    assert!(!m.topics["/telemetry"].is_empty());
    // The configuration rides along: the same run as config.json says.
    let cfg: serde_json::Value = serde_json::from_str(&m.metadata["config"]["json"]).unwrap();
    assert_eq!(cfg, json(&run.path("config.json")));
    assert!(m.metadata["config"]["toml"].contains("rate_hz = 1000"));
    // And the run says what it recorded.
    let c = run.counters();
    assert_eq!(c.u64("records.recorded./state"), 15_001);
    assert_eq!(c.u64("records.record_entries_lost"), 0);
    assert_eq!(c.u64("records.rows_not_streamed"), 0);
}

#[test]
fn replaying_the_recorded_law_gives_zero_and_another_law_a_reported_difference() {
    let run = StackRun::new("replay").lockstep().duration(2.0);
    let file = run.path("run.mcap");
    let run = run.args(&["--record", file.to_str().unwrap()]);
    assert_ok(&run.output());
    let (_, j) = replay(&file, 0, &["--tolerance", "0"], &run.path("same"));
    assert_eq!(j.u64("comparison.compared"), 2000);
    assert_eq!(j.f64("comparison.max_abs_diff"), 0.0);
    assert!(j.get("comparison.first_divergence").is_null());
    // The same law by path (a candidate executable): the same zero.
    let by_exec = run.path("by-exec");
    let ctl = bin("controller");
    let exec = ["--exec", ctl.to_str().unwrap(), "--tolerance", "0"];
    replay(&file, 1, &exec, &by_exec);
    // Law (33) against a law (24) recording: a difference, reported, with a figure.
    let other = run.path("other");
    let (out, j) = replay(&file, 1, &["--law", "pbvc2"], &other);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(text.contains("first divergence at state"), "{text}");
    assert!(j.f64("comparison.max_abs_diff") > 1.0, "{j}");
    assert!(j.f64("comparison.rms_diff") > 0.1, "{j}");
    assert_eq!(j.str("candidate_law"), "pbvc2");
    // The recorded commands and the difference as whole curves, the replayed ones
    // dashed over the recorded (a polyline per dash).
    let lines = svg_polylines(&other.join("replay.svg"));
    let curves: Vec<usize> = lines.iter().copied().filter(|&n| n > 100).collect();
    assert_eq!(curves.len(), 2, "recorded, difference: {curves:?}");
    let dashes = lines.iter().filter(|&&n| (4..=100).contains(&n)).count();
    assert!(dashes >= 50, "the replayed commands' dashes: {dashes}");
    // Judged against a tolerance, the same difference fails (exit status 1).
    let file = file.to_str().unwrap();
    let out = supervisor(&[
        "replay",
        file,
        "--joint",
        "1",
        "--law",
        "pbvc2",
        "--tolerance",
        "0.01",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("exceeds --tolerance 0.01"));
    // Bad input: told what was wrong.
    for (args, want) in [
        (vec!["--joint", "5"], "--joint 5 is out of range"),
        (
            vec!["--joint", "0", "--law", "torque"],
            "cannot be compared",
        ),
    ] {
        let mut a = vec!["replay", file];
        a.extend(args);
        let out = supervisor(&a);
        assert_eq!(out.status.code(), Some(2), "{out:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(want),
            "{out:?}"
        );
    }
    let out = supervisor(&["replay", "/nonexistent.mcap", "--joint", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.mcap"));
}

#[test]
fn top_shows_a_running_stack_to_viewers_that_come_and_go() {
    let run = StackRun::new("top").duration(8.0).args(&["--standby"]);
    let child = run.spawn();
    wait_running(&run.id);
    // The viewers' services come with the record writer, after the loop's: under a
    // loaded machine a viewer may otherwise come first (seen once: "events: DoesNotExist").
    let viewed = |leaf: &str| services::service_name(&run.id, leaf);
    assert!(
        wait_for(Duration::from_secs(20), || {
            let s = leftovers(&run.id).services;
            s.contains(&viewed("events")) && s.contains(&viewed("telemetry"))
        }),
        "the viewers' services did not come up"
    );
    // The watch socket is there while the run goes (viewers read it, no iceoryx2 node).
    let watch = ipc_types::watch_socket::path(&run.id).expect("a watch socket path");
    assert!(watch.exists(), "{} while the run goes", watch.display());
    // 20 viewers, one after the other, each opening the telemetry, drawing a frame
    // and closing; each sees the stack. Every fourth subscribes to the services
    // instead of the socket: the same frame.
    let mut seen = Vec::new();
    for i in 0..20 {
        let via: &[&str] = if i % 4 == 3 { &["--via-service"] } else { &[] };
        let out = supervisor(&[&["top", "--run-id", &run.id, "--once"], via].concat());
        assert_ok(&out);
        let frame = String::from_utf8_lossy(&out.stdout).to_string();
        for want in [
            run.id.as_str(),
            "realtime 1000 Hz, 2 joints",
            "loop",
            "standby pbvc1",
            "q quits",
        ] {
            assert!(frame.contains(want), "{want:?} not in\n{frame}");
        }
        let snapshot: u64 = frame
            .split("snapshot ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .expect("a snapshot number");
        seen.push(snapshot);
    }
    assert!(
        seen.windows(2).all(|w| w[0] <= w[1]),
        "snapshots in order: {seen:?}"
    );
    let out = child.wait_with_output().unwrap();
    assert_ok(&out);
    let c = run.counters();
    assert!(c.u64("records.telemetry_published") >= 20, "{c}");
    // Twenty viewers coming and going do not make the stack lose its loop.
    assert_stack_misses_below(&c.0, MAX_STACK_MISS_FRACTION);
    // A stack that does not exist is said so.
    let out = supervisor(&["top", "--run-id", "no-such-run", "--once"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("no telemetry of a stack with run id \"no-such-run\""),
        "{out:?}"
    );
    // The viewers left nothing behind.
    assert!(leftovers(&run.id).is_empty(), "{:?}", leftovers(&run.id));
}

#[test]
fn status_every_watches_from_one_connection_until_the_run_ends() {
    let run = StackRun::new("watch").duration(3.0);
    let child = run.spawn();
    wait_running(&run.id);
    // Asks every 0.2 s until the run's control desk says it has ended (or closes):
    // bounded by the run, each ask by its own 5-s timeout.
    let out = supervisor(&["status", "--run-id", &run.id, "--every", "0.2", "--json"]);
    assert_ok(&out);
    let answers: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    // At least 3 of the ~12 a 3-s run gives at 0.2 s (a loaded machine delays some).
    assert!(answers.len() >= 3, "{out:?}");
    for a in &answers {
        assert_eq!(a["run_id"], run.id.as_str(), "{a}");
        assert_eq!(a["controllers"].as_array().map(Vec::len), Some(2), "{a}");
    }
    let states: Vec<u64> = answers.iter().filter_map(|a| a["state"].as_u64()).collect();
    assert_eq!(states.len(), answers.len());
    assert!(
        states.windows(2).all(|w| w[0] <= w[1]) && states.first() < states.last(),
        "the run moves on between answers: {states:?}"
    );
    assert_ok(&child.wait_with_output().unwrap());
    // Nothing is left: neither the watcher's node nor the desk's.
    assert!(leftovers(&run.id).is_empty(), "{:?}", leftovers(&run.id));
    // A period under 1 ms is refused before anything is asked.
    let out = supervisor(&["status", "--run-id", &run.id, "--every", "0"]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(stderr(&out).contains("at least 0.001"), "{out:?}");
}
