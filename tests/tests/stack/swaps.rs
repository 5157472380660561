//! Hot swaps: bit-identical same-law swaps, bumpless swaps between laws, a hundred
//! swaps in one run.

use super::*;

#[test]
fn same_law_swaps_leave_the_lockstep_trace_bit_identical() {
    let dir = scratch("swap-same");
    let common = ["--duration", "6", "--rms-from", "1"];
    let reference = simulate_trace(&dir.join("sim"), &common);
    let run = StackRun::new("swapsame")
        .out(dir.join("stack"))
        .lockstep()
        .args(&common)
        .args(&[
            "--swap",
            "2s:0:pbvc1",
            "--swap",
            "3s:1:pbvc1",
            "--swap",
            "4s:0:pbvc1",
            "--swap",
            "5s:1:pbvc1",
            "--swap",
            "5.5s:0:pbvc1",
        ]);
    let (stack, id) = (run.dir.clone(), run.id.clone());
    assert_ok(&run.output());
    let c = json(&stack.join("counters.json"));
    let swaps = c["roles"]["swaps"].as_array().unwrap();
    assert_eq!(swaps.len(), 5, "{c}");
    // From the third swap on, the controller retired came from a spare: its process
    // goes back to being one when the run wants a spare more (which depends on how
    // fast the refills started: not fixed in lockstep). Each that did is in the events
    // and the count, and its life's counters say it took over and was retired so.
    let recycled: Vec<u64> = c["roles"]["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| {
            let e = e.as_str()?;
            let name = e
                .split_once(" goes back to being a spare")
                .map(|(n, _)| n)?;
            name.rsplit(|ch: char| !ch.is_ascii_digit())
                .next()?
                .parse()
                .ok()
        })
        .collect();
    assert_eq!(c["roles"]["spares_recycled"], recycled.len(), "{c}");
    for id in &recycled {
        assert!(
            swaps
                .iter()
                .any(|s| s["from_instance"].as_u64() == Some(*id)),
            "{id} was retired by a swap: {c}"
        );
        let life = json(&stack.join(format!("controller.{id}.json")));
        assert_eq!(life["retired_to_spare"], true, "{life}");
        assert_eq!(life["took_over"], true, "{life}");
    }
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
        numbers(&g["rejected_stale"]).iter().sum::<f64>() <= 5.0,
        "{g}"
    );
    let trace = std::fs::read(stack.join("trace.csv")).unwrap();
    assert!(
        trace == reference,
        "a same-law swap changed the applied voltages"
    );
    assert_no_leftovers(&id);
}

#[test]
fn swap_between_laws_is_bumpless_and_keeps_tracking() {
    let dir = scratch("swap-cross");
    let plain = String::from_utf8(simulate_trace(&dir.join("sim"), &[])).unwrap();
    let pbvc2 = json(&{
        simulate_trace(&dir.join("sim2"), &["--law", "pbvc2"]);
        dir.join("sim2/metrics.json")
    });
    let run = StackRun::new("swapcross")
        .out(dir.join("stack"))
        .lockstep()
        .args(&["--swap", "8s:0:pbvc2", "--swap", "10s:1:pbvc2"]);
    let (stack, id) = (run.dir.clone(), run.id.clone());
    assert_ok(&run.output());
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
    // Lockstep: the hand-over falls on the same state in every run — start (1 state),
    // warm-up and the roster's lead after the request.
    for s in &swaps {
        let (req, from) = (
            s["requested_seq"].as_u64().unwrap(),
            s["active_from_seq"].as_u64().unwrap(),
        );
        assert_eq!(from, req + 13, "{s}");
    }
    assert_no_leftovers(&id);
}

