//! Every transition of the roles, without a process: a fake [`Procs`] records what
//! the roles asked for; the gate is the real (pure) one.
use super::*;
use crate::limits::Limiter;
use edrm_config::config::Scenario;

mod failover;
mod machine;

#[derive(Default)]
struct FakeProcs {
    started: Vec<ControllerSpec>,
    terminated: Vec<String>,
    killed: Vec<String>,
    raised: Vec<String>,
    spares: Vec<ControllerSpec>,
    assigned: Vec<(String, ControllerSpec, String)>,
    recycled: Vec<(String, String)>,
    /// Spares that are stopped when asked
    stopped: Vec<String>,
    /// What every child's log ends with
    last_words: Option<String>,
    /// Children asked to leave a quieter class (each says it did)
    lifted: Vec<String>,
}

impl Procs for FakeProcs {
    fn start_controller(&mut self, spec: &ControllerSpec) -> anyhow::Result<()> {
        self.started.push(spec.clone());
        Ok(())
    }
    fn terminate(&mut self, name: &str) {
        self.terminated.push(name.to_string());
    }
    fn kill(&mut self, name: &str) {
        self.killed.push(name.to_string());
    }
    fn lift_if_quiet(&mut self, name: &str) -> Result<bool, String> {
        self.lifted.push(name.to_string());
        Ok(true)
    }
    fn raise(&mut self, name: &str) -> Result<(), String> {
        self.raised.push(name.to_string());
        Ok(())
    }
    fn start_spare(&mut self, spec: &ControllerSpec, _background: bool) -> anyhow::Result<()> {
        self.spares.push(spec.clone());
        Ok(())
    }
    fn spare_ready(&mut self, _name: &str) -> SpareState {
        SpareState::Ready
    }
    fn spare_stopped(&mut self, name: &str) -> bool {
        self.stopped.iter().any(|s| s == name)
    }
    fn last_words(&mut self, _name: &str) -> Option<String> {
        self.last_words.clone()
    }
    fn assign_spare(
        &mut self,
        spare: &str,
        spec: &ControllerSpec,
        line: &str,
    ) -> anyhow::Result<()> {
        self.assigned
            .push((spare.to_string(), spec.clone(), line.to_string()));
        Ok(())
    }
    fn recycle_spare(&mut self, name: &str, spare: &str) -> anyhow::Result<()> {
        self.recycled.push((name.to_string(), spare.to_string()));
        Ok(())
    }
}

/// A two-joint arm (law (24)), its gate with the first controllers registered.
fn setup(f: impl FnOnce(&mut RunConfig)) -> (Roles, Gate, FakeProcs) {
    setup_on(Host::quiet(), f)
}

/// [`setup`] in the world `host` gives.
fn setup_on(host: Host, f: impl FnOnce(&mut RunConfig)) -> (Roles, Gate, FakeProcs) {
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    // No warm spares unless a test asks (their ids would shift the others').
    cfg.failover.spares = Some(0);
    f(&mut cfg);
    let mut gate = Gate::new(2);
    let roles = Roles::new(&cfg, host);
    for j in 0..2 {
        let (id, key) = roles.key_of_active(j).unwrap();
        gate.register(j, id, key);
    }
    (roles, gate, FakeProcs::default())
}

/// The key of instance `id`: a first controller's, or one the roles started.
fn key(r: &Roles, p: &FakeProcs, id: u64) -> wire::auth::Key {
    r.first_specs()
        .iter()
        .chain(p.started.iter())
        .chain(p.spares.iter())
        .chain(p.assigned.iter().map(|a| &a.1))
        .find(|s| s.id == id)
        .map_or([0; 16], |s| s.key)
}

/// Instance `id`'s answer to state `seq`, tagged with its own key.
#[allow(clippy::too_many_arguments)]
fn answer(gate: &mut Gate, r: &Roles, p: &FakeProcs, seq: u64, joint: u32, id: u64, value: f64) {
    let mut c = super::super::gate::cmd(seq, joint, id, value);
    c.tag = wire::auth::tag_command(&key(r, p, id), &c);
    let _ = gate.offer(&c);
}

