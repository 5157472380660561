//! The control desk: a thread of the supervisor, off the loop, that owns the run's
//! control service (`supervisor status`, `swap`) and its own iceoryx2 node.
//!
//! Why a thread: a client that connects or leaves makes the server's next `receive`
//! map or unmap the client's segments, and a status answer was a JSON document built in
//! the loop's housekeeping. Measured at 10 kHz (a `status` client every 50 ms, probes
//! around the loop's calls): 98 receives over 30 µs, p50 314 µs, max 707 µs, and the
//! JSON 89 µs each: three periods lost per client. Here both run on a thread at nice 19
//! off the supervisor's core ([`edrm_os::rt::as_helper_thread`]), which every
//! thread of the chain runs before.
//!
//! What the loop still does, in its housekeeping, through [`Link`] (wait-free rings,
//! no lock): it takes the swap requests the desk read (a swap changes the loop's
//! roles, so it is decided there), answers them when they end, and copies its counters
//! into a [`Status`] when the desk has a `status` to answer; the desk formats it.
//!
//! The desk also answers `status` on the run's status socket, and takes swap and
//! prepare requests on its control socket ([`ipc_types::status_socket`]): a client
//! that asks there costs no iceoryx2 node.

use super::service::SwapAsk;
use anyhow::Context;
use ipc_types::services::{self, IpcError, MAX_CONTROL_CLIENTS};
use ipc_types::status_socket::{self, Answer};
use std::io::Write;
use std::os::unix::net::{UnixListener, UnixStream};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use wire::messages::*;
use wire::status_report::StatusReport;

/// The server of the run's control service.
type Server =
    iceoryx2::port::server::Server<services::Svc, ControlRequest, (), ControlResponse, ()>;

/// A request being answered.
type Request =
    iceoryx2::active_request::ActiveRequest<services::Svc, ControlRequest, (), ControlResponse, ()>;

/// How long the desk sleeps between looks at the service and the loop's answers: what
/// a request may wait for it on top of the loop's housekeeping.
const POLL: Duration = Duration::from_millis(1);

/// Requests in flight between the desk and the loop, either way: every connected client
/// has at most one, twice over for the answers.
const RING: usize = 2 * MAX_CONTROL_CLIENTS;

/// The most status-socket connections the desk holds for the loop's next counters; a
/// connection past them is answered "busy".
const MAX_HELD_SOCKETS: usize = 64;

/// How long the desk waits for a status-socket client to take its answer.
const SOCKET_WRITE: Duration = Duration::from_millis(100);

/// How long a control-socket client has to send its whole request: long, because the
/// clients run at nice 10 and, on a busy box, may wait that long for a CPU between
/// their connect and their write (a connection that sends nothing holds one of
/// [`MAX_HELD_SOCKETS`] places meanwhile).
const SOCKET_REQUEST: Duration = Duration::from_secs(10);

/// How long the launch waits for the desk to open the control service.
const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// Room for the status text in a control response.
const STATUS_BYTES: usize = 3840;

/// The run's phase, as the desk answers: before the loop, while it runs, after it.
const STARTING: u8 = 0;
const RUNNING: u8 = 1;
const ENDED: u8 = 2;

/// A `status` once the loop has ended.
const ENDED_STATUS: &str = "the run has ended (its records are being written)";

/// A swap or prepare once the loop has ended.
const ENDED_REFUSAL: &str = "refused: the run has ended; nothing was changed";

/// A swap or prepare when the rings to the loop are full.
const BUSY: &str =
    "refused: the supervisor has too many requests in progress; nothing was changed; ask again";

/// What the desk and the loop share besides the rings.
struct Shared {
    phase: AtomicU8,
    /// The desk holds a `status` to answer: the loop sends a [`Status`] and clears it
    status_wanted: AtomicBool,
    /// The desk's thread ends
    stop: AtomicBool,
}

/// A swap request the desk read, for the loop: `ask` is none when a text field of the
/// request does not fit its field or is not UTF-8 (the loop logs the refusal).
pub(super) struct Asked {
    pub(super) id: u64,
    pub(super) ask: Option<SwapAsk>,
}

