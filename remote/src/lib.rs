//! The stack on zenoh: what people look at and decide crosses hosts, the loop does not.
//!
//! A **bridge** process (`supervisor run --zenoh` starts it beside the stack; it is not
//! in the loop's chain and the loop never waits on it) reads the run's local iceoryx2
//! services and republishes them under `edrm/<host>/<run>/…`:
//!
//! | key | what | how |
//! |---|---|---|
//! | `telemetry` | the [`Telemetry`] snapshot (10 Hz) | put, its bytes as they are |
//! | `events` | each [`EventMessage`] | put, its bytes |
//! | `roster` | each [`Roster`] change | put, its bytes |
//! | `state` | the plant's [`JointState`], decimated (default 50 Hz) | put, its bytes |
//! | `status` | the local `status` answer (JSON, plus `host`) | queryable |
//! | `config` | the run's `config.json` | queryable |
//! | `swap` | a swap forwarded to the local control service | queryable, refused unless `--zenoh-allow-swap` and the request's credential matches |
//!
//! Puts use zenoh's drop congestion control: a slow or vanished network drops samples
//! in zenoh, never holds the bridge, and the bridge is not the loop. The bridge counts
//! telemetry snapshots it never saw (gaps in their numbers) and puts that failed.
//!
//! Without a zenoh configuration file the bridge is a peer that listens on
//! `tcp/127.0.0.1:7447` only (`--zenoh-listen` to change), with multicast scouting
//! off; the clients (`list/status/top/swap/record --zenoh`) connect to
//! `tcp/127.0.0.1:7447` (`--zenoh-connect`). Reaching other hosts — endpoints, a router,
//! TLS, access control — is a choice made in a zenoh configuration file
//! (`--zenoh-config`), which then decides everything.
//!
//! The crate is empty without its `zenoh` feature (the workspace's default build and
//! `cargo test --workspace` then never compile zenoh); `supervisor`'s own `zenoh`
//! feature turns it on.
#![forbid(unsafe_code)]
#![cfg(feature = "zenoh")]

use anyhow::{bail, Context as _};
use client::{ask, swap_request, SwapArgs};
use flags::{BridgeArgs, ZenohClient, ZenohRun};
use ipc_types::services;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use wire::messages::{
    as_bytes, from_bytes, read_text, ControlKind, EventMessage, JointState, Plain, Roster,
    Telemetry,
};
use zenoh::Wait as _;

mod bridge;
mod query;
pub use bridge::{bridge, RemoteAnswer, RemoteSwap};
pub use query::{list, record, status_json, swap, RemoteFeed, DISCOVERY};

/// Where the bridge listens, and the clients connect, by default.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";
/// How long a client waits for answers (list, status).
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(3);

/// This machine's host name (`/proc/sys/kernel/hostname`), as a key segment.
pub fn host_name() -> String {
    let h = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let h = h.trim();
    if h.is_empty() {
        "localhost".into()
    } else {
        h.to_string()
    }
}

/// Checks that `s` can be one segment of a key expression.
fn segment(s: &str, what: &str) -> anyhow::Result<()> {
    if s.is_empty() || s.contains(['/', '*', '$', '?', '#', ' ']) {
        bail!("{what} {s:?} cannot be part of a zenoh key: give letters, digits, '-', '_' or '.'");
    }
    Ok(())
}

/// `edrm/<host>/<run>/<leaf>`.
pub fn key(host: &str, run: &str, leaf: &str) -> String {
    format!("edrm/{host}/{run}/{leaf}")
}

/// `HOST/RUN` of a client's `--zenoh` argument.
pub fn target(s: &str) -> anyhow::Result<(String, String)> {
    let Some((host, run)) = s.split_once('/') else {
        bail!("--zenoh {s:?}: give HOST/RUN (see `supervisor list --zenoh`)");
    };
    segment(host, "the host")?;
    segment(run, "the run id")?;
    Ok((host.to_string(), run.to_string()))
}

fn zerr(what: &str) -> impl Fn(zenoh::Error) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("{what}: {e}")
}

