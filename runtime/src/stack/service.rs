//! The control service of a running stack: `supervisor status` and `supervisor swap`
//! requests, answered between periods (housekeeping, never while a period's commands
//! are being gathered in realtime). A swap is answered when its new controller is in
//! charge, when it fails, or after [`SWAP_TIMEOUT`].

use super::run::Loop;
use super::spec::ControllerSpec;
use anyhow::Context;
use ipc_types::config::{LawId, LawKind, ValidConfig};
use ipc_types::messages::*;
use ipc_types::services;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long a live swap may take before it is abandoned.
pub const SWAP_TIMEOUT: Duration = Duration::from_secs(15);

/// Requests of one housekeeping are answered until 1/this of a period has gone on them
/// (at least one is answered); the rest wait for the next housekeeping.
const CONTROL_BUDGET_PER_PERIOD: u64 = 5;

/// A request being answered.
pub(super) type Request =
    iceoryx2::active_request::ActiveRequest<services::Svc, ControlRequest, (), ControlResponse, ()>;

/// A `supervisor swap` request in progress.
pub(super) struct PendingSwap {
    joint: usize,
    instance: u64,
    started: Instant,
    request: Request,
}

impl PendingSwap {
    /// Answers it with a failure: the run is over.
    pub(super) fn run_ended(self) {
        respond(
            &self.request,
            false,
            self.started,
            "the run ended before the swap completed",
        );
    }
}

/// Sends the answer `text` (`ok` or not) to `req`.
fn respond(req: &Request, ok: bool, started: Instant, text: &str) {
    let mut r = ControlResponse {
        ok: ok as u32,
        len: 0,
        elapsed_us: started.elapsed().as_micros() as u64,
        text: [0; 3840],
    };
    r.len = write_text(&mut r.text, text);
    if let Ok(s) = req.loan_uninit() {
        let _ = s.write_payload(r).send();
    }
}

/// During the launch, before the loop runs: every request is answered at once as not
/// yet possible, so a client learns that the stack is starting (and a swap that it
/// changed nothing) instead of waiting for its own timeout. `since`: the launch's start.
pub(super) fn answer_while_starting(
    control: &super::ports::ControlServer,
    run_id: &str,
    since: Instant,
) -> anyhow::Result<()> {
    while let Some(req) = control.receive().context("receiving control requests")? {
        let started = Instant::now();
        let starting = format!(
            "run {run_id} is starting ({:.1} s so far: its processes are connecting)",
            since.elapsed().as_secs_f64()
        );
        let text = match ControlKind::from_code(req.kind) {
            Some(ControlKind::Swap) => {
                format!("refused: {starting}; nothing was changed; ask again once it runs")
            }
            _ => format!("{starting}; ask again in a moment"),
        };
        respond(&req, false, started, &text);
    }
    Ok(())
}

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

/// Room for the status text in a control response.
const STATUS_BYTES: usize = 3840;

/// A swap request, read from the wire.
#[derive(Debug, PartialEq)]
struct SwapAsk {
    joint: usize,
    law: Option<LawId>,
    exe: String,
    gains: String,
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
    fn read(c: &ControlRequest) -> Option<SwapAsk> {
        Some(SwapAsk {
            joint: c.joint as usize,
            law: Self::law(c)?,
            exe: read_text_exact(&c.exec, c.exec_len)?,
            gains: read_text_exact(&c.gains, c.gains_len)?,
        })
    }
}

