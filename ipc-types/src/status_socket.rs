//! The run's status socket: a Unix stream socket beside iceoryx2's files
//! (`<iceoryx2 root>/edrm-<run id>.status`) on which the supervisor's control desk
//! answers `supervisor status` and `list` without the client making an iceoryx2 node.
//!
//! Why (issue 37, "watching costs nothing"): a `status` process every 50 ms during a
//! 10 kHz run cost the loop 2.76 × the plain run's misses when it asked over the
//! control service, against 1.08 × for starting the same binary without asking. What
//! a short-lived iceoryx2 client does — its node, its port, the shared-memory files it
//! creates, maps, unmaps and removes, and the desk's mapping of them in the
//! supervisor's own address space — is what the socket avoids: a connect, one read.
//!
//! Protocol: connecting asks for the status (there is nothing to send); the desk
//! writes `ok\n` and the status JSON, or `no\n` and why not (the run is starting or
//! has ended), and closes. Who may connect is who may open the run's iceoryx2 files:
//! the socket sits in their directory.
//!
//! Beside it, the run's **control socket** (`edrm-<run id>.control`) takes the requests
//! of `supervisor swap` (and `--prepare`): the client writes its request as one JSON
//! object ([`encode_request`]), shuts its side for writing, and reads the answer the
//! status socket's way (`ok\n` or `no\n`, then the text). Measured at 10 kHz (issue 38,
//! BENCHMARKS "Spares joining a running stack"): a `swap --prepare` every 500 ms over
//! the control service cost the loop 4–5 × a plain run's misses, most of it the
//! client's own iceoryx2 node.
//!
//! A socket whose supervisor crashed stays behind as a file nobody listens on; the
//! next supervisor's desk removes this user's such files ([`remove_dead`]).

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::time::Duration;
use wire::messages::{read_text_exact, write_text_exact, ControlRequest};

/// The longest path a Unix socket address holds (`sun_path`, with its NUL) [bytes].
const SUN_PATH_BYTES: usize = 108;

const PREFIX: &str = "edrm-";
const SUFFIX: &str = ".status";
const CONTROL_SUFFIX: &str = ".control";

/// The longest request the control socket reads [bytes] (a request's texts fit in
/// about 1 kB).
pub const MAX_REQUEST_BYTES: usize = 4096;

/// The status socket's path of run `run_id`, or none when iceoryx2's root makes it
/// longer than a socket address holds (the status then goes over the control service).
pub fn path(run_id: &str) -> Option<PathBuf> {
    socket_path(run_id, SUFFIX)
}

/// The control socket's path of run `run_id`, or none when it would not fit a socket
/// address (swaps then go over the control service).
pub fn control_path(run_id: &str) -> Option<PathBuf> {
    socket_path(run_id, CONTROL_SUFFIX)
}

/// The path of run `run_id`'s socket whose name ends in `suffix`, beside iceoryx2's
/// files, or none when it would not fit a socket address.
pub(crate) fn socket_path(run_id: &str, suffix: &str) -> Option<PathBuf> {
    let root = crate::services::root_dir();
    let p = PathBuf::from(root).join(format!("{PREFIX}{run_id}{suffix}"));
    (p.as_os_str().len() < SUN_PATH_BYTES).then_some(p)
}

/// The name endings of a run's sockets: status, control, watch.
const SUFFIXES: [&str; 3] = [SUFFIX, CONTROL_SUFFIX, crate::watch_socket::SUFFIX];

/// Run `run_id`'s sockets' paths (status, control, watch) that fit a socket address.
pub fn run_sockets(run_id: &str) -> impl Iterator<Item = PathBuf> + '_ {
    SUFFIXES
        .iter()
        .filter_map(move |suffix| socket_path(run_id, suffix))
}

/// A control request on the wire: [`ControlRequest`]'s fields, its texts as strings.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct WireRequest {
    kind: u32,
    joint: u32,
    law: u32,
    law_name: String,
    exec: String,
    gains: String,
}

