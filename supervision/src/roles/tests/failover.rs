//! Standbys, failover, liveness and abandoned replacements.

use super::*;

#[test]
fn with_standby_a_swapped_joint_gets_a_standby_of_its_new_controller() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.standby = true);
    r.start_standbys(&mut p, &mut gate).unwrap();
    let exe = std::path::Path::new("/opt/new-controller");
    r.request_swap(
        &mut p,
        &mut gate,
        0,
        LawKind::Pbvc2.into(),
        0,
        REQUESTED.into(),
        Some(exe),
        Some("k1=200"),
    )
    .unwrap();
    for seq in 0..30 {
        gate.open(seq);
        r.on_open(&mut gate, seq).unwrap();
        let active0 = r.roster().active_for(seq, 0);
        answer(&mut gate, &r, &p, seq, 0, active0, 1.0);
        answer(&mut gate, &r, &p, seq, 0, r.shadow_id(0), 1.0);
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
        forward(&mut gate);
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    }
    assert_eq!(r.counters.swaps.len(), 1);
    // Standbys 3 and 4 at the start, the replacement 5, then joint 0's new standby
    // 6: the new controller's law, executable and gains.
    let last = p.started.last().unwrap();
    assert_eq!(
        (last.id, last.joint, last.law.clone()),
        (6, 0, LawKind::Pbvc2.into())
    );
    assert!(last.name.contains("standby"), "{}", last.name);
    assert_eq!(last.exe.as_deref(), Some(exe));
    assert_eq!(last.gains.as_deref(), Some("k1=200"));
    assert_eq!(r.shadow_id(0), 6);
    assert_eq!(
        p.started.len(),
        4,
        "joint 1 keeps its standby, nothing else starts"
    );
}

#[test]
fn a_standby_answers_a_missed_period_and_is_promoted_when_its_controller_dies() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.standby = true);
    r.start_standbys(&mut p, &mut gate).unwrap();
    let names: Vec<&str> = p.started.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["controller-0.standby3", "controller-1.standby4"]);
    gate.open(5);
    answer(&mut gate, &r, &p, 5, 0, 3, 7.0); // only the standby answered joint 0
    answer(&mut gate, &r, &p, 5, 1, 2, 2.0);
    r.on_missing(&mut gate, 0, 5);
    assert!(gate.answered(0) && gate.complete());
    assert_eq!(gate.commands()[0], 7.0);
    assert_eq!(r.counters.standby_substitutions, vec![1, 0]);
    forward(&mut gate);
    // Once the command is out, the standby that stood in leaves the idle class,
    // once (joint 1's, which did not stand in, stays where it is).
    r.start_due_swaps(&mut p, &mut gate, 5).unwrap();
    assert_eq!(p.lifted, ["controller-0.standby3"]);
    assert!(r.counters.events.iter().any(|e| e.contains(
        "joint 0: standby controller-0.standby3 stands in for its controller: lifted from the idle class to nice 0"
    )));
    gate.open(6);
    r.on_missing(&mut gate, 0, 6);
    r.start_due_swaps(&mut p, &mut gate, 6).unwrap();
    assert_eq!(p.lifted.len(), 1, "lifted once: {:?}", p.lifted);
    // Its controller dies: the standby is in charge at once, on the roster too.
    gate.open(6);
    answer(&mut gate, &r, &p, 6, 0, 3, 8.0);
    assert!(r
        .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 6)
        .unwrap());
    assert_eq!(r.counters.failovers, vec![1, 0]);
    assert_eq!(r.counters.controller_deaths, vec![1, 0]);
    assert_eq!(r.roster().active_for(6, 0), 3);
    assert!(
        gate.answered(0),
        "the promoted standby's answer is used this period"
    );
    assert!(!r.any_dead());
}

