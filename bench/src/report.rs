//! The bench's report: what was measured (`bench.json`) and the table printed.

use super::*;

/// One floor measurement.
#[derive(Debug, Clone, Serialize)]
pub struct Floor {
    /// What was measured (e.g. `ipc one-way (blocking)`, `timer (cyclictest)`)
    pub name: String,
    /// Its distribution [µs]
    pub summary: Summary,
    #[serde(skip)]
    pub(super) hop: Hop,
}

impl Floor {
    /// The floor of `hop`, named as it is.
    pub(super) fn of(hop: Hop) -> Floor {
        Floor {
            name: hop.name.clone(),
            summary: hop.summary(),
            hop,
        }
    }
}

/// One realtime stack run.
#[derive(Debug, Clone, Serialize)]
pub struct StackCase {
    /// Control rate [Hz]
    pub rate_hz: u32,
    /// Joints
    pub joints: usize,
    /// Wake mode
    pub wake: WakeMode,
    /// Periods recorded
    pub periods: u64,
    /// Deadline misses / periods
    pub deadline_miss_fraction: f64,
    /// Every hop
    pub hops: Vec<Summary>,
    #[serde(skip)]
    pub(super) latency: Option<runtime::latency::Latency>,
}

impl StackCase {
    pub(super) fn from_outcome(cfg: &RunConfig, o: runtime::stack::run::StackOutcome) -> Self {
        StackCase {
            rate_hz: cfg.rate_hz,
            joints: cfg.joints(),
            wake: cfg.wake,
            periods: o.counters.periods_recorded,
            deadline_miss_fraction: o.counters.deadline_miss_fraction,
            hops: o.latency.summaries(),
            latency: Some(o.latency),
        }
    }
}

/// Lockstep throughput for 2 joints.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    /// Periods run
    pub periods: u64,
    /// The multi-process stack in lockstep [periods/s]
    pub stack_periods_per_s: f64,
    /// The same run in process (`simulate`) [periods/s]
    pub simulate_periods_per_s: f64,
    /// 1 / (3 × the blocking IPC one-way p50): the floor of a three-hop loop [periods/s]
    pub three_hop_floor_periods_per_s: f64,
    /// The plant's step (one 1-kHz period) of each arm, in process
    pub model_steps: Vec<crate::model_step::ModelStep>,
}

/// One swap of the swap section: its timeline and the misses that followed it.
#[derive(Debug, Clone, Serialize)]
pub struct SwapTiming {
    /// From a law to the same law (else across laws)
    pub same_law: bool,
    /// The new controller was a warm spare
    pub from_spare: bool,
    /// Request → its first answer as a shadow [ms]
    pub first_answer_ms: f64,
    /// Request → vetted [ms]
    pub vetted_ms: f64,
    /// Request → in charge [ms]
    pub request_to_active_ms: f64,
    /// Request → the old controller's process gone [ms]
    pub old_gone_ms: Option<f64>,
    /// Deadline misses in the `SWAP_WINDOW_PERIODS` periods from the request
    pub misses_in_window: u64,
}

/// One run of the swap section.
#[derive(Debug, Clone, Serialize)]
pub struct SwapRun {
    /// Its round
    pub round: usize,
    /// The arm's joints
    pub joints: usize,
    /// With scripted swaps (else plain)
    pub with_swaps: bool,
    /// Periods recorded
    pub periods: u64,
    /// Deadline misses
    pub misses: u64,
    /// Their fraction
    pub miss_fraction: f64,
    /// Swaps refused by vetting
    pub refused: usize,
    /// Loop latency
    pub loop_: Summary,
    /// Its swaps
    pub swaps: Vec<SwapTiming>,
}

