//! The plant process: owns the model, publishes the state every period and applies the
//! supervisor's commands (and only the supervisor's: the plant-command service admits
//! one publisher).
//!
//! Per period k, in both clock modes:
//! 1. (realtime) sleep until the absolute deadline t₀ + k·T;
//! 2. publish state k (with the input applied over period k − 1) and wake the
//!    controllers and the supervisor;
//! 3. wait for the command answering k: in lockstep for as long as it takes (up to a
//!    watchdog), in realtime until the next deadline t₀ + (k+1)·T. A command that has not
//!    arrived by then is a deadline miss: counted, the previous input held; after
//!    `miss_limit` consecutive misses the plant applies 0 and flags a fault until the
//!    loop answers again;
//! 4. integrate x_k → x_{k+1} with that input held (the same call as the in-process run,
//!    so lockstep numbers are identical).
//!
//! State N (the end of the run) is published with `STATE_FINAL`; the plant then waits for
//! the supervisor's stop and exits, dropping its ports.

use anyhow::{bail, Context};
use iceoryx2::port::update_connections::UpdateConnections as _;
use ipc_types::config::{ClockMode, ValidConfig};
use ipc_types::messages::*;
use ipc_types::os::clock::now_ns;
use ipc_types::os::signals;
use ipc_types::services::{self, Wake};
use ipc_types::wait::Waiter;
use plant::{JVec, Plant};
use std::time::Duration;

/// How long a lockstep plant waits for a command before it gives up on the loop.
pub const LOCKSTEP_WATCHDOG: Duration = Duration::from_secs(10);
/// How long the plant waits for the supervisor's start and stop.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(30);

/// What the plant counted over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PlantCounters {
    /// Periods integrated
    pub periods: u64,
    /// Commands that missed their deadline (realtime)
    pub deadline_misses: u64,
    /// Periods in which the watchdog applied 0
    pub fault_periods: u64,
    /// Commands that arrived for an earlier period and were dropped
    pub stale_commands: u64,
    /// Commands whose tag did not verify (not the supervisor's, or altered): refused
    pub forged_commands: u64,
    /// Commands for the current period read after its deadline: counted as misses (and
    /// in `deadline_misses`), not applied
    pub late_commands: u64,
    /// Inputs beyond the run's limit that the plant clamped itself (the supervisor
    /// should have: any count here is a fault upstream)
    pub clamped_inputs: u64,
    /// Non-finite inputs the plant refused (it kept the previous value)
    pub refused_inputs: u64,
    /// The watchdog found the supervisor gone and the plant left with the motors at 0 V
    pub supervisor_lost: bool,
    /// The period at which it found the supervisor gone
    pub supervisor_lost_at_period: Option<u64>,
    /// Times the watchdog tripped (`miss_limit` consecutive misses)
    pub watchdog_trips: u64,
    /// The period of its last trip
    pub last_watchdog_trip_period: Option<u64>,
    /// The period whose state left the physical range (`plant::divergence`): the plant
    /// published it as its last, flagged `STATE_DIVERGED`, and stopped integrating
    pub diverged_at_period: Option<u64>,
    /// Heap allocations of the loop's own code from the second period on (must be 0)
    pub loop_allocations: u64,
    /// Heap allocations inside iceoryx2's `loan_uninit` over the same span (one per
    /// state sent, see `services::send`)
    pub iceoryx2_loan_allocations: u64,
}

/// What the plant's last-stage guard did with one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guard {
    /// Within the limit: applied as is
    Passed,
    /// Beyond ±limit: clamped to it
    Clamped,
    /// NaN or ±∞: refused, the previous input kept
    Refused,
}

/// The plant's own last check of an input `v` against ±`limit`, whatever the supervisor
/// did: no path (a bug in the gate, a rogue writer of the command segment) can put a
/// non-finite value or more than the limit on a motor. Returns the value to apply.
pub fn guard_input(v: f64, previous: f64, limit: f64) -> (f64, Guard) {
    if !v.is_finite() {
        (previous, Guard::Refused)
    } else if v.abs() > limit {
        (v.clamp(-limit, limit), Guard::Clamped)
    } else {
        (v, Guard::Passed)
    }
}

