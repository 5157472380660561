//! Deadline misses of a realtime run: how they group into bursts of consecutive missed
//! periods, and which hop of the period made each one late.
//!
//! A real-time loop is judged by its worst stretch, not its average: one late period is
//! a glitch, a burst of them is the arm running open-loop on a held voltage. So the
//! run counts every burst by its length, and classifies every missed period from the
//! stamps the messages carry (see [`classify`]).

use serde::Serialize;

/// Bursts longer than this are counted together in the last bin.
pub const BURST_BINS: usize = 16;

/// Bursts of consecutive missed periods.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct MissBursts {
    /// Bursts (runs of ≥ 1 consecutive missed periods)
    pub bursts: u64,
    /// The longest burst [periods]
    pub longest: u64,
    /// The first period of the longest burst
    pub longest_from_period: u64,
    /// `by_length[i]`: bursts of i + 1 periods; the last bin counts every burst of
    /// `BURST_BINS` periods or more
    pub by_length: [u64; BURST_BINS],
    /// The missed periods of the burst still open
    #[serde(skip)]
    open: u64,
}

impl MissBursts {
    /// Records the outcome of period `period`, in period order.
    pub fn record(&mut self, period: u64, missed: bool) {
        if missed {
            self.open += 1;
            if self.open > self.longest {
                self.longest = self.open;
                self.longest_from_period = period + 1 - self.open;
            }
        } else {
            self.close();
        }
    }

    /// Ends the burst in progress (at the end of the run, or at a gap of lost states
    /// whose outcome is unknown).
    pub fn close(&mut self) {
        if self.open > 0 {
            self.bursts += 1;
            self.by_length[(self.open as usize).min(BURST_BINS) - 1] += 1;
            self.open = 0;
        }
    }

    /// Missed periods in closed bursts (bins below the last are exact; the last counts
    /// `BURST_BINS` per burst at least).
    pub fn missed_at_least(&self) -> u64 {
        self.by_length
            .iter()
            .enumerate()
            .map(|(i, n)| (i as u64 + 1) * n)
            .sum()
    }
}

/// The stamps of one period k on the schedule [ns, CLOCK_MONOTONIC]; 0 = not seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PeriodStamps {
    /// The plant's deadline of period k
    pub deadline_ns: u64,
    /// When the plant woke for it
    pub wake_ns: u64,
    /// When the plant published state k
    pub publish_ns: u64,
    /// The latest controller's receipt of state k (the slowest joint)
    pub ctrl_recv_ns: u64,
    /// The latest controller's publication of its command
    pub ctrl_publish_ns: u64,
    /// The supervisor's receipt of the last command it accepted for k
    pub sup_recv_ns: u64,
    /// The supervisor's publication of the plant command for k
    pub forward_ns: u64,
    /// The plant's receipt of that command (state k + 1's `cmd_recv_ns`; a late one's
    /// too)
    pub plant_recv_ns: u64,
    /// The supervisor forwarded at its forward deadline, holding a joint that had not
    /// answered
    pub forwarded_with_hold: bool,
    /// The plant held its input over period k (state k + 1 carried `STATE_MISSED`)
    pub missed: bool,
    /// At the forward deadline a joint had no answer (its controller's nor a
    /// standby's): its last value was held
    pub held: bool,
    /// The plant's watchdog applied 0 over period k (state k + 1 carried `STATE_FAULT`)
    pub fault: bool,
}

/// Periods whose input was not their controllers' answer applied in time: a *bad
/// period* is a deadline miss (the plant held the previous input), a hold at the
/// supervisor's forward deadline (a joint's last value sent again, read in time), a
/// period whose outcome is unknown (the state after it was lost) or a period of the
/// plant's watchdog (0 V). Each bad period is counted once, under the first of: lost,
/// watchdog, missed, held. Bursts are runs of consecutive bad periods.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct BadPeriods {
    /// Bad periods in all
    pub total: u64,
    /// Of those: the state after it was never received (its outcome unknown)
    pub lost: u64,
    /// The watchdog's 0 V
    pub watchdog: u64,
    /// Deadline misses (not lost, not the watchdog)
    pub missed: u64,
    /// Held at the forward deadline and read in time: a degraded period no miss
    /// counts
    pub held: u64,
    /// Runs of consecutive bad periods
    pub bursts: MissBursts,
}

