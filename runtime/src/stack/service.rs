//! The loop's side of the control service (`supervisor status` and `supervisor swap`),
//! between periods (housekeeping, never while a period's commands are being gathered in
//! realtime): the requests come from the control desk ([`super::desk`], a thread off the
//! loop, which owns the service), a swap or a prepare is answered when the decision
//! machine says it ended (`supervision::requests`), in the words this file gives each
//! outcome, and a `status` gets a copy of the counters that the desk formats.

use super::desk::{Asked, Link, Told};
use super::run::Loop;
use edrm_config::config::{LawId, LawKind, ValidConfig};
use edrm_os::clock::now_ns;
use edrm_os::fs::is_executable;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervision::machine::Input;
use supervision::requests::{Answer, PrepareOutcome, SwapOutcome, SWAP_TIMEOUT};
use supervision::spec::ControllerSpec;
use wire::messages::*;
use wire::status_report::{ControllerRow, LastSwap, SpareRow, StatusReport, Unattended};

/// Requests of one housekeeping are answered until 1/this of a period has gone on them
/// (at least one is answered); the rest wait for the next housekeeping.
const CONTROL_BUDGET_PER_PERIOD: u64 = 5;

/// Why `--gains spec` for `law` cannot run, if it cannot: the rules of a run's start
/// (names, numbers, ranges and magnitude bounds, the paper's stability conditions), so a
/// swap can never bring gains a run would have refused.
fn gains_refusal(cfg: &ValidConfig, joint: usize, law: LawKind, spec: &str) -> Option<String> {
    if spec.trim().is_empty() {
        return None;
    }
    let checked = controller::law::with_gains(cfg, joint, law, spec)
        .and_then(|valid| controller::law::check(&valid).map_err(|e| e.to_string()));
    checked.err().map(|e| format!("--gains {spec:?}: {e}"))
}

/// A swap request, read from the wire.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SwapAsk {
    joint: usize,
    pub(super) law: Option<LawId>,
    pub(super) exe: String,
    gains: String,
    /// A `--prepare N` (keep N warm spares of `exe`) rather than a swap
    pub(super) prepare: Option<usize>,
}

impl SwapAsk {
    /// The request's law: by its name when it has one (an external law), else by its
    /// built-in code; none when neither names a per-joint voltage law. `None` overall
    /// when the name is not UTF-8.
    fn law(c: &ControlRequest) -> Option<Option<LawId>> {
        if c.law_name_len == 0 {
            return Some(law_from_code(c.law).map(LawId::from));
        }
        let name = read_text_exact(&c.law_name, c.law_name_len)?;
        Some(LawId::parse(&name).ok())
    }

    /// The request's fields, if its texts fit their fields and are UTF-8 (the joint and
    /// law are judged by [`Loop::refusal`]).
    pub(super) fn read(c: &ControlRequest) -> Option<SwapAsk> {
        let prepare = (c.kind == ControlKind::Prepare.code()).then_some(c.joint as usize);
        Some(SwapAsk {
            joint: if prepare.is_some() {
                0
            } else {
                c.joint as usize
            },
            law: Self::law(c)?,
            exe: read_text_exact(&c.exec, c.exec_len)?,
            gains: read_text_exact(&c.gains, c.gains_len)?,
            prepare,
        })
    }
}

