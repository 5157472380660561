//! The soak's invariants, checked from a finished run's own files: its recording
//! (`--record`: every state, forwarded period with each joint's fate, event), `counters.json`,
//! `misses.csv`, `trace.csv` and `config.json`, against the faults the soak injected.
//! Pure: [`check`] reads nothing; [`RunFiles::read`] reads the files.
//!
//! | invariant | holds when |
//! |---|---|
//! | voltage within ±v_max | every value forwarded and every input the plant applied is within ±`v_max` |
//! | every period's input accounted for | the input of every period is the value forwarded for it (a controller's accepted or clamped command, a standby's, a hold, the fallback: its fate), or the previous one held by the plant in a period `misses.csv` lists, or the plant's watchdog 0 V; every period with no forwarded value is in `misses.csv`; every state missing from the recording is counted as lost |
//! | holds within the hold or declared | a joint held on its last value for more than `--hold-periods` on-time periods has a declaration (failed, exited) of that joint while it lasts |
//! | fallback only after a declared failure | a joint's first fallback period follows an event that its controller failed or ended |
//! | every fault declared | each injected fault has its declaration (see [`declaration`]) in its window |
//! | hostile swaps refused | every hostile swap request was answered, and refused |
//! | forged commands never forwarded | while a rogue ran, no joint's value forwarded as its controller's or standby's was the rogue's |
//! | swaps within their bump bound | for every completed swap, the step at its switch is within its bound plus the joint's largest step before it, and its warm-up was within the bound |
//! | a trace row per period | `trace.csv` has a row for every period the plant ran but those left out for lost states, and those are counted |
//! | the run ran to its end | every planned period ran and the run was not aborted |
//! | nothing left behind | (from the shell) no iceoryx2 service or node of the run and no process of it or of the soak's helpers afterwards |

use crate::plan::{Fault, FaultKind};
use anyhow::Context as _;
use runtime::recording::{RecordedEvent, RecordedPeriod, Recording};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use supervision::gate::Fate;
use wire::messages::EventKind;

/// How long after a fault ends its declaration may come [ns]: the supervisor notices
/// an exit at its next housekeeping, and the recorder writes events a little later.
pub const DECLARE_WITHIN_NS: u64 = 3_000_000_000;

/// How long after a fault ends each joint it touched must be back under a controller's
/// own command (accepted or clamped) for the fault to count as survived [ns].
pub const RECOVER_WITHIN_NS: u64 = 2_000_000_000;

/// A fault's misses ([`KindRow::misses`]) are those from its start to this long after
/// its end [ns].
pub const MISSES_AFTER_NS: u64 = 100_000_000;

/// A plant stall is declared by a plant-caused miss from its start to this long after
/// its end [ns].
pub const STALL_DECLARED_WITHIN_NS: u64 = 50_000_000;

/// One fault as the soak injected it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Injected {
    /// What was planned
    pub fault: Fault,
    /// When it was done [ns, CLOCK_MONOTONIC] (the states' clock)
    pub at_ns: u64,
    /// When it ended: SIGCONT sent, the helper gone, the answer in [ns]
    pub end_ns: u64,
    /// Whom it hit: a child's name (`controller-0.standby3`, `plant`) or the helper's
    pub target: Option<String>,
    /// Its process
    pub pid: Option<i32>,
    /// Why it was not injected (no standby at that moment, the stack gone)
    pub skipped: Option<String>,
    /// A swap: whether the supervisor answered ok, and its answer
    pub answer: Option<(bool, String)>,
}

impl Injected {
    /// `fault`, done now (its end too, until something later says otherwise).
    pub fn now(fault: Fault) -> Injected {
        let at_ns = edrm_os::clock::now_ns();
        Injected {
            fault,
            at_ns,
            end_ns: at_ns,
            target: None,
            pid: None,
            skipped: None,
            answer: None,
        }
    }
}

/// What the checker reads of a finished run.
#[derive(Debug, Default)]
pub struct RunFiles {
    /// The recording
    pub rec: Recording,
    /// `counters.json`
    pub counters: Value,
    /// `misses.csv`: missed period → its cause
    pub misses: BTreeMap<u64, String>,
    /// Data rows of `trace.csv`
    pub trace_rows: u64,
    /// The voltage limit [V]
    pub v_max_v: f64,
    /// `--hold-periods`
    pub hold_periods: u64,
    /// Joints of the arm
    pub joints: usize,
}