/// Hot swaps under load: alternated realtime runs with a swap every 500 ms (same-law and
/// cross-law in turn) and without.
#[derive(Debug, Clone, Serialize)]
pub struct SwapBench {
    /// Every run, in the order run
    pub runs: Vec<SwapRun>,
    /// Swaps completed
    pub swaps: usize,
    /// Of them, taken from a warm spare
    pub from_spare: usize,
    /// Median miss fraction of the runs with swaps, and of the plain runs
    pub median_miss_fraction_with: f64,
    /// (see `median_miss_fraction_with`)
    pub median_miss_fraction_without: f64,
    /// Misses in the windows after the requests, and what the plain runs' rate predicts
    /// for as many periods
    pub misses_in_windows: u64,
    /// (see `misses_in_windows`)
    pub misses_predicted_in_windows: f64,
    /// Request → in charge [ms], p50 and p99, same-law swaps
    pub same_law_request_to_active_ms: [f64; 2],
    /// The same, cross-law swaps
    pub cross_law_request_to_active_ms: [f64; 2],
    /// Medians over every swap [ms]: request → first answer, → vetted, → in charge,
    /// → the old controller out of the loop (its process gone, or back to being a spare)
    pub median_timeline_ms: [f64; 4],
}

/// `v` with `decimals`, or `missing` where it is not a number (a run that failed, a
/// ratio to a floor of 0): the tables never print NaN or inf (issue 41).
fn cell(v: f64, decimals: usize, missing: &str) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        missing.to_string()
    }
}

/// The `q` quantile of `v` (nearest rank; NaN if empty).
fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n => v[((n as f64 - 1.0) * q).round() as usize],
    }
}

impl SwapBench {
    /// The section's figures from its runs.
    pub fn of(runs: Vec<SwapRun>) -> SwapBench {
        let all: Vec<&SwapTiming> = runs.iter().flat_map(|r| &r.swaps).collect();
        let fractions = |with: bool| {
            let f: Vec<f64> = runs
                .iter()
                .filter(|r| r.with_swaps == with)
                .map(|r| r.miss_fraction)
                .collect();
            quantile(f, 0.5)
        };
        let (plain_misses, plain_periods) = runs
            .iter()
            .filter(|r| !r.with_swaps)
            .fold((0, 0), |(m, p), r| (m + r.misses, p + r.periods));
        let rate = plain_misses as f64 / plain_periods.max(1) as f64;
        let times = |same: bool| {
            let v: Vec<f64> = all
                .iter()
                .filter(|s| s.same_law == same)
                .map(|s| s.request_to_active_ms)
                .collect();
            [quantile(v.clone(), 0.5), quantile(v, 0.99)]
        };
        let median = |f: fn(&SwapTiming) -> Option<f64>| {
            quantile(all.iter().filter_map(|s| f(s)).collect(), 0.5)
        };
        SwapBench {
            swaps: all.len(),
            from_spare: all.iter().filter(|s| s.from_spare).count(),
            median_miss_fraction_with: fractions(true),
            median_miss_fraction_without: fractions(false),
            misses_in_windows: all.iter().map(|s| s.misses_in_window).sum(),
            misses_predicted_in_windows: rate
                * (all.len() as u64 * crate::matrix::SWAP_WINDOW_PERIODS) as f64,
            same_law_request_to_active_ms: times(true),
            cross_law_request_to_active_ms: times(false),
            median_timeline_ms: [
                median(|s| Some(s.first_answer_ms)),
                median(|s| Some(s.vetted_ms)),
                median(|s| Some(s.request_to_active_ms)),
                median(|s| s.old_gone_ms),
            ],
            runs,
        }
    }
}

/// Everything `bench` measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// `cyclictest` or `built-in`
    pub timer_floor_source: String,
    /// The floors
    pub floors: Vec<Floor>,
    /// Misses against the floors, per rate (2 joints, blocking), in interleaved rounds
    pub comparisons: Vec<compare::Comparison>,
    /// The stack runs
    pub cases: Vec<StackCase>,
    /// Lockstep throughput
    pub throughput: Throughput,
    /// Hot swaps
    pub swap: Option<SwapBench>,
    /// The highest rate each layer holds, from the comparisons
    pub rates_held: RatesHeld,
}

