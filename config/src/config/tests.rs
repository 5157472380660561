use super::*;

#[test]
fn a_state_wakes_the_controllers_and_the_supervisor_only_when_it_must() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.mode = ClockMode::Realtime;
    let (d, t) = (1_000_000_000u64, c.period_ns());
    let w = |publish, last| c.state_wakes(d, publish, last);
    let both = StateWakes {
        controllers: true,
        supervisor: true,
    };
    let controllers = StateWakes {
        controllers: true,
        supervisor: false,
    };
    let nobody = StateWakes {
        controllers: false,
        supervisor: false,
    };
    assert_eq!(w(d + 50_000, false), controllers);
    assert_eq!(w(c.forward_by_ns(d), false), both);
    assert_eq!(w(d + t, false), nobody);
    assert_eq!(w(d + 5 * t, true), both);
    c.mode = ClockMode::Lockstep;
    assert_eq!(c.state_wakes(0, 123, false), both);
}

#[test]
fn paper_config_is_valid() {
    for s in [Scenario::Regulation, Scenario::Tracking] {
        for l in [LawKind::Pbvc1, LawKind::Pbvc2, LawKind::Torque] {
            RunConfig::paper(s, l).validate().unwrap();
        }
    }
}

#[test]
fn rejects_rate_whose_period_is_not_whole_ns() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.rate_hz = 3000;
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("rate_hz = 3000"), "{e}");
    c.rate_hz = 10_000;
    c.validate().unwrap();
}

#[test]
fn each_executable_a_joint_starts_with_gets_warm_spares_within_the_slots() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    assert!(c.exec_spare_pools().is_empty());
    let pd = LawId::parse("pd").unwrap();
    let exe = std::path::PathBuf::from("/opt/pd");
    for j in 0..2 {
        c.joints[j].exec = Some(exe.clone());
        c.joints[j].law = pd.clone();
    }
    // One per joint that starts with it, each executable once.
    assert_eq!(c.exec_spare_pools(), [(exe.clone(), pd.clone(), 2)]);
    c.failover.exec_spares = Some(1);
    assert_eq!(c.exec_spare_pools(), [(exe.clone(), pd.clone(), 1)]);
    c.failover.exec_spares = Some(0);
    assert!(c.exec_spare_pools().is_empty());
    // With the stack's own spares, at most MAX_JOINTS in all.
    c.failover.exec_spares = Some(MAX_JOINTS as u32);
    let e = c.validate().unwrap_err().to_string();
    assert!(
        e.contains("failover.exec_spares") && e.contains("at most"),
        "{e}"
    );
    c.failover.spares = Some(0);
    assert!(c.validate().is_ok());
}

#[test]
fn executables_no_joint_starts_with_keep_spares_within_the_same_slots() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    let (a, b) = (
        std::path::PathBuf::from("/opt/a"),
        std::path::PathBuf::from("/opt/b"),
    );
    c.failover.spares_exec = vec![a.clone(), b.clone(), a.clone()];
    // Each once, one spare each by default.
    assert_eq!(
        c.extra_spare_executables(),
        [(a.clone(), 1), (b.clone(), 1)]
    );
    // One a joint starts with has its joint's pool already.
    c.joints[0].exec = Some(b.clone());
    c.joints[0].law = LawId::parse("pd").unwrap();
    assert_eq!(c.extra_spare_executables(), [(a.clone(), 1)]);
    // Counted with every other spare: 2 of the stack's + 4 + 4 > 8.
    c.failover.exec_spares = Some(4);
    let e = c.validate().unwrap_err().to_string();
    assert!(
        e.contains("failover.spares_exec") && e.contains("at most 8"),
        "{e}"
    );
    c.failover.exec_spares = Some(3);
    assert!(c.validate().is_ok());
}

#[test]
fn a_scripted_swap_to_an_external_law_needs_its_executable_and_never_brings_45() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    let swap = |law: LawId, exec: Option<&str>| ScriptedSwap {
        at_s: 5.0,
        joint: 0,
        law,
        exec: exec.map(std::path::PathBuf::from),
    };
    c.swaps = vec![swap(LawId::parse("pd").unwrap(), None)];
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("name the executable of its controller"), "{e}");
    c.swaps = vec![swap(LawKind::Torque.into(), None)];
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("law (45) runs centralised"), "{e}");
    c.swaps = vec![swap(LawId::parse("pd").unwrap(), Some("/opt/pd"))];
    assert!(c.validate().is_ok());
}

