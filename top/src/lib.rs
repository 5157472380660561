//! `supervisor top --run-id ID`: a live terminal view of a running stack (ratatui).
//!
//! It reads the run's telemetry and events, which the supervisor's record writer sends
//! off the loop: from the run's watch socket (a connect and reads, no iceoryx2 node:
//! [`ipc_types::watch_socket`]), or, where there is none (or with `--via-service`),
//! from its telemetry and events services (`edrm/<run>/telemetry`, `edrm/<run>/events`).
//! Either way the loop never sees a viewer, and any number of viewers (up to
//! [`ipc_types::services::MAX_VIEWERS`] at once) may come and go. `--once` prints one
//! frame as text and leaves (for scripts, and for a terminal that is not one).
#![forbid(unsafe_code)]

use anyhow::{bail, Context as _};
use ipc_types::services;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Row, Table, Wrap};
use ratatui::Frame;
use std::collections::VecDeque;
use std::time::{Duration, Instant};
use wire::messages::{
    hop_name, law_name_of, mode_from_code, EventMessage, Severity, ShadowKind, Telemetry,
    HOP_PER_JOINT,
};

/// Snapshots of history a sparkline shows.
pub const SPARK_POINTS: usize = 40;
/// Events the view keeps.
const EVENTS_KEPT: usize = 200;
/// How long `--once` waits for the first snapshot.
pub const FIRST_SNAPSHOT: Duration = Duration::from_secs(5);
/// No snapshot for this long: the view says the run ended or stalls.
const STALE: Duration = Duration::from_secs(2);

/// `supervisor top`'s arguments (the feed's own flags, local or zenoh, are the caller's).
#[derive(Debug, Clone, clap::Args)]
pub struct TopArgs {
    /// The running stack (see `supervisor list`)
    #[arg(long, required_unless_present = "zenoh", default_value = "")]
    pub run_id: String,
    /// Print one frame as text and leave (no terminal needed)
    #[arg(long)]
    pub once: bool,
    /// Width and height of the `--once` frame [columns, rows]
    #[arg(long, num_args = 2, value_names = ["COLS", "ROWS"], default_values_t = [120, 44])]
    pub size: Vec<u16>,
    /// Subscribe to the run's telemetry and events services (an iceoryx2 node) instead
    /// of reading its watch socket (what `bench --observe` compares)
    #[arg(long, hide = true)]
    pub via_service: bool,
}

/// What the view shows: the latest snapshot, a history per hop, the recent events.
#[derive(Default)]
pub struct View {
    /// The run id
    pub run_id: String,
    /// The latest snapshot
    pub latest: Option<Telemetry>,
    /// When it came
    pub latest_at: Option<Instant>,
    /// Per hop: the last whole second's p99 [ns], one per new window
    pub p99_history: Vec<VecDeque<u64>>,
    /// The events, oldest first
    pub events: VecDeque<(f64, Severity, String)>,
    /// The deadline misses of the previous snapshot (for misses per snapshot)
    pub misses_history: VecDeque<u64>,
    last_window: Option<u64>,
    next_event: u64,
    prev_misses: u64,
}

impl View {
    /// An empty view of `run_id`.
    pub fn new(run_id: &str) -> Self {
        View {
            run_id: run_id.to_string(),
            p99_history: vec![VecDeque::new(); wire::messages::TELEMETRY_HOPS],
            ..View::default()
        }
    }

    /// Takes a snapshot: a new last-second window extends each hop's history.
    pub fn take(&mut self, t: Telemetry, now: Instant) {
        if t.windows > 0 && self.last_window != Some(t.windows) {
            self.last_window = Some(t.windows);
            for (i, h) in self.p99_history.iter_mut().enumerate() {
                if t.last_second[i].count > 0 {
                    push_bounded(h, t.last_second[i].p99_ns, SPARK_POINTS);
                }
            }
            let new_misses = t.deadline_misses.saturating_sub(self.prev_misses);
            push_bounded(&mut self.misses_history, new_misses, SPARK_POINTS);
            self.prev_misses = t.deadline_misses;
        }
        self.latest = Some(t);
        self.latest_at = Some(now);
    }

