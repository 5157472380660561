//! Records that survive a crash. During a run the loop hands every completed trace row,
//! every event and, every [`PROGRESS_INTERVAL`], a snapshot of its counters to a writer
//! thread over wait-free single-producer rings (`rtrb`): a push is a copy into memory
//! reserved before the loop starts — no allocation, no lock, no syscall on the loop's
//! side. The writer thread (off the loop's core, nice 10) formats and appends them to
//! `trace.csv` and `events.log` and rewrites `progress.json` in place, handing what it
//! has to the kernel at least every [`FLUSH_INTERVAL`]. The same thread publishes the
//! run's telemetry and events for live viewers (`crate::telemetry`) and, with
//! `--record`, writes the MCAP recording (`crate::recording`). A supervisor killed with
//! SIGKILL therefore leaves the trace up to a few tens of ms before its death (what was
//! handed to the kernel survives the process; a kill that lands inside a `write(2)` can
//! end it part way, as the kernel looks for a fatal signal before each page it copies,
//! so the last line may be the start of a row), its events, and its counters as of the
//! last snapshot; `progress.json` is removed when `counters.json` is written at the end,
//! so its presence says the supervisor did not finish.
//!
//! A write that fails (disk full, file size limit, I/O error) degrades recording: it is
//! reported once per file, the file keeps every whole line that fitted (a partly written
//! line is cut off), later lines of that file are counted as lost, and the loop never
//! notices. A ring that overflows (the writer starved of CPU for longer than the ring
//! holds) leaves a gap in the streamed trace, counted; the trace is then written again
//! from memory at the end.

use crate::recording::{Entry, Recorder};
use crate::telemetry::{Aggregator, Progress, Sample};
use crate::trace::{self, Row};
use edrm_config::MAX_JOINTS;
use serde::Serialize;
use std::fs::File;
use std::io::Write as _;
use std::os::unix::fs::FileExt as _;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use wire::messages::{EventMessage, EventTags, Severity, Telemetry};

/// The longest the writer keeps formatted lines before handing them to the kernel: what
/// a crash of the supervisor can lose, beyond what is still in the rings.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(50);
/// How often the loop sends a counter snapshot for `progress.json` and the telemetry,
/// by default (`--telemetry-hz`).
pub const PROGRESS_INTERVAL: Duration = Duration::from_millis(100);
/// How long the writer sleeps when the rings are empty.
const POLL: Duration = Duration::from_millis(25);
/// A chunk this large is written at once, whatever the time.
const CHUNK_BYTES: usize = 256 * 1024;
/// `progress.json` is padded to this size, so each rewrite is one `pwrite` over the same
/// bytes: it needs no new disk space (it still works when the disk is full) and a crash
/// between two rewrites leaves one whole snapshot.
const PROGRESS_BYTES: usize = 4096;
/// Events the ring holds.
const EVENT_RING: usize = 1024;

pub use reserve::{Reserve, END_RESERVE_BYTES};
use sink::Sink;

mod reserve;
mod sink;

/// What the stream is set up with, beyond its files.
pub struct Setup {
    /// The run id (its telemetry and events services are named after it)
    pub run_id: String,
    /// How often the loop sends a snapshot (telemetry, `progress.json`)
    pub progress_interval: Duration,
    /// The hop samples of the loop, for the telemetry
    pub samples: rtrb::Consumer<Sample>,
    /// The MCAP recording, if one was asked for
    pub recorder: Option<Recorder>,
    /// Lockstep: a full ring makes the loop wait for the writer (up to [`ROOM_WAIT`])
    /// instead of dropping — a lockstep run has no deadline to keep, and its records
    /// are whole. Realtime: never waits; what does not fit is counted.
    pub wait_for_room: bool,
}

/// Lockstep: the longest the loop waits for room in a ring before it counts the item
/// as not handed over (the writer is blocked in the kernel, say).
pub const ROOM_WAIT: Duration = Duration::from_secs(2);

/// Waits (lockstep only) until `slots` says the ring has room, at most [`ROOM_WAIT`].
fn wait_for_room(slots: impl Fn() -> usize) {
    let t0 = Instant::now();
    while slots() == 0 && t0.elapsed() < ROOM_WAIT {
        std::thread::sleep(Duration::from_micros(200));
    }
}