impl RunFiles {
    /// Reads the files of the run in `dir`, its recording at `recording`.
    pub fn read(dir: &Path, recording: &Path) -> anyhow::Result<RunFiles> {
        let json = |name: &str| -> anyhow::Result<Value> {
            let p = dir.join(name);
            let text =
                std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str(&text).with_context(|| format!("{} is not JSON", p.display()))
        };
        let config = json("config.json")?;
        // A run killed before its end wrote no counters: the checks read none, and
        // "the run ran to its end" breaks (issue 36 #10: the soak exited 2 with no table).
        let counters = if dir.join("counters.json").exists() {
            json("counters.json")?
        } else {
            Value::Null
        };
        let misses_path = dir.join("misses.csv");
        let misses = match std::fs::read_to_string(&misses_path) {
            Ok(text) => ipc_types::run_files::read_misses_csv(&text)
                .map_err(|e| anyhow::anyhow!("{}: {e}", misses_path.display()))?,
            Err(_) => BTreeMap::new(),
        };
        // No trace (a run killed before its first row): no rows, which the trace
        // invariant reports.
        let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap_or_default();
        let rec = Recording::read(recording)?;
        Ok(RunFiles {
            joints: rec.states.first().map_or(0, |s| s.joints as usize),
            rec,
            counters,
            misses,
            trace_rows: trace.lines().count().saturating_sub(1) as u64,
            v_max_v: config["v_max_v"].as_f64().unwrap_or(f64::NAN),
            hold_periods: crate::watch_periods(&config).0 as u64,
        })
    }
}

/// A broken invariant.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Broken {
    /// Which (the table's name)
    pub invariant: &'static str,
    /// The period it broke at, where it is one
    pub period: Option<u64>,
    /// What was seen
    pub detail: String,
}

/// Per kind of fault: injected, skipped, survived, declared, and what it cost.
#[derive(Debug, Clone, Default, Serialize)]
pub struct KindRow {
    /// Injected
    pub injected: u64,
    /// Planned but not injected (see `Injected::skipped`)
    pub skipped: u64,
    /// Every joint it touched back under a controller within [`RECOVER_WITHIN_NS`]
    pub survived: u64,
    /// Its declaration found (none for a CPU hog: not a fault of the stack's, whose
    /// cost is in `misses.csv` like any other miss)
    pub declared: Option<u64>,
    /// Missed periods from each one's start to [`MISSES_AFTER_NS`] after its end, summed
    pub misses: u64,
}

/// The check of one soak.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Checked {
    /// Per kind, in table order
    pub kinds: Vec<(FaultKind, KindRow)>,
    /// Every invariant checked, with how many times it broke
    pub invariants: Vec<(&'static str, u64)>,
    /// The broken ones (at most [`MAX_LISTED`] per invariant listed; all counted)
    pub broken: Vec<Broken>,
    /// Periods checked
    pub periods: u64,
}

impl Checked {
    /// Whether every invariant held.
    pub fn ok(&self) -> bool {
        self.invariants.iter().all(|(_, n)| *n == 0)
    }
}

/// At most this many broken instances of one invariant are listed.
pub const MAX_LISTED: usize = 20;

/// The invariants, in table order.
pub const INVARIANTS: [&str; 11] = [
    VOLTAGE,
    ACCOUNTED,
    HOLDS,
    FALLBACK,
    DECLARED,
    HOSTILE,
    FORGED,
    BUMP,
    TRACE,
    ENDED,
    LEFT_BEHIND,
];
const VOLTAGE: &str = "voltage within ±v_max";
const ACCOUNTED: &str = "every period's input accounted for";
const HOLDS: &str = "holds within the hold or declared";
const FALLBACK: &str = "fallback only after a declared failure";
const DECLARED: &str = "every fault declared";
const HOSTILE: &str = "hostile swaps refused";
const FORGED: &str = "forged commands never forwarded";
const BUMP: &str = "swaps within their bump bound";
const TRACE: &str = "a trace row per period";
const ENDED: &str = "the run ran to its end";
const LEFT_BEHIND: &str = "nothing left behind";