fn forward(gate: &mut Gate) {
    let _ = gate.assemble(&mut Limiter::new(&[40.0, 40.0]));
}

/// Asks at state 0 for `joint` to swap to law (33) for `reason`; the replacement's
/// id.
fn swap_to_pbvc2(
    r: &mut Roles,
    p: &mut FakeProcs,
    gate: &mut Gate,
    joint: usize,
    reason: &str,
) -> u64 {
    r.request_swap(
        p,
        gate,
        joint,
        LawKind::Pbvc2.into(),
        0,
        reason.into(),
        None,
        None,
    )
    .unwrap()
}

#[test]
fn a_swap_starts_a_shadow_that_takes_over_once_warm_and_retires_the_old() {
    let (mut r, mut gate, mut p) = setup(|_| {});
    let id = swap_to_pbvc2(&mut r, &mut p, &mut gate, 0, "test");
    assert_eq!(id, 3, "the first free id after instances 1 and 2");
    assert_eq!(p.started.len(), 1);
    assert!(p.started[0].shadow && p.started[0].name == "controller-0.r3");
    assert_eq!(r.shadow_id(0), 3);
    let mut switched_at = None;
    for seq in 0..30 {
        gate.open(seq);
        let changed = r.on_open(&mut gate, seq).unwrap();
        if changed {
            // Scheduled SWITCH_LEAD states ahead, on the roster.
            assert_eq!(seq, WARM_PERIODS);
            assert_eq!(r.roster().active[0], 3);
            assert_eq!(r.roster().from_seq, seq + SWITCH_LEAD);
            assert_eq!(r.roster().active_for(seq + 1, 0), 1, "old one until then");
        }
        if r.shadow_id(0) == 0 && switched_at.is_none() {
            switched_at = Some(seq);
        }
        let active0 = r.roster().active_for(seq, 0);
        answer(&mut gate, &r, &p, seq, 0, active0, 1.0);
        answer(&mut gate, &r, &p, seq, 0, 3, 1.0); // the shadow (or, switched, a duplicate)
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
        forward(&mut gate);
        if seq == WARM_PERIODS + SWITCH_LEAD {
            assert!(p.terminated.is_empty(), "not while the chain works");
        }
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    }
    assert_eq!(switched_at, Some(WARM_PERIODS + SWITCH_LEAD));
    assert_eq!(p.terminated, vec!["controller-0".to_string()]);
    assert!(p.raised.is_empty(), "warm at once: left in the idle class");
    let rec = &r.counters.swaps[0];
    assert!(!rec.raised_from_idle);
    assert_eq!((rec.from_instance, rec.to_instance), (Some(1), 3));
    assert_eq!(rec.active_from_seq, WARM_PERIODS + SWITCH_LEAD);
    // The old one's exit is a retirement, not a death.
    assert!(!r
        .on_exit(&mut p, &mut gate, "controller-0", "exit status: 3", 40)
        .unwrap());
    assert_eq!(r.counters.controller_deaths, vec![0, 0]);
}

#[test]
fn a_replacement_that_cannot_warm_up_is_raised_from_the_idle_class_once_then_takes_over() {
    // Where shadows wait in the idle class (as root) and where they cannot leave it.
    let may: [fn() -> bool; 2] = [|| true, || false];
    for can_leave_idle in may {
        raised_once_then_in_charge(Host {
            can_leave_idle,
            ..Host::quiet()
        });
    }
}

