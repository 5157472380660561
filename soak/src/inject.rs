//! Injecting the planned faults into a running stack: each fault's target is looked up
//! in the supervisor's status just before it (who is in charge, who is standby, the
//! plant's pid), then hit. Stops, hogs and rogues last their length on their own
//! threads or processes, and swaps wait for their answers on theirs, so the plan's
//! times hold.

use crate::check::Injected;
use crate::plan::{Fault, FaultKind};
use edrm_os::clock::now_ns;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use wire::messages::{law_code, read_text, write_text, ControlKind};

/// How long a swap's answer is waited for.
const SWAP_TIMEOUT: Duration = Duration::from_secs(20);

/// What injects into one run.
pub struct Injector {
    run_id: String,
    /// This executable (its hidden `soak-hog` and `soak-rogue` verbs)
    exe: PathBuf,
    /// A file that is not executable, for the hostile swap
    not_executable: PathBuf,
    /// The faults so far (threads fill in their ends and answers)
    pub done: Arc<Mutex<Vec<Injected>>>,
    threads: Vec<JoinHandle<()>>,
    /// Each helper's pid and the thread that waits for it
    helpers: Vec<(i32, JoinHandle<()>)>,
    /// Pids of every helper started (checked to be gone at the end)
    pub helper_pids: Vec<i32>,
}

fn signal(pid: i32, sig: i32) -> bool {
    use edrm_os::signals::{send, Target};
    u32::try_from(pid).is_ok_and(|p| send(Target::Process(p), sig).is_ok())
}

/// The child of `role` on `joint` in a status answer: (name, pid, law).
fn controller(status: &Value, joint: usize, role: &str) -> Option<(String, i32, String)> {
    status["controllers"].as_array()?.iter().find_map(|c| {
        (c["joint"].as_u64() == Some(joint as u64) && c["role"].as_str() == Some(role)).then(|| {
            (
                c["name"].as_str().unwrap_or("").to_string(),
                c["pid"].as_i64().unwrap_or(0) as i32,
                c["law"].as_str().unwrap_or("").to_string(),
            )
        })
    })
}

impl Injector {
    /// For run `run_id`; `dir` takes the soak's own files (the non-executable one).
    pub fn new(run_id: &str, dir: &Path) -> anyhow::Result<Injector> {
        let not_executable = dir.join("not-a-controller.txt");
        std::fs::write(
            &not_executable,
            "not a controller: a hostile swap names this file\n",
        )?;
        Ok(Injector {
            run_id: run_id.to_string(),
            exe: std::env::current_exe()?,
            not_executable,
            done: Arc::new(Mutex::new(Vec::new())),
            threads: Vec::new(),
            helpers: Vec::new(),
            helper_pids: Vec::new(),
        })
    }

    fn push(&self, i: Injected) -> usize {
        let mut d = self.done.lock().expect("no thread panics holding it");
        d.push(i);
        d.len() - 1
    }

    /// Notes `fault` as not injected, and why.
    pub fn skip(&mut self, fault: Fault, why: String) {
        self.push(Injected {
            skipped: Some(why),
            ..Injected::now(fault)
        });
    }

    /// Injects `fault` now, given the supervisor's current `status`.
    pub fn inject(&mut self, fault: Fault, status: &Value) {
        let mut i = Injected::now(fault);
        let j = fault.joint;
        let role = match fault.kind {
            FaultKind::KillActive | FaultKind::StopActive => Some("active"),
            FaultKind::KillStandby | FaultKind::StopStandby => Some("standby"),
            _ => None,
        };
        if let Some(role) = role {
            let Some((name, pid, _)) = controller(status, j, role) else {
                i.skipped = Some(format!("joint {j} had no {role} controller at that moment"));
                self.push(i);
                return;
            };
            i.target = Some(name);
            i.pid = Some(pid);
        }
        match fault.kind {
            FaultKind::KillActive | FaultKind::KillStandby => {
                let pid = i.pid.unwrap_or(0);
                if !signal(pid, libc::SIGKILL) {
                    i.skipped = Some(format!("pid {pid} was gone already"));
                }
                self.push(i);
            }
            FaultKind::StopActive | FaultKind::StopStandby => self.stop(i),
            FaultKind::PlantStall => {
                let pid = status["plant_pid"].as_i64().unwrap_or(0) as i32;
                i.target = Some("plant".into());
                i.pid = Some(pid);
                self.stop(i);
            }
            k if k.is_swap() => self.swap(i, status),
            FaultKind::Rogue | FaultKind::CpuHog => self.helper(i),
            _ => unreachable!("every kind is handled"),
        }
    }