/// `req` as the control socket's request bytes; an error when a text of it is not
/// UTF-8 (a request built with [`wire::messages::write_text_exact`] is).
pub fn encode_request(req: &ControlRequest) -> Result<Vec<u8>, String> {
    let text = |field: &[u8], len: u32, what: &str| {
        read_text_exact(field, len).ok_or_else(|| format!("the request's {what} is not UTF-8"))
    };
    let w = WireRequest {
        kind: req.kind,
        joint: req.joint,
        law: req.law,
        law_name: text(&req.law_name, req.law_name_len, "law name")?,
        exec: text(&req.exec, req.exec_len, "executable")?,
        gains: text(&req.gains, req.gains_len, "gains")?,
    };
    serde_json::to_vec(&w).map_err(|e| e.to_string())
}

/// The request in `bytes`, or why they are not one (not JSON of its fields, a text too
/// long for its field).
pub fn decode_request(bytes: &[u8]) -> Result<ControlRequest, String> {
    let w: WireRequest =
        serde_json::from_slice(bytes).map_err(|e| format!("not a control request: {e}"))?;
    let mut req = ControlRequest {
        kind: w.kind,
        joint: w.joint,
        law: w.law,
        ..ControlRequest::empty(wire::messages::ControlKind::Status)
    };
    req.law_name_len = write_text_exact(&mut req.law_name, &w.law_name, "the law name")?;
    req.exec_len = write_text_exact(&mut req.exec, &w.exec, "the executable")?;
    req.gains_len = write_text_exact(&mut req.gains, &w.gains, "the gains")?;
    Ok(req)
}

/// Sends `req` to run `run_id`'s control socket and waits at most `timeout` for the
/// answer. None when there is no socket to ask (no such run, a supervisor without one,
/// a path too long): the caller asks the control service instead.
pub fn ask_control(
    run_id: &str,
    req: &ControlRequest,
    timeout: Duration,
) -> Option<Result<Answer, String>> {
    let mut stream = UnixStream::connect(control_path(run_id)?).ok()?;
    let sent = encode_request(req).and_then(|bytes| {
        stream
            .set_write_timeout(Some(timeout))
            .and_then(|()| stream.write_all(&bytes))
            .and_then(|()| stream.shutdown(std::net::Shutdown::Write))
            .map_err(|e| format!("sending the request: {e}"))
    });
    Some(sent.and_then(|()| read_answer(stream, timeout)))
}

/// What a status socket answered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Answer {
    /// The status JSON
    Status(String),
    /// Why there is none (starting, ended)
    Refused(String),
}

/// The answer's bytes on the wire.
pub fn encode(answer: &Answer) -> Vec<u8> {
    let (tag, text) = match answer {
        Answer::Status(t) => ("ok\n", t),
        Answer::Refused(t) => ("no\n", t),
    };
    let mut out = Vec::with_capacity(tag.len() + text.len());
    out.extend_from_slice(tag.as_bytes());
    out.extend_from_slice(text.as_bytes());
    out
}

/// The answer in `bytes`, or why they are not one.
pub fn decode(bytes: &[u8]) -> Result<Answer, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "the answer is not UTF-8".to_string())?;
    if let Some(s) = text.strip_prefix("ok\n") {
        Ok(Answer::Status(s.to_string()))
    } else if let Some(s) = text.strip_prefix("no\n") {
        Ok(Answer::Refused(s.to_string()))
    } else if text.is_empty() {
        Err(
            "the supervisor closed the connection without answering (it is ending, or ended)"
                .into(),
        )
    } else {
        Err(format!(
            "not a status answer: {:?}",
            text.chars().take(40).collect::<String>()
        ))
    }
}

/// Asks run `run_id`'s status socket, waiting at most `timeout` for the answer. None
/// when there is no socket to ask (no such run, a supervisor without one, or a path too
/// long): the caller asks the control service instead, whose errors name the run.
pub fn ask(run_id: &str, timeout: Duration) -> Option<Result<Answer, String>> {
    let stream = UnixStream::connect(path(run_id)?).ok()?;
    Some(read_answer(stream, timeout))
}

fn read_answer(mut stream: UnixStream, timeout: Duration) -> Result<Answer, String> {
    stream
        .set_read_timeout(Some(timeout))
        .map_err(|e| format!("setting the read timeout: {e}"))?;
    let mut bytes = Vec::new();
    match stream.read_to_end(&mut bytes) {
        Ok(_) => decode(&bytes),
        Err(e)
            if e.kind() == std::io::ErrorKind::WouldBlock
                || e.kind() == std::io::ErrorKind::TimedOut =>
        {
            Err(format!("no answer within {timeout:?}"))
        }
        Err(e) => Err(format!("reading the answer: {e}")),
    }
}

