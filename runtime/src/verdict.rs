//! How a run ended, in one word and a list of what went wrong: the closing line, the
//! exit status and `counters.json` all say the same.
//!
//! | verdict | exit status |
//! |---|---|
//! | `completed`: every period ran, no fault | 0 |
//! | `completed_with_faults`: every period ran, but the plant's watchdog tripped, a controller died or was declared failed, a joint ran on a standby or the fallback, states were lost, a scripted swap was refused or had not taken charge by the end, or the miss fraction exceeded `--max-miss-fraction` | 3 |
//! | `aborted`: the run stopped early on a fault (the plant died or went silent, the stack could not start, …) | 2 |
//! | `interrupted`: SIGINT / SIGTERM | 130 |

use crate::misses::MissCause;
use serde::Serialize;

/// The kind of ending.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunEnding {
    /// Every period ran, no fault
    Completed,
    /// Every period ran, with the faults listed
    CompletedWithFaults,
    /// Stopped early on a fault
    Aborted,
    /// Stopped on request
    Interrupted,
}

impl RunEnding {
    /// The process exit status for this ending.
    pub fn exit_code(self) -> u8 {
        match self {
            RunEnding::Completed => 0,
            RunEnding::CompletedWithFaults => 3,
            RunEnding::Aborted => 2,
            RunEnding::Interrupted => 130,
        }
    }
}

/// A run's verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunVerdict {
    /// How it ended
    pub ending: RunEnding,
    /// What went wrong, one line each (empty when completed)
    pub faults: Vec<String>,
}

/// What the verdict of a completed run is judged from.
#[derive(Debug, Clone, Default)]
pub struct Facts<'a> {
    /// States published while the plant's watchdog applied 0 V
    pub watchdog_fault_states: u64,
    /// States the supervisor never received
    pub lost_states: u64,
    /// Inputs the plant's own guard clamped and refused
    pub plant_guard: (u64, u64),
    /// Per joint: commands that claimed its instance without its key (refused)
    pub forged_commands: &'a [u64],
    /// Deadline misses / periods, and the limit asked for
    pub miss_fraction: f64,
    /// `--max-miss-fraction`
    pub max_miss_fraction: Option<f64>,
    /// The missed periods by cause (`counters.json` `miss_causes`): what a miss fault
    /// names
    pub miss_causes: Vec<(MissCause, u64)>,
    /// Per joint: controller deaths in charge
    pub controller_deaths: &'a [u64],
    /// Per joint: controllers declared failed while running
    pub liveness_failures: &'a [u64],
    /// Per joint: standby promotions
    pub failovers: &'a [u64],
    /// Per joint: periods held without a controller
    pub held_periods: &'a [u64],
    /// Per joint: periods on the fallback
    pub fallback_periods: &'a [u64],
    /// Per joint: standbys lost while not in charge (redundancy lost)
    pub standby_losses: &'a [u64],
    /// Warm spares that exited before they were used
    pub spare_losses: u64,
    /// Replacements refused after their warm-up that nobody was told of (scripted
    /// swaps, restarts; a requested swap's refusal is answered to its client)
    pub refused_unrequested_swaps: usize,
    /// Processes not of this stack that opened publishers on the command service
    pub stranger_publishers: Vec<String>,
    /// Swaps the run asked for itself (scripted, restarts) that had not taken charge
    /// when it ended, one line each
    pub unfinished_swaps: &'a [String],
}

/// The verdict of a run that ran every period.
pub fn judge(f: &Facts) -> RunVerdict {
    let mut faults = Vec::new();
    plant_and_command_faults(f, &mut faults);
    if f.spare_losses > 0 {
        faults.push(format!(
            "{} warm spare(s) exited unused (see events.log)",
            f.spare_losses
        ));
    }
    if f.refused_unrequested_swaps > 0 {
        faults.push(format!(
            "{} scripted swap(s) or restart(s) refused: the replacement failed its vetting (see events.log)",
            f.refused_unrequested_swaps
        ));
    }
    if !f.unfinished_swaps.is_empty() {
        faults.push(format!(
            "{} swap(s) the run asked for had not taken charge when it ended: {}",
            f.unfinished_swaps.len(),
            f.unfinished_swaps.join("; ")
        ));
    }
    if let Some(max) = f.max_miss_fraction {
        if f.miss_fraction > max {
            faults.push(format!(
                "{:.3} % of the periods missed their deadline (limit {:.3} %){}",
                100.0 * f.miss_fraction,
                100.0 * max,
                cause_words(&f.miss_causes)
            ));
        }
    }
    joint_faults(f, &mut faults);
    RunVerdict {
        ending: if faults.is_empty() {
            RunEnding::Completed
        } else {
            RunEnding::CompletedWithFaults
        },
        faults,
    }
}

