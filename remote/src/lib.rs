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

/// What the bridge counted (written to its log at the end).
#[derive(Debug, Default, serde::Serialize)]
struct BridgeCounters {
    telemetry_sent: u64,
    /// Snapshots the bridge never saw (gaps in their numbers)
    telemetry_missed: u64,
    events_sent: u64,
    rosters_sent: u64,
    states_sent: u64,
    /// Puts zenoh refused
    put_errors: u64,
    status_queries: u64,
    swap_queries: u64,
    swaps_refused: u64,
}

fn put<T: Plain>(p: &zenoh::pubsub::Publisher<'_>, v: &T, errors: &mut u64) {
    let enc = zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM.with_schema(T::NAME);
    if p.put(as_bytes(v).to_vec()).encoding(enc).wait().is_err() {
        *errors += 1;
    }
}

/// Opens a local service, retrying while the stack starts (bounded).
fn retry<T>(what: &str, mut f: impl FnMut() -> Result<T, services::IpcError>) -> anyhow::Result<T> {
    let t0 = Instant::now();
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) if t0.elapsed() > Duration::from_secs(20) => {
                bail!("{what}: {e} (the stack did not come up within 20 s)")
            }
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

/// `supervisor bridge`: runs until the stack ends or a termination signal.
pub fn bridge(a: &BridgeArgs) -> anyhow::Result<()> {
    ipc_types::os::rt::as_viewer();
    let z = &a.zenoh;
    let host = z.zenoh_host.clone().unwrap_or_else(host_name);
    segment(&host, "the host")?;
    segment(&a.run_id, "the run id")?;
    let run = a.run_id.as_str();
    let listen = if z.zenoh_listen.is_empty() && z.zenoh_config.is_none() {
        vec![DEFAULT_ENDPOINT.to_string()]
    } else {
        z.zenoh_listen.clone()
    };
    let cfg = config(z.zenoh_config.as_deref(), "peer", &listen, &z.zenoh_connect)?;
    let session = zenoh::open(cfg)
        .wait()
        .map_err(zerr("opening the zenoh session"))?;
    let state_period = Duration::from_secs_f64(1.0 / z.zenoh_state_hz.unwrap_or(50.0));
    let credential = match (&z.zenoh_credential_file, z.zenoh_allow_swap) {
        (Some(f), true) => Some(credential(f)?),
        _ => None,
    };
    ipc_types::say!(
        "bridge: run {run} on zenoh as edrm/{host}/{run}/…; remote swaps {}",
        if credential.is_some() {
            "allowed with the credential"
        } else {
            "refused"
        }
    );
    // Found by `list --zenoh` through its liveliness token (gone with the session).
    let _alive = session
        .liveliness()
        .declare_token(key(&host, run, "alive"))
        .wait()
        .map_err(zerr("declaring the liveliness token"))?;
    // The session is open (its endpoints bound) and announced: the supervisor waits for
    // this before it starts the stack, so a bridge that cannot come up stops the run
    // before it begins.
    let ready = bridge_ready_file(&a.config);
    std::fs::write(&ready, format!("{}\n", std::process::id()))
        .with_context(|| format!("writing {}", ready.display()))?;
    // Queries on their own thread: a swap takes seconds, the streams go on.
    let queries = {
        let session = session.clone();
        let (host, run, config) = (host.clone(), run.to_string(), a.config.clone());
        std::thread::Builder::new()
            .name("bridge-queries".into())
            .spawn(move || answer_queries(&session, &host, &run, credential.as_deref(), &config))?
    };
    let counters = stream(&session, &host, run, state_period);
    ipc_types::detail!("bridge: streams ended; closing the session");
    let _ = session.close().wait();
    ipc_types::detail!("bridge: session closed");
    let q = queries.join().unwrap_or_default();
    let mut c = counters?;
    c.status_queries = q.status_queries;
    c.swap_queries = q.swap_queries;
    c.swaps_refused = q.swaps_refused;
    ipc_types::say!(
        "bridge: done: {}",
        serde_json::to_string(&c).unwrap_or_default()
    );
    Ok(())
}