impl Loop<'_> {
    /// Requests from `supervisor swap` / `status` (through the desk), and the swaps
    /// they started.
    ///
    /// What this costs the loop is bounded: the desk connects the clients and formats
    /// the answers; here every `status` the desk holds is answered from one copy of the
    /// counters, and once a fifth of a period has gone on swap requests the rest wait,
    /// queued, for the next housekeeping (issue 36 #12: 50 parallel `status` clients
    /// tripped the plant's watchdog).
    pub(super) fn control(&mut self) {
        let t0 = Instant::now();
        let budget = Duration::from_nanos(self.cfg.period_ns() / CONTROL_BUDGET_PER_PERIOD);
        if self.desk.status_wanted() {
            let status = Box::new(self.status());
            self.desk.tell(Told::Status(status));
        }
        let mut answered = 0u32;
        while answered == 0 || t0.elapsed() < budget {
            let Some(Asked { id, ask }) = self.desk.next() else {
                break;
            };
            answered += 1;
            match ask {
                Some(ask) if ask.prepare.is_some() => self.start_prepare(ask, id),
                Some(ask) => self.start_swap(ask, id),
                None => {
                    let why = "a text field of the request is longer than its field or not UTF-8";
                    self.sup.declare(
                        Severity::Warning,
                        EventTags::default(),
                        format!("swap request refused: {why}"),
                    );
                    self.desk.tell(Told::Answer {
                        id,
                        ok: false,
                        text: format!("refused: {why}; the current controller stays in charge"),
                    });
                }
            }
        }
        self.answer_finished_swaps();
    }

    /// The run ended: the desk answers the swaps still in progress (and every request
    /// after them) itself.
    pub(super) fn answer_pending_at_end(&mut self) {
        self.sup.requests_mut().clear();
        self.desk.ended();
    }

    /// The last swap with its timeline, for [`Self::status`].
    fn last_swap(&self) -> Option<LastSwap> {
        let ms = |v: f64| (v * 10.0).round() / 10.0;
        self.sup.roles().counters.swaps.last().map(|s| LastSwap {
            joint: s.joint,
            to_law: s.to_law.name().to_string(),
            at_state: s.active_from_seq,
            from_spare: s.from_spare,
            first_answer_ms: ms(s.first_answer_ms),
            vetted_ms: ms(s.vetted_ms),
            request_to_active_ms: ms(s.request_to_active_ms),
            old_gone_ms: s.old_gone_ms.map(ms),
        })
    }

    /// Child `name`'s uptime [s, one decimal], if it runs.
    fn uptime_s(&self, name: &str) -> Option<f64> {
        self.kids
            .info(name)
            .and_then(|i| i.started)
            .map(|t| (t.elapsed().as_secs_f64() * 10.0).round() / 10.0)
    }

    /// Child `name`'s pid, if it runs.
    fn pid(&self, name: &str) -> Option<u32> {
        self.kids.info(name).map(|i| i.pid)
    }

    /// The status's rows: the controller processes, the joints without one, the spares.
    fn status_rows(&self) -> (Vec<ControllerRow>, Vec<Unattended>, Vec<SpareRow>) {
        let controllers = self
            .sup
            .roles()
            .controllers()
            .into_iter()
            .map(|(joint, name, law, role)| ControllerRow {
                joint,
                name: name.to_string(),
                law: law.name().to_string(),
                role,
                pid: self.pid(name),
                uptime_s: self.uptime_s(name),
            })
            .collect();
        let c = &self.sup.roles().counters;
        let without_controller = self
            .sup
            .roles()
            .unattended()
            .into_iter()
            .map(|(joint, driven_by)| Unattended {
                joint,
                driven_by,
                fallback: self.cfg.failover.fallback,
                held_periods: c.held_periods[joint],
                fallback_periods: c.fallback_periods[joint],
            })
            .collect();
        let spares = self
            .sup
            .roles()
            .spares()
            .zip(self.sup.roles().spare_executables())
            .map(|((name, ready), exe)| SpareRow {
                name: name.to_string(),
                ready,
                pid: self.pid(name),
                exe: exe.map(Path::to_path_buf),
            })
            .collect();
        (controllers, without_controller, spares)
    }

    /// What `supervisor status` answers: a copy of the counters (the desk formats it).
    fn status(&self) -> StatusReport {
        let g = self.sup.gate().counters();
        let c = &self.sup.roles().counters;
        let (controllers, without_controller, spares) = self.status_rows();
        // The run is as old as its plant.
        let run_uptime = self.uptime_s("plant");
        let faults = c.fault_events as usize;
        StatusReport {
            run_id: self.cfg.run_id.clone(),
            mode: self.cfg.mode,
            rate_hz: self.cfg.rate_hz,
            joints: self.cfg.joints(),
            // The laws in charge now (after swaps that changed them).
            laws: super::finish::laws_at_end(self.cfg, &c.swaps)
                .unwrap_or_else(|| self.cfg.laws_name()),
            uptime_s: run_uptime,
            started_unix_s: run_uptime.map(|up| {
                let now = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0.0, |d| d.as_secs_f64());
                (now - up).round()
            }),
            state: self.expected.saturating_sub(1),
            periods: self.cfg.periods(),
            deadline_misses: self.deadline_misses,
            lost_states: self.lost_states,
            rejected_commands: g.rejected_total(),
            clamped_samples: self.sup.limiter().clamped(self.cfg.joints()).to_vec(),
            answers: g.accepted.clone(),
            late_answers: g.held_late.clone(),
            controllers,
            controllers_left_out: false,
            without_controller,
            spares,
            plant_pid: self.pid("plant"),
            swaps: c.swaps.len(),
            last_swap: self.last_swap(),
            failovers: c.failovers.clone(),
            strangers: self.strangers.seen.len(),
            verdict_so_far: match faults {
                0 => "clean so far".to_string(),
                n => format!("{n} faults so far (see the events)"),
            },
        }
    }

    /// Why a swap cannot start, if it cannot.
    fn refusal(&self, ask: &SwapAsk) -> Option<String> {
        let j = ask.joint;
        if j >= self.cfg.joints() {
            Some(format!(
                "joint {j} does not exist: the arm has joints 0 to {}",
                self.cfg.joints() - 1
            ))
        } else if !ask.law.as_ref().is_some_and(LawId::is_voltage_law) || !self.cfg.voltage_input()
        {
            Some("only per-joint voltage controllers (pbvc1, pbvc2, or an external law with --exec) can be swapped".to_string())
        } else if ask.exe.is_empty() && ask.law.as_ref().is_some_and(|l| l.builtin().is_none()) {
            Some(format!(
                "law {} is not built into the stack: give its controller's executable (--exec)",
                ask.law.as_ref().map_or("?", LawId::name)
            ))
        } else if !ask.exe.is_empty() && !Path::new(&ask.exe).is_absolute() {
            // The supervisor's current directory is not the client's, and PATH is not
            // searched: the path checked is the path run.
            Some(format!("--exec {}: not an absolute path", ask.exe))
        } else if !ask.exe.is_empty() && !is_executable(Path::new(&ask.exe)) {
            Some(format!("--exec {}: not an executable file", ask.exe))
        } else if let Some(other) = ask
            .law
            .as_ref()
            .and_then(|l| self.sup.roles().code_collision(l))
        {
            Some(format!(
                "law {} has the wire code of law {other}, which runs in this stack (their names' hashes collide): rename one",
                ask.law.as_ref().map_or("?", LawId::name)
            ))
        } else if self.sup.requests().swap_pending(j) {
            Some(format!("joint {j} already has a swap in progress"))
        } else {
            // An external law's gains are checked by its own process against its
            // description (and by `supervisor swap` before it asks).
            ask.law
                .as_ref()
                .and_then(LawId::builtin)
                .and_then(|law| gains_refusal(self.cfg, j, law, &ask.gains))
        }
    }

    /// Starts the new controller of a swap request as a shadow, or refuses; a swap that
    /// cannot start (its process does not spawn) is answered as failed and the run goes
    /// on with the current controller.
    fn start_swap(&mut self, ask: SwapAsk, id: u64) {
        let refuse = |desk: &mut Link, why: &str| {
            desk.tell(Told::Answer {
                id,
                ok: false,
                text: format!("refused: {why}; the current controller stays in charge"),
            })
        };
        if let Some(why) = self.refusal(&ask) {
            // Refused before anything started: an event too, for whoever audits the
            // run (the client has its answer).
            self.sup.declare(
                Severity::Warning,
                wire::messages::EventTags::joint(
                    ask.joint,
                    &[(wire::messages::EventKind::Refused, "")],
                ),
                format!(
                    "joint {}: swap request refused: {why}; the current controller stays in charge",
                    ask.joint
                ),
            );
            return refuse(&mut self.desk, &why);
        }
        let Some(law) = ask.law.clone() else {
            return;
        };
        let seq = self.expected.saturating_sub(1);
        let exe_path = (!ask.exe.is_empty()).then(|| PathBuf::from(&ask.exe));
        let asked = Input::SwapRequested {
            joint: ask.joint,
            law: &law,
            seq,
            exe: exe_path.as_deref(),
            gains: (!ask.gains.is_empty()).then_some(ask.gains.as_str()),
        };
        let swap = match self.sup.on(&mut self.kids, asked) {
            Ok(acts) => acts.swap,
            Err(e) => Some(Err(format!("{e:#}"))),
        };
        match swap.unwrap_or_else(|| Err("the request reached no decision".into())) {
            Ok(instance) => self
                .sup
                .requests_mut()
                .swap_started(id, ask.joint, instance, now_ns()),
            Err(e) => refuse(
                &mut self.desk,
                &format!("the new controller could not start ({e})"),
            ),
        }
    }

    /// Why warm spares of the executable cannot be kept as `ask` (a prepare) asks, if
    /// they cannot (its description, `"spares": true` and its law, was checked by the
    /// desk).
    fn prepare_refusal(&self, ask: &SwapAsk, count: usize) -> Option<String> {
        let exe = Path::new(&ask.exe);
        if !ask.law.as_ref().is_some_and(LawId::is_voltage_law) || !self.cfg.voltage_input() {
            Some("only per-joint voltage controllers (pbvc1, pbvc2, or an external law) have warm spares".to_string())
        } else if ask.exe.is_empty() || !exe.is_absolute() {
            Some(format!("--exec {:?}: not an absolute path", ask.exe))
        } else if !is_executable(exe) {
            Some(format!("--exec {}: not an executable file", ask.exe))
        } else if let Some(other) = ask
            .law
            .as_ref()
            .and_then(|l| self.sup.roles().code_collision(l))
        {
            Some(format!(
                "law {} has the wire code of law {other}, which runs in this stack (their names' hashes collide): rename one",
                ask.law.as_ref().map_or("?", LawId::name)
            ))
        } else if self.sup.requests().prepare_pending(exe) {
            Some(format!("a --prepare of {} is in progress", ask.exe))
        } else {
            self.sup
                .roles()
                .spares_refusal(exe, ask.law.as_ref()?, count)
        }
    }

    /// Keeps `N` warm spares of a prepare's executable (started by the next
    /// housekeeping that has no swap in progress, as every spare is), or refuses.
    fn start_prepare(&mut self, ask: SwapAsk, id: u64) {
        let count = ask.prepare.unwrap_or(0);
        if let Some(why) = self.prepare_refusal(&ask, count) {
            self.sup.declare(
                Severity::Warning,
                EventTags::default(),
                format!(
                    "--prepare of {} refused: {why}; nothing was changed",
                    ask.exe
                ),
            );
            return self.desk.tell(Told::Answer {
                id,
                ok: false,
                text: format!("refused: {why}; nothing was changed"),
            });
        }
        let (Some(law), exe) = (ask.law, PathBuf::from(&ask.exe)) else {
            return;
        };
        let prepare = Input::Prepare {
            exe: &exe,
            law: &law,
            count,
        };
        // Keeping spares starts nothing and asks nothing of a process here.
        let _ = self.sup.on(&mut self.kids, prepare);
        self.sup
            .requests_mut()
            .prepare_started(id, &exe, &law, count, now_ns());
    }

    /// Answers the swaps and prepares the decision machine says ended.
    fn answer_finished_swaps(&mut self) {
        for a in self.sup.answer_requests(&mut self.kids, now_ns()) {
            let (id, ok, text) = match a {
                Answer::Prepare {
                    id,
                    exe,
                    law,
                    count,
                    ready,
                    waited_ms,
                    outcome,
                } => {
                    let ok = outcome == PrepareOutcome::Ready;
                    (
                        id,
                        ok,
                        prepare_words(&exe, &law, (ready, count), waited_ms, outcome),
                    )
                }
                Answer::Swap {
                    id,
                    joint,
                    instance,
                    outcome,
                } => {
                    let ok = matches!(outcome, SwapOutcome::InCharge(_));
                    (id, ok, self.swap_words(joint, instance, outcome))
                }
            };
            self.desk.tell(Told::Answer { id, ok, text });
        }
    }

    /// Why the new controller `instance` of `joint` exited before it was ready: its
    /// log's last line, and the strangers on the command service.
    fn exited_before_ready(&self, joint: usize, instance: u64) -> String {
        let log = ControllerSpec::log_of(
            &self.out,
            &ControllerSpec::shadow_name(instance, joint, supervision::roles::REPLACEMENT_TAG),
        );
        let last =
            crate::trace::last_line(&log).unwrap_or_else(|| "it wrote nothing to its log".into());
        let strangers = match self.strangers.describe() {
            d if d.is_empty() => String::new(),
            d => {
                format!("; processes not of this stack hold ports on the command service: {d}")
            }
        };
        format!(
            "joint {joint}: the new controller (instance {instance}) exited before it was ready: {last} ({}){strangers}; the old controller stays in charge",
            log.display()
        )
    }

    /// The answer to swap `instance` of `joint`, as its client reads it.
    fn swap_words(&self, joint: usize, instance: u64, outcome: SwapOutcome) -> String {
        match outcome {
            SwapOutcome::InCharge(rec) => in_charge(&rec, joint, instance),
            SwapOutcome::Refused(why) => format!(
                "joint {joint}: the new controller (instance {instance}) was refused: {why}; the old controller stays in charge"
            ),
            SwapOutcome::ExitedBeforeReady => self.exited_before_ready(joint, instance),
            SwapOutcome::TimedOut => format!(
                "joint {joint}: the new controller (instance {instance}) was not ready within {SWAP_TIMEOUT:?}; the old controller stays in charge"
            ),
        }
    }
}

