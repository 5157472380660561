//! The last phases of a run: shutdown (the plant stopped, every child ended, what they
//! left behind killed) and the run's records (trace, metrics (44), counters with the
//! verdict, latencies, misses), each file tried on its own so that one that cannot be
//! written never costs the others.

use super::cgroup::CgroupUsage;
use super::launch::degraded;
use super::Interrupted;
use crate::latency::Latency;
use crate::misses::{self, MissBursts, MissCause, PeriodStamps};
use crate::trace::Row;
use crate::trace::{self, Metrics, Trace};
use crate::verdict::{self, RunVerdict};
use crate::writer::{Reserve, Stream, StreamReport};
use edrm_config::config::{ClockMode, ValidConfig};
use serde::Serialize;
use std::path::Path;
use std::time::Duration;
use supervision::gate::GateCounters;
use supervision::roles::records::RoleCounters;

/// How a run ended.
#[derive(Debug)]
pub(super) enum LoopEnd {
    /// Every period ran
    Completed,
    /// SIGINT or SIGTERM (the signal number)
    Interrupted(i32),
    /// A fault stopped it early
    Failed(anyhow::Error),
}

impl LoopEnd {
    /// The word for `counters.json`'s `ending`.
    fn word(&self) -> String {
        match self {
            LoopEnd::Completed => "completed".into(),
            LoopEnd::Interrupted(sig) => format!(
                "interrupted by {} (signal {sig})",
                edrm_os::signals::name(*sig)
            ),
            LoopEnd::Failed(e) => format!("failed: {e:#}"),
        }
    }
}

/// The laws in charge at the end of a run whose swaps changed them: the run's laws'
/// name (`pbvc1`, `pbvc1+pbvc2`, as `ValidConfig::laws_name`) with each joint's law
/// replaced by the last completed swap's; none when that is the name the run started
/// with (no swap, or swaps that kept each joint's law).
pub fn laws_at_end(
    cfg: &ValidConfig,
    swaps: &[supervision::roles::records::SwapRecord],
) -> Option<String> {
    let mut laws: Vec<&str> = cfg.joints.iter().map(|j| j.law.name()).collect();
    for s in swaps {
        if let Some(l) = laws.get_mut(s.joint) {
            *l = s.to_law.name();
        }
    }
    let end = edrm_config::config::laws_name_of(laws);
    (end != cfg.laws_name()).then_some(end)
}

/// The closing line's rejected commands, with the late ones named as late: a command
/// that answers an earlier state (`gate.rejected_stale`) is a controller that fell
/// behind, not a fault of the command (issue 41: "rejected commands 7" of a healthy run
/// were 7 such).
pub fn rejected_words(total: u64, stale: &[u64]) -> String {
    let late: u64 = stale.iter().sum();
    match late {
        0 => format!("rejected commands {total}"),
        n if n == total => {
            format!("rejected commands {total} (all late: answers to earlier periods)")
        }
        n => format!("rejected commands {total} ({n} late: answers to earlier periods)"),
    }
}

/// The closing line's longest run of bad periods, with the watchdog's limit when the
/// run came within half of it (the plant applies 0 V after `watchdog` periods without
/// a command).
pub fn longest_run_words(longest: u64, watchdog: u32) -> String {
    if longest > 0 && 2 * longest >= u64::from(watchdog) {
        format!("longest run {longest}, of the {watchdog} the watchdog allows")
    } else {
        format!("longest run {longest}")
    }
}