/// The bad periods of a realtime run of `periods` periods, from its stamps (one per
/// state, `periods + 1`; lockstep has none, and no bad period).
pub fn bad_periods(stamps: &[PeriodStamps], periods: u64) -> BadPeriods {
    let mut b = BadPeriods::default();
    if stamps.is_empty() {
        return b;
    }
    for k in 0..periods as usize {
        let p = stamps.get(k).copied().unwrap_or_default();
        let after_seen = stamps.get(k + 1).is_some_and(|q| q.wake_ns != 0);
        let kind = if !after_seen {
            Some(&mut b.lost)
        } else if p.fault {
            Some(&mut b.watchdog)
        } else if p.missed {
            Some(&mut b.missed)
        } else if p.held {
            Some(&mut b.held)
        } else {
            None
        };
        let bad = kind.is_some();
        if let Some(n) = kind {
            *n += 1;
            b.total += 1;
        }
        b.bursts.record(k as u64, bad);
    }
    b.bursts.close();
    b
}

/// Which part of the period made a missed period late (the first hop, in the order of
/// the chain, that took the period past what it could afford).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MissCause {
    /// The plant woke later than the period minus the loop's typical duration (not
    /// even a typical loop could answer in time) and no stamp shows the stack's own
    /// processes running when it was due: the machine's timer, the host, or a process
    /// outside the chain (the timer floor's share).
    PlantWake,
    /// The plant woke as late, while the stack's chain of the previous period was
    /// still running (one of its stamps falls after this period's deadline): the
    /// plant was due with the stack's processes runnable on its core — the stack's
    /// own making, not the timer's.
    PlantWakeBehindStack,
    /// A controller received the state late (it was not running or not woken).
    StateToController,
    /// A controller took long between receiving the state and publishing its answer.
    Controller,
    /// The command reached the supervisor late.
    ControllerToSupervisor,
    /// The supervisor took long between the last command and its forward.
    Supervisor,
    /// The supervisor waited for a joint until its forward deadline and forwarded a hold.
    HeldAtForwardDeadline,
    /// The plant command was sent in time but the plant read it after its deadline.
    SupervisorToPlant,
    /// Stamps missing (a lost state, or the supervisor never saw the period's commands).
    Unknown,
}

impl MissCause {
    /// Every cause, in chain order.
    pub const ALL: [MissCause; 9] = [
        MissCause::PlantWake,
        MissCause::PlantWakeBehindStack,
        MissCause::StateToController,
        MissCause::Controller,
        MissCause::ControllerToSupervisor,
        MissCause::Supervisor,
        MissCause::HeldAtForwardDeadline,
        MissCause::SupervisorToPlant,
        MissCause::Unknown,
    ];

    /// The cause in words, for a sentence ("… missed periods came from {words}").
    pub fn words(self) -> &'static str {
        match self {
            MissCause::PlantWake => "the plant's own late wake-up (the timer, the host)",
            MissCause::PlantWakeBehindStack => {
                "the plant waking late behind the previous period's chain"
            }
            MissCause::StateToController => "a state reaching a controller late",
            MissCause::Controller => "a controller's own step",
            MissCause::ControllerToSupervisor => "a command reaching the supervisor late",
            MissCause::Supervisor => "the supervisor's own work",
            MissCause::HeldAtForwardDeadline => "a joint held at the supervisor's forward deadline",
            MissCause::SupervisorToPlant => "the plant reading its command late",
            MissCause::Unknown => "no known cause (stamps missing)",
        }
    }

    /// The cause named `name` (as in `counters.json`).
    pub fn from_name(name: &str) -> Option<MissCause> {
        MissCause::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The snake-case name used in `counters.json`.
    pub fn name(self) -> &'static str {
        match self {
            MissCause::PlantWake => "plant_wake",
            MissCause::PlantWakeBehindStack => "plant_wake_behind_stack",
            MissCause::StateToController => "state_to_controller",
            MissCause::Controller => "controller",
            MissCause::ControllerToSupervisor => "controller_to_supervisor",
            MissCause::Supervisor => "supervisor",
            MissCause::HeldAtForwardDeadline => "held_at_forward_deadline",
            MissCause::SupervisorToPlant => "supervisor_to_plant",
            MissCause::Unknown => "unknown",
        }
    }
}