/// Realtime: whether a command this process read at `recv_ns` counts for the period
/// whose input is due at `due_ns`. What the queue held when the deadline passed does not
/// matter: a wait that overslept, or a plant that was not running, reads it late, and a
/// late command is a miss (the previous input is held; the supervisor sees
/// `STATE_MISSED`), never applied as if on time.
pub fn on_time(recv_ns: u64, due_ns: u64) -> bool {
    recv_ns <= due_ns
}

/// Runs the plant of `cfg` until the run ends or a termination request arrives; only
/// commands tagged under `key` (the supervisor's, see `ipc_types::auth`) are read.
pub fn run(cfg: &ValidConfig, key: &ipc_types::auth::Key) -> anyhow::Result<PlantCounters> {
    ipc_types::os::rt::off_loop_core(cfg, ipc_types::os::rt::Role::Plant);
    let waiter = Waiter::from_config(cfg);
    let run = cfg.run_id.as_str();
    let node = services::node(run, "plant")?;
    let publisher = services::state(&node, run)?
        .publisher_builder()
        .create()
        .map_err(|e| {
            services::IpcError::new(
                "creating the state publisher (is another plant running for this run id?)",
                e,
            )
        })?;
    let commands = services::subscriber(
        &services::plant_command(&node, run)?,
        services::PLANT_COMMAND_BUFFER,
        "plant-command",
    )?;
    let wake_controllers = services::notifier(
        &services::wake(&node, run, Wake::Controllers)?,
        "controller",
    )?;
    let wake_supervisor =
        services::notifier(&services::wake(&node, run, Wake::Supervisor)?, "supervisor")?;
    let listener = services::listener(&services::wake(&node, run, Wake::Plant)?, "plant")?;

    // Real-time set-up (pinning to the loop's core among it) once the start-up work is
    // done, so that work never ran on the loop's core.
    for w in ipc_types::os::rt::apply(cfg, ipc_types::os::rt::Role::Plant) {
        ipc_types::alarm!("plant: warning: {w}");
    }

    // Wait until `until` (absolute ns) for a command accepted by `want`; drains
    // everything received, counting commands for earlier periods as stale. The command
    // comes back with the time this process received it [ns]: a command read after its
    // deadline (because the wait overslept, or the process was not running) is late,
    // whatever the queue holds.
    let mut stale = 0u64;
    let mut forged = 0u64;
    let mut wait_for = |want: &dyn Fn(&PlantCommand) -> bool,
                        until_ns: u64|
     -> anyhow::Result<Option<(PlantCommand, u64)>> {
        loop {
            let mut got = None;
            while let Some(sample) = commands.receive().context("receiving plant commands")? {
                let c = *sample;
                if ipc_types::auth::tag_plant(key, &c) != c.tag {
                    // Not the supervisor's (or altered in the shared segment): refused.
                    forged += 1;
                    continue;
                }
                if want(&c) {
                    got = Some((c, now_ns()));
                } else if c.kind() == Some(PlantKind::Apply) {
                    stale += 1;
                }
            }
            if got.is_some() {
                return Ok(got);
            }
            let now = now_ns();
            if now >= until_ns || signals::termination_requested() {
                return Ok(None);
            }
            // Wake on the supervisor's event (or spin, or poll); the waiter also returns
            // at the deadline and every 100 ms, to notice termination requests.
            waiter.wait(
                &listener,
                || commands.has_samples().unwrap_or(true),
                until_ns,
            );
            if !commands.has_samples().unwrap_or(true) {
                // Still waiting: connect controllers that started since the last state
                // and hand them its sample (history 1) — in lockstep a new shadow's
                // answer to it is what the loop waits for.
                let _ = publisher.update_connections();
            }
        }
    };

    let start = wait_for(
        &|c| c.kind() == Some(PlantKind::Start),
        now_ns() + HANDSHAKE_TIMEOUT.as_nanos() as u64,
    )?;
    let Some((start, _)) = start else {
        if signals::termination_requested() {
            return Ok(PlantCounters::default());
        }
        bail!("no start command from the supervisor within {HANDSHAKE_TIMEOUT:?}");
    };

    let model = Plant::from_config(cfg);
    let n = cfg.joints();
    let mut limits = [0.0; ipc_types::MAX_JOINTS];
    for (j, l) in limits.iter_mut().enumerate().take(n) {
        *l = cfg.input_limit(j);
    }
    let periods = cfg.periods();
    let period_ns = cfg.period_ns();
    let realtime = cfg.mode == ClockMode::Realtime;
    let mut x = model.initial_state(cfg.initial_q_rad);
    let mut applied = JVec::zeros();
    let mut applied_seq = 0u64;
    let mut cmd_recv_ns = 0u64;
    let mut counters = PlantCounters::default();
    let mut consecutive_misses = 0u32;
    let parent = std::os::unix::process::parent_id();
    let mut last_flags = 0u32;
    let mut allocations_at_start = 0u64;
    let mut loan_allocations = 0u64;
    let mut divergence = None;

    for k in 0..=periods {
        let deadline_ns = if realtime {
            start.start_ns + k * period_ns
        } else {
            0
        };
        if k == 1 {
            // Period 0 may still set things up (iceoryx2 connects lazily); from here on
            // nothing may allocate.
            allocations_at_start = ipc_types::os::alloc::allocations();
            loan_allocations = 0;
        }
        if realtime {
            waiter.sleep_until(deadline_ns);
        }
        let wake_ns = now_ns();
        if signals::termination_requested() {
            break;
        }
        let mut state = JointState::ZERO;
        state.seq = k;
        state.t_s = cfg.time_of(k);
        state.joints = n as u32;
        let diverged = model.divergence(&x);
        state.flags = last_flags
            | if k == periods || diverged.is_some() {
                STATE_FINAL
            } else {
                0
            }
            | if diverged.is_some() {
                STATE_DIVERGED
            } else {
                0
            };
        for j in 0..n {
            state.q_rad[j] = x.q[j];
            state.qd_rad_s[j] = x.qd[j];
            state.ia_a[j] = x.ia[j];
            state.applied[j] = applied[j];
        }
        state.applied_seq = applied_seq;
        state.deadline_misses = counters.deadline_misses;
        state.late_commands = counters.late_commands;
        state.guard_clamped = counters.clamped_inputs;
        state.guard_refused = counters.refused_inputs;
        state.deadline_ns = deadline_ns;
        state.wake_ns = wake_ns;
        state.cmd_recv_ns = cmd_recv_ns;
        state.publish_ns = now_ns();
        services::send(&publisher, state, &mut loan_allocations).context("publishing the state")?;
        // Whom this state wakes: see `RunConfig::state_wakes` (an overdue state after a
        // stall wakes nobody; the supervisor only when the state is late).
        if waiter.notifies() {
            let w = cfg.state_wakes(deadline_ns, state.publish_ns, k == periods);
            if w.controllers {
                let _ = wake_controllers.notify();
            }
            if w.supervisor {
                let _ = wake_supervisor.notify();
            }
        }
        if let Some(d) = diverged {
            counters.diverged_at_period = Some(k);
            divergence = Some(d);
            break;
        }
        if k == periods {
            break;
        }

        let until = if realtime {
            start.start_ns + (k + 1) * period_ns
        } else {
            now_ns() + LOCKSTEP_WATCHDOG.as_nanos() as u64
        };
        let got = wait_for(&|c| c.kind() == Some(PlantKind::Apply) && c.seq == k, until)?;
        last_flags = 0;
        // On time only if read before the deadline (realtime); a late one is a miss and
        // is not applied: the input of the period it answered has already been held.
        let got = match got {
            Some((_, recv_ns)) if realtime && !on_time(recv_ns, until) => {
                counters.late_commands += 1;
                // Stamped all the same: the loop's latency of a missed period is its
                // command's real (late) receipt.
                cmd_recv_ns = recv_ns;
                None
            }
            other => other,
        };
        match got {
            Some((c, recv_ns)) => {
                cmd_recv_ns = recv_ns;
                consecutive_misses = 0;
                for j in 0..n {
                    let (v, g) = guard_input(c.values[j], applied[j], limits[j]);
                    applied[j] = v;
                    match g {
                        Guard::Passed => {}
                        Guard::Clamped => counters.clamped_inputs += 1,
                        Guard::Refused => counters.refused_inputs += 1,
                    }
                }
                applied_seq = k;
            }
            None if signals::termination_requested() => break,
            None if !realtime => bail!(
                "lockstep: no command for period {k} within {LOCKSTEP_WATCHDOG:?}; the supervisor or a controller stopped answering"
            ),
            None => {
                counters.deadline_misses += 1;
                consecutive_misses += 1;
                last_flags |= STATE_MISSED;
                if consecutive_misses >= cfg.miss_limit {
                    if consecutive_misses == cfg.miss_limit {
                        counters.watchdog_trips += 1;
                        counters.last_watchdog_trip_period = Some(k);
                        ipc_types::alarm!(
                            "plant: watchdog: {consecutive_misses} consecutive deadline misses at period {k}; applying 0 until commands return"
                        );
                    }
                    applied = JVec::zeros();
                    counters.fault_periods += 1;
                    last_flags |= STATE_FAULT;
                    // With the motors at 0 V, check (one syscall, fault path only)
                    // whether the supervisor is gone; if so there is no one to answer.
                    // SAFETY: getppid has no memory effects.
                    if std::os::unix::process::parent_id() != parent {
                        ipc_types::alarm!("plant: the supervisor is gone (period {k}); the motors are at 0 V; exiting");
                        counters.supervisor_lost = true;
                        counters.supervisor_lost_at_period = Some(k);
                        break;
                    }
                }
            }
        }
        model.step(
            &mut x,
            cfg.time_of(k),
            cfg.period_s(),
            cfg.substeps,
            &applied,
        );
        counters.periods += 1;
    }
    let total = ipc_types::os::alloc::allocations().saturating_sub(allocations_at_start);
    counters.loop_allocations = total - loan_allocations.min(total);
    counters.iceoryx2_loan_allocations = loan_allocations;
    if let (Some(d), Some(k)) = (divergence, counters.diverged_at_period) {
        ipc_types::alarm!("plant: FAULT: the state diverged at period {k}: {d}; stopped integrating (an unstable loop, or a step too long for the motors)");
    }
    // The supervisor must read the final state before this publisher goes away.
    if counters.supervisor_lost {
        counters.stale_commands = stale;
        counters.forged_commands = forged;
        // The supervisor died without removing its node: once the controllers (which
        // leave on its death too) are gone, remove what it left, so the run leaves
        // nothing in shared memory when this process drops its own ports.
        services::clean_up_after_the_dead(&node, run, Duration::from_secs(2));
        return Ok(counters);
    }
    let _ = wait_for(
        &|c| c.kind() == Some(PlantKind::Stop),
        now_ns() + HANDSHAKE_TIMEOUT.as_nanos() as u64,
    )?;
    counters.stale_commands = stale;
    counters.forged_commands = forged;
    Ok(counters)
}

#[cfg(test)]
mod tests {
    use super::on_time;

    #[test]
    fn the_last_stage_clamps_and_refuses_what_the_gate_should_have() {
        use super::{guard_input, Guard};
        assert_eq!(guard_input(3.0, 1.0, 40.0), (3.0, Guard::Passed));
        assert_eq!(guard_input(-40.0, 1.0, 40.0), (-40.0, Guard::Passed));
        assert_eq!(guard_input(1e300, 1.0, 40.0), (40.0, Guard::Clamped));
        assert_eq!(guard_input(-41.0, 1.0, 40.0), (-40.0, Guard::Clamped));
        assert_eq!(guard_input(f64::NAN, 1.5, 40.0), (1.5, Guard::Refused));
        assert_eq!(
            guard_input(f64::INFINITY, -2.0, 40.0),
            (-2.0, Guard::Refused)
        );
    }

    #[test]
    fn a_command_read_after_its_deadline_is_late_whatever_the_queue_held() {
        let due = 5_000_000;
        assert!(on_time(due - 1, due));
        assert!(on_time(due, due));
        assert!(!on_time(due + 1, due));
    }
}