/// From the loop to the desk.
pub(super) enum Told {
    /// The answer to swap request `id`
    Answer { id: u64, ok: bool, text: String },
    /// The run's counters, for every `status` the desk holds
    Status(Box<StatusReport>),
}

/// The loop's end of the desk.
pub(super) struct Link {
    shared: Arc<Shared>,
    asks: rtrb::Consumer<Asked>,
    told: rtrb::Producer<Told>,
}

impl Link {
    /// The loop runs: requests go to it from now on.
    pub(super) fn running(&self) {
        self.shared.phase.store(RUNNING, Ordering::Release);
    }

    /// The loop has ended: the desk answers every request itself from now on (after the
    /// answers already told).
    pub(super) fn ended(&self) {
        self.shared.phase.store(ENDED, Ordering::Release);
    }

    /// Whether the desk waits for a [`Status`] (and no longer, once asked).
    pub(super) fn status_wanted(&self) -> bool {
        self.shared.status_wanted.swap(false, Ordering::AcqRel)
    }

    /// The next swap request, if any.
    pub(super) fn next(&mut self) -> Option<Asked> {
        self.asks.pop().ok()
    }

    /// Sends `t` to the desk; dropped if its ring is full (the desk then has more
    /// answers waiting than requests in flight: it is gone).
    pub(super) fn tell(&mut self, t: Told) {
        let _ = self.told.push(t);
    }
}

