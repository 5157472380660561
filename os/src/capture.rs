//! Running a short-lived helper command (a controller's `--describe`) with a bound on
//! everything it can cost the caller: its time, the bytes it may print, and what it
//! leaves behind. The command leads a process group of its own, which is killed when
//! it ends or overruns, so a helper it started (`sleep 30 &` holding its stdout) can
//! neither keep the caller waiting nor outlive it (issue 36 #4).

use rustix::event::{PollFd, PollFlags};
use std::io::Read as _;
use std::os::fd::{AsFd, BorrowedFd};
use std::os::unix::process::CommandExt as _;
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// What a bounded run of a command gave.
#[derive(Debug)]
pub struct Captured {
    /// Its exit status (None: it did not exit in time, and was killed)
    pub status: Option<ExitStatus>,
    /// Its standard output, at most the limit
    pub stdout: Vec<u8>,
    /// Its standard error, at most the limit
    pub stderr: Vec<u8>,
    /// How it ended, when not plainly
    pub overrun: Option<Overrun>,
}

/// Why a bounded run was cut short.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overrun {
    /// It did not exit within the time limit
    Time,
    /// It exited, but its output stayed open past the time limit (a process it started
    /// holds it and left its process group)
    OutputHeldOpen,
    /// It printed more than the byte limit on stdout or stderr
    Bytes,
}

impl Overrun {
    /// What it did, in words, with the limits.
    pub fn describe(self, timeout: Duration, max_bytes: usize) -> String {
        match self {
            Overrun::Time => format!("did not exit within {:.1} s", timeout.as_secs_f64()),
            Overrun::OutputHeldOpen => format!(
                "exited, but a process it started kept its output open past {:.1} s",
                timeout.as_secs_f64()
            ),
            Overrun::Bytes => format!("printed more than {max_bytes} bytes"),
        }
    }
}

/// Runs `cmd` (stdin null, stdout and stderr piped) in a process group of its own for
/// at most `timeout`, reading at most `max_bytes` of each stream as it prints (so a
/// large output never fills the pipe and stalls it). When it exits, or overruns, its
/// whole group is killed (SIGKILL) and reaped. Errors only when it cannot be started.
pub fn run_bounded(
    cmd: &mut Command,
    timeout: Duration,
    max_bytes: usize,
) -> std::io::Result<Captured> {
    let (mut child, mut streams) = spawn_piped(cmd)?;
    let pgid = child.id();
    let t0 = Instant::now();
    let mut status = None;
    let mut overrun = None;
    loop {
        if status.is_none() {
            if let Some(s) = child.try_wait()? {
                status = Some(s);
                // What it left in its group goes now: output that stays open after
                // this can only be held by a process that left the group.
                kill_group(pgid);
            }
        }
        let open: Vec<usize> = (0..2)
            .filter(|&i| streams[i].as_ref().is_some_and(|s| !s.eof))
            .collect();
        if status.is_some() && open.is_empty() {
            break;
        }
        if streams.iter().flatten().any(|s| s.bytes.len() > max_bytes) {
            overrun = Some(Overrun::Bytes);
            break;
        }
        let left = timeout.saturating_sub(t0.elapsed());
        if left.is_zero() {
            overrun = Some(if status.is_some() {
                Overrun::OutputHeldOpen
            } else {
                Overrun::Time
            });
            break;
        }
        // Wake on output, or every 5 ms to look whether it exited.
        read_ready(
            &mut streams,
            &open,
            left.min(Duration::from_millis(5)),
            max_bytes,
        );
    }
    Ok(finish(child, pgid, streams, status, overrun, max_bytes))
}

/// Kills and reaps what runs of an overrun (or unfinished) `child` and its group
/// `pgid`, and what it said, cut to `max_bytes` a stream.
fn finish(
    mut child: std::process::Child,
    pgid: u32,
    streams: [Option<Stream>; 2],
    mut status: Option<std::process::ExitStatus>,
    overrun: Option<Overrun>,
    max_bytes: usize,
) -> Captured {
    if overrun.is_some() || status.is_none() {
        kill_group(pgid);
        let _ = child.kill();
        status = child.wait().ok().filter(|_| overrun != Some(Overrun::Time));
    }
    let [stdout, stderr] = streams.map(|s| {
        let mut b = s.map(|s| s.bytes).unwrap_or_default();
        b.truncate(max_bytes);
        b
    });
    Captured {
        status,
        stdout,
        stderr,
        overrun,
    }
}

/// Starts `cmd` in a process group of its own, stdin null, its stdout and stderr read
/// here.
fn spawn_piped(cmd: &mut Command) -> std::io::Result<(std::process::Child, [Option<Stream>; 2])> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()?;
    let streams = [
        child.stdout.take().map(Stream::new),
        child.stderr.take().map(Stream::new),
    ];
    Ok((child, streams))
}