/// The configuration of a session: the file's, or (`mode` `peer` for the bridge,
/// `client` for the command-line clients) multicast scouting off, listening on
/// `listen` and connecting to `connect`.
fn config(
    file: Option<&Path>,
    mode: &str,
    listen: &[String],
    connect: &[String],
) -> anyhow::Result<zenoh::Config> {
    if let Some(f) = file {
        return zenoh::Config::from_file(f)
            .map_err(|e| anyhow::anyhow!("--zenoh-config {}: {e}", f.display()));
    }
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow::anyhow!("zenoh configuration {k} = {v}: {e}"))
    };
    set(&mut c, "mode", &format!("{mode:?}"))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "listen/endpoints", &list(listen))?;
    set(&mut c, "connect/endpoints", &list(connect))?;
    Ok(c)
}

/// A client's session.
pub fn client_session(c: &ZenohClient) -> anyhow::Result<zenoh::Session> {
    let connect = if c.zenoh_connect.is_empty() {
        vec![DEFAULT_ENDPOINT.to_string()]
    } else {
        c.zenoh_connect.clone()
    };
    let cfg = config(c.zenoh_config.as_deref(), "client", &[], &connect)?;
    zenoh::open(cfg).wait().map_err(|e| {
        anyhow::anyhow!(
            "cannot reach a zenoh bridge or router at {} ({e}); is the stack running with --zenoh, and listening there?",
            connect.join(", ")
        )
    })
}

/// The command line of the bridge for `run` (the supervisor starts it).
pub fn bridge_args(z: &ZenohRun, run_id: &str, config_json: &Path) -> Vec<String> {
    let mut a = vec![
        "bridge".to_string(),
        "--run-id".into(),
        run_id.into(),
        "--config".into(),
        config_json.display().to_string(),
        "--zenoh".into(),
    ];
    let mut opt = |flag: &str, v: Option<String>| {
        if let Some(v) = v {
            a.extend([flag.to_string(), v]);
        }
    };
    opt(
        "--zenoh-config",
        z.zenoh_config.as_ref().map(|p| p.display().to_string()),
    );
    opt("--zenoh-host", z.zenoh_host.clone());
    opt("--zenoh-state-hz", z.zenoh_state_hz.map(|h| h.to_string()));
    opt(
        "--zenoh-credential-file",
        z.zenoh_credential_file
            .as_ref()
            .map(|p| p.display().to_string()),
    );
    for l in &z.zenoh_listen {
        a.extend(["--zenoh-listen".into(), l.clone()]);
    }
    for l in &z.zenoh_connect {
        a.extend(["--zenoh-connect".into(), l.clone()]);
    }
    if z.zenoh_allow_swap {
        a.push("--zenoh-allow-swap".into());
    }
    a
}

/// The file a bridge writes once its session is up: `bridge.ready` beside the run's
/// `config.json` (its `--config`).
pub fn bridge_ready_file(config_json: &Path) -> std::path::PathBuf {
    config_json.with_file_name("bridge.ready")
}

/// Checks `run --zenoh`'s flags before anything starts.
pub fn check_run_flags(z: &ZenohRun) -> anyhow::Result<()> {
    if let Some(h) = &z.zenoh_host {
        segment(h, "--zenoh-host")?;
    }
    if let Some(hz) = z.zenoh_state_hz {
        if !(1.0..=1000.0).contains(&hz) {
            bail!("--zenoh-state-hz {hz} is invalid: give 1 to 1000 states per second (the default is 50)");
        }
    }
    if let Some(f) = &z.zenoh_credential_file {
        credential(f)?;
    }
    if let Some(f) = &z.zenoh_config {
        zenoh::Config::from_file(f)
            .map_err(|e| anyhow::anyhow!("--zenoh-config {}: {e}", f.display()))?;
    }
    Ok(())
}

/// The credential in `file`: its first line, at least 16 characters.
pub fn credential(file: &Path) -> anyhow::Result<String> {
    let text = runtime::stackfile::read_bounded(file, "the credential file", 64 * 1024)?;
    let c = text.lines().next().unwrap_or("").trim().to_string();
    if c.len() < 16 {
        bail!(
            "the credential in {} is {} characters long: give at least 16 (e.g. `head -c 24 /dev/urandom | base64 > {}`)",
            file.display(),
            c.len(),
            file.display()
        );
    }
    Ok(c)
}

/// Equal in time independent of where they differ.
fn same_secret(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}