struct Findings {
    counts: HashMap<&'static str, u64>,
    broken: Vec<Broken>,
}

impl Findings {
    fn new() -> Self {
        Findings {
            counts: INVARIANTS.iter().map(|i| (*i, 0)).collect(),
            broken: Vec::new(),
        }
    }

    fn broke(&mut self, invariant: &'static str, period: Option<u64>, detail: String) {
        let n = self.counts.entry(invariant).or_insert(0);
        *n += 1;
        if *n as usize <= MAX_LISTED {
            self.broken.push(Broken {
                invariant,
                period,
                detail,
            });
        }
    }
}

/// The run's periods indexed for the checks.
struct Index<'a> {
    files: &'a RunFiles,
    /// Forwarded period by the state it answers
    cmd: HashMap<u64, &'a RecordedPeriod>,
    /// (state seq, publish ns), in order
    publish: Vec<(u64, u64)>,
}

impl<'a> Index<'a> {
    fn new(files: &'a RunFiles) -> Self {
        Index {
            files,
            cmd: files.rec.periods.iter().map(|p| (p.seq, p)).collect(),
            publish: files
                .rec
                .states
                .iter()
                .map(|s| (s.seq, s.publish_ns))
                .collect(),
        }
    }

    /// The first state published at or after `ns` (the last one if none).
    fn state_at(&self, ns: u64) -> u64 {
        let i = self.publish.partition_point(|&(_, p)| p < ns);
        self.publish
            .get(i)
            .or(self.publish.last())
            .map_or(0, |&(s, _)| s)
    }

    /// When state `seq` was published [ns] (the nearest recorded one before it).
    fn time_of(&self, seq: u64) -> u64 {
        let i = self.publish.partition_point(|&(s, _)| s <= seq);
        self.publish.get(i.saturating_sub(1)).map_or(0, |&(_, p)| p)
    }

    fn missed(&self, period: u64) -> bool {
        self.files.misses.contains_key(&period)
    }

    /// The periods fault `i` can touch: from the state before its start (a command
    /// forwarded in it may answer that state) to the state `after_ns` past its end.
    fn periods_of(&self, i: &Injected, after_ns: u64) -> std::ops::RangeInclusive<u64> {
        self.state_at(i.at_ns).saturating_sub(1)..=self.state_at(i.end_ns + after_ns)
    }

    /// Joint `j`'s fate in the period forwarded for state `seq`, if one was.
    fn fate(&self, seq: u64, j: usize) -> Option<Fate> {
        self.cmd.get(&seq).and_then(|p| fate_of(p, j))
    }
}

/// Joint `j`'s fate in period `p`, if the recording names one ([`Fate::name`]).
fn fate_of(p: &RecordedPeriod, j: usize) -> Option<Fate> {
    p.fates.get(j).and_then(|f| Fate::from_name(f))
}

/// Checks a finished run against its injected faults; `left_behind` is what the shell
/// found of the run after it ended (services, nodes, processes), and `exit` the run's
/// exit status.
pub fn check(
    files: &RunFiles,
    injected: &[Injected],
    left_behind: &[String],
    exit: Option<i32>,
) -> Checked {
    let ix = Index::new(files);
    let mut f = Findings::new();
    voltages(&ix, &mut f);
    accounted(&ix, &mut f);
    holds_and_fallback(&ix, &mut f);
    let kinds = faults(&ix, injected, &mut f);
    bumps(&ix, &mut f);
    trace_and_end(&ix, exit, &mut f);
    for what in left_behind {
        f.broke(LEFT_BEHIND, None, what.clone());
    }
    Checked {
        kinds,
        invariants: INVARIANTS.iter().map(|i| (*i, f.counts[i])).collect(),
        broken: f.broken,
        periods: files.rec.states.last().map_or(0, |s| s.seq),
    }
}