/// What made the misses, for the miss fault: the three commonest causes, most first
/// (ties in the chain's order), and, where the plant's own late wake-up with the stack
/// idle ([`MissCause::PlantWake`]) made more than half of them, that this is the host's
/// timer or another process, and how to measure it ("" without misses).
fn cause_words(causes: &[(MissCause, u64)]) -> String {
    let total: u64 = causes.iter().map(|c| c.1).sum();
    if total == 0 {
        return String::new();
    }
    let mut top: Vec<(MissCause, u64)> = causes.iter().copied().filter(|c| c.1 > 0).collect();
    top.sort_by_key(|c| std::cmp::Reverse(c.1));
    let named: Vec<String> = top
        .iter()
        .take(3)
        .map(|(c, n)| format!("{n} {}", c.words()))
        .collect();
    let rest: u64 = top.iter().skip(3).map(|c| c.1).sum();
    let rest = if rest > 0 {
        format!(", {rest} of other causes")
    } else {
        String::new()
    };
    let host: u64 = causes
        .iter()
        .filter(|c| c.0 == MissCause::PlantWake)
        .map(|c| c.1)
        .sum();
    let hint = if 2 * host > total {
        " — most were the plant waking late with the stack idle: this host's timer or another process on its core, not the stack (`supervisor doctor` measures the timer, `supervisor bench` the floors the stack is judged against)"
    } else {
        ""
    };
    format!(": of the {total}, {}{rest}{hint}", named.join(", "))
}

/// The faults of the plant and of the command path: watchdog periods, forged commands,
/// the plant's own guard, lost states, strangers on the command service.
fn plant_and_command_faults(f: &Facts, faults: &mut Vec<String>) {
    if f.watchdog_fault_states > 0 {
        faults.push(format!(
            "the plant's watchdog applied 0 V in {} periods",
            f.watchdog_fault_states
        ));
    }
    for (j, &n) in f.forged_commands.iter().enumerate() {
        if n > 0 {
            faults.push(format!(
                "joint {j}: {n} forged commands (another process claimed its controller) were refused"
            ));
        }
    }
    if f.plant_guard != (0, 0) {
        faults.push(format!(
            "the plant's own guard clamped {} and refused {} inputs that reached it",
            f.plant_guard.0, f.plant_guard.1
        ));
    }
    if f.lost_states > 0 {
        faults.push(format!("{} states were lost", f.lost_states));
    }
    if !f.stranger_publishers.is_empty() {
        faults.push(format!(
            "{} process(es) not of this stack opened publishers on the command service: {}",
            f.stranger_publishers.len(),
            f.stranger_publishers.join(", ")
        ));
    }
}