/// The counters of a multi-process run (`counters.json`).
#[derive(Debug, Clone, Serialize)]
pub struct RunCounters {
    /// Clock mode
    pub mode: ClockMode,
    /// Periods the run was configured for
    pub periods_planned: u64,
    /// Periods recorded in the trace
    pub periods_recorded: u64,
    /// Commands that missed the plant's deadline (the plant held the previous input)
    pub deadline_misses: u64,
    /// deadline_misses / periods_recorded
    pub deadline_miss_fraction: f64,
    /// States published while the plant's watchdog applied 0
    pub watchdog_fault_states: u64,
    /// States the supervisor never received (gaps in the sequence)
    pub lost_states: u64,
    /// Periods left out of trace.csv and the RMS figures because a state they need was
    /// lost (their sample or their applied input is unknown)
    pub rows_left_out: u64,
    /// Samples clamped by the voltage (or torque) limit, per joint
    pub clamped_samples: Vec<u64>,
    /// Commands read by the plant after their deadline (included in `deadline_misses`)
    pub late_commands: u64,
    /// Inputs the plant's own last-stage guard clamped to the limit (0 unless something
    /// upstream let an out-of-range value through)
    pub plant_guard_clamped: u64,
    /// Non-finite inputs the plant's own guard refused
    pub plant_guard_refused: u64,
    /// Bursts of consecutive missed periods, by length
    pub miss_bursts: MissBursts,
    /// The longest burst of misses the plant's own timer does not explain (see
    /// `misses::longest_burst_not_timer`)
    pub longest_burst_not_timer: u64,
    /// Bad periods (realtime): misses, holds at the forward deadline, periods of
    /// unknown outcome and watchdog periods, each once, and their bursts (see
    /// `misses::BadPeriods`)
    pub bad_periods: misses::BadPeriods,
    /// Missed periods by the hop that made them late (realtime; see `misses::classify`)
    pub miss_causes: std::collections::BTreeMap<&'static str, u64>,
    /// Commands rejected, all reasons and joints together
    pub rejected_commands: u64,
    /// The gate's counters by reason and joint
    pub gate: GateCounters,
    /// Swaps, standby substitutions, failovers, holds and fallbacks, and every decision
    pub roles: RoleCounters,
    /// Heap allocations of the supervisor's loop code from the second period on (must be 0)
    pub supervisor_loop_allocations: u64,
    /// Heap allocations inside iceoryx2's `loan_uninit` over the same span (one per
    /// plant command sent, see `services::send`)
    pub supervisor_iceoryx2_loan_allocations: u64,
    /// Plant commands forwarded before that span began (one loan each outside it)
    pub supervisor_commands_before_count: u64,
    /// Heap allocations inside iceoryx2's port listing over the same span (two per scan
    /// for strangers, which runs only when the command service's port count changes)
    pub supervisor_iceoryx2_listing_allocations: u64,
    /// Heap allocations while taking note of children that exited or came up over the
    /// same span (events: the exit record, the walk of `/proc` for what a child left
    /// behind, a warm spare's entry once the helper thread started it)
    pub supervisor_event_allocations: u64,
    /// What reached the disk while the run lasted (`trace.csv`, `events.log`)
    pub records: StreamReport,
    /// `--controller-cpu-quota`: each contained controller's CPU accounting at its end
    pub controller_cgroups: Vec<super::cgroup::CgroupUsage>,
    /// Processes the children left behind (reparented to the supervisor) and it killed
    pub orphans_killed: u64,
    /// Processes not of this stack that opened ports on the command service
    pub strangers: Vec<super::strangers::Stranger>,
    /// How the run ended: `completed`, `interrupted`, or the failure
    pub ending: String,
    /// The verdict: completed, completed with faults (which), aborted, interrupted
    pub verdict: crate::verdict::RunVerdict,
}

/// What `run_stack` produced.
pub struct StackOutcome {
    /// The recorded periods
    pub trace: Trace,
    /// Equation (44) and the limiter's counts
    pub metrics: Metrics,
    /// Everything counted
    pub counters: RunCounters,
    /// Every hop's distribution
    pub latency: Latency,
}

/// What the children left when they were ended.
pub(super) struct ChildrenEnd {
    pub(super) cgroups: Vec<CgroupUsage>,
    pub(super) orphans_killed: u64,
}

/// [`LoopReport::row_parts`]: the sample half of the row (from state k) arrived.
pub(super) const ROW_SAMPLED: u8 = 1;
/// [`LoopReport::row_parts`]: the applied-input half (from state k + 1) arrived.
pub(super) const ROW_APPLIED: u8 = 2;