/// The run's local streams the bridge republishes, subscribed.
struct Local {
    _node: services::StackNode,
    tele: iceoryx2::port::subscriber::Subscriber<services::Svc, Telemetry, ()>,
    events: iceoryx2::port::subscriber::Subscriber<services::Svc, EventMessage, ()>,
    roster: iceoryx2::port::subscriber::Subscriber<services::Svc, Roster, ()>,
    states: iceoryx2::port::subscriber::Subscriber<services::Svc, JointState, ()>,
}

impl Local {
    fn open(run: &str) -> anyhow::Result<Local> {
        let node = services::node(run, &format!("bridge-{}", std::process::id()))?;
        let tele = retry("opening the telemetry", || {
            services::telemetry(&node, run, false)
        })?;
        let tele = services::subscriber(&tele, 4, "telemetry")?;
        // The stack's writer thread creates its events before its telemetry; each is
        // still waited for, so that a stack that makes them in another order, or a
        // slow start, is not a bridge that dies at once.
        let events = retry("opening the events", || services::events(&node, run, false))?;
        let events = services::subscriber(&events, services::EVENT_HISTORY, "events")?;
        let roster = retry("opening the roster", || services::roster(&node, run))?
            .subscriber_builder()
            .create()
            .map_err(|e| services::IpcError::new("creating the roster subscriber", e))?;
        let states = services::subscriber(&services::state(&node, run)?, 16, "state")?;
        Ok(Local {
            _node: node,
            tele,
            events,
            roster,
            states,
        })
    }
}

/// Republishes the local streams until the stack is gone.
fn stream(
    session: &zenoh::Session,
    host: &str,
    run: &str,
    state_period: Duration,
) -> anyhow::Result<BridgeCounters> {
    let local = Local::open(run)?;
    let (tele, events, roster, states) = (&local.tele, &local.events, &local.roster, &local.states);
    let decl = |leaf: &str| {
        session
            .declare_publisher(key(host, run, leaf))
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .wait()
            .map_err(zerr("declaring a publisher"))
    };
    let (p_tele, p_events, p_roster, p_state) = (
        decl("telemetry")?,
        decl("events")?,
        decl("roster")?,
        decl("state")?,
    );
    let mut c = BridgeCounters::default();
    let mut last_tele: Option<u64> = None;
    let mut last_state_put = Instant::now() - state_period;
    let mut newest_state: Option<JointState> = None;
    let mut silent_since: Option<Instant> = None;
    loop {
        if ipc_types::os::signals::termination_requested() {
            break;
        }
        let mut latest: Option<Telemetry> = None;
        while let Ok(Some(t)) = tele.receive() {
            latest = Some(*t);
        }
        if let Some(t) = latest {
            if let Some(prev) = last_tele {
                c.telemetry_missed += t.seq.saturating_sub(prev + 1);
            }
            last_tele = Some(t.seq);
            put(&p_tele, &t, &mut c.put_errors);
            c.telemetry_sent += 1;
            silent_since = None;
        } else if silent_since.is_none() {
            silent_since = Some(Instant::now());
        }
        while let Ok(Some(e)) = events.receive() {
            put::<EventMessage>(&p_events, &e, &mut c.put_errors);
            c.events_sent += 1;
        }
        while let Ok(Some(r)) = roster.receive() {
            put::<Roster>(&p_roster, &r, &mut c.put_errors);
            c.rosters_sent += 1;
        }
        while let Ok(Some(s)) = states.receive() {
            newest_state = Some(*s);
        }
        if last_state_put.elapsed() >= state_period {
            if let Some(s) = newest_state.take() {
                put(&p_state, &s, &mut c.put_errors);
                c.states_sent += 1;
                last_state_put = Instant::now();
            }
        }
        // The stack is gone: its telemetry silent for 2 s and its control service gone.
        if silent_since.is_some_and(|t| t.elapsed() > Duration::from_secs(2))
            && !services::running_stacks()
                .map(|ids| ids.iter().any(|id| id == run))
                .unwrap_or(false)
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(c)
}

/// A remote swap request (JSON on `edrm/<host>/<run>/swap`).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct RemoteSwap {
    pub joint: usize,
    #[serde(default)]
    pub law: Option<edrm_config::config::LawId>,
    pub gains: Option<String>,
    /// A path on the stack's host
    pub exec: Option<PathBuf>,
    pub timeout_s: f64,
    /// The credential configured for remote swaps
    pub credential: Option<String>,
}