/// The highest rate of the comparisons at which each layer holds, every lower compared
/// rate held too (issue 37): the timer, where its pooled miss floor leaves the rate
/// judgeable (≤ [`compare::FLOOR_NOT_APPLICABLE`]); the topology and the stack, where
/// their pooled misses are within the bound ([`compare::within_bound`]: ≤ 2 × the
/// floor's + 2 periods; the stack's also in enough rounds, its verdict's `meets`).
/// None: not even the lowest rate compared.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RatesHeld {
    /// Rates compared, ascending [Hz]
    pub rates_hz: Vec<u32>,
    /// The timer's [Hz]
    pub timer_hz: Option<u32>,
    /// The topology's (the same processes and wake-ups, no model, no law) [Hz]
    pub topology_hz: Option<u32>,
    /// The stack's [Hz]: pooled within the bound and enough rounds within it too
    /// (the bench's verdict, `Judgement::Meets`)
    pub stack_hz: Option<u32>,
    /// The stack's under the pooled rule alone (pooled stack misses ≤ 2 × the pooled
    /// miss floor + 2 periods, where the rate is one the machine can hold: issue 37's
    /// rule, the one the topology's is judged by) [Hz]
    pub stack_pooled_hz: Option<u32>,
}

/// [`RatesHeld`] of `comparisons`: of those with the fewest joints compared (2 by
/// default), so that rates are compared at one load.
pub fn rates_held(comparisons: &[compare::Comparison]) -> RatesHeld {
    let fewest = comparisons.iter().map(|c| c.joints).min().unwrap_or(0);
    let mut cs: Vec<&compare::Comparison> =
        comparisons.iter().filter(|c| c.joints == fewest).collect();
    cs.sort_by_key(|c| c.rate_hz);
    let highest = |holds: &dyn Fn(&compare::RateVerdict) -> bool| {
        highest_held(cs.iter().map(|c| (c.rate_hz, holds(&c.verdict))))
    };
    RatesHeld {
        rates_hz: cs.iter().map(|c| c.rate_hz).collect(),
        timer_hz: highest(&|v| v.miss_floor <= compare::FLOOR_NOT_APPLICABLE),
        topology_hz: highest(&|v| compare::within_bound(v.topology, v.floor)),
        stack_hz: highest(&|v| v.judgement == compare::Judgement::Meets),
        stack_pooled_hz: highest(&|v| {
            v.pooled_within_bound && v.judgement != compare::Judgement::NotApplicable
        }),
    }
}

/// The highest rate of `(rate, held)` (ascending rates) below which every rate held.
fn highest_held(rates: impl IntoIterator<Item = (u32, bool)>) -> Option<u32> {
    rates
        .into_iter()
        .take_while(|&(_, held)| held)
        .last()
        .map(|(r, _)| r)
}

/// The line that says it.
fn held_line(s: &mut String, h: &RatesHeld) {
    if h.rates_hz.is_empty() {
        return;
    }
    let hz = |r: Option<u32>| r.map_or("none of them".to_string(), |r| format!("{r} Hz"));
    let ratio = |stack: Option<u32>| match (stack, h.timer_hz) {
        (Some(s), Some(t)) => format!(" ({:.2} × the timer)", s as f64 / t as f64),
        _ => String::new(),
    };
    let rates: Vec<String> = h.rates_hz.iter().map(|r| r.to_string()).collect();
    let _ = writeln!(
        s,
        "
Highest rate held of {} Hz (and every rate below it): timer {}, topology {}, stack {}{} under the pooled rule, {}{} with {:.0} % of its rounds within the bound too",
        rates.join(", "),
        hz(h.timer_hz),
        hz(h.topology_hz),
        hz(h.stack_pooled_hz),
        ratio(h.stack_pooled_hz),
        hz(h.stack_hz),
        ratio(h.stack_hz),
        100.0 * compare::ROUNDS_WITHIN,
    );
}

pub(super) fn hop<'a>(c: &'a StackCase, prefix: &str) -> Option<&'a Summary> {
    // The worst joint of per-joint hops, by p50.
    c.hops
        .iter()
        .filter(|h| h.hop == prefix || h.hop.starts_with(&format!("{prefix}[")))
        .max_by(|a, b| a.p50_us.total_cmp(&b.p50_us))
}