/// What the loop hands to the end of the run: its counts, stamps and rows — values,
/// not the loop (which stops its children itself: `run`'s `Loop::stop`).
pub(super) struct LoopReport {
    /// The record writer, to be finished
    pub(super) stream: Stream,
    /// Rows whose applied input is known
    pub(super) recorded: u64,
    pub(super) rows: Vec<Row>,
    /// Per row: which halves arrived (`ROW_SAMPLED`, `ROW_APPLIED`)
    pub(super) row_parts: Vec<u8>,
    /// Per joint of the run: samples clamped to ±v_max
    pub(super) clamped: Vec<u64>,
    pub(super) bursts: MissBursts,
    pub(super) stamps: Vec<PeriodStamps>,
    pub(super) latency: Latency,
    pub(super) gate: GateCounters,
    pub(super) roles: RoleCounters,
    /// Events the roles could not hand to the writer
    pub(super) events_not_streamed: u64,
    pub(super) deadline_misses: u64,
    pub(super) late_commands: u64,
    /// The plant's own guard: inputs it clamped, refused
    pub(super) plant_guard: (u64, u64),
    pub(super) fault_states: u64,
    pub(super) lost_states: u64,
    pub(super) loan_allocations: u64,
    pub(super) forwarded_before_count: u64,
    pub(super) listing_allocations: u64,
    pub(super) event_allocations: u64,
    pub(super) strangers: Vec<super::strangers::Stranger>,
}

/// The rows with both halves, and how many were left out (a lost state).
fn trace_of(lp: &LoopReport, cfg: &ValidConfig, recorded: u64) -> (Trace, u64) {
    let mut trace = Trace::for_run(cfg);
    let mut left_out = 0u64;
    for k in 0..recorded as usize {
        if lp.row_parts[k] == ROW_SAMPLED | ROW_APPLIED {
            trace.rows.push(lp.rows[k]);
        } else {
            left_out += 1;
        }
    }
    (trace, left_out)
}

/// The verdict from how the run ended and what `counters.json` records.
fn verdict_of(c: &RunCounters, cfg: &ValidConfig, ending: &LoopEnd) -> RunVerdict {
    let rc = &c.roles;
    match ending {
        LoopEnd::Failed(_) => RunVerdict {
            ending: verdict::RunEnding::Aborted,
            faults: vec![ending.word()],
        },
        LoopEnd::Interrupted(_) => RunVerdict {
            ending: verdict::RunEnding::Interrupted,
            faults: vec![ending.word()],
        },
        LoopEnd::Completed => verdict::judge(&verdict::Facts {
            watchdog_fault_states: c.watchdog_fault_states,
            lost_states: c.lost_states,
            plant_guard: (c.plant_guard_clamped, c.plant_guard_refused),
            miss_fraction: c.deadline_miss_fraction,
            max_miss_fraction: Some(cfg.miss_bound()),
            // In the chain's order (what a tie keeps).
            miss_causes: crate::misses::MissCause::ALL
                .iter()
                .map(|&k| (k, c.miss_causes.get(k.name()).copied().unwrap_or(0)))
                .collect(),
            forged_commands: &c.gate.rejected_forged,
            controller_deaths: &rc.controller_deaths,
            liveness_failures: &rc.liveness_failures,
            failovers: &rc.failovers,
            held_periods: &rc.held_periods,
            fallback_periods: &rc.fallback_periods,
            standby_losses: &rc.standby_losses,
            spare_losses: rc.spare_losses,
            stranger_publishers: c
                .strangers
                .iter()
                .filter(|s| s.ports.contains("publisher"))
                .map(|s| s.describe())
                .collect(),
            unfinished_swaps: &rc.unfinished_swaps,
            refused_unrequested_swaps: rc
                .refused_swaps
                .iter()
                .filter(|r| r.reason != supervision::roles::REQUESTED)
                .count(),
        }),
    }
}

/// Everything counted, with an empty verdict (filled when the files are written).
#[allow(clippy::too_many_arguments)]
fn counters_of(
    lp: &LoopReport,
    cfg: &ValidConfig,
    recorded: u64,
    rows_left_out: u64,
    missed: &[(u64, PeriodStamps, MissCause)],
    records: StreamReport,
    children: ChildrenEnd,
    ending: &LoopEnd,
    loop_allocations: u64,
) -> RunCounters {
    let gate = lp.gate.clone();
    let mut records = records;
    records.events_lost += lp.events_not_streamed;
    RunCounters {
        mode: cfg.mode,
        periods_planned: cfg.periods(),
        periods_recorded: recorded,
        deadline_misses: lp.deadline_misses,
        deadline_miss_fraction: lp.deadline_misses as f64 / recorded.max(1) as f64,
        late_commands: lp.late_commands,
        plant_guard_clamped: lp.plant_guard.0,
        plant_guard_refused: lp.plant_guard.1,
        miss_bursts: lp.bursts.clone(),
        longest_burst_not_timer: misses::longest_burst_not_timer(missed),
        miss_causes: count_causes(missed),
        bad_periods: misses::bad_periods(&lp.stamps, recorded),
        watchdog_fault_states: lp.fault_states,
        lost_states: lp.lost_states,
        rows_left_out,
        clamped_samples: lp.clamped.clone(),
        rejected_commands: gate.rejected_total(),
        gate,
        roles: lp.roles.clone(),
        supervisor_loop_allocations: loop_allocations,
        supervisor_iceoryx2_loan_allocations: lp.loan_allocations,
        supervisor_commands_before_count: lp.forwarded_before_count,
        supervisor_iceoryx2_listing_allocations: lp.listing_allocations,
        supervisor_event_allocations: lp.event_allocations,
        records,
        controller_cgroups: children.cgroups,
        orphans_killed: children.orphans_killed,
        strangers: lp.strangers.clone(),
        ending: ending.word(),
        verdict: RunVerdict {
            ending: verdict::RunEnding::Completed,
            faults: Vec::new(),
        },
    }
}