/// What the stream achieved, for the run's verdict and `counters.json`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StreamReport {
    /// Rows on disk in `trace.csv`
    pub rows_written: u64,
    /// Rows the loop could not hand over (ring full): gaps in the streamed trace
    pub rows_not_streamed: u64,
    /// Rows that did not reach the disk (after a write error)
    pub rows_lost: u64,
    /// Events on disk in `events.log`
    pub events_written: u64,
    /// Events not on disk (ring full, or after a write error)
    pub events_lost: u64,
    /// The first error of each file, and a writer that did not finish in time
    pub errors: Vec<String>,
    /// The writer thread ended within the bound given to [`Stream::finish`]
    pub finished: bool,
    /// `trace.csv` failed: what is on disk is all there will be
    #[serde(skip)]
    pub trace_failed: bool,
    /// Telemetry snapshots published for viewers
    pub telemetry_published: u64,
    /// The recording: messages written per topic (absent without `--record`)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recorded: Option<std::collections::BTreeMap<String, u64>>,
    /// Entries the loop could not hand to the recorder (its ring was full): missing
    /// from the recording
    pub record_entries_lost: u64,
}

/// The loop's end of the stream.
pub struct Stream {
    rows: rtrb::Producer<Row>,
    progress: rtrb::Producer<Progress>,
    entries: Option<rtrb::Producer<Entry>>,
    rows_not_streamed: u64,
    entries_lost: u64,
    progress_interval: Duration,
    wait_for_room: bool,
    last_progress: Option<Instant>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<StreamReport>>,
}

/// Where events go while the run lasts (owned by whoever logs them).
pub struct EventSink {
    tx: rtrb::Producer<(Instant, Severity, EventTags, String)>,
    /// Events not handed over (ring full)
    pub not_streamed: u64,
}

impl EventSink {
    /// Hands an event to the writer (a move into a reserved slot); counts it if full.
    pub fn push(&mut self, severity: Severity, tags: EventTags, msg: &str) {
        if self
            .tx
            .push((Instant::now(), severity, tags, msg.to_owned()))
            .is_err()
        {
            self.not_streamed += 1;
        }
    }
}

/// Ring capacity for rows at `rate_hz`: two seconds of rows, at least 4 096 and at most
/// 65 536 (21 MiB).
fn row_capacity(rate_hz: f64) -> usize {
    ((2.0 * rate_hz) as usize).clamp(4096, 65_536)
}

