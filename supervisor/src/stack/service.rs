//! The control service of a running stack: `supervisor status` and `supervisor swap`
//! requests, answered between periods (housekeeping, never while a period's commands
//! are being gathered in realtime). A swap is answered when its new controller is in
//! charge, when it fails, or after [`SWAP_TIMEOUT`].

use super::run::Loop;
use super::spec::ControllerSpec;
use anyhow::Context;
use ipc_types::config::LawKind;
use ipc_types::messages::*;
use ipc_types::services;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long a live swap may take before it is abandoned.
pub const SWAP_TIMEOUT: Duration = Duration::from_secs(15);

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

/// A swap request, read from the wire.
struct SwapAsk {
    joint: usize,
    law: Option<LawKind>,
    exe: String,
    gains: String,
}

impl Loop<'_> {
    /// Requests from `supervisor swap` / `status`, and the swaps they started.
    pub(super) fn control(&mut self) -> anyhow::Result<()> {
        while let Some(req) = self
            .ports
            .control
            .receive()
            .context("receiving control requests")?
        {
            let started = Instant::now();
            let c = *req;
            match ControlKind::from_code(c.kind) {
                Some(ControlKind::Status) => {
                    let status = serde_json::to_string_pretty(&self.status())?;
                    respond(&req, true, started, &status);
                }
                Some(ControlKind::Swap) => {
                    let (Some(exe), Some(gains)) = (
                        read_text_exact(&c.exec, c.exec_len),
                        read_text_exact(&c.gains, c.gains_len),
                    ) else {
                        respond(&req, false, started, "refused: a text field of the request is longer than its field or not UTF-8; the current controller stays in charge");
                        continue;
                    };
                    let ask = SwapAsk {
                        joint: c.joint as usize,
                        law: law_from_code(c.law).filter(|l| l.is_voltage_law()),
                        exe,
                        gains,
                    };
                    self.start_swap(ask, req, started);
                }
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

    /// What `supervisor status` prints.
    fn status(&self) -> serde_json::Value {
        serde_json::json!({
            "run_id": self.cfg.run_id,
            "mode": self.cfg.mode,
            "rate_hz": self.cfg.rate_hz,
            "state": self.expected.saturating_sub(1),
            "periods": self.cfg.periods(),
            "deadline_misses": self.deadline_misses,
            "lost_states": self.lost_states,
            "rejected_commands": self.gate.counters().rejected_total(),
            "clamped_samples": self.limiter.clamped(self.cfg.joints()),
            "joints": self.roles.describe(),
            "processes": self.kids.infos().iter().map(|i| format!("{} (pid {})", i.name, i.pid)).collect::<Vec<_>>(),
            "swaps": self.roles.counters.swaps.len(),
            "failovers": self.roles.counters.failovers,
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
        } else if ask.law.is_none() || !self.cfg.law.is_voltage_law() {
            Some("only per-joint voltage controllers (pbvc1, pbvc2) can be swapped".to_string())
        } else if !ask.exe.is_empty() && !is_executable(Path::new(&ask.exe)) {
            Some(format!("--exec {}: not an executable file", ask.exe))
        } else if self.pending_control.iter().any(|p| p.joint == j) {
            Some(format!("joint {j} already has a swap in progress"))
        } else {
            None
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
            return refuse(&why);
        }
        let Some(law) = ask.law else {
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
            "requested by `supervisor swap`".into(),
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
                "joint {joint}: instance {instance} ({}) in charge from state {}, {:.1} ms after the request; the old controller was retired",
                rec.to_law.name(), rec.active_from_seq, rec.request_to_active_ms
            )));
        }
        if self.roles.shadow_id(joint) != instance {
            let log = ControllerSpec::log_of(
                &self.out,
                &ControllerSpec::shadow_name(instance, joint, super::roles::REPLACEMENT_TAG),
            );
            let last = std::fs::read_to_string(&log)
                .ok()
                .and_then(|t| t.lines().last().map(str::to_string))
                .unwrap_or_default();
            return Some((false, format!(
                "joint {joint}: the new controller (instance {instance}) exited before it was ready: {last} ({}); the old controller stays in charge",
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