/// Each joint's controller faults: deaths and hangs, failovers, lost standbys, held
/// and fallback periods.
fn joint_faults(f: &Facts, faults: &mut Vec<String>) {
    for j in 0..f.controller_deaths.len() {
        let at = |v: &[u64]| v.get(j).copied().unwrap_or(0);
        let (died, hung) = (at(f.controller_deaths), at(f.liveness_failures));
        if died > 0 || hung > 0 {
            faults.push(format!(
                "joint {j}: {died} controller death(s) in charge, {hung} of them declared failed while running"
            ));
        }
        if at(f.failovers) > 0 {
            faults.push(format!(
                "joint {j}: a standby took over {} time(s)",
                at(f.failovers)
            ));
        }
        if at(f.standby_losses) > 0 {
            faults.push(format!(
                "joint {j}: its standby was lost {} time(s) (redundancy lost; see events.log)",
                at(f.standby_losses)
            ));
        }
        if at(f.held_periods) > 0 || at(f.fallback_periods) > 0 {
            faults.push(format!(
                "joint {j}: {} periods held without a controller, {} on the fallback",
                at(f.held_periods),
                at(f.fallback_periods)
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clean_run_is_completed_and_any_fault_is_named() {
        let zeros = [0u64, 0];
        let clean = Facts {
            controller_deaths: &zeros,
            liveness_failures: &zeros,
            failovers: &zeros,
            held_periods: &zeros,
            fallback_periods: &zeros,
            standby_losses: &zeros,
            spare_losses: 0,
            miss_fraction: 0.2,
            ..Facts::default()
        };
        let v = judge(&clean);
        assert_eq!(v.ending, RunEnding::Completed);
        assert_eq!(v.ending.exit_code(), 0);
        // Misses alone fault a run only above the limit asked for.
        let over = Facts {
            max_miss_fraction: Some(0.1),
            ..clean.clone()
        };
        assert_eq!(judge(&over).ending, RunEnding::CompletedWithFaults);
        assert_eq!(
            judge(&over).faults,
            vec!["20.000 % of the periods missed their deadline (limit 10.000 %)"]
        );
        let under = Facts {
            max_miss_fraction: Some(0.5),
            ..clean.clone()
        };
        assert_eq!(judge(&under).ending, RunEnding::Completed);
        let hung = [1u64, 0];
        let fell = [0u64, 300];
        let lost = [0u64, 2];
        let v = judge(&Facts {
            controller_deaths: &hung,
            liveness_failures: &hung,
            fallback_periods: &fell,
            standby_losses: &lost,
            spare_losses: 0,
            watchdog_fault_states: 4,
            plant_guard: (0, 1),
            refused_unrequested_swaps: 1,
            ..clean.clone()
        });
        assert_eq!(v.ending, RunEnding::CompletedWithFaults);
        assert_eq!(v.ending.exit_code(), 3);
        assert_eq!(v.faults.len(), 6, "{:?}", v.faults);
        assert!(v
            .faults
            .iter()
            .any(|f| f.starts_with("joint 1: its standby was lost 2 time(s)")));
        assert!(v.faults.iter().any(|f| f.contains("1 scripted swap(s)")));
        assert!(v.faults.iter().any(|f| f.contains("refused 1")));
        assert!(v
            .faults
            .iter()
            .any(|f| f.starts_with("joint 0: 1 controller death")));
        assert!(v
            .faults
            .iter()
            .any(|f| f.starts_with("joint 1: 0 periods held")));
        assert!(v.faults.iter().any(|f| f.contains("watchdog")));
        // A swap the run asked for that had not taken charge by the end.
        let pending = ["joint 0: scripted swap at state 990 (to pbvc2): …".to_string()];
        let v = judge(&Facts {
            unfinished_swaps: &pending,
            ..clean.clone()
        });
        assert_eq!(v.ending, RunEnding::CompletedWithFaults);
        assert_eq!(
            v.faults,
            vec!["1 swap(s) the run asked for had not taken charge when it ended: joint 0: scripted swap at state 990 (to pbvc2): …"]
        );
    }

    #[test]
    fn a_miss_fault_names_its_causes_and_the_host_when_the_timer_made_most() {
        use MissCause::*;
        let over = |causes: Vec<(MissCause, u64)>| {
            judge(&Facts {
                miss_fraction: 0.058,
                max_miss_fraction: Some(0.005),
                miss_causes: causes,
                ..Facts::default()
            })
            .faults
        };
        // As a run on this VM in a noisy hour (2026-12-25): 871 misses.
        let host = over(vec![
            (PlantWake, 693),
            (PlantWakeBehindStack, 36),
            (StateToController, 3),
            (Controller, 8),
            (ControllerToSupervisor, 34),
            (Supervisor, 0),
            (HeldAtForwardDeadline, 9),
            (SupervisorToPlant, 10),
            (Unknown, 78),
        ]);
        assert_eq!(
            host,
            vec!["5.800 % of the periods missed their deadline (limit 0.500 %): of the 871, 693 the plant's own late wake-up (the timer, the host), 78 no known cause (stamps missing), 36 the plant waking late behind the previous period's chain, 64 of other causes — most were the plant waking late with the stack idle: this host's timer or another process on its core, not the stack (`supervisor doctor` measures the timer, `supervisor bench` the floors the stack is judged against)"]
        );
        // The chain's own: named, no word of the host; ties in the chain's order.
        let chain = over(vec![
            (PlantWake, 10),
            (ControllerToSupervisor, 40),
            (HeldAtForwardDeadline, 40),
        ]);
        assert_eq!(
            chain,
            vec!["5.800 % of the periods missed their deadline (limit 0.500 %): of the 90, 40 a command reaching the supervisor late, 40 a joint held at the supervisor's forward deadline, 10 the plant's own late wake-up (the timer, the host)"]
        );
        // Exactly half is not most.
        assert!(!over(vec![(PlantWake, 5), (Controller, 5)])[0].contains("host's timer"));
    }
}