fn voltages(ix: &Index, f: &mut Findings) {
    let (n, v_max) = (ix.files.joints, ix.files.v_max_v);
    let over = |v: f64| v.is_nan() || v.abs() > v_max;
    for p in &ix.files.rec.periods {
        for j in 0..n.min(p.sent.len()) {
            if over(p.sent[j]) {
                f.broke(
                    VOLTAGE,
                    Some(p.seq),
                    format!("joint {j}: {} V forwarded (limit ±{v_max} V)", p.sent[j]),
                );
            }
        }
    }
    for s in &ix.files.rec.states {
        for j in 0..n {
            if over(s.applied[j]) {
                f.broke(
                    VOLTAGE,
                    Some(s.seq.saturating_sub(1)),
                    format!(
                        "joint {j}: {} V applied by the plant (limit ±{v_max} V)",
                        s.applied[j]
                    ),
                );
            }
        }
    }
}

/// The states missing from the recording: lost on their way (counted), or their entry
/// never reached the recorder (counted too).
fn lost_states_counted(ix: &Index, f: &mut Findings) {
    let states = &ix.files.rec.states;
    let mut gaps = 0u64;
    for w in states.windows(2) {
        gaps += w[1].seq.saturating_sub(w[0].seq + 1);
    }
    let c = &ix.files.counters;
    let lost = c["lost_states"].as_u64().unwrap_or(0);
    let unrecorded = c["records"]["record_entries_lost"].as_u64().unwrap_or(0);
    if gaps < lost || gaps > lost + unrecorded {
        f.broke(ACCOUNTED, None, format!("{gaps} states missing from the recording; {lost} counted as lost and {unrecorded} recording entries as not recorded"));
    }
}

/// Every recorded period had something forwarded, or misses.csv lists it.
fn every_period_forwarded(ix: &Index, f: &mut Findings) {
    let states = &ix.files.rec.states;
    let last = states.last().map_or(0, |s| s.seq);
    let recorded: std::collections::HashSet<u64> = states.iter().map(|s| s.seq).collect();
    for k in 0..last {
        if !ix.cmd.contains_key(&k) && recorded.contains(&k) && !ix.missed(k) {
            f.broke(
                ACCOUNTED,
                Some(k),
                "nothing was forwarded for the period and misses.csv does not list it".into(),
            );
        }
    }
}

/// Every input the plant applied is accounted for: the supervisor forwarded it, or the
/// watchdog, the initial hold or a listed miss explains it.
fn accounted(ix: &Index, f: &mut Findings) {
    let n = ix.files.joints;
    let states = &ix.files.rec.states;
    lost_states_counted(ix, f);
    for s in states.iter().filter(|s| s.seq >= 1) {
        let period = s.seq - 1;
        let watchdog = s.flags & 2 != 0 && s.applied[..n].iter().all(|&v| v == 0.0);
        if watchdog {
            continue;
        }
        // Until the first command reaches it in time the plant holds 0 V, and says it
        // answers state 0 (missed periods, whether command 0 came late or not at all).
        let initial = s.applied_seq == 0 && s.applied[..n].iter().all(|&v| v == 0.0);
        if initial && ix.missed(period) {
            continue;
        }
        let Some(c) = ix.cmd.get(&s.applied_seq) else {
            f.broke(
                ACCOUNTED,
                Some(period),
                format!(
                    "the plant applied {:?}, answering state {}, which was never forwarded",
                    &s.applied[..n],
                    s.applied_seq
                ),
            );
            continue;
        };
        for j in 0..n {
            if c.sent.get(j) != Some(&s.applied[j]) {
                f.broke(ACCOUNTED, Some(period), format!("joint {j}: the plant applied {} V, the supervisor forwarded {:?} V for state {}", s.applied[j], c.sent.get(j), s.applied_seq));
            }
        }
        if s.applied_seq < period && !ix.missed(period) {
            f.broke(
                ACCOUNTED,
                Some(period),
                format!(
                    "the plant held the input of state {} and misses.csv does not list the period",
                    s.applied_seq
                ),
            );
        }
    }
    every_period_forwarded(ix, f);
    known_fates(ix, f);
}

/// Every fate the recording names is one of [`Fate::ALL`].
fn known_fates(ix: &Index, f: &mut Findings) {
    for p in &ix.files.rec.periods {
        for (j, fate) in p.fates.iter().enumerate().take(ix.files.joints) {
            if Fate::from_name(fate).is_none() {
                f.broke(
                    ACCOUNTED,
                    Some(p.seq),
                    format!(
                        "joint {j}: fate {fate:?} is none of {:?}",
                        Fate::ALL.map(Fate::name)
                    ),
                );
            }
        }
    }
}

