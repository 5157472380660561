//! The stack's deadline misses against the two floors of the same invocation, in
//! interleaved rounds: the timer floor (what the machine forces on a perfect loop) and
//! the topology floor (what the process topology costs), then the stack.

use super::topology::{self, TopologyResult};
use edrm_config::config::{ClockMode, ValidConfig};
use runtime::latency::Hop;
use runtime::stack::run::{run_stack, StackOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// `bad` periods out of `of`: a series' count in one round, or pooled over rounds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Count {
    /// Periods that missed (or wake-ups that were late)
    pub bad: u64,
    /// Periods (or wake-ups) in all
    pub of: u64,
}

impl Count {
    /// `bad / of` (0 when there is nothing).
    pub fn fraction(self) -> f64 {
        if self.of == 0 {
            0.0
        } else {
            self.bad as f64 / self.of as f64
        }
    }

    /// The sum of counts.
    pub fn pooled(counts: impl IntoIterator<Item = Count>) -> Count {
        counts.into_iter().fold(Count::default(), |a, c| Count {
            bad: a.bad + c.bad,
            of: a.of + c.of,
        })
    }
}

/// The stack meets its bound against a floor when its misses are at most
/// [`BOUND_FACTOR`] × the floor's fraction of its periods, plus [`NOISE_PERIODS`]
/// periods of counting noise (what one 2-ms host hiccup costs at 1 kHz): a slack that
/// is a fraction of the floor, not a fixed number of percentage points.
pub const BOUND_FACTOR: f64 = 2.0;
/// See [`BOUND_FACTOR`].
pub const NOISE_PERIODS: u64 = 2;
/// At least this share of the rounds must meet the bound too, so a bad round is never
/// averaged away (4 of 5).
pub const ROUNDS_WITHIN: f64 = 0.8;
/// Above this miss floor the machine cannot hold the rate: no verdict.
pub const FLOOR_NOT_APPLICABLE: f64 = 0.10;

/// The misses the bound allows in `periods` against `floor` (see [`BOUND_FACTOR`]).
pub fn allowed_misses(periods: u64, floor: Count) -> f64 {
    BOUND_FACTOR * floor.fraction() * periods as f64 + NOISE_PERIODS as f64
}

/// Whether `stack` meets the bound against `floor` (see [`BOUND_FACTOR`]).
pub fn within_bound(stack: Count, floor: Count) -> bool {
    stack.bad as f64 <= allowed_misses(stack.of, floor)
}

/// The word of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Judgement {
    /// Pooled within the bound, and enough rounds too
    Meets,
    /// Pooled beyond it, or too many rounds beyond it
    Misses,
    /// The pooled miss floor exceeds [`FLOOR_NOT_APPLICABLE`]
    NotApplicable,
}

impl Judgement {
    /// What the table prints.
    pub fn words(self) -> &'static str {
        match self {
            Judgement::Meets => "meets the bound",
            Judgement::Misses => "MISSES the bound",
            Judgement::NotApplicable => "n/a — the machine cannot hold this rate",
        }
    }
}

/// The timer floor of one round.
#[derive(Debug, Clone, Serialize)]
pub struct TimerRound {
    /// `cyclictest` or `built-in`
    pub source: String,
    /// Wake-ups later than the threshold (the miss floor: a loop that needs the
    /// period minus the threshold would miss these), and wake-ups in all
    pub late: Count,
    /// `late` as a fraction
    pub miss_floor_fraction: f64,
    /// The threshold used [µs]
    pub threshold_us: f64,
    /// Wake-up lateness p99 [µs]
    pub p99_us: f64,
    /// Largest wake-up lateness [µs]
    pub max_us: f64,
}