    /// Takes an event, each once (by its number: a feed may deliver one again, as a
    /// late subscriber's history does).
    pub fn event(&mut self, e: &EventMessage) {
        if e.seq < self.next_event {
            return;
        }
        self.next_event = e.seq + 1;
        push_bounded(
            &mut self.events,
            (e.t_s, e.severity(), e.text().to_string()),
            EVENTS_KEPT,
        );
    }
}

fn push_bounded<T>(q: &mut VecDeque<T>, v: T, n: usize) {
    if q.len() == n {
        q.pop_front();
    }
    q.push_back(v);
}

/// A sparkline of `values` in block characters, scaled to their largest.
pub fn sparkline(values: &VecDeque<u64>) -> String {
    const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];
    let hi = values.iter().copied().max().unwrap_or(0).max(1);
    values
        .iter()
        .map(|&v| BARS[((v as u128 * 7 + hi as u128 / 2) / hi as u128) as usize])
        .collect()
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1000.0)
}

/// Draws the view into `f` (pure: the same view gives the same frame).
pub fn draw(f: &mut Frame, v: &View, now: Instant) {
    let Some(t) = &v.latest else {
        let p = Paragraph::new(format!(
            "waiting for the first telemetry snapshot of {} …   (q quits)",
            v.run_id
        ))
        .block(Block::default().borders(Borders::ALL).title(" edrm top "));
        f.render_widget(p, f.area());
        return;
    };
    let n = (t.joints as usize).min(edrm_config::MAX_JOINTS);
    let hops = HOP_PER_JOINT + 3 * n;
    let [head, hop_area, joint_area, event_area, foot] = Layout::vertical([
        Constraint::Length(5),
        Constraint::Length(hops as u16 + 3),
        Constraint::Length(n as u16 + 3),
        Constraint::Min(3),
        Constraint::Length(1),
    ])
    .areas(f.area());
    draw_counters(f, head, v, t, n, now);
    draw_hops(f, hop_area, v, t, hops);
    draw_joints(f, joint_area, t, n);
    draw_events(f, event_area, v);

    f.render_widget(
        Paragraph::new(
            " q quits · the view reads the run's telemetry off the loop; it never slows the loop",
        ),
        foot,
    );
}

/// The head's first line: the run, its clock and progress, and a warning when the
/// snapshots stopped.
fn status_line(v: &View, t: &Telemetry, n: usize, now: Instant) -> Vec<Span<'static>> {
    let stale = v
        .latest_at
        .map(|at| now.saturating_duration_since(at))
        .filter(|d| *d > STALE);
    let mode = match mode_from_code(t.mode) {
        Some(edrm_config::config::ClockMode::Lockstep) => "lockstep",
        Some(edrm_config::config::ClockMode::Realtime) => "realtime",
        None => "mode ?",
    };
    let mut status = vec![
        Span::styled(
            format!(" {} ", v.run_id),
            Style::default().add_modifier(Modifier::BOLD),
        ),
        Span::raw(format!(
            " {mode} {:.0} Hz, {} joints   up {:.1} s   period {} of {}   snapshot {}",
            t.rate_hz,
            n,
            t.uptime_ns as f64 * 1e-9,
            t.periods_recorded,
            t.periods_planned,
            t.seq
        )),
    ];
    if let Some(d) = stale {
        status.push(Span::styled(
            format!(
                "   no snapshot for {:.0} s: the run ended or stalls",
                d.as_secs_f64()
            ),
            Style::default().fg(Color::Yellow),
        ));
    }
    status
}

