//! Lockstep: the stack's trace equals the in-process run's, bit for bit, in every wake
//! mode, and the loops allocate nothing.

use super::*;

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
        let run = StackRun::new(law)
            .out(stack.clone())
            .lockstep()
            .args(&common);
        let id = run.id.clone();
        assert_ok(&run.output());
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
        assert_no_leftovers(&id);
    }
}

#[test]
fn every_wake_mode_gives_the_same_lockstep_trace() {
    let common = ["--mode", "lockstep", "--duration", "1", "--rms-from", "0"];
    let mut traces = Vec::new();
    for wake in ["blocking", "spin", "poll"] {
        let run = StackRun::new(&format!("wake-{wake}"))
            .args(&["--wake", wake])
            .args(&common);
        assert_ok(&run.output());
        traces.push(std::fs::read(run.path("trace.csv")).unwrap());
        assert_no_leftovers(&run.id);
    }
    assert!(
        traces[0] == traces[1] && traces[1] == traces[2],
        "the wake mode changed the numbers"
    );
}

#[test]
fn steady_state_loops_allocate_nothing_of_their_own() {
    let run = StackRun::new("alloc").lockstep().duration(2.0);
    assert_ok(&run.output());
    // Each process's own count: 0 in the loop; iceoryx2 0.10 allocates one Rc per
    // loaned sample (2 000 states; 1 999 commands, the final state is not answered).
    for (who, counters, sent) in [
        ("plant", run.plant(), 2000),
        ("controller 1", run.controller(1), 1999),
        ("controller 2", run.controller(2), 1999),
    ] {
        assert_eq!(counters.u64("loop_allocations"), 0, "{who}: {counters}");
        assert_eq!(
            counters.u64("iceoryx2_loan_allocations"),
            sent,
            "{who}: {counters}"
        );
    }
    let c = run.counters();
    assert_eq!(c.u64("supervisor_loop_allocations"), 0, "{c}");
    // The supervisor counts from its loop's second period: exactly one loan per plant
    // command it forwarded from there (2 000 in all, less those forwarded before the
    // count began — under load the loop may run several periods in its first drain).
    let loans = c.u64("supervisor_iceoryx2_loan_allocations");
    let before = c.u64("supervisor_commands_before_count");
    assert!((1..2000).contains(&before), "{c}");
    assert_eq!(loans, 2000 - before, "one loan per command counted: {c}");
}

#[test]
fn a_runs_config_toml_reproduces_its_lockstep_trace_byte_for_byte() {
    let first = StackRun::new("toml-first").lockstep().duration(3.0).args(&[
        "--scenario",
        "regulation",
        "--set",
        "joints[1].gains.pbvc1.k=120",
        // A swap to another law: in lockstep its switch falls on the same state in
        // every run (the loop waits for the shadow's answers), so it reproduces too.
        "--swap",
        "1s:0:pbvc2",
    ]);
    assert_ok(&first.output());
    let config = first.path("config.toml");
    let second = StackRun::new("toml-again").args(&["--config", config.to_str().unwrap()]);
    assert_ok(&second.output());
    assert!(
        std::fs::read(first.path("trace.csv")).unwrap()
            == std::fs::read(second.path("trace.csv")).unwrap(),
        "the written config.toml did not reproduce the run"
    );
    assert_eq!(
        second
            .counters()
            .get("roles.swaps")
            .as_array()
            .unwrap()
            .len(),
        1
    );
}

#[test]
fn the_four_joint_example_runs_its_mixed_laws_with_a_standby_and_a_swap() {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/four-joint.toml");
    let run = StackRun::new("fourjoint")
        .args(&["--config", file.to_str().unwrap()])
        .lockstep()
        .duration(9.0);
    assert_ok(&run.output());
    let c = run.counters();
    let swaps = c.get("roles.swaps").as_array().unwrap().clone();
    assert_eq!(swaps.len(), 1, "{swaps:?}");
    assert_eq!(
        (swaps[0]["joint"].as_u64(), swaps[0]["to_law"].as_str()),
        (Some(3), Some("pbvc2"))
    );
    assert_eq!(c.per_joint("gate.accepted").len(), 4);
    let m = run.metrics();
    assert_eq!(m.get("periods").as_u64(), Some(9000));
}

#[test]
fn simulate_paper_prints_and_writes_every_case_with_figures_its_traces_confirm() {
    let dir = scratch("simpaper");
    let o = supervisor(&["simulate", "--paper", "--out", dir.to_str().unwrap()]);
    assert_ok(&o);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let cases = json(&dir.join("paper.json"));
    let cases = cases.as_array().unwrap();
    let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "regulation-pbvc1-none",
            "regulation-pbvc2-none",
            "tracking-pbvc1-none",
            "tracking-pbvc2-none",
            "tracking-pbvc1-chirp",
            "tracking-pbvc2-chirp",
            "tracking-torque-chirp"
        ]
    );
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let case = dir.join(name);
        // The case's own trace gives the RMS (44) it reports, over 5 s ≤ t ≤ 15 s.
        let trace = std::fs::read_to_string(case.join("trace.csv")).unwrap();
        let t = column(&trace, "t_s");
        let rms = numbers(&c["rms_error_rad"]);
        for (j, want) in rms.iter().enumerate() {
            let e = column(&trace, &format!("e{j}_rad"));
            let w: Vec<f64> = e
                .iter()
                .zip(&t)
                .filter(|(_, &t)| (5.0..=15.0).contains(&t))
                .map(|(e, _)| *e)
                .collect();
            assert!(w.len() >= 9999, "{name}: {} rows in the window", w.len());
            let got = (w.iter().map(|x| x * x).sum::<f64>() / w.len() as f64).sqrt();
            assert!(
                (got - want).abs() <= 1e-9 * want,
                "{name} joint {j}: the trace's RMS {got} vs the reported {want}"
            );
            // …and the table prints it (4 significant digits).
            assert!(
                stdout.contains(&format!("{want:.4e}")),
                "{name} joint {j}: {want:.4e} not in\n{stdout}"
            );
        }
        // The torque law (45) drives the arm without motors: no currents to draw.
        let mut figs = vec!["angles", "errors", "inputs"];
        if c["law"] != "torque" {
            figs.push("currents");
        }
        if name.ends_with("chirp") {
            figs.push("disturbance");
        }
        for fig in figs {
            let path = case.join(format!("figures/{fig}.svg"));
            let svg = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(
                svg.contains("<polyline") || svg.contains("<path"),
                "{name}/{fig}"
            );
        }
    }
    assert!(dir.join("comparison-chirp.svg").exists());
}