/// The stack's run of one round.
#[derive(Debug, Clone, Serialize)]
pub struct StackRound {
    /// Deadline misses, and periods
    pub misses: Count,
    /// Bad periods (a miss, a hold at the forward deadline, a lost state or a watchdog
    /// period), and periods
    pub bad: Count,
    /// Deadline misses / periods
    pub miss_fraction: f64,
    /// Of those, commands read after their deadline
    pub late_commands: u64,
    /// Longest burst of consecutive misses [periods]
    pub longest_burst: u64,
    /// Bursts of consecutive misses
    pub bursts: u64,
    /// Longest burst the plant's own timer does not explain [periods]
    pub longest_burst_not_timer: u64,
    /// State published → command read by the plant [µs]
    pub loop_p50_us: f64,
    /// The same, p99 [µs]
    pub loop_p99_us: f64,
    /// Plant wake-up lateness p99 [µs]
    pub wake_p99_us: f64,
    /// Missed periods by cause
    pub miss_causes: BTreeMap<&'static str, u64>,
    /// RMS e per joint over the whole run [rad]
    pub rms_error_rad: Vec<f64>,
    /// (RMS e − lockstep RMS e) / lockstep RMS e of the joint where it is largest in
    /// magnitude (signed)
    pub rms_vs_lockstep: f64,
}

/// The relative difference of `rms` from `lockstep`, joint by joint, with the largest
/// magnitude (signed).
fn worst_relative(rms: &[f64], lockstep: &[f64]) -> f64 {
    rms.iter()
        .zip(lockstep)
        .map(|(a, b)| (a - b) / b)
        .fold(0.0, |m: f64, v| if v.abs() > m.abs() { v } else { m })
}

/// One interleaved round.
#[derive(Debug, Clone, Serialize)]
pub struct Round {
    /// Timer floor
    pub timer: TimerRound,
    /// Topology floor
    pub topology: Option<TopologyResult>,
    /// The stack (none if the run failed)
    pub stack: Option<StackRound>,
}

/// Counts pooled over the rounds (each series' misses over all its periods), the
/// per-round figures, and the verdict on both.
#[derive(Debug, Clone, Serialize)]
pub struct RateVerdict {
    /// The stack's misses, pooled (a failed run counts every period missed)
    pub stack: Count,
    /// The stack's bad periods, pooled
    pub stack_bad: Count,
    /// The miss floor, pooled
    pub floor: Count,
    /// The topology floor's misses, pooled
    pub topology: Count,
    /// Pooled stack miss fraction
    pub stack_miss: f64,
    /// Pooled miss floor
    pub miss_floor: f64,
    /// Pooled topology-floor miss fraction
    pub topology_miss: f64,
    /// Per round: stack miss / miss floor (∞ when the floor is 0 and the stack missed)
    pub stack_over_floor: Vec<f64>,
    /// Per round: topology miss / miss floor
    pub topology_over_floor: Vec<f64>,
    /// Rounds whose own counts meet the bound ([`within_bound`])
    pub rounds_within_bound: usize,
    /// The rounds that must meet it ([`ROUNDS_WITHIN`] of them, rounded up)
    pub rounds_needed: usize,
    /// The pooled counts meet the bound
    pub pooled_within_bound: bool,
    /// The verdict: pooled within the bound and enough rounds within it, unless the
    /// machine cannot hold the rate
    pub judgement: Judgement,
    /// `judgement == Meets`
    pub meets_bound: bool,
    /// Median over rounds of the relative RMS e difference against lockstep (max over
    /// joints)
    pub median_rms_vs_lockstep: f64,
    /// Worst (over rounds) relative RMS e difference against lockstep, max over joints
    pub worst_rms_vs_lockstep: f64,
    /// Rounds whose timer floor had no wake-up later than 2 periods
    pub calm_rounds: usize,
    /// Longest burst over those calm rounds [periods]
    pub longest_burst_calm: u64,
    /// Longest burst over all rounds that the plant's own timer does not explain
    pub longest_burst_not_timer: u64,
    /// The verdict in a sentence: "holds: …", "does not hold: …, because …" or
    /// "cannot be judged here: …" ([`conclusion`])
    pub conclusion: String,
}

/// The comparison at one rate.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Control rate [Hz]
    pub rate_hz: u32,
    /// Joints
    pub joints: usize,
    /// RMS e per joint of the same configuration in lockstep [rad]
    pub lockstep_rms_error_rad: Vec<f64>,
    /// The miss floor's threshold, fixed before the rounds: the period minus the
    /// calibration topology floor's loop p50 [µs]
    pub threshold_us: f64,
    /// The rounds, in order
    pub rounds: Vec<Round>,
    /// Summary
    pub verdict: RateVerdict,
    #[serde(skip)]
    pub(crate) last_stack: Option<super::StackCase>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `hop`'s values above `threshold_ns`, out of all of them.