/// The run's progress bar: 30 characters, the percentage and a message.
fn progress_bar() -> indicatif::ProgressBar {
    indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template("{bar:30} {percent:>3}% {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    )
}

/// The ring of the recording's entries, if it records: every state, command and roster
/// change of 2 s (at least 16 384 entries).
fn entries_ring<T>(
    records: bool,
    rate_hz: f64,
) -> (Option<rtrb::Producer<T>>, Option<rtrb::Consumer<T>>) {
    if !records {
        return (None, None);
    }
    let (tx, rx) = rtrb::RingBuffer::new(3 * row_capacity(rate_hz).max(16_384 / 3));
    (Some(tx), Some(rx))
}

impl Stream {
    /// Creates `trace.csv` (with its header), `events.log` and `progress.json` in `dir`
    /// and starts the writer. `off_core` runs first on the writer thread (it moves the
    /// thread off the loop's core).
    pub fn start(
        dir: &Path,
        joints: usize,
        voltage: bool,
        rate_hz: f64,
        setup: Setup,
        off_core: impl FnOnce() + Send + 'static,
    ) -> std::io::Result<(Stream, EventSink)> {
        let mut trace = Sink::create(dir, "trace.csv")?;
        let events = Sink::create(dir, "events.log")?;
        let progress = File::create(dir.join("progress.json"))?;
        trace.buf.push_str(&trace::csv_header(joints, voltage));
        trace.flush();
        let (rows_tx, rows_rx) = rtrb::RingBuffer::new(row_capacity(rate_hz));
        let (progress_tx, progress_rx) = rtrb::RingBuffer::new(4);
        let (events_tx, events_rx) = rtrb::RingBuffer::new(EVENT_RING);
        let (entries_tx, entries_rx) = entries_ring(setup.recorder.is_some(), rate_hz);
        let stop = Arc::new(AtomicBool::new(false));
        let started = Instant::now();
        let writer = Writer {
            joints,
            rate_hz,
            bar: progress_bar(),
            trace,
            events,
            progress,
            rows: rows_rx,
            snapshots: progress_rx,
            event_rx: events_rx,
            stop: stop.clone(),
            started,
            run_id: setup.run_id,
            samples: setup.samples,
            aggregator: Aggregator::new(started),
            recorder: setup.recorder,
            entries: entries_rx,
            events_seen: 0,
        };
        let thread = writer.spawn(off_core)?;
        Ok((
            Stream {
                rows: rows_tx,
                progress: progress_tx,
                entries: entries_tx,
                rows_not_streamed: 0,
                entries_lost: 0,
                progress_interval: setup.progress_interval,
                wait_for_room: setup.wait_for_room,
                last_progress: None,
                stop,
                thread: Some(thread),
            },
            EventSink {
                tx: events_tx,
                not_streamed: 0,
            },
        ))
    }

    /// Hands a completed row to the writer (a copy into a reserved slot).
    pub fn push_row(&mut self, row: &Row) {
        if self.wait_for_room && self.rows.slots() == 0 {
            let rows = &self.rows;
            wait_for_room(|| rows.slots());
        }
        if self.rows.push(*row).is_err() {
            self.rows_not_streamed += 1;
        }
    }

    /// Hands an entry to the recorder, when recording (a copy into a reserved slot);
    /// counts it if the ring is full.
    pub fn record(&mut self, e: Entry) {
        if let Some(tx) = &mut self.entries {
            if self.wait_for_room && tx.slots() == 0 {
                wait_for_room(|| tx.slots());
            }
            if tx.push(e).is_err() {
                self.entries_lost += 1;
            }
        }
    }

    /// Whether the run is recorded (`--record`).
    pub fn recording(&self) -> bool {
        self.entries.is_some()
    }

    /// True when a new snapshot is due (every `--telemetry-hz`).
    pub fn progress_due(&self) -> bool {
        self.last_progress
            .is_none_or(|t| t.elapsed() >= self.progress_interval)
    }

    /// Hands a counter snapshot to the writer (dropped when the writer is behind: the
    /// next one supersedes it).
    pub fn push_progress(&mut self, p: Progress) {
        self.last_progress = Some(Instant::now());
        let _ = self.progress.push(p);
    }

    /// Stops the writer once it has written everything handed over, waiting at most
    /// `bound`; then what it achieved.
    pub fn finish(&mut self, bound: Duration) -> StreamReport {
        self.stop.store(true, Ordering::Release);
        let Some(thread) = self.thread.take() else {
            return StreamReport::default();
        };
        let t0 = Instant::now();
        while !thread.is_finished() && t0.elapsed() < bound {
            std::thread::sleep(Duration::from_millis(2));
        }
        let mut report = if thread.is_finished() {
            thread.join().unwrap_or_else(|_| StreamReport {
                errors: vec!["the record writer panicked".into()],
                ..StreamReport::default()
            })
        } else {
            // Left running (a write blocked in the kernel); the process ends soon.
            StreamReport {
                errors: vec![format!(
                    "the record writer did not finish within {bound:?} (a write is blocked?)"
                )],
                trace_failed: true,
                ..StreamReport::default()
            }
        };
        report.rows_not_streamed = self.rows_not_streamed;
        report.record_entries_lost = self.entries_lost;
        if self.entries_lost > 0 {
            report.errors.push(format!(
                "the recording misses {} entries (the recorder fell behind by more than its ring holds)",
                self.entries_lost
            ));
        }
        report
    }
}

impl Drop for Stream {
    fn drop(&mut self) {
        // An early return of the run: the writer writes what it has and ends by itself.
        self.stop.store(true, Ordering::Release);
    }
}

/// An output that follows the run as it goes — `events.log`, the MCAP recording, the
/// viewers' services: each gets every event (its number, its time since the start [s],
/// its text), every telemetry snapshot and every recording entry, and takes what it
/// keeps. The writer hands each of them the same things in the same order.
trait Observer {
    fn event(&mut self, _seq: u64, _t_s: f64, _severity: Severity, _tags: &EventTags, _text: &str) {
    }
    fn telemetry(&mut self, _t: &Telemetry) {}
    fn entry(&mut self, _e: &Entry) {}
}

/// `events.log`: one line per event.
impl Observer for Sink {
    fn event(&mut self, _seq: u64, t_s: f64, _severity: Severity, _tags: &EventTags, text: &str) {
        use std::fmt::Write as _;
        let _ = writeln!(self.buf, "{t_s:.6} {text}");
        self.lines_in_buf += 1;
    }
}

/// The MCAP recording: events, telemetry and the loop's entries.
impl Observer for Recorder {
    fn event(&mut self, _seq: u64, t_s: f64, severity: Severity, tags: &EventTags, text: &str) {
        Recorder::event(self, t_s, severity, tags, text);
    }
    fn telemetry(&mut self, t: &Telemetry) {
        Recorder::telemetry(self, t);
    }
    fn entry(&mut self, e: &Entry) {
        Recorder::entry(self, e);
    }
}

/// The viewers' services: events and telemetry published; a failing telemetry
/// publisher ends them (said once), the run goes on.
impl Observer for Viewers {
    fn event(&mut self, seq: u64, t_s: f64, severity: Severity, _tags: &EventTags, text: &str) {
        if self.stopped {
            return;
        }
        let m = EventMessage::new(seq, t_s, severity, text);
        let _ = ipc_types::services::send(&self.events, m, &mut self.loans);
    }
    fn telemetry(&mut self, t: &Telemetry) {
        if self.stopped {
            return;
        }
        use iceoryx2::port::update_connections::UpdateConnections as _;
        // A viewer that joined since the last snapshot gets the history.
        let _ = self.telemetry.update_connections();
        let _ = self.events.update_connections();
        if let Err(e) = ipc_types::services::send(&self.telemetry, *t, &mut self.loans) {
            edrm_os::alarm!("supervisor: warning: telemetry stopped: {e}; the run goes on");
            self.stopped = true;
        } else {
            self.published += 1;
        }
    }
}

/// The run's observers that are there: `events.log`, the recording, the viewers.
fn observers<'a>(
    events: &'a mut Sink,
    recorder: &'a mut Option<Recorder>,
    live: &'a mut Live,
) -> impl Iterator<Item = &'a mut dyn Observer> {
    let events: &'a mut dyn Observer = events;
    std::iter::once(events)
        .chain(recorder.as_mut().map(|r| r as &mut dyn Observer))
        .chain(live.services.as_mut().map(|v| v as &mut dyn Observer))
        .chain(live.socket.as_mut().map(|w| w as &mut dyn Observer))
}