/// The answer to a prepare of `exe` (`law`), `ready` of `count` spares ready.
fn prepare_words(
    exe: &Path,
    law: &LawId,
    (ready, count): (usize, usize),
    waited_ms: f64,
    outcome: PrepareOutcome,
) -> String {
    let exe = exe.display();
    match outcome {
        PrepareOutcome::Ready => format!(
            "{ready} warm spare{} of {exe} (law {}) ready, {waited_ms:.1} ms after the request; `supervisor swap --joint J --exec {exe}` takes one",
            if ready == 1 { "" } else { "s" },
            law.name(),
        ),
        PrepareOutcome::CouldNotStart { wanted } => format!(
            "spares of {exe} could not start ({ready} ready; the run now keeps {wanted}): see events.log and their logs"
        ),
        PrepareOutcome::TimedOut => format!(
            "{ready} of {count} spares of {exe} ready within {SWAP_TIMEOUT:?}; the run keeps starting them (see `supervisor status`)"
        ),
    }
}

/// The answer to a swap that took charge (`rec`).
fn in_charge(rec: &supervision::roles::records::SwapRecord, joint: usize, instance: u64) -> String {
    format!(
        "joint {joint}: instance {instance} ({}) in charge from state {}, {:.1} ms after the request ({}: first answer {:.1} ms, vetted {:.1} ms); bump over its warm-up {:.4} V against the bound {:.4} V; {}",
        rec.to_law.name(), rec.active_from_seq, rec.request_to_active_ms,
        if rec.from_spare { "a warm spare" } else { "a new process" },
        rec.first_answer_ms, rec.vetted_ms, rec.warm_up_max_bump_v, rec.bump_bound_v,
        match rec.from_instance {
            Some(old) => format!("the old controller (instance {old}) was retired"),
            None => "the joint had no controller in charge (it was on the fallback)".into(),
        }
    )
}

