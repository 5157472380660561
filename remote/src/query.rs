//! The clients' side: finding bridges, asking them, a remote `top` feed and recording.

use super::*;
use wire::status_report::StatusReport;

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
    let mut rows: Vec<(String, String, Result<StatusReport, String>)> = Vec::new();
    for (host, run) in &stacks {
        let report = ask_one(&session, host, run, "status", None, QUERY_TIMEOUT)
            .and_then(|t| Ok(serde_json::from_str::<serde_json::Value>(&t)?))
            .map_err(|e| format!("{e:#}"))
            .and_then(|v| StatusReport::from_json(&v));
        rows.push((host.clone(), run.clone(), report));
    }
    let _ = session.close().wait();
    rows.sort_by(|a, b| (&a.0, &a.1).cmp(&(&b.0, &b.1)));
    if rows.is_empty() {
        edrm_os::tell!(
            "no stack answered on zenoh (asked for {} s)",
            DISCOVERY.as_secs()
        );
        return Ok(());
    }
    edrm_os::tell!(
        "{:<16} {:<30} {:<9} {:>6} {:>6} {:<8} {:>9}  verdict so far",
        "host",
        "run id",
        "mode",
        "rate",
        "joints",
        "laws",
        "uptime s"
    );
    for (host, run, report) in rows {
        match report {
            Ok(v) => edrm_os::tell!(
                "{:<16} {:<30} {:<9} {:>6} {:>6} {:<8} {:>9}  {}",
                host,
                v.run_id,
                client::shown(&v.mode),
                v.rate_hz,
                v.joints,
                v.laws,
                client::shown(&v.uptime_s),
                v.verdict_so_far
            ),
            Err(e) => edrm_os::tell!("{host:<16} {run:<30} (not answering: {e})"),
        }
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
        edrm_os::tell!(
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
        if over || gone || edrm_os::signals::termination_requested() {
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
    edrm_os::tell!(
        "recorded {host}/{run} into {}: {} telemetry snapshots, {} events, {} rosters, {} states",
        out.display(),
        counts[0],
        counts[1],
        counts[2],
        counts[3]
    );
    Ok(())
}