/// The cause of a miss of period `p` with period `period_ns`, given the typical (median)
/// duration of each hop in this run, `typical_ns` = [state→controller, controller,
/// controller→supervisor, supervisor, supervisor→plant], and the stamps of the period
/// before, `before` (to tell a late plant behind the stack's own chain from a late
/// timer).
///
/// The period has `period_ns` from the deadline to answer. Walking the chain, each hop
/// spends its own time; the hop blamed is the first whose excess over its typical
/// duration, added to what came before, left less than the typical remainder of the
/// chain: from there on even a typical rest could not have made it.
pub fn classify(
    p: &PeriodStamps,
    before: Option<&PeriodStamps>,
    period_ns: u64,
    typical_ns: [u64; 5],
) -> MissCause {
    if p.deadline_ns == 0 || p.wake_ns == 0 {
        return MissCause::Unknown;
    }
    let due = p.deadline_ns + period_ns;
    let typical_rest = |from: usize| -> u64 { typical_ns[from..].iter().sum() };
    if p.wake_ns + typical_rest(0) > due {
        return if before.is_some_and(|b| stack_ran_after(b, p.deadline_ns)) {
            MissCause::PlantWakeBehindStack
        } else {
            MissCause::PlantWake
        };
    }
    // Stamps along the chain, each with the hop that ends there.
    let chain = [
        (p.publish_ns.max(p.wake_ns), None),
        (p.ctrl_recv_ns, Some(MissCause::StateToController)),
        (p.ctrl_publish_ns, Some(MissCause::Controller)),
        (p.sup_recv_ns, Some(MissCause::ControllerToSupervisor)),
        (p.forward_ns, Some(MissCause::Supervisor)),
    ];
    for (i, &(t, cause)) in chain.iter().enumerate() {
        if t == 0 {
            // The supervisor never saw this hop's stamp: if it forwarded a hold at its
            // deadline, that is the cause; otherwise unknown.
            return if p.forwarded_with_hold && p.forward_ns != 0 {
                MissCause::HeldAtForwardDeadline
            } else {
                MissCause::Unknown
            };
        }
        if let Some(c) = cause {
            if t + typical_rest(i) > due {
                if c == MissCause::Supervisor && p.forwarded_with_hold {
                    return MissCause::HeldAtForwardDeadline;
                }
                return c;
            }
        }
    }
    MissCause::SupervisorToPlant
}

/// Whether a stamp of the stack's chain of period `b` (a controller's receipt or
/// publication, the supervisor's receipt or forward) falls after `deadline_ns`: the
/// stack's processes were still at work when the plant was due.
fn stack_ran_after(b: &PeriodStamps, deadline_ns: u64) -> bool {
    [
        b.ctrl_recv_ns,
        b.ctrl_publish_ns,
        b.sup_recv_ns,
        b.forward_ns,
    ]
    .iter()
    .any(|&t| t > deadline_ns)
}

/// The longest run of consecutive missed periods none of which the plant's own timer
/// explains (cause other than [`MissCause::PlantWake`]; a plant late behind the
/// stack's own chain counts): the bursts the stack itself made, as opposed to a stall
/// of the plant's timer or CPU and its backlog.
pub fn longest_burst_not_timer(missed: &[(u64, PeriodStamps, MissCause)]) -> u64 {
    let (mut longest, mut run, mut prev) = (0u64, 0u64, None::<u64>);
    for (k, _, c) in missed {
        if *c == MissCause::PlantWake {
            run = 0;
            prev = None;
            continue;
        }
        run = if prev.is_some_and(|p| p + 1 == *k) {
            run + 1
        } else {
            1
        };
        prev = Some(*k);
        longest = longest.max(run);
    }
    longest
}

/// `misses.csv`: one row per missed period with its stamps [ns, CLOCK_MONOTONIC] and
/// cause, so a scheduler trace of the same run (`perf sched record -k CLOCK_MONOTONIC`)
/// can be lined up with each miss (see `tools/miss_breakdown.py`).
pub fn misses_csv(rows: &[(u64, PeriodStamps, MissCause)]) -> String {
    let mut s = format!("{}\n", ipc_types::run_files::MISSES_CSV_HEADER);
    for (k, p, c) in rows {
        s.push_str(&format!(
            "{k},{},{},{},{},{},{},{},{},{}\n",
            p.deadline_ns,
            p.wake_ns,
            p.publish_ns,
            p.ctrl_recv_ns,
            p.ctrl_publish_ns,
            p.sup_recv_ns,
            p.forward_ns,
            p.forwarded_with_hold as u8,
            c.name()
        ));
    }
    s
}