/// The head: the run, its clock and progress, the miss and rejection counters.
fn draw_counters(f: &mut Frame, area: Rect, v: &View, t: &Telemetry, n: usize, now: Instant) {
    let pct = if t.periods_recorded > 0 {
        100.0 * t.deadline_misses as f64 / t.periods_recorded as f64
    } else {
        0.0
    };
    let status = status_line(v, t, n, now);
    let miss_style = if t.deadline_misses > 0 {
        Style::default().fg(Color::Red)
    } else {
        Style::default().fg(Color::Green)
    };
    let counters = Line::from(vec![
        Span::styled(
            format!(
                " misses {} ({pct:.3} %), {} bursts, longest {} ",
                t.deadline_misses, t.miss_bursts, t.longest_miss_burst
            ),
            miss_style,
        ),
        Span::raw(sparkline(&v.misses_history)),
        Span::raw(format!(
            "   late commands {}   lost states {}",
            t.late_commands, t.lost_states
        )),
    ]);
    let more = Line::from(format!(
        " rejected {}   swaps {} (refused {})   warm spares {} ready of {}   events {}   telemetry samples dropped {}",
        t.rejected_commands, t.swaps, t.refused_swaps, t.spares_ready, t.spares, t.events, t.samples_dropped
    ));
    f.render_widget(
        Paragraph::new(vec![Line::from(status), counters, more])
            .block(Block::default().borders(Borders::ALL).title(" edrm top ")),
        area,
    );
}

/// Latency per hop: the last whole second and since the start, with a p99 sparkline.
fn draw_hops(f: &mut Frame, area: Rect, v: &View, t: &Telemetry, hops: usize) {
    let rows = (0..hops).map(|i| {
        let (w, s) = (&t.last_second[i], &t.since_start[i]);
        Row::new(vec![
            hop_name(i),
            us(w.p50_ns),
            us(w.p99_ns),
            us(w.max_ns),
            us(s.p50_ns),
            us(s.p99_ns),
            us(s.max_ns),
            s.count.to_string(),
            sparkline(&v.p99_history[i]),
        ])
    });
    let widths = [
        Constraint::Length(28),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(9),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Min(10),
    ];
    let header = Row::new(vec![
        "hop [µs]",
        "1s p50",
        "1s p99",
        "1s max",
        "all p50",
        "all p99",
        "all max",
        "count",
        "p99 per second",
    ])
    .style(Style::default().add_modifier(Modifier::BOLD));
    f.render_widget(
        Table::new(rows, widths).header(header).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" latency: the last whole second, and since the start "),
        ),
        area,
    );
}

/// Joint `j`'s row: who is in charge, who shadows it, its counters.
fn joint_row(j: usize, r: &wire::messages::JointTelemetry) -> Row<'static> {
    let active = if r.active_instance == 0 {
        "none (held / fallback)".to_string()
    } else {
        format!(
            "{} #{} pid {}",
            law_name_of(&r.active_law_name, r.active_law),
            r.active_instance,
            r.active_pid
        )
    };
    let shadow = match ShadowKind::from_code(r.shadow_kind) {
        Some(kind) => format!(
            "{} {} #{} pid {}",
            kind.name(),
            law_name_of(&r.shadow_law_name, r.shadow_law),
            r.shadow_instance,
            r.shadow_pid
        ),
        None => "-".into(),
    };
    Row::new(vec![
        j.to_string(),
        active,
        shadow,
        r.accepted.to_string(),
        r.late_answers.to_string(),
        r.rejected.to_string(),
        r.clamped.to_string(),
        format!("{}/{}/{}", r.deaths, r.liveness_failures, r.failovers),
    ])
}

/// Who drives each joint and who shadows it, their counters, and the last swap.
fn draw_joints(f: &mut Frame, area: Rect, t: &Telemetry, n: usize) {
    let jrows = t.joint[..n]
        .iter()
        .enumerate()
        .map(|(j, r)| joint_row(j, r));
    let jwidths = [
        Constraint::Length(5),
        Constraint::Length(28),
        Constraint::Length(34),
        Constraint::Length(9),
        Constraint::Length(6),
        Constraint::Length(9),
        Constraint::Length(8),
        Constraint::Min(12),
    ];
    let swap = last_swap(&t.last_swap);
    f.render_widget(
        Table::new(jrows, jwidths)
            .header(
                Row::new(vec![
                    "joint",
                    "in charge",
                    "shadow",
                    "answers",
                    "late",
                    "rejected",
                    "clamped",
                    "dead/hung/failover",
                ])
                .style(Style::default().add_modifier(Modifier::BOLD)),
            )
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .title(" joints ")
                    .title_bottom(swap),
            ),
        area,
    );
}