/// A remote swap's answer.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct RemoteAnswer {
    pub ok: bool,
    pub text: String,
    pub elapsed_us: u64,
}

/// Answers `status`, `config` and `swap` queries until the session closes.
fn answer_queries(
    session: &zenoh::Session,
    host: &str,
    run: &str,
    credential: Option<&str>,
    config: &Path,
) -> BridgeCounters {
    let mut c = BridgeCounters::default();
    let Ok(q) = session.declare_queryable(key(host, run, "*")).wait() else {
        ipc_types::alarm!("bridge: no queryable: status and swap will not be answered");
        return c;
    };
    loop {
        let query = match q.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(query)) => query,
            Ok(None) => {
                if ipc_types::os::signals::termination_requested() {
                    break;
                }
                continue;
            }
            Err(_) => break, // the session closed
        };
        let leaf = query
            .key_expr()
            .as_str()
            .rsplit('/')
            .next()
            .unwrap_or("")
            .to_string();
        ipc_types::detail!("bridge: query {} ({leaf})", query.key_expr());
        let answer: Result<String, String> = match leaf.as_str() {
            "status" => {
                c.status_queries += 1;
                ask(
                    run,
                    wire::messages::ControlRequest::empty(ControlKind::Status),
                    Duration::from_secs(2),
                )
                .and_then(|r| client::status_of(&r))
                .map_err(|e| format!("{e:#}"))
                .map(|mut v| {
                    v["host"] = serde_json::json!(host);
                    v.to_string()
                })
            }
            // Read when asked: the stack writes it as it starts, beside the bridge.
            "config" => std::fs::read_to_string(config)
                .map_err(|e| format!("the run's configuration {}: {e}", config.display())),
            "swap" => {
                c.swap_queries += 1;
                let bytes = query
                    .payload()
                    .map(|p| p.to_bytes().to_vec())
                    .unwrap_or_default();
                let a = remote_swap(run, credential, &bytes);
                if !a.ok {
                    c.swaps_refused += 1;
                }
                ipc_types::say!("bridge: remote swap: {}", a.text);
                Ok(serde_json::to_string(&a).unwrap_or_default())
            }
            other => Err(format!("no such query: {other} (status, config, swap)")),
        };
        // Replies go out on the concrete key (the query's may be a wildcard: `list`).
        let k = key(host, run, &leaf);
        let sent = match answer {
            Ok(text) => query.reply(k, text).wait(),
            Err(e) => query.reply_err(e).wait(),
        };
        match sent {
            Err(e) => ipc_types::alarm!("bridge: a reply was not sent: {e}"),
            Ok(()) => ipc_types::detail!("bridge: replied to {leaf}"),
        }
    }
    c
}

/// Judges and forwards a remote swap.
fn remote_swap(run: &str, credential: Option<&str>, payload: &[u8]) -> RemoteAnswer {
    let refuse = |text: String| RemoteAnswer {
        ok: false,
        text,
        elapsed_us: 0,
    };
    let Some(want) = credential else {
        return refuse("remote swaps are not allowed by this stack (it was started without --zenoh-allow-swap)".into());
    };
    let r: RemoteSwap = match serde_json::from_slice(payload) {
        Ok(r) => r,
        Err(e) => return refuse(format!("not a swap request: {e}")),
    };
    if !r
        .credential
        .as_deref()
        .is_some_and(|c| same_secret(c, want))
    {
        return refuse("the swap request's credential is missing or wrong: refused".into());
    }
    let args = SwapArgs {
        run_id: run.to_string(),
        joint: Some(r.joint),
        prepare: None,
        law: r.law,
        gains: r.gains,
        exec: r.exec,
        timeout: r.timeout_s.clamp(0.1, 3600.0),
        zenoh: None,
        credential_file: None,
        client: ZenohClient::default(),
    };
    let req = match swap_request(&args) {
        Ok(req) => req,
        Err(e) => return refuse(format!("{e:#}")),
    };
    match ask(run, req, Duration::from_secs_f64(args.timeout)) {
        Ok(resp) => RemoteAnswer {
            ok: resp.ok == 1,
            text: read_text(&resp.text, resp.len),
            elapsed_us: resp.elapsed_us,
        },
        Err(e) => refuse(format!("{e:#}")),
    }
}