/// The records of a run, before they are written.
struct Files<'a> {
    cfg: &'a ValidConfig,
    out: &'a Path,
    trace: &'a Trace,
    metrics: &'a Metrics,
    latency: &'a Latency,
    missed: &'a [(u64, PeriodStamps, MissCause)],
    periods: Option<&'a str>,
    stream: &'a StreamReport,
}

/// Writes one of the run's files; a failure is reported and added to `faults` (and the
/// file removed rather than left truncated).
fn try_write(out: &Path, name: &str, bytes: &[u8], faults: &mut Vec<String>) {
    if let Err(e) = std::fs::write(out.join(name), bytes) {
        let _ = std::fs::remove_file(out.join(name));
        degraded(faults, format!("{name} not written: {e}"));
    }
}

/// `counters.json` with `base` and the record faults in its verdict.
fn write_counters(
    out: &Path,
    counters: &mut RunCounters,
    base: &RunVerdict,
    faults: &[String],
) -> std::io::Result<()> {
    let mut v = base.clone();
    if !faults.is_empty() {
        if v.ending == verdict::RunEnding::Completed {
            v.ending = verdict::RunEnding::CompletedWithFaults;
        }
        v.faults.push(format!(
            "the run's records are incomplete: {}",
            faults.join("; ")
        ));
    }
    counters.verdict = v;
    let path = out.join("counters.json");
    std::fs::write(&path, trace::to_json(counters)).inspect_err(|_| {
        let _ = std::fs::remove_file(&path);
    })
}

/// The files of the end, `counters.json` first (the space reserved at the start takes
/// it), then the rest; if one of those fails, `counters.json` is written again with that
/// fault in its verdict. The streamed trace is the trace, unless rows could not be
/// streamed (rewritten from memory) or the disk refused them (what fitted stays).
fn write_files(
    r: &Files<'_>,
    counters: &mut RunCounters,
    base: &RunVerdict,
    faults: &mut Vec<String>,
) {
    let out = r.out;
    let mut written = write_counters(out, counters, base, faults);
    let before = faults.len();
    try_write(
        out,
        "metrics.json",
        trace::to_json(r.metrics).as_bytes(),
        faults,
    );
    let summaries = r.latency.summaries();
    try_write(
        out,
        "latency.json",
        trace::to_json(&summaries).as_bytes(),
        faults,
    );
    let seconds = counters.periods_recorded as f64 * r.cfg.period_s();
    if let Err(e) = r.latency.write_log(&out.join("latency.hlog"), seconds) {
        let _ = std::fs::remove_file(out.join("latency.hlog"));
        degraded(faults, format!("latency.hlog not written: {e:#}"));
    }
    if r.cfg.mode == ClockMode::Realtime {
        try_write(
            out,
            "misses.csv",
            misses::misses_csv(r.missed).as_bytes(),
            faults,
        );
    }
    if let Some(p) = r.periods {
        try_write(out, "periods.csv", p.as_bytes(), faults);
    }
    let s = r.stream;
    if s.finished && !s.trace_failed && s.rows_written != r.trace.rows.len() as u64 {
        try_write(out, "trace.csv", r.trace.to_csv().as_bytes(), faults);
    }
    if faults.len() > before || written.is_err() {
        written = write_counters(out, counters, base, faults);
    }
    match written {
        // The final counters supersede the snapshots of the run.
        Ok(()) => {
            let _ = std::fs::remove_file(out.join("progress.json"));
        }
        Err(e) => {
            degraded(
                faults,
                format!("counters.json not written: {e} (progress.json keeps the last snapshot)"),
            );
            // The verdict returned (closing line, exit status) names every fault.
            let _ = write_counters(out, counters, base, faults);
        }
    }
}

