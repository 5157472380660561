use super::*;

fn gate() -> Gate {
    let mut g = Gate::new(2);
    g.register(0, 11, TEST_KEY);
    g.register(1, 12, TEST_KEY);
    g.open(5);
    g
}

#[test]
fn accepts_answers_of_registered_instances_and_completes() {
    let mut g = gate();
    assert_eq!(g.offer(&cmd(5, 0, 11, 1.5)), CommandVerdict::Accepted);
    assert!(!g.complete());
    assert_eq!(g.offer(&cmd(5, 1, 12, -2.0)), CommandVerdict::Accepted);
    assert!(g.complete());
    let mut lim = Limiter::new(&[1.0, 10.0]);
    let pc = g.assemble(&mut lim);
    assert_eq!((pc.seq, pc.answered_mask), (5, 0b11));
    assert_eq!(&pc.values[..2], &[1.0, -2.0], "joint 0 clamped to 1 V");
    assert_eq!(lim.clamped(2), &[1, 0]);
    assert!(!g.pending());
}

#[test]
fn rejects_nan_infinity_wrong_joint_stale_impostor_and_duplicates() {
    let mut g = gate();
    let rej = |r| CommandVerdict::Rejected(r);
    assert_eq!(g.offer(&cmd(5, 0, 11, f64::NAN)), rej(Rejection::NonFinite));
    assert_eq!(
        g.offer(&cmd(5, 1, 12, f64::NEG_INFINITY)),
        rej(Rejection::NonFinite)
    );
    assert_eq!(g.offer(&cmd(5, 1, 11, 1.0)), rej(Rejection::WrongJoint));
    assert_eq!(g.offer(&cmd(5, 7, 11, 1.0)), rej(Rejection::WrongJoint));
    assert_eq!(g.offer(&cmd(4, 0, 11, 1.0)), rej(Rejection::Stale));
    assert_eq!(g.offer(&cmd(6, 0, 11, 1.0)), rej(Rejection::Stale));
    assert_eq!(
        g.offer(&cmd(5, 0, 99, 1.0)),
        rej(Rejection::UnknownInstance)
    );
    assert_eq!(g.offer(&cmd(5, 0, 11, 1.0)), CommandVerdict::Accepted);
    assert_eq!(g.offer(&cmd(5, 0, 11, 2.0)), rej(Rejection::Duplicate));
    let c = g.counters();
    assert_eq!(c.rejected_non_finite, vec![1, 1]);
    assert_eq!(c.rejected_wrong_joint, vec![2, 0]);
    assert_eq!(c.rejected_stale, vec![2, 0]);
    assert_eq!(c.rejected_unknown_instance, vec![1, 0]);
    assert_eq!(c.rejected_duplicate, vec![1, 0]);
    assert_eq!(c.rejected_total(), 8);
    assert_eq!(g.commands()[0], 1.0, "only the accepted value is kept");
}

#[test]
fn late_joint_keeps_its_last_value_and_late_answer_is_stale() {
    let mut g = gate();
    let mut lim = Limiter::new(&[40.0, 40.0]);
    g.offer(&cmd(5, 0, 11, 3.0));
    g.offer(&cmd(5, 1, 12, 4.0));
    g.assemble(&mut lim);
    g.open(6);
    g.offer(&cmd(6, 0, 11, 5.0));
    let pc = g.assemble(&mut lim);
    assert_eq!(&pc.values[..2], &[5.0, 4.0]);
    assert_eq!(pc.answered_mask, 0b01);
    assert_eq!(g.counters().held_late, vec![0, 1]);
    assert_eq!(
        g.offer(&cmd(6, 1, 12, 4.5)),
        CommandVerdict::Rejected(Rejection::Stale)
    );
}