/// What live viewers read: the telemetry and events services (the zenoh bridge, `top
/// --via-service`, any iceoryx2 subscriber) and the watch socket (`supervisor top`).
struct Live {
    services: Option<Viewers>,
    socket: Option<crate::watch::Watchers>,
}

/// The watch socket's viewers get what the services' do.
impl Observer for crate::watch::Watchers {
    fn event(&mut self, seq: u64, t_s: f64, severity: Severity, _tags: &EventTags, text: &str) {
        crate::watch::Watchers::event(self, EventMessage::new(seq, t_s, severity, text));
    }
    fn telemetry(&mut self, t: &Telemetry) {
        crate::watch::Watchers::telemetry(self, t);
    }
}

/// The writer thread's state.
struct Writer {
    joints: usize,
    rate_hz: f64,
    /// The progress bar (indicatif draws it only when stderr is a terminal)
    bar: indicatif::ProgressBar,
    trace: Sink,
    events: Sink,
    progress: File,
    rows: rtrb::Consumer<Row>,
    snapshots: rtrb::Consumer<Progress>,
    event_rx: rtrb::Consumer<(Instant, Severity, EventTags, String)>,
    stop: Arc<AtomicBool>,
    started: Instant,
    run_id: String,
    samples: rtrb::Consumer<Sample>,
    aggregator: Aggregator,
    recorder: Option<Recorder>,
    entries: Option<rtrb::Consumer<Entry>>,
    events_seen: u64,
}

/// The writer's iceoryx2 ports for viewers (made on its own thread: ports stay with the
/// thread that made them).
struct Viewers {
    _node: ipc_types::services::StackNode,
    telemetry: iceoryx2::port::publisher::Publisher<ipc_types::services::Svc, Telemetry, ()>,
    events: iceoryx2::port::publisher::Publisher<ipc_types::services::Svc, EventMessage, ()>,
    /// Snapshots published
    published: u64,
    /// Allocations inside iceoryx2's loans
    loans: u64,
    /// The telemetry publisher failed: nothing more is sent
    stopped: bool,
}