pub fn count_above(hop: &Hop, threshold_ns: u64) -> Count {
    let h = &hop.hist;
    let below = h.count_between(0, threshold_ns);
    Count {
        bad: h.len() - below.min(h.len()),
        of: h.len(),
    }
}

/// The fraction of `hop`'s values above `threshold_ns`.
pub fn fraction_above(hop: &Hop, threshold_ns: u64) -> f64 {
    count_above(hop, threshold_ns).fraction()
}

/// Runs `rounds` interleaved rounds of `cfg` (realtime) and one lockstep run of it.
///
/// The miss floor's threshold is fixed before any round: the period minus the loop p50
/// of a calibration run of the topology floor (the same processes, hops and waits as
/// the stack, with nothing computed), so a slower stack cannot lower its own bar. The
/// order within a round alternates (timer, topology, stack; then stack, topology,
/// timer; …), so a drift of the host does not always hit the same series.
pub fn run(
    cfg: &ValidConfig,
    rounds: usize,
    rt_priority: Option<u8>,
    out: &Path,
) -> anyhow::Result<Comparison> {
    let period = cfg.period_ns();
    let mut ls = cfg.clone().into_inner();
    ls.mode = ClockMode::Lockstep;
    ls.run_id = format!("{}-ls", cfg.run_id);
    let ls = flags::validate(ls)?;
    let lockstep =
        super::isolated(|| run_stack(&ls, &out.join("lockstep"), &StackOptions::default()))?;
    super::interrupted()?;
    let series = Series {
        cfg,
        out,
        rt_priority,
        core: edrm_os::rt::core_of(cfg, edrm_os::rt::Role::Plant),
        lockstep_rms: lockstep.metrics.rms_error_rad.clone(),
    };
    let calibration = series.topology("cal")?;
    let budget_ns = calibration
        .as_ref()
        .map_or(period / 10, |t| (t.loop_p50_us * 1000.0) as u64);
    let threshold = period.saturating_sub(budget_ns);
    let mut out_rounds = Vec::new();
    let mut last_stack = None;
    for r in 0..rounds {
        let (round, case) = series.round(r, rounds, threshold)?;
        last_stack = case.or(last_stack);
        out_rounds.push(round);
    }
    let verdict = verdict(&out_rounds, period);
    Ok(Comparison {
        rate_hz: cfg.rate_hz,
        joints: cfg.joints(),
        lockstep_rms_error_rad: series.lockstep_rms,
        threshold_us: threshold as f64 / 1000.0,
        rounds: out_rounds,
        verdict,
        last_stack,
    })
}

/// The three series of a comparison, each run of them on its own.
struct Series<'a> {
    cfg: &'a ValidConfig,
    out: &'a Path,
    rt_priority: Option<u8>,
    /// The chain's core (the timer floor runs there)
    core: Option<usize>,
    /// The lockstep run's RMS error per joint [rad]
    lockstep_rms: Vec<f64>,
}

