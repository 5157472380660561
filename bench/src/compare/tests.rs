//! The verdict's rules on recorded rounds.

use super::*;

fn c(bad: u64, of: u64) -> Count {
    Count { bad, of }
}

#[test]
fn the_bound_is_twice_the_floor_plus_two_periods_of_noise() {
    // 4000 periods against a floor of 4: up to 8 + 2.
    assert!(within_bound(c(10, 4000), c(4, 4000)));
    assert!(!within_bound(c(11, 4000), c(4, 4000)));
    // A floor of 0 allows the noise only (the old rule allowed 0.3 points: 12).
    assert!(within_bound(c(2, 4000), c(0, 4000)));
    assert!(!within_bound(c(3, 4000), c(0, 4000)));
    // At a floor of 0.1 % the slack is a fraction of it, not 0.3 points (3×).
    assert!(!within_bound(c(12, 4000), c(4, 4000)));
}

/// A round of recorded counts: floor and stack misses out of `of` periods.
fn round(floor: u64, stack: u64, of: u64) -> Round {
    Round {
        timer: TimerRound {
            source: "recorded".into(),
            late: c(floor, of),
            miss_floor_fraction: c(floor, of).fraction(),
            threshold_us: 900.0,
            p99_us: 100.0,
            max_us: 500.0,
        },
        topology: None,
        stack: Some(StackRound {
            misses: c(stack, of),
            bad: c(stack, of),
            miss_fraction: c(stack, of).fraction(),
            late_commands: 0,
            longest_burst: 1,
            bursts: 1,
            longest_burst_not_timer: 1,
            loop_p50_us: 80.0,
            loop_p99_us: 200.0,
            wake_p99_us: 100.0,
            miss_causes: BTreeMap::new(),
            rms_error_rad: vec![0.01, 0.01],
            rms_vs_lockstep: 0.0,
        }),
    }
}

#[test]
fn the_verdict_pools_the_rounds_and_never_hides_the_worst() {
    // `docs/bench-quick.json` (invocation 5, 1 kHz): the medians (0.20 % against
    // 0.20 %) read "meets"; pooled, the stack missed 191 of 20 000 against a floor
    // of 54 (3.5 ×): it fails.
    let recorded = [
        (26, 5, 4000),
        (8, 161, 4000),
        (6, 8, 4000),
        (3, 12, 4000),
        (11, 5, 4000),
    ];
    let rounds: Vec<Round> = recorded.iter().map(|&(f, s, n)| round(f, s, n)).collect();
    let v = verdict(&rounds, 1_000_000);
    assert_eq!((v.stack, v.floor), (c(191, 20_000), c(54, 20_000)));
    assert!(!v.pooled_within_bound);
    assert_eq!(v.judgement, Judgement::Misses);
    // A stack at its floor in every round meets it.
    let calm: Vec<Round> = (0..5).map(|_| round(10, 12, 4000)).collect();
    let v = verdict(&calm, 1_000_000);
    assert_eq!(v.judgement, Judgement::Meets, "{v:?}");
    assert_eq!((v.rounds_within_bound, v.rounds_needed), (5, 4));
    // One bad round in five is tolerated only if the pooled count holds: here
    // pooled 48 + 60 = 108 > 2 × 50 + 2.
    let mut one_bad = calm.clone();
    one_bad[2] = round(10, 60, 4000);
    assert_eq!(verdict(&one_bad, 1_000_000).judgement, Judgement::Misses);
    // Two rounds out of bound fail even when the pooled count holds.
    let mut two_bad = calm.clone();
    two_bad[0] = round(2, 14, 4000);
    two_bad[1] = round(2, 14, 4000);
    let v = verdict(&two_bad, 1_000_000);
    assert!(v.pooled_within_bound, "{v:?}");
    assert_eq!((v.rounds_within_bound, v.judgement), (3, Judgement::Misses));
    // A failed stack run counts as every period missed.
    let mut failed = calm.clone();
    failed[4].stack = None;
    assert_eq!(verdict(&failed, 1_000_000).stack.bad, 4 * 12 + 4000);
    // 10 kHz of invocation 5: a 31 % floor is no verdict at all.
    let fast = [round(9361, 7011, 30_000)];
    assert_eq!(verdict(&fast, 100_000).judgement, Judgement::NotApplicable);
}