/// The printed table.
pub fn table(r: &BenchReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\nFloors of this machine, measured in this run [µs]");
    s.push_str(&runtime::latency::table(
        &r.floors
            .iter()
            .map(|f| f.summary.clone())
            .collect::<Vec<_>>(),
    ));
    stack_rows(&mut s, r);
    for c in &r.comparisons {
        comparison(&mut s, c);
    }
    held_line(&mut s, &r.rates_held);
    throughput_and_swaps(&mut s, r);
    s
}

/// The column names of [`stack_rows`].
fn stack_header(s: &mut String) {
    let _ = writeln!(
        s,
        "{:>6} {:>3} {:>8} {:>8} | {:>9} {:>9} {:>9} {:>9} | {:>8} {:>8} | {:>7} {:>7} {:>7} {:>7}",
        "Hz",
        "j",
        "wake",
        "miss %",
        "s→c p50",
        "c→s p50",
        "s→p p50",
        "loop p50",
        "loop p99",
        "wake p99",
        "s→c ×",
        "c→s ×",
        "s→p ×",
        "wake ×"
    );
}

/// Each stack case against the floors of its wake mode and rate.
fn stack_rows(s: &mut String, r: &BenchReport) {
    let floor = |w: WakeMode, rate_hz: u32| {
        r.floors
            .iter()
            .find(|f| f.name == super::floors::ipc_floor_name(w, rate_hz as u64))
    };
    let timer = r.floors.iter().find(|f| f.name.starts_with("timer"));
    let _ = writeln!(
        s,
        "\nStack (realtime) vs floors: hop p50 / IPC one-way p50 of the same wake mode and rate; wake-up p99 / timer p99 (the blocking rows: miss % pooled over the rounds below, hops of their last round)"
    );
    stack_header(s);
    for c in &r.cases {
        let g = |p: &str| hop(c, p).cloned();
        let (sc, cs, sp, lp, wk) = (
            g("state_to_controller"),
            g("controller_to_supervisor"),
            g("supervisor_to_plant"),
            g("loop"),
            g("plant_wake_late"),
        );
        let f50 = floor(c.wake, c.rate_hz)
            .map(|f| f.summary.p50_us)
            .unwrap_or(f64::NAN);
        let t99 = timer.map(|f| f.summary.p99_us).unwrap_or(f64::NAN);
        let v = |h: &Option<Summary>, f: fn(&Summary) -> f64| h.as_ref().map(f).unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "{:>6} {:>3} {:>8} {:>8.3} | {:>9.1} {:>9.1} {:>9.1} {:>9.1} | {:>8.1} {:>8.1} | {:>7.2} {:>7.2} {:>7.2} {:>7.2}",
            c.rate_hz,
            c.joints,
            wake_name(c.wake),
            100.0 * c.deadline_miss_fraction,
            v(&sc, |h| h.p50_us),
            v(&cs, |h| h.p50_us),
            v(&sp, |h| h.p50_us),
            v(&lp, |h| h.p50_us),
            v(&lp, |h| h.p99_us),
            v(&wk, |h| h.p99_us),
            v(&sc, |h| h.p50_us) / f50,
            v(&cs, |h| h.p50_us) / f50,
            v(&sp, |h| h.p50_us) / f50,
            v(&wk, |h| h.p99_us) / t99,
        );
    }
}

/// A 2-joint blocking case's rounds against its floors, pooled, and its misses by cause.
fn comparison(s: &mut String, c: &compare::Comparison) {
    comparison_header(s, c);
    for (i, rd) in c.rounds.iter().enumerate() {
        comparison_row(s, c, i, rd);
    }
    pooled(s, c);
    causes(s, c);
}