impl Viewers {
    fn open(run_id: &str) -> Result<Viewers, ipc_types::services::IpcError> {
        use ipc_types::services as s;
        let node = s::node(run_id, "telemetry")?;
        // Events first: viewers (`top`, the bridge) wait for the telemetry and then open
        // the events once, so the telemetry's presence must imply the events'.
        let events = s::publisher(&s::events(&node, run_id, true)?, "events")?;
        let telemetry = s::publisher(&s::telemetry(&node, run_id, true)?, "telemetry")?;
        Ok(Viewers {
            _node: node,
            telemetry,
            events,
            published: 0,
            loans: 0,
            stopped: false,
        })
    }
}

impl Writer {
    /// Runs the writer on a thread of its own, named `record-writer`, at nice 10, after
    /// `off_core` (which moves it off the loop's core); its allocations are not counted.
    fn spawn(
        self,
        off_core: impl FnOnce() + Send + 'static,
    ) -> std::io::Result<std::thread::JoinHandle<StreamReport>> {
        std::thread::Builder::new()
            .name("record-writer".into())
            .spawn(move || {
                edrm_os::alloc::uncounted_thread();
                off_core();
                // Nice 10, this thread alone (Linux's setpriority of thread id 0).
                edrm_os::rt::set_nice(10);
                self.run()
            })
    }

    /// The writer thread's loop: drains the loop's queues into the outputs (the trace,
    /// the events, the recording, the viewers' telemetry, progress) until stopped, then
    /// finishes them and says what each wrote or lost.
    fn run(mut self) -> StreamReport {
        let mut progress_error: Option<String> = None;
        // Opened on this thread: iceoryx2's ports stay on the thread that made them.
        let services = match Viewers::open(&self.run_id) {
            Ok(v) => Some(v),
            Err(e) => {
                edrm_os::alarm!(
                    "supervisor: warning: no live telemetry for viewers: {e}; the run goes on"
                );
                None
            }
        };
        let socket = match crate::watch::Watchers::open(&self.run_id) {
            Ok(w) => Some(w),
            Err(e) => {
                edrm_os::alarm!(
                    "supervisor: warning: no watch socket ({e}): `top` subscribes to the telemetry service instead; the run goes on"
                );
                None
            }
        };
        let mut viewers = Live { services, socket };
        loop {
            // Read the flag first: what was pushed before it was set is drained below.
            let stopping = self.stop.load(Ordering::Acquire);
            let busy = self.drain_rows() | self.drain_entries(&mut viewers);
            while let Ok(s) = self.samples.pop() {
                self.aggregator.take(s);
            }
            if let Some(w) = &mut viewers.socket {
                w.accept();
            }
            self.drain_events(&mut viewers);
            self.snapshot(&mut viewers, &mut progress_error);
            for sink in [&mut self.trace, &mut self.events] {
                if stopping || sink.due() {
                    sink.flush();
                }
            }
            if stopping {
                self.bar.finish_and_clear();
                break;
            }
            if !busy {
                std::thread::sleep(POLL);
            }
        }
        let published = viewers.services.take().map_or(0, |v| v.published);
        drop(viewers);
        self.finish(progress_error, published)
    }

    /// The trace rows queued, into the trace's buffer; whether there were any.
    fn drain_rows(&mut self) -> bool {
        let mut busy = false;
        while let Ok(row) = self.rows.pop() {
            trace::push_csv_row(&mut self.trace.buf, &row, self.joints);
            self.trace.lines_in_buf += 1;
            busy = true;
            if self.trace.buf.len() >= CHUNK_BYTES {
                self.trace.flush();
            }
        }
        busy
    }

    /// The recording's entries queued, into the recording; whether there were any.
    fn drain_entries(&mut self, viewers: &mut Live) -> bool {
        let mut busy = false;
        if let Some(rx) = &mut self.entries {
            while let Ok(e) = rx.pop() {
                for o in observers(&mut self.events, &mut self.recorder, viewers) {
                    o.entry(&e);
                }
                busy = true;
            }
        }
        busy
    }

    /// The events queued, to every observer.
    fn drain_events(&mut self, viewers: &mut Live) {
        while let Ok((at, severity, tags, msg)) = self.event_rx.pop() {
            let t = at.saturating_duration_since(self.started).as_secs_f64();
            for o in observers(&mut self.events, &mut self.recorder, viewers) {
                o.event(self.events_seen, t, severity, &tags, &msg);
            }
            self.events_seen += 1;
        }
    }

