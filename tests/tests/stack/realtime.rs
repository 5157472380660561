//! Realtime runs: misses counted and reported, every hop's histogram, the bench.

use super::*;

#[test]
fn realtime_run_counts_and_reports_deadline_misses() {
    let run = StackRun::new("rt").args(&["--duration", "2", "--rms-from", "1"]);
    let o = run.output();
    assert_ok(&o);
    let c = run.counters();
    assert_eq!(c.u64("periods_recorded"), 2000);
    assert_eq!(c.str("ending"), "completed");
    let misses = c.u64("deadline_misses");
    assert_stack_misses_below(&c.0, MAX_STACK_MISS_FRACTION);
    let frac = c.f64("deadline_miss_fraction");
    assert!((frac - misses as f64 / 2000.0).abs() < 1e-12);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!("deadline misses {misses} (")),
        "{stdout}"
    );
    // The plant's running count (carried in every state) against its per-period flags
    // (`STATE_MISSED`, one per state): periods.csv marks each missed period, and
    // misses.csv has a row for each, with its cause.
    let periods = std::fs::read_to_string(run.path("periods.csv")).unwrap();
    assert_eq!(periods.lines().count(), 2001, "a row per period");
    let flagged = column(&periods, "missed")
        .iter()
        .filter(|&&m| m == 1.0)
        .count() as u64;
    assert_eq!(flagged, misses, "periods.csv against the plant's count");
    let rows = std::fs::read_to_string(run.path("misses.csv")).unwrap();
    assert_eq!(rows.lines().count() as u64, misses + 1, "misses.csv");
    // Every bad period counted once: misses, holds, unknown and watchdog periods add up,
    // and no miss goes uncounted among them.
    let total = c.u64("bad_periods.total");
    let parts = ["missed", "held", "lost", "watchdog"].map(|k| c.u64(&format!("bad_periods.{k}")));
    assert_eq!(parts.iter().sum::<u64>(), total, "{c}");
    assert!(
        parts[0] + parts[2] + parts[3] >= misses,
        "a miss left uncounted: {c}"
    );
    assert!(
        stdout.contains(&format!("bad periods {total} (")),
        "{stdout}"
    );
    // The loop's latency is recorded for every period, missed ones too (no coordinated
    // omission): each of the 2000 periods closes with the state after it.
    let latency = json(&run.path("latency.json"));
    let lp = latency
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["hop"] == "loop")
        .unwrap_or_else(|| panic!("no loop hop in {latency}"));
    assert_eq!(lp["count"].as_u64(), Some(2000), "{latency}");
    // The plant's miss flags against the loop's own latency: a period whose command
    // reached the plant more than a period after the state went out reached it after
    // the next deadline, so it is a miss. Wherever a percentile of the loop is above
    // the period, at least that share of the periods must be counted missed.
    for (key, above) in [
        ("p50_us", 0.5),
        ("p90_us", 0.1),
        ("p99_us", 0.01),
        ("p999_us", 0.001),
        ("max_us", 0.0),
    ] {
        // 1 µs of slack for the histogram's 3 significant digits.
        if lp[key].as_f64().unwrap() > 1001.0 {
            let at_least = ((above * 2000.0) as u64).saturating_sub(1).max(1);
            assert!(
                misses >= at_least,
                "loop {key} {} µs > the period, but only {misses} misses counted",
                lp[key]
            );
        }
    }
    // Every period is in the trace: nothing lost, even with misses.
    assert_eq!(run.trace().lines().count(), 2001);
    assert_eq!(c.u64("lost_states"), 0);
    run.assert_clean(&[]);
}