#[test]
fn a_dead_joint_holds_its_last_voltage_then_gets_the_fallback() {
    let (mut r, mut gate, mut p) = setup(|c| {
        c.failover.hold_periods = Some(3);
        c.failover.fallback = Fallback::Damping;
        c.failover.damping_v_s_per_rad = 10.0;
    });
    gate.open(0);
    answer(&mut gate, &r, &p, 0, 0, 1, 5.0);
    answer(&mut gate, &r, &p, 0, 1, 2, 2.0);
    forward(&mut gate);
    assert!(r
        .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 1)
        .unwrap());
    assert!(r.any_dead());
    assert_eq!(r.roster().active_for(1, 0), 0);
    let mut sent = Vec::new();
    for seq in 1..=5 {
        gate.open(seq);
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
        r.fill_dead(&mut gate, &[0.5, 0.0]);
        assert!(gate.complete());
        sent.push(gate.commands()[0]);
        forward(&mut gate);
    }
    // Three periods held at 5 V, then V = −b q̇ = −10 · 0.5.
    assert_eq!(sent, vec![5.0, 5.0, 5.0, -5.0, -5.0]);
    assert_eq!(r.counters.held_periods, vec![3, 0]);
    assert_eq!(r.counters.fallback_periods, vec![2, 0]);
    assert!(p.started.is_empty(), "no restart unless asked");
}

#[test]
fn with_restart_a_dead_controller_gets_a_replacement_and_a_promoted_standby_a_new_standby() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.restart = true);
    assert!(r
        .on_exit(&mut p, &mut gate, "controller-1", "signal: 9", 4)
        .unwrap());
    assert_eq!(p.started.len(), 1);
    assert_eq!(p.started[0].name, "controller-1.r3");
    assert_eq!(r.shadow_id(1), 3);
    let (mut r, mut gate, mut p) = setup(|c| {
        c.failover.restart = true;
        c.failover.standby = true;
    });
    r.start_standbys(&mut p, &mut gate).unwrap();
    assert!(r
        .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 4)
        .unwrap());
    assert_eq!(p.started.last().unwrap().name, "controller-0.standby5");
    assert_eq!(r.shadow_id(0), 5);
    // The failover is recorded; the new standby's first answer completes it.
    let rec = &r.counters.failover_records[0];
    assert_eq!(
        (rec.joint, rec.at_seq, rec.died.as_str()),
        (0, 4, "controller-0")
    );
    assert_eq!(rec.promoted, "controller-0.standby3");
    assert_eq!(rec.new_standby.as_deref(), Some("controller-0.standby5"));
    assert!(!rec.new_standby_from_spare && rec.new_standby_ready_ms.is_none());
    gate.open(5);
    answer(&mut gate, &r, &p, 5, 0, 5, 1.0);
    gate.open(6);
    r.on_open(&mut gate, 6).unwrap();
    assert!(r.counters.failover_records[0]
        .new_standby_ready_ms
        .is_some());
}

#[test]
fn a_controller_silent_for_the_hold_in_fair_periods_is_declared_failed_and_killed() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.hold_periods = Some(4));
    for seq in 0..10 {
        gate.open(seq);
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0); // joint 0 never answers
                                                   // Periods 2 and 3 were not fair (the state came late): they do not count.
        let fair = !(2..=3).contains(&seq);
        r.judge_liveness(&mut p, &mut gate, seq, fair).unwrap();
        if seq < 5 {
            assert!(p.killed.is_empty(), "killed at {seq}");
        }
        forward(&mut gate);
    }
    assert_eq!(p.killed, vec!["controller-0".to_string()]);
    assert_eq!(r.counters.liveness_failures, vec![1, 0]);
    // Out of charge when declared, not when its exit comes: the fallback at once
    // (the hold has run), and its exit is only an event.
    assert_eq!(r.counters.controller_deaths, vec![1, 0]);
    assert_eq!(r.unattended(), vec![(0, DrivenBy::Fallback)]);
    assert!(!r
        .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", 10)
        .unwrap());
    gate.open(11);
    r.fill_dead(&mut gate, &[0.0, 0.0]);
    assert_eq!(r.counters.fallback_periods, vec![1, 0]);
    assert_eq!(r.counters.held_periods, vec![0, 0]);
}