#[cfg(test)]
mod properties {
    //! Whatever bytes a control request holds, reading it never panics and never
    //! truncates; whatever `--gains` text a swap brings, the supervisor either refuses it
    //! or it passes every rule of a run's start.
    use super::*;
    use edrm_config::config::{RunConfig, Scenario};
    use proptest::prelude::*;

    fn field() -> impl Strategy<Value = (Vec<u8>, u32)> {
        (
            prop_oneof![
                proptest::collection::vec(any::<u8>(), 0..=256),
                "[ -~]{0,256}".prop_map(String::into_bytes),
                "\\PC{0,80}".prop_map(String::into_bytes),
            ],
            prop_oneof![0u32..=300, any::<u32>()],
        )
    }

    fn fill(bytes: &[u8]) -> [u8; 256] {
        let mut f = [0u8; 256];
        let n = bytes.len().min(256);
        f[..n].copy_from_slice(&bytes[..n]);
        f
    }

    /// `--gains` texts: real names with arbitrary numbers, and arbitrary text.
    fn gains_text() -> impl Strategy<Value = String> {
        let name = prop_oneof![
            Just("k"),
            Just("gamma"),
            Just("k1"),
            Just("k2"),
            Just("k3"),
            Just("psi"),
            Just("x")
        ];
        let value = prop_oneof![
            any::<f64>().prop_map(|v| v.to_string()),
            (-1e4f64..1e4).prop_map(|v| v.to_string()),
            Just("nan".to_string()),
            Just("-inf".to_string()),
            "[0-9eE.+-]{0,12}",
        ];
        prop_oneof![
            proptest::collection::vec((name, value), 0..6).prop_map(|items| items
                .into_iter()
                .map(|(n, v)| format!("{n}={v}"))
                .collect::<Vec<_>>()
                .join(",")),
            "\\PC{0,60}",
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(supervision::fuzz_cases(256)))]