impl Series<'_> {
    /// Round `r` of `rounds`: the timer floor, the topology floor and the stack, in
    /// that order in even rounds and reversed in odd ones; the round and the stack case.
    fn round(
        &self,
        r: usize,
        rounds: usize,
        threshold: u64,
    ) -> anyhow::Result<(Round, Option<super::StackCase>)> {
        edrm_os::say!(
            "bench: {} Hz round {}/{rounds}: timer floor, topology floor, stack ({} s each, {})",
            self.cfg.rate_hz,
            r + 1,
            self.cfg.duration_s,
            if r.is_multiple_of(2) {
                "in that order"
            } else {
                "in reverse order"
            }
        );
        let (timer_hop, topo, stack) = if r.is_multiple_of(2) {
            let t = self.timer()?;
            let topo = self.topology(&format!("t{r}"))?;
            (t, topo, self.stack(r)?)
        } else {
            let st = self.stack(r)?;
            let topo = self.topology(&format!("t{r}"))?;
            (self.timer()?, topo, st)
        };
        let (stack, case) = match stack {
            Some((round, case)) => (Some(round), Some(case)),
            None => (None, None),
        };
        let late = count_above(&timer_hop, threshold);
        let s = timer_hop.summary();
        let round = Round {
            timer: TimerRound {
                source: "built-in, no skipped periods".to_string(),
                late,
                miss_floor_fraction: late.fraction(),
                threshold_us: threshold as f64 / 1000.0,
                p99_us: s.p99_us,
                max_us: s.max_us,
            },
            topology: topo,
            stack,
        };
        Ok((round, case))
    }

    /// The timer floor: the plant's sleeps alone, on the chain's core.
    fn timer(&self) -> anyhow::Result<Hop> {
        super::interrupted()?;
        Ok(super::builtin_timer(
            self.cfg.period_ns(),
            self.cfg.duration_s,
            self.rt_priority,
            self.core,
        ))
    }

    /// A topology floor run (`None`, said, if it failed).
    fn topology(&self, tag: &str) -> anyhow::Result<Option<TopologyResult>> {
        let cfg = self.cfg;
        let mut tcfg = cfg.clone().into_inner();
        tcfg.run_id = format!("{}-{tag}", cfg.run_id);
        let tcfg = flags::validate(tcfg)?;
        let dir = self.out.join(format!("topology-{tag}"));
        let t = super::isolated(|| topology::run(&tcfg, &dir));
        if let Err(e) = &t {
            edrm_os::alarm!("bench: topology floor failed ({e:#})");
        }
        Ok(t.ok())
    }

    /// A stack run of round `r` (`None`, said, if it failed).
    fn stack(&self, r: usize) -> anyhow::Result<Option<(StackRound, super::StackCase)>> {
        super::interrupted()?;
        let cfg = self.cfg;
        let mut scfg = cfg.clone().into_inner();
        scfg.run_id = format!("{}-r{r}", cfg.run_id);
        let scfg = flags::validate(scfg)?;
        let dir = self.out.join(format!("stack-{r}"));
        match super::isolated(|| run_stack(&scfg, &dir, &StackOptions::default())) {
            Ok(o) => Ok(Some((
                stack_round(&o, &self.lockstep_rms),
                super::StackCase::from_outcome(cfg, o),
            ))),
            Err(e) => {
                super::interrupted()?;
                edrm_os::alarm!("bench: stack run failed ({e:#})");
                Ok(None)
            }
        }
    }
}

/// One round's figures of a stack run.
fn stack_round(o: &runtime::stack::run::StackOutcome, lockstep_rms: &[f64]) -> StackRound {
    let l = &o.latency;
    let c = &o.counters;
    StackRound {
        misses: Count {
            bad: c.deadline_misses,
            of: c.periods_recorded,
        },
        bad: Count {
            bad: c.bad_periods.total,
            of: c.periods_recorded,
        },
        miss_fraction: c.deadline_miss_fraction,
        late_commands: c.late_commands,
        longest_burst: c.miss_bursts.longest,
        bursts: c.miss_bursts.bursts,
        longest_burst_not_timer: c.longest_burst_not_timer,
        loop_p50_us: l.loop_.hist.value_at_quantile(0.5) as f64 / 1000.0,
        loop_p99_us: l.loop_.hist.value_at_quantile(0.99) as f64 / 1000.0,
        wake_p99_us: l.wake_late.hist.value_at_quantile(0.99) as f64 / 1000.0,
        miss_causes: c.miss_causes.clone(),
        rms_vs_lockstep: worst_relative(&o.metrics.rms_error_rad, lockstep_rms),
        rms_error_rad: o.metrics.rms_error_rad.clone(),
    }
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 {
        a / b
    } else if a > 0.0 {
        f64::INFINITY
    } else {
        1.0
    }
}

/// The longest bursts of missed periods of a verdict's rounds.
struct Bursts {
    /// Rounds whose timer never woke later than two periods
    calm_rounds: usize,
    /// The longest burst not explained by the timer, over every round
    not_timer: u64,
    /// The longest burst of the calm rounds
    calm: u64,
}

impl Bursts {
    fn of(rounds: &[Round], period_ns: u64) -> Bursts {
        let calm = |r: &&Round| r.timer.max_us * 1000.0 <= 2.0 * period_ns as f64;
        let stacks = || rounds.iter().filter_map(|r| r.stack.as_ref());
        Bursts {
            calm_rounds: rounds.iter().filter(calm).count(),
            not_timer: stacks()
                .map(|s| s.longest_burst_not_timer)
                .max()
                .unwrap_or(0),
            calm: rounds
                .iter()
                .filter(calm)
                .filter_map(|r| r.stack.as_ref())
                .map(|s| s.longest_burst)
                .max()
                .unwrap_or(0),
        }
    }
}