#[test]
fn shadow_answers_are_recorded_not_forwarded_and_promotion_uses_them_at_once() {
    let mut g = gate();
    g.set_shadow(1, 21, TEST_KEY);
    assert_eq!(g.offer(&cmd(5, 1, 21, 9.0)), CommandVerdict::Shadow);
    assert_eq!(g.offer(&cmd(5, 0, 11, 1.0)), CommandVerdict::Accepted);
    assert!(!g.complete(), "the shadow does not answer for joint 1");
    assert_eq!(g.shadow_streak(1), 1);
    // Joint 1's controller died: its standby takes over within this period.
    assert_eq!(g.promote(1), 21);
    assert!(g.complete());
    let mut lim = Limiter::new(&[40.0, 40.0]);
    let pc = g.assemble(&mut lim);
    assert_eq!(&pc.values[..2], &[1.0, 9.0]);
    g.open(6);
    assert_eq!(
        g.offer(&cmd(6, 1, 12, 1.0)),
        CommandVerdict::Rejected(Rejection::UnknownInstance)
    );
    assert_eq!(g.offer(&cmd(6, 1, 21, 2.0)), CommandVerdict::Accepted);
    assert_eq!(g.counters().shadow_answers, vec![0, 1]);
    assert_eq!(g.counters().rejected_total(), 1);
}

#[test]
fn one_missed_answer_holds_the_shadow_warm_up_and_a_second_restarts_it() {
    let mut g = gate();
    g.set_shadow(0, 31, TEST_KEY);
    g.offer(&cmd(5, 0, 31, 1.0));
    g.open(6);
    g.offer(&cmd(6, 0, 31, 1.0));
    assert_eq!(g.shadow_streak(0), 2);
    // State 7 missed: the streak holds (not grows); state 8 answered: it grows.
    g.open(7);
    g.open(8);
    assert_eq!(g.shadow_streak(0), 2);
    g.offer(&cmd(8, 0, 31, 1.0));
    assert_eq!(g.shadow_streak(0), 3);
    // A second miss in the same warm-up restarts it.
    g.open(9);
    g.open(10);
    assert_eq!(g.shadow_streak(0), 0);
    // A shadow that answers every other state never warms up: each second miss
    // restarts it, so it never reaches a warm-up's length.
    for k in 0..40u64 {
        let seq = 10 + k;
        if k % 2 == 0 {
            g.offer(&cmd(seq, 0, 31, 1.0));
        }
        assert!(
            g.shadow_streak(0) <= 2,
            "state {seq}: {}",
            g.shadow_streak(0)
        );
        g.open(seq + 1);
    }
}

#[test]
fn a_shadow_is_judged_against_the_applied_voltage_from_its_second_answer() {
    let mut g = gate();
    let mut lim = Limiter::new(&[40.0, 40.0]);
    g.set_shadow(0, 31, TEST_KEY);
    // (shadow's answer, active's answer) for states 5, 6, 7, 8
    let periods = [(30.0, 1.0), (1.5, 1.25), (1.0, 1.5), (60.0, 2.0)];
    for (k, (shadow, active)) in periods.into_iter().enumerate() {
        let seq = 5 + k as u64;
        if k > 0 {
            g.open(seq);
        }
        g.offer(&cmd(seq, 0, 31, shadow));
        g.offer(&cmd(seq, 0, 11, active));
        g.offer(&cmd(seq, 1, 12, 0.0));
        g.assemble(&mut lim);
    }
    // States 6 and 7 are judged once state 7 and 8 open; the first (30 V before
    // alignment) is not.
    let vet = g.shadow_vet(0);
    assert_eq!((vet.judged, vet.bump_v(), vet.max_abs_v), (2, 0.5, 1.5));
    g.open(9);
    let vet = g.shadow_vet(0);
    assert_eq!((vet.judged, vet.bump_v(), vet.max_abs_v), (3, 58.0, 60.0));
    // The bump is the recent answers' (the window slides); the largest magnitude is
    // the whole run's.
    for k in 0..BUMP_WINDOW as u64 {
        g.offer(&cmd(9 + k, 0, 31, 2.0));
        g.offer(&cmd(9 + k, 0, 11, 2.0));
        g.offer(&cmd(9 + k, 1, 12, 0.0));
        g.assemble(&mut lim);
        g.open(10 + k);
    }
    let vet = g.shadow_vet(0);
    assert_eq!((vet.bump_v(), vet.max_abs_v), (0.0, 60.0));
    assert_eq!(g.max_step(0), 0.5, "1 → 1.25 → 1.5 → 2");
    // One missed answer keeps the judgement; a second starts it over.
    g.open(100);
    assert_ne!(g.shadow_vet(0), ShadowVet::default());
    g.open(101);
    assert_eq!(g.shadow_vet(0), ShadowVet::default());
}