/// Whether nobody listens on the socket at `p` (a supervisor that was killed left it).
pub fn dead(p: &std::path::Path) -> bool {
    matches!(
        UnixStream::connect(p),
        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused
    )
}

/// Removes run `run_id`'s status, control and watch sockets if nobody listens on them (its
/// supervisor was killed): what the plant, which outlives it, does before it exits.
/// Whether it removed any.
pub fn remove_if_dead(run_id: &str) -> bool {
    let mut removed = false;
    for p in run_sockets(run_id) {
        removed |= dead(&p) && std::fs::remove_file(&p).is_ok();
    }
    removed
}

/// Removes this user's status, control and watch sockets that nobody listens on (left by crashed
/// supervisors); returns how many.
pub fn remove_dead() -> usize {
    use std::os::unix::fs::MetadataExt;
    let root = crate::services::root_dir();
    let Ok(dir) = std::fs::read_dir(&root) else {
        return 0;
    };
    let uid = edrm_os::host::uid();
    let mut removed = 0;
    for entry in dir.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(PREFIX) && SUFFIXES.iter().any(|suffix| name.ends_with(suffix))) {
            continue;
        }
        let p = entry.path();
        let ours = std::fs::symlink_metadata(&p).is_ok_and(|m| m.uid() == uid);
        if ours && dead(&p) && std::fs::remove_file(&p).is_ok() {
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_survive_the_wire_and_garbage_is_named() {
        for a in [
            Answer::Status("{\"run_id\":\"x\"}".into()),
            Answer::Refused("run x is starting".into()),
            Answer::Status(String::new()),
        ] {
            assert_eq!(decode(&encode(&a)), Ok(a));
        }
        assert!(decode(b"").unwrap_err().contains("without answering"));
        assert!(decode(b"HTTP/1.1 200")
            .unwrap_err()
            .contains("not a status answer"));
        assert!(decode(&[0xff, 0xfe]).unwrap_err().contains("UTF-8"));
    }

    #[test]
    fn requests_survive_the_wire_and_garbage_or_an_overlong_text_is_refused() {
        let mut req = ControlRequest {
            joint: 3,
            law: 7,
            ..ControlRequest::empty(wire::messages::ControlKind::Prepare)
        };
        req.exec_len = write_text_exact(&mut req.exec, "/opt/laws/ü-law", "exec").unwrap();
        req.gains_len = write_text_exact(&mut req.gains, "k=70,lambda=2", "gains").unwrap();
        let back = decode_request(&encode_request(&req).unwrap()).unwrap();
        assert_eq!(
            (back.kind, back.joint, back.law, back.law_name_len),
            (req.kind, 3, 7, 0)
        );
        assert_eq!(
            back.exec[..back.exec_len as usize],
            req.exec[..req.exec_len as usize]
        );
        assert_eq!(
            back.gains[..back.gains_len as usize],
            req.gains[..req.gains_len as usize]
        );
        assert!(decode_request(b"status")
            .unwrap_err()
            .contains("not a control request"));
        let long = format!(
            r#"{{"kind":1,"joint":0,"law":0,"law_name":"","exec":"{}","gains":""}}"#,
            "x".repeat(300)
        );
        assert!(
            decode_request(long.as_bytes()).is_err(),
            "an executable path past its field"
        );
    }

    #[test]
    fn a_socket_nobody_listens_on_is_removed_and_a_live_one_is_kept() {
        let dead_id = format!("sock-dead-{}", std::process::id());
        let live_id = format!("sock-live-{}", std::process::id());
        let (dead, live) = (path(&dead_id).unwrap(), path(&live_id).unwrap());
        if let Some(d) = dead.parent() {
            std::fs::create_dir_all(d).unwrap();
        }
        // A listener dropped leaves its file: what a crashed supervisor leaves.
        drop(std::os::unix::net::UnixListener::bind(&dead).unwrap());
        let listener = std::os::unix::net::UnixListener::bind(&live).unwrap();
        assert!(dead.exists());
        remove_dead();
        assert!(!dead.exists(), "a socket nobody listens on is removed");
        assert!(live.exists(), "a listened-on socket is kept");
        drop(listener);
        let _ = std::fs::remove_file(&live);
        assert!(
            ask(&dead_id, Duration::from_millis(100)).is_none(),
            "no socket: ask the service"
        );
    }
}