/// A round's counts; a round whose stack (or topology) run failed counts as every
/// period missed.
impl Round {
    fn all_missed(&self) -> Count {
        Count {
            bad: self.timer.late.of,
            of: self.timer.late.of,
        }
    }

    fn floor_count(&self) -> Count {
        self.timer.late
    }

    fn stack_count(&self) -> Count {
        self.stack.as_ref().map_or(self.all_missed(), |s| s.misses)
    }

    fn bad_count(&self) -> Count {
        self.stack.as_ref().map_or(self.all_missed(), |s| s.bad)
    }

    fn topology_count(&self) -> Count {
        self.topology.as_ref().map_or(self.all_missed(), |t| Count {
            bad: t.misses,
            of: t.periods,
        })
    }
}

/// Not applicable where the timer alone misses too much, else whether the stack `held`.
fn judge(pooled_floor: Count, held: bool) -> Judgement {
    if pooled_floor.fraction() > FLOOR_NOT_APPLICABLE {
        Judgement::NotApplicable
    } else if held {
        Judgement::Meets
    } else {
        Judgement::Misses
    }
}

/// The verdict of `rounds` (pure: a test feeds it recorded rounds).
pub fn verdict(rounds: &[Round], period_ns: u64) -> RateVerdict {
    let floor_of = Round::floor_count;
    let stack_of = Round::stack_count;
    let topo_of = Round::topology_count;
    let floor = |r: &Round| floor_of(r).fraction();
    let stack = |r: &Round| stack_of(r).fraction();
    let topo = |r: &Round| topo_of(r).fraction();
    let pooled_stack = Count::pooled(rounds.iter().map(stack_of));
    let pooled_floor = Count::pooled(rounds.iter().map(floor_of));
    let pooled_within = within_bound(pooled_stack, pooled_floor);
    let rounds_within = rounds
        .iter()
        .filter(|r| within_bound(stack_of(r), floor_of(r)))
        .count();
    let rounds_needed = (ROUNDS_WITHIN * rounds.len() as f64).ceil() as usize;
    let judgement = judge(
        pooled_floor,
        pooled_within && rounds_within >= rounds_needed,
    );
    let bursts = Bursts::of(rounds, period_ns);
    let rms_delta: Vec<f64> = rounds
        .iter()
        .filter_map(|r| r.stack.as_ref())
        .map(|s| s.rms_vs_lockstep.abs())
        .collect();
    let worst_rms = rms_delta.iter().copied().fold(0.0, f64::max);
    let pooled_topo = Count::pooled(rounds.iter().map(topo_of));
    let mut v = RateVerdict {
        stack: pooled_stack,
        stack_bad: Count::pooled(rounds.iter().map(Round::bad_count)),
        floor: pooled_floor,
        topology: pooled_topo,
        stack_miss: pooled_stack.fraction(),
        miss_floor: pooled_floor.fraction(),
        topology_miss: pooled_topo.fraction(),
        pooled_within_bound: pooled_within,
        rounds_needed,
        judgement,
        meets_bound: judgement == Judgement::Meets,
        median_rms_vs_lockstep: median(rms_delta),
        stack_over_floor: rounds.iter().map(|r| ratio(stack(r), floor(r))).collect(),
        topology_over_floor: rounds.iter().map(|r| ratio(topo(r), floor(r))).collect(),
        rounds_within_bound: rounds_within,
        worst_rms_vs_lockstep: worst_rms,
        calm_rounds: bursts.calm_rounds,
        longest_burst_not_timer: bursts.not_timer,
        longest_burst_calm: bursts.calm,
        conclusion: String::new(),
    };
    v.conclusion = conclusion(rounds, period_ns, &v);
    v
}

impl RateVerdict {
    /// The most misses the bound allows the pooled stack, as a fraction of its periods.
    pub fn bound_fraction(&self) -> f64 {
        allowed_misses(self.stack.of, self.floor) / self.stack.of.max(1) as f64
    }
}