fn raised_once_then_in_charge(host: Host) {
    let (mut r, mut gate, mut p) = setup_on(host, |_| {});
    let id = swap_to_pbvc2(&mut r, &mut p, &mut gate, 0, "test");
    // As on a busy box: the shadow answers 5 states of every 7, never
    // WARM_PERIODS in a row, until it is raised; then every state.
    let root = (host.can_leave_idle)();
    let mut raised_at = None;
    for seq in 0..RAISE_UNWARMED_AFTER_PERIODS + 40 {
        gate.open(seq);
        r.on_open(&mut gate, seq).unwrap();
        let active0 = r.roster().active_for(seq, 0);
        answer(&mut gate, &r, &p, seq, 0, active0, 1.0);
        if raised_at.is_some() || seq % 7 < 5 {
            answer(&mut gate, &r, &p, seq, 0, id, 1.0);
        }
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
        forward(&mut gate);
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        if raised_at.is_none()
            && (!p.raised.is_empty() || (!root && seq == RAISE_UNWARMED_AFTER_PERIODS))
        {
            raised_at = Some(seq);
        }
        if seq < RAISE_UNWARMED_AFTER_PERIODS {
            assert_eq!(r.shadow_id(0), id, "state {seq}: still a shadow, not warm");
        }
    }
    assert_eq!(raised_at, Some(RAISE_UNWARMED_AFTER_PERIODS));
    // Once, and only where shadows wait in the idle class (as root).
    let want: Vec<String> = if root {
        vec!["controller-0.r3".into()]
    } else {
        vec![]
    };
    assert_eq!(p.raised, want);
    assert_eq!(r.shadow_id(0), 0, "warm once raised: in charge");
    let rec = &r.counters.swaps[0];
    assert_eq!(rec.to_instance, id);
    assert_eq!(rec.raised_from_idle, root, "raised only as root");
    // Warm WARM_PERIODS answers in a row after the raise at the latest (its streak
    // may have begun before), in charge SWITCH_LEAD states after that.
    let from = rec.active_from_seq;
    let latest = RAISE_UNWARMED_AFTER_PERIODS + 1 + WARM_PERIODS + SWITCH_LEAD;
    assert!(
        from > RAISE_UNWARMED_AFTER_PERIODS && from <= latest,
        "in charge from {from}"
    );
}

#[test]
fn a_stopped_spare_is_never_handed_a_swap_the_next_ready_one_is() {
    // Issue 36 #7: a SIGSTOPped spare still counted ready was handed the next swap,
    // which was abandoned after 3 s.
    let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(2));
    r.start_spares(&mut p, false);
    gate.open(0);
    r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
    assert_eq!(r.spares().filter(|(_, ready)| *ready).count(), 2);
    let first = r.spares().next().unwrap().0.to_string();
    p.stopped.push(first.clone());
    forward(&mut gate);
    swap_to_pbvc2(&mut r, &mut p, &mut gate, 1, "test");
    assert_eq!(p.killed, vec![first.clone()]);
    assert_eq!(p.assigned.len(), 1);
    assert_ne!(
        p.assigned[0].0, first,
        "the stopped spare was handed the swap"
    );
    assert!(r.spares().all(|(name, _)| name != first));
    assert!(r
        .counters
        .events
        .join("\n")
        .contains("was stopped (SIGSTOP or a debugger)"));
}

#[test]
fn the_roster_names_the_standbys_and_the_ready_spares_with_a_new_version_each_change() {
    let (mut r, mut gate, mut p) = setup(|c| {
        c.failover.standby = true;
        c.failover.spares = Some(2);
    });
    let v0 = r.roster().version;
    assert!(!r.refresh_roster(), "nothing to add yet");
    r.start_standbys(&mut p, &mut gate).unwrap();
    r.start_spares(&mut p, false);
    assert!(r.refresh_roster());
    let roster = r.roster();
    assert_eq!(roster.version, v0 + 1);
    assert_eq!(&roster.standby[..2], &[3, 4]);
    assert_eq!(roster.spares, [0; MAX_JOINTS], "not ready yet");
    gate.open(0);
    r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
    assert_eq!(r.spares().filter(|(_, ready)| *ready).count(), 2);
    assert!(r.refresh_roster());
    let ids: Vec<u64> = r
        .roster()
        .spares
        .iter()
        .copied()
        .filter(|&id| id != 0)
        .collect();
    assert_eq!(ids.len(), 2, "{:?}", r.roster().spares);
    assert!(ids.iter().all(|id| ![1, 2, 3, 4].contains(id)), "{ids:?}");
    assert_eq!(r.roster().version, v0 + 2);
    assert!(!r.refresh_roster(), "unchanged: no new version");
    assert_eq!(r.roster().version, v0 + 2);
}

