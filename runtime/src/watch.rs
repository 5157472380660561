//! The run's watch socket, served by the record writer: the telemetry and the events
//! streamed to `supervisor top` viewers that make no iceoryx2 node
//! ([`ipc_types::watch_socket`] has the why and the protocol).
//!
//! It runs on the writer's thread, off the loop's core: the loop never sees a viewer.
//! Nothing here blocks: the listener and every viewer's socket are non-blocking, a
//! viewer whose socket cannot take a whole frame at once is dropped (a viewer that
//! does not read must not make the writer wait or hold frames for it).

use ipc_types::services::{EVENT_HISTORY, MAX_VIEWERS};
use ipc_types::watch_socket::{self, EVENT_TAG, TELEMETRY_TAG};
use std::collections::VecDeque;
use std::io::Write as _;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use wire::messages::{as_bytes, EventMessage, Telemetry};

/// The watch socket's listener, its viewers, and what a newcomer is sent first.
pub struct Watchers {
    listener: UnixListener,
    path: PathBuf,
    viewers: Vec<UnixStream>,
    /// The newest events, oldest first (at most [`EVENT_HISTORY`])
    history: VecDeque<EventMessage>,
    latest: Option<Telemetry>,
    /// Viewers taken, and dropped because their socket was full or closed
    pub(crate) accepted: u64,
    pub(crate) dropped: u64,
    frame: Vec<u8>,
}

impl Watchers {
    /// Listens on run `run_id`'s watch socket; None (said by the caller) when its path
    /// does not fit a socket address or cannot be bound: viewers then subscribe to the
    /// services.
    pub fn open(run_id: &str) -> Result<Watchers, String> {
        let path = watch_socket::path(run_id)
            .ok_or("the watch socket's path is longer than a socket address holds")?;
        // A socket left by a crashed supervisor of this run id: nobody listens on it.
        if ipc_types::status_socket::dead(&path) {
            let _ = std::fs::remove_file(&path);
        }
        let listener = UnixListener::bind(&path)
            .and_then(|l| l.set_nonblocking(true).map(|()| l))
            .map_err(|e| format!("listening on {}: {e}", path.display()))?;
        Ok(Watchers {
            listener,
            path,
            viewers: Vec::with_capacity(MAX_VIEWERS),
            history: VecDeque::with_capacity(EVENT_HISTORY),
            latest: None,
            accepted: 0,
            dropped: 0,
            frame: Vec::with_capacity(1 + std::mem::size_of::<EventMessage>() * 2),
        })
    }

    /// Takes the viewers that connected since the last call (at most [`MAX_VIEWERS`] at
    /// once; more are closed at once, so their reads end), each sent the recent events
    /// and the latest snapshot.
    pub fn accept(&mut self) {
        while let Ok((stream, _)) = self.listener.accept() {
            if self.viewers.len() >= MAX_VIEWERS || stream.set_nonblocking(true).is_err() {
                self.dropped += 1;
                continue;
            }
            let mut first = Vec::new();
            for e in &self.history {
                watch_socket::frame(&mut first, EVENT_TAG, as_bytes(e));
            }
            if let Some(t) = &self.latest {
                watch_socket::frame(&mut first, TELEMETRY_TAG, as_bytes(t));
            }
            let mut s = stream;
            if whole(&mut s, &first) {
                self.viewers.push(s);
                self.accepted += 1;
            } else {
                self.dropped += 1;
            }
        }
    }

    /// An event, to every viewer and into the history.
    pub fn event(&mut self, m: EventMessage) {
        if self.history.len() == EVENT_HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(m);
        self.send(EVENT_TAG, &m);
    }

    /// A snapshot, to every viewer (and to those who come later, until the next).
    pub fn telemetry(&mut self, t: &Telemetry) {
        self.latest = Some(*t);
        self.send(TELEMETRY_TAG, t);
    }

