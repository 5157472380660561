//! Clients of a running supervisor's control service: `supervisor swap`, `status`,
//! `list`.

use anyhow::{bail, Context};
use ipc_types::config::LawKind;
use ipc_types::messages::*;
use ipc_types::services;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Flags of `supervisor swap`.
#[derive(Debug, Clone, clap::Args)]
pub struct SwapArgs {
    /// The running stack (see `supervisor list`).
    #[arg(long)]
    pub run_id: String,
    /// The joint whose controller is replaced.
    #[arg(long)]
    pub joint: usize,
    /// The new controller's law.
    #[arg(long, value_enum)]
    pub law: LawKind,
    /// Gain overrides for the new controller, `NAME=VALUE,…` (pbvc1: k, gamma; pbvc2: k1,
    /// k2, k3, k, psi).
    #[arg(long)]
    pub gains: Option<String>,
    /// Start the new controller from this executable (e.g. a rebuilt `controller`).
    #[arg(long)]
    pub exec: Option<PathBuf>,
    /// How long to wait for the answer [s] (0 < T ≤ 3600).
    #[arg(long, default_value_t = 20.0, value_parser = parse_timeout)]
    pub timeout: f64,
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

fn ask(run_id: &str, req: ControlRequest, timeout: Duration) -> anyhow::Result<ControlResponse> {
    let node = services::node(run_id, &format!("client-{}", std::process::id()))?;
    let svc = services::control(&node, run_id, false).map_err(|e| {
        anyhow::anyhow!("no stack with run id {run_id:?} is running on this machine ({e}); `supervisor list` shows the running ones")
    })?;
    let client = svc
        .client_builder()
        .create()
        .map_err(|e| services::IpcError::new("creating the control client", e))?;
    let pending = client
        .send_copy(req)
        .map_err(|e| services::IpcError::new("sending the request", e))?;
    let until = Instant::now() + timeout;
    loop {
        if let Some(r) = pending
            .receive()
            .map_err(|e| services::IpcError::new("receiving the answer", e))?
        {
            return Ok(*r);
        }
        if Instant::now() > until {
            bail!("no answer from the supervisor of {run_id:?} within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn empty(kind: ControlKind) -> ControlRequest {
    ControlRequest {
        kind: kind.code(),
        joint: 0,
        law: 0,
        exec_len: 0,
        exec: [0; 256],
        gains_len: 0,
        gains: [0; 256],
    }
}

/// `supervisor swap`: returns when the swap is done (or failed), printing what happened.
pub fn swap(a: &SwapArgs) -> anyhow::Result<()> {
    let mut req = empty(ControlKind::Swap);
    req.joint = a.joint as u32;
    req.law = law_code(a.law);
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
    let r = ask(&a.run_id, req, Duration::from_secs_f64(a.timeout))?;
    let text = read_text(&r.text, r.len);
    if r.ok == 1 {
        ipc_types::tell!(
            "{text} (request answered in {:.1} ms)",
            r.elapsed_us as f64 / 1000.0
        );
        Ok(())
    } else {
        bail!("swap failed: {text}")
    }
}

/// `supervisor status`.
pub fn status(run_id: &str) -> anyhow::Result<()> {
    let r = ask(run_id, empty(ControlKind::Status), Duration::from_secs(5))?;
    ipc_types::tell!("{}", read_text(&r.text, r.len));
    Ok(())
}

/// `supervisor list`.
pub fn list() -> anyhow::Result<()> {
    let ids = services::running_stacks()?;
    if ids.is_empty() {
        ipc_types::tell!("no stack is running");
    }
    for id in ids {
        ipc_types::tell!("{id}");
    }
    Ok(())
}