#[test]
fn a_swap_takes_a_ready_spare_and_a_new_one_starts_after_the_switch() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
    r.start_spares(&mut p, false);
    assert_eq!(p.spares.len(), 1);
    assert_eq!(p.spares[0].name, "controller-spare3");
    // Not ready until the roles have asked (at the next housekeeping).
    gate.open(0);
    r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
    assert_eq!(
        r.spares().collect::<Vec<_>>(),
        [("controller-spare3", true)]
    );
    forward(&mut gate);
    let id = swap_to_pbvc2(&mut r, &mut p, &mut gate, 1, "test");
    // The spare became the shadow: its id and key, nothing started, told to answer
    // from the next state (state 0 was forwarded).
    assert_eq!(id, 3);
    assert!(p.started.is_empty());
    let (spare, spec, line) = &p.assigned[0];
    assert_eq!(
        (spare.as_str(), spec.name.as_str()),
        ("controller-spare3", "controller-1.r3")
    );
    assert_eq!(spec.key, p.spares[0].key);
    let a = wire::spare::Assignment::parse(line).unwrap();
    assert_eq!((a.joint, a.law, a.from_seq), (1, LawKind::Pbvc2.into(), 1));
    assert!(r.counters.events.join("\n").contains("(a warm spare)"));
    // No new spare while the swap's window is open, nor while the retired
    // controller tears down: one disturbance of the loop at a time.
    for seq in 1..=WARM_PERIODS + SWITCH_LEAD + 1 {
        gate.open(seq);
        r.on_open(&mut gate, seq).unwrap();
        answer(&mut gate, &r, &p, seq, 0, 1, 1.0);
        let active1 = r.roster().active_for(seq, 1);
        answer(&mut gate, &r, &p, seq, 1, active1, 2.0);
        if active1 != 3 {
            answer(&mut gate, &r, &p, seq, 1, 3, 2.0);
        }
        forward(&mut gate);
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
        assert_eq!(p.spares.len(), 1, "state {seq}");
    }
    assert_eq!(r.counters.swaps.len(), 1, "switched");
    let rec = &r.counters.swaps[0];
    assert!(rec.from_spare && rec.to_instance == 3);
    assert!(rec.first_answer_ms <= rec.vetted_ms && rec.vetted_ms <= rec.request_to_active_ms);
    assert_eq!(rec.old_gone_ms, None);
    r.on_exit(&mut p, &mut gate, "controller-1", "exit status: 3", 20)
        .unwrap();
    r.start_due_swaps(&mut p, &mut gate, 20).unwrap();
    assert_eq!(p.spares.len(), 2, "a new spare once the old one is gone");
    assert!(r.counters.swaps[0].old_gone_ms.is_some());
    assert_eq!(p.spares[1].name, "controller-spare4");
    assert_eq!(r.counters.spares_used, 1);
    // An --exec controller no joint starts with never comes from a spare.
    r.start_due_swaps(&mut p, &mut gate, 20).unwrap();
    let exe = std::path::Path::new("/bin/true");
    r.request_swap(
        &mut p,
        &mut gate,
        0,
        LawKind::Pbvc2.into(),
        20,
        "t".into(),
        Some(exe),
        None,
    )
    .unwrap();
    assert_eq!(p.started.len(), 1);
    assert!(r
        .counters
        .events
        .join("\n")
        .contains("no warm spare runs its executable"));
}