impl Loop<'_> {
    /// Requests from `supervisor swap` / `status`, and the swaps they started.
    ///
    /// What this costs the loop is bounded: at most [`MAX_CONTROL_CLIENTS`] clients are
    /// connected at once (more wait for a slot), every `status` of one housekeeping is
    /// answered from one snapshot (built once), and once a fifth of a period has gone on
    /// requests the rest wait, queued, for the next housekeeping (issue 36 #12: 50
    /// parallel `status` clients tripped the plant's watchdog).
    ///
    /// [`MAX_CONTROL_CLIENTS`]: ipc_types::services::MAX_CONTROL_CLIENTS
    pub(super) fn control(&mut self) -> anyhow::Result<()> {
        let t0 = Instant::now();
        let budget = Duration::from_nanos(self.cfg.period_ns() / CONTROL_BUDGET_PER_PERIOD);
        let mut snapshot: Option<String> = None;
        let mut answered = 0u32;
        while answered == 0 || t0.elapsed() < budget {
            let Some(req) = self
                .ports
                .control
                .receive()
                .context("receiving control requests")?
            else {
                break;
            };
            answered += 1;
            let started = Instant::now();
            let c = *req;
            match ControlKind::from_code(c.kind) {
                Some(ControlKind::Status) => {
                    if snapshot.is_none() {
                        snapshot = Some(self.status_text()?);
                    }
                    respond(&req, true, started, snapshot.as_deref().unwrap_or_default());
                }
                Some(ControlKind::Swap) => match SwapAsk::read(&c) {
                    Some(ask) => self.start_swap(ask, req, started),
                    None => {
                        let why =
                            "a text field of the request is longer than its field or not UTF-8";
                        self.roles.log(format!("swap request refused: {why}"));
                        respond(
                            &req,
                            false,
                            started,
                            &format!("refused: {why}; the current controller stays in charge"),
                        )
                    }
                },
                None => respond(
                    &req,
                    false,
                    started,
                    &format!("unknown request kind {}", c.kind),
                ),
            }
        }
        self.answer_finished_swaps();
        Ok(())
    }

    /// The last swap with its timeline, and the warm spares, for [`Self::status`].
    fn swaps_and_spares(&self) -> (Option<serde_json::Value>, Vec<serde_json::Value>) {
        let ms = |v: f64| (v * 10.0).round() / 10.0;
        let last_swap = self.roles.counters.swaps.last().map(|s| {
            serde_json::json!({
                "joint": s.joint,
                "to_law": s.to_law.name(),
                "at_state": s.active_from_seq,
                "from_spare": s.from_spare,
                "first_answer_ms": ms(s.first_answer_ms),
                "vetted_ms": ms(s.vetted_ms),
                "request_to_active_ms": ms(s.request_to_active_ms),
                "old_gone_ms": s.old_gone_ms.map(ms),
            })
        });
        let spares: Vec<serde_json::Value> = self
            .roles
            .spares()
            .map(|(name, ready)| {
                serde_json::json!({
                    "name": name,
                    "ready": ready,
                    "pid": self.kids.info(name).map(|i| i.pid),
                })
            })
            .collect();
        (last_swap, spares)
    }

    /// [`Self::status`] as the answer's text: whole if it fits a response, else without
    /// the list of controllers (the counters still fit).
    fn status_text(&self) -> anyhow::Result<String> {
        let mut status = self.status();
        let mut text = serde_json::to_string(&status)?;
        if text.len() > STATUS_BYTES {
            status["controllers"] = serde_json::json!([]);
            status["controllers_left_out"] = serde_json::json!(true);
            text = serde_json::to_string(&status)?;
        }
        Ok(text)
    }

    /// What `supervisor status` answers (compact JSON; the client prints it as a table,
    /// or as it is with `--json`).
    fn status(&self) -> serde_json::Value {
        let g = self.gate.counters();
        let uptime = |name: &str| {
            self.kids
                .info(name)
                .and_then(|i| i.started)
                .map(|t| (t.elapsed().as_secs_f64() * 10.0).round() / 10.0)
        };
        let controllers: Vec<serde_json::Value> = self
            .roles
            .controllers()
            .into_iter()
            .map(|(j, name, law, role)| {
                serde_json::json!({
                    "joint": j,
                    "name": name,
                    "law": law.name(),
                    "role": role,
                    "pid": self.kids.info(name).map(|i| i.pid),
                    "uptime_s": uptime(name),
                })
            })
            .collect();
        let c = &self.roles.counters;
        let unattended: Vec<serde_json::Value> = self
            .roles
            .unattended()
            .into_iter()
            .map(|(j, by)| {
                serde_json::json!({
                    "joint": j,
                    "driven_by": by,
                    "fallback": self.cfg.failover.fallback,
                    "held_periods": c.held_periods[j],
                    "fallback_periods": c.fallback_periods[j],
                })
            })
            .collect();
        let (last_swap, spares) = self.swaps_and_spares();
        // The run is as old as its plant.
        let run_uptime = uptime("plant");
        serde_json::json!({
            "run_id": self.cfg.run_id,
            "mode": self.cfg.mode,
            "rate_hz": self.cfg.rate_hz,
            "joints": self.cfg.joints(),
            "laws": self.cfg.laws_name(),
            "uptime_s": run_uptime,
            "started_unix_s": run_uptime.map(|up| {
                let now = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0.0, |d| d.as_secs_f64());
                (now - up).round()
            }),
            "state": self.expected.saturating_sub(1),
            "periods": self.cfg.periods(),
            "deadline_misses": self.deadline_misses,
            "lost_states": self.lost_states,
            "rejected_commands": g.rejected_total(),
            "clamped_samples": self.limiter.clamped(self.cfg.joints()),
            "answers": g.accepted,
            "late_answers": g.held_late,
            "controllers": controllers,
            "without_controller": unattended,
            "spares": spares,
            "plant_pid": self.kids.info("plant").map(|i| i.pid),
            "swaps": self.roles.counters.swaps.len(),
            "last_swap": last_swap,
            "failovers": self.roles.counters.failovers,
            "strangers": self.strangers.seen.len(),
            "verdict_so_far": match self.roles.counters.events.iter().filter(|e| e.contains("FAULT")).count() {
                0 => "clean so far".to_string(),
                n => format!("{n} faults so far (see the events)"),
            },
        })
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
        } else if let Some(other) = ask.law.as_ref().and_then(|l| self.roles.code_collision(l)) {
            Some(format!(
                "law {} has the wire code of law {other}, which runs in this stack (their names' hashes collide): rename one",
                ask.law.as_ref().map_or("?", LawId::name)
            ))
        } else if self.pending_control.iter().any(|p| p.joint == j) {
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
    fn start_swap(&mut self, ask: SwapAsk, req: Request, started: Instant) {
        let refuse = |why: &str| {
            respond(
                &req,
                false,
                started,
                &format!("refused: {why}; the current controller stays in charge"),
            )
        };
        if let Some(why) = self.refusal(&ask) {
            // Refused before anything started: an event too, for whoever audits the
            // run (the client has its answer).
            self.roles.log(format!(
                "joint {}: swap request refused: {why}; the current controller stays in charge",
                ask.joint
            ));
            return refuse(&why);
        }
        let Some(law) = ask.law.clone() else {
            return;
        };
        let seq = self.expected.saturating_sub(1);
        let exe_path = (!ask.exe.is_empty()).then(|| PathBuf::from(&ask.exe));
        match self.roles.request_swap(
            &mut self.kids,
            &mut self.gate,
            ask.joint,
            law,
            seq,
            super::roles::REQUESTED.into(),
            exe_path.as_deref(),
            (!ask.gains.is_empty()).then_some(ask.gains.as_str()),
        ) {
            Ok(id) => self.pending_control.push(PendingSwap {
                joint: ask.joint,
                instance: id,
                started,
                request: req,
            }),
            Err(e) => refuse(&format!("the new controller could not start ({e:#})")),
        }
    }

    /// Answers the swaps that finished, failed or took too long.
    fn answer_finished_swaps(&mut self) {
        let mut k = 0;
        while k < self.pending_control.len() {
            match self.swap_outcome(k) {
                Some((ok, text)) => {
                    let p = self.pending_control.remove(k);
                    respond(&p.request, ok, p.started, &text);
                }
                None => k += 1,
            }
        }
    }

    /// The answer to pending swap `k`, once there is one.
    fn swap_outcome(&mut self, k: usize) -> Option<(bool, String)> {
        let p = &self.pending_control[k];
        let (joint, instance) = (p.joint, p.instance);
        if let Some(rec) = self
            .roles
            .counters
            .swaps
            .iter()
            .find(|s| s.to_instance == instance)
        {
            return Some((true, format!(
                "joint {joint}: instance {instance} ({}) in charge from state {}, {:.1} ms after the request ({}: first answer {:.1} ms, vetted {:.1} ms); bump over its warm-up {:.4} V against the bound {:.4} V; {}",
                rec.to_law.name(), rec.active_from_seq, rec.request_to_active_ms,
                if rec.from_spare { "a warm spare" } else { "a new process" },
                rec.first_answer_ms, rec.vetted_ms, rec.warm_up_max_bump_v, rec.bump_bound_v,
                match rec.from_instance {
                    Some(old) => format!("the old controller (instance {old}) was retired"),
                    None => "the joint had no controller in charge (it was on the fallback)".into(),
                }
            )));
        }
        if let Some(r) = self
            .roles
            .counters
            .refused_swaps
            .iter()
            .find(|r| r.instance == instance)
        {
            return Some((
                false,
                format!(
                    "joint {joint}: the new controller (instance {instance}) was refused: {}; the old controller stays in charge",
                    r.why
                ),
            ));
        }
        if self.roles.shadow_id(joint) != instance {
            let log = ControllerSpec::log_of(
                &self.out,
                &ControllerSpec::shadow_name(instance, joint, super::roles::REPLACEMENT_TAG),
            );
            let last = crate::trace::last_line(&log)
                .unwrap_or_else(|| "it wrote nothing to its log".into());
            let strangers = match self.strangers.describe() {
                d if d.is_empty() => String::new(),
                d => {
                    format!("; processes not of this stack hold ports on the command service: {d}")
                }
            };
            return Some((false, format!(
                "joint {joint}: the new controller (instance {instance}) exited before it was ready: {last} ({}){strangers}; the old controller stays in charge",
                log.display()
            )));
        }
        if p.started.elapsed() > SWAP_TIMEOUT {
            self.roles
                .abandon(&mut self.kids, &mut self.gate, joint, "not ready in time");
            return Some((false, format!("joint {joint}: the new controller (instance {instance}) was not ready within {SWAP_TIMEOUT:?}; the old controller stays in charge")));
        }
        None
    }
}

#[cfg(test)]
mod properties {
    //! Whatever bytes a control request holds, reading it never panics and never
    //! truncates; whatever `--gains` text a swap brings, the supervisor either refuses it
    //! or it passes every rule of a run's start.
    use super::*;
    use ipc_types::config::{RunConfig, Scenario};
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
        #![proptest_config(ProptestConfig::with_cases(crate::fuzz_cases(256)))]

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
                law_name: [0; ipc_types::config::MAX_LAW_NAME],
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
                    if s.bound == ipc_types::params::GainBound::Feedback {
                        prop_assert!(v > 0.0 && v <= valid.v_max_v / 1e-3, "{spec}: {v}");
                    } else {
                        prop_assert!((1e-6..=1e6).contains(&v), "{spec}: {v}");
                    }
                }
            }
        }
    }
}