/// What a finished loop leaves for its records.
pub(super) struct Collected {
    trace: Trace,
    metrics: Metrics,
    counters: RunCounters,
    latency: Latency,
    missed: Vec<(u64, PeriodStamps, MissCause)>,
    /// Realtime: `periods.csv`
    periods: Option<String>,
    stream: StreamReport,
    base: RunVerdict,
    ending: LoopEnd,
}

/// Takes the run's records from the loop (waiting for the stream to reach the disk):
/// trace, metrics (44), counters, the verdict before the records' own faults.
pub(super) fn collect(
    cfg: &ValidConfig,
    mut lp: LoopReport,
    ending: LoopEnd,
    children: ChildrenEnd,
    loop_allocations: u64,
) -> Collected {
    // Everything the loop handed over reaches the disk (or is counted as lost).
    let stream = lp.stream.finish(Duration::from_secs(5));
    let recorded = lp.recorded.min(cfg.periods());
    let (trace, rows_left_out) = trace_of(&lp, cfg, recorded);
    let metrics = trace.metrics(cfg, &lp.clamped);
    lp.bursts.close();
    let missed = classify_misses(&lp, cfg, recorded);
    let counters = counters_of(
        &lp,
        cfg,
        recorded,
        rows_left_out,
        &missed,
        stream.clone(),
        children,
        &ending,
        loop_allocations,
    );
    let base = verdict_of(&counters, cfg, &ending);
    let periods = (cfg.mode == ClockMode::Realtime).then(|| {
        let n = (recorded as usize).min(lp.stamps.len());
        misses::periods_csv(&lp.stamps[..n], cfg.rate_hz as f64)
    });
    Collected {
        trace,
        metrics,
        counters,
        latency: lp.latency,
        missed,
        periods,
        stream,
        base,
        ending,
    }
}

/// Writes the run's records (after the space reserved for them is released) and
/// returns the outcome: the records, or how the run failed.
pub(super) fn write(
    cfg: &ValidConfig,
    out: &Path,
    c: Collected,
    mut reserve: Reserve,
    mut faults: Vec<String>,
) -> anyhow::Result<StackOutcome> {
    reserve.release();
    let Collected {
        trace,
        metrics,
        mut counters,
        latency,
        missed,
        periods,
        stream,
        base,
        ending,
    } = c;
    faults.extend(stream.errors.iter().cloned());
    if stream.rows_not_streamed > 0 {
        faults.push(format!(
            "{} rows did not reach the stream in time (gaps in the trace until the end)",
            stream.rows_not_streamed
        ));
    }
    let r = Files {
        cfg,
        out,
        trace: &trace,
        metrics: &metrics,
        latency: &latency,
        missed: &missed,
        periods: periods.as_deref(),
        stream: &stream,
    };
    write_files(&r, &mut counters, &base, &mut faults);
    match ending {
        LoopEnd::Failed(e) => Err(e),
        LoopEnd::Interrupted(_) => Err(anyhow::Error::new(Interrupted(format!(
            "{}; partial results written to {}",
            counters.ending,
            out.display()
        )))),
        LoopEnd::Completed => Ok(StackOutcome {
            trace,
            metrics,
            counters,
            latency,
        }),
    }
}

/// Every missed period of the run with its cause: period k missed when state k + 1
/// carries `STATE_MISSED` (the plant held its input). Hops are judged against this
/// run's medians.
fn classify_misses(
    lp: &LoopReport,
    cfg: &ValidConfig,
    recorded: u64,
) -> Vec<(u64, PeriodStamps, MissCause)> {
    if lp.stamps.is_empty() {
        return Vec::new();
    }
    let l = &lp.latency;
    let worst = |hops: &[crate::latency::Hop]| {
        hops.iter()
            .map(|h| h.hist.value_at_quantile(0.5))
            .max()
            .unwrap_or(0)
    };
    let typical = [
        worst(&l.state_to_controller),
        worst(&l.compute),
        worst(&l.controller_to_supervisor),
        supervisor_median_ns(&lp.stamps[..recorded as usize]),
        l.supervisor_to_plant.hist.value_at_quantile(0.5),
    ];
    (0..recorded as usize)
        .filter(|&k| lp.stamps[k].missed)
        .map(|k| {
            let p = lp.stamps[k];
            let before = k.checked_sub(1).map(|b| &lp.stamps[b]);
            let cause = misses::classify(&p, before, cfg.period_ns(), typical);
            (k as u64, p, cause)
        })
        .collect()
}