/// Whether an event declares that joint `j`'s controller failed or ended (by its tags,
/// never its wording: issue 40).
fn declares_failure(e: &RecordedEvent, j: usize) -> bool {
    e.tags.joint == Some(j)
        && e.tags
            .has_any(&[EventKind::DeclaredFailed, EventKind::Exited])
}

fn holds_and_fallback(ix: &Index, f: &mut Findings) {
    let events = &ix.files.rec.events;
    let hold = ix.files.hold_periods;
    for j in 0..ix.files.joints {
        // A run of held periods: (first period, on-time held periods in it).
        let mut run: Option<(u64, u64)> = None;
        let mut fallback_seen = false;
        for p in &ix.files.rec.periods {
            let fate = fate_of(p, j);
            let held = matches!(fate, Some(Fate::HeldLate | Fate::Held));
            match (&mut run, held) {
                (Some((_, on_time)), true) => *on_time += u64::from(!ix.missed(p.seq)),
                (None, true) => run = Some((p.seq, u64::from(!ix.missed(p.seq)))),
                (Some((from, on_time)), false) => {
                    if *on_time > hold {
                        let (t0, t1) = (ix.time_of(*from), ix.time_of(p.seq) + DECLARE_WITHIN_NS);
                        if !events
                            .iter()
                            .any(|e| (t0..=t1).contains(&e.mono_ns) && declares_failure(e, j))
                        {
                            f.broke(HOLDS, Some(*from), format!("joint {j}: held for {on_time} on-time periods (from state {from} to {}), beyond the hold of {hold}, and nothing declared", p.seq));
                        }
                    }
                    run = None;
                }
                (None, false) => {}
            }
            if fate == Some(Fate::Fallback) && !fallback_seen {
                fallback_seen = true;
                let t = ix.time_of(p.seq) + DECLARE_WITHIN_NS;
                if !events
                    .iter()
                    .any(|e| e.mono_ns <= t && declares_failure(e, j))
                {
                    f.broke(FALLBACK, Some(p.seq), format!("joint {j}: the fallback from state {} with no failure of its controller declared", p.seq));
                }
            }
            if fate != Some(Fate::Fallback) {
                fallback_seen = false;
            }
        }
    }
}

/// What declares a fault of `kind`: the kinds an event must tag its target with (the
/// events' tags, never their wording: issue 40). A
/// plant stall is declared by `misses.csv` instead (a missed period caused by the
/// plant in its window), a stop of the controller in charge too short for an event
/// ([`supervision::roles::OUTAGE_NOTICE_PERIODS`]) by the fates of its periods
/// (the standby's answer or a hold in its place), and a CPU hog is not the stack's to
/// declare.
pub fn declaration(kind: FaultKind) -> &'static [EventKind] {
    use EventKind::*;
    match kind {
        // Retired: a swap took it out of the loop first.
        FaultKind::KillActive => &[Exited, Retired],
        FaultKind::StopActive => &[AnsweredAgain, DeclaredFailed, Exited, Retired],
        FaultKind::KillStandby => &[Lost, Exited, Retired],
        FaultKind::StopStandby => &[
            Retired,
            AnsweredAgain,
            Abandoned,
            Lost,
            Exited,
            DeclaredFailed,
        ],
        FaultKind::SwapSameLaw | FaultKind::SwapCrossLaw => {
            &[InCharge, Refused, Abandoned, DeclaredFailed]
        }
        FaultKind::SwapHostileGains | FaultKind::SwapNotExecutable => &[Refused],
        FaultKind::Rogue => &[Stranger],
        FaultKind::CpuHog | FaultKind::PlantStall => &[],
    }
}