#[test]
fn held_and_fallback_periods_never_widen_the_steady_step() {
    // Issue 36 #1: a start whose first periods were held at 0 V, then the law's
    // 30 V: the step into the law's first answer is not the law's behaviour (the
    // bound was 4 × 30 V = 120 V, three times the limit).
    let mut g = gate();
    let mut lim = Limiter::new(&[40.0, 40.0]);
    // Joint 0's answer per period from state 5 on: None = silent (held), NaN = the
    // fallback's -5 V.
    let answers = [
        None,
        None,
        Some(30.0),
        Some(29.9),
        Some(29.7),
        Some(f64::NAN),
        Some(29.6),
        Some(29.5),
        Some(39.5),
        Some(45.0),
    ];
    let mut steps = Vec::new();
    for (k, a) in answers.into_iter().enumerate() {
        let seq = 5 + k as u64;
        if k > 0 {
            g.open(seq);
        }
        match a {
            Some(v) if v.is_nan() => g.fill(0, -5.0),
            Some(v) => {
                g.offer(&cmd(seq, 0, 11, v));
            }
            None => {}
        }
        g.offer(&cmd(seq, 1, 12, 0.0));
        g.assemble(&mut lim);
        steps.push((g.fates()[0], g.max_step(0)));
    }
    assert_eq!(steps[1].0, Fate::HeldLate);
    assert_eq!(steps[2], (Fate::Accepted, 0.0), "held 0 V -> 30 V left out");
    assert!((steps[4].1 - 0.2).abs() < 1e-12, "{steps:?}");
    assert_eq!(steps[5].0, Fate::Fallback);
    // -5 V fallback -> 29.6 V is left out too; 29.5 -> 39.5 counts, and a clamped
    // answer (45 V sent as 40 V) is still the law's own.
    assert!((steps[7].1 - 0.2).abs() < 1e-12, "{steps:?}");
    assert!((steps[8].1 - 10.0).abs() < 1e-12, "{steps:?}");
    assert_eq!(steps[9].0, Fate::Clamped);
    assert!((steps[9].1 - 10.0).abs() < 1e-12, "{steps:?}");
}

#[test]
fn in_lockstep_a_state_is_complete_only_once_the_shadows_answered_too() {
    let mut g = gate();
    g.wait_for_shadows(true);
    g.set_shadow(1, 21, TEST_KEY);
    g.offer(&cmd(5, 0, 11, 1.0));
    g.offer(&cmd(5, 1, 12, 2.0));
    assert!(!g.complete());
    assert_eq!(g.shadows_missing(), 0b10);
    assert_eq!(g.offer(&cmd(5, 1, 21, 2.0)), CommandVerdict::Shadow);
    assert!(g.complete());
    // A shadow that goes away no longer holds the state.
    g.assemble(&mut Limiter::new(&[40.0, 40.0]));
    g.open(6);
    g.offer(&cmd(6, 0, 11, 1.0));
    g.offer(&cmd(6, 1, 12, 2.0));
    assert!(!g.complete());
    g.clear_shadow(1);
    assert!(g.complete());
}

#[test]
fn centralised_instance_may_answer_every_joint() {
    let mut g = Gate::new(2);
    g.register(0, 7, TEST_KEY);
    g.register(1, 7, TEST_KEY);
    g.open(0);
    assert_eq!(g.offer(&cmd(0, 0, 7, 1.0)), CommandVerdict::Accepted);
    assert_eq!(g.offer(&cmd(0, 1, 7, 1.0)), CommandVerdict::Accepted);
    assert!(g.complete());
}

