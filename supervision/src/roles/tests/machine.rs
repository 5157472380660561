//! One period as the machine sees it: inputs in, actions out, no process (the fake
//! `Procs` records what it was asked).

use super::*;
use crate::gate::CommandVerdict;
use crate::machine::{Action, Actions, Input, Supervisor, LOCKSTEP_SHADOW_WAIT};
use edrm_config::config::ClockMode;
use std::time::Duration;

/// The period's deadline of state `seq` in these runs [ns] (1 kHz from 1 s).
fn deadline(seq: u64) -> u64 {
    1_000_000_000 + seq * 1_000_000
}

/// A two-joint machine (law (24)) in `mode`, its first controllers registered.
fn machine(mode: ClockMode, f: impl FnOnce(&mut RunConfig)) -> (Supervisor, FakeProcs) {
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    cfg.failover.spares = Some(0);
    cfg.mode = mode;
    f(&mut cfg);
    let cfg = cfg.into_valid().expect("a valid configuration");
    let mut gate = Gate::new(2);
    gate.wait_for_shadows(mode == ClockMode::Lockstep);
    let roles = Roles::new(&cfg, Host::quiet());
    for j in 0..2 {
        let (id, key) = roles.key_of_active(j).unwrap();
        gate.register(j, id, key);
    }
    let limiter = Limiter::new(&[cfg.input_limit(0), cfg.input_limit(1)]);
    (
        Supervisor::new(&cfg, gate, limiter, roles),
        FakeProcs::default(),
    )
}

/// State `seq` opens, published `late_ns` after its deadline.
fn open(m: &mut Supervisor, p: &mut FakeProcs, seq: u64, late_ns: u64) -> Actions {
    let qd = [0.5; edrm_config::MAX_JOINTS];
    let state = Input::State {
        seq,
        deadline_ns: deadline(seq),
        publish_ns: deadline(seq) + late_ns,
        qd_rad_s: &qd,
    };
    m.on(p, state).unwrap()
}

/// Instance `id`'s answer `value` to state `seq` on `joint`, read at `recv_ns`.
fn offer(
    m: &mut Supervisor,
    p: &mut FakeProcs,
    (seq, joint, id): (u64, u32, u64),
    value: f64,
    recv_ns: u64,
) -> Actions {
    let mut c = crate::gate::cmd(seq, joint, id, value);
    c.tag = wire::auth::tag_command(&key(m.roles(), p, id), &c);
    let offered = Input::Command {
        command: &c,
        recv_ns,
    };
    m.on(p, offered).unwrap()
}

/// The plant command of `acts`, if it forwards one: (values, at the deadline, held).
fn forwarded(acts: &Actions) -> Option<([f64; 2], bool, bool)> {
    acts.iter().find_map(|a| match a {
        Action::Forward {
            command,
            at_deadline,
            held,
        } => Some(([command.values[0], command.values[1]], at_deadline, held)),
        Action::PublishRoster => None,
    })
}

#[test]
fn a_period_is_forwarded_when_its_last_joint_answers_with_that_answers_arrival() {
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    assert!(forwarded(&open(&mut m, &mut p, 0, 10_000)).is_none());
    let first = offer(&mut m, &mut p, (0, 0, 1), 3.0, 7);
    assert_eq!(first.verdict, Some(CommandVerdict::Accepted));
    assert!(forwarded(&first).is_none(), "joint 1 has not answered");
    let last = offer(&mut m, &mut p, (0, 1, 2), -4.0, 9);
    assert_eq!(forwarded(&last), Some(([3.0, -4.0], false, false)));
    let Some(Action::Forward { command, .. }) = last.iter().next() else {
        panic!("no forward: {last:?}");
    };
    assert_eq!((command.seq, command.last_cmd_recv_ns), (0, 9));
    // A late duplicate forwards nothing more; liveness follows the send and, with
    // everyone answering, changes nothing.
    let again = offer(&mut m, &mut p, (0, 1, 2), -4.0, 11);
    assert!(matches!(again.verdict, Some(CommandVerdict::Rejected(_))));
    assert!(forwarded(&again).is_none());
    assert_eq!(m.on(&mut p, Input::Forwarded).unwrap().iter().count(), 0);
    assert!(p.killed.is_empty());
}