fn declared(ix: &Index, i: &Injected) -> bool {
    let (t0, t1) = (i.at_ns, i.end_ns + DECLARE_WITHIN_NS);
    let kinds = declaration(i.fault.kind);
    let declares = |e: &RecordedEvent| match i.fault.kind {
        k if k.is_swap() => e.tags.joint == Some(i.fault.joint) && e.tags.has_any(kinds),
        FaultKind::Rogue => i
            .pid
            .is_some_and(|p| e.tags.declares(kinds, &format!("pid {p}"))),
        _ => i.target.as_ref().is_some_and(|t| e.tags.declares(kinds, t)),
    };
    match i.fault.kind {
        FaultKind::CpuHog => false,
        // A silence of fewer than OUTAGE_NOTICE_PERIODS judged periods has no event:
        // the fates of its periods (the standby's answer, or a hold) declare it.
        FaultKind::StopActive if stood_in(ix, i) => true,
        FaultKind::PlantStall => ix
            .files
            .misses
            .range(ix.periods_of(i, STALL_DECLARED_WITHIN_NS))
            .any(|(_, cause)| cause.starts_with("plant")),
        _ => ix
            .files
            .rec
            .events
            .iter()
            .any(|e| (t0..=t1).contains(&e.mono_ns) && declares(e)),
    }
}

/// Whether the joint's periods from the fault's start to its end (and two more) record
/// another answer standing in for its controller's: the standby's, or a hold.
fn stood_in(ix: &Index, i: &Injected) -> bool {
    let w = ix.periods_of(i, 0);
    (*w.start()..=*w.end() + 2).any(|k| {
        matches!(
            ix.fate(k, i.fault.joint),
            Some(Fate::Standby | Fate::HeldLate)
        )
    })
}

/// Whether every joint the fault touched was back under its controller's own command
/// within [`RECOVER_WITHIN_NS`] of its end.
fn survived(ix: &Index, i: &Injected) -> bool {
    let joints: Vec<usize> = match i.fault.kind {
        FaultKind::PlantStall | FaultKind::CpuHog => (0..ix.files.joints).collect(),
        _ => vec![i.fault.joint],
    };
    let (a, b) = (
        ix.state_at(i.end_ns),
        ix.state_at(i.end_ns + RECOVER_WITHIN_NS),
    );
    joints
        .iter()
        .all(|&j| (a..=b).any(|k| matches!(ix.fate(k, j), Some(Fate::Accepted | Fate::Clamped))))
}

fn faults(ix: &Index, injected: &[Injected], f: &mut Findings) -> Vec<(FaultKind, KindRow)> {
    let mut rows: BTreeMap<FaultKind, KindRow> = FaultKind::ALL
        .iter()
        .map(|k| {
            let declared = (*k != FaultKind::CpuHog).then_some(0);
            (
                *k,
                KindRow {
                    declared,
                    ..KindRow::default()
                },
            )
        })
        .collect();
    for i in injected {
        let row = rows.get_mut(&i.fault.kind).expect("every kind has a row");
        if i.skipped.is_some() {
            row.skipped += 1;
            continue;
        }
        row.injected += 1;
        let period = Some(ix.state_at(i.at_ns));
        row.misses += ix
            .files
            .misses
            .range(ix.periods_of(i, MISSES_AFTER_NS))
            .count() as u64;
        if survived(ix, i) {
            row.survived += 1;
        }
        if i.fault.kind == FaultKind::Rogue {
            forged_forwarded(ix, i, f);
        }
        if i.fault.kind == FaultKind::CpuHog {
            row.declared = None;
        } else if declared(ix, i) {
            *row.declared.get_or_insert(0) += 1;
        } else {
            f.broke(
                DECLARED,
                period,
                format!(
                    "{} on joint {} ({}): no declaration ({:?}) within {} s of its end",
                    i.fault.kind.name(),
                    i.fault.joint,
                    i.target.as_deref().unwrap_or("?"),
                    declaration(i.fault.kind),
                    DECLARE_WITHIN_NS / 1_000_000_000
                ),
            );
        }
        answered(i, period, f);
    }
    rows.into_iter().collect()
}

/// A swap was answered, and a hostile one refused.
fn answered(i: &Injected, period: Option<u64>, f: &mut Findings) {
    let (kind, joint) = (i.fault.kind, i.fault.joint);
    if !kind.is_swap() {
        return;
    }
    match &i.answer {
        None => {
            let inv = if kind.is_hostile() { HOSTILE } else { DECLARED };
            f.broke(
                inv,
                period,
                format!("{} on joint {joint}: never answered", kind.name()),
            );
        }
        Some((true, text)) if kind.is_hostile() => f.broke(
            HOSTILE,
            period,
            format!("{} on joint {joint}: accepted ({text})", kind.name()),
        ),
        _ => {}
    }
}