/// The comparison's title and its table's header.
fn comparison_header(s: &mut String, c: &compare::Comparison) {
    let _ = writeln!(
        s,
        "\nMisses vs floors at {} Hz, {} joints, blocking, {} interleaved rounds, order alternated (miss floor = timer wake-ups later than {:.1} µs: the period − the loop p50 of a topology-floor calibration run before the rounds)",
        c.rate_hz,
        c.joints,
        c.rounds.len(),
        c.threshold_us
    );
    let _ = writeln!(
        s,
        "{:>5} | {:>9} {:>9} {:>9} | {:>9} {:>7} | {:>9} {:>7} {:>6} {:>6} {:>8} {:>8} | {:>10}",
        "round",
        "floor %",
        "timer p99",
        "timer max",
        "topo %",
        "topo ×",
        "stack %",
        "stack ×",
        "bad %",
        "burst",
        "loop p50",
        "loop p99",
        "RMS e Δ %"
    );
}

/// Round `i`'s row: the timer floor, the topology and the stack against it.
fn comparison_row(s: &mut String, c: &compare::Comparison, i: usize, rd: &compare::Round) {
    let f = rd.timer.miss_floor_fraction;
    let (tm, tx) = rd
        .topology
        .as_ref()
        .map(|t| (100.0 * t.miss_fraction, c.verdict.topology_over_floor[i]))
        .unwrap_or((f64::NAN, f64::NAN));
    let (sm, sx, bad, b, l50, l99, de) = rd
        .stack
        .as_ref()
        .map(|st| {
            (
                100.0 * st.miss_fraction,
                c.verdict.stack_over_floor[i],
                100.0 * st.bad.fraction(),
                st.longest_burst,
                st.loop_p50_us,
                st.loop_p99_us,
                100.0 * st.rms_vs_lockstep,
            )
        })
        .unwrap_or((
            f64::NAN,
            f64::NAN,
            f64::NAN,
            0,
            f64::NAN,
            f64::NAN,
            f64::NAN,
        ));
    let _ = writeln!(
        s,
        "{:>5} | {:>9.3} {:>9.1} {:>9.1} | {:>9} {:>7} | {:>9} {:>7} {:>6} {:>6} {:>8} {:>8} | {:>10}",
        i + 1,
        100.0 * f,
        rd.timer.p99_us,
        rd.timer.max_us,
        cell(tm, 3, "failed"),
        cell(tx, 2, "—"),
        cell(sm, 3, "failed"),
        cell(sx, 2, "—"),
        cell(bad, 3, "—"),
        b,
        cell(l50, 1, "—"),
        cell(l99, 1, "—"),
        if de.is_finite() {
            format!("{de:+.2}")
        } else {
            "—".to_string()
        }
    );
}

/// A comparison's missed periods by cause, over all its rounds.
fn causes(s: &mut String, c: &compare::Comparison) {
    let list: Vec<String> = compare::pooled_causes(&c.rounds)
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(k, n)| format!("{k} {n}"))
        .collect();
    let _ = writeln!(
        s,
        "  the stack's missed periods by cause (all rounds): {}",
        if list.is_empty() {
            "none".into()
        } else {
            list.join(", ")
        }
    );
}

/// The pooled verdict of a comparison's rounds.
fn pooled(s: &mut String, c: &compare::Comparison) {
    let v = &c.verdict;
    let _ = writeln!(
        s,
        "  pooled over the rounds: miss floor {}/{} ({:.3} %), topology {}/{} ({:.3} %), stack {}/{} ({:.3} %; bad periods {}/{}, {:.3} %) → {} (pooled stack ≤ {} × floor + {} periods, and ≥ {} of {} rounds so; {} rounds were)\n  longest burst in rounds whose timer stayed under 2 periods: {} ({} such rounds); longest burst the plant's own timer does not explain: {}; RMS e vs lockstep: median {:.2} %, worst {:.2} %",
        v.floor.bad,
        v.floor.of,
        100.0 * v.miss_floor,
        v.topology.bad,
        v.topology.of,
        100.0 * v.topology_miss,
        v.stack.bad,
        v.stack.of,
        100.0 * v.stack_miss,
        v.stack_bad.bad,
        v.stack_bad.of,
        100.0 * v.stack_bad.fraction(),
        v.judgement.words(),
        compare::BOUND_FACTOR,
        compare::NOISE_PERIODS,
        v.rounds_needed,
        c.rounds.len(),
        v.rounds_within_bound,
        v.longest_burst_calm,
        v.calm_rounds,
        v.longest_burst_not_timer,
        100.0 * v.median_rms_vs_lockstep,
        100.0 * v.worst_rms_vs_lockstep
    );
    let _ = writeln!(
        s,
        "  At {} Hz with {} joints the stack {}.",
        c.rate_hz, c.joints, v.conclusion
    );
}