#[test]
fn a_command_claiming_an_instance_without_its_tag_is_forged_and_never_stored() {
    let mut g = gate();
    g.set_shadow(1, 21, TEST_KEY);
    g.open(5);
    // The registered id and the right period, but another key: a rogue's command.
    let mut rogue = cmd(5, 0, 11, 40.0);
    rogue.tag = tag_command(&[9; 16], &rogue);
    assert_eq!(g.offer(&rogue), CommandVerdict::Rejected(Rejection::Forged));
    // A legitimate command altered in shared memory after it was tagged.
    let mut altered = cmd(5, 0, 11, 1.0);
    altered.value = 40.0;
    assert_eq!(
        g.offer(&altered),
        CommandVerdict::Rejected(Rejection::Forged)
    );
    let mut shadow = cmd(5, 1, 21, 40.0);
    shadow.tag ^= 1;
    assert_eq!(
        g.offer(&shadow),
        CommandVerdict::Rejected(Rejection::Forged)
    );
    assert!(!g.answered(0), "nothing stored for joint 0");
    assert_eq!(g.counters().rejected_forged, vec![2, 1]);
    // The real one still gets through.
    assert_eq!(g.offer(&cmd(5, 0, 11, 1.0)), CommandVerdict::Accepted);
    assert_eq!(g.commands()[0], 1.0);
}

mod properties {
    //! Whatever arrives, the plant only ever gets finite values within ±v_max, and
    //! only the registered instance's (tagged) values or the held ones.
    use super::*;
    use proptest::prelude::*;

    fn any_value() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(f64::MIN_POSITIVE / 2.0), // subnormal
            Just(1e300),
            Just(-1e300),
            -100.0f64..100.0,
        ]
    }

    /// One command as a rogue or a confused controller might send it.
    fn any_command() -> impl Strategy<Value = (u64, u32, u64, f64, bool)> {
        (
            0u64..6, // sequence (open state is 3)
            0u32..4, // joint (2 exist)
            prop_oneof![Just(11u64), Just(12), Just(21), Just(0), any::<u64>()],
            any_value(),
            any::<bool>(), // tagged with the right key?
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::fuzz_cases(512)))]
        #[test]
        fn the_plant_gets_only_finite_limited_values_of_the_registered_instance(
            cmds in proptest::collection::vec(any_command(), 0..40)
        ) {
            let mut g = gate();
            g.set_shadow(1, 21, TEST_KEY);
            g.open(3);
            let mut expect = [0.0f64; 2]; // held values (nothing sent yet)
            let mut taken = [false; 2];
            for (seq, joint, id, value, tagged) in cmds {
                let mut c = cmd(seq, joint, id, value);
                if !tagged {
                    c.tag ^= 0x5a5a;
                }
                let v = g.offer(&c);
                let j = joint as usize;
                let legit = tagged && seq == 3 && j < 2 && id == 11 + j as u64 && value.is_finite();
                // Both directions: nothing else is accepted, and the first
                // legitimate answer of a joint always is (a gate refusing
                // everything fails here).
                if legit && !taken[j] {
                    prop_assert_eq!(v, CommandVerdict::Accepted, "refused {:?}", c);
                }
                if v == CommandVerdict::Accepted {
                    prop_assert!(legit, "accepted {c:?}");
                    prop_assert!(!taken[j], "a second answer accepted");
                    taken[j] = true;
                    expect[j] = value;
                }
            }
            let mut limiter = Limiter::new(&[40.0, 40.0]);
            let pc = g.assemble(&mut limiter);
            for j in 0..2 {
                let v = pc.values[j];
                prop_assert!(v.is_finite() && v.abs() <= 40.0, "joint {j}: {v}");
                prop_assert_eq!(v, expect[j].clamp(-40.0, 40.0));
            }
        }
    }
}