/// The supervisor's median time from the last command it accepted to its forward, over
/// the periods it saw whole [ns] (no hop histogram holds it; read once, at the end).
fn supervisor_median_ns(stamps: &[PeriodStamps]) -> u64 {
    let mut d: Vec<u64> = stamps
        .iter()
        .filter(|p| p.sup_recv_ns != 0 && p.forward_ns >= p.sup_recv_ns)
        .map(|p| p.forward_ns - p.sup_recv_ns)
        .collect();
    if d.is_empty() {
        return 0;
    }
    let mid = d.len() / 2;
    *d.select_nth_unstable(mid).1
}

/// Missed periods by cause, every cause listed.
fn count_causes(
    missed: &[(u64, PeriodStamps, MissCause)],
) -> std::collections::BTreeMap<&'static str, u64> {
    let mut out: std::collections::BTreeMap<&'static str, u64> =
        MissCause::ALL.iter().map(|c| (c.name(), 0)).collect();
    for (_, _, c) in missed {
        *out.entry(c.name()).or_default() += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use edrm_config::config::{LawId, LawKind, RunConfig, Scenario};
    use supervision::roles::records::SwapRecord;

    fn swap(joint: usize, to: &str) -> SwapRecord {
        SwapRecord {
            joint,
            reason: "requested".into(),
            from_law: None,
            to_law: LawId::parse(to).unwrap(),
            from_instance: None,
            to_instance: 9,
            requested_seq: 0,
            active_from_seq: 0,
            request_to_active_ms: 0.0,
            warm_up_max_bump_v: 0.0,
            bump_bound_v: 0.0,
            from_spare: true,
            raised_from_idle: false,
            first_answer_ms: 0.0,
            vetted_ms: 0.0,
            old_gone_ms: None,
        }
    }

    #[test]
    fn late_commands_and_a_burst_near_the_watchdog_are_said() {
        assert_eq!(rejected_words(0, &[0, 0]), "rejected commands 0");
        assert_eq!(rejected_words(4, &[0, 0]), "rejected commands 4");
        assert_eq!(
            rejected_words(7, &[3, 4]),
            "rejected commands 7 (all late: answers to earlier periods)"
        );
        assert_eq!(
            rejected_words(9, &[2, 0]),
            "rejected commands 9 (2 late: answers to earlier periods)"
        );
        assert_eq!(longest_run_words(0, 20), "longest run 0");
        assert_eq!(longest_run_words(9, 20), "longest run 9");
        assert_eq!(
            longest_run_words(10, 20),
            "longest run 10, of the 20 the watchdog allows"
        );
        assert_eq!(
            longest_run_words(17, 20),
            "longest run 17, of the 20 the watchdog allows"
        );
    }

    #[test]
    fn the_laws_at_the_end_are_named_only_when_swaps_changed_them() {
        let cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1)
            .into_valid()
            .unwrap();
        assert_eq!(laws_at_end(&cfg, &[]), None);
        // Same-law swaps, or a swap away and back: the run's own name.
        assert_eq!(laws_at_end(&cfg, &[swap(0, "pbvc1")]), None);
        assert_eq!(
            laws_at_end(&cfg, &[swap(0, "pbvc2"), swap(0, "pbvc1")]),
            None
        );
        // The last swap of each joint counts, in the order of the joints.
        assert_eq!(
            laws_at_end(&cfg, &[swap(1, "pbvc2"), swap(0, "pid-bemf")]).as_deref(),
            Some("pid-bemf+pbvc2")
        );
        assert_eq!(
            laws_at_end(&cfg, &[swap(0, "pbvc2"), swap(1, "pbvc2")]).as_deref(),
            Some("pbvc2")
        );
        // A record of a joint the arm lacks changes nothing.
        assert_eq!(laws_at_end(&cfg, &[swap(7, "pbvc2")]), None);
    }
}