#[test]
fn past_the_forward_deadline_a_joint_that_did_not_answer_is_held_and_lockstep_never_is() {
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    open(&mut m, &mut p, 0, 10_000);
    offer(&mut m, &mut p, (0, 0, 1), 3.0, 7);
    let by = m.forward_by_ns().expect("realtime: a forward deadline");
    assert_eq!(by, deadline(0) + 800_000, "80 % into the 1-ms period");
    let early = m.on(&mut p, Input::Tick { now_ns: by - 1 }).unwrap();
    assert!(forwarded(&early).is_none());
    let due = m.on(&mut p, Input::Tick { now_ns: by }).unwrap();
    assert_eq!(forwarded(&due), Some(([3.0, 0.0], true, true)));
    // Nothing is pending once it is out: a later tick forwards nothing.
    let after = m.on(&mut p, Input::Tick { now_ns: by + 1 }).unwrap();
    assert!(forwarded(&after).is_none());

    let (mut m, mut p) = machine(ClockMode::Lockstep, |_| {});
    open(&mut m, &mut p, 0, 0);
    offer(&mut m, &mut p, (0, 0, 1), 3.0, 7);
    assert_eq!(m.forward_by_ns(), None);
    let t = m.on(&mut p, Input::Tick { now_ns: u64::MAX }).unwrap();
    assert!(forwarded(&t).is_none(), "lockstep waits for every answer");
}

#[test]
fn a_silent_controller_is_declared_failed_after_its_hold_then_its_joint_gets_the_fallback() {
    let hold = 12;
    let (mut m, mut p) = machine(ClockMode::Realtime, |c| {
        c.failover.hold_periods = Some(hold);
    });
    let mut declared_at = None;
    for seq in 0..20u64 {
        open(&mut m, &mut p, seq, 10_000);
        let answered = offer(&mut m, &mut p, (seq, 0, 1), 1.0, 7);
        if declared_at.is_none() {
            assert!(
                forwarded(&answered).is_none(),
                "state {seq}: joint 1 still owes"
            );
            // Joint 1's controller never answers: the deadline forwards with a hold.
            let by = m.forward_by_ns().unwrap();
            let due = m.on(&mut p, Input::Tick { now_ns: by }).unwrap();
            assert_eq!(forwarded(&due).map(|f| f.2), Some(true), "state {seq}");
            let after = m.on(&mut p, Input::Forwarded).unwrap();
            if after.iter().any(|a| matches!(a, Action::PublishRoster)) {
                declared_at = Some(seq);
            }
        } else {
            // Out of charge: its joint is answered for (held, then the fallback, 0 V)
            // as the state opens, so joint 0's answer completes the period at once.
            let (values, at_deadline, _) = forwarded(&answered).expect("forwarded at once");
            assert!(!at_deadline, "state {seq}");
            assert_eq!(values[0], 1.0);
            assert!(values[1] == 0.0, "state {seq}: joint 1 gets {}", values[1]);
        }
    }
    assert_eq!(
        declared_at,
        Some(hold as u64 - 1),
        "silent for {hold} fair periods"
    );
    assert_eq!(p.killed, vec!["controller-1".to_string()]);
    assert!(m.roles().counters.fallback_periods[1] > 0);
}

#[test]
fn a_state_published_after_its_forward_deadline_does_not_count_against_a_silent_controller() {
    let (mut m, mut p) = machine(ClockMode::Realtime, |c| {
        c.failover.hold_periods = Some(10);
    });
    for seq in 0..30u64 {
        // The plant (or the machine) stalled: every state is out past its forward
        // deadline, so nobody could have answered in time.
        open(&mut m, &mut p, seq, 900_000);
        offer(&mut m, &mut p, (seq, 0, 1), 1.0, 7);
        let by = m.forward_by_ns().unwrap();
        assert!(forwarded(&m.on(&mut p, Input::Tick { now_ns: by }).unwrap()).is_some());
        let after = m.on(&mut p, Input::Forwarded).unwrap();
        assert_eq!(after.iter().count(), 0, "state {seq}: nobody is declared");
    }
    assert!(p.killed.is_empty());
}