/// `periods.csv` (realtime): every period's timing — the plant's period (wake-up to
/// wake-up) and wake-up lateness, the loop from the state's publication to the plant
/// command's [µs], whether it missed, and the tick → the plant's receipt of the command
/// (`arrival_us`: the latency that acts on the arm with `--actuation arrival`, and what
/// `--latency-profile` replays): the plant's period over time, for the figure and for
/// scripts. A stamp that was never taken (a lost state, a command never received)
/// leaves its fields empty.
pub fn periods_csv(stamps: &[PeriodStamps], rate_hz: f64) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("t_s,period_us,wake_late_us,loop_us,missed,arrival_us\n");
    let us = |a: u64, b: u64| {
        if a > 0 && b > 0 && a >= b {
            format!("{:.1}", (a - b) as f64 / 1e3)
        } else {
            String::new()
        }
    };
    for (k, p) in stamps.iter().enumerate() {
        let prev = if k > 0 { stamps[k - 1].wake_ns } else { 0 };
        let _ = writeln!(
            s,
            "{},{},{},{},{},{}",
            k as f64 / rate_hz,
            us(p.wake_ns, prev),
            us(p.wake_ns, p.deadline_ns),
            us(p.forward_ns, p.publish_ns),
            p.missed as u8,
            us(p.plant_recv_ns, p.deadline_ns)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn misses_csv_reads_back_as_written() {
        let rows = [
            (7, PeriodStamps::default(), MissCause::PlantWake),
            (12, PeriodStamps::default(), MissCause::PlantWake),
        ];
        let read = ipc_types::run_files::read_misses_csv(&misses_csv(&rows)).unwrap();
        let want: Vec<(u64, String)> = vec![(7, "plant_wake".into()), (12, "plant_wake".into())];
        assert_eq!(read.into_iter().collect::<Vec<_>>(), want);
    }

    #[test]
    fn periods_csv_has_a_row_per_period_and_leaves_unknown_stamps_empty() {
        let p = |wake: u64, publish: u64, forward: u64| PeriodStamps {
            deadline_ns: wake.saturating_sub(50_000),
            wake_ns: wake,
            publish_ns: publish,
            forward_ns: forward,
            ..PeriodStamps::default()
        };
        let mut first = p(1_050_000, 1_060_000, 1_300_000);
        first.plant_recv_ns = 1_310_000;
        // The second's command never came: the plant stamps its receipt 0.
        let second = p(2_050_000, 2_060_000, 0);
        let csv = periods_csv(&[first, second], 1000.0);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "t_s,period_us,wake_late_us,loop_us,missed,arrival_us"
        );
        assert_eq!(lines[1], "0,,50.0,240.0,0,310.0");
        assert_eq!(lines[2], "0.001,1000.0,50.0,,0,");
    }

    #[test]
    fn every_bad_period_is_counted_once_and_classified() {
        let seen = PeriodStamps {
            wake_ns: 1,
            ..PeriodStamps::default()
        };
        let mut s = vec![seen; 9];
        s[1].held = true; // held, read in time: no miss, still bad
        s[2].missed = true;
        s[2].held = true; // both: counted once, as the miss
        s[3].missed = true;
        s[3].fault = true; // the watchdog
        s[5].wake_ns = 0; // state 5 lost: period 4's outcome unknown
        let b = bad_periods(&s, 8);
        assert_eq!(
            (b.total, b.held, b.missed, b.watchdog, b.lost),
            (4, 1, 1, 1, 1)
        );
        // Periods 1–4 in a row: one burst of 4.
        assert_eq!(
            (
                b.bursts.bursts,
                b.bursts.longest,
                b.bursts.longest_from_period
            ),
            (1, 4, 1)
        );
        assert_eq!(bad_periods(&[], 10), BadPeriods::default());
    }

    #[test]
    fn bursts_are_counted_by_length() {
        let mut b = MissBursts::default();
        for (k, m) in [false, true, false, true, true, true, false, true, true]
            .into_iter()
            .enumerate()
        {
            b.record(k as u64, m);
        }
        b.close();
        assert_eq!(b.bursts, 3);
        assert_eq!(b.longest, 3);
        assert_eq!(b.longest_from_period, 3);
        assert_eq!(&b.by_length[..3], &[1, 1, 1]);
        assert_eq!(b.missed_at_least(), 6);
        // Very long bursts share the last bin; `longest` keeps the real length.
        let mut b = MissBursts::default();
        for k in 0..40 {
            b.record(k, true);
        }
        b.record(40, false);
        assert_eq!(b.by_length[BURST_BINS - 1], 1);
        assert_eq!(b.longest, 40);
    }

    #[test]
    fn bursts_the_timer_explains_are_left_out() {
        let p = PeriodStamps::default();
        let m = |k, c| (k, p, c);
        use MissCause::*;
        let missed = [
            m(3, PlantWake),
            m(4, PlantWake),
            m(5, StateToController),
            m(6, StateToController),
            m(9, Supervisor),
            m(10, PlantWake),
            m(11, Supervisor),
        ];
        assert_eq!(longest_burst_not_timer(&missed), 2);
        // A plant late behind the stack's own chain is the stack's burst.
        let behind = [
            m(3, PlantWakeBehindStack),
            m(4, PlantWakeBehindStack),
            m(5, Supervisor),
        ];
        assert_eq!(longest_burst_not_timer(&behind), 3);
        assert_eq!(longest_burst_not_timer(&[]), 0);
    }

    const T: u64 = 1_000_000;
    // Typical: 30 µs to the controller, 1 µs compute, 20 µs to the supervisor, 2 µs in
    // it, 20 µs to the plant.
    const TYP: [u64; 5] = [30_000, 1_000, 20_000, 2_000, 20_000];

    fn on_time(d: u64) -> PeriodStamps {
        PeriodStamps {
            deadline_ns: d,
            wake_ns: d + 50_000,
            publish_ns: d + 60_000,
            ctrl_recv_ns: d + 90_000,
            ctrl_publish_ns: d + 91_000,
            sup_recv_ns: d + 111_000,
            forward_ns: d + 113_000,
            plant_recv_ns: d + 115_000,
            forwarded_with_hold: false,
            missed: true,
            held: false,
            fault: false,
        }
    }

    #[test]
    fn each_hop_is_blamed_when_it_alone_is_late() {
        let d = 10 * T;
        let mut p = on_time(d);
        p.wake_ns = d + 990_000;
        assert_eq!(classify(&p, None, T, TYP), MissCause::PlantWake);
        // The previous period's chain ended before this deadline: still the timer.
        let before = on_time(d - T);
        assert_eq!(classify(&p, Some(&before), T, TYP), MissCause::PlantWake);
        // Its supervisor forwarded after it: the plant was due behind the stack.
        let mut before = on_time(d - T);
        before.forward_ns = d + 500_000;
        assert_eq!(
            classify(&p, Some(&before), T, TYP),
            MissCause::PlantWakeBehindStack
        );

        let mut p = on_time(d);
        p.ctrl_recv_ns = d + 980_000;
        p.ctrl_publish_ns = d + 981_000;
        p.sup_recv_ns = d + 995_000;
        p.forward_ns = d + 996_000;
        assert_eq!(classify(&p, None, T, TYP), MissCause::StateToController);

        let mut p = on_time(d);
        p.sup_recv_ns = d + 990_000;
        p.forward_ns = d + 991_000;
        assert_eq!(
            classify(&p, None, T, TYP),
            MissCause::ControllerToSupervisor
        );

        let mut p = on_time(d);
        p.forward_ns = d + 1_100_000;
        assert_eq!(classify(&p, None, T, TYP), MissCause::Supervisor);
        p.forwarded_with_hold = true;
        assert_eq!(classify(&p, None, T, TYP), MissCause::HeldAtForwardDeadline);

        // Everything on time at the supervisor: the last hop.
        assert_eq!(
            classify(&on_time(d), None, T, TYP),
            MissCause::SupervisorToPlant
        );

        assert_eq!(
            classify(&PeriodStamps::default(), None, T, TYP),
            MissCause::Unknown
        );
    }
}
