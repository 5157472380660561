//! Clients of a running supervisor's control service: `supervisor swap`, `status`,
//! `list`.
#![forbid(unsafe_code)]

use anyhow::{bail, Context};
use edrm_config::config::LawId;
use edrm_os::fs::is_executable;
use iceoryx2::prelude::PortFactory as _;
use ipc_types::services;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use wire::messages::*;
use wire::status_report::{ControllerRole, ControllerRow, DrivenBy, StatusReport};

/// Flags of `supervisor swap`.
#[derive(Debug, Clone, clap::Args)]
pub struct SwapArgs {
    /// The running stack (see `supervisor list`).
    #[arg(long, required_unless_present = "zenoh", default_value = "")]
    pub run_id: String,
    /// The joint whose controller is replaced.
    #[arg(long, required_unless_present = "prepare")]
    pub joint: Option<usize>,
    /// The new controller's law: `pbvc1` or `pbvc2`; with `--exec`, the executable's own
    /// (it is asked: `EXE --describe`), so it may be left out.
    #[arg(long, value_parser = LawId::parse, required_unless_present = "exec")]
    pub law: Option<LawId>,
    /// Gain overrides for the new controller, `NAME=VALUE,…` (pbvc1: k, gamma; pbvc2: k1,
    /// k2, k3, k, psi; an external law: the gains its `--describe` lists).
    #[arg(long)]
    pub gains: Option<String>,
    /// Start the new controller from this executable: a rebuilt `controller`, or a
    /// controller of your own (Rust: `controller::sdk`; Python: the `edrm` package).
    #[arg(long)]
    pub exec: Option<PathBuf>,
    /// Swap nothing yet: keep N warm spares of `--exec` (default 1) in the running
    /// stack, started now off the loop, so that a later `swap --exec` with it takes one
    /// (no process starts then: about the cost of a built-in law's swap). Returns once
    /// they are ready. The executable must say `"spares": true` in its `--describe`
    /// (both SDKs do); at most 8 spares in a run, of every executable together.
    #[arg(
        long,
        value_name = "N",
        num_args = 0..=1,
        default_missing_value = "1",
        requires = "exec",
        conflicts_with_all = ["joint", "gains", "zenoh"]
    )]
    pub prepare: Option<u32>,
    /// How long to wait for the answer [s] (0 < T ≤ 3600).
    #[arg(long, default_value_t = 20.0, value_parser = parse_timeout)]
    pub timeout: f64,
    /// A stack on another host, through its zenoh bridge: HOST/RUN (the bridge must
    /// allow remote swaps; `--exec` is then a path on that host)
    #[arg(long, value_name = "HOST/RUN", conflicts_with = "run_id")]
    pub zenoh: Option<String>,
    /// The credential file of remote swaps (its first line is sent, so use TLS between
    /// hosts: docs/OPERATIONS.md, "Many hosts")
    #[arg(long, value_name = "FILE", requires = "zenoh")]
    pub credential_file: Option<PathBuf>,
    #[command(flatten)]
    pub client: flags::ZenohClient,
}

/// A timeout in seconds: finite, positive, at most an hour.
fn parse_timeout(s: &str) -> Result<f64, String> {
    let t: f64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if t.is_finite() && t > 0.0 && t <= 3600.0 {
        Ok(t)
    } else {
        Err(format!(
            "{s}: the timeout must be more than 0 and at most 3600 s"
        ))
    }
}

/// How long a client waits for a free slot on the control service.
const CLIENT_SLOT_WAIT: Duration = Duration::from_secs(10);

/// How long `status` waits for the supervisor's answer.
const STATUS_WAIT: Duration = Duration::from_secs(5);

/// How often a waiting client looks whether the supervisor is still there.
const SUPERVISOR_LOOK: Duration = Duration::from_millis(200);

/// An open client of one stack's control service: its node and port are made once,
/// for a caller that asks often (the soak asks the status before every fault). Every
/// node and port made is a change each of the stack's ports sees, so a short-lived
/// client per request costs the loop more than the request.
pub struct Session {
    run_id: String,
    // Fields drop in order: the port, the service, then the node.
    client: iceoryx2::port::client::Client<services::Svc, ControlRequest, (), ControlResponse, ()>,
    svc: services::Control,
    _node: services::StackNode,
}