#[test]
fn a_killed_controller_with_a_standby_hands_its_joint_over_and_without_one_its_joint_is_held() {
    // With a standby: the exit promotes it (a new roster) and the period goes on.
    let (mut m, mut p) = machine(ClockMode::Realtime, |c| c.failover.standby = true);
    {
        let (roles, gate) = m.parts();
        roles.start_standbys(&mut p, gate).unwrap();
    }
    open(&mut m, &mut p, 0, 10_000);
    offer(&mut m, &mut p, (0, 0, 1), 3.0, 7);
    let killed = Input::Exited {
        name: "controller-1",
        status: "killed by signal 9",
        seq: 0,
    };
    let acts = m.on(&mut p, killed).unwrap();
    assert!(acts.iter().any(|a| matches!(a, Action::PublishRoster)));
    assert_eq!(
        m.roles().roster().active_for(2, 1),
        4,
        "standby 4 in charge"
    );
    assert_eq!(m.roles().counters.controller_deaths, vec![0, 1]);

    // Without: its joint is held at once, so joint 0's answer completed the period.
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    open(&mut m, &mut p, 0, 10_000);
    offer(&mut m, &mut p, (0, 0, 1), 3.0, 7);
    let killed = Input::Exited {
        name: "controller-1",
        status: "killed by signal 9",
        seq: 0,
    };
    let acts = m.on(&mut p, killed).unwrap();
    assert_eq!(forwarded(&acts), Some(([3.0, 0.0], false, false)));
    assert_eq!(m.roles().counters.held_periods, vec![0, 1]);
}

#[test]
fn a_silent_candidate_is_abandoned_after_three_seconds_of_states_in_realtime() {
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    let id = {
        let (roles, gate) = m.parts();
        swap_to_pbvc2(roles, &mut p, gate, 0, "test")
    };
    let states = 3 * 1000;
    for seq in 0..=states {
        open(&mut m, &mut p, seq, 10_000);
        offer(&mut m, &mut p, (seq, 0, 1), 1.0, 7);
        offer(&mut m, &mut p, (seq, 1, 2), 2.0, 8);
        m.on(&mut p, Input::Forwarded).unwrap();
        let watch = Input::Watch {
            seq,
            since_state: Duration::ZERO,
        };
        m.on(&mut p, watch).unwrap();
        if seq + 1 < states {
            assert_eq!(m.roles().shadow_id(0), id, "state {seq}: still a candidate");
        }
    }
    assert_eq!(m.roles().shadow_id(0), 0, "abandoned");
    assert!(p.terminated.contains(&format!("controller-0.r{id}")));
    let refused = &m.roles().counters.refused_swaps;
    assert!(
        refused.len() == 1 && refused[0].why.contains("no answer to any of"),
        "{refused:?}"
    );
}

#[test]
fn a_shadow_that_holds_a_lockstep_period_is_abandoned_after_the_wait_and_the_period_goes_out() {
    let (mut m, mut p) = machine(ClockMode::Lockstep, |_| {});
    let id = {
        let (roles, gate) = m.parts();
        swap_to_pbvc2(roles, &mut p, gate, 0, "test")
    };
    open(&mut m, &mut p, 0, 0);
    offer(&mut m, &mut p, (0, 0, 1), 1.0, 7);
    let acts = offer(&mut m, &mut p, (0, 1, 2), 2.0, 8);
    assert!(forwarded(&acts).is_none(), "lockstep waits for the shadow");
    let waited = |since_state| Input::Watch {
        seq: 0,
        since_state,
    };
    let early = m.on(&mut p, waited(LOCKSTEP_SHADOW_WAIT)).unwrap();
    assert!(forwarded(&early).is_none() && m.roles().shadow_id(0) == id);
    let late = m
        .on(
            &mut p,
            waited(LOCKSTEP_SHADOW_WAIT + Duration::from_millis(1)),
        )
        .unwrap();
    assert_eq!(forwarded(&late), Some(([1.0, 2.0], false, false)));
    assert_eq!(m.roles().shadow_id(0), 0);
    assert!(p.terminated.contains(&format!("controller-0.r{id}")));
}

