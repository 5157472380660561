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
//! the socket sits in their directory. Swaps stay on the control service.
//!
//! A socket whose supervisor crashed stays behind as a file nobody listens on; the
//! next supervisor's desk removes this user's such files ([`remove_dead`]).

use std::io::Read;
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::time::Duration;

/// The longest path a Unix socket address holds (`sun_path`, with its NUL) [bytes].
const SUN_PATH_BYTES: usize = 108;

const PREFIX: &str = "edrm-";
const SUFFIX: &str = ".status";

/// The status socket's path of run `run_id`, or none when iceoryx2's root makes it
/// longer than a socket address holds (the status then goes over the control service).
pub fn path(run_id: &str) -> Option<PathBuf> {
    let root = crate::services::root_dir();
    let p = PathBuf::from(root).join(format!("{PREFIX}{run_id}{SUFFIX}"));
    (p.as_os_str().len() < SUN_PATH_BYTES).then_some(p)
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
fn dead(p: &std::path::Path) -> bool {
    matches!(
        UnixStream::connect(p),
        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused
    )
}

/// Removes run `run_id`'s status socket if nobody listens on it (its supervisor was
/// killed): what the plant, which outlives it, does before it exits. Whether it did.
pub fn remove_if_dead(run_id: &str) -> bool {
    path(run_id).is_some_and(|p| dead(&p) && std::fs::remove_file(&p).is_ok())
}

/// Removes this user's status sockets that nobody listens on (left by crashed
/// supervisors); returns how many.
pub fn remove_dead() -> usize {
    use std::os::unix::fs::MetadataExt;
    let root = crate::services::root_dir();
    let Ok(dir) = std::fs::read_dir(&root) else {
        return 0;
    };
    let uid = crate::os::host::uid();
    let mut removed = 0;
    for entry in dir.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(PREFIX) && name.ends_with(SUFFIX)) {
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