impl Session {
    /// Opens the control service of the stack `run_id`.
    pub fn open(run_id: &str) -> anyhow::Result<Session> {
        let node = services::node(run_id, &format!("client-{}", std::process::id()))?;
        let svc = services::control(&node, run_id, false).map_err(|e| {
            anyhow::anyhow!("no stack with run id {run_id:?} is running on this machine ({e}); `supervisor list` shows the running ones")
        })?;
        // The service takes a few clients at once (`services::control`): a client that
        // finds every slot taken waits its turn, bounded, instead of failing with
        // iceoryx2's raw "ExceedsMaxSupportedClients" (issue 36 #18).
        let t0 = Instant::now();
        let client = loop {
            match svc.client_builder().create() {
                Ok(c) => break c,
                Err(iceoryx2::service::port_factory::client::ClientCreateError::ExceedsMaxSupportedClients)
                    if t0.elapsed() < CLIENT_SLOT_WAIT =>
                {
                    // Spread the retries of clients that came together (20–40 ms).
                    let spread = u64::from(std::process::id() % 20);
                    std::thread::sleep(Duration::from_millis(20 + spread));
                }
                Err(iceoryx2::service::port_factory::client::ClientCreateError::ExceedsMaxSupportedClients) => anyhow::bail!(
                    "run {run_id:?}: every one of its {} control-client slots stayed taken for {} s (other `status`/`swap` clients): try again",
                    services::MAX_CONTROL_CLIENTS,
                    CLIENT_SLOT_WAIT.as_secs()
                ),
                Err(e) => return Err(services::IpcError::new("creating the control client", e).into()),
            }
        };
        Ok(Session {
            run_id: run_id.to_string(),
            client,
            svc,
            _node: node,
        })
    }