/// The desk's thread; dropping it ends the thread (within [`POLL`]), which answers
/// what it holds and closes its node.
pub(super) struct Desk {
    shared: Arc<Shared>,
    link: Option<Link>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Desk {
    /// Starts the desk of `run_id`: the control service opened and its server created
    /// (one per run: a second supervisor of a live run fails here), or the reason.
    pub(super) fn open(run_id: &str) -> anyhow::Result<Desk> {
        let shared = Arc::new(Shared {
            phase: AtomicU8::new(STARTING),
            status_wanted: AtomicBool::new(false),
            stop: AtomicBool::new(false),
        });
        let (asks_tx, asks_rx) = rtrb::RingBuffer::new(RING);
        let (told_tx, told_rx) = rtrb::RingBuffer::new(RING);
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let thread = {
            let (shared, run_id) = (shared.clone(), run_id.to_string());
            std::thread::Builder::new()
                .name("control-desk".into())
                .spawn(move || desk_thread(&run_id, &shared, ready_tx, asks_tx, told_rx))
                .context("starting the control desk's thread")?
        };
        let mut desk = Desk {
            shared: shared.clone(),
            link: Some(Link {
                shared,
                asks: asks_rx,
                told: told_tx,
            }),
            thread: Some(thread),
        };
        match ready_rx.recv_timeout(OPEN_TIMEOUT) {
            Ok(Ok(())) => Ok(desk),
            Ok(Err(e)) => {
                desk.stop();
                Err(e)
            }
            Err(_) => {
                desk.stop();
                anyhow::bail!(
                    "the control desk did not open the control service within {OPEN_TIMEOUT:?}"
                )
            }
        }
    }

    /// The loop's end (once).
    pub(super) fn link(&mut self) -> Option<Link> {
        self.link.take()
    }

    fn stop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Desk {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The desk's thread: the control service and the run's sockets opened (`ready` told
/// whether the service opened), then served until the desk is dropped.
fn desk_thread(
    run_id: &str,
    shared: &Shared,
    ready: std::sync::mpsc::SyncSender<anyhow::Result<()>>,
    asks: rtrb::Producer<Asked>,
    told: rtrb::Consumer<Told>,
) {
    // Uncounted first: taking its class and cores reads sysfs, which allocates.
    edrm_os::alloc::uncounted_thread();
    edrm_os::rt::as_helper_thread();
    match open_server(run_id) {
        Ok((node, server)) => {
            let _ = ready.send(Ok(()));
            status_socket::remove_dead();
            let sockets = Sockets {
                status: StatusSocket::open(status_socket::path(run_id), "status"),
                control: StatusSocket::open(status_socket::control_path(run_id), "control"),
            };
            serve(run_id, shared, &server, &sockets, asks, told);
            drop(sockets);
            drop(server);
            drop(node);
        }
        Err(e) => {
            let _ = ready.send(Err(e));
        }
    }
}

/// The desk's node and the run's control server.
fn open_server(run_id: &str) -> anyhow::Result<(services::StackNode, Server)> {
    let node = services::node(run_id, "supervisor-desk")?;
    let server = services::control(&node, run_id, true)?
        .server_builder()
        .create()
        .map_err(|e| {
            IpcError::new(
                "creating the control server (another supervisor holds this run id?)",
                e,
            )
        })?;
    Ok((node, server))
}

/// A socket of the run, listened on by the desk; its file is removed with it.
struct StatusSocket {
    listener: UnixListener,
    path: std::path::PathBuf,
}

/// The run's two sockets: `status`, and the control socket's swaps and prepares.
struct Sockets {
    status: Option<StatusSocket>,
    control: Option<StatusSocket>,
}

impl StatusSocket {
    /// Listens on the run's socket at `path` (`what`: status or control); the caller
    /// first removed this user's sockets that crashed supervisors left (the run's own
    /// included: the desk holds the run's control server, so no live supervisor
    /// listens on it). None, said once on stderr, when it cannot: its requests then go
    /// over the control service.
    fn open(path: Option<std::path::PathBuf>, what: &str) -> Option<StatusSocket> {
        use std::os::unix::fs::PermissionsExt;
        let path = path?;
        let _ = std::fs::remove_file(&path);
        let made = UnixListener::bind(&path).and_then(|l| {
            l.set_nonblocking(true)?;
            // Whoever may open the run's iceoryx2 files (their directory decides) may ask.
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o660))?;
            Ok(l)
        });
        match made {
            Ok(listener) => Some(StatusSocket { listener, path }),
            Err(e) => {
                edrm_os::say!(
                    "supervisor: no {what} socket at {} ({e}); its requests go over the control service",
                    path.display()
                );
                let _ = std::fs::remove_file(&path);
                None
            }
        }
    }
}

impl Drop for StatusSocket {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Who asked: a client of the control service, or a connection to the status socket.
enum Asker {
    Client(Request),
    Socket(UnixStream),
}

impl Asker {
    /// Sends the answer `text` (`ok` or not).
    fn respond(&self, ok: bool, started: Instant, text: &str) {
        match self {
            Asker::Client(req) => respond(req, ok, started, text),
            Asker::Socket(s) => {
                let a = if ok {
                    Answer::Status(text.to_string())
                } else {
                    Answer::Refused(text.to_string())
                };
                // A client that left has nothing to tell.
                let _ = (&*s).write_all(&status_socket::encode(&a));
            }
        }
    }
}

/// A request the desk holds: a swap the loop decides, or a `status` waiting for the
/// loop's counters.
struct Held {
    id: u64,
    status: bool,
    started: Instant,
    request: Asker,
}

/// A prepare whose executable is being asked for its description, on a thread of its
/// own (`EXE --describe` may take [`controller::sdk::DESCRIBE_TIMEOUT`]; the desk goes
/// on answering meanwhile).
struct Describing {
    held: Held,
    ask: SwapAsk,
    answer: std::sync::mpsc::Receiver<anyhow::Result<(edrm_config::config::LawId, bool)>>,
}

impl Describing {
    /// Asks `ask`'s executable for its law and whether it can be a warm spare.
    fn start(held: Held, ask: SwapAsk) -> Describing {
        let (tx, answer) = std::sync::mpsc::sync_channel(1);
        let exe = std::path::PathBuf::from(&ask.exe);
        // A thread that cannot start drops `tx`: [`Self::outcome`] says so.
        let _ = std::thread::Builder::new()
            .name("desk-describe".into())
            .spawn(move || {
                edrm_os::alloc::uncounted_thread();
                let _ = tx.send(controller::sdk::describe(&exe).map(|(law, d)| (law, d.spares)));
            });
        Describing { held, ask, answer }
    }

    /// The ask for the loop once the executable said it runs the asked law and can be a
    /// warm spare, or why not; none while it is asked.
    fn outcome(&self) -> Option<Result<SwapAsk, String>> {
        use std::sync::mpsc::TryRecvError;
        let exe = &self.ask.exe;
        let got = match self.answer.try_recv() {
            Err(TryRecvError::Empty) => return None,
            Err(TryRecvError::Disconnected) => {
                return Some(Err(format!(
                    "{exe}: asking it for its description failed (the desk's thread for it did not start, or ended without an answer)"
                )))
            }
            Ok(got) => got,
        };
        Some(match got {
            Err(e) => Err(format!("{e:#}")),
            Ok((_, false)) => Err(format!(
                "{exe}: its description does not say `\"spares\": true` (an SDK without warm spares): its swaps start processes"
            )),
            Ok((law, true)) => match &self.ask.law {
                Some(asked) if *asked != law => {
                    Err(format!("{exe} runs law {law}, not {asked}"))
                }
                _ => {
                    let mut ask = self.ask.clone();
                    ask.law = Some(law);
                    Ok(ask)
                }
            },
        })
    }
}

/// What the desk holds between its looks: requests waiting for the loop's answer, and
/// prepares whose executable is being described.
struct Books<'a> {
    run_id: &'a str,
    shared: &'a Shared,
    since: Instant,
    held: Vec<Held>,
    describing: Vec<Describing>,
    /// Control-socket connections whose request is still coming
    reading: Vec<Reading>,
    next_id: u64,
}

/// A control-socket connection whose request is still coming: its bytes so far.
struct Reading {
    stream: UnixStream,
    started: Instant,
    bytes: Vec<u8>,
}

/// The desk's loop, until [`Desk`] is dropped.
fn serve(
    run_id: &str,
    shared: &Shared,
    server: &iceoryx2::port::server::Server<services::Svc, ControlRequest, (), ControlResponse, ()>,
    sockets: &Sockets,
    mut asks: rtrb::Producer<Asked>,
    mut told: rtrb::Consumer<Told>,
) {
    let mut b = Books {
        run_id,
        shared,
        since: Instant::now(),
        held: Vec::with_capacity(RING),
        describing: Vec::new(),
        reading: Vec::new(),
        next_id: 0,
    };
    while !shared.stop.load(Ordering::Acquire) {
        // The phase first, then the answers: what the loop told before it ended is
        // answered as told.
        let phase = shared.phase.load(Ordering::Acquire);
        while let Ok(t) = told.pop() {
            b.told(t);
        }
        b.described(&mut asks);
        if phase == ENDED {
            b.refuse_all();
        }
        // Every request that came; a failed receive is tried again at the next look.
        while let Ok(Some(req)) = server.receive() {
            let c = *req;
            b.request(phase, &c, Asker::Client(req), &mut asks);
        }
        // Every connection to the status socket: a `status` each.
        let status = sockets.status.as_ref();
        while let Some(stream) = status.and_then(|s| s.listener.accept().ok()).map(|a| a.0) {
            b.connection(phase, stream);
        }
        // Every connection to the control socket, and the requests that came whole.
        let control = sockets.control.as_ref();
        while let Some(stream) = control.and_then(|s| s.listener.accept().ok()).map(|a| a.0) {
            b.accept_request(stream);
        }
        b.read_requests(phase, &mut asks);
        std::thread::sleep(POLL);
    }
    for h in b.held.drain(..) {
        h.request
            .respond(false, h.started, "the supervisor is closing");
    }
    for r in b.reading.drain(..) {
        let _ = r.stream.set_nonblocking(false);
        Asker::Socket(r.stream).respond(false, r.started, "the supervisor is closing");
    }
}

impl Books<'_> {
    /// Holds `asker`'s `status` until the loop's next counters (asked for now).
    fn hold_status(&mut self, started: Instant, asker: Asker) {
        self.shared.status_wanted.store(true, Ordering::Release);
        self.next_id += 1;
        self.held.push(Held {
            id: self.next_id,
            status: true,
            started,
            request: asker,
        });
    }

    /// What the loop told: a swap's or prepare's answer, or the counters every held
    /// `status` waits for.
    fn told(&mut self, t: Told) {
        match t {
            Told::Answer { id, ok, text } => {
                if let Some(k) = self.held.iter().position(|h| h.id == id && !h.status) {
                    let h = self.held.swap_remove(k);
                    h.request.respond(ok, h.started, &text);
                }
            }
            Told::Status(s) => {
                // The control service's answer has a fixed size; a socket takes all.
                let (short, whole) = (status_text(&s), serde_json::to_string(&s));
                self.held.retain(|h| {
                    if h.status {
                        let text = match (&h.request, &whole) {
                            (Asker::Socket(_), Ok(whole)) => whole,
                            _ => &short,
                        };
                        h.request.respond(true, h.started, text);
                    }
                    !h.status
                });
            }
        }
    }

    /// The prepares whose executable has described itself: refused, or handed to the
    /// loop.
    fn described(&mut self, asks: &mut rtrb::Producer<Asked>) {
        let mut k = 0;
        while k < self.describing.len() {
            let Some(outcome) = self.describing[k].outcome() else {
                k += 1;
                continue;
            };
            let d = self.describing.swap_remove(k);
            match outcome {
                Err(why) => d.held.request.respond(
                    false,
                    d.held.started,
                    &format!("refused: {why}; nothing was changed"),
                ),
                Ok(ask) => match asks.push(Asked {
                    id: d.held.id,
                    ask: Some(ask),
                }) {
                    Ok(()) => self.held.push(d.held),
                    Err(_) => d.held.request.respond(false, d.held.started, BUSY),
                },
            }
        }
    }

    /// The run ended: everything still held or being described is refused.
    fn refuse_all(&mut self) {
        for d in self.describing.drain(..) {
            d.held.request.respond(false, d.held.started, ENDED_REFUSAL);
        }
        for h in self.held.drain(..) {
            let why = if h.status {
                ENDED_STATUS
            } else {
                "the run ended before the swap completed"
            };
            h.request.respond(false, h.started, why);
        }
    }

    /// A request `c` from `asker` (the control service or socket), in the run's `phase`.
    fn request(
        &mut self,
        phase: u8,
        c: &ControlRequest,
        asker: Asker,
        asks: &mut rtrb::Producer<Asked>,
    ) {
        let started = Instant::now();
        match (phase, ControlKind::from_code(c.kind)) {
            (_, None) => asker.respond(false, started, &format!("unknown request kind {}", c.kind)),
            (STARTING, Some(kind)) => {
                let text = match kind {
                    ControlKind::Swap | ControlKind::Prepare => format!(
                        "refused: {}; nothing was changed; ask again once it runs",
                        starting(self.run_id, self.since)
                    ),
                    ControlKind::Status => starting_status(self.run_id, self.since),
                };
                asker.respond(false, started, &text);
            }
            (RUNNING, Some(ControlKind::Status)) => self.hold_status(started, asker),
            (RUNNING, Some(ControlKind::Swap)) => {
                self.next_id += 1;
                let ask = SwapAsk::read(c);
                match asks.push(Asked {
                    id: self.next_id,
                    ask,
                }) {
                    Ok(()) => self.held.push(Held {
                        id: self.next_id,
                        status: false,
                        started,
                        request: asker,
                    }),
                    Err(_) => asker.respond(false, started, BUSY),
                }
            }
            (RUNNING, Some(ControlKind::Prepare)) => self.prepare(c, asker, started),
            (_, Some(kind)) => {
                let text = match kind {
                    ControlKind::Swap | ControlKind::Prepare => ENDED_REFUSAL,
                    ControlKind::Status => ENDED_STATUS,
                };
                asker.respond(false, started, text);
            }
        }
    }

    /// A connection to the control socket: its request is read as it comes.
    fn accept_request(&mut self, stream: UnixStream) {
        let started = Instant::now();
        if self.reading.len() >= MAX_HELD_SOCKETS || stream.set_nonblocking(true).is_err() {
            Asker::Socket(stream).respond(false, started, BUSY);
            return;
        }
        self.reading.push(Reading {
            stream,
            started,
            bytes: Vec::new(),
        });
    }

    /// The control-socket requests that came whole (the client closed its side), each
    /// handled as the control service's; one that does not come within
    /// [`SOCKET_REQUEST`], or is longer than a request can be, is refused.
    fn read_requests(&mut self, phase: u8, asks: &mut rtrb::Producer<Asked>) {
        use std::io::Read;
        let mut k = 0;
        while k < self.reading.len() {
            let r = &mut self.reading[k];
            let mut chunk = [0u8; 1024];
            let done = loop {
                match (&r.stream).read(&mut chunk) {
                    Ok(0) => break Some(Ok(())),
                    Ok(n) if r.bytes.len() + n > status_socket::MAX_REQUEST_BYTES => {
                        break Some(Err("refused: the request is longer than any request"))
                    }
                    Ok(n) => r.bytes.extend_from_slice(&chunk[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        break (r.started.elapsed() > SOCKET_REQUEST)
                            .then_some(Err("refused: the request did not come whole within 10 s"))
                    }
                    Err(_) => break Some(Err("refused: reading the request failed")),
                }
            };
            let Some(done) = done else {
                k += 1;
                continue;
            };
            let r = self.reading.swap_remove(k);
            let _ = r.stream.set_nonblocking(false);
            let _ = r.stream.set_write_timeout(Some(SOCKET_WRITE));
            let asker = Asker::Socket(r.stream);
            match done.map(|()| status_socket::decode_request(&r.bytes)) {
                Ok(Ok(c)) => self.request(phase, &c, asker, asks),
                Ok(Err(why)) => asker.respond(false, r.started, &format!("refused: {why}")),
                Err(why) => asker.respond(false, r.started, why),
            }
        }
    }

    /// A `--prepare` while the run goes: its executable is described off the loop
    /// first, or it is refused.
    fn prepare(&mut self, c: &ControlRequest, asker: Asker, started: Instant) {
        self.next_id += 1;
        let ask = SwapAsk::read(c);
        let h = Held {
            id: self.next_id,
            status: false,
            started,
            request: asker,
        };
        match ask {
            Some(ask) if !ask.exe.is_empty() && self.describing.len() < RING => {
                self.describing.push(Describing::start(h, ask))
            }
            Some(ask) if !ask.exe.is_empty() => h.request.respond(false, h.started, BUSY),
            Some(_) => h.request.respond(
                false,
                h.started,
                "refused: --prepare needs the spares' executable (--exec); nothing was changed",
            ),
            None => h.request.respond(
                false,
                h.started,
                "refused: a text field of the request is longer than its field or not UTF-8; nothing was changed",
            ),
        }
    }

    /// A connection to the status socket, in the run's `phase`: a `status`.
    fn connection(&mut self, phase: u8, stream: std::os::unix::net::UnixStream) {
        let started = Instant::now();
        let _ = stream.set_nonblocking(false);
        let _ = stream.set_write_timeout(Some(SOCKET_WRITE));
        let asker = Asker::Socket(stream);
        let sockets = self
            .held
            .iter()
            .filter(|h| matches!(h.request, Asker::Socket(_)))
            .count();
        match phase {
            STARTING => asker.respond(false, started, &starting_status(self.run_id, self.since)),
            RUNNING if sockets < MAX_HELD_SOCKETS => self.hold_status(started, asker),
            RUNNING => asker.respond(
                false,
                started,
                "the supervisor has too many status requests in progress; ask again",
            ),
            _ => asker.respond(false, started, ENDED_STATUS),
        }
    }
}

/// A `status` while run `run_id`, begun at `since`, is starting.
fn starting_status(run_id: &str, since: Instant) -> String {
    format!("{}; ask again in a moment", starting(run_id, since))
}

/// What the desk answers while run `run_id`, begun at `since`, is starting.
fn starting(run_id: &str, since: Instant) -> String {
    format!(
        "run {run_id} is starting ({:.1} s so far: its processes are connecting)",
        since.elapsed().as_secs_f64()
    )
}

/// `status` as the answer's text: whole if it fits a response, else without the list
/// of controllers (the counters still fit).
fn status_text(s: &StatusReport) -> String {
    let text = serde_json::to_string(s).unwrap_or_default();
    if text.len() <= STATUS_BYTES {
        return text;
    }
    let short = StatusReport {
        controllers: Vec::new(),
        controllers_left_out: true,
        ..s.clone()
    };
    serde_json::to_string(&short).unwrap_or_default()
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