#[test]
fn a_swap_to_an_executable_takes_a_warm_spare_of_it_and_of_its_law_only() {
    let exe = std::path::PathBuf::from("/opt/laws/pd");
    let pd = LawId::parse("pd").unwrap();
    let (mut r, mut gate, mut p) = setup(|c| {
        c.failover.spares = Some(1);
        c.joints[1].exec = Some(exe.clone());
        c.joints[1].law = pd.clone();
    });
    r.start_spares(&mut p, false);
    // One of the stack's own controller, one of the joint's executable.
    let exes: Vec<_> = p.spares.iter().map(|s| s.exe.clone()).collect();
    assert_eq!(exes, [None, Some(exe.clone())]);
    gate.open(0);
    r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
    forward(&mut gate);
    // Joint 0 to the executable's law: its spare, nothing started.
    let id = r
        .request_swap(
            &mut p,
            &mut gate,
            0,
            pd.clone(),
            0,
            "t".into(),
            Some(&exe),
            None,
        )
        .unwrap();
    assert!(p.started.is_empty(), "started {:?}", p.started);
    let (spare, spec, line) = &p.assigned[0];
    assert_eq!(spare, &p.spares[1].name);
    assert_eq!(spec.key, p.spares[1].key);
    let a = wire::spare::Assignment::parse(line).unwrap();
    assert_eq!((a.joint, &a.law, a.instance_id), (0, &pd, Some(id)));
    assert!(r.counters.events.join("\n").contains("(a warm spare)"));
    // Joint 1 to another executable, or to this one for a law it does not run: a
    // process each, never the stack's spare nor the executable's.
    let other = std::path::Path::new("/opt/laws/other");
    r.request_swap(
        &mut p,
        &mut gate,
        1,
        pd.clone(),
        0,
        "t".into(),
        Some(other),
        None,
    )
    .unwrap();
    assert_eq!(p.started.len(), 1);
    assert!(r
        .counters
        .events
        .join("\n")
        .contains("no warm spare runs its executable"));
    r.request_swap(
        &mut p,
        &mut gate,
        1,
        LawKind::Pbvc2.into(),
        0,
        "t".into(),
        Some(&exe),
        None,
    )
    .unwrap();
    assert_eq!((p.started.len(), p.assigned.len()), (2, 1));
}

/// Runs joint `j`'s swap to `law` requested at state `at` until its switch, the
/// shadow and the controller in charge answering every state; the last state run.
fn swap_through(
    r: &mut Roles,
    gate: &mut Gate,
    p: &mut FakeProcs,
    j: usize,
    law: LawKind,
    at: u64,
) -> u64 {
    let new = r
        .request_swap(p, gate, j, law.into(), at, "t".into(), None, None)
        .unwrap();
    let end = at + WARM_PERIODS + SWITCH_LEAD + 2;
    for seq in at + 1..=end {
        gate.open(seq);
        r.on_open(gate, seq).unwrap();
        for k in 0..2 {
            let active = r.roster().active_for(seq, k);
            answer(gate, r, p, seq, k as u32, active, 1.0);
            if k == j && active != new {
                answer(gate, r, p, seq, k as u32, new, 1.0);
            }
        }
        forward(gate);
        r.start_due_swaps(p, gate, seq).unwrap();
    }
    assert_eq!(
        r.roster().active_for(end, j),
        new,
        "switched by state {end}"
    );
    end
}