#[test]
fn a_forged_command_is_refused_and_its_joint_still_owes_the_period() {
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    open(&mut m, &mut p, 0, 10_000);
    offer(&mut m, &mut p, (0, 0, 1), 3.0, 7);
    // Instance 2's claim, tagged under another key (another process's, or altered in
    // shared memory).
    let mut c = crate::gate::cmd(0, 1, 2, 9.0);
    c.tag = wire::auth::tag_command(&[0xee; 16], &c);
    let forged = Input::Command {
        command: &c,
        recv_ns: 8,
    };
    let acts = m.on(&mut p, forged).unwrap();
    assert_eq!(
        acts.verdict,
        Some(CommandVerdict::Rejected(crate::gate::Rejection::Forged))
    );
    assert!(forwarded(&acts).is_none());
    let honest = offer(&mut m, &mut p, (0, 1, 2), -1.0, 9);
    assert_eq!(forwarded(&honest), Some(([3.0, -1.0], false, false)));
}

#[test]
fn a_requested_swap_warms_up_switches_at_a_period_boundary_and_retires_the_old_once_out() {
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    let law: LawId = LawKind::Pbvc2.into();
    let asked = Input::SwapRequested {
        joint: 0,
        law: &law,
        seq: 0,
        exe: None,
        gains: Some("k1=200"),
    };
    let id = m.on(&mut p, asked).unwrap().swap.unwrap().unwrap();
    assert_eq!(p.started.last().map(|s| s.id), Some(id));
    let (mut published_at, mut in_charge_from) = (None, None);
    for seq in 0..30u64 {
        let opened = open(&mut m, &mut p, seq, 10_000);
        if opened.iter().any(|a| matches!(a, Action::PublishRoster)) {
            published_at.get_or_insert(seq);
        }
        let active0 = m.roles().roster().active_for(seq, 0);
        if active0 == id {
            in_charge_from.get_or_insert(seq);
        }
        // The old and the new answer alike (a bumpless candidate).
        offer(&mut m, &mut p, (seq, 0, 1), 1.0, 7);
        offer(&mut m, &mut p, (seq, 0, id), 1.0, 7);
        let acts = offer(&mut m, &mut p, (seq, 1, 2), 2.0, 8);
        assert_eq!(
            forwarded(&acts).map(|f| f.0),
            Some([1.0, 2.0]),
            "state {seq}"
        );
        m.on(&mut p, Input::Forwarded).unwrap();
        m.on(&mut p, Input::Due { seq }).unwrap();
    }
    let published = published_at.expect("the switch's roster");
    assert_eq!(in_charge_from, Some(published + SWITCH_LEAD));
    assert!(published >= WARM_PERIODS - 1, "warm first: {published}");
    assert_eq!(m.roles().counters.swaps.len(), 1);
    assert!(p.terminated.contains(&"controller-0".to_string()) || !p.recycled.is_empty());
}

/// Runs states `seqs` with both old controllers and swap candidate `id` answering alike.
fn periods_with(m: &mut Supervisor, p: &mut FakeProcs, seqs: std::ops::Range<u64>, id: u64) {
    for seq in seqs {
        open(m, p, seq, 10_000);
        offer(m, p, (seq, 0, 1), 1.0, 7);
        offer(m, p, (seq, 0, id), 1.0, 7);
        offer(m, p, (seq, 1, 2), 2.0, 8);
        m.on(p, Input::Forwarded).unwrap();
        m.on(p, Input::Due { seq }).unwrap();
    }
}

