//! The run's watch socket: a Unix stream socket beside iceoryx2's files
//! (`<iceoryx2 root>/edrm-<run id>.watch`) on which the supervisor's record writer
//! streams the telemetry and the events to `supervisor top`, without the viewer making
//! an iceoryx2 node.
//!
//! Why (issue 37, "watching costs nothing"): 20 `top --once` viewers during a 10 kHz
//! run cost the loop 1.34 × a plain run's misses when each opened iceoryx2 subscribers
//! (its node, its ports, the shared-memory files it creates, maps and removes), where
//! `status` over the run's status socket cost what starting the binary costs
//! ([`crate::status_socket`]). A viewer here is a connect and reads.
//!
//! Protocol: connecting subscribes (nothing is sent to the writer). The writer sends
//! the run's recent events (at most [`crate::services::EVENT_HISTORY`]) and its latest
//! snapshot, then each event and snapshot as it comes, as frames: one tag byte
//! ([`TELEMETRY_TAG`], [`EVENT_TAG`]) and the message's bytes
//! ([`wire::messages::Plain`]). A viewer that does not read keeps nothing waiting: the
//! writer's sends never block, and a viewer whose socket is full is dropped (its reads
//! then end). The writer closes every viewer when the run ends.

use std::path::PathBuf;
use wire::messages::{from_bytes, EventMessage, Telemetry};

/// The watch socket's file name ends so.
pub const SUFFIX: &str = ".watch";
/// The tag byte of a [`Telemetry`] frame.
pub const TELEMETRY_TAG: u8 = b'T';
/// The tag byte of an [`EventMessage`] frame.
pub const EVENT_TAG: u8 = b'E';

/// The watch socket's path of run `run_id`, or none when iceoryx2's root makes it
/// longer than a socket address holds (viewers then subscribe to the services).
pub fn path(run_id: &str) -> Option<PathBuf> {
    crate::status_socket::socket_path(run_id, SUFFIX)
}

/// `tag` and `bytes` as one frame, appended to `out`.
pub fn frame(out: &mut Vec<u8>, tag: u8, bytes: &[u8]) {
    out.push(tag);
    out.extend_from_slice(bytes);
}

/// What a frame carried.
#[derive(Debug, Clone)]
pub enum Frame {
    /// A snapshot (3 kB)
    Telemetry(Box<Telemetry>),
    /// An event (0.5 kB)
    Event(Box<EventMessage>),
}

/// The whole frames at the start of `buf`, removed from it; a part frame stays for
/// the next read. An error names a tag that is not one (the stream is then not a watch
/// socket's, or was cut).
pub fn take_frames(buf: &mut Vec<u8>) -> Result<Vec<Frame>, String> {
    let mut frames = Vec::new();
    let mut at = 0;
    while let Some(&tag) = buf.get(at) {
        let len = match tag {
            TELEMETRY_TAG => std::mem::size_of::<Telemetry>(),
            EVENT_TAG => std::mem::size_of::<EventMessage>(),
            other => {
                return Err(format!(
                    "not a watch-socket frame: tag byte {other:#04x} at byte {at} of {}",
                    buf.len()
                ))
            }
        };
        let Some(body) = buf.get(at + 1..at + 1 + len) else {
            break;
        };
        let f = if tag == TELEMETRY_TAG {
            from_bytes::<Telemetry>(body).map(|t| Frame::Telemetry(Box::new(t)))
        } else {
            from_bytes::<EventMessage>(body).map(|e| Frame::Event(Box::new(e)))
        };
        // Any bytes of the right size are a value (`Plain`).
        frames.extend(f);
        at += 1 + len;
    }
    buf.drain(..at);
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::messages::{as_bytes, Severity};

    /// A frame's tag and bytes, to compare.
    fn bytes(f: &Frame) -> (u8, Vec<u8>) {
        match f {
            Frame::Telemetry(t) => (TELEMETRY_TAG, as_bytes(t.as_ref()).to_vec()),
            Frame::Event(e) => (EVENT_TAG, as_bytes(e.as_ref()).to_vec()),
        }
    }

    #[test]
    fn frames_survive_the_wire_split_anywhere_and_garbage_is_named() {
        let mut t = from_bytes::<Telemetry>(&vec![0; std::mem::size_of::<Telemetry>()]).unwrap();
        t.seq = 7;
        let e = EventMessage::new(3, 1.5, Severity::Warning, "joint 0: a warning");
        let mut wire = Vec::new();
        frame(&mut wire, EVENT_TAG, as_bytes(&e));
        frame(&mut wire, TELEMETRY_TAG, as_bytes(&t));
        frame(&mut wire, EVENT_TAG, as_bytes(&e));
        let want = [
            Frame::Event(Box::new(e)),
            Frame::Telemetry(Box::new(t)),
            Frame::Event(Box::new(e)),
        ]
        .map(|f| bytes(&f));
        // Fed in every split of two reads, the same frames come out, in order.
        for cut in 0..=wire.len() {
            let mut buf = wire[..cut].to_vec();
            let mut got = take_frames(&mut buf).unwrap();
            buf.extend_from_slice(&wire[cut..]);
            got.extend(take_frames(&mut buf).unwrap());
            assert!(buf.is_empty(), "cut {cut}: {} bytes left", buf.len());
            assert_eq!(got.iter().map(bytes).collect::<Vec<_>>(), want, "cut {cut}");
        }
        let mut bad = b"ok\n{}".to_vec();
        let err = take_frames(&mut bad).unwrap_err();
        assert!(err.contains("tag byte 0x6f at byte 0"), "{err}");
    }

    #[test]
    fn the_path_sits_beside_the_status_socket() {
        let p = path("run1").expect("a short root");
        let s = crate::status_socket::path("run1").expect("a short root");
        assert_eq!(p.parent(), s.parent());
        assert!(p.to_string_lossy().ends_with("edrm-run1.watch"), "{p:?}");
    }
}