/// Waits at most `wait` for output on the `open` streams, and reads what came (at most
/// `max_bytes` each).
fn read_ready(streams: &mut [Option<Stream>; 2], open: &[usize], wait: Duration, max_bytes: usize) {
    let wait_ms = wait.as_millis().max(1) as i32;
    let mut fds: Vec<PollFd<'_>> = open
        .iter()
        .filter_map(|&i| streams[i].as_ref())
        .map(|s| PollFd::from_borrowed_fd(s.fd(), PollFlags::IN))
        .collect();
    let n = rustix::event::poll(&mut fds, wait_ms).unwrap_or(0);
    let ready: Vec<bool> = fds.iter().map(|f| !f.revents().is_empty()).collect();
    drop(fds);
    if n > 0 {
        for (k, &i) in open.iter().enumerate() {
            if ready.get(k).copied().unwrap_or(false) {
                if let Some(s) = streams[i].as_mut() {
                    s.read_some(max_bytes);
                }
            }
        }
    }
}

/// SIGKILL to process group `pgid` (it may be gone already).
fn kill_group(pgid: u32) {
    let _ = super::signals::send(super::signals::Target::Group(pgid), libc::SIGKILL);
}

/// One output stream being read without blocking.
struct Stream {
    pipe: Box<dyn ReadFd>,
    bytes: Vec<u8>,
    eof: bool,
}

trait ReadFd: std::io::Read + AsFd {}
impl ReadFd for std::process::ChildStdout {}
impl ReadFd for std::process::ChildStderr {}

impl Stream {
    fn new(pipe: impl ReadFd + 'static) -> Self {
        Stream {
            pipe: Box::new(pipe),
            bytes: Vec::new(),
            eof: false,
        }
    }

    fn fd(&self) -> BorrowedFd<'_> {
        self.pipe.as_fd()
    }

    /// One read of what is there (poll said it is readable: the read does not block),
    /// never past one byte beyond `max_bytes` in all.
    fn read_some(&mut self, max_bytes: usize) {
        let mut buf = [0u8; 8192];
        let want = (max_bytes + 1)
            .saturating_sub(self.bytes.len())
            .clamp(1, buf.len());
        match self.pipe.read(&mut buf[..want]) {
            Ok(0) => self.eof = true,
            Ok(n) => self.bytes.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => self.eof = true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str) -> Command {
        let mut c = Command::new("/bin/sh");
        c.arg("-c").arg(script);
        c
    }

    #[test]
    fn a_plain_command_gives_its_output_and_status() {
        let c = run_bounded(
            &mut sh("echo hi; echo err >&2; exit 3"),
            Duration::from_secs(5),
            100,
        )
        .unwrap();
        assert_eq!(
            (c.stdout.as_slice(), c.stderr.as_slice()),
            (&b"hi\n"[..], &b"err\n"[..])
        );
        assert_eq!(c.status.and_then(|s| s.code()), Some(3));
        assert_eq!(c.overrun, None);
    }

    #[test]
    fn a_helper_holding_the_output_is_killed_with_the_group_at_once() {
        // `sleep 30 &` inherits stdout: before, the reader waited for it 30 s.
        let t0 = Instant::now();
        let c = run_bounded(
            &mut sh("echo '{}'; sleep 30 &"),
            Duration::from_secs(3),
            100,
        )
        .unwrap();
        assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
        assert_eq!(c.stdout, b"{}\n");
        assert!(c.status.is_some_and(|s| s.success()), "{c:?}");
        assert_eq!(c.overrun, None);
    }

    #[test]
    fn a_helper_that_leaves_the_group_is_an_overrun_not_a_hang() {
        // setsid puts the helper out of reach of the group's kill: the output stays
        // open, and the run ends at its time limit saying so. The shell exits only once
        // the helper has left the group (it touches a file after setsid), else the kill
        // could reach it first (seen under the suite's load).
        let mark = std::env::temp_dir().join(format!("edrm-capture-sid-{}", std::process::id()));
        let m = mark.display();
        let t0 = Instant::now();
        let c = run_bounded(
            &mut sh(&format!(
                "echo '{{}}'; setsid sh -c 'touch {m}; exec sleep 5' & i=0; while [ ! -e {m} ] && [ $i -lt 300 ]; do sleep 0.01; i=$((i+1)); done; exit 0"
            )),
            Duration::from_millis(500),
            100,
        )
        .unwrap();
        let _ = std::fs::remove_file(&mark);
        assert!(t0.elapsed() < Duration::from_secs(3), "{:?}", t0.elapsed());
        assert_eq!(c.overrun, Some(Overrun::OutputHeldOpen), "{c:?}");
        assert_eq!(c.stdout, b"{}\n");
    }

    #[test]
    fn a_flood_is_cut_at_the_limit_and_a_hang_at_the_time() {
        let c = run_bounded(&mut sh("yes garbage"), Duration::from_secs(5), 10_000).unwrap();
        assert_eq!(c.overrun, Some(Overrun::Bytes));
        assert_eq!(c.stdout.len(), 10_000);
        let t0 = Instant::now();
        let c = run_bounded(&mut sh("sleep 30"), Duration::from_millis(300), 100).unwrap();
        assert_eq!(c.overrun, Some(Overrun::Time));
        assert!(c.status.is_none());
        assert!(t0.elapsed() < Duration::from_secs(2));
    }
}