    /// Sends `req` and waits for its answer (at most `timeout`, and no longer than
    /// about [`SUPERVISOR_LOOK`] past the supervisor's end).
    pub fn ask(&self, req: ControlRequest, timeout: Duration) -> anyhow::Result<ControlResponse> {
        let run_id = &self.run_id;
        let pending = self
            .client
            .send_copy(req)
            .map_err(|e| services::IpcError::new("sending the request", e))?;
        let t0 = Instant::now();
        let until = t0 + timeout;
        let mut next_look = t0 + SUPERVISOR_LOOK;
        loop {
            if let Some(r) = pending
                .receive()
                .map_err(|e| services::IpcError::new("receiving the answer", e))?
            {
                return Ok(*r);
            }
            let now = Instant::now();
            if now > until {
                bail!("no answer from the supervisor of {run_id:?} within {timeout:?}");
            }
            if now >= next_look {
                // A supervisor that ended (or was killed) never answers: say so at once
                // rather than at the timeout.
                next_look = now + SUPERVISOR_LOOK;
                let gone = self.svc.dynamic_config().number_of_servers() == 0
                    || !services::node_alive(run_id, "supervisor");
                if gone && pending.receive().ok().flatten().is_none() {
                    bail!(
                        "the supervisor of {run_id:?} ended {:.1} s after the request, without answering it (see the run's events.log)",
                        t0.elapsed().as_secs_f64()
                    );
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The supervisor's status JSON.
    pub fn status_json(&self) -> anyhow::Result<serde_json::Value> {
        self.status_json_within(STATUS_WAIT)
    }

    /// The supervisor's status JSON, waited for at most `timeout`.
    pub fn status_json_within(&self, timeout: Duration) -> anyhow::Result<serde_json::Value> {
        status_of(&self.ask(ControlRequest::empty(ControlKind::Status), timeout)?)
    }
}

/// Sends `req` to the supervisor of `run_id` and waits for its answer (at most
/// `timeout`, and no longer than about [`SUPERVISOR_LOOK`] past the supervisor's end),
/// through a [`Session`] of its own.
pub fn ask(
    run_id: &str,
    req: ControlRequest,
    timeout: Duration,
) -> anyhow::Result<ControlResponse> {
    Session::open(run_id)?.ask(req, timeout)
}

/// The status JSON in a supervisor's answer to a status request; its words when it has
/// none to give yet (a stack still starting says so).
pub fn status_of(r: &ControlResponse) -> anyhow::Result<serde_json::Value> {
    let text = read_text(&r.text, r.len);
    if r.ok != 1 {
        bail!("{text}");
    }
    parse_status(&text)
}

/// The status JSON in a supervisor's `text` (from the control service or the status
/// socket).
fn parse_status(text: &str) -> anyhow::Result<serde_json::Value> {
    serde_json::from_str(text)
        .with_context(|| format!("the supervisor's status is not JSON: {text}"))
}

/// `supervisor swap`: returns when the swap is done (or failed), printing what happened;
/// with `--prepare`, when the spares are ready (or cannot be).
pub fn swap(a: &SwapArgs) -> anyhow::Result<()> {
    let req = swap_request(a)?;
    let (ok, text, elapsed_ms) = ask_swap(&a.run_id, &req, Duration::from_secs_f64(a.timeout))?;
    if a.prepare.is_some() {
        return if ok {
            edrm_os::tell!("{text}");
            Ok(())
        } else {
            bail!("prepare failed: {text}")
        };
    }
    if ok {
        edrm_os::tell!("{text} (request answered in {elapsed_ms:.1} ms)");
        Ok(())
    } else {
        bail!("swap failed: {text}")
    }
}

/// A swap or prepare request's answer — whether it succeeded, its text, and how long
/// it took [ms] — from the run's control socket ([`ipc_types::status_socket`]: no
/// iceoryx2 node of this process), else from its control service.
pub fn ask_swap(
    run_id: &str,
    req: &ControlRequest,
    timeout: Duration,
) -> anyhow::Result<(bool, String, f64)> {
    use ipc_types::status_socket::{self, Answer};
    let started = std::time::Instant::now();
    match status_socket::ask_control(run_id, req, timeout) {
        Some(Ok(Answer::Status(text))) => Ok((true, text, started.elapsed().as_secs_f64() * 1e3)),
        Some(Ok(Answer::Refused(text))) => Ok((false, text, started.elapsed().as_secs_f64() * 1e3)),
        Some(Err(e)) => bail!("asking run {run_id}'s control socket: {e}"),
        None => {
            let r = ask(run_id, *req, timeout)?;
            Ok((
                r.ok == 1,
                read_text(&r.text, r.len),
                r.elapsed_us as f64 / 1000.0,
            ))
        }
    }
}

/// The control request of a swap (the executable checked on this host).
pub fn swap_request(a: &SwapArgs) -> anyhow::Result<ControlRequest> {
    let mut req = match a.prepare {
        Some(n) => {
            let mut r = ControlRequest::empty(ControlKind::Prepare);
            r.joint = n;
            r
        }
        None => {
            let mut r = ControlRequest::empty(ControlKind::Swap);
            r.joint = a.joint.context("--joint is needed (or --prepare)")? as u32;
            r
        }
    };
    // A prepare of an executable asks no law of its own: the supervisor's desk asks
    // the executable for its description (as it must anyway), so this process starts
    // no `EXE --describe` of its own (a process start costs a 10 kHz loop misses).
    let describes_itself =
        a.prepare.is_some() && a.exec.is_some() && a.law.is_none() && a.gains.is_none();
    if !describes_itself {
        let law = swap_law(a)?;
        req.law = law.code();
        if law.builtin().is_none() {
            req.law_name_len = write_text_exact(&mut req.law_name, law.name(), "--law")
                .map_err(anyhow::Error::msg)?;
        }
    }
    if let Some(exe) = &a.exec {
        let abs = std::fs::canonicalize(exe)
            .with_context(|| format!("--exec {}: no such file", exe.display()))?;
        if !is_executable(&abs) {
            bail!(
                "--exec {}: not an executable file (chmod +x it, or give the controller binary)",
                abs.display()
            );
        }
        req.exec_len = write_text_exact(&mut req.exec, &abs.display().to_string(), "--exec")
            .map_err(anyhow::Error::msg)?;
    }
    if let Some(g) = &a.gains {
        req.gains_len =
            write_text_exact(&mut req.gains, g, "--gains").map_err(anyhow::Error::msg)?;
    }
    Ok(req)
}

/// The law of a swap: `--law`, or what `--exec` says it runs (`EXE --describe`; the two
/// must agree when both are given). An external law's `--gains` are checked here against
/// its description (the built-in laws' by the supervisor). With `--law` naming a
/// built-in law, the executable is not asked.
fn swap_law(a: &SwapArgs) -> anyhow::Result<LawId> {
    let Some(exe) = &a.exec else {
        return a.law.clone().context("--law is needed without --exec");
    };
    if let Some(l) = a.law.as_ref().filter(|l| l.builtin().is_some()) {
        // A built-in law's executable (e.g. a rebuilt `controller`) is started for it
        // without asking; an SDK controller of another law refuses at its start.
        return Ok(l.clone());
    }
    let (id, d) = controller::sdk::describe(exe)?;
    if let Some(asked) = &a.law {
        if *asked != id {
            bail!("--exec {} runs law {id}, not --law {asked}", exe.display());
        }
    }
    if id.builtin().is_none() {
        d.gains_with(a.gains.as_deref().unwrap_or(""))
            .map_err(|e| anyhow::anyhow!("--gains: {e}"))?;
    }
    Ok(id)
}

/// The supervisor's status JSON of a stack on this machine.
pub fn status_json(run_id: &str) -> anyhow::Result<serde_json::Value> {
    status_within(run_id, STATUS_WAIT)
}

/// The status JSON of `run_id`, waited for at most `timeout`: from the run's status
/// socket ([`ipc_types::status_socket`]: a connect and a read, no iceoryx2 node of this
/// process, so a watcher that starts a process per query costs the loop no more than
/// the process's start), else from its control service.
pub fn status_within(run_id: &str, timeout: Duration) -> anyhow::Result<serde_json::Value> {
    use ipc_types::status_socket::{self, Answer};
    match status_socket::ask(run_id, timeout) {
        Some(Ok(Answer::Status(text))) => parse_status(&text),
        Some(Ok(Answer::Refused(why))) => bail!("{why}"),
        Some(Err(why)) => bail!("the status socket of {run_id:?}: {why}"),
        None => Session::open(run_id)?.status_json_within(timeout),
    }
}

/// `supervisor status --every`: the status of `run_id` every `every`, from one session,
/// until the run ends (its last answer, then Ok) or SIGINT/SIGTERM. `json`: one compact
/// line each.
pub fn watch_status(run_id: &str, every: Duration, json: bool) -> anyhow::Result<()> {
    let session = Session::open(run_id)?;
    let mut next = Instant::now();
    let mut answered = 0u64;
    while !edrm_os::signals::termination_requested() {
        let r = match session.ask(ControlRequest::empty(ControlKind::Status), STATUS_WAIT) {
            Ok(r) => r,
            // The run's control service closed: it ended between two looks.
            Err(e) if answered > 0 && session.svc.dynamic_config().number_of_servers() == 0 => {
                edrm_os::say!("{e:#}");
                return Ok(());
            }
            Err(e) => return Err(e),
        };
        if r.ok != 1 && answered > 0 {
            // The supervisor's own word that it no longer runs the loop (its run ended):
            // the watch ends with it.
            edrm_os::say!("{}", read_text(&r.text, r.len));
            return Ok(());
        }
        let v = status_of(&r)?;
        if json {
            edrm_os::tell!("{}", serde_json::to_string(&v)?);
        } else {
            edrm_os::tell_raw!("{}", table_of(&v)?);
        }
        answered += 1;
        next += every;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    Ok(())
}

/// `supervisor status`: a table, or the supervisor's JSON with `json`.
pub fn status(v: &serde_json::Value, json: bool) -> anyhow::Result<()> {
    if json {
        edrm_os::tell!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        edrm_os::tell_raw!("{}", table_of(v)?);
    }
    Ok(())
}

/// The table of a status answer's JSON ([`status_table`]), or why it is none.
pub fn table_of(v: &serde_json::Value) -> anyhow::Result<String> {
    let r = StatusReport::from_json(v).map_err(anyhow::Error::msg)?;
    Ok(status_table(&r))
}

/// A number of a status field, or "-".
pub fn field(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => "-".into(),
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A value as the status JSON writes it (`4.4`, `1.0`, `[0,3]`), or "-" for none.
pub fn shown<T: serde::Serialize>(v: &T) -> String {
    field(&serde_json::to_value(v).unwrap_or_default())
}

/// The status of a running stack as a person reads it: the run, then one line per
/// controller process (joint, law, role, pid, uptime, answers, late answers), then the
/// counters and the last swap.
pub fn status_table(v: &StatusReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "run {}: {} {} at {} Hz, {} joints; state {} of {}; up {} s",
        v.run_id,
        shown(&v.mode),
        v.laws,
        v.rate_hz,
        v.joints,
        v.state,
        v.periods,
        shown(&v.uptime_s),
    );
    controller_rows(&mut s, v);
    for u in &v.without_controller {
        let _ = writeln!(
            s,
            "joint {}: no controller in charge; {} ({} held, {} on the fallback {})",
            u.joint,
            match u.driven_by {
                DrivenBy::Held => "its last voltage is held",
                DrivenBy::Fallback => "on the fallback",
            },
            u.held_periods,
            u.fallback_periods,
            shown(&u.fallback),
        );
    }
    if v.controllers_left_out {
        let _ = writeln!(
            s,
            "(too many controllers to list: `--json` has the counters)"
        );
    }
    let _ = writeln!(
        s,
        "deadline misses {}; lost states {}; rejected commands {}; clamped {}; failovers {}; processes not of this stack {}",
        v.deadline_misses,
        v.lost_states,
        v.rejected_commands,
        shown(&v.clamped_samples),
        shown(&v.failovers),
        v.strangers,
    );
    spares_and_last_swap(&mut s, v);
    s
}

/// The status table's controllers: a header and one line per process, then what the
/// answers count.
fn controller_rows(s: &mut String, v: &StatusReport) {
    use std::fmt::Write as _;
    // The process and law columns as wide as their longest entry (an external law's
    // name, a recycled spare's name, run past the fixed widths and shifted the rest).
    let controllers = &v.controllers;
    let width = |of: fn(&ControllerRow) -> &str, min: usize| {
        controllers
            .iter()
            .map(|c| of(c).chars().count())
            .fold(min, usize::max)
    };
    let (pw, lw) = (width(|c| &c.name, 22), width(|c| &c.law, 7));
    let _ = writeln!(
        s,
        "{:<6} {:<pw$} {:<lw$} {:<8} {:>8} {:>9} {:>10} {:>8}",
        "joint", "process", "law", "role", "pid", "uptime s", "answers", "late"
    );
    for c in controllers {
        // The joint's answers are the controller in charge's; a shadow's are not counted.
        let of_active = |per_joint: &[u64]| match (c.role, per_joint.get(c.joint)) {
            (ControllerRole::Active, Some(n)) => n.to_string(),
            _ => "-".to_string(),
        };
        let _ = writeln!(
            s,
            "{:<6} {:<pw$} {:<lw$} {:<8} {:>8} {:>9} {:>10} {:>8}",
            c.joint,
            c.name,
            c.law,
            c.role.name(),
            shown(&c.pid),
            shown(&c.uptime_s),
            of_active(&v.answers),
            of_active(&v.late_answers),
        );
    }
    if !controllers.is_empty() {
        let _ = writeln!(
            s,
            "(answers, late: the joint's since the run began, on the line of the controller now in charge; uptime: the process's own)"
        );
    }
}

/// The status table's foot: the warm spares and the last swap with its timeline.
fn spares_and_last_swap(s: &mut String, v: &StatusReport) {
    use std::fmt::Write as _;
    let ready = v.spares.iter().filter(|p| p.ready).count();
    // A spare of an executable of your own is named with its file name.
    let names: Vec<String> = v
        .spares
        .iter()
        .map(|p| match &p.exe {
            Some(exe) => format!(
                "{} of {}",
                p.name,
                exe.file_name()
                    .map_or(exe.to_string_lossy(), |f| f.to_string_lossy())
            ),
            None => p.name.clone(),
        })
        .collect();
    let _ = writeln!(
        s,
        "warm spares: {ready} ready of {}{}",
        v.spares.len(),
        if names.is_empty() {
            String::new()
        } else {
            format!(" ({})", names.join(", "))
        }
    );
    match &v.last_swap {
        None => {
            let _ = writeln!(s, "swaps: {}", v.swaps);
        }
        Some(last) => {
            let _ = writeln!(
                s,
                "swaps: {}; last: joint {} to {} at state {}, {} ms after the request ({}: first answer {} ms, vetted {} ms, old one out of the loop {} ms)",
                v.swaps,
                last.joint,
                last.to_law,
                last.at_state,
                shown(&last.request_to_active_ms),
                if last.from_spare { "a warm spare" } else { "a new process" },
                shown(&last.first_answer_ms),
                shown(&last.vetted_ms),
                shown(&last.old_gone_ms),
            );
        }
    }
}

/// `supervisor list`: every stack running on this machine, asked for its status (a
/// stack that does not answer within a second is listed as such).
pub fn list() -> anyhow::Result<()> {
    let ids = services::running_stacks()?;
    if ids.is_empty() {
        edrm_os::tell!("no stack is running");
        return Ok(());
    }
    edrm_os::tell!(
        "{:<34} {:<9} {:>7} {:>6} {:<12} {:>9}  started (UTC)",
        "run id",
        "mode",
        "rate",
        "joints",
        "laws",
        "uptime s"
    );
    for id in ids {
        let report = status_within(&id, Duration::from_secs(1))
            .and_then(|v| StatusReport::from_json(&v).map_err(anyhow::Error::msg));
        match report {
            Ok(v) => edrm_os::tell!(
                "{:<34} {:<9} {:>7} {:>6} {:<12} {:>9}  {}",
                id,
                shown(&v.mode),
                v.rate_hz,
                v.joints,
                v.laws,
                shown(&v.uptime_s),
                v.started_unix_s.map_or("-".into(), utc_time),
            ),
            // Its words: starting, ended, or no answer within the second.
            Err(e) => edrm_os::tell!("{id:<34} ({e:#})"),
        }
    }
    Ok(())
}

/// `2026-12-14 22:58:01` for a Unix time [s] (UTC; the civil date from the days since
/// 1970, Howard Hinnant's algorithm).
fn utc_time(unix_s: f64) -> String {
    let secs = unix_s.max(0.0) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unix_times_print_as_utc() {
        assert_eq!(utc_time(0.0), "1970-01-01 00:00:00");
        assert_eq!(utc_time(951_782_400.0), "2000-02-29 00:00:00");
        assert_eq!(utc_time(1_797_289_081.0), "2026-12-14 22:58:01");
    }

    /// A status report: `partial`'s fields over a complete answer of a quiet run (the
    /// typed reader refuses an answer that lacks one).
    fn report(partial: serde_json::Value) -> StatusReport {
        let mut v = serde_json::json!({
            "run_id": "demo", "mode": "realtime", "rate_hz": 1000, "joints": 2,
            "laws": "pbvc1", "uptime_s": null, "started_unix_s": null, "state": 0,
            "periods": 0, "deadline_misses": 0, "lost_states": 0, "rejected_commands": 0,
            "clamped_samples": [0, 0], "answers": [0, 0], "late_answers": [0, 0],
            "controllers": [], "without_controller": [], "spares": [], "plant_pid": null,
            "swaps": 0, "last_swap": null, "failovers": [0, 0], "strangers": 0,
            "verdict_so_far": "clean so far"
        });
        for (k, x) in partial.as_object().unwrap() {
            v[k] = x.clone();
        }
        StatusReport::from_json(&v).unwrap()
    }

    #[test]
    fn an_answer_that_is_no_status_is_refused_naming_what_is_missing() {
        let e = table_of(&serde_json::json!({"run_id": "demo"})).unwrap_err();
        assert!(e.to_string().contains("missing field"), "{e}");
    }

    #[test]
    fn the_status_table_has_a_line_per_controller_and_the_last_swap() {
        let v = serde_json::json!({
            "run_id": "demo", "mode": "realtime", "laws": "pbvc1", "rate_hz": 1000,
            "joints": 2, "state": 4321, "periods": 15000, "uptime_s": 4.4,
            "answers": [4300, 4310], "late_answers": [3, 0],
            "controllers": [
                {"joint": 0, "name": "controller-0", "law": "pbvc1", "role": "active", "pid": 11, "uptime_s": 4.4},
                {"joint": 0, "name": "controller-0.standby3", "law": "pbvc1", "role": "standby", "pid": 13, "uptime_s": 4.3},
                {"joint": 1, "name": "controller-1.r4", "law": "pbvc2", "role": "active", "pid": 14, "uptime_s": 1.0}
            ],
            "deadline_misses": 5, "lost_states": 0, "rejected_commands": 0,
            "clamped_samples": [0, 0], "failovers": [0, 0], "strangers": 0, "swaps": 1,
            "spares": [{"name": "controller-spare5", "ready": true, "pid": 15}, {"name": "controller-spare6", "ready": false, "pid": 16, "exe": "/opt/laws/custom-law"}],
            "last_swap": {"joint": 1, "to_law": "pbvc2", "at_state": 3300, "from_spare": true,
                "first_answer_ms": 1.2, "vetted_ms": 11.0, "request_to_active_ms": 13.1, "old_gone_ms": 40.2}
        });
        let t = status_table(&report(v));
        let lines: Vec<&str> = t.lines().collect();
        assert!(
            lines[0]
                .starts_with("run demo: realtime pbvc1 at 1000 Hz, 2 joints; state 4321 of 15000"),
            "{t}"
        );
        // The run, the header, 3 controllers, what the answers count, 3 more.
        assert_eq!(lines.len(), 1 + 1 + 3 + 1 + 3, "{t}");
        assert!(lines[5].starts_with("(answers, late: the joint's"), "{t}");
        assert!(
            lines[2].contains("controller-0 ")
                && lines[2].contains("4300")
                && lines[2].ends_with('3'),
            "{t}"
        );
        assert!(
            lines[3].contains("standby") && lines[3].trim_end().ends_with('-'),
            "{t}"
        );
        assert_eq!(
            lines[7],
            "warm spares: 1 ready of 2 (controller-spare5, controller-spare6 of custom-law)"
        );
        assert!(
            lines[8].contains("joint 1 to pbvc2 at state 3300, 13.1 ms after the request (a warm spare: first answer 1.2 ms, vetted 11.0 ms, old one out of the loop 40.2 ms)"),
            "{t}"
        );
    }

    #[test]
    fn the_status_columns_widen_to_a_long_law_or_process_name() {
        let v = serde_json::json!({
            "run_id": "demo", "mode": "realtime", "laws": "pid-bemf+pbvc1", "rate_hz": 1000,
            "joints": 2, "state": 10, "periods": 100, "uptime_s": 1.0,
            "answers": [10, 10], "late_answers": [0, 0],
            "controllers": [
                {"joint": 0, "name": "controller-0.r5", "law": "pid-bemf-with-feedforward", "role": "active", "pid": 7, "uptime_s": 0.5},
                {"joint": 1, "name": "controller-1.standby-recycled-spare-24", "law": "pbvc1", "role": "standby", "pid": 8, "uptime_s": 0.9},
            ],
        });
        let t = status_table(&report(v));
        let lines: Vec<&str> = t.lines().collect();
        // Header and both rows: the role column starts at the same place.
        let at = |l: &str, w: &str| l.find(w).unwrap();
        let role = at(lines[1], "role");
        assert_eq!(at(lines[2], "active"), role, "{t}");
        assert_eq!(at(lines[3], " standby ") + 1, role, "{t}");
        assert_eq!(at(lines[1], "law"), at(lines[2], "pid-bemf"), "{t}");
    }

    #[test]
    fn a_joint_without_a_controller_says_what_drives_it() {
        let v = serde_json::json!({
            "run_id": "demo", "controllers": [], "failovers": [0, 0],
            "without_controller": [
                {"joint": 0, "driven_by": "held", "fallback": "zero", "held_periods": 7, "fallback_periods": 0},
                {"joint": 1, "driven_by": "fallback", "fallback": "damping", "held_periods": 20, "fallback_periods": 912}
            ]
        });
        let t = status_table(&report(v));
        assert!(
            t.contains("joint 0: no controller in charge; its last voltage is held (7 held, 0 on the fallback zero)"),
            "{t}"
        );
        assert!(
            t.contains("joint 1: no controller in charge; on the fallback (20 held, 912 on the fallback damping)"),
            "{t}"
        );
    }
}
