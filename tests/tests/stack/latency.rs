//! What latency does to the arm: emulated latency in lockstep and `simulate` (the same
//! trace from both, one trace per seed), arrival actuation refused where it has no
//! meaning, and every bad latency setting refused before anything starts.

use super::*;

#[test]
fn an_emulated_latency_gives_one_trace_in_the_stack_and_in_process() {
    let dir = scratch("latency-emulated");
    let common = [
        "--duration",
        "3",
        "--rms-from",
        "1",
        "--disturbance",
        "chirp",
    ];
    let latency = [
        "--delay-us",
        "2500",
        "--jitter-us",
        "700",
        "--latency-seed",
        "3",
    ];
    fn with<'a>(common: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [common, extra].concat()
    }
    let with = |extra: &[&'static str]| with(&common, extra);
    let plain = simulate_trace(&dir.join("plain"), &common);
    let sim = simulate_trace(&dir.join("sim"), &with(&latency));
    let again = simulate_trace(&dir.join("again"), &with(&latency));
    let other_seed = simulate_trace(
        &dir.join("seed4"),
        &with(&[
            "--delay-us",
            "2500",
            "--jitter-us",
            "700",
            "--latency-seed",
            "4",
        ]),
    );
    assert!(sim == again, "one seed, one trace");
    assert!(sim != other_seed, "another seed, another trace");
    assert!(sim != plain, "2.5 ms of latency changes the run");
    // A zero delay is the zero-order hold, bit for bit.
    assert!(simulate_trace(&dir.join("zero"), &with(&["--delay-us", "0"])) == plain);
    // The multi-process stack in lockstep: the plant process emulates the same.
    let run = StackRun::new("latency")
        .out(dir.join("stack"))
        .lockstep()
        .args(&with(&latency));
    let (stack, id) = (run.dir.clone(), run.id.clone());
    assert_ok(&run.output());
    let trace = std::fs::read(stack.join("trace.csv")).unwrap();
    assert!(
        trace == sim,
        "the stack's emulated trace differs from simulate's"
    );
    // It is in the run's configuration, so the run can be repeated from it.
    let cfg = json(&stack.join("config.json"));
    assert_eq!(cfg["actuation"]["emulate"]["delay_us"], 2500.0, "{cfg}");
    assert_eq!(cfg["actuation"]["emulate"]["seed"], 3, "{cfg}");
    assert_no_leftovers(&id);
}

#[test]
fn a_replayed_latency_profile_drops_the_commands_that_came_after_their_deadline() {
    let dir = scratch("latency-profile");
    std::fs::create_dir_all(&dir).unwrap();
    // 1 kHz: every period's command arrives 300 µs after its tick, but every fourth
    // one 1.3 ms after (past the next tick: dropped, the previous input held).
    let mut csv = String::from("t_s,period_us,wake_late_us,loop_us,missed,arrival_us\n");
    for k in 0..3000 {
        let arrival = if k % 4 == 3 { 1300.0 } else { 300.0 };
        csv += &format!(
            "{},1000.0,20.0,100.0,{},{arrival}\n",
            k as f64 / 1e3,
            (k % 4 == 3) as u8
        );
    }
    let profile = dir.join("periods.csv");
    std::fs::write(&profile, csv).unwrap();
    let common = ["--duration", "3", "--rms-from", "1"];
    let p = profile.to_str().unwrap();
    let dropped = simulate_trace(
        &dir.join("drop"),
        &[&common[..], &["--latency-profile", p]].concat(),
    );
    let applied = simulate_trace(
        &dir.join("apply"),
        &[&common[..], &["--latency-profile", p, "--late", "apply"]].concat(),
    );
    assert!(dropped != applied);
    // Dropped: the trace's applied input repeats the previous one in every fourth
    // period (from the fourth: period 3's command came late).
    let rows: Vec<Vec<f64>> = String::from_utf8(dropped)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let header = std::fs::read_to_string(dir.join("drop/trace.csv")).unwrap();
    let col = header
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "v_applied0_v")
        .expect("a v_applied0_v column");
    for k in (7..3000).step_by(4) {
        assert_eq!(rows[k][col], rows[k - 1][col], "period {k} held");
        assert_ne!(
            rows[k - 1][col],
            rows[k - 2][col],
            "period {} applied",
            k - 1
        );
    }
}

#[test]
fn latency_settings_that_cannot_mean_anything_are_refused_before_anything_starts() {
    let dir = scratch("latency-refused");
    let out = dir.to_str().unwrap();
    let missing = dir.join("no-such-run");
    let m = missing.to_str().unwrap();
    for (args, says) in [
        (
            vec![
                "run",
                "--out",
                out,
                "--mode",
                "lockstep",
                "--actuation",
                "arrival",
            ],
            "arrival actuation uses the plant's real receipt",
        ),
        (
            vec!["run", "--out", out, "--delay-us", "300"],
            "a realtime run has its own latency",
        ),
        (
            vec!["simulate", "--out", out, "--latency-seed", "3"],
            "--latency-seed and --late shape an emulated latency",
        ),
        (
            vec!["simulate", "--out", out, "--delay-us=-5"],
            "a delay is a finite number of µs ≥ 0",
        ),
        (
            vec!["simulate", "--out", out, "--delay-us", "1000001"],
            "at most 1000 periods",
        ),
        (
            vec!["simulate", "--out", out, "--latency-profile", m],
            "give a realtime run's periods.csv or its directory",
        ),
        (
            vec![
                "simulate",
                "--out",
                out,
                "--latency-profile",
                m,
                "--delay-us",
                "4",
            ],
            "a recorded profile gives every period's delay",
        ),
    ] {
        refused(&args, says, Some(&dir));
    }
}