        #[test]
        fn a_request_is_read_whole_or_refused(
            (exec, exec_len) in field(),
            (gains, gains_len) in field(),
            joint in any::<u32>(),
            law in any::<u32>(),
        ) {
            let c = ControlRequest {
                kind: ControlKind::Swap.code(),
                joint,
                law,
                law_name_len: 0,
                law_name: [0; edrm_config::config::MAX_LAW_NAME],
                exec_len,
                exec: fill(&exec),
                gains_len,
                gains: fill(&gains),
            };
            fn whole(f: &[u8; 256], len: u32) -> Option<&str> {
                (len as usize <= 256).then(|| std::str::from_utf8(&f[..len as usize]).ok()).flatten()
            }
            match SwapAsk::read(&c) {
                Some(ask) => {
                    prop_assert_eq!(Some(ask.exe.as_str()), whole(&c.exec, exec_len));
                    prop_assert_eq!(Some(ask.gains.as_str()), whole(&c.gains, gains_len));
                    prop_assert_eq!(ask.joint, joint as usize);
                    if let Some(l) = ask.law {
                        prop_assert!(l.builtin().is_some() && l.code() == law);
                    }
                }
                None => prop_assert!(
                    whole(&c.exec, exec_len).is_none() || whole(&c.gains, gains_len).is_none()
                ),
            }
        }