/// The last swap, as the joints table's foot says it.
fn last_swap(s: &wire::messages::SwapTelemetry) -> String {
    if s.done != 0 {
        format!(
            " last swap: joint {} {} → {}, requested at state {}, in charge from {}, {:.1} ms ({}: first answer {:.1}, vetted {:.1} ms), warm-up bump {:.2e} V ",
            s.joint,
            law_name_of(&s.from_law_name, s.from_law),
            law_name_of(&s.to_law_name, s.to_law),
            s.requested_seq,
            s.active_from_seq,
            s.request_to_active_ms,
            if s.from_spare != 0 { "spare" } else { "new process" },
            s.first_answer_ms,
            s.vetted_ms,
            s.warm_up_max_bump_v
        )
    } else {
        " no swap yet ".to_string()
    }
}

/// How many of the newest `events` (texts as shown) fit `rows` rows of `width`
/// characters, each wrapped over as many rows as it needs.
fn events_that_fit<'a>(
    events: impl DoubleEndedIterator<Item = &'a str>,
    rows: usize,
    width: usize,
) -> usize {
    let mut used = 0;
    let mut n = 0;
    for text in events.rev() {
        used += text.chars().count().div_ceil(width.max(1)).max(1);
        if used > rows {
            break;
        }
        n += 1;
    }
    n
}

/// The latest events that fit, each wrapped whole over the pane's width (issue 41: they
/// were cut at it): faults and security events in red, warnings in yellow.
fn draw_events(f: &mut Frame, area: Rect, v: &View) {
    let room = area.height.saturating_sub(2) as usize;
    let width = area.width.saturating_sub(2) as usize;
    let shown = |(at, _, text): &(f64, Severity, String)| format!("{at:>9.3} s  {text}");
    let texts: Vec<String> = v.events.iter().map(shown).collect();
    let n = events_that_fit(texts.iter().map(String::as_str), room, width);
    let lines: Vec<Line> = v
        .events
        .iter()
        .zip(texts)
        .skip(v.events.len() - n)
        .map(|((_, severity, _), text)| {
            let style = match severity {
                Severity::Fault | Severity::Security => Style::default().fg(Color::Red),
                Severity::Warning => Style::default().fg(Color::Yellow),
                Severity::Info => Style::default(),
            };
            Line::styled(text, style)
        })
        .collect();
    f.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .block(Block::default().borders(Borders::ALL).title(" events ")),
        area,
    );
}

/// Where the view's snapshots and events come from: this machine's services
/// ([`LocalFeed`]) or a bridge on zenoh (the `remote` crate's).
pub trait Feed {
    /// Reads what came into `view` (snapshots with [`View::take`], events with
    /// [`View::event`]); whether a snapshot came.
    fn read(&mut self, view: &mut View) -> anyhow::Result<bool>;
}

/// The run's telemetry and events, subscribed.
pub struct LocalFeed {
    _node: services::StackNode,
    telemetry: iceoryx2::port::subscriber::Subscriber<services::Svc, Telemetry, ()>,
    events: iceoryx2::port::subscriber::Subscriber<services::Svc, EventMessage, ()>,
}