#[test]
fn a_swap_asked_while_a_failed_controller_is_not_yet_gone_leaves_the_joint_on_its_fallback() {
    // Issue 36 #15: a stopped controller declared failed, a swap asked before its
    // exit is seen: the joint got neither hold nor fallback (the gate kept holding
    // for the failed one) until the replacement took charge.
    let (mut r, mut gate, mut p) = setup(|c| c.failover.hold_periods = Some(3));
    let mut seq = 0;
    while r.counters.liveness_failures[0] == 0 {
        gate.open(seq);
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0); // joint 0 is stopped
        r.judge_liveness(&mut p, &mut gate, seq, true).unwrap();
        forward(&mut gate);
        seq += 1;
        assert!(seq < 10, "never declared failed");
    }
    let new = r
        .request_swap(
            &mut p,
            &mut gate,
            0,
            LawId::Builtin(LawKind::Pbvc2),
            seq,
            "a swap".into(),
            None,
            None,
        )
        .unwrap();
    // Until the replacement is in charge, every period of joint 0 is its fallback.
    let before = r.counters.fallback_periods[0];
    for k in 0..5 {
        gate.open(seq);
        r.on_open(&mut gate, seq).unwrap();
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
        r.fill_dead(&mut gate, &[0.0, 0.0]);
        assert!(gate.complete(), "joint 0 unanswered at {seq}");
        assert_eq!(gate.commands()[0], 0.0, "period {k}");
        forward(&mut gate);
        seq += 1;
    }
    assert_eq!(r.counters.fallback_periods[0] - before, 5);
    assert_eq!(r.counters.held_periods, vec![0, 0]);
    // The failed one's exit changes nothing; the replacement is still the shadow.
    assert!(!r
        .on_exit(&mut p, &mut gate, "controller-0", "signal: 9", seq)
        .unwrap());
    assert_eq!(r.shadow_id(0), new);
}

#[test]
fn an_abandoned_replacement_is_retired_and_a_scripted_swap_waits_for_its_time() {
    let (mut r, mut gate, mut p) = setup(|c| {
        c.swaps = vec![edrm_config::config::ScriptedSwap {
            exec: None,
            at_s: 0.5,
            joint: 1,
            law: LawKind::Pbvc2.into(),
        }];
    });
    r.start_due_swaps(&mut p, &mut gate, 499).unwrap();
    assert!(p.started.is_empty());
    r.start_due_swaps(&mut p, &mut gate, 500).unwrap();
    assert_eq!(p.started.len(), 1);
    assert_eq!(p.started[0].law, LawKind::Pbvc2.into());
    r.abandon(&mut p, &mut gate, 1, "not ready in time");
    assert_eq!(p.terminated, vec!["controller-1.r3".to_string()]);
    assert_eq!(r.shadow_id(1), 0);
    // Its exit is a retirement.
    assert!(!r
        .on_exit(&mut p, &mut gate, "controller-1.r3", "exit status: 3", 510)
        .unwrap());
    assert_eq!(r.counters.controller_deaths, vec![0, 0]);
}

#[test]
fn scripted_swaps_that_have_not_taken_charge_are_listed_and_a_requested_one_is_not() {
    let swap = |at_s: f64, joint: usize, law: LawKind| edrm_config::config::ScriptedSwap {
        exec: None,
        at_s,
        joint,
        law: law.into(),
    };
    let (mut r, mut gate, mut p) = setup(|c| {
        c.swaps = vec![swap(0.01, 0, LawKind::Pbvc2), swap(0.02, 0, LawKind::Pbvc1)];
    });
    // Joint 1: a `supervisor swap` still warming up (its client is told, not the
    // verdict).
    swap_to_pbvc2(&mut r, &mut p, &mut gate, 1, REQUESTED);
    // Joint 0's replacement never answers: the second scripted swap waits behind it.
    for seq in 0..30 {
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    }
    assert_eq!(
        r.unfinished_swaps(30),
        vec![
            "joint 0: scripted swap at state 10 (to pbvc2): controller-0.r4 was still warming up since state 10".to_string(),
            "joint 0: scripted swap at state 20 (to pbvc1): not started, its joint's previous replacement was still warming up".to_string(),
        ]
    );
}