        #[test]
        fn swap_gains_are_refused_or_pass_every_rule_of_a_start(
            spec in gains_text(),
            pbvc2 in any::<bool>(),
            tracking in any::<bool>(),
        ) {
            let scenario = if tracking { Scenario::Tracking } else { Scenario::Regulation };
            let law = if pbvc2 { LawKind::Pbvc2 } else { LawKind::Pbvc1 };
            let cfg = RunConfig::paper(scenario, LawKind::Pbvc1).into_valid().unwrap();
            if gains_refusal(&cfg, 1, law, &spec).is_none() {
                let mut changed = cfg.clone().into_inner();
                changed.joints[1].law = law.into();
                controller::law::override_gains(&mut changed.joints[1].gains, law, &spec).unwrap();
                let valid = changed.into_valid().unwrap();
                prop_assert!(controller::law::check(&valid).is_ok());
                let g = &valid.joints[1].gains;
                for (s, v) in g.of(LawKind::Pbvc1).chain(g.of(LawKind::Pbvc2)) {
                    if s.bound == edrm_config::params::GainBound::Feedback {
                        prop_assert!(v > 0.0 && v <= valid.v_max_v / 1e-3, "{spec}: {v}");
                    } else {
                        prop_assert!((1e-6..=1e6).contains(&v), "{spec}: {v}");
                    }
                }
            }
        }
    }
}