#[test]
fn rejects_bad_run_id_and_nonfinite_numbers() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.run_id = "a/b".into();
    assert!(c.validate().is_err());
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.v_max_v = f64::NAN;
    assert!(c
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("v_max_v = NaN"));
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Torque);
    c.joints[1].law = LawKind::Pbvc1.into();
    let e = c.validate().unwrap_err().to_string();
    assert!(e.starts_with("joints[1].law = pbvc1"), "{e}");
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.joints[1].gains.set(LawKind::Pbvc1, "k", -3.0).unwrap();
    let e = c.validate().unwrap_err().to_string();
    assert!(e.starts_with("joints[1].gains.pbvc1.k = -3"), "{e}");
}

#[test]
fn external_laws_need_their_executable_and_a_code_of_their_own() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.joints[0].law = LawId::parse("pid-bemf").unwrap();
    let e = c.validate().unwrap_err().to_string();
    assert!(
        e.contains("name the executable of its controller in joints[0].exec"),
        "{e}"
    );
    c.joints[0].exec = Some("/bin/true".into());
    c.validate().unwrap();
    c.joints[1].exec_gains = Some("k=1".into());
    let e = c.validate().unwrap_err().to_string();
    assert!(e.starts_with("joints[1].exec_gains = k=1"), "{e}");
    // Two names whose FNV-1a-32 hashes (top bit set) collide: one run cannot have both.
    assert_eq!(external_code("xkpfo"), external_code("x3rja"));
    c.joints[0].law = LawId::parse("xkpfo").unwrap();
    c.joints[1] = c.joints[0].clone();
    c.joints[1].law = LawId::parse("x3rja").unwrap();
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("its wire code is that of xkpfo"), "{e}");
    c.joints[1].law = LawId::parse("xkpfo").unwrap();
    c.validate().unwrap();
}

#[test]
fn round_trips_through_json() {
    let mut c = RunConfig::paper(Scenario::Regulation, LawKind::Pbvc2);
    c.disturbance = Disturbance::Chirp {
        amplitude: 2.0,
        f0_hz: 0.1,
        f1_hz: 3.0,
    };
    let s = serde_json::to_string(&c).unwrap();
    let back: RunConfig = serde_json::from_str(&s).unwrap();
    assert_eq!(c, back);
}

#[test]
fn spinners_at_one_fifo_priority_on_one_core_are_refused_and_spread_they_run() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.mode = ClockMode::Realtime;
    c.wake = WakeMode::Spin;
    c.rt.fifo_priority = Some(50);
    let e = fifo_spinners(&c).unwrap_err().to_string();
    assert!(
        e.contains("starve each other") && e.contains("--placement os"),
        "{e}"
    );
    assert!(c.clone().validate().is_err());
    c.rt.placement = Placement::Os;
    assert!(fifo_spinners(&c).is_ok());
    c.rt.placement = Placement::Auto;
    c.wake = WakeMode::Blocking;
    assert!(fifo_spinners(&c).is_ok());
    c.wake = WakeMode::Spin;
    c.rt.fifo_priority = None;
    assert!(fifo_spinners(&c).is_ok());
}

#[test]
fn auto_placement_splits_the_chain_from_5_khz_and_keeps_one_core_below() {
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    assert_eq!(c.placement(), Placement::Os, "lockstep");
    c.mode = ClockMode::Realtime;
    for (rate, p) in [
        (1000, Placement::OneCore),
        (4999, Placement::OneCore),
        (defaults::SPLIT_FROM_HZ, Placement::Split),
        (10_000, Placement::Split),
    ] {
        c.rate_hz = rate;
        assert_eq!(c.placement(), p, "{rate} Hz");
    }
    c.wake = WakeMode::Poll;
    assert_eq!(c.placement(), Placement::Os, "busy polling");
    // Spinners under SCHED_FIFO share a core in both placements: refused in both.
    c.wake = WakeMode::Spin;
    c.rt.fifo_priority = Some(50);
    assert!(fifo_spinners(&c).is_err(), "split");
    c.rt.placement = Placement::OneCore;
    assert!(fifo_spinners(&c).is_err(), "one core");
}