    fn send<T: wire::messages::Plain>(&mut self, tag: u8, m: &T) {
        if self.viewers.is_empty() {
            return;
        }
        self.frame.clear();
        watch_socket::frame(&mut self.frame, tag, as_bytes(m));
        let before = self.viewers.len();
        let frame = &self.frame;
        self.viewers.retain_mut(|s| whole(s, frame));
        self.dropped += (before - self.viewers.len()) as u64;
    }
}

/// Whether `bytes` went into `s` whole in one non-blocking write (else the viewer is
/// dropped: a part frame would break the stream, and waiting for it would hold the
/// writer).
fn whole(s: &mut UnixStream, bytes: &[u8]) -> bool {
    bytes.is_empty() || matches!(s.write(bytes), Ok(n) if n == bytes.len())
}

impl Drop for Watchers {
    /// The socket's file goes with the run (its viewers' reads then end).
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::watch_socket::{take_frames, Frame};
    use std::io::Read as _;
    use wire::messages::{from_bytes, Severity};

    fn telemetry(seq: u64) -> Telemetry {
        let mut t = from_bytes::<Telemetry>(&vec![0; std::mem::size_of::<Telemetry>()]).unwrap();
        t.seq = seq;
        t
    }

    /// What `s` has sent so far, as (tag, event or snapshot number) per frame.
    fn read_frames(s: &mut UnixStream, buf: &mut Vec<u8>) -> Vec<(u8, u64)> {
        s.set_nonblocking(true).unwrap();
        let mut chunk = [0u8; 65536];
        while let Ok(n) = s.read(&mut chunk) {
            if n == 0 {
                break;
            }
            buf.extend_from_slice(&chunk[..n]);
        }
        take_frames(buf)
            .unwrap()
            .into_iter()
            .map(|f| match f {
                Frame::Telemetry(t) => (TELEMETRY_TAG, t.seq),
                Frame::Event(e) => (EVENT_TAG, e.seq),
            })
            .collect()
    }

    #[test]
    fn viewers_get_the_history_then_the_stream_and_one_that_does_not_read_is_dropped() {
        let id = format!("watchtest{}", std::process::id());
        let mut w = Watchers::open(&id).unwrap();
        let path = watch_socket::path(&id).unwrap();
        for seq in 0..(EVENT_HISTORY as u64 + 5) {
            w.event(EventMessage::new(seq, 0.1, Severity::Info, "an event"));
        }
        w.telemetry(&telemetry(1));
        // A newcomer: the newest EVENT_HISTORY events and the latest snapshot, then
        // what comes after.
        let mut a = UnixStream::connect(&path).unwrap();
        w.accept();
        w.event(EventMessage::new(
            EVENT_HISTORY as u64 + 5,
            0.2,
            Severity::Info,
            "later",
        ));
        w.telemetry(&telemetry(2));
        let mut buf = Vec::new();
        let got = read_frames(&mut a, &mut buf);
        let mut want: Vec<(u8, u64)> = (5..EVENT_HISTORY as u64 + 5)
            .map(|s| (EVENT_TAG, s))
            .collect();
        want.extend([
            (TELEMETRY_TAG, 1),
            (EVENT_TAG, EVENT_HISTORY as u64 + 5),
            (TELEMETRY_TAG, 2),
        ]);
        assert_eq!(got, want);
        // A viewer that never reads fills its socket and is dropped; the reader keeps
        // getting every frame, and the writer never waited.
        let _silent = UnixStream::connect(&path).unwrap();
        w.accept();
        assert_eq!((w.accepted, w.dropped), (2, 0));
        let mut seen = 0;
        for seq in 3..3000 {
            w.telemetry(&telemetry(seq));
            seen += read_frames(&mut a, &mut buf).len();
        }
        assert_eq!((w.accepted, w.dropped, w.viewers.len()), (2, 1, 1));
        assert_eq!(seen, 2997, "the reader got every snapshot");
        // The socket's file goes with the writer; the reader's stream ends.
        drop(w);
        assert!(!path.exists());
        let mut rest = Vec::new();
        a.set_nonblocking(false).unwrap();
        assert_eq!(a.read_to_end(&mut rest).unwrap(), 0);
    }
}