/// Asks the machine to swap joint 0 to law (33); the new instance.
fn ask_swap(m: &mut Supervisor, p: &mut FakeProcs) -> u64 {
    let law: LawId = LawKind::Pbvc2.into();
    let asked = Input::SwapRequested {
        joint: 0,
        law: &law,
        seq: 0,
        exe: None,
        gains: None,
    };
    m.on(p, asked).unwrap().swap.unwrap().unwrap()
}

#[test]
fn a_requested_swap_is_answered_once_its_controller_is_in_charge_and_not_before() {
    use crate::requests::{Answer, SwapOutcome};
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    let id = ask_swap(&mut m, &mut p);
    m.requests_mut().swap_started(41, 0, id, 0);
    assert!(m.requests().swap_pending(0) && !m.requests().swap_pending(1));
    periods_with(&mut m, &mut p, 0..3, id);
    assert!(
        m.answer_requests(&mut p, 1_000).is_empty(),
        "still warming up"
    );
    periods_with(&mut m, &mut p, 3..30, id);
    let answers = m.answer_requests(&mut p, 2_000);
    match &answers[..] {
        [Answer::Swap {
            id: 41,
            joint: 0,
            instance,
            outcome: SwapOutcome::InCharge(rec),
        }] => assert_eq!((*instance, rec.to_instance), (id, id)),
        other => panic!("one answer, in charge: {other:?}"),
    }
    assert!(!m.requests().swap_pending(0), "answered once");
    assert!(m.answer_requests(&mut p, 3_000).is_empty());
}

#[test]
fn a_swap_not_ready_within_the_timeout_is_answered_so_and_its_shadow_abandoned() {
    use crate::requests::{Answer, SwapOutcome, SWAP_TIMEOUT};
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    let id = ask_swap(&mut m, &mut p);
    let asked_ns = 5_000;
    m.requests_mut().swap_started(42, 0, id, asked_ns);
    let timeout_ns = SWAP_TIMEOUT.as_nanos() as u64;
    // The candidate never answers: only the old controllers do.
    assert!(m.answer_requests(&mut p, asked_ns + timeout_ns).is_empty());
    assert_eq!(m.roles().shadow_id(0), id);
    let answers = m.answer_requests(&mut p, asked_ns + timeout_ns + 1);
    assert!(
        matches!(
            &answers[..],
            [Answer::Swap {
                id: 42,
                outcome: SwapOutcome::TimedOut,
                ..
            }]
        ),
        "{answers:?}"
    );
    assert_ne!(m.roles().shadow_id(0), id, "abandoned");
    assert_eq!(m.roles().counters.swaps.len(), 0);
}

#[test]
fn a_prepare_whose_spares_never_come_up_is_answered_at_the_timeout() {
    use crate::requests::{Answer, PrepareOutcome, SWAP_TIMEOUT};
    let (mut m, mut p) = machine(ClockMode::Realtime, |_| {});
    let (exe, law): (&std::path::Path, LawId) = ("/opt/law".as_ref(), LawKind::Pbvc1.into());
    m.on(
        &mut p,
        Input::Prepare {
            exe,
            law: &law,
            count: 2,
        },
    )
    .unwrap();
    m.requests_mut().prepare_started(43, exe, &law, 2, 0);
    assert!(m.requests().prepare_pending(exe));
    let timeout_ns = SWAP_TIMEOUT.as_nanos() as u64;
    assert!(m.answer_requests(&mut p, timeout_ns).is_empty());
    let answers = m.answer_requests(&mut p, timeout_ns + 1);
    match &answers[..] {
        [Answer::Prepare {
            id: 43,
            ready: 0,
            count: 2,
            outcome: PrepareOutcome::TimedOut,
            waited_ms,
            ..
        }] => assert!((*waited_ms - SWAP_TIMEOUT.as_secs_f64() * 1e3).abs() < 1e-3),
        other => panic!("one prepare answer, timed out: {other:?}"),
    }
    assert!(!m.requests().prepare_pending(exe));
}