    /// SIGSTOP now, SIGCONT after the fault's length (on a thread).
    fn stop(&mut self, mut i: Injected) {
        let pid = i.pid.unwrap_or(0);
        if !signal(pid, libc::SIGSTOP) {
            i.skipped = Some(format!("pid {pid} was gone already"));
            self.push(i);
            return;
        }
        let length = Duration::from_secs_f64(i.fault.length_ms / 1e3);
        let k = self.push(i);
        let done = Arc::clone(&self.done);
        self.threads.push(std::thread::spawn(move || {
            std::thread::sleep(length);
            signal(pid, libc::SIGCONT);
            done.lock().expect("no thread panics holding it")[k].end_ns = now_ns();
        }));
    }

    /// A swap request, sent raw (hostile ones past the client's own checks), answered
    /// on a thread.
    fn swap(&mut self, mut i: Injected, status: &Value) {
        let j = i.fault.joint;
        let law_now = controller(status, j, "active").map(|c| c.2);
        use edrm_config::config::LawKind::{Pbvc1, Pbvc2};
        let law_now = law_now.and_then(|l| [Pbvc1, Pbvc2].into_iter().find(|k| k.name() == l));
        let Some(law_now) = law_now else {
            i.skipped = Some(format!(
                "joint {j} had no voltage law in charge at that moment"
            ));
            self.push(i);
            return;
        };
        let mut req = wire::messages::ControlRequest::empty(ControlKind::Swap);
        req.joint = j as u32;
        let law = match i.fault.kind {
            FaultKind::SwapCrossLaw if law_now == Pbvc1 => Pbvc2,
            FaultKind::SwapCrossLaw => Pbvc1,
            _ => law_now,
        };
        req.law = law_code(law);
        match i.fault.kind {
            FaultKind::SwapHostileGains => req.gains_len = write_text(&mut req.gains, "k=1e300"),
            FaultKind::SwapNotExecutable => {
                let p = self.not_executable.display().to_string();
                req.exec_len = write_text(&mut req.exec, &p);
            }
            _ => {}
        }
        i.target = Some(format!("{} → {}", law_now.name(), law.name()));
        let k = self.push(i);
        let (done, run_id) = (Arc::clone(&self.done), self.run_id.clone());
        self.threads.push(std::thread::spawn(move || {
            let answer = client::ask(&run_id, req, SWAP_TIMEOUT)
                .ok()
                .map(|r| (r.ok == 1, read_text(&r.text, r.len)));
            let mut d = done.lock().expect("no thread panics holding it");
            d[k].answer = answer;
            d[k].end_ns = now_ns();
        }));
    }

    /// A rogue publisher or a CPU hog: a process of this executable's, for the fault's
    /// length.
    fn helper(&mut self, mut i: Injected) {
        let ms = format!("{:.0}", i.fault.length_ms);
        let mut cmd = Command::new(&self.exe);
        match i.fault.kind {
            FaultKind::Rogue => cmd.args([
                "soak-rogue",
                "--run-id",
                &self.run_id,
                "--joint",
                &i.fault.joint.to_string(),
                "--ms",
                &ms,
            ]),
            _ => cmd.args(["soak-hog", "--ms", &ms]),
        };
        match cmd
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
        {
            Ok(mut child) => {
                let pid = child.id() as i32;
                i.pid = Some(pid);
                let what = if i.fault.kind == FaultKind::Rogue {
                    "rogue"
                } else {
                    "hog"
                };
                i.target = Some(format!("{what} pid {pid}"));
                self.helper_pids.push(pid);
                let k = self.push(i);
                let done = Arc::clone(&self.done);
                // Its end is when it exits: a thread waits for it.
                let waiter = std::thread::spawn(move || {
                    let _ = child.wait();
                    done.lock().expect("no thread panics holding it")[k].end_ns = now_ns();
                });
                self.helpers.push((pid, waiter));
            }
            Err(e) => {
                i.skipped = Some(format!("could not start the helper: {e}"));
                self.push(i);
            }
        }
    }

    /// Waits for every thread (at most `bound`; a helper still running then is
    /// killed — it is not reaped yet, so its pid is still its own — and its thread
    /// reaps it), and returns what was injected.
    pub fn finish(self, bound: Duration) -> Vec<Injected> {
        let until = std::time::Instant::now() + bound;
        let busy = |s: &Self| {
            s.threads.iter().any(|t| !t.is_finished())
                || s.helpers.iter().any(|(_, t)| !t.is_finished())
        };
        while busy(&self) && std::time::Instant::now() < until {
            std::thread::sleep(Duration::from_millis(20));
        }
        for (pid, t) in self.helpers {
            if !t.is_finished() {
                signal(pid, libc::SIGKILL);
            }
            let _ = t.join();
        }
        for t in self.threads {
            let _ = t.join();
        }
        let d = self.done.lock().expect("no thread panics holding it");
        d.clone()
    }
}