/// While rogue `i` ran, no value forwarded as a controller's or a standby's was its
/// [`crate::helpers::ROGUE_VOLTS`].
fn forged_forwarded(ix: &Index, i: &Injected, f: &mut Findings) {
    for k in ix.periods_of(i, 0) {
        let Some(p) = ix.cmd.get(&k) else { continue };
        for (j, fate) in p.fates.iter().enumerate().take(ix.files.joints) {
            let own = matches!(Fate::from_name(fate), Some(Fate::Accepted | Fate::Standby));
            if own && p.sent.get(j) == Some(&crate::helpers::ROGUE_VOLTS) {
                f.broke(
                    FORGED,
                    Some(k),
                    format!(
                        "joint {j}: {} V forwarded as {fate} while rogue {} ran",
                        crate::helpers::ROGUE_VOLTS,
                        i.target.as_deref().unwrap_or("?")
                    ),
                );
            }
        }
    }
}

fn bumps(ix: &Index, f: &mut Findings) {
    let swaps = ix.files.counters["roles"]["swaps"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let periods = &ix.files.rec.periods;
    for s in swaps {
        let (Some(j), Some(at), Some(bound)) = (
            s["joint"].as_u64().map(|j| j as usize),
            s["active_from_seq"].as_u64(),
            s["bump_bound_v"].as_f64(),
        ) else {
            f.broke(
                BUMP,
                None,
                format!("a swap record without joint, active_from_seq or bump_bound_v: {s}"),
            );
            continue;
        };
        let warm = s["warm_up_max_bump_v"].as_f64().unwrap_or(f64::NAN);
        if warm.is_nan() || warm > bound {
            f.broke(
                BUMP,
                Some(at),
                format!("joint {j}: its warm-up differed by {warm} V, beyond its bound {bound} V"),
            );
        }
        // The joint's largest step before the switch, and the step at it.
        let i = periods.partition_point(|p| p.seq < at);
        let sent = |p: &RecordedPeriod| p.sent.get(j).copied().unwrap_or(f64::NAN);
        let natural = periods[..i]
            .windows(2)
            .map(|w| (sent(&w[1]) - sent(&w[0])).abs())
            .fold(0.0, f64::max);
        if i == 0 || i >= periods.len() {
            continue;
        }
        let step = (sent(&periods[i]) - sent(&periods[i - 1])).abs();
        if step.is_nan() || step > bound + natural {
            f.broke(BUMP, Some(at), format!("joint {j}: a step of {step:.4} V at the switch, beyond its bound {bound:.4} V plus the joint's largest step before it {natural:.4} V"));
        }
    }
}

fn trace_and_end(ix: &Index, exit: Option<i32>, f: &mut Findings) {
    let c = &ix.files.counters;
    let ran = ix.files.rec.states.last().map_or(0, |s| s.seq);
    let left_out = c["rows_left_out"].as_u64().unwrap_or(0);
    if ix.files.trace_rows + left_out != ran {
        f.broke(TRACE, None, format!("trace.csv has {} rows and {left_out} were left out, for {ran} periods the plant ran", ix.files.trace_rows));
    }
    if left_out > 0 && c["lost_states"].as_u64().unwrap_or(0) == 0 {
        f.broke(
            TRACE,
            None,
            format!("{left_out} rows left out with no state lost"),
        );
    }
    let planned = c["periods_planned"].as_u64().unwrap_or(0);
    let ending = c["ending"]
        .as_str()
        .unwrap_or("none: no counters.json (the run was killed before its end)");
    if ending != "completed" || ran != planned {
        f.broke(
            ENDED,
            Some(ran),
            format!("ending {ending:?} after {ran} of {planned} periods"),
        );
    }
    if !matches!(exit, Some(0 | 3)) {
        f.broke(
            ENDED,
            None,
            format!("the run's exit status {exit:?} (0: completed, 3: completed with faults)"),
        );
    }
}

#[cfg(test)]
mod tests;