#[test]
fn the_verdict_says_in_a_sentence_whether_the_stack_holds_and_why_not() {
    let calm: Vec<Round> = (0..5).map(|_| round(10, 12, 4000)).collect();
    let v = verdict(&calm, 1_000_000);
    assert!(
        v.conclusion.starts_with(
            "holds: the stack missed 0.300 % pooled, within 2 × the timer floor's 0.250 % + 2 periods (0.510 %), and 5 of 5 rounds did too"
        ),
        "{}",
        v.conclusion
    );
    // Beyond the bound, most misses of one cause: the cause is named.
    let mut late: Vec<Round> = (0..5).map(|_| round(10, 60, 4000)).collect();
    for r in &mut late {
        let causes = &mut r.stack.as_mut().unwrap().miss_causes;
        causes.insert("state_to_controller", 50);
        causes.insert("plant_wake", 10);
    }
    let v = verdict(&late, 1_000_000);
    let want = "does not hold: the stack missed 1.500 % pooled against the bound's 0.510 % (2 × the timer floor's 0.250 % + 2 periods), because 250 of its 300 missed periods came from a state reaching a controller late (the loop p50 80.0 µs of the 1000-µs period)";
    assert_eq!(v.conclusion, want);
    // The bare topology beyond the bound too: that is the reason.
    let mut topo = late.clone();
    for r in &mut topo {
        r.topology = Some(TopologyResult {
            periods: 4000,
            misses: 40,
            miss_fraction: 0.01,
            longest_burst: 1,
            wake_late_p99_us: 100.0,
            loop_p50_us: 20.0,
        });
    }
    let v = verdict(&topo, 1_000_000);
    assert!(
        v.conclusion.ends_with("because the bare topology (the same processes and wake-ups, no model, no law) already missed 1.000 %: the chain's wake-ups, not the model or the laws"),
        "{}",
        v.conclusion
    );
    // At 10 kHz an 80-µs loop takes most of the period: said.
    let v = verdict(&late, 100_000);
    assert!(
        v.conclusion
            .ends_with("because the loop took 80.0 µs at p50 of the 100-µs period"),
        "{}",
        v.conclusion
    );
    // Within the bound pooled, too few rounds so: said, with the count.
    let mut two_bad = calm.clone();
    two_bad[0] = round(2, 14, 4000);
    two_bad[1] = round(2, 14, 4000);
    let v = verdict(&two_bad, 1_000_000);
    assert!(
        v.conclusion.contains("within the bound (")
            && v.conclusion
                .contains("but only 3 of 5 rounds did (4 needed)"),
        "{}",
        v.conclusion
    );
    // A failed run first, then a floor the machine cannot hold.
    let mut failed = calm.clone();
    failed[4].stack = None;
    assert!(verdict(&failed, 1_000_000)
        .conclusion
        .contains("because 1 of its 5 runs failed"));
    let fast = [round(9361, 7011, 30_000)];
    assert!(verdict(&fast, 100_000)
        .conclusion
        .starts_with("cannot be judged here: the plant's timer alone woke too late in 31.203 %"));
}

#[test]
fn fraction_above_counts_the_tail() {
    let mut h = Hop::new("t");
    for v in [100, 200, 300, 900_000, 2_000_000] {
        h.record(v);
    }
    assert!((fraction_above(&h, 800_000) - 0.4).abs() < 1e-12);
    assert_eq!(fraction_above(&Hop::new("empty"), 1), 0.0);
}