#[test]
fn realtime_run_writes_every_hop_histogram() {
    let run = StackRun::new("hist").duration(1.0).args(&["--plot"]);
    let dir = run.dir.clone();
    let o = run.output();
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
    // `--plot`: the latency figure has one 6-point curve (p50, p90, p99, p99.9,
    // p99.99, max) per hop that recorded anything, and the misses figure exists.
    let recorded = rows
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["count"].as_u64().unwrap() > 0)
        .count();
    let curves = svg_polylines(&dir.join("figures/latency.svg"))
        .into_iter()
        .filter(|&n| n == 6)
        .count();
    assert_eq!(curves, recorded);
    svg_polylines(&dir.join("figures/misses.svg"));
    // The plant's period over time: every one of the 1 000 periods (the first has no
    // period before it), from periods.csv.
    let periods = std::fs::read_to_string(dir.join("periods.csv")).unwrap();
    assert_eq!(periods.lines().count(), 1 + 1000);
    // The tick → the plant's receipt of its command: within the period when it was on
    // time, past it (or unknown) when the period missed.
    for l in periods.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let (missed, arrival) = (f[4] == "1", f[5].parse::<f64>().ok());
        match arrival {
            Some(a) if !missed => assert!((0.0..=1000.0).contains(&a), "{l}"),
            // (Printed to 0.1 µs: a command 40 ns late reads 1000.0.)
            Some(a) => assert!(a >= 1000.0, "{l}"),
            None => assert!(missed || f[3].is_empty(), "{l}"),
        }
    }
    let period: Vec<usize> = svg_polylines(&dir.join("figures/period.svg"))
        .into_iter()
        .filter(|&n| n > 3)
        .collect();
    // The loop is drawn where it is known (a period whose command was never forwarded
    // has none).
    let known_loops = periods
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(3).is_some_and(|v| !v.is_empty()))
        .count();
    assert_eq!(&period[..3], &[999, 1000, known_loops], "{period:?}");
    // 1 000 periods: every one drawn (q whole per joint; q_d dashed over it).
    let angles: Vec<usize> = svg_polylines(&dir.join("figures/angles.svg"))
        .into_iter()
        .filter(|&n| n > 100)
        .collect();
    assert_eq!(angles, [1000; 2], "{angles:?}");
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
        // Two rounds are what the pooling below needs (a sum over rounds); the swap
        // section's one round is a plain run and one with swaps, 3 s each (the default
        // 3 × 2 of 16 s took 100 s).
        "--rounds",
        "2",
        "--swap-rounds",
        "1",
        "--ipc-samples",
        "200",
        "--config",
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../examples/tracking-pbvc2.toml")
            .to_str()
            .unwrap(),
        "--set",
        "v_max_v=30",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&o);
    // Every stack case runs the stack file's configuration (law (33), ±30 V) at the
    // bench's rate and length.
    let case = json(&dir.join("floors-1000hz/stack-0/config.json"));
    assert_eq!(case["joints"][1]["law"], "pbvc2");
    assert_eq!(case["v_max_v"], 30.0);
    assert_eq!(case["duration_s"], 1.0);
    let r = json(&dir.join("bench.json"));
    let floors: Vec<&str> = r["floors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert!(
        floors.contains(&"ipc one-way (blocking, 1000 Hz)"),
        "{floors:?}"
    );
    assert!(
        floors
            .iter()
            .any(|f| f.starts_with("timer wake-up lateness (")),
        "{floors:?}"
    );
    // The wake floor (a two-process futex ping-pong) is measured in the same run.
    assert!(
        floors.contains(&"wake floor: futex one-way, two processes, one core"),
        "{floors:?}"
    );
    // The highest rate each layer holds, from the one rate compared.
    let held = &r["rates_held"];
    assert_eq!(held["rates_hz"], serde_json::json!([1000]), "{held}");
    for layer in ["timer_hz", "topology_hz", "stack_hz", "stack_pooled_hz"] {
        assert!(
            held[layer].is_null() || held[layer] == 1000,
            "{layer}: {held}"
        );
    }
    let ipc = &r["floors"][0]["summary"];
    assert_eq!(ipc["count"], 200, "one one-way sample per round trip");
    let cases = r["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 1);
    assert_eq!(cases[0]["periods"], 1000);
    assert!(r["throughput"]["stack_periods_per_s"].as_f64().unwrap() > 0.0);
    let svg = std::fs::read_to_string(dir.join("bench.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("ipc one-way (blocking, 1000 Hz)"));
    let png = std::fs::read(dir.join("bench.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"), "bench.png is a PNG");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("Floors of this machine")
            && stdout.contains("Lockstep, 2 joints")
            && stdout.contains("Highest rate held of 1000 Hz"),
        "{stdout}"
    );
    // The comparison's verdict is on pooled counts, which add up over its rounds, and
    // both the pooled and the per-round figures are printed, with bad periods.
    let cmp = &r["comparisons"][0];
    let rounds = cmp["rounds"].as_array().unwrap();
    let sum = |f: &dyn Fn(&serde_json::Value) -> u64| rounds.iter().map(f).sum::<u64>();
    let v = &cmp["verdict"];
    assert_eq!(
        v["stack"]["bad"],
        sum(&|r| r["stack"]["misses"]["bad"].as_u64().unwrap())
    );
    assert_eq!(
        v["stack"]["of"],
        sum(&|r| r["stack"]["misses"]["of"].as_u64().unwrap())
    );
    assert_eq!(
        v["floor"]["bad"],
        sum(&|r| r["timer"]["late"]["bad"].as_u64().unwrap())
    );
    assert_eq!(v["stack"]["of"], 1000 * rounds.len() as u64);
    assert!(["meets", "misses", "not_applicable"].contains(&v["judgement"].as_str().unwrap()));
    assert!(
        stdout.contains("pooled over the rounds: miss floor ") && stdout.contains("bad periods "),
        "{stdout}"
    );
    assert_eq!(
        cases[0]["deadline_miss_fraction"], v["stack_miss"],
        "the table's row is pooled"
    );
    // The swap section: one round of `--swap-rounds 1`, a plain run and one with a swap
    // every 500 ms of its 3 s (5 swaps, every one from a warm spare).
    let w = &r["swap"];
    let runs = w["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2, "{w}");
    let with: Vec<bool> = runs
        .iter()
        .map(|r| r["with_swaps"].as_bool().unwrap())
        .collect();
    assert_eq!(with, [false, true], "round 0 runs plain first");
    assert_eq!(w["swaps"], 5, "{w}");
    assert_eq!(w["from_spare"], 5, "{w}");
    assert!(stdout.contains("Hot swaps"), "{stdout}");
}

#[test]
fn busy_polling_without_a_core_per_process_is_refused_before_anything_starts() {
    // `--wake poll` spins every process of the chain on a core of its own; with fewer
    // cores they take turns by the scheduler's slices (found: 98 % of the periods
    // missed on this 2-core machine). Pinned to one core here, so whatever the machine.
    let run = StackRun::new("rtpoll")
        .duration(1.0)
        .args(&["--wake", "poll"]);
    let o = Command::new("taskset")
        .args(["-c", "0"])
        .arg(bin("supervisor"))
        .args(run.command_line())
        .output();
    let Ok(o) = o else {
        println!("skipped: no taskset here");
        return;
    };
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("4 processes") && err.contains("this stack may use 1"),
        "{err}"
    );
    assert!(!run.path("config.json").exists(), "nothing started");
    run.assert_clean(&[]);
}

#[test]
fn a_realtime_run_in_the_spin_wake_mode_keeps_its_loop() {
    let run = StackRun::new("rtspin")
        .duration(1.5)
        .args(&["--wake", "spin"]);
    let o = run.output();
    assert_ok(&o);
    let c = run.counters();
    assert_eq!(c.u64("periods_recorded"), 1500);
    assert_eq!(c.str("ending"), "completed");
    assert_eq!(c.u64("lost_states"), 0);
    assert_eq!(run.trace().lines().count(), 1501);
    assert_stack_misses_below(&c.0, MAX_STACK_MISS_FRACTION);
    assert_eq!(json(&run.path("config.json"))["wake"], "spin");
    run.assert_clean(&[]);
}
