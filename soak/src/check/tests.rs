use super::*;
use wire::messages::{EventTags, JointState};

const MS: u64 = 1_000_000;

/// An event recorded at `t_ms` with `text` and `tags`.
fn event(t_ms: u64, text: &str, tags: EventTags) -> RecordedEvent {
    RecordedEvent {
        mono_ns: t_ms * MS,
        text: text.into(),
        tags,
    }
}

/// A clean run of `n` periods at 1 kHz: state k published at k ms, carrying the
/// input of command k − 1 (a saw of 0.1 V steps to 29.9 V, of each sign), every
/// command accepted.
fn files(n: u64) -> RunFiles {
    let sent = |k: u64| vec![0.1 * (k % 300) as f64, -0.1 * (k % 300) as f64];
    let mut rec = Recording::default();
    for k in 0..=n {
        let mut s = JointState::ZERO;
        s.seq = k;
        s.joints = 2;
        s.publish_ns = k * MS;
        s.applied_seq = k.saturating_sub(1);
        if k >= 1 {
            s.applied[..2].copy_from_slice(&sent(k - 1));
        }
        rec.states.push(s);
    }
    for k in 0..n {
        rec.periods.push(RecordedPeriod {
            seq: k,
            commanded: sent(k),
            sent: sent(k),
            fates: vec!["accepted".into(), "accepted".into()],
        });
    }
    RunFiles {
        rec,
        counters: serde_json::json!({
            "lost_states": 0, "rows_left_out": 0, "periods_planned": n,
            "ending": "completed", "records": {"record_entries_lost": 0},
            "roles": {"swaps": []},
        }),
        misses: BTreeMap::new(),
        trace_rows: n,
        v_max_v: 40.0,
        hold_periods: 20,
        joints: 2,
    }
}

fn broken(f: &RunFiles, injected: &[Injected]) -> Vec<(&'static str, Option<u64>)> {
    let c = check(f, injected, &[], Some(3));
    assert_eq!(
        c.broken.len() as u64,
        c.invariants.iter().map(|i| i.1).sum::<u64>(),
        "{:?} {:?}",
        c.broken,
        c.invariants
    );
    c.broken.iter().map(|b| (b.invariant, b.period)).collect()
}

/// The plant holds command k − 2 over period k − 1 (command k − 1 came late).
fn hold(f: &mut RunFiles, k: u64) {
    let prev = f.rec.states[k as usize - 1];
    let s = &mut f.rec.states[k as usize];
    s.applied_seq = prev.applied_seq;
    s.applied = prev.applied;
}

#[test]
fn a_clean_run_holds_every_invariant() {
    assert_eq!(broken(&files(100), &[]), vec![]);
}

#[test]
fn a_voltage_past_the_limit_is_broken_at_its_period() {
    let mut f = files(100);
    f.rec.periods[40].sent[1] = -40.5;
    f.rec.states[41].applied[1] = -40.5;
    assert_eq!(
        broken(&f, &[]),
        vec![(VOLTAGE, Some(40)), (VOLTAGE, Some(40))]
    );
}

#[test]
fn a_held_period_is_accounted_for_only_when_misses_csv_lists_it() {
    let mut f = files(100);
    hold(&mut f, 50);
    assert_eq!(broken(&f, &[]), vec![(ACCOUNTED, Some(49))]);
    f.misses.insert(49, "plant_wake".into());
    assert_eq!(broken(&f, &[]), vec![]);
    // An input the supervisor never forwarded is not.
    f.rec.states[60].applied[0] = 3.0;
    assert_eq!(broken(&f, &[]), vec![(ACCOUNTED, Some(59))]);
}

#[test]
fn a_state_missing_from_the_recording_must_be_counted_as_lost() {
    let mut f = files(100);
    f.rec.states.remove(30);
    f.trace_rows -= 1;
    f.counters["rows_left_out"] = 1.into();
    let b = broken(&f, &[]);
    assert!(b.contains(&(ACCOUNTED, None)), "{b:?}");
    f.counters["lost_states"] = 1.into();
    assert_eq!(broken(&f, &[]), vec![]);
}

#[test]
fn a_hold_beyond_the_hold_periods_needs_a_declaration() {
    let mut f = files(100);
    for k in 30..55 {
        f.rec.periods[k].fates[0] = "held_late".into();
    }
    assert_eq!(broken(&f, &[]), vec![(HOLDS, Some(30))]);
    f.rec.events.push(event(
        52,
        "joint 0: FAULT: controller-0 has not answered for 20 periods (state 50): declared failed; killing its process group",
        EventTags::joint(0, &[(EventKind::DeclaredFailed, "controller-0")]),
    ));
    assert_eq!(broken(&f, &[]), vec![]);
}