#[test]
fn a_hundred_swaps_in_one_realtime_run_leave_no_process_or_shared_memory_behind() {
    // A swap every 110 ms, the joints in turn (each joint every 220 ms: a swap from a
    // warm spare is in charge in about 15 ms and its predecessor a spare again soon
    // after). The last is asked at 11.09 s; 1.41 s after it leaves its replacement time
    // to warm up on a loaded host (with 0.45 s it was still warming up at the end,
    // twice at 3 test threads).
    let swaps: Vec<String> = (0..100)
        .map(|i| format!("{}ms:{}:pbvc1", 200 + 110 * i, i % 2))
        .collect();
    let mut run = StackRun::new("swap100").duration(12.5);
    for s in &swaps {
        run = run.args(&["--swap", s]);
    }
    let (dir, id) = (run.dir.clone(), run.id.clone());
    assert_ok(&run.output());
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
    assert_eq!(c["periods_recorded"], 12500);
    // What the swaps cost the loop, bounded: today a swap spawns its process inside the
    // run and costs up to ≈ 18 stack-made misses under the suite's load (measured: 5.8–
    // 11.5 % of 15 500 periods over 9 runs); 25 % — 39 a swap — is a swap that
    // stalls the loop. The bench measures the cost; this catches its blow-up.
    assert_stack_misses_below(&c, 0.25);
    // No controller process survives the run: none has this run's config on its
    // command line any more.
    let needle = dir.join("config.json").display().to_string();
    let alive_with_cfg = pids_naming(&needle)
        .into_iter()
        .filter(|&pid| alive(pid))
        .count();
    assert_eq!(alive_with_cfg, 0, "controller processes leaked");
    assert_no_leftovers(&id);
}

#[test]
fn a_swapped_in_controller_runs_on_the_cores_the_first_ones_got() {
    // A supervisor pinned to a core spawns from off that core; a controller it starts
    // later must still get the launch cores (not the pinned supervisor's complement).
    let last = std::thread::available_parallelism().map_or(1, |n| n.get()) - 1;
    let run = StackRun::new("swapcpus").lockstep().duration(2.0).args(&[
        "--cpu-supervisor",
        &last.to_string(),
        "--swap",
        "0.5s:0:pbvc2",
    ]);
    assert_ok(&run.output());
    assert_eq!(
        run.counters().get("roles.swaps").as_array().unwrap().len(),
        1
    );
    let first = run.controller(2).u64("cpu_mask");
    let swapped_in = run.controller(3).u64("cpu_mask");
    assert!(first != 0);
    assert_eq!(swapped_in, first, "masks {swapped_in:#b} vs {first:#b}");
    run.assert_clean(&[]);
}

#[test]
fn a_scripted_swap_that_has_not_taken_charge_when_the_run_ends_is_a_fault() {
    // A swap requested too close to the end to finish is refused before the run
    // (issue 36 #21: 12 periods at least).
    let early = StackRun::new("unfinished-refused")
        .lockstep()
        .duration(1.0)
        .args(&["--swap", "0.995s:0:pbvc2"]);
    let out = early.output();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("a swap takes at least 12 periods"),
        "{}",
        stderr(&out)
    );
    // Lockstep, so the swap's timing is the run's own: a replacement that never comes
    // within a bump bound of 1 nV of the applied voltage stays in shadow (up to 500
    // periods) and is still there when the run ends, 100 periods later.
    let run = StackRun::new("unfinished").lockstep().duration(1.0).args(&[
        "--swap",
        "0.9s:0:pbvc2",
        "--swap-bump-v",
        "1e-9",
    ]);
    let out = run.output();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("1 swap(s) the run asked for had not taken charge when it ended: joint 0: scripted swap at state 900 (to pbvc2)"),
        "{err}"
    );
    let c = run.counters();
    assert_eq!(c.get("roles.unfinished_swaps").as_array().unwrap().len(), 1);
    assert_eq!(c.get("roles.swaps").as_array().unwrap().len(), 0);
    assert_eq!(c.get("verdict.ending"), "completed_with_faults");
    run.assert_clean(&[]);
}
