//! The bridge: the run's telemetry, events, roster and states republished on zenoh,
//! and the queries (`status`, `config`, `swap`) answered through the control service.

use super::*;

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

/// The bridge's session configuration: the file's, or a peer listening on the given
/// endpoints ([`DEFAULT_ENDPOINT`] when none is given).
fn bridge_config(z: &flags::ZenohRun) -> anyhow::Result<zenoh::Config> {
    let listen = if z.zenoh_listen.is_empty() && z.zenoh_config.is_none() {
        vec![DEFAULT_ENDPOINT.to_string()]
    } else {
        z.zenoh_listen.clone()
    };
    config(z.zenoh_config.as_deref(), "peer", &listen, &z.zenoh_connect)
}

impl BridgeCounters {
    /// The query thread's counts `q`.
    fn take_queries(&mut self, q: BridgeCounters) {
        self.status_queries = q.status_queries;
        self.swap_queries = q.swap_queries;
        self.swaps_refused = q.swaps_refused;
    }
}

/// `supervisor bridge`: runs until the stack ends or a termination signal.
pub fn bridge(a: &BridgeArgs) -> anyhow::Result<()> {
    edrm_os::rt::as_viewer();
    let z = &a.zenoh;
    let host = z.zenoh_host.clone().unwrap_or_else(host_name);
    segment(&host, "the host")?;
    segment(&a.run_id, "the run id")?;
    let run = a.run_id.as_str();
    let cfg = bridge_config(z)?;
    let session = zenoh::open(cfg)
        .wait()
        .map_err(zerr("opening the zenoh session"))?;
    let state_period = Duration::from_secs_f64(1.0 / z.zenoh_state_hz.unwrap_or(50.0));
    let credential = match (&z.zenoh_credential_file, z.zenoh_allow_swap) {
        (Some(f), true) => Some(credential(f)?),
        _ => None,
    };
    edrm_os::say!(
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
    edrm_os::detail!("bridge: streams ended; closing the session");
    let _ = session.close().wait();
    edrm_os::detail!("bridge: session closed");
    let mut c = counters?;
    c.take_queries(queries.join().unwrap_or_default());
    edrm_os::say!(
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

/// The stack is gone: its telemetry silent (since `silent_since`) for 2 s and its
/// control service gone.
fn stack_gone(run: &str, silent_since: Option<Instant>) -> bool {
    silent_since.is_some_and(|t| t.elapsed() > Duration::from_secs(2))
        && !services::running_stacks()
            .map(|ids| ids.iter().any(|id| id == run))
            .unwrap_or(false)
}

/// The newest of the samples `sub` holds, all taken.
fn newest<T: Copy + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    sub: &iceoryx2::port::subscriber::Subscriber<services::Svc, T, ()>,
) -> Option<T> {
    let mut latest = None;
    while let Ok(Some(v)) = sub.receive() {
        latest = Some(*v);
    }
    latest
}

/// Puts every sample `sub` holds on `p`; how many.
fn forward_all<T: Plain + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    sub: &iceoryx2::port::subscriber::Subscriber<services::Svc, T, ()>,
    p: &zenoh::pubsub::Publisher<'_>,
    errors: &mut u64,
) -> u64 {
    let mut n = 0;
    while let Ok(Some(v)) = sub.receive() {
        put::<T>(p, &v, errors);
        n += 1;
    }
    n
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
        if edrm_os::signals::termination_requested() {
            break;
        }
        if let Some(t) = newest(tele) {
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
        c.events_sent += forward_all(events, &p_events, &mut c.put_errors);
        c.rosters_sent += forward_all(roster, &p_roster, &mut c.put_errors);
        newest_state = newest(states).or(newest_state);
        if last_state_put.elapsed() >= state_period {
            if let Some(s) = newest_state.take() {
                put(&p_state, &s, &mut c.put_errors);
                c.states_sent += 1;
                last_state_put = Instant::now();
            }
        }
        if stack_gone(run, silent_since) {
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
        edrm_os::alarm!("bridge: no queryable: status and swap will not be answered");
        return c;
    };
    loop {
        let query = match q.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(query)) => query,
            Ok(None) => {
                if edrm_os::signals::termination_requested() {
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
        edrm_os::detail!("bridge: query {} ({leaf})", query.key_expr());
        let answer = answer_one(&leaf, &query, (host, run), credential, config, &mut c);
        // Replies go out on the concrete key (the query's may be a wildcard: `list`).
        let k = key(host, run, &leaf);
        let sent = match answer {
            Ok(text) => query.reply(k, text).wait(),
            Err(e) => query.reply_err(e).wait(),
        };
        match sent {
            Err(e) => edrm_os::alarm!("bridge: a reply was not sent: {e}"),
            Ok(()) => edrm_os::detail!("bridge: replied to {leaf}"),
        }
    }
    c
}

/// The answer to one query of leaf `leaf` (`status`, `config`, `swap`), counted in `c`.
fn answer_one(
    leaf: &str,
    query: &zenoh::query::Query,
    (host, run): (&str, &str),
    credential: Option<&str>,
    config: &Path,
    c: &mut BridgeCounters,
) -> Result<String, String> {
    match leaf {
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
            edrm_os::say!("bridge: remote swap: {}", a.text);
            Ok(serde_json::to_string(&a).unwrap_or_default())
        }
        other => Err(format!("no such query: {other} (status, config, swap)")),
    }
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