/// How long a client waits for its session to learn of a matching queryable.
pub const DISCOVERY: Duration = Duration::from_secs(5);

/// One query on `sel`, once a queryable matching it is known (at most [`DISCOVERY`]:
/// a query sent before the session learnt of the bridge would find nobody, and a swap
/// cannot be sent twice); the replies' texts (errors as `Err`). `None`: nobody matches.
fn get(
    session: &zenoh::Session,
    sel: &str,
    payload: Option<String>,
    timeout: Duration,
) -> anyhow::Result<Option<Vec<Result<String, String>>>> {
    let querier = session
        .declare_querier(sel)
        .timeout(timeout)
        .wait()
        .map_err(zerr("declaring the querier"))?;
    let t0 = Instant::now();
    loop {
        let matching = querier
            .matching_status()
            .wait()
            .map_err(zerr("asking for matching queryables"))?
            .matching();
        if matching {
            break;
        }
        if t0.elapsed() > DISCOVERY {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut b = querier.get();
    if let Some(p) = payload {
        b = b.payload(p);
    }
    let replies = b.wait().map_err(zerr("sending the query"))?;
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv() {
        out.push(match reply.result() {
            Ok(s) => s
                .payload()
                .try_to_string()
                .map(|t| t.to_string())
                .map_err(|e| e.to_string()),
            Err(e) => Err(e
                .payload()
                .try_to_string()
                .map(|t| t.to_string())
                .unwrap_or_default()),
        });
    }
    Ok(Some(out))
}

/// The one answer of `HOST/RUN` to `leaf` (with `payload`), or why there is none.
fn ask_one(
    session: &zenoh::Session,
    host: &str,
    run: &str,
    leaf: &str,
    payload: Option<String>,
    timeout: Duration,
) -> anyhow::Result<String> {
    let unreachable = || {
        anyhow::anyhow!(
            "no answer from {host}/{run} on zenoh (is its bridge reachable? `supervisor list --zenoh` shows the stacks that answer)"
        )
    };
    let replies = get(session, &key(host, run, leaf), payload, timeout)?.ok_or_else(unreachable)?;
    let first = replies.into_iter().next().ok_or_else(unreachable)?;
    first.map_err(|e| anyhow::anyhow!("{host}/{run}: {e}"))
}

/// The `(host, run)` of every bridge whose liveliness token `session` learns of. A
/// query sent as the session opens can come back empty before the bridge or router it
/// reached has told it of any token (in one CI run a stack one `list` had shown was
/// missing from the next), so an empty answer is asked again for up to [`DISCOVERY`].
fn bridges(session: &zenoh::Session) -> anyhow::Result<Vec<(String, String)>> {
    let t0 = Instant::now();
    loop {
        let tokens = session
            .liveliness()
            .get("edrm/*/*/alive")
            .timeout(QUERY_TIMEOUT)
            .wait()
            .map_err(zerr("asking for the bridges"))?;
        let mut stacks = Vec::new();
        while let Ok(reply) = tokens.recv() {
            if let Ok(sample) = reply.result() {
                let parts: Vec<&str> = sample.key_expr().as_str().split('/').collect();
                if let [_, host, run, _] = parts[..] {
                    stacks.push((host.to_string(), run.to_string()));
                }
            }
        }
        if !stacks.is_empty() || t0.elapsed() > DISCOVERY {
            return Ok(stacks);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `supervisor list --zenoh`: every stack whose bridge answers (after up to
/// [`DISCOVERY`] of asking when none does).
pub fn list(c: &ZenohClient) -> anyhow::Result<()> {
    let session = client_session(c)?;
    // The bridges reachable, by their liveliness tokens; then each one's status.
    let stacks = bridges(&session)?;
    let mut rows: Vec<serde_json::Value> = Vec::new();
    for (host, run) in &stacks {
        match ask_one(&session, host, run, "status", None, QUERY_TIMEOUT)
            .and_then(|t| Ok(serde_json::from_str::<serde_json::Value>(&t)?))
        {
            Ok(v) => rows.push(v),
            Err(e) => rows.push(serde_json::json!({"host": host, "run_id": run, "verdict_so_far": format!("(not answering: {e})")})),
        }
    }
    let _ = session.close().wait();
    rows.sort_by_key(|v| (v["host"].to_string(), v["run_id"].to_string()));
    if rows.is_empty() {
        ipc_types::tell!(
            "no stack answered on zenoh (asked for {} s)",
            DISCOVERY.as_secs()
        );
        return Ok(());
    }
    ipc_types::tell!(
        "{:<16} {:<30} {:<9} {:>6} {:>6} {:<8} {:>9}  verdict so far",
        "host",
        "run id",
        "mode",
        "rate",
        "joints",
        "laws",
        "uptime s"
    );
    let f = client::field;
    for v in rows {
        ipc_types::tell!(
            "{:<16} {:<30} {:<9} {:>6} {:>6} {:<8} {:>9}  {}",
            f(&v["host"]),
            f(&v["run_id"]),
            f(&v["mode"]),
            f(&v["rate_hz"]),
            f(&v["joints"]),
            f(&v["laws"]),
            f(&v["uptime_s"]),
            f(&v["verdict_so_far"])
        );
    }
    Ok(())
}

/// The remote status JSON of `HOST/RUN`.
pub fn status_json(c: &ZenohClient, target_s: &str) -> anyhow::Result<serde_json::Value> {
    let (host, run) = target(target_s)?;
    let session = client_session(c)?;
    let text = ask_one(&session, &host, &run, "status", None, QUERY_TIMEOUT);
    let _ = session.close().wait();
    let text = text?;
    serde_json::from_str(&text)
        .with_context(|| format!("the status of {host}/{run} is not JSON: {text}"))
}

/// `supervisor swap --zenoh HOST/RUN`: the same answer as a local swap.
pub fn swap(
    c: &ZenohClient,
    target_s: &str,
    a: &SwapArgs,
    credential_file: Option<&Path>,
) -> anyhow::Result<()> {
    let (host, run) = target(target_s)?;
    let credential = credential_file.map(credential).transpose()?;
    let req = RemoteSwap {
        joint: a.joint.context("--joint is needed")?,
        law: a.law.clone(),
        gains: a.gains.clone(),
        exec: a.exec.clone(),
        timeout_s: a.timeout,
        credential,
    };
    let session = client_session(c)?;
    let text = ask_one(
        &session,
        &host,
        &run,
        "swap",
        Some(serde_json::to_string(&req)?),
        Duration::from_secs_f64(a.timeout + 5.0),
    );
    let _ = session.close().wait();
    let text = text?;
    let ans: RemoteAnswer = serde_json::from_str(&text)?;
    if ans.ok {
        ipc_types::tell!(
            "{} (request answered in {:.1} ms)",
            ans.text,
            ans.elapsed_us as f64 / 1000.0
        );
        Ok(())
    } else {
        bail!("swap failed: {}", ans.text)
    }
}

/// A remote run's telemetry and events for `top --zenoh`.
pub struct RemoteFeed {
    session: zenoh::Session,
    telemetry:
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    events: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl RemoteFeed {
    /// Subscribes to `HOST/RUN`.
    pub fn open(c: &ZenohClient, target_s: &str) -> anyhow::Result<RemoteFeed> {
        let (host, run) = target(target_s)?;
        let session = client_session(c)?;
        let telemetry = session
            .declare_subscriber(key(&host, &run, "telemetry"))
            .wait()
            .map_err(zerr("subscribing"))?;
        let events = session
            .declare_subscriber(key(&host, &run, "events"))
            .wait()
            .map_err(zerr("subscribing"))?;
        Ok(RemoteFeed {
            session,
            telemetry,
            events,
        })
    }
}

impl top::Feed for RemoteFeed {
    fn read(&mut self, view: &mut top::View) -> anyhow::Result<bool> {
        let mut got = false;
        while let Ok(Some(s)) = self.telemetry.try_recv() {
            if let Some(t) = from_bytes::<Telemetry>(&s.payload().to_bytes()) {
                view.take(t, Instant::now());
                got = true;
            }
        }
        while let Ok(Some(s)) = self.events.try_recv() {
            if let Some(e) = from_bytes::<EventMessage>(&s.payload().to_bytes()) {
                view.event(&e);
            }
        }
        Ok(got)
    }
}

impl Drop for RemoteFeed {
    fn drop(&mut self) {
        let _ = self.session.close().wait();
    }
}

type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// What came on the telemetry, events, roster and state subscriptions, into `rec`;
/// `counts` per subscription. Whether a telemetry snapshot came.
fn drain_into(
    rec: &mut runtime::recording::Recorder,
    [tele, events, roster, state]: [&Sub; 4],
    counts: &mut [u64; 4],
) -> bool {
    let mut any = false;
    while let Ok(Some(s)) = tele.try_recv() {
        if let Some(t) = from_bytes::<Telemetry>(&s.payload().to_bytes()) {
            rec.telemetry(&t);
            counts[0] += 1;
            any = true;
        }
    }
    while let Ok(Some(s)) = events.try_recv() {
        if let Some(e) = from_bytes::<EventMessage>(&s.payload().to_bytes()) {
            // The wire's event carries its severity and text, not its tags: a remote
            // recording's events are untagged (the soak checks a local one).
            let tags = wire::messages::EventTags::default();
            rec.event(e.t_s, e.severity(), &tags, e.text());
            counts[1] += 1;
        }
    }
    while let Ok(Some(s)) = roster.try_recv() {
        if let Some(r) = from_bytes::<Roster>(&s.payload().to_bytes()) {
            rec.entry(&runtime::recording::Entry::Roster(r));
            counts[2] += 1;
        }
    }
    while let Ok(Some(s)) = state.try_recv() {
        if let Some(st) = from_bytes::<JointState>(&s.payload().to_bytes()) {
            rec.entry(&runtime::recording::Entry::State(st));
            counts[3] += 1;
        }
    }
    any
}

/// `supervisor record --zenoh HOST/RUN OUT.mcap`: the remote telemetry, events, roster
/// and decimated states into MCAP (the recording's format), until the run's telemetry
/// stops for 3 s, `--duration` passes, or a termination signal.
pub fn record(
    c: &ZenohClient,
    target_s: &str,
    out: &Path,
    duration_s: Option<f64>,
) -> anyhow::Result<()> {
    let (host, run) = target(target_s)?;
    let session = client_session(c)?;
    // The run's configuration first (the recording carries it).
    let config_json = ask_one(&session, &host, &run, "config", None, QUERY_TIMEOUT)?;
    let cfg: edrm_config::config::RunConfig =
        serde_json::from_str(&config_json).with_context(|| {
            format!("the configuration of {host}/{run} is not one this supervisor reads")
        })?;
    let toml = runtime::stackfile::to_toml(&cfg)?;
    let mut rec = runtime::recording::Recorder::create(out, cfg.joints(), &toml, &config_json)?;
    let sub = |leaf: &str| {
        session
            .declare_subscriber(key(&host, &run, leaf))
            .wait()
            .map_err(zerr("subscribing"))
    };
    let (tele, events, roster, state) = (
        sub("telemetry")?,
        sub("events")?,
        sub("roster")?,
        sub("state")?,
    );
    let started = Instant::now();
    let mut last = Instant::now();
    let mut counts = [0u64; 4];
    loop {
        let any = drain_into(&mut rec, [&tele, &events, &roster, &state], &mut counts);
        if any {
            last = Instant::now();
        }
        let over = duration_s.is_some_and(|d| started.elapsed().as_secs_f64() >= d);
        let gone = counts[0] > 0 && last.elapsed() > Duration::from_secs(3);
        let never = counts[0] == 0 && started.elapsed() > Duration::from_secs(10);
        if over || gone || ipc_types::os::signals::termination_requested() {
            break;
        }
        if never {
            bail!("no telemetry from {host}/{run} within 10 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = session.close().wait();
    rec.finish()
        .map_err(|e| anyhow::anyhow!("the recording failed: {e}"))?;
    ipc_types::tell!(
        "recorded {host}/{run} into {}: {} telemetry snapshots, {} events, {} rosters, {} states",
        out.display(),
        counts[0],
        counts[1],
        counts[2],
        counts[3]
    );
    Ok(())
}