impl LocalFeed {
    /// Subscribes to the telemetry and events of the stack `run_id` on this machine.
    pub fn open(run_id: &str) -> anyhow::Result<LocalFeed> {
        let node = services::node(run_id, &format!("top-{}", std::process::id()))?;
        // A stack still starting has its control service before its telemetry: wait
        // for it a little; a stack that is not there is said so at once.
        let t0 = Instant::now();
        let svc = loop {
            match services::telemetry(&node, run_id, false) {
                Ok(svc) => break svc,
                Err(e) => {
                    let starting = services::running_stacks()
                        .map(|ids| ids.iter().any(|id| id == run_id))
                        .unwrap_or(false);
                    if !starting || t0.elapsed() > FIRST_SNAPSHOT {
                        bail!(
                            "no telemetry of a stack with run id {run_id:?} on this machine ({e}); `supervisor list` shows the running stacks"
                        );
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        };
        let telemetry = services::subscriber(&svc, 4, "telemetry")?;
        // The stack's writer creates its events before its telemetry (runtime's
        // `Viewers::open`): they are there now.
        let events = services::subscriber(
            &services::events(&node, run_id, false)?,
            services::EVENT_HISTORY,
            "events",
        )?;
        Ok(LocalFeed {
            _node: node,
            telemetry,
            events,
        })
    }
}

/// The run's telemetry and events from its watch socket ([`ipc_types::watch_socket`]):
/// a connect and reads, no iceoryx2 node of this process.
pub struct SocketFeed {
    stream: std::os::unix::net::UnixStream,
    buf: Vec<u8>,
    /// The supervisor closed the stream (the run ended, or this viewer fell behind)
    closed: bool,
}

impl SocketFeed {
    /// Connects to run `run_id`'s watch socket; None when there is none to connect to
    /// (no such run, a supervisor without one, or a path too long).
    pub fn connect(run_id: &str) -> Option<SocketFeed> {
        let stream =
            std::os::unix::net::UnixStream::connect(ipc_types::watch_socket::path(run_id)?).ok()?;
        stream.set_nonblocking(true).ok()?;
        Some(SocketFeed {
            stream,
            buf: Vec::with_capacity(64 * 1024),
            closed: false,
        })
    }
}

impl Feed for SocketFeed {
    fn read(&mut self, view: &mut View) -> anyhow::Result<bool> {
        use std::io::Read as _;
        let mut chunk = [0u8; 16 * 1024];
        while !self.closed {
            match self.stream.read(&mut chunk) {
                Ok(0) => self.closed = true,
                Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => bail!("reading the run's watch socket: {e}"),
            }
        }
        let mut got = false;
        let frames = ipc_types::watch_socket::take_frames(&mut self.buf)
            .map_err(|e| anyhow::anyhow!("reading the run's watch socket: {e}"))?;
        for f in frames {
            match f {
                ipc_types::watch_socket::Frame::Telemetry(t) => {
                    view.take(*t, Instant::now());
                    got = true;
                }
                ipc_types::watch_socket::Frame::Event(e) => view.event(&e),
            }
        }
        Ok(got)
    }
}

/// The view's feed of run `run_id` on this machine: its watch socket, else (a
/// supervisor without one, or `via_service`) its telemetry and events services.
pub fn local_feed(run_id: &str, via_service: bool) -> anyhow::Result<Box<dyn Feed>> {
    if !via_service {
        if let Some(f) = SocketFeed::connect(run_id) {
            return Ok(Box::new(f));
        }
    }
    Ok(Box::new(LocalFeed::open(run_id)?))
}

impl Feed for LocalFeed {
    fn read(&mut self, view: &mut View) -> anyhow::Result<bool> {
        let mut got = false;
        while let Some(t) = self.telemetry.receive().context("reading the telemetry")? {
            view.take(*t, Instant::now());
            got = true;
        }
        while let Some(e) = self.events.receive().context("reading the events")? {
            view.event(&e);
        }
        Ok(got)
    }
}

/// One frame of `view` as text, `cols` × `rows` (trailing blanks cut).
pub fn frame_text(view: &View, cols: u16, rows: u16) -> anyhow::Result<String> {
    let backend = ratatui::backend::TestBackend::new(cols, rows);
    let mut term = ratatui::Terminal::new(backend)?;
    let now = Instant::now();
    term.draw(|f| draw(f, view, now))?;
    let buf = term.backend().buffer();
    let mut out = String::new();
    for y in 0..buf.area.height {
        let mut line = String::new();
        for x in 0..buf.area.width {
            line.push_str(buf[(x, y)].symbol());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    Ok(out)
}

/// The `--once` frame sizes accepted [columns, rows]: the view needs 40 × 10 to say
/// anything, and a frame is a buffer of cols × rows cells (1000 × 500 is 12 MB).
pub const FRAME_COLS: std::ops::RangeInclusive<u16> = 40..=1000;
/// See [`FRAME_COLS`].
pub const FRAME_ROWS: std::ops::RangeInclusive<u16> = 10..=500;

/// Why `--size COLS ROWS` cannot be drawn, if it cannot.
fn size_refusal(size: &[u16]) -> Option<String> {
    let [cols, rows] = size else {
        return Some("--size takes two numbers: COLS ROWS".into());
    };
    (!FRAME_COLS.contains(cols) || !FRAME_ROWS.contains(rows)).then(|| {
        format!(
            "--size {cols} {rows} is invalid: give {} to {} columns and {} to {} rows",
            FRAME_COLS.start(),
            FRAME_COLS.end(),
            FRAME_ROWS.start(),
            FRAME_ROWS.end()
        )
    })
}

/// Refuses a `--size` that cannot be drawn (before any feed is opened).
pub fn check(args: &TopArgs) -> anyhow::Result<()> {
    match size_refusal(&args.size) {
        Some(why) => bail!("{why}"),
        None => Ok(()),
    }
}

/// Runs `supervisor top` on `feed`, showing it as `name` (the run id, or HOST/RUN).
pub fn run(args: &TopArgs, feed: &mut dyn Feed, name: &str) -> anyhow::Result<()> {
    check(args)?;
    edrm_os::rt::as_viewer();
    let name = name.to_string();
    let mut view = View::new(&name);
    if args.once {
        let t0 = Instant::now();
        while !feed.read(&mut view)? {
            if t0.elapsed() > FIRST_SNAPSHOT {
                bail!(
                    "no telemetry snapshot from {name} within {FIRST_SNAPSHOT:?} (is its loop stalled, or its bridge unreachable?)"
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let (cols, rows) = (args.size[0], args.size[1]);
        print!("{}", frame_text(&view, cols, rows)?);
        return Ok(());
    }
    use std::io::IsTerminal as _;
    if !std::io::stdout().is_terminal() {
        bail!("top draws on a terminal and stdout is not one: use `supervisor top … --once` to print one frame");
    }
    let mut term = ratatui::try_init().context("setting up the terminal")?;
    let result = (|| -> anyhow::Result<()> {
        loop {
            feed.read(&mut view)?;
            let now = Instant::now();
            term.draw(|f| draw(f, &view, now))?;
            if crossterm::event::poll(Duration::from_millis(100))? {
                if let crossterm::event::Event::Key(k) = crossterm::event::read()? {
                    use crossterm::event::{KeyCode, KeyModifiers};
                    let ctrl_c =
                        k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c {
                        return Ok(());
                    }
                }
            }
            if edrm_os::signals::termination_requested() {
                return Ok(());
            }
        }
    })();
    ratatui::restore();
    result
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_newest_events_that_fit_the_pane_are_shown_whole_over_as_many_rows_as_they_need() {
        let events = ["a".repeat(10), "b".repeat(25), "c".repeat(5)];
        let texts = || events.iter().map(String::as_str);
        // 10 columns: the newest takes 1 row, the one before it 3, the oldest 1.
        assert_eq!(events_that_fit(texts(), 5, 10), 3);
        assert_eq!(events_that_fit(texts(), 4, 10), 2);
        assert_eq!(events_that_fit(texts(), 3, 10), 1);
        assert_eq!(events_that_fit(texts(), 0, 10), 0);
    }

    use super::*;
    use wire::messages::{set_law_name, HopStats, JointTelemetry, SwapTelemetry, TELEMETRY_HOPS};

    fn snapshot(windows: u64, misses: u64, loop_p99_ns: u64) -> Telemetry {
        let mut joint = [JointTelemetry::default(); edrm_config::MAX_JOINTS];
        joint[0].active_instance = 1;
        joint[0].active_law = 1;
        joint[0].active_pid = 4242;
        joint[1].active_instance = 2;
        joint[1].active_law = 2;
        joint[1].shadow_instance = 17;
        joint[1].shadow_law = 1;
        joint[1].shadow_kind = ShadowKind::Standby.code();
        joint[1].clamped = 12;
        let mut last = [HopStats::default(); TELEMETRY_HOPS];
        last[3] = HopStats {
            count: 1000,
            p50_ns: 80_000,
            p99_ns: loop_p99_ns,
            max_ns: 900_000,
        };
        Telemetry {
            seq: 7,
            uptime_ns: 3_500_000_000,
            mode: wire::messages::mode_code(edrm_config::config::ClockMode::Realtime),
            joints: 2,
            spares_ready: 1,
            spares: 2,
            rate_hz: 1000.0,
            periods_planned: 15_000,
            periods_recorded: 3000,
            deadline_misses: misses,
            miss_bursts: 2,
            longest_miss_burst: 3,
            late_commands: 0,
            lost_states: 0,
            rejected_commands: 5,
            swaps: 1,
            refused_swaps: 0,
            events: 1,
            samples_dropped: 0,
            windows,
            publish_ns: 0,
            last_second: last,
            since_start: last,
            joint,
            last_swap: SwapTelemetry {
                done: 1,
                joint: 1,
                from_law: 1,
                to_law: 2,
                requested_seq: 2000,
                active_from_seq: 2013,
                request_to_active_ms: 120.5,
                warm_up_max_bump_v: 1e-4,
                from_spare: 1,
                first_answer_ms: 1.9,
                vetted_ms: 10.9,
                ..SwapTelemetry::default()
            },
        }
    }

    #[test]
    fn a_frame_shows_hops_roles_misses_the_last_swap_and_events() {
        let mut v = View::new("run-x");
        let now = Instant::now();
        v.take(snapshot(1, 4, 250_000), now);
        v.event(&EventMessage::new(
            0,
            2.0,
            Severity::Info,
            "joint 1: swap done",
        ));
        let text = frame_text(&v, 160, 44).unwrap();
        for want in [
            "run-x",
            "realtime 1000 Hz, 2 joints",
            "misses 4 (0.133 %), 2 bursts, longest 3",
            "loop",
            "250.0",
            "controller_to_supervisor[1]",
            "pbvc1 #1 pid 4242",
            "standby pbvc1 #17",
            "joint 1 pbvc1 → pbvc2, requested at state 2000, in charge from 2013, 120.5 ms (spare: first answer 1.9, vetted 10.9 ms)",
            "warm spares 1 ready of 2",
            "2.000 s  joint 1: swap done",
            "q quits",
        ] {
            assert!(text.contains(want), "{want:?} not in\n{text}");
        }
        assert!(
            !text.contains("controller_to_supervisor[2]"),
            "only the run's joints"
        );
    }

    #[test]
    fn an_external_law_is_shown_by_its_name() {
        let mut v = View::new("run-x");
        let mut t = snapshot(1, 0, 250_000);
        t.joint[0].active_law = edrm_config::config::external_code("pid-bemf");
        set_law_name(&mut t.joint[0].active_law_name, "pid-bemf");
        t.last_swap.to_law = t.joint[0].active_law;
        set_law_name(&mut t.last_swap.to_law_name, "pid-bemf");
        v.take(t, Instant::now());
        let text = frame_text(&v, 160, 44).unwrap();
        for want in ["pid-bemf #1 pid 4242", "pbvc1 → pid-bemf"] {
            assert!(text.contains(want), "{want:?} not in\n{text}");
        }
    }

    #[test]
    fn the_history_grows_by_one_per_window_and_the_sparkline_scales_to_its_largest() {
        let mut v = View::new("r");
        let now = Instant::now();
        v.take(snapshot(0, 0, 5), now); // no window closed yet: no point
        v.take(snapshot(1, 0, 100_000), now);
        v.take(snapshot(1, 0, 100_000), now); // the same window again: no new point
        v.take(snapshot(2, 1, 800_000), now);
        assert_eq!(
            v.p99_history[3].iter().copied().collect::<Vec<_>>(),
            [100_000, 800_000]
        );
        assert_eq!(sparkline(&v.p99_history[3]), "▂█"); // 1/8 of the largest: the second bar
        assert_eq!(v.misses_history.iter().copied().collect::<Vec<_>>(), [0, 1]);
        for w in 0..2 * SPARK_POINTS as u64 {
            v.take(snapshot(3 + w, 1, 1 + w), now);
        }
        assert_eq!(v.p99_history[3].len(), SPARK_POINTS);
    }

    #[test]
    fn a_view_without_a_snapshot_says_it_waits() {
        let text = frame_text(&View::new("r"), 100, 10).unwrap();
        assert!(
            text.contains("waiting for the first telemetry snapshot of r"),
            "{text}"
        );
    }
}