#[test]
fn a_controller_from_a_spare_is_retired_back_into_a_spare_and_nothing_starts_or_ends() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
    r.start_spares(&mut p, false);
    gate.open(0);
    r.start_due_swaps(&mut p, &mut gate, 0).unwrap();
    forward(&mut gate);
    // The first controller did not come from a spare: it ends, a new spare starts.
    let seq = swap_through(&mut r, &mut gate, &mut p, 1, LawKind::Pbvc2, 0);
    assert_eq!(p.terminated, ["controller-1"]);
    r.on_exit(&mut p, &mut gate, "controller-1", "exit status: 3", seq)
        .unwrap();
    r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    assert_eq!(p.spares.len(), 2);
    r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    // controller-1.r3 came from spare 3: the next swap sends it back to being a
    // spare (a new id and name, its key), and no process starts or ends.
    let seq = swap_through(&mut r, &mut gate, &mut p, 1, LawKind::Pbvc1, seq);
    assert_eq!(p.terminated, ["controller-1"], "nothing more terminated");
    assert_eq!(p.spares.len(), 2, "no spare started");
    assert!(p.started.is_empty());
    assert_eq!(
        p.recycled,
        [(
            "controller-1.r3".to_string(),
            "controller-spare5".to_string()
        )]
    );
    assert_eq!(r.counters.spares_recycled, 1);
    let rec = r.counters.swaps.last().unwrap();
    assert_eq!(rec.from_instance, Some(3));
    // Gone from the loop once it says it is ready again (the fake says so at once).
    assert!(rec.old_gone_ms.is_some());
    assert_eq!(
        r.spares().collect::<Vec<_>>(),
        [("controller-spare5", true)]
    );
    // The recycled spare, with the key it had, is what the third swap takes; its
    // assignment names its new instance id.
    let key3 = key(&r, &p, 3);
    let new = r
        .request_swap(
            &mut p,
            &mut gate,
            1,
            LawKind::Pbvc2.into(),
            seq,
            "t".into(),
            None,
            None,
        )
        .unwrap();
    assert_eq!(new, 5);
    let (spare, spec, line) = p.assigned.last().unwrap();
    assert_eq!(spare, "controller-spare5");
    assert_eq!(spec.key, key3);
    let a = wire::spare::Assignment::parse(line).unwrap();
    assert_eq!(a.instance_id, Some(5));
    // Its commands verify under that key with the new id.
    gate.open(seq + 1);
    answer(&mut gate, &r, &p, seq + 1, 1, 5, 1.0);
    assert_eq!(gate.shadow_streak(1), 1);
}

#[test]
fn a_spare_that_dies_unused_is_replaced_three_times_in_the_window_then_none() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
    // Its log's last line says why (an executable built against other message types).
    p.last_words = Some("error: opening edrm/x/roster: IncompatibleTypes".into());
    r.start_spares(&mut p, false);
    for k in 0..=MAX_SPARE_RESPAWNS {
        let name = p.spares.last().unwrap().name.clone();
        r.on_exit(&mut p, &mut gate, &name, "exit status: 2", 5)
            .unwrap();
        assert!(
            r.counters.events.last().unwrap().contains(&format!(
                "{name} exited unused: exit status: 2 (its log ends: \"error: opening edrm/x/roster: IncompatibleTypes\")"
            )),
            "{:?}",
            r.counters.events.last()
        );
        assert_eq!(r.counters.spare_losses, k + 1);
        r.start_due_swaps(&mut p, &mut gate, 5).unwrap();
    }
    assert_eq!(
        p.spares.len() as u64,
        1 + MAX_SPARE_RESPAWNS,
        "the first and 3 more"
    );
    assert_eq!(r.spares().count(), 0);
    assert!(r
        .counters
        .events
        .join("\n")
        .contains("the run keeps no spares"));
}