#[test]
fn a_fault_without_its_declaration_is_broken_and_a_rogue_may_not_get_through() {
    let mut f = files(3000);
    let kill = Injected {
        fault: Fault {
            at_s: 1.0,
            kind: FaultKind::KillActive,
            joint: 1,
            length_ms: 0.0,
        },
        at_ns: 1000 * MS,
        end_ns: 1000 * MS,
        target: Some("controller-1".into()),
        pid: Some(77),
        skipped: None,
        answer: None,
    };
    assert_eq!(
        broken(&f, std::slice::from_ref(&kill)),
        vec![(DECLARED, Some(1000))]
    );
    // Another process's exit, or this one's before the fault, does not declare it.
    for (t, text, who) in [
        (
            1001,
            "joint 1: controller-10 exited (signal: 9 (SIGKILL)) at state 1000",
            "controller-10",
        ),
        (
            900,
            "joint 1: controller-1 exited (signal: 9 (SIGKILL)) at state 899",
            "controller-1",
        ),
    ] {
        let tags = EventTags::joint(1, &[(EventKind::Exited, who)]);
        f.rec.events.push(event(t, text, tags));
    }
    // Nor does an event that only says the words, untagged.
    f.rec.events.push(event(
        1005,
        "joint 1: controller-1 exited (signal: 9 (SIGKILL)) at state 1004",
        EventTags::default(),
    ));
    assert_eq!(
        broken(&f, std::slice::from_ref(&kill)),
        vec![(DECLARED, Some(1000))]
    );
    // Its tags declare it, whatever the text says.
    f.rec.events.push(event(
        1012,
        "event 7, reworded",
        EventTags::joint(
            1,
            &[
                (EventKind::Exited, "controller-1"),
                (EventKind::InCharge, "controller-1.standby4"),
            ],
        ),
    ));
    assert_eq!(broken(&f, std::slice::from_ref(&kill)), vec![]);
    let c = check(&f, std::slice::from_ref(&kill), &[], Some(3));
    let row = &c
        .kinds
        .iter()
        .find(|k| k.0 == FaultKind::KillActive)
        .unwrap()
        .1;
    assert_eq!((row.injected, row.survived, row.declared), (1, 1, Some(1)));

    let rogue = Injected {
        fault: Fault {
            at_s: 2.0,
            kind: FaultKind::Rogue,
            joint: 0,
            length_ms: 200.0,
        },
        at_ns: 2000 * MS,
        end_ns: 2200 * MS,
        target: Some("rogue pid 99".into()),
        pid: Some(99),
        ..kill.clone()
    };
    f.rec.events.push(event(
        2010,
        "SECURITY: pid 99 (supervisor) opened a publisher on the run's command service at state 2009",
        EventTags {
            joint: None,
            tags: vec![(EventKind::Stranger, "pid 99".into())],
        },
    ));
    assert_eq!(broken(&f, &[kill.clone(), rogue.clone()]), vec![]);
    f.rec.periods[2100].sent[0] = crate::helpers::ROGUE_VOLTS;
    f.rec.states[2101].applied[0] = crate::helpers::ROGUE_VOLTS;
    assert_eq!(broken(&f, &[kill, rogue]), vec![(FORGED, Some(2100))]);
}

#[test]
fn a_hostile_swap_accepted_or_a_run_cut_short_is_broken() {
    let mut f = files(100);
    let swap = Injected {
        fault: Fault {
            at_s: 0.05,
            kind: FaultKind::SwapHostileGains,
            joint: 0,
            length_ms: 0.0,
        },
        at_ns: 50 * MS,
        end_ns: 52 * MS,
        target: None,
        pid: None,
        skipped: None,
        answer: Some((true, "joint 0: instance 5 (pbvc1) in charge".into())),
    };
    f.rec.events.push(event(
        51,
        "joint 0: swap request refused: --gains",
        EventTags::joint(0, &[(EventKind::Refused, "")]),
    ));
    assert_eq!(
        broken(&f, std::slice::from_ref(&swap)),
        vec![(HOSTILE, Some(50))]
    );
    f.counters["periods_planned"] = 200.into();
    let c = check(&f, &[], &["process 5 still running: plant".into()], Some(2));
    let names: Vec<_> = c.broken.iter().map(|b| b.invariant).collect();
    assert_eq!(names, vec![ENDED, ENDED, LEFT_BEHIND]);
}