/// The stack's missed periods by cause, summed over `rounds` (failed runs have none).
pub fn pooled_causes(rounds: &[Round]) -> BTreeMap<&'static str, u64> {
    let mut causes: BTreeMap<&'static str, u64> = BTreeMap::new();
    for s in rounds.iter().filter_map(|r| r.stack.as_ref()) {
        for (k, n) in &s.miss_causes {
            *causes.entry(k).or_default() += n;
        }
    }
    causes
}

/// Why the stack did not hold the rate: the first of failed rounds, the bare topology
/// beyond the bound, a loop over half the period, or the cause most misses share.
fn why_not_held(rounds: &[Round], period_ns: u64, v: &RateVerdict) -> String {
    let pct = |f: f64| format!("{:.3} %", 100.0 * f);
    let failed = rounds.iter().filter(|r| r.stack.is_none()).count();
    let loop_p50_us = median(
        rounds
            .iter()
            .filter_map(|r| r.stack.as_ref().map(|s| s.loop_p50_us))
            .collect(),
    );
    let period_us = period_ns as f64 / 1000.0;
    let causes = pooled_causes(rounds);
    let missed: u64 = causes.values().sum();
    let top = causes.iter().max_by_key(|(_, n)| **n);
    if failed > 0 {
        format!(
            "{failed} of its {} runs failed (each counted as every period missed)",
            rounds.len()
        )
    } else if rounds.iter().all(|r| r.topology.is_some()) && !within_bound(v.topology, v.floor) {
        format!(
            "the bare topology (the same processes and wake-ups, no model, no law) already missed {}: the chain's wake-ups, not the model or the laws",
            pct(v.topology_miss)
        )
    } else if loop_p50_us > 0.5 * period_us {
        format!("the loop took {loop_p50_us:.1} µs at p50 of the {period_us:.0}-µs period")
    } else if let Some((cause, n)) = top.filter(|(_, n)| **n > 0) {
        format!(
            "{n} of its {missed} missed periods came from {} (the loop p50 {loop_p50_us:.1} µs of the {period_us:.0}-µs period)",
            runtime::misses::MissCause::from_name(cause)
                .map_or("of a cause this bench does not know", |c| c.words())
        )
    } else {
        format!("the loop p50 was {loop_p50_us:.1} µs of the {period_us:.0}-µs period")
    }
}

/// The verdict `v` of `rounds` in one sentence (issue 41): whether the stack holds the
/// rate and, when it does not, the first of these that explains it: failed rounds, the
/// bare topology already beyond the bound, a loop that takes over half the period, or
/// the cause most of its misses share.
pub fn conclusion(rounds: &[Round], period_ns: u64, v: &RateVerdict) -> String {
    let pct = |f: f64| format!("{:.3} %", 100.0 * f);
    let bound = v.bound_fraction();
    match v.judgement {
        Judgement::NotApplicable => {
            return format!(
                "cannot be judged here: the plant's timer alone woke too late in {} of the periods (over {}): this machine cannot hold the rate",
                pct(v.miss_floor),
                pct(FLOOR_NOT_APPLICABLE)
            )
        }
        Judgement::Meets => {
            return format!(
                "holds: the stack missed {} pooled, within {BOUND_FACTOR} × the timer floor's {} + {NOISE_PERIODS} periods ({}), and {} of {} rounds did too",
                pct(v.stack_miss),
                pct(v.miss_floor),
                pct(bound),
                v.rounds_within_bound,
                rounds.len()
            )
        }
        Judgement::Misses => {}
    }
    let what = if v.pooled_within_bound {
        format!(
            "the stack missed {} pooled, within the bound ({}), but only {} of {} rounds did ({} needed)",
            pct(v.stack_miss),
            pct(bound),
            v.rounds_within_bound,
            rounds.len(),
            v.rounds_needed
        )
    } else {
        format!(
            "the stack missed {} pooled against the bound's {} ({BOUND_FACTOR} × the timer floor's {} + {NOISE_PERIODS} periods)",
            pct(v.stack_miss),
            pct(bound),
            pct(v.miss_floor)
        )
    };
    let because = why_not_held(rounds, period_ns, v);
    format!("does not hold: {what}, because {because}")
}

#[cfg(test)]
mod tests;
