//! Between periods: the housekeeping (signals, children, requests), the watch on the
//! plant and on the shadows, strangers on the command service, and the telemetry.

use super::*;

impl Loop<'_> {
    /// Between periods: the counter snapshot, signals, children, requests, and the
    /// watch on the plant. Returns how the run ends, if it must.
    pub(super) fn housekeeping(&mut self) -> Option<LoopEnd> {
        self.send_progress();
        self.look_for_strangers();
        if signals::termination_requested() {
            return Some(LoopEnd::Interrupted(signals::signal()));
        }
        if let Err(e) = self.reap() {
            return Some(LoopEnd::Failed(e));
        }
        self.control();
        if self.sup.refresh_roster() {
            // A standby or spare that came or went is an event, not the steady state:
            // the publish connects the roster to the newcomers' subscribers here, in
            // housekeeping once the period's command is out, and what that allocates is
            // counted apart.
            let before = edrm_os::alloc::allocations();
            let sent = self.send_roster(&mut 0);
            self.event_allocations += edrm_os::alloc::allocations() - before;
            if let Err(e) = sent {
                return Some(LoopEnd::Failed(e));
            }
        }
        let watch = Input::Watch {
            seq: self.expected.saturating_sub(1),
            since_state: self.last_state_at.elapsed(),
        };
        if let Err(e) = self
            .sup
            .on(&mut self.kids, watch)
            .and_then(|acts| self.carry_out(acts))
        {
            return Some(LoopEnd::Failed(e));
        }
        if self.cfg.mode == ClockMode::Lockstep && self.last_state_at.elapsed() > LOCKSTEP_STALL {
            return Some(LoopEnd::Failed(anyhow::anyhow!(
                "lockstep loop stalled: no state for {LOCKSTEP_STALL:?}"
            )));
        }
        self.watch_plant().map(LoopEnd::Failed)
    }

    /// Realtime: the plant is watched too. Silent for `miss_limit` periods, and still
    /// silent at the next check (so a stall of the whole machine, after which the plant
    /// catches up at once, is not mistaken for it): the run ends with a fault, which
    /// stops the controllers.
    pub(super) fn watch_plant(&mut self) -> Option<anyhow::Error> {
        let silence = self.last_state_at.elapsed();
        let limit =
            Duration::from_nanos(self.cfg.miss_limit_periods() as u64 * self.cfg.period_ns())
                .max(HOUSEKEEPING);
        if self.cfg.mode != ClockMode::Realtime || silence <= limit {
            self.plant_silent_at = None;
            return None;
        }
        if self.plant_silent_at != Some(self.expected) {
            self.plant_silent_at = Some(self.expected);
            return None;
        }
        Some(anyhow::anyhow!(
            "the plant published no state for {:.0} ms ({} periods; --miss-limit {}) after state {}: it is stopped or hung; stopping the controllers; see {}/plant.log",
            silence.as_secs_f64() * 1e3,
            silence.as_nanos() as u64 / self.cfg.period_ns(),
            self.cfg.miss_limit_periods(),
            self.expected.saturating_sub(1),
            self.out.display()
        ))
    }

    /// A process not of this stack that opened a port on the command service is an
    /// event the moment it is seen (checked when the number of ports changes).
    pub(super) fn look_for_strangers(&mut self) {
        let seq = self.expected.saturating_sub(1);
        for s in self.strangers.scan(&self.ports.cmd_svc, seq) {
            let tags = wire::messages::EventTags {
                joint: None,
                tags: vec![(
                    wire::messages::EventKind::Stranger,
                    format!("pid {}", s.pid),
                )],
            };
            self.sup.declare(Severity::Security, tags, format!(
                "SECURITY: {} opened a {} on the run's command service at state {seq}; it is not part of this stack (its commands cannot move a joint: they fail authentication; see RELIABILITY.md for keeping other processes out)",
                s.describe(),
                s.ports
            ));
        }
    }

    /// A snapshot of the counters for `progress.json` (copies into fixed arrays).
    pub(super) fn send_progress(&mut self) {
        if !self.stream.progress_due() {
            return;
        }
        let n = self.cfg.joints().min(edrm_config::MAX_JOINTS);
        let copy = |v: &[u64]| {
            let mut a = [0u64; edrm_config::MAX_JOINTS];
            let m = v.len().min(n);
            a[..m].copy_from_slice(&v[..m]);
            a
        };
        let rc = &self.sup.roles().counters;
        let p = Progress {
            joints: n,
            periods_planned: self.cfg.periods(),
            periods_recorded: self.recorded,
            deadline_misses: self.deadline_misses,
            late_commands: self.late_commands,
            lost_states: self.lost_states,
            watchdog_fault_states: self.fault_states,
            rejected_commands: self.sup.gate().counters().rejected_total(),
            plant_guard: self.plant_guard,
            clamped_samples: copy(self.sup.limiter().clamped(n)),
            controller_deaths: copy(&rc.controller_deaths),
            liveness_failures: copy(&rc.liveness_failures),
            failovers: copy(&rc.failovers),
            held_periods: copy(&rc.held_periods),
            fallback_periods: copy(&rc.fallback_periods),
            swaps: rc.swaps.len() as u64,
            mode: mode_code(self.cfg.mode),
            rate_hz: self.cfg.rate_hz as f64,
            miss_bursts: self.bursts.bursts,
            longest_miss_burst: self.bursts.longest,
            refused_swaps: rc.refused_swaps.len() as u64,
            events: rc.events.len() as u64,
            samples_dropped: self.tap.dropped,
            roles: self.joint_telemetry(),
            last_swap: rc
                .swaps
                .last()
                .map_or(SwapTelemetry::default(), swap_telemetry),
            spares_ready: self.sup.roles().spares().filter(|s| s.1).count() as u32,
            spares: self.sup.roles().spares().count() as u32,
        };
        self.stream.push_progress(p);
    }

    /// Per joint: who drives it and its counters (allocation-free).
    pub(super) fn joint_telemetry(&self) -> [JointTelemetry; edrm_config::MAX_JOINTS] {
        let mut out = [JointTelemetry::default(); edrm_config::MAX_JOINTS];
        let g = self.sup.gate().counters();
        let rc = &self.sup.roles().counters;
        let clamped = self.sup.limiter().clamped(self.cfg.joints());
        let pid = |name: &str| self.kids.info(name).map_or(0, |i| i.pid);
        for (j, t) in out.iter_mut().enumerate().take(self.cfg.joints()) {
            let v = self.sup.roles().joint_view(j);
            if let Some((name, id, law)) = v.active {
                (t.active_instance, t.active_law, t.active_pid) = (id, law.code(), pid(name));
                set_law_name(&mut t.active_law_name, law.name());
            }
            if let Some((name, id, law, standby)) = v.shadow {
                (t.shadow_instance, t.shadow_law, t.shadow_pid) = (id, law.code(), pid(name));
                set_law_name(&mut t.shadow_law_name, law.name());
                t.shadow_kind = if standby {
                    ShadowKind::Standby
                } else {
                    ShadowKind::Replacement
                }
                .code();
            }
            t.accepted = g.accepted[j];
            t.late_answers = g.held_late[j];
            t.rejected = g.rejected_of(j);
            t.clamped = clamped[j];
            t.deaths = rc.controller_deaths[j];
            t.liveness_failures = rc.liveness_failures[j];
            t.failovers = rc.failovers[j];
        }
        out
    }

    pub(super) fn reap(&mut self) -> anyhow::Result<()> {
        // iceoryx2 hands the roster's history to subscribers that joined since the last
        // send only when the publisher updates its connections.
        if self.sup.roles().has_shadow() {
            let _ = self.ports.roster.update_connections();
        }
        // A child's exit is an event, not the steady state: what handling it allocates
        // (the exit record, the walk of /proc for what it left behind) is counted apart
        // — the children exit at the end of a run, which a loaded machine can let this
        // loop see before its own end. Nothing is allocated when no child exited.
        let before = edrm_os::alloc::allocations();
        let exits = self.kids.reap();
        self.event_allocations += edrm_os::alloc::allocations() - before;
        for exit in exits {
            if exit.name == "plant" {
                bail!("{exit} while the run was going (period {}); stopping the stack safely; see {}/plant.log", self.expected, self.out.display());
            }
            let mut status = exit.status_text();
            if exit.status.success() {
                // Controllers exit 0 only after the plant's final state, which this loop
                // may not have read yet: read it first. Before the end of the run an
                // exit is a death, whatever its status.
                self.drain_states()?;
                if self.finished {
                    continue;
                }
                status = format!("{status} before the end of the run");
            }
            let exited = Input::Exited {
                name: &exit.name,
                status: &status,
                seq: self.expected.saturating_sub(1),
            };
            let acts = self.sup.on(&mut self.kids, exited)?;
            self.carry_out(acts)?;
        }
        Ok(())
    }
}

/// The last swap `s` for the telemetry (allocation-free: fixed fields).
fn swap_telemetry(s: &supervision::roles::records::SwapRecord) -> SwapTelemetry {
    let mut t = SwapTelemetry {
        done: 1,
        joint: s.joint as u32,
        from_law: s.from_law.as_ref().map_or(0, LawId::code),
        to_law: s.to_law.code(),
        requested_seq: s.requested_seq,
        active_from_seq: s.active_from_seq,
        request_to_active_ms: s.request_to_active_ms,
        warm_up_max_bump_v: s.warm_up_max_bump_v,
        from_spare: u32::from(s.from_spare),
        first_answer_ms: s.first_answer_ms,
        vetted_ms: s.vetted_ms,
        ..SwapTelemetry::default()
    };
    if let Some(from) = &s.from_law {
        set_law_name(&mut t.from_law_name, from.name());
    }
    set_law_name(&mut t.to_law_name, s.to_law.name());
    t
}