#[test]
fn auto_idle_states_are_shallow_only_for_a_permitted_realtime_run() {
    let run = |mode, idle| {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.mode = mode;
        c.rt.idle_states = idle;
        c
    };
    let mut c = run(ClockMode::Realtime, IdleStates::Auto);
    let choice = c.resolve_idle_states(true);
    assert_eq!(c.rt.idle_states, IdleStates::Shallow);
    assert!(!choice.not_permitted, "{}", choice.words);
    // Not permitted: the OS's, and the choice says what is missing.
    let mut c = run(ClockMode::Realtime, IdleStates::Auto);
    let choice = c.resolve_idle_states(false);
    assert_eq!(c.rt.idle_states, IdleStates::Os);
    assert!(choice.not_permitted && choice.words.contains("/dev/cpu_dma_latency"));
    // Lockstep: the OS's, permitted or not, and not for want of a permission.
    let mut c = run(ClockMode::Lockstep, IdleStates::Auto);
    let choice = c.resolve_idle_states(true);
    assert_eq!(c.rt.idle_states, IdleStates::Os);
    assert!(!choice.not_permitted);
    // Asked for: kept as asked (a refused `shallow` is the host check's).
    for idle in [IdleStates::Shallow, IdleStates::Os] {
        let mut c = run(ClockMode::Realtime, idle);
        assert!(!c.resolve_idle_states(false).not_permitted);
        assert_eq!(c.rt.idle_states, idle);
    }
}

#[test]
fn the_auto_scheduler_takes_fifo_only_where_permitted_and_suited() {
    let realtime = |wake| {
        let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
        c.mode = ClockMode::Realtime;
        c.wake = wake;
        c
    };
    // Permitted and suited: FIFO 50 (the plant 51), and the result validates.
    let mut c = realtime(WakeMode::Blocking);
    let choice = c.resolve_scheduler(true);
    assert_eq!(
        (c.rt.scheduler, c.rt.fifo_priority),
        (Scheduler::Fifo, Some(50))
    );
    assert!(!choice.not_permitted && choice.words.contains("SCHED_FIFO 50, the plant 51"));
    assert!(c.validate().is_ok());
    // Not permitted: the normal class, and the choice says what it would gain.
    let mut c = realtime(WakeMode::Blocking);
    let choice = c.resolve_scheduler(false);
    assert_eq!(
        (c.rt.scheduler, c.rt.fifo_priority),
        (Scheduler::Normal, None)
    );
    assert!(choice.not_permitted && choice.words.contains("CAP_SYS_NICE"));
    // Lockstep under auto: the normal class at nice 0, not the chain's −10.
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    assert_eq!(c.rt.nice, defaults::CHAIN_NICE);
    let choice = c.resolve_scheduler(true);
    assert_eq!((c.rt.scheduler, c.rt.nice), (Scheduler::Normal, 0));
    assert!(
        choice.words.contains("SCHED_OTHER at nice 0"),
        "{}",
        choice.words
    );
    // ... and as asked under `normal`.
    let mut c = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    c.rt.scheduler = Scheduler::Normal;
    c.resolve_scheduler(true);
    assert_eq!(c.rt.nice, defaults::CHAIN_NICE);
    // Unsuited, permitted or not: lockstep, busy polling, spinners on one core.
    for (mut c, why) in [
        (
            RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1),
            "lockstep",
        ),
        (realtime(WakeMode::Poll), "busy polling"),
        (realtime(WakeMode::Spin), "starve each other"),
    ] {
        let choice = c.resolve_scheduler(true);
        assert_eq!(c.rt.fifo_priority, None, "{why}");
        assert!(
            !choice.not_permitted && choice.words.contains(why),
            "{}",
            choice.words
        );
        assert!(c.validate().is_ok(), "{why}");
    }
    // Spinners spread over the cores suit it.
    let mut c = realtime(WakeMode::Spin);
    c.rt.placement = Placement::Os;
    c.resolve_scheduler(true);
    assert_eq!(c.rt.fifo_priority, Some(50));
    // A priority given asks for FIFO (what --rt-priority always did), whatever the
    // permission (the host check refuses it there, naming the fix) ...
    let mut c = realtime(WakeMode::Blocking);
    c.rt.fifo_priority = Some(10);
    c.resolve_scheduler(false);
    assert_eq!(
        (c.rt.scheduler, c.rt.fifo_priority),
        (Scheduler::Fifo, Some(10))
    );
    // ... `normal` never takes it, and `normal` with a priority is refused.
    let mut c = realtime(WakeMode::Blocking);
    c.rt.scheduler = Scheduler::Normal;
    c.resolve_scheduler(true);
    assert_eq!(c.rt.fifo_priority, None);
    c.rt.fifo_priority = Some(10);
    c.resolve_scheduler(true);
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("give one of the two"), "{e}");
}

#[test]
fn the_default_sub_steps_keep_a_100_us_step_at_every_rate() {
    for (rate, n) in [
        (1000, 10),
        (10_000, 1),
        (2000, 5),
        (10, 1000),
        (3000, 4),
        (20_000, 1),
    ] {
        assert_eq!(defaults::substeps_for(rate), n, "{rate} Hz");
    }
}