    /// The newest progress snapshot queued, if any: its telemetry to every observer,
    /// the progress bar and progress.json (a failing progress.json is said once and
    /// reported).
    fn snapshot(&mut self, viewers: &mut Live, progress_error: &mut Option<String>) {
        let now = Instant::now();
        self.aggregator.tick(now);
        let mut latest = None;
        while let Ok(p) = self.snapshots.pop() {
            latest = Some(p);
        }
        let Some(p) = latest else {
            return;
        };
        let mut t = self.aggregator.snapshot(&p, now);
        t.publish_ns = edrm_os::clock::now_ns();
        for o in observers(&mut self.events, &mut self.recorder, viewers) {
            o.telemetry(&t);
        }
        self.show(&p);
        if let Err(e) = self.write_progress(&p) {
            if progress_error.is_none() {
                edrm_os::alarm!(
                    "supervisor: recording degraded: progress.json not written: {e}; the run goes on"
                );
                *progress_error = Some(format!("progress.json not written: {e}"));
            }
        }
    }

    /// Closes the recording and says what every output wrote, lost and why.
    fn finish(mut self, progress_error: Option<String>, published: u64) -> StreamReport {
        let trace_failed = self.trace.failed.is_some();
        let mut recorded = None;
        let mut record_error = None;
        if let Some(r) = self.recorder.take() {
            match r.finish() {
                Ok(counts) => {
                    recorded = Some(
                        crate::recording::TOPICS
                            .iter()
                            .zip(counts)
                            .map(|(t, c)| (t.to_string(), c))
                            .collect(),
                    )
                }
                Err(e) => record_error = Some(format!("the recording failed: {e}")),
            }
        }
        let errors = [
            self.trace.failed.take(),
            self.events.failed.take(),
            progress_error,
            record_error,
        ]
        .into_iter()
        .flatten()
        .collect();
        StreamReport {
            rows_written: self.trace.lines_written,
            rows_not_streamed: 0,
            rows_lost: self.trace.lines_lost,
            events_written: self.events.lines_written,
            events_lost: self.events.lines_lost,
            errors,
            finished: true,
            trace_failed,
            telemetry_published: published,
            recorded,
            record_entries_lost: 0,
        }
    }

    /// Shows `p` on the progress bar when stderr is a terminal (simulated time, speed
    /// against real time, misses); nothing otherwise: the run then says only its
    /// closing line. Runs on this thread, never the loop's.
    fn show(&mut self, p: &Progress) {
        let bar = &self.bar;
        if bar.is_hidden() {
            return;
        }
        bar.set_length(p.periods_planned);
        let sim_s = p.periods_recorded as f64 / self.rate_hz;
        let real_s = self.started.elapsed().as_secs_f64().max(1e-9);
        bar.set_position(p.periods_recorded);
        bar.set_message(format!(
            "{sim_s:.1} of {:.1} s, {:.2}× real time, misses {}, rejected {}, swaps {}",
            p.periods_planned as f64 / self.rate_hz,
            sim_s / real_s,
            p.deadline_misses,
            p.rejected_commands,
            p.swaps
        ));
    }

    fn write_progress(&self, p: &Progress) -> std::io::Result<()> {
        let n = p.joints.min(MAX_JOINTS);
        let v = serde_json::json!({
            "note": "written while the run lasts; removed when counters.json is written at its end",
            "elapsed_s": self.started.elapsed().as_secs_f64(),
            "periods_planned": p.periods_planned,
            "periods_recorded": p.periods_recorded,
            "deadline_misses": p.deadline_misses,
            "late_commands": p.late_commands,
            "lost_states": p.lost_states,
            "watchdog_fault_states": p.watchdog_fault_states,
            "rejected_commands": p.rejected_commands,
            "plant_guard_clamped": p.plant_guard.0,
            "plant_guard_refused": p.plant_guard.1,
            "clamped_samples": &p.clamped_samples[..n],
            "controller_deaths": &p.controller_deaths[..n],
            "liveness_failures": &p.liveness_failures[..n],
            "failovers": &p.failovers[..n],
            "held_periods": &p.held_periods[..n],
            "fallback_periods": &p.fallback_periods[..n],
            "swaps": p.swaps,
        });
        let mut text = trace::to_json(&v).into_bytes();
        if text.len() < PROGRESS_BYTES {
            // Pad with spaces before the final newline: same size every time.
            text.pop();
            text.resize(PROGRESS_BYTES - 1, b' ');
            text.push(b'\n');
        }
        self.progress.write_all_at(&text, 0)
    }
}

#[cfg(test)]
mod tests;