/// Lockstep throughput and the hot-swap section.
fn throughput_and_swaps(s: &mut String, r: &BenchReport) {
    let t = &r.throughput;
    let _ = writeln!(
        s,
        "\nLockstep, 2 joints, {} periods: stack {:.0} periods/s, in process {:.0} periods/s, three-hop IPC floor {}",
        t.periods,
        t.stack_periods_per_s,
        t.simulate_periods_per_s,
        if t.three_hop_floor_periods_per_s.is_finite() {
            format!("{:.0} periods/s", t.three_hop_floor_periods_per_s)
        } else {
            "not measured (no blocking IPC floor in this invocation)".to_string()
        }
    );
    s.push_str(&crate::model_step::lines(&t.model_steps));
    if let Some(w) = &r.swap {
        swap_table(s, w);
    }
}

/// The swap section's table and figures.
pub fn swap_table(s: &mut String, w: &SwapBench) {
    {
        let _ = writeln!(
            s,
            "\nHot swaps (1 kHz, {} joints, blocking; a swap every 500 ms, same-law and cross-law in turn, alternated with plain runs)",
            w.runs.first().map_or(2, |r| r.joints)
        );
        let _ = writeln!(
            s,
            "{:<6} {:<6} {:>8} {:>8} {:>9} {:>8} {:>12} {:>12}",
            "round", "run", "periods", "misses", "misses %", "swaps", "in window", "loop p99 µs"
        );
        for run in &w.runs {
            let _ = writeln!(
                s,
                "{:<6} {:<6} {:>8} {:>8} {:>9.3} {:>8} {:>12} {:>12.1}",
                run.round,
                if run.with_swaps { "swaps" } else { "plain" },
                run.periods,
                run.misses,
                100.0 * run.miss_fraction,
                run.swaps.len(),
                run.swaps.iter().map(|t| t.misses_in_window).sum::<u64>(),
                run.loop_.p99_us
            );
        }
        let _ = writeln!(
            s,
            "  median misses: {:.3} % with swaps, {:.3} % plain; in the 50 periods after the {} requests: {} misses, the plain rate predicts {:.1}",
            100.0 * w.median_miss_fraction_with,
            100.0 * w.median_miss_fraction_without,
            w.swaps,
            w.misses_in_windows,
            w.misses_predicted_in_windows
        );
        let _ = writeln!(
            s,
            "  request → in charge p50 / p99 [ms]: same-law {:.1} / {:.1}, cross-law {:.1} / {:.1}; {} of {} from a warm spare",
            w.same_law_request_to_active_ms[0],
            w.same_law_request_to_active_ms[1],
            w.cross_law_request_to_active_ms[0],
            w.cross_law_request_to_active_ms[1],
            w.from_spare,
            w.swaps
        );
        let _ = writeln!(
            s,
            "  median timeline [ms]: first answer {:.1}, vetted {:.1}, in charge {:.1}, old one out of the loop {:.1}",
            w.median_timeline_ms[0], w.median_timeline_ms[1], w.median_timeline_ms[2], w.median_timeline_ms[3]
        );
    }
}

#[cfg(test)]
mod held_tests {
    use super::highest_held;

    #[test]
    fn the_highest_rate_held_is_the_last_of_an_unbroken_run_from_the_lowest() {
        assert_eq!(
            highest_held([(1000, true), (2000, true), (5000, false)]),
            Some(2000)
        );
        // A rate held above one that was not does not count.
        assert_eq!(
            highest_held([(1000, true), (2000, false), (5000, true)]),
            Some(1000)
        );
        assert_eq!(highest_held([(1000, false), (2000, true)]), None);
        assert_eq!(highest_held([(1000, true), (10_000, true)]), Some(10_000));
        assert_eq!(highest_held([]), None);
    }
}