#[test]
fn losses_further_apart_than_the_window_are_replaced_however_many() {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.spares = Some(1));
    r.start_spares(&mut p, false);
    let window = RESPAWN_WINDOW_S * 1000;
    // Losses every half window: never more than 2 within one window.
    for k in 0..10u64 {
        let name = p.spares.last().unwrap().name.clone();
        let seq = 5 + k * window / 2;
        r.on_exit(&mut p, &mut gate, &name, "exit status: 2", seq)
            .unwrap();
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    }
    assert_eq!(r.counters.spare_losses, 10);
    assert_eq!(p.spares.len(), 11, "the first and 10 more");
    assert_eq!(r.spares().count(), 1);
    // Then 4 within one window: a crash loop.
    for k in 0..=MAX_SPARE_RESPAWNS {
        let name = p.spares.last().unwrap().name.clone();
        let seq = 10 * window + k;
        r.on_exit(&mut p, &mut gate, &name, "exit status: 2", seq)
            .unwrap();
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    }
    assert_eq!(r.spares().count(), 0);
}

/// What the controller in charge answers: a ramp of 0.1 V a period up to 20 V.
fn ramp(seq: u64) -> f64 {
    (0.1 * seq as f64).min(20.0)
}

/// Runs a requested swap on joint 0 whose shadow answers `shadow(seq)` while the
/// controller in charge answers [`ramp`].
fn swap_with(bump_v: Option<f64>, shadow: impl Fn(u64) -> f64) -> (Roles, FakeProcs) {
    let (mut r, mut gate, mut p) = setup(|c| c.failover.swap_bump_v = bump_v);
    swap_to_pbvc2(&mut r, &mut p, &mut gate, 0, REQUESTED);
    for seq in 0..MAX_WARM_PERIODS + 30 {
        gate.open(seq);
        r.on_open(&mut gate, seq).unwrap();
        let active0 = r.roster().active_for(seq, 0);
        answer(
            &mut gate,
            &r,
            &p,
            seq,
            0,
            active0,
            (0.1 * seq as f64).min(20.0),
        );
        answer(&mut gate, &r, &p, seq, 0, 3, shadow(seq));
        answer(&mut gate, &r, &p, seq, 1, 2, 2.0);
        forward(&mut gate);
        r.start_due_swaps(&mut p, &mut gate, seq).unwrap();
    }
    (r, p)
}

#[test]
fn a_replacement_that_does_not_continue_the_applied_voltage_is_refused() {
    // Continues the ramp within 0.05 V after a wild first answer: taken.
    let (r, _) = swap_with(None, |k| if k == 0 { 30.0 } else { ramp(k) + 0.05 });
    assert_eq!(
        r.counters.swaps[0].active_from_seq,
        WARM_PERIODS + SWITCH_LEAD
    );
    assert_eq!(r.counters.swaps.len(), 1);
    assert!(r.counters.refused_swaps.is_empty());
    let rec = &r.counters.swaps[0];
    assert!((rec.warm_up_max_bump_v - 0.05).abs() < 1e-9, "{rec:?}");
    // The bound: 4 × the largest step (0.1 V), at least 1 % of 40 V.
    assert!((rec.bump_bound_v - 0.4).abs() < 1e-9, "{rec:?}");
    // Chatters by ±0.5 V around the applied voltage: refused, the old one stays.
    let chatter = |k: u64| ramp(k) + if k.is_multiple_of(2) { 0.5 } else { -0.5 };
    let (r, p) = swap_with(None, chatter);
    assert!(r.counters.swaps.is_empty());
    let refused = &r.counters.refused_swaps[0];
    assert_eq!((refused.joint, refused.instance), (0, 3));
    assert!(
        refused.why.contains("more than the bump bound 0.4000 V"),
        "{}",
        refused.why
    );
    assert_eq!(p.terminated, vec!["controller-0.r3".to_string()]);
    assert_eq!(r.roster().active[0], 1);
    // The same with a looser bound set by hand: taken.
    let (r, _) = swap_with(Some(1.5), chatter);
    assert_eq!(r.counters.swaps.len(), 1);
    // Within the bump bound but beyond the limit: refused.
    let (r, _) = swap_with(
        Some(80.0),
        |k| if k.is_multiple_of(2) { 45.0 } else { -45.0 },
    );
    assert!(r.counters.refused_swaps[0]
        .why
        .contains("beyond the ±40 V limit"));
}
